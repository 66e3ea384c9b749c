"""``import frf``: a measured FRF from CSV, ``.mat`` or UFF 58 as a ``/measure`` group.

The group holds what ``identify`` reads, ``freq_hz``, ``H`` and ``coherence``, as ``measure``
writes them, so an imported FRF identifies exactly as a native one with the same arrays. The
grid may be uneven; a 0 Hz line is dropped (with a note), as ``measure`` leaves DC out.

Conventions: ``H`` is response over excitation with ``e^{+j w t}`` time dependence, ``H(jw) =
C (jwI - A)^-1 B + D``, as MATLAB's ``tfestimate`` and ``scipy.signal.csd(x, y) / welch(x)``
give it; data from a tool of the other convention is conjugated with ``conjugate=True``.
Frequencies are in Hz (a CSV column named ``freq_rad_s`` is in rad/s). Without a coherence
the group's ``coherence`` is ones and ``coherence_given`` false; a column or variable that looks
like one (``coh...``, ``Cxy``, ``gamma...``) but is not read gets a note. The default names are
found ignoring case, the coherence also as ``coh`` (CSV) or ``coherence`` (``.mat``). The
estimator and the number of averages are the options', else the file's own (CSV ``# estimator =
H2`` and ``# n_averages = 40`` lines, ``.mat`` variables ``estimator`` and ``n_averages``, a UFF
record's ID line 2 ``estimator = H2, n_averages = 40``, as ``export`` writes them), else H1 and
none.
"""

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.exchange.checks import (
    MIN_LINES,
    is_whole_number,
    numeric_vector,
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
from ppftool.exchange.uff import FUNCTION_TYPES, Uff58Record, read_uff58
from ppftool.measure import ESTIMATORS

CSV_NAMES = ("freq_hz", "freq_rad_s", "H_re", "H_im", "H_db", "H_deg", "H_mag", "coherence")
"""The names a CSV column can be given (``columns`` maps them to the file's own names)."""

CSV_ALIASES = {"coherence": ("coh",)}
"""Other names a CSV column is found by when not mapped (ignoring case, as the names are)."""

CSV_LAYOUTS = (("H_re", "H_im"), ("H_db", "H_deg"), ("H_mag", "H_deg"))
"""The ways a CSV table can hold H, tried in this order: real and imaginary parts, dB and
degrees, linear magnitude and degrees."""

MAT_VARIABLES = ("f", "H", "coh")
"""The default ``.mat`` variables: frequency (Hz), FRF, coherence (optional when not named)."""

MAT_ALIASES = {"coh": ("coherence",)}
"""Other names a default ``.mat`` variable is found by (ignoring case, as the defaults are)."""

SETTINGS = ("estimator", "n_averages")
"""The settings a file can state for itself (the options win)."""

COHERENCE_LIKE = re.compile(r"^(coh|koh|gamma)|^cxy$", re.IGNORECASE)
"""Names of a column or variable that is probably a coherence (noted when it is not read)."""

# Rounding lets a computed coherence exceed 1 by a few ulps; it is stored as it is.
_COHERENCE_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class _Frf:
    """An FRF as read from a file, before the checks common to every format."""

    path: str
    freq: np.ndarray  # as the file gives it
    per_hz: float  # freq / per_hz is Hz
    H: np.ndarray
    coherence: np.ndarray | None
    freq_label: str  # what the file calls the frequency and the coherence
    coherence_label: str
    position: Callable[[int], str]  # "frf.csv line 12", for messages
    used: dict  # the choices made, for the parameters attribute
    settings: dict = field(default_factory=dict)  # SETTINGS as the file states them
    settings_source: str = ""  # where, for messages
    notes: tuple = ()


def read_frf(
    path: str,
    fmt: str | None = None,
    *,
    columns: Mapping[str, str] | None = None,
    variables: Sequence[str] | None = None,
    record: int | None = None,
    response: tuple[int, int] | None = None,
    reference: tuple[int, int] | None = None,
    conjugate: bool = False,
    estimator: str | None = None,
    averages: int | None = None,
    data: bytes | None = None,
) -> Imported:
    """Read a measured FRF into a ``/measure`` group.

    Parameters
    ----------
    path : str
        The file.
    fmt : {"csv", "mat", "uff"}, optional
        Its format; by default from the suffix (``.csv``/``.txt``, ``.mat``,
        ``.uff``/``.unv``/``.uf``).
    columns : mapping of str to str, optional
        CSV: ppftool name (:data:`CSV_NAMES`) to the file's column name, for columns not
        named as ppftool names them; e.g. ``{"freq_hz": "Frequency", "H_re": "Real"}``.
    variables : sequence of str, optional
        ``.mat``: the frequency (Hz), FRF and, optionally, coherence variables; default
        :data:`MAT_VARIABLES`, the coherence optional unless named.
    record : int, optional
        UFF: the FRF record to read, 1-based among the file's FRF records.
    response, reference : (int, int), optional
        UFF: pick the FRF record by response and reference (node, direction) instead.
    conjugate : bool
        Conjugate H (data from a tool using ``e^{-j w t}``).
    estimator : {"H1", "H2"}, optional
        How the FRF was estimated, stored; by default the file's (see the module's note), else
        H1.
    averages : int, optional
        The number of averages, stored as ``n_averages``; by default the file's, else none.
    data : bytes, optional
        The file's content, already read (``path`` then only names it); by default the file is
        read.

    Returns
    -------
    Imported
        ``stage = "measure"``; the notes say when a 0 Hz line was dropped, a setting was taken
        from the file, or a coherence-like column or variable was not read.

    Raises
    ------
    ParameterError
        On ``format``, ``columns``, ``variables``, ``record``, ``response``, ``reference``,
        ``estimator`` or ``averages``: an option that does not fit the file (naming what the
        file holds).
    DataError
        Naming the file: unreadable, non-numeric or missing cells (line and column), NaN or
        infinite values, frequencies not strictly increasing or negative, a coherence outside
        [0, 1], complex data where real is expected, fewer than
        :data:`~ppftool.exchange.checks.MIN_LINES` lines, a UFF file without an FRF record, an
        estimator or number of averages the file states that is not one.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "frf.csv")
    >>> f = np.arange(0.0, 20.0)
    >>> with open(path, "w") as out:
    ...     _ = out.write("freq_hz,H_db,H_deg\\n")
    ...     _ = out.writelines(f"{v},0,-90\\n" for v in f)
    >>> frf = read_frf(path)
    >>> frf.record["freq_hz"][:2].tolist(), complex(frf.record["H"][0]).imag
    ([1.0, 2.0], -1.0)
    >>> frf.notes[0].startswith("dropped the 0 Hz line"), frf.record["coherence_given"]
    (True, False)
    """
    if estimator is not None and estimator not in ESTIMATORS:
        raise ParameterError(
            "estimator", f"must be one of {', '.join(ESTIMATORS)} (got {estimator!r})"
        )
    if averages is not None and not (is_whole_number(averages) and averages >= 1):
        raise ParameterError("averages", f"must be a whole number >= 1 (got {averages!r})")
    kind = file_format(path, fmt, ("csv", "mat", "uff58"))
    uff = ("uff58",)
    check_options_apply(
        kind,
        path,
        {
            "columns": (columns, ("csv",)),
            "variables": (variables, ("mat",)),
            "record": (record, uff),
            "response": (response, uff),
            "reference": (reference, uff),
        },
    )
    raw = read_source(path, kind, data)
    if kind == "csv":
        frf = _from_csv(path, raw, columns)
    elif kind == "mat":
        frf = _from_mat(path, raw, variables)
    else:
        frf = _from_uff(path, raw, record, response, reference)
    freq_hz, H, coherence, notes = _checked(frf)
    estimator, averages, taken = _settings(frf, estimator, averages)
    group = {
        "freq_hz": freq_hz,
        "H": np.conj(H) if conjugate else H,
        "coherence": np.ones(freq_hz.size) if coherence is None else coherence,
        "coherence_given": coherence is not None,
        "estimator": estimator,
        "n_averages": None if averages is None else int(averages),
        "excitation": "unknown",
        **source_attributes("frf", path, kind, raw),
    }
    parameters = {
        "file": path,
        "format": "uff" if kind == "uff58" else kind,
        **frf.used,
        "conjugate": bool(conjugate),
        "estimator": estimator,
        "averages": averages,
    }
    return Imported("measure", group, parameters, (*notes, *taken, *frf.notes))


def _settings(frf: _Frf, estimator: str | None, averages: int | None):
    """The estimator and number of averages: the options, else the file's, else H1 and none;
    and the note saying which the file gave."""
    taken = {}
    if estimator is None and frf.settings.get("estimator") is not None:
        estimator = str(frf.settings["estimator"]).strip()
        if estimator not in ESTIMATORS:
            raise DataError(
                f"{frf.path}: estimator {estimator!r} (from {frf.settings_source}) is not one of "
                f"{', '.join(ESTIMATORS)}; correct it, or give the estimator to override it"
            )
        taken["estimator"] = estimator
    if averages is None and frf.settings.get("n_averages") is not None:
        averages = _count(frf.settings["n_averages"], frf)
        taken["n_averages"] = averages
    note = ", ".join(f"{k} = {v}" for k, v in taken.items())
    return estimator or "H1", averages, (f"{note} from {frf.settings_source}",) if taken else ()


def _count(value, frf: _Frf) -> int:
    """A number of averages as a file states it (text or a number), or a DataError."""
    try:
        number = float(np.asarray(value).item())
    except (TypeError, ValueError):
        number = float("nan")
    if not (np.isfinite(number) and number >= 1 and number == int(number)):
        raise DataError(
            f"{frf.path}: n_averages {value!r} (from {frf.settings_source}) is not a whole "
            "number >= 1; correct it, or give the averages to override it"
        )
    return int(number)


def _coherence_note(path: str, unread: Sequence[str], what: str, advice: str) -> tuple:
    """A note on the first of the names ``unread`` that looks like a coherence, if any;
    ``advice`` (with ``{name}``) says how to read it."""
    like = [name for name in unread if COHERENCE_LIKE.search(name)]
    if not like:
        return ()
    return (
        f"{path}: the {what} {like[0]!r} looks like a coherence but is not read, so the "
        f"coherence is taken as ones; {advice.format(name=like[0])}",
    )


def _from_csv(path: str, raw: bytes, columns: Mapping[str, str] | None) -> _Frf:
    table = read_csv_table(path, raw)
    found = map_columns(table, columns, CSV_NAMES, aliases=CSV_ALIASES)
    mapped = set(columns or {})

    def first(candidates):
        """The first candidate found, those the user mapped before the others."""
        candidates = sorted(candidates, key=lambda c: not mapped & set(c))
        return next((c for c in candidates if all(n in found for n in c)), None)

    freq_name = first([("freq_hz",), ("freq_rad_s",)])
    layout = first(CSV_LAYOUTS)
    if freq_name is None or layout is None:
        layouts = " or ".join(",".join(("freq_hz", *pair)) for pair in CSV_LAYOUTS)
        raise ParameterError(
            "columns",
            f"{path} has columns {', '.join(table.names)}; expected {layouts} [,coherence] "
            "(or freq_rad_s), or a mapping such as freq_hz=Frequency,H_re=Real,H_im=Imag",
        )
    (freq_name,) = freq_name
    used = [freq_name, *layout, *(["coherence"] if "coherence" in found else [])]
    unused = sorted(mapped - set(used))
    if unused:
        raise ParameterError(
            "columns",
            f"{unused[0]}={found[unused[0]]} is not used: {path} is read as "
            f"{','.join(found[n] for n in used)} ({','.join(used)}); map one layout only",
        )

    def position(i: int) -> str:
        return f"{path} line {table.line_of(i)}"

    for name in used:
        require_finite(table.column(found[name]), found[name], position)
    notes = ()
    if "coherence" not in found:
        unread = [c for c in table.names if c not in found.values()]
        notes = _coherence_note(path, unread, "column", "read it with the mapping coherence={name}")
    one, other = (table.column(found[n]) for n in layout)
    if layout == ("H_re", "H_im"):
        H = one + 1j * other
    else:
        if layout[0] == "H_mag" and np.any(one < 0):
            i = int(np.flatnonzero(one < 0)[0])
            raise DataError(
                f"{position(i)}: {found['H_mag']} {one[i]:.6g} is negative; H_mag is a linear "
                "magnitude (a column in dB is H_db)"
            )
        magnitude = 10 ** (one / 20) if layout[0] == "H_db" else one
        H = magnitude * np.exp(1j * np.deg2rad(other))
    return _Frf(
        path=path,
        freq=table.column(found[freq_name]),
        per_hz=1.0 if freq_name == "freq_hz" else 2 * np.pi,
        H=H,
        coherence=table.column(found["coherence"]) if "coherence" in found else None,
        freq_label=found[freq_name],
        coherence_label=found.get("coherence", ""),
        position=position,
        used={"columns": {name: found[name] for name in used}},
        settings={k: table.setting(k) for k in SETTINGS},
        settings_source="the file's comment lines",
        notes=notes,
    )


def _from_mat(path: str, raw: bytes, variables: Sequence[str] | None) -> _Frf:
    advice = "name the frequency, FRF and coherence variables in this order"
    if variables is not None:
        names = tuple(variables)
        if len(names) not in (2, 3):
            raise ParameterError(
                "variables",
                f"name the frequency, FRF and optionally coherence (got {','.join(names)})",
            )
        held = read_variables(path, "mat", names, advice, raw)
    else:
        held = read_variables(path, "mat", (), advice, raw)
        names = default_variables(held, MAT_VARIABLES, path, advice, MAT_ALIASES)
        require_variables(held, names[:2], path, advice)  # the default coherence is optional
    freq = real_vector(held[names[0]], names[0], path)
    H = numeric_vector(held[names[1]], names[1], path).astype(complex)
    coherence = None
    if len(names) == 3 and names[2] in held:
        coherence = real_vector(held[names[2]], names[2], path)
    lengths = {names[0]: freq.size, names[1]: H.size}
    if coherence is not None:
        lengths[names[2]] = coherence.size
    if len(set(lengths.values())) > 1:
        sizes = ", ".join(f"{k} {v}" for k, v in lengths.items())
        raise DataError(f"{path}: the variables differ in length ({sizes})")

    def position(i: int) -> str:
        return f"{path} element {i + 1}"

    for name, values in zip(names, (freq, H, coherence)):
        if values is not None:
            require_finite(values, name, position)
    notes = ()
    if coherence is None:
        unread = [v for v in held if v not in names]
        advice = f"read it by naming the variables {names[0]},{names[1]},{{name}}"
        notes = _coherence_note(path, unread, "variable", advice)
    return _Frf(
        path=path,
        freq=freq,
        per_hz=1.0,
        H=H,
        coherence=coherence,
        freq_label=names[0],
        coherence_label=names[2] if coherence is not None else "",
        position=position,
        used={"variables": list(names[:2] if coherence is None else names)},
        settings={k: held[k].tolist() for k in SETTINGS if k in held and k not in names},
        settings_source="the file's variables",
        notes=notes,
    )


def _from_uff(
    path: str,
    raw: bytes,
    record: int | None,
    response: tuple[int, int] | None,
    reference: tuple[int, int] | None,
) -> _Frf:
    records = read_uff58(path, raw)
    frfs = [r for r in records if r.function_type == 4]
    if not frfs:
        types = sorted({FUNCTION_TYPES.get(r.function_type, str(r.function_type)) for r in records})
        raise DataError(
            f"{path}: no FRF record (UFF 58 function type 4); its type 58 records are "
            f"{', '.join(types)}"
        )
    listing = _listing(frfs)
    if record is not None:
        if response is not None or reference is not None:
            raise ParameterError(
                "record", "choose the FRF record by its number or by response and reference"
            )
        if not (is_whole_number(record) and 1 <= record <= len(frfs)):
            raise ParameterError(
                "record", f"must be 1..{len(frfs)}: {path} holds FRF records {listing}"
            )
        number = record
    else:
        asked = {"response": response, "reference": reference}
        numbers = [
            k
            for k, r in enumerate(frfs, start=1)
            if all(_fits(r, side, dof) for side, dof in asked.items())
        ]
        if not numbers:
            unmatched = [
                side
                for side, dof in asked.items()
                if dof is not None and not any(_fits(r, side, dof) for r in frfs)
            ]
            blamed = (unmatched or ["reference"])[0]  # each fits some, but not together
            wanted = " with ".join(
                f"{side} {dof[0]}:{dof[1]}"
                for side, dof in asked.items()
                if dof is not None and (side == blamed or not unmatched)
            )
            raise ParameterError(
                blamed, f"no FRF record in {path} has {wanted}; its FRF records: {listing}"
            )
        if len(numbers) > 1:
            raise ParameterError(
                "record",
                f"{path} holds {len(numbers)} FRF records that fit: "
                f"{_listing([frfs[k - 1] for k in numbers], numbers)}; choose one by number "
                "or by response and reference node:direction",
            )
        number = numbers[0]
    chosen = frfs[number - 1]
    coherence = next((r for r in records if r.function_type == 6 and _same_dofs(r, chosen)), None)

    def position(i: int) -> str:
        return f"{path} FRF record {number} point {i + 1}"

    freq = real_vector(chosen.x, "the abscissa", path)
    H = numeric_vector(chosen.data, f"FRF record {number}", path).astype(complex)
    require_finite(freq, "the frequency", position)
    require_finite(H, "H", position)
    coherence_data = None
    if coherence is not None:
        coherence_data = real_vector(coherence.data, "the coherence record", path)
        require_finite(coherence_data, "the coherence", position)
    return _Frf(
        path=path,
        freq=freq,
        per_hz=1.0,
        H=H,
        coherence=coherence_data,
        freq_label="the frequency",
        coherence_label="the coherence",
        position=position,
        used={
            "record": number,
            "response": f"{chosen.response_node}:{chosen.response_direction}",
            "reference": f"{chosen.reference_node}:{chosen.reference_direction}",
            "coherence_record": coherence is not None,
        },
        settings=_id_settings(chosen.id2),
        settings_source=f"FRF record {number}'s ID line 2",
    )


def _fits(record: Uff58Record, side: str, dof: tuple[int, int] | None) -> bool:
    """True when ``record``'s ``side`` (response or reference) DOF is ``dof`` (None: any)."""
    node, direction = getattr(record, f"{side}_node"), getattr(record, f"{side}_direction")
    return dof is None or dof == (node, direction)


def _id_settings(text: str) -> dict:
    """The :data:`SETTINGS` an ID line states as ``key = value`` items separated by commas.

    Examples
    --------
    >>> _id_settings("estimator = H2, n_averages = 40")
    {'estimator': 'H2', 'n_averages': '40'}
    """
    items = (item.split("=", 1) for item in re.split(r"[,;]", text) if "=" in item)
    return {k.strip(): v.strip() for k, v in items if k.strip() in SETTINGS}


def _same_dofs(a: Uff58Record, b: Uff58Record) -> bool:
    """Same DOF pair and the same abscissa."""
    keys = ("response_node", "response_direction", "reference_node", "reference_direction")
    return (
        all(getattr(a, k) == getattr(b, k) for k in keys)
        and a.x.shape == b.x.shape
        and bool(np.allclose(a.x, b.x, rtol=1e-9, atol=0.0))
    )


def _listing(records: list[Uff58Record], numbers: list[int] | None = None) -> str:
    numbers = numbers or list(range(1, len(records) + 1))
    items = [f"{k} ({r.dofs}{f', {r.id1!r}' if r.id1 else ''})" for k, r in zip(numbers, records)]
    return "; ".join(items[:10]) + ("; ..." if len(items) > 10 else "")


def _checked(frf: _Frf):
    """The checks every format shares; a 0 Hz line dropped. Returns freq_hz, H, coherence,
    notes."""
    freq, position = frf.freq, frf.position
    falling = np.flatnonzero(np.diff(freq) <= 0)
    if falling.size:
        i = int(falling[0]) + 1
        raise DataError(
            f"{position(i)}: {frf.freq_label} {freq[i]:.17g} does not rise above the previous "
            f"{freq[i - 1]:.17g}; frequencies must be strictly increasing"
        )
    if freq.size and freq[0] < 0:
        raise DataError(
            f"{position(0)}: {frf.freq_label} {freq[0]:.17g} is negative; an FRF is read on "
            "frequencies >= 0"
        )
    if frf.coherence is not None:
        c = frf.coherence
        outside = np.flatnonzero((c < -_COHERENCE_SLACK) | (c > 1 + _COHERENCE_SLACK))
        if outside.size:
            i = int(outside[0])
            raise DataError(
                f"{position(i)}: {frf.coherence_label} {c[i]:.6g} lies outside [0, 1] (expected "
                "a magnitude-squared coherence)"
            )
    keep = freq > 0
    notes = ()
    if not keep.all():
        notes = (f"dropped the 0 Hz line ({position(0)}): the FRF is read above DC",)
    count = int(keep.sum())
    if count < MIN_LINES:
        raise DataError(
            f"{frf.path}: {count} frequency line(s) above 0 Hz; an FRF needs at least {MIN_LINES} "
            "(what identify fits)"
        )
    coherence = None if frf.coherence is None else frf.coherence[keep].astype(float)
    return freq[keep] / frf.per_hz, frf.H[keep].astype(complex), coherence, notes
