"""``run`` tells the truth (issue #15): unstable only by the loop's own eigenvalues, a response past
the numeric bound reported where it stopped, every bad seed, ``file:``, Nyquist and size refused
in one line, and the ADC's clipping counted."""

import json

import numpy as np
import pytest
import scipy.signal
from helpers import SMALL_LOOP, assert_one_line_error, run_cli, run_commands

from ppftool.stagefile import read_stage_file

SINE = "sine:33:0.3"
SHORT = ("--duration", "1", "--t-on", "0.5")  # 2500 steps at 2500 Hz


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    """A four-mode beam's stable loop (z.h5) and one whose gain makes it unstable (zu.h5)."""
    folder = tmp_path_factory.mktemp("hardening")
    run_commands(
        folder,
        *SMALL_LOOP,
        ("design", "m.h5", "--plant", "model", "--target", "33", "--gain", "10",
         "--allow-unstable", "-o", "du.h5"),
        ("discretize", "du.h5", "--fs", "2500", "--allow-unstable", "-o", "zu.h5"),
    )  # fmt: skip
    return folder


def _run(folder, *args):
    return run_cli("run", *args, cwd=folder)


def _shown(folder, name):
    return json.loads(run_cli("show", name, "--json", cwd=folder).stdout)["run"]


def _eigenvalue_radius(folder, name):
    """The largest |z| of the closed loop's eigenvalues /discretize stored (its own solver)."""
    return float(np.abs(read_stage_file(str(folder / name)).groups["discretize"]["truth"]
                        ["eigenvalues"]).max())  # fmt: skip


def test_a_sine_past_the_bound_on_a_stable_loop_is_refused_not_called_unstable(loops):
    assert _eigenvalue_radius(loops, "z.h5") < 1
    result = _run(loops, "z.h5", "--disturbance", "sine:33:1e7", *SHORT, "-o", "big.h5")
    assert_one_line_error(result, 2, "--disturbance: sine:33:1e+07 drives the sensor")
    assert "UNSTABLE" not in result.stderr.decode() and not (loops / "big.h5").exists()
    # the largest amplitude the message offers is the threshold: just below it the run ends
    offered = float(result.stderr.decode().split("AMP_V below ")[1].split(" V")[0])
    fits = _run(loops, "z.h5", "--disturbance", f"sine:33:{0.99 * offered:g}", *SHORT,
                "-o", "fits.h5")  # fmt: skip
    assert fits.returncode == 0, fits.stderr.decode()
    assert not _shown(loops, "fits.h5")["diverged"]
    over = _run(loops, "z.h5", "--disturbance", f"sine:33:{1.01 * offered:g}", *SHORT)
    assert_one_line_error(over, 2, "--disturbance: ")
    # with an ideal ADC the controller's output, |K(e^jwT)| times the sensor, is checked too
    sensor = float(result.stderr.decode().split("sensor to ")[1].split(" V")[0])
    ideal = _run(loops, "z.h5", "--disturbance", "sine:33:1e7", "--adc-bits", "0", *SHORT)
    assert_one_line_error(ideal, 2, "--disturbance: sine:33:1e+07 drives the controller's output")
    c = read_stage_file(str(loops / "z.h5")).groups["discretize"]["controller"]
    _, k = scipy.signal.freqz_zpk(*scipy.signal.ss2zpk(c["A"], c["B"], c["C"], c["D"]),
                                  worN=[2 * np.pi * 33 / 2500])  # fmt: skip
    control = float(ideal.stderr.decode().split("output to ")[1].split(" V")[0])
    assert control == pytest.approx(sensor * abs(k[0]), rel=1e-3)  # 4 digits printed


def test_a_stable_loop_past_the_bound_stops_and_says_where(loops):
    result = _run(loops, "z.h5", "--disturbance", "sine:33:1e7", "--sine-start", "rest",
                  "--adc-bits", "0", *SHORT, "-o", "rest.h5")  # fmt: skip
    err = result.stderr.decode()
    assert result.returncode == 4, err
    assert "UNSTABLE" not in err and "reduction" not in err
    assert "response exceeded 1e+06 V at t = " in err and "linearly stable" in err
    r = read_stage_file(str(loops / "rest.h5")).groups["run"]
    n = int(r["n_steps"])
    assert r["diverged"] and r["stable"] and n < 2500 and r["y"].size == n
    assert r["stopped_at_s"] == pytest.approx(r["t"][-1]) == pytest.approx((n - 1) / 2500)
    # the ideal ADC: y is the sensor, within the bound until the last step (where the sensor or
    # the controller's output, gain times it, passed it)
    assert np.abs(r["y"][:-1]).max() <= 1e6 and ("(the sensor)" in err) == (abs(r["y"][-1]) > 1e6)
    shown = _shown(loops, "rest.h5")
    assert shown["stopped_at_s"] == r["stopped_at_s"] and shown["reduction_db"] is None
    text = run_cli("show", "rest.h5", cwd=loops).stdout.decode()
    assert f"stopped at {r['stopped_at_s']:.5g} s of 1 s" in text and "UNSTABLE" not in text


def test_an_unstable_loop_is_unstable_by_its_eigenvalues_and_reports_no_reduction(loops):
    radius = _eigenvalue_radius(loops, "zu.h5")
    assert radius > 1
    held = _run(loops, "zu.h5", "--disturbance", SINE, *SHORT, "-o", "held.h5")
    err = held.stderr.decode()
    assert held.returncode == 4, err
    assert "UNSTABLE" in err and "limit cycle" in err and "reduction" not in err
    shown = _shown(loops, "held.h5")
    assert shown["spectral_radius"] == pytest.approx(radius, rel=1e-9)
    assert not shown["stable"] and not shown["diverged"] and shown["stopped_at_s"] == 1.0
    assert shown["reduction_db"] is None and shown["sines"][0]["amplitude_after"] is None
    assert shown["amplitude_before"] is not None  # the open loop before switch-on is measured
    free = _run(loops, "zu.h5", "--disturbance", SINE, *SHORT, "--saturation", "none",
                "--adc-bits", "0", "--dac-bits", "0", "-o", "free.h5")  # fmt: skip
    assert free.returncode == 4 and "UNSTABLE" in free.stderr.decode()
    assert "response exceeded" in free.stderr.decode()
    assert _shown(loops, "free.h5")["diverged"]


def test_the_stable_runs_verdict_matches_the_eigenvalues(loops):
    result = _run(loops, "z.h5", "--disturbance", SINE, *SHORT, "-o", "ok.h5")
    assert result.returncode == 0, result.stderr.decode()
    shown = _shown(loops, "ok.h5")
    assert shown["stable"] and not shown["diverged"] and shown["stopped_at_s"] == 1.0
    assert shown["spectral_radius"] == pytest.approx(_eigenvalue_radius(loops, "z.h5"), rel=1e-9)
    assert shown["clipped_fraction"] == 0 and shown["notes"] == []
    assert shown["reduction_db"] > 3


@pytest.mark.parametrize("seed", ["-1", str(2**64)])
def test_a_seed_numpy_cannot_take_whole_is_refused(loops, seed):
    result = _run(loops, "z.h5", "--disturbance", SINE, "--seed", seed, "-o", "s.h5")
    assert_one_line_error(result, 2, "--seed: must be a whole number from 0 to 2**64 - 1")
    assert seed in result.stderr.decode() and not (loops / "s.h5").exists()


def test_the_largest_seed_is_taken():
    from ppftool.run import RunSettings

    RunSettings(seed=2**64 - 1).validate()
    np.random.default_rng(np.random.SeedSequence(2**64 - 1))


def _write(folder, name, content):
    path = folder / name
    if isinstance(content, np.ndarray):
        np.save(path, content)
    elif content is None:
        path.mkdir(exist_ok=True)
    else:
        path.write_text(content)
    return name


@pytest.mark.parametrize(
    "name, content, why",
    [
        ("empty.csv", "", "holds no data"),
        ("empty.npy", np.zeros(0), "got none"),
        ("nan.csv", "0.1\nnan\n0.2\n", "got nan at sample 2"),
        ("inf.npy", np.array([0.0, np.inf]), "got inf at sample 2"),
        ("words.csv", "a\nb\n", "could not convert"),
        ("two.csv", "1,2\n3,4\n", "shape (2, 2)"),
        ("complex.npy", np.ones(3) + 1j, "complex128 values"),
        ("folder", None, "it is a folder"),
        ("missing.csv", "", "no such file"),
    ],
)
def test_every_file_problem_is_one_line_exit_2_naming_the_file(loops, name, content, why):
    if name != "missing.csv":
        _write(loops, name, content)
    result = _run(loops, "z.h5", "--disturbance", f"file:{name}", "-o", "f.h5")
    assert_one_line_error(result, 2, "--disturbance: ")
    assert f"file:{name}" in result.stderr.decode() and why in result.stderr.decode()
    assert not (loops / "f.h5").exists()


def test_a_short_file_is_refused_naming_the_lengths_unless_padded(loops):
    _write(loops, "short.npy", np.array([0.1, -0.1]))
    refused = _run(loops, "z.h5", "--disturbance", "file:short.npy", *SHORT, "-o", "p.h5")
    assert_one_line_error(refused, 2, "file:short.npy holds 2 samples; the run needs 20000")
    assert "--pad" in refused.stderr.decode() and not (loops / "p.h5").exists()
    padded = _run(loops, "z.h5", "--disturbance", "file:short.npy", "--pad", *SHORT, "-o", "p.h5")
    assert padded.returncode == 0, padded.stderr.decode()
    _write(loops, "full.npy", np.concatenate([[0.1, -0.1], np.zeros(20000 - 2)]))
    full = _run(loops, "z.h5", "--disturbance", "file:full.npy", *SHORT, "-o", "q.h5")
    assert full.returncode == 0, full.stderr.decode()
    p, q = (read_stage_file(str(loops / n)).groups["run"] for n in ("p.h5", "q.h5"))
    np.testing.assert_array_equal(p["y"], q["y"])  # --pad is the explicit zeros


@pytest.mark.parametrize(
    "spec, said",
    [
        ("sine:1250:0.1", "not below the loop's Nyquist frequency fs/2 = 1250 Hz"),
        ("sine:1300:0.1", "aliased at 1200 Hz"),
        ("chirp:10:2000:0.1", "2000 Hz is not below the loop's Nyquist frequency"),
        ("random:0.1:1300", "1300 Hz is above the loop's Nyquist frequency fs/2 = 1250 Hz"),
    ],
)
def test_disturbances_above_the_loops_nyquist_are_refused(loops, spec, said):
    result = _run(loops, "z.h5", "--disturbance", spec, "-o", "n.h5")
    assert_one_line_error(result, 2, f"--disturbance: {spec}")
    assert said in result.stderr.decode() and not (loops / "n.h5").exists()


def test_a_random_band_may_end_at_the_loops_nyquist():
    from ppftool.run_disturbances import DisturbanceStream, RandomSignal

    for item in (RandomSignal(0.1), RandomSignal(0.1, 1250.0)):
        DisturbanceStream([item], fs=2500.0, oversample=8, n_samples=100)


def test_clipped_fraction_counts_the_adc_inputs_beyond_its_range(loops):
    # open loop, so the ADC changes nothing downstream: the ideal ADC's y is the sensor
    common = ("z.h5", "--disturbance", "sine:33:60", "--t-on", "never", "--duration", "0.4")
    ideal = _run(loops, *common, "--adc-bits", "0", "-o", "ideal.h5")
    real = _run(loops, *common, "-o", "adc.h5")
    assert ideal.returncode == 0 and real.returncode == 0, real.stderr.decode()
    sensor = read_stage_file(str(loops / "ideal.h5")).groups["run"]["y"]
    step = 20 / 4096 / read_stage_file(str(loops / "m.h5")).groups["model"].get("adc_gain", 3.005)
    codes = np.floor(sensor / step + 0.5)
    beyond = np.count_nonzero((codes > 2047) | (codes < -2048)) / sensor.size
    shown = _shown(loops, "adc.h5")
    assert 0.1 < beyond < 0.9 and shown["clipped_fraction"] == pytest.approx(beyond, abs=1e-12)
    y = read_stage_file(str(loops / "adc.h5")).groups["run"]["y"]
    np.testing.assert_allclose(y, np.clip(codes, -2048, 2047) * step, rtol=0, atol=1e-12)
    warning = [line for line in real.stderr.decode().splitlines() if "ADC's range" in line]
    assert len(warning) == 1 and warning[0].startswith("run: warning: ")
    assert f"{beyond:.2%} of the samples" in warning[0]
    assert shown["notes"] == [warning[0][len("run: warning: ") :]]
    assert _shown(loops, "ideal.h5")["clipped_fraction"] == 0


@pytest.mark.parametrize(
    "args, flag, said",
    [
        (("--duration", "1e12"), "--duration", "the limit is 1e+10"),
        (("--duration", "1e12", "--store", "none"), "--duration", "the limit is 1e+10"),
        (("--oversample", "1000000000"), "--oversample", "the limit is 1e+10"),
    ],
)
def test_runs_past_the_step_limit_are_refused_before_work(loops, args, flag, said):
    result = _run(loops, "z.h5", "--disturbance", SINE, *args, "-o", "l.h5")
    assert_one_line_error(result, 2, f"{flag}: ")
    assert said in result.stderr.decode() and not (loops / "l.h5").exists()


def test_records_the_disk_cannot_hold_are_refused(loops, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda folder: usage(1 << 30, 1 << 30, 1 << 19))
    result = _run(loops, "z.h5", "--disturbance", SINE, "-o", "disk.h5")  # 80000 values
    assert_one_line_error(result, 2, "--duration: the records kept (8e+04 values) need 625 KiB")
    assert "--store none" in result.stderr.decode() and not (loops / "disk.h5").exists()
    kept = _run(loops, "z.h5", "--disturbance", SINE, "--store", "none", "-o", "disk.h5")
    assert kept.returncode == 0, kept.stderr.decode()


def test_memory_limits_name_the_option_and_the_thesis_long_run_is_allowed(monkeypatch):
    from ppftool import limits
    from ppftool.errors import ParameterError
    from ppftool.run import RunSettings, require_resources

    require_resources(RunSettings(duration=600.0), 17500.0)  # 8.4e7 fine points
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 1 << 30)
    with pytest.raises(ParameterError) as info:
        require_resources(RunSettings(oversample=1000), 2500.0)  # a 65536-step stretch: 4 GiB
    assert info.value.parameter == "oversample"
    with pytest.raises(ParameterError) as info:
        require_resources(RunSettings(duration=3600.0), 17500.0, in_memory=True)
    assert info.value.parameter == "duration" and "records kept" in info.value.message
