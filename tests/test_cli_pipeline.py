"""identify, discretize and run from the command line, chained as a user chains them."""

import json
import shutil
import subprocess

import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from ppftool.stagefile import read_stage_file

ppf = run_cli  # in-process; tests/test_cli.py holds the real pipes


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    """model -> measure -> identify -> design -> discretize, one file per stage, via pipes."""
    folder = tmp_path_factory.mktemp("pipeline")
    frf = folder / "frf.h5"
    beam = ppf("model").stdout
    assert (
        ppf(
            "measure", "-", "--duration", "200", "--nperseg", "65536", "-o", frf, stdin=beam
        ).returncode
        == 0
    )
    ident = ppf("identify", frf, "-o", folder / "id.h5")
    assert ident.returncode == 0, ident.stderr
    design = ppf("design", folder / "id.h5", "--target", "33", "-o", folder / "d.h5")
    assert design.returncode == 0, design.stderr
    z = ppf(
        "discretize",
        folder / "d.h5",
        "--fs",
        "2500",
        "--emit-c",
        folder / "ppf.h",
        "-o",
        folder / "z.h5",
    )
    assert z.returncode == 0, z.stderr
    return folder


def test_identify_json_keys_and_accuracy_against_the_model(pipeline):
    data = json.loads(ppf("show", pipeline / "id.h5", "--json").stdout)
    ident = data["identify"]
    assert set(ident) >= {"poles", "zeros", "gain", "fit_error_db"}
    assert set(ident["poles"][0]) == {"freq_hz", "zeta"}
    assert ident["fit_error_db"] < 0.5
    truth = data["model"]["modes"]
    for pole in ident["poles"]:
        nearest = min(truth, key=lambda m: abs(m["freq_hz"] - pole["freq_hz"]))
        assert pole["freq_hz"] == pytest.approx(nearest["freq_hz"], rel=1e-3)
        assert pole["zeta"] == pytest.approx(nearest["zeta"], rel=0.1)
    text = ppf("show", pipeline / "id.h5").stdout.decode()
    assert "model Hz" in text  # identified modes beside the model's truth


@pytest.mark.parametrize("method", ["rule", "placement", "optimize"])
def test_three_filter_design_with_the_defaults_from_a_pipe(pipeline, tmp_path, method):
    # the command: ... | ppftool identify | ppftool design --target 33 --target 75 ...
    ident = ppf("identify", pipeline / "frf.h5").stdout
    out = tmp_path / "d.h5"
    args = ["--target", "33", "--target", "75", "--target", "133", "--method", method]
    result = ppf("design", *args, "-o", out, stdin=ident)
    assert result.returncode == 0, result.stderr
    d = json.loads(ppf("show", out, "--json").stdout)["design"]
    assert d["method"] == method and d["stable"]
    assert d["gain_margin"] >= 1.5 and d["dc_loop_gain"] < 1
    if method == "optimize":  # it minimises peaks, not one pole's damping: beats the rule by 3 dB
        o = d["objective"]
        assert o["objective_db"] <= o["rule_objective_db"] - 3 and d["gain_margin"] >= 2
    else:
        for target in (33.2, 74.7, 132.8):
            pole = min(
                (p for p in d["closed_loop"] if p["kind"] == "structure"),
                key=lambda p: abs(p["open_loop_freq_hz"] - target),
            )
            assert pole["zeta"] >= 3 * pole["open_loop_zeta"], target
    if method != "placement":  # the rule (and the optimiser's start) stepped the ratio down
        used = json.loads(read_stage_file(str(out)).groups["design"]["parameters"])["ratio"]
        assert len(used) == 1 and 1.1 <= used[0] < 1.45
        note = f"ratio {used[0]:g}, not the default 1.45"
        assert d["notes"][0].startswith(note)
        assert f"design: {note}" in result.stderr.decode()
    text = ppf("show", out).stdout.decode()
    assert "gain fraction" in text and "damping x" in text  # the filter and damping tables


def test_discretize_json_keys_and_table(pipeline):
    data = json.loads(ppf("show", pipeline / "z.h5", "--json").stdout)["discretize"]
    assert set(data) >= {
        "fs",
        "method",
        "closed_loop",
        "stable",
        "max_abs_z",
        "gain_margin",
        "truth",
    }
    row = data["closed_loop"][0]
    assert set(row) >= {"freq_hz", "zeta", "kind", "open_loop_freq_hz", "undersampled"}
    assert data["stable"] and data["max_abs_z"] < 1
    assert any(r["undersampled"] for r in data["truth"]["closed_loop"])  # modes above 1250 Hz
    text = ppf("show", pipeline / "z.h5").stdout.decode()
    assert "s-plane" in text and "z-plane" in text


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_emitted_header_compiles(pipeline, tmp_path):
    source = tmp_path / "use.c"
    source.write_text(
        f'#include "{pipeline / "ppf.h"}"\nint main(void) {{ float x[PPF_N_STATES] = {{0}};\n'
        "  return (int)(PPF_SIGN * ppf_step(x, 1.0f) * 0.0f); }\n"
    )
    result = subprocess.run(
        ["cc", "-Wall", "-Werror", "-o", tmp_path / "use", source], capture_output=True
    )
    assert result.returncode == 0, result.stderr


def test_run_reduces_the_controlled_mode_and_reports_json(pipeline, tmp_path):
    out = tmp_path / "r.h5"
    result = ppf("run", pipeline / "z.h5", "--disturbance", "sine:33.2:0.3", "-o", out)
    assert result.returncode == 0, result.stderr
    assert "reduction" in result.stderr.decode()
    data = json.loads(ppf("show", out, "--json").stdout)["run"]
    keys = {
        "fs",
        "duration",
        "t_on",
        "disturbance",
        "reduction_db",
        "amplitude_before",
        "amplitude_after",
        "rms_before",
        "rms_after",
        "mode_peak_change_db",
        "stable",
        "saturated_fraction",
    }
    assert keys <= set(data)
    assert data["stable"] and data["reduction_db"] > 5
    assert data["rms_before"] is None and data["mode_peak_change_db"] is None
    group = read_stage_file(str(out)).groups["run"]
    assert group["t"].size == group["y"].size == 8 * 2500
    assert np.all(group["u"][group["t"] < 2.0] == 0)  # control off before --t-on
    assert ppf("plot", out, "-o", tmp_path / "r.png").returncode == 0


def test_run_on_the_identified_plant_predicts_the_truth_s_reduction(pipeline, tmp_path):
    reductions = {}
    for plant in ("truth", "identified"):
        out = tmp_path / f"{plant}.h5"
        args = ["--disturbance", "sine:33.2:0.3", "--plant", plant, "-o", out]
        result = ppf("run", pipeline / "z.h5", *args)
        assert result.returncode == 0, result.stderr
        reductions[plant] = json.loads(ppf("show", out, "--json").stdout)["run"]["reduction_db"]
    # one sensor: the reduction at a frequency is |1 / (1 - G K)|, whatever the disturbance path
    assert reductions["identified"] == pytest.approx(reductions["truth"], abs=0.5)
    assert reductions["truth"] > 5


def test_unstable_run_exits_4_and_still_writes(pipeline, tmp_path):
    z = read_stage_file(str(pipeline / "z.h5"))
    z.groups["discretize"]["controller"]["C"] = z.groups["discretize"]["controller"]["C"] * 30
    from ppftool.stagefile import write_stage_file

    hot = tmp_path / "hot.h5"
    write_stage_file(z, str(hot))
    out = tmp_path / "r.h5"
    result = ppf("run", hot, "--disturbance", "sine:33.2:0.3", "--saturation", "none", "-o", out)
    assert result.returncode == 4, result.stderr
    assert json.loads(ppf("show", out, "--json").stdout)["run"]["stable"] is False


def test_a_bad_value_in_a_stage_file_names_the_file_and_item(pipeline, tmp_path):
    z = read_stage_file(str(pipeline / "z.h5"))
    z.groups["discretize"]["sign"] = 3.0
    from ppftool.stagefile import write_stage_file

    bad = tmp_path / "bad.h5"
    write_stage_file(z, str(bad))
    result = ppf("run", bad, "--disturbance", "sine:33.2:0.3", "-o", tmp_path / "r.h5")
    assert_one_line_error(result, 1, f"{bad}: /discretize/sign: must be +1 or -1 (got 3.0)")


@pytest.mark.parametrize(
    "args, status, fragment",
    [
        (["--disturbance", "square:3"], 2, "--disturbance"),
        (["--disturbance", "sine:33:0.3", "--t-on", "9"], 2, "--t-on"),
        (["--disturbance", "sine:33:0.3", "--fs", "3000"], 2, "--fs"),
    ],
)
def test_bad_run_input(pipeline, tmp_path, args, status, fragment):
    out = tmp_path / "r.h5"
    assert_one_line_error(ppf("run", pipeline / "z.h5", *args, "-o", out), status, fragment)
    assert not out.exists()


def test_run_needs_discretize(pipeline):
    result = ppf("run", pipeline / "d.h5", "--disturbance", "sine:33:0.3")
    assert_one_line_error(result, 1, "run needs /discretize (made by 'ppftool discretize')")


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--fs", "90"], "--fs"),
        (["--method", "euler"], "--method"),
        (["--sweep-fs", "1:2"], "--sweep-fs"),
    ],
)
def test_bad_discretize_options(pipeline, args, fragment):
    assert_one_line_error(ppf("discretize", pipeline / "d.h5", *args), 2, fragment)


def test_identify_errors(pipeline):
    assert_one_line_error(
        ppf("identify", pipeline / "frf.h5", "--fmin", "500", "--fmax", "100"), 2, "--fmin"
    )
    assert_one_line_error(
        ppf("identify", pipeline / "frf.h5", "--fmin", "500", "--fmax", "520"), 1, "no resonance"
    )
    beam = ppf("model").stdout
    assert_one_line_error(ppf("identify", "-", stdin=beam), 1, "identify needs /measure")


def test_discretize_carries_the_design_s_compensation_and_both_whole_band_reports(
    pipeline, tmp_path
):
    """A compensated design on the identified plant: discretize reads its Dc, reports the
    sampled loop of both plants over the whole band, and refuses a limit below its lift."""
    d_file, z_file = tmp_path / "d.h5", tmp_path / "z.h5"
    design = ppf("design", pipeline / "id.h5", "--target", "33", "--feedthrough-compensation",
                 "plant", "-o", d_file)  # fmt: skip
    assert design.returncode == 0, design.stderr
    d = json.loads(ppf("show", d_file, "--json").stdout)["design"]
    assert d["feedthrough_compensation_mode"] == "plant" and d["feedthrough_compensation"] != 0
    z = ppf("discretize", d_file, "-o", z_file)
    assert z.returncode == 0, z.stderr
    data = json.loads(ppf("show", z_file, "--json").stdout)["discretize"]
    assert data["feedthrough_compensation"] == d["feedthrough_compensation"]
    group = read_stage_file(z_file).groups["discretize"]
    assert group["feedthrough_compensation"] == d["feedthrough_compensation"]
    for part in (data, data["truth"]):
        assert isinstance(part["max_amplification_db"], float)
        assert isinstance(part["max_amplification_hz"], float)
        rows = part["spillover"]
        assert rows and all(isinstance(r["targeted"], bool) for r in rows)
        assert sum(r["targeted"] for r in rows) == 1
        assert set(rows[0]) == {"freq_hz", "targeted", "zeta_open", "zeta_closed",
                                "peak_change_db", "change_at_mode_db"}  # fmt: skip
    text = ppf("show", z_file).stdout.decode()
    # the design's, the identified plant's and the truth's
    assert text.count("whole band: largest amplification") == 3
    worst = max(data["max_amplification_db"], data["truth"]["max_amplification_db"])
    limit = f"{worst - 0.5:.2f}"
    z_file.unlink()
    refused = ppf("discretize", d_file, "--max-amplification-db", limit, "-o", z_file)
    assert_one_line_error(refused, 1, f"above --max-amplification-db {float(limit):g} dB")
    assert "the sampled loop on the" in refused.stderr.decode() and not z_file.exists()
    allowed = ppf("discretize", d_file, "--max-amplification-db", limit, "--allow-unstable",
                  "-o", z_file)  # fmt: skip
    assert allowed.returncode == 0, allowed.stderr
