"""The ``/model`` stage's figure: ``frf``, the sensor's response to each input (magnitude and
phase) with the mode table, for the file and each ``--overlay``."""

from matplotlib.figure import Figure

from ppftool.model import group_figure_data
from ppftool.model_imported import is_imported_model
from ppftool.plotting.common import (
    apply_limits,
    line_label,
    phase_axis,
    phase_deg,
    phase_line,
    place_legend,
    plain_log_ticks,
    source_style,
)
from ppftool.units import db

_KEYS = ("A", "B", "C", "D", "freq_hz", "zeta", "zeros")
_PATHS = (("control", "control -> sensor", "C0"), ("disturbance", "disturbance -> sensor", "C1"))


def draw_frf(sources, options) -> Figure:
    """Magnitude and phase of control -> sensor and disturbance -> sensor (a plant with the
    control input alone: that path alone), a grey line and number at each mode of the first
    file, and the mode table of every file.

    Parameters
    ----------
    sources : list of ppftool.plotting.Source
        The file asked for, then each ``--overlay`` file (dashed, dotted, ...).
    options : ppftool.plotting.PlotOptions
        ``unwrap`` (phase wrapped to +-180 degrees by default), ``xlim`` (Hz), ``ylim`` (dB),
        ``title``.
    """
    fig = Figure(figsize=(11, 7), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[3, 1])
    mag = fig.add_subplot(grid[0, 0])
    phase = fig.add_subplot(grid[1, 0], sharex=mag)
    tables, references = [], {}
    for i, source in enumerate(sources):
        source.file.items("model", _KEYS, "plot of /model")
        data = group_figure_data(source.file.groups["model"])
        tables.append((data.mode_freq_hz, data.mode_zeta))
        for name, what, colour in _PATHS:
            h = getattr(data, name)
            if h is None:
                continue
            style = {"color": colour, "lw": 1.0, **source_style(i)}
            mag.semilogx(data.freq_hz, db(h), label=line_label(what, sources, i), **style)
            # every file's phase wrapped about the first file's DC phase, to compare
            reference = references.setdefault(name, h)
            drawn = phase_line(phase_deg(h, options.unwrap, reference=reference))
            phase.semilogx(data.freq_hz, drawn, **style)
    mag.tick_params(labelbottom=False)  # the phase's frequency axis below is theirs
    mag.set_ylabel("magnitude, dB (V/V)")
    phase_axis(phase, options.unwrap)
    phase.set_xlabel("frequency, Hz")
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
        plain_log_ticks(ax.xaxis)
    imported = is_imported_model(sources[0].file.groups["model"])
    default = "Imported plant" if imported else "Analytic beam model"
    title = options.title or f"{default}: the sensor's response to each input"
    mag.set_title(title, pad=14)  # above the mode numbers
    apply_limits(mag, options)
    _mark_modes(mag, tables[0][0])
    place_legend(mag)
    _mode_table(fig.add_subplot(grid[:, 1]), tables, [s.label for s in sources])
    return fig


def _mark_modes(ax, freq_hz) -> None:
    """A grey line at each mode in the axes' x range, numbered along the top (1 is the first
    mode)."""
    top = ax.get_xaxis_transform()  # x in data, y in axes fraction
    low, high = ax.get_xlim()
    for n, f in enumerate(freq_hz, start=1):
        if not low <= f <= high:
            continue
        ax.axvline(f, color="0.8", lw=0.6, zorder=0)
        ax.text(f, 1.0, str(n), transform=top, ha="center", va="bottom", fontsize=7, color="0.4")


def _mode_table(ax, tables, labels) -> None:
    """Each mode's frequency and damping; with overlays, a column pair per file, numbered
    as the caption names the files."""
    ax.axis("off")
    rows = max(len(freq) for freq, _ in tables)
    if rows == 0:  # a plant without an oscillatory pole (an imported one may have none)
        ax.text(0.5, 0.95, "no oscillatory mode", ha="center", va="top")
        return
    several = len(tables) > 1
    header = ["mode"]
    for k in range(len(tables)):
        header += [f"Hz ({k + 1})", f"zeta ({k + 1})"] if several else ["Hz", "zeta"]
    cells = []
    for n in range(rows):
        row = [str(n + 1)]
        for freq, zeta in tables:
            row += [f"{freq[n]:.1f}", f"{zeta[n]:.4f}"] if n < len(freq) else ["", ""]
        cells.append(row)
    drawn = ax.table(cellText=cells, colLabels=header, loc="upper center")
    drawn.auto_set_font_size(False)
    drawn.set_fontsize(8 if not several else 7)
    if several:
        caption = "\n".join(f"({k + 1}) {label}" for k, label in enumerate(labels))
        ax.text(0.0, 0.0, caption, ha="left", va="bottom", fontsize=8, transform=ax.transAxes)
