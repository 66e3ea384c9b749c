"""The design stage (ppftool.design): the scalar PPF bound, the coalescence rule, top-down order,
the thesis beam's one- and three-filter designs, placement, the optimiser, and bad input."""

import numpy as np
import pytest

from ppftool import design as d
from ppftool import placement, ppfloop
from ppftool.errors import DataError, ParameterError, UnstableError
from ppftool.model import BeamParameters, build_model
from ppftool.rootlocus import root_locus
from ppftool.statespace import frequency_response, pole_frequency_damping

THREE = [33.0, 75.0, 133.0]


def single_mode_plant(freq_hz=10.0, zeta=0.01, static_gain=1.0):
    """Chapter 3's normalised mode: static_gain * w^2 / (s^2 + 2 zeta w s + w^2)."""
    w = 2 * np.pi * freq_hz
    return ppfloop.plant_from_state_space(
        [[0.0, 1.0], [-(w**2), -2 * zeta * w]], [[0.0], [w**2]], [[static_gain, 0.0]], [[0.0]]
    )


@pytest.fixture(scope="module")
def beam():
    m = build_model(BeamParameters())
    return ppfloop.plant_from_state_space(m.A, m.B, m.C, m.D, control_input=0, disturbance_input=1)


@pytest.fixture(scope="module")
def model():
    return build_model(BeamParameters())


@pytest.fixture(scope="module")
def one_filter(beam):
    return d.design(beam, [33.0])


@pytest.fixture(scope="module")
def three_filters(beam):
    # no --ratio: the rule steps the ratio down from 1.45 until the gain margin reaches 1.5
    return d.design(beam, THREE)


def fold(result, target_hz):
    pole = result.structural_pole(target_hz)
    return pole.zeta / pole.open_loop_zeta


# ---- the scalar case (chapter 3, eq. 3.16-3.17) ---------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scalar_ppf_loop_is_stable_exactly_below_unit_gain(seed):
    rng = np.random.default_rng(seed)
    fs, zs = rng.uniform(5, 200), rng.uniform(0.001, 0.05)
    plant = single_mode_plant(fs, zs, static_gain=1.0)
    shape = ppfloop.PpfFilter(fs, fs * rng.uniform(0.5, 2.0), rng.uniform(0.05, 0.5), 0.0)
    band = (fs / 10, 10 * fs)
    below = ppfloop.certify(plant, [shape.with_gain(1 - 1e-6)], 1.0, band)
    above = ppfloop.certify(plant, [shape.with_gain(1 + 1e-6)], 1.0, band)
    assert below.stable and not above.stable
    assert below.dc_loop_gain == pytest.approx(1 - 1e-6, rel=1e-12)
    assert below.negative_imaginary.negative_imaginary
    # gain margin = 1 / g, and the largest stable gain of the filter alone is 1
    half = ppfloop.certify(plant, [shape.with_gain(0.5)], 1.0, band)
    assert half.gain_margin == pytest.approx(2.0, rel=1e-8)
    assert half.gain_fractions[0] == pytest.approx(0.5, rel=1e-8)


def test_negative_plant_gain_flips_the_sign_and_keeps_the_bound():
    plant = single_mode_plant(20.0, 0.01, static_gain=-3.0)
    result = d.design(plant, [20.0], gains=[0.2])  # loop gain at DC 3 * 0.2
    assert result.sign == -1
    assert result.dc_loop_gain == pytest.approx(0.6, rel=1e-12)
    assert result.gain_margin == pytest.approx(1 / 0.6, rel=1e-8)


# ---- coalescence and the design order -------------------------------------------------------


def test_rule_gain_is_where_the_two_branches_are_closest_by_brute_force():
    plant = single_mode_plant(10.0, 0.01)
    result = d.design(plant, [10.0])  # ratio 1.45, zeta_f 0.15
    step = result.steps[0]
    f = result.filters[0]
    # brute force: every gain of a fine grid, eigenvalues directly, no branch following; with one
    # mode and one filter the upper half plane holds exactly the two branches while both oscillate
    w, ws = f.omega, 2 * np.pi * 10.0
    gains = np.linspace(1e-4, 0.999, 20001)
    best, best_gain = np.inf, None
    for g in gains:
        poly = np.polymul([1, 2 * 0.01 * ws, ws**2], [1, 2 * f.zeta * w, w**2])
        poly[-1] -= g * ws**2 * w**2
        upper = np.roots(poly)
        upper = upper[upper.imag > 0]
        if upper.size == 2 and abs(upper[0] - upper[1]) < best:
            best, best_gain = abs(upper[0] - upper[1]), g
    assert step.coalescence_gain == pytest.approx(best_gain, abs=2 * (gains[1] - gains[0]))
    assert f.gain == pytest.approx(step.coalescence_gain)
    distance = abs(step.chosen_poles[step.structure_branch] - step.chosen_poles[step.filter_branch])
    assert distance == pytest.approx(best, rel=1e-3, abs=1e-6 * w)


def test_past_takes_the_gain_a_fraction_beyond_coalescence():
    plant = single_mode_plant(10.0, 0.01)
    base = d.design(plant, [10.0])
    past = d.design(plant, [10.0], past=0.1)
    assert past.filters[0].gain == pytest.approx(1.1 * base.steps[0].coalescence_gain, rel=1e-12)


def test_locus_branches_start_at_the_open_loop_poles_and_end_at_the_design(one_filter, beam):
    step = one_filter.steps[0]
    assert step.locus.gains[0] == 0
    np.testing.assert_allclose(
        np.sort_complex(step.locus.poles[0][: beam.n_states]),
        np.sort_complex(beam.poles()),
        rtol=1e-9,
    )
    assert step.kinds[step.structure_branch] == "structure"
    assert step.kinds[step.filter_branch] == "filter"
    assert step.open_loop_freq_hz[step.structure_branch] == pytest.approx(33.2, abs=0.1)
    closed = np.linalg.eigvals(
        ppfloop.continuous_loop(beam, one_filter.filters, one_filter.sign).matrix(
            ppfloop.filter_gains(one_filter.filters)
        )
    )
    np.testing.assert_allclose(
        np.sort_complex(step.chosen_poles), np.sort_complex(closed), rtol=1e-8
    )
    assert np.all(np.diff(step.locus.gains) > 0)


def test_top_down_order_protects_the_highest_target(beam):
    # the thesis's three-mode ratios and damping (Table 6.2), rule design in both orders
    kwargs = dict(ratio=[1.45, 1.28, 1.30], zeta_f=[0.20, 0.20, 0.18], allow_unstable=True)
    top = d.design(beam, THREE, **kwargs)
    bottom = d.design(beam, THREE, order="bottom-up", **kwargs)
    assert [f.target_hz for f in top.filters] == sorted([f.target_hz for f in top.filters])[::-1]
    assert fold(bottom, 133.0) < fold(top, 133.0)
    # designed last, on a loop whose DC budget the lower filters already spent, the highest
    # filter's branches approach until the loop loses stability: no margin is left
    assert bottom.gain_margin < 1.05 and top.gain_margin > 1.2


# ---- the thesis beam --------------------------------------------------------------------------


def test_one_filter_on_the_33_hz_mode_multiplies_its_damping_eightfold(one_filter):
    assert fold(one_filter, 33.0) >= 8
    assert one_filter.stable and one_filter.gain_margin >= 1.5
    assert one_filter.dc_loop_gain < 1
    assert one_filter.certificate.negative_imaginary.negative_imaginary
    assert one_filter.filters[0].freq_hz == pytest.approx(1.45 * 33.2, rel=1e-3)


def test_without_ratio_the_rule_takes_the_first_step_that_reaches_the_margin(beam, three_filters):
    used = three_filters.ratios[0]
    assert three_filters.ratios == (used,) * 3 and used < d.DEFAULT_RATIO
    for f in three_filters.filters:
        assert f.freq_hz == pytest.approx(used * f.target_hz, rel=1e-12)
    # every larger step, designed explicitly, is short of the margin; the step used reaches it
    for r in d.DEFAULT_RATIO_STEPS[: d.DEFAULT_RATIO_STEPS.index(used)]:
        assert d.design(beam, THREE, ratio=r, allow_unstable=True).gain_margin < 1.5, r
    same = d.design(beam, THREE, ratio=used)
    assert ppfloop.filter_gains(same.filters) == pytest.approx(
        ppfloop.filter_gains(three_filters.filters)
    )
    assert three_filters.gain_margin >= 1.5
    assert three_filters.notes[0].startswith(f"ratio {used:g}, not the default 1.45")


def test_default_ratio_is_the_thesis_s_when_it_has_the_margin(one_filter):
    assert one_filter.ratios == (1.45,) and one_filter.notes == ()


def test_three_filters_each_triple_their_modes_damping(three_filters):
    for target in THREE:
        assert fold(three_filters, target) >= 3
    assert three_filters.stable and three_filters.gain_margin >= 1.5
    assert three_filters.dc_loop_gain < 1
    # negative-imaginary plant: the gain margin is exactly 1 / dc_loop_gain (Lanzon & Petersen)
    assert three_filters.gain_margin == pytest.approx(1 / three_filters.dc_loop_gain, rel=1e-6)


@pytest.fixture(scope="module")
def identified_beam(model):
    """The thesis beam as the pipeline sees it: measured (200 s record) and identified."""
    from ppftool.identify import identify_modes
    from ppftool.measure import MeasureSettings, measure_frf

    frf = measure_frf(
        model.A, model.B, model.C, model.D, MeasureSettings(duration=200, nperseg=65536)
    )
    ident = identify_modes(frf.freq_hz, frf.H, frf.coherence)
    return ppfloop.plant_from_state_space(ident.A, ident.B, ident.C, ident.D)


def test_designs_on_the_identified_beam_damp_the_true_modes(identified_beam, beam):
    one = d.design(identified_beam, [33.0])
    three = d.design(identified_beam, THREE)
    assert fold(one, 33.0) >= 8
    assert all(fold(three, t) >= 3 for t in THREE)
    for result in (one, three):
        assert result.stable and result.gain_margin >= 1.5 and result.dc_loop_gain < 1
        # the same filters on the truth plant: stable, and the targeted modes still damped
        truth = ppfloop.certify(beam, result.filters, result.sign, (0.8, 1250.0))
        assert truth.stable and truth.gain_margin >= 1.5
    truth_three = ppfloop.certify(beam, three.filters, three.sign, (0.8, 1250.0))
    for t in THREE:
        pole = min(
            (p for p in truth_three.poles if p.kind == "structure"),
            key=lambda p: abs(p.open_loop_freq_hz - t),
        )
        assert pole.zeta / pole.open_loop_zeta >= 3


def test_sign_follows_the_model_dc_gain(beam, model, one_filter):
    assert one_filter.sign == np.sign(model.dc_gain()[0]) == -1


def test_gain_fraction_is_gain_over_the_largest_stable_gain_alone(three_filters, beam):
    for f, fraction in zip(three_filters.filters, three_filters.certificate.gain_fractions):
        alone = ppfloop.continuous_loop(beam, [f], three_filters.sign)
        limit = f.gain / fraction
        assert np.max(np.linalg.eigvals(alone.matrix([limit * (1 - 1e-6)])).real) < 0
        assert np.max(np.linalg.eigvals(alone.matrix([limit * (1 + 1e-6)])).real) > 0


def test_gain_margin_scales_every_gain_to_the_stability_boundary(three_filters, beam):
    loop = ppfloop.continuous_loop(beam, three_filters.filters, three_filters.sign)
    g = ppfloop.filter_gains(three_filters.filters)
    m = three_filters.gain_margin
    assert np.max(np.linalg.eigvals(loop.matrix(g * m * (1 - 1e-6))).real) < 0
    assert np.max(np.linalg.eigvals(loop.matrix(g * m * (1 + 1e-6))).real) > 0


def test_pole_table_matches_every_open_loop_mode_and_filter(three_filters, beam):
    rows = three_filters.poles
    structure = [p for p in rows if p.kind == "structure"]
    filters = [p for p in rows if p.kind == "filter"]
    open_hz, _ = pole_frequency_damping(beam.modes())
    assert sorted(p.open_loop_freq_hz for p in structure) == pytest.approx(
        sorted(open_hz), rel=1e-9
    )
    assert sorted(p.open_loop_freq_hz for p in filters) == pytest.approx(
        sorted(f.freq_hz for f in three_filters.filters), rel=1e-9
    )
    # modes far above the filters barely move
    top = max(structure, key=lambda p: p.open_loop_freq_hz)
    assert top.freq_hz == pytest.approx(top.open_loop_freq_hz, rel=1e-3)
    eig = three_filters.certificate.eigenvalues
    assert len(rows) == np.count_nonzero(eig.imag >= 0)
    assert len(three_filters.pole_rows()) == len(rows)
    assert set(three_filters.filter_rows()[0]) == {
        "target_hz",
        "freq_hz",
        "zeta",
        "gain",
        "gain_fraction",
    }


def test_controller_is_the_sum_of_the_filters_in_parallel_2x2_blocks(three_filters):
    c = three_filters.controller
    assert c.A.shape == (6, 6)
    np.testing.assert_array_equal(c.A[:2, 2:], 0)
    f = np.geomspace(1, 1000, 200)
    s = 2j * np.pi * f
    expected = sum(flt.response(s) for flt in three_filters.filters)
    np.testing.assert_allclose(
        frequency_response(c.A, c.B, c.C, c.D, f)[:, 0, 0], expected, rtol=1e-10
    )


def test_explicit_gains_skip_the_search(beam, three_filters):
    gains = [f.gain for f in three_filters.filters][::-1]  # per target, in --target order
    again = d.design(beam, THREE, ratio=three_filters.ratios[0], gains=gains)
    for a, b in zip(again.filters, three_filters.filters):
        assert a.gain == b.gain and a.freq_hz == b.freq_hz
    assert any("gains given" in n for n in again.notes)


def test_non_negative_imaginary_plant_is_reported(model):
    # the DAC smoothing filter adds phase lag: the plant is no longer negative-imaginary
    m = build_model(BeamParameters(smoothing_hz=400.0))
    plant = ppfloop.plant_from_state_space(m.A, m.B, m.C, m.D, disturbance_input=1)
    result = d.design(plant, [33.0], allow_unstable=True)
    ni = result.certificate.negative_imaginary
    assert not ni.negative_imaginary and ni.open_loop_stable and ni.worst_ratio > 0
    assert any("not negative-imaginary" in n for n in result.notes)


# ---- placement --------------------------------------------------------------------------------


def test_single_mode_placement_closed_form_gives_a_double_pole_pair():
    r, zf, g, W = placement.single_mode_placement(0.01, 0.12)
    poly = np.polymul([1, 2 * 0.01, 1], [1, 2 * zf * r, r**2])
    poly[-1] -= g * r**2
    roots = np.roots(poly)
    target = W * (-0.12 + 1j * np.sqrt(1 - 0.12**2))
    assert np.abs(roots - target).min() < 1e-5 and np.sort(np.abs(roots - target))[1] < 1e-5


@pytest.mark.parametrize("target, zeta", [(33.0, 0.1), (133.0, 0.05)])
def test_placement_reaches_the_requested_damping_on_a_separated_mode(beam, target, zeta):
    result = d.design(beam, [target], method="placement", zeta_target=zeta)
    assert result.structural_pole(target).zeta == pytest.approx(zeta, rel=0.1)
    assert result.stable and result.gain_margin >= 1.5


@pytest.mark.parametrize("zeta", [0.05, None])  # None: the default, 0.08
def test_placement_corrects_each_filter_for_the_others(beam, zeta):
    result = d.design(beam, THREE, method="placement", zeta_target=zeta)
    for target in THREE:
        assert result.structural_pole(target).zeta == pytest.approx(zeta or 0.08, rel=0.1)
    assert result.stable and result.gain_margin >= 1.5 and result.ratios == ()


# ---- optimize ---------------------------------------------------------------------------------


def targeted_grid(plant, targets):
    """Each targeted mode's band: between the geometric midpoints to its neighbouring modes."""
    modes, _ = pole_frequency_damping(plant.modes())
    grids = []
    for t in targets:
        k = int(np.argmin(np.abs(modes - t)))
        grids.append(
            np.geomspace(np.sqrt(modes[k - 1] * modes[k]), np.sqrt(modes[k] * modes[k + 1]), 3000)
        )
    return np.concatenate(grids)


def sampled_peak_db(plant, filters, sign, grid, fs=2500.0):
    """Largest |disturbance -> sensor| of the state-space sampled loop on a grid, dB."""
    loop = ppfloop.sampled_loop(plant, filters, sign, fs)
    return 20 * np.log10(np.abs(loop.frequency_response(grid)).max())


@pytest.fixture(scope="module")
def optimized_one(beam, one_filter):
    return [33.0], d.design(beam, [33.0], method="optimize"), one_filter


@pytest.fixture(scope="module")
def optimized_three(beam, three_filters):
    return THREE, d.design(beam, THREE, method="optimize"), three_filters


@pytest.fixture(scope="module")
def optimized_three_nominal(beam, three_filters):
    """The issue's literal objective: the nominal plant only."""
    return THREE, d.design(beam, THREE, method="optimize", frequency_tolerance=0), three_filters


def worst_peak_db(plant, filters, sign, targets, tolerance):
    """The objective recomputed: worst over the nominal and frequency-scaled plants' bands."""
    scales = [1.0] if tolerance == 0 else [1.0, 1 - tolerance, 1 + tolerance]
    return max(
        sampled_peak_db(
            plant.frequency_scaled(k),
            filters,
            sign,
            targeted_grid(plant.frequency_scaled(k), [k * t for t in targets]),
        )
        for k in scales
    )


@pytest.mark.parametrize("case", ["optimized_one", "optimized_three", "optimized_three_nominal"])
def test_optimize_beats_the_rule_by_3_db_within_its_constraints(beam, case, request):
    targets, result, rule = request.getfixturevalue(case)
    report = result.objective
    tolerance = report.frequency_tolerance
    assert tolerance == (0.0 if case.endswith("nominal") else d.DEFAULT_FREQUENCY_TOLERANCE)
    # both objectives, recomputed independently on the state-space sampled loop
    assert report.improved
    assert report.rule_objective_db == pytest.approx(
        worst_peak_db(beam, rule.filters, rule.sign, targets, tolerance), abs=0.02
    )
    assert report.objective_db == pytest.approx(
        worst_peak_db(beam, result.filters, result.sign, targets, tolerance), abs=0.02
    )
    assert report.objective_db <= report.rule_objective_db - 3.0
    # the constraints: gain margin 2 (continuous and sampled), no untargeted peak up > 1 dB
    assert result.gain_margin >= 2.0 * (1 - 1e-9)
    assert ppfloop.sampled_loop(beam, result.filters, result.sign, 2500.0).gain_margin() >= 2.0 * (
        1 - 1e-9
    )
    assert report.max_untargeted_excess_db <= 1.0
    for hz, open_db, rule_db, db in zip(
        report.untargeted_hz,
        report.open_loop_untargeted_peaks_db,
        report.rule_untargeted_peaks_db,
        report.untargeted_peaks_db,
    ):
        assert db <= max(open_db, rule_db) + 1.0 + 1e-6, hz
    assert result.stable and result.dc_loop_gain <= 0.5 * (1 + 1e-6)


def test_identified_plant_disturbance_is_its_modal_part(identified_beam):
    p = identified_beam
    grid = np.array([5.0, 33.2, 100.0, 700.0])
    both = frequency_response(
        p.A, np.hstack([p.B, p.B_disturbance]), p.C, np.hstack([p.D, p.D_disturbance]), grid
    )[:, 0, :]
    assert not p.separate_disturbance and p.D[0, 0] != 0
    np.testing.assert_allclose(both[:, 0] - both[:, 1], p.D[0, 0], rtol=1e-9)


def test_design_figure_says_which_disturbance_it_draws(beam, identified_beam, one_filter):
    model_fig = d.design_figure_data(beam, d.design_record(one_filter, "model"), points=50)
    assert model_fig.disturbance == "disturbance"
    ident = d.design(identified_beam, [33.0])
    fig = d.design_figure_data(identified_beam, d.design_record(ident, "identified"), points=50)
    assert "modal part" in fig.disturbance
    expected = identified_beam.response(fig.freq_hz) - identified_beam.D[0, 0]
    np.testing.assert_allclose(fig.open_loop, expected, rtol=1e-9)


def test_optimize_on_the_identified_beam_beats_the_rule_at_every_true_resonance(
    identified_beam, beam
):
    # the chapter 6 sine test: reduction at each open-loop resonance of the *truth* plant, through
    # the disturbance patch, by the sampled loop at 2500 Hz (|y_closed / y_open| at that
    # frequency); the truth beam also 3 % softer and stiffer (Young's modulus), as a drifting
    # structure would be
    def reduction_db(result, shift):
        m = build_model(BeamParameters(youngs=70e9 * (1 + shift) ** 2))
        truth = ppfloop.plant_from_state_space(m.A, m.B, m.C, m.D, disturbance_input=1)
        modes, _ = pole_frequency_damping(truth.modes())
        freq = np.array([modes[np.argmin(np.abs(modes - t * (1 + shift)))] for t in THREE])
        closed = ppfloop.sampled_loop(truth, result.filters, result.sign, 2500.0)
        opened = ppfloop.sampled_loop(
            truth, [f.with_gain(0) for f in result.filters], result.sign, 2500.0
        )
        return -20 * np.log10(
            np.abs(closed.frequency_response(freq) / opened.frequency_response(freq))
        )

    rule = d.design(identified_beam, THREE)
    best = d.design(identified_beam, THREE, method="optimize")  # frequency tolerance 3 %
    nominal_only = d.design(identified_beam, THREE, method="optimize", frequency_tolerance=0)
    assert best.objective.improved
    assert best.objective.objective_db <= best.objective.rule_objective_db - 3
    assert best.gain_margin >= 2 * (1 - 1e-9)
    gain = {r: [] for r in ("best", "nominal_only")}
    for shift in (-0.03, 0.0, 0.03):
        rule_db = reduction_db(rule, shift)
        for name, result in (("best", best), ("nominal_only", nominal_only)):
            gain[name].append(reduction_db(result, shift) - rule_db)
    assert np.all(gain["best"][1] >= 0.5), gain  # nominal truth: better at every target
    assert np.min(gain["best"]) >= -0.5, gain  # 3 % off: never more than 0.5 dB behind
    assert np.min(gain["nominal_only"]) <= -1.0, gain  # why the tolerance: without it, > 1 dB


def test_optimize_checks_every_untargeted_mode_below_nyquist(beam, optimized_one):
    report = optimized_one[1].objective
    modes, _ = pole_frequency_damping(beam.modes())
    expected = [f for f in modes if f < 1250.0 and abs(f - 33.2) > 1]
    assert report.untargeted_hz == pytest.approx(expected)
    # below every filter PPF lifts the sensor by about 1 / (1 - dc_loop_gain): mode 1 rises under
    # the rule as well, and the optimiser may not add more than 1 dB to that
    assert report.rule_untargeted_peaks_db[0] - report.open_loop_untargeted_peaks_db[0] > 3


# ---- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, option, text",
    [
        (dict(targets_hz=[50.0]), "--target", "33.2"),
        (dict(targets_hz=[1300.0]), "--target", "Nyquist"),
        (dict(targets_hz=[33.0], ratio=0.0), "--ratio", "positive"),
        (dict(targets_hz=[33.0], zeta_f=-0.1), "--zeta-f", "positive"),
        (dict(targets_hz=[33.0], gains=[0.0]), "--gain", "positive"),
        (dict(targets_hz=[33.0, 75.0], gains=[1.0]), "--gain", "one gain per --target"),
        (dict(targets_hz=THREE, ratio=[1.3, 1.4]), "--ratio", "one per --target"),
        (dict(targets_hz=THREE, zeta_f=[0.1, 0.2]), "--zeta-f", "one per --target"),
        (dict(targets_hz=[33.0], method="placement", zeta_target=1.5), "--zeta-target", "(0, 1)"),
        (dict(targets_hz=[33.0], method="magic"), "--method", "rule"),
        (dict(targets_hz=[33.0], fs=-1.0), "--fs", "positive"),
        (dict(targets_hz=[33.0, 33.5]), "--target", "two targets"),
        (dict(targets_hz=[33.0], method="optimize", gains=[1.0]), "--gain", "--method optimize"),
    ],
)
def test_bad_input_is_a_parameter_error_naming_the_option(beam, kwargs, option, text):
    targets = kwargs.pop("targets_hz")
    with pytest.raises(ParameterError) as info:
        d.design(beam, targets, **kwargs)
    assert info.value.option == option
    assert text in str(info.value)
    assert "\n" not in str(info.value)


def test_target_error_lists_the_identified_poles(beam):
    with pytest.raises(ParameterError, match=r"8\.3, 33\.2, 74\.7, 132\.8"):
        d.design(beam, [55.0])


def test_low_margin_design_is_refused_unless_allowed(beam):
    with pytest.raises(UnstableError, match="gain margin .* below --min-gain-margin 1.5.*--ratio"):
        d.design(beam, THREE, ratio=1.45)  # the thesis's single-mode tuning on all three: ~1.2
    with pytest.raises(UnstableError, match="no ratio from 1.45 down to 1.1 reaches the margin"):
        d.design(beam, [33.0], min_gain_margin=50)
    # allowed, the search returns the step with the largest margin
    best = d.design(beam, [33.0], min_gain_margin=50, allow_unstable=True)
    margins = {
        r: d.design(beam, [33.0], ratio=r, allow_unstable=True).gain_margin
        for r in d.DEFAULT_RATIO_STEPS
    }
    assert best.ratios == (max(margins, key=margins.get),)
    assert best.gain_margin == pytest.approx(max(margins.values()))
    assert "none of which reaches 50" in best.notes[0]
    with pytest.raises(UnstableError, match="--zeta-target"):
        d.design(beam, THREE, method="placement", zeta_target=0.1)  # margin 1.46
    unstable_gain = 1.2 / abs(beam.dc_gain())
    with pytest.raises(UnstableError, match="unstable"):
        d.design(beam, [33.0], gains=[unstable_gain])
    result = d.design(beam, [33.0], gains=[unstable_gain], allow_unstable=True)
    assert not result.stable and result.gain_margin < 1


def test_plant_without_static_gain_is_a_data_error():
    A = [[0.0, 1.0], [-100.0, -1.0]]
    plant = ppfloop.plant_from_state_space(
        A, [[0.0], [100.0]], [[0.0, 1.0]], [[0.0]]
    )  # velocity out
    with pytest.raises(DataError, match="DC gain"):
        d.design(plant, [1.59])
    A = np.zeros((3, 3))  # a rigid-body pole at s = 0 beside the mode
    A[:2, :2] = [[0.0, 1.0], [-100.0, -1.0]]
    plant = ppfloop.plant_from_state_space(A, [[0.0], [100.0], [1.0]], [[1.0, 0.0, 1.0]], [[0.0]])
    with pytest.raises(DataError, match="DC gain"):
        d.design(plant, [1.59])


def test_root_locus_follows_branches_through_a_crossing():
    # two undamped oscillators whose frequencies cross as the gain grows: branches keep identity
    A0 = np.zeros((4, 4))
    A0[0, 1] = A0[2, 3] = 1.0
    A0[1, 0], A0[3, 2] = -1.0, -4.0
    E = np.zeros((4, 4))
    E[1, 0], E[3, 2] = -4.0, 2.0  # first stiffens 1 -> 5, second softens 4 -> 2
    locus = root_locus(A0, E, np.linspace(0, 1, 11))
    first = np.argmin(np.abs(locus.poles[0] - 1j))
    assert locus.poles[-1][first] == pytest.approx(1j * np.sqrt(5), rel=1e-9)
