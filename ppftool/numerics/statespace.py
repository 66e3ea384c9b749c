"""Linear-system helpers shared by every stage: poles, zeros and frequency responses.

Poles and zeros come from state space (eigenvalues and the Rosenbrock pencil), never from
polynomial roots, which lose accuracy on a 40-state beam and at fast sampling.
"""

import numpy as np

from ppftool.errors import ParameterError


def as_matrices(*matrices) -> tuple:
    """Each argument as a 2-D float array (scalars and vectors promoted), e.g. ``A, B, C, D``.

    Examples
    --------
    >>> [m.shape for m in as_matrices(1.0, [1.0, 2.0])]
    [(1, 1), (1, 2)]
    """
    return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in matrices)


def pole_frequency_damping(poles):
    """Natural frequency (Hz) and damping ratio of continuous-time poles.

    Parameters
    ----------
    poles : array_like of complex
        Poles in the s-plane (rad/s).

    Returns
    -------
    freq_hz, zeta : ndarray
        ``|s| / 2 pi`` and ``-Re(s) / |s|`` (``zeta = 1`` for a pole at the origin).

    Examples
    --------
    >>> f, z = pole_frequency_damping([-0.1 + 1j * 2 * np.pi])
    >>> round(float(f[0]), 4), round(float(z[0]), 5)
    (1.0001, 0.01591)
    """
    s = np.asarray(poles, dtype=complex)
    magnitude = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(magnitude > 0, -s.real / magnitude, 1.0)
    return magnitude / (2 * np.pi), zeta


def upper_half(values, tol=0.0):
    """The members of a set of conjugate pairs with positive imaginary part, sorted by |value|.

    Examples
    --------
    >>> upper_half([-1 - 3j, -1 + 3j, -2.0, -0.1 + 1j, -0.1 - 1j])
    array([-0.1+1.j, -1. +3.j])
    """
    v = np.asarray(values, dtype=complex)
    v = v[v.imag > tol]
    return v[np.argsort(np.abs(v))]


def transmission_zeros(A, B, C, D):
    """Finite transmission zeros of a square system from the Rosenbrock system pencil.

    The zeros are the finite generalized eigenvalues of ``[[A, B], [C, D]] - s [[I, 0], [0, 0]]``.
    Input and output channels are scaled to unit norm first: zeros do not depend on that scaling
    but the eigenvalue solver's accuracy does.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices (n x n, n x m, m x n, m x m); the system must be square.

    Returns
    -------
    ndarray of complex
        The finite zeros, in no particular order.

    Examples
    --------
    >>> A = np.array([[0.0, 1.0], [-4.0, -0.4]])  # 1 / (s^2 + 0.4 s + 4) times (s + 3)
    >>> z = transmission_zeros(A, [[0.0], [1.0]], [[3.0, 1.0]], [[0.0]])
    >>> np.round(z.real, 12)
    array([-3.])
    """
    A, B, C, D = as_matrices(A, B, C, D)
    n, m = A.shape[0], B.shape[1]
    if C.shape[0] != m:
        raise ParameterError(
            "C", f"transmission_zeros needs a square system, got {m} inputs, {C.shape[0]} outputs"
        )
    col = np.linalg.norm(np.vstack([B, D]), axis=0)
    row = np.linalg.norm(np.hstack([C, D]), axis=1)
    col[col == 0] = 1.0
    row[row == 0] = 1.0
    Bs, Cs, Ds = B / col, C / row[:, None], D / col / row[:, None]
    pencil_a = np.block([[A, Bs], [Cs, Ds]])
    pencil_e = np.zeros((n + m, n + m))
    pencil_e[:n, :n] = np.eye(n)
    import scipy.linalg  # here: show and model start without it

    alpha, beta = scipy.linalg.eig(pencil_a, pencil_e, right=False, homogeneous_eigvals=True)
    scale = np.maximum(np.abs(alpha), 1.0)
    finite = np.abs(beta) > 1e-9 * scale
    return alpha[finite] / beta[finite]


def modal_form(A, B, C, condition: float):
    """``(lam, V^-1 B, C V)``, the system in its eigenvector coordinates, when the eigenvectors'
    condition number is below ``condition`` (a response from it then loses about that factor
    times the rounding); ``None`` for a defective or nearly defective ``A``.

    Examples
    --------
    >>> lam, Bm, Cm = modal_form(np.diag([-1.0, -2.0]), np.ones((2, 1)), np.ones((1, 2)), 1e8)
    >>> lam.real.tolist(), (Cm @ Bm).real.round(12).tolist()
    ([-1.0, -2.0], [[2.0]])
    """
    lam, V = np.linalg.eig(A)
    if not np.linalg.cond(V) < condition:
        return None
    return lam, np.linalg.solve(V, B), C @ V


def frequency_response(A, B, C, D, freq_hz):
    """Frequency response ``C (j w I - A)^-1 B + D`` of a continuous system.

    Solved through the eigen-decomposition of ``A`` when it is well conditioned (every
    frequency then costs O(n m p)), otherwise by one linear solve per frequency.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices.
    freq_hz : array_like
        Frequencies in Hz.

    Returns
    -------
    ndarray of complex, shape (F, outputs, inputs)

    Examples
    --------
    >>> G = frequency_response([[-1.0]], [[1.0]], [[1.0]], [[0.0]], [0.0, 1 / (2 * np.pi)])
    >>> np.round(G[:, 0, 0], 12)  # 1 / (s + 1) at s = 0 and s = j
    array([1. +0.j , 0.5-0.5j])
    """
    A, B, C, D = as_matrices(A, B, C, D)
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    modal = modal_form(A, B, C, 1e8)
    if modal is not None:
        lam, Bm, Cm = modal
        G = np.einsum("pk,fk,km->fpm", Cm, 1.0 / (s[:, None] - lam[None, :]), Bm)
        return G + D[None, :, :]
    eye = np.eye(A.shape[0])
    return np.stack([C @ np.linalg.solve(si * eye - A, B) + D for si in s])


#: :func:`sampled_frequency_response` goes modal from this many states (below, the LU solves
#: are cheap), when the eigenvectors' condition number is below the bound (its error is about
#: that times the rounding, 1e-10 relative) ...
_MODAL_FROM_STATES = 96
MODAL_CONDITION = 1e6
#: ... and for this many frequencies at least (the decomposition costs a few LU solves).
_MODAL_FROM_FREQUENCIES = 8


def sampled_frequency_response(A, B, C, D, freq_hz, dt: float):
    """Frequency response ``C (zI - A)^-1 B + D`` of a sampled system at ``z = exp(j 2 pi f dt)``.

    A large system whose ``A`` is well diagonalisable (a modal plant) is solved through its
    eigen-decomposition, O(n) per frequency, as :func:`frequency_response` does; otherwise one
    LU solve per frequency (``numpy.linalg.solve`` on the stacked pencils), exact for any ``A``,
    defective or not, which a closed loop near a coalescence can be.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices.
    freq_hz : array_like
        Frequencies in Hz.
    dt : float
        Sample time, s.

    Returns
    -------
    ndarray of complex, shape (F, outputs, inputs)

    Examples
    --------
    >>> G = sampled_frequency_response([[0.5]], [[1.0]], [[1.0]], [[0.0]], [0.0], dt=0.1)
    >>> complex(G[0, 0, 0])  # 1 / (z - 0.5) at z = 1
    (2+0j)
    """
    A, B, C, D = as_matrices(A, B, C, D)
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    z = np.exp(2j * np.pi * f * dt)
    n = A.shape[0] if A.size else 0
    if n == 0:
        return np.broadcast_to(D, (f.size, *D.shape)).astype(complex)
    if n >= _MODAL_FROM_STATES and f.size >= _MODAL_FROM_FREQUENCIES:
        modal = modal_form(A, B, C, MODAL_CONDITION)
        if modal is not None:
            lam, Bm, Cm = modal
            G = np.einsum("pk,fk,km->fpm", Cm, 1.0 / (z[:, None] - lam[None, :]), Bm)
            return G + D[None, :, :]
    pencil = z[:, None, None] * np.eye(n) - A[None, :, :]
    x = np.linalg.solve(pencil, np.broadcast_to(B.astype(complex), (f.size, *B.shape)))
    return C[None, :, :] @ x + D[None, :, :]
