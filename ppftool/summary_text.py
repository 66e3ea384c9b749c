"""What ``ppftool show`` prints: each stage's ``show --json`` dictionary
(:mod:`ppftool.summary_stages`) rendered as text, its tables right-aligned under their headers.
"""

import numpy as np

from ppftool.summary_spillover import spillover_text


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
    if summary.get("state_update") == "in-place":
        head += ", filter states updated in place (PPF_T8.C's order)"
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


def _table(headers: list[str], rows: list[list[str]]) -> str:
    """Right-aligned columns under their headers and a rule of dashes."""
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)
    ]
    line = "  ".join(h.rjust(w) for h, w in zip(headers, widths))
    body = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join([line, "  ".join("-" * w for w in widths), *body])


def source_text(summary: dict) -> str:
    """Where an imported group's data came from, one indented line (``""`` for computed data)."""
    if not summary.get("source"):
        return ""
    digest = summary.get("source_sha256") or ""
    return (
        f"\n  imported by 'ppftool {summary['source']}' from {summary.get('source_file')} "
        f"({summary.get('source_format')}, sha256 {digest[:16]}{'...' if digest else ''})"
    )


def model_text(summary: dict) -> str:
    """``/model`` as text: the plant (the beam's geometry, or an imported plant's inputs and
    source), then the mode table beside the control-path zeros."""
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
    head = _beam_text(summary) if _is_beam(summary) else _plant_text(summary)
    table = _table(["mode", "freq Hz", "zeta", "zero Hz", "zero zeta"], rows)
    return head + "\n" + table + (update_text(summary["update"]) if "update" in summary else "")


def update_text(update: dict) -> str:
    """``/model/update`` as text (after the model's table): how the model was fitted, each
    parameter before and after with its standard deviation, then each measured mode (and zero)
    against the nominal and updated model, the unpaired ones and the notes."""
    reduced = update.get("reduced_chi_square")
    source = "/identify" if update["source"] == "identify" else "--frequencies"
    head = (
        f"\n\nupdate: fitted to {source}"
        f" ({', '.join(update['use'] or ['poles'])}), chi-square {update['chi_square']:.4g} on "
        f"{update['degrees_of_freedom']} degrees of freedom"
        + ("" if reduced is None else f" (reduced {reduced:.3g})")
        + (
            ", covariance scaled by it"
            if update["covariance_scaled"]
            else ", covariance not scaled (reduced chi-square at most 1)"
        )
        + f", {update['evaluations']} model evaluations"
    )
    parameters = _table(
        ["parameter", "before", "after", "+- std", "identifiable"],
        [
            [
                p["name"],
                f"{p['before']:.6g}",
                f"{p['value']:.6g}",
                f"{p['std']:.3g}" if p["std"] is not None else "",
                "yes" if p["identifiable"] else "not identifiable from this data",
            ]
            for p in update["parameters"]
        ],
    )
    parts = [head, parameters]
    for what, rows in (("mode", update["modes"]), ("zero", update.get("zeros") or [])):
        if not rows:
            continue
        parts.append(
            _table(
                [what, "measured Hz", "+- std", "model", "nominal Hz", "updated Hz", "residual Hz"],
                [
                    [
                        str(i + 1),
                        f"{r['measured_hz']:.3f}",
                        f"{r['measured_std_hz']:.2g}",
                        *(
                            [str(r["model_mode"]), f"{r['nominal_hz']:.3f}"]
                            + [f"{r['updated_hz']:.3f}", f"{r['residual_hz']:+.4f}"]
                            if r["model_mode"] is not None
                            else ["unpaired", "", "", ""]
                        ),
                    ]
                    for i, r in enumerate(rows)
                ],
            )
        )
    if update.get("unpaired_model_modes"):
        listed = ", ".join(map(str, update["unpaired_model_modes"]))
        parts.append(f"  model modes no measured mode pairs with: {listed}")
    for key, g in update.get("gains", {}).items():
        parts.append(
            f"  {'DC gain' if key == 'dc' else 'feedthrough'}: measured {g['measured']:.6g}, "
            f"nominal {g['nominal']:.6g}, updated {g['updated']:.6g} V/V"
        )
    parts += [f"  note: {n}" for n in update.get("notes", ())]
    return "\n".join(parts)


_BEAM_KEYS = ("modes", "length", "width", "thickness", "youngs", "density")
_BEAM_KEYS += ("support_stiffness", "actuator_at", "disturbance_at", "sensor_at")


def _is_beam(summary: dict) -> bool:
    """Whether the summary is of ppftool's beam: its parameters (numbers) and both gains; a
    group that lacks any (hand-built, or damaged) is told as a plant."""
    p = summary["parameters"]
    numbers = all(type(p.get(k)) in (int, float) for k in _BEAM_KEYS)
    gains = summary["static_correction"] is not None and summary["disturbance_dc_gain"] is not None
    return numbers and gains


def _supports_text(p: dict) -> str:
    """The supports and masses, as the parameters give them (a record of a uniform beam on
    equal springs holds only ``support_stiffness``)."""
    left = p.get("support_stiffness_left", p["support_stiffness"])
    right = p.get("support_stiffness_right", p["support_stiffness"])
    parts = [
        f"support stiffness {left:.4g} N m/rad"
        if left == right
        else f"support stiffness {left:.4g} (left), {right:.4g} (right) N m/rad"
    ]
    for end in ("left", "right"):
        spring = p.get(f"translational_stiffness_{end}")
        if spring is not None:
            parts.append(f"{end} end on {spring:.4g} N/m")
    if p.get("support_coupling"):
        parts.append(f"end coupling {p['support_coupling']:.4g} N m/rad")
    if p.get("stepped_patches"):
        parts.append(f"stepped patches ({p.get('patch_density', 0):.0f} kg/m^3)")
    if p.get("added_mass"):
        parts.append(f"{p['added_mass'] * 1e3:.4g} g at {p['added_mass_at'] * 1e3:.1f} mm")
    return ", ".join(parts)


def _beam_text(summary: dict) -> str:
    p = summary["parameters"]
    return (
        f"model: {p['modes']}-mode beam, {p['length'] * 1e3:.1f} x {p['width'] * 1e3:.1f} x "
        f"{p['thickness'] * 1e3:.3f} mm, E = {p['youngs'] / 1e9:.3g} GPa, "
        f"rho = {p['density']:.0f} kg/m^3, {_supports_text(p)}\n"
        f"  control patch at {p['actuator_at'] * 1e3:.1f} mm, disturbance patch at "
        f"{p['disturbance_at'] * 1e3:.1f} mm, sensor at {p['sensor_at'] * 1e3:.1f} mm\n"
        f"  DC gain control->sensor {summary['dc_gain']:.6g} V/V "
        f"(static correction {summary['static_correction'][0]:.4g}), "
        f"disturbance->sensor {summary['disturbance_dc_gain']:.6g} V/V"
    )


def _plant_text(summary: dict) -> str:
    """An imported (or hand-built) plant: no beam, its inputs, gains and source."""
    inputs = summary.get("inputs") or ["control"]
    disturbance = summary["disturbance_dc_gain"]
    feedthrough = summary.get("feedthrough")
    adc_gain = summary.get("adc_gain")
    return (
        f"model: imported plant, {len(summary['modes'])} modes, inputs {', '.join(inputs)}"
        + ("" if adc_gain is None else f", ADC board gain {adc_gain:.4g}")
        + "\n"
        f"  DC gain control->sensor {summary['dc_gain']:.6g} V/V"
        + (f" (feedthrough {feedthrough[0]:.4g})" if feedthrough else "")
        + (
            f", disturbance->sensor {disturbance:.6g} V/V"
            if disturbance is not None
            else "; no disturbance input (the design and run use the control path's modal part)"
        )
        + source_text(summary)
    )


def measure_text(summary: dict) -> str:
    """``/measure`` as text: how the FRF was estimated, or where an imported one came from."""
    lo, hi = summary["freq_range_hz"]
    estimator = summary["estimator"] or "imported"
    if summary["fs"] is not None and summary["nperseg"] is not None:
        grid = (
            f"fs {summary['fs']:g} Hz, {summary['nperseg']}-sample segments "
            f"(df {summary['df_hz']:.4g} Hz)"
        )
    elif summary.get("grid_uniform", True):
        grid = f"uniform lines (df {summary['df_hz']:.4g} Hz)"
    else:
        grid = f"non-uniform lines (median df {summary['df_hz']:.4g} Hz)"
    averages = summary["n_averages"]
    clipped = summary["clipped_fraction"]
    return (
        f"measure: {estimator} FRF from {summary['excitation'] or 'unknown'} excitation, {grid}, "
        f"{'unknown number of' if averages is None else averages} averages, "
        f"{lo:.4g}-{hi:.4g} Hz\n"
        f"  median coherence {summary['coherence_median']:.4f}"
        + ("" if summary.get("coherence_given", True) else " (no coherence in the file: ones)")
        + ("" if clipped is None else f", ADC clipped {clipped:.2%} of samples")
        + source_text(summary)
    )


def identify_text(summary: dict, model: dict | None) -> str:
    """``/identify`` as text: each identified mode beside the model's truth when the file has it,
    with its quality (standard deviations, lines per half-power band, coherence at the peak), and
    the notes."""
    truth = model["modes"] if model else []
    true_zeros = model["zeros"] if model else []

    def nearest(items, f):
        return min(items, key=lambda x: abs(x["freq_hz"] - f)) if items else None

    def zero_after(k):
        """The zero above pole k and below the next pole (its anti-resonance), if there is one."""
        top = summary["poles"][k + 1]["freq_hz"] if k + 1 < len(summary["poles"]) else np.inf
        above = [z for z in summary["zeros"] if summary["poles"][k]["freq_hz"] < z["freq_hz"] < top]
        return min(above, key=lambda z: z["freq_hz"]) if above else None

    rows = []
    for k, (pole, mode) in enumerate(zip(summary["poles"], summary["modes"])):
        t = nearest(truth, pole["freq_hz"])
        zero = zero_after(k)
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
                *_quality_cells(mode),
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
            "std Hz",
            "std zeta",
            "lines",
            "coherence",
            "",
        ],
        rows,
    )
    notes = "".join(f"\n  note: {n}" for n in summary.get("notes", ()))
    return f"{head}{notes}\n{table}"


def _quality_cells(mode: dict) -> list[str]:
    """A mode's standard deviations, lines per half-power band, coherence at the peak and flag
    (blank in a file from before them)."""
    cells = [
        (mode.get("std_freq_hz"), ".2g"),
        (mode.get("std_zeta"), ".2g"),
        (mode.get("lines_in_band"), ".1f"),
        (mode.get("coherence"), ".3f"),
    ]
    return [
        *("" if value is None else format(value, spec) for value, spec in cells),
        "poorly resolved" if mode.get("poorly_resolved") else "",
    ]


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
    """``/run`` as text: the disturbance, the reductions, stability (and where a diverged run
    stopped)."""
    t_on = "never" if summary["t_on"] is None else f"{summary['t_on']:g} s"
    if summary["diverged"]:
        stopped = summary["stopped_at_s"]
        span = "stopped early" if stopped is None else f"stopped at {stopped:.5g} s"
        span += f" of {summary['duration']:g} s"
        bound = summary.get("divergence_bound")
        exceeded = f"response exceeded {bound:g} V" if bound is not None else "diverged"
        verdict = f"UNSTABLE ({exceeded})" if not summary["stable"] else f"stable, {exceeded}"
    else:
        span = f"{summary['duration']:g} s"
        verdict = "stable" if summary["stable"] else "UNSTABLE (limit cycle)"
    clipped = summary.get("clipped_fraction")
    lines = [
        f"run: {span} at {summary['fs']:g} Hz, control on at {t_on}, "
        f"disturbance {' + '.join(summary['disturbance'])}; {verdict}, "
        f"{summary['saturated_fraction']:.2%} of samples saturated"
        + ("" if clipped is None else f", {clipped:.2%} beyond the ADC's range"),
        f"  feedthrough compensation {summary.get('feedthrough_compensation', 0.0):.4g} V/V"
        + (
            ", sines in steady state from t = 0"
            if summary.get("sine_start") == "steady"
            else ", sines from rest at t = 0"
        )
        * bool(summary["sines"]),
    ]
    for sine in summary["sines"]:
        if None not in (sine["reduction_db"], sine["amplitude_before"], sine["amplitude_after"]):
            lines.append(
                f"  {sine['freq_hz']:g} Hz: amplitude {sine['amplitude_before']:.4g} V before, "
                f"{sine['amplitude_after']:.4g} V after: reduction {sine['reduction_db']:.2f} dB"
            )
    if summary["rms_before"] is not None:
        after = summary["rms_after"]
        lines.append(
            f"  RMS {summary['rms_before']:.4g} V before"
            + (", not measured after" if after is None else f", {after:.4g} V after")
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
