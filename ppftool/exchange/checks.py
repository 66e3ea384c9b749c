"""The checks every imported array goes through: numeric, a vector, real where it must be, and
finite, each failure one :class:`~ppftool.errors.DataError` naming the file and the place; the
fewest lines an imported FRF may have; how a default name finds a file's column or variable."""

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from ppftool.errors import DataError

MIN_LINES = 16
"""Fewest frequency lines (above 0 Hz) an imported FRF may have: what ``identify`` needs."""


def find_name(available: Iterable[str], names: Sequence[str]) -> list[str]:
    """The names among ``available`` that one of ``names`` finds, tried in order: the first one
    that is there as it is, else every one equal to it ignoring case (more than one: the caller
    cannot choose).

    Examples
    --------
    >>> find_name(["Freq", "Coherence", "coh"], ("coherence", "coh"))
    ['Coherence']
    >>> find_name(["Coh", "COH"], ("coherence", "coh")), find_name(["f"], ("H",))
    (['Coh', 'COH'], [])
    """
    available = list(available)
    for name in names:
        if name in available:
            return [name]
        folded = [a for a in available if a.casefold() == name.casefold()]
        if folded:
            return folded
    return []


def is_whole_number(value) -> bool:
    """True for an int (numpy's too), False for bools and everything else.

    Examples
    --------
    >>> [is_whole_number(v) for v in (3, np.int64(3), True, 3.0)]
    [True, True, False, False]
    """
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def require_finite(values: np.ndarray, label: str, position: Callable[[int], str]) -> None:
    """Raise :class:`DataError` at the first NaN or infinite entry of ``values``.

    Parameters
    ----------
    values : ndarray, shape (n,)
        Real or complex.
    label : str
        What the file calls them (a column, a variable).
    position : callable
        Index -> where that entry is in the file (``"frf.csv line 12"``).

    Examples
    --------
    >>> require_finite(np.array([1.0, np.nan]), "y", lambda i: f"rec.npy row {i + 1}")
    Traceback (most recent call last):
    ...
    ppftool.errors.DataError: rec.npy row 2: y is nan (expected a finite number)
    """
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise DataError(f"{position(i)}: {label} is {values[i]} (expected a finite number)")


def numeric_vector(value, label: str, path: str) -> np.ndarray:
    """``value`` as a 1-D numeric array, or :class:`DataError`: not numeric or not a vector.

    Examples
    --------
    >>> numeric_vector(np.array([[1.0, 2.0]]), "f", "frf.mat")
    Traceback (most recent call last):
    ...
    ppftool.errors.DataError: frf.mat: f has shape (1, 2); expected a vector (one value per line)
    """
    value = _numeric(value, label, path)
    if value.ndim != 1:
        raise DataError(
            f"{path}: {label} has shape {value.shape}; expected a vector (one value per line)"
        )
    return value


def real_vector(value, label: str, path: str) -> np.ndarray:
    """``value`` as a 1-D float64 array, or :class:`DataError`: as :func:`numeric_vector`, or
    complex with a nonzero imaginary part.

    Examples
    --------
    >>> real_vector(np.array([1.0, 2.0 + 0j]), "f", "frf.mat").dtype
    dtype('float64')
    >>> real_vector(np.array([1.0, 2.0 + 1j]), "f", "frf.mat")
    Traceback (most recent call last):
    ...
    ppftool.errors.DataError: frf.mat: f holds complex data where real is expected
    """
    value = numeric_vector(value, label, path)
    return real_values(value, label, path)


def real_values(value, label: str, path: str) -> np.ndarray:
    """``value`` (any shape) as float64, or :class:`DataError` when it is not numeric or complex
    with a nonzero imaginary part ("complex data where real is expected").

    Examples
    --------
    >>> real_values(np.asarray("0.001"), "Ts", "plant.mat")
    Traceback (most recent call last):
    ...
    ppftool.errors.DataError: plant.mat: Ts is not numeric (it holds <U5 data)
    """
    value = _numeric(value, label, path)
    if np.iscomplexobj(value):
        if np.any(value.imag != 0):
            raise DataError(f"{path}: {label} holds complex data where real is expected")
        value = value.real
    return np.asarray(value, dtype=float)


def _numeric(value, label: str, path: str) -> np.ndarray:
    value = np.asarray(value)
    if value.dtype.kind not in "biufc":
        raise DataError(f"{path}: {label} is not numeric (it holds {value.dtype} data)")
    return value
