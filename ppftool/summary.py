"""What ``ppftool show`` reports: a JSON-ready summary of each stage group and its text form.

Each stage contributes one function turning its group (as read by ``stagefile``) into a plain
dictionary whose keys are the published ``show --json`` keys (docs/SHOW_JSON.md), and one that
renders that dictionary as text tables. Keys, once published, are kept; new ones are added.
"""

import json

import numpy as np

from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.stagefile import StageFile
from ppftool.summary_spillover import spillover_summary, spillover_text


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


def model_summary(group: dict) -> dict:
    """``show --json`` keys of ``/model``: ``modes, zeros, parameters, dc_gain,
    disturbance_dc_gain, static_correction``.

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
    return {
        "modes": modes,
        "zeros": _pairs(group["zeros"]),
        "parameters": json.loads(group["parameters"]),
        "dc_gain": float(group["dc_gain"][0]),
        "disturbance_dc_gain": float(group["dc_gain"][1]),
        "static_correction": [float(v) for v in group["static_correction"]],
    }


def measure_summary(group: dict) -> dict:
    """``show --json`` keys of ``/measure``: ``fs, df_hz, nperseg, n_averages, estimator,
    excitation, freq_range_hz, coherence_median, clipped_fraction``."""
    freq = group["freq_hz"]
    return {
        "fs": float(group["fs"]),
        "df_hz": float(group["fs"]) / int(group["nperseg"]),
        "nperseg": int(group["nperseg"]),
        "n_averages": int(group["n_averages"]),
        "estimator": group["estimator"],
        "excitation": group["excitation"],
        "freq_range_hz": [float(freq[0]), float(freq[-1])],
        "coherence_median": float(np.median(group["coherence"])),
        "clipped_fraction": float(group.get("clipped_fraction", 0.0)),
    }


def identify_summary(group: dict) -> dict:
    """``show --json`` keys of ``/identify``: ``poles, zeros, gain, dc_gain, fit_error_db,
    band_hz, residual, modes``."""
    m = group["modes"]
    return {
        "poles": _pairs(group["poles"]),
        "zeros": _pairs(group["zeros"]),
        "gain": float(group["gain"]),
        "dc_gain": float(group["dc_gain"]),
        "fit_error_db": float(group["fit_error_db"]),
        "band_hz": [float(group["fmin"]), float(group["fmax"])],
        "residual": float(group["residual"]),
        "modes": [
            {
                "freq_hz": float(m["freq_hz"][i]),
                "zeta": float(m["zeta"][i]),
                "band_hz": [float(m["band_lo_hz"][i]), float(m["band_hi_hz"][i])],
                "band_fit_error_db": float(m["band_fit_error_db"][i]),
            }
            for i in range(len(m["freq_hz"]))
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
)
"""The ``show --json`` keys of ``/run`` stored as the group's attributes, read back as they are."""


def run_summary(group: dict) -> dict:
    """``show --json`` keys of ``/run``: :data:`RUN_KEYS`, ``mode_peak_change_db``,
    ``band_reduction_db`` (``{freq_hz, band_hz, reduction_db}`` per targeted mode),
    ``feedthrough_compensation``, ``sine_start``, ``notes`` and ``sines`` (``None`` where a key
    does not apply; a file from before compensation and steady sines reads 0 and ``rest``).

    ``group`` is the group read from a stage file or the record ``ppftool.run.run_record``
    makes, numpy scalars and all: the summary is the same.
    """
    out = {key: _plain(group.get(key)) for key in RUN_KEYS}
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
        **_prediction_summary(primary),
    }
    if "identified" in record and "truth" in record:
        out["truth"] = _prediction_summary(record["truth"])
    return out


def _pole_table_text(title: str, part: dict) -> str:
    def pair(freq, zeta):
        if freq is None or not np.isfinite(freq):
            return ["", ""]
        return [f"{freq:.1f}", f"{zeta:.4f}"]

    rows, structure, filt = [], 0, 0
    for p in part["closed_loop"]:
        if p["kind"] == "filter":
            filt += 1
            label = f"filter {filt}"
        else:
            structure += 1
            label = f"pole {structure}"
        rows.append(
            [
                label,
                *pair(p["open_loop_freq_hz"], p["open_loop_zeta"]),
                *pair(p["s_plane_freq_hz"], p["s_plane_zeta"]),
                *pair(p["freq_hz"], p["zeta"]),
                "undersampled" if p["undersampled"] else "",
            ]
        )
    head = (
        f"{title}: {'stable' if part['stable'] else 'UNSTABLE'}, max |z| "
        f"{part['max_abs_z']:.6f}, gain margin {part['gain_margin']:.3f}"
    )
    table = _table(
        ["pole", "open loop Hz", "zeta", "s-plane Hz", "zeta", "z-plane Hz", "zeta", ""], rows
    )
    return f"{head}\n{table}"


def discretize_text(summary: dict) -> str:
    """``/discretize`` as text: Table 6.1's layout (open loop, s-plane and z-plane closed loop)."""
    head = (
        f"discretize: fs {summary['fs']:g} Hz, {summary['method']}"
        f"{' prewarped' if summary.get('prewarp') else ''}, "
        f"computational delay {summary.get('delay', 0.0):g} samples" + _compensation_text(summary)
    )
    identified = summary.get("plant", "identified") == "identified"
    first = "identified plant" if identified else "truth plant (/model)"
    parts = [head, _pole_table_text(first, summary), spillover_text(summary, "  ")]
    if "truth" in summary:
        parts.append(_pole_table_text("truth plant (/model)", summary["truth"]))
        parts.append(spillover_text(summary["truth"], "  "))
    return "\n\n".join(p for p in parts if p)


def _compensation_text(summary: dict) -> str:
    dc = summary.get("feedthrough_compensation", 0.0)
    mode = summary.get("feedthrough_compensation_mode")
    if not dc:
        return ", no feedthrough compensation" if mode is not None else ""
    return f", feedthrough compensation {dc:.6g} V/V" + (f" ({mode})" if mode else "")


def summarize(stage_file: StageFile) -> dict:
    """The whole ``show --json`` object: ``stages`` (in the file's order) and one summary per
    stage (:data:`STAGES`)."""
    out = {"stages": stage_file.stages}
    for stage in stage_file.stages:
        if stage in STAGES:
            out[stage] = STAGES[stage][0](stage_file.groups[stage])
    return out


def to_json(summary: dict) -> str:
    """Strict JSON (a NaN or infinity becomes null, so every JSON reader accepts the output).

    Examples
    --------
    >>> print(to_json({"gain": float("nan"), "rows": [1.5, float("inf")]}))
    {
      "gain": null,
      "rows": [
        1.5,
        null
      ]
    }
    """
    return json.dumps(_strict(summary), indent=2, allow_nan=False)


def _strict(value):
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _table(headers: list[str], rows: list[list[str]]) -> str:
    """Right-aligned columns under their headers and a rule of dashes."""
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)
    ]
    line = "  ".join(h.rjust(w) for h, w in zip(headers, widths))
    body = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join([line, "  ".join("-" * w for w in widths), *body])


def model_text(summary: dict) -> str:
    """``/model`` as text: the mode table beside the control-path zeros."""
    p = summary["parameters"]
    zeros = summary["zeros"]
    rows = []
    for i, mode in enumerate(summary["modes"]):
        zero = zeros[i] if i < len(zeros) else None
        rows.append(
            [
                str(mode["n"]),
                f"{mode['freq_hz']:.2f}",
                f"{mode['zeta']:.4f}",
                f"{zero['freq_hz']:.2f}" if zero else "",
                f"{zero['zeta']:.4f}" if zero else "",
            ]
        )
    head = (
        f"model: {p['modes']}-mode beam, {p['length'] * 1e3:.1f} x {p['width'] * 1e3:.1f} x "
        f"{p['thickness'] * 1e3:.3f} mm, E = {p['youngs'] / 1e9:.3g} GPa, "
        f"rho = {p['density']:.0f} kg/m^3, support stiffness {p['support_stiffness']:.4g} N m/rad\n"
        f"  control patch at {p['actuator_at'] * 1e3:.1f} mm, disturbance patch at "
        f"{p['disturbance_at'] * 1e3:.1f} mm, sensor at {p['sensor_at'] * 1e3:.1f} mm\n"
        f"  DC gain control->sensor {summary['dc_gain']:.6g} V/V "
        f"(static correction {summary['static_correction'][0]:.4g}), "
        f"disturbance->sensor {summary['disturbance_dc_gain']:.6g} V/V\n"
    )
    return head + _table(["mode", "freq Hz", "zeta", "zero Hz", "zero zeta"], rows)


def measure_text(summary: dict) -> str:
    """``/measure`` as text: how the FRF was estimated."""
    lo, hi = summary["freq_range_hz"]
    return (
        f"measure: {summary['estimator']} FRF from {summary['excitation']} excitation, "
        f"fs {summary['fs']:g} Hz, {summary['nperseg']}-sample segments "
        f"(df {summary['df_hz']:.4g} Hz), "
        f"{summary['n_averages']} averages, {lo:.4g}-{hi:.4g} Hz\n"
        f"  median coherence {summary['coherence_median']:.4f}, "
        f"ADC clipped {summary['clipped_fraction']:.2%} of samples"
    )


def identify_text(summary: dict, model: dict | None) -> str:
    """``/identify`` as text: each identified mode beside the model's truth when the file has it."""
    truth = model["modes"] if model else []
    true_zeros = model["zeros"] if model else []

    def nearest(items, f):
        return min(items, key=lambda x: abs(x["freq_hz"] - f)) if items else None

    rows = []
    for pole, mode in zip(summary["poles"], summary["modes"]):
        t = nearest(truth, pole["freq_hz"])
        zero = nearest(summary["zeros"], pole["freq_hz"] * 1.01)
        tz = nearest(true_zeros, zero["freq_hz"]) if zero and true_zeros else None
        rows.append(
            [
                f"{pole['freq_hz']:.3f}",
                f"{pole['zeta']:.5f}",
                f"{t['freq_hz']:.3f}" if t else "",
                f"{t['zeta']:.5f}" if t else "",
                f"{100 * (pole['freq_hz'] / t['freq_hz'] - 1):+.3f}" if t else "",
                f"{zero['freq_hz']:.3f}" if zero else "",
                f"{tz['freq_hz']:.3f}" if tz else "",
                f"{mode['band_fit_error_db']:.3f}",
            ]
        )
    lo, hi = summary["band_hz"]
    head = (
        f"identify: {len(summary['poles'])} pole pairs in {lo:.3g}-{hi:.4g} Hz, "
        f"fit error {summary['fit_error_db']:.3f} dB, DC gain {summary['dc_gain']:.5g}, "
        f"residual {summary['residual']:.4g}"
    )
    table = _table(
        [
            "pole Hz",
            "zeta",
            "model Hz",
            "model zeta",
            "error %",
            "zero Hz",
            "model zero Hz",
            "band dB",
        ],
        rows,
    )
    return f"{head}\n{table}"


def design_text(summary: dict) -> str:
    """``/design`` as text: the filter table and the open- vs closed-loop damping table."""
    filters = _table(
        ["filter", "target Hz", "freq Hz", "zeta", "gain", "gain fraction"],
        [
            [
                str(i + 1),
                f"{f['target_hz']:.2f}",
                f"{f['freq_hz']:.2f}",
                f"{f['zeta']:.4f}",
                f"{f['gain']:.4g}",
                f"{f['gain_fraction']:.3f}",
            ]
            for i, f in enumerate(summary["filters"])
        ],
    )
    poles = _table(
        ["kind", "open loop Hz", "zeta", "closed loop Hz", "zeta", "damping x"],
        [
            [
                p["kind"],
                f"{p['open_loop_freq_hz']:.2f}",
                f"{p['open_loop_zeta']:.4f}",
                f"{p['freq_hz']:.2f}",
                f"{p['zeta']:.4f}",
                f"{p['zeta'] / p['open_loop_zeta']:.2f}" if p["open_loop_zeta"] > 0 else "",
            ]
            for p in summary["closed_loop"]
        ],
    )
    head = (
        f"design: {summary['method']} on the {summary['plant']} plant, sign {summary['sign']:+d}, "
        f"{'stable' if summary['stable'] else 'UNSTABLE'}, "
        f"gain margin {summary['gain_margin']:.3f}, "
        f"dc_loop_gain {summary['dc_loop_gain']:.4f} "
        f"({'negative-imaginary plant' if summary['negative_imaginary'] else 'plant not NI'})"
        + _compensation_text(summary)
    )
    if summary.get("certified_by") == "eigenvalues":
        head += "\n  certified by eigenvalues and gain margin only (the plant is not NI)"
    objective = summary["objective"]
    if objective:
        head += (
            f"\n  largest targeted peak at fs {objective['fs']:g} Hz"
            + (
                f" (plant frequencies +-{objective['frequency_tolerance']:.0%})"
                if objective["frequency_tolerance"]
                else ""
            )
            + ": open loop "
            f"{objective['open_loop_objective_db']:.2f} dB, "
            f"rule {objective['rule_objective_db']:.2f} dB, "
            f"optimized {objective['objective_db']:.2f} dB"
        )
    head += "".join(f"\n  note: {n}" for n in summary["notes"])
    band = spillover_text(summary)
    return f"{head}\n{filters}\n\n{poles}" + (f"\n\n{band}" if band else "")


def run_text(summary: dict) -> str:
    """``/run`` as text: the disturbance, the reductions, stability."""
    t_on = "never" if summary["t_on"] is None else f"{summary['t_on']:g} s"
    lines = [
        f"run: {summary['duration']:g} s at {summary['fs']:g} Hz, control on at {t_on}, "
        f"disturbance {' + '.join(summary['disturbance'])}; "
        f"{'stable' if summary['stable'] else 'UNSTABLE'}"
        f"{' (diverged)' if summary['diverged'] else ''}, "
        f"{summary['saturated_fraction']:.2%} of samples saturated",
        f"  feedthrough compensation {summary.get('feedthrough_compensation', 0.0):.4g} V/V"
        + (
            ", sines in steady state from t = 0"
            if summary.get("sine_start") == "steady"
            else ", sines from rest at t = 0"
        )
        * bool(summary["sines"]),
    ]
    for sine in summary["sines"]:
        if sine["reduction_db"] is not None:
            lines.append(
                f"  {sine['freq_hz']:g} Hz: amplitude {sine['amplitude_before']:.4g} V before, "
                f"{sine['amplitude_after']:.4g} V after: reduction {sine['reduction_db']:.2f} dB"
            )
    if summary["rms_before"] is not None:
        lines.append(
            f"  RMS {summary['rms_before']:.4g} V before, {summary['rms_after']:.4g} V after"
        )
    if summary["mode_peak_change_db"]:
        lines.append(
            _table(
                ["mode Hz", "peak change dB"],
                [
                    [f"{c['freq_hz']:.1f}", f"{c['change_db']:+.2f}"]
                    for c in summary["mode_peak_change_db"]
                ],
            )
        )
    for b in summary.get("band_reduction_db") or ():
        lo, hi = b["band_hz"]
        lines.append(
            f"  {b['freq_hz']:.4g} Hz mode: power in {lo:.4g}-{hi:.4g} Hz "
            f"reduced {b['reduction_db']:.2f} dB"
        )
    lines += [f"  note: {n}" for n in summary.get("notes", ())]
    return "\n".join(lines)


STAGES = {
    "model": (model_summary, model_text),
    "measure": (measure_summary, measure_text),
    "identify": (identify_summary, identify_text),
    "design": (design_summary, design_text),
    "discretize": (discretize_summary, discretize_text),
    "run": (run_summary, run_text),
}
"""Each stage's summary function and its text form, by the stage's name."""


def render_text(stage_file: StageFile) -> str:
    """The human summary printed by ``ppftool show``: the file's stages, then each stage's text."""
    summary = summarize(stage_file)
    parts = [f"{stage_file.name}: stages {', '.join(summary['stages']) or '(none)'}"]
    for stage in summary["stages"]:
        if stage not in STAGES:
            continue
        text = STAGES[stage][1]
        extra = (summary.get("model"),) if stage == "identify" else ()  # beside the truth
        parts.append(text(summary[stage], *extra))
    return "\n\n".join(parts) + "\n"
