"""The sampled loop's numerics: the plant in modal form, its exact sampling, the loop kernel.

This module owns how ``ppftool run`` integrates the continuous truth plant between the samples of
the thesis's real-time loop (appendix B, PPF_T8.C). The plant is linear, so its sensor output
splits into the response to the disturbance and the response to the control input:

* the plant goes to modal partial-fraction form (:func:`modal_plant`): ``y = Du u + Dw w + Re sum_i
  s_i`` with ``s_i' = lam_i s_i + ru_i u + rw_i w``, one complex first-order state per pole pair
  (a real 2x2 rotation-scaling block in the kernel, so the loop runs in real arithmetic);
* the disturbance, a signal given at ``M`` times the loop rate with exact first-order hold (linear
  interpolation) between its points, is folded into one modal input per loop step and its sampled
  response computed once, before the loop (:func:`disturbance_response`);
* only the control path runs in the compiled per-sample loop (:func:`loop_kernel`): sample, ADC,
  ``u = sign (Cd x + Dd y)``, switch-on, saturation, DAC, ``x = Ad x + Bd y``, and the zero-order
  hold of ``u``, split at the computational delay's fraction of a sample, into the modal states;
* :func:`reference_loop` is the same equations as a plain numpy per-step loop (the test oracle and
  the benchmark's baseline), and :func:`fine_response` rebuilds the response at the disturbance's
  fine rate after the loop from the control it applied.

The three passes over time are compiled with numba (``cache=True``): each is a recursion along
time that numpy cannot vectorise, and per-mode ``scipy.signal.lfilter`` calls spend most of their
time allocating full-length complex temporaries.

The exact integrals over one interval (held and linear inputs on a first-order mode) use the
phi-functions ``phi1(mu) = (e^mu - 1) / mu`` and ``phi2(mu) = (e^mu - 1 - mu) / mu^2``
(:func:`phi_functions`), evaluated so that slow modes (``|mu|`` tiny) lose nothing to
cancellation.
"""

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit

from ppftool.errors import DataError
from ppftool.statespace import as_matrices, check_state_space

# Above this eigenvector condition number the plant is treated as defective (repeated poles
# without a full set of eigenvectors), which modal coordinates cannot represent accurately.
MAX_EIGENVECTOR_CONDITION = 1e10


@dataclass(frozen=True, eq=False)
class ModalPlant:
    """A continuous plant in modal partial-fraction form.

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


def modal_plant(A, B, C, D) -> ModalPlant:
    """The plant ``(A, B, C, D)`` (inputs ``[control, disturbance]``, one output) in modal form.

    The state matrix is balanced (``scipy.linalg.matrix_balance``, a diagonal similarity: the
    modal blocks' displacement and velocity differ in scale by ``omega``) before its
    eigen-decomposition. ``A`` need not be block diagonal (a smoothing filter couples into the
    modes), only diagonalizable.

    Raises
    ------
    DataError
        When ``A`` is defective or nearly so (repeated poles).

    Examples
    --------
    >>> p = modal_plant([[0.0, 1.0], [-4.0, -0.4]], [[0.0, 0.0], [1.0, 2.0]], [[1.0, 0.0]],
    ...                 [[0.0, 0.1]])
    >>> p.lam.round(4), p.d_disturbance
    (array([-0.2+1.99j]), 0.1)
    """
    A, B, C, D = as_matrices(A, B, C, D)
    check_state_space(A, B, C, D, 2, 1, "the plant [control, disturbance] -> sensor")
    n = A.shape[0]
    balanced, scale = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    scale = scale[0]
    lam, V = np.linalg.eig(balanced)
    cond = np.linalg.cond(V)
    if not np.isfinite(cond) or cond > MAX_EIGENVECTOR_CONDITION:
        raise DataError(
            f"the plant's A is defective or nearly so (eigenvector condition number {cond:.3g}):"
            " repeated poles cannot be simulated in modal form"
        )
    b_modal = np.linalg.solve(V, B / scale[:, None])
    c_modal = (C * scale[None, :]) @ V
    residues = c_modal[0][:, None] * b_modal  # (n, 2)
    # LAPACK returns exact conjugate pairs for a real matrix and exactly real eigenvalues
    upper = lam.imag > 0
    real = lam.imag == 0
    if 2 * np.count_nonzero(upper) + np.count_nonzero(real) != n:
        raise DataError("the plant's eigenvalues do not come in conjugate pairs")
    keep_lam = np.concatenate([lam[upper], lam[real].real.astype(complex)])
    keep_res = np.concatenate([2 * residues[upper], residues[real].real.astype(complex)])
    used = np.any(keep_res != 0, axis=1)
    return ModalPlant(
        lam=keep_lam[used],
        r_control=keep_res[used, 0],
        r_disturbance=keep_res[used, 1],
        d_control=float(D[0, 0]),
        d_disturbance=float(D[0, 1]),
    )


def phi_functions(mu):
    """``e^mu``, ``phi1(mu) = (e^mu - 1) / mu`` and ``phi2(mu) = (e^mu - 1 - mu) / mu^2``.

    For complex arrays, accurate near ``mu = 0`` (a Taylor series for ``|mu| < 1/2``, where the
    closed forms cancel); ``phi1(0) = 1``, ``phi2(0) = 1/2``. These are the phi-functions of
    exponential integrators (Hochbruck & Ostermann 2010, Acta Numerica 19, eq. 2.10); scipy has
    none, and ``scipy.linalg.expm`` of the equivalent augmented 3x3 matrices (Van Loan 1978) is
    far slower for the same numbers.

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


def _hold(lam, duration):
    """``int_0^duration e^{lam s} ds`` per mode: the response of a mode to a unit held input."""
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
    """
    ts = 1.0 / fs
    whole = int(np.floor(delay))
    frac = float(delay - whole)
    lam = plant.lam
    phi = np.exp(lam * ts)
    after = ts * (1.0 - frac)
    gamma_b = plant.r_control * _hold(lam, after)
    gamma_a = plant.r_control * np.exp(lam * after) * _hold(lam, ts * frac)
    return SampledModes(phi, gamma_a, gamma_b, whole, frac)


def foh_weights(lam, h: float, intervals: int) -> np.ndarray:
    """Weights of the fine points in a modal state after ``intervals`` first-order-hold steps.

    Over one interval ``h`` with ``w`` linear from ``w0`` to ``w1``, a unit-residue mode gains
    ``h (phi1 - phi2) w0 + h phi2 w1`` (``mu = lam h``); after ``J`` intervals from rest its
    state is ``sum_{l=0..J} q_l w_l``.

    Returns
    -------
    ndarray of complex, shape (intervals + 1, modes)
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=complex))
    e, p1, p2 = phi_functions(lam * h)
    first, second = h * (p1 - p2), h * p2  # weights of an interval's start and end points
    powers = e[None, :] ** np.arange(intervals)[::-1, None]  # e^{mu (J-1-l)}, l = 0..J-1
    q = np.zeros((intervals + 1, lam.size), dtype=complex)
    q[:-1] += powers * first
    q[1:] += powers * second
    return q


def disturbance_response(
    plant: ModalPlant, w: np.ndarray, fs: float, oversample: int, n_samples: int
) -> np.ndarray:
    """The sensor's response to the disturbance alone at the loop's sample instants.

    The ``M + 1`` fine points of each loop step are folded into one input per mode (weights
    :func:`foh_weights`) and the modal recursion ``s[k+1] = e^{lam T} s[k] + r[k]`` run over
    them in one compiled pass (:func:`_disturbance_kernel`); the same sums through
    ``scipy.signal.lfilter``, one mode at a time, cost several times more here, most of it in
    the full-length complex temporaries.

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
    """
    M, K = oversample, n_samples
    w = np.ascontiguousarray(w, dtype=float)
    if w.size < K * M + 1:
        raise ValueError(f"w has {w.size} points, {K * M + 1} needed")
    used = plant.r_disturbance != 0
    kappa = foh_weights(plant.lam[used], 1.0 / (fs * M), M) * plant.r_disturbance[used]
    phi = np.exp(plant.lam[used] / fs)
    y = np.empty(K)
    _disturbance_kernel(
        w,
        M,
        np.ascontiguousarray(phi.real),
        np.ascontiguousarray(phi.imag),
        np.ascontiguousarray(kappa.real),
        np.ascontiguousarray(kappa.imag),
        float(plant.d_disturbance),
        y,
    )
    return y


@njit(cache=True)
def _disturbance_kernel(w, M, phr, phi_im, kr, ki, dw, y_out):  # pragma: no cover - compiled
    """``y[k] = Dw w[kM] + Re sum s[k]``, ``s[k+1] = phi s[k] + sum_l kappa_l w[kM+l]``."""
    nm = phr.size
    zr = np.zeros(nm)
    zi = np.zeros(nm)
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


@dataclass(frozen=True)
class Converters:
    """The converters and limits of the loop, in the kernel's terms (0 or inf = ideal / none).

    Attributes
    ----------
    adc_step : float
        Sensor volts per ADC code (0 = ideal).
    adc_lo, adc_hi : float
        Lowest and highest ADC codes.
    saturation : float
        ``|u|`` limit, V (``inf`` = none).
    dac_scale, dac_offset, dac_max : float
        ``code = round(dac_scale u + dac_offset)`` clipped to ``0..dac_max`` (``dac_scale`` 0 =
        ideal).
    """

    adc_step: float = 0.0
    adc_lo: float = 0.0
    adc_hi: float = 0.0
    saturation: float = np.inf
    dac_scale: float = 0.0
    dac_offset: float = 0.0
    dac_max: float = 0.0


@njit(cache=True)
def loop_kernel(
    phr,
    phi_im,
    gar,
    gai,
    gbr,
    gbi,
    du,
    Ad,
    Bd,
    Cd,
    Dd,
    sign,
    yd,
    noise,
    adc_step,
    adc_lo,
    adc_hi,
    saturation,
    dac_scale,
    dac_offset,
    dac_max,
    k_on,
    m_delay,
    bound,
    y_out,
    u_out,
    ytrue_out,
):  # pragma: no cover - compiled
    """The compiled per-sample loop (the equations of :func:`reference_loop`).

    Modal states are kept as real and imaginary parts, i.e. 2x2 rotation-scaling blocks
    ``[[phr, -phi_im], [phi_im, phr]]``. Returns ``(steps done, samples clipped, diverged)``.
    """
    nm = phr.size
    nc = Bd.size
    K = yd.size
    zr = np.zeros(nm)
    zi = np.zeros(nm)
    x = np.zeros(nc)
    xn = np.zeros(nc)
    has_noise = noise.size > 0
    has_a = False
    for i in range(nm):
        if gar[i] != 0.0 or gai[i] != 0.0:
            has_a = True
    n_sat = 0
    for k in range(K):
        # 1. sample: the sensor sees the input held since the previous step
        ia = k - m_delay - 1
        ua = u_out[ia] if ia >= 0 else 0.0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        i = 0
        while i + 4 <= nm:
            s0 += zr[i]
            s1 += zr[i + 1]
            s2 += zr[i + 2]
            s3 += zr[i + 3]
            i += 4
        while i < nm:
            s0 += zr[i]
            i += 1
        ytrue = yd[k] + ((s0 + s1) + (s2 + s3)) + du * ua
        ym = ytrue
        if has_noise:
            ym += noise[k]
        if adc_step > 0.0:
            code = np.floor(ym / adc_step + 0.5)
            if code > adc_hi:
                code = adc_hi
            elif code < adc_lo:
                code = adc_lo
            ym = code * adc_step
        # 2. control
        v = Dd * ym
        for j in range(nc):
            v += Cd[j] * x[j]
        v = sign * v
        diverged = not (abs(ytrue) <= bound and abs(v) <= bound)
        if k < k_on:
            v = 0.0
        clipped = False
        if v > saturation:
            v = saturation
            clipped = True
        elif v < -saturation:
            v = -saturation
            clipped = True
        if dac_scale > 0.0:
            code = np.floor(dac_scale * v + dac_offset + 0.5)
            if code > dac_max:
                code = dac_max
                clipped = True
            elif code < 0.0:
                code = 0.0
                clipped = True
            v = (code - dac_offset) / dac_scale
        if clipped:
            n_sat += 1
        y_out[k] = ym
        u_out[k] = v
        ytrue_out[k] = ytrue
        if diverged:
            return k + 1, n_sat, True
        # 3. controller state
        for j in range(nc):
            acc = Bd[j] * ym
            for m in range(nc):
                acc += Ad[j, m] * x[m]
            xn[j] = acc
        for j in range(nc):
            x[j] = xn[j]
        # 4. the held (and delayed) control into the plant over the step
        ib = k - m_delay
        ub = u_out[ib] if ib >= 0 else 0.0
        if has_a:
            for i in range(nm):
                a = zr[i]
                b = zi[i]
                zr[i] = phr[i] * a - phi_im[i] * b + gar[i] * ua + gbr[i] * ub
                zi[i] = phi_im[i] * a + phr[i] * b + gai[i] * ua + gbi[i] * ub
        else:
            for i in range(nm):
                a = zr[i]
                b = zi[i]
                zr[i] = phr[i] * a - phi_im[i] * b + gbr[i] * ub
                zi[i] = phi_im[i] * a + phr[i] * b + gbi[i] * ub
    return K, n_sat, False


def reference_loop(
    phr,
    phi_im,
    gar,
    gai,
    gbr,
    gbi,
    du,
    Ad,
    Bd,
    Cd,
    Dd,
    sign,
    yd,
    noise,
    adc_step,
    adc_lo,
    adc_hi,
    saturation,
    dac_scale,
    dac_offset,
    dac_max,
    k_on,
    m_delay,
    bound,
    y_out,
    u_out,
    ytrue_out,
):
    """The loop's equations as a plain numpy per-step loop; same arguments as :func:`loop_kernel`.

    Per step ``k`` (PPF_T8.C's order: the ADC reads before the DAC writes)::

        y    = y_d[k] + Re sum_i s_i + Du u[k-m-1]      sensor, held input before the sample
        y    = ADC(y + noise[k])                        round to the code, clip to the range
        u    = sign (Cd x + Dd y);  0 when k < k_on;  clip to +-saturation;  DAC(u)
                                                        (a sample is "clipped" by either limit)
        x    = Ad x + Bd y
        s    = phi s + gamma_a u[k-m-1] + gamma_b u[k-m]
    """
    z = np.zeros(phr.size, dtype=complex)
    phi = phr + 1j * phi_im
    ga = gar + 1j * gai
    gb = gbr + 1j * gbi
    x = np.zeros(Bd.size)
    n_sat = 0
    for k in range(yd.size):
        ua = u_out[k - m_delay - 1] if k - m_delay - 1 >= 0 else 0.0
        ytrue = yd[k] + z.real.sum() + du * ua
        ym = ytrue + (noise[k] if noise.size else 0.0)
        if adc_step > 0:
            ym = np.clip(np.floor(ym / adc_step + 0.5), adc_lo, adc_hi) * adc_step
        v = sign * (Cd @ x + Dd * ym)
        diverged = not (abs(ytrue) <= bound and abs(v) <= bound)
        if k < k_on:
            v = 0.0
        clipped = abs(v) > saturation
        v = float(np.clip(v, -saturation, saturation))
        if dac_scale > 0:
            code = np.floor(dac_scale * v + dac_offset + 0.5)
            clipped = clipped or not 0.0 <= code <= dac_max
            v = (np.clip(code, 0.0, dac_max) - dac_offset) / dac_scale
        n_sat += clipped
        y_out[k], u_out[k], ytrue_out[k] = ym, v, ytrue
        if diverged:
            return k + 1, n_sat, True
        x = Ad @ x + Bd * ym
        ub = u_out[k - m_delay] if k - m_delay >= 0 else 0.0
        z = phi * z + ga * ua + gb * ub
    return yd.size, n_sat, False


def kernel_arguments(
    plant: ModalPlant,
    modes: SampledModes,
    Ad,
    Bd,
    Cd,
    Dd,
    sign: float,
    yd: np.ndarray,
    noise: np.ndarray,
    converters: Converters,
    k_on: int,
    bound: float,
):
    """The argument tuple of :func:`loop_kernel` / :func:`reference_loop` (outputs allocated).

    Only modes the control reaches take part; the kernel's ``y_out, u_out, ytrue_out`` are the
    last three entries.
    """
    used = plant.r_control != 0
    K = yd.size
    f64 = np.float64

    def real(a):
        return np.ascontiguousarray(np.real(a), dtype=f64)

    def imag(a):
        return np.ascontiguousarray(np.imag(a), dtype=f64)

    phi, ga, gb = modes.phi[used], modes.gamma_a[used], modes.gamma_b[used]
    c = converters
    return (
        real(phi),
        imag(phi),
        real(ga),
        imag(ga),
        real(gb),
        imag(gb),
        f64(plant.d_control),
        np.ascontiguousarray(np.atleast_2d(Ad), dtype=f64),
        np.ascontiguousarray(np.ravel(Bd), dtype=f64),
        np.ascontiguousarray(np.ravel(Cd), dtype=f64),
        f64(np.ravel(Dd)[0]),
        f64(sign),
        np.ascontiguousarray(yd, dtype=f64),
        np.ascontiguousarray(noise, dtype=f64),
        f64(c.adc_step),
        f64(c.adc_lo),
        f64(c.adc_hi),
        f64(c.saturation),
        f64(c.dac_scale),
        f64(c.dac_offset),
        f64(c.dac_max),
        np.int64(k_on),
        np.int64(modes.delay_whole),
        f64(bound),
        np.zeros(K),
        np.zeros(K),
        np.zeros(K),
    )


def fine_response(
    plant: ModalPlant, modes: SampledModes, u: np.ndarray, w: np.ndarray, fs: float, oversample: int
) -> np.ndarray:
    """The sensor at the disturbance's fine rate, rebuilt after the loop from the applied ``u``.

    Within loop step ``k`` the state at fine instant ``tau_j = j h`` is ``e^{lam tau_j} s[k]``
    plus the held control's share (switching at the delay's fraction) and the first-order-hold
    disturbance's share since ``kT``; at a fine instant on the switch the sensor sees the input
    held before it, as at a sample. One compiled pass (:func:`_fine_kernel`).

    Parameters
    ----------
    plant, modes : ModalPlant, SampledModes
    u : ndarray
        The applied (DAC) control of each loop step, ``K`` values.
    w : ndarray
        The fine-rate disturbance, at least ``K * oversample + 1`` points.
    fs, oversample : float, int

    Returns
    -------
    ndarray, shape (K * oversample,)
        The sensor at ``t = j / (fs * oversample)``; ``[::oversample]`` is the sampled sensor.
    """
    M = oversample
    u = np.ascontiguousarray(u, dtype=float)
    w = np.ascontiguousarray(w, dtype=float)
    K = u.size
    if w.size < K * M + 1:
        raise ValueError(f"w has {w.size} points, {K * M + 1} needed")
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
            Pa[j] = _hold(lam, tau[j])
        else:
            Pa[j] = np.exp(lam * (tau[j] - switch)) * _hold(lam, switch)
            Pb[j] = _hold(lam, tau[j] - switch)
    pa = (Pa * plant.r_control).real.sum(axis=1) + plant.d_control * before
    pb = (Pb * plant.r_control).real.sum(axis=1) + plant.d_control * ~before
    # disturbance over the first j fine intervals of a step: Q[j, l] weighs w[kM + l]
    Q = np.zeros((M, M + 1))
    for j in range(1, M):
        Q[j, : j + 1] = (foh_weights(lam, h, j) * plant.r_disturbance).real.sum(axis=1)
    Q[np.arange(M), np.arange(M)] += plant.d_disturbance
    kappa = foh_weights(lam, h, M) * plant.r_disturbance[None, :]
    out = np.empty(K * M)

    def c(a):
        return np.ascontiguousarray(a)

    _fine_kernel(
        w,
        u,
        M,
        modes.delay_whole,
        c(modes.phi.real),
        c(modes.phi.imag),
        c(kappa.real),
        c(kappa.imag),
        c(modes.gamma_a.real),
        c(modes.gamma_a.imag),
        c(modes.gamma_b.real),
        c(modes.gamma_b.imag),
        c(E.real),
        c(E.imag),
        c(pa),
        c(pb),
        c(Q),
        out,
    )
    return out


@njit(cache=True)
def _fine_kernel(
    w, u, M, m_delay, phr, phi_im, kr, ki, gar, gai, gbr, gbi, er, ei, pa, pb, Q, out
):  # pragma: no cover - compiled
    """The equations of :func:`fine_response`, one loop step at a time."""
    nm = phr.size
    zr = np.zeros(nm)
    zi = np.zeros(nm)
    for k in range(u.size):
        base = k * M
        ia = k - m_delay - 1
        ib = k - m_delay
        ua = u[ia] if ia >= 0 else 0.0
        ub = u[ib] if ib >= 0 else 0.0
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


def loop_spectral_radius(
    plant: ModalPlant, modes: SampledModes, Ad, Bd, Cd, Dd, sign: float
) -> float:
    """Spectral radius of the loop the kernel runs, linearised (no clipping, ideal converters).

    State ``[Re s, Im s, x, u[k-1], ..., u[k-m-1]]`` over the modes the control reaches; the
    plant's other modes are open-loop poles the loop cannot move. Below 1: the linear loop is
    stable. A loop above 1 diverges unless clipping (saturation, converter ranges) bounds it in a
    limit cycle, which is why :func:`ppftool.run.simulate` reports it beside divergence.
    """
    used = plant.r_control != 0
    phi, ga, gb = modes.phi[used], modes.gamma_a[used], modes.gamma_b[used]
    nm, m = phi.size, modes.delay_whole
    Ad = np.atleast_2d(np.asarray(Ad, dtype=float))
    Bd, Cd = np.ravel(Bd).astype(float), np.ravel(Cd).astype(float)
    dd = float(np.ravel(Dd)[0])
    nc = Bd.size
    ix, ip = 2 * nm, 2 * nm + nc  # offsets of x and of the past inputs p_j = u[k-j], j=1..m+1
    N = ip + m + 1
    y_row = np.zeros(N)  # y_k = Re sum s + Du u[k-m-1]
    y_row[:nm] = 1.0
    y_row[ip + m] += plant.d_control
    u_row = sign * dd * y_row  # u_k = sign (Cd x + Dd y)
    u_row[ix:ip] += sign * Cd
    ua = np.zeros(N)
    ua[ip + m] = 1.0
    ub = u_row if m == 0 else np.eye(N)[ip + m - 1]
    T = np.zeros((N, N))
    T[:nm, :nm] = np.diag(phi.real)
    T[:nm, nm:ix] = -np.diag(phi.imag)
    T[nm:ix, :nm] = np.diag(phi.imag)
    T[nm:ix, nm:ix] = np.diag(phi.real)
    T[:nm] += np.outer(ga.real, ua) + np.outer(gb.real, ub)
    T[nm:ix] += np.outer(ga.imag, ua) + np.outer(gb.imag, ub)
    T[ix:ip, ix:ip] = Ad
    T[ix:ip] += np.outer(Bd, y_row)
    T[ip] = u_row
    for j in range(1, m + 1):
        T[ip + j, ip + j - 1] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(T))))
