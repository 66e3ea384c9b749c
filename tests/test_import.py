"""``ppftool import frf|records|plant`` as a user runs it (in-process): every format read into
the group the pipeline takes as its own, an imported FRF identifying exactly as a native one, the
records reproducing ``measure`` to the last bit, a plant's matrices kept exactly, and every bad
file refused with one line naming it, the right exit status and no output file."""

import hashlib
import json

import numpy as np
import pytest
import scipy.io
from helpers import assert_one_line_error, two_mode_plant

from ppftool.exchange.csv_table import csv_table_bytes
from ppftool.exchange.uff import Uff58Record, uff58_bytes
from ppftool.model import BeamParameters, build_model
from ppftool.numerics.system import System
from ppftool.stagefile import new_stage_file, read_stage_file, with_stage, write_stage_file

# An FRF computed outside ppftool: the two-mode plant's control path, C (jwI - A)^-1 B + D, on
# an uneven (logarithmic) grid, with a coherence that dips at the resonances.
A, B, C, D = two_mode_plant()
F = np.geomspace(5.0, 200.0, 240)
H = np.array([(C @ np.linalg.solve(2j * np.pi * f * np.eye(4) - A, B[:, :1]))[0, 0] for f in F])
H = H + D[0, 0]
COH = 1 - 0.05 * np.abs(H) / np.abs(H).max()


def _measure(path):
    return read_stage_file(str(path)).groups["measure"]


def _written(tmp_path, name, data: bytes):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _frf_csv(tmp_path, name="frf.csv"):
    return _written(
        tmp_path,
        name,
        csv_table_bytes(("freq_hz", "H_re", "H_im", "coherence"), (F, H.real, H.imag, COH)),
    )


@pytest.mark.parametrize("command", ["frf", "records", "plant"])
def test_every_import_command_has_help_with_an_example(ppftool, command):
    result = ppftool("import", command, "--help")
    out = result.stdout.decode()
    assert result.returncode == 0 and "Examples:\n    ppftool import " + command in out


# --- import frf -----------------------------------------------------------------------------


def test_csv_frf_becomes_the_measure_group_with_its_source(ppftool, tmp_path):
    path = tmp_path / "savetxt.csv"  # written by numpy, not by ppftool
    data = np.column_stack([F, H.real, H.imag])
    np.savetxt(path, data, delimiter=",", header="freq_hz,H_re,H_im", comments="")
    out = tmp_path / "frf.h5"
    result = ppftool("import", "frf", path, "--averages", "40", "-o", out)
    assert result.returncode == 0, result.stderr
    m = _measure(out)
    assert np.array_equal(m["freq_hz"], F) and np.array_equal(m["H"], H)
    assert m["H"].dtype == np.complex128 and np.array_equal(m["coherence"], np.ones(F.size))
    assert m["coherence_given"] is False and m["excitation"] == "unknown"
    assert (m["estimator"], m["n_averages"]) == ("H1", 40)
    assert not {"fs", "nperseg", "noverlap", "window", "time"} & set(m)
    assert m["source"] == "import frf" and m["source_format"] == "csv"
    assert m["source_file"] == str(path)
    assert m["source_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    parameters = json.loads(m["parameters"])
    assert parameters["columns"] == {"freq_hz": "freq_hz", "H_re": "H_re", "H_im": "H_im"}
    assert parameters["averages"] == 40 and m["command"][:3] == ["ppftool", "import", "frf"]


def test_csv_magnitude_phase_layouts_and_rad_s_under_other_names(ppftool, tmp_path):
    db, deg = 20 * np.log10(np.abs(H)), np.angle(H, deg=True)
    layouts = {
        "db.csv": ("Freq [rad/s],Mag [dB],Phase [deg],Coh", 2 * np.pi * F, db,
                   "freq_rad_s=Freq [rad/s],H_db=Mag [dB],H_deg=Phase [deg],coherence=Coh"),
        "mag.csv": ("f,mag,phase,Coh", F, np.abs(H),
                    "freq_hz=f,H_mag=mag,H_deg=phase,coherence=Coh"),
    }  # fmt: skip
    for name, (header, freq, magnitude, columns) in layouts.items():
        path = _written(
            tmp_path, name, csv_table_bytes(header.split(","), (freq, magnitude, deg, COH))
        )
        result = ppftool("import", "frf", path, "--columns", columns, "-o", tmp_path / "o.h5")
        assert result.returncode == 0, result.stderr
        m = _measure(tmp_path / "o.h5")
        np.testing.assert_allclose(m["freq_hz"], F, rtol=1e-15)
        np.testing.assert_allclose(m["H"], H, rtol=1e-13)
        assert np.array_equal(m["coherence"], COH) and m["coherence_given"] is True


def test_a_mapped_layout_wins_over_columns_named_as_ppftool_names_them(ppftool, tmp_path):
    # H_re/H_im are tried first, but the user said the FRF is Mag [dB] and Phase
    db, deg = 20 * np.log10(np.abs(H)), np.angle(H, deg=True)
    header = ("freq_hz", "H_re", "H_im", "Mag", "Phase")
    table = csv_table_bytes(header, (F, np.zeros(F.size), np.ones(F.size), db, deg))
    path = _written(tmp_path, "both.csv", table)
    result = ppftool(
        "import", "frf", path, "--columns", "H_db=Mag,H_deg=Phase", "-o", tmp_path / "o.h5"
    )
    assert result.returncode == 0, result.stderr
    np.testing.assert_allclose(_measure(tmp_path / "o.h5")["H"], H, rtol=1e-13)
    # a mapped column that is not read is refused, not ignored
    result = ppftool(
        "import", "frf", path, "--columns", "H_re=H_re,H_db=Mag", "-o", tmp_path / "o2.h5"
    )
    assert_one_line_error(result, 2, "--columns: H_db=Mag is not used")
    assert not (tmp_path / "o2.h5").exists()


def test_a_negative_linear_magnitude_is_refused_as_a_db_column(ppftool, tmp_path):
    db, deg = 20 * np.log10(np.abs(H)), np.angle(H, deg=True)
    path = _written(tmp_path, "mag.csv", csv_table_bytes(("f", "mag", "ph"), (F, db, deg)))
    result = ppftool("import", "frf", path, "--columns", "freq_hz=f,H_mag=mag,H_deg=ph")
    k = int(np.flatnonzero(db < 0)[0])
    assert_one_line_error(result, 1, f"{path} line {k + 2}: mag {db[k]:.6g} is negative")
    assert "a column in dB is H_db" in result.stderr.decode()


def test_conjugate_flips_data_of_the_other_sign_convention(ppftool, tmp_path):
    conjugated = csv_table_bytes(("freq_hz", "H_re", "H_im"), (F, H.real, -H.imag))
    path = _written(tmp_path, "other.csv", conjugated)
    assert ppftool("import", "frf", path, "--conjugate", "-o", tmp_path / "o.h5").returncode == 0
    assert np.array_equal(_measure(tmp_path / "o.h5")["H"], H)


def test_mat_frf_as_tfestimate_users_save_it(ppftool, tmp_path):
    path = tmp_path / "tfe.mat"
    scipy.io.savemat(path, {"f": F[:, None], "H": H[:, None], "coh": COH[:, None]})
    assert ppftool("import", "frf", path, "-o", tmp_path / "o.h5").returncode == 0
    m = _measure(tmp_path / "o.h5")
    assert np.array_equal(m["H"], H) and np.array_equal(m["coherence"], COH)
    assert m["source_format"] == "mat"
    # other names, a real FRF, no coherence variable
    scipy.io.savemat(path, {"freq": F, "Txy": H.real})
    result = ppftool("import", "frf", path, "--variables", "freq,Txy", "-o", tmp_path / "o.h5")
    assert result.returncode == 0, result.stderr
    m = _measure(tmp_path / "o.h5")
    assert np.array_equal(m["H"], H.real + 0j) and m["coherence_given"] is False


def _uff_file(tmp_path, binary=True):
    frf = dict(function_type=4, x=F, reference_node=1, reference_direction=3)
    records = [
        Uff58Record(data=H, response_node=1, response_direction=3, id1="drive point", **frf),
        Uff58Record(data=2 * H, response_node=7, response_direction=-3, id1="transfer", **frf),
        Uff58Record(6, F, COH, 7, -3, 1, 3),
    ]
    return _written(tmp_path, "test.unv", uff58_bytes(records, binary=binary))


def test_uff_frf_records_are_chosen_by_number_or_by_dofs(ppftool, tmp_path):
    path, out = _uff_file(tmp_path), tmp_path / "o.h5"
    assert ppftool("import", "frf", path, "--record", "1", "-o", out).returncode == 0
    m = _measure(out)
    assert np.array_equal(m["freq_hz"], F) and np.array_equal(m["H"], H)
    assert m["coherence_given"] is False and m["source_format"] == "uff58"
    result = ppftool("import", "frf", path, "--response", "7:-3", "--reference", "1:3", "-o", out)
    assert result.returncode == 0, result.stderr
    m = _measure(out)
    assert np.array_equal(m["H"], 2 * H) and np.array_equal(m["coherence"], COH)
    assert json.loads(m["parameters"])["record"] == 2
    ambiguous = ppftool("import", "frf", path, "-o", out)
    assert_one_line_error(ambiguous, 2, "--record: ")
    assert "1 (response 1:3, reference 1:3, 'drive point')" in ambiguous.stderr.decode()
    assert_one_line_error(ppftool("import", "frf", path, "--response", "2:1"), 2, "--response")


def test_ascii_uff_frf_is_read_to_its_precision(ppftool, tmp_path):
    path = _uff_file(tmp_path, binary=False)
    assert ppftool("import", "frf", path, "--record", "2", "-o", tmp_path / "o.h5").returncode == 0
    m = _measure(tmp_path / "o.h5")
    np.testing.assert_allclose(m["freq_hz"], F, rtol=5e-6)
    np.testing.assert_allclose(m["H"], 2 * H, rtol=1e-11)


def test_imported_frf_on_an_uneven_grid_identifies_exactly_as_a_native_measure(ppftool, tmp_path):
    native = tmp_path / "native.h5"
    record = {"freq_hz": F, "H": H, "coherence": COH}
    write_stage_file(with_stage(new_stage_file(), "measure", record), str(native))
    imported = tmp_path / "imported.h5"
    assert ppftool("import", "frf", _frf_csv(tmp_path), "-o", imported).returncode == 0
    poles = []
    for source in (native, imported):
        result = ppftool("identify", source, "-o", tmp_path / "id.h5")
        assert result.returncode == 0, result.stderr
        poles.append(read_stage_file(str(tmp_path / "id.h5")).groups["identify"]["poles"])
    assert np.array_equal(poles[0], poles[1])
    w = np.sort(np.abs(np.linalg.eigvals(A)))[::2]  # the plant's own modes
    np.testing.assert_allclose(np.sort(np.abs(poles[1])), w, rtol=1e-6)


def test_a_zero_hz_line_is_dropped_with_a_note(ppftool, tmp_path):
    f0 = np.concatenate([[0.0], F])
    h0 = np.concatenate([[H[0]], H])
    table = csv_table_bytes(("freq_hz", "H_re", "H_im"), (f0, h0.real, h0.imag))
    path = _written(tmp_path, "dc.csv", table)
    result = ppftool("import", "frf", path, "-o", tmp_path / "o.h5")
    assert result.returncode == 0
    note = f"import: note: dropped the 0 Hz line ({path} line 2): the FRF is read above DC\n"
    assert result.stderr.decode() == note
    assert np.array_equal(_measure(tmp_path / "o.h5")["freq_hz"], F)


def test_into_adds_the_measure_to_a_stage_file_and_keeps_the_model(ppftool, tmp_path):
    model = tmp_path / "model.h5"
    assert ppftool("model", "--modes", "4", "-o", model).returncode == 0
    out = tmp_path / "both.h5"
    result = ppftool("import", "frf", _frf_csv(tmp_path), "--into", model, "-o", out)
    assert result.returncode == 0, result.stderr
    sf = read_stage_file(str(out))
    assert sf.stages == ["model", "measure"]
    assert sf.groups["measure"]["input_sha256"] == read_stage_file(str(model)).sha256


# --- bad files ------------------------------------------------------------------------------


def _frf_text(rows, header="freq_hz,H_re,H_im"):
    return (header + "\n" + "".join(f"{r}\n" for r in rows)).encode()


GOOD_ROWS = [f"{k},1,0" for k in range(1, 21)]


# (file, content, exit status, message) of the FRF files import frf refuses
BAD_FRF_FILES = [
    ("cols.csv", _frf_text(GOOD_ROWS, "Frequency,Real,Imag"), 2,
     "--columns: {path} has columns Frequency, Real, Imag"),
    ("text.csv", _frf_text([*GOOD_ROWS[:4], "5,abc,0", *GOOD_ROWS[5:]]), 1,
     "{path} line 6, column 2 (H_re) is 'abc', not a number"),
    ("empty.csv", _frf_text([*GOOD_ROWS[:4], "5,,0", *GOOD_ROWS[5:]]), 1,
     "line 6, column 2 (H_re) is empty"),
    ("nan.csv", _frf_text([*GOOD_ROWS[:2], "3,nan,0", *GOOD_ROWS[3:]]), 1,
     "{path} line 4: H_re is nan (expected a finite number)"),
    ("down.csv", _frf_text([*GOOD_ROWS[:5], "4.5,1,0", *GOOD_ROWS[6:]]), 1,
     "{path} line 7: freq_hz 4.5 does not rise above the previous 5"),
    ("neg.csv", _frf_text(["-1,1,0", *GOOD_ROWS]), 1, "freq_hz -1 is negative"),
    ("coh.csv", _frf_text([r + ",1.2" for r in GOOD_ROWS], "freq_hz,H_re,H_im,coherence"), 1,
     "line 2: coherence 1.2 lies outside [0, 1]"),
    ("short.csv", _frf_text(GOOD_ROWS[:15]), 1,
     "{path}: 15 frequency line(s) above 0 Hz; an FRF needs at least 16"),
    ("twice.csv", _frf_text(GOOD_ROWS, "freq_hz,H_re,H_re"), 1,
     "{path}: the header names the column 'H_re' twice (columns 2 and 3)"),
    ("h3.csv", b"# estimator = H3\n" + _frf_text(GOOD_ROWS), 1,
     "{path}: estimator 'H3' (from the file's comment lines) is not one of H1, H2"),
    ("avg.csv", b"# n_averages = 4.5\n" + _frf_text(GOOD_ROWS), 1,
     "{path}: n_averages '4.5' (from the file's comment lines) is not a whole number >= 1"),
    ("frf.xlsx", b"PK\x03\x04", 2, "--format: cannot tell the format of {path}"),
    ("nodes.uff", None, 1, "{path}: no UFF data set 58"),
    ("times.uff", None, 1, "{path}: no FRF record (UFF 58 function type 4)"),
    ("vars.mat", {"freq": F, "H": H}, 2,
     "--variables: {path} has no variable 'f'; it holds H, freq"),
    ("complex.mat", {"f": F * (1 + 1e-3j), "H": H}, 1,
     "{path}: f holds complex data where real is expected"),
    ("coh.mat", {"f": F, "H": H, "coh": COH + 0.1j}, 1, "coh holds complex data"),
    ("matrix.mat", {"f": F, "H": np.column_stack([H, H])}, 1, "H has shape (240, 2)"),
    ("length.mat", {"f": F, "H": H[:-1]}, 1,
     "{path}: the variables differ in length (f 240, H 239)"),
]  # fmt: skip


@pytest.mark.parametrize(
    "name, content, status, fragment", BAD_FRF_FILES, ids=[c[0] for c in BAD_FRF_FILES]
)
def test_bad_frf_files_give_one_line_naming_the_file_and_write_nothing(
    ppftool, tmp_path, name, content, status, fragment
):
    import pyuff

    path = tmp_path / name
    if isinstance(content, dict):
        scipy.io.savemat(path, content)
    elif name == "nodes.uff":
        pyuff.UFF(str(path)).write_sets(
            [pyuff.prepare_15(node_nums=[1], def_cs=[0], disp_cs=[0], color=[1], x=[0.0],
                              y=[0.0], z=[0.0])], "add")  # fmt: skip
    elif name == "times.uff":
        path.write_bytes(uff58_bytes([Uff58Record(1, np.arange(8) / 100, np.ones(8))]))
    else:
        path.write_bytes(content)
    out = tmp_path / "out.h5"
    result = ppftool("import", "frf", path, "-o", out)
    assert_one_line_error(result, status, fragment.format(path=path))
    assert not out.exists() and result.stdout == b""


def test_options_for_another_format_or_misspelt_are_refused(ppftool, tmp_path):
    result = ppftool("import", "frf", _frf_csv(tmp_path), "--record", "2")
    assert_one_line_error(result, 2, "--record: applies to uff58 files")
    result = ppftool("import", "frf", _frf_csv(tmp_path), "--estimator", "H3")
    assert_one_line_error(result, 2, "--estimator: must be one of H1, H2")
    result = ppftool("import", "frf", _frf_csv(tmp_path), "--columns", "freq_hz")
    assert_one_line_error(result, 2, "--columns: expected name=column pairs")
    result = ppftool("import", "frf", _uff_file(tmp_path), "--response", "12")
    assert_one_line_error(result, 2, "--response: expected NODE:DIR")
    result = ppftool("import", "frf", _frf_csv(tmp_path), "--columns", "H_re=H_re,H_im=H_re")
    assert_one_line_error(result, 2, "--columns: H_re and H_im are mapped to one column, 'H_re'")
    scipy.io.savemat(tmp_path / "tfe.mat", {"f": F, "Txy": H})
    result = ppftool("import", "frf", tmp_path / "tfe.mat", "--variables", "f,Txy,Cxy,extra")
    assert_one_line_error(result, 2, "--variables: name the frequency, FRF and optionally "
                          "coherence (got f,Txy,Cxy,extra)")  # fmt: skip


def test_uff_record_choice_blames_the_dof_no_record_has(ppftool, tmp_path):
    path = _uff_file(tmp_path)
    result = ppftool("import", "frf", path, "--response", "1:3", "--reference", "2:1")
    listing = "its FRF records: 1 (response 1:3, reference 1:3, 'drive point')"
    assert_one_line_error(result, 2, f"--reference: no FRF record in {path} has reference 2:1; ")
    assert listing in result.stderr.decode()
    result = ppftool("import", "frf", path, "--response", "2:1", "--reference", "1:3")
    assert_one_line_error(result, 2, f"--response: no FRF record in {path} has response 2:1; ")


def test_coherence_under_other_spellings_is_read_and_a_lookalike_is_noted(ppftool, tmp_path):
    out = tmp_path / "o.h5"
    spelled = csv_table_bytes(("FREQ_HZ", "h_re", "H_Im", "Coh"), (F, H.real, H.imag, COH))
    result = ppftool("import", "frf", _written(tmp_path, "spelled.csv", spelled), "-o", out)
    assert result.returncode == 0 and result.stderr == b"", result.stderr
    m = _measure(out)
    assert np.array_equal(m["H"], H) and np.array_equal(m["coherence"], COH)
    lookalike = csv_table_bytes(("freq_hz", "H_re", "H_im", "Cxy"), (F, H.real, H.imag, COH))
    path = _written(tmp_path, "cxy.csv", lookalike)
    result = ppftool("import", "frf", path, "-o", out)
    assert result.returncode == 0 and _measure(out)["coherence_given"] is False
    assert result.stderr.decode() == (
        f"import: note: {path}: the column 'Cxy' looks like a coherence but is not read, so the "
        "coherence is taken as ones; read it with the mapping coherence=Cxy\n"
    )
    result = ppftool("import", "frf", path, "--columns", "coherence=Cxy", "-o", out)
    assert result.stderr == b"" and np.array_equal(_measure(out)["coherence"], COH)
    scipy.io.savemat(tmp_path / "tfe.mat", {"f": F, "H": H, "Cxy": COH})
    result = ppftool("import", "frf", tmp_path / "tfe.mat", "-o", out)
    assert "the variable 'Cxy' looks like a coherence" in result.stderr.decode()
    assert "read it by naming the variables f,H,Cxy\n" in result.stderr.decode()
    scipy.io.savemat(tmp_path / "caps.mat", {"F": F, "H": H, "Coherence": COH})
    result = ppftool("import", "frf", tmp_path / "caps.mat", "-o", out)
    assert result.returncode == 0 and result.stderr == b"", result.stderr
    assert np.array_equal(_measure(out)["coherence"], COH)


def test_european_csv_with_decimal_commas_imports_exactly(ppftool, tmp_path):
    rows = "".join(
        ";".join(repr(float(v)).replace(".", ",") for v in row) + "\n"
        for row in zip(F, H.real, H.imag, COH)
    )
    path = _written(tmp_path, "euro.csv", ("Frequenz;Real;Imag;Koh\n" + rows).encode())
    columns = "freq_hz=Frequenz,H_re=Real,H_im=Imag,coherence=Koh"
    result = ppftool("import", "frf", path, "--columns", columns, "-o", tmp_path / "o.h5")
    assert result.returncode == 0, result.stderr
    m = _measure(tmp_path / "o.h5")
    assert np.array_equal(m["freq_hz"], F) and np.array_equal(m["H"], H)
    assert np.array_equal(m["coherence"], COH)


def test_estimator_and_averages_come_from_the_file_unless_given(ppftool, tmp_path):
    table = csv_table_bytes(
        ("freq_hz", "H_re", "H_im"), (F, H.real, H.imag), ["estimator = H2", "n_averages = 40"]
    )
    path, out = _written(tmp_path, "h2.csv", table), tmp_path / "o.h5"
    result = ppftool("import", "frf", path, "-o", out)
    assert result.stderr.decode() == (
        "import: note: estimator = H2, n_averages = 40 from the file's comment lines\n"
    )
    assert (_measure(out)["estimator"], _measure(out)["n_averages"]) == ("H2", 40)
    result = ppftool("import", "frf", path, "--estimator", "H1", "--averages", "8", "-o", out)
    assert result.returncode == 0 and result.stderr == b""
    assert (_measure(out)["estimator"], _measure(out)["n_averages"]) == ("H1", 8)
    scipy.io.savemat(tmp_path / "h2.mat", {"f": F, "H": H, "estimator": "H2", "n_averages": 40})
    assert ppftool("import", "frf", tmp_path / "h2.mat", "-o", out).returncode == 0
    assert (_measure(out)["estimator"], _measure(out)["n_averages"]) == ("H2", 40)


def test_a_file_piped_in_is_read_in_the_format_given(ppftool, tmp_path):
    data, out = _frf_csv(tmp_path).read_bytes(), tmp_path / "o.h5"
    result = ppftool("import", "frf", "-", "--format", "csv", "-o", out, stdin=data)
    assert result.returncode == 0, result.stderr
    m = _measure(out)
    assert np.array_equal(m["H"], H) and np.array_equal(m["coherence"], COH)
    assert m["source_file"] == "stdin"
    assert m["source_sha256"] == hashlib.sha256(data).hexdigest()
    uff = _uff_file(tmp_path).read_bytes()
    result = ppftool("import", "frf", "-", "--format", "uff", "--record", "2", "-o", out, stdin=uff)
    assert result.returncode == 0 and np.array_equal(_measure(out)["H"], 2 * H)
    result = ppftool("import", "frf", "-", "-o", tmp_path / "none.h5", stdin=data)
    assert_one_line_error(result, 2, "--format: reading the file from stdin ('-') needs it")
    result = ppftool("import", "frf", "-", "--format", "csv", "--into", "-", stdin=data)
    assert_one_line_error(result, 2, "--into: stdin carries the file to import")
    assert not (tmp_path / "none.h5").exists()


def test_a_folder_as_the_output_is_refused(ppftool, tmp_path):
    source = _frf_csv(tmp_path)
    result = ppftool("import", "frf", source, "-o", tmp_path)
    assert_one_line_error(result, 1, f"Error: {tmp_path}: is a folder, expected a file")
    assert [p.name for p in tmp_path.iterdir()] == [source.name]


# --- import records -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def measured():
    """``measure``'s own records and estimate (6-mode beam, 8 s, 2048-sample segments)."""
    from ppftool.measure import MeasureSettings, measure_frf

    beam = build_model(BeamParameters(modes=6))
    settings = MeasureSettings(duration=8.0, nperseg=2048, fmax=600.0, save_time=True)
    return measure_frf(beam.system, settings)


def test_records_reproduce_measure_exactly_from_npy_mat_csv_and_uff(ppftool, tmp_path, measured):
    x, y = measured.x, measured.y
    t = np.arange(x.size) / measured.fs
    np.save(tmp_path / "rec.npy", np.column_stack([x, y]))
    scipy.io.savemat(tmp_path / "rec.mat", {"x": x, "y": y})
    _written(tmp_path, "rec.csv", csv_table_bytes(("t", "Force", "Strain"), (t, x, y)))
    records = [Uff58Record(1, t, x, 1, 0, 1, 0), Uff58Record(1, t, y, 2, 0, 1, 0)]
    _written(tmp_path, "rec.uff", uff58_bytes(records, binary=True))
    settings = ["--nperseg", "2048", "--overlap", "0.5", "--window", "hann", "--fmax", "600"]
    runs = {
        "rec.npy": ["--fs", "2500"],
        "rec.mat": ["--fs", "2500", "--estimator", "H1"],
        "rec.csv": ["--columns", "x=Force,y=Strain"],  # fs from the t column
        "rec.uff": [],  # fs from the abscissa
    }
    for name, options in runs.items():
        out = tmp_path / f"{name}.h5"
        result = ppftool("import", "records", tmp_path / name, *options, *settings, "-o", out)
        assert result.returncode == 0, result.stderr
        m = _measure(out)
        for key in ("freq_hz", "H", "coherence"):
            assert np.array_equal(m[key], getattr(measured, key)), (name, key)
        assert np.array_equal(m["time"]["x"], x) and np.array_equal(m["time"]["y"], y)
        shape = (m["fs"], m["nperseg"], m["noverlap"], m["n_averages"])
        assert shape == (2500.0, 2048, 1024, measured.n_averages)
        assert m["excitation"] == "recorded" and m["source"] == "import records"
        assert ("note: fs = 2500 Hz" in result.stderr.decode()) == (name in ("rec.csv", "rec.uff"))


def test_records_under_other_names_with_no_rate_variable(ppftool, tmp_path, measured):
    scipy.io.savemat(tmp_path / "named.mat", {"Force": measured.x, "Strain": measured.y})
    options = ("--variables", "Force,Strain", "--fs", "2500", "--nperseg", "2048", "--fmax", "600")
    out = tmp_path / "o.h5"
    result = ppftool("import", "records", tmp_path / "named.mat", *options, "-o", out)
    assert result.returncode == 0, result.stderr
    m = _measure(out)
    assert np.array_equal(m["H"], measured.H) and np.array_equal(m["coherence"], measured.coherence)
    assert json.loads(m["parameters"])["variables"] == ["Force", "Strain"]


def test_records_fs_wins_over_the_t_column_with_a_note_when_they_differ(
    ppftool, tmp_path, measured
):
    from ppftool.measure import MeasureSettings, estimate_frf

    x, y = measured.x[:8192], measured.y[:8192]
    settings = MeasureSettings(fs=2500.0, duration=x.size / 2500, nperseg=1024, fmax=600.0)
    _, H_expected, _, _ = estimate_frf(x, y, settings)
    uneven = np.arange(x.size) / 2500.0
    uneven[10] += 1e-4
    runs = {
        "uneven.csv": (uneven, "the t column is not an even time axis, ignored"),
        "slow.csv": (np.arange(x.size) / 2000.0, "the t column gives 2000 Hz, ignored"),
        "same.csv": (np.arange(x.size) / 2500.0, None),
    }
    out = tmp_path / "o.h5"
    for name, (t, note) in runs.items():
        path = _written(tmp_path, name, csv_table_bytes(("t", "x", "y"), (t, x, y)))
        options = ("--fs", "2500", "--nperseg", "1024", "--fmax", "600", "-o", out)
        result = ppftool("import", "records", path, *options)
        assert result.returncode == 0, result.stderr
        expected = "" if note is None else f"import: note: fs = 2500 Hz as given; {note}\n"
        assert result.stderr.decode() == expected
        m = _measure(out)
        assert m["fs"] == 2500.0 and np.array_equal(m["H"], H_expected), name


def test_records_default_nperseg_leaves_eight_averages(ppftool, tmp_path, measured):
    np.savez(tmp_path / "rec.npz", x=measured.x, y=measured.y, fs=2500.0)
    result = ppftool("import", "records", tmp_path / "rec.npz", "-o", tmp_path / "o.h5")
    assert result.returncode == 0, result.stderr
    m = _measure(tmp_path / "o.h5")
    assert m["nperseg"] == 4096 and m["n_averages"] >= 8  # 20000 samples: 2 n / 9 = 4444
    assert json.loads(m["parameters"])["variables"] == ["x", "y", "fs"]


@pytest.mark.parametrize(
    "name, options, status, fragment",
    [
        ("rec.npy", [], 2, "--fs: {path} does not give the sampling rate"),
        ("rec.npy", ["--fs", "2500", "--nperseg", "99999"], 2, "--nperseg: 99999 samples is"),
        ("rec.npy", ["--fs", "2500", "--overlap", "1.5"], 2, "--overlap: must lie in [0, 1)"),
        ("rec.npy", ["--fs", "1000", "--fmax", "600"], 2, "--fs: 1000 Hz is too low for fmax"),
        ("wide.npy", ["--fs", "2500"], 1, "{path}: expected an (n, 2) array"),
        ("uneven.csv", [], 1, "{path}: the t column is not evenly spaced"),
        ("nan.csv", ["--fs", "2500"], 1, "{path} line 4: y is nan"),
        ("rec.mat", ["--fs", "2500", "--variables", "u,y"], 2,
         "--variables: {path} has no variable 'u'"),
        ("cplx.mat", ["--fs", "2500"], 1, "{path}: x holds complex data where real is expected"),
        ("fs.mat", [], 1, "{path}: fs is not numeric"),
        ("short.mat", ["--fs", "2500"], 1, "{path}: the channels differ in length (x 4000, y 3999"),
        ("one.uff", [], 1, "{path}: 1 time record(s)"),
        ("two.uff", ["--y-record", "1"], 2, "--y-record: is the excitation's record too (1)"),
        ("rec.npy", ["--fs", "2500", "--nperseg", "32"], 1,
         "{path}: the estimate would have 12 frequency line(s) up to 1000 Hz (32-sample segments "
         "at 2500 Hz); an FRF needs at least 16: give a longer --nperseg or longer records"),
    ],
)  # fmt: skip
def test_bad_record_files_and_options_are_refused(
    ppftool, tmp_path, name, options, status, fragment
):
    n = 4000
    x = np.sin(np.arange(n) * 0.1)
    path = tmp_path / name
    if name == "rec.npy":
        np.save(path, np.column_stack([x, x]))
    elif name == "wide.npy":
        np.save(path, np.vstack([x, x, x]))
    elif name == "uneven.csv":
        t = np.arange(n) / 2500.0
        t[10] += 1e-4
        path.write_bytes(csv_table_bytes(("t", "x", "y"), (t, x, x)))
    elif name == "nan.csv":
        path.write_bytes(csv_table_bytes(("x", "y"), (x, np.where(np.arange(n) == 2, np.nan, x))))
    elif name == "rec.mat":
        scipy.io.savemat(path, {"x": x, "y": x})
    elif name == "cplx.mat":
        scipy.io.savemat(path, {"x": x + 1j, "y": x})
    elif name == "fs.mat":
        scipy.io.savemat(path, {"x": x, "y": x, "fs": "2500"})
    elif name == "short.mat":
        scipy.io.savemat(path, {"x": x, "y": x[:-1]})
    elif name == "two.uff":
        record = Uff58Record(1, np.arange(n) / 2500, x)
        path.write_bytes(uff58_bytes([record, record], binary=True))
    else:
        path.write_bytes(uff58_bytes([Uff58Record(1, np.arange(n) / 2500, x)]))
    out = tmp_path / "out.h5"
    result = ppftool("import", "records", path, *options, "-o", out)
    assert_one_line_error(result, status, fragment.format(path=path))
    assert not out.exists()


# --- import plant ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def beam():
    """The six-mode beam, whose matrices are imported."""
    return build_model(BeamParameters(modes=6))


def test_beam_matrices_from_mat_and_npz_are_kept_exactly(ppftool, tmp_path, beam):
    A6, B6, C6, D6 = beam.system
    scipy.io.savemat(tmp_path / "beam.mat", {"A": A6, "B": B6, "C": C6, "D": D6, "Ts": 0.0})
    np.savez(tmp_path / "beam.npz", Am=A6, Bm=B6[:, :1], Cm=C6, Dm=D6[:, :1])
    runs = [
        ("beam.mat", [], B6, D6),
        ("beam.npz", ["--variables", "Am,Bm,Cm,Dm"], B6[:, :1], D6[:, :1]),
    ]
    for name, options, B_expected, D_expected in runs:
        out = tmp_path / f"{name}.h5"
        result = ppftool(
            "import", "plant", tmp_path / name, *options, "--adc-gain", "3.005", "-o", out
        )
        assert result.returncode == 0, result.stderr
        m = read_stage_file(str(out)).groups["model"]
        for got, sent in zip((m["A"], m["B"], m["C"], m["D"]), (A6, B_expected, C6, D_expected)):
            assert np.array_equal(got, sent)
        np.testing.assert_allclose(m["freq_hz"], beam.freq_hz, rtol=1e-9)
        assert m["adc_gain"] == 3.005 and m["state_layout"] == "imported"
        assert m["source"] == "import plant" and m["source_file"] == str(tmp_path / name)


def test_modal_table_gives_the_closed_form_frf(ppftool, tmp_path):
    freq_hz, zeta = np.array([31.7, 73.4]), np.array([0.0078, 0.0141])
    residue, residue_d = np.array([1.2e4, -3.0e4]), np.array([5.0e3, 2.0e3])
    names = ("freq_hz", "zeta", "residue", "residue_disturbance")
    columns = (freq_hz, zeta, residue, residue_d)
    table = csv_table_bytes(names, columns, ["feedthrough = 0.05, 0.02"])
    path = _written(tmp_path, "modes.csv", table)
    for options, d in (([], [0.05, 0.02]), (["--feedthrough", "-0.1"], [-0.1, 0.0])):
        result = ppftool("import", "plant", path, *options, "-o", tmp_path / "o.h5")
        assert result.returncode == 0, result.stderr
        m = read_stage_file(str(tmp_path / "o.h5")).groups["model"]
        s = 2j * np.pi * F[:, None]
        w = 2 * np.pi * freq_hz
        modes = 1 / (s**2 + 2 * zeta * w * s + w**2)
        expected = np.column_stack([modes @ residue, modes @ residue_d]) + d
        got = System(m["A"], m["B"], m["C"], m["D"]).frequency_response(F)[:, 0, :]
        np.testing.assert_allclose(got, expected, rtol=1e-10)
        np.testing.assert_allclose(m["freq_hz"], freq_hz, rtol=1e-12)
        np.testing.assert_allclose(m["zeta"], zeta, rtol=1e-9)


@pytest.mark.parametrize(
    "name, options, status, fragment",
    [
        ("sampled.mat", [], 1, "{path}: Ts = [0.001] marks a sampled system"),
        ("text.mat", [], 1, "{path}: Ts is not numeric"),
        ("novars.mat", [], 2, "--variables: {path} has no variable 'A'; it holds sys"),
        ("shape.mat", [], 1, "{path}: C has shape (2, 2); expected (1, 2): one row, the sensor"),
        ("nan.npz", [], 1, "{path}: A(2,1) is nan"),
        ("cplx.npz", [], 1, "{path}: B holds complex data where real is expected"),
        ("modes.csv", ["--feedthrough", "1,2,3"], 2, "--feedthrough: give 1 to 1 finite value"),
        ("zeta.csv", [], 1, "{path} line 3: zeta 0 is not positive"),
        ("percent.csv", [], 1, "{path} line 3: zeta 1.5 is not below 1 (a mode's damping ratio "
         "lies between 0 and 1; in percent? divide by 100)"),
        ("cols.csv", [], 2, "--columns: {path} has no column 'residue'"),
        ("modes.csv", ["--variables", "a,b,c,d"], 2, "--variables: applies to mat/npz files"),
    ],
)  # fmt: skip
def test_bad_plant_files_are_refused(ppftool, tmp_path, name, options, status, fragment):
    A2 = np.array([[0.0, 1.0], [-100.0, -0.2]])
    B2, C2, D2 = np.array([[0.0], [100.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    path = tmp_path / name
    if name == "sampled.mat":
        scipy.io.savemat(path, {"A": A2, "B": B2, "C": C2, "D": D2, "Ts": 1e-3})
    elif name == "text.mat":
        scipy.io.savemat(path, {"A": A2, "B": B2, "C": C2, "D": D2, "Ts": "0.001"})
    elif name == "novars.mat":
        scipy.io.savemat(path, {"sys": np.zeros(3)})
    elif name == "shape.mat":
        scipy.io.savemat(path, {"A": A2, "B": B2, "C": np.eye(2), "D": D2})
    elif name == "nan.npz":
        np.savez(path, A=np.where(A2 == -100.0, np.nan, A2), B=B2, C=C2, D=D2)
    elif name == "cplx.npz":
        np.savez(path, A=A2, B=B2 + 1j, C=C2, D=D2)
    elif name == "modes.csv":
        path.write_bytes(b"freq_hz,zeta,residue\n10,0.01,5\n")
    elif name == "zeta.csv":
        path.write_bytes(b"freq_hz,zeta,residue\n10,0.01,5\n20,0,5\n")
    elif name == "percent.csv":
        path.write_bytes(b"freq_hz,zeta,residue\n10,0.01,5\n20,1.5,5\n")
    else:
        path.write_bytes(b"freq_hz,zeta,r\n10,0.01,5\n")
    out = tmp_path / "out.h5"
    result = ppftool("import", "plant", path, *options, "-o", out)
    assert_one_line_error(result, status, fragment.format(path=path))
    assert not out.exists()


def test_importing_a_plant_into_a_file_drops_the_stale_later_stages(ppftool, tmp_path, beam):
    frf = tmp_path / "frf.h5"
    assert ppftool("import", "frf", _frf_csv(tmp_path), "-o", frf).returncode == 0
    np.savez(tmp_path / "p.npz", **dict(zip("ABCD", beam.system)))
    out = tmp_path / "plant.h5"
    assert ppftool("import", "plant", tmp_path / "p.npz", "--into", frf, "-o", out).returncode == 0
    assert read_stage_file(str(out)).stages == ["model"]


def _datasets(group, prefix=""):
    """Every dataset of a group read by read_stage_file, by its path."""
    out = {}
    for key, value in group.items():
        if isinstance(value, dict):
            out |= _datasets(value, f"{prefix}{key}/")
        elif isinstance(value, np.ndarray):
            out[prefix + key] = value
    return out


def test_an_imported_beam_designs_as_the_native_model(ppftool, tmp_path):
    native = tmp_path / "native.h5"
    assert ppftool("model", "--modes", "6", "-o", native).returncode == 0
    model = read_stage_file(str(native)).groups["model"]
    scipy.io.savemat(tmp_path / "beam.mat", {k: model[k] for k in "ABCD"})
    imported = tmp_path / "imported.h5"
    assert ppftool("import", "plant", tmp_path / "beam.mat", "-o", imported).returncode == 0
    designs = []
    for source in (native, imported):
        out = tmp_path / "design.h5"
        result = ppftool("design", source, "--plant", "model", "--target", "33", "-o", out)
        assert result.returncode == 0, result.stderr
        designs.append(_datasets(read_stage_file(str(out)).groups["design"]))
    assert designs[0].keys() == designs[1].keys() and "eigenvalues" in designs[0]
    for key, value in designs[0].items():
        assert np.array_equal(value, designs[1][key], equal_nan=value.dtype.kind in "fc"), key
