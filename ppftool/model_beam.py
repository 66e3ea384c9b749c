"""The mechanical beam a model's parameters describe, and how its parameters are recorded.

The thesis's beam is uniform, on rigid supports with one rotational spring K at both ends:
:mod:`ppftool.numerics.beam` solves it analytically (with the end coupling ``support_coupling``
too, which only changes the symmetric modes' spring), and that path (with its numbers) runs
whenever every other general-beam option is at its default (:func:`is_uniform`). Otherwise the
beam is a :class:`~ppftool.numerics.beam_sections.SectionedBeam`: its own rotational spring at
each end, optional translational springs, the point mass, the end coupling, and with
``stepped_patches`` a thicker section under each patch pair,

    EI = E b h^3 / 12 + 2 E_p b_p ((h/2 + t_p)^3 - (h/2)^3) / 3,   rho A = rho b h + 2 rho_p b_p t_p

(the two patches bonded on the faces, bending about the beam's mid-plane). The patch moment stays
M = E_p d31 b_p (h + t_p) V: in Crawley and Anderson's consistent Euler-Bernoulli model of a
bonded patch pair the induced moment is exactly that, and the patches' stiffness enters through
EI alone.
"""

from dataclasses import asdict

from ppftool.numerics.beam import Beam
from ppftool.numerics.beam_sections import Section, SectionedBeam, Support

GENERAL_BEAM_DEFAULTS = {
    "translational_stiffness_left": None,
    "translational_stiffness_right": None,
    "stepped_patches": False,
    "patch_density": 7800.0,
    "added_mass": 0.0,
    "added_mass_at": None,
    "support_coupling": 0.0,
}
"""The general beam's fields at their defaults: with these (and both rotational springs equal to
``support_stiffness``) the beam is the uniform one, and its record leaves them out."""

_ENDS = ("support_stiffness_left", "support_stiffness_right")


def is_uniform(p) -> bool:
    """Whether ``p`` (a ``BeamParameters``) describes the uniform beam on rigid supports with
    equal rotational springs, which :mod:`ppftool.numerics.beam` solves analytically.

    ``patch_density`` and ``added_mass_at`` act only with ``stepped_patches`` and ``added_mass``;
    the analytic solution takes ``support_coupling`` too.

    Examples
    --------
    >>> from ppftool.model import BeamParameters
    >>> is_uniform(BeamParameters()), is_uniform(BeamParameters(support_stiffness_left=5.0))
    (True, False)
    >>> is_uniform(BeamParameters(support_coupling=7.7))
    True
    """
    springs = {getattr(p, name) for name in _ENDS} - {None}
    # the first two act only with stepped_patches and added_mass; the closed form takes the third
    uniform_too = ("patch_density", "added_mass_at", "support_coupling")
    return springs <= {p.support_stiffness} and all(
        getattr(p, name) == value
        for name, value in GENERAL_BEAM_DEFAULTS.items()
        if name not in uniform_too
    )


def beam_of(p) -> Beam | SectionedBeam:
    """The beam (EI, rho A, supports, masses) the resolved parameters ``p`` describe: a uniform
    :class:`~ppftool.numerics.beam.Beam` when :func:`is_uniform`, else a sectioned one.

    Examples
    --------
    >>> from ppftool.model import BeamParameters
    >>> p = BeamParameters(stepped_patches=True).resolved()
    >>> [round(s.length, 4) for s in beam_of(p).sections]
    [0.1397, 0.0254, 0.4064, 0.0254, 0.3429]
    """
    ei = p.youngs * p.width * p.thickness**3 / 12
    rho_a = p.density * p.width * p.thickness
    if is_uniform(p):
        return Beam(p.length, ei, rho_a, p.support_stiffness, p.support_coupling)
    sections = [Section(p.length, ei, rho_a)]
    if p.stepped_patches:
        half, tp = p.thickness / 2, p.patch_thickness
        stepped = Section(
            p.patch_length,
            ei + 2 * p.patch_youngs * p.patch_width * ((half + tp) ** 3 - half**3) / 3,
            rho_a + 2 * p.patch_density * p.patch_width * tp,
        )
        # the patch pairs in order along the beam (model_checks refuses them overlapping)
        starts = sorted(c - p.patch_length / 2 for c in (p.actuator_at, p.disturbance_at))
        gaps = [starts[0], starts[1] - starts[0] - p.patch_length]
        gaps.append(p.length - starts[1] - p.patch_length)
        sections = [Section(gaps[0], ei, rho_a), stepped, Section(gaps[1], ei, rho_a), stepped]
        sections = [s for s in (*sections, Section(gaps[2], ei, rho_a)) if s.length > 0]
    left, right = (
        Support(
            getattr(p, f"translational_stiffness_{end}"), getattr(p, f"support_stiffness_{end}")
        )
        for end in ("left", "right")
    )
    masses = ((p.added_mass_at, p.added_mass),) if p.added_mass > 0 else ()
    return SectionedBeam(tuple(sections), left, right, masses, p.support_coupling)


def parameters_record(p) -> dict:
    """The ``/model`` group's ``parameters`` (JSON) of the resolved parameters ``p``: every field,
    but a uniform beam's without the general-beam fields at their defaults (so its files stay
    what they were); ``model_from_record`` restores them.

    Examples
    --------
    >>> from ppftool.model import BeamParameters
    >>> "added_mass" in parameters_record(BeamParameters().resolved())
    False
    >>> parameters_record(BeamParameters(added_mass=0.01).resolved())["added_mass_at"]
    0.4699
    """
    values = asdict(p)
    if is_uniform(p):
        for name in (*_ENDS, *GENERAL_BEAM_DEFAULTS):
            if name in _ENDS or values[name] == GENERAL_BEAM_DEFAULTS[name]:
                del values[name]
    return values
