"""ppftool.plotting.run: the run's time, spectrum and FRF figures from small runs, each number
they draw against the run's own record or an independent computation; and chapter 6's sine
tests (ppftool.chapters.figures.sine_tests) with two traces both readable."""

import json

import numpy as np
import pytest
from helpers import SMALL_LOOP, run_commands

from ppftool.chapters import figures as chapter_figures
from ppftool.errors import StageFileError
from ppftool.plotting import PlotOptions, Source
from ppftool.plotting import run as run_plots
from ppftool.plotting.common import figure_bytes
from ppftool.stagefile import read_stage_file

RUN = ("run", "z.h5", "-q", "--duration", "2", "--t-on", "0.8")
RUNS = {
    "sine.h5": ("--disturbance", "sine:33:0.3"),
    "rule.h5": ("--disturbance", "sine:33:0.3", "--saturation", "0.05"),
    "random.h5": ("--disturbance", "random:0.3", "--duration", "4", "--t-on", "2", "--seed", "3"),
    "decimated.h5": ("--disturbance", "sine:33:0.3", "--decimate", "4"),
    "none.h5": ("--disturbance", "sine:33:0.3", "--store", "none"),
    "never.h5": ("--disturbance", "sine:33:0.3", "--t-on", "never"),
}
"""The runs of SMALL_LOOP's loop (33 Hz target, 2500 Hz), by file name: a sine; the same with a
saturation limit the control reaches; a random run; decimated records; no records; never on."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plot_run")
    run_commands(folder, *SMALL_LOOP, *((*RUN, *args, "-o", name) for name, args in RUNS.items()))
    return {name: read_stage_file(str(folder / name)) for name in RUNS}


def sources(runs, *names):
    return [Source(name, runs[name]) for name in names]


def labelled(ax):
    return [line for line in ax.get_lines() if not line.get_label().startswith("_")]


def axes_titled(fig, start):
    return next(ax for ax in fig.axes if ax.get_title().startswith(start))


# --------------------------------------------------------------------------------------------
# the envelope and the measured windows


def test_envelope_is_each_blocks_extremes_and_rms_against_a_loop():
    rng = np.random.default_rng(4)
    t, y = np.arange(1003) / 100.0, rng.normal(size=1003)
    mid, lo, hi, rms = run_plots.envelope(t, y, 0.25)  # 25 samples; the last 3 dropped
    assert mid.size == 40
    for k in range(40):
        part = y[25 * k : 25 * k + 25]
        assert (lo[k], hi[k]) == (part.min(), part.max())
        assert rms[k] == pytest.approx(np.sqrt(np.mean(part**2)), rel=1e-12)
        assert mid[k] == pytest.approx((t[25 * k] + t[25 * k + 24]) / 2)


def test_a_sines_envelope_is_its_amplitude():
    t = np.arange(20000) / 2500.0
    mid, lo, hi, _ = run_plots.envelope(t, 0.3 * np.sin(2 * np.pi * 33.0 * t + 0.4), 1 / 33.0)
    # one period a block: each holds the peak, to the sampling (33 Hz at 2500 Hz: 0.07 %)
    np.testing.assert_allclose(hi, 0.3, rtol=1e-3)
    np.testing.assert_allclose(lo, -0.3, rtol=1e-3)


def test_the_measured_windows_are_the_runs(runs):
    # the latter half of each span: the run's own RMS over them is what /run reports
    g = runs["random.h5"].groups["run"]
    before, after = run_plots.measured_windows(g["t_on"], g["duration"], g["fs"], g["y"].size)
    assert np.sqrt(np.mean(g["y"][before] ** 2)) == pytest.approx(g["rms_before"], rel=1e-9)
    assert np.sqrt(np.mean(g["y"][after] ** 2)) == pytest.approx(g["rms_after"], rel=1e-9)


# --------------------------------------------------------------------------------------------
# time


def test_time_figure_titles_the_disturbance_and_the_measured_reduction(runs):
    fig = run_plots.draw_time(sources(runs, "sine.h5"), PlotOptions())
    g = runs["sine.h5"].groups["run"]
    title = fig.get_suptitle()
    assert "sine:33:0.3" in title and "control on at 0.8 s" in title
    keys = ("amplitude_before", "amplitude_after", "reduction_db")
    before, after, reduction = (g["sines"][k][0] for k in keys)
    assert f"{before:.3g} V -> {after:.3g} V, {reduction:.1f} dB less" in title
    random = run_plots.draw_time(sources(runs, "random.h5"), PlotOptions()).get_suptitle()
    for band in runs["random.h5"].groups["run"]["band_reduction"]["reduction_db"]:
        assert f"{abs(band):.1f} dB {'less' if band >= 0 else 'MORE'}" in random
    assert "RMS" in random


def test_time_figure_draws_the_envelope_the_switch_on_and_the_saturation(runs):
    fig = run_plots.draw_time(sources(runs, "rule.h5"), PlotOptions())
    sensor, control = fig.axes[:2]
    g = runs["rule.h5"].groups["run"]
    # the envelope before switch-on is the sine's amplitude as the run's lock-in measured it
    # (independent: block extremes against a least-squares fit), to the ADC's step
    upper = sensor.get_lines()[0]
    t, hi = upper.get_xdata(), upper.get_ydata()
    settled = (t > 0.4) & (t < 0.8)
    np.testing.assert_allclose(hi[settled], g["sines"]["amplitude_before"][0], rtol=0.05)
    assert t.size < 1000 < g["t"].size  # blocks, not samples
    switch = [ln for ln in sensor.get_lines() if list(ln.get_xdata()) == [0.8, 0.8]]
    assert switch, "no line at the switch-on"
    limit = json.loads(g["parameters"])["saturation"]
    assert limit == 0.05
    levels = {
        ln.get_ydata()[0]
        for ln in control.get_lines()
        if list(ln.get_ydata()) == [ln.get_ydata()[0]] * 2
    }
    assert {limit, -limit} <= levels
    low, high = control.get_ylim()
    assert low <= -limit and high >= limit
    assert g["saturated_fraction"] > 0 and "saturated" in fig.get_suptitle()


def test_zoomed_panels_are_window_seconds_long_default_five_periods(runs):
    fig = run_plots.draw_time(sources(runs, "sine.h5"), PlotOptions())
    before = axes_titled(fig, "sensor before switch-on")
    t = before.get_lines()[0].get_xdata()
    assert t[-1] <= 0.8 + 1e-9 and t[-1] - t[0] == pytest.approx(5 / 33.0, abs=1 / 2500)
    fig = run_plots.draw_time(sources(runs, "sine.h5"), PlotOptions(window=0.05))
    after = axes_titled(fig, "sensor at the end")
    t = after.get_lines()[0].get_xdata()
    assert t[-1] == pytest.approx(2.0 - 1 / 2500) and t[-1] - t[0] == pytest.approx(0.05, abs=1e-3)
    # drawn sample by sample: the stored records themselves
    g = runs["sine.h5"].groups["run"]
    part = (g["t"] >= t[0]) & (g["t"] <= t[-1])
    np.testing.assert_array_equal(after.get_lines()[0].get_ydata(), g["y"][part])


def test_an_overlay_draws_one_line_per_file_in_every_axes(runs):
    fig = run_plots.draw_time(sources(runs, "sine.h5", "rule.h5"), PlotOptions(xlim=(0.5, 1.5)))
    for ax in fig.axes:
        names = [line.get_label() for line in labelled(ax)]
        assert names == ["sine.h5", "rule.h5"], ax.get_title()
        assert [t.get_text() for t in ax.get_legend().get_texts()] == names
        styles = {line.get_linestyle() for line in labelled(ax)}
        assert len(styles) == 2  # told apart without colour
    assert fig.axes[0].get_xlim() == (0.5, 1.5)
    assert "sine.h5:" in fig.get_suptitle() and "rule.h5:" in fig.get_suptitle()


def test_decimated_and_never_switched_on_runs_draw(runs):
    fig = run_plots.draw_time(sources(runs, "decimated.h5"), PlotOptions())
    assert "one sample in 4 (625 Hz)" in fig.axes[0].get_title()
    fig = run_plots.draw_time(sources(runs, "never.h5"), PlotOptions(title="mine"))
    assert fig.get_suptitle() == "mine"
    assert not [ln for ln in fig.axes[0].get_lines() if len(set(ln.get_xdata())) == 1]
    # no switch-on: the first zoom is the run's start, the second its end, both 5 periods
    for start, end in (("sensor at the start", 0.0), ("sensor at the end", 2.0 - 1 / 2500)):
        t = axes_titled(fig, start).get_lines()[0].get_xdata()
        assert end in (t[0], t[-1]) and t[-1] - t[0] == pytest.approx(5 / 33.0, abs=1 / 2500)
    assert figure_bytes(fig, "png").startswith(b"\x89PNG")


@pytest.mark.parametrize("kind", ["time", "spectrum"])
def test_a_run_without_records_is_one_error_naming_the_file_and_store_none(runs, kind):
    with pytest.raises(StageFileError, match=r"none\.h5.*--store none"):
        getattr(run_plots, f"draw_{kind}")(sources(runs, "none.h5"), PlotOptions())


# --------------------------------------------------------------------------------------------
# spectrum and FRF


def test_spectra_are_the_ones_the_band_reductions_came_from(runs):
    # scipy's Welch on the stored records against the run's streamed sums, band by band
    run = run_plots._Run(sources(runs, "random.h5")[0], "spectrum")
    f, before, after = run_plots.sensor_spectra(run)
    bands = runs["random.h5"].groups["run"]["band_reduction"]
    assert len(bands["freq_hz"]) >= 1
    for lo, hi, reduction in zip(bands["lo_hz"], bands["hi_hz"], bands["reduction_db"]):
        band = (f >= lo) & (f <= hi)
        assert 10 * np.log10(before[band].sum() / after[band].sum()) == pytest.approx(
            reduction, rel=1e-9, abs=1e-9
        )


def test_spectrum_figure_draws_both_windows_in_db_and_marks_the_targeted_bands(runs):
    fig = run_plots.draw_spectrum(sources(runs, "random.h5"), PlotOptions())
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in labelled(ax)}
    assert set(lines) == {"before switch-on", "after switch-on"}
    run = run_plots._Run(sources(runs, "random.h5")[0], "spectrum")
    f, before, _ = run_plots.sensor_spectra(run)
    np.testing.assert_allclose(lines["before switch-on"].get_ydata(), 10 * np.log10(before[1:]))
    band = runs["random.h5"].groups["run"]["band_reduction"]
    texts = " ".join(t.get_text() for t in ax.texts)
    for freq, red in zip(band["freq_hz"], band["reduction_db"]):
        assert f"{freq:.1f} Hz" in texts and f"{abs(red):.1f} dB" in texts
    assert ax.get_xscale() == "log" and "Hz" in ax.get_xlabel() and "V^2/Hz" in ax.get_ylabel()


def test_frf_figure_draws_the_runs_frf_and_each_modes_peak_change(runs):
    fig = run_plots.draw_frf(sources(runs, "random.h5"), PlotOptions())
    (ax,) = fig.axes
    frf = runs["random.h5"].groups["run"]["frf"]
    lines = {line.get_label(): line.get_ydata() for line in labelled(ax)}
    keep = frf["freq_hz"] > 0
    np.testing.assert_allclose(
        lines["open loop (before switch-on)"], 20 * np.log10(np.abs(frf["open"][keep]))
    )
    np.testing.assert_allclose(
        lines["closed loop (after)"], 20 * np.log10(np.abs(frf["closed"][keep]))
    )
    changes = runs["random.h5"].groups["run"]["mode_peak_change"]["change_db"]
    assert sorted(t.get_text() for t in ax.texts) == sorted(f"{c:+.1f} dB" for c in changes)


def test_frf_of_a_sine_run_is_one_error_naming_the_file(runs):
    with pytest.raises(StageFileError, match=r"sine\.h5: /run holds no FRF"):
        run_plots.draw_frf(sources(runs, "sine.h5"), PlotOptions())


@pytest.mark.parametrize("kind", ["spectrum", "frf"])
def test_frequency_figures_overlay_one_pair_per_file(runs, kind):
    both = [*sources(runs, "random.h5"), Source("x.h5", runs["random.h5"])]
    fig = getattr(run_plots, f"draw_{kind}")(both, PlotOptions())
    names = [line.get_label().split(":")[0] for line in labelled(fig.axes[0])]
    assert names == ["random.h5", "random.h5", "x.h5", "x.h5"]


# --------------------------------------------------------------------------------------------
# chapter 6's sine tests


def _hidden_sine_panel():
    """A rule and an optimized trace of one test: the same before switch-on, the optimized one
    inside the rule's after it (Fig. 6.5's case)."""
    t = np.arange(10000) / 2500.0
    wave = np.sin(2 * np.pi * 80.0 * t)
    rule = np.where(t < 1.0, 1.0, 0.5) * wave
    optimized = np.where(t < 1.0, 1.0, 0.3) * wave
    traces = [("rule", t, rule), ("optimized", t, optimized)]
    return {"title": "mode 3", "traces": traces, "t_on": 1.0, "freq_hz": 80.0}


def _pixels_of(fig, colour) -> int:
    """How many pixels of the rendered figure are ``colour`` (an opaque line's)."""
    import io

    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    image = imread(io.BytesIO(figure_bytes(fig, "png")))[..., :3]
    return int(np.count_nonzero(np.all(np.abs(image - to_rgb(colour)) < 0.02, axis=-1)))


def test_chapter_sine_tests_show_a_trace_inside_another():
    fig = chapter_figures.sine_tests([_hidden_sine_panel()], "sines")
    (ax,) = fig.axes
    # the optimized trace's own colour shows over the rule's samples (1338 pixels at 120 dpi;
    # none when the rule's trace was drawn over it, as before #19)
    assert _pixels_of(fig, "C1") > 500
    lines = {line.get_label(): line for line in labelled(ax)}
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["rule", "optimized"]
    assert lines["rule"].get_linestyle() != lines["optimized"].get_linestyle()
    # its envelope: the amplitude before (1) and after (0.3), whole periods a block
    upper = [ln for ln in ax.get_lines() if ln.get_color() == "C1" and ln.get_lw() > 1]
    t = np.concatenate([ln.get_xdata() for ln in upper])
    hi = np.concatenate([ln.get_ydata() for ln in upper])
    sampled = np.cos(np.pi * 80.0 / 2500.0)  # the largest sample of a period, at worst
    for amplitude, when in ((1.0, (hi > 0) & (t < 1.0)), (0.3, (hi > 0) & (t > 1.0))):
        assert np.all((hi[when] <= amplitude) & (hi[when] >= amplitude * sampled))
