"""Chapter 3: PPF theory, analog and digital, checked on ppftool's beam.

Stage files in the chapter folder (``chapters.mk``): ``beam.h5`` (the 20-mode analytic beam),
``one.h5`` and ``two.h5`` (the thesis's one- and two-filter designs on the model plant),
``sweep.h5`` (``two`` sampled at many rates, among them the thesis's z-map rates 3000 and
17000 Hz, with the z-plane maps at those two),
``z2000.h5`` (``two`` at 2000 Hz), ``beam6.h5`` / ``two6.h5`` / ``z825.h5`` (a six-mode beam whose
top mode is at 800 Hz, two filters, sampled at 825 Hz) and ``smooth.h5`` (the beam with a
second-order smoothing filter after the DAC: relative degree 4 once the static correction is
left out).

What no stage computes (the scalar PPF loop's root locus and gain bound, one pole's z-plane path,
the excess zeros' paths and limits) is in :mod:`ppftool.chapters.chapter3_analysis`; this module
renders the page from those results and the stage files.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ppftool.chapters import chapter3_sections as sections
from ppftool.chapters import figures as chapter_figures
from ppftool.chapters.chapter3_analysis import (
    ExcessZeros,
    excess_zeros,
    merged_sweep,
    modal_part,
    pole_path,
    scalar_locus,
)
from ppftool.chapters.common import Page, Stage, cite, fixed, load, num, thesis

#: Filter-to-structure frequency ratios of the scalar loci besides the thesis's tuned case: the
#: thesis's one-filter ratio (ch. 6.1) and a filter below its mode.
SCALAR_RATIOS = ("tuned", 1.45, 0.7)


# --------------------------------------------------------------------------------------------
# numbers as text


def _zero_small(value: float, tol: float = 5e-5) -> float:
    """0.0 for a value that is zero to the printed precision (no "-0.0000")."""
    return 0.0 if abs(value) < tol else float(value)


def describe_paths(ex: ExcessZeros) -> list[str]:
    """Where each excess zero goes as fs falls, in numbers: start, where it leaves the real axis
    and where it enters the unit circle (if it does), where it ends."""
    lines = []
    for j in range(ex.z.shape[1]):
        z = ex.z[:, j]
        text = f"from {_fmt_z(z[0])} at {num(ex.fs[0], 3)} Hz"
        real = np.abs(z.imag) <= 1e-6 * np.maximum(1.0, np.abs(z))
        if real.all():
            lo, hi = int(np.argmin(z.real)), int(np.argmax(z.real))
            text += f": stays on the real axis, between {fixed(z[lo].real, 3)} "
            text += f"({num(ex.fs[lo], 3)} Hz) and {fixed(z[hi].real, 3)} ({num(ex.fs[hi], 3)} Hz)"
        else:
            k = int(np.argmin(real))
            text += f": leaves the real axis at {fixed(z[max(k - 1, 0)].real, 3)}"
            text += f" ({num(ex.fs[k], 3)} Hz)"
        inside = np.abs(z) < 1
        if not inside[0] and inside.any():
            k = int(np.argmax(inside))
            text += f", enters the unit circle at {num(ex.fs[k], 3)} Hz"
        text += f", ends at {_fmt_z(z[-1])} at {num(ex.fs[-1], 3)} Hz"
        lines.append(f"the zero {text}")
    return lines


def _fmt_z(z: complex) -> str:
    return f"{_zero_small(z.real, 5e-4):.3f}{_zero_small(z.imag, 5e-4):+.3f}j"


# --------------------------------------------------------------------------------------------
# the page


@dataclass(frozen=True, eq=False)
class Chapter3Files:
    """The chapter's stage files (None where not built), named as in :data:`FILES`."""

    beam: Stage | None
    one: Stage | None
    two: Stage | None
    sweep: Stage | None
    sweep_low: Stage | None
    z2000: Stage | None
    beam6: Stage | None
    two6: Stage | None
    z825: Stage | None
    smooth: Stage | None


#: The chapter's stage files, ``NAME.h5`` in its folder.
FILES = ("beam", "one", "two", "sweep", "sweep_low", "z2000", "beam6", "two6", "z825", "smooth")


def read_files(directory) -> Chapter3Files:
    """The chapter's stage files in ``directory``."""
    return Chapter3Files(*(load(directory, f"{name}.h5") for name in FILES))


def _scalar_section(page: Page, files: Chapter3Files, directory: Path) -> None:
    t3 = thesis()["chapter3"]
    bound = t3["scalar_gain_bound"]
    page.heading("Analog PPF: the scalar loop and the g < 1 bound (Eqns. 3.14-3.17, Fig. 3.4)")
    zeta_s = files.beam.show["model"]["modes"][1]["zeta"] if files.beam else 0.01
    zeta_f = thesis()["chapter6"]["cases"]["one"]["filters"][0]["zeta"]
    loci = []
    for r in SCALAR_RATIOS:
        locus = scalar_locus(zeta_s, zeta_f, r)
        locus["label"] = (
            "equal damped natural frequencies" if r == "tuned" else f"w_f / w_s = {num(r, 3)}"
        )
        loci.append(locus)
    chapter_figures.save(chapter_figures.scalar_locus(loci), directory / "fig3_4_scalar_locus.png")
    page.para(
        f"One structural mode (zeta_s = {num(zeta_s, 3)}, the beam's mode 2) and one filter "
        f"(zeta_f = {num(zeta_f, 3)}) in positive position feedback, Eqn. 3.16. The thesis's "
        f"bound: {cite(bound)}. The gain where the locus leaves the left "
        "half plane, found by bisection on the eigenvalues, whatever the filter's frequency:"
    )
    page.table(
        ["case", "w_f / w_s", "stability limit g*", "thesis", "difference"],
        [
            [
                lo["label"],
                fixed(lo["ratio"], 4),
                fixed(lo["limit"], 9),
                num(bound["value"], 2),
                f"{lo['limit'] - bound['value']:+.1e}",
            ]
            for lo in loci
        ],
    )
    page.figure("fig3_4_scalar_locus.png", "Scalar PPF root loci, 0 <= g <= 1.2 (thesis Fig. 3.4)")
    rows = []
    for name, stage in (("one", files.one), ("two", files.two)):
        if stage is None:
            continue
        d = stage.show["design"]
        rows.append(
            [
                name,
                str(len(d["filters"])),
                fixed(d["dc_loop_gain"], 4),
                fixed(1 / d["dc_loop_gain"], 4),
                fixed(d["gain_margin"], 4),
                "yes" if d["negative_imaginary"] else "no",
            ]
        )
    page.para(
        "On the beam (many modes, several filters) the bound becomes Goh & Caughey's: "
        "Omega_s^2 - sum Phi^T G_i Phi positive definite, for one collocated sensor/actuator "
        "pair the loop gain at s = 0 below 1 (negative-imaginary theory, Lanzon & Petersen "
        "2008). So the gain margin (all gains scaled together, by bisection on the closed-loop "
        "eigenvalues) must equal 1 / dc_loop_gain:"
    )
    page.table(
        [
            "design",
            "filters",
            "dc_loop_gain",
            "1 / dc_loop_gain",
            "gain margin (eigenvalues)",
            "negative-imaginary",
        ],
        rows,
    )


def _locus_section(page: Page, files: Chapter3Files) -> None:
    page.heading("The multi-mode root locus with one filter (Fig. 3.5)")
    if files.one is None:
        page.missing("one.h5")
        return
    step = files.one.groups["design"]["steps"]["step0"]
    f = files.one.show["design"]["filters"][0]
    page.para(
        f"The thesis's one-filter design on the 20-mode model: filter {fixed(f['freq_hz'], 2)} Hz "
        f"({fixed(f['freq_hz'] / f['target_hz'], 3)} x the {fixed(f['target_hz'], 2)} Hz mode), "
        f"zeta {fixed(f['zeta'], 3)}. The filter pole is drawn to the structural zero and the "
        "structural pole deep into the left half plane; the gain is taken where the two come "
        f"closest: {num(step['coalescence_gain'])} (chosen {num(step['chosen_gain'])}), "
        f"{fixed(step['chosen_gain'] / step['stable_gain'], 3)} of the largest stable gain "
        f"{num(step['stable_gain'])}."
    )
    page.code([files.one.command()])
    page.figure(
        "one.png",
        "Root locus with one filter and the open/closed-loop FRF "
        "(ppftool plot one.h5; thesis Fig. 3.5)",
    )


def _maps_section(page: Page, files: Chapter3Files, directory: Path) -> None:
    t3 = thesis()["chapter3"]
    if files.sweep is None:
        page.heading("z-plane pole maps (Figs. 3.7, 3.8)")
        page.missing("sweep.h5")
        return
    sweep = files.sweep.groups["discretize"]["sweep"]
    maps = [sweep["maps"][k] for k in sorted(sweep["maps"], key=lambda k: int(k[3:]))]
    map_rates = [float(m["fs"]) for m in maps]
    page.heading(
        f"z-plane pole maps at {' and '.join(num(f) for f in map_rates)} Hz (Figs. 3.7, 3.8)"
    )
    # the neighbourhood of z = 1 shown: 1.5 x the angle of the fastest filter's pole
    top_filter = 2 * np.pi * max(files.sweep.groups["discretize"]["filters"]["freq_hz"])
    zooms = [1.5 * top_filter / float(m["fs"]) for m in maps]
    chapter_figures.save(
        chapter_figures.pole_maps(maps, zooms), directory / "fig3_7_3_8_pole_maps.png"
    )
    modes = files.sweep.show["model"]["modes"]
    rows = []
    for m in maps:
        fs = float(m["fs"])
        above = [x for x in modes if x["freq_hz"] > fs / 2]
        rows.append(
            [
                num(fs),
                str(len(above)),
                fixed(360 * modes[1]["freq_hz"] / fs, 2),
                fixed(360 * modes[2]["freq_hz"] / fs, 2),
                fixed(360 * modes[-1]["freq_hz"] / fs, 1),
                fixed(np.max(np.abs(m["closed_loop"])), 6),
            ]
        )
    rates = t3["pole_map_rates_hz"]
    swept = np.asarray(sweep["fs"], dtype=float)
    among = all(np.min(np.abs(swept - f)) <= 1e-9 * f for f in map_rates)
    page.para(
        f"The two-filter loop (`two.h5`) sampled at {' and '.join(num(f) for f in map_rates)} Hz"
        f" (the thesis's rates: {cite(rates)}), "
        + (
            f"two of the {len(swept)} rates of the sweep below"
            if among
            else f"not among the sweep's {len(swept)} rates ({num(swept[0])} to {num(swept[-1])} "
            "Hz): `ppftool discretize` draws its maps at these rates whatever `--sweep-fs` asks"
        )
        + ". Each open-loop pole is exp(s Ts): the angle of a mode's pole is 360 f / fs "
        "degrees, so fast sampling bunches every controlled pole and zero into a sliver next to "
        "z = 1 (the lower panels, Re z stretched), and modes above Nyquist fold back round the "
        "circle."
    )
    page.table(
        [
            "fs Hz",
            "modes above Nyquist",
            "mode 2 angle (deg)",
            "mode 3 angle (deg)",
            f"mode {modes[-1]['n']} angle (deg, unfolded)",
            "closed-loop max |z|",
        ],
        rows,
    )
    page.figure(
        "fig3_7_3_8_pole_maps.png",
        "Open-loop poles and zeros, filter poles and the closed loop at "
        f"{' and '.join(num(f) for f in map_rates)} Hz on a grid of constant damping and "
        "natural frequency; below, the neighbourhood of z = 1 (thesis Figs. 3.7, 3.8)",
    )


def _pole_path_section(page: Page, files: Chapter3Files, directory: Path, fast: bool) -> None:
    t3 = thesis()["chapter3"]
    item = t3["pole_path_hz"]
    page.heading("An 800 Hz pole as the sampling rate falls (Fig. 3.9)")
    if files.beam6 is None:
        page.missing("beam6.h5")
        return
    top = files.beam6.show["model"]["modes"][-1]
    w = 2 * np.pi * top["freq_hz"]
    zeta = top["zeta"]
    pole = complex(-zeta * w, w * np.sqrt(1 - zeta**2))
    # from the thesis's fastest map rate down to a tenth of the pole's frequency, evenly in Ts
    # (so evenly in the pole's angle)
    fastest = max(t3["pole_map_rates_hz"]["values"])
    fs = 1 / np.linspace(1 / fastest, 10 / top["freq_hz"], 800 if fast else 4000)
    marks = []
    for label, f in (
        ("fs = 4 f", 4 * top["freq_hz"]),
        ("fs = 2 f", 2 * top["freq_hz"]),
        ("fs = 4 f / 3", 4 * top["freq_hz"] / 3),
        ("fs = f", top["freq_hz"]),
        ("fs = f / 2", top["freq_hz"] / 2),
        ("fs = f / 10", top["freq_hz"] / 10),
    ):
        marks.append({"label": label, "z": complex(pole_path(pole, f)), "fs": f})
    path = {
        "z": pole_path(pole, fs),
        "fs": fs,
        "freq_hz": top["freq_hz"],
        "zeta": zeta,
        "marks": marks,
    }
    chapter_figures.save(chapter_figures.pole_path(path), directory / "fig3_9_pole_path.png")
    page.para(
        f"The top mode of the six-mode beam (`beam6.h5`, mode {top['n']} at "
        f"{fixed(top['freq_hz'], 2)} Hz, zeta {num(zeta, 3)}) mapped by z = exp(s Ts) from "
        f"{num(fs[0])} Hz down to {num(fs[-1], 3)} Hz. The thesis: {cite(item)}."
    )
    page.table(
        ["rate", "fs Hz", "z", "|z|", "angle (deg)", "turns about the origin"],
        [
            [
                m["label"],
                num(m["fs"]),
                f"{_zero_small(m['z'].real):+.4f} {_zero_small(m['z'].imag):+.4f}j",
                fixed(abs(m["z"]), 4),
                fixed(_zero_small(np.degrees(np.angle(m["z"])), 5e-3), 2),
                fixed(top["freq_hz"] * np.sqrt(1 - zeta**2) / m["fs"], 3),
            ]
            for m in marks
        ],
    )
    page.para(
        "The angle of z is 360 f_d / fs degrees (f_d the damped frequency), its radius "
        "exp(-zeta w / fs): as fs falls the pole turns counter-clockwise, reaches the negative "
        "real axis at fs = 2 f, the positive real axis at fs = f, and keeps circling while "
        f"its radius shrinks; at this light damping the spiral is slow (|z| = "
        f"{fixed(abs(marks[-1]['z']), 3)} after {fixed(top['freq_hz'] / marks[-1]['fs'], 0)} "
        "turns)."
    )
    page.figure("fig3_9_pole_path.png", "The pole's path as fs falls (thesis Fig. 3.9)")


def _excess_section(page: Page, files: Chapter3Files, directory: Path, fast: bool) -> None:
    t3 = thesis()["chapter3"]
    lim = t3["excess_zero_limits"]
    paths_text = t3["excess_zero_paths"]
    page.heading("The excess zeros as the sampling rate falls (Fig. 3.10)")
    if files.smooth is None:
        page.missing("smooth.h5")
        return
    g = files.smooth.groups["model"]
    params = files.smooth.show["model"]["parameters"]
    A, B, C = modal_part(g)
    ex = excess_zeros(A, B, C, fs_low=1000.0, points=120 if fast else 600)
    exact = np.sort_complex(np.roots(lim["polynomial"]))
    limits = np.sort_complex(ex.limits)
    reference = np.sort(np.array(lim["values"]))
    fig = chapter_figures.excess_zero_paths({"fs": ex.fs, "z": ex.z}, limits, reference)
    chapter_figures.save(fig, directory / "fig3_10_excess_zeros.png")
    page.para(
        f"The beam with a second-order smoothing filter after the DAC (`smooth.h5`: "
        f"{num(params['smoothing_hz'])} Hz, zeta {num(params['smoothing_zeta'], 3)}; the thesis "
        "names a two-pole low-pass but not its corner), the sensor row without ppftool's static "
        "correction: the thesis's truncated modal model, whose control path then has relative "
        f"degree {ex.relative_degree} (two from the modes, two from the filter), so the ZOH "
        f"plant has {ex.relative_degree - 1} excess zeros. Their Ts -> 0 limits, extrapolated "
        f"(quadratic in Ts) from {', '.join(num(f, 3) for f in ex.limit_rates)} Hz, against the "
        f"thesis's values and the roots of its polynomial ({cite(lim)}):"
    )
    rows = []
    for ours, theirs, root in zip(limits, reference, exact):
        rows.append(
            [
                fixed(ours.real, 4),
                num(theirs, 3),
                fixed(root.real, 4),
                f"{ours.real - root.real:+.1e}",
            ]
        )
    page.table(
        ["ppftool (Ts -> 0)", "thesis", "roots of z^3 + 11 z^2 + 11 z + 1", "ppftool - root"], rows
    )
    page.bullets(describe_paths(ex))
    page.para(
        f"The thesis's description of its paths: {paths_text['text']} ({cite(paths_text)}). "
        "The paths depend on the plant (its modes, the actuator's corner); the limits do not."
    )
    page.figure(
        "fig3_10_excess_zeros.png",
        "Excess zeros from fast to slow sampling, their "
        "Ts -> 0 limits (stars) and the thesis's values (crosses) (thesis Fig. 3.10)",
    )
    # ppftool's own model: with the static correction the relative degree is 2
    full = (A, B, np.array(g["C"], dtype=float))
    ex2 = excess_zeros(*full, fs_low=0.5 * ex.limit_rates[-1], points=4)
    page.para(
        "With ppftool's static correction kept (the truncated modes' quasi-static share, which "
        "reaches the sensor through the smoothing filter) the control path has relative degree "
        f"{ex2.relative_degree}: {ex2.relative_degree - 1} excess zero, whose limit is "
        f"{fixed(np.real(ex2.limits[0]), 4)} (the root of z + 1)."
    )


def _claims_section(page: Page, files: Chapter3Files) -> None:
    t3 = thesis()["chapter3"]
    page.heading("The stability claims, checked")
    rows = []
    for claim, z, beam in (
        (t3["stability_claims"][0], files.z2000, files.beam),
        (t3["stability_claims"][1], files.z825, files.beam6),
    ):
        if z is None or beam is None:
            rows.append([claim["text"], "–", "–", "–", "–", "–"])
            continue
        d = z.show["discretize"]
        modes = beam.show["model"]["modes"]
        under = sum(r["undersampled"] for r in d["closed_loop"] if r["kind"] == "structure")
        filters = z.groups["discretize"]["filters"]
        damped = []
        for target in filters["target_hz"]:
            row = min(
                (r for r in d["closed_loop"] if r["kind"] == "structure"),
                key=lambda r: abs(r["open_loop_freq_hz"] - target),
            )
            damped.append(
                f"{fixed(row['open_loop_freq_hz'], 1)} Hz: {fixed(row['open_loop_zeta'], 4)}"
                f" -> {fixed(row['zeta'], 4)}"
            )
        rows.append(
            [
                f"{claim['text']} ({cite(claim)})",
                f"{len(modes)} modes, top {fixed(modes[-1]['freq_hz'], 1)} Hz, "
                f"{len(filters['freq_hz'])} filters, fs {num(d['fs'])} Hz",
                "stable" if d["stable"] else "UNSTABLE",
                fixed(d["max_abs_z"], 6),
                fixed(d["gain_margin"], 3),
                f"{under} of {len(modes)}; " + "; ".join(damped),
            ]
        )
    page.table(
        [
            "thesis",
            "ppftool",
            "result",
            "max |z|",
            "sampled gain margin",
            "modes above Nyquist; controlled modes' damping open -> closed",
        ],
        rows,
    )
    page.bullets(f"{c['name']}: {c['note']}" for c in t3["stability_claims"] if c.get("note"))
    made = [s.command() for s in (files.z2000, files.beam6, files.two6, files.z825) if s]
    page.code(made)


def _rate_section(page: Page, files: Chapter3Files, directory: Path) -> None:
    t3 = thesis()["chapter3"]
    page.heading("Closed-loop damping against the sampling rate")
    if files.sweep is None:
        page.missing("sweep.h5")
        return
    sweep = merged_sweep(files.sweep, files.sweep_low)
    filters = files.sweep.groups["discretize"]["filters"]
    targets = list(filters["target_hz"])
    open_hz = sweep["open_loop_freq_hz"]
    kinds = sweep["kind"]
    shown = [j for j in range(len(kinds)) if open_hz[j] < 1.1 * max(filters["freq_hz"]) * 2.5]
    rates_mark = [t3["pole_map_rates_hz"]["values"][0], thesis()["chapter6"]["fs"]["value"]]
    fig = chapter_figures.damping_vs_rate(sweep, shown, 2.5 * max(filters["freq_hz"]), rates_mark)
    chapter_figures.save(fig, directory / "fig3_damping_vs_rate.png")
    fs = sweep["fs"]
    # six rates spread over the sweep, and the thesis's 2500 Hz
    wanted = [*np.geomspace(fs[-1], fs[0], 6), thesis()["chapter6"]["fs"]["value"]]
    picks = sorted({int(np.argmin(np.abs(fs - f))) for f in wanted})
    watched = []
    for t in targets:
        watched.append(
            min(
                (j for j in range(len(kinds)) if kinds[j] == "structure"),
                key=lambda j: abs(open_hz[j] - t),
            )
        )
    for f in filters["freq_hz"]:
        watched.append(
            min(
                (j for j in range(len(kinds)) if kinds[j] == "filter"),
                key=lambda j: abs(open_hz[j] - f),
            )
        )
    rows = []
    for k in picks:
        rows.append(
            [
                num(fs[k]),
                *[fixed(sweep["zeta"][k, j], 4) for j in watched],
                fixed(sweep["max_abs_z"][k], 5),
                fixed(sweep["gain_margin"][k], 3),
            ]
        )
    headers = ["fs Hz"] + [f"{kinds[j]} {fixed(open_hz[j], 1)} Hz" for j in watched]
    page.para(
        f"`sweep.h5` and `sweep_low.h5`: the two-filter loop at {len(fs)} rates from "
        f"{num(fs[0])} to {num(fs[-1])} Hz (filters Tustin-mapped at each rate, ZOH plant, "
        "causal loop). The thesis: "
        f"'{t3['damping_vs_rate']['text']}' ({cite(t3['damping_vs_rate'])})."
    )
    page.table(headers + ["max |z|", "gain margin"], rows)
    hi, lo = int(np.argmax(fs)), int(np.argmin(fs))
    verdicts = []
    for j in watched:
        a, b = sweep["zeta"][hi, j], sweep["zeta"][lo, j]
        verdicts.append(
            f"{kinds[j]} {fixed(open_hz[j], 1)} Hz: zeta {fixed(a, 4)} at {num(fs[hi])} Hz, "
            f"{fixed(b, 4)} at {num(fs[lo])} Hz ({'more' if b > a else 'less'} damping at the "
            "slower rate, "
            + ("as the thesis says" if b > a else "against the thesis's claim")
            + ")"
        )
    page.bullets(verdicts)
    page.para(
        "Near coalescence a targeted structural pole and its filter pole form a pair of nearly "
        "equal damping, and which of the two carries the structural label can change from one "
        "rate to the next; read the pair together."
    )
    page.figure(
        "fig3_damping_vs_rate.png",
        "Closed-loop damping and frequency of the low poles against the sampling rate",
    )
    page.figure(
        "sweep.png",
        f"The sweep as `ppftool plot sweep.h5 --kind sweep` draws it: the z-plane at its first "
        f"and last rates ({num(files.sweep.groups['discretize']['sweep']['fs'][0])} and "
        f"{num(files.sweep.groups['discretize']['sweep']['fs'][-1])} Hz), the fastest's "
        "neighbourhood of z = 1, and every pole's damping against the rate",
    )


def render(files: Chapter3Files, directory: Path, fast: bool = False) -> str:
    """The chapter 3 page (draws its figures into ``directory``; ``fast`` thins the paths)."""
    page = Page("Chapter 3: PPF, analog and digital")
    page.para(
        "The thesis's chapter 3 on ppftool's beam: velocity feedback against PPF with actuator "
        "dynamics, the scalar bound, the multi-mode root locus, and what sampling does (the "
        "sampled locus, pole maps, a pole's path, the excess zeros, stability at low rates, a "
        "filter designed in the z-plane, undersampled poles, damping against the rate). Every"
        " number comes from the stage files in this "
        "folder or is computed from them here; the thesis's are in `ppftool/data/thesis.json` "
        "with their sources."
    )
    made = [s.command() for s in (files.beam, files.two, files.sweep, files.smooth) if s]
    page.code(made)
    sections.dvf_section(page, files, directory, fast)
    _scalar_section(page, files, directory)
    _locus_section(page, files)
    sections.branch_check(page, files)
    sections.digital_locus_section(page, files, directory, fast)
    _maps_section(page, files, directory)
    _pole_path_section(page, files, directory, fast)
    _excess_section(page, files, directory, fast)
    _claims_section(page, files)
    sections.z_design_sections(page, files, directory, fast)
    _rate_section(page, files, directory)
    return page.markdown()


def build(directory, fast: bool = False) -> Path:
    """Write ``README.md`` and the chapter's figures into ``directory``; returns the README."""
    directory = Path(directory)
    readme = directory / "README.md"
    readme.write_text(render(read_files(directory), directory, fast))
    return readme
