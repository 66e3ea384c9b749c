"""``design --method rule``: the thesis's top-down root-locus coalescence rule (chapters 3 and 6).

Each filter is placed at a ratio times its targeted mode's frequency and its gain chosen on the
root locus of the loop closed so far (plant and the filters designed before it) against that
gain: where the targeted structural branch and the filter's branch come closest (coalescence),
or a fraction ``past`` beyond, or a given gain. Filters are designed top-down (highest target
first), as the thesis does, each on the loop with the higher ones closed. Without a ratio the
rule steps it down from the thesis's 1.45 (:data:`DEFAULT_RATIO_STEPS`) until the design reaches
the gain margin asked for. :mod:`ppftool.design` runs it; :mod:`ppftool.design_optimize` and
``--method placement`` reuse :func:`top_down` to draw the loci of their own filters.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.errors import ParameterError
from ppftool.numerics.continuous_loop import (
    PpfFilter,
    continuous_loop,
    filter_gains,
    gain_margin,
    label_closed_loop,
    reference_gain,
)
from ppftool.numerics.rootlocus import RootLocus, closest_approach, root_locus, stability_limit
from ppftool.numerics.statespace import pole_frequency_damping

#: The thesis's filter-to-mode ratio and filter damping for its first designed mode (ch. 6.1).
DEFAULT_RATIO = 1.45
DEFAULT_ZETA_F = 0.15
#: Without --ratio, the rule and the optimiser's start take the first of these ratios whose
#: design reaches --min-gain-margin. The quasi-static feedthrough of a strain-actuated,
#: strain-sensed pair takes about half the DC loop-gain budget: on the thesis beam one filter
#: keeps 1.45, two need 1.30 and three 1.20: in the thesis's range 1.28-1.45 three filters get
#: either the margin of 1.5 or 3-fold damping of every mode, not both (docs/CLI.md). Every step
#: keeps the filter above its mode.
DEFAULT_RATIO_STEPS = (DEFAULT_RATIO, 1.40, 1.35, 1.30, 1.25, 1.20, 1.15, 1.10)

_LOCUS_POINTS = 121
#: A step whose closest approach lies below this fraction of 1 / |G(0)| found no coalescence
#: (the branches only part as the gain grows, e.g. one lightly damped mode and a filter 1.45 times
#: above it): the ratio search treats it as failing.
COALESCENCE_FLOOR = 1e-3


MAX_PAST = 10.0
"""The most ``past`` takes: a gain eleven times the coalescence gain. Beyond it a design is only a
way to overflow the locus (``past`` 1e300 put a pole at 2e152 rad/s)."""


def check_past(past: float) -> None:
    """Refuse ``past`` outside (-1, :data:`MAX_PAST`].

    Examples
    --------
    >>> check_past(0.0)
    """
    if not (np.isfinite(past) and -1 < past <= MAX_PAST):
        raise ParameterError(
            "past", f"must be a fraction above -1 and at most {MAX_PAST:g} (got {past:g})"
        )


@dataclass(frozen=True, eq=False)
class DesignStep:
    """One step of a top-down design: the root locus of the loop so far against one filter's gain.

    Attributes
    ----------
    filter : PpfFilter
        The filter this step tuned, with its chosen gain.
    locus : RootLocus
        Branches of the loop (plant, earlier filters closed, this filter) against its gain.
    kinds : tuple of str
        Per branch, ``"structure"`` or ``"filter"``.
    open_loop_freq_hz : ndarray
        Per branch, the natural frequency of the *open-loop* pole it descends from.
    structure_branch, filter_branch : int
        The targeted structural branch and this filter's branch (upper half plane).
    coalescence_gain : float
        Where those two branches come closest; ``chosen_gain`` is the design's.
    chosen_gain : float
        The gain this step gave the filter.
    stable_gain : float
        Largest gain of this filter keeping this step's loop stable.
    chosen_poles : ndarray of complex
        Every branch at ``chosen_gain`` (the points marked on the thesis's figures).
    """

    filter: PpfFilter
    locus: RootLocus
    kinds: tuple
    open_loop_freq_hz: np.ndarray
    structure_branch: int
    filter_branch: int
    coalescence_gain: float
    chosen_gain: float
    stable_gain: float
    chosen_poles: np.ndarray


def locus_step(
    plant,
    sign: float,
    closed,
    shape: PpfFilter,
    target_pole: complex,
    past: float = 0.0,
    chosen_gain: float | None = None,
    direction: float = 1.0,
) -> DesignStep:
    """One rule step: ``shape``'s gain on the root locus of the loop with ``closed`` closed.

    Parameters
    ----------
    plant : Plant
        From :func:`ppftool.numerics.plant.plant_from_state_space`.
    sign : float
        ``u = sign * K y``.
    closed : sequence of PpfFilter
        The filters designed before, with their gains.
    shape : PpfFilter
        This step's filter (its gain is not used).
    target_pole : complex
        The open-loop plant pole this filter targets.
    past : float
        The gain is ``coalescence gain * (1 + past)``.
    chosen_gain : float, optional
        Take this gain instead of the coalescence search (the locus is still drawn).
    direction : float
        +1, or -1 for a filter fed back with the other sign (a mode whose residue has the other
        sign than the plant's DC gain: ``allow_non_ni``). The locus runs over the gain's
        magnitude; the filter's gain is ``direction * chosen_gain``.

    Returns
    -------
    DesignStep

    Examples
    --------
    >>> from ppftool.numerics.plant import plant_from_state_space
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> plant = plant_from_state_space(mode)
    >>> step = locus_step(plant, 1.0, [], PpfFilter(10.0, 14.5, 0.15, 0.0), plant.modes()[0])
    >>> 0 < step.coalescence_gain < step.stable_gain
    True
    """
    filters = list(closed) + [shape]
    loop = continuous_loop(plant, filters, sign)
    g_closed = np.append(filter_gains(closed), 0.0)
    A_base = loop.matrix(g_closed)
    unit = np.zeros(len(filters))
    unit[-1] = direction
    E = loop.derivative(unit)
    g_ref = reference_gain(plant)
    solver = loop.solver(g_closed, unit)  # structured eigenvalues, O(n^2) per gain
    stable_gain = g_ref * stability_limit(
        lambda a: A_base + a * g_ref * E,
        eigenvalues=None if solver is None else lambda a, guess: solver(a * g_ref, guess),
    )
    g_hi = stable_gain if np.isfinite(stable_gain) and stable_gain > 0 else 2 * g_ref
    if chosen_gain is not None and not chosen_gain >= stable_gain > 0:
        g_hi = max(g_hi, 1.1 * chosen_gain)
    # (a given gain past the stable one is reached by the tail below: a locus stretched to it
    # could leave no point under the stable gain for the coalescence search)

    # labels of this step's open loop: the loop so far, followed from the plant, and the filter
    so_far = label_closed_loop(plant, closed, sign)
    fpoles = np.roots([1.0, 2 * shape.zeta * shape.omega, shape.omega**2]).astype(complex)
    start = np.concatenate([so_far.poles, fpoles])
    kinds = tuple(so_far.kinds) + ("filter", "filter")
    origin = np.concatenate([so_far.start, fpoles])
    locus = root_locus(
        A_base, E, np.linspace(0.0, g_hi, _LOCUS_POINTS), start=start, eigenvalues=solver
    )

    structural = np.array([k == "structure" for k in kinds])
    structure_branch = int(np.argmin(np.where(structural, np.abs(origin - target_pole), np.inf)))
    filter_branch = len(so_far.kinds) + int(np.argmax(fpoles.imag))
    coalescence, _, locus = closest_approach(
        A_base,
        E,
        locus,
        structure_branch,
        filter_branch,
        max_gain=stable_gain if stable_gain > 0 else np.inf,
        eigenvalues=solver,
    )
    gain = coalescence * (1.0 + past) if chosen_gain is None else float(chosen_gain)
    below = int(np.searchsorted(locus.gains, gain, side="right")) - 1
    tail = root_locus(
        A_base, E, [locus.gains[below], gain], start=locus.poles[below], eigenvalues=solver
    )
    locus = locus.merged(tail)
    f0, _ = pole_frequency_damping(origin)
    return DesignStep(
        shape.with_gain(direction * gain),
        locus,
        kinds,
        f0,
        structure_branch,
        filter_branch,
        float(coalescence),
        gain,
        float(stable_gain),
        tail.poles[-1],
    )


def top_down(
    plant, sign: float, shapes, target_poles, past: float = 0.0, gains=None, directions=None
):
    """Design the filters in the given order, each on the loop closed with the ones before it.

    Parameters
    ----------
    plant : Plant
    sign : float
    shapes : sequence of PpfFilter
        Frequencies and damping, in design order (their gains are not used).
    target_poles : sequence of complex
        The open-loop pole each filter targets.
    past : float
        As in :func:`locus_step`.
    gains : sequence of float, optional
        One per filter: take these gains (magnitudes) instead of the coalescence search.
    directions : sequence of float, optional
        One per filter, +1 or -1 (:func:`locus_step`), for a plant that is not
        negative-imaginary: each filter is then also tried mirrored below its mode
        (``target^2 / freq``), and the side that damps the mode more is kept. All +1 (and the
        filter above its mode) by default.

    Returns
    -------
    filters : list of PpfFilter
        With their gains.
    steps : list of DesignStep
    """
    closed, steps = [], []
    either_side = directions is not None
    directions = [1.0] * len(shapes) if directions is None else directions
    for k, (shape, pole) in enumerate(zip(shapes, target_poles)):
        tries = [shape]
        if either_side:
            # off a negative-imaginary plant a mode's nearest zero may lie below it: its branch
            # then runs down towards that zero and never meets a filter above, so the filter is
            # also tried mirrored below the mode, and the side that damps the mode more is kept
            below = shape.target_hz**2 / shape.freq_hz
            tries.append(PpfFilter(shape.target_hz, below, shape.zeta, 0.0))
        candidates = [
            locus_step(
                plant,
                sign,
                closed,
                t,
                pole,
                past,
                None if gains is None else abs(gains[k]),
                directions[k],
            )
            for t in tries
        ]
        step = max(candidates, key=_target_damping)
        closed.append(step.filter)
        steps.append(step)
    return closed, steps


def _target_damping(step: DesignStep) -> float:
    """Damping of the targeted structural branch at the step's chosen gain."""
    return float(pole_frequency_damping(step.chosen_poles[[step.structure_branch]])[1][0])


def rule_design(
    plant,
    sign: float,
    target_poles,
    ratios,
    zetas,
    past: float = 0.0,
    gains=None,
    directions=None,
):
    """The rule's filters and steps: each filter at its ratio times its mode, then :func:`top_down`.

    ``ratios``, ``zetas`` (and ``gains``, ``directions``) hold one value per target, in design
    order.
    """
    freq, _ = pole_frequency_damping(target_poles)
    shapes = [PpfFilter(float(f), float(r * f), z, 0.0) for f, r, z in zip(freq, ratios, zetas)]
    return top_down(plant, sign, shapes, target_poles, past, gains, directions)


def rule_with_ratio_search(
    plant, sign: float, target_poles, zetas, past, min_gain_margin, directions=None, progress=None
):
    """The rule at the first of :data:`DEFAULT_RATIO_STEPS` whose design reaches the margin.

    Returns
    -------
    ratios : list of float
        The ratio used, once per target.
    filters, steps
        As :func:`top_down`'s.
    note : str or None
        Which ratio was used and why (None at :data:`DEFAULT_RATIO`); when no step reaches the
        margin, the step with the largest margin is returned (which
        :func:`ppftool.design.check_design` then refuses unless unstable designs are allowed).

    ``progress`` (optional) is called with the fraction of the ratios tried after each.
    """
    count = len(target_poles)
    floor = COALESCENCE_FLOOR * reference_gain(plant)
    tried = []  # (ratio, filters, steps, gain margin, every filter coalesced)
    for r in DEFAULT_RATIO_STEPS:
        filters, steps = rule_design(
            plant, sign, target_poles, [r] * count, zetas, past, directions=directions
        )
        coalesced = all(step.coalescence_gain > floor for step in steps)
        tried.append((r, filters, steps, gain_margin(plant, filters, sign), coalesced))
        if progress is not None:
            progress(len(tried) / len(DEFAULT_RATIO_STEPS))
        if tried[-1][3] >= min_gain_margin and coalesced:
            break
    else:
        r, filters, steps, margin, _ = max(tried, key=lambda t: (t[4], t[3]))
        note = (
            f"ratio {r:g}, the largest gain margin ({margin:.3g}) of the ratios from "
            f"{DEFAULT_RATIO:g} down to {DEFAULT_RATIO_STEPS[-1]:g}, none of which reaches "
            f"{min_gain_margin:g} with every filter meeting its mode"
        )
        return [r] * count, filters, steps, note
    note = None
    if len(tried) > 1:
        first = tried[0]
        why = (
            f"the gain margin is {first[3]:.3g}, below {min_gain_margin:g}"
            if first[4]
            else "a filter's branch never approaches its mode's (the closest approach is at "
            "zero gain)"
        )
        note = (
            f"ratio {r:g}, not the default {DEFAULT_RATIO:g}: at {DEFAULT_RATIO:g} {why}, so the "
            "rule stepped the ratio down to the first that reaches the margin with every filter "
            "meeting its mode"
        )
    return [r] * count, filters, steps, note
