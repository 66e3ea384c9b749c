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
from ppftool.numerics.jit import lazy_njit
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
#: faster than this module's O(n^2) iteration (:attr:`RankOneLoop.worthwhile`). With the
#: compiled sweeps the two meet near 30 states (12 beam modes and three filters: the rule's
#: three-filter design 1.40 s either way); at the thesis beam's 46 the rule takes 1.6 s here
#: against 3.0 s dense.
STRUCTURED_FROM_STATES = 32
#: Terms of the Taylor series of the other poles' sum about a pole (:class:`PoleChannel`), the
#: bound on its remainder relative to the value it is added to, and the largest step from the
#: pole (as a fraction of the distance to the nearest other pole) at which the series is used.
_ORDER = 4
_SERIES_RTOL = 1e-17
_SERIES_REACH = 0.25
#: Fewer points than this are summed plainly: the series' bookkeeping costs more there.
_SERIES_FROM_POINTS = 24
# poles on each side, in order of imaginary part, among which a point's nearest pole is sought
_HOME_WINDOW = 3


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
        """The poles' order by imaginary part and that part sorted (to find each point's nearest
        pole), and per pole j: Taylor coefficients of the other terms, remainder factors, reach."""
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
        order = np.argsort(p.imag, kind="stable")
        return order, p.imag[order], g_coef, s_coef, fifth @ np.abs(r), fifth.sum(axis=1), nearest

    def evaluate(self, s):
        """``(H(s), H'(s), sum_k 1 / (s - p_k))`` at the points ``s``."""
        s = np.asarray(s, dtype=complex).ravel()
        if self.poles.size > 1 and s.size >= _SERIES_FROM_POINTS:
            return _channel_values(s, self.poles, self.residues, self.feedthrough, *self._series)
        empty = np.zeros((0, _ORDER), dtype=complex)
        return _channel_values(
            s, self.poles, self.residues, self.feedthrough, np.zeros(0, dtype=np.intp),
            np.zeros(0), empty, empty, np.zeros(0), np.zeros(0), np.zeros(0),
        )  # fmt: skip


@lazy_njit(error_model="numpy")
def _channel_values(
    s, poles, residues, feedthrough, order, imag, g_coef, s_coef, g_rem, s_rem, nearest
):
    """:meth:`PoleChannel.evaluate` at each point: the Taylor series about its nearest pole
    where the series' remainder bound is below rounding (``g_coef`` empty: never), else the
    plain sum over every pole. Compiled: the O(n) sums and the per-point bookkeeping are every
    Aberth-Ehrlich sweep's cost on a large plant.

    The nearest pole is sought among the ``_HOME_WINDOW`` on each side of the point's place in
    the poles' ``order`` by imaginary part (``imag`` sorted). A point within the series' reach
    (a quarter of the distance to the next pole) of a pole finds it there unless more poles
    than that lie between them in imaginary part; it then takes the plain sum, which is exact.
    """
    H = np.empty(s.size, dtype=np.complex128)
    dH = np.empty_like(H)
    S = np.empty_like(H)
    grow = 1.0 / (1.0 - _SERIES_REACH) ** 2
    for i in range(s.size):
        if g_coef.shape[0] > 0:
            at = np.searchsorted(imag, s[i].imag)
            j = order[min(at, poles.size - 1)]
            for c in range(max(at - _HOME_WINDOW, 0), min(at + _HOME_WINDOW, poles.size)):
                if abs(s[i] - poles[order[c]]) < abs(s[i] - poles[j]):
                    j = order[c]
            d = s[i] - poles[j]
            size = abs(d)
            if size > 0.0 and size <= _SERIES_REACH * nearest[j]:
                h = residues[j] / d
                dh = -residues[j] / (d * d)
                ss = 1.0 / d
                power = 1.0 + 0j
                for m in range(_ORDER):
                    h += g_coef[j, m] * power
                    ss += s_coef[j, m] * power
                    if m + 1 < _ORDER:
                        dh += (m + 1) * g_coef[j, m + 1] * power
                    power *= d
                h += feedthrough
                # the remainders, geometric series: |d|^4 sum |r_k| / dist^5 / (1 - reach)^2
                # for the value, (order + 1) |d|^3 ... for the slope
                bound = size**_ORDER * grow
                slope_bound = (_ORDER + 1) * size ** (_ORDER - 1) * grow
                if (
                    bound * g_rem[j] <= _SERIES_RTOL * abs(h)
                    and slope_bound * g_rem[j] <= _SERIES_RTOL * abs(dh)
                    and bound * s_rem[j] <= _SERIES_RTOL * abs(ss)
                ):
                    H[i], dH[i], S[i] = h, dh, ss
                    continue
        h = 0j
        dh = 0j
        ss = 0j
        for k in range(poles.size):
            d = s[i] - poles[k]
            size2 = d.real * d.real + d.imag * d.imag  # numba's complex 1 / 0 raises: not inf
            t = complex(d.real / size2, -d.imag / size2)
            rt = residues[k] * t
            h += rt
            dh -= rt * t
            ss += t
        H[i], dH[i], S[i] = feedthrough + h, dh, ss
    return H, dH, S


@lazy_njit(error_model="numpy")
def _repulsion(lam, active):
    """``sum_{j != a} 1 / (lam_a - lam_j)`` for each index ``a`` in ``active``."""
    out = np.zeros(active.size, dtype=np.complex128)
    for i in range(active.size):
        a = active[i]
        for j in range(lam.size):
            if j != a:
                d = lam[a] - lam[j]
                size = d.real * d.real + d.imag * d.imag
                out[i] += complex(d.real / size, -d.imag / size)
    return out


@lazy_njit(error_model="numpy")
def _log_derivative(s, H, dH, pole_sum, alpha, beta, tau, delta, feedthrough, weights, others):
    """:meth:`RankOneLoop.log_derivative` from the channel's values: the filter blocks'
    ``d_i'/d_i``, the other eigenvalues' terms and ``chi'/chi`` with ``chi = 1 - H sum c_i K_i``
    (compiled: a few blocks per point, called for every Aberth-Ehrlich sweep)."""

    def over(a, b):  # a / b, not finite for b = 0 (numba's complex division raises there)
        size = b.real * b.real + b.imag * b.imag
        return a * complex(b.real / size, -b.imag / size)

    out = np.empty(s.size, dtype=np.complex128)
    for i in range(s.size):
        x = s[i]
        total = pole_sum[i]
        K = 0j
        dK = 0j
        for b in range(tau.size):
            d = x * x - tau[b] * x + delta[b]
            dd = 2 * x - tau[b]
            num = alpha[b] * x + beta[b]
            total += over(dd, d)
            K += weights[b] * (feedthrough[b] + over(num, d))
            dK += weights[b] * over(alpha[b] * d - num * dd, d * d)
        for e in range(others.size):
            total += over(1.0 + 0j, x - others[e])
        chi = 1.0 - H[i] * K
        if chi == 0:  # an exact root (rounding can land there): P'/P is infinite, the step 0
            out[i] = np.inf
        else:
            out[i] = total - over(dH[i] * K + H[i] * dK, chi)
    return out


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
        H, dH, pole_sum = self.channel.evaluate(s)
        return _log_derivative(
            s, H, dH, pole_sum, self.alpha, self.beta, self.tau, self.delta,
            self.block_feedthrough, np.asarray(weights, dtype=float), self.others,
        )  # fmt: skip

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
                step = w / (1.0 - w * _repulsion(lam, active))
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
