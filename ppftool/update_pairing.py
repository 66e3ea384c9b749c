"""What ``update`` fits the model to, and which model mode each measured one is.

The measurement (:class:`Measurement`) is ``/identify``'s (its mode table's frequencies with their
standard deviations, each mode's residue sign from the modal realisation, the zeros, the DC gain
and the feedthrough) or a table of frequencies (``--frequencies``, each with ``--frequency-std``
percent).

Pairing (:func:`monotone_pairs`): the measurement may miss modes (a mode on the control patch's
node, a weak first mode) and the model has more than were measured. Measured mode i is paired
with model mode j by an order-preserving assignment that minimises the sum of
``|ln(f_measured / (c f_model))|`` over the pairs, a measured mode left unpaired costing the
tolerance; ``c`` is one common scale (a nominal E / rho off by a few percent shifts every mode
alike), chosen among the ratios of measured to model frequencies within a factor 2 as the one
that pairs the most modes (then the least cost). A pair farther apart than the tolerance, after
``c``, is refused, and so is one whose residue signs (``/identify``'s modal ``C B`` against the
model's ``b_control c_sensor``) disagree.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.errors import ParameterError

PAIR_TOLERANCE = 0.15
"""The farthest apart, as a relative frequency difference after the common scale, that a
measured and a model mode (or zero) are paired."""

_SCALE_RANGE = 2.0  # the common scale c lies within a factor 2 of 1


@dataclass(frozen=True)
class Measurement:
    """What the model is fitted to.

    Attributes
    ----------
    source : str
        ``identify`` (the file's ``/identify``) or ``frequencies`` (``--frequencies``).
    freq_hz, std_freq_hz : ndarray (M,)
        The measured natural frequencies, increasing, and one standard deviation of each, Hz.
    residue_sign : ndarray (M,) or None
        Each mode's residue sign (+1, -1; 0 unknown), ``None`` without a realisation.
    zeros_hz, zeros_std_hz : ndarray or None
        The control-path zeros ``|z| / 2 pi``, increasing, and their standard deviations.
    dc_gain, feedthrough : float or None
        The measured static gain and the quasi-static residual (V/V).

    Examples
    --------
    >>> m = frequency_measurement([33.2, 8.3], 0.5)
    >>> m.freq_hz.tolist(), m.std_freq_hz.round(4).tolist()
    ([8.3, 33.2], [0.0415, 0.166])
    """

    source: str
    freq_hz: np.ndarray
    std_freq_hz: np.ndarray
    residue_sign: np.ndarray | None = None
    zeros_hz: np.ndarray | None = None
    zeros_std_hz: np.ndarray | None = None
    dc_gain: float | None = None
    feedthrough: float | None = None


def frequency_measurement(freq_hz, std_percent: float) -> Measurement:
    """A published table of natural frequencies, each known to ``std_percent`` percent.

    Raises
    ------
    ParameterError
        Not positive, finite numbers (on ``frequencies``), or a bad ``std_percent`` (on
        ``frequency_std``).

    Examples
    --------
    >>> frequency_measurement([8.3, -1.0], 0.5)
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: frequencies: expected positive frequencies (got [-1.0, 8.3])
    """
    f = np.sort(np.asarray(freq_hz, dtype=float).ravel())
    if f.size == 0 or not np.all(np.isfinite(f) & (f > 0)):
        raise ParameterError("frequencies", f"expected positive frequencies (got {f.tolist()})")
    if not (np.isfinite(std_percent) and std_percent > 0):
        raise ParameterError("frequency_std", f"must be a percentage > 0 (got {std_percent!r})")
    return Measurement("frequencies", f, f * std_percent / 100)


def identified_measurement(group: dict, std_percent: float) -> Measurement:
    """The measurement ``/identify`` holds (``group`` as :mod:`ppftool.stagefile` reads it).

    A mode without a usable ``std_freq_hz`` (a file from before it, or 0) takes
    ``std_percent`` percent of its frequency. Each zero's standard deviation is its frequency
    times the relative standard deviation of the pole nearest it (the zero comes from that
    pole's band fit); the residue signs are read from the modal realisation ``A, B, C``
    (docs/FORMAT.md: block k's ``b0 = C[2k] B[2k + 1]``), none when the matrices are not in
    that form.

    Examples
    --------
    >>> group = {"modes": {"freq_hz": np.array([33.2, 8.3]), "std_freq_hz": np.array([0.1, 0.0])}}
    >>> m = identified_measurement(group, 1.0)
    >>> m.freq_hz.tolist(), m.std_freq_hz.tolist(), m.residue_sign
    ([8.3, 33.2], [0.083, 0.1], None)
    """
    modes = group["modes"]
    f = np.asarray(modes["freq_hz"], dtype=float)
    std = np.asarray(modes.get("std_freq_hz", np.full(f.size, np.nan)), dtype=float)
    fallback = f * std_percent / 100
    std = np.where(np.isfinite(std) & (std > 0), std, fallback)
    order = np.argsort(f)
    f, std = f[order], std[order]
    sign = _residue_signs(group, f.size)
    zeros = np.sort(np.abs(np.asarray(group.get("zeros", []), dtype=complex)) / (2 * np.pi))
    zeros = zeros[zeros > 0]
    nearest = np.abs(np.log(zeros[:, None] / f[None, :])).argmin(axis=1) if f.size else []
    zero_std = zeros * (std / f)[nearest] if f.size else zeros
    return Measurement(
        source="identify",
        freq_hz=f,
        std_freq_hz=std,
        residue_sign=None if sign is None else sign[order],
        zeros_hz=zeros,
        zeros_std_hz=zero_std,
        dc_gain=_optional_float(group.get("dc_gain")),
        feedthrough=_feedthrough(group),
    )


def _optional_float(value) -> float | None:
    return None if value is None else float(value)


def _feedthrough(group: dict) -> float | None:
    D = group.get("D")
    if D is not None and np.size(D) == 1:
        return float(np.ravel(D)[0])
    return _optional_float(group.get("residual"))


def _residue_signs(group: dict, count: int) -> np.ndarray | None:
    """Each mode's residue sign from ``/identify``'s modal blocks, or ``None``."""
    A, B, C = (group.get(k) for k in "ABC")
    if A is None or B is None or C is None or A.shape != (2 * count, 2 * count):
        return None
    k = np.arange(count)
    if not np.allclose(A[2 * k, 2 * k + 1], 1.0) or B.shape[1] != 1:
        return None
    return np.sign(C[0, 2 * k] * B[2 * k + 1, 0])


def monotone_pairs(
    measured_hz, model_hz, tolerance=PAIR_TOLERANCE, measured_sign=None, model_sign=None
) -> np.ndarray:
    """For each measured frequency, the index of its model frequency, or -1 (unpaired).

    See the module docstring. Both inputs increasing; signs, when given, +1, -1 or 0 (unknown).

    Examples
    --------
    A missing mode (the third) and two extra model modes, the model 3 % high throughout:

    >>> model = 8.3 * np.arange(1, 8) ** 2 * 1.03
    >>> monotone_pairs(8.3 * np.array([1, 4, 16, 25]), model).tolist()
    [0, 1, 3, 4]
    """
    fm = np.log(np.asarray(measured_hz, dtype=float))
    fo = np.log(np.asarray(model_hz, dtype=float))
    limit = np.log1p(tolerance)
    allowed = np.ones((fm.size, fo.size), dtype=bool)
    if measured_sign is not None and model_sign is not None:
        allowed = np.asarray(measured_sign)[:, None] * np.asarray(model_sign)[None, :] >= 0
    offsets = (fm[:, None] - fo[None, :])[allowed]
    offsets = np.unique(np.round(offsets[np.abs(offsets) <= np.log(_SCALE_RANGE)], 4))
    best, best_key = np.full(fm.size, -1), (0, 0.0)
    for offset in (0.0, *offsets):
        pairs, cost = _assign(fm, fo + offset, limit, allowed)
        key = (int(np.count_nonzero(pairs >= 0)), -cost)
        if key > best_key:
            best, best_key = pairs, key
    return best


def _assign(fm, fo, limit, allowed) -> tuple[np.ndarray, float]:
    """The order-preserving assignment of least cost (dynamic programming over both lists)."""
    m, n = fm.size, fo.size
    distance = np.abs(fm[:, None] - fo[None, :])
    cost = np.full((m + 1, n + 1), np.inf)
    cost[0, :] = 0.0
    move = np.zeros((m + 1, n + 1), dtype=np.int8)  # 1 skip measured, 2 skip model, 3 pair
    for i in range(1, m + 1):
        cost[i, 0] = i * limit
        move[i, 0] = 1
        for j in range(1, n + 1):
            options = [cost[i - 1, j] + limit, cost[i, j - 1]]
            d = distance[i - 1, j - 1]
            pair = cost[i - 1, j - 1] + d if d <= limit and allowed[i - 1, j - 1] else np.inf
            options.append(pair)
            k = int(np.argmin(options))
            cost[i, j], move[i, j] = options[k], k + 1
    pairs = np.full(m, -1)
    i, j = m, n
    while i > 0:
        if move[i, j] == 3:
            pairs[i - 1] = j - 1
            i, j = i - 1, j - 1
        elif move[i, j] == 2:
            j -= 1
        else:
            i -= 1
    return pairs, float(cost[m, n])
