"""Chapter 6: the one-, two- and three-filter controllers, designed, sampled and run.

The stage files, in the chapter folder (``chapters.mk`` builds them):

- ``beam.h5``, ``frf.h5``, ``id.h5``: the thesis beam, its measured FRF and the identified model
  the controllers are designed on (as the thesis designed on its identified poles);
- ``{case}_{method}.h5`` for case ``one``, ``two``, ``three`` and method ``rule`` (the thesis's
  top-down root-locus rule at the thesis's frequency ratios and damping) or ``optimize`` (the
  same start, ``--method optimize``), and ``three_ppftool.h5`` (the three targets with ppftool's
  defaults: the rule steps the ratio down until the gain margin reaches 1.5);
- ``{design}_z.h5``: each design sampled at the thesis's 2500 Hz (Table 6.1 from ``two_rule_z``);
- ``{design}_mode{m}.h5``: the sine test of beam mode ``m`` on the truth plant, control on at 2 s,
  at ppftool's mode frequency; ``{case}_rule_thesis{m}.h5`` the same at the thesis's literal
  frequency; ``three_rule_random.h5`` a random run whose before/after FRFs are Fig. 6.7.

:mod:`ppftool.chapters.options` turns the thesis's numbers into those stages' options;
:func:`render` writes the page from the files.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ppftool import chapter_plots, sampled
from ppftool.chapters.common import (
    Page,
    Stage,
    cite,
    db_diff,
    fixed,
    load,
    num,
    ratio,
    thesis,
)
from ppftool.chapters.options import ASSUMED_AMPLITUDE_V, tests_of
from ppftool.design import DEFAULT_MIN_GAIN_MARGIN, OPTIMIZE_GAIN_MARGIN, OPTIMIZE_MAX_RISE_DB
from ppftool.run import _mode_bands, parse_disturbance

CASES = ("one", "two", "three")
#: Damping ratios within this relative distance of 1 count as unchanged.
_SAME = 0.005
METHODS = ("rule", "optimize")
RECOMMENDED = "three_ppftool"
RANDOM = "three_rule_random.h5"
# --------------------------------------------------------------------------------------------
# reading the files


@dataclass(frozen=True, eq=False)
class Chapter6Files:
    """Every stage file of the chapter that was built (None where not)."""

    beam: Stage | None
    frf: Stage | None
    ident: Stage | None
    designs: dict  # design name -> Stage
    sampled: dict  # design name -> Stage (the _z file)
    runs: dict  # (design name, mode, "mode" | "thesis") -> Stage
    random: Stage | None


def design_names() -> list[str]:
    return [f"{c}_{m}" for c in CASES for m in METHODS] + [RECOMMENDED]


def case_of(design: str) -> str:
    return design.split("_")[0]


def read_files(directory) -> Chapter6Files:
    directory = Path(directory)
    designs, zs, runs = {}, {}, {}
    for name in design_names():
        designs[name] = load(directory, f"{name}.h5")
        zs[name] = load(directory, f"{name}_z.h5")
        for test in tests_of(case_of(name)):
            m = test["mode"]
            runs[(name, m, "mode")] = load(directory, f"{name}_mode{m}.h5")
            runs[(name, m, "thesis")] = load(directory, f"{name}_thesis{m}.h5")
    return Chapter6Files(
        load(directory, "beam.h5"),
        load(directory, "frf.h5"),
        load(directory, "id.h5"),
        designs,
        zs,
        runs,
        load(directory, RANDOM),
    )


def _model_modes(files: Chapter6Files) -> list[dict]:
    for stage in (files.beam, files.ident, *files.designs.values()):
        if stage is not None and "model" in stage.show:
            return stage.show["model"]["modes"]
    return []


def mode_number(modes: list[dict], freq_hz: float, rtol: float = 0.03):
    """The beam mode whose frequency is within ``rtol`` of ``freq_hz`` (None if none is)."""
    if not modes:
        return None
    best = min(modes, key=lambda m: abs(m["freq_hz"] - freq_hz))
    return best["n"] if abs(best["freq_hz"] - freq_hz) <= rtol * best["freq_hz"] else None


def _sine(run: Stage):
    """(frequency, amplitude) of a run's first sine disturbance."""
    for spec in run.show["run"]["disturbance"]:
        if spec.startswith("sine:"):
            d = parse_disturbance(spec)
            return d.freq_hz, d.amplitude
    return None, None


# --------------------------------------------------------------------------------------------
# the page


def _design_section(page: Page, files: Chapter6Files, modes) -> None:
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


def _table_6_1(page: Page, files: Chapter6Files, modes) -> None:
    z = files.sampled.get("two_rule")
    t61 = thesis()["chapter6"]["table_6_1"]
    page.heading("Table 6.1: the two-filter loop predicted in the s-plane and the z-plane")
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


def _runs_section(page: Page, files: Chapter6Files) -> None:
    t6 = thesis()["chapter6"]
    page.heading("Sine tests: the reduction in dB beside the thesis's")
    page.para(
        "Each test runs the sampled loop on the truth plant (`/model`), the thesis's C loop "
        f"(ADC, filters, clipping, DAC), control switched on at {num(t6['t_on_s']['value'], 2)} s "
        f"({cite(t6['t_on_s'])}); the reduction is 20 log10 of the sine's amplitude before over "
        "after switch-on (positive: reduced). The thesis's sine frequencies were its own beam's "
        "resonances that day (its clamps drifted; ch. 7: '"
        f"{t6['tests_at_modes']['text']}', {cite(t6['tests_at_modes'])}), so ppftool excites "
        "the same mode of its own beam; the last "
        "column repeats the rule design's test at the thesis's literal frequency, off ppftool's "
        "resonance. Amplitudes in italics are not stated by the thesis "
        f"({num(ASSUMED_AMPLITUDE_V, 2)} V assumed; the loop is linear below saturation)."
    )
    rows, results, notes = [], [], []
    for case in CASES:
        for test in tests_of(case):
            m = test["mode"]
            rule = files.runs.get((f"{case}_rule", m, "mode"))
            opt = files.runs.get((f"{case}_optimize", m, "mode"))
            rec = files.runs.get((RECOMMENDED, m, "mode")) if case == "three" else None
            lit = files.runs.get((f"{case}_rule", m, "thesis"))
            ref = rule or opt or rec
            freq, amp = _sine(ref) if ref is not None else (None, None)
            amp_text = "–" if amp is None else num(amp, 2)
            if test["amplitude_v"] is None and amp is not None:
                amp_text = f"*{amp_text}*"
            if test.get("note"):
                notes.append(f"{case}-filter test of mode {m}: {test['note']} ({cite(test)})")

            def db(run):
                if run is None:
                    return "–"
                r = run.show["run"]
                text = fixed(r["reduction_db"], 1)
                if not r["stable"]:
                    text += " (unstable)"
                elif r["saturated_fraction"]:
                    text += f" (saturated {100 * r['saturated_fraction']:.1f} %)"
                return text

            thesis_db = test["reduction_db"]
            thesis_text = fixed(thesis_db, 1) if thesis_db is not None else test["text"]
            rule_db = rule.show["run"]["reduction_db"] if rule is not None else None
            opt_db = opt.show["run"]["reduction_db"] if opt is not None else None
            results.append((case, m, thesis_db, test["text"], rule_db, opt_db))
            rows.append(
                [
                    case,
                    f"{num(test['freq_hz'])} Hz, "
                    + (
                        "not stated"
                        if test["amplitude_v"] is None
                        else f"{num(test['amplitude_v'], 2)} V"
                    ),
                    thesis_text,
                    f"mode {m}: {fixed(freq, 2)} Hz, {amp_text} V" if freq else "–",
                    db(rule),
                    db_diff(rule_db, thesis_db) if thesis_db is not None else "–",
                    db(opt),
                    db(rec) if case == "three" else "",
                    db(lit) + (f" at {num(_sine(lit)[0])} Hz" if lit is not None else ""),
                ]
            )
    summary = []
    for case, m, thesis_db, text, rule_db, opt_db in results:
        where = f"the {case}-filter test of mode {m}"
        if rule_db is None:
            continue
        if thesis_db is None:
            summary.append(
                f"{where}: the thesis saw '{text}'; ppftool's rule design "
                + (
                    f"reduces the response by {rule_db:.1f} dB"
                    if rule_db > 0
                    else f"raises it by {-rule_db:.1f} dB"
                )
            )
        else:
            summary.append(
                f"{where}: ppftool {rule_db:.1f} dB against the thesis's {thesis_db:.1f} dB "
                f"({db_diff(rule_db, thesis_db)})"
            )
        if opt_db is not None:
            summary[-1] += f"; optimized {opt_db:.1f} dB ({db_diff(opt_db, rule_db)} on the rule)"
    page.table(
        [
            "filters",
            "thesis test",
            "thesis dB",
            "ppftool sine",
            "rule dB",
            "rule - thesis",
            "optimize dB",
            "ppftool defaults dB",
            "rule at thesis's Hz",
        ],
        rows,
    )
    page.bullets(summary)
    page.para("Notes on the thesis's tests:")
    page.bullets(notes)


def _optimize_section(page: Page, files: Chapter6Files) -> None:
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
                freq, _ = _sine(a)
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


def _sine_figures(files: Chapter6Files, directory: Path) -> list[tuple[str, str]]:
    out = []
    thesis_figures = {"one": "6.2", "two": "6.4", "three": "6.5 and 6.6"}
    for case in CASES:
        panels = []
        for test in tests_of(case):
            m = test["mode"]
            traces = []
            for method in METHODS:
                run = files.runs.get((f"{case}_{method}", m, "mode"))
                if run is not None:
                    r = run.groups["run"]
                    traces.append((method, r["t"], r["y"]))
            if not traces:
                continue
            ref = files.runs.get((f"{case}_rule", m, "mode")) or files.runs.get(
                (f"{case}_optimize", m, "mode")
            )
            freq, amp = _sine(ref)
            red = ref.show["run"]["reduction_db"]
            panels.append(
                {
                    "title": f"mode {m}: sine {num(freq)} Hz, {num(amp, 2)} V (thesis "
                    f"{num(test['freq_hz'])} Hz); rule reduction {fixed(red, 1)} dB",
                    "traces": traces,
                    "t_on": ref.show["run"]["t_on"],
                }
            )
        if panels:
            name = f"fig6_{case}_filter_sines.png"
            chapter_plots.save(
                chapter_plots.sine_tests(
                    panels, f"{case}-filter controller (thesis Fig. {thesis_figures[case]})"
                ),
                directory / name,
            )
            out.append(
                (
                    name,
                    f"The {case}-filter controller's sine tests (thesis Fig. "
                    f"{thesis_figures[case]}), rule and optimized designs",
                )
            )
    return out


def predicted_frf(z: Stage, freq_hz):
    """Open- and closed-loop disturbance -> sensor response of the sampled loop on the truth
    plant, from a ``/discretize`` group (the causal loop of :mod:`ppftool.sampled`)."""
    g = z.groups["discretize"]
    part = g["truth"]
    ts = 1.0 / float(g["fs"])
    p = part["plant"]
    plant = sampled.DiscreteStateSpace(p["A"], p["B"], p["C"], p["D"], ts)
    c = g["controller"]
    controller = sampled.DiscreteStateSpace(c["A"], c["B"], c["C"], c["D"], ts)
    loop = sampled.causal_loop(
        plant, controller, float(g["sign"]), control_input=0, disturbance_input=1
    )
    _, open_loop = sampled.plant_response(plant, freq_hz, control_input=0, disturbance_input=1)
    return open_loop, loop.frequency_response(freq_hz)


def predicted_peak_changes(z: Stage, modes_hz, points: int = 1500) -> dict:
    """Each mode's predicted FRF peak change (closed over open loop, dB) on the sampled loop's
    prediction, over the bands ``ppftool run`` uses (geometric midpoints to the neighbours)."""
    modes_hz = np.asarray(modes_hz, dtype=float)
    fs = float(z.groups["discretize"]["fs"])
    sorted_hz, lo, hi = _mode_bands(modes_hz)
    out = {}
    for f0, a, b in zip(sorted_hz, lo, hi):
        if b >= fs / 2:
            break
        grid = np.linspace(a, b, points)
        open_loop, closed = predicted_frf(z, grid)
        out[float(f0)] = float(20 * np.log10(np.max(np.abs(closed)) / np.max(np.abs(open_loop))))
    return out


def _frf_section(page: Page, files: Chapter6Files, directory: Path, modes) -> None:
    t = thesis()["chapter6"]["frf_three_filter"]
    page.heading("Fig. 6.7: open- against closed-loop FRF of the three-filter loop")
    run = files.random
    if run is None:
        page.missing(RANDOM)
        return
    r = run.show["run"]
    g = run.groups["run"]
    shown = [m["freq_hz"] for m in modes[:8]]
    predicted, changes, low = None, {}, None
    z = files.sampled.get("three_rule")
    if z is not None and "truth" in z.groups["discretize"]:
        top = min(float(g["fs"]) / 2, 1.3 * max(m["freq_hz"] for m in modes[:6]))
        f = np.geomspace(0.1 * modes[0]["freq_hz"], top, 4000)
        predicted = (f, *predicted_frf(z, f))
        changes = predicted_peak_changes(z, shown)
        low = float(20 * np.log10(np.abs(predicted[2][0]) / np.abs(predicted[1][0])))
    fig = chapter_plots.open_closed_frf(
        g["frf"]["freq_hz"], g["frf"]["open"], g["frf"]["closed"], predicted, shown
    )
    name = "fig6_7_frf.png"
    chapter_plots.save(fig, directory / name)
    page.para(
        f"`{RANDOM}`: the `three_rule` controller on the truth plant with a random disturbance "
        f"({', '.join(r['disturbance'])}), {num(r['duration'])} s, control on at "
        f"{num(r['t_on'])} s; the FRFs are H1 estimates over the settled latter half of each "
        f"span (RMS {num(r['rms_before'], 3)} V before, {num(r['rms_after'], 3)} V after), "
        "dotted lines the sampled loop's prediction (`three_rule_z.h5`, truth plant). Thesis: "
        f"{t['text']} ({cite(t)})."
    )
    page.figure(name, "Disturbance -> sensor FRF before and after switch-on (thesis Fig. 6.7)")
    rows = []
    by_mode = {p["mode"]: p for p in t["peak_change_db"]}
    for change in r["mode_peak_change_db"] or []:
        m = mode_number(modes, change["freq_hz"], 0.01)
        if m is None or m > len(shown):
            continue
        ref = by_mode.get(m)
        pred = changes.get(float(change["freq_hz"]))
        rows.append(
            [
                str(m),
                fixed(change["freq_hz"], 1),
                f"{change['change_db']:+.1f}",
                "–" if pred is None else f"{pred:+.1f}",
                "–" if ref is None else ref["text"],
                "–"
                if ref is None or ref["change_db"] is None
                else db_diff(change["change_db"], ref["change_db"]),
            ]
        )
    page.table(["mode", "Hz", "peak change dB (run)", "predicted", "thesis", "run - thesis"], rows)
    design = files.designs.get("three_rule")
    if low is not None and design is not None:
        l0 = design.show["design"]["dc_loop_gain"]
        text = (
            "Below the filters the loop gain tends to its DC value, and positive position "
            "feedback there multiplies the response by 1 / (1 - loop gain): with dc_loop_gain "
            f"{fixed(l0, 3)} that is {20 * np.log10(1 / (1 - l0)):+.1f} dB, and the prediction "
            f"at {num(predicted[0][0], 3)} Hz is {low:+.1f} dB."
        )
        first = changes.get(float(shown[0]))
        if first is not None and first > 0:
            text += (
                f" So mode 1, below every filter, rises (predicted {first:+.1f} dB) where the "
                "thesis found it unaffected: on the thesis's beam it was all but invisible at "
                "the sensor, on ppftool's analytic beam it is not (chapters 4 and 5)."
            )
        text += (
            " Simulated and predicted changes differ where the run's H1 estimate is coarse "
            f"({num(g['frf']['freq_hz'][1] - g['frf']['freq_hz'][0], 3)} Hz lines) against a "
            "lightly damped peak."
        )
        page.para(text)


def render(files: Chapter6Files, directory: Path) -> str:
    """The chapter 6 page (draws its figures into ``directory``)."""
    page = Page("Chapter 6: one, two and three PPF filters on the beam")
    modes = _model_modes(files)
    page.para(
        "The thesis's experiments (ch. 6) on ppftool's simulated beam: the drive-point FRF is "
        "measured and identified (chapter 5), the controllers are designed on the identified "
        "model, sampled at the thesis's rate, and run on the truth plant through the thesis's "
        "real-time loop. Every number comes from the stage files in this folder; the thesis's "
        "are in `ppftool/data/thesis.json` with their sources. How the files were made:"
    )
    made = [s.command() for s in (files.beam, files.frf, files.ident) if s is not None]
    for name in design_names():
        for s in (files.designs[name], files.sampled[name]):
            if s is not None:
                made.append(s.command())
    page.code(made)
    _design_section(page, files, modes)
    _table_6_1(page, files, modes)
    _runs_section(page, files)
    for name, caption in _sine_figures(files, directory):
        page.figure(name, caption)
    _optimize_section(page, files)
    _frf_section(page, files, directory, modes)
    page.heading("Root loci of the designs (Figs. 6.1, 6.3)")
    for name in ("one_rule", "two_rule", "three_rule"):
        if (directory / f"{name}.png").exists():
            page.figure(
                f"{name}.png",
                f"{name}: each design step's root locus and the "
                "predicted disturbance -> sensor FRF (ppftool plot)",
            )
    return page.markdown()


def build(directory, fast: bool = False) -> Path:
    """Write ``README.md`` and the chapter's figures into ``directory``."""
    directory = Path(directory)
    files = read_files(directory)
    readme = directory / "README.md"
    readme.write_text(render(files, directory))
    return readme
