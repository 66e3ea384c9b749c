"""The optimiser (ppftool.design_optimize): its loop-algebra objective against the state-space
sampled loop, and its designs against the rule, each objective recomputed independently on the
state-space sampled loop; the identified beam's design checked on the truth plant, drifted too;
the band objective's amplification against a fine-grid |S| of the sampled filter bank."""

import numpy as np
import pytest
from helpers import THREE_TARGETS_HZ as THREE

from ppftool import design as d
from ppftool import design_optimize
from ppftool.errors import ParameterError
from ppftool.model import BeamParameters, build_model
from ppftool.numerics.discrete_loop import closed_loop_response, plant_response, sampled_loop
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.sampling import filter_bank, frequency_response, zoh
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.units import db

#: The module's designs are module fixtures, several used by more than one test: one pytest
#: worker runs them all (`--dist loadgroup`), so that each is computed once.
pytestmark = pytest.mark.xdist_group("design_optimize")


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
    loop = sampled_loop(plant, filters, sign, fs)
    return float(db(loop.frequency_response(grid)).max())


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


@pytest.fixture(scope="module")
def optimized_one(beam, one_filter):
    return [33.0], d.design_filters(beam, [33.0], method="optimize"), one_filter


@pytest.fixture(scope="module")
def optimized_three(beam, three_filters):
    return THREE, d.design_filters(beam, THREE, method="optimize"), three_filters


@pytest.fixture(scope="module")
def optimized_three_nominal(beam, three_filters):
    """The issue's literal objective: the nominal plant only."""
    result = d.design_filters(beam, THREE, method="optimize", frequency_tolerance=0)
    return THREE, result, three_filters


@pytest.mark.parametrize("prewarp", [False, True])
def test_objective_is_the_state_space_sampled_loop_by_loop_algebra(beam, three_filters, prewarp):
    poles = d.select_targets(beam, THREE, 2500.0)
    obj = design_optimize.SampledObjective(beam, three_filters.sign, poles, 2500.0, prewarp)
    filters = list(three_filters.filters)
    fast = obj.response(filters)
    slow = sampled_loop(
        beam, filters, three_filters.sign, 2500.0, prewarp, plant_d=obj.plant_d
    ).frequency_response(obj.grid)
    np.testing.assert_allclose(fast, slow, rtol=1e-8)
    # the open loop is the sampled plant's disturbance path
    opened = [f.with_gain(0.0) for f in filters]
    np.testing.assert_allclose(obj.response(None), obj.response(opened), rtol=1e-12)
    # each targeted band holds its mode, each untargeted window its own
    freq, _ = pole_frequency_damping(poles)
    for f, sl in zip(freq, obj.target_slices):
        assert obj.grid[sl][0] < f < obj.grid[sl][-1]
    for f, sl in zip(obj.window_hz, obj.window_slices):
        assert obj.grid[sl][0] < f < obj.grid[sl][-1]


@pytest.mark.parametrize("case", ["optimized_one", "optimized_three", "optimized_three_nominal"])
def test_optimize_beats_the_rule_by_3_db_within_its_constraints(beam, case, request):
    targets, result, rule = request.getfixturevalue(case)
    report = result.objective
    tolerance = report.frequency_tolerance
    expected = 0.0 if case.endswith("nominal") else design_optimize.DEFAULT_FREQUENCY_TOLERANCE
    assert tolerance == expected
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
    assert result.gain_margin >= design_optimize.OPTIMIZE_GAIN_MARGIN * (1 - 1e-9)
    assert sampled_loop(beam, result.filters, result.sign, 2500.0).gain_margin() >= 2.0 * (1 - 1e-9)
    assert report.max_untargeted_excess_db <= design_optimize.OPTIMIZE_MAX_RISE_DB
    for hz, open_db, rule_db, peak in zip(
        report.untargeted_hz,
        report.open_loop_untargeted_peaks_db,
        report.rule_untargeted_peaks_db,
        report.untargeted_peaks_db,
    ):
        assert peak <= max(open_db, rule_db) + 1.0 + 1e-6, hz
    assert result.stable and result.dc_loop_gain <= 0.5 * (1 + 1e-6)
    # the design's steps draw the loci of the optimised filters
    assert [s.filter for s in result.steps] == list(result.filters)


def test_optimize_checks_every_untargeted_mode_below_nyquist(beam, optimized_one):
    report = optimized_one[1].objective
    modes, _ = pole_frequency_damping(beam.modes())
    expected = [f for f in modes if f < 1250.0 and abs(f - 33.2) > 1]
    assert report.untargeted_hz == pytest.approx(expected)
    # below every filter PPF lifts the sensor by about 1 / (1 - dc_loop_gain): mode 1 rises under
    # the rule as well, and the optimiser may not add more than 1 dB to that
    assert report.rule_untargeted_peaks_db[0] - report.open_loop_untargeted_peaks_db[0] > 3


def test_optimize_record_holds_the_report(optimized_one):
    record = d.design_record(optimized_one[1], "model")["objective"]
    report = optimized_one[1].objective
    assert record["objective_db"] == report.objective_db and record["improved"] is True
    np.testing.assert_array_equal(record["target_peaks_db"], report.target_peaks_db)


def test_optimize_on_the_identified_beam_beats_the_rule_at_every_true_resonance(
    identified_beam, beam
):
    # the chapter 6 sine test: reduction at each open-loop resonance of the *truth* plant, through
    # the disturbance patch, by the sampled loop at 2500 Hz (|y_closed / y_open| at that
    # frequency); the truth beam also 3 % softer and stiffer (Young's modulus), as a drifting
    # structure would be
    def reduction_db(result, shift):
        m = build_model(BeamParameters(youngs=70e9 * (1 + shift) ** 2))
        truth = plant_from_state_space(m.system)
        modes, _ = pole_frequency_damping(truth.modes())
        freq = np.array([modes[np.argmin(np.abs(modes - t * (1 + shift)))] for t in THREE])
        closed = sampled_loop(truth, result.filters, result.sign, 2500.0)
        opened = sampled_loop(truth, [f.with_gain(0) for f in result.filters], result.sign, 2500.0)
        return -db(closed.frequency_response(freq) / opened.frequency_response(freq))

    rule = d.design_filters(identified_beam, THREE)
    best = d.design_filters(identified_beam, THREE, method="optimize")  # frequency tolerance 3 %
    nominal_only = d.design_filters(
        identified_beam, THREE, method="optimize", frequency_tolerance=0
    )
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


# --------------------------------------------------------------------------------------------
# the whole band (issue 13): the amplification of the sensor reading held to the rule's


def reading_change(raw, filters, sign, dc, freq_hz, fs=2500.0):
    """The loop's change of the sensor reading of the *uncompensated* plant under the
    compensating controller ``u = sign K (y - dc u_held)``: the controller seen from the reading
    is ``K / (1 + sign dc K z^-1)`` (its responses: the ZOH plant's causal ones, the Tustin filter
    bank's state space; not the optimiser's loop algebra on the compensated plant)."""
    Pu, _ = plant_response(zoh(raw, fs), freq_hz, control_input=0, disturbance_input=1)
    _, bank = filter_bank(filters, fs, "tustin", False)
    K = frequency_response(bank, freq_hz)[:, 0, 0]
    K = K / (1 + sign * dc * K * np.exp(-2j * np.pi * np.asarray(freq_hz) / fs))
    return closed_loop_response(Pu, 1.0, K, sign)


def amplification_db(raw, filters, sign, dc=0.0, fs=2500.0):
    """Largest change of the reading, dB, over a hundredth of the lowest mode .. min(fs/2, 1.2 x
    the highest mode) on a fine grid."""
    modes, _ = pole_frequency_damping(raw.modes())
    grid = np.geomspace(modes.min() / 100, min(fs / 2, 1.2 * modes.max()), 30_000)
    return float(db(reading_change(raw, filters, sign, dc, grid, fs)).max())


@pytest.fixture(scope="module")
def six_mode():
    """A six-mode beam, its control feedthrough compensated exactly (Dc = D), the rule on 33 Hz,
    and the optimiser run from it."""
    raw = plant_from_state_space(build_model(BeamParameters(modes=6)).system)
    dc = float(raw.D[0, 0])
    plant = raw.compensated(dc)
    rule = d.design_filters(plant, [33.0])
    poles = d.select_targets(plant, [33.0], 2500.0)

    def run(objective, tolerance=design_optimize.DEFAULT_FREQUENCY_TOLERANCE, compensation=dc):
        return design_optimize.optimized_design(
            plant, rule.sign, list(rule.filters), list(rule.steps), poles, 2500.0, False,
            tolerance, objective, compensation,
        )  # fmt: skip

    return raw, dc, plant, rule, run


@pytest.mark.parametrize("prewarp", [False, True])
def test_objective_with_compensation_is_the_reading_of_the_uncompensated_loop(six_mode, prewarp):
    raw, dc, plant, rule, _ = six_mode
    poles = d.select_targets(plant, [33.0], 2500.0)
    obj = design_optimize.SampledObjective(plant, rule.sign, poles, 2500.0, prewarp, dc)
    filters = list(rule.filters)
    Pu, Pw = plant_response(zoh(raw, 2500.0), obj.grid, control_input=0, disturbance_input=1)
    _, bank = filter_bank(filters, 2500.0, "tustin", prewarp)
    K = frequency_response(bank, obj.grid)[:, 0, 0]
    lag = np.exp(-2j * np.pi * obj.grid / 2500.0)
    expected = closed_loop_response(Pu, Pw, K / (1 + rule.sign * dc * K * lag), rule.sign)
    np.testing.assert_allclose(obj.response(filters), expected, rtol=1e-8)
    # without the compensation's factor the reading would differ by several dB: the test can fail
    plain = design_optimize.SampledObjective(plant, rule.sign, poles, 2500.0, prewarp)
    assert np.max(np.abs(db(plain.response(filters) / expected))) > 3


def test_band_objective_never_amplifies_the_reading_more_than_the_rule(six_mode):
    raw, dc, _, rule, run = six_mode
    rule_db = amplification_db(raw, rule.filters, rule.sign, dc)
    targeted, _, targeted_report, _ = run("targeted")
    band, _, report, _ = run("band")
    targeted_db = amplification_db(raw, targeted, rule.sign, dc)
    band_db = amplification_db(raw, band, rule.sign, dc)
    # the targeted objective buys its peak with a larger rise below the filter: what "band" is for
    assert targeted_db > rule_db + 1.0
    assert targeted_report.max_amplification_db == pytest.approx(targeted_db, abs=0.02)
    assert band_db <= rule_db + 0.01
    assert report.objective_kind == "band" and targeted_report.objective_kind == "targeted"
    assert report.max_amplification_db == pytest.approx(band_db, abs=0.02)
    assert report.rule_max_amplification_db == pytest.approx(rule_db, abs=0.02)
    assert report.max_amplification_db <= report.rule_max_amplification_db
    # and still beats the rule's worst targeted peak by 3 dB, with gain margin 2
    assert report.improved and report.objective_db <= report.rule_objective_db - 3.0
    assert min(report.gain_margin, report.sampled_gain_margin) >= 2.0 * (1 - 1e-9)
    # the reported frequency is where the reading changes that much
    f = np.array([report.max_amplification_hz])
    at = float(db(reading_change(raw, band, rule.sign, dc, f))[0])
    assert at == pytest.approx(report.max_amplification_db, abs=1e-6)
    modes, _ = pole_frequency_damping(raw.modes())
    assert report.band_hz == pytest.approx((modes.min() / 100, min(1250.0, 1.2 * modes.max())))


@pytest.mark.parametrize(
    "tolerance, rule_db, objective_db, filter_",
    [
        (0.0, -26.13097886833579, -36.13998125867625, (37.73804538691456, 0.22571978936378487)),
        (0.03, -25.457632467789985, -35.6985510821209, (38.202873643344404, 0.23788745799806982)),
    ],
)
def test_targeted_objective_is_the_optimiser_before_the_band(
    six_mode, tolerance, rule_db, objective_db, filter_
):
    # the numbers the optimiser gave before the band objective and the reading's factor existed
    # (the same rule start, on the compensated plant's y_c)
    filters, _, report, _ = six_mode[4]("targeted", tolerance, compensation=0.0)
    assert report.rule_objective_db == pytest.approx(rule_db, abs=1e-6)
    assert report.objective_db == pytest.approx(objective_db, abs=1e-5)
    assert (filters[0].freq_hz, filters[0].zeta) == pytest.approx(filter_, rel=1e-5)
    assert filters[0].gain == pytest.approx(25.921578, rel=1e-5)


def test_objective_must_be_targeted_or_band(six_mode):
    with pytest.raises(ParameterError) as err:
        six_mode[4]("peaks")
    assert err.value.parameter == "objective"


def test_optimize_on_the_compensated_identified_beam_beats_the_rule_on_the_whole_band(
    identified_beam,
):
    # issue 13's done-when: with compensation (the identified D), 3 dB better than the rule on
    # the worst targeted peak of the sensor reading, without a larger max amplification
    dc = float(identified_beam.D[0, 0])
    plant = identified_beam.compensated(dc)
    rule = d.design_filters(plant, THREE)
    poles = d.select_targets(plant, THREE, 2500.0)[::-1]  # design order: top-down
    filters, _, report, _ = design_optimize.optimized_design(
        plant, rule.sign, list(rule.filters), list(rule.steps), poles, 2500.0, False, 0.03,
        compensation=dc,
    )  # fmt: skip
    assert report.objective_kind == "band" and report.improved
    assert report.objective_db <= report.rule_objective_db - 3.0
    rule_db = amplification_db(identified_beam, rule.filters, rule.sign, dc)
    assert report.rule_max_amplification_db == pytest.approx(rule_db, abs=0.02)
    assert amplification_db(identified_beam, filters, rule.sign, dc) <= rule_db + 0.01
