"""The chapter 3 page's sections on velocity feedback (Figs. 3.1-3.3), the one-filter locus's
branches (Fig. 3.5) and the sampled loci (Figs. 3.6, 3.11-3.13).

The computations are :mod:`ppftool.chapters.chapter3_dvf` and
:mod:`ppftool.chapters.chapter3_sampled`; :mod:`ppftool.chapters.chapter3` calls these sections
in the page's order. Each takes the page, the chapter's stage files and its folder.
"""

import numpy as np

from ppftool.chapters import chapter3_dvf as dvf
from ppftool.chapters import chapter3_sampled as sampled
from ppftool.chapters import figures as chapter_figures
from ppftool.chapters.chapter3_analysis import excess_at, modal_part
from ppftool.chapters.common import Page, fixed, num, thesis
from ppftool.numerics.continuous_loop import PpfFilter


def _one_filter(files) -> PpfFilter:
    f = files.one.show["design"]["filters"][0]
    return PpfFilter(f["target_hz"], f["freq_hz"], f["zeta"], 1.0)


def _hz(pole: complex) -> str:
    return f"{num(abs(pole.imag) / (2 * np.pi), 4)} Hz"


def dvf_section(page: Page, files, directory, fast: bool) -> None:
    """Figs. 3.1-3.3: DVF without and with a second-order actuator, PPF with it."""
    page.heading("Velocity feedback and the actuator's dynamics (Figs. 3.1-3.3)")
    if files.beam is None or files.one is None:
        page.missing("beam.h5 or one.h5")
        return
    f = _one_filter(files)
    c = dvf.compare_feedback(
        files.beam.groups["model"], f.freq_hz, f.zeta, points=60 if fast else 200
    )
    loops = c.loops
    d_a, p_a, p_c = loops["dvf_actuator"], loops["ppf_actuator"], loops["ppf_cancelled"]
    panels = []
    for key in ("dvf", "dvf_actuator", "ppf_actuator", "ppf_cancelled"):
        loop = loops[key]
        marks = []
        if np.isfinite(loop.limit):
            marks.append(("stability limit", dvf.first_unstable(loop)))
        panels.append(
            {
                "title": loop.name,
                "poles": loop.locus.poles,
                "marks": marks,
                "box": (-800, 200, -2000, 2000),
            }
        )
    chapter_figures.save(chapter_figures.root_loci(panels), directory / "fig3_1_3_3_dvf.png")
    top = c.omega[-1] / (2 * np.pi)
    page.para(
        f"Modes 1-{c.omega.size} of `beam.h5` (to {num(top, 4)} Hz, {num(c.omega[-1], 4)} rad/s: "
        "Fig. 3.1's span) as the collocated force/velocity model of Eqn. 3.5, each mode's input "
        "and output sqrt(|b_n c_n|) so that the channel's residues are the beam's. The "
        f"actuator is second order at {num(dvf.ACTUATOR_HZ)} Hz, zeta {num(dvf.ACTUATOR_ZETA)} "
        "(ppftool's choice: the thesis gives none; between modes 4 and 5). DVF is u = -g y on "
        "the rate; PPF is the one-filter design's filter "
        f"({fixed(f.freq_hz, 2)} Hz, zeta {fixed(f.zeta, 3)}) on the position, unit DC gain, "
        "u = g K y. DVF gains are over g_c = 2 w_2 / phi_2^2 (the gain that alone would make "
        "mode 2 critically damped), PPF gains over the DC bound 1 / G(0) (Eqn. 3.24)."
    )
    rows = [
        ["DVF, ideal actuator", "∞ (no crossing up to 1e3 g_c)", "–", "–"],
        [
            d_a.name,
            f"{num(d_a.limit / c.dvf_scale, 4)} g_c",
            _hz(dvf.first_unstable(d_a)),
            fixed(dvf.target_damping(c, d_a, d_a.limit), 4),
        ],
        [
            p_a.name,
            f"{fixed(p_a.limit / c.dc_bound, 4)} / G(0)",
            _hz(dvf.first_unstable(p_a)),
            fixed(dvf.target_damping(c, p_a, c.ppf_design_gain), 4),
        ],
        [p_c.name, f"{fixed(p_c.limit / c.dc_bound, 6)} / G(0)", _hz(dvf.first_unstable(p_c)), "–"],
    ]
    if np.isfinite(loops["dvf"].limit):
        rows[0][1] = f"{num(loops['dvf'].limit / c.dvf_scale, 4)} g_c"
    page.table(
        [
            "loop",
            "stability limit",
            "unstable pole at the limit",
            "mode 2 damping (at the limit; PPF: at its design gain)",
        ],
        rows,
    )
    gained = dvf.target_damping(c, d_a, d_a.limit) - c.zeta[c.target]
    page.para(
        f"Mode 2's open-loop damping is {fixed(c.zeta[c.target], 4)}. Ideal DVF only adds "
        "damping (sG(s) is positive real): no gain crosses the axis. With the actuator, the "
        f"modes above its corner go unstable at {num(d_a.limit / c.dvf_scale, 3)} g_c, when "
        f"mode 2 has gained only {fixed(gained, 4)} of damping: the thesis's point (Figs. 3.2,"
        " 3.3). PPF through the same actuator "
        f"is stable up to {fixed(p_a.limit / c.dc_bound, 3)} of its DC bound (the pole that "
        "crosses is a spilled-over mode; the actuator's lag costs the rest of the bound), past "
        f"its coalescence gain {fixed(c.ppf_design_gain / c.dc_bound, 3)}, where mode 2's damping "
        f"is {fixed(dvf.target_damping(c, p_a, c.ppf_design_gain), 4)}; with the actuator's poles "
        "in the filter's numerator (Eqn. 3.20) they cancel and the DC bound is the limit again "
        "(the pole then crosses at s = 0)."
    )
    page.figure(
        "fig3_1_3_3_dvf.png",
        "Root loci: DVF without and with the actuator, PPF with it, PPF with the "
        "actuator cancelled; the first unstable pole at each limit starred "
        "(thesis Figs. 3.1, 3.3)",
    )


def branch_check(page: Page, files) -> None:
    """Fig. 3.5: which branch goes where on ``one.h5``'s locus, against the thesis's account."""
    if files.one is None:
        return
    step = files.one.groups["design"]["steps"]["step0"]
    poles, gains = step["poles"], step["gains"]
    s_branch = poles[:, int(step["structure_branch"])]
    f_branch = poles[:, int(step["filter_branch"])]
    zeros = np.asarray(files.one.groups["model"]["zeros"])
    above = zeros[np.argmin(np.abs(zeros - s_branch[0]))]
    deepest = int(np.argmin(s_branch.real))
    gap = np.abs(s_branch - f_branch)
    k = int(np.argmin(gap))
    page.para(
        "The thesis on Fig. 3.5: the filter pole 'will be drawn towards the structural zero', "
        "the structural pole 'drawn significantly into the left half S-plane before breaking "
        "down towards the real axis', so that 'the structural pole rather than the filter pole' "
        "goes unstable when the gain is too large. ppftool's locus (`one.h5`, its branches "
        f"followed by continuity up to the stable gain {num(gains[-1])}): the structural branch "
        f"from {s_branch[0].real:.2f}{s_branch[0].imag:+.1f}j reaches furthest left at "
        f"{s_branch[deepest].real:.2f}{s_branch[deepest].imag:+.1f}j (gain {num(gains[deepest])}) "
        f"and ends at {s_branch[-1].real:.2f}{s_branch[-1].imag:+.1f}j, beside the zero "
        f"{above.real:.2f}{above.imag:+.1f}j; the filter branch from "
        f"{f_branch[0].real:.2f}{f_branch[0].imag:+.1f}j ends at "
        f"{f_branch[-1].real:.2f}{f_branch[-1].imag:+.1f}j, the crossing at s = 0. The two "
        f"come within {num(gap[k], 3)} rad/s of each other at gain {num(gains[k])}: past that "
        "near-collision ppftool's continuity hands the zero to the structural branch and the "
        "real axis to the filter's, the reverse of the thesis's labels. The loci are the same "
        "set of points; only the naming past coalescence differs, and the chosen gain (at the "
        "closest approach) does not depend on it."
    )


def _filter_hz(zl, j) -> str:
    return f"{zl.kinds[j]} {num(zl.start_hz[j], 4)} Hz"


def digital_locus_section(page: Page, files, directory, fast: bool) -> None:
    """Fig. 3.6: the sampled one-filter locus and the gains where branches leave the circle."""
    page.heading(
        "The sampled locus: which poles leave the unit circle, and at what gain (Fig. 3.6)"
    )
    if files.smooth is None or files.one is None:
        page.missing("smooth.h5 or one.h5")
        return
    fs = thesis()["chapter6"]["fs"]["value"]
    A, B, C = modal_part(files.smooth.groups["model"])
    n_modal = 2 * len(files.smooth.groups["model"]["freq_hz"])
    f = _one_filter(files)
    zl = sampled.z_locus(A, B, C, f, fs, points=120 if fast else 400, n_modal=n_modal)
    rows = [
        [_filter_hz(zl, j), fixed(g / zl.dc_bound, 4), fixed(g / zl.design_gain, 2)]
        for j, g in zl.exits
    ]
    page.para(
        f"`smooth.h5`'s modal part (relative degree 4: the thesis's model with actuator dynamics) "
        f"sampled at {num(fs)} Hz, the one-filter design's filter ({fixed(f.freq_hz, 2)} Hz, zeta "
        f"{fixed(f.zeta, 3)}) Tustin-mapped, its gain g followed from 0 to "
        f"{num(sampled.LOCUS_SPAN)} DC bounds. The z-plane design gain (where mode 2's branch "
        "and the filter's come "
        f"closest) is {fixed(zl.design_gain / zl.dc_bound, 4)} of the DC bound. Each branch that "
        "leaves the unit circle, by the gain where it does:"
    )
    page.table(["branch (open-loop pole)", "leaves at g / DC bound", "over the design gain"], rows)
    high = [(j, g) for j, g in zl.exits if zl.start_hz[j] > 2 * f.target_hz]
    text = (
        "Checked, the thesis: 'it generally requires a gain twice as large as what is necessary "
        "in the filter design' for the higher modes' loci to leave the unit circle (ch. 3.2.2). "
        f"On ppftool's beam the loop first goes unstable at {fixed(zl.limit / zl.dc_bound, 4)} "
        f"of the DC bound, {fixed(zl.limit / zl.design_gain, 2)} x the design gain, where the "
        "lowest mode crosses z = 1 (about twice, but the lowest mode, not a high one)."
    )
    if high:
        j, g = high[0]
        text += (
            f" The first high mode out ({_filter_hz(zl, j)}) leaves at "
            f"{fixed(g / zl.design_gain, 0)} x the design gain: with the smoothing filter at "
            f"{num(files.smooth.show['model']['parameters']['smoothing_hz'])} Hz the high modes "
            "carry little loop gain, so 'about 2x' does not hold for them on this plant."
        )
    page.para(text)
    panels = [
        {
            "title": f"{num(fs)} Hz: the whole locus",
            "poles": zl.locus.poles,
            "zeros": zl.zeros[np.abs(zl.zeros) < 12],
            "box": (-3.0, 1.5, -2.0, 2.0),
            "marks": [("design gain", sampled.at_gain(zl, zl.design_gain))],
        },
        {
            "title": "near the unit circle",
            "poles": zl.locus.poles,
            "zeros": zl.zeros[np.abs(zl.zeros) < 12],
            "box": (-1.3, 1.3, -1.3, 1.3),
            "marks": [
                ("design gain", sampled.at_gain(zl, zl.design_gain)),
                (
                    "where each leaves",
                    [zl.locus.poles[np.argmin(np.abs(zl.locus.gains - g)), j] for j, g in zl.exits],
                ),
            ],
        },
    ]
    chapter_figures.save(
        chapter_figures.root_loci(panels, z_plane=True), directory / "fig3_6_sampled_locus.png"
    )
    page.figure(
        "fig3_6_sampled_locus.png",
        f"The sampled one-filter locus at {num(fs)} Hz (thesis Fig. 3.6)",
    )


def z_design_sections(page: Page, files, directory, fast: bool) -> None:
    """Figs. 3.11-3.13: the z-plane design against Tustin, and the undersampled poles."""
    fs = sampled.Z_DESIGN_FS
    page.heading(
        f"A filter designed in the z-plane, against Tustin, at {num(fs)} Hz (Figs. 3.11, 3.12)"
    )
    if files.smooth is None or files.one is None:
        page.missing("smooth.h5 or one.h5")
        return
    g = files.smooth.groups["model"]
    A, B, C = modal_part(g)
    n_modal = 2 * len(g["freq_hz"])
    f = _one_filter(files)
    points = 120 if fast else 400
    tustin = sampled.z_locus(A, B, C, f, fs, "tustin", points, n_modal=n_modal)
    matched = sampled.z_locus(A, B, C, f, fs, "matched", points, n_modal=n_modal)
    g_s = sampled.s_design_gain(A, B, C, f, points=100 if fast else 300)
    rows = []
    for label, zl, gain in (
        ("s-plane design, Tustin-mapped, s-plane gain", tustin, g_s),
        ("s-plane design, Tustin-mapped, z-plane gain", tustin, tustin.design_gain),
        ("z-plane design (matched poles), z-plane gain", matched, matched.design_gain),
    ):
        p = sampled.at_gain(zl, gain)
        zf = zl.locus.poles[0, zl.filter_branch]
        rows.append(
            [
                label,
                f"{abs(zf):.4f} at {np.degrees(np.angle(zf)):.2f} deg",
                fixed(gain / zl.dc_bound, 4),
                fixed(sampled.z_damping(p[zl.target_branch]), 4),
                fixed(sampled.z_damping(p[zl.filter_branch]), 4),
                fixed(zl.limit / gain, 3),
            ]
        )
    page.para(
        f"The same plant at {num(fs)} Hz (ppftool's choice: mode 2 at "
        f"{fixed(360 * f.target_hz / fs, 1)} deg, mode 3 near 54 deg, spread over quadrant I as "
        "the thesis recommends). The z-plane design places the filter's poles directly at "
        "exp(s_f Ts), s_f the s-plane design's pole (the matched pole-zero map, both zeros at "
        "z = -1, DC gain kept: `numerics.sampling.matched_filter`; ppftool's plant needs no "
        "actuator-cancelling numerator), left of mode 2's pole and zero and at a larger angle, "
        "as the thesis places it, and takes the gain where mode 2's branch and the filter's "
        "come closest in the z-plane. The Tustin-mapped filter is shown at the s-plane "
        "design's gain (the continuous loop's closest approach) and at its own z-plane one:"
    )
    page.table(
        [
            "filter",
            "filter pole |z| at angle",
            "g / DC bound",
            "mode 2 damping",
            "filter pole damping",
            "gain margin",
        ],
        rows,
    )
    box = (0.55, 1.05, -0.05, 0.75)
    panels = [
        {
            "title": f"Tustin filter at {num(fs)} Hz",
            "poles": tustin.locus.poles,
            "box": box,
            "zeros": tustin.zeros,
            "marks": [
                (
                    "s-plane gain",
                    sampled.at_gain(tustin, g_s)[[tustin.target_branch, tustin.filter_branch]],
                ),
                (
                    "z-plane gain",
                    sampled.at_gain(tustin, tustin.design_gain)[
                        [tustin.target_branch, tustin.filter_branch]
                    ],
                ),
            ],
        },
        {
            "title": f"z-plane (matched) filter at {num(fs)} Hz",
            "poles": matched.locus.poles,
            "box": box,
            "zeros": matched.zeros,
            "marks": [
                (
                    "z-plane gain",
                    sampled.at_gain(matched, matched.design_gain)[
                        [matched.target_branch, matched.filter_branch]
                    ],
                )
            ],
        },
    ]
    chapter_figures.save(
        chapter_figures.root_loci(panels, z_plane=True), directory / "fig3_11_3_12_z_design.png"
    )
    page.figure(
        "fig3_11_3_12_z_design.png",
        "Quadrant I near mode 2: the Tustin-mapped and the z-plane filter's loci, the "
        "chosen gains marked (thesis Figs. 3.11, 3.12)",
    )
    _undersampled(page, directory, matched, excess_at(A, B, C, fs))


def _undersampled(page: Page, directory, zl, excess_now) -> None:
    page.heading(f"Undersampled poles in quadrants I and II at {num(zl.fs)} Hz (Fig. 3.13)")
    rows = sampled.undersampled(zl, excess_now)
    page.para(
        f"Every mode above Nyquist ({num(zl.fs / 2)} Hz) at {num(zl.fs)} Hz, on the z-plane "
        "design's loop: its open-loop pole (the upper-half one of the pair, angle 360 f / fs "
        "folded), the quadrant it lands in, its nearest sampled zero (an excess zero, i.e. one of "
        "the sampled zeros farthest from the images exp(z_c Ts) of the continuous zeros, or a "
        "structural zero's image) and the gain where its branch leaves "
        "the unit circle over the design gain:"
    )
    page.table(
        [
            "mode Hz",
            "z-pole",
            "quadrant",
            "nearest zero",
            "distance",
            "excess zero?",
            "leaves at (x design gain)",
        ],
        [
            [
                num(r.freq_hz, 4),
                f"{r.z.real:+.3f}{r.z.imag:+.3f}j",
                sampled.quadrant(r.z),
                f"{r.nearest_zero.real:+.3f}{r.nearest_zero.imag:+.3f}j",
                f"{r.zero_distance:.4f}",
                "yes" if r.excess else "no",
                "never" if not np.isfinite(r.exit_ratio) else fixed(r.exit_ratio, 1),
            ]
            for r in rows
        ],
    )
    inside = [z for z in excess_now if 0 < abs(z) < 1 and z.imag > 0]
    text = (
        "The thesis: an undersampled pole in quadrant II 'behaved as any other pole' and "
        "needed twice the design gain to go unstable; one in quadrant I is met by the excess "
        "zeros that have entered the unit circle, and is drawn straight to its zero (ch. 3.2.2)."
    )
    for z in inside:
        near = min(rows, key=lambda r: abs(r.z - z))
        text += (
            f" Here the excess zero inside the circle is at {z.real:+.3f}{z.imag:+.3f}j, in "
            f"quadrant {sampled.quadrant(z)}, {abs(near.z - z):.4f} from the {num(near.freq_hz, 4)}"
            f" Hz mode's pole (quadrant {sampled.quadrant(near.z)}): at this rate the pairing "
            "the thesis describes happens in quadrant "
            f"{sampled.quadrant(z)}{'' if sampled.quadrant(z) == 'I' else ', not I'}."
        )
    if not inside:
        text += (
            " Here the excess zeros at this rate are "
            + ", ".join(f"{z.real:+.3f}{z.imag:+.3f}j" for z in np.sort_complex(excess_now))
            + ": none lies in the upper half of the unit circle, so none pairs with an "
            "undersampled pole; each undersampled pole sits beside a structural zero's image "
            "instead (the distance column), which is what keeps it from moving far."
        )
    page.para(text)
    panel = {
        "title": f"{num(zl.fs)} Hz: undersampled poles (stars) and the excess zeros (squares)",
        "poles": zl.locus.poles,
        "zeros": zl.zeros[np.abs(zl.zeros) < 3],
        "box": (-1.1, 1.1, -0.1, 1.1),
        "marks": [("undersampled poles", [r.z for r in rows]), ("excess zeros", inside)],
    }
    chapter_figures.save(
        chapter_figures.root_loci([panel], z_plane=True), directory / "fig3_13_undersampled.png"
    )
    page.figure(
        "fig3_13_undersampled.png",
        "Undersampled poles in quadrants I and II and the excess zero (thesis Fig. 3.13)",
    )
