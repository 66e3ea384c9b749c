"""What ``ppftool show`` reports: a JSON-ready summary of each stage group and its text form.

Each stage contributes one function turning its group (as read by ``stagefile``) into a plain
dictionary whose keys are the published ``show --json`` keys (docs/SHOW_JSON.md), and one that
renders that dictionary as text tables. Keys, once published, are kept; new ones are added.
"""

import json

import numpy as np

from ppftool.stagefile import StageFile
from ppftool.statespace import pole_frequency_damping


def _pairs(values) -> list[dict]:
    freq, zeta = pole_frequency_damping(np.asarray(values))
    return [{"freq_hz": float(f), "zeta": float(z)} for f, z in zip(freq, zeta)]


def model_summary(group: dict) -> dict:
    """``show --json`` keys of ``/model``."""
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


SUMMARIES = {"model": model_summary}


def summarize(stage_file: StageFile) -> dict:
    """The whole ``show --json`` object."""
    out = {"stages": stage_file.stages}
    for stage in stage_file.stages:
        if stage in SUMMARIES:
            out[stage] = SUMMARIES[stage](stage_file.groups[stage])
    return out


def to_json(summary: dict) -> str:
    return json.dumps(summary, indent=2, allow_nan=True)


def _table(headers: list[str], rows: list[list[str]]) -> str:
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


TEXTS = {"model": model_text}


def render_text(stage_file: StageFile) -> str:
    """The human summary printed by ``ppftool show``."""
    summary = summarize(stage_file)
    parts = [f"{stage_file.name}: stages {', '.join(summary['stages']) or '(none)'}"]
    for stage in summary["stages"]:
        if stage in TEXTS:
            parts.append(TEXTS[stage](summary[stage]))
    return "\n\n".join(parts) + "\n"
