"""Complex rational fits of frequency responses: the ``invfreqs`` that scipy lacks.

scipy has no counterpart of MATLAB's ``invfreqs`` (scipy issue 4497 is still open), so this module
owns one, for the low orders (2 to 4) that the ``identify`` stage fits band by band.

Given samples ``H_k`` of a response at ``s_k = j omega_k`` and weights ``w_k``, it fits

    H(s) ~ N(s) / D(s),   N of degree m, D monic of degree n, real coefficients,

by one of three methods of rising cost and accuracy:

- ``"levy"``: Levy's linear least squares (Levy 1959), minimising the equation error
  ``sum w |N - H D|^2``. One solve, but it weights the fit by ``|D|^2``, which is smallest at a
  resonance, and it treats the noisy ``H`` as a regressor: its poles are biased under noise.
- ``"sk"`` (default): Sanathanan-Koerner iterations (Sanathanan & Koerner 1963) from the Levy
  start, minimising ``sum w |N - H D|^2 / |D_prev|^2``; at the fixed point this is the output
  error ``sum w |H - N/D|^2`` to first order, so the bias of Levy's weighting is gone.
- ``"gn"``: the SK result refined by damped Gauss-Newton (Levenberg-Marquardt,
  ``scipy.optimize.least_squares``) on the output error itself, as ``invfreqs`` with ``iter`` does.

Frequencies are normalised by ``omega_scale`` (the geometric mean of the band's ends) before
fitting, which keeps the Vandermonde-like columns near unit size. Poles and zeros are eigenvalues
of the companion matrices of the *normalised* polynomials, scaled back; at these orders that is
as accurate as a state-space computation and much simpler.
"""

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ppftool.errors import ParameterError

Method = Literal["levy", "sk", "gn"]


@dataclass(frozen=True)
class RationalFit:
    """A fitted rational function ``H(s) = N(s) / D(s)`` of the Laplace variable (rad/s).

    Attributes
    ----------
    num, den : ndarray of float
        Coefficients in powers of ``s``, highest first (``numpy.polyval`` and
        ``scipy.signal.freqs`` order); ``den[0] == 1``.
    poles, zeros : ndarray of complex
        Roots of ``den`` and ``num`` (rad/s), conjugate pairs together, sorted by ``|root|``.
    gain : float
        ``num[0]``, so that ``H(s) = gain * prod(s - zeros) / prod(s - poles)``.
    omega_scale : float
        The frequency (rad/s) the fit was normalised by.
    iterations : int
        SK iterations plus Gauss-Newton function evaluations performed (0 for ``"levy"``).
    converged : bool
        Whether the iterations met their tolerance (always True for ``"levy"``).
    error : float
        The weighted output error ``sqrt(sum w |H - N/D|^2 / sum w)`` on the fitted data.
    """

    num: np.ndarray
    den: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    omega_scale: float
    iterations: int
    converged: bool
    error: float
    _num_normalised: np.ndarray = field(repr=False)
    _den_normalised: np.ndarray = field(repr=False)

    def response(self, omega) -> np.ndarray:
        """``N(j omega) / D(j omega)``, evaluated in normalised frequency for accuracy."""
        x = 1j * np.asarray(omega, dtype=float) / self.omega_scale
        return np.polyval(self._num_normalised, x) / np.polyval(self._den_normalised, x)


def fit_rational(
    omega,
    H,
    weights=None,
    num_order: int = 2,
    den_order: int = 2,
    *,
    method: Method = "sk",
    iterations: int = 30,
    tol: float = 1e-12,
) -> RationalFit:
    """Fit ``N(s)/D(s)`` with real coefficients and a monic ``D`` to complex response samples.

    Parameters
    ----------
    omega : array_like of float, shape (K,)
        Angular frequencies (rad/s) of the samples, positive.
    H : array_like of complex, shape (K,)
        The response at ``s = j omega``.
    weights : array_like of float, shape (K,), optional
        Non-negative weights on the squared error at each sample, as ``invfreqs``'s ``wt``
        (inverse variances of ``H`` for a maximum-likelihood fit). Default: all ones.
    num_order, den_order : int
        Degrees of ``N`` and ``D`` (``den_order = 0`` fits a polynomial).
    method : {"levy", "sk", "gn"}
        ``"levy"`` the linear start alone, ``"sk"`` Sanathanan-Koerner iterations from it,
        ``"gn"`` SK followed by Levenberg-Marquardt on the output error (see the module docstring).
    iterations : int
        Most SK iterations (``"sk"``, ``"gn"``).
    tol : float
        SK stops when the normalised denominator changes by less than ``tol`` (relative).

    Returns
    -------
    RationalFit

    Raises
    ------
    ParameterError
        (a ``ValueError``) naming the argument: mismatched shapes, non-finite data, non-positive
        frequencies, negative weights or orders, an unknown method, or too few weighted samples
        for the number of unknowns.

    Examples
    --------
    >>> w = np.linspace(50.0, 150.0, 200)
    >>> s = 1j * w
    >>> H = (s**2 + 2.0 * s + 120.0**2) / (s**2 + 1.0 * s + 100.0**2)
    >>> fit = fit_rational(w, H, num_order=2, den_order=2)
    >>> np.round(np.abs(fit.poles), 6)
    array([100., 100.])
    """
    omega = np.asarray(omega, dtype=float)
    H = np.asarray(H, dtype=complex)
    w = np.ones_like(omega) if weights is None else np.asarray(weights, dtype=float)
    _check_inputs(omega, H, w, num_order, den_order, method)
    scale = float(np.sqrt(omega.min() * omega.max()))
    x = 1j * omega / scale
    sqrt_w = np.sqrt(w)

    num, den = _linear_fit(x, H, sqrt_w, num_order, den_order)
    count, converged = 0, method == "levy"
    while not converged and count < iterations:
        count += 1
        previous = den
        num, den = _linear_fit(x, H, sqrt_w / np.abs(np.polyval(den, x)), num_order, den_order)
        converged = np.linalg.norm(den - previous) <= tol * np.linalg.norm(den)
    if method == "gn":
        num, den, evaluations, converged = _gauss_newton(x, H, sqrt_w, num, den)
        count += evaluations
    return _result(num, den, scale, count, converged, x, H, w)


def _check_inputs(omega, H, w, num_order, den_order, method):
    if method not in ("levy", "sk", "gn"):
        raise ParameterError("method", f"must be 'levy', 'sk' or 'gn' (got {method!r})")
    if omega.ndim != 1:
        raise ParameterError("omega", f"must be 1-D (got shape {omega.shape})")
    for name, value in (("H", H), ("weights", w)):
        if value.shape != omega.shape:
            raise ParameterError(
                name, f"must be 1-D of omega's length {omega.size} (got shape {value.shape})"
            )
    for name, value in (("omega", omega), ("H", H), ("weights", w)):
        if not np.all(np.isfinite(value)):
            raise ParameterError(name, "must be finite (holds NaN or infinite values)")
    if np.any(omega <= 0):
        raise ParameterError("omega", "must be positive")
    if np.any(w < 0):
        raise ParameterError("weights", "must be non-negative")
    for name, order in (("num_order", num_order), ("den_order", den_order)):
        if order < 0:
            raise ParameterError(name, f"must be >= 0 (got {order})")
    unknowns = num_order + 1 + den_order
    if 2 * np.count_nonzero(w) < unknowns:
        raise ParameterError(
            "weights",
            f"{np.count_nonzero(w)} weighted samples cannot determine {unknowns} coefficients",
        )


def _linear_fit(x, H, row_weight, num_order, den_order):
    """Weighted linear least squares for ``N(x) - H (D(x) - x^n) = H x^n`` (Levy / one SK step).

    Returns the normalised numerator and the monic normalised denominator, highest power first.
    """
    num_cols = x[:, None] ** np.arange(num_order, -1, -1)
    den_cols = -H[:, None] * x[:, None] ** np.arange(den_order - 1, -1, -1)
    M = np.hstack([num_cols, den_cols]) * row_weight[:, None]
    rhs = H * x**den_order * row_weight
    A = np.vstack([M.real, M.imag])
    b = np.concatenate([rhs.real, rhs.imag])
    col = np.linalg.norm(A, axis=0)
    col[col == 0] = 1.0
    theta = np.linalg.lstsq(A / col, b, rcond=None)[0] / col
    return theta[: num_order + 1], np.concatenate([[1.0], theta[num_order + 1 :]])


def _gauss_newton(x, H, sqrt_w, num, den):
    """Levenberg-Marquardt on the weighted output error ``sqrt(w) (N/D - H)`` (real, imaginary)."""
    m = num.size
    num_powers = x[:, None] ** np.arange(m - 1, -1, -1)
    den_powers = x[:, None] ** np.arange(den.size - 2, -1, -1)

    def split(theta):
        return theta[:m], np.concatenate([[1.0], theta[m:]])

    def residual(theta):
        n, d = split(theta)
        e = sqrt_w * (np.polyval(n, x) / np.polyval(d, x) - H)
        return np.concatenate([e.real, e.imag])

    def jacobian(theta):
        n, d = split(theta)
        dval = np.polyval(d, x)
        ratio = np.polyval(n, x) / dval
        J = (
            np.hstack([num_powers / dval[:, None], -den_powers * (ratio / dval)[:, None]])
            * sqrt_w[:, None]
        )
        return np.vstack([J.real, J.imag])

    import scipy.optimize  # here, not at the top: the stages' start-up does not pay for it

    start = np.concatenate([num, den[1:]])
    sol = scipy.optimize.least_squares(
        residual, start, jac=jacobian, method="lm", xtol=1e-14, ftol=1e-14
    )
    n, d = split(sol.x)
    if np.sum(residual(sol.x) ** 2) > np.sum(residual(start) ** 2):
        n, d = num, den  # never return worse than the SK start
    return n, d, int(sol.nfev), bool(sol.success)


def _result(num_n, den_n, scale, count, converged, x, H, w):
    # with s = scale x and D monic of degree n, the coefficient of s^k is that of x^k times
    # scale^(n - k), for the numerator and the denominator alike
    n = den_n.size - 1
    num = num_n * scale ** (n - np.arange(num_n.size - 1, -1, -1))
    den = den_n * scale ** (n - np.arange(n, -1, -1))
    poles = _roots(den_n) * scale
    zeros = _roots(num_n) * scale
    fitted = np.polyval(num_n, x) / np.polyval(den_n, x)
    total = np.sum(w)
    error = float(np.sqrt(np.sum(w * np.abs(fitted - H) ** 2) / total)) if total > 0 else 0.0
    return RationalFit(
        num=num,
        den=den,
        poles=poles,
        zeros=zeros,
        gain=float(num[0]),
        omega_scale=scale,
        iterations=count,
        converged=bool(converged),
        error=error,
        _num_normalised=num_n,
        _den_normalised=den_n,
    )


def _roots(coefficients):
    """Roots of a real polynomial (highest power first) as eigenvalues of its companion matrix."""
    c = np.trim_zeros(np.asarray(coefficients, dtype=float), "f")
    if c.size <= 1:
        return np.zeros(0, dtype=complex)
    companion = np.zeros((c.size - 1, c.size - 1))
    companion[0, :] = -c[1:] / c[0]
    companion[1:, :-1] = np.eye(c.size - 2)
    roots = np.linalg.eigvals(companion).astype(complex)
    return roots[np.lexsort((roots.imag, np.abs(roots)))]
