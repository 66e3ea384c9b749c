"""Modal form: second-order modes as 2x2 state-space blocks, and partial fractions.

The model stage builds its beam this way and the identification its fitted plant: one block
``[[0, 1], [-w^2, -2 zeta w]]`` per mode, states ``[q, q']`` (the modal coordinate and its rate),
the inputs entering the rate and the outputs reading the coordinate (and, for a fitted residue
with a real part, the rate) (:func:`modal_blocks`).

The other way round, any diagonalizable system splits into first-order terms ``R_k / (s - p_k)``
(:func:`modal_fractions`, from the eigenvectors of ``A``; :func:`zpk_fractions` from zeros, poles
and gain): the simulation integrates each term exactly, the FRF test runs its analyzer chain on
them and the placement design reads a mode's static gain from its term.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError
from ppftool.numerics.system import System, as_system


def modal_blocks(omega, zeta, b, c, d, c_rate=None, **names) -> System:
    """The state space of modes ``q_k'' + 2 zeta_k w_k q_k' + w_k^2 q_k = b_k . u``.

    Parameters
    ----------
    omega, zeta : array_like, shape (n,)
        Natural frequencies (rad/s) and damping ratios.
    b : array_like, shape (n, m)
        Each mode's input coefficients (rows of the rate equations of ``B``).
    c : array_like, shape (p, n)
        Each output's coefficients of the modal coordinates ``q``.
    d : array_like, shape (p, m)
        Feedthrough.
    c_rate : array_like, shape (p, n), optional
        Each output's coefficients of the rates ``q'`` (zero by default).
    **names
        ``inputs=`` and ``outputs=`` port names, passed to :class:`System`.

    Returns
    -------
    System
        Continuous, states ordered ``[q_1, q_1', q_2, q_2', ...]``.

    Examples
    --------
    >>> s = modal_blocks([2.0], [0.1], [[4.0]], [[1.0]], [[0.0]])
    >>> s.A
    array([[ 0. ,  1. ],
           [-4. , -0.4]])
    >>> float(s.dc_gain()[0, 0])
    1.0
    """
    omega = np.asarray(omega, dtype=float)
    zeta = np.asarray(zeta, dtype=float)
    b = np.atleast_2d(np.asarray(b, dtype=float))
    c = np.atleast_2d(np.asarray(c, dtype=float))
    n = omega.size
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, b.shape[1]))
    C = np.zeros((c.shape[0], 2 * n))
    i = 2 * np.arange(n)
    A[i, i + 1] = 1.0
    A[i + 1, i] = -(omega**2)
    A[i + 1, i + 1] = -2 * zeta * omega
    B[i + 1, :] = b
    C[:, i] = c
    if c_rate is not None:
        C[:, i + 1] = np.atleast_2d(np.asarray(c_rate, dtype=float))
    return System(A, B, C, np.atleast_2d(np.asarray(d, dtype=float)), **names)


# Above this eigenvector condition number ``A`` is treated as defective (repeated poles without a
# full set of eigenvectors): partial fractions of simple poles cannot represent it accurately.
MAX_EIGENVECTOR_CONDITION = 1e10


@dataclass(frozen=True, eq=False)
class ModalFractions:
    """A system's transfer matrix as a sum of first-order terms with simple poles.

    ``G(s) = D + sum_k R_k / (s - p_k) + conj(R_k) / (s - conj(p_k))`` over the pole pairs
    (``Im p_k > 0``: one member of each pair is stored, its partner carries the conjugate
    residue) ``+ sum_k R_k / (s - p_k)`` over the real poles (``Im p_k = 0``, ``R_k`` real).

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        The upper members of the pairs first, then the real poles (in LAPACK's order within
        each group), rad/s for a continuous system.
    residues : ndarray of complex, shape (n, outputs, inputs)
        Each pole's residue matrix (not doubled for a pair).
    feedthrough : ndarray, shape (outputs, inputs)
        ``D``.
    """

    poles: np.ndarray
    residues: np.ndarray
    feedthrough: np.ndarray

    @property
    def paired(self) -> np.ndarray:
        """True for the poles that stand for a conjugate pair (``Im p > 0``)."""
        return self.poles.imag > 0

    def channel(self, output: int = 0, input: int = 0) -> "ModalFractions":
        """The SISO fractions from one input to one output (indices).

        Examples
        --------
        >>> f = modal_fractions(System([[-1.0]], [[1.0, 2.0]], [[1.0]], [[0.0, 0.5]]))
        >>> g = f.channel(0, 1)
        >>> g.residues.shape, float(g.feedthrough[0, 0])
        ((1, 1, 1), 0.5)
        """
        rows, cols = [output], [input]
        return ModalFractions(
            self.poles, self.residues[:, rows][:, :, cols], self.feedthrough[np.ix_(rows, cols)]
        )

    def evaluate(self, s) -> np.ndarray:
        """``G(s)`` at complex ``s``, shape ``s.shape + (outputs, inputs)``.

        Examples
        --------
        >>> f = modal_fractions(System([[-2.0]], [[1.0]], [[3.0]], [[0.5]]))
        >>> complex(f.evaluate(0.0)[0, 0])
        (2+0j)
        """
        s = np.asarray(s, dtype=complex)[..., None, None, None]
        p = self.poles[:, None, None]
        r = self.residues
        partner = np.where(p.imag > 0, np.conj(r) / (s - np.conj(p)), 0.0)
        return (r / (s - p) + partner).sum(axis=-3) + self.feedthrough

    def frequency_response(self, freq_hz) -> np.ndarray:
        """``G(j 2 pi f)`` at ``freq_hz`` (Hz), shape (F, outputs, inputs)."""
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        return self.evaluate(2j * np.pi * f)

    def static_gains(self) -> np.ndarray:
        """Each term's contribution to the gain at s = 0, shape (n, outputs, inputs).

        ``-2 Re(R / p)`` for a pair, ``-R / p`` for a real pole; NaN for a pole at the origin.
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = self.residues / self.poles[:, None, None]
        weight = np.where(self.paired, 2.0, 1.0)[:, None, None]
        return -weight * ratio.real


def modal_fractions(system, parameter: str = "system") -> ModalFractions:
    """A system's partial fractions, from the eigen-decomposition of its (balanced) ``A``.

    ``A`` is balanced first (``scipy.linalg.matrix_balance`` without permutation, a diagonal
    similarity that leaves the transfer matrix unchanged: a modal block's displacement and
    velocity states differ in scale by ``omega``), then diagonalised; with ``A = V diag(p)
    V^-1`` each residue is ``R_k = (C V)[:, k] (V^-1 B)[k, :]``. LAPACK returns exact conjugate
    pairs and exactly real eigenvalues for a real matrix, so the pairs are found by the sign of
    the imaginary part.

    Parameters
    ----------
    system : System, control.StateSpace, scipy.signal system or (A, B, C, D)
        Any system :func:`ppftool.numerics.system.as_system` accepts; ``A`` must be
        diagonalizable (simple poles, or repeated ones with a full set of eigenvectors).
    parameter : str
        The argument's name in error messages.

    Returns
    -------
    ModalFractions

    Raises
    ------
    DataError
        When ``A`` is defective or nearly so (eigenvector condition number above
        ``MAX_EIGENVECTOR_CONDITION``).

    Examples
    --------
    One mode ``4 / (s^2 + 0.4 s + 4)``: the pair ``-0.2 +- 1.99 j`` with residue ``4 / (2j 1.99)``.

    >>> f = modal_fractions(([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [4.0]], [[1.0, 0.0]], [[0.0]]))
    >>> f.poles.round(4), f.residues[:, 0, 0].round(4)
    (array([-0.2+1.99j]), array([0.-1.005j]))
    >>> round(float(f.static_gains().sum()), 12), round(float(f.evaluate(0.0)[0, 0].real), 12)
    (1.0, 1.0)
    """
    A, B, C, D = as_system(system, parameter)
    n = A.shape[0]
    import scipy.linalg  # here: show and model start without it

    balanced, scale = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    scale = scale[0]
    lam, V = np.linalg.eig(balanced)
    cond = np.linalg.cond(V) if n else 1.0
    if not np.isfinite(cond) or cond > MAX_EIGENVECTOR_CONDITION:
        raise DataError(
            f"{parameter}: A is defective or nearly so (eigenvector condition number "
            f"{cond:.3g}): repeated poles have no partial fractions of simple poles"
        )
    b_modal = np.linalg.solve(V, B / scale[:, None])
    c_modal = (C * scale[None, :]) @ V
    residues = c_modal.T[:, :, None] * b_modal[:, None, :]  # (n, outputs, inputs)
    upper = lam.imag > 0
    real = lam.imag == 0
    if 2 * np.count_nonzero(upper) + np.count_nonzero(real) != n:
        raise DataError(f"{parameter}: the eigenvalues of A do not come in conjugate pairs")
    return ModalFractions(
        poles=np.concatenate([lam[upper], lam[real].real.astype(complex)]),
        residues=np.concatenate([residues[upper], residues[real].real.astype(complex)]),
        feedthrough=D.copy(),
    )


def zpk_fractions(zeros, poles, gain) -> ModalFractions:
    """Partial fractions of a real SISO ``gain prod(s - z) / prod(s - p)`` with simple poles.

    The residue at ``p_k`` is ``gain prod_i (p_k - z_i) / prod_{j != k} (p_k - p_j)``; the
    feedthrough is ``gain`` when there are as many zeros as poles (at most as many are allowed).
    A pole within ``1e-12 |p|`` of the real axis counts as real (filter design formulas leave
    such rounding), and one member of each pair is kept, as :class:`ModalFractions` stores them
    (in the order given).

    Examples
    --------
    >>> import scipy.signal
    >>> f = zpk_fractions(*scipy.signal.butter(2, 1.0, analog=True, output="zpk"))
    >>> f.poles.round(4), round(abs(complex(f.evaluate(1j)[0, 0])), 6)
    (array([-0.7071+0.7071j]), 0.707107)
    """
    z = np.asarray(zeros, dtype=complex)
    p = np.asarray(poles, dtype=complex)
    others = p[:, None] - p[None, :]
    np.fill_diagonal(others, 1.0)
    residues = gain * np.prod(p[:, None] - z[None, :], axis=1) / np.prod(others, axis=1)
    real = np.abs(p.imag) <= 1e-12 * np.abs(p)
    keep = real | (p.imag > 0)
    kept_poles = np.where(real, p.real, p)[keep].astype(complex)
    kept_residues = np.where(real, residues.real, residues)[keep].astype(complex)
    return ModalFractions(
        poles=kept_poles,
        residues=kept_residues[:, None, None],
        feedthrough=np.array([[float(gain) if z.size == p.size else 0.0]]),
    )
