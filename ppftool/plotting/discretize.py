"""The figures of ``/discretize``: the sampled closed loop on a z-plane grid (``zplane``), its
whole-band report (``spillover``) and the sampling-rate sweep (``sweep``).

Every pole drawn is read, not recomputed: the closed loop is the prediction's ``eigenvalues``
(every one, both half planes), the filters' open-loop poles the eigenvalues of the sampled bank
``controller/A``, and the plant's open-loop poles ``exp(s / fs)`` of each table row's continuous
pole (``open_loop_freq_hz``, ``open_loop_zeta``), exactly the ZOH plant's poles. The sweep's
z-maps are drawn at its first and last rates from its own rows the same way (each row's
``freq_hz``, ``zeta`` is its closed-loop ``s = ln z / Ts``).
"""

import numpy as np
from matplotlib.figure import Figure

from ppftool.plotting.common import apply_limits

#: Kind of pole -> colour: the structure (plant) against the filters, the held inputs.
COLOURS = {"structure": "C0", "filter": "C1", "delay": "0.45"}

#: Closed-loop markers of the sources in turn (the file asked for, then each ``--overlay``).
CLOSED_MARKERS = ("+", "1", "^", "s", "D")

#: Damping ratios of the z-plane grid's constant-damping curves (as ``zgrid`` draws them).
GRID_ZETAS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)

#: Damping ratios of the grid in the zoom near z = 1, where the controlled modes sit.
ZOOM_ZETAS = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)

_GRID = {"color": "0.8", "lw": 0.6, "zorder": 0}
_GRID_TEXT = {"color": "0.45", "fontsize": 7}


def continuous_pole(freq_hz, zeta) -> np.ndarray:
    """The upper-half-plane continuous pole of natural frequency ``freq_hz`` and damping
    ``zeta`` (``zeta >= 1``: the real pole ``-2 pi freq_hz``, as
    :func:`ppftool.numerics.statespace.pole_frequency_damping` reports one).

    Examples
    --------
    >>> complex(np.round(continuous_pole(1 / (2 * np.pi), 0.6), 12))
    (-0.6+0.8j)
    """
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    zeta = np.minimum(np.asarray(zeta, dtype=float), 1.0)
    return w * (-zeta + 1j * np.sqrt(1 - zeta**2))


def _pair(z) -> np.ndarray:
    """Each pole and its conjugate (a real pole once)."""
    z = np.asarray(z, dtype=complex)
    return np.concatenate([z, np.conj(z[np.abs(z.imag) > 0])])


# --------------------------------------------------------------------------------------------
# the z-plane grid


def z_grid(ax, fs: float, freqs_hz, zetas, box) -> None:
    """The unit circle and a zgrid on ``ax``: curves of constant damping ratio ``zetas`` and
    of constant natural frequency ``freqs_hz`` (Hz at the rate ``fs``, at most Nyquist), both
    half planes, as MATLAB's and python-control's ``zgrid``; each labelled inside ``box``
    ``(x0, x1, y0, y1)``, the axes' limits: a damping ratio where its lower curve leaves the box
    (or ends), a frequency on the unit circle."""
    x0, x1, y0, y1 = box

    def inside(z):
        return (z.real > x0) & (z.real < x1) & (z.imag > y0) & (z.imag < y1)

    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    ax.plot(circle.real, circle.imag, color="0.35", lw=0.9, zorder=0)
    ax.axhline(0, **_GRID)
    ax.axvline(0, **_GRID)
    for zeta in zetas:
        # from z = 1 to the negative real axis, where the damped angle reaches pi; dense near
        # z = 1, where a zoom looks
        wt = np.pi / np.sqrt(1 - zeta**2) * np.concatenate([[0.0], np.geomspace(1e-4, 1, 500)])
        z = np.exp(wt * (-zeta + 1j * np.sqrt(1 - zeta**2)))
        for branch in (z, np.conj(z)):
            ax.plot(branch.real, branch.imag, ls="--", **_GRID)
        # the label where the upper curve leaves the box, else an eighth of a turn along the
        # lower one
        seen = inside(z)
        if not seen.all() and seen[1:].any():
            k = int(np.flatnonzero(seen)[-1])
            top = z[min(k + 1, len(z) - 1)].imag >= y1  # left through the top, else the side
            where = {"ha": "center", "va": "top"} if top else {"ha": "left", "va": "bottom"}
            ax.text(z[k].real, z[k].imag, f" ζ {zeta:g}", **where, **_GRID_TEXT)
        elif seen.all():
            k = int(np.searchsorted(wt * np.sqrt(1 - zeta**2), np.pi / 4))
            ax.text(z[k].real, -z[k].imag, f"ζ {zeta:g}", ha="center", va="top", **_GRID_TEXT)
    for f in freqs_hz:
        wt = min(2 * np.pi * f / fs, np.pi)
        zeta = np.linspace(0, 1, 100)
        z = np.exp(wt * (-zeta + 1j * np.sqrt(1 - zeta**2)))
        for branch in (z, np.conj(z)):
            ax.plot(branch.real, branch.imag, ls=":", **_GRID)
        if inside(z[:1]).all():
            ax.annotate(
                f"{f:.4g} Hz",
                (z[0].real, z[0].imag),
                xytext=(4 * np.cos(wt), 4 * np.sin(wt)),
                textcoords="offset points",
                ha="left" if z[0].real > 0.05 else "right" if z[0].real < -0.05 else "center",
                va="bottom",
                **_GRID_TEXT,
            )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")


# --------------------------------------------------------------------------------------------
# zplane


def _prediction(file, needed_by: str) -> dict:
    """The prediction group the file's summary reports (``identified`` or ``truth``)."""
    return file.item("discretize", file.item("discretize", "plant", needed_by), needed_by)


def _loop_poles(file, needed_by: str) -> dict:
    """What the z-plane of one file draws: the rate, the plant, the closed-loop eigenvalues
    and their kinds, the open-loop poles of the plant and of the filters, and the pole table."""
    fs = float(file.item("discretize", "fs", needed_by))
    plant = file.item("discretize", "plant", needed_by)
    p = _prediction(file, needed_by)
    for key in ("eigenvalues", "eigenvalue_kind", "closed_loop"):
        file.item("discretize", f"{plant}/{key}", needed_by)
    rows = p["closed_loop"]
    structure = rows["kind"] == "structure"
    s_open = continuous_pole(
        rows["open_loop_freq_hz"][structure], rows["open_loop_zeta"][structure]
    )
    controller = file.item("discretize", "controller/A", needed_by)
    return {
        "fs": fs,
        "plant": plant,
        "z": np.asarray(p["eigenvalues"], dtype=complex),
        "kind": np.asarray(p["eigenvalue_kind"], dtype=str),
        "open_structure": _pair(np.exp(s_open / fs)),
        "open_filter": np.linalg.eigvals(np.atleast_2d(controller)),
        "rows": rows,
    }


def zoom_box(points, angle: float) -> tuple:
    """The upper half of the neighbourhood of z = 1 holding every one of ``points`` within
    ``angle`` (rad) of the positive real axis and near the unit circle, as (x0, x1, y0, y1):
    a view with Re z stretched, since the poles there sit in a sliver along the circle."""
    near = np.asarray(points, dtype=complex)
    near = near[(np.abs(np.angle(near)) <= angle) & (np.abs(near) > 1 - 2 * angle)]
    lo = near.real.min(initial=np.cos(angle))
    top = max(near.imag.max(initial=0.0), np.sin(angle) / 2)
    width = 1 - lo
    return lo - 0.25 * width, 1 + 0.08 * width, -0.04 * top, 1.1 * top


def zoom_grid(ax, fs: float, box) -> None:
    """The zgrid of a zoom near z = 1 (:func:`zoom_box`): :data:`ZOOM_ZETAS` and frequency
    curves at round values up to where the unit circle leaves the box."""
    from matplotlib.ticker import MaxNLocator

    top_hz = np.arcsin(min(box[3], 1.0)) * fs / (2 * np.pi)
    round_hz = [f for f in MaxNLocator(6).tick_values(0, top_hz) if 0 < f <= fs / 2]
    z_grid(ax, fs, round_hz, ZOOM_ZETAS, box)


def _zoom(ax, poles: dict, filters_hz) -> tuple:
    """``ax`` as the zoom near z = 1 where the controlled poles crowd: every pole (not a held
    input) within 1.15 x the angle of the fastest filter's (at least 0.02 rad); returns the
    box."""
    angle = max(1.15 * 2 * np.pi * max(filters_hz, default=0.0) / poles["fs"], 0.02)
    points = [poles["z"][poles["kind"] != "delay"], poles["open_structure"], poles["open_filter"]]
    box = zoom_box(np.concatenate(points), angle)
    zoom_grid(ax, poles["fs"], box)
    return box


def _draw_loop(ax, poles: dict, index: int, suffix: str | None, true_hz: bool = True) -> None:
    """One file's open- (x) and closed-loop poles (its marker), modes above Nyquist ringed
    (``true_hz``: their true frequency written beside), on ``ax``; labelled ``what + suffix``,
    or unlabelled when ``suffix`` is None (the zoom)."""

    def label(text):
        return "_" + text if suffix is None else text + suffix

    marker = CLOSED_MARKERS[index % len(CLOSED_MARKERS)]
    hollow = {} if marker in "+1" else {"mfc": "none"}
    z, kind, rows = poles["z"], poles["kind"], poles["rows"]
    for which in ("structure", "filter"):
        open_z = poles[f"open_{which}"]
        if not open_z.size:
            continue
        ax.plot(
            open_z.real,
            open_z.imag,
            "x",
            color=COLOURS[which],
            ms=5 if index else 7,
            mew=1.2,
            ls="none",
            label=label(f"open loop, {which}"),
        )
    for which in ("structure", "filter", "delay"):
        c = z[kind == which]
        if c.size:
            name = "held input (z = 0)" if which == "delay" else which
            ax.plot(
                c.real,
                c.imag,
                marker,
                color=COLOURS[which],
                ms=10,
                mew=1.4,
                ls="none",
                label=label(f"closed loop, {name}"),
                **hollow,
            )
    under = rows["undersampled"]
    if under.any():
        ringed = _pair(rows["z"][under])
        ax.plot(
            ringed.real,
            ringed.imag,
            "o",
            mfc="none",
            color="C3",
            ms=14,
            mew=1.2,
            ls="none",
            label=label(f"above Nyquist, shown aliased ({int(under.sum())})"),
        )
    if true_hz and suffix is not None and index == 0:  # each aliased pole's true frequency
        for j in np.flatnonzero(under):
            at = complex(rows["z"][j])
            ax.annotate(
                f"{rows['freq_hz'][j]:.0f} Hz",
                (at.real, at.imag),
                xytext=(8, -10),
                textcoords="offset points",
                fontsize=7,
                color="C3",
            )


def _mark_moves(ax, poles: dict, box) -> None:
    """In the zoom, each plant pole's move from open (x) to closed loop, its closed-loop
    frequency and damping written beside it."""
    rows, fs = poles["rows"], poles["fs"]
    x0, x1, y0, y1 = box
    for j in np.flatnonzero(rows["kind"] == "structure"):
        a = np.exp(continuous_pole(rows["open_loop_freq_hz"][j], rows["open_loop_zeta"][j]) / fs)
        b = complex(rows["z"][j])
        if not (x0 < b.real < x1 and y0 < b.imag < y1):
            continue
        arrow = {"arrowstyle": "->", "color": "0.3", "lw": 0.7}
        ax.annotate("", (b.real, b.imag), (a.real, a.imag), arrowprops=arrow)
        ax.annotate(
            f"{rows['open_loop_freq_hz'][j]:.1f} Hz: ζ {rows['open_loop_zeta'][j]:.3f}"
            f" → {rows['zeta'][j]:.3f}",
            (b.real, b.imag),
            xytext=(-6, 6),
            textcoords="offset points",
            ha="right",
            fontsize=7,
            color=COLOURS["structure"],
        )


def draw_zplane(sources, options) -> Figure:
    """The sampled closed loop on a z-plane grid: the whole plane and a zoom near z = 1, every
    closed-loop eigenvalue (+, structure and filter in their colours), the open-loop poles (x),
    modes above Nyquist ringed; each ``--overlay`` file's poles in its own markers."""
    needed = "plot --kind zplane"
    loops = [_loop_poles(s.file, needed) for s in sources]
    main = loops[0]
    fs = main["fs"]
    filters_hz = sources[0].file.item("discretize", "filters/freq_hz", needed)
    fig = Figure(figsize=(13, 7.2), layout="constrained")
    whole, zoom = fig.subplots(1, 2, width_ratios=[1, 1])
    z_grid(whole, fs, [k * fs / 20 for k in range(1, 11)], GRID_ZETAS, (-1.15, 1.15, -1.15, 1.15))
    whole.set_aspect("equal")
    box = _zoom(zoom, main, filters_hz)
    for i, (source, poles) in enumerate(zip(sources, loops)):
        suffix = f", {source.label}" + (f" at {poles['fs']:g} Hz" if poles["fs"] != fs else "")
        _draw_loop(whole, poles, i, suffix if len(sources) > 1 else "")
        _draw_loop(zoom, poles, i, None)
    _mark_moves(zoom, main, box)
    zoom.set_title(
        "near z = 1, where the controlled modes crowd (upper half, Re z stretched)", fontsize=10
    )
    whole.indicate_inset_zoom(zoom, edgecolor="0.3")
    whole.set_title(
        f"the whole z-plane (frequency curves every fs / 20 = {fs / 20:g} Hz)", fontsize=10
    )
    apply_limits(whole, options)
    rows = main["rows"]
    under = int(np.sum(rows["undersampled"] & (rows["kind"] == "structure")))
    fig.suptitle(
        options.title
        or f"Sampled closed loop at fs = {fs:g} Hz on the {main['plant']} plant: all "
        f"{main['z'].size} eigenvalues, open loop x against closed loop +"
        + (f", {under} modes above Nyquist" if under else "")
    )
    handles, labels = whole.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 4), fontsize=8)
    return fig


# --------------------------------------------------------------------------------------------
# spillover


def draw_spillover(sources, options) -> Figure:
    """The sampled loop's whole-band report (``/discretize/<plant>/spillover``), drawn as the
    continuous loop's (:func:`ppftool.plotting.design.draw_report`): per mode its peak change
    (bars, targeted green, amplified red with their value) over its damping open against
    closed."""
    from ppftool.plotting.design import REPORT_KEYS, draw_report

    needed = "plot --kind spillover"
    tables = []
    for source in sources:
        plant = source.file.item("discretize", "plant", needed)
        paths = [f"{plant}/spillover/{k}" for k in REPORT_KEYS]
        tables.append(dict(zip(REPORT_KEYS, source.file.items("discretize", paths, needed))))
    record = _prediction(sources[0].file, needed)
    fs = float(sources[0].file.item("discretize", "fs", needed))
    title = (
        f"Sampled loop at {fs:g} Hz, whole band mode by mode: largest rise "
        f"{float(record['max_amplification_db']):+.1f} dB at "
        f"{float(record['max_amplification_hz']):.3g} Hz ({sources[0].label})"
    )
    return draw_report(tables, sources, options, title)


# --------------------------------------------------------------------------------------------
# sweep


def _sweep(file) -> dict:
    """The ``/discretize/sweep`` group; a StageFileError (exit 1) saying ``--sweep-fs`` makes
    it when the file has none."""
    from ppftool.errors import StageFileError

    group = file.require("discretize", "plot --kind sweep")
    if "sweep" not in group:
        raise StageFileError(
            f"plot --kind sweep needs /discretize/sweep, which {file.name} lacks (written by "
            "'ppftool discretize --sweep-fs LO:HI:N')"
        )
    return group["sweep"]


def _sweep_poles(sweep: dict, k: int) -> dict:
    """The z-plane at the sweep's ``k``-th rate from its rows, as :func:`_loop_poles` gives a
    file's: every row's closed-loop pole ``exp(s / fs)`` (of its ``freq_hz``, ``zeta``) and
    conjugate, the plant's open-loop poles (the filters' are not stored per rate)."""
    fs = float(sweep["fs"][k])
    kind = np.asarray(sweep["kind"], dtype=str)
    z = np.exp(continuous_pole(sweep["freq_hz"][k], sweep["zeta"][k]) / fs)
    structure = kind == "structure"
    s_open = continuous_pole(
        sweep["open_loop_freq_hz"][structure], sweep["open_loop_zeta"][structure]
    )
    mirrored = np.abs(z.imag) > 0
    return {
        "fs": fs,
        "z": np.concatenate([z, np.conj(z[mirrored])]),
        "kind": np.concatenate([kind, kind[mirrored]]),
        "open_structure": _pair(np.exp(s_open / fs)),
        "open_filter": np.zeros(0, complex),
        "rows": {
            "z": z,
            "undersampled": np.asarray(sweep["undersampled"][k], dtype=bool),
            "freq_hz": np.asarray(sweep["freq_hz"][k]),
        },
    }


#: Markers of the sweep's rows in turn, so that rows of like colours still differ.
ROW_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">")


def row_colours(n: int) -> list:
    """``n`` distinct colours: tab10's, Dark2's, then Set1's (27), else a rainbow."""
    from matplotlib import colormaps

    names = ("tab10", "Dark2", "Set1")
    palette = [c for name in names for c in colormaps[name].colors]
    if n <= len(palette):
        return palette[:n]
    return [colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def draw_sweep(sources, options) -> Figure:
    """The sampled loop against the loop rate (``--sweep-fs``): the z-plane at the sweep's first
    and last rates, and every pole row's closed-loop damping against the rate (each row its own
    colour, structure solid and filters dashed; ``--overlay`` files dotted), the file's own rate
    and the maps' rates marked."""
    sweeps = [_sweep(s.file) for s in sources]
    main = sweeps[0]
    fig = Figure(figsize=(15, 11), layout="constrained")
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1])
    maps = [fig.add_subplot(grid[0, i]) for i in range(3)]
    filters_hz = sources[0].file.item("discretize", "filters/freq_hz", "plot --kind sweep")
    for ax, k, name in zip(maps, (0, len(main["fs"]) - 1), ("first", "last")):
        poles = _sweep_poles(main, k)
        fs = poles["fs"]
        z_grid(ax, fs, [j * fs / 10 for j in range(1, 6)], GRID_ZETAS[::2], (-1.1, 1.1, -1.1, 1.1))
        ax.set_aspect("equal")
        _draw_loop(ax, poles, 0, "" if name == "first" else None, true_hz=False)
        ax.set_title(
            f"z-plane at {fs:g} Hz, the sweep's {name} rate (max |z| "
            f"{float(main['max_abs_z'][k]):.4f})",
            fontsize=9,
        )
    # the fastest rate's crowd near z = 1, as the zplane figure's zoom
    _zoom(maps[2], poles, filters_hz)
    _draw_loop(maps[2], poles, 0, None)
    maps[1].indicate_inset_zoom(maps[2], edgecolor="0.3")
    maps[2].set_title(f"near z = 1 at {fs:g} Hz (upper half, Re z stretched)", fontsize=9)
    damping = fig.add_subplot(grid[1, :])
    for i, (source, sweep) in enumerate(zip(sources, sweeps)):
        kind = np.asarray(sweep["kind"], dtype=str)
        colours = row_colours(kind.size)
        suffix = f", {source.label}" if len(sources) > 1 else ""
        for j in range(kind.size):
            ls = ("-", "--")[kind[j] == "filter"] if i == 0 else (":", "-.")[kind[j] == "filter"]
            damping.semilogy(
                sweep["fs"],
                sweep["zeta"][:, j],
                ls=ls,
                color=colours[j],
                lw=1.3 if i == 0 else 1.0,
                marker=ROW_MARKERS[j % len(ROW_MARKERS)],
                ms=4,
                markevery=max(1, len(sweep["fs"]) // 8),
                mfc="none" if i else colours[j],
                label=f"{kind[j]} {sweep['open_loop_freq_hz'][j]:.1f} Hz{suffix}",
            )
    fs = float(sources[0].file.item("discretize", "fs", "plot --kind sweep"))
    damping.axvline(fs, color="k", lw=0.8, ls=":", label=f"this file's loop rate, {fs:g} Hz")
    damping.set_xlabel("loop rate fs, Hz")
    damping.set_ylabel("closed-loop damping ratio ζ (from ln z / Ts)")
    damping.grid(True, which="both", alpha=0.3)
    damping.set_title("each closed-loop pole's damping against the loop rate", fontsize=10)
    apply_limits(damping, options)
    # beside the axes, so it covers no curve
    damping.legend(
        loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, ncols=1 + kind.size // 24
    )
    handles, labels = maps[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=8)
    fig.suptitle(
        options.title
        or f"The sampled closed loop at {len(main['fs'])} rates from {main['fs'][0]:g} to "
        f"{main['fs'][-1]:g} Hz ({sources[0].file.item('discretize', 'method', 'plot')})"
    )
    return fig
