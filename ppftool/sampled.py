"""The sampled PPF loop: ZOH plant, Tustin filters, and the causal closed loop they form.

This module owns discrete-time state space: the zero-order-hold plant
(``scipy.signal.cont2discrete`` ``'zoh'``), Tustin filters (``'bilinear'``, optionally prewarped at
a chosen frequency), the parallel filter bank of the thesis's C loop (block-diagonal ``Ad`` of 2x2
blocks, stacked ``Bd``, side-by-side ``Cd``, one ``Dd``), and the causal closed loop of the two with
its eigenvalues, equivalent s-plane poles, gain margin and disturbance-to-sensor response.

The causal convention (the thesis's PPF_T8.C loop)
---------------------------------------------------
At sample ``k`` the ADC reads the sensor *before* the DAC writes: ``y_k`` sees, through the plant's
feedthrough ``D``, the inputs held by the zero-order hold since step ``k - 1``, never the ``u_k``
about to be computed from it::

    y_k     = C x_k + D h_k                 h_k = inputs held since step k-1 (u_{k-1}, w_{k-1})
    u_k     = sign * (Cc xc_k + Dc y_k)     the controller, its feedthrough Dc included
    x_{k+1} = Ad x_k + Bd [u_k; w_k]        ZOH plant
    xc_{k+1}= Ac xc_k + Bc y_k
    h_{k+1} = [u_k; w_k]

so the loop has no algebraic loop and its matrix is affine in a common scale of the controller
output. Every plant input, the disturbance ``w`` too, is held between samples; the held inputs are
states only for the inputs whose feedthrough is non-zero (otherwise they are unobservable poles at
z = 0 and are left out).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.signal import cont2discrete

from ppftool.rootlocus import discrete_stable, stability_limit
from ppftool.statespace import as_matrices, pole_frequency_damping


@dataclass(frozen=True, eq=False)
class DiscreteStateSpace:
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``, sampled every ``dt`` seconds."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float

    @property
    def fs(self) -> float:
        """Sampling frequency, Hz."""
        return 1.0 / self.dt

    @property
    def n_states(self) -> int:
        return self.A.shape[0]


def _check_fs(fs):
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"{fs=} must be a positive sampling frequency in Hz")


def zoh(A, B, C, D, fs: float) -> DiscreteStateSpace:
    """Zero-order-hold discretisation of a continuous system (``cont2discrete``, ``'zoh'``).

    Examples
    --------
    >>> d = zoh([[-1.0]], [[1.0]], [[1.0]], [[0.0]], fs=10.0)
    >>> round(float(d.A[0, 0]), 12) == round(float(np.exp(-0.1)), 12)
    True
    """
    _check_fs(fs)
    Ad, Bd, Cd, Dd, dt = cont2discrete(as_matrices(A, B, C, D), 1.0 / fs, method="zoh")
    return DiscreteStateSpace(Ad, Bd, Cd, Dd, float(dt))


def tustin(A, B, C, D, fs: float, prewarp_hz: float | None = None) -> DiscreteStateSpace:
    """Tustin (bilinear) discretisation, optionally prewarped to be exact at ``prewarp_hz``.

    Prewarping replaces ``s = (2/T)(z-1)/(z+1)`` by ``s = (w0 / tan(w0 T/2))(z-1)/(z+1)``, which is
    the plain bilinear map with the sample time ``T' = 2 tan(w0 T/2) / w0``; the result keeps
    ``dt = T``. python-control's ``sample_system(..., 'tustin', prewarp_frequency=w0)`` is the same.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous system.
    fs : float
        Sampling frequency, Hz.
    prewarp_hz : float, optional
        Frequency (Hz, below Nyquist) where the discrete response equals the continuous one.
    """
    _check_fs(fs)
    dt = 1.0 / fs
    dt_map = dt
    if prewarp_hz is not None:
        if not (0 < prewarp_hz < fs / 2):
            raise ValueError(
                f"{prewarp_hz=} must lie between 0 and the Nyquist frequency {fs / 2:g} Hz"
            )
        w0 = 2 * np.pi * prewarp_hz
        dt_map = 2 * np.tan(w0 * dt / 2) / w0
    Ad, Bd, Cd, Dd, _ = cont2discrete(as_matrices(A, B, C, D), dt_map, method="bilinear")
    return DiscreteStateSpace(Ad, Bd, Cd, Dd, dt)


def tustin_s(freq_hz, fs: float, prewarp_hz: float | None = None) -> np.ndarray:
    """The s at which a Tustin-discretised filter evaluates its continuous transfer function.

    On the unit circle ``z = exp(j w T)`` the bilinear map gives ``s = j (2/T') tan(w T / 2)``
    (``T'`` as in :func:`tustin`), so ``K_d(exp(j w T)) = K(tustin_s(f))`` exactly: a filter bank's
    sampled response costs one rational evaluation per frequency.
    """
    dt = 1.0 / fs
    half = np.pi * np.asarray(freq_hz, dtype=float) * dt
    if prewarp_hz is None:
        return 2j / dt * np.tan(half)
    w0 = 2 * np.pi * prewarp_hz
    return 1j * w0 * np.tan(half) / np.tan(w0 * dt / 2)


def parallel(systems: Sequence[DiscreteStateSpace]) -> DiscreteStateSpace:
    """Systems side by side on one input, outputs summed: the thesis's filter bank.

    ``A`` is block diagonal, ``B`` stacked, ``C`` side by side and ``D`` the sum, so the state of
    filter i is ``x[2i:2i+2]`` for 2x2 filters (``ppf_fltl.h``'s ``Afd11, Afd12, ...``).
    """
    if not systems:
        raise ValueError("parallel needs at least one system")
    dts = {s.dt for s in systems}
    if len(dts) != 1:
        raise ValueError(f"parallel systems must share one sample time (got {sorted(dts)})")
    return DiscreteStateSpace(
        scipy.linalg.block_diag(*[s.A for s in systems]),
        np.vstack([s.B for s in systems]),
        np.hstack([s.C for s in systems]),
        sum(s.D for s in systems),
        systems[0].dt,
    )


def frequency_response(system: DiscreteStateSpace, freq_hz) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f dt)``, shape (F, outputs, inputs).

    One LU solve per frequency (``numpy.linalg.solve`` on the stacked pencils): exact for any
    ``A``, defective or not, which the closed loop near a coalescence can be.
    """
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    z = np.exp(2j * np.pi * f * system.dt)
    n = system.n_states
    if n == 0:
        return np.broadcast_to(system.D, (f.size, *system.D.shape)).astype(complex)
    pencil = z[:, None, None] * np.eye(n) - system.A[None, :, :]
    x = np.linalg.solve(
        pencil, np.broadcast_to(system.B.astype(complex), (f.size, *system.B.shape))
    )
    return system.C[None, :, :] @ x + system.D[None, :, :]


def s_plane_equivalent(z, dt: float):
    """Equivalent continuous poles ``s = ln(z) / dt`` of discrete poles, and their Hz and damping.

    Returns
    -------
    s : ndarray of complex
        Principal logarithm over dt (poles at z = 0 map to -inf).
    freq_hz, zeta : ndarray
        ``|s| / 2 pi`` and ``-Re(s) / |s|`` (:func:`ppftool.statespace.pole_frequency_damping`).
    """
    z = np.asarray(z, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(z == 0, -np.inf, np.log(z) / dt)
    freq_hz, zeta = pole_frequency_damping(s)
    return s, freq_hz, zeta


@dataclass(frozen=True, eq=False)
class CausalLoop:
    """The causal sampled closed loop (module docstring), affine in a scale of the controller.

    State ``[x (plant), xc (controller), h (held inputs with feedthrough)]``; the loop matrix at
    scale ``a`` (every filter gain multiplied by ``a``) is ``A0 + a E``. The exogenous input is
    the disturbance, the output the sensor sample ``y_k``.

    Attributes
    ----------
    A0, E : ndarray
        Loop matrix at zero controller output and its derivative with respect to the scale.
    B, C : ndarray
        Disturbance input column and sensor output row of the loop (no feedthrough: the sensor
        sees the disturbance through the plant's states and the held input only).
    dt : float
        Sample time, s.
    n_plant, n_controller : int
        State counts of the plant and the controller (the rest are held inputs).
    """

    A0: np.ndarray
    E: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt: float
    n_plant: int
    n_controller: int

    def matrix(self, scale: float = 1.0) -> np.ndarray:
        """Loop matrix with every filter gain multiplied by ``scale``."""
        return self.A0 + scale * self.E

    def eigenvalues(self, scale: float = 1.0) -> np.ndarray:
        return np.linalg.eigvals(self.matrix(scale))

    def max_abs_eigenvalue(self, scale: float = 1.0) -> float:
        """Spectral radius: below 1 means stable."""
        return float(np.max(np.abs(self.eigenvalues(scale))))

    def gain_margin(self) -> float:
        """The factor all gains can be scaled by before a pole leaves the unit circle."""
        return stability_limit(self.matrix, discrete_stable)

    def system(self, scale: float = 1.0) -> DiscreteStateSpace:
        """The loop as a disturbance -> sensor system."""
        return DiscreteStateSpace(self.matrix(scale), self.B, self.C, np.zeros((1, 1)), self.dt)

    def frequency_response(self, freq_hz, scale: float = 1.0) -> np.ndarray:
        """Disturbance -> sensor response at the given frequencies, shape (F,)."""
        return frequency_response(self.system(scale), freq_hz)[:, 0, 0]


def causal_loop(
    plant: DiscreteStateSpace,
    controller: DiscreteStateSpace,
    sign: float = 1.0,
    *,
    control_input: int = 0,
    disturbance_input: int | None = None,
) -> CausalLoop:
    """Close the sampled loop ``u_k = sign * controller(y_k)`` with the causal convention.

    Parameters
    ----------
    plant : DiscreteStateSpace
        ZOH plant with one output (the sensor) and the control (and disturbance) inputs.
    controller : DiscreteStateSpace
        Single-input single-output controller (sensor -> actuator), e.g. a Tustin filter bank.
    sign : float
        Applied to the controller's output (PPF: the sign that makes the DC loop gain positive).
    control_input, disturbance_input : int
        Columns of ``plant.B`` / ``plant.D``; the disturbance defaults to the control input
        (a disturbance entering with the actuator).

    Returns
    -------
    CausalLoop
    """
    if abs(plant.dt - controller.dt) > 1e-12 * plant.dt:
        raise ValueError(f"plant dt={plant.dt} and controller dt={controller.dt} differ")
    if plant.C.shape[0] != 1 or controller.B.shape[1] != 1 or controller.C.shape[0] != 1:
        raise ValueError("causal_loop closes a single-input single-output loop")
    w_col = control_input if disturbance_input is None else disturbance_input
    Ad, C = plant.A, plant.C
    Bu, Bw = plant.B[:, [control_input]], plant.B[:, [w_col]]
    Du, Dw = plant.D[:, [control_input]], plant.D[:, [w_col]]
    Ac, Bc, Cc, Dc = controller.A, controller.B, controller.C, controller.D
    n, nc = Ad.shape[0], Ac.shape[0]
    # held inputs that the sensor sees: the control's and, when it is a separate input, the
    # disturbance's, each only when its feedthrough is non-zero
    separate = w_col != control_input
    held_u = bool(np.any(Du != 0))
    held_w = separate and bool(np.any(Dw != 0))
    nh = int(held_u) + int(held_w)
    N = n + nc + nh
    iu, iw = n + nc, n + nc + int(held_u)

    # y_k = Cy X_k ; u_k = scale * sign * (Cc xc_k + Dc y_k) = scale * sign * r X_k
    Cy = np.zeros((1, N))
    Cy[:, :n] = C
    if held_u:
        Cy[0, iu] = Du[0, 0]
    if held_w:
        Cy[0, iw] = Dw[0, 0]
    r = Dc @ Cy
    r[:, n : n + nc] += Cc
    A0 = np.zeros((N, N))
    A0[:n, :n] = Ad
    A0[n : n + nc, :] = Bc @ Cy
    A0[n : n + nc, n : n + nc] += Ac
    bu = np.zeros((N, 1))
    bu[:n] = Bu
    if held_u:
        bu[iu, 0] = 1.0
    E = sign * (bu @ r)
    B = np.zeros((N, 1))
    B[:n] = Bw
    if held_w:
        B[iw, 0] = 1.0
    elif not separate and held_u:
        B[iu, 0] = 1.0  # the disturbance adds to the held control input
    return CausalLoop(A0, E, B, Cy, plant.dt, n, nc)


def plant_response(
    plant: DiscreteStateSpace,
    freq_hz,
    *,
    control_input: int = 0,
    disturbance_input: int | None = None,
):
    """Sampled control -> sensor and disturbance -> sensor responses, causal convention.

    Each is ``C (zI - Ad)^-1 Bd + D z^-1`` (the feedthrough sees the input held since the last
    sample). With a controller's response ``K`` the loop's disturbance -> sensor response is then
    :func:`closed_loop_response`, the same as :meth:`CausalLoop.frequency_response`.

    Returns
    -------
    control, disturbance : ndarray of complex, shape (F,)
    """
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    w_col = control_input if disturbance_input is None else disturbance_input
    columns = [control_input, w_col]
    states = DiscreteStateSpace(plant.A, plant.B[:, columns], plant.C, np.zeros((1, 2)), plant.dt)
    G = frequency_response(states, f)[:, 0, :]
    delay = np.exp(-2j * np.pi * f * plant.dt)
    G = G + plant.D[0, columns][None, :] * delay[:, None]
    return G[:, 0], G[:, 1]


def closed_loop_response(plant_control, plant_disturbance, controller, sign: float = 1.0):
    """Disturbance -> sensor response of the positive-feedback loop from open-loop responses.

    ``T = P_yw / (1 - sign P_yu K)`` with ``u = sign K y``.
    """
    return plant_disturbance / (1.0 - sign * plant_control * controller)
