"""The thesis's rule (ppftool.design_rule): the coalescence gain against a brute-force scan of
the characteristic polynomial, ``past``, the loci's labels, the top-down order and the ratio
search, each against the loop's eigenvalues or the designs it compares."""

import numpy as np
import pytest
from helpers import in_matched_order

from ppftool import design as d
from ppftool import design_rule
from ppftool.model import BeamParameters, build_model
from ppftool.numerics import continuous_loop
from ppftool.numerics.plant import plant_from_state_space

THREE = [33.0, 75.0, 133.0]


def single_mode_plant(freq_hz=10.0, zeta=0.01):
    """Chapter 3's normalised mode: w^2 / (s^2 + 2 zeta w s + w^2)."""
    w = 2 * np.pi * freq_hz
    return plant_from_state_space(
        ([[0.0, 1.0], [-(w**2), -2 * zeta * w]], [[0.0], [w**2]], [[1.0, 0.0]], [[0.0]])
    )


@pytest.fixture(scope="module")
def beam():
    return plant_from_state_space(build_model(BeamParameters()).system)


def fold(result, target_hz):
    pole = result.structural_pole(target_hz)
    return pole.zeta / pole.open_loop_zeta


def test_rule_gain_is_where_the_two_branches_are_closest_by_brute_force():
    plant = single_mode_plant(10.0, 0.01)
    # at the thesis's 1.45 a lone mode's branches only part (no coalescence, the ratio search
    # steps down); at 1.1 they meet at a gain inside the scan
    shape = continuous_loop.PpfFilter(10.0, 11.0, 0.15, 0.0)
    step = design_rule.locus_step(plant, 1.0, [], shape, plant.modes()[0])
    # brute force: every gain of a fine grid, roots of the characteristic polynomial, no branch
    # following; with one mode and one filter the upper half plane holds exactly the two branches
    # while both oscillate
    w, ws = shape.omega, 2 * np.pi * 10.0
    gains = np.linspace(1e-4, 0.999, 20001)
    poly = np.polymul([1, 2 * 0.01 * ws, ws**2], [1, 2 * shape.zeta * w, w**2])
    companion = np.zeros((gains.size, 4, 4))  # np.roots' companion matrices, all gains at once
    companion[:, 0, :] = -poly[1:] / poly[0]
    companion[:, 0, 3] += gains * ws**2 * w**2
    companion[:, [1, 2, 3], [0, 1, 2]] = 1.0
    roots = np.sort_complex(np.linalg.eigvals(companion))
    both_oscillate = np.all(np.abs(roots.imag) > 0, axis=1)
    distance = np.where(both_oscillate, np.abs(roots[:, 3] - roots[:, 1]), np.inf)
    k = int(np.argmin(distance))
    assert 0 < k < gains.size - 1  # an interior minimum: the scan found a coalescence
    best, best_gain = distance[k], gains[k]
    assert step.coalescence_gain == pytest.approx(best_gain, abs=2 * (gains[1] - gains[0]))
    assert step.filter.gain == pytest.approx(step.coalescence_gain)
    distance = abs(step.chosen_poles[step.structure_branch] - step.chosen_poles[step.filter_branch])
    assert distance == pytest.approx(best, rel=1e-3, abs=1e-6 * w)
    # the largest stable gain of one filter on a unit-static-gain mode is 1 (chapter 3)
    assert step.stable_gain == pytest.approx(1.0, rel=1e-8)
    # and the stage takes the same step at ratio 1.1 and the default damping 0.15
    stage = d.design_filters(plant, [10.0], ratio=1.1).filters[0]
    assert stage.gain == pytest.approx(step.filter.gain, rel=1e-9)
    assert stage.freq_hz == pytest.approx(step.filter.freq_hz, rel=1e-12)


def test_past_takes_the_gain_a_fraction_beyond_coalescence():
    plant = single_mode_plant(10.0, 0.01)
    base = d.design_filters(plant, [10.0], ratio=1.1)
    past = d.design_filters(plant, [10.0], ratio=1.1, past=0.1)
    assert past.filters[0].gain == pytest.approx(1.1 * base.steps[0].coalescence_gain, rel=1e-12)


def test_locus_branches_start_at_the_open_loop_poles_and_end_at_the_design(beam):
    result = d.design_filters(beam, [33.0])
    step = result.steps[0]
    assert step.locus.gains[0] == 0
    start = step.locus.poles[0][: beam.n_states]
    np.testing.assert_allclose(start, in_matched_order(start, beam.poles()), rtol=1e-9)
    assert step.kinds[step.structure_branch] == "structure"
    assert step.kinds[step.filter_branch] == "filter"
    assert step.open_loop_freq_hz[step.structure_branch] == pytest.approx(33.2, abs=0.1)
    closed = np.linalg.eigvals(
        continuous_loop.continuous_loop(beam, result.filters, result.sign).matrix(
            continuous_loop.filter_gains(result.filters)
        )
    )
    chosen = step.chosen_poles
    np.testing.assert_allclose(chosen, in_matched_order(chosen, closed), rtol=1e-8)
    assert np.all(np.diff(step.locus.gains) > 0)


def test_top_down_order_protects_the_highest_target(beam):
    # the thesis's three-mode ratios and damping (Table 6.2), rule design in both orders
    kwargs = dict(ratio=[1.45, 1.28, 1.30], zeta_f=[0.20, 0.20, 0.18], allow_unstable=True)
    top = d.design_filters(beam, THREE, **kwargs)
    bottom = d.design_filters(beam, THREE, order="bottom-up", **kwargs)
    assert [f.target_hz for f in top.filters] == sorted([f.target_hz for f in top.filters])[::-1]
    assert fold(bottom, 133.0) < fold(top, 133.0)
    # designed last, on a loop whose DC budget the lower filters already spent, the highest
    # filter's branches approach until the loop loses stability: no margin is left
    assert bottom.gain_margin < 1.05 and top.gain_margin > 1.2


def test_without_ratio_the_rule_takes_the_first_step_that_reaches_the_margin(beam):
    poles = d.select_targets(beam, [75.0, 33.0], 2500.0)  # top-down
    ratios, filters, steps, note = design_rule.rule_with_ratio_search(
        beam, -1, poles, [0.15] * 2, 0.0, 1.5
    )
    used = ratios[0]
    assert ratios == [used] * 2 and used < design_rule.DEFAULT_RATIO
    for f in filters:
        assert f.freq_hz == pytest.approx(used * f.target_hz, rel=1e-12)
    # every larger step, designed explicitly, is short of the margin; the step used reaches it
    for r in design_rule.DEFAULT_RATIO_STEPS[: design_rule.DEFAULT_RATIO_STEPS.index(used)]:
        explicit, _ = design_rule.rule_design(beam, -1, poles, [r] * 2, [0.15] * 2)
        assert continuous_loop.gain_margin(beam, explicit, -1) < 1.5, r
    assert continuous_loop.gain_margin(beam, filters, -1) >= 1.5
    assert note.startswith(f"ratio {used:g}, not the default 1.45")


def test_ratio_search_short_of_the_margin_returns_the_largest_margin(beam):
    poles = d.select_targets(beam, [33.0], 2500.0)
    ratios, filters, _, note = design_rule.rule_with_ratio_search(beam, -1, poles, [0.15], 0.0, 50)
    margins = {
        r: continuous_loop.gain_margin(
            beam, design_rule.rule_design(beam, -1, poles, [r], [0.15])[0], -1
        )
        for r in design_rule.DEFAULT_RATIO_STEPS
    }
    assert ratios == [max(margins, key=margins.get)]
    assert continuous_loop.gain_margin(beam, filters, -1) == pytest.approx(max(margins.values()))
    assert "none of which reaches 50" in note


def test_given_gains_are_taken_and_each_step_closes_the_ones_before(beam):
    poles = d.select_targets(beam, [75.0, 33.0], 2500.0)
    shapes = [continuous_loop.PpfFilter(74.7, 95.0, 0.18, 0.0),
              continuous_loop.PpfFilter(33.2, 46.0, 0.15, 0.0)]  # fmt: skip
    g = 0.2 / abs(beam.control_dc_gain())
    filters, steps = design_rule.top_down(beam, -1, shapes, poles, gains=[g, 2 * g])
    assert [f.gain for f in filters] == [g, 2 * g]
    # the second step's locus starts from the loop with the first filter closed
    first_closed = np.linalg.eigvals(
        continuous_loop.continuous_loop(beam, filters[:1], -1).matrix([g])
    )
    start = steps[1].locus.poles[0][: first_closed.size]
    np.testing.assert_allclose(start, in_matched_order(start, first_closed), rtol=1e-9)
