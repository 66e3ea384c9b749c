"""The exchange formats both ways: CSV tables, .mat and .npz files, UFF 58 records, each read
back from ppftool's own writer and from an independent one (numpy, scipy.io, pyuff), and each
damaged file refused with one message naming it."""

import io

import h5py
import numpy as np
import pytest
import scipy.io

from ppftool.errors import DataError, ParameterError
from ppftool.exchange.csv_table import CsvTable, csv_table_bytes, map_columns, read_csv_table
from ppftool.exchange.matfile import (
    default_variables,
    mat_bytes,
    read_mat,
    read_npz,
    read_variables,
)
from ppftool.exchange.provenance import source_attributes
from ppftool.exchange.uff import Uff58Record, read_uff58, uff58_bytes

# Values that a short decimal form would not hold: thirds, tiny and huge, negative zero, nan, inf.
AWKWARD = np.array([1 / 3, -2 / 3, 1e-300, 6.02214076e23, -0.0, 0.1 + 0.2, np.nan, np.inf, -np.inf])


def _write(tmp_path, name, data: bytes):
    path = tmp_path / name
    path.write_bytes(data)
    return str(path)


# --- every reader: the file itself -----------------------------------------------------------

READERS = {
    "CSV": read_csv_table,
    ".mat": read_mat,
    ".npz": read_npz,
    "UFF": read_uff58,
    "sha256": lambda path: source_attributes("frf", path, "csv"),
}


@pytest.mark.parametrize("reader", READERS.values(), ids=READERS.keys())
def test_every_reader_names_a_missing_file_or_a_folder_in_one_way(tmp_path, reader):
    with pytest.raises(DataError) as missing:
        reader(str(tmp_path / "absent.dat"))
    assert str(missing.value) == f"{tmp_path / 'absent.dat'}: no such file"
    with pytest.raises(DataError) as folder:
        reader(str(tmp_path))
    assert str(folder.value).startswith(f"{tmp_path}: is a folder, expected a")


# --- CSV ------------------------------------------------------------------------------------


def test_csv_round_trip_is_exact_to_the_last_bit(tmp_path):
    rng = np.random.default_rng(7)
    columns = [AWKWARD, rng.standard_normal(AWKWARD.size) * 10.0 ** rng.integers(-20, 20, 9)]
    path = _write(tmp_path, "t.csv", csv_table_bytes(["a", "b"], columns, ["made by a test"]))
    table = read_csv_table(path)
    assert table.names == ("a", "b") and table.comments == ("made by a test",)
    for k, column in enumerate(columns):
        assert np.array_equal(table.data[:, k], column, equal_nan=True)
    assert np.signbit(table.data[4, 0])  # -0.0 stays negative
    assert table.line_of(0) == 3  # the comment, the header, then the first row


def test_csv_written_by_numpy_savetxt_reads_back_exactly(tmp_path):
    data = np.column_stack([np.geomspace(1.0, 500.0, 20), np.linspace(-1, 1, 20) / 7])
    with_header = tmp_path / "comma.csv"
    np.savetxt(with_header, data, delimiter=",", header="freq_hz,H_re", comments="")
    # savetxt's defaults: blanks between cells, the header as a "# " comment line
    commented = tmp_path / "blanks.txt"
    np.savetxt(commented, data, header="freq_hz H_re")
    for path in (with_header, commented):
        table = read_csv_table(str(path))
        assert table.names == ("freq_hz", "H_re")
        assert np.array_equal(table.data, data)


def test_csv_from_a_spreadsheet_bom_crlf_tabs_quotes_and_blank_lines(tmp_path):
    text = '\ufeff"Frequency"\t"Real"\r\n\r\n1.5\t-2\r\n# a remark\r\n2.5\t"3e-3"\r\n'
    table = read_csv_table(_write(tmp_path, "sheet.txt", text.encode()))
    assert table.names == ("Frequency", "Real")
    assert table.data.tolist() == [[1.5, -2.0], [2.5, 0.003]]
    assert table.comments == ("a remark",) and table.lines.tolist() == [3, 5]


def test_csv_setting_comment_lines_are_read_by_key(tmp_path):
    text = "# feedthrough = 0.1, -0.02\n# fs=2500\nx,y\n1,2\n"
    table = read_csv_table(_write(tmp_path, "s.csv", text.encode()))
    assert table.setting("feedthrough") == "0.1, -0.02" and table.setting("fs") == "2500"
    assert table.setting("zeta") is None


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("a,b\n1,2\n3,x\n", "line 3, column 2 (b) is 'x', not a number"),
        ("a,b\n1,2\n3,\n", "line 3, column 2 (b) is empty"),
        ("a,b\n1,2\n3\n", "line 3: 1 cell(s) where the header names 2"),
        ("a,b\n1,2,3\n", "line 2: 3 cell(s)"),
        ("1,2\n3,4\n", "not a header naming the columns"),
        ("# only a remark\n", "no header line"),
        ("a,b\n", "a header (a,b) but no data rows"),
        ("a,b,a\n1,2,3\n", "the header names the column 'a' twice (columns 1 and 3)"),
        ("a;b\n1,5;2\n3.5;4\n", "line 3, column 1 (a) is '3.5', not a number written with a "),
        ("", "no header line"),
    ],
)
def test_bad_csv_tables_are_refused_naming_file_line_and_column(tmp_path, text, fragment):
    path = _write(tmp_path, "bad.csv", text.encode())
    with pytest.raises(DataError, match="bad.csv") as error:
        read_csv_table(path)
    assert fragment in str(error.value)


def test_csv_with_decimal_commas_when_semicolons_or_tabs_separate_the_cells(tmp_path):
    values = np.array([[0.05, 0.9600089009933703, -8.869493477385266e-05], [1 / 3, -2.5e10, 0.0]])
    for name, separator in (("semi.csv", ";"), ("tab.txt", "\t")):
        rows = [separator.join(repr(float(v)).replace(".", ",") for v in row) for row in values]
        text = separator.join(("Frequenz", "Real", "Imag")) + "\n" + "\n".join(rows) + "\n"
        table = read_csv_table(_write(tmp_path, name, text.encode()))
        assert table.names == ("Frequenz", "Real", "Imag")
        assert np.array_equal(table.data, values)  # every digit kept
    # points with semicolons, as before; commas separate a comma-separated table
    table = read_csv_table(_write(tmp_path, "points.csv", b"a;b\n0.5;2\n"))
    assert table.data.tolist() == [[0.5, 2.0]]


def test_default_names_find_columns_ignoring_case_and_by_alias():
    table = CsvTable(("FREQ_HZ", "h_re", "Coh"), np.zeros((1, 3)), "f.csv")
    names, aliases = ("freq_hz", "H_re", "coherence"), {"coherence": ("coh",)}
    found = map_columns(table, None, names, aliases=aliases)
    assert found == {"freq_hz": "FREQ_HZ", "H_re": "h_re", "coherence": "Coh"}
    # a mapped column is not found again under a default name
    assert map_columns(table, {"H_re": "Coh"}, names, aliases=aliases) == {
        "freq_hz": "FREQ_HZ",
        "H_re": "Coh",
    }
    twice = CsvTable(("f", "Coh", "COH"), np.zeros((1, 3)), "f.csv")
    with pytest.raises(ParameterError, match="columns Coh, COH, which all fit coherence"):
        map_columns(twice, None, names, aliases=aliases)
    with pytest.raises(ParameterError, match="H_re and coherence are mapped to one column, 'f'"):
        map_columns(twice, {"H_re": "f", "coherence": "f"}, names)


def test_csv_that_is_not_text_or_missing_is_refused(tmp_path):
    with pytest.raises(DataError, match="not a text file"):
        read_csv_table(_write(tmp_path, "bin.csv", b"\x89HDF\r\n\x1a\n\x00\x00\xff"))
    with pytest.raises(DataError, match="no such file"):
        read_csv_table(str(tmp_path / "absent.csv"))


def test_csv_writer_refuses_what_is_no_table():
    with pytest.raises(ParameterError, match="columns"):
        csv_table_bytes(["a", "b"], [np.zeros(3)])
    with pytest.raises(ParameterError, match="one length"):
        csv_table_bytes(["a", "b"], [np.zeros(3), np.zeros(4)])
    with pytest.raises(ParameterError, match="complex"):
        csv_table_bytes(["H"], [np.ones(2) * 1j])
    with pytest.raises(ParameterError, match="names"):
        csv_table_bytes(["a,b"], [np.zeros(2)])


# --- .mat and .npz --------------------------------------------------------------------------


def test_mat_bytes_load_in_scipy_as_matlab_would_see_them():
    H = np.array([1 + 2j, -0.5j, 1 / 3])
    loaded = scipy.io.loadmat(io.BytesIO(mat_bytes({"H": H, "A": np.eye(2), "fs": 2500.0})))
    assert loaded["H"].shape == (3, 1)  # a column, as tfestimate returns it
    assert np.array_equal(loaded["H"][:, 0], H)
    assert np.array_equal(loaded["A"], np.eye(2)) and loaded["fs"][0, 0] == 2500.0


def test_read_mat_of_scipy_savemat_and_of_mat_bytes(tmp_path):
    f, C = np.geomspace(1.0, 100.0, 5), np.arange(6.0).reshape(1, 6)
    independent = tmp_path / "scipy.mat"
    scipy.io.savemat(independent, {"f": f, "C": C, "name": "beam"})  # rows, as MATLAB's f'
    own = _write(tmp_path, "own.mat", mat_bytes({"f": f, "C": C}))
    for path in (str(independent), own):
        v = read_mat(path)
        assert np.array_equal(v["f"], f) and np.array_equal(v["C"], C[0])  # squeezed
    assert str(read_mat(str(independent))["name"]) == "beam"


def test_mat_v73_files_ask_for_v7(tmp_path):
    path = tmp_path / "v73.mat"
    with h5py.File(path, "w", userblock_size=512) as h5:  # MATLAB's -v7.3 layout
        h5["f"] = np.arange(3.0)
    with open(path, "r+b") as handle:
        handle.write(
            b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(116) + bytes(8) + b"\x00\x02IM"
        )
    with pytest.raises(DataError, match=r"v73.mat: a MATLAB -v7.3 .*'-v7'"):
        read_mat(str(path))


def test_files_that_are_no_mat_or_npz_are_refused(tmp_path):
    path = _write(tmp_path, "text.mat", b"freq_hz,H_re\n1,2\n" * 20)
    with pytest.raises(DataError, match="text.mat: not a readable .mat file"):
        read_mat(path)
    with pytest.raises(DataError, match="no such file"):
        read_mat(str(tmp_path / "absent.mat"))
    with pytest.raises(DataError, match="not a readable .npz"):
        read_npz(path)
    np.save(tmp_path / "one.npy", np.zeros(3))
    with pytest.raises(DataError, match="not an .npz archive"):
        read_npz(str(tmp_path / "one.npy"))


def test_mat_bytes_refuses_names_matlab_refuses():
    with pytest.raises(ParameterError, match="not a valid MATLAB variable name"):
        mat_bytes({"2H": np.zeros(2)})


def test_read_variables_names_the_missing_one_and_what_the_file_holds(tmp_path):
    scipy.io.savemat(tmp_path / "r.mat", {"u": np.zeros(3), "Fs": 2500.0})
    np.savez(tmp_path / "r.npz", x=np.zeros(3), y=np.ones(3))
    assert sorted(read_variables(str(tmp_path / "r.npz"), "npz", ("x", "y"), "x, y")) == ["x", "y"]
    with pytest.raises(ParameterError) as error:
        read_variables(str(tmp_path / "r.mat"), "mat", ("x", "y"), "name x and y")
    assert error.value.parameter == "variables"
    assert (
        error.value.message
        == f"{tmp_path / 'r.mat'} has no variable 'x'; it holds Fs, u (name x and y)"
    )


def test_default_variables_are_found_ignoring_case_unless_two_fit():
    held = {"X": np.zeros(3), "y": np.ones(3), "Fs": 2500.0}
    assert default_variables(held, ("x", "y", "fs"), "r.mat", "x, y") == ("X", "y", "Fs")
    assert default_variables({"u": 1.0}, ("x",), "r.mat", "x") == ("x",)  # for the check
    with pytest.raises(ParameterError, match="r.mat has variables FS, Fs, which all fit fs; name"):
        default_variables({"FS": 1.0, "Fs": 2.0}, ("fs",), "r.mat", "name them")


def test_read_npz_gives_the_arrays_of_np_savez(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, A=np.eye(3), D=np.array([[0.5, 0.0]]))
    v = read_npz(str(path))
    assert np.array_equal(v["A"], np.eye(3)) and v["D"].shape == (1, 2)


# --- UFF 58 ---------------------------------------------------------------------------------

F_UNEVEN = np.geomspace(1.0, 400.0, 37)
H_TEST = (1 + 2j) / (1 + 1j * F_UNEVEN / 50.0)


def _records():
    return [
        Uff58Record(4, F_UNEVEN, H_TEST, 12, 3, 1, -3, "drive point FRF", "Hz", "V/V", "n = 4"),
        Uff58Record(6, F_UNEVEN, np.abs(H_TEST) / 3, 12, 3, 1, -3, "coherence", "Hz"),
        Uff58Record(1, np.arange(37) / 2500.0, H_TEST.real, 5, 0, 5, 0, "", "s", "V"),
    ]


def test_binary_uff_round_trip_is_exact_and_keeps_the_dofs_and_labels(tmp_path):
    data = uff58_bytes(_records(), binary=True)
    back = read_uff58(_write(tmp_path, "b.uff", data))
    piped = read_uff58("stdin", data)  # the bytes as read from a pipe
    for got, again, sent in zip(back, piped, _records(), strict=True):
        assert np.array_equal(got.x, sent.x) and np.array_equal(got.data, sent.data)
        assert (got.function_type, got.dofs, got.id1) == (sent.function_type, sent.dofs, sent.id1)
        assert (got.abscissa_unit, got.ordinate_unit) == (sent.abscissa_unit, sent.ordinate_unit)
        assert got.id2 == sent.id2 and np.array_equal(again.data, sent.data)
    assert np.iscomplexobj(back[0].data) and not np.iscomplexobj(back[1].data)


def test_ascii_uff_keeps_12_digits_of_the_ordinate_and_6_of_the_abscissa(tmp_path):
    even = np.arange(1, 38) * 0.25
    records = [*_records()[:2], Uff58Record(4, even, H_TEST, 2, 1, 1, 1)]
    back = read_uff58(_write(tmp_path, "a.uff", uff58_bytes(records)))
    for got, sent in zip(back, records, strict=True):
        np.testing.assert_allclose(got.data, sent.data, rtol=1e-11)
        np.testing.assert_allclose(got.x, sent.x, rtol=5e-6)
    assert np.array_equal(back[2].x, even)  # an even grid as first value and step: exact here


def test_pyuff_reads_what_uff58_bytes_writes(tmp_path):
    import pyuff

    for binary in (False, True):
        path = _write(tmp_path, f"w{binary}.uff", uff58_bytes(_records(), binary=binary))
        sets = pyuff.UFF(path).read_sets()
        assert [s["func_type"] for s in sets] == [4, 6, 1]
        assert [s["rsp_node"] for s in sets] == [12, 12, 5]
        np.testing.assert_allclose(sets[0]["data"], H_TEST, rtol=1e-11)
        if binary:  # the header's byte count is the data's: x, re, im doubles per point
            assert sets[0]["n_bytes"] == 37 * 3 * 8 and sets[1]["n_bytes"] == 37 * 2 * 8


@pytest.mark.parametrize("binary", [0, 1])
def test_read_uff58_of_files_pyuff_writes_itself(tmp_path, binary):
    import pyuff

    path = str(tmp_path / "pyuff.uff")
    common = dict(binary=binary, rsp_node=3, rsp_dir=2, ref_node=1, ref_dir=2, x=F_UNEVEN)
    uff = pyuff.UFF(path)
    uff.write_sets(
        [
            pyuff.prepare_15(node_nums=[1, 3], def_cs=[0, 0], disp_cs=[0, 0], color=[1, 1],
                             x=[0.0, 1.0], y=[0.0, 0.0], z=[0.0, 0.0]),
            pyuff.prepare_58(func_type=4, data=H_TEST, id1="from pyuff",
                             orddenom_spec_data_type=0, **common),
        ],
        "add",
    )  # fmt: skip
    (record,) = read_uff58(path)  # the node set (type 15) is skipped
    assert (record.function_type, record.dofs, record.id1) == (
        4,
        "response 3:2, reference 1:2",
        "from pyuff",
    )
    tolerance = 0 if binary else 1e-11
    np.testing.assert_allclose(record.data, H_TEST, rtol=tolerance)


def test_uff_files_without_type_58_or_damaged_are_refused(tmp_path):
    import pyuff

    nodes = str(tmp_path / "nodes.uff")
    pyuff.UFF(nodes).write_sets(
        [pyuff.prepare_15(node_nums=[1], def_cs=[0], disp_cs=[0], color=[1], x=[0.0], y=[0.0],
                          z=[0.0])],
        "add",
    )  # fmt: skip
    with pytest.raises(DataError, match="nodes.uff: no UFF data set 58"):
        read_uff58(nodes)
    with pytest.raises(DataError, match="no UFF data set 58"):
        read_uff58(_write(tmp_path, "text.uff", b"hello\nworld\n"))
    good = uff58_bytes(_records()[:1])
    damaged = good[: len(good) // 2] + b"    -1\n"
    with pytest.raises(DataError, match="damaged.uff: not a readable UFF file"):
        read_uff58(_write(tmp_path, "damaged.uff", damaged))
    with pytest.raises(DataError, match="no such file"):
        read_uff58(str(tmp_path / "absent.uff"))


def test_uff_writer_refuses_records_it_cannot_write():
    with pytest.raises(ParameterError, match="record 1: x and data"):
        uff58_bytes([Uff58Record(4, np.arange(3.0), np.ones(4))])
