"""Figures from stage data. Only draws: every number comes computed from the stage modules.

Each ``draw_<stage>`` takes that stage's figure data and returns a matplotlib Figure;
``figure_bytes`` renders it as png, pdf or svg for the command line to write atomically.
"""

import io

import matplotlib

matplotlib.use("Agg")  # files only; no display is ever needed

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FORMATS = ("png", "pdf", "svg")


def _db(h):
    return 20 * np.log10(np.abs(h))


def _phase_deg(h):
    return np.degrees(np.unwrap(np.angle(h)))


def draw_model(data) -> plt.Figure:
    """Magnitude and phase of control->sensor and disturbance->sensor, with the mode table."""
    fig = plt.figure(figsize=(11, 7), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[3, 1])
    mag = fig.add_subplot(grid[0, 0])
    phase = fig.add_subplot(grid[1, 0], sharex=mag)
    for h, label in (
        (data.control, "control -> sensor"),
        (data.disturbance, "disturbance -> sensor"),
    ):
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
    mag.set_title("Analytic beam model")
    table = fig.add_subplot(grid[:, 1])
    table.axis("off")
    rows = [
        [str(i + 1), f"{f:.1f}", f"{z:.4f}"]
        for i, (f, z) in enumerate(zip(data.mode_freq_hz, data.mode_zeta))
    ]
    drawn = table.table(cellText=rows, colLabels=["mode", "Hz", "zeta"], loc="upper center")
    drawn.auto_set_font_size(False)
    drawn.set_fontsize(8)
    return fig


def figure_bytes(fig: plt.Figure, fmt: str) -> bytes:
    """Render ``fig`` as ``fmt`` (png, pdf or svg) and release it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=120)
    plt.close(fig)
    return buffer.getvalue()
