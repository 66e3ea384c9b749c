"""The causal sampled PPF loop: a ZOH plant and a sampled controller closed as PPF_T8.C did.

This module owns the closed loop of a sampled plant and controller (both sampled
:class:`~ppftool.numerics.system.System` s, from :mod:`ppftool.numerics.sampling`): its matrix,
affine in a common scale of the controller output, its eigenvalues, gain margin and
disturbance-to-sensor response, the same response by loop algebra from open-loop responses, and
the sampled loop of a design (ZOH plant, Tustin filters).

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

import weakref
from dataclasses import dataclass, replace

import numpy as np

from ppftool.errors import ParameterError
from ppftool.numerics.rootlocus import discrete_stable, stability_limit
from ppftool.numerics.sampling import filter_bank, frequency_response, zoh
from ppftool.numerics.secular import (
    STRUCTURED_FROM_STATES,
    PoleChannel,
    RankOneLoop,
    block_coefficients,
)
from ppftool.numerics.statespace import MODAL_CONDITION, modal_form
from ppftool.numerics.system import System, as_system

# --------------------------------------------------------------------------------------------
# the causal loop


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
    structured : RankOneLoop or None
        The same loop from the plant channel's partial fractions and the controller's 2-state
        blocks (:func:`with_structure`), whose eigenvalues cost O(n^2) per scale; None: dense.
    """

    A0: np.ndarray
    E: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt: float
    n_plant: int
    n_controller: int
    structured: RankOneLoop | None = None

    def matrix(self, scale: float = 1.0) -> np.ndarray:
        """Loop matrix with every filter gain multiplied by ``scale``."""
        return self.A0 + scale * self.E

    def solver(self):
        """``(scale, guess) -> eigenvalues`` by the structured solver, for
        :func:`~ppftool.numerics.rootlocus.root_locus` and
        :func:`~ppftool.numerics.rootlocus.stability_limit` (None when there is none or the loop
        is too small for it to be worthwhile)."""
        if self.structured is None or not self.structured.worthwhile:
            return None
        count = self.structured.tau.size
        return lambda scale, guess: self.structured.eigenvalues(np.full(count, scale), guess)

    def eigenvalues(self, scale: float = 1.0) -> np.ndarray:
        """Eigenvalues (z-plane) of the loop at ``scale``: from the open loop's by the structured
        solver (as a set, in no order), else the dense ``eigvals`` (LAPACK's order)."""
        solver = self.solver()
        found = None if solver is None else solver(scale, self.structured.open_loop())
        return np.linalg.eigvals(self.matrix(scale)) if found is None else found

    def max_abs_eigenvalue(self, scale: float = 1.0) -> float:
        """Spectral radius: below 1 means stable."""
        return float(np.max(np.abs(self.eigenvalues(scale))))

    def gain_margin(self) -> float:
        """The factor all gains can be scaled by before a pole leaves the unit circle."""
        return stability_limit(self.matrix, discrete_stable, eigenvalues=self.solver())

    def system(self, scale: float = 1.0) -> System:
        """The loop as a sampled disturbance -> sensor system."""
        return System(
            self.matrix(scale),
            self.B,
            self.C,
            np.zeros((1, 1)),
            self.dt,
            ("disturbance",),
            ("sensor",),
        )

    def frequency_response(self, freq_hz, scale: float = 1.0) -> np.ndarray:
        """Disturbance -> sensor response at the given frequencies, shape (F,)."""
        return frequency_response(self.system(scale), freq_hz)[:, 0, 0]


def causal_loop(
    plant,
    controller,
    sign: float = 1.0,
    *,
    control_input: int = 0,
    disturbance_input: int | None = None,
) -> CausalLoop:
    """Close the sampled loop ``u_k = sign * controller(y_k)`` with the causal convention.

    Parameters
    ----------
    plant : System or control.StateSpace (sampled)
        ZOH plant with one output (the sensor) and the control (and disturbance) inputs.
    controller : System or control.StateSpace (sampled)
        Single-input single-output controller (sensor -> actuator), e.g. a Tustin filter bank.
    sign : float
        Applied to the controller's output (PPF: the sign that makes the DC loop gain positive).
    control_input, disturbance_input : int
        Columns of ``plant.B`` / ``plant.D``; the disturbance defaults to the control input
        (a disturbance entering with the actuator).

    Returns
    -------
    CausalLoop

    Examples
    --------
    >>> plant = zoh(([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), fs=10.0)
    >>> gain = System(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[0.5]], dt=0.1)
    >>> loop = causal_loop(plant, gain, -1.0)  # u = -0.5 y
    >>> bool(np.isclose(loop.eigenvalues()[0], np.exp(-0.1) - 0.5 * (1 - np.exp(-0.1))))
    True
    """
    plant = as_system(plant, "plant")
    controller = as_system(controller, "controller")
    if plant.dt is None or controller.dt is None:
        raise ParameterError("plant", "causal_loop closes a sampled plant and controller")
    if abs(plant.dt - controller.dt) > 1e-12 * plant.dt:
        raise ParameterError(
            "controller", f"its dt={controller.dt} differs from the plant's dt={plant.dt}"
        )
    if plant.C.shape[0] != 1 or controller.B.shape[1] != 1 or controller.C.shape[0] != 1:
        raise ParameterError("controller", "causal_loop closes a single-input single-output loop")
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


#: Each sampled plant's control channel (:func:`_control_channel`), computed once.
_CHANNELS: "weakref.WeakKeyDictionary[System, PoleChannel | None]" = weakref.WeakKeyDictionary()


def _control_channel(plant_d: System) -> PoleChannel | None:
    """The sampled plant's control -> sensor channel ``C (zI - Ad)^-1 Bu + Du z^-1`` (the
    feedthrough sees the held input, a pole at z = 0), or None when ``Ad`` is defective (a
    delay line)."""
    if plant_d not in _CHANNELS:
        channel = PoleChannel.of_system(plant_d.A, plant_d.B[:, [0]], plant_d.C)
        du = float(plant_d.D[0, 0])
        if channel is not None and du != 0:
            channel = replace(
                channel,
                poles=np.append(channel.poles, 0.0),
                residues=np.append(channel.residues, du),
            )
        _CHANNELS[plant_d] = channel
    return _CHANNELS[plant_d]


def with_structure(loop: CausalLoop, plant_d: System, blocks, sign: float) -> CausalLoop:
    """``loop`` (:func:`causal_loop` of ``plant_d``, control input 0, and the parallel bank of
    the 2-state ``blocks``) with its :class:`~ppftool.numerics.secular.RankOneLoop` attached:
    the roots of ``1 - scale sign H(z) sum_i K_i(z)`` and the held disturbance's z = 0."""
    channel = _control_channel(plant_d)
    if channel is None:
        return loop
    alpha, beta, tau, delta, k = block_coefficients([(b.A, b.B, b.C, b.D) for b in blocks])
    held_w = loop.A0.shape[0] - loop.n_plant - loop.n_controller - int(plant_d.D[0, 0] != 0)
    structured = RankOneLoop(
        channel, sign * alpha, sign * beta, tau, delta, sign * k, np.zeros(held_w, complex)
    )
    if structured.degree != loop.A0.shape[0]:
        return loop
    return replace(loop, structured=structured)


def sampled_loop(
    plant, filters, sign: float, fs: float, prewarp: bool = False, plant_d=None
) -> CausalLoop:
    """The causal sampled closed loop at ``fs`` of a design: ZOH plant, Tustin filters.

    Parameters
    ----------
    plant : Plant, System or control.StateSpace
        Continuous, inputs ``[control, disturbance]`` (a
        :class:`ppftool.numerics.plant.Plant`).
    filters : sequence of PpfFilter
    sign : float
        ``u = sign * K y``.
    fs : float
        Hz.
    prewarp : bool
        Prewarp each Tustin filter at its own frequency.
    plant_d : System, optional
        The plant's :func:`zoh` at ``fs``, when already computed.

    Examples
    --------
    >>> from ppftool.numerics.continuous_loop import PpfFilter, plant_from_state_space
    >>> plant = plant_from_state_space(
    ...     ([[0.0, 1.0], [-(2 * np.pi * 10) ** 2, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]))
    >>> loop = sampled_loop(plant, [PpfFilter(10.0, 14.0, 0.2, 1000.0)], 1.0, fs=1000.0)
    >>> loop.max_abs_eigenvalue() < 1
    True
    """
    plant_d = zoh(plant, fs) if plant_d is None else plant_d
    blocks, bank = filter_bank(filters, fs, "tustin", prewarp)
    loop = causal_loop(plant_d, bank, sign, control_input=0, disturbance_input=1)
    return with_structure(loop, plant_d, blocks, sign)


def plant_response(
    plant,
    freq_hz,
    *,
    control_input: int = 0,
    disturbance_input: int | None = None,
):
    """Sampled control -> sensor and disturbance -> sensor responses, causal convention.

    Each is ``C (zI - Ad)^-1 Bd + D z^-1`` (the feedthrough sees the input held since the last
    sample). With a controller's response ``K`` the loop's disturbance -> sensor response is then
    :func:`closed_loop_response`, the same as :meth:`CausalLoop.frequency_response`.

    Parameters
    ----------
    plant : System or control.StateSpace (sampled)
    freq_hz : array_like
    control_input, disturbance_input : int
        Columns of the plant's inputs (the disturbance defaults to the control's).

    Returns
    -------
    control, disturbance : ndarray of complex, shape (F,)
    """
    plant = as_system(plant, "plant")
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    w_col = control_input if disturbance_input is None else disturbance_input
    columns = [control_input, w_col]
    modal = _modal_columns(plant, tuple(columns))
    if modal is None:
        states = System(plant.A, plant.B[:, columns], plant.C, np.zeros((1, 2)), plant.dt)
        G = frequency_response(states, f)[:, 0, :]
    else:  # O(n) per frequency: the optimiser asks for one frequency at a time
        lam, b_modal, c_modal = modal
        z = np.exp(2j * np.pi * f * plant.dt)
        G = (c_modal[None, :] / (z[:, None] - lam[None, :])) @ b_modal
    delay = np.exp(-2j * np.pi * f * plant.dt)
    G = G + plant.D[0, columns][None, :] * delay[:, None]
    return G[:, 0], G[:, 1]


#: Each large sampled plant's eigen-decomposition (:func:`_modal_columns`), computed once.
_MODAL: "weakref.WeakKeyDictionary[System, dict]" = weakref.WeakKeyDictionary()


def _modal_columns(plant: System, columns: tuple):
    """``(poles, V^-1 B[:, columns], C V)`` of a plant of at least
    :data:`~ppftool.numerics.secular.STRUCTURED_FROM_STATES` states with well-conditioned
    eigenvectors (as :func:`~ppftool.numerics.statespace.sampled_frequency_response` asks),
    else None (the LU solves are then exact and cheap enough)."""
    if plant.A.shape[0] < STRUCTURED_FROM_STATES:
        return None
    cache = _MODAL.setdefault(plant, {})
    if columns not in cache:
        modal = modal_form(plant.A, plant.B[:, list(columns)], plant.C, MODAL_CONDITION)
        cache[columns] = None if modal is None else (modal[0], modal[1], modal[2][0])
    return cache[columns]


def closed_loop_response(plant_control, plant_disturbance, controller, sign: float = 1.0):
    """Disturbance -> sensor response of the positive-feedback loop from open-loop responses.

    ``T = P_yw / (1 - sign P_yu K)`` with ``u = sign K y``.

    Examples
    --------
    >>> complex(closed_loop_response(0.5, 1.0, 1.0, sign=-1.0))
    (0.6666666666666666+0j)
    """
    return plant_disturbance / (1.0 - sign * plant_control * controller)
