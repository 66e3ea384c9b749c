"""What the ``model`` stage refuses in its parameters, before any work: each field's sign and
range, the patch and gauge positions, the gain chains' magnitudes, the mode cap, the general
beam's supports (none may leave a rigid-body motion free), end coupling, patch pairs and point
mass; and the ``--zeta-file`` it reads (:func:`read_zeta_file`).

:func:`check_parameters` is :meth:`ppftool.model.BeamParameters.validate`; a bad value is a
:class:`~ppftool.errors.ParameterError` naming the field the user gave (a derived position is
blamed on the option it derives from), numbers repeated in %g.
"""

import numpy as np

from ppftool.errors import DataError, Hint, ParameterError
from ppftool.limits import require_at_most
from ppftool.numerics.beam_sections import Support, free_motions
from ppftool.units import is_finite_number, shown

MAX_MODES = 400
"""The most modes ``model`` keeps. The frequency equation is not what limits it: its roots match
the pinned closed form to 2e-16 and leave residuals under 1e-12 in the spring-supported equation
(kappa 1 to 1e15) up to 4000 modes (measured while choosing the cap; tests/test_limits.py checks
the pinned and the clamped limits at the cap). The cost is: the zeros come from a dense
generalized eigenproblem on 2 x modes + 2 states, which grows as modes^3 (400 modes: 39 s for the
whole command on a busy two-core machine, 2000 modes: 9.5 minutes), and every later stage carries
those states. The physics ends sooner still: Bernoulli-Euler theory needs a half-wavelength L / n
well above the thickness (the thesis beam's mode 400: 2.3 mm for 3.2 mm); the static correction
stands in for the modes left out."""

PLAUSIBLE_RANGES = {
    **{
        name: (1e-6, 1e3, "m")
        for name in (
            "length",
            "width",
            "thickness",
            "patch_length",
            "patch_width",
            "patch_thickness",
        )
    },
    "youngs": (1e3, 1e13, "Pa"),
    "patch_youngs": (1e3, 1e13, "Pa"),
    "density": (0.1, 1e5, "kg/m^3"),
    "patch_density": (0.1, 1e5, "kg/m^3"),
    "smoothing_hz": (1e-3, 1e9, "Hz"),
    "smoothing_zeta": (1e-3, 1e3, ""),
}
"""Sizes and materials the model accepts: a micrometre to a kilometre, 1 kPa (soft gels) to ten
times diamond's modulus, 0.1 kg/m^3 to four times osmium's density. Beyond them the beam's
products (E w h^3 / 12, rho w h, the modal gains) underflow or overflow double precision before
any physics goes wrong."""

GAIN_CHAIN_RANGE = (1e-100, 1e100)
"""The actuator's N m per volt and the sensor's volts per unit slope change the model accepts
(the thesis beam: 0.1 and 17). Beyond them the modal gains' products and squares (the static
correction, a measured FRF's spectra) overflow or underflow double precision."""

#: For a position :meth:`BeamParameters.resolved` derives: the option it comes from and the rule.
_DERIVED_FROM = {
    "disturbance_at": ("length", "14 in from the right end"),
    "sensor_at": ("actuator_at", "the actuator's centre"),
}


def check_parameters(p, derived=frozenset(), defaults=None) -> None:
    """Raise :class:`ParameterError` naming the first bad field of ``p`` (a ``BeamParameters``).

    ``derived`` names the fields ``resolved`` filled in; ``defaults`` is ``BeamParameters()``
    (the gain chains blame the factor farthest from its default).
    """
    for name in (
        "length",
        "width",
        "thickness",
        "youngs",
        "density",
        "patch_length",
        "patch_thickness",
        "patch_youngs",
        "gauge_factor",
        "bridge_volts",
        "strain_gain",
        "adc_gain",
        "amp_gain",
        "smoothing_zeta",
        "patch_width",
    ):
        value = getattr(p, name)
        if value is not None and not (is_finite_number(value) and value > 0):
            raise ParameterError(name, f"must be a positive number (got {shown(value)})")
    for name, (low, high, unit) in PLAUSIBLE_RANGES.items():
        value = getattr(p, name)
        if is_finite_number(value) and not low <= value <= high:  # other types: below
            raise ParameterError(
                name,
                f"{shown(value)}{unit and ' ' + unit} lies outside the range the beam "
                f"model supports, {low:g} to {high:g}{unit and ' ' + unit}",
            )
    if not (isinstance(p.modes, int) and not isinstance(p.modes, bool) and p.modes >= 1):
        raise ParameterError("modes", f"must be a whole number >= 1 (got {p.modes!r})")
    require_at_most("modes", p.modes, MAX_MODES, "modes")
    too_many = len(p.zeta) > p.modes and p.zeta != defaults.zeta  # the default may be longer
    if not p.zeta or too_many:
        raise ParameterError(
            "zeta",
            f"give one value, or one per mode: at most {p.modes} (got {len(p.zeta)})",
        )
    if any(not (0 < z < 1) for z in p.zeta):
        raise ParameterError("zeta", f"each damping ratio must lie in (0, 1) (got {list(p.zeta)})")
    for name, unit in _SPRINGS.items():
        value = getattr(p, name)
        if value is not None and not (is_finite_number(value) and value >= 0):
            raise ParameterError(name, f"must be >= 0 {unit} (got {shown(value)})")
    if p.smoothing_hz is not None and not (np.isfinite(p.smoothing_hz) and p.smoothing_hz > 0):
        raise ParameterError(
            "smoothing_hz", f"must be a positive frequency (got {shown(p.smoothing_hz)})"
        )
    if not np.isfinite(p.d31) or p.d31 == 0:
        raise ParameterError("d31", f"must be a non-zero number in m/V (got {shown(p.d31)})")
    if p.gauge_length is not None and p.gauge_length < 0:
        raise ParameterError(
            "gauge_length", f"must be >= 0 (0 = a point gauge) (got {shown(p.gauge_length)})"
        )
    for name in ("patch_length", "gauge_length"):
        span = getattr(p, name)
        if span is not None and span >= p.length:
            raise ParameterError(
                "patch_length" if name in derived else name,
                f"{span:g} m does not fit on the {p.length:g} m beam",
            )
    _check_gain_chains(p, defaults)
    for name, span in (
        ("actuator_at", p.patch_length),
        ("disturbance_at", p.patch_length),
        ("sensor_at", p.gauge_length or 0.0),
    ):
        centre = getattr(p, name)
        if centre is None:
            continue
        if not (span / 2 < centre < p.length - span / 2) or (
            span == 0 and not 0 < centre < p.length
        ):
            where = (
                f"a patch or gauge {span:g} m long centred at {centre:g} m leaves the "
                f"{p.length:g} m beam"
            )
            if name not in derived:
                raise ParameterError(name, where)
            source, rule = _DERIVED_FROM[name]
            raise ParameterError(
                source,
                f"{where}: {{position}} is not given and defaults to {rule}; give it",
                position=Hint(name),
            )
    _check_general_beam(p, derived)


_SPRINGS = {
    "support_stiffness": "N m/rad",
    "support_stiffness_left": "N m/rad",
    "support_stiffness_right": "N m/rad",
    "translational_stiffness_left": "N/m",
    "translational_stiffness_right": "N/m",
}


def _check_general_beam(p, derived) -> None:
    """The point mass, the stepped patch pairs (apart, on the beam), the end coupling and the
    supports (no rigid-body motion left free: its zero frequency has no static response)."""
    _check_coupling(p)
    if not isinstance(p.stepped_patches, bool):
        raise ParameterError(
            "stepped_patches", f"must be true or false (got {p.stepped_patches!r})"
        )
    if not (is_finite_number(p.added_mass) and p.added_mass >= 0):
        raise ParameterError("added_mass", f"must be >= 0 kg (got {shown(p.added_mass)})")
    at = p.added_mass_at
    if at is not None and p.added_mass == 0 and "added_mass_at" not in derived:
        raise ParameterError(
            "added_mass_at", "places no mass: give {mass} too", mass=Hint("added_mass")
        )
    if at is not None and not (is_finite_number(at) and 0 <= at <= p.length):
        raise ParameterError(
            "added_mass_at", f"{shown(at)} m is not on the {p.length:g} m beam (0 to the length)"
        )
    apart = abs(p.actuator_at - p.disturbance_at) >= p.patch_length
    if p.stepped_patches and not apart:
        raise ParameterError(
            "disturbance_at",
            f"the patch pairs at {p.actuator_at:g} m and {p.disturbance_at:g} m overlap "
            f"({p.patch_length:g} m long); stepped patches need them apart",
        )
    ends = {
        end: Support(
            getattr(p, f"translational_stiffness_{end}"), getattr(p, f"support_stiffness_{end}")
        )
        for end in ("left", "right")
    }
    free = free_motions(ends["left"], ends["right"])
    if not free:
        return
    loose = next(end for end, support in ends.items() if support.translational == 0)
    remedy = {
        "translation": "free to translate: give a translational spring > 0 at one end at least",
        "rotation": "free to turn about one end: give a translational spring > 0 there, or a "
        "rotational one",
    }[free[0]]
    raise ParameterError(
        f"translational_stiffness_{loose}",
        f"with these supports the beam is {remedy} (a rigid-body motion: zero frequency, no "
        "static response)",
    )


def coupling_limit(p) -> float:
    """The largest ``support_coupling`` :func:`check_parameters` takes, E b h^3 / L, N m/rad."""
    return p.youngs * p.width * p.thickness**3 / p.length


def _check_coupling(p) -> None:
    """``support_coupling`` >= 0 and at most E b h^3 / L.

    The coupling is a clamp's axial grip at an offset e from the neutral axis, Kc = e^2 / (L / EA
    + 2 / k_clamp) <= e^2 E b h / L; the bound is that of a rigid grip a whole thickness off the
    axis (four times a rigid grip on the face, e = h/2), beyond which it is not this mechanism.
    """
    value = p.support_coupling
    if not (is_finite_number(value) and value >= 0):
        raise ParameterError("support_coupling", f"must be >= 0 N m/rad (got {shown(value)})")
    bound = coupling_limit(p)
    if value > bound:
        raise ParameterError(
            "support_coupling",
            f"{shown(value)} N m/rad exceeds E b h^3 / L = {bound:.4g} N m/rad, what a rigid "
            "axial grip a whole thickness off the neutral axis gives (Kc = e^2 / (L/EA + "
            "2/k_clamp) <= e^2 E b h / L; a grip on the face, e = h/2, gives a quarter of it)",
        )


def read_zeta_file(path: str, modes: int, default: float) -> tuple[float, ...]:
    """Damping ratios, one per mode from mode 1, from a text file (``--zeta-file``).

    Either one number a line, or a CSV table (:func:`ppftool.exchange.csv_table.read_csv_table`)
    with a ``zeta`` column and optionally ``mode_n`` (the rows then in any order, modes 1..k
    each once); ``#`` starts a comment. Rows beyond ``modes`` are left out; a single ratio is
    mode 1's, the others taking ``default`` as with a short ``--zeta`` list.

    Raises
    ------
    DataError
        Naming the file (and the line): unreadable, empty, not numbers, a ratio outside (0, 1),
        no ``zeta`` column, modes missing or repeated.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "zeta.csv")
    >>> with open(path, "w") as out:
    ...     _ = out.write("mode_n,zeta\\n2,0.02\\n1,0.01\\n")
    >>> read_zeta_file(path, 20, 0.01)
    (0.01, 0.02)
    """
    from ppftool.atomic_files import read_file_bytes
    from ppftool.exchange.csv_table import read_csv_table  # the file layer, for this file alone

    raw = read_file_bytes(path, "a file of damping ratios", DataError)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a text file (expected damping ratios)") from None
    lines = [(k, ln.strip()) for k, ln in enumerate(text.splitlines(), 1) if ln.strip()]
    lines = [(k, ln) for k, ln in lines if not ln.startswith("#")]
    if not lines:
        raise DataError(f"{path}: no damping ratios (one a line, or a CSV with a zeta column)")
    if _is_number(lines[0][1]):  # one number a line
        for k, line in lines:
            if not _is_number(line):
                raise DataError(f"{path} line {k}: expected one damping ratio (got {line!r})")
        rows = [(k, float(line)) for k, line in lines]
    else:
        table = read_csv_table(path, raw)
        names = {name.casefold(): name for name in table.names}
        if "zeta" not in names:
            raise DataError(f"{path}: no zeta column (its columns: {', '.join(table.names)})")
        zeta = table.column(names["zeta"])
        order = np.arange(zeta.size)
        if "mode_n" in names:
            order = np.argsort(table.column(names["mode_n"]), kind="stable")
            if not np.array_equal(
                table.column(names["mode_n"])[order], np.arange(1, zeta.size + 1)
            ):
                raise DataError(f"{path}: mode_n must number the modes 1 to {zeta.size}, each once")
        rows = [(table.line_of(int(i)), float(zeta[i])) for i in order]
    for k, value in rows:
        if not 0 < value < 1:
            raise DataError(f"{path} line {k}: damping ratio {value:g} is not in (0, 1)")
    values = tuple(value for _, value in rows[:modes])
    return values + (default,) if len(values) == 1 and modes > 1 else values


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_gain_chains(p, defaults) -> None:
    """Refuse factors whose product (the volts-to-moment and slope-to-volts gains) leaves
    :data:`GAIN_CHAIN_RANGE`, naming the factor farthest from its default."""
    h = p.thickness
    chains = {
        "actuator's N m per volt (patch modulus x d31 x patch width x (thickness + patch "
        "thickness) x amplifier gain)": (
            abs(p.patch_youngs * p.d31 * (p.patch_width or p.width))
            * (h + p.patch_thickness)
            * p.amp_gain,
            ("patch_youngs", "d31", "patch_width", "amp_gain"),
        ),
        "sensor's volts per slope change (bridge volts x gauge factor x strain gain x "
        "thickness / 2)": (
            p.bridge_volts * p.gauge_factor * p.strain_gain * h / 2,
            ("bridge_volts", "gauge_factor", "strain_gain"),
        ),
    }
    low, high = GAIN_CHAIN_RANGE
    for what, (gain, names) in chains.items():
        if not low <= gain <= high:
            culprit = max(
                names,
                key=lambda n: abs(
                    np.log10(abs(getattr(p, n) or p.width))
                    - np.log10(abs(getattr(defaults, n) or defaults.width))
                ),
            )
            raise ParameterError(
                culprit,
                f"{shown(getattr(p, culprit))} makes the {what} {gain:g}, outside "
                f"{low:g} to {high:g}",
            )
