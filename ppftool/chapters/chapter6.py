"""Chapter 6: the one-, two- and three-filter controllers, designed, sampled and run.

The stage files, in the chapter folder (``chapters.mk`` builds them):

- ``beam.h5``, ``frf.h5``, ``id.h5``: the thesis beam, its measured FRF and the identified model
  the controllers are designed on (as the thesis designed on its identified poles);
- ``{case}_{method}.h5`` for case ``one``, ``two``, ``three`` and method ``rule`` (the thesis's
  top-down root-locus rule at the thesis's frequency ratios and damping, on the thesis's loop
  without feedthrough compensation), ``optimize`` (the same start, ``--method optimize``) or
  ``compensated`` (the rule at the thesis's ratios, the identified feedthrough compensated),
  and ``three_ppftool.h5`` (the three targets with ppftool's
  defaults: the rule steps the ratio down until the gain margin reaches 1.5);
- ``{design}_z.h5``: each design sampled at the thesis's 2500 Hz (Table 6.1 from ``two_rule_z``);
- ``{design}_mode{m}.h5``: the sine test of beam mode ``m`` on the truth plant, control on at 2 s,
  at ppftool's mode frequency; ``{case}_rule_thesis{m}.h5`` the same at the thesis's literal
  frequency; ``three_rule_random.h5`` a random run whose before/after FRFs are Fig. 6.7.

``measured/`` holds the same files of the thesis's measured beam (``examples/thesis_measured.toml``)
and ``measured/causes/*/`` its rule designs run another way
(:mod:`~ppftool.chapters.chapter6_causes`: the summary at the top, both beams side by side, the
causes tried).

:mod:`ppftool.chapters.options` turns the thesis's numbers into those stages' options;
:func:`render` writes the page from the files: :mod:`~ppftool.chapters.chapter6_files` finds
them, :mod:`~ppftool.chapters.chapter6_designs` renders the controllers' sections (Tables 6.1,
6.2, the optimiser) and :mod:`~ppftool.chapters.chapter6_runs` the runs' (sine tests, Fig. 6.7).
"""

from pathlib import Path

from ppftool.chapters.chapter6_causes import (
    MEASURED,
    both_beams_section,
    causes_section,
    read_beams,
    summary_section,
)
from ppftool.chapters.chapter6_designs import (
    compensation_section,
    design_section,
    optimize_section,
    table_6_1_section,
)
from ppftool.chapters.chapter6_files import Chapter6Files, design_names, model_modes, read_files
from ppftool.chapters.chapter6_runs import frf_section, runs_section, sine_figures
from ppftool.chapters.common import Page, fixed


def render(files: Chapter6Files, directory: Path, fast: bool = False) -> str:
    """The chapter 6 page (draws its figures into ``directory``; ``fast``: fewer points in the
    causes' predicted sweep)."""
    page = Page("Chapter 6: one, two and three PPF filters on the beam")
    modes = model_modes(files)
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
    beams = read_beams(directory)
    summary_section(page, beams)
    design_section(page, files, modes)
    table_6_1_section(page, files, modes)
    runs_section(page, files)
    for name, caption in sine_figures(files, directory):
        page.figure(name, caption)
    optimize_section(page, files)
    compensation_section(page, files)
    frf_section(page, files, directory, modes)
    both_beams_section(page, beams)
    measured_section(page, beams, directory)
    causes_section(page, beams, directory, fast)
    page.heading("Root loci of the designs (Figs. 6.1, 6.3)")
    for name in ("one_rule", "two_rule", "three_rule"):
        if (directory / f"{name}.png").exists():
            page.figure(
                f"{name}.png",
                f"{name}: each design step's root locus and the "
                "predicted disturbance -> sensor FRF (ppftool plot)",
            )
    return page.markdown()


def measured_section(page: Page, beams, directory: Path) -> None:
    """The measured beam's pipeline: how its files were made, Table 6.1 and Fig. 6.7."""
    files = beams.measured
    page.heading("The measured beam")
    if files.beam is None:
        page.missing(f"{MEASURED}/beam.h5")
        return
    model = files.beam.show["model"]
    page.para(
        f"The thesis's measured beam (`{MEASURED}/`: `examples/thesis_measured.toml`, fitted by "
        "`ppftool update` to Table 6.1's open-loop poles and the measured 9.45 Hz mode 1), "
        "through the same pipeline as the analytic beam (its model, FRF and identification "
        "are chapter 5's): modes "
        + ", ".join(f"{fixed(m['freq_hz'], 2)}" for m in model["modes"][:6])
        + " Hz. How its files were made:"
    )
    made = [s.command() for s in (files.beam, files.frf, files.ident) if s is not None]
    for name in design_names():
        made += [s.command() for s in (files.designs[name], files.sampled[name]) if s is not None]
    page.code(made)
    table_6_1_section(page, files, beams.measured_modes, beam=MEASURED)
    frf_section(page, files, directory, beams.measured_modes, beam=MEASURED)


def build(directory, fast: bool = False) -> Path:
    """Write ``README.md`` and the chapter's figures into ``directory``; returns the README."""
    directory = Path(directory)
    files = read_files(directory)
    readme = directory / "README.md"
    readme.write_text(render(files, directory, fast))
    return readme
