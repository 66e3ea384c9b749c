"""ppftool.plotting.design and ppftool.plotting.identify: every kind drawn from small stage files
made by the CLI; axes labelled with units; labelled lines in legends; overlays one line per
file; and the marks checked against the numbers the stages recorded (root loci in Hz on both
axes, the largest rise and the targeted peak changes, the spillover bars, poles and zeros)."""

import numpy as np
import pytest
from helpers import SMALL_LOOP, run_commands
from matplotlib.patches import Rectangle

from ppftool.errors import StageFileError
from ppftool.plotting import PlotOptions, Source, draw
from ppftool.plotting.common import figure_bytes
from ppftool.stagefile import read_stage_file

KINDS = [("design", "locus"), ("design", "frf"), ("design", "spillover"), ("identify", "frf")]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """m.h5 and d.h5 (SMALL_LOOP's beam and rule design), d2.h5 (a second design of the same
    beam, for overlays), and mi.h5, i2.h5 (its identification and a second one)."""
    folder = tmp_path_factory.mktemp("plot_design")
    run_commands(
        folder,
        *SMALL_LOOP[:2],
        ("design", "m.h5", "--plant", "model", "--target", "33", "--ratio", "1.3", "-o", "d2.h5"),
        ("measure", "m.h5", "--quiet", "-o", "mf.h5"),
        ("identify", "mf.h5", "-o", "mi.h5"),
        ("identify", "mf.h5", "--fmax", "100", "-o", "i2.h5"),
    )
    names = ("d.h5", "d2.h5", "mi.h5", "i2.h5")
    return {name: read_stage_file(str(folder / name)) for name in names}


def sources(files, *names):
    return [Source(name, files[name]) for name in names]


def main_file(stage):
    return {"design": "d.h5", "identify": "mi.h5"}[stage]


def legend_labels(ax):
    legend = ax.get_legend()
    return set() if legend is None else {t.get_text() for t in legend.get_texts()}


def drawn_labels(ax):
    artists = list(ax.get_lines()) + list(ax.collections)
    return {a.get_label() for a in artists if not a.get_label().startswith("_")}


@pytest.mark.parametrize("stage, kind", KINDS)
def test_every_figure_renders_with_labelled_axes_and_legends(files, stage, kind):
    fig = draw(sources(files, main_file(stage)), stage, kind, PlotOptions())
    assert figure_bytes(fig, "png")[:4] == b"\x89PNG"
    for ax in fig.axes:
        assert ax.get_ylabel(), (kind, ax)
        assert drawn_labels(ax) <= legend_labels(ax), kind
    # every x label says its unit; the y labels say theirs (a damping ratio has none)
    for label in {ax.get_xlabel() for ax in fig.axes} - {""}:
        assert label.endswith(", Hz"), label
    for label in {ax.get_ylabel() for ax in fig.axes}:
        assert ", Hz" in label or "dB" in label or "degrees" in label or "ζ" in label, label


@pytest.mark.parametrize("stage, kind", KINDS)
def test_overlays_draw_one_line_per_file_and_name_the_files(files, stage, kind):
    names = {"design": ("d.h5", "d2.h5"), "identify": ("mi.h5", "i2.h5")}[stage]
    fig = draw(sources(files, *names), stage, kind, PlotOptions(title="compared"))
    main = fig.axes[-1] if kind == "locus" else fig.axes[0]
    legend = legend_labels(main) | legend_labels(fig.axes[-1])
    for name in names:
        assert any(name in text for text in legend), (kind, legend)
    if kind != "spillover":
        role = {"identify": "identified model", "design": "closed loop"}[stage]
        for name in names:
            assert [line.get_label() for line in main.get_lines()].count(f"{role} ({name})") == 1
    assert fig._suptitle.get_text() == "compared"


def test_locus_is_in_hz_on_both_axes_with_the_open_loop_poles_at_their_frequencies(files):
    fig = draw(sources(files, "d.h5"), "design", "locus", PlotOptions())
    step = files["d.h5"].groups["design"]["steps"]["step0"]
    open_hz = np.abs(step["poles"][0]) / (2 * np.pi)  # |s| / 2 pi of each branch at gain 0
    ax = fig.axes[0]
    marks = [line for line in ax.get_lines() if line.get_marker() == "x"]
    assert marks
    for line in marks:
        x, y = line.get_xdata()[0], line.get_ydata()[0]
        assert np.min(np.abs(np.hypot(x, y) - open_hz)) < 1e-9 * open_hz.max()
    assert ax.get_xlabel().endswith(", Hz") and ax.get_ylabel().endswith(", Hz")


@pytest.mark.parametrize("kind", ["locus", "frf"])
def test_frf_marks_the_recorded_largest_rise_and_each_targeted_peak_change(files, kind):
    fig = draw(sources(files, "d.h5"), "design", kind, PlotOptions())
    ax = fig.axes[-1]
    record = files["d.h5"].groups["design"]
    rise_db, rise_hz = record["max_amplification_db"], record["max_amplification_hz"]
    # the red bar from open to closed loop at the rise is as long as /design says (the
    # whole-band report computed it on its own grid: agreement to 0.1 dB)
    bars = [line for line in ax.get_lines() if len(line.get_xdata()) == 2]
    bar = next(line for line in bars if np.isclose(line.get_xdata()[0], rise_hz))
    assert np.ptp(bar.get_ydata()) == pytest.approx(rise_db, abs=0.1)
    texts = [t.get_text() for t in ax.texts]
    assert any(f"{rise_db:+.1f} dB at {rise_hz:.3g} Hz" in t for t in texts), texts
    # each targeted mode's arrow runs from its open- to its closed-loop peak: its drop is the
    # recorded peak change (0.2 dB: the figure's grid against the report's)
    spillover = record["spillover"]
    arrows = [t for t in ax.texts if t.get_text() == "" and t.arrow_patch is not None]
    for f, change in zip(
        spillover["freq_hz"][spillover["targeted"]],
        spillover["peak_change_db"][spillover["targeted"]],
    ):
        arrow = min(arrows, key=lambda a: abs(np.log(a.xyann[0] / f)))
        assert arrow.xy[1] - arrow.xyann[1] == pytest.approx(change, abs=0.2)
        assert f"{change:+.1f} dB" in texts


def test_spillover_bars_are_the_recorded_peak_changes_coloured_by_kind(files):
    fig = draw(sources(files, "d.h5"), "design", "spillover", PlotOptions(xlim=(5, 200)))
    bars_ax, damping = fig.axes
    spillover = files["d.h5"].groups["design"]["spillover"]
    bars = sorted((p for p in bars_ax.patches if isinstance(p, Rectangle)), key=lambda p: p.get_x())
    assert [p.get_height() for p in bars] == pytest.approx(list(spillover["peak_change_db"]))
    colours = [tuple(np.round(p.get_facecolor()[:3], 3)) for p in bars]
    red, green = (0.839, 0.153, 0.157), (0.173, 0.627, 0.173)
    changes, targeted_modes = spillover["peak_change_db"], spillover["targeted"]
    for colour, change, targeted in zip(colours, changes, targeted_modes):
        assert colour == (red if change > 0 else green if targeted else (0.6, 0.6, 0.6))
    assert bars_ax.get_xlim() == pytest.approx((5, 200))
    closed = damping.collections[-1].get_offsets()[:, 1]
    assert sorted(closed) == pytest.approx(sorted(spillover["zeta_closed"]))


def test_identify_marks_poles_and_zeros_apart_and_draws_the_fit_error(files):
    fig = draw(sources(files, "mi.h5"), "identify", "frf", PlotOptions())
    mag, phase, error = fig.axes
    lines = {line.get_label(): line for line in mag.get_lines()}
    poles, zeros = lines["poles"], lines["zeros"]
    assert (poles.get_marker(), zeros.get_marker()) == ("x", "o")
    assert poles.get_color() != zeros.get_color()
    identify = files["mi.h5"].groups["identify"]
    assert sorted(poles.get_xdata()) == pytest.approx(
        sorted(np.abs(identify["poles"]) / (2 * np.pi))
    )
    freq, H = files["mi.h5"].groups["measure"]["freq_hz"], files["mi.h5"].groups["measure"]["H"]
    band = (freq >= identify["fmin"]) & (freq <= identify["fmax"]) & (freq > 0)
    drawn = error.get_lines()[0]
    assert drawn.get_xdata() == pytest.approx(freq[band])
    expected = 20 * np.log10(np.abs(identify["H_fit"][band] / H[band]))
    assert drawn.get_ydata() == pytest.approx(expected, abs=1e-12)
    # the wrapped phase stays within a turn (the measured FRF's phase about its DC phase)
    assert np.all(np.abs(phase.get_lines()[0].get_ydata()) <= 360)


@pytest.mark.parametrize("stage, kind", KINDS)
def test_an_overlay_without_the_stage_is_one_clear_error(files, stage, kind):
    other = {"design": "mi.h5", "identify": "d.h5"}[stage]
    with pytest.raises(StageFileError, match=f"plot of /{stage} needs /"):
        draw(sources(files, main_file(stage), other), stage, kind, PlotOptions())
