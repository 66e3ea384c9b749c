"""Eigenvalues of a loop closed through one scalar channel, from its open-loop parts, in O(n) each.

A PPF loop feeds one sensor through a bank of second-order filters back to one actuator, so its
loop matrix is the open loop's (block triangular: the plant's and the filters' poles) plus a
rank-one coupling. Its eigenvalues are therefore the roots of

    P(s) = prod_k (s - p_k) * prod_i d_i(s) * prod_e (s - e) * (1 - H(s) sum_i c_i K_i(s)),

with ``H(s) = h + sum_k r_k / (s - p_k)`` the plant channel in partial fractions (every pole,
both members of a conjugate pair), ``K_i(s) = k_i + (alpha_i s + beta_i) / d_i(s)`` the 2-state
filter blocks, ``d_i(s) = s^2 - tau_i s + delta_i``, their coupling weights ``c_i`` (the gains)
and ``e`` any open-loop eigenvalue outside the channel. ``P`` is monic of the loop matrix's
degree and ``P'/P`` costs O(n) at a point, so :class:`RankOneLoop` finds every eigenvalue by
Aberth-Ehrlich iteration from guesses (the eigenvalues at a nearby gain, as a root locus has
them) in O(n^2) per gain instead of the dense O(n^3); branches whose Newton step is already at
rounding after one evaluation skip the pairwise repulsion. The channel itself
(:class:`PoleChannel`) is evaluated near each of its poles from a Taylor series of the other
poles' sum, wherever its remainder is below rounding, so a root the loop barely moves (the
modes far from the filters, most of them) costs O(1): a gain step is O(n) plus O(n) per root
that moves.
:mod:`ppftool.numerics.continuous_loop` and :mod:`ppftool.numerics.discrete_loop` build one for
their loops (with :mod:`ppftool.numerics.rootlocus` continuing it along a gain); the dense
``eigvals`` stays the fallback where the iteration does not converge, and is used outright for
loops below :data:`STRUCTURED_FROM_STATES` states.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ppftool.errors import DataError
from ppftool.numerics.modal import modal_fractions

#: A root is converged when its last step is below this fraction of its modulus plus
#: ``_ABSOLUTE`` times the largest open-loop pole (roots through s = 0): the error left after
#: such a step is of the order of its square, below rounding.
_RELATIVE = 1e-10
_ABSOLUTE = 1e-15
_MAX_ITERATIONS = 60
#: A real plant's roots within this fraction of their modulus of the real axis are real: the
#: dense solver returns exactly real eigenvalues there, and the iteration leaves rounding.
_REAL_AXIS = 1e-12


#: Loops with fewer states than this take the dense ``eigvals``: below it LAPACK's O(n^3) is
#: faster than this module's O(n^2) Python iteration (:attr:`RankOneLoop.worthwhile`; on one
#: idle core the two meet near 60 states: 28 beam modes and three filters).
STRUCTURED_FROM_STATES = 64
#: Terms of the Taylor series of the other poles' sum about a pole (:class:`PoleChannel`), the
#: bound on its remainder relative to the value it is added to, and the largest step from the
#: pole (as a fraction of the distance to the nearest other pole) at which the series is used.
_ORDER = 4
_SERIES_RTOL = 1e-17
_SERIES_REACH = 0.25
#: Fewer points than this are summed plainly: the series' bookkeeping costs more there.
_SERIES_FROM_POINTS = 24


@dataclass(frozen=True, eq=False)
class PoleChannel:
    """A SISO channel ``H(s) = h + sum_k r_k / (s - p_k)``, every pole listed (conjugates too).

    :meth:`evaluate` returns ``H``, ``H'`` and ``sum_k 1 / (s - p_k)``. At a point ``s`` near a
    pole ``p_j`` the other poles' terms are a Taylor series in ``s - p_j`` (coefficients computed
    once, O(n^2)); the series is used where its remainder bound is below ``1e-17`` of the value,
    so it agrees with the plain O(n) sum to rounding, and the plain sum is used elsewhere.
    """

    poles: np.ndarray
    residues: np.ndarray
    feedthrough: float

    @classmethod
    def of_system(cls, A, B, C, feedthrough: float = 0.0) -> "PoleChannel | None":
        """The channel ``C (sI - A)^-1 B + feedthrough`` (one input column ``B``, one output row
        ``C``) from :func:`~ppftool.numerics.modal.modal_fractions`, each conjugate pair's
        partner listed too; ``None`` when ``A`` has no partial fractions (defective), where the
        loops keep the dense eigenvalues."""
        try:
            fractions = modal_fractions((A, B, C, np.zeros((1, 1))))
        except DataError:
            return None
        poles, residues = fractions.poles, fractions.residues[:, 0, 0]
        pair = poles.imag > 0
        return cls(
            np.concatenate([poles, poles[pair].conj()]),
            np.concatenate([residues, residues[pair].conj()]),
            float(feedthrough),
        )

    @cached_property
    def _series(self):
        """Per pole j: Taylor coefficients of the other terms, their remainder factors, reach."""
        from scipy.spatial import cKDTree

        p, r = self.poles, self.residues
        inv = p[:, None] - p[None, :]  # p_j - p_k
        np.fill_diagonal(inv, np.inf)
        inv = 1.0 / inv
        dist = np.abs(inv)  # 1 / |p_j - p_k|
        powers = [inv ** (m + 1) * (-1) ** m for m in range(_ORDER)]
        # sum_k r_k / (s - p_k) = sum_m delta^m sum_k r_k (-1)^m / (p_j - p_k)^(m + 1)
        g_coef = np.stack([w @ r for w in powers], axis=1)
        s_coef = np.stack([w.sum(axis=1) for w in powers], axis=1)
        fifth = dist ** (_ORDER + 1)
        nearest = 1.0 / dist.max(axis=1) if p.size > 1 else np.full(p.size, np.inf)
        xy = np.column_stack([p.real, p.imag])
        return cKDTree(xy), g_coef, s_coef, fifth @ np.abs(r), fifth.sum(axis=1), nearest

    def evaluate(self, s):
        """``(H(s), H'(s), sum_k 1 / (s - p_k))`` at the points ``s``."""
        s = np.asarray(s, dtype=complex)
        H = np.empty(s.size, dtype=complex)
        dH, S = np.empty_like(H), np.empty_like(H)
        exact = np.ones(s.size, dtype=bool)
        if self.poles.size > 1 and s.size >= _SERIES_FROM_POINTS:
            tree, g_coef, s_coef, g_rem, s_rem, nearest = self._series
            _, home = tree.query(np.column_stack([s.real, s.imag]))
            delta = s - self.poles[home]
            size = np.abs(delta)
            near = (size > 0) & (size <= _SERIES_REACH * nearest[home])
            if np.any(near):
                j, d = home[near], delta[near]
                powers = d[:, None] ** np.arange(_ORDER)
                slopes = np.arange(1, _ORDER) * powers[:, :-1]
                rj = self.residues[j]
                h = self.feedthrough + rj / d + np.sum(g_coef[j] * powers, axis=1)
                dh = -rj / d**2 + np.sum(g_coef[j, 1:] * slopes, axis=1)
                ss = 1.0 / d + np.sum(s_coef[j] * powers, axis=1)
                # the remainders, geometric series: |d|^4 sum |r_k| / dist^5 / (1 - reach)^2 for
                # the value, (4 - 3 reach) <= 5 times |d|^3 ... for the slope
                grow = 1.0 / (1.0 - _SERIES_REACH) ** 2
                bound = size[near] ** _ORDER * grow
                slope_bound = (_ORDER + 1) * size[near] ** (_ORDER - 1) * grow
                ok = (
                    (bound * g_rem[j] <= _SERIES_RTOL * np.abs(h))
                    & (slope_bound * g_rem[j] <= _SERIES_RTOL * np.abs(dh))
                    & (bound * s_rem[j] <= _SERIES_RTOL * np.abs(ss))
                )
                index = np.flatnonzero(near)[ok]
                H[index], dH[index], S[index] = h[ok], dh[ok], ss[ok]
                exact[index] = False
        if np.any(exact):
            t = 1.0 / (s[exact, None] - self.poles[None, :])
            H[exact] = self.feedthrough + t @ self.residues
            dH[exact] = -(t * t) @ self.residues
            S[exact] = t.sum(axis=1)
        return H, dH, S


@dataclass(frozen=True, eq=False)
class RankOneLoop:
    """The characteristic function of a loop closed through one channel (module docstring).

    Attributes
    ----------
    channel : PoleChannel
        ``H``.
    alpha, beta, tau, delta, block_feedthrough : ndarray, shape (F,)
        Each filter block ``k_i + (alpha_i s + beta_i) / (s^2 - tau_i s + delta_i)``.
    others : ndarray of complex
        Open-loop eigenvalues of the loop matrix that are in neither ``H`` nor a block.
    """

    channel: PoleChannel
    alpha: np.ndarray
    beta: np.ndarray
    tau: np.ndarray
    delta: np.ndarray
    block_feedthrough: np.ndarray
    others: np.ndarray

    @property
    def degree(self) -> int:
        """Number of eigenvalues (the loop matrix's order)."""
        return self.channel.poles.size + 2 * self.tau.size + self.others.size

    @property
    def worthwhile(self) -> bool:
        """Whether the loop is large enough for this solver to beat the dense one."""
        return self.degree >= STRUCTURED_FROM_STATES

    def open_loop(self) -> np.ndarray:
        """The loop's eigenvalues at zero coupling."""
        return self._open_loop.copy()

    @cached_property
    def _open_loop(self) -> np.ndarray:
        disc = np.sqrt((self.tau**2 / 4 - self.delta).astype(complex))
        blocks = np.concatenate([self.tau / 2 + disc, self.tau / 2 - disc])
        return np.concatenate([self.channel.poles, blocks, self.others]).astype(complex)

    @cached_property
    def _scale(self) -> float:
        """The absolute part of the convergence test."""
        return _ABSOLUTE * max(float(np.max(np.abs(self._open_loop), initial=0.0)), 1.0)

    def log_derivative(self, s, weights) -> np.ndarray:
        """``P'(s) / P(s)`` at the points ``s`` with coupling ``weights`` (one per block)."""
        s = np.asarray(s, dtype=complex)
        c = np.asarray(weights, dtype=float)
        H, dH, pole_sum = self.channel.evaluate(s)
        d = s[:, None] ** 2 - self.tau * s[:, None] + self.delta
        dd = 2 * s[:, None] - self.tau
        num = self.alpha * s[:, None] + self.beta
        K = (self.block_feedthrough + num / d) @ c
        dK = ((self.alpha * d - num * dd) / (d * d)) @ c
        chi = 1.0 - H * K
        dchi = -(dH * K + H * dK)
        others = (1.0 / (s[:, None] - self.others[None, :])).sum(axis=1)
        return pole_sum + (dd / d).sum(axis=1) + others + dchi / chi

    def eigenvalues(self, weights, guess=None):
        """Every root of ``P`` with coupling ``weights``, entry j found from ``guess[j]``.

        ``guess`` defaults to the open-loop eigenvalues. Returns None when the iteration does not
        converge (the caller then uses the dense matrix).
        """
        lam = self.open_loop() if guess is None else np.array(guess, dtype=complex)
        if lam.size != self.degree:
            raise ValueError(f"{lam.size} guesses for {self.degree} eigenvalues")
        if not np.any(weights):  # the open loop itself, its poles repeated or not
            from scipy.optimize import linear_sum_assignment

            _, columns = linear_sum_assignment(np.abs(lam[:, None] - self._open_loop[None, :]))
            return self._open_loop[columns]
        scale = self._scale
        active = np.arange(lam.size)
        with np.errstate(all="ignore"):
            step = self._newton(lam, weights, scale)
            if step is None:
                return None
            # a step already at rounding is final; the others need the pairwise repulsion
            done = np.abs(step) <= _RELATIVE * np.abs(lam) + scale
            lam[done] -= step[done]
            active = active[~done]
            for _ in range(_MAX_ITERATIONS):
                if active.size == 0:
                    break
                w = 1.0 / self.log_derivative(lam[active], weights)
                diff = lam[active][:, None] - lam[None, :]
                diff[np.arange(active.size), active] = np.inf
                step = w / (1.0 - w * (1.0 / diff).sum(axis=1))
                landed = ~np.isfinite(step)
                if np.any(landed):
                    # a step that lands exactly on an open-loop pole: the root is there to
                    # rounding (a mode the loop barely moves); anything else failed
                    if not np.all(self._on_pole(lam[active[landed]])):
                        return None
                    step[landed] = 0.0
                lam[active] -= step
                active = active[np.abs(step) > _RELATIVE * np.abs(lam[active]) + scale]
            else:
                return None
        real = np.abs(lam.imag) <= _REAL_AXIS * np.abs(lam) + scale
        lam = np.where(real, lam.real + 0j, lam)
        return np.where(np.abs(lam) <= scale, 0j, lam)  # a held input's z = 0, as dense has it

    def _on_pole(self, s) -> np.ndarray:
        """Whether each point is exactly one of the open-loop eigenvalues."""
        return np.any(s[:, None] == self._open_loop[None, :], axis=1)

    def _newton(self, lam, weights, scale):
        """The Newton step ``P/P'`` at every point, a point on an open-loop pole moved off it."""
        w = 1.0 / self.log_derivative(lam, weights)
        stuck = ~np.isfinite(w)
        if np.any(stuck):  # exactly on a pole: P'/P is undefined there, step off by rounding,
            # each point in its own direction (a repeated pole's guesses must part)
            turn = np.exp(1j * (np.pi / 4 + 2.399963 * np.arange(np.count_nonzero(stuck))))
            lam[stuck] += 1e-9 * np.maximum(np.abs(lam[stuck]), scale / _ABSOLUTE) * turn
            w[stuck] = 1.0 / self.log_derivative(lam[stuck], weights)
        return w if np.all(np.isfinite(w)) else None


def block_coefficients(blocks):
    """``alpha, beta, tau, delta, k`` of 2-state SISO blocks ``(A, B, C, D)``.

    ``C adj(sI - A) B = alpha s + beta`` and ``det(sI - A) = s^2 - tau s + delta``.

    Examples
    --------
    >>> w = 3.0  # w^2 / (s^2 + 2 zeta w s + w^2) with zeta = 0.1
    >>> block_coefficients([([[0.0, w], [-w, -0.6]], [[0.0], [w]], [[1.0, 0.0]], [[0.0]])])
    (array([0.]), array([9.]), array([-0.6]), array([9.]), array([0.]))
    """
    rows = []
    for A, B, C, D in blocks:
        (a11, a12), (a21, a22) = np.asarray(A, dtype=float)
        b1, b2 = np.asarray(B, dtype=float).ravel()
        c1, c2 = np.asarray(C, dtype=float).ravel()
        rows.append(
            (
                c1 * b1 + c2 * b2,
                c1 * (a12 * b2 - a22 * b1) + c2 * (a21 * b1 - a11 * b2),
                a11 + a22,
                a11 * a22 - a12 * a21,
                float(np.asarray(D, dtype=float).ravel()[0]),
            )
        )
    return (
        tuple(np.array(column, dtype=float) for column in zip(*rows))
        if rows
        else ((np.zeros(0),) * 5)
    )
