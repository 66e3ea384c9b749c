"""Root loci of loops whose state matrix is affine in one gain, ``A(g) = A0 + g E``.

This module owns the eigenvalue branches of such a pencil followed by continuity, the closest
approach of two branches (the PPF coalescence point), and the stability limit of the gain found by
bisection on eigenvalues. Every PPF loop is affine in each filter gain and in a common scale of all
gains, in continuous time and in the causal sampled loop alike, so ``design`` and ``discretize``
both build on it. Loci come from state-space eigenvalues, never from polynomial roots:
python-control's ``root_locus_map`` goes through the characteristic polynomial, which loses the
lightly damped poles of a 40-state beam.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ppftool.errors import ParameterError

# A step is accepted when every eigenvalue moved less than this fraction of its distance to the
# nearest other eigenvalue; otherwise the step is halved (the assignment could be ambiguous).
_SAFE_FRACTION = 0.3
# neighbours on each side, in order of imaginary part, that _nearest_other compares first
_WINDOW = 3
# Halvings allowed per grid step: below 2**-10 of a step only exact multiple roots stay ambiguous,
# and there either labelling is as good as the other.
_MAX_HALVINGS = 10


@dataclass(frozen=True, eq=False)
class RootLocus:
    """Eigenvalues of ``A0 + g E`` along increasing gains, one column per branch.

    Attributes
    ----------
    gains : ndarray, shape (K,)
        Increasing gains, including the points inserted where the branches were hard to follow.
    poles : ndarray of complex, shape (K, n)
        ``poles[k, j]`` is branch ``j`` at ``gains[k]``; a branch is followed by continuity from
        the open-loop eigenvalue ``poles[0, j]``.
    """

    gains: np.ndarray
    poles: np.ndarray

    def merged(self, other: "RootLocus") -> "RootLocus":
        """This locus and another one over a sub-range, columns already consistent, by gain."""
        gains = np.concatenate([self.gains, other.gains])
        order = np.argsort(gains, kind="stable")
        gains = gains[order]
        keep = np.concatenate([[True], np.diff(gains) > 0])
        poles = np.concatenate([self.poles, other.poles])[order]
        return RootLocus(gains[keep], poles[keep])


def match_eigenvalues(previous, current, predicted=None):
    """Order ``current`` so that entry j continues the branch at ``previous[j]``.

    The optimal assignment (``scipy.optimize.linear_sum_assignment`` on the distances to the
    ``predicted`` positions, ``previous`` when not given) keeps conjugate pairs and clustered
    poles apart better than a nearest-neighbour rule, and a linear prediction carries branches
    through true crossings, where two eigenvalues meet without interacting.

    Returns
    -------
    ordered : ndarray of complex
        ``current`` reordered.
    unambiguous : bool
        True when every eigenvalue lies within a safe fraction of its distance to the nearest
        other prediction, so the assignment cannot have swapped two branches.
    """
    previous = np.asarray(previous)
    predicted = previous if predicted is None else np.asarray(predicted)
    current = np.asarray(current)
    return _assigned(previous, current, predicted, _nearest_other(predicted))


def _assigned(previous, current, predicted, separation):
    """:func:`match_eigenvalues` with each prediction's distance to the others, ``separation``,
    already known."""
    distance = np.abs(predicted[:, None] - current[None, :])
    # when each prediction's nearest eigenvalue is a different one, within the safe fraction
    # (below 1/2) of that prediction's distance to the others, the pairing is the optimal
    # assignment itself: an exchange costs at least (1 - 2 x fraction) x the separations more.
    # So the O(n^3) assignment is paid only where that fails.
    nearest = distance.argmin(axis=1)
    if np.unique(nearest).size == nearest.size and _unambiguous(
        previous, current[nearest], predicted, separation
    ):
        return current[nearest], True
    from scipy.optimize import linear_sum_assignment

    _, columns = linear_sum_assignment(distance)
    ordered = current[columns]
    return ordered, _unambiguous(previous, ordered, predicted, separation)


def _unambiguous(previous, ordered, predicted, separation) -> bool:
    """Whether every entry of ``ordered`` lies within the safe fraction of its prediction's
    distance to the nearest other prediction, ``separation`` (so no assignment could have
    swapped two)."""
    scale = max(float(np.max(np.abs(previous), initial=0.0)), 1.0)
    miss = np.abs(ordered - predicted)
    return bool(np.all(miss <= _SAFE_FRACTION * separation + 1e-12 * scale))


def _nearest_other(points):
    """Each point's distance to the nearest other one, exact, in O(n log n) for many points.

    The points sorted by imaginary part are compared with their ``_WINDOW`` neighbours on each
    side; a point whose distance so found exceeds its imaginary gap to the first point beyond the
    window (so a point further on might be nearer) is compared with all of them. A root locus's
    poles lie along the imaginary axis, so that is rare, and this costs a fraction of a k-d tree.
    """
    points = np.asarray(points)
    n = points.size
    if n < 64:
        separation = np.abs(points[:, None] - points[None, :])
        np.fill_diagonal(separation, np.inf)
        return separation.min(axis=1)
    order = np.argsort(points.imag, kind="stable")
    p = points[order]
    best = np.full(n, np.inf)
    for k in range(1, _WINDOW + 1):
        d = np.abs(p[k:] - p[:-k])
        np.minimum(best[k:], d, out=best[k:])
        np.minimum(best[:-k], d, out=best[:-k])
    reach = np.full(n, np.inf)  # the imaginary gap to the nearer first point beyond the window
    gap = p.imag[_WINDOW + 1 :] - p.imag[: -_WINDOW - 1]
    np.minimum(reach[: -_WINDOW - 1], gap, out=reach[: -_WINDOW - 1])
    np.minimum(reach[_WINDOW + 1 :], gap, out=reach[_WINDOW + 1 :])
    unsure = np.flatnonzero(best > reach)
    if unsure.size:
        rows = np.abs(p[unsure, None] - p[None, :])
        rows[np.arange(unsure.size), unsure] = np.inf
        best[unsure] = rows.min(axis=1)
    out = np.empty(n)
    out[order] = best
    return out


def _continued(previous, current, predicted):
    """As :func:`match_eigenvalues` for ``current`` already found from ``predicted`` entry by entry.

    When every entry lies within the safe fraction of its distance to the nearest other
    prediction, that order is the assignment's own (any swap would cost more), so the O(n^3)
    assignment is only needed where the check fails.
    """
    separation = _nearest_other(predicted)
    if _unambiguous(previous, current, predicted, separation):
        return current, True
    return _assigned(previous, current, predicted, separation)


def _spectrum(A0, E, gain, guess, eigenvalues):
    """Eigenvalues of ``A0 + gain E`` and whether they are in ``guess``'s order.

    ``eigenvalues(gain, guess)``, when given, is a structured solver that returns them entry by
    entry from the guesses (or None, and the dense ``eigvals`` is used).
    """
    if eigenvalues is not None and guess is not None:
        found = eigenvalues(gain, guess)
        if found is not None:
            return found, True
    return np.linalg.eigvals(A0 + gain * E), False


def _follow(A0, E, g0, p0, v0, g1, halvings, out_gains, out_poles, eigenvalues=None):
    """Branches from (g0, p0) with slopes v0 to g1; returns (p1, v1)."""
    predicted = p0 + v0 * (g1 - g0)
    current, ordered = _spectrum(A0, E, g1, predicted, eigenvalues)
    match = _continued if ordered else match_eigenvalues
    p1, unambiguous = match(p0, current, predicted)
    gm = 0.5 * (g0 + g1)
    if not unambiguous and halvings > 0 and g0 < gm < g1:
        args = (halvings - 1, out_gains, out_poles, eigenvalues)
        pm, vm = _follow(A0, E, g0, p0, v0, gm, *args)
        return _follow(A0, E, gm, pm, vm, g1, *args)
    out_gains.append(g1)
    out_poles.append(p1)
    return p1, (p1 - p0) / (g1 - g0)


def root_locus(A0, E, gains, start=None, eigenvalues=None) -> RootLocus:
    """Eigenvalue branches of ``A0 + g E`` over a gain grid, followed by continuity.

    Each step predicts the branches linearly from the last one and assigns the new eigenvalues
    to the predictions; where that assignment is not unambiguous the step is halved (up to ten
    times), and the inserted points are kept in the result.

    Parameters
    ----------
    A0, E : array_like, shape (n, n)
        The loop matrix at zero gain and its derivative with respect to the gain.
    gains : array_like
        Increasing gains; the first is where the branches start.
    start : array_like of complex, optional
        Eigenvalues at ``gains[0]`` in the order the branches should have (e.g. labelled
        open-loop poles); they are matched to the computed ones first.
    eigenvalues : callable, optional
        ``(gain, guess) -> eigenvalues`` of ``A0 + gain E``, entry j found from ``guess[j]``
        (None where it fails): a structured solver such as
        :meth:`ppftool.numerics.secular.RankOneLoop.eigenvalues`, O(n^2) per gain where the
        dense ``eigvals`` (the default, and the fallback) is O(n^3).

    Returns
    -------
    RootLocus

    Examples
    --------
    >>> A0 = np.array([[0.0, 1.0], [-1.0, -0.2]])
    >>> E = np.array([[0.0, 0.0], [-1.0, 0.0]])  # the gain adds stiffness
    >>> locus = root_locus(A0, E, np.linspace(0, 3, 31))
    >>> np.round(np.abs(locus.poles[-1]), 6)  # sqrt(1 + 3)
    array([2., 2.])
    """
    A0 = np.asarray(A0, dtype=float)
    E = np.asarray(E, dtype=float)
    gains = np.asarray(gains, dtype=float)
    start = None if start is None else np.asarray(start, dtype=complex)
    p0, ordered = _spectrum(A0, E, gains[0], start, eigenvalues)
    if start is not None:
        p0, _ = (_continued if ordered else match_eigenvalues)(start, p0, start)
    v0 = np.zeros_like(p0)
    out_gains, out_poles = [gains[0]], [p0]
    for g0, g1 in zip(gains[:-1], gains[1:]):
        if g1 > g0:
            p0, v0 = _follow(
                A0, E, g0, p0, v0, g1, _MAX_HALVINGS, out_gains, out_poles, eigenvalues
            )
    return RootLocus(np.array(out_gains), np.array(out_poles))


def closest_approach(
    A0,
    E,
    locus: RootLocus,
    branch_a: int,
    branch_b: int,
    max_gain=np.inf,
    levels: int = 4,
    points: int = 17,
    eigenvalues=None,
):
    """The gain where two branches of a locus come closest (coalesce), refined near the minimum.

    The minimum over the locus's grid (gains in ``(0, max_gain)``) is bracketed by its neighbours
    and the bracket is re-sampled ``levels`` times with ``points`` points, each sub-locus followed
    by continuity from the bracket's lower end so the branch labels carry over (``eigenvalues``
    as in :func:`root_locus`).

    Returns
    -------
    gain : float
        The gain of closest approach.
    distance : float
        ``|s_a - s_b|`` there (rad/s in continuous time).
    locus : RootLocus
        The input locus with the refinement points merged in.

    Examples
    --------
    >>> A0 = np.array([[0.0, 1.0], [-1.0, -3.0]])  # s^2 + 3 s + 1 + g: real poles meet at g = 1.25
    >>> E = np.array([[0.0, 0.0], [-1.0, 0.0]])
    >>> gain, distance, _ = closest_approach(A0, E, root_locus(A0, E, np.linspace(0, 2, 21)), 0, 1)
    >>> round(gain, 3), distance < 1e-2
    (1.25, True)
    """
    for _ in range(levels + 1):
        distance = np.abs(locus.poles[:, branch_a] - locus.poles[:, branch_b])
        allowed = (locus.gains > 0) & (locus.gains < max_gain)
        if not allowed.any():
            raise ParameterError("max_gain", "no gain of the locus lies in (0, max_gain)")
        k = int(np.argmin(np.where(allowed, distance, np.inf)))
        if _ == levels:
            break
        lo, hi = max(k - 1, 0), min(k + 1, locus.gains.size - 1)
        grid = np.linspace(locus.gains[lo], locus.gains[hi], points)
        sub = root_locus(A0, E, grid, start=locus.poles[lo], eigenvalues=eigenvalues)
        locus = locus.merged(sub)
    return float(locus.gains[k]), float(distance[k]), locus


def continuous_stable(eigenvalues) -> bool:
    """Every eigenvalue strictly in the open left half plane.

    Examples
    --------
    >>> continuous_stable([-1.0 + 2j, -1.0 - 2j]), continuous_stable([0.0])
    (True, False)
    """
    return bool(np.max(np.real(eigenvalues)) < 0)


def discrete_stable(eigenvalues) -> bool:
    """Every eigenvalue strictly inside the unit circle.

    Examples
    --------
    >>> discrete_stable([0.5j, -0.9]), discrete_stable([1.0])
    (True, False)
    """
    return bool(np.max(np.abs(eigenvalues)) < 1)


def stability_limit(
    matrix_at: Callable[[float], np.ndarray],
    is_stable=continuous_stable,
    *,
    lower: float = 1e-3,
    upper: float = 1e4,
    rtol: float = 1e-10,
    eigenvalues=None,
) -> float:
    """The scale ``a*`` at which ``matrix_at(a)`` first loses stability as ``a`` grows from 0.

    A geometric march (factor 2**(1/4)) from ``lower`` finds the first unstable scale, then
    bisection on eigenvalues pins the crossing to ``rtol``. Loci whose stability comes and goes
    within one march step are not resolved; PPF loops lose stability once, at the DC crossing or
    (sampled) where a high mode leaves the unit circle.

    Parameters
    ----------
    matrix_at : callable
        ``a -> A(a)``, the loop matrix at scale ``a``.
    is_stable : callable
        Eigenvalues -> bool (:func:`continuous_stable` or :func:`discrete_stable`).
    lower, upper : float
        March range; ``0.0`` is returned when ``matrix_at(0)`` or ``matrix_at(lower)`` is
        already unstable, ``inf`` when ``matrix_at(upper)`` is still stable.
    eigenvalues : callable, optional
        ``(a, guess) -> eigenvalues`` of ``matrix_at(a)`` from guesses (None: the open loop's),
        or None where it fails, as in :func:`root_locus`: each scale is then solved from the
        eigenvalues at the last stable one.

    Returns
    -------
    float

    Examples
    --------
    >>> A = lambda a: np.array([[0.0, 1.0], [a - 1.0, -0.5]])  # stiffness 1 - a
    >>> round(stability_limit(A), 8)
    1.0
    """

    known = [None]  # the eigenvalues at the last stable scale: the next solve's guesses

    def stable(a):
        found = None if eigenvalues is None else eigenvalues(a, known[0])
        if found is None:
            found = np.linalg.eigvals(matrix_at(a))
        if is_stable(found):
            known[0] = found
            return True
        return False

    if not stable(0.0) or not stable(lower):
        return 0.0
    step = 2.0**0.25
    a_stable = lower
    while True:
        a_next = a_stable * step
        if a_next > upper:
            return np.inf
        if not stable(a_next):
            break
        a_stable = a_next
    a_unstable = a_next
    while a_unstable - a_stable > rtol * a_unstable:
        mid = 0.5 * (a_stable + a_unstable)
        if stable(mid):
            a_stable = mid
        else:
            a_unstable = mid
    return float(0.5 * (a_stable + a_unstable))
