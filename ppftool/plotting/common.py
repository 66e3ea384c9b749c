"""What every figure shares: the formats and rendering, the legend placed where it covers the
fewest data points, phase wrapped or unwrapped, each source's style and label, the options'
limits."""

import contextlib
import io
import warnings

import numpy as np

from ppftool.errors import ParameterError

FORMATS = ("png", "pdf", "svg")
"""The file formats :func:`figure_bytes` (and ``ppftool plot``) write."""

DEFAULT_DPI = 120
"""The resolution of raster figures unless ``--dpi`` says otherwise."""

MIN_DPI = 10
"""The coarsest ``--dpi`` taken: below about 6 dpi a label's font has no pixel size left
(FreeType refuses it)."""

MAX_DPI = 1200
"""The finest ``--dpi`` taken: a page-wide figure at 1200 dpi is already some 100 megapixels."""

INSIDE_SHARE = 0.01
"""The share of an axes' data points a legend may cover inside the axes; a legend that cannot
stay under it anywhere inside goes outside, to the axes' right."""


def figure_bytes(fig, fmt: str, dpi: int = DEFAULT_DPI) -> bytes:
    """The figure rendered as ``fmt`` (png, pdf or svg) at ``dpi``, through its own canvas.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> figure_bytes(Figure(figsize=(1, 1)), "png")[:4]
    b'\\x89PNG'
    """
    buffer = io.BytesIO()
    with layout_warnings_ignored():
        fig.savefig(buffer, format=fmt, dpi=dpi)
    return buffer.getvalue()


@contextlib.contextmanager
def layout_warnings_ignored():
    """Drawing without matplotlib's "constrained_layout not applied": narrow --xlim/--ylim can
    leave the layout no room; the figure is still drawn, and the warning (with its source line)
    is no message for a user. Every layout pass (a draw, a legend's placement, the render)
    runs inside it."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="constrained_layout not applied")
        yield


def phase_deg(h, unwrap: bool = False, reference=None) -> np.ndarray:
    """Phase in degrees: wrapped to +-180 about the DC phase (0 or 180) of ``reference``
    (default ``h``), or unwrapped.

    Examples
    --------
    >>> phase_deg(np.exp(1j * np.radians([0.0, 170.0, 190.0]))).round(6).tolist()
    [0.0, 170.0, -170.0]
    >>> phase_deg(np.exp(1j * np.radians([0.0, 170.0, 190.0])), unwrap=True).round(6).tolist()
    [0.0, 170.0, 190.0]
    """
    if unwrap:
        return np.degrees(np.unwrap(np.angle(h)))
    reference = h if reference is None else reference
    centre = 180.0 if np.real(reference[: max(1, len(reference) // 50)]).mean() < 0 else 0.0
    return (np.degrees(np.angle(h)) - centre + 180.0) % 360.0 - 180.0 + centre


def phase_line(phase: np.ndarray) -> np.ndarray:
    """``phase`` (degrees) to draw: NaN at each jump of more than 180 degrees, so that a
    wrapped phase is drawn without the vertical strokes of its wraps.

    Examples
    --------
    >>> phase_line(np.array([170.0, 179.0, -179.0, -170.0])).tolist()
    [170.0, 179.0, nan, -170.0]
    """
    drawn = np.array(phase, dtype=float)
    drawn[1:][np.abs(np.diff(phase)) > 180.0] = np.nan
    return drawn


def phase_axis(ax, unwrap: bool) -> None:
    """The phase axes' label and ticks, at multiples of 15, 30, 45, 90, 180 or 360 degrees
    (90 across a whole wrapped circle)."""
    from matplotlib.ticker import MaxNLocator

    ax.set_ylabel("phase, deg" + (" (unwrapped)" if unwrap else ""))
    ax.yaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1.5, 1.8, 3, 3.6, 4.5, 9]))


def plain_log_ticks(axis) -> None:
    """A logarithmic ``axis`` (``ax.xaxis``) labelled in plain numbers (20, 30, 100, not
    2 x 10^1), its minor ticks labelled too when it spans a decade or two."""
    from matplotlib.ticker import LogFormatter

    axis.set_major_formatter(LogFormatter())
    axis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))


def source_style(index: int) -> dict:
    """The line style of source ``index`` (0: the file asked for, then each ``--overlay``):
    solid first, then dashed, dotted, dash-dotted; colours are the figure's own."""
    return {"ls": ("-", "--", ":", "-.")[index % 4]}


def line_label(what: str, sources: list, index: int) -> str:
    """The legend label of a line ``what`` of source ``index``: ``what`` alone when one file
    is drawn, else followed by the file's label, so that the legend names the files.

    Examples
    --------
    >>> from ppftool.plotting import Source
    >>> line_label("measured", [Source("a.h5", None)], 0)
    'measured'
    >>> line_label("measured", [Source("a.h5", None), Source("b.h5", None)], 1)
    'measured, b.h5'
    """
    return what if len(sources) == 1 else f"{what}, {sources[index].label}"


def place_legend(ax, outside: bool | None = None, **options):
    """The axes' legend where it covers the fewest of the axes' data points.

    Inside the axes, matplotlib's ``best`` location, which counts the drawn vertices at each
    draw (so after the layout and the limits are final); when even the best place covers more
    than :data:`INSIDE_SHARE` of them (counted here on a draw of the figure as it stands), or
    ``outside`` is true, the legend goes outside the axes to their right (the constrained
    layout makes room). Call it after the data and the limits are set; ``options`` go to
    ``ax.legend``. Returns the legend (``None`` when nothing is labelled).
    """
    if "handles" not in options and not ax.get_legend_handles_labels()[0]:
        return None  # nothing labelled: no empty legend box
    legend = ax.legend(loc="best", **options)
    if outside is None:
        ax.figure.draw_without_rendering()
        points, covered = count_points(ax, legend.get_window_extent())
        outside = covered > INSIDE_SHARE * max(points, 1)
    if outside:
        legend.remove()
        legend = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0, **options)
    return legend


def count_points(ax, box) -> tuple[int, int]:
    """How many data points ``ax`` draws (the vertices of its lines and the offsets of its
    collections, in display coordinates), and how many of them fall in ``box`` (a display
    ``Bbox``)."""
    drawn = [line.get_transform().transform(line.get_xydata()) for line in ax.get_lines()]
    drawn += [c.get_offset_transform().transform(c.get_offsets()) for c in ax.collections]
    xy = np.concatenate([d.reshape(-1, 2) for d in drawn]) if drawn else np.empty((0, 2))
    xy = xy[np.isfinite(xy).all(axis=1)]
    inside = (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0)
    return len(xy), int(np.count_nonzero(inside & (xy[:, 1] <= box.y1)))


def apply_limits(ax, options) -> None:
    """``options.xlim`` and ``options.ylim`` on the figure's main axes ``ax``; with ``xlim``
    alone, the y of ``ax`` and of the axes sharing its x that scale themselves fitted to what
    is drawn in the new x range (matplotlib keeps the whole data's y).

    Raises
    ------
    ParameterError
        On ``xlim`` or ``ylim`` when a logarithmic axis is given a limit at or below zero.
    """
    for name, limits, scale in (
        ("xlim", options.xlim, ax.get_xscale()),
        ("ylim", options.ylim, ax.get_yscale()),
    ):
        if limits is not None and scale == "log" and limits[0] <= 0:
            message = f"this axis is logarithmic: expected limits above 0 (got {limits[0]:g})"
            raise ParameterError(name, message)
    if options.xlim is not None:
        ax.set_xlim(*options.xlim)
        for shared in ax.get_shared_x_axes().get_siblings(ax):
            if shared.get_autoscaley_on() and not (shared is ax and options.ylim is not None):
                _fit_y(shared, options.xlim)
    if options.ylim is not None:
        ax.set_ylim(*options.ylim)


def _fit_y(ax, xlim) -> None:
    """The y limits of ``ax`` around its data lines' points with x in ``xlim`` (5 % margins)."""
    ys = []
    for line in ax.get_lines():
        if line.get_transform() != ax.transData:  # a line across the axes (axvline, axhline)
            continue
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        ys.append(y[(x >= xlim[0]) & (x <= xlim[1]) & np.isfinite(y)])
    y = np.concatenate(ys) if ys else np.empty(0)
    if ax.get_yscale() == "log":
        y = y[y > 0]
    if y.size == 0 or y.min() == y.max():
        return
    if ax.get_yscale() == "log":
        low, high = np.log10(y.min()), np.log10(y.max())
        pad = 0.05 * (high - low)
        ax.set_ylim(10 ** (low - pad), 10 ** (high + pad))
    else:
        pad = 0.05 * (y.max() - y.min())
        ax.set_ylim(y.min() - pad, y.max() + pad)
