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
