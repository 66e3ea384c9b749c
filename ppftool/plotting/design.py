"""The ``/design`` figures: each design step's root locus over the open- and closed-loop FRF
(``locus``), that FRF alone (``frf``), and the whole-band report mode by mode (``spillover``).

Loci are drawn in Hz on both axes (real part / 2 pi against imaginary part / 2 pi), so a
line of constant damping ratio is a straight ray. Structure branches are blue, filter branches
orange, the step's targeted pair thick; x marks the open-loop poles (gain 0), + the chosen
gain's. The FRF panel marks where the closed loop rises above the open (shaded), the largest
rise (``/design``'s ``max_amplification_db`` at ``max_amplification_hz``) and each targeted
mode's peak change (``spillover/peak_change_db``) as an arrow from its open- to its
closed-loop peak.
"""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ppftool.design_figure import design_figure_data, mode_peaks
from ppftool.numerics.plant import plant_from_state_space
from ppftool.plotting.common import apply_limits, place_legend, source_style
from ppftool.units import db

NEEDED = "plot of /design"
STRUCTURE, FILTER = "C0", "C1"
TARGETED, AMPLIFIED, OTHER = "C2", "C3", "0.6"
CLOSED_COLOURS = ("C0", "C2", "C4", "C5", "C6")
"""The closed-loop FRF's colour per source (the open loop is grey in every one)."""
DAMPING_RAYS = (0.05, 0.1, 0.2)
"""The constant damping ratios drawn on each locus."""


def _record(source) -> dict:
    return source.file.groups["design"]


def _figure_data(source):
    """The design figure's data of one source: its plant (``/model`` or ``/identify``, as
    the design used) and its ``/design`` record."""
    source.file.item("design", "steps", NEEDED)  # first: a file without /design says so
    record = _record(source)
    stage = "model" if record["plant"] == "model" else "identify"
    return design_figure_data(plant_from_state_space(source.file.system(stage, NEEDED)), record)


def _suffix(sources, index: int) -> str:
    """A line label's file part: the source's label when there are overlays."""
    return f" ({sources[index].label})" if len(sources) > 1 else ""


def _prefix(sources, index: int) -> str:
    """A mark's file part: ``label: `` when there are overlays."""
    return f"{sources[index].label}: " if len(sources) > 1 else ""


def _source_handles(sources) -> list:
    """Legend entries naming each file by its line style (none for one file)."""
    if len(sources) == 1:
        return []
    return [
        Line2D([], [], color="k", lw=1, label=s.label, **source_style(i))
        for i, s in enumerate(sources)
    ]


def _draw_step(ax, step, style: dict) -> None:
    """One step's locus in Hz: its branches in the upper half plane up to 1.6 x the step's
    filter or target, x at gain 0, + at the chosen gain, the targeted pair thick."""
    poles = np.asarray(step["poles"]) / (2 * np.pi)
    kinds = list(step["kinds"])
    targeted = {int(step["structure_branch"]), int(step["filter_branch"])}
    top = 1.6 * max(step["freq_hz"], step["target_hz"])
    chosen = np.asarray(step["chosen_poles"]) / (2 * np.pi)
    for j in range(poles.shape[1]):
        branch = poles[:, j]
        if branch[0].imag <= 0 or branch[0].imag > top:
            continue
        colour = FILTER if kinds[j] == "filter" else STRUCTURE
        main = j in targeted
        ax.plot(
            branch.real,
            branch.imag,
            color=colour,
            lw=2.2 if main else 0.8,
            alpha=1.0 if main else 0.6,
            **style,
        )
        ax.plot(branch[0].real, branch[0].imag, "x", color=colour, ms=7, mew=1.5)
        ax.plot(
            chosen[j].real,
            chosen[j].imag,
            "+",
            color="k" if main else "0.35",
            ms=13 if main else 8,
            mew=2.2 if main else 1.2,
        )


def _damping_rays(ax) -> None:
    """Rays of constant damping ratio through the origin, labelled at the top of the axes
    (drawn after the data so they do not change its limits)."""
    x_lo, x_hi = ax.get_xlim()
    y_lo, y_hi = ax.get_ylim()
    for zeta in DAMPING_RAYS:
        slope = -zeta / np.sqrt(1 - zeta**2)  # real part per imaginary part
        y_end = max(y_hi, x_lo / slope)
        ax.plot([0, slope * y_end], [0, y_end], color="0.55", lw=0.6, ls=(0, (4, 3)), zorder=0)
        y_label = min(y_hi, x_lo / slope) * 0.97
        ax.text(
            slope * y_label, y_label, f"ζ={zeta:g}", fontsize=7, color="0.4", ha="left", va="top"
        )
    ax.set_xlim(x_lo, max(x_hi, 0.0))
    ax.set_ylim(y_lo, y_hi)


def _locus_handles() -> list:
    return [
        Line2D([], [], color=STRUCTURE, lw=1, label="structure branch"),
        Line2D([], [], color=FILTER, lw=1, label="filter branch"),
        Line2D([], [], color="k", lw=2.2, label="targeted pair (thick)"),
        Line2D([], [], color="0.3", marker="x", ls="", ms=7, label="open-loop pole (gain 0)"),
        Line2D([], [], color="k", marker="+", ls="", ms=11, mew=2, label="chosen closed-loop pole"),
        Line2D([], [], color="0.55", lw=0.6, ls=(0, (4, 3)), label="constant damping ratio"),
    ]


def _frf_axes(ax, sources, datas, *, marks_fontsize: int = 8) -> None:
    """Disturbance -> sensor, open and closed loop of every source, with the first source's
    amplified band shaded and, for every source, the largest rise and each targeted mode's
    peak change marked."""
    for i, data in enumerate(datas):
        style = source_style(i)
        suffix = _suffix(sources, i)
        ax.semilogx(
            data.freq_hz,
            db(data.open_loop),
            color="0.35",
            lw=0.9,
            label=f"open loop{suffix}",
            **style,
        )
        ax.semilogx(
            data.freq_hz,
            db(data.closed_loop),
            color=CLOSED_COLOURS[i % 5],
            lw=1.1,
            label=f"closed loop{suffix}",
            **style,
        )
    first = datas[0]
    open_db, closed_db = db(first.open_loop), db(first.closed_loop)
    ax.fill_between(
        first.freq_hz,
        open_db,
        closed_db,
        where=closed_db > open_db,
        color=AMPLIFIED,
        alpha=0.25,
        lw=0,
        label="closed above open" + _suffix(sources, 0),
    )
    for i, data in enumerate(datas):
        _mark_rise(ax, _record(sources[i]), data, _suffix(sources, i), i, marks_fontsize)
        _mark_modes(ax, _record(sources[i]), data, i, _prefix(sources, i), marks_fontsize)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel(f"{first.disturbance} -> sensor, dB (V/V)")
    ax.set_xlim(first.freq_hz[0], first.freq_hz[-1])
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + 0.15 * (high - low))  # headroom for the marks' text
    ax.grid(True, which="both", alpha=0.3)


def _mark_rise(ax, record, data, suffix: str, index: int, fontsize: int) -> None:
    """The record's largest amplification: a red bar from the open to the closed loop at its
    frequency and its value, ``+9.4 dB at 8.1 Hz``, in the upper left (lower for overlays)."""
    rise_db, at_hz = float(record["max_amplification_db"]), float(record["max_amplification_hz"])
    at = float(np.clip(at_hz, data.freq_hz[0], data.freq_hz[-1]))
    log_f = np.log(data.freq_hz)
    y_open = np.interp(np.log(at), log_f, db(data.open_loop))
    y_closed = np.interp(np.log(at), log_f, db(data.closed_loop))
    ax.plot([at, at], [y_open, y_closed], color=AMPLIFIED, lw=2.5, solid_capstyle="butt")
    # the text beside the rise (on the side with more room), in the headroom above the curves
    # (_frf_axes makes it)
    right = np.log(at / data.freq_hz[0]) < 0.6 * np.log(data.freq_hz[-1] / data.freq_hz[0])
    ax.annotate(
        f"largest rise{suffix}: {rise_db:+.1f} dB at {at_hz:.3g} Hz",
        xy=(at, y_closed),
        xytext=(at * 1.5 if right else at / 1.5, 0.97 - 0.06 * index),
        textcoords=("data", "axes fraction"),
        ha="left" if right else "right",
        va="top",
        fontsize=fontsize + 1,
        color=AMPLIFIED,
        arrowprops=dict(arrowstyle="->", color=AMPLIFIED, lw=1),
        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=AMPLIFIED, alpha=0.85),
    )


def _mark_modes(ax, record, data, index: int, prefix: str, fontsize: int) -> None:
    """Each targeted mode's, and each amplified mode's, peak change: an arrow from its
    open-loop peak to its closed-loop peak (each the highest point in the mode's band of the
    whole-band report, so the arrow shows where the peak moved) and the recorded
    ``peak_change_db`` beside it."""
    spillover = record.get("spillover")
    if spillover is None:
        return
    freq = np.asarray(spillover["freq_hz"])
    change = np.asarray(spillover["peak_change_db"])
    targeted = np.asarray(spillover["targeted"], bool)
    at_open, open_peak = mode_peaks(data.freq_hz, data.open_loop, freq)
    at_closed, closed_peak = mode_peaks(data.freq_hz, data.closed_loop, freq)
    for k in np.flatnonzero(targeted | (change > 0)):
        if np.isnan(at_open[k]):
            continue
        colour = AMPLIFIED if change[k] > 0 else TARGETED
        start, end = db(open_peak[k]), db(closed_peak[k])
        ax.annotate(
            "",
            xy=(at_closed[k], end),
            xytext=(at_open[k], start),
            arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.4, shrinkA=0, shrinkB=0),
        )
        ax.annotate(
            f"{prefix}{change[k]:+.1f} dB",
            xy=(max(at_open[k], at_closed[k]), max(start, end)),
            xytext=(4, 4 + 12 * index),
            textcoords="offset points",
            color=colour,
            fontsize=fontsize,
            ha="left",
            va="bottom",
            fontweight="bold",
        )


def _frf_handles(ax, sources) -> list:
    handles, _ = ax.get_legend_handles_labels()
    return handles + [
        Line2D(
            [],
            [],
            color=TARGETED,
            marker=r"$\downarrow$",
            ls="",
            ms=10,
            label="targeted mode's peak change",
        ),
        Line2D(
            [],
            [],
            color=AMPLIFIED,
            marker=r"$\uparrow$",
            ls="",
            ms=10,
            label="amplified mode's peak change",
        ),
    ]


def _title(fig, options, default: str) -> None:
    fig.suptitle(options.title if options.title is not None else default, fontsize=11)


def _summary(sources) -> str:
    record = _record(sources[0])
    filters = ", ".join(f"{f:.1f}" for f in record["filters"]["target_hz"])
    return (
        f"PPF design ({record['method']}, {record['plant']} plant): filters on {filters} Hz, "
        f"gain margin {float(record['gain_margin']):.2f}"
    )


def draw_locus(sources, options) -> Figure:
    """Each design step's root locus (Hz on both axes, with the legend of branches and
    markers), and below them the disturbance -> sensor FRF, open against closed loop, with
    the largest rise and the targeted modes' changes marked. ``options.xlim/ylim`` apply to
    the FRF (Hz, dB); an overlay's step ``k`` is drawn on step ``k``'s axes."""
    datas = [_figure_data(s) for s in sources]
    n = max(len(d.steps) for d in datas)
    fig = Figure(figsize=(max(4.8 * n, 10), 10), layout="constrained")
    grid = fig.add_gridspec(2, n, height_ratios=[1.2, 1])
    for k in range(n):
        ax = fig.add_subplot(grid[0, k])
        for i, data in enumerate(datas):
            if k < len(data.steps):
                _draw_step(ax, data.steps[k], source_style(i))
        step = next(d.steps[k] for d in datas if k < len(d.steps))
        ax.set_title(
            f"step {k + 1}: mode {step['target_hz']:.1f} Hz, filter {step['freq_hz']:.1f} Hz, "
            f"zeta {step['zeta']:.2f}\ngain {step['chosen_gain']:.3g} "
            f"(coalescence {step['coalescence_gain']:.3g}, stable to {step['stable_gain']:.3g})",
            fontsize=9,
        )
        ax.set_xlabel("real part / 2π, Hz")
        ax.set_ylabel("imaginary part / 2π, Hz")
        ax.grid(True, alpha=0.3)
        _damping_rays(ax)
        if k == 0:
            place_legend(ax, handles=_locus_handles() + _source_handles(sources), fontsize=7)
    frf = fig.add_subplot(grid[1, :])
    _frf_axes(frf, sources, datas)
    place_legend(frf, handles=_frf_handles(frf, sources), fontsize=8)
    apply_limits(frf, options)
    _title(fig, options, _summary(sources))
    return fig


def draw_frf(sources, options) -> Figure:
    """The disturbance -> sensor FRF, open against closed loop, alone: the shaded rise, the
    largest rise and each targeted (and amplified) mode's peak change marked; overlays one
    open and one closed line per file."""
    datas = [_figure_data(s) for s in sources]
    fig = Figure(figsize=(11, 6.5), layout="constrained")
    ax = fig.subplots()
    _frf_axes(ax, sources, datas, marks_fontsize=9)
    place_legend(ax, handles=_frf_handles(ax, sources), fontsize=8)
    apply_limits(ax, options)
    _title(fig, options, "Disturbance -> sensor, open against closed loop: " + _summary(sources))
    return fig


def _bar_edges(freq, index: int, count: int, width: float):
    """Left edges and widths of source ``index``'s bars (of ``count``) on a log axis: each
    mode's group spans ``width`` decades centred on it."""
    share = width / count
    left = freq * 10 ** (-width / 2 + index * share)
    return left, left * (10**share - 1)


REPORT_KEYS = ("freq_hz", "targeted", "zeta_open", "zeta_closed", "peak_change_db")
"""The columns of a whole-band report (``spillover/...``) its figure draws."""


def draw_spillover(sources, options) -> Figure:
    """The whole-band report (``/design/spillover``) as :func:`draw_report` draws it."""
    paths = [f"spillover/{k}" for k in REPORT_KEYS]
    tables = [dict(zip(REPORT_KEYS, s.file.items("design", paths, NEEDED))) for s in sources]
    record = _record(sources[0])
    title = (
        f"Whole band, mode by mode: largest rise {float(record['max_amplification_db']):+.1f}"
        f" dB at {float(record['max_amplification_hz']):.3g} Hz ({sources[0].label})"
    )
    return draw_report(tables, sources, options, title)


def draw_report(tables, sources, options, title: str) -> Figure:
    """A whole-band report per source (``tables``: :data:`REPORT_KEYS` -> column), the
    continuous loop's or the sampled one's: per mode, its peak change in dB (bars at its
    frequency: targeted green, amplified red with their value, others grey) over its damping
    ratio open (hollow) and closed (filled); ``title`` unless ``options.title``.
    ``options.xlim/ylim``: the bars' axes (Hz, dB); overlays are bars beside the first
    file's, hatched."""
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    bars, damping = fig.subplots(2, 1, sharex=True, height_ratios=[1.3, 1])
    every = np.sort(np.concatenate([t["freq_hz"] for t in tables]))
    gaps = np.diff(np.log10(every))
    width = min(0.08, 0.6 * gaps[gaps > 1e-3].min()) if (gaps > 1e-3).any() else 0.08
    hatches = ("", "//", "..", "xx", "\\\\")
    for i, t in enumerate(tables):
        freq = np.asarray(t["freq_hz"], float)
        change = np.asarray(t["peak_change_db"], float)
        targeted = np.asarray(t["targeted"], bool)
        colours = np.where(change > 0, AMPLIFIED, np.where(targeted, TARGETED, OTHER))
        left, widths = _bar_edges(freq, i, len(tables), width)
        bars.bar(
            left,
            change,
            widths,
            align="edge",
            color=colours,
            edgecolor="k",
            lw=0.5,
            hatch=hatches[i % 5],
        )
        for f, c, w, shown in zip(left, change, widths, targeted | (change > 0)):
            if shown:
                bars.text(
                    f + w / 2,
                    c,
                    f"{c:+.1f}",
                    ha="center",
                    va="bottom" if c > 0 else "top",
                    fontsize=8,
                    color=AMPLIFIED if c > 0 else "k",
                )
        centre = left + widths / 2
        if i == 0:  # each mode's frequency at the zero line, on the side its bar leaves free
            for f, c in zip(freq, change):
                bars.text(
                    f,
                    0,
                    f" {f:.3g} ",
                    rotation=90,
                    fontsize=7,
                    color="0.3",
                    ha="center",
                    va="top" if c > 0 else "bottom",
                )
        style = source_style(i)
        for f, z0, z1, colour in zip(centre, t["zeta_open"], t["zeta_closed"], colours):
            damping.plot([f, f], [z0, z1], color=colour, lw=1.2, **style)
        damping.scatter(centre, t["zeta_open"], s=28, facecolors="none", edgecolors=colours)
        damping.scatter(centre, t["zeta_closed"], s=28, c=list(colours), edgecolors="k", lw=0.5)
    bars.axhline(0, color="k", lw=0.8)
    bars.set_xscale("log")
    bars.set_ylabel("peak change, closed vs open loop, dB")
    bars.grid(True, which="both", axis="both", alpha=0.3)
    changes = np.concatenate([t["peak_change_db"] for t in tables])
    pad = max(1.0, 0.12 * np.ptp(changes)) if len(changes) else 1.0
    low, high = bars.get_ylim()
    bars.set_ylim(low - pad, high + pad)
    class_handles = [
        Patch(color=TARGETED, label="targeted mode"),
        Patch(color=AMPLIFIED, label="amplified mode (value, dB)"),
        Patch(color=OTHER, label="other mode"),
    ]
    file_handles = (
        [
            Patch(facecolor="white", edgecolor="k", hatch=hatches[i % 5], label=s.label)
            for i, s in enumerate(sources)
        ]
        if len(sources) > 1
        else []
    )
    place_legend(bars, handles=class_handles + file_handles, fontsize=8)
    damping.set_yscale("log")
    damping.set_xlabel("mode frequency, Hz")
    damping.set_ylabel("damping ratio ζ")
    damping.grid(True, which="both", alpha=0.3)
    damping_handles = [
        Line2D([], [], marker="o", ls="", mfc="none", mec="k", label="open loop"),
        Line2D([], [], marker="o", ls="", mfc="0.5", mec="k", label="closed loop"),
    ] + _source_handles(sources)
    place_legend(damping, handles=damping_handles, fontsize=8)
    apply_limits(bars, options)
    _title(fig, options, title)
    return fig
