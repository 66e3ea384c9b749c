"""``ppftool run`` on the command line (in-process): it reads the ADC's board gain from /model."""

import numpy as np
import pytest
from helpers import SMALL_LOOP, run_cli, run_commands

from ppftool.stagefile import read_stage_file


def test_the_run_quantizes_on_the_models_adc_gain(tmp_path):
    steps = [
        ("model", "--modes", "4", "--adc-gain", "12", "-o", "m.h5"),
        ("design", "m.h5", "--plant", "model", "--target", "33", "-o", "d.h5"),
        ("discretize", "d.h5", "--fs", "2500", "-o", "z.h5"),
        ("run", "z.h5", "--disturbance", "sine:33.2:0.3", "--duration", "1", "--t-on", "0.5",
         "-o", "r.h5"),
    ]  # fmt: skip
    for args in steps:
        result = run_cli(*args, cwd=tmp_path)
        assert result.returncode == 0, result.stderr.decode()
    y = read_stage_file(str(tmp_path / "r.h5")).groups["run"]["y"]
    step = 20 / 4096 / 12.0  # +-10 V over 12 bits, behind a board gain of 12
    codes = y / step
    assert np.allclose(codes, np.round(codes), atol=1e-6)
    assert np.unique(np.round(codes)).size > 20
    thesis = 20 / 4096 / 3.005  # not on the default board's grid
    assert not np.allclose(y / thesis, np.round(y / thesis), atol=1e-6)


def test_a_switch_on_after_the_end_suggests_never_in_each_spelling():
    from ppftool.cli import flag_for
    from ppftool.errors import ParameterError
    from ppftool.run import RunSettings

    with pytest.raises(ParameterError) as info:
        RunSettings(duration=1.0, t_on=2.0).validate()
    assert info.value.message.endswith("give t_on=None to run with the controller off")
    assert info.value.worded_message(flag_for).endswith("give --t-on never to run with the "
                                                         "controller off")  # fmt: skip


def test_a_random_run_reports_band_reductions_the_compensation_and_a_short_window(tmp_path):
    import json

    steps = [
        ("model", "--modes", "4", "-o", "m.h5"),
        ("design", "m.h5", "--plant", "model", "--target", "33", "-o", "d.h5"),
        ("discretize", "d.h5", "--fs", "2500", "-o", "z.h5"),
    ]
    for args in steps:
        result = run_cli(*args, cwd=tmp_path)
        assert result.returncode == 0, result.stderr.decode()
    run = run_cli("run", "z.h5", "--disturbance", "random:0.3:200", "--duration", "4",
                  "--t-on", "1", "-o", "r.h5", cwd=tmp_path)  # fmt: skip
    assert run.returncode == 0, run.stderr.decode()
    warnings = [w for w in run.stderr.decode().splitlines() if w.startswith("run: warning: ")]
    assert len(warnings) == 1 and "use --t-on 5 and --duration 10 or longer" in warnings[0]
    assert "Hz mode: power in" in run.stderr.decode()
    shown = json.loads(run_cli("show", "r.h5", "--json", cwd=tmp_path).stdout)
    r, z = shown["run"], read_stage_file(str(tmp_path / "z.h5")).groups["discretize"]
    assert r["feedthrough_compensation"] == float(z.get("feedthrough_compensation", 0.0))
    assert r["sine_start"] == "steady" and r["notes"] == [warnings[0][len("run: warning: ") :]]
    (band,) = r["band_reduction_db"]
    assert band["freq_hz"] == pytest.approx(33.2, abs=0.5)
    assert r["reduction_db"] == band["reduction_db"]
    text = run_cli("show", "r.h5", cwd=tmp_path).stdout.decode()
    assert "note: " in text and "Hz mode: power in" in text
    rest = run_cli("run", "z.h5", "--disturbance", "sine:33.2:0.3", "--duration", "1",
                   "--t-on", "0.5", "--sine-start", "rest", "-o", "s.h5", cwd=tmp_path)  # fmt: skip
    assert rest.returncode == 0, rest.stderr.decode()
    assert read_stage_file(str(tmp_path / "s.h5")).groups["run"]["sine_start"] == "rest"
    bad = run_cli("run", "z.h5", "--disturbance", "sine:33.2:0.3", "--sine-start", "warm",
                  cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and "--sine-start" in bad.stderr.decode()


@pytest.fixture(scope="module")
def loop_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("store")
    run_commands(folder, *SMALL_LOOP)
    return folder


def _run(folder, *options):
    return run_cli("run", "z.h5", "--disturbance", "sine:33.2:0.3", "--duration", "3",
                   "--t-on", "1", *options, cwd=folder)  # fmt: skip


def test_store_modes_keep_the_measures_and_the_samples_they_name(loop_file):
    for name, options in (
        ("full.h5", ()),
        ("dec.h5", ("--decimate", "10")),
        ("none.h5", ("--store", "none")),
    ):
        result = _run(loop_file, *options, "-o", name)
        assert result.returncode == 0, result.stderr.decode()
    full, dec, none = (
        read_stage_file(str(loop_file / n)).groups["run"] for n in ("full.h5", "dec.h5", "none.h5")
    )
    assert (full["store"], dec["store"], none["store"]) == ("full", "decimated", "none")
    assert full["y"].size == 7500 and "t" not in none
    np.testing.assert_array_equal(dec["y"], full["y"][::10])
    np.testing.assert_array_equal(dec["t"], full["t"][::10])
    # the measures come from every sample whatever is stored
    for r in (dec, none):
        assert r["sines"]["reduction_db"][0] == full["sines"]["reduction_db"][0]
    # a short run's records are one chunk of their own size, not a padded streaming chunk
    assert (loop_file / "full.h5").stat().st_size < 4 * 8 * 7500 + 600_000


def test_a_run_with_no_records_is_refused_by_plot_and_export_in_one_line(loop_file):
    assert _run(loop_file, "--store", "none", "-o", "bare.h5").returncode == 0
    for args in (("plot", "bare.h5", "-o", "bare.png"), ("export", "bare.h5", "--what", "run",
                                                         "-o", "bare.csv")):  # fmt: skip
        result = run_cli(*args, cwd=loop_file)
        assert result.returncode == 1
        err = result.stderr.decode()
        assert err.startswith("Error: bare.h5: /run holds no time records")
        assert "--store none" in err
        assert err.count("\n") == 1
        assert not (loop_file / args[-1]).exists()


def test_store_options_that_contradict_are_refused_before_anything_is_written(loop_file):
    for options, message in (
        (("--store", "bogus"), "Error: --store: must be one of full, decimated, none"),
        (("--store", "none", "--store-fine"), "Error: --store-fine: "),
        (("--store", "full", "--decimate", "5"), "Error: --decimate: "),
    ):
        result = _run(loop_file, *options, "-o", "never.h5")
        assert result.returncode == 2 and result.stderr.decode().startswith(message), (
            result.stderr.decode()
        )
        assert not (loop_file / "never.h5").exists()
