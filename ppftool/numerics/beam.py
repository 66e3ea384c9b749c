"""Bernoulli-Euler beam mechanics: modes and statics of a beam on elastically restrained supports.

The beam (length L, bending stiffness EI, mass per length rho A) rests on two supports that stop
translation and resist rotation with a spring K (N m / rad) at each end: K = 0 is pinned
(simply supported), K -> infinity clamped. The problem is symmetric about mid-span, so with
xi = x - L/2, a = L/2, theta = beta a and kappa = K a / EI the exact frequency equations are

- symmetric modes,     psi = cos(beta xi) - cos(theta) cosh(beta xi) / cosh(theta):
  ``2 theta cos(theta) + kappa (sin(theta) + cos(theta) tanh(theta)) = 0``
- antisymmetric modes, psi = sin(beta xi) - sin(theta) sinh(beta xi) / sinh(theta):
  ``2 theta sin(theta) - kappa (cos(theta) - sin(theta) coth(theta)) = 0``

from w = 0 and EI w'' = -+K w' at the ends (the spring moment opposes the rotation). An end coupling
Kc (strain energy Kc (w'(L) - w'(0))^2 / 2: the clamps' axial grip off the neutral axis) leaves the
antisymmetric modes alone (w'(L) = w'(0)) and adds 2 Kc to each end's spring in the symmetric ones
(w'(L) = -w'(0), energy 2 Kc w'(0)^2): their kappa is (K + 2 Kc) a / EI. Root n lies in
beta L in [n pi, (n + 1/2) pi): n pi when pinned, the clamped-clamped root (4.7300, 7.8532, ...)
when K -> infinity. Hyperbolic ratios are evaluated as decaying exponentials so that no cosh
overflows for high modes. Mode shapes are mass normalised, int rho A psi^2 dx = 1, and signed so
that they correlate positively with sin(n pi x / L).
"""

from dataclasses import dataclass

import numpy as np

# Offset below each bracket's left end: keeps K = 0, whose roots sit exactly on the bracket
# edge, safely inside a sign change (see the sign analysis in the module docstring's equations).
_BRACKET_OFFSET = 1e-3


@dataclass(frozen=True)
class Beam:
    """A uniform beam on elastically restrained supports (SI units).

    Parameters
    ----------
    length : float
        Span between the supports, m.
    ei : float
        Bending stiffness E I, N m^2.
    rho_a : float
        Mass per unit length rho A, kg/m.
    support_stiffness : float
        Rotational spring at each end, N m / rad (0 = pinned).
    coupling : float
        End coupling Kc, N m / rad: the strain energy gains Kc (w'(L) - w'(0))^2 / 2.

    Examples
    --------
    >>> beam = Beam(1.0, 1.0, 1.0, support_stiffness=2.0, coupling=3.0)
    >>> beam.kappa, beam.symmetric_kappa
    (1.0, 4.0)
    """

    length: float
    ei: float
    rho_a: float
    support_stiffness: float = 0.0
    coupling: float = 0.0

    @property
    def kappa(self) -> float:
        """Dimensionless support stiffness K (L/2) / EI (the antisymmetric modes')."""
        return self.support_stiffness * self.length / 2 / self.ei

    @property
    def symmetric_kappa(self) -> float:
        """The symmetric modes' (K + 2 Kc) (L/2) / EI: the coupling stiffens each end by 2 Kc."""
        return (self.support_stiffness + 2 * self.coupling) * self.length / 2 / self.ei

    def modes(self, count: int) -> "ModeSet":
        """The first ``count`` mass-normalised modes (:func:`modes_of`)."""
        return modes_of(self, count)

    def static_slope_change(self, moment_span, sensor_span) -> float:
        """The static response to a unit moment pair (:func:`static_slope_change`)."""
        return static_slope_change(self, moment_span, sensor_span)


def _symmetric_equation(theta, kappa):
    return (
        2 * theta * np.cos(theta) + kappa * (np.sin(theta) + np.cos(theta) * np.tanh(theta))
    ) / (2 * theta + kappa)


def _antisymmetric_equation(theta, kappa):
    coth = 1.0 / np.tanh(theta)
    return (2 * theta * np.sin(theta) - kappa * (np.cos(theta) - np.sin(theta) * coth)) / (
        2 * theta + kappa
    )


def wavenumbers(beam: Beam, modes: int) -> np.ndarray:
    """The roots beta_n L of the exact frequency equation, n = 1..modes.

    Examples
    --------
    >>> b = wavenumbers(Beam(1.0, 1.0, 1.0, 0.0), 3) / np.pi
    >>> np.allclose(b, [1, 2, 3], rtol=1e-13, atol=0)
    True
    """
    if beam.kappa == 0 and beam.symmetric_kappa == 0:
        # pinned ends: both equations reduce to theta cos(theta) = 0 and theta sin(theta) = 0,
        # so beta_n L = n pi exactly (and `model` of a pinned beam starts without scipy)
        return np.pi * np.arange(1, modes + 1, dtype=float)
    from scipy.optimize import brentq  # here, not at the top: `show` imports this module

    roots = np.empty(modes)
    for n in range(1, modes + 1):
        # theta = beta L / 2 lies in [n pi / 2, (n + 1) pi / 2 - pi / 4) whatever kappa is, so
        # the two families alternate even when the coupling gives them different kappas
        k = (n + 1) // 2
        if n % 2:  # symmetric, theta in ((k - 1/2) pi, k pi)
            lo, hi, equation = (k - 0.5) * np.pi, k * np.pi, _symmetric_equation
            kappa = beam.symmetric_kappa
        else:  # antisymmetric, theta in (k pi, (k + 1/2) pi)
            lo, hi, equation = k * np.pi, (k + 0.5) * np.pi, _antisymmetric_equation
            kappa = beam.kappa
        theta = brentq(
            equation,
            lo - _BRACKET_OFFSET,
            hi - _BRACKET_OFFSET,
            args=(kappa,),
            xtol=1e-15,
            rtol=1e-15,
        )
        roots[n - 1] = 2 * theta
    return roots


def natural_frequencies(beam: Beam, modes: int) -> np.ndarray:
    """Natural frequencies in rad/s: omega_n = beta_n^2 sqrt(EI / rho A)."""
    beta = wavenumbers(beam, modes) / beam.length
    return beta**2 * np.sqrt(beam.ei / beam.rho_a)


def _shape_terms(beam: Beam, beta_l: float, x, derivative: int):
    """d^k/dx^k of the un-normalised mode shape for one root beta L, at positions x."""
    a = beam.length / 2
    theta = beta_l / 2
    beta = theta / a
    xi = np.asarray(x, dtype=float) - a
    u = beta * np.abs(xi)
    # hyperbolic parts over cosh(theta) (symmetric) or sinh(theta) (antisymmetric), as
    # decaying exponentials so that nothing overflows for high modes
    decay = np.exp(u - theta)
    cosh_u, sinh_u = decay * (1 + np.exp(-2 * u)), np.sign(xi) * decay * (1 - np.exp(-2 * u))
    bx = beta * xi
    symmetric = round(beta_l / np.pi - 0.25) % 2 == 1  # root n lies in [n pi, (n + 1/2) pi)
    if symmetric:
        c = np.cos(theta)
        trig = [np.cos(bx), -np.sin(bx), -np.cos(bx)][derivative]
        hyper = [cosh_u, sinh_u, cosh_u][derivative] / (1 + np.exp(-2 * theta))
        return beta**derivative * (trig - c * hyper)
    s = np.sin(theta)
    trig = [np.sin(bx), np.cos(bx), -np.sin(bx)][derivative]
    hyper = [sinh_u, cosh_u, sinh_u][derivative] / (1 - np.exp(-2 * theta))
    return beta**derivative * (trig - s * hyper)


@dataclass(frozen=True)
class ModeSet:
    """Mass-normalised modes of a beam: frequencies and shape evaluators.

    Use :func:`modes_of` to build one.
    """

    beam: Beam
    beta_l: np.ndarray  # roots beta_n L
    norm: np.ndarray  # factor making int rho A psi^2 = 1, signed

    @property
    def omega(self) -> np.ndarray:
        """Natural frequencies, rad/s."""
        beta = self.beta_l / self.beam.length
        return beta**2 * np.sqrt(self.beam.ei / self.beam.rho_a)

    def shape(self, x, derivative: int = 0) -> np.ndarray:
        """psi_n^(derivative)(x) for every mode, shape (modes, len(x)); derivative in 0, 1, 2."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        return np.array(
            [
                f * _shape_terms(self.beam, bl, x, derivative)
                for bl, f in zip(self.beta_l, self.norm)
            ]
        )


def _quadrature(length: float, panels: int, order: int = 16):
    """Composite Gauss-Legendre nodes and weights on [0, length].

    With more panels than modes each panel holds under half a wavelength of the highest mode
    (and a few decay lengths of its hyperbolic part), where 16 nodes are exact to rounding.
    """
    nodes, weights = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, length, panels + 1)
    half = np.diff(edges)[:, None] / 2
    x = (edges[:-1, None] + half * (nodes + 1)).ravel()
    return x, (half * weights).ravel()


def modes_of(beam: Beam, modes: int) -> ModeSet:
    """The first ``modes`` mass-normalised modes of ``beam``.

    Examples
    --------
    >>> m = modes_of(Beam(2.0, 1.0, 3.0), 2)  # pinned: psi_n = sqrt(2 / (rho A L)) sin(n pi x / L)
    >>> pinned = np.sqrt(2 / 6) * np.sin(np.pi * np.arange(1, 3) / 4)
    >>> bool(np.allclose(m.shape([0.5]).ravel(), pinned))
    True
    """
    beta_l = wavenumbers(beam, modes)
    x, w = _quadrature(beam.length, panels=modes + 8)
    reference = np.sin(np.outer(np.arange(1, modes + 1), np.pi * x / beam.length))
    norm = np.empty(modes)
    for i, bl in enumerate(beta_l):
        psi = _shape_terms(beam, bl, x, 0)
        norm[i] = np.sign(np.sum(w * psi * reference[i])) / np.sqrt(beam.rho_a * np.sum(w * psi**2))
    return ModeSet(beam, beta_l, norm)


def static_slope_change(beam: Beam, moment_span, sensor_span) -> float:
    """Exact static response to a unit piezoelectric moment pair, as a slope change.

    A patch pair between ``moment_span = (x1, x2)`` adds a bending moment M = 1 N m there
    (EI w'' = m(x) - M chi(x), with m linear in x: no transverse load between the supports).
    Returns ``w'(g2) - w'(g1)`` over ``sensor_span = (g1, g2)`` (or ``w''(g)`` times 1 when
    g1 == g2), the quantity an averaging curvature sensor integrates. The modal expansion
    sum_n psi_n^(sensor) psi_n^(moment) / omega_n^2 converges to this value.
    """
    length, ei, k, kc = beam.length, beam.ei, beam.support_stiffness, beam.coupling
    x1, x2 = moment_span
    span = x2 - x1

    def r1(x):  # integral of the patch indicator from 0 to x
        return np.clip(x - x1, 0.0, span)

    def r2(x):  # integral of r1
        return np.where(
            x < x1, 0.0, np.where(x < x2, (x - x1) ** 2 / 2, span**2 / 2 + span * (x - x2))
        )

    # unknowns m0, m1 (end moment and shear of the linear bending moment) and s0 = w'(0)
    # EI w'(x) = m0 x + m1 x^2 / 2 - r1(x) + EI s0,  EI w(x) = m0 x^2/2 + m1 x^3/6 - r2(x) + EI s0 x
    # The end moments are the springs' energy gradients: m(0) = K w'(0) - Kc (w'(L) - w'(0)),
    # m(L) = -K w'(L) - Kc (w'(L) - w'(0)), with w'(L) = (m0 L + m1 L^2 / 2 - span) / EI + s0.
    kk = k + kc
    system = np.array(
        [
            [1.0 + kc * length / ei, kc * length**2 / (2 * ei), -k],
            [1.0 + kk * length / ei, length + kk * length**2 / (2 * ei), k],
            [length**2 / 2, length**3 / 6, ei * length],  # w(L) = 0
        ]
    )
    rhs = np.array([kc * span / ei, kk * span / ei, float(r2(length))])
    m0, m1, s0 = np.linalg.solve(system, rhs)

    def slope(x):
        return (m0 * x + m1 * x**2 / 2 - r1(x)) / ei + s0

    g1, g2 = sensor_span
    if g2 > g1:
        return float(slope(g2) - slope(g1))
    inside = 1.0 if x1 <= g1 <= x2 else 0.0
    return float((m0 + m1 * g1 - inside) / ei)
