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

:mod:`ppftool.chapters.options` turns the thesis's numbers into those stages' options;
:func:`render` writes the page from the files: :mod:`~ppftool.chapters.chapter6_files` finds
them, :mod:`~ppftool.chapters.chapter6_designs` renders the controllers' sections (Tables 6.1,
6.2, the optimiser) and :mod:`~ppftool.chapters.chapter6_runs` the runs' (sine tests, Fig. 6.7).
"""

from pathlib import Path

from ppftool.chapters.chapter6_designs import (
    compensation_section,
    design_section,
    optimize_section,
    table_6_1_section,
)
from ppftool.chapters.chapter6_files import Chapter6Files, design_names, model_modes, read_files
from ppftool.chapters.chapter6_runs import frf_section, runs_section, sine_figures
from ppftool.chapters.common import Page


def render(files: Chapter6Files, directory: Path) -> str:
    """The chapter 6 page (draws its figures into ``directory``)."""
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
    design_section(page, files, modes)
    table_6_1_section(page, files, modes)
    runs_section(page, files)
    for name, caption in sine_figures(files, directory):
        page.figure(name, caption)
    optimize_section(page, files)
    compensation_section(page, files)
    frf_section(page, files, directory, modes)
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
    """Write ``README.md`` and the chapter's figures into ``directory``; returns the README."""
    directory = Path(directory)
    files = read_files(directory)
    readme = directory / "README.md"
    readme.write_text(render(files, directory))
    return readme
