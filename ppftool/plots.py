"""Figures from stage data. Only draws: every number comes computed from the stage modules.

Each ``draw_<stage>`` takes that stage's figure data and returns a
:class:`matplotlib.figure.Figure`; ``figure_bytes`` renders it as png, pdf or svg for the command
line to write atomically. Figures are built without pyplot: importing this module or drawing
never changes matplotlib's backend or pyplot's list of open figures, so a notebook keeps its own
(a Figure shows in a notebook as the last value of a cell).
"""

import io

import numpy as np
from matplotlib.figure import Figure

from ppftool.units import db as _db

FORMATS = ("png", "pdf", "svg")
"""The file formats :func:`figure_bytes` (and ``ppftool plot``) write."""


def _phase_deg(h):
    return np.degrees(np.unwrap(np.angle(h)))


def draw_model(data, title: str = "Analytic beam model") -> Figure:
    """Magnitude and phase of control->sensor and disturbance->sensor, with the mode table.

    Parameters
    ----------
    data : ppftool.model.ModelFigureData
        ``freq_hz`` and the two FRFs ``control``, ``disturbance`` on it (``disturbance`` None:
        a plant with the control input alone, drawn alone); ``mode_freq_hz`` and ``mode_zeta``
        for the lines at the modes and the table.
    title : str
        What the plant is (``"Imported plant"`` for an imported ``/model``).

    Returns
    -------
    matplotlib.figure.Figure
        Magnitude and phase axes on the left, the mode table on the right; the other
        ``draw_*`` functions return a Figure the same way.
    """
    fig = Figure(figsize=(11, 7), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[3, 1])
    mag = fig.add_subplot(grid[0, 0])
    phase = fig.add_subplot(grid[1, 0], sharex=mag)
    for h, label in (
        (data.control, "control -> sensor"),
        (data.disturbance, "disturbance -> sensor"),
    ):
        if h is None:
            continue
        mag.semilogx(data.freq_hz, _db(h), label=label, lw=1)
        phase.semilogx(data.freq_hz, _phase_deg(h), lw=1)
    for f in data.mode_freq_hz:
        mag.axvline(f, color="0.85", lw=0.6, zorder=0)
    mag.set_ylabel("magnitude, dB (V/V)")
    mag.legend(loc="lower left")
    mag.grid(True, which="both", alpha=0.3)
    phase.set_ylabel("phase, degrees")
    phase.set_xlabel("frequency, Hz")
    phase.grid(True, which="both", alpha=0.3)
    mag.set_title(title)
    table = fig.add_subplot(grid[:, 1])
    table.axis("off")
    rows = [
        [str(i + 1), f"{f:.1f}", f"{z:.4f}"]
        for i, (f, z) in enumerate(zip(data.mode_freq_hz, data.mode_zeta))
    ]
    if not rows:  # a plant without an oscillatory pole (an imported one may have none)
        table.text(0.5, 0.95, "no oscillatory mode", ha="center", va="top")
        return fig
    drawn = table.table(cellText=rows, colLabels=["mode", "Hz", "zeta"], loc="upper center")
    drawn.auto_set_font_size(False)
    drawn.set_fontsize(8)
    return fig


def figure_bytes(fig: Figure, fmt: str) -> bytes:
    """The figure rendered as ``fmt`` (png, pdf or svg) at 120 dpi, through its own canvas.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> figure_bytes(Figure(figsize=(1, 1)), "png")[:4]
    b'\\x89PNG'
    """
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=120)
    return buffer.getvalue()


def _phase_about_dc(h, reference):
    """Phase in degrees wrapped to +-180 about the DC phase (0 or 180) of ``reference``."""
    centre = 180.0 if np.real(reference[: max(1, len(reference) // 50)]).mean() < 0 else 0.0
    return (np.degrees(np.angle(h)) - centre + 180.0) % 360.0 - 180.0 + centre


def draw_measure(freq_hz, H, coherence, model_H=None, coherence_given: bool = True) -> Figure:
    """Measured FRF magnitude, phase and coherence (thesis Fig. 5.5), with the model's FRF
    overlaid when given (Fig. 5.7's comparison).

    Parameters
    ----------
    freq_hz, H, coherence : ndarray
        The ``/measure`` lines (any spacing), the FRF estimate and the coherence.
    model_H : ndarray, optional
        The analytic model's FRF on ``freq_hz``, drawn dashed.
    coherence_given : bool
        False for an imported FRF whose file had no coherence (``coherence`` is ones): the
        coherence axis says so.
    """
    fig = Figure(figsize=(10, 8), layout="constrained")
    mag, phase, coh = fig.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1.3])
    mag.semilogx(freq_hz, _db(H), lw=0.8, label="measured (H1)")
    phase.semilogx(freq_hz, _phase_about_dc(H, H), lw=0.8)
    if model_H is not None:
        mag.semilogx(freq_hz, _db(model_H), lw=0.8, ls="--", label="analytic model")
        phase.semilogx(freq_hz, _phase_about_dc(model_H, H), lw=0.8, ls="--")
        mag.legend(loc="lower right")
    coh.semilogx(freq_hz, coherence, lw=0.8, color="C2")
    mag.set_ylabel("magnitude, dB (V/V)")
    phase.set_ylabel("phase, degrees")
    coh.set_ylabel("coherence" if coherence_given else "coherence\n(not in the file)")
    coh.set_xlim(max(freq_hz[0], 1.0), freq_hz[-1])
    coh.set_ylim(0, 1.05)
    coh.set_xlabel("frequency, Hz")
    for ax in (mag, phase, coh):
        ax.grid(True, which="both", alpha=0.3)
    mag.set_title("Drive-point FRF, control patch -> strain bridge")
    return fig


def draw_design(data) -> Figure:
    """Each design step's root locus with the chosen point (Figs 3.5, 6.1, 6.3), and the
    disturbance -> sensor FRF with the loop open and closed.

    Parameters
    ----------
    data : ppftool.design_figure.DesignFigureData
        ``steps`` (each the ``/design/steps/step<k>`` record: the locus ``poles`` per gain and
        branch, their ``kinds``, the targeted branches, the ``chosen_poles`` and gains), and the
        open- and closed-loop FRFs on ``freq_hz``.
    """
    n = len(data.steps)
    fig = Figure(figsize=(5 * max(n, 2), 9), layout="constrained")
    grid = fig.add_gridspec(2, max(n, 2))
    for i, step in enumerate(data.steps):
        ax = fig.add_subplot(grid[0, i])
        poles = step["poles"]
        kinds = list(step["kinds"])
        targeted = {int(step["structure_branch"]), int(step["filter_branch"])}
        top = 1.6 * max(step["freq_hz"], step["target_hz"]) * 2 * np.pi
        for j in range(poles.shape[1]):
            branch = poles[:, j]
            if branch[0].imag <= 0 or branch[0].imag > top:
                continue
            style = dict(lw=1.6) if j in targeted else dict(lw=0.7, alpha=0.6)
            color = "C1" if kinds[j] == "filter" else "C0"
            ax.plot(branch.real, branch.imag / (2 * np.pi), color=color, **style)
            ax.plot(branch[0].real, branch[0].imag / (2 * np.pi), "x", color=color, ms=6)
        chosen = step["chosen_poles"]
        shown = (chosen.imag > 0) & (chosen.imag < top)
        ax.plot(chosen[shown].real, chosen[shown].imag / (2 * np.pi), "+k", ms=9, mew=1.5)
        ax.set_xlabel("real part, 1/s")
        ax.set_ylabel("imaginary part, Hz")
        ax.set_title(
            f"step {i + 1}: filter {step['freq_hz']:.1f} Hz, zeta {step['zeta']:.2f}\n"
            f"gain {step['chosen_gain']:.3g} (coalescence {step['coalescence_gain']:.3g})",
            fontsize=9,
        )
        ax.grid(True, alpha=0.3)
    frf = fig.add_subplot(grid[1, :])
    frf.semilogx(data.freq_hz, _db(data.open_loop), lw=0.9, label="open loop")
    frf.semilogx(data.freq_hz, _db(data.closed_loop), lw=0.9, label="closed loop (predicted)")
    frf.set_xlabel("frequency, Hz")
    frf.set_ylabel(f"{data.disturbance} -> sensor, dB (V/V)")
    frf.grid(True, which="both", alpha=0.3)
    frf.legend()
    return fig


def draw_run(t, y, u, t_on, frf=None) -> Figure:
    """The sensor and control time histories with the switch-on marked (Figs 6.2, 6.4-6.6), and
    for a random run the open- vs closed-loop disturbance -> sensor FRF (Fig. 6.7).

    Parameters
    ----------
    t, y, u : ndarray
        Time, s; the sensor and the control, V.
    t_on : float or None
        The controller's switch-on time (``None``: never on, no mark).
    frf : (freq_hz, open, closed), optional
        The disturbance -> sensor FRF before and after switch-on, for a third panel.
    """
    rows = 3 if frf is not None else 2
    fig = Figure(figsize=(10, 3 * rows + 1), layout="constrained")
    axes = fig.subplots(rows, 1)
    axes[0].plot(t, y, lw=0.5)
    axes[0].set_ylabel("sensor, V")
    axes[1].plot(t, u, lw=0.5, color="C1")
    axes[1].set_ylabel("control, V")
    axes[1].set_xlabel("time, s")
    for ax in axes[:2]:
        if t_on is not None:
            ax.axvline(t_on, color="k", ls="--", lw=0.8, label="control on")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title("Sampled closed loop")
    if frf is not None:
        freq, open_loop, closed = frf
        axes[2].semilogx(freq, _db(open_loop), lw=0.8, label="open loop (before)")
        axes[2].semilogx(freq, _db(closed), lw=0.8, label="closed loop (after)")
        axes[2].set_xlabel("frequency, Hz")
        axes[2].set_ylabel("disturbance -> sensor, dB")
        axes[2].grid(True, which="both", alpha=0.3)
        axes[2].legend()
    return fig


def draw_identify(freq_hz, H, H_fit, poles, zeros, fmin, fmax) -> Figure:
    """Measured against fitted FRF with the identified poles and zeros marked (Fig. 5.6).

    Parameters
    ----------
    freq_hz, H : ndarray
        The measured FRF.
    H_fit : ndarray
        The identified model's FRF on ``freq_hz``.
    poles, zeros : ndarray of complex
        Identified poles and zeros, rad/s (marked at ``|s| / 2 pi``).
    fmin, fmax : float
        The fitted band, Hz: only it is drawn.
    """
    fig = Figure(figsize=(10, 7), layout="constrained")
    mag, phase = fig.subplots(2, 1, sharex=True)
    band = (freq_hz >= fmin) & (freq_hz <= fmax)
    f = freq_hz[band]
    mag.semilogx(f, _db(H[band]), lw=0.8, label="measured")
    mag.semilogx(f, _db(H_fit[band]), lw=0.9, ls="--", label="identified model")
    phase.semilogx(f, _phase_about_dc(H[band], H[band]), lw=0.8)
    phase.semilogx(f, _phase_about_dc(H_fit[band], H[band]), lw=0.9, ls="--")
    for p in np.abs(poles) / (2 * np.pi):
        mag.axvline(p, color="C3", lw=0.6, alpha=0.7)
    for z in np.abs(zeros) / (2 * np.pi):
        mag.axvline(z, color="C2", lw=0.6, ls=":", alpha=0.9)
    mag.plot([], [], color="C3", lw=0.6, label="poles")
    mag.plot([], [], color="C2", lw=0.6, ls=":", label="zeros")
    mag.set_ylabel("magnitude, dB (V/V)")
    mag.legend(loc="lower right")
    phase.set_ylabel("phase, degrees")
    phase.set_xlabel("frequency, Hz")
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    mag.set_title("Identified pole/zero pairs against the measured FRF")
    return fig


def _z_plane(ax, title, open_loop=None, zeros=None, filter_poles=None, closed_loop=None):
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    ax.plot(circle.real, circle.imag, color="0.5", lw=0.8)
    if open_loop is not None:
        ax.plot(open_loop.real, open_loop.imag, "x", color="C0", ms=6, label="open-loop poles")
    if filter_poles is not None:
        ax.plot(filter_poles.real, filter_poles.imag, "x", color="C1", ms=6, label="filter poles")
    if zeros is not None and len(zeros):
        shown = zeros[np.abs(zeros) < 12]
        ax.plot(shown.real, shown.imag, "o", mfc="none", color="C2", ms=6, label="zeros")
    if closed_loop is not None:
        ax.plot(closed_loop.real, closed_loop.imag, "+", color="k", ms=8, label="closed loop")
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.grid(True, alpha=0.3)
    ax.set_title(title, fontsize=10)


def draw_discretize(prediction: dict, fs: float, sweep: dict | None = None) -> Figure:
    """The z-plane closed-loop poles with the unit circle; with a sweep, the pole maps at two
    rates (Figs 3.7, 3.8) and each pole's equivalent damping against fs.

    Parameters
    ----------
    prediction : dict
        A ``/discretize`` prediction group (``identified`` or ``truth``): its ``closed_loop``
        table's ``z`` and ``kind``.
    fs : float
        The loop rate, Hz, for the title.
    sweep : dict, optional
        The ``/discretize/sweep`` group: ``maps/map<k>`` (poles and zeros at a rate), and
        ``fs``, ``kind``, ``zeta``, ``open_loop_freq_hz`` of each pole row against the rate.
    """
    if sweep is None:
        fig = Figure(figsize=(7, 7), layout="constrained")
        ax = fig.subplots()
        z = prediction["closed_loop"]["z"]
        kinds = prediction["closed_loop"]["kind"]
        structure, filters = z[kinds == "structure"], z[kinds == "filter"]
        _z_plane(
            ax,
            f"Sampled closed loop at {fs:g} Hz (upper half plane rows)",
            closed_loop=structure,
            filter_poles=None,
        )
        ax.plot(filters.real, filters.imag, "+", color="C1", ms=9, label="closed loop (filter)")
        ax.legend(loc="lower left", fontsize=8)
        return fig
    maps = [sweep["maps"][k] for k in sorted(sweep["maps"], key=lambda k: int(k[3:]))]
    fig = Figure(figsize=(13, 9), layout="constrained")
    grid = fig.add_gridspec(2, max(len(maps), 2))
    for i, m in enumerate(maps[:2]):
        _z_plane(
            fig.add_subplot(grid[0, i]),
            f"z-plane at {m['fs']:g} Hz",
            m["open_loop"],
            m["zeros"],
            m["filter_poles"],
            m["closed_loop"],
        )
    fig.axes[0].legend(loc="lower left", fontsize=8)
    damping = fig.add_subplot(grid[1, :])
    for j, kind in enumerate(sweep["kind"]):
        style = "-" if kind == "structure" else "--"
        damping.semilogy(
            sweep["fs"],
            sweep["zeta"][:, j],
            style,
            lw=0.9,
            label=f"{kind} {sweep['open_loop_freq_hz'][j]:.0f} Hz",
        )
    damping.set_xlabel("sampling rate, Hz")
    damping.set_ylabel("closed-loop damping ratio (z-plane)")
    damping.grid(True, which="both", alpha=0.3)
    damping.legend(fontsize=7, ncol=4)
    return fig
