"""The sectioned beam against beam.py's closed forms, closed-form limits and a fine Hermite-cubic
finite-element beam written here (consistent mass, elements aligned with the section ends and the
point mass, springs and the end coupling at the end nodes)."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from ppftool.model import BeamParameters, build_model
from ppftool.model_beam import beam_of
from ppftool.numerics.beam import Beam, modes_of
from ppftool.numerics.beam_sections import (
    Section,
    SectionedBeam,
    Support,
    natural_frequencies,
    static_slope_change,
)

# free-free (and clamped-clamped) elastic roots of cos(bL) cosh(bL) = 1 (Blevins, table 8-1)
FREE_FREE_BETA_L = [4.73004074, 7.85320462, 10.9956078, 14.1371655]
MODES = 8
L, EI, RHO_A = 1.2, 2.0, 0.7


PINNED = Support()


def uniform(left=PINNED, right=PINNED, masses=(), coupling=0.0):
    return SectionedBeam((Section(L, EI, RHO_A),), left, right, masses, coupling)


def fe_beam(beam: SectionedBeam, elements: int):
    """Hermite-cubic FE of ``beam``: (node x, K, M, free DOFs), about ``elements`` elements."""
    ends = np.cumsum([0.0] + [s.length for s in beam.sections])
    breaks = np.unique(np.concatenate([ends, [at for at, _ in beam.masses]]))
    x = np.unique(
        np.concatenate(
            [
                np.linspace(a, b, max(2, int(np.ceil((b - a) / beam.length * elements)) + 1))
                for a, b in zip(breaks[:-1], breaks[1:])
            ]
        )
    )
    n = 2 * x.size
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e, (a, b) in enumerate(zip(x[:-1], x[1:])):
        h = b - a
        section = beam.sections[min(np.searchsorted(ends, (a + b) / 2) - 1, len(ends) - 2)]
        k = np.array(
            [[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h]]
            + [[-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]
        )
        m = np.array(
            [[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h]]
            + [[54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]
        )
        K[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += section.ei / h**3 * k
        M[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += section.rho_a * h / 420 * m
    for at, mass in beam.masses:
        node = np.argmin(np.abs(x - at))
        M[2 * node, 2 * node] += mass
    fixed = []
    for dof, support in ((0, beam.left), (n - 2, beam.right)):
        K[dof + 1, dof + 1] += support.rotational
        if support.translational is None:
            fixed.append(dof)
        else:
            K[dof, dof] += support.translational
    # the coupling's energy Kc (theta(L) - theta(0))^2 / 2 on the two end slopes
    ends = [1, n - 1]
    K[np.ix_(ends, ends)] += beam.coupling * np.array([[1.0, -1.0], [-1.0, 1.0]])
    free = np.setdiff1d(np.arange(n), fixed)
    return x, K, M, free


def fe_modes(beam: SectionedBeam, count: int = MODES, elements: int = 240):
    """FE frequencies (rad/s) and mass-normalised nodal vectors (2 nodes, count).

    Solved as the largest eigenvalues 1 / omega^2 of M v = mu K v: the lowest of K v = omega^2
    M v directly would carry the rounding of the highest (about 1e-6 for these meshes).
    """
    x, K, M, free = fe_beam(beam, elements)
    n = free.size
    mu, vectors = scipy.linalg.eigh(
        M[np.ix_(free, free)], K[np.ix_(free, free)], subset_by_index=[n - count, n - 1]
    )
    mu, vectors = mu[::-1], vectors[:, ::-1]
    vectors /= np.sqrt(np.sum(vectors * (M[np.ix_(free, free)] @ vectors), axis=0))
    full = np.zeros((2 * x.size, count))
    full[free] = vectors
    return 1 / np.sqrt(mu), x, full


def fe_static_slope_change(beam: SectionedBeam, patch, gauge):
    """FE statics: a unit moment pair (couples +1 at x1, -1 at x2), slope change over gauge."""
    x, K, _, free = fe_beam(beam, 24)  # exact at the nodes for nodal loads, however coarse
    load = np.zeros(2 * x.size)
    node = {p: int(np.argmin(np.abs(x - p))) for p in (*patch, *gauge)}
    assert all(abs(x[node[p]] - p) < 1e-12 for p in node)  # the points are nodes
    load[2 * node[patch[0]] + 1], load[2 * node[patch[1]] + 1] = 1.0, -1.0
    w = np.zeros(2 * x.size)
    w[free] = np.linalg.solve(K[np.ix_(free, free)], load[free])
    return w[2 * node[gauge[1]] + 1] - w[2 * node[gauge[0]] + 1]


PATCH = (0.2, 0.23)
STEPPED = SectionedBeam(
    (Section(0.2, EI, RHO_A), Section(0.03, 1.4 * EI, 1.3 * RHO_A), Section(0.52, EI, RHO_A))
    + (Section(0.03, 1.4 * EI, 1.3 * RHO_A), Section(0.42, EI, RHO_A))
)
CASES = {
    "stepped patches": STEPPED,
    "unequal rotational springs": uniform(Support(rotational=3.0), Support(rotational=400.0)),
    "translational springs": uniform(
        Support(translational=50.0, rotational=2.0), Support(translational=3e3)
    ),
    "added mass": uniform(masses=((0.37, 0.2),)),
    "all at once": SectionedBeam(
        STEPPED.sections, Support(80.0, 5.0), Support(None, 60.0), ((0.9, 0.05),)
    ),
    # kappa = 2 Kc (L/2) / EI = 12 in the symmetric modes: far from the uncoupled beam
    "end coupling on pins": uniform(coupling=20.0),
    "end coupling, unequal springs, stepped": SectionedBeam(
        STEPPED.sections, Support(rotational=3.0), Support(rotational=400.0), (), 20.0
    ),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    beam = CASES[request.param]
    return beam, beam.modes(MODES), fe_modes(beam)


def test_frequencies_equal_the_fine_finite_element_beam(case):
    _, modes, (omega, _, _) = case
    np.testing.assert_allclose(modes.omega, omega, rtol=1e-6)


def test_patch_slope_differences_equal_the_finite_element_modes(case):
    beam, modes, (_, x, vectors) = case
    # align each FE vector's sign with ours on the nodes' displacements
    ours_w = modes.shape(x)
    sign = np.sign(np.sum(ours_w * vectors[::2].T, axis=1))
    fe_slopes = (vectors[1::2] * sign).T
    for span in (PATCH, (0.75, 0.78)):
        nodes = [int(np.argmin(np.abs(x - p))) for p in span]
        fe = fe_slopes[:, nodes[1]] - fe_slopes[:, nodes[0]]
        ours = np.diff(modes.shape([x[nodes[0]], x[nodes[1]]], 1), axis=1).ravel()
        np.testing.assert_allclose(ours, fe, atol=2e-5 * np.max(np.abs(fe)))


def test_modes_are_orthonormal_in_the_beam_s_mass(case):
    beam, modes, _ = case
    nodes, weights = np.polynomial.legendre.leggauss(40)
    ends = np.cumsum([0.0] + [s.length for s in beam.sections])
    # smooth between section ends and masses (a mass puts a kink in the shear)
    breaks = np.unique(np.concatenate([ends, [at for at, _ in beam.masses]]))
    gram = np.zeros((MODES, MODES))
    for a, b in zip(breaks[:-1], breaks[1:]):
        x = a + (nodes + 1) * (b - a) / 2
        rho_a = beam.sections[np.searchsorted(ends, (a + b) / 2) - 1].rho_a
        psi = modes.shape(x)
        gram += (psi * weights * (b - a) / 2 * rho_a) @ psi.T
    for at, mass in beam.masses:
        psi = modes.shape([at])
        gram += mass * psi @ psi.T
    np.testing.assert_allclose(gram, np.eye(MODES), atol=1e-10)


@pytest.mark.parametrize("stiffness, coupling", [(0.0, 0.0), (30.0, 0.0), (30.0, 8.0)])
def test_uniform_beam_equals_the_analytic_modes_even_cut_in_sections(stiffness, coupling):
    analytic = modes_of(Beam(L, EI, RHO_A, stiffness, coupling), 12)
    ends = Support(rotational=stiffness)
    pieces = (Section(0.3, EI, RHO_A), Section(0.01, EI, RHO_A), Section(0.89, EI, RHO_A))
    x = np.linspace(0.0, L, 41)
    for sections in ((Section(L, EI, RHO_A),), pieces):
        general = SectionedBeam(sections, ends, ends, (), coupling).modes(12)
        np.testing.assert_allclose(general.omega, analytic.omega, rtol=1e-10)
        for derivative in (0, 1, 2):
            expected = analytic.shape(x, derivative)
            np.testing.assert_allclose(
                general.shape(x, derivative), expected, atol=1e-9 * np.abs(expected).max()
            )


def test_end_coupling_leaves_a_symmetric_beam_s_antisymmetric_modes_alone():
    """Antisymmetric modes turn both ends alike (theta(L) = theta(0)): Kc does no work on them.
    The symmetric ones (theta(L) = -theta(0)) stiffen."""
    cut = Section(0.1, 3 * EI, 2 * RHO_A)  # stepped, and symmetric about mid-span
    sections = (Section(0.2, EI, RHO_A), cut, Section(0.6, EI, RHO_A), cut, Section(0.2, EI, RHO_A))
    ends = Support(rotational=2.0)
    free, coupled = (SectionedBeam(sections, ends, ends, (), kc).modes(6) for kc in (0.0, 20.0))
    x = np.linspace(0.0, 1.2, 13)
    mirrored = [np.sign(np.sum(m.shape(x) * m.shape(x[::-1]), axis=1)) for m in (free, coupled)]
    np.testing.assert_array_equal(mirrored, [[1, -1, 1, -1, 1, -1]] * 2)
    np.testing.assert_allclose(coupled.omega[1::2], free.omega[1::2], rtol=1e-12)
    assert np.all(coupled.omega[::2] > free.omega[::2] * 1.01)


def test_statics_with_end_coupling_equal_the_finite_element_statics():
    from ppftool.numerics.beam import static_slope_change as closed_form

    # on pins, cut where the stepped beam steps: the FE beam has nodes at the patch and gauge
    cut = tuple(Section(s.length, EI, RHO_A) for s in STEPPED.sections)
    pins = SectionedBeam(cut, coupling=20.0)
    for beam in (pins, CASES["end coupling, unequal springs, stepped"]):
        for gauge in (PATCH, (0.75, 0.78)):
            fe = fe_static_slope_change(beam, PATCH, gauge)
            ours = static_slope_change(beam, PATCH, gauge)
            assert ours == pytest.approx(fe, rel=1e-10)
            without = static_slope_change(replace(beam, coupling=0.0), PATCH, gauge)
            assert abs(ours - without) > 1e-3 * abs(ours)  # the coupling acts
    analytic = Beam(L, EI, RHO_A, 0.0, pins.coupling)
    assert closed_form(analytic, PATCH, PATCH) == pytest.approx(
        fe_static_slope_change(pins, PATCH, PATCH), rel=1e-10
    )


def test_stiff_translational_springs_give_the_pinned_beam():
    k = 1e10 * EI / L**3
    omega = natural_frequencies(uniform(Support(k), Support(k)), 6)
    pinned = (np.arange(1, 7) * np.pi / L) ** 2 * np.sqrt(EI / RHO_A)
    np.testing.assert_allclose(omega, pinned, rtol=1e-7)
    assert np.all(omega < pinned)  # any give lowers every frequency


def test_soft_translational_springs_give_rigid_modes_then_the_free_free_beam():
    k = 1e-5 * EI / L**3
    omega = natural_frequencies(uniform(Support(k), Support(k)), 6)
    # the rigid bar on two springs: bounce 2k / (rho A L), pitch 6k / (rho A L)
    np.testing.assert_allclose(
        omega[:2] ** 2, [2 * k / (RHO_A * L), 6 * k / (RHO_A * L)], rtol=1e-6
    )
    beta_l = np.sqrt(omega[2:] / np.sqrt(EI / RHO_A)) * L
    np.testing.assert_allclose(beta_l, FREE_FREE_BETA_L, rtol=1e-7)


def test_central_point_mass_on_a_pinned_beam_follows_the_closed_form():
    """Antisymmetric modes have a node at the mass; the symmetric ones solve
    2 cos(t) = mu t (sin(t) - cos(t) tanh(t)), t = beta L / 2, mu = m / (rho A L)."""
    mu = 0.3
    omega = natural_frequencies(uniform(masses=((L / 2, mu * RHO_A * L),)), 6)
    c = np.sqrt(EI / RHO_A)
    np.testing.assert_allclose(omega[1::2], (np.array([2, 4, 6]) * np.pi / L) ** 2 * c, rtol=1e-12)

    def equation(t):
        return 2 * np.cos(t) - mu * t * (np.sin(t) - np.cos(t) * np.tanh(t))

    roots = [brentq(equation, (k - 1) * np.pi + 1e-9, (k - 0.5) * np.pi) for k in (1, 2, 3)]
    np.testing.assert_allclose(omega[::2], (2 * np.array(roots) / L) ** 2 * c, rtol=1e-12)


@pytest.mark.parametrize(
    "stiffness, coupling", [(0.0, 0.0), (5.0, 0.0), (500.0, 0.0), (0.0, 5.0), (5.0, 50.0)]
)
def test_statics_of_a_uniform_beam_equal_the_closed_form(stiffness, coupling):
    from ppftool.numerics.beam import static_slope_change as closed_form

    beam = Beam(L, EI, RHO_A, stiffness, coupling)
    ends = Support(rotational=stiffness)
    general = uniform(ends, ends, coupling=coupling)
    for gauge in (PATCH, (0.6, 0.7), (0.21, 0.21), (0.23, 0.23)):
        assert static_slope_change(general, PATCH, gauge) == pytest.approx(
            closed_form(beam, PATCH, gauge), rel=1e-11, abs=1e-15
        )


def test_statics_refuse_a_beam_free_to_move():
    free = Support(translational=0.0)
    with pytest.raises(ValueError, match="translation and rotation free"):
        static_slope_change(uniform(free, free), PATCH, PATCH)


def test_model_dc_gain_of_a_stepped_beam_on_springs_equals_the_finite_element_statics():
    p = BeamParameters(
        modes=6,
        stepped_patches=True,
        support_stiffness_left=30.0,
        support_stiffness_right=300.0,
        translational_stiffness_left=2e4,
        translational_stiffness_right=5e5,
        added_mass=0.01,
        support_coupling=15.0,
    ).resolved()
    model = build_model(p)
    beam = beam_of(p)
    moment_per_volt = p.patch_youngs * p.d31 * p.patch_width * (p.thickness + p.patch_thickness)
    sensor_per_slope = -p.bridge_volts * p.gauge_factor * p.strain_gain * p.thickness / 2
    gauge = (p.sensor_at - p.gauge_length / 2, p.sensor_at + p.gauge_length / 2)
    expected = [
        sensor_per_slope
        * moment_per_volt
        * p.amp_gain
        * fe_static_slope_change(beam, (c - p.patch_length / 2, c + p.patch_length / 2), gauge)
        / p.gauge_length
        for c in (p.actuator_at, p.disturbance_at)
    ]
    np.testing.assert_allclose(model.dc_gain(), expected, rtol=1e-9)
    # the modes are the general beam's: the FE beam's frequencies
    np.testing.assert_allclose(model.omega, fe_modes(beam, 6)[0], rtol=1e-5)
