"""The PPF loop on one collocated sensor/actuator pair, and its stability certificates.

Owns the plant the design works on (:class:`Plant`, from ``/model``'s or ``/identify``'s state
space), the tuning filters ``K_i(s) = g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2)`` and their
parallel bank, the loop they close (positive feedback in the PPF sense, ``u = sign * sum K_i y``),
continuous and sampled, and what certifies it: the DC loop gain of negative-imaginary theory
(Lanzon & Petersen 2008) and a check that the plant is negative-imaginary over the band, the
closed-loop eigenvalues, the gain margin by bisection on eigenvalues, each filter's fraction of
its largest stable gain, and the closed-loop poles labelled by the open-loop pole each came from.
:mod:`ppftool.design` tunes the filters on it; :mod:`ppftool.discretize` samples it.
"""

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from ppftool import sampled
from ppftool.errors import DataError
from ppftool.rootlocus import root_locus, stability_limit
from ppftool.statespace import (
    as_matrices,
    check_state_space,
    frequency_response,
    pole_frequency_damping,
)

#: Gain steps of the homotopy that labels each closed-loop pole by its open-loop origin.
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

    def frequency_scaled(self, factor: float) -> "Plant":
        """The plant with every natural frequency times ``factor``: ``G(s / factor)``.

        ``(A, B) -> factor (A, B)``: the poles scale, damping ratios and static gains stay.

        Examples
        --------
        >>> p = plant_from_state_space([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.0]])
        >>> q = p.frequency_scaled(1.5)
        >>> bool(np.allclose(q.poles(), 1.5 * p.poles())), round(q.dc_gain(), 12)
        (True, 1.0)
        """
        return replace(
            self, A=factor * self.A, B=factor * self.B, B_disturbance=factor * self.B_disturbance
        )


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
        Column of the disturbance input. ``None`` (or the control's column): the control
        input's column with ``D = 0``.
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
        D[:, [w_col]] if w_col != control_input else np.zeros((1, 1)),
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
class LabelledPoles:
    poles: np.ndarray  # closed-loop, branch order
    start: np.ndarray  # the open-loop pole each branch started from
    kinds: list
    sources: list


def label_closed_loop(plant: Plant, filters, sign: float) -> LabelledPoles:
    """Closed-loop poles labelled by the open-loop pole they came from.

    Every gain is scaled together from 0 to its value and the branches are followed by
    continuity (:func:`ppftool.rootlocus.root_locus`).
    """
    start, kinds, sources = _labelled_start(plant, filters)
    if not filters:
        return LabelledPoles(start, start, kinds, sources)
    loop = continuous_loop(plant, filters, sign)
    g = filter_gains(filters)
    locus = root_locus(
        loop.A0, loop.derivative(g), np.linspace(0.0, 1.0, _HOMOTOPY_POINTS), start=start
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
        poles=_pole_table(label_closed_loop(plant, filters, sign)),
    )
