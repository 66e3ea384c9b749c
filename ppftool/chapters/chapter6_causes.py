"""The chapter 6 page's findings on both beams: the summary at the top (finding, thesis, analytic,
measured, cause), every sine test side by side, and the causes tried for the reversed findings.

The thesis's findings are read from ``ppftool/data/thesis.json`` (its sine tests, the peaks of
Fig. 6.7, Table 6.1's uncontrolled poles), each as a :class:`Finding`: a test of a number taken
from a chapter folder's stage files. The folders (``chapters.mk``): the analytic beam's (the
chapter folder), the measured beam's (``measured/``, ``examples/thesis_measured.toml``) and, in
``measured/causes/``, the measured beam's rule designs run another way (:data:`CAUSES`). A
finding's cause is the folder that reproduces it, or the closest, with its number, when none does.
"""

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ppftool.chapters import figures as chapter_figures
from ppftool.chapters.chapter6_files import (
    Chapter6Files,
    design_names,
    mode_number,
    model_modes,
    read_files,
    sine_of,
)
from ppftool.chapters.common import Page, fixed, num, thesis
from ppftool.chapters.options import model_parameters, tests_of
from ppftool.model import build_model
from ppftool.numerics import discrete_loop
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.sampling import zoh_with_delay
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.numerics.system import System

#: The measured beam's folder, under the chapter's.
MEASURED = "measured"
#: The causes tried on the measured beam: folder (under ``measured/causes/``) and what it changes.
CAUSES = (
    ("in-place", "PPF_T8.C's in-place filter update (`discretize --state-update in-place`)"),
    ("delay1", "one sample of computational delay (`discretize --delay 1`)"),
    ("smooth", "a smoothing low-pass between DAC and patch (`model --smoothing-hz`)"),
)
#: A sine reduction within this of the thesis's counts as reproduced, dB (issue 18).
SINE_TOLERANCE_DB = 3.0
#: A peak change within this counts as "unaffected", dB.
UNAFFECTED_DB = 1.0
#: The computational delays (samples) and smoothing corners (Hz, None: none) of the predicted
#: sweep beside the runs: from none to well past what the thesis's loop could have had.
SWEEP_DELAYS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
SWEEP_SMOOTHING_HZ = (None, 5000.0, 2000.0, 1000.0, 500.0, 300.0)


@dataclass(frozen=True, eq=False)
class Beams:
    """The chapter's folders: the analytic beam's, the measured beam's, the causes' (None or
    absent where not built), and each beam's mode table."""

    analytic: Chapter6Files
    measured: Chapter6Files
    causes: dict  # cause folder name -> Chapter6Files
    analytic_modes: list
    measured_modes: list

    def variants(self):
        """(label, files, modes) of the measured beam and of each cause built."""
        out = [("measured", self.measured, self.measured_modes)]
        for name, _ in CAUSES:
            if name in self.causes:
                out.append((name, self.causes[name], self.measured_modes))
        return out


def read_beams(directory) -> Beams:
    """Every folder of the chapter under ``directory`` (the causes' only where built)."""
    directory = Path(directory)
    analytic = read_files(directory)
    measured = read_files(directory / MEASURED)
    causes = {
        name: read_files(directory / MEASURED / "causes" / name)
        for name, _ in CAUSES
        if (directory / MEASURED / "causes" / name).is_dir()
    }
    return Beams(analytic, measured, causes, model_modes(analytic), _modes(measured))


def _modes(files: Chapter6Files) -> list:
    """A folder's mode table, from its sampled loops too (a cause folder has no design file)."""
    modes = model_modes(files)
    if modes:
        return modes
    for stage in files.sampled.values():
        if stage is not None and "model" in stage.show:
            return stage.show["model"]["modes"]
    return []


# --------------------------------------------------------------------------------------------
# the findings


@dataclass(frozen=True)
class Finding:
    """One finding of the thesis as a test of a number from a folder's stage files.

    ``kind`` is ``sine`` (a sine test's reduction, dB: within :data:`SINE_TOLERANCE_DB` of
    ``target``), ``grows`` (a sine test the thesis saw grow: reduction below 0), ``rise``,
    ``fall`` or ``unaffected`` (a Fig. 6.7 peak change: above 0, below 0, within
    :data:`UNAFFECTED_DB`), or ``loss`` (a Table 6.1 z-plane damping over open loop: below 1).
    ``key`` names the number: (case, mode) of a sine test, the mode of a peak or of a pole.
    """

    label: str
    thesis: str
    kind: str
    key: tuple
    target: float | None = None

    @property
    def spillover(self) -> bool:
        """A sign finding (spillover, a loss of damping), not a sine reduction."""
        return self.kind != "sine"

    def value(self, files: Chapter6Files, modes) -> float | None:
        """The folder's number for this finding (None when its file was not built)."""
        if files is None:
            return None
        if self.kind in ("sine", "grows"):
            case, mode = self.key
            run = files.runs.get((f"{case}_rule", mode, "mode"))
            return None if run is None else run.show["run"]["reduction_db"]
        if self.kind == "loss":
            return table_6_1_ratio(files, modes, self.key[0])
        return peak_change(files, modes, self.key[0])

    def holds(self, value) -> bool | None:
        """Whether ``value`` shows the finding (None when there is no value)."""
        if value is None or not np.isfinite(value):
            return None
        return {
            "sine": lambda v: abs(v - self.target) <= SINE_TOLERANCE_DB,
            "grows": lambda v: v < 0,
            "rise": lambda v: v > 0,
            "fall": lambda v: v < 0,
            "unaffected": lambda v: abs(v) <= UNAFFECTED_DB,
            "loss": lambda v: v < 1,
        }[self.kind](value)

    def distance(self, value) -> float:
        """How far ``value`` is from showing the finding (0 when it does; for ordering)."""
        if self.kind == "sine":
            return max(0.0, abs(value - self.target) - SINE_TOLERANCE_DB)
        if self.kind == "unaffected":
            return max(0.0, abs(value) - UNAFFECTED_DB)
        reference = 1.0 if self.kind == "loss" else 0.0
        above = self.kind in ("grows", "fall", "loss")
        return max(0.0, value - reference) if above else max(0.0, reference - value)

    def text(self, value) -> str:
        """``value`` as the page shows it."""
        if value is None or not np.isfinite(value):
            return "–"
        if self.kind in ("sine", "grows"):
            return f"{fixed(value, 1)} dB"
        if self.kind == "loss":
            return f"{fixed(value, 3)}x"
        return f"{value:+.1f} dB"


def findings() -> list[Finding]:
    """The thesis's findings of chapter 6 that a number tests: the sine tests, the peaks of
    Fig. 6.7 outside the targeted modes, and Table 6.1's uncontrolled poles."""
    t6 = thesis()["chapter6"]
    out = []
    for case in ("one", "two", "three"):
        for test in tests_of(case):
            m = test["mode"]
            label = f"{case}-filter sine at mode {m} ({num(test['freq_hz'])} Hz)"
            if test["reduction_db"] is not None:
                out.append(
                    Finding(label, f"{fixed(test['reduction_db'], 1)} dB", "sine", (case, m),
                            test["reduction_db"])
                )  # fmt: skip
            else:
                out.append(Finding(label, test["text"], "grows", (case, m)))
    controlled = {f["mode"] for f in t6["cases"]["three"]["filters"]}
    for peak in t6["frf_three_filter"]["peak_change_db"]:
        if peak["mode"] in controlled:
            continue
        text = peak["text"]
        kind = (
            "unaffected"
            if text.startswith("unaffected")
            else ("rise" if "increased" in text else "fall")
        )
        label = f"Fig. 6.7: mode {peak['mode']} peak, three filters"
        out.append(Finding(label, text.split(" (")[0], kind, (peak["mode"],), peak["change_db"]))
    two = {f["mode"] for f in t6["cases"]["two"]["filters"]}
    for row in t6["table_6_1"]["rows"]:
        if row["kind"] != "structure" or row["mode"] in two:
            continue
        ratio = row["z_zeta"] / row["open_zeta"]
        out.append(
            Finding(
                f"Table 6.1: {row['label']} (mode {row['mode']}), z-plane damping / open loop",
                f"{ratio:.3f}x",
                "loss",
                (row["mode"],),
                ratio,
            )
        )
    return out


def peak_change(files: Chapter6Files, modes, mode: int) -> float | None:
    """The random run's peak change (dB) of beam mode ``mode`` (Fig. 6.7), None if not built."""
    if files.random is None:
        return None
    for change in files.random.show["run"]["mode_peak_change_db"] or []:
        if mode_number(modes, change["freq_hz"], 0.01) == mode:
            return float(change["change_db"])
    return None


def _table_6_1_row(files: Chapter6Files, modes, mode: int):
    """The two-filter sampled loop's structural row of beam mode ``mode`` (identified plant,
    else the truth's), or None."""
    z = files.sampled.get("two_rule")
    if z is None:
        return None
    disc = z.show["discretize"]
    for rows in (disc["closed_loop"], disc.get("truth", {}).get("closed_loop", [])):
        for r in rows:
            if r["kind"] == "structure" and mode_number(modes, r["open_loop_freq_hz"]) == mode:
                return r
    return None


def table_6_1_ratio(files: Chapter6Files, modes, mode: int) -> float | None:
    """Table 6.1's z-plane damping over open loop of beam mode ``mode`` (two filters)."""
    r = _table_6_1_row(files, modes, mode)
    return None if r is None else r["zeta"] / r["open_loop_zeta"]


def cause_text(finding: Finding, beams: Beams) -> str:
    """What explains the finding: the folders that reproduce it, else the closest tried."""
    analytic = finding.value(beams.analytic, beams.analytic_modes)
    tried = [
        (label, finding.value(files, modes))
        for label, files, modes in beams.variants()
        if finding.value(files, modes) is not None
    ]
    if finding.holds(analytic) and all(finding.holds(v) for _, v in tried):
        return "none needed: every beam and cause shows it"
    hits = [f"{label} ({finding.text(v)})" for label, v in tried if finding.holds(v)]
    if hits:
        return "shown by " + ", ".join(hits)
    if not tried:
        return "–"
    label, v = min(tried, key=lambda item: finding.distance(item[1]))
    return f"none tried: closest {label} ({finding.text(v)})"


# --------------------------------------------------------------------------------------------
# the page's sections


def summary_section(page: Page, beams: Beams) -> None:
    """The table at the top of the page: each finding beside the thesis's, on both beams."""
    page.heading("Summary: the thesis's findings on the analytic and the measured beam")
    rows = []
    for f in findings():
        a = f.value(beams.analytic, beams.analytic_modes)
        m = f.value(beams.measured, beams.measured_modes)
        rows.append([f.label, f.thesis, _marked(f, a), _marked(f, m), cause_text(f, beams)])
    page.para(
        "Each row is one of the thesis's findings (ch. 6) and the number that tests it on "
        "ppftool's analytic beam (this folder) and on the thesis's measured beam (`measured/`, "
        "`examples/thesis_measured.toml`), both under the thesis's own loop (the rule at its "
        "ratios, no feedthrough compensation). A sine reduction is reproduced within "
        f"{num(SINE_TOLERANCE_DB, 2)} dB; a spillover finding is a sign (the response grows, a "
        f"peak rises or falls, 'unaffected' within {num(UNAFFECTED_DB, 2)} dB, Table 6.1's "
        "z-plane damping below open loop). Marks: ✓ shows the finding, ✗ does not. The cause "
        "column names the runs of the measured beam (the causes tried, below) that show it, or "
        "the closest when none does."
    )
    page.table(["finding", "thesis", "analytic", "measured", "cause"], rows)
    sines = [f for f in findings() if not f.spillover]
    spill = [f for f in findings() if f.spillover]
    m_sines = sum(bool(f.holds(f.value(beams.measured, beams.measured_modes))) for f in sines)
    m_spill = sum(bool(f.holds(f.value(beams.measured, beams.measured_modes))) for f in spill)
    page.para(
        f"On the measured beam under the thesis's loop: {m_sines} of the thesis's {len(sines)} "
        f"sine reductions within {num(SINE_TOLERANCE_DB, 2)} dB, {m_spill} of its {len(spill)} "
        "spillover and damping-loss findings in sign."
    )


def _marked(finding: Finding, value) -> str:
    holds = finding.holds(value)
    return finding.text(value) + ("" if holds is None else (" ✓" if holds else " ✗"))


def both_beams_section(page: Page, beams: Beams) -> None:
    """Every sine test of every design on the analytic and on the measured beam."""
    page.heading("Both beams: every sine test")
    page.para(
        "Every sine test of the chapter, on the analytic beam and on the measured beam (each at "
        "its own beam's mode frequency, or at the thesis's literal frequency), reduction in dB "
        "(positive: reduced)."
    )
    rows = []
    for name in design_names():
        case = name.split("_")[0]
        for test in tests_of(case):
            for kind in ("mode", "thesis"):
                key = (name, test["mode"], kind)
                a, m = beams.analytic.runs.get(key), beams.measured.runs.get(key)
                if a is None and m is None:
                    continue
                thesis_db = test["reduction_db"]
                rows.append(
                    [
                        name,
                        f"mode {test['mode']}"
                        + (" at the thesis's Hz" if kind == "thesis" else ""),
                        fixed(thesis_db, 1) if thesis_db is not None else test["text"],
                        _reduction(a),
                        _reduction(m),
                    ]
                )
    if not rows:
        page.missing("the sine tests")
        return
    page.table(["design", "test", "thesis dB", "analytic dB", "measured dB"], rows)


def _reduction(run) -> str:
    if run is None:
        return "–"
    r = run.show["run"]
    return fixed(r["reduction_db"], 1) + ("" if r["stable"] else " (unstable)")


def causes_section(page: Page, beams: Beams, directory: Path, fast: bool = False) -> None:
    """The causes tried on the measured beam: every finding under each, and the figure."""
    page.heading("The causes tried for the reversed findings (measured beam)")
    built = [(n, text) for n, text in CAUSES if n in beams.causes]
    page.para(
        "Each cause is the measured beam's rule designs (one, two and three filters) run "
        "another way, everything else as under the thesis's loop: "
        + "; ".join(f"`{n}`: {text}" for n, text in CAUSES)
        + ". The feedthrough in the same sample against the next is computed below from the "
        "stored loop (`ppftool run` holds the causal loop only)."
    )
    if not built:
        page.missing("measured/causes/")
        return
    headers = ["finding", "thesis", "measured (thesis's loop)", *[n for n, _ in built]]
    rows = []
    for f in findings():
        values = [f.value(beams.measured, beams.measured_modes)]
        values += [f.value(beams.causes[n], beams.measured_modes) for n, _ in built]
        rows.append([f.label, f.thesis, *[_marked(f, v) for v in values]])
    page.table(headers, rows)
    smooth = beams.causes.get("smooth")
    if smooth is not None and smooth.sampled.get("two_rule") is not None:
        hz = smooth.sampled["two_rule"].show["model"]["parameters"].get("smoothing_hz")
        page.para(f"`smooth`'s corner: {num(hz)} Hz (2 poles, the thesis states none).")
    panels = []
    for f in findings():
        if f.kind not in ("sine", "grows"):
            continue
        values = {"measured": f.value(beams.measured, beams.measured_modes)}
        values.update({n: f.value(beams.causes[n], beams.measured_modes) for n, _ in built})
        panels.append((f.label.split(" (")[0], f.target, values))
    name = "fig6_causes.png"
    chapter_figures.save(chapter_figures.findings_by_cause(panels), directory / name)
    page.figure(
        name,
        "Each sine test's reduction on the measured beam, under the thesis's loop and each "
        "cause tried, beside the thesis's (a bar; a test the thesis saw grow, an arrow below 0)",
    )
    sweep_section(page, beams, directory, fast)
    same_sample_section(page, beams)


def same_sample_poles(stage) -> dict:
    """Table 6.1's structural poles of a sampled loop with the plant's feedthrough seen in the
    same sample (``y_k = C x_k + D u_k``, the algebraic loop a textbook closed loop of the
    sampled plant and controller assumes) instead of the next (the causal loop the hardware ran,
    ``y_k`` seeing ``u_{k-1}``): {open-loop Hz: (causal zeta / open, same-sample zeta / open)}.
    From the stored ZOH plant and controller of the identified (else truth) prediction, no delay."""
    g = stage.groups["discretize"]
    part = g.get("identified", g.get("truth"))
    p, c = part["plant"], g["controller"]
    a, b, cp, d = (np.atleast_2d(np.asarray(p[k], dtype=float)) for k in "ABCD")
    b, d = b[:, :1], d[:, :1]
    ak, bk, ck, dk = (np.atleast_2d(np.asarray(c[k], dtype=float)) for k in "ABCD")
    sign = float(g["sign"])
    # u = sign (Ck xk + Dk y), y = C x + D u  =>  u = sign (Ck xk + Dk C x) / (1 - sign Dk D)
    den = 1.0 - sign * dk[0, 0] * d[0, 0]
    u_x, u_k = sign * dk[0, 0] * cp / den, sign * ck / den
    y_x, y_k = cp + d @ u_x, d @ u_k
    loop = np.block([[a + b @ u_x, b @ u_k], [bk @ y_x, ak + bk @ y_k]])
    z = np.linalg.eigvals(loop).astype(complex)
    s = np.log(z[z.imag > 0]) * float(g["fs"])
    freq, zeta = pole_frequency_damping(s)
    out = {}
    table = part["closed_loop"]
    for k in range(table["kind"].size):
        if str(table["kind"][k]) != "structure":
            continue
        j = int(np.argmin(np.abs(freq - table["freq_hz"][k])))
        open_zeta = float(table["open_loop_zeta"][k])
        out[float(table["open_loop_freq_hz"][k])] = (
            float(table["zeta"][k]) / open_zeta,
            float(zeta[j]) / open_zeta,
        )
    return out


def same_sample_section(page: Page, beams: Beams) -> None:
    """Table 6.1's uncontrolled poles with the feedthrough seen in the same sample or the next."""
    z = beams.measured.sampled.get("two_rule")
    if z is None:
        return
    poles = same_sample_poles(z)
    rows = []
    for f in findings():
        if f.kind != "loss":
            continue
        r = _table_6_1_row(beams.measured, beams.measured_modes, f.key[0])
        if r is None or r["open_loop_freq_hz"] not in poles:
            continue
        causal, same = poles[r["open_loop_freq_hz"]]
        rows.append([f.label, f.thesis, _marked(f, causal), _marked(f, same)])
    page.para(
        "Table 6.1's uncontrolled poles of the measured beam's two-filter loop with the "
        "sensor's feedthrough D (the identified residual) seen in the next sample (the causal "
        "loop, as the hardware ran and `run` runs it) or in the same sample (the algebraic loop "
        "`y = C x + D u` a closed loop of the sampled plant and controller assumes):"
    )
    page.table(["pole", "thesis", "next sample (causal)", "same sample"], rows)


def truth_plant(z, smoothing_hz=None):
    """A ``_z`` file's continuous truth plant (its ``/model``), with a smoothing low-pass of
    corner ``smoothing_hz`` between DAC and patch when given."""
    params = model_parameters(z)
    if smoothing_hz is not None:
        params = replace(params, smoothing_hz=smoothing_hz)
    return plant_from_state_space(build_model(params).system)


def predicted_reduction(z, plant, freq_hz: float, delay: float = 0.0) -> float:
    """The sine reduction (dB) at ``freq_hz`` that a ``_z`` file's controller gives on the
    continuous ``plant`` (:func:`truth_plant`) sampled with a computational delay (samples):
    open- over closed-loop disturbance -> sensor response of the causal loop, which a sine run
    reproduces."""
    g = z.groups["discretize"]
    fs = float(g["fs"])
    sampled = zoh_with_delay(plant, fs, delay)
    c = g["controller"]
    controller = System(c["A"], c["B"], c["C"], c["D"], 1.0 / fs)
    loop = discrete_loop.causal_loop(
        sampled, controller, float(g["sign"]), control_input=0, disturbance_input=1
    )
    _, open_loop = discrete_loop.plant_response(
        sampled, [freq_hz], control_input=0, disturbance_input=1
    )
    closed = loop.frequency_response([freq_hz])
    return float(20 * np.log10(np.abs(open_loop[0]) / np.abs(closed[0])))


def sweep_section(page: Page, beams: Beams, directory: Path, fast: bool = False) -> None:
    """How far a delay or a smoothing filter moves each sine test: the measured beam's loops
    predicted across :data:`SWEEP_DELAYS` and :data:`SWEEP_SMOOTHING_HZ`, with a figure."""
    tests = []
    for f in findings():
        if f.kind not in ("sine", "grows"):
            continue
        case, mode = f.key
        z = beams.measured.sampled.get(f"{case}_rule")
        run = beams.measured.runs.get((f"{case}_rule", mode, "mode"))
        if z is not None and run is not None:
            tests.append((f, z, sine_of(run)[0]))
    if not tests:
        return
    delays = SWEEP_DELAYS[::2] if fast else SWEEP_DELAYS
    corners = SWEEP_SMOOTHING_HZ[::2] if fast else SWEEP_SMOOTHING_HZ
    plants = {c: truth_plant(tests[0][1], c) for c in corners}  # one beam: every design's truth
    by_delay = [[predicted_reduction(z, plants[None], hz, d) for d in delays] for _, z, hz in tests]
    by_corner = [[predicted_reduction(z, plants[c], hz) for c in corners] for _, z, hz in tests]
    corner_text = ["none" if c is None else f"{num(c)} Hz" for c in corners]
    page.para(
        "The same loops predicted (the sampled loop's disturbance -> sensor response at the "
        "sine's frequency, which the runs reproduce) with more computational delay, or with a "
        "smoothing low-pass of lower corner on the truth plant (the designs kept), sine "
        "reduction in dB:"
    )
    rows = []
    for (f, _, _), d_row, c_row in zip(tests, by_delay, by_corner):
        rows.append(
            [f.label, f.thesis, *[fixed(v, 1) for v in d_row], *[fixed(v, 1) for v in c_row]]
        )
    page.table(
        ["sine test", "thesis", *[f"delay {num(d, 2)}" for d in delays],
         *[f"smoothing {t}" for t in corner_text]],
        rows,
    )  # fmt: skip
    grows = [v for (f, _, _), d, c in zip(tests, by_delay, by_corner) if f.kind == "grows"
             for v in (*d, *c)]  # fmt: skip
    sines = [(max((*d, *c)), f) for (f, _, _), d, c in zip(tests, by_delay, by_corner)
             if f.kind == "sine"]  # fmt: skip
    text = (
        f"Across delays up to {num(max(delays), 2)} samples and corners down to "
        f"{num(min(c for c in corners if c is not None))} Hz: "
    )
    if grows:
        text += (
            f"the tests the thesis saw grow are reduced by at least {min(grows):.1f} dB, so "
            + (
                "neither cause makes them grow; "
                if min(grows) > 0
                else "one cause makes them grow; "
            )
        )
    short = [(best, f) for best, f in sines if best < f.target - SINE_TOLERANCE_DB]
    if short:
        text += (
            "out of reach within "
            + f"{num(SINE_TOLERANCE_DB, 2)} dB: "
            + "; ".join(
                f"{f.label.split(' (')[0]} (at most {best:.1f} dB against {f.target:.1f})"
                for best, f in short
            )
        )
    page.para(text.rstrip("; ") + ".")
    labels = [f.label.split(" (")[0] for f, _, _ in tests]
    targets = [f.target for f, _, _ in tests]
    name = "fig6_causes_sweep.png"
    chapter_figures.save(
        chapter_figures.reduction_sweeps(
            labels, targets, ("computational delay, samples", list(delays), by_delay),
            ("smoothing corner", corner_text, by_corner),
        ),
        directory / name,
    )  # fmt: skip
    page.figure(
        name,
        "Each sine test's predicted reduction on the measured beam against the computational "
        "delay and the smoothing corner; the thesis's reductions dashed, its growths below 0 dB",
    )
