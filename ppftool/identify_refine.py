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
import scipy.linalg

from ppftool.errors import ParameterError
from ppftool.numerics.modal import modal_blocks
from ppftool.numerics.statespace import upper_half
from ppftool.numerics.system import System

# the leakage kernel: the window sampled at this many points, its power spectrum at 1/STEPS of a
# line over +-LINES lines (beyond, a Hann window's power side lobes are below -60 dB)
_KERNEL_POINTS = 1024
_KERNEL_STEPS = 8
_KERNEL_LINES = 4
# the global refinement moves a pole at most this many band-fit standard errors
_TRUST = 2.0
#: A pole pair is kept when leaving it out raises the weighted error by at least this many times
#: its four parameters' share of the noise (an F statistic; pure noise gives about 1, and the
#: correlation of a windowed estimate's neighbouring lines and the model's own error a few times
#: that). On the corpus a pair fitted on an anti-resonance scored 39, the weakest real mode 1e5.
SUPPORT = 100.0
# ... and a candidate for that check only when a zero pair lies within this many half-power
# half-widths of it (a pole its zero all but cancels: a pair on an anti-resonance, a leftover)
_CANCELLING = 2.0
#: A mode with fewer lines than this in its half-power band (2 zeta f / df) is poorly resolved.
COARSE_LINES = 5.0
# ... its pole may move this many times its damping (ln w, and zeta itself) from the band fit
_COARSE_REACH = 0.5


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


def _residue_rows(c0, c1, with_residual: bool, H, weight):
    """The real least-squares rows of the residues (and the residual) for fixed poles.

    ``sum w |H - H_fit|^2 / |H|^2`` as ``|A theta - b|^2``, real and imaginary parts stacked;
    ``scale`` is each column's norm (1 for an empty one), for the solvers' conditioning.
    """
    columns = [c0, c1] + ([np.ones((H.size, 1))] if with_residual else [])
    sqrt_wr = np.sqrt(weight) / np.abs(H)
    M = np.hstack(columns) * sqrt_wr[:, None]
    A = np.vstack([M.real, M.imag])
    b = np.concatenate([(H * sqrt_wr).real, (H * sqrt_wr).imag])
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    return A, b, scale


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
    best = None
    for with_residual in (False, True) if allow_residual else (False,):
        A, b, scale = _residue_rows(c0, c1, with_residual, H, weight)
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


def least_supported(modal: ModalSum, s, H, weight, n_lines: int):
    """The pole pair the data support least, if they support it too little to keep.

    With the poles fixed, the residues are a linear least-squares fit (:func:`fit_residues`'s),
    and leaving pair k out removes its two columns: the weighted error then rises by
    ``theta_k^T (C_kk)^-1 theta_k``, ``theta_k`` its two coefficients and ``C_kk`` their block of
    ``(A^T A)^-1`` (the partial F statistic's numerator; every pair's at the cost of one solve).
    The pair of the smallest rise is unsupported when the rise is below :data:`SUPPORT` times what
    its four parameters would buy from noise alone (``4 sigma^2``, ``sigma^2`` the fit's residual
    variance per real degree of freedom): a pair fitted on an anti-resonance, or on the leftover of
    another pair, lowers the error a little where the background is imperfect; a resonance lowers
    it by orders of magnitude more.

    Parameters
    ----------
    modal : ModalSum
        The fitted model (its feedthrough, zero or not, says whether the residual is fitted).
    s, H, weight : ndarray, shape (K,)
        The fitted lines (``j w``), the response and the weights of ``ln H``.
    n_lines : int
        The lines they stand for (the band's), for the degrees of freedom.

    Returns
    -------
    int or None
        The index of the unsupported pair in ``modal``, or None when every pair is supported.
    """
    n = modal.omega.size
    if n < 2:
        return None
    c0, c1, _ = _modal_columns(modal.omega, modal.zeta, s)
    A, b, scale = _residue_rows(c0, c1, modal.feedthrough != 0.0, H, weight)
    # A = QR: theta = R^-1 Q^T b and (A^T A)^-1 = R^-1 R^-T, a third of an SVD's cost
    Q, R = np.linalg.qr(A / scale)
    qb = Q.T @ b
    theta = scipy.linalg.solve_triangular(R, qb)
    noise = max(float(b @ b - qb @ qb), 0.0) / max(2 * n_lines - 4 * n - 1, 1)
    R_inv = scipy.linalg.solve_triangular(R, np.eye(R.shape[0]))
    inverse = R_inv @ R_inv.T
    rises = []
    for k in range(n):
        pair = [k, n + k]
        block = inverse[np.ix_(pair, pair)]
        rises.append(float(theta[pair] @ np.linalg.solve(block, theta[pair])))
    # only a pair a zero pair all but cancels is a candidate: where the model misses something
    # (a mode not found), the residual variance is model error, and every pair looks weak
    zeros = upper_half(modal.system().zeros())
    cancelled = [
        zeros.size > 0 and np.min(np.abs(np.abs(zeros) - w)) < _CANCELLING * z * w
        for w, z in zip(modal.omega, modal.zeta)
    ]
    rises = np.where(cancelled, rises, np.inf)
    k = int(np.argmin(rises))
    return k if rises[k] < SUPPORT * 4 * noise else None


def log_cost(H_fit, H, weight) -> float:
    """The weighted squared complex log error ``sum w |ln(H_fit / H)|^2``."""
    return float(np.sum(weight * np.abs(np.log(H_fit / H)) ** 2))


def log_jacobian(modal: ModalSum, s, weight, with_residual: bool) -> np.ndarray:
    """The Jacobian of the weighted log residual ``sqrt(w) ln(H_fit / H)`` of a modal sum.

    Parameters, in this order: ``ln w_k``, ``zeta_k``, ``b0_k / w_k^2``, ``b1_k / w_k`` (each for
    every term), then the feedthrough when ``with_residual``.

    Returns
    -------
    ndarray of complex, shape (F, 4 n [+ 1])
    """
    m = modal
    c0, c1, q = _modal_columns(m.omega, m.zeta, s)
    term = (m.b1 * s[:, None] + m.b0) / q
    d_log_w = (
        (m.b1 * s[:, None] + 2 * m.b0) - term * (2 * m.zeta * m.omega * s[:, None] + 2 * m.omega**2)
    ) / q
    d_zeta = -term * 2 * m.omega * s[:, None] / q
    blocks = [d_log_w, d_zeta, c0, c1] + ([np.ones((s.size, 1))] if with_residual else [])
    return np.hstack(blocks) * (np.sqrt(weight) / m.response(s))[:, None]


@dataclass(frozen=True)
class Leakage:
    """What a windowed (Welch) estimate does to an FRF: ``E[H1](f) = sum_j K_j H(f + d_j)``.

    For an excitation white over the window's main lobe, ``E[Pxy] / E[Pxx]`` is the FRF
    convolved with the window's normalised power spectrum ``|W(nu)|^2`` (Bendat & Piersol,
    *Random Data*, 11.5): the kernel ``K`` sampled at ``d_j`` (Hz), a fraction of a line apart over
    the main lobe and the first side lobes. A lightly damped peak is lowered and broadened; with
    two or three lines in its half-power band a Hann window adds about 1 % to the damping a plain
    fit finds.

    Attributes
    ----------
    offsets_hz : ndarray (J,)
        The ``d_j``.
    weights : ndarray (J,)
        The ``K_j``, summing to 1.
    """

    offsets_hz: np.ndarray
    weights: np.ndarray

    @classmethod
    def of_window(cls, window: str, df: float) -> "Leakage":
        """The kernel of a scipy window (name) on lines ``df`` apart.

        Examples
        --------
        >>> k = Leakage.of_window("hann", 0.5)
        >>> round(float(k.weights.sum()), 12), bool(abs(np.sum(k.weights * k.offsets_hz)) < 1e-12)
        (1.0, True)
        >>> k.offsets_hz[[0, -1]]  # four lines either side
        array([-2.,  2.])
        """
        import scipy.signal

        taper = scipy.signal.get_window(window, _KERNEL_POINTS)
        power = np.abs(np.fft.fft(taper, _KERNEL_POINTS * _KERNEL_STEPS)) ** 2
        j = np.arange(-_KERNEL_LINES * _KERNEL_STEPS, _KERNEL_LINES * _KERNEL_STEPS + 1)
        weights = power[j % power.size]
        return cls(j * df / _KERNEL_STEPS, weights / weights.sum())

    @classmethod
    def on_grid(cls, window: str, f) -> "Leakage | None":
        """The kernel of ``window`` on the lines ``f``, or None where they are not evenly spaced
        (a kernel in lines then means nothing).

        Raises
        ------
        ParameterError
            On ``window`` for a name scipy does not know.
        """
        import scipy.signal

        try:
            scipy.signal.get_window(window, 16)
        except (TypeError, ValueError) as exc:
            raise ParameterError("window", f"{window!r} is not a scipy window: {exc}") from None
        df = np.diff(f)
        if np.max(np.abs(df - df[0])) > 1e-6 * df[0]:
            return None
        return cls.of_window(window, float(df[0]))

    def smeared(self, modal: ModalSum, s) -> np.ndarray:
        """The estimate's expected FRF at ``s = j w``: the kernel applied to the model."""
        return self._apply(modal.response, s)

    def smeared_log_jacobian(self, modal: ModalSum, s, weight, with_residual: bool):
        """:func:`log_jacobian` of the smeared model (the kernel applied to each derivative)."""

        def derivatives(points):
            return (
                log_jacobian(modal, points, np.ones(points.size), with_residual)
                * (modal.response(points)[:, None])
            )

        raw = self._apply(derivatives, s)
        return raw * (np.sqrt(weight) / self.smeared(modal, s))[:, None]

    def _apply(self, function, s):
        points = (s[:, None] + 2j * np.pi * self.offsets_hz).ravel()
        values = function(points)
        shaped = values.reshape(s.size, self.offsets_hz.size, *values.shape[1:])
        return np.tensordot(self.weights, shaped, axes=(0, 1))


def refine(
    modal: ModalSum, sections, s, H, weight, df: float, leakage: Leakage | None = None
) -> tuple[ModalSum, bool]:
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
    df : float
        The measurement's line spacing, Hz (how many lines a mode's half-power band holds).
    leakage : Leakage, optional
        The window of the estimate, when known: the fit then compares the smeared model with the
        data on the lines around the poorly resolved modes (fewer than :data:`COARSE_LINES` lines
        in the half-power band), so the damping it returns is the structure's, not the window's.

    Returns
    -------
    ModalSum, bool
        The model, and whether the refinement lowered the weighted error (if not, ``modal``
        itself).
    """
    sqrt_w = np.sqrt(weight)
    n = modal.omega.size
    with_residual = modal.feedthrough != 0.0
    log_w = np.log([sec.pole.omega for sec in sections])
    zeta = np.array([sec.pole.zeta for sec in sections])

    def unpack(theta):
        omega, zeta = np.exp(theta[:n]), theta[n : 2 * n]
        d = float(theta[4 * n]) if with_residual else 0.0
        return ModalSum(
            omega, zeta, theta[2 * n : 3 * n] * omega**2, theta[3 * n : 4 * n] * omega, d
        )

    # a band fit's errors are not all in its standard errors: with few lines in the half-power
    # band its background quartic and the window's leakage bias the pole by a fair share of the
    # half-width (a quarter of it on the corpus's 3-line bands), so there the reach is wider
    lines_in_band = 2 * zeta * np.exp(log_w) / (2 * np.pi) / df
    coarse = np.where(lines_in_band < COARSE_LINES, _COARSE_REACH * zeta, 0.0)
    # the leakage is modelled on the lines around the poorly resolved modes, where it matters;
    # elsewhere the response is smooth over the kernel and the plain model is the estimate's
    smeared = np.zeros(s.size, dtype=bool)
    if leakage is not None:
        f = s.imag / (2 * np.pi)
        for w, z, lines in zip(np.exp(log_w), zeta, lines_in_band):
            if lines < COARSE_LINES:
                reach = (_KERNEL_LINES + 2) * df + 3 * z * w / (2 * np.pi)
                smeared |= np.abs(f - w / (2 * np.pi)) <= reach

    def model(m):
        out = m.response(s)
        if smeared.any():
            out[smeared] = leakage.smeared(m, s[smeared])
        return out

    def residual(theta):
        return sqrt_w * np.log(model(unpack(theta)) / H)

    def jacobian(theta):
        m = unpack(theta)
        out = log_jacobian(m, s, weight, with_residual)
        if smeared.any():
            out[smeared] = leakage.smeared_log_jacobian(
                m, s[smeared], weight[smeared], with_residual
            )
        return out

    reach_w = np.maximum(_TRUST * np.array([sec.sigma_log_omega for sec in sections]), coarse)
    reach_z = np.maximum(_TRUST * np.array([sec.sigma_zeta for sec in sections]), coarse)
    free = np.full(2 * n + with_residual, np.inf)
    lower = np.concatenate([log_w - reach_w, np.maximum(zeta - reach_z, 1e-6), -free])
    upper = np.concatenate([log_w + reach_w, np.minimum(zeta + reach_z, 0.5), free])
    theta0 = np.concatenate(
        [np.log(modal.omega), modal.zeta, modal.b0 / modal.omega**2, modal.b1 / modal.omega]
        + ([[modal.feedthrough]] if with_residual else [])
    )
    theta = levenberg_marquardt(residual, jacobian, np.clip(theta0, lower, upper), lower, upper)
    candidate = unpack(theta)
    if log_cost(model(candidate), H, weight) < log_cost(model(modal), H, weight):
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
