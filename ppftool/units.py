"""Units: physical quantities with unit suffixes (``37in``, ``200GPa``, ``2.5kHz``, ``500ms``,
``20kN/m``, ``5g``; a bare number is in SI units), plain numbers given as text, and decibels."""

import math
import re

from ppftool.errors import ParameterError

LENGTH_UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "in": 0.0254, "ft": 0.3048}

# Each quantity's units, as spelt in messages, and their factor to SI. Units are matched without
# regard to case ("khz", "KHZ"), so none of these may differ from another only by case: MPa stands
# for megapascals, mV for millivolts (nobody gives a Young's modulus in millipascals).
UNITS = {
    "length": LENGTH_UNITS_M,
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9},
    "density": {"kg/m^3": 1.0, "g/cm^3": 1e3},
    "frequency": {"Hz": 1.0, "kHz": 1e3},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "time": {"s": 1.0, "ms": 1e-3},
    "stiffness": {"N/m": 1.0, "kN/m": 1e3, "N/mm": 1e3},
    "mass": {"kg": 1.0, "g": 1e-3},
}
"""Quantity -> unit -> factor to the SI unit (the first of each table)."""

SPELLINGS = {"kg/m3": "kg/m^3", "g/cm3": "g/cm^3"}
"""Units also spelt without the caret."""

EXAMPLES = {
    "length": "0.94, 940mm or 37in",
    "pressure": "70e9, 70GPa or 70000MPa",
    "density": "2700, 2700kg/m^3 or 2.7g/cm^3",
    "frequency": "2500, 2500Hz or 2.5kHz",
    "voltage": "0.3, 0.3V or 300mV",
    "time": "0.5, 0.5s or 500ms",
    "stiffness": "2e4, 2e4N/m or 20kN/m",
    "mass": "0.005, 0.005kg or 5g",
}
"""Quantity -> the examples its error messages give."""

_QUANTITY = re.compile(
    r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf)\s*([a-zA-Z][a-zA-Z/^0-9]*)?\s*$"
)


def parse_quantity(value, parameter: str, quantity: str, *, finite: bool = True) -> float:
    """A physical quantity in SI units from a number or a string with a unit suffix.

    Parameters
    ----------
    value : float or str
        ``70e9``, ``"70e9"``, ``"70GPa"``, ``"2.5 kHz"``; a bare number is in SI units.
    parameter : str
        The parameter's name for the error message, e.g. ``"youngs"``.
    quantity : str
        A key of :data:`UNITS`: ``"length"``, ``"pressure"``, ``"density"``, ``"frequency"``,
        ``"voltage"``, ``"time"``, ``"stiffness"`` (translational, N/m) or ``"mass"``.
    finite : bool
        ``False`` also accepts ``inf`` and ``-inf``.

    Raises
    ------
    ParameterError
        Naming ``parameter``: not a number with a unit, or a unit of another quantity (naming
        the units this one takes).

    Examples
    --------
    >>> parse_quantity("200GPa", "youngs", "pressure")
    200000000000.0
    >>> parse_quantity("2.5kHz", "fs", "frequency"), parse_quantity("500ms", "duration", "time")
    (2500.0, 0.5)
    >>> parse_quantity(2700, "density", "density")
    2700.0
    """
    units = UNITS[quantity]
    expected = f"expected a {quantity} such as {EXAMPLES[quantity]} (got {value!r})"
    if isinstance(value, bool) or value is None:
        raise ParameterError(parameter, expected)
    if isinstance(value, int | float):
        number, unit = float(value), ""
    else:
        match = _QUANTITY.match(str(value))
        if not match:
            raise ParameterError(parameter, expected)
        number, unit = float(match.group(1)), match.group(2) or ""
    if math.isnan(number) or (finite and math.isinf(number)):
        raise ParameterError(parameter, f"expected a finite {quantity} (got {value!r})")
    if not unit:
        return number
    unit = SPELLINGS.get(unit.lower(), unit)
    factor = {u.lower(): f for u, f in units.items()}.get(unit.lower())
    if factor is None:
        known = ", ".join(units)
        other = next(
            (q for q, table in UNITS.items() if unit.lower() in map(str.lower, table)), None
        )
        if other is None:
            raise ParameterError(
                parameter, f"unknown unit {unit!r} in {value!r} (a {quantity} takes {known})"
            )
        raise ParameterError(
            parameter,
            f"{unit!r} is a unit of {other}, not of {quantity} (takes {known}); got {value!r}",
        )
    # 15 significant digits: "37in" is 0.9398 m, not 0.9398000000000001
    return number if factor == 1.0 else float(f"{number * factor:.15g}")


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
    return parse_quantity(value, parameter, "length")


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
    import numpy as np

    return 20 * np.log10(np.abs(value))


def shown(value) -> str:
    """A value as a message repeats it: a number in %g (1e-300, never rounded to 0), else repr.

    Examples
    --------
    >>> shown(1e-300), shown(2.5), shown(True), shown("abc")
    ('1e-300', '2.5', 'True', "'abc'")
    """
    return (
        f"{value:g}"
        if isinstance(value, int | float) and not isinstance(value, bool)
        else repr(value)
    )


def is_finite_number(value) -> bool:
    """True for a finite int or float (numpy's too), False for bools, strings, NaN and inf.

    Examples
    --------
    >>> import numpy as np
    >>> is_finite_number(2.5), is_finite_number(np.int64(3)), is_finite_number(True)
    (True, True, False)
    >>> is_finite_number("37in"), is_finite_number(float("nan"))
    (False, False)
    """
    import numpy as np

    numeric = isinstance(value, int | float | np.integer | np.floating)
    return numeric and not isinstance(value, bool) and bool(np.isfinite(value))
