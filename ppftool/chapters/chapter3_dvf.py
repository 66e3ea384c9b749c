"""Chapter 3.1's velocity feedback against PPF with a second-order actuator (Figs. 3.1-3.3).

The thesis's argument: collocated direct velocity feedback (DVF) only adds damping as long as the
actuator is ideal (Eqn. 3.9, Fig. 3.1); a second-order actuator (Eqns. 3.10-3.13) makes every mode
above its corner unstable at small gains (Figs. 3.2, 3.3). PPF keeps a finite, gain-independent-of-
dynamics bound, and its filter's numerator can carry the actuator's poles so that they drop out
(Eqns. 3.20-3.21). Here on the first modes of ppftool's beam: each mode's residue ``r_n`` of the
control -> sensor channel (``b_n c_n``, one sign for every mode: the channel is collocated)
splits as ``phi_n = sqrt(|r_n|)``, so the collocated force/velocity model of Eqn. 3.5 has the
same modes and
residues. Every loop here is affine in its gain and its loci and limits come from
:mod:`ppftool.numerics.rootlocus`. :mod:`ppftool.chapters.chapter3_sections` renders them.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.numerics.modal import modal_blocks
from ppftool.numerics.rootlocus import RootLocus, closest_approach, root_locus, stability_limit

#: Beam modes in the velocity-feedback example: 1-6 reach about 1900 rad/s, the span of Fig. 3.1.
DVF_MODES = 6
#: The second-order actuator (ppftool's choice, the thesis states none): its corner between the
#: beam's modes 4 and 5, so that two of the six modes lie above it, and its damping ratio.
ACTUATOR_HZ = 150.0
ACTUATOR_ZETA = 0.5


@dataclass(frozen=True, eq=False)
class Loop:
    """A loop matrix affine in its gain, ``A0 + g E``, with its locus and stability limit."""

    name: str
    A0: np.ndarray
    E: np.ndarray
    locus: RootLocus  # branches followed by continuity, the gains adaptively refined
    limit: float  # the gain where the loop first leaves the left half plane (inf: never)


def collocated_modes(model_group, count: int = DVF_MODES):
    """``(omega, zeta, phi)`` of the first ``count`` modes of a ``/model``: rad/s, damping and
    ``sqrt(|b_n c_n|)``, the collocated model with the channel's residues.

    Examples
    --------
    >>> g = {"freq_hz": np.array([10.0, 20.0]), "zeta": np.array([0.01, 0.02]),
    ...      "b_control": np.array([-1.0, -2.0]), "c_sensor": np.array([4.0, 2.0])}
    >>> omega, zeta, phi = collocated_modes(g, 2)
    >>> phi.tolist()
    [2.0, 2.0]
    """
    omega = 2 * np.pi * np.asarray(model_group["freq_hz"][:count], dtype=float)
    zeta = np.asarray(model_group["zeta"][:count], dtype=float)
    residues = np.asarray(model_group["b_control"][:count]) * model_group["c_sensor"][:count]
    return omega, zeta, np.sqrt(np.abs(residues))


def structure(omega, zeta, phi, rate: bool, actuator_hz=None, actuator_zeta=ACTUATOR_ZETA):
    """``(A, B, C)`` of the collocated modes, the sensor reading the rates (``rate``) or the
    positions, driven through the second-order actuator ``wa^2 / (s^2 + 2 za wa s + wa^2)``
    (states last) when ``actuator_hz`` is given."""
    c = phi[None, :]
    modes = modal_blocks(
        omega, zeta, phi[:, None], 0 * c if rate else c, [[0.0]], c_rate=c if rate else None
    )
    if actuator_hz is None:
        return modes.A, modes.B, modes.C
    wa = 2 * np.pi * actuator_hz
    n = modes.A.shape[0]
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = modes.A
    A[:n, n] = modes.B[:, 0]  # the actuator's output drives the modes
    A[n:, n:] = [[0.0, 1.0], [-(wa**2), -2 * actuator_zeta * wa]]
    B = np.zeros((n + 2, 1))
    B[-1, 0] = wa**2
    return A, B, np.hstack([modes.C, np.zeros((1, 2))])


def velocity_feedback(A, B, C):
    """``(A0, E)`` of ``u = -g y`` (y the rate sensor): DVF, Eqn. 3.6."""
    return A, -(B @ C)


def ppf_feedback(A, B, C, freq_hz: float, zeta_f: float, cancel_hz=None, cancel_zeta=None):
    """``(A0, E)`` of ``u = g K(s) y``, ``K = wf^2 / (s^2 + 2 zf wf s + wf^2)`` (unit DC gain);
    with ``cancel_hz`` the filter's numerator carries the actuator's poles,
    ``K = wf^2 (s^2 + 2 za wa s + wa^2) / (wa^2 (s^2 + 2 zf wf s + wf^2))`` (Eqn. 3.20).

    Examples
    --------
    >>> A0, E = ppf_feedback(np.array([[0.0, 1.0], [-1.0, -0.1]]), np.array([[0.0], [1.0]]),
    ...                      np.array([[1.0, 0.0]]), 0.2, 0.3)
    >>> round(stability_limit(lambda g: A0 + g * E), 6)  # Eqn. 3.17: g < 1
    1.0
    """
    wf = 2 * np.pi * freq_hz
    n = A.shape[0]
    # the filter's state space: [x, x' / wf], output x; a cancelling numerator adds a
    # feedthrough and a rate term (K = d + c (sI - Af)^-1 bf)
    Af = np.array([[0.0, wf], [-wf, -2 * zeta_f * wf]])
    bf = np.array([[0.0], [wf]])
    cf, d = np.array([[1.0, 0.0]]), 0.0
    if cancel_hz is not None:
        wa = 2 * np.pi * cancel_hz
        d = (wf / wa) ** 2
        cf = d * np.array([[wa**2 / wf**2 - 1.0, (2 * cancel_zeta * wa - 2 * zeta_f * wf) / wf]])
    A0 = np.zeros((n + 2, n + 2))
    A0[:n, :n] = A
    A0[n:, :n] = bf @ C
    A0[n:, n:] = Af
    E = np.zeros_like(A0)
    E[:n, :n] = d * (B @ C)
    E[:n, n:] = B @ cf
    return A0, E


def locus(name: str, A0, E, g_max: float, points: int) -> Loop:
    """The locus of ``A0 + g E`` over ``0 <= g <= g_max`` (geometric above ``g_max / 1e4``) and
    its stability limit (bisection on eigenvalues, up to ``1e3 g_max``)."""
    gains = np.concatenate([[0.0], np.geomspace(1e-4 * g_max, g_max, points)])
    limit = stability_limit(lambda g: A0 + g * E, lower=1e-7 * g_max, upper=1e3 * g_max)
    return Loop(name, A0, E, root_locus(A0, E, gains), limit)


def first_unstable(loop: Loop) -> complex:
    """The pole that crosses the imaginary axis at the stability limit (upper half plane)."""
    ev = np.linalg.eigvals(loop.A0 + loop.limit * (1 + 1e-6) * loop.E)
    ev = ev[ev.imag >= 0]
    return complex(ev[np.argmax(ev.real)])


@dataclass(frozen=True, eq=False)
class FeedbackComparison:
    """DVF without and with the actuator, PPF with it (plain and cancelling), on one beam."""

    omega: np.ndarray
    zeta: np.ndarray
    phi: np.ndarray
    target: int  # index of the mode the PPF filter is tuned to
    dvf_scale: float  # gain that alone would critically damp the target mode under ideal DVF
    dc_bound: float  # 1 / G(0): PPF's DC bound, Eqn. 3.24
    loops: dict  # name -> Loop: dvf, dvf_actuator, ppf_actuator, ppf_cancelled
    ppf_design_gain: float  # PPF with the actuator: where the target and filter poles coalesce


def compare_feedback(
    model_group, freq_hz: float, zeta_f: float, target: int = 1, points: int = 200
) -> FeedbackComparison:
    """Figs. 3.1-3.3 on ppftool's beam: the four loops, their loci and limits, with the PPF
    filter (``freq_hz``, ``zeta_f``) tuned to mode ``target + 1``."""
    omega, zeta, phi = collocated_modes(model_group)
    dvf_scale = 2 * omega[target] / phi[target] ** 2
    dc_bound = 1.0 / float(np.sum(phi**2 / omega**2))
    rate = structure(omega, zeta, phi, True)
    rate_a = structure(omega, zeta, phi, True, ACTUATOR_HZ)
    position_a = structure(omega, zeta, phi, False, ACTUATOR_HZ)
    dvf_a = velocity_feedback(*rate_a)
    # the actuated DVF loop goes unstable far below dvf_scale: its locus ends a little past that
    g_dvf_a = 4 * stability_limit(lambda g: dvf_a[0] + g * dvf_a[1], lower=1e-9 * dvf_scale)
    loops = {
        "dvf": locus("DVF, ideal actuator", *velocity_feedback(*rate), dvf_scale, points),
        "dvf_actuator": locus("DVF, second-order actuator", *dvf_a, g_dvf_a, points),
        "ppf_actuator": locus(
            "PPF, second-order actuator",
            *ppf_feedback(*position_a, freq_hz, zeta_f),
            1.2 * dc_bound,
            points,
        ),
        "ppf_cancelled": locus(
            "PPF, the actuator's poles in the filter's numerator",
            *ppf_feedback(*position_a, freq_hz, zeta_f, ACTUATOR_HZ, ACTUATOR_ZETA),
            1.2 * dc_bound,
            points,
        ),
    }
    ppf = loops["ppf_actuator"]
    wf = 2 * np.pi * freq_hz
    gain, _, _ = closest_approach(
        ppf.A0,
        ppf.E,
        ppf.locus,
        branch(ppf, _pole(omega[target], zeta[target])),
        branch(ppf, _pole(wf, zeta_f)),
        max_gain=min(ppf.limit, dc_bound),
    )
    return FeedbackComparison(omega, zeta, phi, target, dvf_scale, dc_bound, loops, gain)


def _pole(omega: float, zeta: float) -> complex:
    return complex(-zeta * omega, omega * np.sqrt(1 - zeta**2))


def branch(loop: Loop, open_loop_pole: complex) -> int:
    """The branch of ``loop``'s locus that starts at (nearest) ``open_loop_pole``."""
    return int(np.argmin(np.abs(loop.locus.poles[0] - open_loop_pole)))


def target_damping(comparison: FeedbackComparison, loop: Loop, gain: float) -> float:
    """The target mode's closed-loop damping ratio in ``loop`` at the locus gain nearest
    ``gain`` (on the branch from its open-loop pole)."""
    t = comparison.target
    j = branch(loop, _pole(comparison.omega[t], comparison.zeta[t]))
    p = loop.locus.poles[int(np.argmin(np.abs(loop.locus.gains - gain))), j]
    return float(-p.real / abs(p))
