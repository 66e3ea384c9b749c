"""Continuous to sampled: the maps of ppftool's sampled loop, and sampled responses and poles.

This module owns the discretisations (every result a sampled
:class:`~ppftool.numerics.system.System`, ``dt`` set): the zero-order-hold plant, with a
computational delay when the real-time loop has one (:func:`zoh_with_delay`), and the zeros of its
sampled response; Tustin (``'bilinear'``, optionally prewarped at a chosen frequency) and the
other maps of a PPF filter (ZOH, matched pole-zero); the parallel filter bank of the thesis's C
loop (block-diagonal ``Ad`` of 2x2 blocks, stacked ``Bd``, side-by-side ``Cd``, one ``Dd``); the
frequency response of a sampled system and the equivalent s-plane poles of z-plane ones.
:mod:`ppftool.numerics.discrete_loop` closes the loop on them.

ZOH and Tustin are ``cont2discrete``'s own formulas (``scipy.linalg.expm`` of the augmented
matrix; the bilinear map as two ``scipy.linalg.solve``), written here rather than imported because
importing ``scipy.signal`` costs ``design`` and ``discretize`` about 1 s of start-up (it imports
``scipy.stats``); ``tests/test_sampling.py`` holds them to ``cont2discrete``, and the start-up rows
of ``make bench`` measure what it saves.
"""

import math
from collections.abc import Sequence

import numpy as np
import scipy.linalg

from ppftool.errors import ParameterError
from ppftool.numerics.statespace import (
    pole_frequency_damping,
    sampled_frequency_response,
    transmission_zeros,
)
from ppftool.numerics.system import System, as_system

#: How a PPF filter can be mapped to the z-plane (:func:`discrete_filter`).
FILTER_METHODS = ("tustin", "zoh", "matched")


def _check_fs(fs) -> float:
    if not (np.isfinite(fs) and fs > 0):
        raise ParameterError("fs", f"must be a positive sampling frequency in Hz (got {fs})")
    return float(fs)


def _sampled(matrices, dt: float, like: System) -> System:
    """A sampled System from (Ad, Bd, Cd, Dd), with the continuous system's port names."""
    return System(*matrices, dt=dt, inputs=like.inputs, outputs=like.outputs)


def _zoh_matrices(s: System, dt: float):
    """``cont2discrete(..., method='zoh')``: ``expm(dt [[A, B], [0, 0]])`` holds Ad and Bd."""
    n, m = s.B.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = s.A, s.B
    upper = scipy.linalg.expm(dt * augmented)[:n]
    return upper[:, :n], upper[:, n:], s.C, s.D


def _bilinear_matrices(s: System, dt: float):
    """``cont2discrete(..., method='bilinear')``, the generalised bilinear map with alpha = 1/2."""
    eye = np.eye(s.n_states)
    ima = eye - 0.5 * dt * s.A
    bd = scipy.linalg.solve(ima, dt * s.B)
    ad = scipy.linalg.solve(ima, eye + 0.5 * dt * s.A)
    cd = scipy.linalg.solve(ima.T, s.C.T).T
    return ad, bd, cd, s.D + 0.5 * (s.C @ bd)


# --------------------------------------------------------------------------------------------
# continuous -> sampled


def zoh(system, fs: float) -> System:
    """Zero-order-hold discretisation of a continuous system (as ``cont2discrete``'s ``'zoh'``).

    Parameters
    ----------
    system : System, control.StateSpace or (A, B, C, D)
        Continuous system.
    fs : float
        Sampling frequency, Hz.

    Returns
    -------
    System
        Sampled (``dt = 1 / fs``), with the system's port names.

    Examples
    --------
    >>> d = zoh(([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), fs=10.0)
    >>> bool(np.isclose(d.A[0, 0], np.exp(-0.1))), d.dt
    (True, 0.1)
    """
    s = as_system(system)
    fs = _check_fs(fs)
    dt = 1.0 / fs
    return _sampled(_zoh_matrices(s, dt), dt, s)


def tustin(system, fs: float, prewarp_hz: float | None = None) -> System:
    """Tustin (bilinear) discretisation, optionally prewarped to be exact at ``prewarp_hz``.

    Prewarping replaces ``s = (2/T)(z-1)/(z+1)`` by ``s = (w0 / tan(w0 T/2))(z-1)/(z+1)``, which is
    the plain bilinear map with the sample time ``T' = 2 tan(w0 T/2) / w0``; the result keeps
    ``dt = T``. python-control's ``sample_system(..., 'tustin', prewarp_frequency=w0)`` is the same.

    Parameters
    ----------
    system : System, control.StateSpace or (A, B, C, D)
        Continuous system.
    fs : float
        Sampling frequency, Hz.
    prewarp_hz : float, optional
        Frequency (Hz, below Nyquist) where the discrete response equals the continuous one.

    Returns
    -------
    System
        Sampled (``dt = 1 / fs``), with the system's port names.

    Examples
    --------
    >>> lowpass = ([[-10.0]], [[10.0]], [[1.0]], [[0.0]])  # 10 / (s + 10)
    >>> d = tustin(lowpass, fs=100.0, prewarp_hz=5.0)
    >>> s = 2j * np.pi * 5.0
    >>> bool(np.isclose(d.frequency_response([5.0])[0, 0, 0], 10 / (s + 10), rtol=1e-12))
    True
    """
    s = as_system(system)
    dt = 1.0 / _check_fs(fs)
    dt_map = dt
    if prewarp_hz is not None:
        if not (0 < prewarp_hz < fs / 2):
            raise ParameterError(
                "prewarp_hz",
                f"{prewarp_hz:g} Hz must lie between 0 and the Nyquist frequency {fs / 2:g} Hz",
            )
        w0 = 2 * np.pi * prewarp_hz
        dt_map = 2 * np.tan(w0 * dt / 2) / w0
    return _sampled(_bilinear_matrices(s, dt_map), dt, s)


def tustin_s(freq_hz, fs: float, prewarp_hz: float | None = None) -> np.ndarray:
    """The s at which a Tustin-discretised filter evaluates its continuous transfer function.

    On the unit circle ``z = exp(j w T)`` the bilinear map gives ``s = j (2/T') tan(w T / 2)``
    (``T'`` as in :func:`tustin`), so ``K_d(exp(j w T)) = K(tustin_s(f))`` exactly: a filter bank's
    sampled response costs one rational evaluation per frequency.

    Examples
    --------
    >>> round(float(tustin_s(25.0, fs=100.0).imag), 9)  # (2 / T) tan(pi / 4)
    200.0
    """
    dt = 1.0 / fs
    half = np.pi * np.asarray(freq_hz, dtype=float) * dt
    if prewarp_hz is None:
        return 2j / dt * np.tan(half)
    w0 = 2 * np.pi * prewarp_hz
    return 1j * w0 * np.tan(half) / np.tan(w0 * dt / 2)


def zoh_with_delay(plant, fs: float, delay: float = 0.0) -> System:
    """The ZOH plant, inputs ``[control, disturbance]``, with a computational delay on the control.

    With ``delay = 0`` this is :func:`zoh` (feedthrough ``D`` kept: the causal loop holds the
    inputs it needs). With ``delay = m + f > 0`` (``m`` whole, ``0 <= f < 1``) the control reaches
    the plant as in ``ppftool run`` (:func:`ppftool.numerics.modal_sampling.sample_modes`): over
    step k it holds ``u_{k-m-1}`` until ``kT + fT`` and ``u_{k-m}`` after, so::

        x_{k+1} = Ad x_k + Ga u_{k-m-1} + Gb u_{k-m} + Bw w_k
        Gb = int_0^{(1-f)T} e^{A t} dt Bu,   Ga = e^{A (1-f) T} int_0^{fT} e^{A t} dt Bu
        y_k     = C x_k + Du u_{k-m-1} + Dw w_{k-1}

    The past inputs are states (a delay line ``u_{k-1} .. u_{k-m-1}``, and ``w_{k-1}`` when
    ``Dw != 0``) and the returned system has ``D = 0``: the sensor sample depends on no input of
    its own step, which is the causal convention itself.

    Parameters
    ----------
    plant : System, control.StateSpace or (A, B, C, D)
        Continuous, one output (the sensor), inputs ``[control, disturbance]`` (a
        :class:`ppftool.numerics.plant.Plant`).
    fs : float
        Hz.
    delay : float
        Samples, >= 0.

    Returns
    -------
    System
        Sampled, inputs ``[control, disturbance]``.

    Examples
    --------
    >>> plant = ([[-1.0]], [[1.0, 0.5]], [[1.0]], [[0.0, 0.0]])
    >>> zoh_with_delay(plant, fs=10.0, delay=1.0).n_states  # the plant and u_{k-1}
    2
    """
    p = as_system(plant, "plant")
    if p.B.shape[1] != 2 or p.C.shape[0] != 1:
        raise ParameterError(
            "plant", f"needs inputs [control, disturbance] and one output (got {p.D.shape})"
        )
    if not (np.isfinite(delay) and delay >= 0):
        raise ParameterError("delay", f"must be a number of samples >= 0 (got {delay})")
    full = zoh(p, fs)
    if delay == 0:
        return full
    ts = 1.0 / fs
    m = int(math.floor(delay))
    f = float(delay - m)
    n = p.n_states
    Phi, Bw = full.A, full.B[:, [1]]
    Du, Dw = float(p.D[0, 0]), float(p.D[0, 1])
    control_path = System(p.A, p.B[:, [0]], np.zeros((1, n)), [[0.0]])
    if f > 0:
        after = zoh(control_path, 1.0 / ((1 - f) * ts))
        before = zoh(control_path, 1.0 / (f * ts))
        Gb, Ga = after.B, after.A @ before.B
    else:
        Gb, Ga = full.B[:, [0]], np.zeros((n, 1))
    # delay line q_j = u_{k-j}, j = 1 .. L; q_{m+1} only when something reads u_{k-m-1}
    L = m + int(f > 0 or Du != 0)
    held_w = Dw != 0
    N = n + L + int(held_w)
    A = np.zeros((N, N))
    B = np.zeros((N, 2))
    C = np.zeros((1, N))
    A[:n, :n] = Phi
    C[0, :n] = p.C[0]
    if m == 0:
        B[:n, [0]] = Gb
    else:
        A[:n, [n + m - 1]] = Gb
    if L > m:  # the state u_{k-m-1}
        A[:n, [n + m]] += Ga
        C[0, n + m] = Du
    if L > 0:
        B[n, 0] = 1.0
        for j in range(1, L):
            A[n + j, n + j - 1] = 1.0
    B[:n, [1]] = Bw
    if held_w:
        B[N - 1, 1] = 1.0
        C[0, N - 1] = Dw
    return System(A, B, C, np.zeros((1, 2)), ts, p.inputs, p.outputs)


def sampled_zeros(plant_d, control_input: int = 0) -> np.ndarray:
    """Zeros of the sampled control -> sensor response ``C (zI - Ad)^-1 Bd + D / z``.

    The feedthrough is seen one sample late (causal convention), so the held input is a state:
    ``[[Ad, Bd], [0, 0]]``, ``[0; 1]``, ``[C, D]``. Computed from the Rosenbrock pencil
    (:func:`ppftool.numerics.statespace.transmission_zeros`), never from polynomial roots.

    Examples
    --------
    >>> mode = ([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    >>> z = sampled_zeros(zoh(mode, fs=100.0))  # a relative degree of 2: one sampling zero
    >>> bool(abs(z[0] + 1) < 0.01)
    True
    """
    p = as_system(plant_d, "plant_d")
    A, C = p.A, p.C
    b = p.B[:, [control_input]]
    d = p.D[:, [control_input]]
    if np.any(d != 0):
        n = A.shape[0]
        A = np.block([[A, b], [np.zeros((1, n + 1))]])
        b = np.vstack([np.zeros((n, 1)), [[1.0]]])
        C = np.hstack([C, d])
    return transmission_zeros(A, b, C, np.zeros((1, 1)))


# --------------------------------------------------------------------------------------------
# the filter bank


def matched_filter(f, fs: float) -> System:
    """Matched pole-zero mapping of one PPF filter (Franklin, Powell & Workman, *Digital Control
    of Dynamic Systems*, 3rd ed., sec. 6.3.2).

    Poles ``z = exp(p T)``; both zeros at ``s = infinity`` map to ``z = -1`` and the DC gain is
    kept, so ``K(z) = g (1 + a1 + a0) / 4 * (z + 1)^2 / (z^2 + a1 z + a0)``. Written here because
    python-control's ``sample_system(..., 'matched')`` leaves the zeros at infinity, which adds two
    samples of delay to the filter. Realised in the controllable canonical form (the one
    ``scipy.signal.tf2ss`` gives).

    Parameters
    ----------
    f : ppftool.numerics.continuous_loop.PpfFilter
    fs : float
        Hz.
    """
    poles = np.exp(np.roots([1.0, 2 * f.zeta * f.omega, f.omega**2]) / fs)
    den = np.real(np.poly(poles))
    num = f.gain * den.sum() / 4.0 * np.array([1.0, 2.0, 1.0])
    # K(z) = b0 + (r1 z + r2) / (z^2 + a1 z + a0), r = num - b0 den
    remainder = num - num[0] * den
    A = np.array([[-den[1], -den[2]], [1.0, 0.0]])
    B = np.array([[1.0], [0.0]])
    C, D = remainder[None, 1:], np.array([[num[0]]])
    block = f.block()
    return System(A, B, C, D, 1.0 / fs, block.inputs, block.outputs)


def discrete_filter(f, fs: float, method: str = "tustin", prewarp: bool = False) -> System:
    """One PPF filter in the z-plane at ``fs``: ``tustin`` (as the thesis), ``zoh`` or ``matched``.

    Tustin and ZOH are :func:`tustin` and :func:`zoh` (``cont2discrete``'s formulas) on the
    filter's balanced 2x2 block (:meth:`ppftool.numerics.continuous_loop.PpfFilter.block`);
    ``prewarp`` (Tustin only) makes the filter exact at its own frequency.

    Returns
    -------
    System
        2 states, sensor in, filter output out (the design's sign not applied).
    """
    if method not in FILTER_METHODS:
        raise ParameterError(
            "method", f"must be one of {', '.join(FILTER_METHODS)} (got {method!r})"
        )
    if method == "tustin":
        return tustin(f.block(), fs, prewarp_hz=f.freq_hz if prewarp else None)
    if prewarp:
        raise ParameterError("prewarp", f"applies to method tustin only (got method {method})")
    if method == "zoh":
        return zoh(f.block(), fs)
    return matched_filter(f, fs)


def parallel(systems: Sequence) -> System:
    """Systems side by side on one input, outputs summed: the thesis's filter bank.

    ``A`` is block diagonal, ``B`` stacked, ``C`` side by side and ``D`` the sum, so the state of
    filter i is ``x[2i:2i+2]`` for 2x2 filters (``ppf_fltl.h``'s ``Afd11, Afd12, ...``).

    Parameters
    ----------
    systems : sequence of System (or anything :func:`~ppftool.numerics.system.as_system` takes)
        Sharing one sample time (or all continuous).
    """
    systems = [as_system(s, "systems") for s in systems]
    if not systems:
        raise ParameterError("systems", "parallel needs at least one system")
    dts = {s.dt for s in systems}
    if len(dts) != 1:
        raise ParameterError(
            "systems", f"parallel systems must share one sample time (got {sorted(dts, key=str)})"
        )
    return System(
        scipy.linalg.block_diag(*[s.A for s in systems]),
        np.vstack([s.B for s in systems]),
        np.hstack([s.C for s in systems]),
        sum(s.D for s in systems),
        systems[0].dt,
        systems[0].inputs,
        systems[0].outputs,
    )


def filter_bank(filters, fs: float, method: str = "tustin", prewarp: bool = False):
    """Each PPF filter mapped separately (:func:`discrete_filter`), and the bank in parallel.

    Returns
    -------
    blocks : tuple of System
        2 states each, in the filters' order.
    bank : System
        :func:`parallel` of the blocks: the thesis's ``x1..x2F`` bank, sensor in, the sum of the
        filters out (the design's sign not applied).

    Examples
    --------
    >>> from ppftool.numerics.continuous_loop import PpfFilter
    >>> blocks, bank = filter_bank([PpfFilter(30.0, 40.0, 0.2, 0.3)] * 2, fs=1000.0)
    >>> len(blocks), bank.n_states, bank.dt
    (2, 4, 0.001)
    """
    blocks = tuple(discrete_filter(f, fs, method, prewarp) for f in filters)
    return blocks, parallel(blocks)


# --------------------------------------------------------------------------------------------
# responses and poles


def frequency_response(system, freq_hz) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f dt)``, shape (F, outputs, inputs).

    :func:`ppftool.numerics.statespace.sampled_frequency_response` of a sampled system (what
    :meth:`ppftool.numerics.system.System.frequency_response` gives), for anything
    :func:`~ppftool.numerics.system.as_system` takes.

    Examples
    --------
    >>> d = System([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)  # 1 / (z - 0.5)
    >>> complex(frequency_response(d, [0.0])[0, 0, 0])
    (2+0j)
    """
    s = as_system(system)
    if s.dt is None:
        raise ParameterError("system", "a continuous system has no response on the unit circle")
    return sampled_frequency_response(s.A, s.B, s.C, s.D, freq_hz, s.dt)


def s_plane_equivalent(z, dt: float):
    """Equivalent continuous poles ``s = ln(z) / dt`` of discrete poles, and their Hz and damping.

    Returns
    -------
    s : ndarray of complex
        Principal logarithm over dt (poles at z = 0 map to -inf).
    freq_hz, zeta : ndarray
        ``|s| / 2 pi`` and ``-Re(s) / |s|``
        (:func:`ppftool.numerics.statespace.pole_frequency_damping`).

    Examples
    --------
    >>> s, f, zeta = s_plane_equivalent([np.exp(-0.1 + 1j)], dt=1.0)
    >>> complex(np.round(s[0], 12))
    (-0.1+1j)
    """
    z = np.asarray(z, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(z == 0, -np.inf, np.log(z) / dt)
    freq_hz, zeta = pole_frequency_damping(s)
    return s, freq_hz, zeta
