"""``design``'s targets: the identified pole nearest each requested frequency, and per-target
options (one value, or one per target)."""

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.spillover import TARGET_MATCH
from ppftool.numerics.statespace import pole_frequency_damping

#: A target must lie within this relative distance of an identified pole (the whole-band
#: report matches its targets to the modes by the same distance).
TARGET_TOLERANCE = TARGET_MATCH


MAX_RATE_RATIO = 1e5
"""The highest loop rate, as a multiple of the lowest filter (or target) frequency. Above it a
mode's sampled pole ``exp(p / fs)`` sits within 1e-5 of 1 and keeps fewer than 11 of double
precision's 16 digits apart from it; at 1e300 Hz every pole rounds to exactly 1 and the sampled
loop is singular."""


def check_rate_ceiling(parameter: str, fs: float, lowest_hz: float, what: str) -> None:
    """Refuse a loop rate above :data:`MAX_RATE_RATIO` times ``lowest_hz`` (the ``what``).

    Examples
    --------
    >>> check_rate_ceiling("fs", 2500.0, 33.0, "target frequency")
    >>> try:
    ...     check_rate_ceiling("fs", 1e300, 33.0, "target frequency")
    ... except ParameterError as error:
    ...     print(error.message[:60])
    1e+300 Hz is above 100000 x the lowest target frequency 33 H
    """
    if not fs <= MAX_RATE_RATIO * lowest_hz:
        raise ParameterError(
            parameter,
            f"{fs:g} Hz is above {MAX_RATE_RATIO:g} x the lowest {what} {lowest_hz:.4g} Hz "
            f"= {MAX_RATE_RATIO * lowest_hz:.4g} Hz, where the sampled poles lose their precision",
        )


RATIO_RANGE = (0.1, 10.0)
"""The filter-to-mode frequency ratios ``design`` accepts (the thesis: 1.10 to 1.45). A filter a
decade above its mode adds only a static gain there, a decade below it a low-pass's roll-off."""


def check_filter_shapes(ratios, zetas) -> None:
    """Refuse a ratio outside :data:`RATIO_RANGE` and a filter damping outside (0, 1).

    Examples
    --------
    >>> check_filter_shapes([1.45], [0.15])
    >>> try:
    ...     check_filter_shapes([1.45], [5.0])
    ... except ParameterError as error:
    ...     print(error.parameter)
    zeta_f
    """
    for r in ratios:
        if not RATIO_RANGE[0] <= r <= RATIO_RANGE[1]:
            raise ParameterError(
                "ratio",
                f"must lie in [{RATIO_RANGE[0]:g}, {RATIO_RANGE[1]:g}] (got {r:g}): a filter "
                "tuned a decade or more from its mode no longer acts on it",
            )
    if any(z >= 1 for z in zetas):
        raise ParameterError(
            "zeta_f",
            f"each filter damping must lie in (0, 1) (got {max(zetas):g}): a PPF filter must "
            "resonate (the thesis: 0.15)",
        )


def per_target(values, count: int, parameter: str, default=None, positive=True):
    """One value per target from one value or a sequence; ParameterError naming ``parameter``."""
    if values is None:
        if default is None:
            return None
        values = [default]
    values = [float(v) for v in np.atleast_1d(values)]
    if len(values) == 1:
        values = values * count
    if len(values) != count:
        raise ParameterError(
            parameter, f"give one value or one per target ({count} targets), got {len(values)}"
        )
    for v in values:
        if positive and not (np.isfinite(v) and v > 0):
            raise ParameterError(parameter, f"must be positive (got {v:g})")
    return values


def select_targets(plant, targets_hz, fs: float) -> np.ndarray:
    """The identified (open-loop) pole nearest each requested frequency.

    Parameters
    ----------
    plant : Plant or anything :func:`~ppftool.numerics.plant.plant_from_state_space` takes
    targets_hz : sequence of float
    fs : float
        The loop rate, Hz: targets must lie below its Nyquist frequency.

    Returns
    -------
    ndarray of complex
        The targeted poles (upper half plane), in the order of ``targets_hz``.

    Raises
    ------
    ParameterError
        ``targets_hz`` not positive, above the Nyquist frequency of ``fs``, more than 5 % from
        every identified pole (the message lists them), or two targets on one pole.

    Examples
    --------
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> [round(float(abs(p)) / (2 * np.pi), 3) for p in select_targets(mode, [10.2], 1000.0)]
    [10.0]
    """
    plant = plant_from_state_space(plant, parameter="plant")
    modes = plant.modes()
    if modes.size == 0:
        raise DataError("the plant has no oscillatory pole to target")
    freq, _ = pole_frequency_damping(modes)
    chosen = []
    for t in targets_hz:
        if not (np.isfinite(t) and t > 0):
            raise ParameterError("targets_hz", f"must be positive frequencies in Hz (got {t:g})")
        if t > fs / 2:
            raise ParameterError(
                "targets_hz",
                f"{t:g} Hz is above the Nyquist frequency {fs / 2:g} Hz of the loop rate fs "
                f"{fs:g} Hz",
            )
        k = int(np.argmin(np.abs(freq - t)))
        if abs(freq[k] - t) > TARGET_TOLERANCE * t:
            listed = ", ".join(f"{f:.1f}" for f in freq)
            raise ParameterError(
                "targets_hz",
                f"{t:g} Hz is more than {TARGET_TOLERANCE:.0%} from every "
                f"identified pole ({listed} Hz)",
            )
        if k in chosen:
            raise ParameterError("targets_hz", f"two targets select the pole at {freq[k]:.2f} Hz")
        chosen.append(k)
    check_rate_ceiling("fs", fs, min(targets_hz), "target frequency")
    return modes[chosen]
