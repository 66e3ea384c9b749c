"""The ``design`` stage: tune the PPF filters on one collocated pair (thesis chapters 3 and 6).

Three methods tune the filters of :mod:`ppftool.ppfloop`: ``rule`` (the thesis's top-down
root-locus coalescence rule, or given gains; without ``--ratio`` the ratio steps down from the
thesis's 1.45 until the gain margin is reached), ``placement`` (closed-form double pole pair from
the single-mode characteristic equation, corrected on the full loop) and ``optimize``
(:mod:`ppftool.optimize`, starting from the rule). Every design carries the certificate of
:func:`ppftool.ppfloop.certify` and the root locus of each design step, and is refused below
``--min-gain-margin``. Also the ``/design`` group's record and the design figure's data.
"""

from dataclasses import dataclass, field

import numpy as np

from ppftool.errors import DataError, ParameterError, UnstableError
from ppftool.placement import placement_filters
from ppftool.ppfloop import (
    Certificate,
    ClosedLoopPole,
    Controller,
    Plant,
    PpfFilter,
    certify,
    continuous_loop,
    controller_state_space,
    filter_gains,
    gain_margin,
    label_closed_loop,
    reference_gain,
)
from ppftool.rootlocus import RootLocus, closest_approach, root_locus, stability_limit
from ppftool.statespace import frequency_response, pole_frequency_damping

METHODS = ("rule", "placement", "optimize")
ORDERS = ("top-down", "bottom-up")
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
#: Placement's closed-loop damping: 0.08 is ten times the thesis beam's mode 2 and leaves three
#: placed filters a gain margin of 1.76 (0.1 would leave 1.45, below the default minimum).
DEFAULT_ZETA_TARGET = 0.08
DEFAULT_FS = 2500.0
DEFAULT_MIN_GAIN_MARGIN = 1.5
#: A --target must lie within this relative distance of an identified pole.
TARGET_TOLERANCE = 0.05
#: The optimiser's constraints: gain margin and the rise allowed on untargeted in-band modes.
OPTIMIZE_GAIN_MARGIN = 2.0
OPTIMIZE_MAX_RISE_DB = 1.0
#: The optimiser's objective covers the plant with its frequencies 3 % low and high too: tuned
#: for the nominal plant alone it puts filters onto their modes with little damping, and a 3 %
#: shift of the thesis beam then costs its 133 Hz filter about 3 dB (docs/CLI.md).
DEFAULT_FREQUENCY_TOLERANCE = 0.03

_LOCUS_POINTS = 121


# --------------------------------------------------------------------------------------------
# the result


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


@dataclass(frozen=True)
class OptimizeReport:
    """What ``--method optimize`` achieved, on the sampled loop at ``fs`` (causal, ZOH, Tustin).

    Peaks are ``20 log10 |T|`` of the disturbance -> sensor response (sensor volts per
    disturbance volt), the largest over each targeted mode's band or untargeted mode's window.
    Targeted peaks are the worst over the plant and its frequency-scaled copies (``1 -+
    frequency_tolerance``); untargeted peaks are the nominal plant's.

    Attributes
    ----------
    objective_db, rule_objective_db, open_loop_objective_db : float
        The largest targeted peak of the returned design, of the rule design, of the open loop.
    target_peaks_db, rule_target_peaks_db, open_loop_target_peaks_db : tuple of float
        Per target, in design order.
    untargeted_hz : tuple of float
        The untargeted in-band (below Nyquist) modes; ``*_untargeted_peaks_db`` their peaks.
    max_untargeted_rise_db : float
        Largest rise of an untargeted peak over open loop (returned design).
    max_untargeted_excess_db : float
        Largest rise over the constraint's reference, max(open loop, rule): at most 1 dB.
    gain_margin, sampled_gain_margin : float
        Of the returned design, continuous and sampled: at least 2 when ``improved``.
    improved : bool
        False when the rule design was returned (nothing feasible beat it).
    iterations : int
    message : str
        SLSQP's.
    frequency_tolerance : float
        The relative frequency shift the objective covers (0: the nominal plant only).
    """

    fs: float
    objective_db: float
    rule_objective_db: float
    open_loop_objective_db: float
    target_peaks_db: tuple
    rule_target_peaks_db: tuple
    open_loop_target_peaks_db: tuple
    untargeted_hz: tuple
    untargeted_peaks_db: tuple
    rule_untargeted_peaks_db: tuple
    open_loop_untargeted_peaks_db: tuple
    max_untargeted_rise_db: float
    max_untargeted_excess_db: float
    gain_margin: float
    sampled_gain_margin: float
    improved: bool
    iterations: int
    message: str
    frequency_tolerance: float = 0.0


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
    controller : Controller
    certificate : Certificate
    steps : tuple of DesignStep
        The root locus of each design step, in design order.
    objective : OptimizeReport or None
        For ``optimize``.
    notes : tuple of str
        What the user should know (the negative-imaginary check, the ratio search, fall-backs).
    ratios : tuple of float
        The filter-to-mode ratios the rule used, in design order (empty for placement).
    """

    method: str
    sign: int
    filters: tuple
    controller: Controller
    certificate: Certificate
    steps: tuple
    objective: OptimizeReport | None = None
    notes: tuple = field(default=())
    ratios: tuple = field(default=())

    @property
    def stable(self) -> bool:
        return self.certificate.stable

    @property
    def gain_margin(self) -> float:
        return self.certificate.gain_margin

    @property
    def dc_loop_gain(self) -> float:
        return self.certificate.dc_loop_gain

    @property
    def poles(self) -> tuple:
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


def check_design(
    result: PpfDesign, min_gain_margin: float = DEFAULT_MIN_GAIN_MARGIN, remedy: str = ""
) -> None:
    """Raise a one-line :class:`UnstableError` for an unstable design or one short of margin.

    ``remedy`` is what the message suggests first (it depends on the method and the options).
    """
    c = result.certificate
    remedy = f"{remedy}, or pass --allow-unstable" if remedy else "pass --allow-unstable"
    if not c.stable:
        worst = c.eigenvalues[np.argmax(c.eigenvalues.real)]
        raise UnstableError(
            f"the {result.method} design is unstable (pole at {worst.real:.4g}{worst.imag:+.4g}j "
            f"rad/s, gain margin {c.gain_margin:.3g}, dc_loop_gain {c.dc_loop_gain:.3g}); " + remedy
        )
    if c.gain_margin < min_gain_margin:
        raise UnstableError(
            f"the {result.method} design's gain margin {c.gain_margin:.3g} is below "
            f"--min-gain-margin {min_gain_margin:g} (dc_loop_gain {c.dc_loop_gain:.3g}); " + remedy
        )


def _remedy(method: str, gains_given: bool, ratio_searched: bool) -> str:
    """What a refusal suggests: the knob that spends less of the DC loop-gain budget."""
    if gains_given:
        return "lower the gains"
    if method == "placement":
        return "ask for less damping (--zeta-target)"
    if ratio_searched:
        return (
            f"no ratio from {DEFAULT_RATIO_STEPS[0]:g} down to {DEFAULT_RATIO_STEPS[-1]:g} "
            "reaches the margin: target fewer modes or stop short of coalescence (e.g. --past -0.2)"
        )
    return (
        "lower --ratio or --past (filters nearer their modes spend less of the DC budget), or "
        "leave --ratio out: the rule then steps it down until the margin is reached"
    )


# --------------------------------------------------------------------------------------------
# the rule: one filter at a time on the root locus of the loop so far


def _locus_step(
    plant: Plant,
    sign: float,
    closed,
    shape: PpfFilter,
    target_pole: complex,
    past: float,
    chosen_gain: float | None,
) -> DesignStep:
    filters = list(closed) + [shape]
    loop = continuous_loop(plant, filters, sign)
    g_closed = np.append(filter_gains(closed), 0.0)
    A_base = loop.matrix(g_closed)
    unit = np.zeros(len(filters))
    unit[-1] = 1.0
    E = loop.derivative(unit)
    g_ref = reference_gain(plant)
    stable_gain = g_ref * stability_limit(lambda a: A_base + a * g_ref * E)
    g_hi = stable_gain if np.isfinite(stable_gain) and stable_gain > 0 else 2 * g_ref
    if chosen_gain is not None:
        g_hi = max(g_hi, 1.1 * chosen_gain)

    # labels of this step's open loop: the loop so far, followed from the plant, and the filter
    so_far = label_closed_loop(plant, closed, sign)
    fpoles = np.roots([1.0, 2 * shape.zeta * shape.omega, shape.omega**2]).astype(complex)
    start = np.concatenate([so_far.poles, fpoles])
    kinds = tuple(so_far.kinds) + ("filter", "filter")
    origin = np.concatenate([so_far.start, fpoles])
    locus = root_locus(A_base, E, np.linspace(0.0, g_hi, _LOCUS_POINTS), start=start)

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
    )
    gain = coalescence * (1.0 + past) if chosen_gain is None else float(chosen_gain)
    below = int(np.searchsorted(locus.gains, gain, side="right")) - 1
    tail = root_locus(A_base, E, [locus.gains[below], gain], start=locus.poles[below])
    locus = locus.merged(tail)
    f0, _ = pole_frequency_damping(origin)
    return DesignStep(
        shape.with_gain(gain),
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


def _rule(plant, sign, target_poles, ratios, zetas, past, gains=None):
    """The rule's filters and steps: each filter at its ratio times its mode, then top_down."""
    freq, _ = pole_frequency_damping(target_poles)
    shapes = [PpfFilter(float(f), float(r * f), z, 0.0) for f, r, z in zip(freq, ratios, zetas)]
    return top_down(plant, sign, shapes, target_poles, past, gains)


def _rule_at_default_ratio(plant, sign, target_poles, zetas, past, min_gain_margin):
    """The rule at the first of DEFAULT_RATIO_STEPS whose design reaches ``min_gain_margin``.

    Returns the ratios, the filters, the steps and a note saying which ratio was used and why
    (None at DEFAULT_RATIO); when no step reaches the margin, the step with the largest margin
    (which check_design then refuses unless unstable designs are allowed).
    """
    count = len(target_poles)
    tried = []  # (ratio, filters, steps, gain margin)
    for r in DEFAULT_RATIO_STEPS:
        filters, steps = _rule(plant, sign, target_poles, [r] * count, zetas, past)
        tried.append((r, filters, steps, gain_margin(plant, filters, sign)))
        if tried[-1][3] >= min_gain_margin:
            break
    else:
        r, filters, steps, margin = max(tried, key=lambda t: t[3])
        note = (
            f"ratio {r:g}, the largest gain margin ({margin:.3g}) of the ratios from "
            f"{DEFAULT_RATIO:g} down to {DEFAULT_RATIO_STEPS[-1]:g}, none of which reaches "
            f"{min_gain_margin:g}"
        )
        return [r] * count, filters, steps, note
    note = None
    if len(tried) > 1:
        note = (
            f"ratio {r:g}, not the default {DEFAULT_RATIO:g}: at {DEFAULT_RATIO:g} the gain "
            f"margin is {tried[0][3]:.3g}, below {min_gain_margin:g}, so the rule stepped the "
            "ratio down to the first that reaches it"
        )
    return [r] * count, filters, steps, note


def top_down(plant, sign, shapes, target_poles, past, gains=None):
    """Design the filters in the given order, each on the loop closed with the ones before it."""
    closed, steps = [], []
    for k, (shape, pole) in enumerate(zip(shapes, target_poles)):
        step = _locus_step(
            plant, sign, closed, shape, pole, past, None if gains is None else gains[k]
        )
        closed.append(step.filter)
        steps.append(step)
    return closed, steps


# --------------------------------------------------------------------------------------------
# the stage


def _per_target(values, count: int, option: str, default=None, positive=True):
    if values is None:
        if default is None:
            return None
        values = [default]
    values = [float(v) for v in np.atleast_1d(values)]
    if len(values) == 1:
        values = values * count
    if len(values) != count:
        raise ParameterError(
            option, f"give one value or one per --target ({count}), got {len(values)}"
        )
    for v in values:
        if positive and not (np.isfinite(v) and v > 0):
            raise ParameterError(option, f"must be positive (got {v:g})")
    return values


def select_targets(plant: Plant, targets_hz, fs: float) -> np.ndarray:
    """The identified (open-loop) pole nearest each requested frequency.

    Raises
    ------
    ParameterError
        ``--target`` not positive, above the Nyquist frequency of ``fs``, more than 5 % from every
        identified pole (the message lists them), or two targets on one pole.
    """
    modes = plant.modes()
    if modes.size == 0:
        raise DataError("the plant has no oscillatory pole to target")
    freq, _ = pole_frequency_damping(modes)
    chosen = []
    for t in targets_hz:
        if not (np.isfinite(t) and t > 0):
            raise ParameterError("--target", f"must be a positive frequency in Hz (got {t:g})")
        if t > fs / 2:
            raise ParameterError(
                "--target", f"{t:g} Hz is above the Nyquist frequency {fs / 2:g} Hz of --fs {fs:g}"
            )
        k = int(np.argmin(np.abs(freq - t)))
        if abs(freq[k] - t) > TARGET_TOLERANCE * t:
            listed = ", ".join(f"{f:.1f}" for f in freq)
            raise ParameterError(
                "--target",
                f"{t:g} Hz is more than {TARGET_TOLERANCE:.0%} from every "
                f"identified pole ({listed} Hz)",
            )
        if k in chosen:
            raise ParameterError("--target", f"two targets select the pole at {freq[k]:.2f} Hz")
        chosen.append(k)
    return modes[chosen]


def design(
    plant: Plant,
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
) -> PpfDesign:
    """Design PPF filters for the targeted modes and certify the loop (the ``design`` stage).

    Parameters
    ----------
    plant : Plant
        From :func:`ppftool.ppfloop.plant_from_state_space`.
    targets_hz : sequence of float
        ``--target``: the identified pole nearest each value is targeted.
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
    band_hz : (float, float), optional
        Band of the negative-imaginary check; default a tenth of the lowest mode to Nyquist.

    Returns
    -------
    PpfDesign
    """
    if method not in METHODS:
        raise ParameterError("--method", f"must be one of {', '.join(METHODS)} (got {method!r})")
    if order not in ORDERS:
        raise ValueError(f"{order=} must be one of {ORDERS}")
    if not (np.isfinite(fs) and fs > 0):
        raise ParameterError("--fs", f"must be a positive sampling frequency in Hz (got {fs:g})")
    if not (np.isfinite(min_gain_margin) and min_gain_margin > 0):
        raise ParameterError("--min-gain-margin", f"must be positive (got {min_gain_margin:g})")
    if not (np.isfinite(frequency_tolerance) and 0 <= frequency_tolerance < 0.2):
        raise ParameterError(
            "--frequency-tolerance",
            f"must be a fraction in [0, 0.2) (got {frequency_tolerance:g})",
        )
    if not (np.isfinite(past) and past > -1):
        raise ParameterError("--past", f"must be a fraction above -1 (got {past:g})")
    targets_hz = [float(t) for t in np.atleast_1d(targets_hz)]
    if not targets_hz:
        raise ParameterError("--target", "give at least one target frequency")
    count = len(targets_hz)
    ratios = _per_target(ratio, count, "--ratio", DEFAULT_RATIO)
    # without --ratio (and --gain, which fixes the thesis's table as given) the ratio is searched
    search_ratio = ratio is None and gains is None and method != "placement"
    zetas = _per_target(zeta_f, count, "--zeta-f", DEFAULT_ZETA_F)
    zeta_targets = _per_target(zeta_target, count, "--zeta-target", DEFAULT_ZETA_TARGET)
    if any(z >= 1 for z in zeta_targets):
        raise ParameterError("--zeta-target", f"must lie in (0, 1) (got {max(zeta_targets):g})")
    if gains is not None:
        if method != "rule":
            raise ParameterError(
                "--gain", f"sets the rule's gains; it cannot be used with --method {method}"
            )
        gains = [float(g) for g in np.atleast_1d(gains)]
        if len(gains) != count:
            raise ParameterError(
                "--gain", f"give one gain per --target ({count}), got {len(gains)}"
            )
        _per_target(gains, count, "--gain")
    poles = select_targets(plant, targets_hz, fs)
    reference_gain(plant)  # a DataError when the plant has no usable static gain
    sign = 1 if plant.dc_gain() > 0 else -1
    lowest = float(pole_frequency_damping(plant.modes())[0].min())
    band = (lowest / 10, fs / 2) if band_hz is None else tuple(band_hz)

    freq, _ = pole_frequency_damping(poles)
    seq = (
        np.argsort(-freq, kind="stable") if order == "top-down" else np.argsort(freq, kind="stable")
    )
    poles = poles[seq]

    def in_design_order(values):
        return None if values is None else [values[k] for k in seq]

    ratios, zetas = in_design_order(ratios), in_design_order(zetas)
    zeta_targets, gains = in_design_order(zeta_targets), in_design_order(gains)
    notes = []
    objective = None

    if method == "placement":
        filters, notes = placement_filters(plant, sign, poles, zeta_targets)
        _, steps = top_down(
            plant, sign, [f.with_gain(0.0) for f in filters], poles, 0.0, [f.gain for f in filters]
        )
    elif search_ratio:
        # a margin below 1 would accept unstable loops: the search asks at least for stability
        ratios, filters, steps, note = _rule_at_default_ratio(
            plant, sign, poles, zetas, past, max(min_gain_margin, 1.0)
        )
        notes += [note] if note else []
    else:
        filters, steps = _rule(plant, sign, poles, ratios, zetas, past, gains)
        if gains is not None:
            notes.append("gains given: the coalescence search was skipped")
    if method == "optimize":
        from ppftool.optimize import optimized_design  # it builds on this module

        filters, steps, objective, extra = optimized_design(
            plant, sign, filters, steps, poles, fs, prewarp, frequency_tolerance
        )
        notes += extra

    certificate = certify(plant, filters, sign, band)
    if not certificate.negative_imaginary.negative_imaginary:
        notes.append(certificate.negative_imaginary.describe())
    result = PpfDesign(
        method,
        sign,
        tuple(filters),
        controller_state_space(filters),
        certificate,
        tuple(steps),
        objective,
        tuple(notes),
        () if method == "placement" else tuple(ratios),
    )
    if not allow_unstable:
        check_design(result, min_gain_margin, _remedy(method, gains is not None, search_ratio))
    return result


# --------------------------------------------------------------------------------------------
# the stage group and the figure


def design_record(result: PpfDesign, plant_source: str) -> dict:
    """The ``/design`` group's content (see docs/FORMAT.md)."""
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
            "sampled_gain_margin": o.sampled_gain_margin,
            "improved": bool(o.improved),
            "message": o.message,
        }
    return record


def _step_record(step: DesignStep) -> dict:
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


@dataclass(frozen=True)
class DesignFigureData:
    """What the design figure draws: each step's locus and open vs closed-loop FRFs."""

    steps: tuple  # of dicts as in _step_record
    freq_hz: np.ndarray
    open_loop: np.ndarray  # disturbance -> sensor
    closed_loop: np.ndarray
    disturbance: str  # what the disturbance is, for the axis label


def design_figure_data(plant: Plant, record: dict, points: int = 3000) -> DesignFigureData:
    """Disturbance -> sensor with the loop open and closed, y = G_d d / (1 - sign G_u K)."""
    filters = filters_from_record(record)
    f_hi = 1.3 * max(f.freq_hz for f in filters)
    modes_hz, _ = pole_frequency_damping(plant.modes())
    f_hi = max(f_hi, 1.1 * float(modes_hz[min(len(modes_hz), 6) - 1]))
    grid = np.geomspace(0.5 * float(modes_hz[0]), f_hi, points)
    s = 2j * np.pi * grid
    both = frequency_response(
        plant.A, np.hstack([plant.B, plant.B_disturbance]), plant.C,
        np.hstack([plant.D, plant.D_disturbance]), grid,
    )[:, 0, :]  # fmt: skip
    K = sum(f.response(s) for f in filters)
    closed = both[:, 1] / (1 - record["sign"] * both[:, 0] * K)
    steps = tuple(record["steps"][k] for k in sorted(record["steps"], key=lambda k: int(k[4:])))
    disturbance = (
        "disturbance" if plant.separate_disturbance else "disturbance (control path's modal part)"
    )
    return DesignFigureData(steps, grid, both[:, 1], closed, disturbance)
