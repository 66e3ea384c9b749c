"""The ``design`` stage: tune the PPF filters on one collocated pair (thesis chapters 3 and 6).

Three methods tune the filters of :mod:`ppftool.numerics.continuous_loop` on a
:class:`~ppftool.numerics.plant.Plant`: ``rule`` (:mod:`ppftool.design_rule`, the thesis's
top-down root-locus coalescence rule, or given gains; without ``ratio`` the ratio steps down from
the thesis's 1.45 until the gain margin is reached), ``placement``
(:mod:`ppftool.design_placement`, closed-form double pole pair from the single-mode
characteristic equation, corrected on the full loop) and ``optimize``
(:mod:`ppftool.design_optimize`, starting from the rule). This module owns the stage function
(:func:`design_filters`: the options' checks, the targets, the method's dispatch), its result
(:class:`PpfDesign`, with the certificate of :func:`ppftool.numerics.continuous_loop.certify` and
the root locus of each design step) and its refusal below ``min_gain_margin``, the ``/design``
group's record and the design figure's data.
"""

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ppftool.design_checks import (
    COMPENSATIONS,
    amplification_limit,
    check_design,
    check_given_gains,
    check_harm,
    check_negative_imaginary,
    mode_directions,
    remedy,
    resolve_compensation,
    spillover_record,
)
from ppftool.design_optimize import DEFAULT_FREQUENCY_TOLERANCE, OptimizeReport, optimized_design
from ppftool.design_placement import placement_filters
from ppftool.design_rule import (
    DEFAULT_RATIO,
    DEFAULT_RATIO_STEPS,
    DEFAULT_ZETA_F,
    DesignStep,
    check_past,
    rule_design,
    rule_with_ratio_search,
    top_down,
)
from ppftool.design_targets import TARGET_TOLERANCE, check_filter_shapes, per_target, select_targets
from ppftool.errors import ParameterError
from ppftool.numerics.continuous_loop import (
    Certificate,
    ClosedLoopPole,
    PpfFilter,
    certify,
    controller_state_space,
    reference_gain,
)
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.spillover import Spillover, continuous_spillover
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.numerics.system import System

__all__ = [
    "COMPENSATIONS",
    "DEFAULT_FREQUENCY_TOLERANCE",
    "DEFAULT_FS",
    "DEFAULT_MIN_GAIN_MARGIN",
    "DEFAULT_RATIO",
    "DEFAULT_RATIO_STEPS",
    "DEFAULT_ZETA_F",
    "DEFAULT_ZETA_TARGET",
    "METHODS",
    "OBJECTIVES",
    "ORDERS",
    "TARGET_TOLERANCE",
    "DesignStep",
    "OptimizeReport",
    "PpfDesign",
    "check_design",
    "design_filters",
    "design_record",
    "spillover_record",
    "filters_from_record",
    "select_targets",
]

METHODS = ("rule", "placement", "optimize")
#: ``optimize``'s objectives: the targeted peaks with the whole band's amplification held, or
#: the targeted peaks alone.
OBJECTIVES = ("band", "targeted")
ORDERS = ("top-down", "bottom-up")
#: Placement's closed-loop damping: 0.08 is ten times the thesis beam's mode 2 and leaves three
#: placed filters a gain margin of 1.76 (0.1 would leave 1.45, below the default minimum).
DEFAULT_ZETA_TARGET = 0.08
DEFAULT_FS = 2500.0
DEFAULT_MIN_GAIN_MARGIN = 1.5


# --------------------------------------------------------------------------------------------
# the result


@dataclass(frozen=True, eq=False)
class PpfDesign:
    """A PPF design and its certificate.

    Attributes
    ----------
    method : str
        ``rule``, ``placement`` or ``optimize``.
    sign : int
        Applied to the controller's output: ``u = sign * K y`` (the sign of the plant's DC gain).
    filters : tuple of PpfFilter
        In design order (top-down: highest target first).
    controller : System
        The filter bank, continuous
        (:func:`ppftool.numerics.continuous_loop.controller_state_space`): sensor in, the
        filters' sum out, the sign not applied.
    certificate : Certificate
    steps : tuple of DesignStep
        The root locus of each design step, in design order.
    objective : OptimizeReport or None
        For ``optimize``.
    notes : tuple of str
        What the user should know (the negative-imaginary check, the ratio search, fall-backs).
    ratios : tuple of float
        The filter-to-mode ratios the rule used, in design order (empty for placement).
    feedthrough_compensation : float
        ``Dc``, V/V: the controller subtracts ``Dc * u_held`` from every sensor sample; the
        design, its certificate and its report are of the compensated plant ``G - Dc``.
    compensation : str
        How ``Dc`` was chosen: ``none``, ``plant`` (the design plant's feedthrough) or ``value``.
    spillover : Spillover or None
        The whole-band report of the continuous loop
        (:func:`ppftool.numerics.spillover.continuous_spillover`).
    non_ni : bool
        The plant is not negative-imaginary and ``allow_non_ni`` designed each filter with its
        own mode's sign: certified by eigenvalues and gain margin only.

    Examples
    --------
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.02 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> d = design_filters(mode, [10.0], fs=1000.0)
    >>> len(d.filters), d.controller.n_states, d.stable
    (1, 2, True)
    >>> d.filter_rows()[0]["freq_hz"] == d.filters[0].freq_hz
    True
    """

    method: str
    sign: int
    filters: tuple
    controller: System
    certificate: Certificate
    steps: tuple
    objective: OptimizeReport | None = None
    notes: tuple = field(default=())
    ratios: tuple = field(default=())
    feedthrough_compensation: float = 0.0
    compensation: str = "none"
    spillover: Spillover | None = None
    non_ni: bool = False

    @property
    def stable(self) -> bool:
        """The continuous closed loop is stable."""
        return self.certificate.stable

    @property
    def gain_margin(self) -> float:
        """Factor every gain can be multiplied by before the continuous loop loses stability."""
        return self.certificate.gain_margin

    @property
    def dc_loop_gain(self) -> float:
        """``sign G(0) sum_i g_i``: below 1 for a stable loop on a negative-imaginary plant."""
        return self.certificate.dc_loop_gain

    @property
    def poles(self) -> tuple:
        """The closed-loop pole table (:class:`ppftool.numerics.continuous_loop.ClosedLoopPole`)."""
        return self.certificate.poles

    def filter_rows(self) -> list[dict]:
        """The filter table (``show --json``'s ``design.filters``)."""
        return [
            {
                "target_hz": f.target_hz,
                "freq_hz": f.freq_hz,
                "zeta": f.zeta,
                "gain": f.gain,
                "gain_fraction": fr,
            }
            for f, fr in zip(self.filters, self.certificate.gain_fractions)
        ]

    def pole_rows(self) -> list[dict]:
        """The closed-loop pole table (``show --json``'s ``design.closed_loop``)."""
        return [
            {
                "freq_hz": p.freq_hz,
                "zeta": p.zeta,
                "kind": p.kind,
                "open_loop_freq_hz": p.open_loop_freq_hz,
                "open_loop_zeta": p.open_loop_zeta,
            }
            for p in self.certificate.poles
        ]

    def structural_pole(self, target_hz: float) -> ClosedLoopPole:
        """The closed-loop structural pole descending from the open-loop mode nearest target_hz."""
        rows = [p for p in self.certificate.poles if p.kind == "structure"]
        return min(rows, key=lambda p: abs(p.open_loop_freq_hz - target_hz))


# --------------------------------------------------------------------------------------------
# the stage


def design_filters(
    plant,
    targets_hz,
    *,
    method: str = "rule",
    ratio=None,
    zeta_f=None,
    gains=None,
    past: float = 0.0,
    zeta_target=None,
    fs: float = DEFAULT_FS,
    prewarp: bool = False,
    frequency_tolerance: float = DEFAULT_FREQUENCY_TOLERANCE,
    min_gain_margin: float = DEFAULT_MIN_GAIN_MARGIN,
    allow_unstable: bool = False,
    order: str = "top-down",
    band_hz=None,
    feedthrough_compensation="none",
    allow_non_ni: bool = False,
    max_amplification_db: float | None = None,
    objective: str = "band",
    progress: Callable[[float], None] | None = None,
) -> PpfDesign:
    """Design PPF filters for the targeted modes and certify the loop (the ``design`` stage).

    Parameters
    ----------
    plant : Plant, System, control.StateSpace or (A, B, C, D)
        The collocated plant: a :class:`~ppftool.numerics.plant.Plant`, or a state space that
        :func:`~ppftool.numerics.plant.plant_from_state_space` makes one of (one input: the
        identified plant; two: ``[control, disturbance]``).
    targets_hz : sequence of float
        The identified pole nearest each value is targeted (``--target``).
    method : {"rule", "placement", "optimize"}
    ratio, zeta_f : float or sequence, optional
        Filter-to-mode frequency ratio and filter damping (one value or one per target) for the
        rule and the optimiser's start. ``zeta_f`` defaults to 0.15 (thesis ch. 6.1); without
        ``ratio`` (and ``gains``) the first of DEFAULT_RATIO_STEPS (1.45, the thesis's, down to
        1.10) whose design reaches ``min_gain_margin`` is used, and a note says so.
    gains : sequence of float, optional
        One per target: the rule uses them instead of the coalescence search.
    past : float
        The rule takes ``coalescence gain * (1 + past)`` (negative: short of coalescence).
    zeta_target : float or sequence, optional
        Placement's closed-loop damping, default 0.08.
    fs : float
        Sampling frequency (Hz) of the loop the optimiser minimises, and the Nyquist bound on the
        targets.
    prewarp : bool
        Prewarp each Tustin filter at its own frequency in the sampled loop.
    frequency_tolerance : float
        ``optimize``: the objective also covers the plant with every natural frequency scaled by
        ``1 -+ frequency_tolerance`` (0: the nominal plant only).
    min_gain_margin : float
        A design with less gain margin is refused (:class:`UnstableError`) unless allow_unstable.
    order : {"top-down", "bottom-up"}
        The rule's design order; the thesis's is top-down (bottom-up is for comparison).
    band_hz : (float or None, float or None), optional
        Band of the negative-imaginary check; default (or an end given as None) a tenth of the
        lowest mode to Nyquist. The command line ends it at the identified band's top for an
        identified plant: above the data, the fitted model's phase is an extrapolation.
    feedthrough_compensation : {"none", "plant"} or float
        ``Dc`` the controller subtracts (times the held control) from every sensor sample:
        ``"none"`` (the thesis's loop), ``"plant"`` the design plant's control feedthrough
        (``/identify``'s D), or a value in V/V. Subtracting a constant leaves the plant
        negative-imaginary; the design and its certificate are of ``G - Dc`` (docs/CLI.md says
        what it buys: more for the controller's input than for the sensor reading).
    allow_non_ni : bool
        Design on a plant that is not negative-imaginary (rule only): each filter takes the sign
        of its own mode's residue, and the loop is certified by eigenvalues and gain margin.
    max_amplification_db : float, optional
        Refuse a design whose sensitivity ``|1 / (1 - sign G K)|`` exceeds this anywhere in
        ``0 .. min(fs/2, 1.2 x highest mode)``.
    objective : {"band", "targeted"}
        ``optimize``: ``band`` holds the amplification over the whole band at or below the rule
        design's while minimising the targeted peaks; ``targeted`` minimises them alone.
    progress : callable, optional
        Called with the fraction done (0 to 1, non-decreasing; an estimate for ``optimize``,
        whose iteration count is not known beforehand) after each ratio the rule's search tries,
        at every evaluation of the optimiser's constraints, and with 1.0 at the end. None: silent.

    Returns
    -------
    PpfDesign

    Raises
    ------
    ParameterError
        A bad option (named as the parameter, e.g. ``"zeta_f"``).
    UnstableError
        The design is unstable or short of ``min_gain_margin`` (unless ``allow_unstable``).
    HarmfulDesignError
        A targeted mode ends less damped or a sine at it is not reduced, the amplification
        exceeds ``max_amplification_db``, or the plant is not negative-imaginary (without
        ``allow_non_ni``); unless ``allow_unstable``.
    DataError
        The plant has no oscillatory pole or no usable static gain.

    Examples
    --------
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.02 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> result = design_filters(mode, [10.0], fs=1000.0)
    >>> result.method, result.sign, result.ratios, round(result.filters[0].freq_hz, 6)
    ('rule', 1, (1.15,), 11.5)
    >>> result.stable and result.gain_margin >= 1.5
    True

    On one lone mode the rule's branches meet only with the filter close above it (the search
    stepped the ratio down from 1.45); the whole-band report gives what a sine at it loses, dB:

    >>> round(result.spillover.modes[0].change_at_mode_db, 1)
    -4.9
    """
    if method not in METHODS:
        raise ParameterError("method", f"must be one of {', '.join(METHODS)} (got {method!r})")
    if order not in ORDERS:
        raise ParameterError("order", f"must be one of {', '.join(ORDERS)} (got {order!r})")
    if objective not in OBJECTIVES:
        raise ParameterError(
            "objective", f"must be one of {', '.join(OBJECTIVES)} (got {objective!r})"
        )
    if not (np.isfinite(fs) and fs > 0):
        raise ParameterError("fs", f"must be a positive sampling frequency in Hz (got {fs:g})")
    if not (np.isfinite(min_gain_margin) and min_gain_margin > 0):
        raise ParameterError("min_gain_margin", f"must be positive (got {min_gain_margin:g})")
    if not (np.isfinite(frequency_tolerance) and 0 <= frequency_tolerance < 0.2):
        raise ParameterError(
            "frequency_tolerance",
            f"must be a fraction in [0, 0.2) (got {frequency_tolerance:g})",
        )
    check_past(past)
    targets_hz = [float(t) for t in np.atleast_1d(targets_hz)]
    if not targets_hz:
        raise ParameterError("targets_hz", "give at least one target frequency")
    max_amplification_db = amplification_limit(max_amplification_db)
    plant = plant_from_state_space(plant, parameter="plant")
    dc, compensation = resolve_compensation(plant, feedthrough_compensation)
    uncompensated, plant = plant, plant.compensated(dc)
    if allow_non_ni and method != "rule":
        raise ParameterError(
            "allow_non_ni",
            f"designs with the rule only, each filter with its mode's sign (got method {method})",
        )
    count = len(targets_hz)
    ratios = per_target(ratio, count, "ratio", DEFAULT_RATIO)
    # without a ratio (and gains, which fix the thesis's table as given) the ratio is searched
    search_ratio = ratio is None and gains is None and method != "placement"
    zetas = per_target(zeta_f, count, "zeta_f", DEFAULT_ZETA_F)
    check_filter_shapes(ratios, zetas)
    zeta_targets = per_target(zeta_target, count, "zeta_target", DEFAULT_ZETA_TARGET)
    if any(z >= 1 for z in zeta_targets):
        raise ParameterError("zeta_target", f"must lie in (0, 1) (got {max(zeta_targets):g})")
    if gains is not None:
        if method != "rule":
            raise ParameterError(
                "gains", f"set the rule's gains; they cannot be used with method {method}"
            )
        gains = [float(g) for g in np.atleast_1d(gains)]
        if len(gains) != count:
            raise ParameterError(
                "gains", f"give one gain per target ({count} targets), got {len(gains)}"
            )
        per_target(gains, count, "gains")
    poles = select_targets(plant, targets_hz, fs)
    reference_gain(plant)  # a DataError when the plant has no usable static gain
    sign = 1 if plant.control_dc_gain() > 0 else -1
    lowest = float(pole_frequency_damping(plant.modes())[0].min())
    lo, hi = (None, None) if band_hz is None else band_hz
    band = (lowest / 10 if lo is None else float(lo), fs / 2 if hi is None else float(hi))
    ni = check_negative_imaginary(plant, sign, band, allow_non_ni or allow_unstable)
    non_ni = not ni.negative_imaginary
    notes = []
    if non_ni:
        if compensation == "plant":
            # compensation keeps a negative-imaginary plant so; off one, the fitted D of a
            # non-collocated pair lumps out-of-band modes of both signs and is no feedthrough
            # to cancel (on the steel beam it left both targets undamped)
            dc, compensation, plant = 0.0, "none", uncompensated
            notes.append(
                "feedthrough compensation not applied: the plant is not negative-imaginary, and "
                "the feedthrough fitted to a non-collocated pair is not one to cancel (give a "
                "value to apply one)"
            )
        # a fitted D can outweigh the modes in G(0): with allow_non_ni the loop's sign is that
        # of the modes' summed static gain (and each filter's its own mode's)
        reference = plant.modal_dc_gain() if allow_non_ni else plant.control_dc_gain()
        if reference != 0:
            sign = 1 if reference > 0 else -1

    freq, _ = pole_frequency_damping(poles)
    seq = (
        np.argsort(-freq, kind="stable") if order == "top-down" else np.argsort(freq, kind="stable")
    )
    poles = poles[seq]

    def in_design_order(values):
        return None if values is None else [values[k] for k in seq]

    ratios, zetas = in_design_order(ratios), in_design_order(zetas)
    zeta_targets, gains = in_design_order(zeta_targets), in_design_order(gains)
    directions = mode_directions(plant, sign, poles) if non_ni and allow_non_ni else None
    report = None

    tick = progress or (lambda fraction: None)

    def rule_tick(fraction):  # after each ratio (the rule is a quarter of the optimiser's time)
        tick((0.25 if method == "optimize" else 0.9) * fraction)

    if method == "placement":
        filters, placed = placement_filters(plant, sign, poles, zeta_targets)
        notes += placed
        _, steps = top_down(
            plant, sign, [f.with_gain(0.0) for f in filters], poles, 0.0, [f.gain for f in filters]
        )
    elif search_ratio:
        # a margin below 1 would accept unstable loops: the search asks at least for stability
        ratios, filters, steps, note = rule_with_ratio_search(
            plant, sign, poles, zetas, past, max(min_gain_margin, 1.0), directions, rule_tick
        )
        notes += [note] if note else []
    else:
        filters, steps = rule_design(plant, sign, poles, ratios, zetas, past, gains, directions)
        if gains is not None:
            check_given_gains(steps, allow_unstable)
            notes.append("gains given: the coalescence search was skipped")
    if method == "optimize":
        filters, steps, report, extra = optimized_design(
            plant,
            sign,
            filters,
            steps,
            poles,
            fs,
            prewarp,
            frequency_tolerance,
            objective=objective,
            compensation=dc,
            progress=lambda f: tick(0.25 + 0.7 * f),
        )
        notes += extra

    certificate = certify(plant, filters, sign, band)
    if non_ni:
        notes.append(certificate.negative_imaginary.describe())
    mirrored = [f for f in filters if f.freq_hz < f.target_hz]
    if directions is not None and mirrored:
        notes.append(
            "allow_non_ni: the filters on "
            + ", ".join(f"{f.target_hz:.4g} Hz" for f in mirrored)
            + " sit below their modes (ratio "
            + ", ".join(f"{f.freq_hz / f.target_hz:.3g}" for f in mirrored)
            + "), where their branches meet the modes'"
        )
    if directions is not None and np.any(directions < 0):
        flipped = [f"{f.target_hz:.4g}" for f, d in zip(filters, directions) if d < 0]
        notes.append(
            f"allow_non_ni: the filters on {', '.join(flipped)} Hz feed back with the other "
            "sign (their modes' residues have it); certified by eigenvalues and gain margin only"
        )
    result = PpfDesign(
        method,
        sign,
        tuple(filters),
        controller_state_space(filters),
        certificate,
        tuple(steps),
        report,
        tuple(notes),
        ()
        if method == "placement"
        else tuple(
            1 / r if directions is not None and f.freq_hz < f.target_hz else r
            for r, f in zip(ratios, filters)
        ),
        dc,
        compensation,
        continuous_spillover(plant, filters, sign, certificate.poles, fs, dc),
        non_ni,
    )
    if not allow_unstable:
        check_design(result, min_gain_margin, remedy(method, gains is not None, search_ratio))
        check_harm(result.spillover, f"the {method} design", max_amplification_db)
    tick(1.0)
    return result


# --------------------------------------------------------------------------------------------
# the stage group and the figure


def design_record(result: PpfDesign, plant_source: str) -> dict:
    """The ``/design`` group's content (see docs/FORMAT.md).

    ``plant_source`` is ``"identified"`` or ``"model"``: which plant the design was made on.
    """
    c = result.certificate
    rows = result.filter_rows()
    poles = result.pole_rows()
    record = {
        "method": result.method,
        "plant": plant_source,
        "sign": int(result.sign),
        "dc_loop_gain": float(c.dc_loop_gain),
        "gain_margin": float(c.gain_margin),
        "stable": bool(c.stable),
        "negative_imaginary": bool(c.negative_imaginary.negative_imaginary),
        "negative_imaginary_note": c.negative_imaginary.describe(),
        "notes": "\n".join(result.notes),
        "feedthrough_compensation": float(result.feedthrough_compensation),
        "feedthrough_compensation_mode": result.compensation,
        "certified_by": "eigenvalues" if result.non_ni else "negative-imaginary",
        "filters": {key: np.array([r[key] for r in rows], dtype=float) for key in rows[0]},
        "controller": {
            "A": result.controller.A,
            "B": result.controller.B,
            "C": result.controller.C,
            "D": result.controller.D,
        },
        "closed_loop": {
            "freq_hz": np.array([p["freq_hz"] for p in poles]),
            "zeta": np.array([p["zeta"] for p in poles]),
            "kind": np.array([p["kind"] for p in poles], dtype=str),
            "open_loop_freq_hz": np.array([p["open_loop_freq_hz"] for p in poles]),
            "open_loop_zeta": np.array([p["open_loop_zeta"] for p in poles]),
        },
        "eigenvalues": np.asarray(c.eigenvalues),
        "steps": {f"step{i}": _step_record(step) for i, step in enumerate(result.steps)},
    }
    if result.spillover is not None:
        record.update(spillover_record(result.spillover))
    if result.objective is not None:
        o = result.objective
        record["objective"] = {
            "fs": o.fs,
            "frequency_tolerance": o.frequency_tolerance,
            "objective_db": o.objective_db,
            "rule_objective_db": o.rule_objective_db,
            "open_loop_objective_db": o.open_loop_objective_db,
            "target_peaks_db": np.array(o.target_peaks_db),
            "rule_target_peaks_db": np.array(o.rule_target_peaks_db),
            "open_loop_target_peaks_db": np.array(o.open_loop_target_peaks_db),
            "untargeted_hz": np.array(o.untargeted_hz),
            "max_untargeted_rise_db": o.max_untargeted_rise_db,
            "max_untargeted_excess_db": o.max_untargeted_excess_db,
            "objective_kind": o.objective_kind,
            "max_amplification_db": o.max_amplification_db,
            "max_amplification_hz": o.max_amplification_hz,
            "rule_max_amplification_db": o.rule_max_amplification_db,
            "sampled_gain_margin": o.sampled_gain_margin,
            "improved": bool(o.improved),
            "message": o.message,
        }
    return record


def _step_record(step: DesignStep) -> dict:
    """One design step as its ``steps/stepN`` group."""
    f = step.filter
    return {
        "target_hz": f.target_hz,
        "freq_hz": f.freq_hz,
        "zeta": f.zeta,
        "gains": step.locus.gains,
        "poles": step.locus.poles,
        "kinds": np.array(step.kinds, dtype=str),
        "open_loop_freq_hz": np.asarray(step.open_loop_freq_hz, dtype=float),
        "structure_branch": int(step.structure_branch),
        "filter_branch": int(step.filter_branch),
        "coalescence_gain": float(step.coalescence_gain),
        "chosen_gain": float(step.chosen_gain),
        "stable_gain": float(step.stable_gain),
        "chosen_poles": np.asarray(step.chosen_poles),
    }


def filters_from_record(record: dict) -> tuple:
    """The :class:`PpfFilter` bank stored in a ``/design`` group, in design order."""
    t = record["filters"]
    return tuple(
        PpfFilter(float(a), float(b), float(c), float(d))
        for a, b, c, d in zip(t["target_hz"], t["freq_hz"], t["zeta"], t["gain"])
    )
