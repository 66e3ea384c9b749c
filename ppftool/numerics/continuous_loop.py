"""The PPF loop on one collocated sensor/actuator pair, in continuous time, and its certificates.

Owns the tuning filters ``K_i(s) = g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2)`` and their parallel
bank, the continuous loop they close on a :class:`~ppftool.numerics.plant.Plant` (positive
feedback in the PPF sense, ``u = sign * sum K_i y``), and what certifies it: the DC loop gain of
negative-imaginary theory (Lanzon & Petersen 2008) and a check that the plant is
negative-imaginary over the band, the closed-loop eigenvalues, the gain margin by bisection on
eigenvalues, each filter's fraction of its largest stable gain, and the closed-loop poles
labelled by the open-loop pole each came from. :mod:`ppftool.design` tunes the filters on it;
:mod:`ppftool.numerics.discrete_loop` closes the sampled loop.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ppftool.errors import DataError
from ppftool.numerics.plant import PLANT_INPUTS, PLANT_OUTPUTS, Plant, plant_from_state_space
from ppftool.numerics.rootlocus import root_locus, stability_limit
from ppftool.numerics.secular import RankOneLoop, block_coefficients
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.numerics.system import System

#: Gain steps of the homotopy that labels each closed-loop pole by its open-loop origin.
_HOMOTOPY_POINTS = 41
#: The port names of a filter (bank): sensor in, the filters' sum out (before the design's sign,
#: which the loop applies).
FILTER_INPUTS = ("sensor",)
FILTER_OUTPUTS = ("filter_output",)


# --------------------------------------------------------------------------------------------
# the filters


@dataclass(frozen=True)
class PpfFilter:
    """One tuning filter ``gain w^2 / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi freq_hz``.

    Attributes
    ----------
    target_hz : float
        Natural frequency of the open-loop pole the filter is tuned to.
    freq_hz, zeta, gain : float
        The filter's natural frequency (Hz), damping ratio and DC gain.

    Examples
    --------
    >>> f = PpfFilter(target_hz=33.2, freq_hz=48.1, zeta=0.15, gain=0.3)
    >>> complex(f.response(0.0))
    (0.3+0j)
    """

    target_hz: float
    freq_hz: float
    zeta: float
    gain: float

    @property
    def omega(self) -> float:
        """Natural frequency, rad/s."""
        return 2 * np.pi * self.freq_hz

    def block(self) -> System:
        """The filter's 2x2 continuous state space, sensor in, filter output out.

        States ``[z, z' / w]`` (z the filter's position): ``A = [[0, w], [-w, -2 zeta w]]``,
        ``B = [0, w]``, ``C = [gain, 0]``: both states have the units of the input, so the parallel
        bank is well balanced.
        """
        w = self.omega
        return System(
            np.array([[0.0, w], [-w, -2 * self.zeta * w]]),
            np.array([[0.0], [w]]),
            np.array([[self.gain, 0.0]]),
            np.zeros((1, 1)),
            inputs=FILTER_INPUTS,
            outputs=FILTER_OUTPUTS,
        )

    def response(self, s) -> np.ndarray:
        """``K(s)`` at complex ``s`` (rad/s)."""
        w = self.omega
        return self.gain * w**2 / (s**2 + 2 * self.zeta * w * s + w**2)

    def with_gain(self, gain: float) -> "PpfFilter":
        """The same filter with another gain."""
        return PpfFilter(self.target_hz, self.freq_hz, self.zeta, float(gain))


def controller_state_space(filters) -> System:
    """The filter bank as one continuous system: the filters' 2x2 blocks (:meth:`PpfFilter.block`)
    in parallel, the sensor input shared and the outputs summed.

    The sign of the feedback is not in it: the loop applies ``u = sign * (C x + D y)``.

    Examples
    --------
    >>> bank = controller_state_space([PpfFilter(10.0, 14.0, 0.2, 0.5)] * 2)
    >>> bank.n_states, float(bank.dc_gain()[0, 0])
    (4, 1.0)
    """
    blocks = [f.block() for f in filters]
    if not blocks:
        return System(
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((1, 0)),
            np.zeros((1, 1)),
            inputs=FILTER_INPUTS,
            outputs=FILTER_OUTPUTS,
        )
    return System(
        scipy.linalg.block_diag(*[b.A for b in blocks]),
        np.vstack([b.B for b in blocks]),
        np.hstack([b.C for b in blocks]),
        np.zeros((1, 1)),
        inputs=FILTER_INPUTS,
        outputs=FILTER_OUTPUTS,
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
        Applied to the filters' sum: ``u = sign * sum_i g_i z_i``.
    structured : RankOneLoop or None
        The same loop as the plant's partial fractions and the filters' blocks, whose
        eigenvalues cost O(n^2) per gain (None when the plant has no partial fractions).

    Examples
    --------
    >>> plant = plant_from_state_space(([[0, 1], [-1.0, -0.02]], [[0], [1.0]], [[1.0, 0]], [[0.0]]))
    >>> loop = continuous_loop(plant, [PpfFilter(0.159, 0.2, 0.1, 0.0)], 1.0)
    >>> loop.matrix([0.5]).shape  # plant and filter states
    (4, 4)
    """

    A0: np.ndarray
    bu: np.ndarray
    S: np.ndarray
    C0: np.ndarray
    D: float
    sign: float
    structured: RankOneLoop | None = None

    def eigenvalues(self, gains) -> np.ndarray:
        """The loop's eigenvalues with the filters' gains ``gains`` (as a set, in no order).

        Found from the open-loop eigenvalues by the structured solver, or by the dense
        ``eigvals`` of :meth:`matrix` for a small loop or where that fails.
        """
        solver = self.solver(np.zeros(self.S.shape[0]), gains)
        found = None if solver is None else solver(1.0, self.structured.open_loop())
        return np.linalg.eigvals(self.matrix(gains)) if found is None else found

    def solver(self, base, direction):
        """``(a, guess) -> eigenvalues`` at gains ``base + a * direction``, for
        :func:`~ppftool.numerics.rootlocus.root_locus` and
        :func:`~ppftool.numerics.rootlocus.stability_limit` (None without a structured loop,
        or too small for it to be worthwhile)."""
        if self.structured is None or not self.structured.worthwhile:
            return None
        base = np.asarray(base, dtype=float)
        direction = np.asarray(direction, dtype=float)
        weights = self.sign * base, self.sign * direction
        return lambda a, guess: self.structured.eigenvalues(weights[0] + a * weights[1], guess)

    def matrix(self, gains) -> np.ndarray:
        """The loop matrix with the filters' gains ``gains`` (one per filter)."""
        return self.A0 + self.sign * np.outer(self.bu, np.asarray(gains, dtype=float) @ self.S)

    def derivative(self, gains) -> np.ndarray:
        """d(loop matrix)/d(scale) for gains ``scale * gains`` (one filter: a unit vector)."""
        return self.sign * np.outer(self.bu, np.asarray(gains, dtype=float) @ self.S)

    def actuator_to_sensor(self, gains) -> System:
        """The system from an extra actuator input ``v`` to the sensor with the gains closed."""
        g = np.asarray(gains, dtype=float)
        C = self.C0 + self.sign * self.D * (g @ self.S)[None, :]
        return System(
            self.matrix(g),
            self.bu[:, None],
            C,
            np.array([[self.D]]),
            inputs=PLANT_INPUTS[:1],
            outputs=PLANT_OUTPUTS,
        )


def continuous_loop(plant, filters, sign: float) -> ContinuousLoop:
    """The :class:`ContinuousLoop` of a plant and filters (their gains are not used).

    ``plant`` is a :class:`Plant` or anything :func:`plant_from_state_space` takes.
    """
    plant = plant_from_state_space(plant)
    shapes = [f.with_gain(1.0) for f in filters]
    ctrl = controller_state_space(shapes)
    n, nc = plant.n_states, ctrl.A.shape[0]
    A0 = np.zeros((n + nc, n + nc))
    A0[:n, :n] = plant.A
    A0[n:, :n] = ctrl.B @ plant.C
    A0[n:, n:] = ctrl.A
    bu = np.concatenate([plant.B_control[:, 0], ctrl.B[:, 0] * plant.D[0, 0]])
    S = np.zeros((len(shapes), n + nc))
    S[np.arange(len(shapes)), n + 2 * np.arange(len(shapes))] = 1.0
    C0 = np.hstack([plant.C, np.zeros((1, nc))])
    return ContinuousLoop(
        A0, bu, S, C0, float(plant.D[0, 0]), float(sign), _structured(plant, shapes)
    )


def _structured(plant: Plant, shapes) -> RankOneLoop | None:
    """The loop's :class:`RankOneLoop`: ``1 - G(s) sum_i sign g_i w_i^2 / d_i(s)``."""
    channel = plant.control_fractions
    if channel is None:
        return None
    blocks = [(b.A, b.B, b.C, b.D) for b in (f.block() for f in shapes)]
    return RankOneLoop(channel, *block_coefficients(blocks), others=np.zeros(0, dtype=complex))


def filter_gains(filters) -> np.ndarray:
    """The filters' gains as an array, in bank order.

    Examples
    --------
    >>> filter_gains([PpfFilter(1.0, 1.5, 0.1, 0.25), PpfFilter(3.0, 4.0, 0.1, 0.5)])
    array([0.25, 0.5 ])
    """
    return np.array([f.gain for f in filters], dtype=float)


def reference_gain(plant) -> float:
    """1 / |G(0)|: the largest stable gain of one filter alone on a negative-imaginary plant.

    Raises
    ------
    DataError
        When the control -> sensor DC gain is zero or undefined (a pole at s = 0).
    """
    g0 = plant_from_state_space(plant).control_dc_gain()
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
class LabelledPoles:
    """Closed-loop poles, each with the open-loop pole its branch started from.

    Attributes
    ----------
    poles : ndarray of complex
        Closed loop, in branch order.
    start : ndarray of complex
        The open-loop pole each branch started from.
    kinds : list of str
        Per branch, ``"structure"`` (a plant pole) or ``"filter"``.
    sources : list of int
        Per branch, the index of the plant pole (:meth:`Plant.poles`) or of the filter.
    """

    poles: np.ndarray
    start: np.ndarray
    kinds: list
    sources: list


def label_closed_loop(plant, filters, sign: float) -> LabelledPoles:
    """Closed-loop poles labelled by the open-loop pole they came from.

    Every gain is scaled together from 0 to its value and the branches are followed by
    continuity (:func:`ppftool.numerics.rootlocus.root_locus`).

    Examples
    --------
    >>> plant = plant_from_state_space(([[0, 1], [-1.0, -0.02]], [[0], [1.0]], [[1.0, 0]], [[0.0]]))
    >>> labelled = label_closed_loop(plant, [PpfFilter(0.159, 0.2, 0.1, 0.5)], 1.0)
    >>> labelled.kinds
    ['structure', 'structure', 'filter', 'filter']
    """
    plant = plant_from_state_space(plant)
    start, kinds, sources = _labelled_start(plant, filters)
    if not filters:
        return LabelledPoles(start, start, kinds, sources)
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    locus = root_locus(
        loop.A0,
        loop.derivative(g),
        np.linspace(0.0, 1.0, _HOMOTOPY_POINTS),
        start=start,
        eigenvalues=loop.solver(np.zeros_like(g), g),
    )
    return LabelledPoles(locus.poles[-1], locus.poles[0], kinds, sources)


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
        """One sentence for the user: what the check says about ``dc_loop_gain < 1``."""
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


def negative_imaginary_check(plant, sign: float, band_hz) -> NegativeImaginaryCheck:
    """Check the negative-imaginary property of ``sign * G`` on a grid dense at every mode.

    Examples
    --------
    >>> plant = plant_from_state_space(([[0, 1], [-1.0, -0.02]], [[0], [1.0]], [[1.0, 0]], [[0.0]]))
    >>> negative_imaginary_check(plant, 1.0, (0.01, 10.0)).negative_imaginary
    True
    """
    plant = plant_from_state_space(plant)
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


def _pole_table(labelled: LabelledPoles) -> tuple:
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


def gain_margin(plant, filters, sign: float) -> float:
    """Factor all the filters' gains can be scaled by before a loop pole reaches Re s = 0.

    Found by a march and bisection on the loop's eigenvalues
    (:func:`ppftool.numerics.rootlocus.stability_limit`).
    """
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    solver = loop.solver(np.zeros_like(g), g)
    return float(stability_limit(lambda a: loop.matrix(a * g), eigenvalues=solver))


def certify(plant, filters, sign: float, band_hz) -> Certificate:
    """Every stability certificate of the continuous loop (see :class:`Certificate`).

    Parameters
    ----------
    plant : Plant, System, control.StateSpace or (A, B, C, D)
        Anything :func:`plant_from_state_space` takes.
    filters : sequence of PpfFilter
    sign : float
        ``u = sign * K y``.
    band_hz : (float, float)
        Band of the negative-imaginary check.

    Returns
    -------
    Certificate

    Examples
    --------
    >>> mode = ([[0, 1], [-1.0, -0.02]], [[0], [1.0]], [[1.0, 0]], [[0.0]])
    >>> c = certify(mode, [PpfFilter(0.159, 0.159, 0.1, 0.5)], 1.0, (0.01, 10))
    >>> round(c.dc_loop_gain, 12), round(c.gain_margin, 6), c.stable
    (0.5, 2.0, True)
    """
    plant = plant_from_state_space(plant)
    filters = list(filters)
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    eigenvalues = np.linalg.eigvals(loop.matrix(g))
    margin = gain_margin(plant, filters, sign)
    g_ref = reference_gain(plant)
    fractions = []
    for f in filters:
        # a filter fed back with the other sign (allow_non_ni) has a negative gain
        alone = continuous_loop(plant, [f], sign * np.sign(f.gain or 1.0))
        limit = g_ref * stability_limit(
            lambda a, alone=alone: alone.matrix([a * g_ref]),
            eigenvalues=alone.solver([0.0], [g_ref]),
        )
        fractions.append(abs(f.gain) / limit if limit > 0 else np.inf)
    return Certificate(
        dc_loop_gain=float(sign * plant.control_dc_gain() * g.sum()),
        negative_imaginary=negative_imaginary_check(plant, sign, band_hz),
        eigenvalues=eigenvalues,
        stable=bool(np.max(eigenvalues.real) < 0),
        gain_margin=float(margin),
        gain_fractions=tuple(float(x) for x in fractions),
        poles=_pole_table(label_closed_loop(plant, filters, sign)),
    )
