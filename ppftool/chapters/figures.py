"""Figures of the chapter pages that ``ppftool plot`` does not draw. Only draws.

Each function takes data computed by ``ppftool.chapters`` (or read from stage files) and returns a
matplotlib Figure; :func:`save` writes it. The standard figure of each stage stays in
:mod:`ppftool.plotting`; these are the thesis's other figures: the scalar PPF locus (Fig. 3.4), the
z-plane maps (3.7, 3.8), a pole's path and the excess zeros' paths as the sampling rate falls (3.9,
3.10), closed-loop damping against the rate, the mode shapes at the patch, the analytic model
against an imperfect clamp's FRF (5.7), the sine tests of each controller (6.2, 6.4-6.6) and the
open- against closed-loop FRF (6.7).
"""

from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ppftool.plotting.common import DEFAULT_DPI, figure_bytes, place_legend, source_style
from ppftool.plotting.run import envelope_block, switched_envelopes
from ppftool.units import db as _db

DRAFT_DPI = 50
"""The figures' resolution in a fast (smoke) build: rendering is a third of a page's time."""

_dpi = [DEFAULT_DPI]


@contextmanager
def resolution(dpi: int):
    """Every :func:`save` inside the block renders at ``dpi``."""
    _dpi.append(dpi)
    try:
        yield
    finally:
        _dpi.pop()


def save(fig: Figure, path) -> None:
    """Write ``fig`` to ``path`` as PNG (or the format its suffix names: pdf, svg), at the
    :func:`resolution` in force."""
    path = Path(path)
    path.write_bytes(figure_bytes(fig, path.suffix.lstrip(".") or "png", _dpi[-1]))


def _unit_circle(ax):
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    ax.plot(circle.real, circle.imag, color="0.5", lw=0.8)
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.grid(True, alpha=0.3)


# --------------------------------------------------------------------------------------------
# chapter 3


def scalar_locus(loci) -> Figure:
    """Fig. 3.4: the scalar PPF loop's root locus for 0 <= g <= g_max, the g = 1 crossing marked.

    ``loci``: sequence of dicts ``{label, gains, poles (K, 4), limit}``.
    """
    fig = Figure(figsize=(5 * len(loci), 4.8), layout="constrained")
    axes = fig.subplots(1, len(loci))
    axes = np.atleast_1d(axes)
    for ax, locus in zip(axes, loci):
        poles, gains = locus["poles"], locus["gains"]
        w = locus["omega"]
        for j in range(poles.shape[1]):
            branch = poles[:, j] / w
            ax.plot(branch.real, branch.imag, lw=1.2)
            ax.plot(branch[0].real, branch[0].imag, "x", color="k", ms=7)
        at_one = poles[np.argmin(np.abs(gains - 1.0))] / w
        ax.plot(at_one.real, at_one.imag, "o", mfc="none", color="C3", ms=8, label="g = 1")
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("Re s / w_s")
        ax.set_ylabel("Im s / w_s")
        ax.set_title(f"{locus['label']}\nstable for g < {locus['limit']:.6f}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    return fig


def pole_maps(maps, zooms) -> Figure:
    """Figs. 3.7 and 3.8: the open-loop poles and zeros, the filter poles and the closed loop
    in the z-plane at each rate, on a zgrid: the whole plane above, the neighbourhood of z = 1
    below (its upper half, Re z stretched: the poles within ``zooms[i]`` rad of the real axis)."""
    from ppftool.plotting.discretize import GRID_ZETAS, z_grid, zoom_box, zoom_grid

    fig = Figure(figsize=(6 * len(maps), 11), layout="constrained")
    axes = np.atleast_2d(fig.subplots(2, len(maps))).reshape(2, len(maps))
    for i, (m, zoom) in enumerate(zip(maps, zooms)):
        fs = float(m["fs"])
        zeros = m["zeros"][np.abs(m["zeros"]) < 12]
        left = min(-1.15, zeros.real.min(initial=0.0) - 0.1)
        whole = (left, 1.15, -1.15, 1.15)
        box = zoom_box(np.concatenate([m["open_loop"], m["filter_poles"], m["closed_loop"]]), zoom)
        z_grid(axes[0, i], fs, [k * fs / 20 for k in range(1, 11)], GRID_ZETAS, whole)
        axes[0, i].set_aspect("equal")
        zoom_grid(axes[1, i], fs, box)
        for row, ax in enumerate(axes[:, i]):
            shown = row == 0 and i == 0  # one legend for the figure
            for points, style, label in (
                (m["open_loop"], {"marker": "x", "color": "C0", "ms": 6}, "open-loop poles"),
                (zeros, {"marker": "o", "mfc": "none", "color": "C2", "ms": 6}, "zeros"),
                (m["filter_poles"], {"marker": "x", "color": "C1", "ms": 7}, "filter poles"),
                (m["closed_loop"], {"marker": "+", "color": "k", "ms": 8}, "closed loop"),
            ):
                ax.plot(points.real, points.imag, ls="none", label=label if shown else "_" + label,
                        **style)  # fmt: skip
        axes[0, i].set_title(f"z-plane at {fs:g} Hz (frequency curves every {fs / 20:g} Hz)")
        axes[1, i].set_title(f"near z = 1 at {fs:g} Hz (upper half, Re z stretched)")
        axes[0, i].indicate_inset_zoom(axes[1, i], edgecolor="0.3")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=9)
    return fig


def pole_path(path) -> Figure:
    """Fig. 3.9: one pole's z = exp(s / fs) as fs falls, the rates 2 f and f marked."""
    fig = Figure(figsize=(7, 7), layout="constrained")
    ax = fig.subplots()
    _unit_circle(ax)
    z, fs = path["z"], path["fs"]
    points = ax.scatter(z.real, z.imag, c=np.log10(fs), s=2, cmap="viridis")
    ax.plot(z.real, z.imag, color="0.6", lw=0.4, zorder=0)
    # marks on the same spot of the circle get their labels stacked, not overprinted
    stacked = {}
    for mark in path["marks"]:
        z = mark["z"]
        ax.plot(z.real, z.imag, "o", mfc="none", ms=10, color="C3")
        key = round(abs(float(np.angle(z))), 1)
        k = stacked[key] = stacked.get(key, -1) + 1
        ax.annotate(
            f"{mark['label']} (|z| {abs(z):.3f})",
            (z.real, z.imag),
            textcoords="offset points",
            xytext=(-120 if z.real > 0.5 else 8, 8 - 12 * k),
            fontsize=8,
        )
    bar = fig.colorbar(points, ax=ax, shrink=0.7)
    bar.set_label("log10 fs (Hz)")
    ax.set_title(
        f"The {path['freq_hz']:.0f} Hz pole (zeta {path['zeta']:.4f}) as fs falls from "
        f"{fs.max():.0f} to {fs.min():.0f} Hz",
        fontsize=10,
    )
    return fig


def excess_zero_paths(paths, limits, reference) -> Figure:
    """Fig. 3.10: the sampling zeros as fs falls, their Ts -> 0 limits and the thesis's values."""
    fig = Figure(figsize=(13, 6), layout="constrained")
    ax, detail = fig.subplots(1, 2)
    for a in (ax, detail):
        _unit_circle(a)
    fs = paths["fs"]
    for j in range(paths["z"].shape[1]):
        z = paths["z"][:, j]
        for a in (ax, detail):
            a.plot(z.real, z.imag, lw=1.2, color=f"C{j}")
            a.plot(z[0].real, z[0].imag, "s", color=f"C{j}", ms=5)
            a.plot(z[-1].real, z[-1].imag, "o", color=f"C{j}", ms=5)
    for a in (ax, detail):
        a.plot(np.real(limits), np.imag(limits), "*", color="k", ms=10, label="Ts -> 0 limit")
        a.plot(reference, np.zeros(len(reference)), "x", color="C3", ms=9, label="thesis")
    ax.set_xlim(-11, 1.5)
    ax.set_ylim(-6, 6)
    detail.set_xlim(-2.2, 1.2)
    detail.set_ylim(-1.7, 1.7)
    ax.set_title(
        f"Excess zeros from fs = {fs[0]:.0f} Hz (squares) to {fs[-1]:.0f} Hz (dots)", fontsize=10
    )
    detail.set_title("near the unit circle", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def damping_vs_rate(sweep, rows, fmax_hz: float, marks=()) -> Figure:
    """Closed-loop damping (z-plane equivalent) against the sampling rate for the poles
    ``rows`` (indices into the sweep's pole rows), the thesis's rates marked."""
    from ppftool.plotting.discretize import ROW_MARKERS, row_colours

    fig = Figure(figsize=(11, 8), layout="constrained")
    zeta_ax, freq_ax = fig.subplots(2, 1, sharex=True)
    every = max(1, len(sweep["fs"]) // 10)
    for j, colour in zip(rows, row_colours(len(rows))):
        kind = sweep["kind"][j]
        style = {"ls": "-" if kind == "structure" else "--", "color": colour, "lw": 1.1}
        style |= {"marker": ROW_MARKERS[j % len(ROW_MARKERS)], "ms": 4, "markevery": every}
        label = f"{kind} {sweep['open_loop_freq_hz'][j]:.1f} Hz"
        zeta_ax.semilogx(sweep["fs"], sweep["zeta"][:, j], label=label, **style)
        freq_ax.semilogx(sweep["fs"], sweep["freq_hz"][:, j], **style)
    for k, f in enumerate(marks):
        for a in (zeta_ax, freq_ax):
            label = "thesis rates" if (a is zeta_ax and k == 0) else "_thesis rate"
            a.axvline(f, color="0.6", lw=0.8, ls=":", label=label)
    zeta_ax.set_yscale("log")
    zeta_ax.set_ylabel("closed-loop damping ratio ζ")
    freq_ax.set_ylabel("closed-loop frequency, Hz")
    freq_ax.set_ylim(0, fmax_hz)
    freq_ax.set_xlabel("sampling rate, Hz")
    for a in (zeta_ax, freq_ax):
        a.grid(True, which="both", alpha=0.3)
    # beside the axes, so that it covers no curve
    zeta_ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    zeta_ax.set_title("The sampled closed loop against the sampling rate (dotted: thesis rates)")
    return fig


def root_loci(panels, z_plane: bool = False) -> Figure:
    """Root loci side by side (Figs. 3.1-3.3 in the s-plane, 3.6 and 3.11-3.13 in the z-plane).

    ``panels``: dicts ``{title, poles (K, n), zeros (optional), marks: [(label, points)],
    box (optional): (x0, x1, y0, y1)}``; each branch is drawn from its open-loop pole (x), the
    zeros as circles, each mark's points in a marker of its own.
    """
    fig = Figure(figsize=(5.2 * len(panels), 5.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels)))
    markers = ("*", "D", "s", "^", "v", "P")
    for ax, panel in zip(axes, panels):
        if z_plane:
            _unit_circle(ax)
        else:
            ax.axvline(0, color="k", lw=0.8)
            ax.set_xlabel("Re s, rad/s")
            ax.set_ylabel("Im s, rad/s")
            ax.grid(True, alpha=0.3)
        poles = panel["poles"]
        for j in range(poles.shape[1]):
            ax.plot(poles[:, j].real, poles[:, j].imag, lw=0.9, color=f"C{j % 10}")
        ax.plot(poles[0].real, poles[0].imag, "x", color="k", ms=6, label="open-loop poles")
        zeros = np.asarray(panel.get("zeros", ()))
        if zeros.size:
            ax.plot(zeros.real, zeros.imag, "o", mfc="none", color="k", ms=6, label="zeros")
        for k, (label, points) in enumerate(panel.get("marks", ())):
            points = np.atleast_1d(points)
            style = {"color": "C3", "ms": 8, "mfc": "none" if k else "C3"}
            ax.plot(points.real, points.imag, markers[k % len(markers)], label=label, **style)
        if panel.get("box") is not None:
            x0, x1, y0, y1 = panel["box"]
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_aspect("auto")
        ax.set_title(panel["title"], fontsize=9)
        place_legend(ax, fontsize=7)
    return fig


# --------------------------------------------------------------------------------------------
# chapter 4


def mode_shapes(facts) -> Figure:
    """Modes 1, 2 and 6 along the beam with the control patch shaded and mode 6's node marked."""
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots()
    x_mm = facts.x * 1000
    for shape, n in zip(facts.shapes, (1, 2, 6)):
        ax.plot(x_mm, shape / np.max(np.abs(shape)), lw=1.2, label=f"mode {n}")
    lo = (facts.actuator_at - facts.patch_length / 2) * 1000
    hi = (facts.actuator_at + facts.patch_length / 2) * 1000
    ax.axvspan(lo, hi, color="C3", alpha=0.15, label="control patch")
    if np.isfinite(facts.mode6_node):
        ax.axvline(facts.mode6_node * 1000, color="C2", ls=":", lw=1, label="mode 6 node")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("position from the left support, mm")
    ax.set_ylabel("mode shape (normalised)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


# --------------------------------------------------------------------------------------------
# chapter 5


def model_against_measured(freq_hz, measured, coherence, analytic, labels) -> Figure:
    """Fig. 5.7: the 'measured' FRF (an imperfectly clamped beam) against the analytic model."""
    fig = Figure(figsize=(10, 7), layout="constrained")
    mag, coh = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
    mag.semilogx(freq_hz, _db(measured), lw=0.8, label=labels[0])
    mag.semilogx(freq_hz, _db(analytic), lw=0.9, ls="--", label=labels[1])
    coh.semilogx(freq_hz, coherence, lw=0.8, color="C2")
    mag.set_ylabel("magnitude, dB (V/V)")
    coh.set_ylabel("coherence")
    coh.set_ylim(0, 1.05)
    coh.set_xlabel("frequency, Hz")
    coh.set_xlim(max(freq_hz[0], 1.0), freq_hz[-1])
    for a in (mag, coh):
        a.grid(True, which="both", alpha=0.3)
    mag.legend(loc="lower right")
    mag.set_title("Measured (imperfect clamps) against the analytic pinned model")
    return fig


# --------------------------------------------------------------------------------------------
# chapter 6


def sine_tests(panels, title: str) -> Figure:
    """Figs. 6.2, 6.4-6.6: the sensor against time for each sine test, control on marked.

    ``panels``: dicts ``{title, traces: [(label, t, y)], t_on}``, with ``freq_hz`` (the sine's,
    optional: the envelope's blocks are then whole periods). Traces of one test (rule,
    optimized) differ after switch-on by a few dB inside thousands of periods: drawn sample by
    sample the larger hides the smaller. Each is drawn faint, and over it its envelope (each
    block's lowest and highest sample, :func:`ppftool.plotting.run.switched_envelopes`) in a
    line style of its own (solid, dashed, dotted), so every trace's amplitude reads before and
    after.
    """
    fig = Figure(figsize=(10, 2.8 * len(panels) + 0.6), layout="constrained")
    axes = fig.subplots(len(panels), 1, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        for k, (label, t, y) in enumerate(panel["traces"]):
            colour, style = f"C{k}", source_style(k)["ls"]
            ax.plot(t, y, lw=0.4, color=colour, alpha=0.25, zorder=1, label="_nolegend_")
            block = envelope_block(t[-1] - t[0], panel.get("freq_hz"), blocks=300)
            for j, (mid, lo, hi, _) in enumerate(
                switched_envelopes(t, y, panel.get("t_on"), block)
            ):
                for edge, name in ((hi, label if j == 0 else "_nolegend_"), (lo, "_nolegend_")):
                    ax.plot(mid, edge, color=colour, ls=style, lw=1.3, zorder=3, label=name)
        if panel.get("t_on") is not None:
            ax.axvline(panel["t_on"], color="k", ls="--", lw=0.8)
        ax.set_ylabel("sensor, V")
        ax.set_title(panel["title"], fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time, s (dashed: control on; faint: the samples, lines: envelopes)")
    fig.suptitle(title)
    for ax in axes[:, 0]:  # once the layout is whole: where the legend covers the least data
        place_legend(ax, fontsize=8)
    return fig


def open_closed_frf(freq_hz, open_loop, closed_loop, predicted=None, modes_hz=()) -> Figure:
    """Fig. 6.7: the disturbance -> sensor FRF before and after switch-on of a random run, with the
    sampled loop's prediction when given."""
    fig = Figure(figsize=(10, 5.5), layout="constrained")
    ax = fig.subplots()
    band = freq_hz > 0
    ax.semilogx(freq_hz[band], _db(open_loop[band]), lw=0.8, label="open loop (simulated)")
    ax.semilogx(freq_hz[band], _db(closed_loop[band]), lw=0.8, label="closed loop (simulated)")
    if predicted is not None:
        f, h_open, h_closed = predicted
        ax.semilogx(f, _db(h_open), lw=0.8, ls=":", color="C0", label="open loop (predicted)")
        ax.semilogx(f, _db(h_closed), lw=0.8, ls=":", color="C1", label="closed loop (predicted)")
    for f in modes_hz:
        ax.axvline(f, color="0.85", lw=0.6, zorder=0)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("disturbance -> sensor, dB (V/V)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Three-filter controller: open against closed loop")
    return fig


def findings_by_cause(panels) -> Figure:
    """Chapter 6's sine tests on the measured beam under each cause tried, beside the thesis's.

    ``panels``: sequence of ``(label, thesis_db or None, {variant: reduction_db or None})``, one
    per sine test; the thesis's reduction is a grey bar, a test the thesis saw grow (None) an
    arrow pointing below 0 dB; each variant a marker of its own.
    """
    fig = Figure(figsize=(10, 4.8), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(panels))
    variants = list(dict.fromkeys(v for _, _, values in panels for v in values))
    label = "thesis"
    for k, (_, target, _) in enumerate(panels):
        if target is None:
            ax.annotate("", (k, -2.0), (k, 0.0), arrowprops={"arrowstyle": "->", "color": "0.4"})
            ax.text(k, -2.2, "thesis: grew", ha="center", va="top", fontsize=7, color="0.3")
        else:
            ax.bar(k, target, width=0.7, color="0.85", zorder=0, label=label)
            label = None  # one legend entry for the bars
    width = 0.6 / max(len(variants), 1)
    markers = "osD^v<>"
    for j, name in enumerate(variants):
        y = [values.get(name) for _, _, values in panels]
        y = np.array([np.nan if v is None else v for v in y], dtype=float)
        ax.plot(x - 0.3 + (j + 0.5) * width, y, markers[j % len(markers)], ls="none", label=name)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylim(bottom=min(-3.0, ax.get_ylim()[0]))  # room for the arrows below 0 dB
    ax.set_xticks(x, [name for name, _, _ in panels], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("sine reduction, dB (positive: reduced)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Sine tests on the measured beam: the thesis's loop and each cause tried")
    return fig


def reduction_sweeps(labels, targets, *sweeps) -> Figure:
    """Chapter 6's sine tests' predicted reductions against a cause's strength, one panel each.

    ``labels``, ``targets``: each test's name and the thesis's reduction (None: it grew);
    ``sweeps``: ``(x label, x values (numbers, or words for a categorical axis), rows)`` with
    ``rows[test][point]`` the reduction, dB. The thesis's reductions are dashed lines in the
    test's colour.
    """
    fig = Figure(figsize=(6 * len(sweeps), 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(sweeps), sharey=True))
    for ax, (xlabel, xs, rows) in zip(axes, sweeps):
        x = np.arange(len(xs)) if isinstance(xs[0], str) else np.asarray(xs, dtype=float)
        for k, (label, target, row) in enumerate(zip(labels, targets, rows)):
            colour = f"C{k % 10}"
            ls = "-" if target is not None else "--"
            ax.plot(x, row, "o", ls=ls, color=colour, ms=4, label=label)
            if target is not None:
                ax.axhline(target, color=colour, lw=0.8, ls=":")
        if isinstance(xs[0], str):
            ax.set_xticks(x, xs)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("predicted sine reduction, dB (positive: reduced)")
    axes[-1].legend(fontsize=7)
    fig.suptitle("Sine tests on the measured beam: what a delay or a smoothing filter does")
    return fig
