"""Placement (ppftool.design_placement): the single-mode solution against the roots of the
characteristic polynomial it equates, and the closed-loop damping it reaches on the beam."""

import numpy as np
import pytest

from ppftool import design as d
from ppftool import design_placement
from ppftool.model import BeamParameters, build_model
from ppftool.numerics.continuous_loop import certify
from ppftool.numerics.plant import plant_from_state_space

THREE = [33.0, 75.0, 133.0]


@pytest.fixture(scope="module")
def beam():
    return plant_from_state_space(build_model(BeamParameters()).system)


@pytest.mark.parametrize("zeta_s, zeta_t", [(0.0, 0.1), (0.01, 0.12), (0.03, 0.2)])
def test_single_mode_placement_gives_a_double_pole_pair(zeta_s, zeta_t):
    r, zf, g, W = design_placement.single_mode_placement(zeta_s, zeta_t)
    poly = np.polymul([1, 2 * zeta_s, 1], [1, 2 * zf * r, r**2])
    poly[-1] -= g * r**2
    roots = np.roots(poly)
    target = W * (-zeta_t + 1j * np.sqrt(1 - zeta_t**2))
    near = np.sort(np.abs(roots - target))
    assert near[1] < 1e-5  # two roots at the target: a double pair


def test_undamped_mode_has_the_closed_form_solution():
    zt = 0.1
    r, zf, g, W = design_placement.single_mode_placement(0.0, zt)
    assert (r, zf, g, W) == pytest.approx(
        (np.sqrt(1 + 4 * zt**2), 2 * zt / np.sqrt(1 + 4 * zt**2), 4 * zt**2 / (1 + 4 * zt**2), 1)
    )


@pytest.mark.parametrize("target, zeta", [(33.0, 0.1), (133.0, 0.05)])
def test_placement_reaches_the_requested_damping_on_a_separated_mode(beam, target, zeta):
    result = d.design_filters(beam, [target], method="placement", zeta_target=zeta)
    assert result.structural_pole(target).zeta == pytest.approx(zeta, rel=0.1)
    assert result.stable and result.gain_margin >= 1.5


@pytest.mark.parametrize("zeta", [0.05, None])  # None: the default, 0.08
def test_placement_corrects_each_filter_for_the_others(beam, zeta):
    result = d.design_filters(beam, THREE, method="placement", zeta_target=zeta)
    for target in THREE:
        assert result.structural_pole(target).zeta == pytest.approx(zeta or 0.08, rel=0.1)
    assert result.stable and result.gain_margin >= 1.5 and result.ratios == ()


def test_placement_filters_close_a_double_pair_on_the_full_loop(beam):
    poles = d.select_targets(beam, [75.0, 33.0], 2500.0)
    filters, notes = design_placement.placement_filters(beam, -1, poles, [0.06, 0.06])
    assert notes == []
    # every targeted mode's closed-loop pair sits at the damping asked, twice over (the filter's
    # branch and the mode's meet): two eigenvalues of the loop at damping 0.06 near each target
    eig = certify(beam, filters, -1, (1.0, 1250.0)).eigenvalues
    eig = eig[eig.imag > 0]
    for pole in poles:
        near = eig[np.abs(np.abs(eig) - abs(pole)) < 0.3 * abs(pole)]
        near_zeta = -near.real / np.abs(near)
        assert np.sum(np.abs(near_zeta - 0.06) < 0.006) >= 2, (pole, near_zeta)
