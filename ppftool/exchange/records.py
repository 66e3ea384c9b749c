"""``import records``: two recorded channels, excitation ``x`` and response ``y``, as a
``/measure`` group estimated exactly as ``measure`` estimates its own.

The records come from CSV (columns ``x``, ``y`` and optionally ``t``), ``.mat`` or ``.npz``
(variables ``x``, ``y`` and optionally ``fs``), ``.npy`` (an (n, 2) array ``[x, y]``) or UFF 58
time records (function type 1). H and the coherence are
:func:`ppftool.measure.estimate_frf`'s, with measure's settings and their validation, so the same
records and settings give ``measure``'s arrays to the last bit. The group is what ``measure
--save-time`` writes (``excitation = "recorded"``), plus the source attributes.

The sampling rate is ``fs`` when given (the file's rate and time axis are then not used; a note
says when they disagree by more than 1e-6); otherwise the file's (a CSV ``# fs = ...`` comment
line, a ``.mat``/``.npz`` variable ``fs``), else the abscissa's mean step (a CSV ``t`` column,
the UFF records' abscissa; uniform within 1 %), rounded to 6 significant digits as UFF ASCII
holds it. The default names (``x``, ``y``, ``t``, ``fs``) are found ignoring case. The default
``nperseg`` suits short records: the largest power of two that leaves at least eight Welch
averages at 50 % overlap, up to ``measure``'s 131072. The estimate must have at least
:data:`~ppftool.exchange.checks.MIN_LINES` lines, as an imported FRF must.
"""

import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ppftool.errors import DataError, Hint, ParameterError
from ppftool.exchange.checks import (
    MIN_LINES,
    is_whole_number,
    real_values,
    real_vector,
    require_finite,
)
from ppftool.exchange.csv_table import map_columns, read_csv_table
from ppftool.exchange.matfile import default_variables, read_variables, require_variables
from ppftool.exchange.provenance import (
    Imported,
    check_options_apply,
    file_format,
    read_source,
    source_attributes,
)
from ppftool.exchange.uff import read_uff58
from ppftool.measure import MeasureResult, MeasureSettings, estimate_frf, measure_record
from ppftool.units import is_finite_number

CSV_NAMES = ("x", "y", "t")
"""The names a CSV column can be given: excitation, response, time (s, optional)."""

VARIABLES = ("x", "y", "fs")
"""The default ``.mat``/``.npz`` variables: excitation, response, sampling rate (Hz, optional)."""

MIN_AVERAGES = 8
"""The default ``nperseg`` leaves at least this many Welch averages (50 % overlap)."""

RATE_RTOL = 1e-6
"""A given ``fs`` that differs from the file's rate by more than this (relative) gets a note."""

_UNIFORM_RTOL = 0.01  # a sampled abscissa may be printed to few digits


class _Channels(NamedTuple):
    """The two channels as a file gives them, with its sampling rate or time axis if it has
    one."""

    x: np.ndarray
    y: np.ndarray
    used: dict  # the choices made, for the parameters attribute
    fs: float | None = None  # the rate the file states
    fs_source: str = ""  # where fs (or the abscissa) came from, for the notes
    abscissa: np.ndarray | None = None  # the file's sample times, s, when it states no fs
    position: Callable[[int], str] | None = None  # where a sample time is, for messages


def default_nperseg(n_samples: int) -> int:
    """The default Welch segment for a record of ``n_samples``: the largest power of two with
    at least :data:`MIN_AVERAGES` averages at 50 % overlap, at most ``measure``'s default.

    Examples
    --------
    >>> default_nperseg(10_000), default_nperseg(2_000_000), default_nperseg(20)
    (2048, 131072, 8)
    """
    top = 2 * n_samples / (MIN_AVERAGES + 1)
    power = 2 ** int(np.floor(np.log2(max(top, 8))))
    return int(min(max(power, 8), MeasureSettings().nperseg))


def read_records(
    path: str,
    fmt: str | None = None,
    *,
    fs: float | None = None,
    columns: Mapping[str, str] | None = None,
    variables: Sequence[str] | None = None,
    x_record: int | None = None,
    y_record: int | None = None,
    nperseg: int | None = None,
    overlap: float = 0.5,
    window: str = "hann",
    estimator: str = "H1",
    fmax: float | None = None,
    data: bytes | None = None,
) -> Imported:
    """Read two recorded channels and estimate their FRF into a ``/measure`` group.

    Parameters
    ----------
    path : str
        The file.
    fmt : {"csv", "mat", "npy", "npz", "uff"}, optional
        Its format; by default from the suffix.
    fs : float, optional
        Sampling rate, Hz; by default the file's (see the module's note). Given, it wins over
        the file's rate and time axis.
    columns : mapping of str to str, optional
        CSV: ppftool name (``x``, ``y``, ``t``) to the file's column name.
    variables : sequence of str, optional
        ``.mat``/``.npz``: the excitation, response and optionally rate variables (default
        :data:`VARIABLES`, the rate optional unless named).
    x_record, y_record : int, optional
        UFF: the excitation and response records, 1-based among the time records (default the
        first two).
    nperseg, overlap, window, estimator, fmax
        As for ``measure`` (:class:`ppftool.measure.MeasureSettings`); ``nperseg`` defaults to
        :func:`default_nperseg` of the record's length.
    data : bytes, optional
        The file's content, already read (``path`` then only names it); by default the file is
        read.

    Returns
    -------
    Imported
        ``stage = "measure"``; the notes say where fs came from when it was not given, and when
        a given fs differs from the file's.

    Raises
    ------
    ParameterError
        On ``format``, ``fs`` (none given and none in the file), ``columns``, ``variables``,
        ``x_record``, ``y_record``, or a setting ``measure`` refuses.
    DataError
        Naming the file: unreadable, non-numeric or non-finite samples, channels of different
        lengths, complex samples, an uneven time column or abscissa (without ``fs``), too few
        UFF time records, fewer than :data:`~ppftool.exchange.checks.MIN_LINES` lines.

    Examples
    --------
    >>> import os, tempfile
    >>> rng = np.random.default_rng(1)
    >>> x = rng.standard_normal(4096)
    >>> y = np.convolve(x, [0.5, 0.25])[: x.size]
    >>> path = os.path.join(tempfile.mkdtemp(), "rec.npy")
    >>> np.save(path, np.column_stack([x, y]))
    >>> m = read_records(path, fs=1000.0).record
    >>> m["nperseg"], m["n_averages"], m["excitation"], round(abs(complex(m["H"][0])), 3)
    (512, 15, 'recorded', 0.75)
    """
    if fs is not None and not (is_finite_number(fs) and fs > 0):
        raise ParameterError("fs", f"must be a positive number of Hz (got {fs!r})")
    kind = file_format(path, fmt, ("csv", "mat", "npy", "npz", "uff58"))
    check_options_apply(
        kind,
        path,
        {
            "columns": (columns, ("csv",)),
            "variables": (variables, ("mat", "npz")),
            "x_record": (x_record, ("uff58",)),
            "y_record": (y_record, ("uff58",)),
        },
    )
    raw = read_source(path, kind, data)
    if kind == "csv":
        read = _from_csv(path, raw, columns)
    elif kind in ("mat", "npz"):
        read = _from_variables(path, raw, kind, variables)
    elif kind == "npy":
        read = _from_npy(path, raw)
    else:
        read = _from_uff(path, raw, x_record, y_record)
    x, y = read.x, read.y
    if fs is None:
        fs = _file_rate(read, path)
        notes = (f"fs = {fs:g} Hz from {read.fs_source}",)
    else:
        notes = _rate_notes(read, float(fs), path)
    n = x.size
    segment = default_nperseg(n) if nperseg is None else nperseg
    if is_whole_number(segment) and segment > n:
        raise ParameterError(
            "nperseg", f"{segment} samples is longer than the records ({n} samples in {path})"
        )
    settings = replace(
        MeasureSettings(),
        fs=float(fs),
        duration=n / float(fs),
        nperseg=segment,
        overlap=overlap,
        window=window,
        estimator=estimator,
        fmax=fmax,
    )
    settings.validate()
    if settings.n_lines < MIN_LINES:
        raise DataError(
            f"{_braced(path)}: the estimate would have {settings.n_lines} frequency line(s) up to "
            f"{settings.fmax_hz:g} Hz ({settings.nperseg}-sample segments at {settings.fs:g} Hz); "
            f"an FRF needs at least {MIN_LINES}: give a longer {{nperseg}} or longer records",
            nperseg=Hint("nperseg"),
        )
    freq_hz, H, coherence, n_averages = estimate_frf(x, y, settings)
    result = MeasureResult(
        freq_hz=freq_hz,
        H=H,
        coherence=coherence,
        fs=settings.fs,
        nperseg=int(settings.nperseg),
        noverlap=settings.noverlap,
        window=settings.welch_window,
        n_averages=n_averages,
        estimator=settings.estimator,
        excitation="recorded",
        x=x,
        y=y,
    )
    record = {**measure_record(result), **source_attributes("records", path, kind, raw)}
    parameters = {
        "file": path,
        "format": "uff" if kind == "uff58" else kind,
        **read.used,
        "fs": settings.fs,
        "nperseg": int(settings.nperseg),
        "overlap": overlap,
        "window": window,
        "estimator": estimator,
        "fmax": fmax,
    }
    return Imported("measure", record, parameters, notes)


def _braced(text: str) -> str:
    """``text`` as it reads in a message template (its braces doubled)."""
    return text.replace("{", "{{").replace("}", "}}")


def _file_rate(read: _Channels, path: str) -> float:
    """The file's sampling rate: the one it states, else its time axis's, else a
    ParameterError asking for ``fs``."""
    if read.fs is not None:
        return read.fs
    if read.abscissa is None:
        raise ParameterError("fs", f"{path} does not give the sampling rate; give it in Hz")
    require_finite(read.abscissa, read.fs_source, read.position)
    return rate_from_abscissa(read.abscissa, read.fs_source, path)


def _rate_notes(read: _Channels, fs: float, path: str) -> tuple[str, ...]:
    """A note when the file's rate (stated, or of its time axis) is not the given ``fs``."""
    stated = read.fs
    if stated is None and read.abscissa is not None:
        try:
            require_finite(read.abscissa, read.fs_source, read.position)
            stated = rate_from_abscissa(read.abscissa, read.fs_source, path)
        except DataError:  # not finite or uneven: no rate, and none needed
            return (f"fs = {fs:g} Hz as given; {read.fs_source} is not an even time axis, ignored",)
    if stated is None or abs(stated - fs) <= RATE_RTOL * fs:
        return ()
    return (f"fs = {fs:g} Hz as given; {read.fs_source} gives {stated:.9g} Hz, ignored",)


def rate_from_abscissa(t: np.ndarray, label: str, path: str) -> float:
    """The sampling rate of evenly spaced times ``t`` (s): ``1 / mean step``, to 6 significant
    digits; :class:`DataError` when the steps are not uniform within 1 %.

    Examples
    --------
    >>> rate_from_abscissa(np.round(np.arange(1001) / 3000.0, 6), "t", "rec.csv")  # 1 us steps
    3000.0
    """
    if t.size < 2:
        raise DataError(f"{path}: {label} has {t.size} value(s); a sampled record needs two")
    step = (t[-1] - t[0]) / (t.size - 1)
    steps = np.diff(t)
    uneven = np.flatnonzero(np.abs(steps - step) > _UNIFORM_RTOL * abs(step))
    if step <= 0 or uneven.size:
        i = int(uneven[0]) if uneven.size else 0
        raise DataError(
            f"{path}: {label} is not evenly spaced (step {steps[i]:.6g} s at sample {i + 1}, "
            f"mean {step:.6g} s); give the sampling rate instead"
        )
    return float(f"{1 / step:.6g}")


def _channels(x, y, labels: tuple[str, str], path: str, position: Callable[[int], str]):
    x, y = (real_vector(v, label, path) for v, label in zip((x, y), labels))
    if x.size != y.size:
        raise DataError(
            f"{path}: the channels differ in length ({labels[0]} {x.size}, {labels[1]} {y.size})"
        )
    for values, label in zip((x, y), labels):
        require_finite(values, label, position)
    return x, y


def _from_csv(path: str, raw: bytes, columns: Mapping[str, str] | None):
    table = read_csv_table(path, raw)
    found = map_columns(
        table, columns, CSV_NAMES, ("x", "y"), "x,y[,t] or a mapping such as x=Force,y=Strain"
    )

    def position(i: int) -> str:
        return f"{path} line {table.line_of(i)}"

    labels = (found["x"], found["y"])
    x, y = _channels(*(table.column(c) for c in labels), labels, path, position)
    used = {"columns": found}
    file_fs = _setting_fs(table.setting("fs"), path)
    if file_fs is not None:
        return _Channels(x, y, used, file_fs, "the '# fs =' line")
    if "t" in found:
        t = table.column(found["t"])
        return _Channels(x, y, used, None, f"the {found['t']} column", t, position)
    return _Channels(x, y, used)


def _setting_fs(text: str | None, path: str) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise DataError(f"{path}: '# fs = {text}' is not a sampling rate in Hz")
    return value


def _from_variables(path: str, raw: bytes, kind: str, variables: Sequence[str] | None):
    advice = "name the excitation, response and optionally rate variables in this order"
    if variables is not None:
        names = tuple(variables)
        if len(names) not in (2, 3):
            raise ParameterError(
                "variables",
                f"name the excitation, response and optionally fs (got {','.join(names)})",
            )
        held = read_variables(path, kind, names, advice, raw)
    else:
        held = read_variables(path, kind, (), advice, raw)
        names = default_variables(held, VARIABLES, path, advice)
        require_variables(held, names[:2], path, advice)  # the default rate is optional

    def position(i: int) -> str:
        return f"{path} element {i + 1}"

    x, y = _channels(held[names[0]], held[names[1]], names[:2], path, position)
    if len(names) < 3 or names[2] not in held:
        return _Channels(x, y, {"variables": list(names[:2])})
    value = real_values(held[names[2]], names[2], path)
    if value.size != 1 or not (np.isfinite(value.item()) and value.item() > 0):
        raise DataError(f"{path}: {names[2]} is not a sampling rate in Hz (got {value})")
    return _Channels(
        x, y, {"variables": list(names)}, float(value.item()), f"the variable {names[2]!r}"
    )


def _from_npy(path: str, raw: bytes):
    try:
        array = np.load(io.BytesIO(raw), allow_pickle=False)
    except Exception as exc:  # numpy reports foreign or damaged files in many ways
        raise DataError(f"{path}: not a readable .npy file ({type(exc).__name__}: {exc})") from None
    if not isinstance(array, np.ndarray) or array.ndim != 2 or array.shape[1] != 2:
        shape = getattr(array, "shape", "an archive")
        raise DataError(
            f"{path}: expected an (n, 2) array of columns [x, y] (got shape {shape}); save "
            "np.column_stack([x, y])"
        )

    def position(i: int) -> str:
        return f"{path} row {i + 1}"

    x, y = _channels(array[:, 0], array[:, 1], ("x (column 1)", "y (column 2)"), path, position)
    return _Channels(x, y, {})


def _from_uff(path: str, raw: bytes, x_record: int | None, y_record: int | None):
    records = read_uff58(path, raw)
    times = [r for r in records if r.function_type == 1]
    if len(times) < 2:
        raise DataError(
            f"{path}: {len(times)} time record(s) (UFF 58 function type 1); x and y need two"
        )
    chosen = []
    for parameter, number, default in (("x_record", x_record, 1), ("y_record", y_record, 2)):
        number = default if number is None else number
        if not (is_whole_number(number) and 1 <= number <= len(times)):
            raise ParameterError(
                parameter, f"must be 1..{len(times)}, a time record of {path} (got {number!r})"
            )
        chosen.append(number)
    if chosen[0] == chosen[1]:
        raise ParameterError(
            "y_record", f"is the excitation's record too ({chosen[0]}); x and y are two records"
        )
    rx, ry = (times[k - 1] for k in chosen)
    if rx.x.shape != ry.x.shape or not np.allclose(rx.x, ry.x, rtol=1e-9, atol=0.0):
        raise DataError(
            f"{path}: time records {chosen[0]} and {chosen[1]} have different time axes"
        )

    def position(i: int) -> str:
        return f"{path} time records {chosen[0]}/{chosen[1]} point {i + 1}"

    x, y = _channels(
        rx.data, ry.data, (f"record {chosen[0]}", f"record {chosen[1]}"), path, position
    )
    label = f"time record {chosen[0]}'s abscissa"
    used = {"x_record": chosen[0], "y_record": chosen[1]}
    return _Channels(x, y, used, None, label, rx.x, position)
