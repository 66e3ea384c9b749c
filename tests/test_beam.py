"""Beam mechanics against closed forms: pinned, clamped-clamped and the exact static solution."""

import numpy as np
import pytest

from ppftool.numerics.beam import (
    Beam,
    modes_of,
    natural_frequencies,
    static_slope_change,
    wavenumbers,
)

# clamped-clamped roots of cos(bL) cosh(bL) = 1 (Blevins, Formulas for Natural Frequency, table 8-1)
CLAMPED_BETA_L = [4.73004074, 7.85320462, 10.9956078, 14.1371655]


def test_pinned_frequencies_equal_closed_form_to_1e9():
    beam = Beam(length=0.9398, ei=14.2, rho_a=0.653, support_stiffness=0.0)
    n = np.arange(1, 41)
    expected = (n * np.pi / beam.length) ** 2 * np.sqrt(beam.ei / beam.rho_a)
    np.testing.assert_allclose(natural_frequencies(beam, 40), expected, rtol=1e-9, atol=0)


def test_pinned_roots_are_n_pi_and_the_spring_equations_tend_to_them():
    # a pinned beam skips the root search (beta L = n pi); a vanishing spring must agree
    pinned = wavenumbers(Beam(1.0, 1.0, 1.0), 40)
    assert np.array_equal(pinned, np.pi * np.arange(1, 41))
    for coupling in (0.0, 1e-12):
        nearly = wavenumbers(Beam(1.0, 1.0, 1.0, 1e-12, coupling), 40)
        np.testing.assert_allclose(nearly, pinned, rtol=1e-11)


def test_very_stiff_supports_approach_clamped_clamped():
    beam = Beam(1.0, 1.0, 1.0, support_stiffness=1e10)
    np.testing.assert_allclose(wavenumbers(beam, 4), CLAMPED_BETA_L, rtol=1e-7)


def test_frequencies_rise_monotonically_with_support_stiffness():
    stiffness = [0.0, 0.1, 1.0, 10.0, 100.0, 1e3, 1e5]
    roots = np.array([wavenumbers(Beam(1.0, 1.0, 1.0, k), 6) for k in stiffness])
    assert np.all(np.diff(roots, axis=0) > 0)
    assert np.all(roots[-1] < np.array([4.7301, 7.8533, 10.9957, 14.1372, 17.2788, 20.4204]))


@pytest.mark.parametrize("stiffness, coupling", [(0.0, 0.0), (3.0, 0.0), (1e4, 0.0), (3.0, 7.0)])
def test_modes_are_mass_orthonormal_and_satisfy_the_spring_boundary_condition(stiffness, coupling):
    beam = Beam(1.3, 2.0, 0.7, stiffness, coupling)
    modes = modes_of(beam, 12)
    nodes, weights = np.polynomial.legendre.leggauss(400)
    x = (nodes + 1) * beam.length / 2
    psi = modes.shape(x)
    gram = (psi * weights * beam.length / 2 * beam.rho_a) @ psi.T
    np.testing.assert_allclose(gram, np.eye(12), atol=1e-10)
    ends = [0.0, beam.length]
    np.testing.assert_allclose(modes.shape(ends), 0.0, atol=1e-9)
    curvature, slope = modes.shape(ends, 2), modes.shape(ends, 1)
    # the end moments are the gradients of K w'(0)^2 / 2 + K w'(L)^2 / 2 + Kc (w'(L) - w'(0))^2 / 2:
    # EI w''(0) = K w'(0) - Kc (w'(L) - w'(0)) and EI w''(L) = -K w'(L) - Kc (w'(L) - w'(0))
    turn = coupling * (slope[:, 1] - slope[:, 0])
    np.testing.assert_allclose(
        beam.ei * curvature[:, 0], stiffness * slope[:, 0] - turn, rtol=1e-8, atol=1e-8
    )
    np.testing.assert_allclose(
        beam.ei * curvature[:, 1], -stiffness * slope[:, 1] - turn, rtol=1e-8, atol=1e-8
    )


def test_mode_shapes_satisfy_the_beam_equation():
    """psi'' differentiated twice more by finite differences equals beta^4 psi."""
    beam = Beam(1.0, 1.0, 1.0, 25.0)
    modes = modes_of(beam, 5)
    x, h = np.array([0.31, 0.62]), 1e-4
    fourth = (modes.shape(x + h, 2) - 2 * modes.shape(x, 2) + modes.shape(x - h, 2)) / h**2
    beta4 = (modes.beta_l / beam.length) ** 4
    np.testing.assert_allclose(fourth, beta4[:, None] * modes.shape(x), rtol=1e-4)


def test_pinned_static_response_is_the_statically_determinate_closed_form():
    # pinned ends carry no moment, so EI w'' = -M inside the patch and 0 outside
    beam = Beam(1.0, 2.0, 1.5, 0.0)
    assert static_slope_change(beam, (0.15, 0.2), (0.15, 0.2)) == pytest.approx(
        -0.05 / 2.0, rel=1e-12
    )
    assert static_slope_change(beam, (0.15, 0.2), (0.5, 0.6)) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("stiffness, coupling", [(0.0, 0.0), (500.0, 0.0), (5.0, 20.0)])
def test_modal_sum_converges_to_the_exact_static_solution(stiffness, coupling):
    """-sum psi'(sensor) psi'(patch) / omega^2 tends to the closed-form static slope change."""
    beam = Beam(1.0, 2.0, 1.5, stiffness, coupling)
    patch, gauge = (0.15, 0.2), (0.6, 0.7)

    def partial_sum(count):
        modes = modes_of(beam, count)
        dp = np.diff(modes.shape(list(patch), 1), axis=1).ravel()
        ds = np.diff(modes.shape(list(gauge), 1), axis=1).ravel()
        collocated = -np.sum(dp * dp / modes.omega**2)
        remote = -np.sum(ds * dp / modes.omega**2)
        return np.array([collocated, remote])

    # the collocated tail falls like 1/N: Richardson-extrapolate two partial sums
    s1, s2 = partial_sum(300), partial_sum(600)
    extrapolated = 2 * s2 - s1
    exact = np.array(
        [static_slope_change(beam, patch, patch), static_slope_change(beam, patch, gauge)]
    )
    np.testing.assert_allclose(extrapolated, exact, rtol=2e-4, atol=1e-7 * abs(exact[0]))
