"""`ppftool design` from the command line: the stage group, show --json keys, errors."""

import json

import pytest
from helpers import assert_one_line_error, run_cli


@pytest.fixture(scope="module")
def beam_bytes():
    beam = run_cli("model")
    assert beam.returncode == 0, beam.stderr
    return beam.stdout


def test_one_filter_design_on_the_model_multiplies_mode2_damping(ppftool, beam_bytes, tmp_path):
    out = tmp_path / "d.h5"
    result = ppftool("design", "--plant", "model", "--target", "33", "-o", out, stdin=beam_bytes)
    assert result.returncode == 0, result.stderr
    data = json.loads(ppftool("show", out, "--json").stdout)
    assert data["stages"] == ["model", "design"]
    d = data["design"]
    assert set(d) >= {"method", "filters", "closed_loop", "stable", "gain_margin", "dc_loop_gain"}
    assert set(d["filters"][0]) == {"target_hz", "freq_hz", "zeta", "gain", "gain_fraction"}
    assert set(d["closed_loop"][0]) >= {"freq_hz", "zeta", "kind", "open_loop_freq_hz"}
    assert d["stable"] and d["gain_margin"] >= 1.5 and d["dc_loop_gain"] < 1
    mode2 = min(
        (p for p in d["closed_loop"] if p["kind"] == "structure"),
        key=lambda p: abs(p["open_loop_freq_hz"] - 33.2),
    )
    assert mode2["zeta"] >= 8 * 0.0078
    text = ppftool("show", out).stdout.decode()
    assert "design: rule" in text and "damping x" in text
    assert ppftool("plot", out, "-o", tmp_path / "d.png").returncode == 0


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--target", "50"], "--target"),
        (["--target", "33", "--ratio", "-1"], "--ratio"),
        (
            [
                "--target",
                "33",
                "--target",
                "75",
                "--zeta-f",
                "0.1",
                "--zeta-f",
                "0.2",
                "--zeta-f",
                "0.3",
            ],
            "--zeta-f",
        ),
        (["--target", "2000"], "--target"),
        ([], "--target"),
        (["--target", "33", "--method", "guess"], "--method"),
    ],
)
def test_bad_design_options_exit_2(ppftool, beam_bytes, args, fragment):
    result = ppftool("design", "--plant", "model", *args, stdin=beam_bytes)
    assert_one_line_error(result, 2, fragment)


def test_design_without_identify_names_the_missing_stage(ppftool, beam_bytes):
    result = ppftool("design", "--target", "33", stdin=beam_bytes)
    assert_one_line_error(result, 1, "design needs /identify (made by 'ppftool identify')")


def test_low_margin_design_is_refused_unless_allowed(ppftool, beam_bytes, tmp_path):
    args = ["design", "--plant", "model", "--target", "33", "--gain", "8"]
    out = tmp_path / "d.h5"
    refused = ppftool(*args, "-o", out, stdin=beam_bytes)
    # the remedies name flags here, as the same error raised from Python names parameters
    assert_one_line_error(refused, 1, "below --min-gain-margin 1.5")
    assert "lower the gains, or pass --allow-unstable" in refused.stderr.decode()
    assert not out.exists()
    allowed = ppftool(*args, "--allow-unstable", "-o", out, stdin=beam_bytes)
    assert allowed.returncode == 0 and out.exists()


def test_a_three_filter_placement_refusal_names_the_flags(ppftool, beam_bytes):
    args = ["--target", "33", "--target", "75", "--target", "133", "--method", "placement"]
    result = ppftool("design", "--plant", "model", *args, "--zeta-target", "0.1", stdin=beam_bytes)
    assert_one_line_error(
        result, 1, "ask for less damping (--zeta-target), or pass --allow-unstable"
    )


# ---- feedthrough compensation, the whole-band report and its refusals ---------------------------

STEEL_PAIR = [
    "--length", "800mm", "--width", "40mm", "--thickness", "3mm", "--youngs", "200e9",
    "--density", "7850", "--support-stiffness", "20", "--actuator-at", "12cm",
    "--sensor-at", "20cm", "--disturbance-at", "55cm", "--modes", "6",
]  # fmt: skip


@pytest.fixture(scope="module")
def small_beam_bytes():
    beam = run_cli("model", "--modes", "6")
    assert beam.returncode == 0, beam.stderr
    return beam.stdout


def test_show_reports_the_compensation_and_the_whole_band(ppftool, small_beam_bytes, tmp_path):
    from ppftool.model import BeamParameters, build_model

    d_model = float(build_model(BeamParameters(modes=6)).system.D[0, 0])
    out = tmp_path / "d.h5"
    args = ["design", "--plant", "model", "--target", "33", "-o", out]
    result = ppftool(*args, "--feedthrough-compensation", "plant", stdin=small_beam_bytes)
    assert result.returncode == 0, result.stderr
    d = json.loads(ppftool("show", out, "--json").stdout)["design"]
    assert d["feedthrough_compensation"] == d_model and d_model != 0
    assert d["feedthrough_compensation_mode"] == "plant"
    assert d["certified_by"] == "negative-imaginary"
    assert isinstance(d["max_amplification_db"], float) and d["max_amplification_db"] > 0
    assert isinstance(d["max_amplification_hz"], float)
    assert 0 <= d["max_amplification_hz"] <= 1.2 * 298.8
    rows = d["spillover"]
    assert [round(r["freq_hz"], 1) for r in rows] == [8.3, 33.2, 74.7, 132.8, 207.5, 298.8]
    assert [r["targeted"] for r in rows] == [False, True, False, False, False, False]
    for r in rows:
        assert set(r) == {"freq_hz", "targeted", "zeta_open", "zeta_closed", "peak_change_db",
                          "change_at_mode_db"}  # fmt: skip
        assert isinstance(r["targeted"], bool)
        assert all(isinstance(r[k], float) for k in r if k != "targeted")
    assert rows[1]["change_at_mode_db"] < -1 and rows[1]["zeta_closed"] > rows[1]["zeta_open"]
    # PPF lifts the mode below its filter: show names it
    lifted = [r for r in rows if r["peak_change_db"] > 0.5]
    assert [round(r["freq_hz"], 1) for r in lifted] == [8.3]
    text = ppftool("show", out).stdout.decode()
    assert "whole band: largest amplification" in text
    assert "AMPLIFIED: mode 8.3 Hz peak +" in text
    assert f"feedthrough compensation {d_model:g} V/V (plant)" in text
    # none and a value
    for value, dc, mode in (("none", 0.0, "none"), ("-0.05", -0.05, "value")):
        result = ppftool(*args, f"--feedthrough-compensation={value}", stdin=small_beam_bytes)
        assert result.returncode == 0, result.stderr
        d = json.loads(ppftool("show", out, "--json").stdout)["design"]
        assert (d["feedthrough_compensation"], d["feedthrough_compensation_mode"]) == (dc, mode)


@pytest.mark.parametrize("value", ["auto", "nan", "-0.2"])  # -0.2 flips the static gain's sign
def test_bad_feedthrough_compensation_exits_2_naming_the_flag(
    ppftool, small_beam_bytes, tmp_path, value
):
    out = tmp_path / "d.h5"
    args = ["design", "--plant", "model", "--target", "33", "-o", out]
    result = ppftool(*args, f"--feedthrough-compensation={value}", stdin=small_beam_bytes)
    assert_one_line_error(result, 2, "--feedthrough-compensation: ")
    assert not out.exists()


def test_a_non_collocated_pair_is_refused_unless_allowed(ppftool, tmp_path):
    beam = ppftool("model", *STEEL_PAIR)
    assert beam.returncode == 0, beam.stderr
    out = tmp_path / "d.h5"
    refused = ppftool("design", "--plant", "model", "--target", "44.7", "-o", out,
                      stdin=beam.stdout)  # fmt: skip
    assert_one_line_error(refused, 1, "pass --allow-non-ni to design each filter")
    assert "residues of the other sign" in refused.stderr.decode()
    assert "allow_non_ni" not in refused.stderr.decode()
    assert not out.exists()
    allowed = ppftool("design", "--plant", "model", "--target", "270.1", "--allow-non-ni",
                      "-o", out, stdin=beam.stdout)  # fmt: skip
    assert allowed.returncode == 0, allowed.stderr
    d = json.loads(ppftool("show", out, "--json").stdout)["design"]
    assert d["certified_by"] == "eigenvalues" and not d["negative_imaginary"] and d["stable"]


def test_an_amplification_over_the_limit_is_refused_unless_allowed(
    ppftool, small_beam_bytes, tmp_path
):
    out = tmp_path / "d.h5"
    args = ["design", "--plant", "model", "--target", "33"]
    free = ppftool(*args, "-o", out, stdin=small_beam_bytes)
    assert free.returncode == 0, free.stderr
    d = json.loads(ppftool("show", out, "--json").stdout)["design"]
    lift, where = d["max_amplification_db"], d["max_amplification_hz"]
    out.unlink()
    limit = f"{lift - 0.5:.2f}"
    refused = ppftool(*args, "--max-amplification-db", limit, "-o", out, stdin=small_beam_bytes)
    assert_one_line_error(refused, 1, f"above --max-amplification-db {float(limit):g} dB")
    assert f"by {lift:.1f} dB at {where:.4g} Hz" in refused.stderr.decode()
    assert not out.exists()
    kept = ppftool(*args, "--max-amplification-db", limit, "--allow-unstable", "-o", out,
                   stdin=small_beam_bytes)  # fmt: skip
    assert kept.returncode == 0, kept.stderr
    assert out.exists()
