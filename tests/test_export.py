"""``ppftool export``: every ``--what`` in every format it has, read back by an independent
library (numpy.loadtxt, scipy.io.loadmat, pyuff) and by ``ppftool import``, against the stage
file's own datasets."""

import io

import numpy as np
import pytest
import pyuff
import scipy.io
from helpers import assert_one_line_error, run_cli

from ppftool.exchange.export import export_bytes
from ppftool.numerics.system import System
from ppftool.stagefile import new_stage_file, read_stage_file, with_stage, write_stage_file


@pytest.fixture(scope="session")
def pipeline(tmp_path_factory):
    """A small beam through every stage: ``files["run"]`` holds every group; ``files["bare"]``
    is a ``/measure`` without time records; ``files["emit_mat"]`` what ``discretize --emit-mat``
    wrote."""
    folder = tmp_path_factory.mktemp("export")
    files = {k: folder / f"{k}.h5" for k in ("model", "measure", "bare", "design", "run")}
    files["emit_mat"] = folder / "z.mat"
    steps = [
        ("model", "--modes", 6, "-o", files["model"]),
        ("measure", files["model"], "--duration", 20, "--nperseg", 4096, "--save-time", "--quiet"),
        ("identify", "-"),
        ("design", "-", "--target", 33, "-o", files["design"]),
        ("discretize", files["design"], "--emit-mat", files["emit_mat"]),
        ("run", "-", "--disturbance", "sine:33.2:0.3", "--duration", 1, "--t-on", 0.5),
    ]
    data = None
    for step in steps:
        result = run_cli(*step, stdin=data)
        assert result.returncode == 0, result.stderr
        data = result.stdout
        if step[0] == "measure":
            files["measure"].write_bytes(data)
    files["run"].write_bytes(data)
    bare = run_cli("measure", files["model"], "--duration", 20, "--nperseg", 4096, "--quiet")
    files["bare"].write_bytes(bare.stdout)
    return files


def groups(path):
    return read_stage_file(str(path)).groups


def export(ppftool, source, what, out, *options):
    result = ppftool("export", source, "--what", what, "-o", out, *options)
    assert result.returncode == 0, result.stderr
    return out


def read_csv(path) -> tuple[dict, list]:
    """The columns by header name (numpy.loadtxt) and the comment lines."""
    lines = path.read_text().splitlines()
    comments = [line[2:] for line in lines if line.startswith("#")]
    body = [line for line in lines if not line.startswith("#")]
    data = np.loadtxt(io.StringIO("\n".join(body[1:])), delimiter=",", ndmin=2)
    return dict(zip(body[0].split(","), data.T)), comments


def loadmat(path) -> dict:
    return {
        k: v for k, v in scipy.io.loadmat(path, squeeze_me=True).items() if not k.startswith("__")
    }


def read_uff(path) -> list:
    sets = pyuff.UFF(str(path)).read_sets()
    return [sets] if isinstance(sets, dict) else sets


# --------------------------------------------------------------------------------------------
# frf and records: /measure


def test_frf_csv_holds_the_measured_frf_exactly(ppftool, pipeline, tmp_path):
    m = groups(pipeline["measure"])["measure"]
    columns, comments = read_csv(export(ppftool, pipeline["measure"], "frf", tmp_path / "f.csv"))
    assert list(columns) == ["freq_hz", "H_re", "H_im", "coherence"]
    assert np.array_equal(columns["freq_hz"], m["freq_hz"])
    assert np.array_equal(columns["H_re"] + 1j * columns["H_im"], m["H"])
    assert np.array_equal(columns["coherence"], m["coherence"])
    assert "nperseg = 4096" in comments and "estimator = H1" in comments


def test_frf_mat_holds_the_frf_and_the_analyzer_settings(ppftool, pipeline, tmp_path):
    m = groups(pipeline["measure"])["measure"]
    v = loadmat(export(ppftool, pipeline["measure"], "frf", tmp_path / "f.mat"))
    assert np.array_equal(v["f"], m["freq_hz"])
    assert np.array_equal(v["H"], m["H"]) and v["H"].dtype == complex
    assert np.array_equal(v["coh"], m["coherence"])
    assert (float(v["fs"]), int(v["nperseg"]), int(v["noverlap"])) == (2500.0, 4096, 2048)
    assert (str(v["window"]), str(v["estimator"])) == ("hann", "H1")
    assert int(v["n_averages"]) == m["n_averages"]


def test_frf_uff_is_an_frf_and_a_coherence_record(ppftool, pipeline, tmp_path):
    m = groups(pipeline["measure"])["measure"]
    frf, coherence = read_uff(export(ppftool, pipeline["measure"], "frf", tmp_path / "f.uff"))
    assert (frf["func_type"], coherence["func_type"]) == (4, 6)
    for record, values in ((frf, m["H"]), (coherence, m["coherence"])):
        assert np.array_equal(record["x"], m["freq_hz"])  # binary records: exact
        assert np.array_equal(record["data"], values)
    assert (frf["rsp_node"], frf["ref_node"]) == (coherence["rsp_node"], coherence["ref_node"])


def test_ascii_uff_keeps_the_digits_the_format_has(ppftool, pipeline, tmp_path):
    m = groups(pipeline["measure"])["measure"]
    out = export(ppftool, pipeline["measure"], "frf", tmp_path / "f.unv", "--ascii")
    assert b"\x00" not in out.read_bytes()
    frf, _ = read_uff(out)
    np.testing.assert_allclose(frf["data"], m["H"], rtol=1e-10)
    np.testing.assert_allclose(frf["x"], m["freq_hz"], rtol=1e-5)  # the format's 6 digits


def test_records_in_every_format_are_the_saved_time_records(ppftool, pipeline, tmp_path):
    m = groups(pipeline["measure"])["measure"]
    x, y, fs = m["time"]["x"], m["time"]["y"], m["fs"]
    t = np.arange(x.size) / fs
    columns, comments = read_csv(
        export(ppftool, pipeline["measure"], "records", tmp_path / "r.csv")
    )
    assert list(columns) == ["t", "x", "y"] and f"fs = {fs!r}" in comments
    assert all(np.array_equal(columns[k], v) for k, v in (("t", t), ("x", x), ("y", y)))
    v = loadmat(export(ppftool, pipeline["measure"], "records", tmp_path / "r.mat"))
    assert np.array_equal(v["x"], x) and np.array_equal(v["y"], y) and float(v["fs"]) == fs
    sets = read_uff(export(ppftool, pipeline["measure"], "records", tmp_path / "r.uff"))
    assert [s["func_type"] for s in sets] == [1, 1]
    assert np.array_equal(sets[0]["data"], x) and np.array_equal(sets[1]["data"], y)
    assert np.array_equal(sets[0]["x"], t)


def test_records_without_time_records_say_how_to_get_them(ppftool, pipeline, tmp_path):
    out = tmp_path / "r.csv"
    result = ppftool("export", pipeline["bare"], "--what", "records", "-o", out)
    assert_one_line_error(result, 1, "/measure/time")
    assert "measure --save-time" in result.stderr.decode() and not out.exists()


# --------------------------------------------------------------------------------------------
# plants: /model and /identify


def test_model_mat_holds_the_state_space_and_its_poles(ppftool, pipeline, tmp_path):
    m = groups(pipeline["model"])["model"]
    v = loadmat(export(ppftool, pipeline["model"], "model", tmp_path / "m.mat"))
    for key in ("A", "B", "C", "D"):
        assert np.array_equal(np.atleast_2d(v[key]), m[key]), key
    assert np.array_equal(v["zeros"], m["zeros"]) and np.array_equal(v["dc_gain"], m["dc_gain"])
    # the poles against the modal table: w_n = 2 pi f_n, Re p = -zeta w_n
    w = 2 * np.pi * m["freq_hz"]
    np.testing.assert_allclose(v["poles"].imag, w * np.sqrt(1 - m["zeta"] ** 2), rtol=1e-12)
    np.testing.assert_allclose(v["poles"].real, -m["zeta"] * w, rtol=1e-9)
    assert list(v["input_names"]) == ["control_volts", "disturbance_volts"]


def modal_frf(columns, feedthrough, freq_hz, residue="residue"):
    """The modal table's FRF, as its header comment defines it."""
    s = 2j * np.pi * freq_hz[:, None]
    w = 2 * np.pi * columns["freq_hz"]
    terms = columns[residue] / (s**2 + 2 * columns["zeta"] * w * s + w**2)
    return feedthrough + terms.sum(axis=1)


def test_model_csv_is_a_modal_table_with_the_state_space_frf(ppftool, pipeline, tmp_path):
    m = groups(pipeline["model"])["model"]
    columns, comments = read_csv(export(ppftool, pipeline["model"], "model", tmp_path / "m.csv"))
    assert list(columns) == ["freq_hz", "zeta", "residue", "residue_disturbance"]
    np.testing.assert_allclose(columns["freq_hz"], m["freq_hz"], rtol=1e-13)
    (line,) = [c for c in comments if c.startswith("feedthrough = ")]
    feedthrough = [float(d) for d in line.split("=")[1].split(",")]
    assert feedthrough == m["D"][0].tolist()
    f = np.geomspace(1.0, 1000.0, 400)
    A, B, C = m["A"], m["B"], m["C"]
    for k, residue in enumerate(("residue", "residue_disturbance")):
        state_space = np.array(
            [(C @ np.linalg.solve(2j * np.pi * fk * np.eye(len(A)) - A, B[:, k]))[0] for fk in f]
        )
        expected = state_space + m["D"][0, k]
        got = modal_frf(columns, feedthrough[k], f, residue)
        np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-12 * abs(expected).max())


def test_identified_mat_holds_the_fit(ppftool, pipeline, tmp_path):
    g = groups(pipeline["run"])
    i = g["identify"]
    v = loadmat(export(ppftool, pipeline["run"], "identified", tmp_path / "i.mat"))
    assert np.array_equal(np.atleast_2d(v["A"]), i["A"])
    assert np.array_equal(v["poles"], i["poles"]) and np.array_equal(v["zeros"], i["zeros"])
    assert np.array_equal(v["H_fit"], i["H_fit"]) and np.array_equal(
        v["f"], g["measure"]["freq_hz"]
    )
    assert np.array_equal(v["freq_hz"], i["modes"]["freq_hz"])
    assert (float(v["gain"]), float(v["fmin"]), float(v["fmax"])) == (
        i["gain"],
        i["fmin"],
        i["fmax"],
    )


def test_identified_csv_holds_each_modes_rate_term_and_imports_to_the_same_frf(
    ppftool, pipeline, tmp_path
):
    # identify fits b0 + b1 s over each mode: the table carries b1 as residue_rate
    i = groups(pipeline["run"])["identify"]
    out = export(ppftool, pipeline["run"], "identified", tmp_path / "i.csv")
    columns, comments = read_csv(out)
    assert list(columns) == ["freq_hz", "zeta", "residue", "residue_rate"]
    back = tmp_path / "back.h5"
    assert ppftool("import", "plant", out, "-o", back).returncode == 0
    m = groups(back)["model"]
    f = np.geomspace(1.0, 1000.0, 300)
    expected = System(i["A"], i["B"], i["C"], i["D"]).frequency_response(f)[:, 0, 0]
    got = System(m["A"], m["B"], m["C"], m["D"]).frequency_response(f)[:, 0, 0]
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-12 * abs(expected).max())
    # the closed form of the table's header, independently of the import
    s = 2j * np.pi * f[:, None]
    w = 2 * np.pi * columns["freq_hz"]
    terms = (columns["residue"] + columns["residue_rate"] * s) / (
        s**2 + 2 * columns["zeta"] * w * s + w**2
    )
    np.testing.assert_allclose(terms.sum(axis=1) + i["D"][0, 0], expected, rtol=1e-11)


def test_a_plant_with_a_real_pole_has_no_modal_table(ppftool, tmp_path):
    w = 2 * np.pi * 20.0
    A = np.array([[0.0, 1.0, 0.0], [-(w**2), -0.04 * w, 0.0], [0.0, 0.0, -50.0]])
    record = {
        "A": A,
        "B": np.array([[0.0], [w**2], [50.0]]),
        "C": np.array([[1.0, 0.0, 1.0]]),
        "D": np.zeros((1, 1)),
    }
    source = tmp_path / "plant.h5"
    write_stage_file(with_stage(new_stage_file(), "model", record), str(source))
    result = ppftool("export", source, "--what", "model", "-o", tmp_path / "m.csv")
    assert_one_line_error(result, 1, "real poles (-50 rad/s)")
    assert not (tmp_path / "m.csv").exists()


def test_a_hand_built_model_exports_its_matrices_and_poles(ppftool, tmp_path):
    # A, B, C, D alone (no mode table, zeros or gains): what the group has, nothing invented
    w = 2 * np.pi * np.array([20.0, 55.0])
    A = np.zeros((4, 4))
    A[[0, 2], [1, 3]] = 1.0
    A[[1, 3], [0, 2]] = -(w**2)
    A[[1, 3], [1, 3]] = -0.04 * w
    record = {"A": A, "B": np.array([[0.0], [1.0], [0.0], [2.0]]), "C": np.ones((1, 4))}
    record["D"] = np.zeros((1, 1))
    source = tmp_path / "plant.h5"
    write_stage_file(with_stage(new_stage_file(), "model", record), str(source))
    v = loadmat(export(ppftool, source, "model", tmp_path / "m.mat"))
    assert sorted(v) == ["A", "B", "C", "D", "adc_gain", "poles"]
    expected = np.linalg.eigvals(A)
    expected = expected[expected.imag > 0]
    assert np.allclose(np.sort_complex(v["poles"]), np.sort_complex(expected), rtol=1e-12)
    del record["D"]
    write_stage_file(with_stage(new_stage_file(), "model", record), str(source))
    result = ppftool("export", source, "--what", "model", "-o", tmp_path / "n.mat")
    assert_one_line_error(result, 1, "export --what model needs /model/D, which")
    assert not (tmp_path / "n.mat").exists()


def test_an_frf_export_names_the_dataset_the_group_lacks(ppftool, tmp_path):
    source = tmp_path / "m.h5"
    record = {"freq_hz": np.arange(1.0, 9.0), "coherence": np.ones(8)}
    write_stage_file(with_stage(new_stage_file(), "measure", record), str(source))
    result = ppftool("export", source, "--what", "frf", "-o", tmp_path / "f.csv")
    assert_one_line_error(result, 1, "export --what frf needs /measure/H, which")
    assert not (tmp_path / "f.csv").exists()


# --------------------------------------------------------------------------------------------
# controller and run


def test_controller_mat_is_what_discretize_emits(ppftool, pipeline, tmp_path):
    ours = loadmat(export(ppftool, pipeline["run"], "controller", tmp_path / "c.mat"))
    emitted = loadmat(pipeline["emit_mat"])
    assert sorted(ours) == sorted(emitted)
    for key, value in emitted.items():
        assert np.array_equal(ours[key], value), key


def test_controller_csv_is_the_filter_table(ppftool, pipeline, tmp_path):
    z = groups(pipeline["run"])["discretize"]
    columns, comments = read_csv(export(ppftool, pipeline["run"], "controller", tmp_path / "c.csv"))
    assert list(columns) == ["target_hz", "freq_hz", "zeta", "gain"]
    assert all(np.array_equal(columns[k], z["filters"][k]) for k in columns)
    assert {"fs = 2500.0", f"sign = {z['sign']}", "feedthrough_compensation = 0.0"} <= set(comments)


def test_run_in_every_format_is_the_time_history(ppftool, pipeline, tmp_path):
    r = groups(pipeline["run"])["run"]
    columns, _ = read_csv(export(ppftool, pipeline["run"], "run", tmp_path / "r.csv"))
    assert list(columns) == ["t", "d", "y", "u"]
    assert all(np.array_equal(columns[k], r[k]) for k in columns)
    v = loadmat(export(ppftool, pipeline["run"], "run", tmp_path / "r.mat"))
    assert all(np.array_equal(v[k], r[k]) for k in columns) and float(v["fs"]) == r["fs"]
    sets = read_uff(export(ppftool, pipeline["run"], "run", tmp_path / "r.uff"))
    assert [s["func_type"] for s in sets] == [1, 1, 1]
    assert all(np.array_equal(s["data"], r[k]) for s, k in zip(sets, "dyu"))
    assert all(np.array_equal(s["x"], r["t"]) for s in sets)
    assert len({s["rsp_node"] for s in sets}) == 3


def test_csv_goes_to_stdout(ppftool, pipeline):
    # --format is read as import's is, in any case
    result = ppftool("export", pipeline["run"], "--what", "controller", "--format", "CSV")
    assert result.returncode == 0, result.stderr
    assert "target_hz,freq_hz,zeta,gain" in result.stdout.decode().splitlines()
    assert export_bytes(read_stage_file(str(pipeline["run"])), "controller", "Csv") == result.stdout


# --------------------------------------------------------------------------------------------
# refusals


@pytest.mark.parametrize(
    ("what", "options", "status", "fragment"),
    [
        ("model", ("-o", "m.uff"), 2, "--format: --what model is written as csv or mat, not uff"),
        ("controller", ("--format", "uff", "-o", "c"), 2, "--what controller is written as csv"),
        ("frf", ("-o", "f.txt"), 2, "--format: cannot tell the format from the output 'f.txt'"),
        ("frf", ("--format", "xls", "-o", "f"), 2, "--format: must be one of csv, mat, uff"),
        ("bode", ("-o", "f.csv"), 2, "--what: must be one of frf, records, model"),
        ("frf", ("--ascii", "-o", "f.csv"), 2, "--ascii: applies to UFF output only"),
        ("run", ("-o", "r.csv"), 1, "export --what run needs /run (made by 'ppftool run')"),
    ],
)
def test_refusals_are_one_line_and_write_nothing(
    ppftool, pipeline, tmp_path, what, options, status, fragment
):
    result = ppftool("export", pipeline["model"], "--what", what, *options, cwd=tmp_path)
    assert_one_line_error(result, status, fragment)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# export, then import: the same datasets


def round_trip(ppftool, source, what, out, command, *options) -> dict:
    """Export ``what`` of ``source`` to ``out``, import it back with ``ppftool import
    command``: the group written."""
    export(ppftool, source, what, out)
    back = out.parent / "back.h5"
    result = ppftool("import", command, out, *options, "-o", back)
    assert result.returncode == 0, result.stderr
    return next(iter(groups(back).values()))


@pytest.mark.parametrize("suffix", [".csv", ".mat", ".uff"])
def test_an_exported_frf_imports_to_the_same_measure(ppftool, pipeline, tmp_path, suffix):
    m = groups(pipeline["measure"])["measure"]
    back = round_trip(ppftool, pipeline["measure"], "frf", tmp_path / f"frf{suffix}", "frf")
    for key in ("freq_hz", "H", "coherence"):
        assert np.array_equal(back[key], m[key]), key
    assert (back["estimator"], back["n_averages"]) == (m["estimator"], m["n_averages"])


@pytest.mark.parametrize("suffix", [".csv", ".mat", ".uff"])
def test_exported_records_import_to_the_same_records_and_frf(ppftool, pipeline, tmp_path, suffix):
    m = groups(pipeline["measure"])["measure"]
    out = tmp_path / f"records{suffix}"
    options = ("--fs", m["fs"], "--nperseg", m["nperseg"])
    back = round_trip(ppftool, pipeline["measure"], "records", out, "records", *options)
    for key in ("x", "y"):
        assert np.array_equal(back["time"][key], m["time"][key]), key
    for key in ("freq_hz", "H", "coherence"):
        assert np.array_equal(back[key], m[key]), key


def test_an_exported_model_imports_to_the_same_state_space(ppftool, pipeline, tmp_path):
    m = groups(pipeline["model"])["model"]
    back = round_trip(ppftool, pipeline["model"], "model", tmp_path / "model.mat", "plant")
    for key in ("A", "B", "C", "D"):
        assert np.array_equal(back[key], m[key]), key


def test_an_exported_modal_table_imports_to_the_same_frf(ppftool, pipeline, tmp_path):
    m = groups(pipeline["model"])["model"]
    back = round_trip(ppftool, pipeline["model"], "model", tmp_path / "model.csv", "plant")
    f = np.geomspace(1.0, 1000.0, 400)
    for system in (m, back):
        assert system["B"].shape[1] == 2
    H = [
        np.array([(g["C"] @ np.linalg.solve(2j * np.pi * fk * np.eye(len(g["A"])) - g["A"],
                                            g["B"]) + g["D"])[0] for fk in f])
        for g in (m, back)
    ]  # fmt: skip
    np.testing.assert_allclose(H[1], H[0], rtol=1e-12, atol=1e-12 * abs(H[0]).max())


@pytest.mark.parametrize("suffix", [".csv", ".mat", ".uff"])
def test_an_frf_imported_without_coherence_exports_without_one(ppftool, tmp_path, suffix):
    f = np.linspace(1.0, 100.0, 50)
    H = 1.0 / (1.0 - (f / 40.0) ** 2 + 0.02j * f / 40.0)
    source = tmp_path / "analyzer.csv"
    np.savetxt(source, np.column_stack([f, H.real, H.imag]), fmt="%.17g", delimiter=",",
               header="freq_hz,H_re,H_im", comments="")  # fmt: skip
    imported = ppftool(
        "import", "frf", source, "--estimator", "H2", "--averages", "40", "-o", tmp_path / "a.h5"
    )
    assert imported.returncode == 0, imported.stderr
    back = round_trip(ppftool, tmp_path / "a.h5", "frf", tmp_path / f"frf{suffix}", "frf")
    assert back["coherence_given"] is False
    assert np.array_equal(back["freq_hz"], f) and np.array_equal(back["H"], H)
    assert (back["estimator"], back["n_averages"]) == ("H2", 40)  # the file's, in every format


def test_a_folder_as_the_output_is_refused(ppftool, pipeline, tmp_path):
    result = ppftool(
        "export", pipeline["measure"], "--what", "frf", "--format", "csv", "-o", tmp_path
    )
    assert_one_line_error(result, 1, f"Error: {tmp_path}: is a folder, expected a file")
    assert list(tmp_path.iterdir()) == []
