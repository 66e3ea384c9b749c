"""The chapter 6 page's run sections: the sine tests beside the thesis's, and Fig. 6.7.

The sine tests and the random run are ``ppftool run`` files on the truth plant; Fig. 6.7's
prediction is the sampled loop's frequency response (:func:`predicted_frf`).
"""

from pathlib import Path

import numpy as np

from ppftool.chapters import figures as chapter_figures
from ppftool.chapters.chapter6_files import (
    CASES,
    METHODS,
    RANDOM,
    RECOMMENDED,
    Chapter6Files,
    mode_number,
    sine_of,
)
from ppftool.chapters.common import Page, Stage, cite, db_diff, fixed, num, thesis
from ppftool.chapters.options import ASSUMED_AMPLITUDE_V, tests_of
from ppftool.numerics import discrete_loop
from ppftool.numerics.spillover import mode_bands
from ppftool.numerics.system import System
from ppftool.units import db


def runs_section(page: Page, files: Chapter6Files) -> None:
    """The sine tests' reductions (dB) beside the thesis's, per controller and mode."""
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
            comp = files.runs.get((f"{case}_compensated", m, "mode"))
            rec = files.runs.get((RECOMMENDED, m, "mode")) if case == "three" else None
            lit = files.runs.get((f"{case}_rule", m, "thesis"))
            ref = rule or opt or rec
            freq, amp = sine_of(ref) if ref is not None else (None, None)
            amp_text = "–" if amp is None else num(amp, 2)
            if test["amplitude_v"] is None and amp is not None:
                amp_text = f"*{amp_text}*"
            if test.get("note"):
                notes.append(f"{case}-filter test of mode {m}: {test['note']} ({cite(test)})")

            def reduction_text(run):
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
                    reduction_text(rule),
                    db_diff(rule_db, thesis_db) if thesis_db is not None else "–",
                    reduction_text(opt),
                    reduction_text(comp),
                    reduction_text(rec) if case == "three" else "",
                    reduction_text(lit)
                    + (f" at {num(sine_of(lit)[0])} Hz" if lit is not None else ""),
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
            "compensated dB",
            "ppftool defaults dB",
            "rule at thesis's Hz",
        ],
        rows,
    )
    page.bullets(summary)
    page.para("Notes on the thesis's tests:")
    page.bullets(notes)


def sine_figures(files: Chapter6Files, directory: Path) -> list[tuple[str, str]]:
    """Draw each controller's sine-test traces into ``directory``: (file name, caption) each."""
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
                    red = run.show["run"]["reduction_db"]
                    label = method if red is None else f"{method}: reduction {fixed(red, 1)} dB"
                    traces.append((label, r["t"], r["y"]))
            if not traces:
                continue
            ref = files.runs.get((f"{case}_rule", m, "mode")) or files.runs.get(
                (f"{case}_optimize", m, "mode")
            )
            freq, amp = sine_of(ref)
            red = ref.show["run"]["reduction_db"]
            panels.append(
                {
                    "title": f"mode {m}: sine {num(freq)} Hz, {num(amp, 2)} V (thesis "
                    f"{num(test['freq_hz'])} Hz); rule reduction {fixed(red, 1)} dB",
                    "traces": traces,
                    "t_on": ref.show["run"]["t_on"],
                    "freq_hz": freq,
                }
            )
        if panels:
            name = f"fig6_{case}_filter_sines.png"
            chapter_figures.save(
                chapter_figures.sine_tests(
                    panels, f"{case}-filter controller (thesis Fig. {thesis_figures[case]})"
                ),
                directory / name,
            )
            out.append(
                (
                    name,
                    f"The {case}-filter controller's sine tests (thesis Fig. "
                    f"{thesis_figures[case]}), rule and optimized designs: each trace faint, "
                    "its envelope over it in a line style of its own",
                )
            )
    return out


def predicted_frf(z: Stage, freq_hz):
    """Open- and closed-loop disturbance -> sensor response of the sampled loop on the truth
    plant, from a ``/discretize`` group (the causal loop of
    :mod:`ppftool.numerics.discrete_loop`)."""
    g = z.groups["discretize"]
    part = g["truth"]
    ts = 1.0 / float(g["fs"])
    p = part["plant"]
    plant = System(p["A"], p["B"], p["C"], p["D"], ts)
    c = g["controller"]
    controller = System(c["A"], c["B"], c["C"], c["D"], ts)
    loop = discrete_loop.causal_loop(
        plant, controller, float(g["sign"]), control_input=0, disturbance_input=1
    )
    _, open_loop = discrete_loop.plant_response(
        plant, freq_hz, control_input=0, disturbance_input=1
    )
    return open_loop, loop.frequency_response(freq_hz)


def predicted_peak_changes(z: Stage, modes_hz, points: int = 1500) -> dict:
    """Each mode's predicted FRF peak change (closed over open loop, dB) on the sampled loop's
    prediction, over the bands ``ppftool run`` uses (geometric midpoints to the neighbours)."""
    modes_hz = np.asarray(modes_hz, dtype=float)
    fs = float(z.groups["discretize"]["fs"])
    sorted_hz, lo, hi = mode_bands(modes_hz)
    out = {}
    for f0, a, b in zip(sorted_hz, lo, hi):
        if b >= fs / 2:
            break
        grid = np.linspace(a, b, points)
        open_loop, closed = predicted_frf(z, grid)
        out[float(f0)] = float(db(np.max(np.abs(closed)) / np.max(np.abs(open_loop))))
    return out


def frf_section(page: Page, files: Chapter6Files, directory: Path, modes, beam: str = "") -> None:
    """Fig. 6.7: the random run's open- and closed-loop FRFs, the prediction and the peaks (of
    the analytic beam, or of the ``beam`` named, its figure then named after it)."""
    t = thesis()["chapter6"]["frf_three_filter"]
    page.heading(
        "Fig. 6.7: open- against closed-loop FRF of the three-filter loop"
        + (f" ({beam} beam)" if beam else "")
    )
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
        low = float(db(np.abs(predicted[2][0]) / np.abs(predicted[1][0])))
    fig = chapter_figures.open_closed_frf(
        g["frf"]["freq_hz"], g["frf"]["open"], g["frf"]["closed"], predicted, shown
    )
    name = f"fig6_7_frf_{beam}.png" if beam else "fig6_7_frf.png"
    chapter_figures.save(fig, directory / name)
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
            f"{fixed(l0, 3)} that is {db(1 / (1 - l0)):+.1f} dB, and the prediction "
            f"at {num(predicted[0][0], 3)} Hz is {low:+.1f} dB."
        )
        first = changes.get(float(shown[0]))
        if first is not None and first > 0:
            text += (
                f" So mode 1, below every filter, rises (predicted {first:+.1f} dB) where the "
                "thesis found it unaffected"
                + (
                    ": below every filter the DC loop gain amplifies it, whether or not the "
                    "control path sees it."
                    if beam
                    else ": on the thesis's beam it was all but invisible at the sensor, on "
                    "ppftool's analytic beam it is not (chapters 4 and 5)."
                )
            )
        text += (
            " Simulated and predicted changes differ where the run's H1 estimate is coarse "
            f"({num(g['frf']['freq_hz'][1] - g['frf']['freq_hz'][0], 3)} Hz lines) against a "
            "lightly damped peak."
        )
        page.para(text)
