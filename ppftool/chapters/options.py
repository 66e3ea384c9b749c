"""The thesis's numbers as command-line options of the chapters' stages.

``chapters.mk`` types no thesis number: it asks ``python -m ppftool.chapters options ...``, which
reads ``ppftool/data/thesis.json`` and the stage file the stage starts from, and prints the options
(targets at ppftool's frequencies of the modes the thesis controlled, the thesis's ratios and
damping, the sine tests' frequencies and amplitudes, the six-mode beam, the clamped beam). Kept
light (no plotting imports): Make calls it once per stage.
"""

from dataclasses import replace

from ppftool.chapters.common import Stage, thesis

#: Sine amplitude where the thesis states none (ch. 6.2's 128 Hz test and every ch. 6.3 test): the
#: middle of the levels it does state (0.3-0.5 V). Below saturation the loop is linear, so the dB
#: reduction does not depend on it.
ASSUMED_AMPLITUDE_V = 0.4
#: The bracket searched for a support stiffness, N m / rad (pinned to nearly clamped).
STIFFNESS_BRACKET = (0.0, 1e4)


def mode_frequency(stage: Stage, mode: int) -> float:
    """ppftool's frequency (Hz) of beam mode ``mode`` in ``stage``'s ``/model``."""
    for m in stage.show["model"]["modes"]:
        if m["n"] == mode:
            return float(m["freq_hz"])
    raise ValueError(f"{stage.name} has no mode {mode}")


def thesis_ratios(case: str) -> list[float]:
    """Filter-to-mode frequency ratios of a thesis controller, in the thesis's filter order
    (given, or Table 6.2's frequency over Table 6.1's open-loop pole)."""
    filters = thesis()["chapter6"]["cases"][case]["filters"]
    return [
        f["ratio"] if f["ratio"] is not None else f["freq_hz"] / f["open_loop_hz"] for f in filters
    ]


def design_options(
    case: str, stage: Stage, targets_only: bool = False, compensation: str = "none"
) -> list[str]:
    """``ppftool design`` options for a thesis controller on the beam of ``stage``: a target at
    ppftool's frequency of each mode the thesis controlled, the thesis's ratio and damping, and
    the thesis's loop, without feedthrough compensation (only the targets with
    ``targets_only``; ``compensation="plant"``: the chapter 6 page's compensated designs)."""
    filters = thesis()["chapter6"]["cases"][case]["filters"]
    words = []
    for f in filters:
        words += ["--target", f"{mode_frequency(stage, f['mode']):.6g}"]
    if targets_only:
        return words
    for r in thesis_ratios(case):
        words += ["--ratio", f"{r:.6g}"]
    for f in filters:
        words += ["--zeta-f", f"{f['zeta']:g}"]
    return words + ["--feedthrough-compensation", compensation]


def tests_of(case: str) -> list[dict]:
    """The thesis's sine tests of one controller (``one``, ``two``, ``three``)."""
    return [t for t in thesis()["chapter6"]["sine_tests"] if t["case"] == case]


def sine_test(case: str, mode: int) -> dict:
    """The thesis's sine test of ``mode`` with the ``case`` controller (ValueError if none)."""
    for test in tests_of(case):
        if test["mode"] == mode:
            return test
    raise ValueError(f"the thesis has no sine test of mode {mode} for the {case}-filter case")


def sine_options(case: str, mode: int, stage: Stage, thesis_frequency: bool = False) -> list[str]:
    """``ppftool run --disturbance sine:F:A`` for a thesis sine test: F is ppftool's frequency of
    the mode the thesis excited (the thesis's literal frequency with ``thesis_frequency``), A the
    thesis's amplitude (:data:`ASSUMED_AMPLITUDE_V` where it states none)."""
    test = sine_test(case, mode)
    freq = test["freq_hz"] if thesis_frequency else mode_frequency(stage, mode)
    amp = test["amplitude_v"] if test["amplitude_v"] is not None else ASSUMED_AMPLITUDE_V
    return ["--disturbance", f"sine:{freq:.6g}:{amp:g}"]


def six_mode_options(stage: Stage) -> list[str]:
    """``ppftool model`` options of the thesis's six-mode check: six modes, the thickness scaled
    (f ~ thickness for a pinned beam) so that mode 6 is at the thesis's 800 Hz."""
    claim = next(c for c in thesis()["chapter3"]["stability_claims"] if c["modes"] == 6)
    f6 = mode_frequency(stage, claim["modes"])
    thickness = stage.show["model"]["parameters"]["thickness"] * claim["top_mode_hz"] / f6
    return ["--modes", str(claim["modes"]), "--thickness", f"{thickness:.9g}"]


def model_parameters(stage: Stage):
    """The :class:`~ppftool.model.BeamParameters` of ``stage``'s ``/model``."""
    from ppftool.model import model_from_record

    return model_from_record(stage.groups["model"]).parameters


def with_support_stiffness(params, stiffness: float):
    """``params`` with ``stiffness`` (N m / rad) at both supports: ``support_stiffness`` and each
    end's, which a ``/model`` record read back sets explicitly (they would otherwise win)."""
    return replace(
        params,
        support_stiffness=stiffness,
        support_stiffness_left=stiffness,
        support_stiffness_right=stiffness,
    )


def mode1_hz(params, stiffness: float) -> float:
    """Mode 1 of the beam ``params`` with support stiffness ``stiffness`` (N m / rad), Hz."""
    from ppftool.model import build_model

    return float(build_model(with_support_stiffness(params, stiffness)).freq_hz[0])


def clamp_stiffness(params, target_hz: float) -> float:
    """The support stiffness (N m / rad, both ends) that puts mode 1 at ``target_hz``."""
    from scipy.optimize import brentq  # here: chapters.mk calls `options` many times

    lo, hi = STIFFNESS_BRACKET
    return float(brentq(lambda k: mode1_hz(params, k) - target_hz, lo, hi, xtol=1e-6))


def clamp_options(stage: Stage) -> list[str]:
    """``ppftool model`` options of the imperfectly clamped beam: the stiffness that moves mode 1
    to the thesis's measured 9.45 Hz (ch. 5.3), the rest as in ``stage``'s model."""
    target = thesis()["chapter5"]["mode1_measured_hz"]["value"]
    return ["--support-stiffness", f"{clamp_stiffness(model_parameters(stage), target):.6g}"]
