"""Chapter 4: the analytic beam model beside the thesis's statements about it.

Reads ``beam.h5`` (``ppftool model``) in the chapter folder; draws the mode shapes around the
control patch (why mode 6 is nearly unobservable and mode 1 weakly controllable) and writes the
page: the mode table against the pinned beam's n^2 law through the thesis's 3320 Hz mode 20, each
mode's share of the drive-point static gain, the patch's distance from mode 6's node, and the
drive-point FRF (``beam.png``, drawn by ``ppftool plot``).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ppftool.chapters import figures as chapter_figures
from ppftool.chapters.common import Page, Stage, cite, fixed, load, num, pct, thesis
from ppftool.model import beam_of as _beam_of
from ppftool.model import model_from_record

BEAM = "beam.h5"
FRF_FIGURE = "beam.png"
SHAPES_FIGURE = "fig4_mode_shapes.png"


@dataclass(frozen=True)
class ModelFacts:
    """What chapter 4 says about the model, computed from ``/model``."""

    freq_hz: np.ndarray
    zeta: np.ndarray
    zero_hz: np.ndarray
    static_share: np.ndarray  # b_k c_k / w_k^2 of control -> sensor, V/V
    control_force: np.ndarray  # b_control, per volt
    disturbance_force: np.ndarray
    length: float
    actuator_at: float
    patch_length: float
    mode6_node: float  # the node of mode 6 nearest the control patch, m
    x: np.ndarray  # positions along the beam for the shape figure, m
    shapes: np.ndarray  # (3, X): modes 1, 2, 6


def model_facts(stage: Stage, points: int = 801) -> ModelFacts:
    """The numbers of the chapter from a ``/model`` stage file."""
    model = model_from_record(stage.groups["model"])
    p = model.parameters
    omega2 = (2 * np.pi * model.freq_hz) ** 2
    share = model.b_control * model.c_sensor / omega2
    zeros = np.array([z["freq_hz"] for z in stage.show["model"]["zeros"]])
    modes = _beam_of(p).modes(min(6, p.modes))  # uniform or sectioned: one interface
    x = np.linspace(0.0, p.length, points)
    shapes = modes.shape(x)
    picked = [k for k in (0, 1, 5) if k < shapes.shape[0]]
    # nodes of mode 6: sign changes of its shape inside the span
    node = np.nan
    if shapes.shape[0] >= 6:
        s6 = shapes[5]
        crossings = np.nonzero(np.diff(np.sign(s6[1:-1])))[0] + 1
        # linear interpolation of the zero crossing between the two samples around it
        nodes = [x[i] - s6[i] * (x[i + 1] - x[i]) / (s6[i + 1] - s6[i]) for i in crossings]
        node = min(nodes, key=lambda n: abs(n - p.actuator_at))
    return ModelFacts(
        freq_hz=np.asarray(model.freq_hz),
        zeta=np.asarray(model.zeta),
        zero_hz=zeros,
        static_share=share,
        control_force=np.asarray(model.b_control),
        disturbance_force=np.asarray(model.b_disturbance),
        length=p.length,
        actuator_at=p.actuator_at,
        patch_length=p.patch_length,
        mode6_node=float(node),
        x=x,
        shapes=shapes[picked],
    )


def n_squared_law(n, top_hz: float, top_mode: int) -> np.ndarray:
    """A pinned beam's f_n = f_N (n / N)^2 through the thesis's mode N."""
    return top_hz * (np.asarray(n, dtype=float) / top_mode) ** 2


def render(stage: Stage, facts: ModelFacts, figures: dict) -> str:
    """The chapter 4 page."""
    t4 = thesis()["chapter4"]
    top = t4["top_mode_hz"]
    show = stage.show["model"]
    params = show["parameters"]
    page = Page("Chapter 4: the analytic model")
    page.para(
        "The analytic beam of the thesis's chapter 4 as `ppftool model` builds it: a "
        "Bernoulli-Euler beam on pinned supports, the control PZT pair and the strain bridge "
        "collocated, modal damping, and a static correction for the truncated modes. Every "
        "number below comes from the stage file; the thesis's own numbers are in "
        "`ppftool/data/thesis.json` with the place each is taken from."
    )
    page.code([stage.command("model")])

    page.heading("Natural frequencies")
    n_modes = len(show["modes"])
    law = n_squared_law(np.arange(1, n_modes + 1), top["value"], top["mode"])
    rows = []
    for k, mode in enumerate(show["modes"]):
        rows.append(
            [
                str(mode["n"]),
                fixed(mode["freq_hz"], 2),
                fixed(law[k], 2),
                pct(mode["freq_hz"], law[k], 3),
                fixed(mode["zeta"], 4),
                fixed(facts.zero_hz[k], 2) if k < len(facts.zero_hz) else "–",
            ]
        )
    page.para(
        f"The thesis gives one frequency of its analytic model: mode {top['mode']} at "
        f"{num(top['value'])} Hz ({cite(top)}). A pinned beam's frequencies go as n^2, so that "
        f"one number fixes the column 'thesis (n^2 law)'. ppftool's mode "
        f"{show['modes'][-1]['n']} is at {fixed(show['modes'][-1]['freq_hz'], 2)} Hz "
        f"({pct(show['modes'][-1]['freq_hz'], law[-1], 3)} from it)."
        if n_modes == top["mode"]
        else f"The thesis's model has {top['mode']} modes with mode {top['mode']} at "
        f"{num(top['value'])} Hz ({cite(top)}); this model keeps {n_modes}, compared with the "
        "pinned beam's n^2 law through that mode."
    )
    first = t4["first_mode_hz_stated"]
    page.para(
        f"Elsewhere the thesis says the analytic first mode is about {num(first['value'], 2)} Hz "
        f"({cite(first)}); ppftool's is {fixed(show['modes'][0]['freq_hz'], 2)} Hz, "
        f"{pct(show['modes'][0]['freq_hz'], first['value'])} from that statement and "
        f"{pct(show['modes'][0]['freq_hz'], law[0], 3)} from the n^2 law. {first['note']}; "
        f"ppftool follows the {num(top['value'])} Hz one."
    )
    page.table(["mode", "ppftool Hz", "thesis (n^2 law) Hz", "difference", "zeta", "zero Hz"], rows)

    page.heading("The control patch sits near the node of mode 6")
    node, centre = facts.mode6_node, facts.actuator_at
    share = np.abs(facts.static_share)
    rel = share / share.max()
    page.para(
        f"The control pair's centre is {num(centre * 1000)} mm from the left support, "
        f"x/L = {fixed(centre / facts.length, 4)}; the nearest node of mode 6 is at "
        f"{num(node * 1000)} mm (x/L = {fixed(node / facts.length, 4)}), "
        f"{num(abs(node - centre) * 1000, 3)} mm away, well inside the "
        f"{num(facts.patch_length * 1000)} mm patch. So the patch bends mode 6 hardly at all and "
        "the collocated bridge hardly sees it: its share of the drive-point static gain "
        f"(b_k c_k / w_k^2) is {num(rel[5], 3)} of the largest mode's, against "
        f"{num(rel[4], 3)} for mode 5 and {num(rel[6], 3) if len(rel) > 6 else '–'} for mode 7, "
        f"and its zero ({fixed(facts.zero_hz[5], 2)} Hz) all but cancels its pole "
        f"({fixed(facts.freq_hz[5], 2)} Hz). The thesis: {t4['mode6_node']['text']} "
        f"({cite(t4['mode6_node'])})."
        if facts.freq_hz.size >= 7
        else "The model keeps fewer than seven modes, so mode 6's neighbours are not all shown."
    )
    rows = [
        [
            str(k + 1),
            fixed(facts.freq_hz[k], 2),
            f"{facts.static_share[k]:.4g}",
            fixed(rel[k], 4),
            f"{facts.control_force[k]:.4g}",
            f"{facts.disturbance_force[k]:.4g}",
        ]
        for k in range(min(8, facts.freq_hz.size))
    ]
    page.table(
        [
            "mode",
            "Hz",
            "b c / w^2 (V/V)",
            "share of largest",
            "control force / V",
            "disturbance force / V",
        ],
        rows,
    )
    if facts.freq_hz.size >= 2:
        c_ratio = abs(facts.control_force[0] / facts.control_force[1])
        d_ratio = abs(facts.disturbance_force[0] / facts.disturbance_force[1])
        page.para(
            "Mode 1 against mode 2: the control pair drives mode 1 with "
            f"{num(c_ratio, 3)} of its force on mode 2, the disturbance pair with "
            f"{num(d_ratio, 3)}; mode 1's drive-point share is {num(rel[0], 3)} of the largest. "
            f"The thesis: '{t4['mode1_uncontrollable']['text']}' "
            f"({cite(t4['mode1_uncontrollable'])}). In the analytic pinned model mode 1 is weak "
            "at the control patch rather than absent (chapter 5 shows what the imperfect clamps "
            "do to it)."
        )
    if SHAPES_FIGURE in figures:
        page.figure(SHAPES_FIGURE, "Modes 1, 2 and 6 with the control patch shaded")

    page.heading("The drive-point FRF")
    page.para(
        f"Control volts to sensor volts: DC gain {num(show['dc_gain'])} V/V, of which the "
        f"truncated modes' static correction is {num(show['static_correction'][0])} V/V; the "
        "poles and zeros interlace (collocated, every residue one sign). The disturbance path's "
        f"DC gain is {num(show['disturbance_dc_gain'], 3)} V/V, zero to rounding: pinned ends "
        f"carry no moment outside the patch. Beam {num(params['length'] * 1000)} x "
        f"{num(params['width'] * 1000)}"
        f" x {num(params['thickness'] * 1000)} mm, E = {num(params['youngs'] / 1e9)} GPa, rho = "
        f"{num(params['density'])} kg/m^3."
    )
    if FRF_FIGURE in figures:
        page.figure(FRF_FIGURE, "The analytic model's FRFs (ppftool plot beam.h5)")
    return page.markdown()


def build(directory, fast: bool = False) -> Path:
    """Write ``README.md`` and the chapter's own figure into ``directory``."""
    directory = Path(directory)
    stage = load(directory, BEAM)
    if stage is None:
        raise FileNotFoundError(f"{directory / BEAM} is missing: run `make chapter4`")
    facts = model_facts(stage)
    chapter_figures.save(chapter_figures.mode_shapes(facts), directory / SHAPES_FIGURE)
    figures = {f for f in (FRF_FIGURE, SHAPES_FIGURE) if (directory / f).exists()}
    readme = directory / "README.md"
    readme.write_text(render(stage, facts, figures))
    return readme
