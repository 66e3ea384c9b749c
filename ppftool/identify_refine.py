"""Step 4 of :mod:`ppftool.identify`: residues for the poles found, then a global refinement.

With the poles fixed, the residues of the partial fractions (and a constant quasi-static residual
for the modes out of band, when it lowers the error by 1 %) follow by weighted linear least
squares (:func:`fit_residues`); then poles, residues and residual are refined together by
nonlinear least squares on the complex log of ``H`` (:func:`refine`, by
:func:`levenberg_marquardt`), each pole within ``_TRUST`` standard errors of its band fit. The
fits run on a subset of the lines (:func:`fit_lines`). :class:`ModalSum` is the model they fit, and
:meth:`ModalSum.system` its modal realisation.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.numerics.modal import modal_blocks
from ppftool.numerics.system import System

# the global refinement moves a pole at most this many band-fit standard errors
_TRUST = 2.0


@dataclass(frozen=True)
class ModalSum:
    """``sum_k (b1_k s + b0_k) / (s^2 + 2 zeta_k w_k s + w_k^2) + feedthrough``, w in rad/s.

    Examples
    --------
    >>> m = ModalSum(np.array([2.0]), np.array([0.1]), np.array([4.0]), np.array([0.0]), 0.5)
    >>> complex(m.response(np.array([0j]))[0])
    (1.5+0j)
    >>> float(m.system().dc_gain()[0, 0])
    1.5
    """

    omega: np.ndarray
    zeta: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    feedthrough: float

    def response(self, s):
        """The sum at the complex frequencies ``s`` (rad/s), shape (F,)."""
        q = s[:, None] ** 2 + 2 * self.zeta * self.omega * s[:, None] + self.omega**2
        return ((self.b1 * s[:, None] + self.b0) / q).sum(axis=1) + self.feedthrough

    def sorted(self) -> "ModalSum":
        """The same sum, its terms by increasing ``omega``."""
        order = np.argsort(self.omega)
        return ModalSum(
            self.omega[order], self.zeta[order], self.b0[order], self.b1[order], self.feedthrough
        )

    def system(self) -> System:
        """The modal realisation: one 2x2 block per term, in this order, SISO.

        Block k: ``A_k = [[0, 1], [-w_k^2, -2 zeta_k w_k]]``, ``B_k = [0, beta_k]``,
        ``C_k = [b0_k / beta_k, b1_k / beta_k]`` with ``beta_k = sqrt(|b0_k|)`` (1 where
        ``b0_k = 0``); ``D`` is the feedthrough. Input ``control``, output ``sensor``.
        """
        beta = np.sqrt(np.abs(self.b0))
        beta[beta == 0] = 1.0
        return modal_blocks(
            self.omega,
            self.zeta,
            beta[:, None],
            (self.b0 / beta)[None, :],
            [[self.feedthrough]],
            c_rate=(self.b1 / beta)[None, :],
            inputs=("control",),
            outputs=("sensor",),
        )


def fit_lines(f, pairs):
    """The lines the global fits use, and how many lines of the grid each stands for.

    Near a pole or zero pair every line is kept; farther away, where the response is smooth, the
    spacing grows to 1/8 of the distance to the nearest pair (plus its half-power half-width), and
    each kept line's weight counts the lines it stands for, so the sums still approximate the
    whole band's. On a fine analyzer grid this keeps a tenth of the lines.

    Parameters
    ----------
    f : ndarray, shape (F,)
        The band's lines, Hz, evenly spaced.
    pairs : list of Pair
        The pole and zero pairs found (anything with ``omega``, rad/s, and ``zeta``).

    Returns
    -------
    lines : ndarray of int
        Indices of the kept lines, increasing.
    share : ndarray of float
        How many lines of ``f`` each kept line stands for (they sum to ``F``).
    """
    df = f[1] - f[0]
    centre = np.array([p.omega for p in pairs]) / (2 * np.pi)
    width = np.abs([p.zeta * p.omega for p in pairs]) / (2 * np.pi)
    distance = np.min(np.abs(f[:, None] - centre) + width, axis=1)
    wanted = np.cumsum(df / np.maximum(distance / 8, df))
    lines = np.flatnonzero(np.diff(np.floor(wanted), prepend=-1.0) > 0)
    return lines, np.diff(np.append(lines, f.size)).astype(float)


def _modal_columns(omega, zeta, s):
    """``w^2 / Q`` and ``w s / Q`` for every pair (Q its quadratic): the residue regressors."""
    q = s[:, None] ** 2 + 2 * zeta * omega * s[:, None] + omega**2
    return omega**2 / q, omega * s[:, None] / q, q


def fit_residues(omega, zeta, s, H, weight, allow_residual: bool) -> ModalSum:
    """Residues (and the quasi-static residual) for fixed poles by weighted linear least squares.

    Minimises ``sum w |H - H_fit|^2 / |H|^2``, the linearisation of the log error at ``H``; the
    constant term is kept only if it lowers that error by more than 1 %.

    Parameters
    ----------
    omega, zeta : ndarray, shape (n,)
        The poles' natural frequencies (rad/s) and damping ratios.
    s : ndarray of complex, shape (F,)
        ``j w`` of the fitted lines.
    H, weight : ndarray, shape (F,)
        The response and the weight of ``ln H`` on each line.
    allow_residual : bool
        Whether the constant quasi-static residual may be added.

    Returns
    -------
    ModalSum
        The poles given, the residues fitted; ``feedthrough`` 0 without the residual.
    """
    c0, c1, _ = _modal_columns(omega, zeta, s)
    sqrt_wr = np.sqrt(weight) / np.abs(H)
    best = None
    for with_residual in (False, True) if allow_residual else (False,):
        columns = [c0, c1] + ([np.ones((s.size, 1))] if with_residual else [])
        M = np.hstack(columns) * sqrt_wr[:, None]
        A = np.vstack([M.real, M.imag])
        b = np.concatenate([(H * sqrt_wr).real, (H * sqrt_wr).imag])
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        theta = np.linalg.lstsq(A / scale, b, rcond=None)[0] / scale
        sse = float(np.sum((A @ theta - b) ** 2))
        if best is None or sse < 0.99 * best[0]:
            best = (sse, theta, with_residual)
    _, theta, with_residual = best
    n = omega.size
    return ModalSum(
        omega=omega,
        zeta=zeta,
        b0=theta[:n] * omega**2,
        b1=theta[n : 2 * n] * omega,
        feedthrough=float(theta[2 * n]) if with_residual else 0.0,
    )


def log_cost(H_fit, H, weight) -> float:
    """The weighted squared complex log error ``sum w |ln(H_fit / H)|^2``."""
    return float(np.sum(weight * np.abs(np.log(H_fit / H)) ** 2))


def refine(modal: ModalSum, sections, s, H, weight) -> tuple[ModalSum, bool]:
    """Refine poles, residues and residual together on the complex log of ``H``.

    The residues fix the zeros and the gain, so this refines all of them at once. Each pole stays
    within ``_TRUST`` standard errors of its band fit (``sections``, in ``modal``'s order), so that
    it remains the pole its peak supports: the global fit polishes what each peak says and cannot
    buy a small gain elsewhere by leaving it (model error at the band's edges, from modes beyond
    them, would otherwise pull every pole).

    Parameters
    ----------
    modal : ModalSum
        The start (poles from the band fits, residues from :func:`fit_residues`).
    sections : list of Section
        The band fits of ``modal``'s poles, in its order (their standard errors bound the moves).
    s, H, weight : ndarray, shape (F,)
        ``j w``, the response and the weight of ``ln H`` on the fitted lines.

    Returns
    -------
    ModalSum, bool
        The model, and whether the refinement lowered the weighted error (if not, ``modal``
        itself).
    """
    sqrt_w = np.sqrt(weight)
    n = modal.omega.size
    with_residual = modal.feedthrough != 0.0

    def unpack(theta):
        omega, zeta = np.exp(theta[:n]), theta[n : 2 * n]
        d = float(theta[4 * n]) if with_residual else 0.0
        return ModalSum(
            omega, zeta, theta[2 * n : 3 * n] * omega**2, theta[3 * n : 4 * n] * omega, d
        )

    def residual(theta):
        return sqrt_w * np.log(unpack(theta).response(s) / H)

    def jacobian(theta):
        m = unpack(theta)
        c0, c1, q = _modal_columns(m.omega, m.zeta, s)
        term = (m.b1 * s[:, None] + m.b0) / q
        d_log_w = (
            (m.b1 * s[:, None] + 2 * m.b0)
            - term * (2 * m.zeta * m.omega * s[:, None] + 2 * m.omega**2)
        ) / q
        d_zeta = -term * 2 * m.omega * s[:, None] / q
        blocks = [d_log_w, d_zeta, c0, c1] + ([np.ones((s.size, 1))] if with_residual else [])
        return np.hstack(blocks) * (sqrt_w / m.response(s))[:, None]

    log_w = np.log([sec.pole.omega for sec in sections])
    zeta = np.array([sec.pole.zeta for sec in sections])
    reach_w = _TRUST * np.array([sec.sigma_log_omega for sec in sections])
    reach_z = _TRUST * np.array([sec.sigma_zeta for sec in sections])
    free = np.full(2 * n + with_residual, np.inf)
    lower = np.concatenate([log_w - reach_w, np.maximum(zeta - reach_z, 1e-6), -free])
    upper = np.concatenate([log_w + reach_w, np.minimum(zeta + reach_z, 0.5), free])
    theta0 = np.concatenate(
        [np.log(modal.omega), modal.zeta, modal.b0 / modal.omega**2, modal.b1 / modal.omega]
        + ([[modal.feedthrough]] if with_residual else [])
    )
    theta = levenberg_marquardt(residual, jacobian, np.clip(theta0, lower, upper), lower, upper)
    candidate = unpack(theta)
    if log_cost(candidate.response(s), H, weight) < log_cost(modal.response(s), H, weight):
        return candidate, True
    return modal, False


def levenberg_marquardt(residual, jacobian, theta, lower, upper, iterations=10, tol=1e-6):
    """Minimise ``sum |residual(theta)|^2`` (complex residuals) within box bounds.

    Levenberg-Marquardt with Marquardt's diagonal scaling on the normal equations, steps projected
    onto the box. ``scipy.optimize.least_squares`` does the same job, but its SVD of the tall
    Jacobian (two rows per line, tens of thousands of lines) costs ten times more per step than
    these p x p normal equations.

    Parameters
    ----------
    residual : callable
        ``theta -> r``, complex residuals, shape (K,).
    jacobian : callable
        ``theta -> J``, complex, shape (K, p): ``d r / d theta``.
    theta : ndarray, shape (p,)
        The start, inside the box.
    lower, upper : ndarray, shape (p,)
        The box (``-inf``, ``inf`` for a free parameter).
    iterations : int
        Most accepted steps.
    tol : float
        Stop when a step lowers the cost by less than ``tol`` of it.

    Returns
    -------
    ndarray, shape (p,)
        The parameters of the lowest cost found.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 20)
    >>> y = 2.0 * np.exp(-3.0 * t)
    >>> def residual(p):
    ...     return (p[0] * np.exp(-p[1] * t) - y).astype(complex)
    >>> def jacobian(p):
    ...     e = np.exp(-p[1] * t)
    ...     return np.stack([e, -p[0] * t * e], axis=1).astype(complex)
    >>> box = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    >>> p = levenberg_marquardt(residual, jacobian, np.array([1.0, 1.0]), *box, iterations=50,
    ...                         tol=1e-15)
    >>> np.round(p, 6)
    array([2., 3.])
    """
    r = residual(theta)
    cost = float(np.vdot(r, r).real)
    damping = 1e-3
    for _ in range(iterations):
        J = jacobian(theta)
        Jr = np.vstack([J.real, J.imag])  # real BLAS on the stacked parts: 5x faster than complex
        normal = Jr.T @ Jr
        gradient = Jr.T @ np.concatenate([r.real, r.imag])
        diagonal = np.maximum(np.diag(normal), 1e-300)
        while True:
            try:
                step = np.linalg.solve(normal + damping * np.diag(diagonal), -gradient)
            except np.linalg.LinAlgError:
                step = None
            if step is not None:
                trial = np.clip(theta + step, lower, upper)
                r_trial = residual(trial)
                cost_trial = float(np.vdot(r_trial, r_trial).real)
                if cost_trial < cost:
                    break
            damping *= 10
            if damping > 1e12:
                return theta
        decrease = cost - cost_trial
        theta, r, cost = trial, r_trial, cost_trial
        damping = max(damping / 10, 1e-9)
        if decrease <= tol * cost:
            break
    return theta
