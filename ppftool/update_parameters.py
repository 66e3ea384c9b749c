"""The parameters ``update`` fits: which model parameters can be fitted, how each is spelled and
transformed for the optimiser, where it starts and within which bounds it may move.

Every numeric field of :class:`~ppftool.model.BeamParameters` can be fitted, spelled as the
``model`` option (``support-stiffness``, ``actuator-at``), and the ratio ``youngs/density``
(E / rho: youngs scaled, density held). A parameter is fitted in the coordinate the optimiser
sees, ``theta``:

- a position (a field ending ``_at``): ``x / length``, linear, within the beam (a patch's
  centre half a patch length inside each end);
- any other: ``log |x|`` (its sign kept: ``d31`` is negative), within the plausible range
  ``model`` accepts (:data:`ppftool.model_checks.PLAUSIBLE_RANGES`) or six decades either side
  of its start. A start of 0 (a pinned support's stiffness, no added mass) has no logarithm: it
  starts instead at :func:`zero_start`'s value (a rotational spring with kappa = K L / (2 EI) = 1,
  halfway between pinned and clamped; a translational spring of 48 EI / L^3, the beam's own
  mid-span stiffness; an end coupling of EI / L, bounded by half the largest ``model`` takes;
  a mass of 1 % of the beam's), or at ``--start``'s.

Derived parameters follow what they derive from: a nominal model whose sensor sits at the
actuator's centre (``sensor_at`` not given) keeps it there when ``actuator-at`` is fitted.
"""

import types
import typing
from dataclasses import dataclass, fields, replace

import numpy as np

from ppftool.errors import ParameterError
from ppftool.model import BeamParameters
from ppftool.model_checks import PLAUSIBLE_RANGES, coupling_limit
from ppftool.model_options import parse_field
from ppftool.units import parse_number

RATIO = "youngs/density"
"""The one fitted combination: E / rho (youngs scaled, density held)."""

_LOG_SPAN = 1e6  # a log parameter without a plausible range moves six decades either way


def option_name(field: str) -> str:
    """A field's spelling as the ``model`` option, without dashes in front (``actuator-at``).

    Examples
    --------
    >>> option_name("support_stiffness"), option_name(RATIO)
    ('support-stiffness', 'youngs/density')
    """
    return field.replace("_", "-")


def fittable_fields() -> tuple[str, ...]:
    """The numeric fields of :class:`BeamParameters` (floats, or floats that may be ``None``),
    in declaration order.

    Examples
    --------
    >>> names = fittable_fields()
    >>> "youngs" in names and "actuator_at" in names, "modes" in names, "zeta" in names
    (True, False, False)
    """
    out = []
    for f in fields(BeamParameters):
        union = typing.get_origin(f.type) in (typing.Union, types.UnionType)
        kinds = typing.get_args(f.type) if union else (f.type,)
        if float in kinds and bool not in kinds:
            out.append(f.name)
    return tuple(out)


def known_names() -> tuple[str, ...]:
    """What ``--fit`` accepts: every fittable field as its option, and :data:`RATIO`.

    Examples
    --------
    >>> known_names()[:3], known_names()[-1]
    (('length', 'width', 'thickness'), 'youngs/density')
    """
    return (*map(option_name, fittable_fields()), RATIO)


def parse_fit(names) -> tuple[str, ...]:
    """``--fit``'s names (a comma list or a sequence) as field names, :data:`RATIO` as it is.

    Raises
    ------
    ParameterError
        On ``fit``: an unknown name (listing the known), a name twice, none, or the ratio with
        ``youngs`` or ``density`` (it stands for both).

    Examples
    --------
    >>> parse_fit("youngs/density,support-stiffness")
    ('youngs/density', 'support_stiffness')
    >>> parse_fit("stiffness")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: fit: unknown parameter 'stiffness' (known: length, ...
    """
    items = names.split(",") if isinstance(names, str) else list(names)
    items = [str(item).strip() for item in items if str(item).strip()]
    if not items:
        raise ParameterError("fit", "name at least one parameter to fit")
    fittable = fittable_fields()
    out = []
    for item in items:
        name = item if item == RATIO else item.lstrip("-").replace("-", "_")
        if name != RATIO and name not in fittable:
            known = ", ".join(known_names())
            raise ParameterError("fit", f"unknown parameter {item!r} (known: {known})")
        if name in out:
            raise ParameterError("fit", f"{item} is named twice")
        out.append(name)
    if RATIO in out and {"youngs", "density"} & set(out):
        raise ParameterError(
            "fit", f"{RATIO} scales youngs with density held: fit it, or youngs and density"
        )
    return tuple(out)


def parse_start(text) -> dict:
    """``--start NAME=VALUE,...`` as field name -> number (with units as ``model`` takes them).

    Examples
    --------
    >>> parse_start("youngs=69GPa,actuator-at=6in")
    {'youngs': 69000000000.0, 'actuator_at': 0.1524}
    """
    if text is None or isinstance(text, dict):
        return dict(text or {})
    out = {}
    for item in (part.strip() for part in str(text).split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep:
            raise ParameterError("start", f"expected NAME=VALUE (got {item!r})")
        name = key.strip()
        name = name if name == RATIO else name.lstrip("-").replace("-", "_")
        if name != RATIO and name not in fittable_fields():
            known = ", ".join(known_names())
            raise ParameterError("start", f"unknown parameter {key.strip()!r} (known: {known})")
        out[name] = (
            parse_number(value.strip(), "start")
            if name == RATIO
            else parse_field(name, value.strip(), "start")
        )
    return out


def unresolved(params: BeamParameters) -> BeamParameters:
    """``params`` with each derived field (one :meth:`BeamParameters.resolved` fills in from
    ``None``) that holds the derived value set back to ``None``, so that it follows its source.

    Examples
    --------
    >>> p = unresolved(BeamParameters(modes=4).resolved())
    >>> p.sensor_at is None, round(p.actuator_at, 4)
    (True, 0.1524)
    """
    derived = {}
    for f in fields(BeamParameters):
        value = getattr(params, f.name)
        if f.default is None and value is not None:
            if getattr(replace(params, **{f.name: None}).resolved(), f.name) == value:
                derived[f.name] = None
    return replace(params, **derived)


def with_values(params: BeamParameters, names, values) -> BeamParameters:
    """``params`` with the parameters ``names`` (fields, options or :data:`RATIO`) set to
    ``values``, resolved: derived fields of ``params`` follow (:func:`unresolved`), the ratio
    scales youngs with density held.

    Examples
    --------
    >>> p = with_values(BeamParameters(modes=2).resolved(), ["actuator-at", RATIO], [0.2, 3e7])
    >>> p.sensor_at, p.youngs / p.density
    (0.2, 30000000.0)
    """
    base = unresolved(params)
    changes = {}
    for name, value in zip(names, values):
        field = name if name == RATIO else name.replace("-", "_")
        if field == RATIO:
            changes["youngs"] = float(value) * changes.get("density", base.density)
        else:
            changes[field] = float(value)
    return replace(base, **changes).resolved()


def zero_start(field: str, params: BeamParameters) -> float | None:
    """Where a parameter whose start is 0 or empty starts instead (``None``: nowhere stated):
    see the module docstring.

    Examples
    --------
    >>> p = BeamParameters().resolved()
    >>> round(zero_start("support_stiffness", p), 2), zero_start("smoothing_hz", p)
    (30.28, None)
    """
    ei = params.youngs * params.width * params.thickness**3 / 12
    mass = params.density * params.width * params.thickness * params.length
    if "stiffness" in field and "translational" in field:
        return 48 * ei / params.length**3
    if "stiffness" in field:
        return 2 * ei / params.length
    if field == "support_coupling":  # an end coupling as stiff as EI / L
        return ei / params.length
    if field == "added_mass":
        return 0.01 * mass
    if field.endswith("_at"):
        return params.length / 2
    return None


@dataclass(frozen=True)
class Coordinates:
    """The fitted parameters as the optimiser sees them (see the module docstring).

    Attributes
    ----------
    names : tuple of str
        Field names (:data:`RATIO` for the ratio), in ``--fit``'s order.
    base : BeamParameters
        The nominal parameters, derived fields unresolved (:func:`unresolved`), ``--start``
        applied.
    start : ndarray
        ``theta`` at the start.
    lower, upper : ndarray
        ``theta``'s bounds.
    signs : ndarray
        Each log parameter's sign (``d31`` is negative); 1 for a position.
    """

    names: tuple[str, ...]
    base: BeamParameters
    start: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    signs: np.ndarray

    def is_position(self, k: int) -> bool:
        """Whether parameter ``k`` is a position (fitted as ``x / length``)."""
        return self.names[k].endswith("_at")

    def values(self, theta) -> np.ndarray:
        """The parameters' values (SI; the ratio in m^2/s^2) at ``theta``."""
        out = np.empty(len(self.names))
        for k in range(len(self.names)):
            if self.is_position(k):
                out[k] = theta[k] * self.base.length
            else:
                out[k] = np.exp(theta[k]) * self.signs[k]
        return out

    def parameters(self, theta) -> BeamParameters:
        """The :class:`BeamParameters` at ``theta``, resolved (derived fields follow)."""
        return with_values(self.base, self.names, self.values(theta))

    def std_of_values(self, theta, std_theta) -> np.ndarray:
        """One standard deviation of each value from that of ``theta`` (first order)."""
        values = self.values(theta)
        return np.array(
            [
                std_theta[k] * (self.base.length if self.is_position(k) else abs(values[k]))
                for k in range(len(self.names))
            ]
        )


def coordinates(nominal: BeamParameters, names, start: dict) -> Coordinates:
    """The :class:`Coordinates` of fitting ``names`` from ``nominal`` with ``start``'s values.

    Raises
    ------
    ParameterError
        On ``start`` for a value the model refuses or that leaves the bounds, on ``fit`` for a
        parameter that starts at 0 (or unset) with no stated start of its own.

    Examples
    --------
    >>> c = coordinates(BeamParameters(modes=4), ("youngs/density", "actuator_at"), {})
    >>> c.values(c.start).round(4).tolist()
    [25925925.9259, 0.1524]
    """
    base = unresolved(nominal)
    ratio = start.get(RATIO)
    given = {k: v for k, v in start.items() if k != RATIO}
    if ratio is not None:
        given["youngs"] = ratio * given.get("density", base.density)
    try:
        base = replace(base, **given)
        resolved = base.resolved()
    except ParameterError as exc:
        raise ParameterError("start", f"{option_name(exc.parameter)}: {exc.message}") from None
    theta, lower, upper, signs = [], [], [], []
    for name in names:
        value = resolved.youngs / resolved.density if name == RATIO else getattr(resolved, name)
        if value is None or value == 0:
            value = zero_start(name, resolved)
            if value is None:
                raise ParameterError(
                    "fit",
                    f"{option_name(name)} starts at {getattr(resolved, name)!r}: give its start "
                    f"with --start {option_name(name)}=VALUE",
                )
            base = replace(base, **{name: value})
        signs.append(-1.0 if value < 0 else 1.0)
        if name.endswith("_at"):
            margin = resolved.patch_length / 2 if name in ("actuator_at", "disturbance_at") else 0
            low, high = margin / resolved.length, 1 - margin / resolved.length
            theta.append(value / resolved.length)
            lower.append(low + 1e-9)
            upper.append(high - 1e-9)
            continue
        low, high = _log_range(name, abs(value))
        if name == "support_coupling":  # below model's own limit (with room for a thinner fit)
            high = min(high, 0.5 * coupling_limit(resolved))
        theta.append(np.log(abs(value)))
        lower.append(np.log(low))
        upper.append(np.log(high))
    theta, lower, upper, signs = map(np.array, (theta, lower, upper, signs))
    outside = np.flatnonzero((theta <= lower) | (theta >= upper))
    if outside.size:
        name = names[outside[0]]
        raise ParameterError("start", f"{option_name(name)} starts outside its bounds")
    return Coordinates(tuple(names), base, theta, lower, upper, signs)


def _log_range(name: str, start: float) -> tuple[float, float]:
    """A log parameter's bounds: the plausible range ``model`` accepts, else six decades."""
    if name == RATIO:
        (e_low, e_high, _), (r_low, r_high, _) = (
            PLAUSIBLE_RANGES[k] for k in ("youngs", "density")
        )
        return e_low / r_high, e_high / r_low
    if name in PLAUSIBLE_RANGES:
        low, high, _ = PLAUSIBLE_RANGES[name]
        return low, high
    return start / _LOG_SPAN, start * _LOG_SPAN
