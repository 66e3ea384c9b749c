"""What ``ppftool show`` reports: the whole ``show --json`` object of a stage file and its text.

Each stage contributes one function turning its group into the published ``show --json`` keys
(:mod:`ppftool.summary_stages`, docs/SHOW_JSON.md) and one rendering them as text
(:mod:`ppftool.summary_text`); this module puts them together for a whole file.
"""

import json

import numpy as np

from ppftool.stagefile import StageFile
from ppftool.summary_stages import (
    design_summary,
    discretize_summary,
    identify_summary,
    measure_summary,
    model_summary,
    run_summary,
)
from ppftool.summary_text import (
    design_text,
    discretize_text,
    identify_text,
    measure_text,
    model_text,
    run_text,
)

SHOW_NEEDS = {
    "model": ("mode_n", "freq_hz", "zeta", "zeros", "dc_gain"),
    "measure": ("freq_hz", "coherence"),
    "identify": (
        *("poles", "zeros", "gain", "dc_gain", "fit_error_db", "fmin", "fmax", "residual"),
        *(f"modes/{k}" for k in ("freq_hz", "zeta", "band_lo_hz", "band_hi_hz")),
        "modes/band_fit_error_db",
    ),
    "design": ("filters/gain_fraction",),
    "run": (
        *("fs", "duration", "disturbance", "saturated_fraction", "stable", "diverged"),
        *(f"sines/{k}" for k in ("freq_hz", "amplitude_before", "amplitude_after")),
    ),
}
"""The items ``show`` needs that a group's schema does not require (``ppftool.stage_schema``:
``/model``, ``/measure`` and ``/identify`` may be built by hand with fewer items, ``/run`` is
read by no stage); everything else they report is optional or required on read."""


def summarize(stage_file: StageFile) -> dict:
    """The whole ``show --json`` object: ``stages`` (in the file's order) and one summary per
    stage (:data:`STAGES`).

    Raises
    ------
    StageFileError
        Naming the group and the item of :data:`SHOW_NEEDS` the file lacks.
    """
    out = {"stages": stage_file.stages}
    for stage in stage_file.stages:
        stage_file.items(stage, SHOW_NEEDS.get(stage, ()), "show")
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
