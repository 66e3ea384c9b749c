"""Units: lengths with suffixes (``37in``, ``940mm``, ``0.94m``; a bare number is metres), plain
numbers given as text, and decibels."""

import math
import re

import numpy as np

from ppftool.errors import ParameterError

LENGTH_UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "in": 0.0254, "ft": 0.3048}

_LENGTH = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z]*)\s*$")


def parse_length(value, parameter: str) -> float:
    """A length in metres from a number or a string with a unit suffix.

    Parameters
    ----------
    value : float or str
        ``0.94``, ``"0.94"``, ``"37in"``, ``"940 mm"``; units: m, cm, mm, in, ft.
    parameter : str
        The parameter's name for the error message, e.g. ``"length"``.

    Examples
    --------
    >>> parse_length("37in", "length")
    0.9398
    >>> parse_length(0.5, "length")
    0.5
    """
    if isinstance(value, bool):
        raise ParameterError(
            parameter, f"expected a length such as 0.94, 940mm or 37in (got {value!r})"
        )
    if isinstance(value, int | float):
        return float(value)
    match = _LENGTH.match(str(value))
    if not match:
        raise ParameterError(
            parameter, f"expected a length such as 0.94, 940mm or 37in (got {value!r})"
        )
    number, unit = match.groups()
    unit = unit.lower() or "m"
    if unit not in LENGTH_UNITS_M:
        known = ", ".join(LENGTH_UNITS_M)
        raise ParameterError(parameter, f"unknown unit {unit!r} in {value!r} (known: {known})")
    return round(float(number) * LENGTH_UNITS_M[unit], 15)


def parse_number(value, parameter: str, *, finite: bool = True) -> float:
    """A number from a number or its text (``2500``, ``"1.5"``), or ParameterError naming
    ``parameter``.

    ``finite=False`` also accepts ``inf`` and ``-inf`` (NaN never).

    Examples
    --------
    >>> parse_number("1.5", "delay")
    1.5
    >>> parse_number("inf", "t_on", finite=False)
    inf
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(parameter, f"expected a number (got {value!r})") from None
    if math.isnan(number) or (finite and math.isinf(number)):
        raise ParameterError(parameter, f"expected a finite number (got {value!r})")
    return number


def db(value):
    """Magnitude in decibels, ``20 log10 |value|`` (of an amplitude or a frequency response).

    Examples
    --------
    >>> float(db(-10.0))
    20.0
    """
    return 20 * np.log10(np.abs(value))


def is_finite_number(value) -> bool:
    """True for a finite int or float (numpy's too), False for bools, strings, NaN and inf.

    Examples
    --------
    >>> is_finite_number(2.5), is_finite_number(np.int64(3)), is_finite_number(True)
    (True, True, False)
    >>> is_finite_number("37in"), is_finite_number(float("nan"))
    (False, False)
    """
    numeric = isinstance(value, int | float | np.integer | np.floating)
    return numeric and not isinstance(value, bool) and bool(np.isfinite(value))
