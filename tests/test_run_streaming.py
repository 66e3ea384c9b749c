"""A run in stretches: the same numbers as one pass, measures from sums, records streamed to a file.

The oracles are the whole-array computations, written here: one :func:`simulate` pass (its
stretch longer than the run), scipy.signal's ``welch`` and ``csd`` and numpy's least squares on
the whole windows, the random disturbance's FFT synthesis over the whole run, and the stage file
an in-memory record makes.
"""

import io
import subprocess
import sys

import numpy as np
import pytest
import scipy.fft
from run_plants import FS, IDEAL, MODE2, ONE_FILTER, beam_plant, ppf_controller
from scipy.signal import csd, welch

from ppftool import run as run_module
from ppftool import run_disturbances
from ppftool.errors import ParameterError, StageFileError
from ppftool.run import RandomSignal, RunSettings, Sine, run_record, simulate
from ppftool.run_disturbances import DisturbanceStream, random_streams
from ppftool.run_metrics import RunMeasures, run_metrics
from ppftool.stagefile import new_stage_file, read_stage_file, with_stage, write_stage_file
from ppftool.stagefile_stream import LAZY_BYTES, LazyDataset, StageWriter, open_stage_file
from ppftool.summary import render_text, run_summary, summarize

RECORD_NAMES = ("t", "y", "u", "d", "t_fine", "y_fine")


@pytest.fixture(scope="module")
def loop():
    plant = beam_plant(modes=6)
    controller, sign = ppf_controller(plant, ONE_FILTER)
    return plant, controller, sign


class Parts:
    """A ``records`` sink that keeps every stretch as it was handed on."""

    def __init__(self):
        self.parts = {}

    def append(self, name, values):
        self.parts.setdefault(name, []).append(np.array(values))

    def whole(self, name):
        return np.concatenate(self.parts[name])


def _simulate(loop, disturbances, chunk, monkeypatch, records=None, progress=None, **settings):
    plant, controller, sign = loop
    monkeypatch.setattr(run_module, "CHUNK_STEPS", chunk)
    return simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=disturbances,
        settings=RunSettings(**settings),
        mode_freq_hz=[8.3, MODE2, 74.7],
        target_hz=[MODE2],
        records=records,
        progress=progress,
    )


def _same_metrics(a, b):
    """Equal to rounding: the measures' sums are grouped by stretch."""
    assert (a.stable, a.diverged, a.saturated_fraction) == (
        b.stable,
        b.diverged,
        b.saturated_fraction,
    )
    for name in ("reduction_db", "amplitude_before", "amplitude_after", "rms_before", "rms_after"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None) and (x is None or x == pytest.approx(y, rel=1e-12)), name
    for name in ("frf_freq_hz", "frf_open", "frf_closed"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        assert x is None or np.allclose(x, y, rtol=1e-12, atol=0), name
    assert len(a.sines) == len(b.sines) and a.notes == b.notes


@pytest.mark.parametrize(
    "disturbances, settings",
    [
        ([Sine(MODE2, 0.3), RandomSignal(0.2)], dict(noise=1e-3, delay=1.5, store_fine=True)),
        ([Sine(MODE2, 0.3)], dict(sine_start="rest", saturation=0.05)),
    ],
)
def test_a_run_in_stretches_gives_the_numbers_of_one_pass(loop, monkeypatch, disturbances,
                                                          settings):  # fmt: skip
    kwargs = dict(duration=4.0, t_on=2.0, oversample=4, seed=5, **settings)
    whole = _simulate(loop, disturbances, 1 << 20, monkeypatch, **kwargs)
    parts = _simulate(loop, disturbances, 777, monkeypatch, **kwargs)  # 13 stretches, uneven
    assert parts.n_steps == whole.n_steps == 10000
    for name in RECORD_NAMES:
        assert np.array_equal(getattr(parts, name), getattr(whole, name)), name
    _same_metrics(parts.metrics, whole.metrics)


def test_a_diverging_run_in_stretches_stops_where_one_pass_stops(loop, monkeypatch):
    plant, controller, sign = loop
    kwargs = dict(duration=4.0, t_on=1.0, **IDEAL)
    unstable = (loop[0], (controller[0], 40 * controller[1], *controller[2:]), sign)
    whole = _simulate(unstable, [Sine(MODE2, 0.3)], 1 << 20, monkeypatch, **kwargs)
    parts = _simulate(unstable, [Sine(MODE2, 0.3)], 500, monkeypatch, **kwargs)
    assert whole.metrics.diverged and 2500 < whole.n_steps < 10000
    assert parts.n_steps == whole.n_steps
    for name in ("t", "y", "u", "d"):
        assert np.array_equal(getattr(parts, name), getattr(whole, name)), name
    _same_metrics(parts.metrics, whole.metrics)


def test_records_handed_on_are_the_kept_samples_of_each_store_mode(loop, monkeypatch):
    dist = [Sine(MODE2, 0.3), RandomSignal(0.2)]
    kwargs = dict(duration=4.0, t_on=2.0, seed=2)
    full = _simulate(loop, dist, 1 << 20, monkeypatch, **kwargs)
    sink, done = Parts(), []
    streamed = _simulate(loop, dist, 1000, monkeypatch, records=sink, decimate=7,
                         progress=lambda *steps: done.append(steps), **kwargs)  # fmt: skip
    assert done == [(k, 10000) for k in range(1000, 10001, 1000)]
    assert streamed.t is None and streamed.y is None  # handed on, not kept
    assert len(sink.parts["y"]) == 10  # one part per stretch
    for name in ("t", "y", "u", "d"):
        assert np.array_equal(sink.whole(name), getattr(full, name)[::7]), name
    _same_metrics(streamed.metrics, full.metrics)
    assert run_record(streamed)["store"] == "decimated" and "y" not in run_record(streamed)
    assert run_summary(run_record(streamed))["store"] == "decimated"
    assert run_summary({**run_record(streamed), "store": None})["store"] == "decimated"  # older
    sink = Parts()
    none = _simulate(loop, dist, 1000, monkeypatch, records=sink, store="none", **kwargs)
    assert sink.parts == {} and none.y is None
    _same_metrics(none.metrics, full.metrics)
    kept = _simulate(loop, dist, 1000, monkeypatch, store="none", **kwargs)
    assert kept.t is None and "t" not in run_record(kept) and run_record(kept)["store"] == "none"


@pytest.mark.parametrize(
    "settings, parameter",
    [
        (dict(store="full", decimate=5), "decimate"),
        (dict(store="none", decimate=5), "decimate"),
        (dict(store="decimated"), "decimate"),
        (dict(store="none", store_fine=True), "store_fine"),
        (dict(store="some"), "store"),
    ],
)
def test_store_modes_refuse_the_options_that_do_not_apply(settings, parameter):
    with pytest.raises(ParameterError) as err:
        RunSettings(**settings).validate()
    assert err.value.parameter == parameter


def test_the_store_mode_defaults_to_what_decimate_says():
    assert RunSettings().store_mode == "full" and RunSettings().kept_every == 1
    assert RunSettings(decimate=10).store_mode == "decimated"
    assert RunSettings(decimate=10).kept_every == 10
    assert RunSettings(store="none").kept_every == 0


def test_measures_from_stretches_equal_welch_csd_and_least_squares_on_the_whole_windows():
    fs, n, t_on = 1000.0, 24000, 14.0  # the window before switch-on is the longer one
    rng = np.random.default_rng(4)
    d = rng.standard_normal(n)
    t = np.arange(n) / fs
    y = np.convolve(d, [0.3, 0.2, -0.1])[:n] + 0.5 * np.sin(2 * np.pi * 37.0 * t + 0.4)
    y[int(t_on * fs) :] *= 0.25
    disturbances = [Sine(37.0, 1.0), RandomSignal(1.0)]
    measures = RunMeasures(fs=fs, t_on=t_on, n_requested=n, disturbances=disturbances,
                           mode_freq_hz=[37.0, 120.0], target_hz=[37.0])  # fmt: skip
    bounds = [0, 5, 4000, 7007, 13999, 14000, 19000, n]  # stretches of any length
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        measures.add(lo, y[lo:hi], d[lo:hi])
    m = measures.finish(n, diverged=False, saturated_fraction=0.0)
    before, after = slice(7000, 14000), slice(19000, 24000)  # the latter halves
    seg = 1024  # a power of two, about four averages in the shorter (5000 samples)
    f, pdd = welch(d[after], fs=fs, nperseg=seg)
    _, pdy = csd(d[after], y[after], fs=fs, nperseg=seg)
    assert np.array_equal(m.frf_freq_hz, f)
    assert np.allclose(m.frf_closed, pdy / pdd, rtol=1e-10, atol=0)
    _, pdd0 = welch(d[before], fs=fs, nperseg=seg)
    _, pdy0 = csd(d[before], y[before], fs=fs, nperseg=seg)
    assert np.allclose(m.frf_open, pdy0 / pdd0, rtol=1e-10, atol=0)
    assert m.rms_before == pytest.approx(np.sqrt(np.mean(y[before] ** 2)), rel=1e-12)
    assert m.rms_after == pytest.approx(np.sqrt(np.mean(y[after] ** 2)), rel=1e-12)
    # the lock-in: least squares over the last whole periods of each window
    span = slice(after.stop - int(round(int(5.0 * 37.0) * fs / 37.0)), after.stop)
    arg = 2 * np.pi * 37.0 * t[span]
    basis = np.column_stack([np.sin(arg), np.cos(arg), np.ones(arg.size)])
    (a, b, _), *_ = np.linalg.lstsq(basis, y[span], rcond=None)
    assert m.sines[0].amplitude_after == pytest.approx(abs(complex(a, b)), rel=1e-10)
    assert m.sines[0].amplitude_after == pytest.approx(0.125, rel=1e-2)
    _, pyy0 = welch(y[before], fs=fs, nperseg=seg)
    _, pyy1 = welch(y[after], fs=fs, nperseg=seg)
    (band,) = m.band_reduction_db
    inside = (f >= band.lo_hz) & (f <= band.hi_hz)
    expected = 10 * np.log10(np.sum(pyy0[inside]) / np.sum(pyy1[inside]))
    assert band.reduction_db == pytest.approx(expected, rel=1e-10)
    # diverged after switch-on: the open-loop FRF alone, on the longer window's own segments
    gone = measures.finish(n, diverged=True, saturated_fraction=0.0)
    f2, pdd2 = welch(d[before], fs=fs, nperseg=2048)
    _, pdy2 = csd(d[before], y[before], fs=fs, nperseg=2048)
    assert gone.frf_closed is None and np.array_equal(gone.frf_freq_hz, f2)
    assert np.allclose(gone.frf_open, pdy2 / pdd2, rtol=1e-10, atol=0)
    whole = run_metrics(t, y, d, fs=fs, t_on=t_on, n_requested=n, diverged=False,
                        saturated_fraction=0.0, disturbances=disturbances,
                        mode_freq_hz=[37.0, 120.0], target_hz=[37.0])  # fmt: skip
    assert whole.rms_after == m.rms_after and np.array_equal(whole.frf_open, m.frf_open)


def _today_noise(seed, n, fine_fs, fmax, rms):
    """The whole run's FFT synthesis, as ``run`` has always drawn it."""
    rng = random_streams(seed, 1)[1]
    length = scipy.fft.next_fast_len(n, real=True)
    kmax = int(np.floor(fmax * length / fine_fs))
    spectrum = np.zeros(length // 2 + 1, dtype=complex)
    spectrum[1 : kmax + 1] = rng.standard_normal(kmax) + 1j * rng.standard_normal(kmax)
    x = scipy.fft.irfft(spectrum, n=length)[:n]
    return x * (rms / np.sqrt(np.mean(x**2)))


def test_a_random_disturbance_up_to_one_block_is_the_whole_runs_fft_synthesis():
    stream = DisturbanceStream([RandomSignal(0.3, 400.0)], fs=FS, oversample=4, n_samples=9000,
                               seed=7)  # fmt: skip
    expected = _today_noise(7, 36001, 4 * FS, 400.0, 0.3)
    pieces = [stream.fine(lo, lo + 5001) for lo in range(0, 36001, 5000)]  # sharing a point
    joined = np.concatenate([p[:-1] for p in pieces[:-1]] + [pieces[-1]])
    assert np.array_equal(joined, expected)


def test_a_longer_random_disturbance_is_cross_faded_blocks_of_the_same_level_and_band(
    monkeypatch,
):
    monkeypatch.setattr(run_disturbances, "RANDOM_BLOCK", 1 << 14)
    monkeypatch.setattr(run_disturbances, "RANDOM_FADE", 1 << 10)
    fine_fs, fmax, n_steps = 4 * FS, 200.0, 40000  # 160001 points: 11 blocks
    kwargs = dict(fs=FS, oversample=4, n_samples=n_steps, seed=3)
    whole = DisturbanceStream([RandomSignal(0.3, fmax)], **kwargs).fine(0, 160001)
    stream = DisturbanceStream([RandomSignal(0.3, fmax)], **kwargs)
    parts = [stream.fine(lo, min(lo + 3000, 160001)) for lo in range(0, 160001, 3000)]
    assert np.array_equal(np.concatenate(parts), whole)  # the same, asked in stretches
    # the first block is the FFT synthesis of its 2**14 points, as a one-block run's
    first = _today_noise(3, 1 << 14, fine_fs, fmax, 0.3)
    assert np.array_equal(whole[: (1 << 14) - (1 << 10)], first[: (1 << 14) - (1 << 10)])
    assert np.sqrt(np.mean(whole**2)) == pytest.approx(0.3, rel=0.03)
    hop = (1 << 14) - (1 << 10)
    for j in range(1, 10):  # the level holds through each fade
        fade = whole[j * hop : j * hop + (1 << 10)]
        assert 0.2 < np.sqrt(np.mean(fade**2)) < 0.4
    f, p = welch(whole, fs=fine_fs, nperseg=4096)
    assert np.sum(p[f > 1.5 * fmax]) < 1e-3 * np.sum(p)  # band-limited but for the fades
    steps = np.abs(np.diff(whole))
    assert steps.max() < 10 * np.median(steps)  # no jump where blocks meet


def test_a_stage_writer_writes_what_write_stage_file_writes(tmp_path):
    source = with_stage(new_stage_file(), "model", {"freq_hz": np.array([8.3, 33.2])})
    record = {"n": 3, "sub": {"x": np.ones(2)}, "note": "done"}
    series = np.arange(10.0)
    path = tmp_path / "streamed.h5"
    with StageWriter(source, "run", str(path), {"k": 1}, ["run"]) as out:
        out.append("y", series[:4])
        out.append("y", series[4:])
        out.finish(record)
    write_stage_file(
        with_stage(source, "run", {**record, "y": series}, {"k": 1}, ["run"]),
        str(tmp_path / "b.h5"),
    )
    a, b = read_stage_file(str(path)), read_stage_file(str(tmp_path / "b.h5"))
    assert a.stages == b.stages == ["model", "run"]
    for key in ("y", "n", "note", "parameters", "command"):
        assert np.array_equal(a.groups["run"][key], b.groups["run"][key]), key
    assert np.array_equal(a.groups["run"]["sub"]["x"], b.groups["run"]["sub"]["x"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.h5", "streamed.h5"]


def test_a_failed_or_unfinished_stream_leaves_the_old_file_and_nothing_else(tmp_path):
    path = tmp_path / "r.h5"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with StageWriter(new_stage_file(), "run", str(path)) as out:
            out.append("y", np.zeros(5))
            assert path.read_bytes() == b"old"  # nothing in place before finish
            raise RuntimeError("interrupted")
    with StageWriter(new_stage_file(), "run", str(path)) as out:
        out.append("y", np.zeros(5))  # never finished
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["r.h5"]
    with pytest.raises(StageFileError, match="is a folder"):
        StageWriter(new_stage_file(), "run", str(tmp_path))
    with pytest.raises(StageFileError, match="does not exist"):
        StageWriter(new_stage_file(), "run", str(tmp_path / "no" / "r.h5"))


def test_a_stage_writer_to_stdout_writes_the_file_at_the_end(monkeypatch, tmp_path):
    out = io.BytesIO()
    monkeypatch.setattr(sys, "stdout", io.TextIOWrapper(out))
    with StageWriter(new_stage_file(), "run", "-") as writer:
        writer.append("y", np.arange(3.0))
        assert out.getvalue() == b""
        writer.finish({"n_steps": 3})
    (tmp_path / "piped.h5").write_bytes(out.getvalue())
    assert read_stage_file(str(tmp_path / "piped.h5")).groups["run"]["y"].tolist() == [0, 1, 2]


def test_a_streamed_run_file_shows_as_the_in_memory_one_and_reads_lazily(loop, tmp_path,
                                                                        monkeypatch):  # fmt: skip
    plant, controller, sign = loop
    dist = [Sine(MODE2, 0.3), RandomSignal(0.2)]
    kwargs = dict(duration=30.0, t_on=10.0, seed=1)  # 75000 samples: 600 kB per record
    memory = _simulate(loop, dist, 4096, monkeypatch, **kwargs)  # its sums grouped alike
    write_stage_file(
        with_stage(new_stage_file(), "run", run_record(memory)), str(tmp_path / "m.h5")
    )
    with StageWriter(new_stage_file(), "run", str(tmp_path / "s.h5")) as out:
        streamed = _simulate(loop, dist, 4096, monkeypatch, records=out, **kwargs)
        out.finish(run_record(streamed))
    eager, lazy = read_stage_file(str(tmp_path / "m.h5")), read_stage_file(str(tmp_path / "s.h5"))
    for name in ("t", "y", "u", "d"):
        assert np.array_equal(lazy.groups["run"][name], eager.groups["run"][name]), name
    assert summarize(lazy) == summarize(eager)
    monkeypatch.setattr("ppftool.stagefile_stream.LAZY_BYTES", 1 << 16)
    lazily = open_stage_file(str(tmp_path / "s.h5"))
    y = lazily.groups["run"]["y"]
    assert isinstance(y, LazyDataset) and y.shape == (75000,)
    assert np.array_equal(y[10:20], eager.groups["run"]["y"][10:20])
    assert np.array_equal(np.asarray(y), eager.groups["run"]["y"])
    assert summarize(lazily) == summarize(eager)
    assert summarize(lazily)["run"]["store"] == "full"
    assert render_text(lazily) == render_text(eager).replace("m.h5", "s.h5")
    assert lazily.sha256 == read_stage_file(str(tmp_path / "s.h5")).sha256
    assert LAZY_BYTES == 1 << 20


def test_a_lazy_read_from_stdin_and_its_errors(monkeypatch, tmp_path):
    path = tmp_path / "a.h5"
    write_stage_file(with_stage(new_stage_file(), "run", {"y": np.zeros(300000)}), str(path))

    class Stdin:
        buffer = io.BytesIO(path.read_bytes())

        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdin", Stdin())
    piped = open_stage_file("-")
    assert isinstance(piped.groups["run"]["y"], LazyDataset) and piped.name == "stdin"
    assert np.asarray(piped.groups["run"]["y"]).sum() == 0.0
    assert piped.sha256 == read_stage_file(str(path)).sha256
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(StageFileError, match="not an HDF5 file"):
        open_stage_file(str(tmp_path / "text.h5"))
    with pytest.raises(StageFileError, match="no such file"):
        open_stage_file(str(tmp_path / "missing.h5"))
    (tmp_path / "cut.h5").write_bytes(path.read_bytes()[:4000])
    with pytest.raises(StageFileError, match="truncated or damaged"):
        open_stage_file(str(tmp_path / "cut.h5"))


def test_importing_the_run_stage_imports_neither_numba_nor_scipy_signal():
    code = (
        "import sys, ppftool.run, ppftool.stagefile_stream, ppftool.summary; "
        "print([m for m in ('numba', 'scipy.signal') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
