"""The ``design`` stage: PPF tuning filters on one collocated sensor/actuator pair, and their proof.

Owns the continuous PPF loop and its design (thesis chapter 3, chapter 6): filters
``K_i(s) = g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2)`` in parallel on the one sensor, their sum
driving the one actuator, fed back positively in the PPF sense (``u = sign * sum K_i y`` with
``sign`` the sign of the plant's DC gain, so the loop gain is positive at DC). Three methods tune
them: ``rule`` (the thesis's top-down root-locus coalescence rule, or given gains), ``placement``
(closed-form double pole pair from the single-mode characteristic equation, corrected on the
full loop) and ``optimize`` (every filter's frequency, damping and gain against the largest peak of
the *sampled* disturbance -> sensor response, starting from the rule). Every design is certified:
the DC loop gain of negative-imaginary theory (Lanzon & Petersen 2008) and a check that the plant
is negative-imaginary over the band, the continuous closed-loop eigenvalues, the gain margin by
bisection on eigenvalues, each filter's fraction of its largest stable gain, and the closed-loop
pole table with the open-loop pole each closed-loop pole came from (followed along the loci).
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.optimize import fsolve

from ppftool import sampled
from ppftool.errors import DataError, ParameterError, UnstableError
from ppftool.rootlocus import RootLocus, closest_approach, root_locus, stability_limit
from ppftool.statespace import (
    as_matrices,
    check_state_space,
    frequency_response,
    pole_frequency_damping,
)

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

_LOCUS_POINTS = 121
_HOMOTOPY_POINTS = 41


# --------------------------------------------------------------------------------------------
# the plant and the filters


@dataclass(frozen=True, eq=False)
class Plant:
    """The SISO control -> sensor plant, plus the disturbance input the optimiser's objective uses.

    Attributes
    ----------
    A, B, C, D : ndarray
        Continuous state space, ``B`` and ``D`` one column (the control input).
    B_disturbance, D_disturbance : ndarray
        The disturbance input's column. A plant with no other input (``/identify``'s) takes the
        control input's ``B`` and no feedthrough: the disturbance excites the modes as the
        actuator does, without the actuator's direct (quasi-static) strain at the sensor.
    separate_disturbance : bool
        False when the disturbance is the control input's, without feedthrough.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    B_disturbance: np.ndarray
    D_disturbance: np.ndarray
    separate_disturbance: bool

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def dc_gain(self) -> float:
        """Control -> sensor gain at s = 0, ``D - C A^-1 B`` (NaN with a pole at s = 0)."""
        try:
            return float(self.D[0, 0] - (self.C @ np.linalg.solve(self.A, self.B))[0, 0])
        except np.linalg.LinAlgError:
            return np.nan

    def response(self, freq_hz) -> np.ndarray:
        """Control -> sensor frequency response, shape (F,)."""
        return frequency_response(self.A, self.B, self.C, self.D, freq_hz)[:, 0, 0]

    def poles(self) -> np.ndarray:
        """Open-loop eigenvalues, sorted by magnitude."""
        p = np.linalg.eigvals(self.A)
        return p[np.lexsort((p.imag, np.abs(p)))]

    def modes(self) -> np.ndarray:
        """Open-loop oscillatory poles (Im > 0), sorted by natural frequency."""
        p = self.poles()
        return p[p.imag > 0]


def plant_from_state_space(
    A, B, C, D, *, control_input: int = 0, disturbance_input: int | None = None
) -> Plant:
    """The design plant from plain matrices (``/model``'s or ``/identify``'s state space).

    The realisation is balanced first (``scipy.linalg.matrix_balance``, a diagonal similarity):
    the transfer functions are unchanged and the eigenvalues of the loops built on it are as
    accurate as LAPACK can make them whatever the states' units.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous state space with one output (the sensor).
    control_input : int
        Column of ``B``/``D`` that the actuator drives.
    disturbance_input : int, optional
        Column of the disturbance input. ``None``: the control input's column with ``D = 0``.
        A disturbance (a force, or a patch away from the sensor) drives the modes, but only the
        collocated actuator strains the gauge directly; without this the optimiser's objective
        would be ruled by PPF's lift of that feedthrough, ``1 / (1 - dc_loop_gain)``, which
        every tuning pays below its filters, rather than by the modes' peaks.

    Examples
    --------
    >>> p = plant_from_state_space([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.0]])
    >>> round(p.dc_gain(), 12)
    1.0
    """
    A, B, C, D = as_matrices(A, B, C, D)
    check_state_space(A, B, C, D, B.shape[1], 1, "the plant's state space")
    w_col = control_input if disturbance_input is None else disturbance_input
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A = A * (1.0 / scale)[:, None] * scale[None, :]
    B = B / scale[:, None]
    C = C * scale[None, :]
    return Plant(
        A,
        B[:, [control_input]],
        C,
        D[:, [control_input]],
        B[:, [w_col]],
        D[:, [w_col]] if disturbance_input is not None else np.zeros((1, 1)),
        w_col != control_input,
    )


@dataclass(frozen=True)
class PpfFilter:
    """One tuning filter ``gain w^2 / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi freq_hz``.

    ``target_hz`` is the natural frequency of the open-loop pole the filter is tuned to.
    """

    target_hz: float
    freq_hz: float
    zeta: float
    gain: float

    @property
    def omega(self) -> float:
        return 2 * np.pi * self.freq_hz

    def block(self):
        """The filter's 2x2 state space ``(A, B, C, D)``.

        States ``[z, z' / w]`` (z the filter's position): ``A = [[0, w], [-w, -2 zeta w]]``,
        ``B = [0, w]``, ``C = [gain, 0]``: both states have the units of the input, so the parallel
        bank is well balanced.
        """
        w = self.omega
        return (
            np.array([[0.0, w], [-w, -2 * self.zeta * w]]),
            np.array([[0.0], [w]]),
            np.array([[self.gain, 0.0]]),
            np.zeros((1, 1)),
        )

    def response(self, s) -> np.ndarray:
        """``K(s)`` at complex ``s`` (rad/s)."""
        w = self.omega
        return self.gain * w**2 / (s**2 + 2 * self.zeta * w * s + w**2)

    def with_gain(self, gain: float) -> "PpfFilter":
        return PpfFilter(self.target_hz, self.freq_hz, self.zeta, float(gain))


@dataclass(frozen=True, eq=False)
class Controller:
    """The filter bank as one continuous state space, 2x2 blocks in parallel (sensor -> sum)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def controller_state_space(filters) -> Controller:
    """Parallel 2x2 blocks of :meth:`PpfFilter.block`, inputs shared and outputs summed.

    The sign of the feedback is not in it: the loop applies ``u = sign * (C x + D y)``.
    """
    blocks = [f.block() for f in filters]
    if not blocks:
        return Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)))
    return Controller(
        scipy.linalg.block_diag(*[b[0] for b in blocks]),
        np.vstack([b[1] for b in blocks]),
        np.hstack([b[2] for b in blocks]),
        np.zeros((1, 1)),
    )


def discrete_controller(filters, fs: float, prewarp: bool = False) -> sampled.DiscreteStateSpace:
    """The filter bank for the sampled loop: each filter by Tustin (prewarped at its own
    frequency if asked), combined in parallel as in the thesis's C loop."""
    return sampled.parallel(
        [sampled.tustin(*f.block(), fs, prewarp_hz=f.freq_hz if prewarp else None) for f in filters]
    )


def zoh_plant(plant: Plant, fs: float) -> sampled.DiscreteStateSpace:
    """The ZOH plant with inputs ``[control, disturbance]``."""
    return sampled.zoh(
        plant.A,
        np.hstack([plant.B, plant.B_disturbance]),
        plant.C,
        np.hstack([plant.D, plant.D_disturbance]),
        fs,
    )


def sampled_loop(
    plant: Plant,
    filters,
    sign: float,
    fs: float,
    prewarp: bool = False,
    plant_d: sampled.DiscreteStateSpace | None = None,
) -> sampled.CausalLoop:
    """The causal sampled closed loop at ``fs``: ZOH plant, Tustin filters (``ppftool.sampled``)."""
    plant_d = zoh_plant(plant, fs) if plant_d is None else plant_d
    return sampled.causal_loop(
        plant_d,
        discrete_controller(filters, fs, prewarp),
        sign,
        control_input=0,
        disturbance_input=1,
    )


# --------------------------------------------------------------------------------------------
# the continuous loop, affine in each filter gain


@dataclass(frozen=True, eq=False)
class ContinuousLoop:
    """Plant and filter bank closed by ``u = sign * sum_i g_i z_i + v`` (z_i filter i's position).

    State ``[x, xc]``. The loop matrix is ``A0 + sign * bu (g @ S)``: affine in every gain.

    Attributes
    ----------
    A0 : ndarray
        Loop matrix with every gain zero (block lower triangular: its eigenvalues are the plant's
        and the filters' open-loop poles).
    bu : ndarray (N,)
        Where the actuator signal enters: ``[B; Bc D]``.
    S : ndarray (F, N)
        Row i selects filter i's position state.
    C0 : ndarray (1, N)
        Sensor row at zero gains, ``[C, 0]``.
    D : float
        Plant feedthrough (control -> sensor).
    sign : float
    """

    A0: np.ndarray
    bu: np.ndarray
    S: np.ndarray
    C0: np.ndarray
    D: float
    sign: float

    def matrix(self, gains) -> np.ndarray:
        return self.A0 + self.sign * np.outer(self.bu, np.asarray(gains, dtype=float) @ self.S)

    def derivative(self, gains) -> np.ndarray:
        """d(loop matrix)/d(scale) for gains ``scale * gains`` (one filter: a unit vector)."""
        return self.sign * np.outer(self.bu, np.asarray(gains, dtype=float) @ self.S)

    def actuator_to_sensor(self, gains):
        """State space from an extra actuator input ``v`` to the sensor with the gains closed."""
        g = np.asarray(gains, dtype=float)
        C = self.C0 + self.sign * self.D * (g @ self.S)[None, :]
        return self.matrix(g), self.bu[:, None], C, np.array([[self.D]])


def continuous_loop(plant: Plant, filters, sign: float) -> ContinuousLoop:
    """The :class:`ContinuousLoop` of a plant and filters (their gains are not used)."""
    shapes = [f.with_gain(1.0) for f in filters]
    ctrl = controller_state_space(shapes)
    n, nc = plant.n_states, ctrl.A.shape[0]
    A0 = np.zeros((n + nc, n + nc))
    A0[:n, :n] = plant.A
    A0[n:, :n] = ctrl.B @ plant.C
    A0[n:, n:] = ctrl.A
    bu = np.concatenate([plant.B[:, 0], ctrl.B[:, 0] * plant.D[0, 0]])
    S = np.zeros((len(shapes), n + nc))
    S[np.arange(len(shapes)), n + 2 * np.arange(len(shapes))] = 1.0
    C0 = np.hstack([plant.C, np.zeros((1, nc))])
    return ContinuousLoop(A0, bu, S, C0, float(plant.D[0, 0]), float(sign))


def filter_gains(filters) -> np.ndarray:
    """The filters' gains as an array, in bank order."""
    return np.array([f.gain for f in filters], dtype=float)


def reference_gain(plant: Plant) -> float:
    """1 / |G(0)|: the largest stable gain of one filter alone on a negative-imaginary plant."""
    g0 = plant.dc_gain()
    if not np.isfinite(g0) or g0 == 0:
        raise DataError(
            "the plant's DC gain is zero or undefined: PPF needs a static gain to decide the "
            "feedback sign"
        )
    return 1.0 / abs(g0)


def _labelled_start(plant: Plant, filters):
    """Open-loop eigenvalues of the loop with their labels: (poles, kinds, sources)."""
    plant_poles = plant.poles()
    poles = [plant_poles]
    kinds = ["structure"] * plant_poles.size
    sources = list(range(plant_poles.size))
    for i, f in enumerate(filters):
        w = f.omega
        poles.append(np.roots([1.0, 2 * f.zeta * w, w**2]).astype(complex))
        kinds += ["filter", "filter"]
        sources += [i, i]
    return np.concatenate(poles), kinds, sources


@dataclass(frozen=True)
class _LabelledPoles:
    poles: np.ndarray  # closed-loop, branch order
    start: np.ndarray  # the open-loop pole each branch started from
    kinds: list
    sources: list


def _label_closed_loop(plant: Plant, filters, sign: float) -> _LabelledPoles:
    """Closed-loop poles labelled by the open-loop pole they came from.

    Every gain is scaled together from 0 to its value and the branches are followed by
    continuity (:func:`ppftool.rootlocus.root_locus`).
    """
    start, kinds, sources = _labelled_start(plant, filters)
    if not filters:
        return _LabelledPoles(start, start, kinds, sources)
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    locus = root_locus(
        loop.A0, loop.derivative(g), np.linspace(0.0, 1.0, _HOMOTOPY_POINTS), start=start
    )
    return _LabelledPoles(locus.poles[-1], locus.poles[0], kinds, sources)


# --------------------------------------------------------------------------------------------
# certificates


@dataclass(frozen=True)
class NegativeImaginaryCheck:
    """Whether ``sign * G`` is negative-imaginary over a band (Lanzon & Petersen 2008).

    SISO and stable: ``Im(sign G(j w)) <= 0`` for every ``w > 0``.

    Attributes
    ----------
    negative_imaginary : bool
        Open-loop stable and no violation over the band (to a relative 1e-9).
    band_hz : tuple of float
    worst_hz : float
        Frequency of the largest ``Im(sign G) / |G|``.
    worst_ratio : float
        That largest value: <= 0 when negative-imaginary, up to 1 (phase +90 deg) when not.
    open_loop_stable : bool
    """

    negative_imaginary: bool
    band_hz: tuple
    worst_hz: float
    worst_ratio: float
    open_loop_stable: bool

    def describe(self) -> str:
        if self.negative_imaginary:
            return (
                f"the plant is negative-imaginary over {self.band_hz[0]:.3g}-{self.band_hz[1]:.4g}"
                " Hz, so the loop is stable iff dc_loop_gain < 1"
            )
        if not self.open_loop_stable:
            return "the plant is not open-loop stable, so the DC loop-gain condition does not apply"
        return (
            f"the plant is not negative-imaginary over {self.band_hz[0]:.3g}-{self.band_hz[1]:.4g}"
            f" Hz (Im(sign G)/|G| = {self.worst_ratio:.3g} at {self.worst_hz:.4g} Hz), so "
            "dc_loop_gain < 1 is necessary but not sufficient: trust the eigenvalues"
        )


def negative_imaginary_check(plant: Plant, sign: float, band_hz) -> NegativeImaginaryCheck:
    """Check the negative-imaginary property of ``sign * G`` on a grid dense at every mode."""
    lo, hi = float(band_hz[0]), float(band_hz[1])
    grid = [np.geomspace(lo, hi, 4000)]
    modes = plant.modes()
    freq, zeta = pole_frequency_damping(modes)
    for f, z in zip(freq, zeta):
        grid.append(f * (1 + max(z, 1e-4) * np.linspace(-6, 6, 25)))
    grid = np.unique(np.concatenate(grid))
    grid = grid[(grid >= lo) & (grid <= hi)]
    G = sign * plant.response(grid)
    ratio = G.imag / np.maximum(np.abs(G), np.finfo(float).tiny)
    k = int(np.argmax(ratio))
    stable = bool(np.max(plant.poles().real) < 0)
    return NegativeImaginaryCheck(
        bool(stable and ratio[k] <= 1e-9), (lo, hi), float(grid[k]), float(ratio[k]), stable
    )


@dataclass(frozen=True)
class ClosedLoopPole:
    """One closed-loop pole (one per conjugate pair) and the open-loop pole it came from.

    ``kind`` is ``"structure"`` (from a plant pole) or ``"filter"``; ``source`` is the index of the
    plant mode in :meth:`Plant.poles` or of the filter in the design.
    """

    freq_hz: float
    zeta: float
    kind: str
    open_loop_freq_hz: float
    open_loop_zeta: float
    source: int


def _pole_table(labelled: _LabelledPoles) -> tuple:
    rows = []
    freq, zeta = pole_frequency_damping(labelled.poles)
    f0, z0 = pole_frequency_damping(labelled.start)
    for j in np.argsort(freq, kind="stable"):
        if labelled.poles[j].imag < 0:
            continue
        rows.append(
            ClosedLoopPole(
                float(freq[j]),
                float(zeta[j]),
                labelled.kinds[j],
                float(f0[j]),
                float(z0[j]),
                int(labelled.sources[j]),
            )
        )
    return tuple(rows)


@dataclass(frozen=True, eq=False)
class Certificate:
    """The stability certificate of a design.

    Attributes
    ----------
    dc_loop_gain : float
        ``sign G(0) sum_i g_i``, the loop gain at DC: stable iff < 1 on a negative-imaginary plant.
    negative_imaginary : NegativeImaginaryCheck
    eigenvalues : ndarray of complex
        The continuous closed loop's.
    stable : bool
    gain_margin : float
        Factor all gains can be multiplied by before a pole reaches the right half plane.
    gain_fractions : tuple of float
        Each filter's gain over the largest stable gain of that filter alone on the plant.
    poles : tuple of ClosedLoopPole
    """

    dc_loop_gain: float
    negative_imaginary: NegativeImaginaryCheck
    eigenvalues: np.ndarray
    stable: bool
    gain_margin: float
    gain_fractions: tuple
    poles: tuple


def gain_margin(plant: Plant, filters, sign: float) -> float:
    """Factor all the filters' gains can be scaled by before a loop pole reaches Re s = 0."""
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    return float(stability_limit(lambda a: loop.matrix(a * g)))


def certify(plant: Plant, filters, sign: float, band_hz) -> Certificate:
    """Every stability certificate of the continuous loop (see :class:`Certificate`).

    Examples
    --------
    >>> plant = plant_from_state_space([[0, 1], [-1.0, -0.02]], [[0], [1.0]], [[1.0, 0]], [[0.0]])
    >>> c = certify(plant, [PpfFilter(0.159, 0.159, 0.1, 0.5)], 1.0, (0.01, 10))
    >>> round(c.dc_loop_gain, 12), round(c.gain_margin, 6), c.stable
    (0.5, 2.0, True)
    """
    filters = list(filters)
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    eigenvalues = np.linalg.eigvals(loop.matrix(g))
    margin = gain_margin(plant, filters, sign)
    g_ref = reference_gain(plant)
    fractions = []
    for f in filters:
        alone = continuous_loop(plant, [f], sign)
        limit = g_ref * stability_limit(lambda a, alone=alone: alone.matrix([a * g_ref]))
        fractions.append(f.gain / limit if limit > 0 else np.inf)
    return Certificate(
        dc_loop_gain=float(sign * plant.dc_gain() * g.sum()),
        negative_imaginary=negative_imaginary_check(plant, sign, band_hz),
        eigenvalues=eigenvalues,
        stable=bool(np.max(eigenvalues.real) < 0),
        gain_margin=float(margin),
        gain_fractions=tuple(float(x) for x in fractions),
        poles=_pole_table(_label_closed_loop(plant, filters, sign)),
    )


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
            "reaches it: target fewer modes or stop short of coalescence (e.g. --past -0.2)"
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
    so_far = _label_closed_loop(plant, closed, sign)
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
    (None at DEFAULT_RATIO); when no step reaches the margin, the design at DEFAULT_RATIO, which
    check_design then refuses.
    """
    count = len(target_poles)
    tried = []  # (ratio, filters, steps, gain margin)
    for r in DEFAULT_RATIO_STEPS:
        filters, steps = _rule(plant, sign, target_poles, [r] * count, zetas, past)
        tried.append((r, filters, steps, gain_margin(plant, filters, sign)))
        if tried[-1][3] >= min_gain_margin:
            break
    else:
        r, filters, steps, _ = tried[0]
        note = (
            f"ratio {r:g}: no ratio from {r:g} down to {DEFAULT_RATIO_STEPS[-1]:g} reaches gain "
            f"margin {min_gain_margin:g}"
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
# placement: a double closed-loop pole pair at the requested damping


def single_mode_placement(zeta_s: float, zeta_target: float):
    """Filter that gives the single-mode PPF loop a double pole pair at damping ``zeta_target``.

    Equates the coefficients of the normalised characteristic equation (thesis eq. 3.16, mode
    at 1 rad/s with unit static gain, filter ``r^2 / (s^2 + 2 zeta_f r s + r^2)`` with loop gain
    ``g``)::

        (s^2 + 2 zeta_s s + 1)(s^2 + 2 zeta_f r s + r^2) - g r^2 = (s^2 + 2 zeta_t W s + W^2)^2

    For ``zeta_s = 0`` the solution is closed form: ``W = 1``, ``r = sqrt(1 + 4 zeta_t^2)``,
    ``zeta_f = 2 zeta_t / r``, ``g = 4 zeta_t^2 / (1 + 4 zeta_t^2)``; a structural damping is then
    taken in by Newton's method from there (``scipy.optimize.fsolve``).

    Returns
    -------
    ratio, zeta_f, gain, closed_loop_ratio : float
        ``r``, ``zeta_f``, ``g`` (the loop gain at DC) and ``W`` (the double pair's natural
        frequency over the mode's).

    Examples
    --------
    >>> [round(v, 6) for v in single_mode_placement(0.0, 0.1)]
    [1.019804, 0.196116, 0.038462, 1.0]
    """
    r0 = np.sqrt(1 + 4 * zeta_target**2)
    guess = np.array([r0, 2 * zeta_target / r0, 4 * zeta_target**2 / r0**2, 1.0])
    if zeta_s == 0:
        return tuple(float(v) for v in guess)
    zt = zeta_target

    def equations(x):
        r, zf, g, W = x
        return [
            2 * zeta_s + 2 * zf * r - 4 * zt * W,
            1 + r**2 + 4 * zeta_s * zf * r - (2 + 4 * zt**2) * W**2,
            2 * zeta_s * r**2 + 2 * zf * r - 4 * zt * W**3,
            r**2 * (1 - g) - W**4,
        ]

    x, _, ier, message = fsolve(equations, guess, full_output=True, xtol=1e-13)
    if ier != 1 or np.any(x <= 0):
        raise DataError(
            f"no single-mode placement for zeta_s={zeta_s:g}, zeta_target={zt:g}: {message}"
        )
    return tuple(float(v) for v in x)


def _modal_static_gain(plant: Plant, pole: complex) -> float:
    """The static gain of one mode's term of G: ``-2 Re(R / lambda)`` with R its residue."""
    lam, V = np.linalg.eig(plant.A)
    j = int(np.argmin(np.abs(lam - pole)))
    residue = (plant.C @ V[:, j]).item() * np.linalg.solve(V, plant.B)[j, 0]
    return float(-2 * np.real(residue / lam[j]))


def _double_pair_on_loop(plant, sign, others, start: PpfFilter, zeta_target: float):
    """Retune ``start`` so the loop with the ``others`` closed gets a double pair at zeta_target.

    With ``H`` the loop so far (actuator -> sensor), the new filter closes
    ``f(s) = s^2 + 2 zeta w s + w^2 - sign g w^2 H(s)``; a double root at
    ``s_t = W (-zeta_t + j sqrt(1 - zeta_t^2))`` needs ``f(s_t) = f'(s_t) = 0``: four real
    equations in ``w, zeta, g, W``. Returns the filter, or None when Newton fails.
    """
    loop = continuous_loop(plant, others, sign)
    A, B, C, D = loop.actuator_to_sensor(filter_gains(others))
    eye = np.eye(A.shape[0])
    direction = -zeta_target + 1j * np.sqrt(1 - zeta_target**2)

    def residual(x):
        w, zeta, g, W = np.exp(x)
        s = W * direction
        v = np.linalg.solve(s * eye - A, B)
        H = (C @ v).item() + D[0, 0]
        dH = -(C @ np.linalg.solve(s * eye - A, v)).item()
        f = (s**2 + 2 * zeta * w * s + w**2 - sign * g * w**2 * H) / w**2
        df = (2 * s + 2 * zeta * w - sign * g * w**2 * dH) / w
        return [f.real, f.imag, df.real, df.imag]

    x0 = np.log([start.omega, start.zeta, start.gain, 2 * np.pi * start.target_hz])
    x, _, ier, _ = fsolve(residual, x0, full_output=True, xtol=1e-12)
    if ier != 1 or np.max(np.abs(residual(x))) > 1e-8:
        return None
    w, zeta, g, _ = np.exp(x)
    return PpfFilter(start.target_hz, float(w / (2 * np.pi)), float(zeta), float(g))


def _placement(plant, sign, target_poles, zeta_targets, sweeps: int = 4):
    notes = []
    filters = []
    freq, zeta_s = pole_frequency_damping(np.asarray(target_poles))
    for f, zs, zt, pole in zip(freq, zeta_s, zeta_targets, target_poles):
        r, zf, g, _ = single_mode_placement(float(zs), zt)
        modal = _modal_static_gain(plant, pole)
        if sign * modal <= 0:
            raise DataError(
                f"the mode at {f:.4g} Hz has a static gain of the wrong sign for PPF "
                "(not collocated?): placement cannot tune it"
            )
        filters.append(PpfFilter(float(f), float(r * f), zf, g / (sign * modal)))
    # correct each filter on the loop with the others closed: first top-down with only the
    # filters above it (as the rule does), then sweeps with all others until nothing moves
    for sweep in range(sweeps + 1):
        change = 0.0
        for i in range(len(filters)):
            others = filters[:i] if sweep == 0 else filters[:i] + filters[i + 1 :]
            new = _double_pair_on_loop(plant, sign, others, filters[i], zeta_targets[i])
            if new is None:
                if sweep == 0:
                    notes.append(
                        f"placement kept the single-mode tuning of the {filters[i].target_hz:.4g}"
                        " Hz filter: no double pole pair on the full loop"
                    )
                continue
            change = max(
                change,
                abs(new.gain / filters[i].gain - 1),
                abs(new.freq_hz / filters[i].freq_hz - 1),
            )
            filters[i] = new
        if sweep > 0 and change < 1e-9:
            break
    return filters, notes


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
    min_gain_margin: float = DEFAULT_MIN_GAIN_MARGIN,
    allow_unstable: bool = False,
    order: str = "top-down",
    band_hz=None,
) -> PpfDesign:
    """Design PPF filters for the targeted modes and certify the loop (the ``design`` stage).

    Parameters
    ----------
    plant : Plant
        From :func:`plant_from_state_space`.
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
        filters, notes = _placement(plant, sign, poles, zeta_targets)
        _, steps = top_down(
            plant, sign, [f.with_gain(0.0) for f in filters], poles, 0.0, [f.gain for f in filters]
        )
    elif search_ratio:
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
            plant, sign, filters, steps, poles, fs, prewarp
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
