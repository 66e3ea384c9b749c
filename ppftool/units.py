"""Length values with unit suffixes (``37in``, ``940mm``, ``0.94m``; a bare number is metres)."""

import re

from ppftool.errors import ParameterError

LENGTH_UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "in": 0.0254, "ft": 0.3048}

_LENGTH = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z]*)\s*$")


def parse_length(value, option: str) -> float:
    """A length in metres from a number or a string with a unit suffix.

    Parameters
    ----------
    value : float or str
        ``0.94``, ``"0.94"``, ``"37in"``, ``"940 mm"``; units: m, cm, mm, in, ft.
    option : str
        The option name for the error message, e.g. ``"--length"``.

    Examples
    --------
    >>> parse_length("37in", "--length")
    0.9398
    >>> parse_length(0.5, "--length")
    0.5
    """
    if isinstance(value, bool):
        raise ParameterError(
            option, f"expected a length such as 0.94, 940mm or 37in (got {value!r})"
        )
    if isinstance(value, int | float):
        return float(value)
    match = _LENGTH.match(str(value))
    if not match:
        raise ParameterError(
            option, f"expected a length such as 0.94, 940mm or 37in (got {value!r})"
        )
    number, unit = match.groups()
    unit = unit.lower() or "m"
    if unit not in LENGTH_UNITS_M:
        known = ", ".join(LENGTH_UNITS_M)
        raise ParameterError(option, f"unknown unit {unit!r} in {value!r} (known: {known})")
    return round(float(number) * LENGTH_UNITS_M[unit], 15)
