"""The chapter 6 page's stage files, and how to find a mode, a design or a sine test in them.

:mod:`ppftool.chapters.chapter6` lists the files; :func:`read_files` loads those built.
"""

from dataclasses import dataclass
from pathlib import Path

from ppftool.chapters.common import Stage, load
from ppftool.chapters.options import tests_of
from ppftool.run_disturbances import parse_disturbance

#: The thesis's controllers: one, two and three filters.
CASES = ("one", "two", "three")
#: How each is designed: the thesis's root-locus rule on the thesis's loop, ``--method optimize``
#: from it, or the rule at the thesis's ratios with the plant's feedthrough compensated.
METHODS = ("rule", "optimize", "compensated")
#: The three-filter design with ppftool's defaults.
RECOMMENDED = "three_ppftool"
#: The random run whose before/after FRFs are Fig. 6.7.
RANDOM = "three_rule_random.h5"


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
    """Every design of the chapter, ``{case}_{method}`` and :data:`RECOMMENDED`."""
    return [f"{c}_{m}" for c in CASES for m in METHODS] + [RECOMMENDED]


def case_of(design: str) -> str:
    """The case (``one``, ``two``, ``three``) of a design name."""
    return design.split("_")[0]


def read_files(directory) -> Chapter6Files:
    """The chapter's stage files in ``directory`` (None for those not built)."""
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


def model_modes(files: Chapter6Files) -> list[dict]:
    """The beam's mode table (``show --json``'s ``model.modes``) from the first file holding it."""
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


def sine_of(run: Stage):
    """(frequency, amplitude) of a run's first sine disturbance."""
    for spec in run.show["run"]["disturbance"]:
        if spec.startswith("sine:"):
            d = parse_disturbance(spec)
            return d.freq_hz, d.amplitude
    return None, None
