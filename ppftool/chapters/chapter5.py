"""Chapter 5: the measured FRF, its automatic identification, and the model against the real beam.

Stage files in the chapter folder: ``beam.h5`` (the analytic pinned beam), ``frf.h5`` (its
random-excitation FRF and coherence, Fig. 5.5), ``id.h5`` (the peeled fit, Fig. 5.6), and the
'measured' beam of Fig. 5.7: ``clamp.h5``, the same beam whose supports resist rotation
(``--support-stiffness``, the imperfect knife-edge clamps of ch. 5.1) and ``clamp_frf.h5``, its
measured FRF; its support stiffness comes from the thesis's one measured number about the real
beam's first mode (9.45 Hz, :func:`ppftool.chapters.options.clamp_options`). And the thesis's
measured beam as ``ppftool update`` fitted it (``examples/thesis_measured.toml``, the beam chapter
6 runs too): ``measured.h5``, its FRF ``measured_frf.h5`` and identification ``measured_id.h5``.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ppftool.chapters import figures as chapter_figures
from ppftool.chapters.common import Page, Stage, cite, fixed, load, num, pct, thesis
from ppftool.chapters.options import (
    STIFFNESS_BRACKET,
    mode1_hz,
    model_parameters,
    with_support_stiffness,
)
from ppftool.model import BeamParameters, build_model, model_from_record

FILES = (
    "beam.h5",
    "frf.h5",
    "id.h5",
    "clamp.h5",
    "clamp_frf.h5",
    "measured.h5",
    "measured_frf.h5",
    "measured_id.h5",
)
FIGURE_5_7 = "fig5_7_model_vs_measured.png"


def _mode1_control_force(params: BeamParameters, stiffness: float) -> float:
    return float(build_model(with_support_stiffness(params, stiffness)).b_control[0])


def mode1_vanishing_stiffness(params: BeamParameters):
    """The support stiffness at which the control pair's modal force on mode 1 changes sign
    (None if it does not in the bracket): there the patch spans a point of zero mean curvature
    of mode 1, which vanishes from the drive-point FRF (collocated: its residue is the force
    squared, times a constant)."""
    grid = np.geomspace(1.0, STIFFNESS_BRACKET[1], 25)
    values = [_mode1_control_force(params, k) for k in grid]
    for (k0, v0), (k1, v1) in zip(zip(grid, values), zip(grid[1:], values[1:])):
        if v0 * v1 < 0:
            return float(brentq(lambda k: _mode1_control_force(params, k), k0, k1, xtol=1e-6))
    return None


@dataclass(frozen=True, eq=False)
class Chapter5Files:
    """The chapter's stage files (None where not built), in the order of :data:`FILES`."""

    beam: Stage | None
    frf: Stage | None
    ident: Stage | None
    clamp: Stage | None
    clamp_frf: Stage | None
    measured: Stage | None = None
    measured_frf: Stage | None = None
    measured_ident: Stage | None = None


def read_files(directory) -> Chapter5Files:
    """The chapter's stage files in ``directory``."""
    return Chapter5Files(*(load(directory, name) for name in FILES))


def _shares(stage: Stage) -> np.ndarray:
    m = model_from_record(stage.groups["model"])
    return m.b_control * m.c_sensor / (2 * np.pi * m.freq_hz) ** 2


def _measurement(page: Page, f: Chapter5Files) -> None:
    t5 = thesis()["chapter5"]
    page.heading("Fig. 5.5: the random-excitation FRF and coherence")
    if f.frf is None:
        page.missing("frf.h5")
        return
    m = f.frf.show["measure"]
    grid = t5["frf_grid_hz"]
    page.para(
        f"A {m['excitation']} voltage into the control patch, loop open, {m['estimator']} from "
        f"{m['n_averages']} Welch averages of {m['nperseg']} samples at {num(m['fs'])} Hz: lines "
        f"every {num(m['df_hz'], 4)} Hz from {num(m['freq_range_hz'][0], 3)} to "
        f"{num(m['freq_range_hz'][1])} Hz, median coherence {fixed(m['coherence_median'], 4)}, "
        f"{100 * m['clipped_fraction']:.2f} % of ADC samples clipped. The thesis's analyzer grid "
        f"was {num(grid['value'], 4)} Hz ({num(grid['fs'])} / {grid['nperseg']}: {cite(grid)}), "
        f"{num(grid['value'] / m['df_hz'], 3)} times coarser: ppftool's default resolves the "
        "lightly damped peaks that grid reads low (docs/CLI.md, `--nperseg`)."
    )
    page.code([f.frf.command()])
    page.figure("frf.png", "Drive-point FRF and coherence (ppftool plot frf.h5; thesis Fig. 5.5)")


def _identification(page: Page, f: Chapter5Files) -> None:
    t5 = thesis()["chapter5"]["measured_poles"]
    page.heading("Fig. 5.6: the peeled fit")
    if f.ident is None:
        page.missing("id.h5")
        return
    ident = f.ident.show["identify"]
    modes = f.ident.show["model"]["modes"]
    page.para(
        "The thesis peeled one pole/zero pair at a time by hand with `invfreqs` (FRFID, "
        "appendix A); `ppftool identify` does it with no human in the loop. "
        f"{len(ident['poles'])} pole pairs in {num(ident['band_hz'][0], 3)}-"
        f"{num(ident['band_hz'][1])} Hz, fit error {fixed(ident['fit_error_db'], 3)} dB "
        f"(coherence-weighted RMS of the log ratio), DC gain {num(ident['dc_gain'])} V/V. The "
        f"thesis's measured poles ({cite(t5)}) are those of its real beam; ppftool's are those of "
        "its analytic beam, so the last columns show how far the real beam was from the analytic "
        "one, not an error of the identification."
    )
    page.code([f.ident.command()])
    thesis_by_mode = dict(zip(t5["beam_modes"], zip(t5["freq_hz"], t5["zeta"])))
    rows = []
    for p in ident["poles"]:
        true = min(modes, key=lambda m: abs(m["freq_hz"] - p["freq_hz"]))
        t = thesis_by_mode.get(true["n"])
        rows.append(
            [
                str(true["n"]),
                fixed(p["freq_hz"], 3),
                fixed(p["zeta"], 5),
                fixed(true["freq_hz"], 3),
                fixed(true["zeta"], 5),
                pct(p["freq_hz"], true["freq_hz"], 3),
                "–" if t is None else f"{fixed(t[0], 1)}, {fixed(t[1], 4)}",
                "–" if t is None else pct(p["freq_hz"], t[0]),
            ]
        )
    found = {
        min(modes, key=lambda m: abs(m["freq_hz"] - p["freq_hz"]))["n"] for p in ident["poles"]
    }
    for n, (tf, tz) in thesis_by_mode.items():
        if n not in found:
            true = next(m for m in modes if m["n"] == n)
            rows.append(
                [
                    str(n),
                    "not identified",
                    "",
                    fixed(true["freq_hz"], 3),
                    fixed(true["zeta"], 5),
                    "",
                    f"{fixed(tf, 1)}, {fixed(tz, 4)}",
                    "",
                ]
            )
    rows.sort(key=lambda r: int(r[0]))
    page.table(
        [
            "mode",
            "identified Hz",
            "zeta",
            "model Hz",
            "model zeta",
            "error",
            "thesis measured (Hz, zeta)",
            "ppftool - thesis",
        ],
        rows,
    )
    missing = sorted(n for n in thesis_by_mode if n not in found)
    if missing:
        page.para(
            f"Mode {', '.join(map(str, missing))} is not identified: on the analytic beam the "
            "control patch sits on its node (chapter 4), so its bump is below the detection "
            "threshold and `identify` does not invent it. The thesis identified one at "
            f"{fixed(thesis_by_mode[missing[0]][0], 1)} Hz because its real beam showed it "
            "(below)."
        )
    page.figure("id.png", "Measured against identified FRF (ppftool plot id.h5; thesis Fig. 5.6)")


def _model_vs_measured(page: Page, f: Chapter5Files, directory: Path) -> None:
    t5 = thesis()["chapter5"]
    page.heading("Fig. 5.7: the analytic model against the 'measured' beam")
    if f.clamp is None or f.clamp_frf is None or f.beam is None:
        page.missing("clamp.h5 / clamp_frf.h5")
        return
    target = t5["mode1_measured_hz"]
    k = f.clamp.show["model"]["parameters"]["support_stiffness"]
    pinned = f.beam.show["model"]["modes"]
    clamped = f.clamp.show["model"]["modes"]
    params = model_parameters(f.beam)
    kappa = k * params.length / (2 * params.youngs * params.width * params.thickness**3 / 12)
    page.para(
        f"The thesis explains its Fig. 5.7: {t5['analytic_vs_measured']['text']} "
        f"({cite(t5['analytic_vs_measured'])}). ppftool's 'measured' beam is therefore the "
        "analytic beam with its supports resisting rotation, `--support-stiffness`, the one "
        "imperfection the thesis names. Its value is not guessed: the thesis's one measurement "
        f"of the real beam's first mode is {num(target['value'], 3)} Hz ({cite(target)}), and "
        f"K = {num(k, 4)} N m/rad at each end (kappa = K L / 2EI = {num(kappa, 3)}) puts mode 1 "
        f"there ({fixed(clamped[0]['freq_hz'], 3)} Hz against {fixed(pinned[0]['freq_hz'], 3)} "
        "Hz pinned). The FRF of that beam is measured exactly as in Fig. 5.5 and drawn against "
        "the pinned analytic model."
    )
    page.code([f.clamp.command(), f.clamp_frf.command()])
    grid = f.clamp_frf.groups["measure"]["freq_hz"]
    keep = grid > 0
    analytic = model_from_record(f.beam.groups["model"]).frf(grid[keep])[:, 0]
    meas = f.clamp_frf.groups["measure"]
    fig = chapter_figures.model_against_measured(
        grid[keep],
        meas["H"][keep],
        meas["coherence"][keep],
        analytic,
        (f"measured, support stiffness {num(k, 4)} N m/rad", "analytic model, pinned"),
    )
    chapter_figures.save(fig, directory / FIGURE_5_7)
    page.figure(
        FIGURE_5_7,
        "The 'measured' (imperfectly clamped) FRF against the analytic model (thesis Fig. 5.7)",
    )
    s_pin, s_clamp = np.abs(_shares(f.beam)), np.abs(_shares(f.clamp))
    tm = t5["measured_poles"]
    thesis_by_mode = dict(zip(tm["beam_modes"], tm["freq_hz"]))
    rows = []
    for n in range(min(7, len(pinned))):
        tf = thesis_by_mode.get(n + 1)
        rows.append(
            [
                str(n + 1),
                fixed(pinned[n]["freq_hz"], 2),
                fixed(clamped[n]["freq_hz"], 2),
                pct(clamped[n]["freq_hz"], pinned[n]["freq_hz"], 2),
                "–" if tf is None else fixed(tf, 1),
                "–" if tf is None else pct(tf, pinned[n]["freq_hz"], 2),
                f"{s_clamp[n] / s_pin[n]:.3f}",
            ]
        )
    rows[0][4] = f"{num(target['value'], 3)} (ch. 5.3)"
    rows[0][5] = pct(target["value"], pinned[0]["freq_hz"], 2)
    page.table(
        [
            "mode",
            "pinned Hz",
            "clamped Hz",
            "shift",
            "thesis measured Hz",
            "thesis shift from pinned",
            "clamped / pinned drive-point share",
        ],
        rows,
    )
    vanish = mode1_vanishing_stiffness(params)
    parts = [
        f"What the clamps explain, and what they do not. They raise mode 1 by "
        f"{pct(clamped[0]['freq_hz'], pinned[0]['freq_hz'])} and scale its drive-point share by "
        f"{s_clamp[0] / s_pin[0]:.3f}"
        + (
            ", towards the mode-1 pair the thesis's measured FRF lacks"
            if s_clamp[0] < s_pin[0]
            else ""
        )
        + f"; mode 6's share "
        f"changes by a factor {s_clamp[5] / s_pin[5]:.3f}, so the end springs alone do not make "
        "mode 6 show at the control patch as it did on the real beam. They raise modes 2-6 by "
        f"{pct(clamped[1]['freq_hz'], pinned[1]['freq_hz'], 2)} to "
        f"{pct(clamped[5]['freq_hz'], pinned[5]['freq_hz'], 2)}, while the thesis's measured "
        f"modes 2-6 lie {pct(tm['freq_hz'][0], pinned[1]['freq_hz'])} to "
        f"{pct(tm['freq_hz'][-1], pinned[5]['freq_hz'])} *below* the pinned model: the real "
        "beam was softer or heavier than the analytic one (patches, gauges and glue add mass "
        "and stiffness the thesis's model, and ppftool's, leave out), which no support spring "
        "reproduces."
    ]
    if vanish is not None:
        vf = mode1_hz(params, vanish)
        parts.append(
            f"A much stiffer clamp, K = {num(vanish, 4)} N m/rad, would make mode 1's residue at "
            "the control patch vanish altogether (the thesis's measured FRF shows no mode-1 "
            f"pair), but would put mode 1 at {fixed(vf, 2)} Hz, far from the measured "
            f"{num(target['value'], 3)} Hz; the {num(target['value'], 3)} Hz choice keeps the "
            "one measured number."
        )
    page.para(" ".join(parts))


def _measured_beam(page: Page, f: Chapter5Files, directory: Path) -> None:
    """The thesis's measured beam (``examples/thesis_measured.toml``): its modes against Table
    6.1's, what the control path sees of each, and what the identification finds."""
    t5 = thesis()["chapter5"]
    page.heading("The thesis's measured beam (examples/thesis_measured.toml)")
    if f.measured is None:
        page.missing("measured.h5")
        return
    page.para(
        "The beam `ppftool update` fitted to Table 6.1's five open-loop poles and the measured "
        f"{num(t5['mode1_measured_hz']['value'], 3)} Hz mode 1 ({cite(t5['mode1_measured_hz'])}), "
        "the measured beam chapter 6 runs too, through the same FRF test and identification. "
        "The share of a mode is its term of the drive-point DC gain (residue over the squared "
        "frequency) over the sum of the modes' terms: what the control path sees of it."
    )
    page.code([s.command() for s in (f.measured, f.measured_frf, f.measured_ident) if s])
    poles = t5["measured_poles"]
    thesis_hz = dict(zip(poles["beam_modes"], poles["freq_hz"]))
    thesis_hz[1] = t5["mode1_measured_hz"]["value"]
    modes = f.measured.show["model"]["modes"][:6]
    shares = _shares(f.measured)[:6] / np.sum(np.abs(_shares(f.measured)))
    found = {}
    if f.measured_ident is not None:
        for p in f.measured_ident.show["identify"]["poles"]:
            m = min(modes, key=lambda m: abs(m["freq_hz"] - p["freq_hz"]))
            if abs(m["freq_hz"] - p["freq_hz"]) <= 0.03 * m["freq_hz"]:  # that mode's, not another
                found[m["n"]] = p["freq_hz"]
    rows = []
    for m, share in zip(modes, shares):
        t = thesis_hz.get(m["n"])
        ident = found.get(m["n"])
        rows.append(
            [
                str(m["n"]),
                fixed(m["freq_hz"], 2),
                "–" if t is None else fixed(t, 2),
                "–" if t is None else pct(m["freq_hz"], t, 2),
                f"{100 * share:+.2f} %",
                "not identified" if ident is None else fixed(ident, 2),
            ]
        )
    page.table(
        ["mode", "model Hz", "thesis Hz", "model - thesis", "control-path share", "identified Hz"],
        rows,
    )
    if (directory / "measured_id.png").exists():
        page.figure(
            "measured_id.png",
            "The measured beam's FRF against its identified model (ppftool plot measured_id.h5)",
        )


def render(files: Chapter5Files, directory: Path) -> str:
    """The chapter 5 page (draws its figures into ``directory``)."""
    page = Page("Chapter 5: measuring and identifying the beam")
    page.para(
        "The thesis's chapter 5 on ppftool's simulator: the drive-point FRF test, the automatic "
        "pole/zero peeling that replaces FRFID, and the analytic model against a 'measured' beam "
        "whose clamps are imperfect. Every number comes from the stage files in this folder; "
        "the thesis's are in `ppftool/data/thesis.json` with their sources."
    )
    if files.beam is not None:
        page.code([files.beam.command()])
    _measurement(page, files)
    _identification(page, files)
    _model_vs_measured(page, files, directory)
    _measured_beam(page, files, directory)
    return page.markdown()


def build(directory, fast: bool = False) -> Path:
    """Write ``README.md`` and the chapter's figures into ``directory``; returns the README."""
    directory = Path(directory)
    readme = directory / "README.md"
    readme.write_text(render(read_files(directory), directory))
    return readme
