"""Model parameters as a user types them: which fields take which units, and each field's
value parsed from text (the command line, a TOML ``[model]`` table, ``update --start``)."""

import numpy as np

from ppftool.errors import ParameterError
from ppftool.units import parse_length, parse_number, parse_quantity

# Fields given as lengths (accept unit suffixes on the command line and in TOML).
LENGTH_FIELDS = (
    "length",
    "width",
    "thickness",
    "actuator_at",
    "disturbance_at",
    "sensor_at",
    "patch_length",
    "patch_width",
    "patch_thickness",
    "gauge_length",
    "added_mass_at",
)
# Fields given as other quantities (a unit kind of ppftool.units.UNITS): the `model` options
# that take units (cli/plant.py's quantity() options), so that a TOML table and update --start
# take the same.
QUANTITY_FIELDS = {
    "youngs": "pressure",
    "density": "density",
    "patch_youngs": "pressure",
    "bridge_volts": "voltage",
    "smoothing_hz": "frequency",
    "translational_stiffness_left": "stiffness",
    "translational_stiffness_right": "stiffness",
    "patch_density": "density",
    "added_mass": "mass",
}


def _parse_bool(value, parameter: str) -> bool:
    words = {"true": True, "false": False, "yes": True, "no": False, "1": True, "0": False}
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in words:
        return words[value.strip().lower()]
    raise ParameterError(parameter, f"expected true or false (got {value!r})")


def parse_field(name: str, value, parameter: str):
    """The value of :class:`~ppftool.model.BeamParameters` field ``name`` as a user typed it
    (text with a unit, a number, a comma list), errors naming ``parameter``.

    Examples
    --------
    >>> parse_field("youngs", "68.9GPa", "start"), parse_field("length", "37in", "length")
    (68900000000.0, 0.9398)
    """
    if name in LENGTH_FIELDS:
        return parse_length(value, parameter)
    if name in QUANTITY_FIELDS:
        return parse_quantity(value, parameter, QUANTITY_FIELDS[name])
    if name == "stepped_patches":
        return _parse_bool(value, parameter)
    if name == "zeta":
        return _parse_float_list(value, parameter)
    if name == "modes":
        return _parse_int(value, parameter)
    return parse_number(value, parameter)


def _parse_int(value, parameter: str) -> int:
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if not isinstance(value, bool | float):
        try:
            return int(value)
        except (TypeError, ValueError):
            pass
    raise ParameterError(parameter, f"expected a whole number (got {value!r})")


def _parse_float_list(value, parameter: str) -> tuple[float, ...]:
    items = value.split(",") if isinstance(value, str) else list(np.atleast_1d(value))
    return tuple(parse_number(v, parameter) for v in items)
