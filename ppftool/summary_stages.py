"""What ``ppftool show --json`` reports of each stage group: one function per stage turning its
group (as ``stagefile`` reads it, or as the stage's ``*_record`` makes it) into a plain dictionary
whose keys are the published keys (docs/SHOW_JSON.md). Keys, once published, are kept; new ones
are added. :mod:`ppftool.summary_text` renders these dictionaries as text.
"""

import json

import numpy as np

from ppftool.model import model_adc_gain
from ppftool.model_imported import is_imported_model
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.summary_spillover import spillover_summary


def _pairs(values) -> list[dict]:
    freq, zeta = pole_frequency_damping(np.asarray(values))
    return [{"freq_hz": float(f), "zeta": float(z)} for f, z in zip(freq, zeta)]


def _rows(table: dict, columns: dict) -> list[dict]:
    """One dictionary per row of a group of equal-length columns: ``{key: convert(column[i])}``
    for each ``key: convert`` of ``columns``, in that order."""
    n = len(table[next(iter(columns))])
    return [{key: convert(table[key][i]) for key, convert in columns.items()} for i in range(n)]


def _finite(value) -> float | None:
    return float(value) if np.isfinite(value) else None


def _plain(value):
    """A numpy scalar or array as the Python value JSON writes (a record or a group read back)."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    return value


_FILTER_COLUMNS = dict.fromkeys(("target_hz", "freq_hz", "zeta", "gain", "gain_fraction"), float)
_CLOSED_LOOP_COLUMNS = {
    "freq_hz": float,
    "zeta": float,
    "kind": str,
    "open_loop_freq_hz": float,
    "open_loop_zeta": float,
}
_SAMPLED_COLUMNS = {
    "freq_hz": float,
    "zeta": float,
    "kind": str,
    "open_loop_freq_hz": float,
    "undersampled": bool,
    "open_loop_zeta": float,
    "s_plane_freq_hz": _finite,
    "s_plane_zeta": _finite,
}


SOURCE_KEYS = ("source", "source_file", "source_sha256", "source_format")
"""The provenance attributes of an imported group, reported as they are."""


def source_summary(group: dict) -> dict:
    """``show --json`` keys of where an imported group's data came from: :data:`SOURCE_KEYS`
    (the importing command, the file as given, its SHA-256, its format); ``{}`` for a group a
    ppftool stage computed."""
    if "source" not in group:
        return {}
    return {key: group.get(key) for key in SOURCE_KEYS}


def model_summary(group: dict) -> dict:
    """``show --json`` keys of ``/model``: ``modes, zeros, parameters, dc_gain,
    disturbance_dc_gain, static_correction``, ``update`` for a model ``update`` fitted
    (:func:`update_summary`) and, for an imported plant, ``inputs, adc_gain, feedthrough`` and
    :data:`SOURCE_KEYS`.

    An imported plant has no beam: ``parameters`` are the import's options,
    ``disturbance_dc_gain`` is ``None`` without a disturbance input, ``static_correction``
    ``None`` (``feedthrough`` is the row of ``D``, ``inputs`` the group's ``input_names``).

    Parameters
    ----------
    group : dict
        The ``/model`` group as :mod:`ppftool.stagefile` reads it (or as ``model_record`` makes
        it); the other ``*_summary`` functions take their stage's group the same way.
    """
    modes = [
        {"n": int(n), "freq_hz": float(f), "zeta": float(z)}
        for n, f, z in zip(group["mode_n"], group["freq_hz"], group["zeta"])
    ]
    dc_gain = [float(g) for g in np.atleast_1d(group["dc_gain"])]
    correction = group.get("static_correction")
    out = {
        "modes": modes,
        "zeros": _pairs(group["zeros"]),
        "parameters": json.loads(group.get("parameters") or "{}"),
        "dc_gain": dc_gain[0],
        "disturbance_dc_gain": dc_gain[1] if len(dc_gain) > 1 else None,
        "static_correction": None if correction is None else [float(v) for v in correction],
    }
    if "update" in group:
        out["update"] = update_summary(group["update"], len(group["freq_hz"]))
    if is_imported_model(group):
        out["inputs"] = _plain(group.get("input_names"))
        out["adc_gain"] = model_adc_gain(group)
        out["feedthrough"] = [float(v) for v in group["D"][0]] if "D" in group else None
    return {**out, **source_summary(group)}


def _paired_rows(table: dict) -> list[dict]:
    """``/model/update/modes`` (or ``zeros``) as rows; ``model_mode`` null where unpaired."""
    rows = []
    for i, mode in enumerate(table["model_mode"]):
        paired = int(mode) > 0
        measured, updated = float(table["measured_hz"][i]), float(table["updated_hz"][i])
        rows.append(
            {
                "measured_hz": measured,
                "measured_std_hz": float(table["measured_std_hz"][i]),
                "model_mode": int(mode) if paired else None,
                "nominal_hz": float(table["nominal_hz"][i]) if paired else None,
                "updated_hz": updated if paired else None,
                "residual_hz": updated - measured if paired else None,
            }
        )
    return rows


def update_summary(group: dict, model_modes: int) -> dict:
    """``show --json`` keys of ``/model/update`` (of a ``/model`` of ``model_modes`` modes):
    ``parameters`` (``{name, before, value, std, identifiable}`` each, ``std`` null when not
    identifiable), ``residual_hz`` (updated minus measured, per paired mode), ``modes`` and
    ``zeros`` (the paired tables; ``zeros`` null unless fitted), ``unpaired_model_modes`` (the
    model's modes no measured one pairs with, from 1), ``correlation``, ``gains`` (``{dc,
    feedthrough}``: ``{measured, nominal, updated}`` for those fitted), ``use, source,
    chi_square, reduced_chi_square, degrees_of_freedom, covariance_scaled, evaluations,
    pairings, notes``."""
    identifiable = [bool(v) for v in group["identifiable"]]
    parameters = [
        {
            "name": str(name),
            "before": float(before),
            "value": float(value),
            "std": _finite(std) if ok else None,
            "identifiable": ok,
        }
        for name, before, value, std, ok in zip(
            group["names"], group["before"], group["value"], group["std"], identifiable
        )
    ]
    modes = _paired_rows(group["modes"])
    gains = {
        key: {stage: float(group[f"{stage}_{key}"]) for stage in ("measured", "nominal", "updated")}
        for key in ("dc", "feedthrough")
        if f"measured_{key}" in group
    }
    return {
        "parameters": parameters,
        "residual_hz": [row["residual_hz"] for row in modes if row["model_mode"] is not None],
        "modes": modes,
        "zeros": _paired_rows(group["zeros"]) if "zeros" in group else None,
        "unpaired_model_modes": sorted(
            set(range(1, model_modes + 1)) - {row["model_mode"] for row in modes}
        ),
        "correlation": [[_finite(c) for c in row] for row in np.asarray(group["correlation"])],
        "gains": gains,
        "use": _plain(group.get("use")),
        "source": group.get("source"),
        **{
            key: _plain(group.get(key))
            for key in ("chi_square", "reduced_chi_square", "degrees_of_freedom")
        },
        "covariance_scaled": bool(group.get("covariance_scaled")),
        "evaluations": _plain(group.get("evaluations")),
        "pairings": _plain(group.get("pairings")),
        "notes": [n for n in str(group.get("notes") or "").split("\n") if n],
    }


def measure_summary(group: dict) -> dict:
    """``show --json`` keys of ``/measure``: ``fs, df_hz, nperseg, n_averages, estimator,
    excitation, freq_range_hz, coherence_median, clipped_fraction, grid_uniform,
    coherence_given`` and, for an imported FRF, :data:`SOURCE_KEYS`.

    ``df_hz`` is fs / nperseg, or for a group without them (an imported FRF) the median spacing
    of the lines, and ``grid_uniform`` says whether every spacing is that one (to 1e-6);
    ``fs``, ``nperseg``, ``n_averages``, ``estimator``, ``excitation`` and
    ``clipped_fraction`` are ``None`` where the group does not hold them.
    """
    freq = np.asarray(group["freq_hz"], dtype=float)
    spacing = np.diff(freq)
    median = float(np.median(spacing)) if spacing.size else None
    uniform = median is None or bool(np.all(np.abs(spacing - median) <= 1e-6 * median))
    fs, nperseg = group.get("fs"), group.get("nperseg")
    analyzer = fs is not None and nperseg is not None
    return {
        "fs": float(fs) if fs is not None else None,
        "df_hz": float(fs) / int(nperseg) if analyzer else median,
        "nperseg": int(nperseg) if nperseg is not None else None,
        "n_averages": _plain(group.get("n_averages")),
        "estimator": group.get("estimator"),
        "excitation": group.get("excitation"),
        "freq_range_hz": [float(freq[0]), float(freq[-1])],
        "coherence_median": float(np.median(group["coherence"])),
        "clipped_fraction": _plain(group.get("clipped_fraction")),
        "grid_uniform": uniform,
        "coherence_given": bool(group.get("coherence_given", True)),
        **source_summary(group),
    }


_QUALITY_COLUMNS = {
    "std_freq_hz": _finite,
    "std_zeta": _finite,
    "lines_in_band": _finite,
    "coherence": _finite,
    "poorly_resolved": bool,
}


def identify_summary(group: dict) -> dict:
    """``show --json`` keys of ``/identify``: ``poles, zeros, gain, dc_gain, fit_error_db,
    band_hz, residual, notes, modes``.

    Each ``modes`` row: ``freq_hz, zeta, band_hz, band_fit_error_db`` and the quality columns
    ``std_freq_hz, std_zeta, lines_in_band, coherence, poorly_resolved`` (``None`` in a file
    from before them); ``notes`` is the list of the group's notes.
    """
    m = group["modes"]
    n = len(m["freq_hz"])
    quality = {
        key: [convert(v) for v in m[key]] if key in m else [None] * n
        for key, convert in _QUALITY_COLUMNS.items()
    }
    return {
        "poles": _pairs(group["poles"]),
        "zeros": _pairs(group["zeros"]),
        "gain": float(group["gain"]),
        "dc_gain": float(group["dc_gain"]),
        "fit_error_db": float(group["fit_error_db"]),
        "band_hz": [float(group["fmin"]), float(group["fmax"])],
        "residual": float(group["residual"]),
        "notes": [note for note in str(group.get("notes") or "").split("\n") if note],
        "modes": [
            {
                "freq_hz": float(m["freq_hz"][i]),
                "zeta": float(m["zeta"][i]),
                "band_hz": [float(m["band_lo_hz"][i]), float(m["band_hi_hz"][i])],
                "band_fit_error_db": float(m["band_fit_error_db"][i]),
                **{key: column[i] for key, column in quality.items()},
            }
            for i in range(n)
        ],
    }


def design_summary(group: dict) -> dict:
    """``show --json`` keys of ``/design``: ``method, plant, sign, filters, closed_loop, stable,
    gain_margin, dc_loop_gain, negative_imaginary, notes, objective`` (``None`` unless the method
    was ``optimize``), ``feedthrough_compensation`` (V/V), ``feedthrough_compensation_mode``,
    ``certified_by`` (``negative-imaginary`` or ``eigenvalues``) and the whole-band report
    (:func:`ppftool.summary_spillover.spillover_summary`)."""
    filters = _rows(group["filters"], _FILTER_COLUMNS)
    closed_loop = _rows(group["closed_loop"], _CLOSED_LOOP_COLUMNS)
    out = {
        "method": group["method"],
        "plant": group["plant"],
        "sign": int(group["sign"]),
        "filters": filters,
        "closed_loop": closed_loop,
        "stable": bool(group["stable"]),
        "gain_margin": float(group["gain_margin"]),
        "dc_loop_gain": float(group["dc_loop_gain"]),
        "negative_imaginary": bool(group["negative_imaginary"]),
        "notes": [n for n in str(group.get("notes", "")).split("\n") if n],
        "objective": None,
        "feedthrough_compensation": float(group.get("feedthrough_compensation", 0.0)),
        "feedthrough_compensation_mode": str(group.get("feedthrough_compensation_mode", "none")),
        "certified_by": str(group.get("certified_by", "negative-imaginary")),
        **spillover_summary(group),
    }
    if "objective" in group:
        o = group["objective"]
        out["objective"] = {
            "fs": float(o["fs"]),
            "objective_db": float(o["objective_db"]),
            "rule_objective_db": float(o["rule_objective_db"]),
            "open_loop_objective_db": float(o["open_loop_objective_db"]),
            "improved": bool(o["improved"]),
            "frequency_tolerance": float(o.get("frequency_tolerance", 0.0)),
            "objective_kind": str(o.get("objective_kind", "targeted")),
            "max_amplification_db": _finite(o.get("max_amplification_db", np.nan)),
            "rule_max_amplification_db": _finite(o.get("rule_max_amplification_db", np.nan)),
        }
    return out


RUN_KEYS = (
    "fs",
    "duration",
    "t_on",
    "disturbance",
    "reduction_db",
    "amplitude_before",
    "amplitude_after",
    "rms_before",
    "rms_after",
    "stable",
    "saturated_fraction",
    "diverged",
    "spectral_radius",
    "clipped_fraction",
    "stopped_at_s",
    "divergence_bound",
)
"""The ``show --json`` keys of ``/run`` stored as the group's attributes, read back as they are."""


def run_summary(group: dict) -> dict:
    """``show --json`` keys of ``/run``: :data:`RUN_KEYS`, ``mode_peak_change_db``,
    ``band_reduction_db`` (``{freq_hz, band_hz, reduction_db}`` per targeted mode),
    ``feedthrough_compensation``, ``sine_start``, ``store``, ``notes`` and ``sines`` (``None``
    where a key does not apply; a file from before compensation and steady sines reads 0 and
    ``rest``, one from before store modes ``full``, or ``decimated`` with ``decimate`` > 1; one
    from before ``stopped_at_s`` the time of its last sample when it diverged, else its
    duration, and ``clipped_fraction`` ``None``: not counted).

    ``group`` is the group read from a stage file or the record ``ppftool.run.run_record``
    makes, numpy scalars and all: the summary is the same.
    """
    out = {key: _plain(group.get(key)) for key in RUN_KEYS}
    if out["stopped_at_s"] is None and out["fs"]:  # a file from before it
        n = int(group.get("n_steps", 0))
        out["stopped_at_s"] = (n - 1) / out["fs"] if out["diverged"] else out["duration"]
    disturbance = out["disturbance"]
    out["disturbance"] = [disturbance] if isinstance(disturbance, str) else list(disturbance)
    changes = group.get("mode_peak_change")
    out["mode_peak_change_db"] = (
        None
        if changes is None
        else [
            {"freq_hz": float(f), "change_db": float(c)}
            for f, c in zip(changes["freq_hz"], changes["change_db"])
        ]
    )
    bands = group.get("band_reduction")
    out["band_reduction_db"] = (
        None
        if bands is None
        else [
            {"freq_hz": float(f), "band_hz": [float(lo), float(hi)], "reduction_db": float(r)}
            for f, lo, hi, r in zip(
                bands["freq_hz"], bands["lo_hz"], bands["hi_hz"], bands["reduction_db"]
            )
        ]
    )
    out["feedthrough_compensation"] = float(group.get("feedthrough_compensation", 0.0))
    out["sine_start"] = str(group.get("sine_start", "rest"))
    decimated = int(group.get("decimate", 1)) > 1  # a file from before store modes
    out["store"] = str(group.get("store") or ("decimated" if decimated else "full"))
    out["notes"] = [n for n in str(group.get("notes", "")).split("\n") if n]
    sines = group["sines"]
    out["sines"] = [
        {
            "freq_hz": float(f),
            "amplitude_before": _finite(b),
            "amplitude_after": _finite(a),
            "reduction_db": _finite(r),
        }
        for f, b, a, r in zip(
            sines["freq_hz"],
            sines["amplitude_before"],
            sines["amplitude_after"],
            sines["reduction_db"],
        )
    ]
    return out


def _prediction_summary(group: dict) -> dict:
    return {
        "closed_loop": _rows(group["closed_loop"], _SAMPLED_COLUMNS),
        "stable": bool(group["stable"]),
        "max_abs_z": float(group["max_abs_z"]),
        "gain_margin": float(group["gain_margin"]),
        **spillover_summary(group),
    }


def discretize_summary(record: dict) -> dict:
    """``show --json`` keys of ``/discretize``.

    ``fs, method, prewarp, delay, feedthrough_compensation``, and ``closed_loop, stable,
    max_abs_z, gain_margin`` with the whole-band report (``spillover, max_amplification_db,
    max_amplification_hz``) for the identified plant (the truth plant when there is no
    identified one: ``plant`` says which), and ``truth`` with the same for the model plant when
    both are present.
    Each ``closed_loop`` row: ``freq_hz, zeta, kind, open_loop_freq_hz, undersampled`` and, for
    Table 6.1's other columns, ``open_loop_zeta, s_plane_freq_hz, s_plane_zeta`` (NaN when
    ``/design`` has no matching pole).
    """
    primary = record["identified"] if "identified" in record else record["truth"]
    out = {
        "fs": float(record["fs"]),
        "method": str(record["method"]),
        "plant": "identified" if "identified" in record else "truth",
        "prewarp": bool(record["prewarp"]),
        "delay": float(record["delay"]),
        "feedthrough_compensation": float(record.get("feedthrough_compensation", 0.0)),
        "state_update": str(record.get("state_update", "simultaneous")),
        **_prediction_summary(primary),
    }
    if "identified" in record and "truth" in record:
        out["truth"] = _prediction_summary(record["truth"])
    return out
