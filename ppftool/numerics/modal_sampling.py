"""The plant in modal form, sampled exactly under held and linearly interpolated inputs.

The simulation of ``ppftool run`` (:mod:`ppftool.numerics.simulation`) integrates the continuous
plant between the samples of the real-time loop on its partial fractions. The plant is linear, so
its sensor output splits into the response to the disturbance and the response to the control:

* the plant goes to modal form (:func:`modal_plant`): ``y = Du u + Dw w + Re sum_i s_i`` with
  ``s_i' = lam_i s_i + ru_i u + rw_i w``, one complex first-order state per pole pair (a real
  2x2 rotation-scaling block in the compiled loops, which run in real arithmetic);
* the control, held between samples and delayed by the computational delay, enters each mode
  through the exact zero-order-hold weights of :func:`sample_modes`;
* the disturbance, a signal given at ``M`` times the loop rate with exact first-order hold (linear
  interpolation) between its points, is folded into one modal input per loop step
  (:func:`foh_weights`) and its sampled response computed once, before the loop
  (:func:`disturbance_response`);
* after the loop, :func:`fine_response` rebuilds the response at the disturbance's fine rate from
  the control the loop applied;
* a sine that has run since long before the start is no signal from rest but the plant's exact
  steady state (:func:`sine_steady_state`, through :func:`disturbance_phasor`).

The exact integrals over one interval (held and linear inputs on a first-order mode) use the
phi-functions ``phi1(mu) = (e^mu - 1) / mu`` and ``phi2(mu) = (e^mu - 1 - mu) / mu^2``
(:func:`phi_functions`), evaluated so that slow modes (``|mu|`` tiny) lose nothing to
cancellation. The passes over time are compiled with numba on their first call
(:func:`ppftool.numerics.jit.lazy_njit`) and run a stretch of loop steps at a time, their state
carried from one stretch to the next (:class:`DisturbanceResponse`, :class:`FineResponse`), so a
long run need not hold its whole fine-rate disturbance at once: each pass is a recursion
along time that numpy cannot vectorise, and per-mode ``scipy.signal.lfilter`` calls spend most of
their time allocating full-length complex temporaries.
"""

import math
from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError
from ppftool.numerics.jit import lazy_njit
from ppftool.numerics.modal import modal_fractions
from ppftool.numerics.system import as_system


@dataclass(frozen=True, eq=False)
class ModalPlant:
    """A continuous plant ``[control, disturbance] -> sensor`` in modal partial-fraction form.

    ``y = d_control u + d_disturbance w + Re sum_i s_i`` with ``s_i' = lam_i s_i + r_control_i u
    + r_disturbance_i w``. A complex pole pair appears once (its upper member) with twice its
    residue; a real pole has a real residue. Modes with both residues zero are left out.

    Attributes
    ----------
    lam : ndarray of complex
        Poles, rad/s.
    r_control, r_disturbance : ndarray of complex
        Residues of the control -> sensor and disturbance -> sensor responses, V/V/s (times 2
        for a pair).
    d_control, d_disturbance : float
        Feedthrough, V/V.
    """

    lam: np.ndarray
    r_control: np.ndarray
    r_disturbance: np.ndarray
    d_control: float
    d_disturbance: float


def modal_plant(plant) -> ModalPlant:
    """The plant (inputs ``[control, disturbance]``, one output) in modal form.

    Its partial fractions (:func:`ppftool.numerics.modal.modal_fractions`, on the balanced
    ``A``), residues of pairs doubled. ``A`` need not be block diagonal (a smoothing filter
    couples into the modes), only diagonalizable.

    Parameters
    ----------
    plant : System, control.StateSpace, scipy.signal system or (A, B, C, D)
        Continuous, two inputs ``[control, disturbance]``, one output (the sensor).

    Raises
    ------
    DataError
        When the plant has other than two inputs and one output, or ``A`` is defective or
        nearly so (repeated poles).

    Examples
    --------
    >>> p = modal_plant(([[0.0, 1.0], [-4.0, -0.4]], [[0.0, 0.0], [1.0, 2.0]], [[1.0, 0.0]],
    ...                  [[0.0, 0.1]]))
    >>> p.lam.round(4), p.d_disturbance
    (array([-0.2+1.99j]), 0.1)
    """
    system = as_system(plant, "plant")
    if system.D.shape != (1, 2):
        raise DataError(
            "the plant [control, disturbance] -> sensor must have 2 inputs and 1 output, got "
            f"{system.D.shape[1]} input(s) and {system.D.shape[0]} output(s)"
        )
    fractions = modal_fractions(system, "plant")
    weight = np.where(fractions.paired, 2.0, 1.0)
    residues = fractions.residues[:, 0, :] * weight[:, None]  # (modes, [control, disturbance])
    used = np.any(residues != 0, axis=1)
    return ModalPlant(
        lam=fractions.poles[used],
        r_control=residues[used, 0],
        r_disturbance=residues[used, 1],
        d_control=float(system.D[0, 0]),
        d_disturbance=float(system.D[0, 1]),
    )


def phi_functions(mu):
    """``e^mu``, ``phi1(mu) = (e^mu - 1) / mu`` and ``phi2(mu) = (e^mu - 1 - mu) / mu^2``.

    For complex arrays, accurate near ``mu = 0`` (a Taylor series for ``|mu| < 1/2``, where the
    closed forms cancel); ``phi1(0) = 1``, ``phi2(0) = 1/2``. These are the phi-functions of
    exponential integrators (Hochbruck & Ostermann 2010, Acta Numerica 19, eq. 2.10); scipy has
    none, and ``scipy.linalg.expm`` of the equivalent augmented 3x3 matrices (Van Loan 1978) is
    far slower for the same numbers.

    Parameters
    ----------
    mu : array_like of complex

    Returns
    -------
    exp, phi1, phi2 : ndarray of complex
        Each of the shape of ``numpy.atleast_1d(mu)``.

    Examples
    --------
    >>> e, p1, p2 = phi_functions([0.0, 1e-9, 1.0])
    >>> p1.real.round(12), p2.real.round(12)
    (array([1.        , 1.        , 1.71828183]), array([0.5       , 0.5       , 0.71828183]))
    """
    mu = np.atleast_1d(np.asarray(mu, dtype=complex))
    small = np.abs(mu) < 0.5
    safe = np.where(small, 1.0, mu)
    p1 = np.expm1(safe) / safe
    p2 = (p1 - 1.0) / safe
    # series sum_j mu^j / (j + k)! by Horner; 18 terms leave < 1e-22 for |mu| < 1/2
    s1 = np.zeros_like(mu)
    s2 = np.zeros_like(mu)
    for j in range(18, -1, -1):
        s1 = s1 * mu + 1.0 / math.factorial(j + 1)
        s2 = s2 * mu + 1.0 / math.factorial(j + 2)
    return np.exp(mu), np.where(small, s1, p1), np.where(small, s2, p2)


def hold_integral(lam, duration: float) -> np.ndarray:
    """``int_0^duration e^{lam s} ds`` per mode: a mode's response to a unit held input.

    Examples
    --------
    >>> hold_integral(np.array([-1.0 + 0j]), 1.0).real.round(6)  # 1 - 1/e
    array([0.632121])
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=complex))
    if duration == 0:
        return np.zeros_like(lam)
    _, p1, _ = phi_functions(lam * duration)
    return duration * p1


@dataclass(frozen=True, eq=False)
class SampledModes:
    """The modal plant sampled at the loop rate, with the control held and delayed.

    Over loop step ``k`` (``kT`` to ``(k+1)T``) the plant input holds ``u[k - m - 1]`` until
    ``kT + f T`` and ``u[k - m]`` after it (``delay = m + f`` samples), so::

        s[k+1] = phi s[k] + gamma_a u[k-m-1] + gamma_b u[k-m] + (disturbance part)

    Attributes
    ----------
    phi : ndarray of complex
        ``e^{lam T}``.
    gamma_a, gamma_b : ndarray of complex
        Weights of the control held before and after the delay's fraction of the step.
    delay_whole : int
        ``m``, whole samples of computational delay.
    delay_fraction : float
        ``f`` in ``[0, 1)``.
    """

    phi: np.ndarray
    gamma_a: np.ndarray
    gamma_b: np.ndarray
    delay_whole: int
    delay_fraction: float


def sample_modes(plant: ModalPlant, fs: float, delay: float = 0.0) -> SampledModes:
    """Exact zero-order-hold sampling of the control path, split at the delay's fraction.

    Parameters
    ----------
    plant : ModalPlant
    fs : float
        Loop rate, Hz.
    delay : float
        Computational delay in samples (``>= 0``; whole and fractional parts both allowed).

    Returns
    -------
    SampledModes

    Examples
    --------
    A mode ``s' = -s + u`` at 1 Hz, no delay: ``phi = 1/e``, ``gamma_b = 1 - 1/e``.

    >>> plant = ModalPlant(np.array([-1.0 + 0j]), np.array([1.0 + 0j]), np.zeros(1), 0.0, 0.0)
    >>> m = sample_modes(plant, 1.0)
    >>> m.phi.real.round(6), m.gamma_b.real.round(6), m.gamma_a.real
    (array([0.367879]), array([0.632121]), array([0.]))
    """
    ts = 1.0 / fs
    whole = int(np.floor(delay))
    frac = float(delay - whole)
    lam = plant.lam
    phi = np.exp(lam * ts)
    after = ts * (1.0 - frac)
    gamma_b = plant.r_control * hold_integral(lam, after)
    gamma_a = plant.r_control * np.exp(lam * after) * hold_integral(lam, ts * frac)
    return SampledModes(phi, gamma_a, gamma_b, whole, frac)


def foh_weights(lam, h: float, intervals: int) -> np.ndarray:
    """Weights of the fine points in a modal state after ``intervals`` first-order-hold steps.

    Over one interval ``h`` with ``w`` linear from ``w0`` to ``w1``, a unit-residue mode gains
    ``h (phi1 - phi2) w0 + h phi2 w1`` (``mu = lam h``); after ``J`` intervals from rest its
    state is ``sum_{l=0..J} q_l w_l``.

    Parameters
    ----------
    lam : array_like of complex
        Poles, rad/s.
    h : float
        The fine interval, s.
    intervals : int
        ``J``.

    Returns
    -------
    ndarray of complex, shape (intervals + 1, modes)

    Examples
    --------
    A pole at 0 integrates: one interval of a linear ramp from 0 to 1 adds ``h / 2``.

    >>> foh_weights([0.0], 1.0, 1).real
    array([[0.5],
           [0.5]])
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=complex))
    e, p1, p2 = phi_functions(lam * h)
    first, second = h * (p1 - p2), h * p2  # weights of an interval's start and end points
    powers = e[None, :] ** np.arange(intervals)[::-1, None]  # e^{mu (J-1-l)}, l = 0..J-1
    q = np.zeros((intervals + 1, lam.size), dtype=complex)
    q[:-1] += powers * first
    q[1:] += powers * second
    return q


class DisturbanceResponse:
    """The sensor's response to the disturbance alone, computed a stretch of loop steps at a time.

    The ``M + 1`` fine points of each loop step are folded into one input per mode (weights
    :func:`foh_weights`) and the modal recursion ``s[k+1] = e^{lam T} s[k] + r[k]`` run over
    them in one compiled pass per stretch, the modal state carried from one stretch to the next
    (the same numbers as one pass over the whole run); the same sums through
    ``scipy.signal.lfilter``, one mode at a time, cost several times more here, most of it in
    the full-length complex temporaries.

    Parameters
    ----------
    plant : ModalPlant
    fs : float
        Loop rate, Hz.
    oversample : int
        Fine points per loop step, ``M``.
    """

    def __init__(self, plant: ModalPlant, fs: float, oversample: int):
        M = self.oversample = int(oversample)
        used = plant.r_disturbance != 0
        kappa = foh_weights(plant.lam[used], 1.0 / (fs * M), M) * plant.r_disturbance[used]
        phi = np.exp(plant.lam[used] / fs)
        c = np.ascontiguousarray
        self._weights = (c(phi.real), c(phi.imag), c(kappa.real), c(kappa.imag))
        self._dw = float(plant.d_disturbance)
        self._state = (np.zeros(phi.size), np.zeros(phi.size))

    def advance(self, w: np.ndarray, n_steps: int) -> np.ndarray:
        """``y_d`` over the next ``n_steps`` loop steps.

        Parameters
        ----------
        w : ndarray
            The disturbance at the fine rate from the first of these steps on, at least
            ``n_steps * M + 1`` points (the last one is the next stretch's first).
        n_steps : int

        Returns
        -------
        ndarray, shape (n_steps,)
        """
        w = np.ascontiguousarray(w, dtype=float)
        if w.size < n_steps * self.oversample + 1:
            raise ValueError(f"w has {w.size} points, {n_steps * self.oversample + 1} needed")
        y = np.empty(n_steps)
        _disturbance_kernel(w, self.oversample, *self._weights, self._dw, y, *self._state)
        return y


def disturbance_response(
    plant: ModalPlant, w: np.ndarray, fs: float, oversample: int, n_samples: int
) -> np.ndarray:
    """The sensor's response to the disturbance alone at the loop's sample instants.

    One :class:`DisturbanceResponse` pass over the whole run.

    Parameters
    ----------
    plant : ModalPlant
    w : ndarray
        The disturbance at ``fs * oversample``, at least ``n_samples * oversample + 1`` points
        (the first at t = 0), linear between points.
    fs : float
        Loop rate, Hz.
    oversample : int
        Fine points per loop step, ``M``.
    n_samples : int
        ``K``, loop steps.

    Returns
    -------
    ndarray, shape (K,)
        ``y_d[k]``, the sensor at ``t = k / fs`` with the control input at zero.

    Examples
    --------
    A unit step into ``s' = -s + w`` read at 1 Hz: ``1 - e^{-k}``.

    >>> plant = ModalPlant(np.array([-1.0 + 0j]), np.zeros(1), np.array([1.0 + 0j]), 0.0, 0.0)
    >>> disturbance_response(plant, np.ones(9), 1.0, 2, 4).round(6)
    array([0.      , 0.632121, 0.864665, 0.950213])
    """
    return DisturbanceResponse(plant, fs, oversample).advance(w, n_samples)


def disturbance_phasor(plant: ModalPlant, freq_hz: float) -> complex:
    """The disturbance -> sensor frequency response ``T_w(j w)`` from the modal form.

    Each modal state is complex and driven by a real input: ``sin(w t)`` gives ``Re s_i =
    Im(P_i e^{j w t})`` with ``P_i = r_i / (j w - lam_i) + conj(r_i) / (j w - conj(lam_i))``
    halved for a pair's doubled residue, which is the pair's transfer function; a real pole's
    residue gives ``r_i / (j w - lam_i)``. ``T_w = D_w + sum_i P_i``.

    Examples
    --------
    ``s' = -s + w``: ``1 / (1 + j w)``.

    >>> plant = ModalPlant(np.array([-1.0 + 0j]), np.zeros(1), np.array([1.0 + 0j]), 0.0, 0.0)
    >>> complex(np.round(disturbance_phasor(plant, 1 / (2 * np.pi)), 12))
    (0.5-0.5j)
    """
    jw = 2j * np.pi * float(freq_hz)
    r, lam = plant.r_disturbance, plant.lam
    # sin(w t) = (e^{jwt} - e^{-jwt}) / 2j into s' = lam s + r w, then Re s = Im(P e^{jwt})
    a = r / (2j * (jw - lam))
    b = -r / (2j * (-jw - lam))
    return complex(plant.d_disturbance + np.sum(1j * (a + np.conj(b))))


def sine_steady_state(plant: ModalPlant, freq_hz: float, amplitude: float, t) -> np.ndarray:
    """The sensor's exact steady-state response to ``amplitude sin(2 pi freq_hz t)`` alone.

    ``Im(amplitude T_w(j w) e^{j w t})`` (:func:`disturbance_phasor`): the response of a plant
    the sine has driven since long before ``t = 0``, every transient decayed.

    Parameters
    ----------
    plant : ModalPlant
    freq_hz, amplitude : float
    t : array_like
        Times, s.

    Raises
    ------
    DataError
        When the sine's frequency is on an undamped mode (no steady state).

    Examples
    --------
    >>> plant = ModalPlant(np.array([-1.0 + 0j]), np.zeros(1), np.array([1.0 + 0j]), 0.0, 0.0)
    >>> sine_steady_state(plant, 1 / (2 * np.pi), 2.0, [0.0]).round(12)  # 2 Im((1 - j) / 2)
    array([-1.])
    """
    gain = amplitude * disturbance_phasor(plant, freq_hz)
    if not np.isfinite(gain):
        raise DataError(f"a {freq_hz:g} Hz sine on an undamped mode has no steady state")
    arg = 2 * np.pi * float(freq_hz) * np.asarray(t, dtype=float)
    return gain.real * np.sin(arg) + gain.imag * np.cos(arg)


@lazy_njit
def _disturbance_kernel(w, M, phr, phi_im, kr, ki, dw, y_out, zr, zi):  # pragma: no cover
    """``y[k] = Dw w[kM] + Re sum s[k]``, ``s[k+1] = phi s[k] + sum_l kappa_l w[kM+l]``; the
    modal state ``s = zr + j zi`` is read and left for the next call (compiled)."""
    nm = phr.size
    rr = np.empty(nm)
    ri = np.empty(nm)
    for k in range(y_out.size):
        base = k * M
        acc = dw * w[base]
        for i in range(nm):
            acc += zr[i]
        y_out[k] = acc
        for i in range(nm):
            rr[i] = 0.0
            ri[i] = 0.0
        for m in range(M + 1):
            wm = w[base + m]
            for i in range(nm):
                rr[i] += kr[m, i] * wm
                ri[i] += ki[m, i] * wm
        for i in range(nm):
            a = zr[i]
            b = zi[i]
            zr[i] = phr[i] * a - phi_im[i] * b + rr[i]
            zi[i] = phi_im[i] * a + phr[i] * b + ri[i]


class FineResponse:
    """The sensor at the disturbance's fine rate, rebuilt from the applied control a stretch of
    loop steps at a time (the modal state and the last held controls carried between stretches).

    Within loop step ``k`` the state at fine instant ``tau_j = j h`` is ``e^{lam tau_j} s[k]``
    plus the held control's share (switching at the delay's fraction) and the first-order-hold
    disturbance's share since ``kT``; at a fine instant on the switch the sensor sees the input
    held before it, as at a sample. One compiled pass per stretch.

    Parameters
    ----------
    plant : ModalPlant
    modes : SampledModes
        ``plant`` sampled at ``fs`` with the loop's delay.
    fs : float
        Loop rate, Hz.
    oversample : int
        Fine points per loop step.
    """

    def __init__(self, plant: ModalPlant, modes: SampledModes, fs: float, oversample: int):
        M = self.oversample = int(oversample)
        h = 1.0 / (fs * M)
        lam = plant.lam
        switch = modes.delay_fraction / fs
        tau = h * np.arange(M)
        before = tau <= switch + 1e-12 * h  # the fine instants that still see the earlier input
        E = np.exp(lam[None, :] * tau[:, None])  # (M, modes)
        Pa = np.empty((M, lam.size), dtype=complex)
        Pb = np.zeros((M, lam.size), dtype=complex)
        for j in range(M):
            if before[j]:
                Pa[j] = hold_integral(lam, tau[j])
            else:
                Pa[j] = np.exp(lam * (tau[j] - switch)) * hold_integral(lam, switch)
                Pb[j] = hold_integral(lam, tau[j] - switch)
        pa = (Pa * plant.r_control).real.sum(axis=1) + plant.d_control * before
        pb = (Pb * plant.r_control).real.sum(axis=1) + plant.d_control * ~before
        # disturbance over the first j fine intervals of a step: Q[j, l] weighs w[kM + l]
        Q = np.zeros((M, M + 1))
        for j in range(1, M):
            Q[j, : j + 1] = (foh_weights(lam, h, j) * plant.r_disturbance).real.sum(axis=1)
        Q[np.arange(M), np.arange(M)] += plant.d_disturbance
        kappa = foh_weights(lam, h, M) * plant.r_disturbance[None, :]
        c = np.ascontiguousarray
        self._weights = tuple(
            c(a)
            for a in (
                modes.phi.real,
                modes.phi.imag,
                kappa.real,
                kappa.imag,
                modes.gamma_a.real,
                modes.gamma_a.imag,
                modes.gamma_b.real,
                modes.gamma_b.imag,
                E.real,
                E.imag,
                pa,
                pb,
                Q,
            )
        )
        self._state = (np.zeros(lam.size), np.zeros(lam.size))
        # the controls held before this stretch, u[k0 - m - 1] .. u[k0 - 1] (none yet: zeros)
        self._held = np.zeros(modes.delay_whole + 1)

    def advance(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The fine-rate sensor over the next ``u.size`` loop steps.

        Parameters
        ----------
        u : ndarray
            The applied (DAC) control of each of these loop steps.
        w : ndarray
            The fine-rate disturbance from the first of them on, at least
            ``u.size * oversample + 1`` points.

        Returns
        -------
        ndarray, shape (u.size * oversample,)
        """
        M = self.oversample
        u = np.concatenate([self._held, np.asarray(u, dtype=float)])
        w = np.ascontiguousarray(w, dtype=float)
        K = u.size - self._held.size
        if w.size < K * M + 1:
            raise ValueError(f"w has {w.size} points, {K * M + 1} needed")
        out = np.empty(K * M)
        _fine_kernel(w, u, K, M, *self._weights, *self._state, out)
        self._held = u[u.size - self._held.size :].copy()
        return out


def fine_response(
    plant: ModalPlant, modes: SampledModes, u: np.ndarray, w: np.ndarray, fs: float, oversample: int
) -> np.ndarray:
    """The sensor at the disturbance's fine rate, rebuilt after the loop from the applied ``u``.

    One :class:`FineResponse` pass over the whole run.

    Parameters
    ----------
    plant : ModalPlant
    modes : SampledModes
        ``plant`` sampled at ``fs`` with the loop's delay.
    u : ndarray
        The applied (DAC) control of each loop step, ``K`` values.
    w : ndarray
        The fine-rate disturbance, at least ``K * oversample + 1`` points.
    fs : float
        Loop rate, Hz.
    oversample : int
        Fine points per loop step.

    Returns
    -------
    ndarray, shape (K * oversample,)
        The sensor at ``t = j / (fs * oversample)``; ``[::oversample]`` is the sampled sensor.
    """
    return FineResponse(plant, modes, fs, oversample).advance(u, w)


@lazy_njit
def _fine_kernel(
    w, u, K, M, phr, phi_im, kr, ki, gar, gai, gbr, gbi, er, ei, pa, pb, Q, zr, zi, out
):  # pragma: no cover - compiled
    """The equations of :class:`FineResponse` over ``K`` loop steps; ``u`` starts with the
    ``m + 1`` controls held before them, ``zr + j zi`` is the modal state, read and left."""
    nm = phr.size
    for k in range(K):
        base = k * M
        ua = u[k]  # u[k - m - 1] of the run
        ub = u[k + 1]  # u[k - m]
        for j in range(M):
            acc = pa[j] * ua + pb[j] * ub
            for i in range(nm):
                acc += er[j, i] * zr[i] - ei[j, i] * zi[i]
            for m in range(j + 1):
                acc += Q[j, m] * w[base + m]
            out[base + j] = acc
        for i in range(nm):
            a = zr[i]
            b = zi[i]
            rr = gar[i] * ua + gbr[i] * ub
            ri = gai[i] * ua + gbi[i] * ub
            for m in range(M + 1):
                rr += kr[m, i] * w[base + m]
                ri += ki[m, i] * w[base + m]
            zr[i] = phr[i] * a - phi_im[i] * b + rr
            zi[i] = phi_im[i] * a + phr[i] * b + ri
