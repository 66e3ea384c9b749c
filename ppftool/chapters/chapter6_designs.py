"""The chapter 6 page's controller sections: Tables 6.1 and 6.2 and what the optimiser adds.

Each renders into a :class:`~ppftool.chapters.common.Page` from the design and sampled-loop files
(:mod:`ppftool.chapters.chapter6_files`).
"""

import numpy as np

from ppftool.chapters.chapter6_files import (
    CASES,
    RECOMMENDED,
    Chapter6Files,
    case_of,
    design_names,
    mode_number,
    sine_of,
)
from ppftool.chapters.common import Page, cite, fixed, num, ratio, thesis
from ppftool.chapters.options import tests_of
from ppftool.design import DEFAULT_MIN_GAIN_MARGIN
from ppftool.design_optimize import OPTIMIZE_GAIN_MARGIN, OPTIMIZE_MAX_RISE_DB

#: Damping ratios within this relative distance of 1 count as unchanged.
_SAME = 0.005


def design_section(page: Page, files: Chapter6Files, modes) -> None:
    """Table 6.2 in ppftool's gains: each design's filters beside the thesis's, and the margins."""
    page.heading("The controllers (Tables 6.1 and 6.2 in ppftool's gains)")
    page.para(
        "Each thesis controller designed on ppftool's identified model with the thesis's "
        "filter-to-mode frequency ratios and damping and the thesis's top-down root-locus rule "
        "(gain where the targeted structural pole and the filter pole come closest). The "
        "gains are ppftool's: they belong to ppftool's plant (its volts and its strain "
        "amplifier), as the thesis's belonged to its own, so only ratios, damping and the "
        "gain fraction (each gain over the largest stable gain of that filter alone) compare."
    )
    rows = []
    notes = []
    for name in design_names():
        d = files.designs[name]
        if d is None:
            continue
        case = case_of(name)
        show = d.show["design"]
        thesis_filters = thesis()["chapter6"]["cases"][case]["filters"]
        for k, f in enumerate(show["filters"]):
            m = mode_number(modes, f["target_hz"])
            t = next((x for x in thesis_filters if x["mode"] == m), None)
            t_ratio = None
            if t is not None:
                t_ratio = t["ratio"] if t["ratio"] is not None else t["freq_hz"] / t["open_loop_hz"]
            rows.append(
                [
                    name if k == 0 else "",
                    f"{m}" if m is not None else "–",
                    fixed(f["target_hz"], 2),
                    fixed(f["freq_hz"] / f["target_hz"], 3),
                    fixed(f["freq_hz"], 2),
                    fixed(f["zeta"], 3),
                    num(f["gain"]),
                    fixed(f["gain_fraction"], 3),
                    "–" if t is None else f"{fixed(t['freq_hz'], 1)} / {fixed(t_ratio, 3)}",
                    "–" if t is None else fixed(t["zeta"], 3),
                    "–" if t is None else num(t["gain"]),
                ]
            )
        params = d.parameters("design")
        notes.append(
            f"`{name}`: gain margin {fixed(show['gain_margin'], 3)}, dc_loop_gain "
            f"{fixed(show['dc_loop_gain'], 4)} (stable iff below 1: negative-imaginary plant "
            f"{'yes' if show['negative_imaginary'] else 'no'}), --min-gain-margin "
            f"{num(params.get('min_gain_margin'), 3)}"
        )
    page.table(
        [
            "design",
            "mode",
            "target Hz",
            "ratio",
            "filter Hz",
            "zeta",
            "gain",
            "gain fraction",
            "thesis Hz / ratio",
            "thesis zeta",
            "thesis gain",
        ],
        rows,
    )
    page.bullets(notes)
    rule3, rec = files.designs.get("three_rule"), files.designs.get(RECOMMENDED)
    if rule3 is not None:
        margin = rule3.show["design"]["gain_margin"]
        shares = ""
        if files.ident is not None:
            ident, model = files.ident.show["identify"], files.ident.show["model"]
            shares = (
                f" (the model's static correction is "
                f"{model['static_correction'][0] / model['dc_gain']:.0%} of its DC gain, the "
                f"identified residual {ident['residual'] / ident['dc_gain']:.0%} of the "
                "identified DC gain)"
            )
        text = (
            f"On this model the three-filter design at the thesis's ratios has a gain margin of "
            f"only {fixed(margin, 3)}: every filter's DC gain multiplies the plant's static gain "
            "in the DC loop gain that must stay below 1, and the strain sensor's quasi-static "
            f"feedthrough makes up much of that static gain{shares} while damping no targeted "
            "mode, so it takes a large part of the budget. ppftool refuses designs "
            f"below --min-gain-margin {num(DEFAULT_MIN_GAIN_MARGIN, 2)} by default, so the "
            "thesis-ratio designs here are built "
            f"with it lowered to {num(rule3.parameters('design').get('min_gain_margin'), 3)}."
        )
        if rec is not None:
            p, d = rec.parameters("design"), rec.show["design"]
            text += (
                f" `{RECOMMENDED}` (ratio {num(p['ratio'][0], 3)}, zeta "
                f"{num(p['zeta_f'][0], 3)}) has a gain margin of "
                f"{fixed(d['gain_margin'], 3)}" + "".join(f"; {n}" for n in d["notes"]) + "."
            )
        page.para(text)


def table_6_1_section(page: Page, files: Chapter6Files, modes, beam: str = "") -> None:
    """Table 6.1: the two-filter loop's poles in the s- and z-plane beside the thesis's (of the
    analytic beam, or of the ``beam`` named)."""
    z = files.sampled.get("two_rule")
    t61 = thesis()["chapter6"]["table_6_1"]
    page.heading(
        "Table 6.1: the two-filter loop predicted in the s-plane and the z-plane"
        + (f" ({beam} beam)" if beam else "")
    )
    if z is None:
        page.missing("two_rule_z.h5")
        return
    disc = z.show["discretize"]
    ident_rows = disc["closed_loop"]
    truth_rows = disc.get("truth", {}).get("closed_loop", [])
    filters = z.groups["discretize"]["filters"]
    filter_freq = {
        mode_number(modes, t): f for t, f in zip(filters["target_hz"], filters["freq_hz"])
    }

    def find(rows, kind, open_hz):
        same = [r for r in rows if r["kind"] == kind]
        if not same:
            return None
        best = min(same, key=lambda r: abs(r["open_loop_freq_hz"] - open_hz))
        return best if abs(best["open_loop_freq_hz"] - open_hz) <= 0.03 * open_hz else None

    rows, verdicts = [], []
    controlled = {f["mode"] for f in thesis()["chapter6"]["cases"]["two"]["filters"]}
    for t in t61["rows"]:
        if t["kind"] == "structure":
            open_hz = next((m["freq_hz"] for m in modes if m["n"] == t["mode"]), None)
        else:
            open_hz = filter_freq.get(t["mode"])
        ours, source = None, ""
        if open_hz is not None:
            ours = find(ident_rows, t["kind"], open_hz)
            if ours is None:
                ours, source = find(truth_rows, t["kind"], open_hz), " (truth)"
        if ours is None:
            rows.append([t["label"], "–", "–", "–", "–", "–", "–", "–", "–"])
            continue
        verdicts.append(_table_6_1_verdict(t, ours, t["mode"] in controlled))
        rows.append(
            [
                f"{t['label']} (mode {t['mode']}){source}",
                f"{fixed(ours['open_loop_freq_hz'], 1)}, {fixed(ours['open_loop_zeta'], 4)}",
                f"{fixed(t['open_hz'], 1)}, {fixed(t['open_zeta'], 4)}",
                f"{fixed(ours['s_plane_freq_hz'], 1)}, {fixed(ours['s_plane_zeta'], 4)}",
                f"{fixed(t['s_hz'], 1)}, {fixed(t['s_zeta'], 4)}",
                f"{fixed(ours['freq_hz'], 1)}, {fixed(ours['zeta'], 4)}",
                f"{fixed(t['z_hz'], 1)}, {fixed(t['z_zeta'], 4)}",
                f"{ratio(ours['zeta'], ours['open_loop_zeta'])} / "
                f"{ratio(t['z_zeta'], t['open_zeta'])}",
                f"{ratio(ours['zeta'], ours['s_plane_zeta'])} / {ratio(t['z_zeta'], t['s_zeta'])}",
            ]
        )
    page.para(
        f"`two_rule` sampled at {num(disc['fs'])} Hz ({disc['method']}, the thesis's "
        f"{num(t61['fs'])} Hz), on the {disc['plant']} plant; rows marked (truth) are modes the "
        "identification did not find (mode 6: the patch sits on its node), taken from the "
        f"model plant's prediction. Thesis: {cite(t61)}. Each cell is frequency (Hz), damping."
    )
    page.table(
        [
            "pole",
            "open loop",
            "thesis",
            "s-plane",
            "thesis",
            "z-plane",
            "thesis",
            "z / open damping (ppftool / thesis)",
            "z / s damping (ppftool / thesis)",
        ],
        rows,
    )
    page.para(
        f"The sampled loop: {'stable' if disc['stable'] else 'UNSTABLE'}, largest |z| "
        f"{fixed(disc['max_abs_z'], 6)}, gain margin {fixed(disc['gain_margin'], 3)}. The "
        "thesis's point (ch. 6.2): in the z-plane the controlled poles keep less damping than "
        "the s-plane predicts, and the uncontrolled poles end below their open-loop damping, "
        "which analog PPF never does. Row by row:"
    )
    page.bullets(verdicts)


def _table_6_1_verdict(t: dict, ours: dict, controlled: bool) -> str:
    """One sentence: does ppftool's row show what the thesis's shows?"""
    label = f"{t['label']} (mode {t['mode']})"
    if t["kind"] == "structure" and controlled:
        ppf, th = ours["zeta"] / ours["s_plane_zeta"], t["z_zeta"] / t["s_zeta"]
        same = (ppf < 1) == (th < 1)
        return (
            f"{label}, controlled: the z-plane keeps {ppf:.2f}x the s-plane damping "
            f"(thesis {th:.2f}x) - {'the same' if same else 'the opposite'} direction; "
            f"damping {ours['zeta'] / ours['open_loop_zeta']:.1f}x open loop (thesis "
            f"{t['z_zeta'] / t['open_zeta']:.1f}x)"
        )
    if t["kind"] == "structure":
        ppf, th = ours["zeta"] / ours["open_loop_zeta"], t["z_zeta"] / t["open_zeta"]
        text = f"{label}, uncontrolled: z-plane damping {ppf:.3f}x open loop (thesis {th:.3f}x)"
        if th < 1 and ppf > 1 + _SAME:
            text += "; ppftool's sampled loop adds damping where the thesis's took some"
        elif th < 1 and ppf >= 1 - _SAME:
            text += "; ppftool's sampled loop leaves it unchanged where the thesis's took some"
        elif th < 1:
            text += "; a loss, as in the thesis"
        return text
    ppf, th = ours["zeta"] / ours["s_plane_zeta"], t["z_zeta"] / t["s_zeta"]
    return (
        f"{label}: the filter pole's z-plane damping is {ppf:.2f}x its s-plane value (thesis "
        f"{th:.2f}x)"
    )


def optimize_section(page: Page, files: Chapter6Files) -> None:
    """What ``--method optimize`` changes: peaks, margins and the sine tests against the rule."""
    page.heading("What the optimiser adds")
    page.para(
        "`--method optimize` starts from the rule design and minimises the largest targeted "
        "peak of the sampled disturbance -> sensor response at the design's rate (the "
        "identified plant has no disturbance path: the disturbance drives its modes as the "
        "control does, without the control patch's direct feedthrough), keeping a gain margin of "
        f"at least {num(OPTIMIZE_GAIN_MARGIN, 2)} and every untargeted peak within "
        f"{num(OPTIMIZE_MAX_RISE_DB, 2)} dB of open loop or the rule; it never "
        "returns something worse than the rule design. Peaks in dB (V/V)."
    )
    rows = []
    for case in CASES:
        d = files.designs.get(f"{case}_optimize")
        if d is None:
            continue
        show = d.show["design"]
        o = show["objective"] or {}
        filt = "; ".join(
            f"{fixed(f['freq_hz'], 1)} Hz, zeta {fixed(f['zeta'], 3)}, gain {num(f['gain'], 3)}"
            for f in show["filters"]
        )
        rows.append(
            [
                case,
                fixed(o.get("open_loop_objective_db"), 2),
                fixed(o.get("rule_objective_db"), 2),
                fixed(o.get("objective_db"), 2),
                "yes" if o.get("improved") else "no (rule kept)",
                fixed(show["gain_margin"], 3),
                filt,
            ]
        )
    diffs = {True: [], False: []}  # optimized minus rule, tests of targeted / untargeted modes
    for case in CASES:
        for test in tests_of(case):
            a = files.runs.get((f"{case}_rule", test["mode"], "mode"))
            b = files.runs.get((f"{case}_optimize", test["mode"], "mode"))
            if a is not None and b is not None:
                freq, _ = sine_of(a)
                if freq is None:
                    continue
                targeted = any(
                    abs(f["target_hz"] - freq) < 0.05 * freq for f in a.show["design"]["filters"]
                )
                diffs[targeted].append(
                    b.show["run"]["reduction_db"] - a.show["run"]["reduction_db"]
                )
    text = []
    for targeted, what in ((True, "targeted modes"), (False, "untargeted modes (spillover)")):
        d = diffs[targeted]
        if d:
            mean = float(np.mean(d))
            text.append(
                f"On the {len(d)} sine tests of {what} the optimized designs reduce the "
                f"response {abs(mean):.1f} dB {'less' if mean < 0 else 'more'} than the rule "
                f"designs on average (optimized minus rule from {min(d):+.1f} to "
                f"{max(d):+.1f} dB)."
            )
    if text:
        page.para(
            " ".join(text)
            + " The optimiser lowers the targeted peaks and holds every untargeted one within "
            f"{num(OPTIMIZE_MAX_RISE_DB, 2)} dB of open loop or the rule; it does not try to "
            "reduce untargeted modes, "
            "which the rule's broader filters reduce by chance."
        )
    page.table(
        [
            "filters",
            "open-loop peak",
            "rule peak",
            "optimized peak",
            "improved",
            "gain margin",
            "optimized filters",
        ],
        rows,
    )


def compensation_section(page: Page, files: Chapter6Files) -> None:
    """The thesis's loop beside the feedthrough-compensated one: budget, lift and sine tests."""
    page.heading("Feedthrough compensation: the thesis's loop beside the compensated one")
    page.para(
        "The strain pair's quasi-static feedthrough D is part of the static gain G(0) that the "
        "PPF stability condition dc_loop_gain < 1 budgets, although it damps no mode. The "
        "`_compensated` designs are the thesis's rule at its ratios with `--feedthrough-"
        "compensation plant`: the controller subtracts the identified D times the held control "
        "from every sensor sample (one line of the C loop), so the rule's gains spend the budget "
        "on the modes. `run` applies that identified D to the truth plant, whose D differs. "
        "The sine tests measure the sensor reading, as the thesis's did: the compensated "
        "controller's own input drops by about twice as much, but the gauge also reads the "
        "actuator's direct strain D u of the harder-driven filters, so the reading gains nothing "
        "(docs/CLI.md, 'Feedthrough compensation'). Largest amplification: of the sensor reading, "
        "over 0 .. min(fs/2, 1.2 x the highest mode), the continuous loop's "
        "(`design.max_amplification_db`)."
    )
    rows = []
    for case in CASES:
        thesis_loop = files.designs.get(f"{case}_rule")
        compensated = files.designs.get(f"{case}_compensated")
        if thesis_loop is None or compensated is None:
            continue
        row = [case]
        for stage in (thesis_loop, compensated):
            d = stage.show["design"]
            amp = d.get("max_amplification_db")
            row += [
                fixed(d["feedthrough_compensation"], 4),
                fixed(d["dc_loop_gain"], 3),
                "–"
                if amp is None
                else f"{fixed(amp, 1)} at {fixed(d['max_amplification_hz'], 1)} Hz",
            ]
        for test in tests_of(case):
            a = files.runs.get((f"{case}_rule", test["mode"], "mode"))
            b = files.runs.get((f"{case}_compensated", test["mode"], "mode"))
            if a is not None and b is not None:
                row.append(
                    f"mode {test['mode']}: {fixed(a.show['run']['reduction_db'], 1)} -> "
                    f"{fixed(b.show['run']['reduction_db'], 1)} dB"
                )
        rows.append(row)
    if not rows:
        page.missing("one_rule.h5 and one_compensated.h5")
        return
    width = max(len(r) for r in rows)
    rows = [r + [""] * (width - len(r)) for r in rows]
    page.table(
        [
            "filters",
            "thesis loop Dc",
            "dc_loop_gain",
            "largest amplification dB",
            "compensated Dc",
            "dc_loop_gain",
            "largest amplification dB",
        ]
        + ["sine tests, thesis loop -> compensated"] * (width - 7),
        rows,
    )
