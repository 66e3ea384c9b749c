"""What each stage group of a stage file may hold, checked whenever a file is read.

One declarative table per stage group (docs/FORMAT.md is the spec): each item's kind (dataset,
attribute or subgroup), a dataset's dtype class, shape (sizes named by letters, so that the
shapes' relations are checked: ``A`` is ``(n, n)`` and ``B`` ``(n, m)``), whether its values
must be finite, an attribute's type and range, and which items a reader cannot do without.
:func:`check_stage_file` checks every stage group a file holds and raises one
:class:`~ppftool.errors.StageFileError` at the first problem, ``FILE: /group/item: what is
wrong``, so that a damaged or foreign file never reaches a stage's numerics.

What is required follows who writes a group. ``/model`` and ``/measure`` (and ``/identify``'s
state space) may be built by hand or imported from another tool, with fewer items than ppftool's
own: there only the items that go together are required together (``A, B, C, D``), and a
command that needs an absent item names it itself (:meth:`ppftool.stagefile.StageFile.item`).
``/design`` and ``/discretize`` only ppftool writes: every item their readers index is required.
Groups other than the stages are not looked at. Large datasets (more than :data:`LARGE`
elements, or left in the file by a lazy read) are checked for dtype and shape only, never read.
"""

import json
from collections import ChainMap

import numpy as np

from ppftool.errors import StageFileError
from ppftool.stage_schema_specs import Attr, Data, Sub

LARGE = 1_000_000
"""Datasets of more elements than this are not read for their values (a run's or a
measurement's time records): reading them would cost more than the command that uses them."""


def _positive(value):
    return None if np.all(np.asarray(value) > 0) else f"must be > 0 (got {_shown(value)})"


def _at_least_zero(value):
    return None if np.all(np.asarray(value) >= 0) else f"must be >= 0 (got {_shown(value)})"


def _unit_interval(values):
    if np.all((values >= 0) & (values <= 1 + 1e-9)):
        return None
    return f"must lie in [0, 1] (got {_shown(values[(values < 0) | (values > 1 + 1e-9)])})"


def _unit_sign(value):
    return None if value in (1, -1) else f"must be +1 or -1 (got {value!r})"


def _increasing_positive(values):
    if values.size and not (values[0] > 0 and np.all(np.diff(values) > 0)):
        return "must be positive and strictly increasing"
    return None


def _one_of(*words):
    def check(value):
        return None if value in words else f"must be one of {', '.join(words)} (got {value!r})"

    return check


def _shown(value) -> str:
    value = np.asarray(value)
    return f"{value.item():.6g}" if value.size == 1 else f"min {value.min():.6g}"


def _together(make, names, **options):
    """The same spec for each of ``names``, each needing the others."""
    return {n: make(**options, needs=tuple(m for m in names if m != n)) for n in names}


def _state_space(prefix, n, inputs, required=False, together=True):
    """``A (n, n), B (n, inputs), C (1, n), D (1, inputs)`` under ``prefix`` (all four or none
    when ``together``)."""
    shapes = {"A": (n, n), "B": (n, inputs), "C": (1, n), "D": (1, inputs)}
    return {
        f"{prefix}{k}": Data(
            "real",
            shape,
            required=required,
            needs=tuple(f"{prefix}{o}" for o in "ABCD" if o != k and together),
        )
        for k, shape in shapes.items()
    }


def _columns(prefix, size, kinds, required=True, finite=False):
    """One-dimensional datasets of one length ``size`` (a table's columns) under ``prefix``."""
    return {
        f"{prefix}{name}": Data(kind, (size,), finite=finite, required=required)
        for name, kind in kinds.items()
    }


def _spillover(prefix, scope=""):
    """A whole-band report (``spillover/...`` and its largest amplification), when present."""
    kinds = dict.fromkeys(
        ("freq_hz", "zeta_open", "zeta_closed", "peak_change_db", "change_at_mode_db"), "real"
    )
    return {
        f"{prefix}spillover": Sub(
            needs=(f"{prefix}max_amplification_db", f"{prefix}max_amplification_hz")
        ),
        **_columns(f"{prefix}spillover/", scope + "S", {**kinds, "targeted": "bool"}),
        f"{prefix}max_amplification_db": Attr("float"),
        f"{prefix}max_amplification_hz": Attr("float"),
        f"{prefix}amplification_band_hz": Data("real", (2,)),
    }


def _prediction(prefix):
    """One of ``/discretize``'s predictions (``identified/`` or ``truth/``), its sizes its own."""
    scope = prefix.rstrip("/") + ":"
    table = {
        **dict.fromkeys(("freq_hz", "zeta", "open_loop_freq_hz", "open_loop_zeta"), "real"),
        **dict.fromkeys(("s_plane_freq_hz", "s_plane_zeta"), "real"),
        "kind": "str",
        "source": "int",
        "undersampled": "bool",
        "z": "complex",
    }
    return {
        prefix.rstrip("/"): Sub(),
        **_state_space(f"{prefix}plant/", scope + "p", 2, required=True),
        f"{prefix}closed_loop": Sub(required=True),
        **_columns(f"{prefix}closed_loop/", scope + "R", table),
        f"{prefix}eigenvalues": Data("complex", (scope + "E",), required=True),
        f"{prefix}eigenvalue_kind": Data("str", (scope + "E",), required=True),
        f"{prefix}stable": Attr("bool", required=True, empty=False),
        f"{prefix}max_abs_z": Attr("float", required=True, empty=False),
        f"{prefix}gain_margin": Attr("float", required=True, empty=False),
        **_spillover(prefix, scope),
    }


PROVENANCE = {
    "created": Attr("str"),
    "command": Attr("strs"),
    "parameters": Attr("json"),
    "input_sha256": Attr("str"),
    **dict.fromkeys(("source", "source_file", "source_sha256", "source_format"), Attr("str")),
}
"""The attributes every stage group may carry (docs/FORMAT.md), checked when present."""

_FILTERS = dict.fromkeys(("target_hz", "freq_hz", "zeta", "gain"), "real")

_PAIRED = {"measured_hz": "real", "measured_std_hz": "real", "model_mode": "int"}
_PAIRED_MODEL = dict.fromkeys(("nominal_hz", "updated_hz"), "real")  # NaN where unpaired
_UPDATE = {
    # what ``update`` adds to the model it writes (docs/FORMAT.md): only it writes the subgroup
    "update": Sub(),
    **_columns("update/", "U", {"names": "str", "before": "real", "value": "real"}, finite=True),
    "update/std": Data("real", ("U",), finite=False, required=True),  # NaN: not identifiable
    "update/identifiable": Data("bool", ("U",), required=True),
    "update/correlation": Data("real", ("U", "U"), finite=False, required=True),
    "update/modes": Sub(required=True),
    **_columns("update/modes/", "Um", _PAIRED, finite=True),
    **_columns("update/modes/", "Um", _PAIRED_MODEL),
    "update/zeros": Sub(),
    **_columns("update/zeros/", "Uz", _PAIRED, finite=True),
    **_columns("update/zeros/", "Uz", _PAIRED_MODEL),
    "update/use": Attr("strs", required=True, empty=False),
    "update/source": Attr("str", required=True, check=_one_of("identify", "frequencies")),
    **{f"update/{k}": Attr("float", required=True) for k in ("chi_square", "reduced_chi_square")},
    **{
        f"update/{k}": Attr("int", check=_at_least_zero)
        for k in ("degrees_of_freedom", "evaluations")
    },
    "update/pairings": Attr("int", check=_at_least_zero),
    "update/covariance_scaled": Attr("bool"),
    "update/notes": Attr("str"),
    **{
        f"update/{stage}_{key}": Attr("float", finite=True)
        for stage in ("measured", "nominal", "updated")
        for key in ("dc", "feedthrough")
    },
}
"""``/model/update``: the fitted parameters (``U``), the paired modes and zeros, the fit."""

SCHEMAS = {
    "model": {
        # a hand-built /model may lack any of these: the command that needs one names it
        **_state_space("", "n", "m", together=False),
        "mode_n": Data("int", ("N",)),
        "freq_hz": Data("real", ("N",), check=_positive),
        "zeta": Data("real", ("N",)),
        **{k: Data("real", ("N",)) for k in ("b_control", "b_disturbance", "c_sensor")},
        "static_correction": Data("real", (2,)),
        "zeros": Data("complex", (None,)),
        "dc_gain": Data("real", ("m",), finite=False),  # NaN with a pole at s = 0
        "input_names": Attr("strs"),
        "output_names": Attr("strs"),
        "state_layout": Attr("str"),
        "adc_gain": Attr("float", finite=True, check=_positive, empty=True),
        **_UPDATE,
    },
    "measure": {
        "freq_hz": Data("real", ("F",), check=_increasing_positive),
        "H": Data("complex", ("F",)),
        "coherence": Data("real", ("F",), check=_unit_interval),
        "time": Sub(),
        **_together(Data, ("time/x", "time/y"), kind="real", shape=("T",)),
        **_together(Attr, ("fs", "nperseg"), kind="float", finite=True, check=_positive),
        "noverlap": Attr("int", check=_at_least_zero, needs=("nperseg",)),
        "window": Attr("str"),
        "detrend": Attr("str"),
        "estimator": Attr("str"),
        "excitation": Attr("str"),
        "clipped_fraction": Attr("float", empty=True),
        "coherence_given": Attr("bool"),
    },
    "identify": {
        **_state_space("", "n", 1, together=False),
        "poles": Data("complex", ("P",)),
        "zeros": Data("complex", (None,)),
        "H_fit": Data("complex", ("measure.F",), finite=False),
        "modes": Sub(),
        **_columns("modes/", "P", {"freq_hz": "real", "zeta": "real"}, False, True),
        **_columns(
            "modes/",
            "P",
            {
                **dict.fromkeys(("band_lo_hz", "band_hi_hz", "band_fit_error_db"), "real"),
                **dict.fromkeys(("std_freq_hz", "std_zeta", "coherence"), "real"),
                "lines_in_band": "real",
                "poorly_resolved": "bool",
            },
            required=False,
        ),
        **dict.fromkeys(("gain", "dc_gain", "fit_error_db", "residual"), Attr("float")),
        "initial_fit_error_db": Attr("float", empty=True),
        **dict.fromkeys(("fmin", "fmax"), Attr("float", check=_at_least_zero)),
        "refined": Attr("bool", empty=True),
        "notes": Attr("str"),
    },
    "design": {
        "method": Attr("str", required=True, empty=False),
        "plant": Attr("str", required=True, empty=False, check=_one_of("identified", "model")),
        "sign": Attr("float", required=True, empty=False, check=_unit_sign),
        "filters": Sub(required=True),
        **_columns("filters/", "K", _FILTERS, finite=True),
        "filters/gain_fraction": Data("real", ("K",), finite=False),
        "closed_loop": Sub(required=True),
        **_columns(
            "closed_loop/",
            "Q",
            {
                **dict.fromkeys(("freq_hz", "zeta", "open_loop_freq_hz", "open_loop_zeta"), "real"),
                "kind": "str",
            },
        ),  # fmt: skip
        **_state_space("controller/", "c", 1),
        "eigenvalues": Data("complex", (None,)),
        **{k: Attr("bool", required=True, empty=False) for k in ("stable", "negative_imaginary")},
        **{k: Attr("float", required=True, empty=False) for k in ("gain_margin", "dc_loop_gain")},
        "feedthrough_compensation": Attr("float", finite=True, empty=False),
        **dict.fromkeys(
            ("notes", "negative_imaginary_note", "feedthrough_compensation_mode", "certified_by"),
            Attr("str"),
        ),
        **_spillover(""),
        "steps": Sub(),
        "steps/*": Sub(),
        "steps/*/gains": Data("real", ("G",), finite=False),
        "steps/*/poles": Data("complex", ("G", "L"), finite=False, required=True),
        "steps/*/kinds": Data("str", ("L",), required=True),
        "steps/*/chosen_poles": Data("complex", ("L",), finite=False, required=True),
        "steps/*/open_loop_freq_hz": Data("real", ("L",), finite=False),
        **{
            f"steps/*/{k}": Attr("int", required=True)
            for k in ("structure_branch", "filter_branch")
        },
        **{f"steps/*/{k}": Attr("float", required=True) for k in ("freq_hz", "target_hz")},
        "objective": Sub(),
        **{
            f"objective/{k}": Attr("float", required=True)
            for k in ("fs", "objective_db", "rule_objective_db", "open_loop_objective_db")
        },
        "objective/improved": Attr("bool", required=True),
        "objective/frequency_tolerance": Attr("float"),
        "objective/objective_kind": Attr("str"),
        **{
            f"objective/{k}": Attr("float")
            for k in ("max_amplification_db", "rule_max_amplification_db")
        },  # fmt: skip
    },
    "discretize": {
        "fs": Attr("float", finite=True, check=_positive, required=True, empty=False),
        "delay": Attr("float", finite=True, check=_at_least_zero, required=True, empty=False),
        "sign": Attr("float", required=True, empty=False, check=_unit_sign),
        "method": Attr("str", required=True, empty=False),
        "prewarp": Attr("bool", required=True, empty=False),
        "plant": Attr("str", required=True, empty=False, check=_one_of("identified", "truth")),
        "n_filters": Attr("int", check=_at_least_zero),
        "feedthrough_compensation": Attr("float", finite=True, empty=False),
        "state_update": Attr("str", check=_one_of("simultaneous", "in-place")),
        "controller": Sub(required=True),
        **_state_space("controller/", "c", 1, required=True),
        "filters": Sub(),
        **_columns("filters/", "K", _FILTERS, finite=True),
        **_prediction("identified/"),
        **_prediction("truth/"),
        "sweep": Sub(),
        "sweep/fs": Data("real", ("W",), check=_positive, required=True),
        **_columns("sweep/", "W", {"max_abs_z": "real", "gain_margin": "real"}),
        **_columns("sweep/", "Y", {"kind": "str", "open_loop_freq_hz": "real"}),
        "sweep/open_loop_zeta": Data("real", ("Y",), finite=False),
        **{f"sweep/{k}": Data("real", ("W", "Y"), finite=False) for k in ("freq_hz", "zeta")},
        "sweep/undersampled": Data("bool", ("W", "Y")),
        "sweep/maps": Sub(),
        "sweep/maps/*": Sub(),
        **{
            f"sweep/maps/*/{k}": Data("complex", None, finite=False)
            for k in ("open_loop", "zeros", "filter_poles", "closed_loop")
        },
    },
    "run": {
        "t": Data("real", ("R",), needs=("y", "u")),  # plot draws the three; times are finite
        **{k: Data("real", ("R",), finite=False) for k in ("y", "u", "d")},
        **_together(Data, ("t_fine", "y_fine"), kind="real", shape=("Rf",), finite=False),
        "sines": Sub(),
        "sines/freq_hz": Data("real", ("Ns",), required=True),
        **_columns(
            "sines/",
            "Ns",
            dict.fromkeys(("amplitude_before", "amplitude_after", "reduction_db"), "real"),
        ),  # fmt: skip
        "frf": Sub(),
        "frf/freq_hz": Data("real", ("Nf",), required=True),
        **_columns("frf/", "Nf", {"open": "complex", "closed": "complex"}),
        "mode_peak_change": Sub(),
        **_columns("mode_peak_change/", "Nm", {"freq_hz": "real", "change_db": "real"}),
        "band_reduction": Sub(),
        **_columns(
            "band_reduction/",
            "Nb",
            dict.fromkeys(("freq_hz", "lo_hz", "hi_hz", "reduction_db"), "real"),
        ),  # fmt: skip
        "fs": Attr("float", finite=True, check=_positive, empty=False),
        "duration": Attr("float", check=_at_least_zero, empty=False),
        "t_on": Attr("float", empty=True),  # never
        "disturbance": Attr("text", empty=False),
        **dict.fromkeys(
            ("reduction_db", "amplitude_before", "amplitude_after", "rms_before", "rms_after"),
            Attr("float", empty=True),  # a measure that does not apply to the run
        ),
        "saturated_fraction": Attr("float", empty=False),
        "spectral_radius": Attr("float", empty=True),
        **dict.fromkeys(
            ("clipped_fraction", "stopped_at_s", "divergence_bound"), Attr("float", empty=True)
        ),
        **dict.fromkeys(("stable", "diverged"), Attr("bool")),
        "n_steps": Attr("int", check=_at_least_zero),
        "decimate": Attr("int", check=_positive),
        "store": Attr("str", check=_one_of("full", "decimated", "none")),
        "feedthrough_compensation": Attr("float", finite=True),
        "sine_start": Attr("str"),
        "notes": Attr("str"),
    },
}
"""Each stage group's items by path in the group (docs/FORMAT.md); an item not listed is not
checked (a group may carry more)."""


def check_stage_file(stage_file) -> None:
    """Check every stage group of ``stage_file`` (a :class:`~ppftool.stagefile.StageFile`)
    against :data:`SCHEMAS`; other groups are not looked at.

    Raises
    ------
    StageFileError
        ``FILE: /group/item: what is wrong``, for the first problem found.

    Examples
    --------
    >>> from ppftool.stagefile import StageFile
    >>> record = {"A": np.eye(2), "B": np.ones((3, 1)), "C": np.ones((1, 2)), "D": np.zeros((1, 1))}
    >>> check_stage_file(StageFile("beam.h5", {"model": record}))
    Traceback (most recent call last):
    ...
    ppftool.errors.StageFileError: beam.h5: /model/B: shape (3, 1), expected (n, m) with \
n = 2 as in /model/A
    """
    check_groups(stage_file.name, stage_file.groups)


def check_groups(name: str, groups: dict) -> None:
    """:func:`check_stage_file` of the groups ``groups`` of the file called ``name``."""
    sizes: dict = {}  # "stage.letter" -> (size, the item that set it)
    for stage in SCHEMAS:
        if stage in groups:
            check_group(name, stage, groups[stage], sizes)


def check_group(name: str, stage: str, record, sizes: dict | None = None) -> None:
    """Check one stage group's ``record`` (as :mod:`ppftool.stagefile` reads it).

    Parameters
    ----------
    name : str
        The file, for the message.
    stage : str
        The group's name, a key of :data:`SCHEMAS`.
    record : dict
        The group.
    sizes : dict, optional
        Sizes bound by the groups checked before (``{"measure.F": (52428, "/measure/H")}``), so
        that ``/identify/H_fit`` is held to ``/measure``'s lines; updated with this group's.
    """
    if not isinstance(record, dict):
        raise StageFileError(f"{name}: /{stage}: a dataset, expected a group")
    sizes = {} if sizes is None else sizes
    schema = SCHEMAS[stage]
    for path, spec in PROVENANCE.items():
        if path in record:
            _check_item(name, stage, path, record[path], spec, sizes)
    for path, spec in schema.items():
        if "*" not in path:
            _check_path(name, stage, record, path, spec, sizes)
    for pattern in {p.rsplit("/*/", 1)[0] for p in schema if "/*/" in p}:
        parent = _lookup(record, pattern)
        for child in parent if isinstance(parent, dict) else ():
            local = ChainMap({}, sizes)  # a step's sizes are its own
            for path, spec in schema.items():
                if path.startswith(f"{pattern}/*"):
                    concrete = f"{pattern}/{child}{path[len(pattern) + 2 :]}"
                    _check_path(name, stage, record, concrete, spec, local)
    plant = record.get("plant") if stage == "discretize" else None
    if plant is not None and plant not in record:  # the prediction show and plot tell first
        raise StageFileError(f"{name}: /discretize/plant: names /{plant}, which the group lacks")


def _present(record: dict, path: str) -> bool:
    return _lookup(record, path) is not _ABSENT


_ABSENT = object()


def _lookup(record: dict, path: str):
    value = record
    for part in path.split("/"):
        if not isinstance(value, dict) or part not in value:
            return _ABSENT
        value = value[part]
    return value


def _check_path(name, stage, record, path, spec, sizes):
    value = _lookup(record, path)
    parent = path.rsplit("/", 1)[0] if "/" in path else ""
    if value is _ABSENT:
        if spec.required and (not parent or isinstance(_lookup(record, parent), dict)):
            raise StageFileError(f"{name}: /{stage}/{path}: missing{_written_by(stage)}")
        return
    for other in spec.needs:
        if not _present(record, other):
            raise StageFileError(
                f"{name}: /{stage}/{other}: missing, and /{stage}/{path} needs it"
                f"{_written_by(stage)}"
            )
    _check_item(name, stage, path, value, spec, sizes)


def _written_by(stage: str) -> str:
    from_ = {"model": "'ppftool model' or 'ppftool import plant'",
             "measure": "'ppftool measure' or 'ppftool import frf'"}  # fmt: skip
    return f" (written by {from_.get(stage, repr('ppftool ' + stage))})"


def _check_item(name, stage, path, value, spec, sizes):
    where = f"{name}: /{stage}/{path}"
    if isinstance(spec, Sub):
        if not isinstance(value, dict):
            raise StageFileError(f"{where}: {_what(value)}, expected a group")
        return
    problem = _data_problem(value, spec, stage, path, sizes) if isinstance(spec, Data) else None
    if isinstance(spec, Attr):
        problem = _attr_problem(value, spec)
    if problem is not None:
        raise StageFileError(f"{where}: {problem}")


def _what(value) -> str:
    if isinstance(value, dict):
        return "a group"
    if hasattr(value, "dtype") and hasattr(value, "shape"):
        return f"a dataset of shape {tuple(value.shape)}"
    return f"an attribute ({type(value).__name__} {value!r:.40})"


_DTYPES = {
    "real": ("fiu", "real numbers"),
    "int": ("iu", "integers"),
    "bool": ("b", "booleans"),
    "complex": ("c", "complex numbers"),
    "str": ("USO", "strings"),
}


def _data_problem(value, spec: Data, stage: str, path: str, sizes) -> str | None:
    if isinstance(value, dict) or not (hasattr(value, "dtype") and hasattr(value, "shape")):
        return f"{_what(value)}, expected a dataset of {_DTYPES[spec.kind][1]}"
    kinds, words = _DTYPES[spec.kind]
    empty_numbers = spec.kind == "complex" and value.dtype.kind in "fiu" and value.size == 0
    if value.dtype.kind not in kinds and not empty_numbers:
        return f"a dataset of {_dtype_words(value.dtype)}, expected {words}"
    if spec.shape is not None:
        problem = _shape_problem(tuple(value.shape), spec.shape, stage, path, sizes)
        if problem is not None:
            return problem
    if not isinstance(value, np.ndarray) or value.size > LARGE:
        return None  # left in the file, or too large to read for a check
    if spec.finite and value.dtype.kind in "fc" and not np.all(np.isfinite(value)):
        return f"holds NaN or infinite values ({np.count_nonzero(~np.isfinite(value))} of them)"
    return spec.check(value) if spec.check is not None else None


def _dtype_words(dtype) -> str:
    for kinds, words in _DTYPES.values():
        if dtype.kind in kinds:
            return words
    return f"dtype {dtype}"


def _shape_problem(shape, expected, stage, path, sizes) -> str | None:
    spelled = "(" + ", ".join("any" if d is None else _letter(d) for d in expected)
    spelled += ",)" if len(expected) == 1 else ")"
    if len(shape) != len(expected):
        return f"shape {shape}, expected {spelled}"
    for size, dim in zip(shape, expected):
        if dim is None:
            continue
        if isinstance(dim, int):
            if size != dim:
                return f"shape {shape}, expected {spelled}"
            continue
        key = dim if "." in dim else f"{stage}.{dim}"
        if key in sizes and sizes[key][0] != size:
            bound, origin = sizes[key]
            return f"shape {shape}, expected {spelled} with {_letter(dim)} = {bound} as in {origin}"
        sizes.setdefault(key, (size, f"/{stage}/{path}"))
    return None


def _letter(dim) -> str:
    """How a size is spelled: ``measure.F`` (another group's) and ``truth:E`` (a subgroup's
    own) as ``F`` and ``E``."""
    return str(dim).replace(":", ".").split(".")[-1]


def _attr_problem(value, spec: Attr) -> str | None:
    if isinstance(value, np.generic):  # a record made in Python, not read back
        value = value.item()
    if value is None:
        empty = spec.kind in ("str", "strs", "text", "json") if spec.empty is None else spec.empty
        return None if empty else "empty, expected a value"
    if isinstance(value, dict) or hasattr(value, "dtype"):
        return f"{_what(value)}, expected an attribute ({spec.kind})"
    kind = spec.kind
    text = isinstance(value, str)
    texts = isinstance(value, list) and all(isinstance(v, str) for v in value)
    number = isinstance(value, int | float) and not isinstance(value, bool)
    fits = {
        "str": text,
        "strs": texts,
        "text": text or texts,
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": number,
        "bool": isinstance(value, bool) or (isinstance(value, int) and value in (0, 1)),
        "json": text,
    }[kind]
    if not fits:
        expected = {
            "str": "a string",
            "strs": "a list of strings",
            "text": "a string or a list of them",
            "int": "an integer",
            "float": "a number",
            "bool": "true or false",
            "json": "a string holding a JSON object",
        }[kind]
        return f"{type(value).__name__} {value!r:.40}, expected {expected}"
    if kind == "json":
        try:
            parsed = json.loads(value)
        except ValueError as exc:
            return f"not JSON ({exc})"
        if not isinstance(parsed, dict):
            return f"JSON {type(parsed).__name__}, expected a JSON object"
    if spec.finite and number and not np.isfinite(value):
        return f"must be finite (got {value})"
    return spec.check(value) if spec.check is not None else None
