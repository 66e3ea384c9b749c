"""A piecewise-uniform Bernoulli-Euler beam: exact modes and statics on general end supports.

The beam is a row of uniform sections (length, EI, rho A) from x = 0 to L, with point masses
(translational inertia) at positions, at each end a translational spring k_t (``None``: rigid)
and a rotational spring k_r, and an end coupling Kc, strain energy Kc (theta(L) - theta(0))^2 / 2
(theta = w'), which resists opposite end rotations only. Nodes sit at the section ends and the
masses; between two nodes the beam is one uniform member.

Frequencies are exact: each member's dynamic stiffness K_e(w) (the transcendental 4 x 4 matrix of
the member's exact solution, end displacement and slope to end shear and moment) is assembled with
the springs, the coupling and the masses' -m w^2 into K(w). The Wittrick-Williams algorithm counts
the natural frequencies below a trial w, J(w) = J0(w) + s{K(w)}: s{K} the negative eigenvalues of K
(Sylvester: any congruence keeps it), J0 the members' own clamped-clamped frequencies below w, in
closed form (``i - (1 - (-1)^i sign(1 - cos(lambda) cosh(lambda))) / 2``, i = floor(lambda / pi),
lambda = beta l); the springs and the coupling are frequency-independent terms of K, which
clamping every node removes, so J0 does not see them. Bisection on J isolates each root, so none
is missed or counted twice; away from a member's clamped-clamped pole, the eigenvalue of K that
changes sign is polished by ``brentq``.

K_e is written so that nothing overflows or cancels: for lambda <= 2 in the Krylov-Duncan
functions S1..S4 (positive-term series; cos(lambda) cosh(lambda) = S1^2 - S3^2 and the identity
S1^2 + S3^2 - 2 S2 S4 = 1 turn 1 - cos cosh into 2 (S3^2 - S2 S4), which keeps its digits as
lambda -> 0), above it in the trigonometric and hyperbolic functions divided through by
cosh(lambda). A mode is the null vector of K(w_n); within a member its shape is exact, from the
left end's displacement, slope, curvature and shear (Krylov functions, lambda <= 2) or from the
four end values in the bounded basis cos, sin, exp(-beta x), exp(-beta (l - x)).

Statics are the Hermite-cubic finite-element solution, which is exact for a Bernoulli-Euler beam
loaded at its nodes: a piezoelectric moment pair is a couple at each patch end.
"""

import bisect
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

# Member wavenumber-length lambda = beta l up to which the Krylov functions are used (their
# series converge fast; above it cosh dominates and the direct forms keep every digit).
_KRYLOV_BELOW = 2.0
_SERIES_TERMS = 8  # k = 0..7: the series' last term at lambda = 2 is 2^28 / 28! ~ 1e-21
# Points closer than this (relative to L) are one node.
_SAME_POINT = 1e-12
# Relative bracket width below which a root's bisection stops (a root at a member's pole).
_BISECTION_RTOL = 1e-14


@dataclass(frozen=True)
class Section:
    """One uniform stretch of the beam: length (m), EI (N m^2), rho A (kg/m)."""

    length: float
    ei: float
    rho_a: float


@dataclass(frozen=True)
class Support:
    """An end support: translational spring, N/m (``None``: rigid), and rotational, N m/rad."""

    translational: float | None = None
    rotational: float = 0.0


@dataclass(frozen=True)
class SectionedBeam:
    """A piecewise-uniform beam on spring supports, with point masses (SI units).

    Parameters
    ----------
    sections : tuple of Section
        From x = 0 to x = L.
    left, right : Support
        The supports at x = 0 and x = L.
    masses : tuple of (float, float)
        ``(position, mass)`` pairs, m and kg.
    coupling : float
        End coupling Kc, N m/rad: the strain energy gains Kc (w'(L) - w'(0))^2 / 2.

    Examples
    --------
    >>> beam = SectionedBeam((Section(1.0, 1.0, 1.0),))  # pinned: omega_n = (n pi)^2
    >>> bool(np.allclose(beam.modes(3).omega / np.pi**2, [1, 4, 9], rtol=1e-12))
    True
    """

    sections: tuple[Section, ...]
    left: Support = Support()
    right: Support = Support()
    masses: tuple[tuple[float, float], ...] = ()
    coupling: float = 0.0

    @property
    def length(self) -> float:
        """Span, m."""
        return float(sum(s.length for s in self.sections))

    def free_motions(self) -> tuple[str, ...]:
        """The rigid-body motions its supports leave free (:func:`free_motions`)."""
        return free_motions(self.left, self.right)

    def modes(self, count: int) -> "SectionModes":
        """The first ``count`` mass-normalised modes (see :class:`SectionModes`)."""
        return section_modes(self, count)

    def static_slope_change(self, moment_span, sensor_span) -> float:
        """The static response to a unit moment pair (see :func:`static_slope_change`)."""
        return static_slope_change(self, moment_span, sensor_span)


def free_motions(left: Support, right: Support) -> tuple[str, ...]:
    """The rigid-body motions (a zero frequency) no support resists: ``"translation"`` (both
    ends free to translate) and ``"rotation"`` (no rotational spring, and an end free to
    translate). Empty when the statics are defined. The end coupling resists neither: a rigid
    motion turns both ends alike.

    Examples
    --------
    >>> free, pinned = Support(translational=0.0), Support()
    >>> free_motions(free, free), free_motions(pinned, free), free_motions(pinned, pinned)
    (('translation', 'rotation'), ('rotation',), ())
    """
    loose = [s.translational == 0 for s in (left, right)]
    turns = left.rotational == 0 and right.rotational == 0 and any(loose)
    return (("translation",) if all(loose) else ()) + (("rotation",) if turns else ())


@dataclass(frozen=True)
class _Mesh:
    """The beam cut at its section ends, masses and any extra points: one uniform member per
    node interval."""

    x: np.ndarray  # node positions, (nodes,)
    ei: np.ndarray  # per member, (nodes - 1,)
    rho_a: np.ndarray
    mass: np.ndarray  # point mass at each node, (nodes,)
    beam: SectionedBeam

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.x)

    @cached_property
    def free_dofs(self) -> np.ndarray:
        """DOFs (w, theta at each node) not fixed by a rigid support."""
        fixed = [2 * k for k, s in ((0, self.beam.left), (self.x.size - 1, self.beam.right))]
        rigid = [s.translational is None for s in (self.beam.left, self.beam.right)]
        keep = np.ones(2 * self.x.size, bool)
        keep[[f for f, r in zip(fixed, rigid) if r]] = False
        return np.flatnonzero(keep)

    def supports(self) -> np.ndarray:
        """The end springs on the diagonal of the (2 nodes,) DOF vector."""
        springs = np.zeros(2 * self.x.size)
        for dof, support in ((0, self.beam.left), (2 * self.x.size - 2, self.beam.right)):
            springs[dof] = support.translational or 0.0
            springs[dof + 1] = support.rotational
        return springs


def _mesh(beam: SectionedBeam, extra=()) -> _Mesh:
    ends = np.concatenate([[0.0], np.cumsum([s.length for s in beam.sections])])
    ends[-1] = beam.length
    points = [*ends, *(at for at, _ in beam.masses), *extra]
    x = np.unique(np.clip(np.asarray(points, float), 0.0, beam.length))
    # one node for points that differ by rounding only (a patch end summed from section lengths)
    x = x[np.concatenate([[True], np.diff(x) > _SAME_POINT * beam.length])]
    x[-1] = beam.length
    middle = (x[:-1] + x[1:]) / 2
    which = np.clip(np.searchsorted(ends, middle, side="right") - 1, 0, len(beam.sections) - 1)
    mass = np.zeros(x.size)
    for at, m in beam.masses:
        mass[np.argmin(np.abs(x - at))] += m
    ei = np.array([beam.sections[k].ei for k in which])
    rho_a = np.array([beam.sections[k].rho_a for k in which])
    return _Mesh(x, ei, rho_a, mass, beam)


def _krylov(u: np.ndarray) -> np.ndarray:
    """The Krylov-Duncan functions S1..S4 of u (>= 0, small), shape (4, *u.shape).

    S1 = (cosh + cos) / 2, S2 = (sinh + sin) / 2, S3 = (cosh - cos) / 2, S4 = (sinh - sin) / 2,
    summed as their series u^j sum_k u^(4k) / (4k + j)!, all terms positive.
    """
    u = np.asarray(u, float)
    powers = (u**4)[..., None] ** np.arange(_SERIES_TERMS)
    return np.stack([u**j * (powers @ _SERIES[j]) for j in range(4)])


_SERIES = np.array(
    [[1 / math.factorial(4 * k + j) for k in range(_SERIES_TERMS)] for j in range(4)]
)


def _member_terms(lam: np.ndarray) -> np.ndarray:
    """The dynamic stiffness's seven terms (delta, then t11, t12, t13, t14, t22, t24) of each
    member, all divided by one positive factor; shape (7, members).

    With c, s, C, S the cos, sin, cosh, sinh of lambda: delta = 1 - c C, t11 = c S + s C,
    t12 = s S, t13 = S + s, t14 = C - c, t22 = s C - c S, t24 = S - s.
    """
    lam = np.asarray(lam, float)
    small = lam <= _KRYLOV_BELOW
    s1, s2, s3, s4 = _krylov(np.where(small, lam, 0.0))
    krylov = [
        2 * (s3**2 - s2 * s4),
        2 * (s1 * s2 - s3 * s4),
        s2**2 - s4**2,
        2 * s2,
        2 * s3,
        2 * (s2 * s3 - s1 * s4),
        2 * s4,
    ]
    big = np.where(small, _KRYLOV_BELOW, lam)
    e = np.exp(-2 * big)
    c, s = np.cos(big), np.sin(big)
    sech, tanh = 2 * np.exp(-big) / (1 + e), (1 - e) / (1 + e)
    direct = [
        sech - c,
        c * tanh + s,
        s * tanh,
        tanh + s * sech,
        1 - c * sech,
        s - c * tanh,
        tanh - s * sech,
    ]
    return np.array([np.where(small, k, d) for k, d in zip(krylov, direct)])


def _member_stiffness(mesh: _Mesh, omega: float):
    """Each member's 4 x 4 dynamic stiffness (DOFs w1, theta1, w2, theta2), its beta and its
    clamped-clamped frequencies below omega (J0)."""
    beta = np.sqrt(omega) * (mesh.rho_a / mesh.ei) ** 0.25
    lam = beta * mesh.lengths
    delta, t11, t12, t13, t14, t22, t24 = _member_terms(lam)
    f = mesh.ei / delta
    b1, b2, b3 = f * beta, f * beta**2, f * beta**3
    k = np.array(
        [
            [b3 * t11, b2 * t12, -b3 * t13, b2 * t14],
            [b2 * t12, b1 * t22, -b2 * t14, b1 * t24],
            [-b3 * t13, -b2 * t14, b3 * t11, -b2 * t12],
            [b2 * t14, b1 * t24, -b2 * t12, b1 * t22],
        ]
    ).transpose(2, 0, 1)
    i = np.floor(lam / np.pi)
    j0 = i - (1 - (-1) ** i * np.sign(delta)) / 2
    return k, beta, int(j0.sum())


def _assemble(mesh: _Mesh, members: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
    """The global matrix of member 4 x 4 blocks plus a diagonal and the end coupling
    Kc [[1, -1], [-1, 1]] on (theta(0), theta(L)), on the free DOFs."""
    full = np.diag(diagonal)
    for e, block in enumerate(members):
        full[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += block
    ends = [1, 2 * mesh.x.size - 1]
    full[np.ix_(ends, ends)] += mesh.beam.coupling * np.array([[1.0, -1.0], [-1.0, 1.0]])
    free = mesh.free_dofs
    return full[np.ix_(free, free)]


def _dynamic_stiffness(mesh: _Mesh, omega: float):
    members, beta, j0 = _member_stiffness(mesh, omega)
    diagonal = mesh.supports()
    diagonal[::2] -= mesh.mass * omega**2
    return _assemble(mesh, members, diagonal), members, beta, j0


def _count(mesh: _Mesh, omega: float) -> tuple[int, int, int]:
    """Wittrick-Williams: (frequencies below omega, negative eigenvalues of K, J0)."""
    if omega <= 0:
        return 0, 0, 0
    k, _, _, j0 = _dynamic_stiffness(mesh, omega)
    negative = int(np.sum(np.linalg.eigvalsh(_balanced(k, _scale(mesh, omega))) < 0))
    return j0 + negative, negative, j0


def _balanced(k: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """D K D (a congruence: the same inertia, entries of one size)."""
    return k * scale[:, None] * scale[None, :]


def _scale(mesh: _Mesh, omega: float) -> np.ndarray:
    """D: slopes times 1 / beta (the shortest wavelength's), all over sqrt(EI beta^3)."""
    beta = max(np.sqrt(omega) * np.max((mesh.rho_a / mesh.ei) ** 0.25), 1 / mesh.x[-1])
    per_node = np.tile([1.0, beta], mesh.x.size) / np.sqrt(np.max(mesh.ei) * beta**3)
    return per_node[mesh.free_dofs]


def _first_bound(mesh: _Mesh) -> float:
    """A frequency below the first mode's scale: the pinned fundamental of the stiffest beam."""
    return (np.pi / mesh.x[-1]) ** 2 * np.sqrt(np.min(mesh.ei / mesh.rho_a)) / 4


def natural_frequencies(beam: SectionedBeam, modes: int) -> np.ndarray:
    """The first ``modes`` natural frequencies, rad/s, exact (none missed or doubled).

    Examples
    --------
    >>> clamped = Support(rotational=1e12)  # cos(bL) cosh(bL) = 1: beta_1 L = 4.7300
    >>> beam = SectionedBeam((Section(1.0, 1.0, 1.0),), clamped, clamped)
    >>> round(float(np.sqrt(natural_frequencies(beam, 1)[0])), 4)
    4.73
    """
    return _frequencies(_mesh(beam), modes)


def _frequencies(mesh: _Mesh, modes: int) -> np.ndarray:
    from scipy.optimize import brentq  # here, not at the top: `show` imports this module

    counts = _Counts(mesh)
    first = _first_bound(mesh)
    hi = first
    while counts.at(hi)[0] < modes:
        hi *= 2
    roots = np.empty(modes)
    for n in range(1, modes + 1):
        lo, hi = counts.bracket(n)
        while True:
            (j_lo, neg_lo, j0_lo), (j_hi, _, j0_hi) = counts.at(lo), counts.at(hi)
            isolated = j_lo == n - 1 and j_hi == n and j0_lo == j0_hi and lo > 0
            # stop bisecting at a repeated root, a root on a member's pole or a rigid motion
            if isolated or hi - lo <= _BISECTION_RTOL * hi or hi < _BISECTION_RTOL * first:
                break
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if counts.at(mid)[0] < n else (lo, mid)
        if not isolated:
            roots[n - 1] = (lo + hi) / 2
            continue
        scale = _scale(mesh, (lo + hi) / 2)

        def crossing(omega, index=neg_lo, scale=scale):
            k = _dynamic_stiffness(mesh, omega)[0]
            return np.linalg.eigvalsh(_balanced(k, scale))[index]

        at_lo, at_hi = crossing(lo), crossing(hi)
        if at_lo <= 0 or at_hi >= 0:  # an end within rounding of the root: the count's sign
            roots[n - 1] = lo if abs(at_lo) < abs(at_hi) else hi
            continue
        roots[n - 1] = brentq(crossing, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps)
    return roots


class _Counts:
    """The Wittrick-Williams counts evaluated so far, in order of frequency (J rises with it)."""

    def __init__(self, mesh: _Mesh):
        self.mesh = mesh
        self.omega, self.j, self.values = [0.0], [0], {0.0: (0, 0, 0)}

    def at(self, omega: float) -> tuple[int, int, int]:
        if omega not in self.values:
            self.values[omega] = _count(self.mesh, omega)
            k = bisect.bisect(self.omega, omega)
            self.omega.insert(k, omega)
            self.j.insert(k, self.values[omega][0])
        return self.values[omega]

    def bracket(self, n: int) -> tuple[float, float]:
        """The tightest known (lo, hi) with J(lo) < n <= J(hi)."""
        k = bisect.bisect_left(self.j, n)
        return self.omega[k - 1], self.omega[k]


@dataclass(frozen=True)
class SectionModes:
    """Mass-normalised modes of a :class:`SectionedBeam`: frequencies and shape evaluators.

    ``int rho A psi^2 dx + sum m psi(x_m)^2 = 1``, each signed to correlate positively with
    sin(n pi x / L). Use :func:`section_modes` (or :meth:`SectionedBeam.modes`) to build one.
    """

    omega: np.ndarray  # rad/s, (modes,)
    x: np.ndarray  # node positions, (nodes,)
    beta: np.ndarray  # (modes, members)
    krylov: np.ndarray  # (modes, members) bool: coefficients are Krylov (else bounded basis)
    coefficients: np.ndarray  # (modes, members, 4), normalised

    def shape(self, x, derivative: int = 0) -> np.ndarray:
        """psi_n^(derivative)(x) for every mode, shape (modes, len(x)); derivative in 0, 1, 2.

        At a node the member to its right is used (the last member at x = L).
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        member = np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, self.x.size - 2)
        out = np.zeros((self.omega.size, x.size))
        for e in np.unique(member):
            at = member == e
            out[:, at] = _member_shape(
                self.beta[:, e],
                self.krylov[:, e],
                self.coefficients[:, e],
                x[at] - self.x[e],
                self.x[e + 1] - self.x[e],
                derivative,
            )
        return out


def _member_shape(beta, krylov, coefficients, xi, length, derivative):
    """A member's shapes (modes, points) at local positions xi from its coefficients."""
    b = beta[:, None]
    u = b * xi[None, :]
    # Krylov: w = sum_j a_j S_(j+1)(u); each derivative shifts S_j to S_(j-1) (S1' = S4)
    s = _krylov(np.where(krylov[:, None], u, 0.0))
    series = sum(coefficients[:, j, None] * s[(j - derivative) % 4] for j in range(4))
    # bounded: w = A cos u + B sin u + C exp(-u) + D exp(-(lambda - u))
    phase = u + derivative * np.pi / 2
    decay = np.exp(-np.where(krylov[:, None], 0.0, u))
    rise = np.exp(-np.where(krylov[:, None], 0.0, b * length - u))
    a, bb, c, d = (coefficients[:, j, None] for j in range(4))
    bounded = a * np.cos(phase) + bb * np.sin(phase) + (-1) ** derivative * c * decay + d * rise
    return b**derivative * np.where(krylov[:, None], series, bounded)


def _member_coefficients(members, beta, lengths, ei, d):
    """Each member's shape coefficients from its end values d = (w1, theta1, w2, theta2)."""
    lam = beta * lengths
    krylov = lam <= _KRYLOV_BELOW
    out = np.empty((beta.size, 4))
    for e in range(beta.size):
        if krylov[e]:  # from the left end: w, w'/beta, w''/beta^2, w'''/beta^3
            shear, moment = members[e][:2] @ d[e]  # F1 = EI w'''(0), M1 = -EI w''(0)
            b = beta[e]
            out[e] = [d[e][0], d[e][1] / b, -moment / ei[e] / b**2, shear / ei[e] / b**3]
            continue
        g = np.exp(-lam[e])
        c, s = np.cos(lam[e]), np.sin(lam[e])
        h = np.array([[1, 0, 1, g], [0, 1, -1, g], [c, s, g, 1], [-s, c, -g, 1]])
        out[e] = np.linalg.solve(h, d[e] * [1, 1 / beta[e], 1, 1 / beta[e]])
    return out, krylov


def _quadrature(mesh: _Mesh, lam: np.ndarray, order: int = 16):
    """Gauss-Legendre nodes and weights over each member, panels under pi in lambda each."""
    nodes, weights = np.polynomial.legendre.leggauss(order)
    xs, ws = [], []
    for e, (x0, length) in enumerate(zip(mesh.x[:-1], mesh.lengths)):
        edges = np.linspace(x0, x0 + length, int(np.ceil(lam[e] / np.pi)) + 2)
        half = np.diff(edges)[:, None] / 2
        xs.append((edges[:-1, None] + half * (nodes + 1)).ravel())
        ws.append((half * weights).ravel())
    return np.concatenate(xs), np.concatenate(ws)


def section_modes(beam: SectionedBeam, count: int) -> SectionModes:
    """The first ``count`` mass-normalised modes of ``beam``.

    Examples
    --------
    >>> m = section_modes(SectionedBeam((Section(2.0, 1.0, 3.0),)), 2)  # pinned
    >>> pinned = np.sqrt(2 / 6) * np.sin(np.pi * np.arange(1, 3) / 4)
    >>> bool(np.allclose(m.shape([0.5]).ravel(), pinned))
    True
    """
    mesh = _mesh(beam)
    omega = _frequencies(mesh, count)
    members = mesh.x.size - 1
    beta = np.empty((count, members))
    krylov = np.empty((count, members), bool)
    coefficients = np.empty((count, members, 4))
    for n, w in enumerate(omega):
        k, blocks, beta[n], _ = _dynamic_stiffness(mesh, w)
        scale = _scale(mesh, w)
        values, vectors = np.linalg.eigh(_balanced(k, scale))
        full = np.zeros(2 * mesh.x.size)
        full[mesh.free_dofs] = scale * vectors[:, np.argmin(np.abs(values))]
        ends = np.array([full[2 * e : 2 * e + 4] for e in range(members)])
        coefficients[n], krylov[n] = _member_coefficients(
            blocks, beta[n], mesh.lengths, mesh.ei, ends
        )
    modes = SectionModes(omega, mesh.x, beta, krylov, coefficients)
    x, w = _quadrature(mesh, beta.max(axis=0) * mesh.lengths)
    rho_a = mesh.rho_a[np.clip(np.searchsorted(mesh.x, x, side="right") - 1, 0, members - 1)]
    psi = modes.shape(x)
    at_masses = modes.shape(mesh.x)
    reference = np.sin(np.outer(np.arange(1, count + 1), np.pi * x / mesh.x[-1]))
    energy = psi**2 @ (w * rho_a) + at_masses**2 @ mesh.mass
    sign = np.where((psi * reference) @ w < 0, -1.0, 1.0)
    return SectionModes(
        omega, mesh.x, beta, krylov, coefficients * (sign / np.sqrt(energy))[:, None, None]
    )


def _static_stiffness(mesh: _Mesh) -> np.ndarray:
    """The Hermite-cubic stiffness of every member, exact for Bernoulli-Euler statics."""
    h, f = mesh.lengths, mesh.ei / mesh.lengths**3
    return np.array(
        [
            [12 * f, 6 * h * f, -12 * f, 6 * h * f],
            [6 * h * f, 4 * h**2 * f, -6 * h * f, 2 * h**2 * f],
            [-12 * f, -6 * h * f, 12 * f, -6 * h * f],
            [6 * h * f, 2 * h**2 * f, -6 * h * f, 4 * h**2 * f],
        ]
    ).transpose(2, 0, 1)


def static_slope_change(beam: SectionedBeam, moment_span, sensor_span) -> float:
    """Exact static response to a unit piezoelectric moment pair, as a slope change.

    The pair between ``moment_span = (x1, x2)`` adds the bending moment M = 1 N m there
    (EI w'' = m(x) - M chi(x)): nodal couples +M at x1 and -M at x2. Returns ``w'(g2) - w'(g1)``
    over ``sensor_span = (g1, g2)``, or ``w''(g)`` when g1 == g2 (taken inside the patch at its
    ends), as :func:`ppftool.numerics.beam.static_slope_change` does for the uniform beam.

    Raises
    ------
    ValueError
        When the supports leave a rigid-body motion free (:meth:`SectionedBeam.free_motions`).

    Examples
    --------
    >>> pinned = SectionedBeam((Section(1.0, 2.0, 1.5),))  # EI w'' = -M under the patch
    >>> round(static_slope_change(pinned, (0.15, 0.2), (0.15, 0.2)), 12)
    -0.025
    """
    if beam.free_motions():
        raise ValueError(f"the supports leave {' and '.join(beam.free_motions())} free")
    (x1, x2), (g1, g2) = moment_span, sensor_span
    mesh = _mesh(beam, (x1, x2, g1, g2))
    node = {x: int(np.argmin(np.abs(mesh.x - x))) for x in (x1, x2, g1, g2)}
    load = np.zeros(2 * mesh.x.size)
    load[2 * node[x1] + 1] += 1.0
    load[2 * node[x2] + 1] -= 1.0
    free = mesh.free_dofs
    k = _assemble(mesh, _static_stiffness(mesh), mesh.supports())
    w = np.zeros(2 * mesh.x.size)
    w[free] = np.linalg.solve(k, load[free])
    if g2 > g1:
        return float(w[2 * node[g2] + 1] - w[2 * node[g1] + 1])
    # a point gauge: the curvature of the member holding g (inside the patch at its ends)
    e = min(node[g1], mesh.x.size - 2) if node[g1] != node[x2] else node[g1] - 1
    length = mesh.lengths[e]
    xi = (g1 - mesh.x[e]) / length
    # second derivatives of the Hermite cubics over the member, times the end values
    n2 = np.array([12 * xi - 6, (6 * xi - 4) * length, 6 - 12 * xi, (6 * xi - 2) * length])
    return float(n2 @ w[2 * e : 2 * e + 4] / length**2)
