"""The design stage (ppftool.design): the thesis beam's one- and three-filter designs, the sign,
the inputs it accepts, the notes, the refusals and bad input, the record and the figure's data.

The rule itself is tested in test_design_rule.py, placement in test_design_placement.py, the
optimiser in test_design_optimize.py, the certificates in test_continuous_loop.py."""

import control
import numpy as np
import pytest
from helpers import THREE_TARGETS_HZ as THREE

from ppftool import design as d
from ppftool.design_figure import design_figure_data
from ppftool.errors import DataError, ParameterError, UnstableError
from ppftool.model import BeamParameters, build_model
from ppftool.numerics.continuous_loop import certify, filter_gains
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.system import System


def single_mode_plant(freq_hz=10.0, zeta=0.01, static_gain=1.0):
    """Chapter 3's normalised mode: static_gain * w^2 / (s^2 + 2 zeta w s + w^2)."""
    w = 2 * np.pi * freq_hz
    return plant_from_state_space(
        ([[0.0, 1.0], [-(w**2), -2 * zeta * w]], [[0.0], [w**2]], [[static_gain, 0.0]], [[0.0]])
    )


def fold(result, target_hz):
    pole = result.structural_pole(target_hz)
    return pole.zeta / pole.open_loop_zeta


# ---- the thesis beam --------------------------------------------------------------------------


def test_one_filter_on_the_33_hz_mode_multiplies_its_damping_eightfold(one_filter):
    assert fold(one_filter, 33.0) >= 8
    assert one_filter.stable and one_filter.gain_margin >= 1.5
    assert one_filter.dc_loop_gain < 1
    assert one_filter.certificate.negative_imaginary.negative_imaginary
    assert one_filter.filters[0].freq_hz == pytest.approx(1.45 * 33.2, rel=1e-3)


def test_default_ratio_is_the_thesis_s_when_it_has_the_margin(one_filter):
    assert one_filter.ratios == (1.45,) and one_filter.notes == ()


def test_three_filters_each_triple_their_modes_damping(three_filters):
    for target in THREE:
        assert fold(three_filters, target) >= 3
    assert three_filters.stable and three_filters.gain_margin >= 1.5
    assert three_filters.dc_loop_gain < 1
    # negative-imaginary plant: the gain margin is exactly 1 / dc_loop_gain (Lanzon & Petersen)
    assert three_filters.gain_margin == pytest.approx(1 / three_filters.dc_loop_gain, rel=1e-6)
    # designed top-down: the highest target first
    assert [f.target_hz for f in three_filters.filters] == sorted(
        [f.target_hz for f in three_filters.filters], reverse=True
    )


def test_designs_on_the_identified_beam_damp_the_true_modes(identified_beam, beam):
    one = d.design_filters(identified_beam, [33.0])
    three = d.design_filters(identified_beam, THREE)
    assert fold(one, 33.0) >= 8
    assert all(fold(three, t) >= 3 for t in THREE)
    for result in (one, three):
        assert result.stable and result.gain_margin >= 1.5 and result.dc_loop_gain < 1
        # the same filters on the truth plant, compensated by the identified D as the controller
        # will be (the true D differs): stable, and the targeted modes still damped
        plant_d = identified_beam.D[0, 0] if result.compensation == "plant" else 0.0
        assert result.feedthrough_compensation == plant_d
        truth = certify(
            beam.compensated(result.feedthrough_compensation),
            result.filters,
            result.sign,
            (0.8, 1250.0),
        )
        assert truth.stable and truth.gain_margin >= 1.5
    truth_three = certify(
        beam.compensated(three.feedthrough_compensation), three.filters, three.sign, (0.8, 1250.0)
    )
    for t in THREE:
        pole = min(
            (p for p in truth_three.poles if p.kind == "structure"),
            key=lambda p: abs(p.open_loop_freq_hz - t),
        )
        assert pole.zeta / pole.open_loop_zeta >= 3


def test_sign_follows_the_model_dc_gain(model, one_filter):
    assert one_filter.sign == np.sign(model.dc_gain()[0]) == -1


def test_negative_plant_gain_flips_the_sign_and_keeps_the_bound():
    plant = single_mode_plant(20.0, 0.01, static_gain=-3.0)
    result = d.design_filters(plant, [20.0], gains=[0.2])  # loop gain at DC 3 * 0.2
    assert result.sign == -1
    assert result.dc_loop_gain == pytest.approx(0.6, rel=1e-12)
    assert result.gain_margin == pytest.approx(1 / 0.6, rel=1e-8)


def test_explicit_gains_skip_the_search(beam, three_filters):
    gains = [f.gain for f in three_filters.filters][::-1]  # per target, in target order
    again = d.design_filters(beam, THREE, ratio=three_filters.ratios[0], gains=gains)
    for a, b in zip(again.filters, three_filters.filters):
        assert a.gain == b.gain and a.freq_hz == b.freq_hz
    assert any("gains given" in n for n in again.notes)


def test_non_negative_imaginary_plant_is_reported():
    # the DAC smoothing filter adds phase lag: the plant is no longer negative-imaginary
    m = build_model(BeamParameters(smoothing_hz=400.0))
    result = d.design_filters(m.system, [33.0], allow_unstable=True)
    ni = result.certificate.negative_imaginary
    assert not ni.negative_imaginary and ni.open_loop_stable and ni.worst_ratio > 0
    assert any("not negative-imaginary" in n for n in result.notes)


# ---- what the stage accepts as a plant ---------------------------------------------------------


def test_system_control_statespace_and_matrices_give_the_same_design():
    w = 2 * np.pi * np.array([10.0, 27.0])
    A = np.zeros((4, 4))
    for k in range(2):
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[0.0, 1.0], [-(w[k] ** 2), -0.02 * w[k]]]
    B = np.array([[0.0], [w[0] ** 2], [0.0], [0.5 * w[1] ** 2]])
    C = np.array([[1.0, 0.0, 1.0, 0.0]])
    D = np.array([[0.05]])
    # ratio 1.1: on these two isolated modes the branches only part at the default 1.45 (no
    # coalescence: the rule's gain is ~0 and the harm check refuses it)
    designs = [
        d.design_filters(plant, [27.0, 10.0], fs=500.0, ratio=1.1, feedthrough_compensation="plant")
        for plant in ((A, B, C, D), System(A, B, C, D), control.ss(A, B, C, D))
    ]
    assert designs[0].feedthrough_compensation == 0.05
    assert not designs[0].spillover.harmed_targets()
    for other in designs[1:]:
        assert other.filters == designs[0].filters
        np.testing.assert_array_equal(
            other.certificate.eigenvalues, designs[0].certificate.eigenvalues
        )


# ---- refusals and bad input --------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, parameter, text",
    [
        (dict(targets_hz=[50.0]), "targets_hz", "33.2"),
        (dict(targets_hz=[1300.0]), "targets_hz", "Nyquist"),
        (dict(targets_hz=[]), "targets_hz", "at least one"),
        (dict(targets_hz=[33.0], ratio=0.0), "ratio", "positive"),
        (dict(targets_hz=[33.0], zeta_f=-0.1), "zeta_f", "positive"),
        (dict(targets_hz=[33.0], gains=[0.0]), "gains", "positive"),
        (dict(targets_hz=[33.0, 75.0], gains=[1.0]), "gains", "one gain per target"),
        (dict(targets_hz=THREE, ratio=[1.3, 1.4]), "ratio", "one per target"),
        (dict(targets_hz=THREE, zeta_f=[0.1, 0.2]), "zeta_f", "one per target"),
        (dict(targets_hz=[33.0], method="placement", zeta_target=1.5), "zeta_target", "(0, 1)"),
        (dict(targets_hz=[33.0], method="magic"), "method", "rule"),
        (dict(targets_hz=[33.0], order="sideways"), "order", "top-down"),
        (dict(targets_hz=[33.0], fs=-1.0), "fs", "positive"),
        (dict(targets_hz=[33.0], min_gain_margin=0.0), "min_gain_margin", "positive"),
        (dict(targets_hz=[33.0], frequency_tolerance=0.3), "frequency_tolerance", "[0, 0.2)"),
        (dict(targets_hz=[33.0], past=-1.0), "past", "above -1"),
        (dict(targets_hz=[33.0, 33.5]), "targets_hz", "two targets"),
        (dict(targets_hz=[33.0], method="optimize", gains=[1.0]), "gains", "method optimize"),
    ],
)
def test_bad_input_is_a_parameter_error_naming_the_parameter(beam, kwargs, parameter, text):
    targets = kwargs.pop("targets_hz")
    with pytest.raises(ParameterError) as info:
        d.design_filters(beam, targets, **kwargs)
    assert info.value.parameter == parameter
    assert str(info.value).startswith(f"{parameter}: ")
    assert text in str(info.value)
    assert "\n" not in str(info.value)


def test_target_error_lists_the_identified_poles(beam):
    with pytest.raises(ParameterError, match=r"8\.3, 33\.2, 74\.7, 132\.8"):
        d.design_filters(beam, [55.0])


def test_low_margin_design_is_refused_unless_allowed(beam):
    with pytest.raises(
        UnstableError, match="gain margin .* below min_gain_margin 1.5.*lower ratio or past"
    ):
        d.design_filters(beam, THREE, ratio=1.45)  # the thesis's single-mode tuning on all three
    with pytest.raises(UnstableError, match="no ratio from 1.45 down to 1.1 reaches the margin"):
        d.design_filters(beam, [33.0], min_gain_margin=50)
    # compensated, placement at 0.1 keeps a margin of 1.94 (1.46 uncompensated); 0.15 does not
    with pytest.raises(
        UnstableError,
        match=r"is below min_gain_margin 1\.5 .*less damping \(zeta_target\), or pass allow_unst",
    ):
        d.design_filters(
            beam, THREE, method="placement", zeta_target=0.15, feedthrough_compensation="plant"
        )
    with pytest.raises(UnstableError, match=r"less damping \(zeta_target\)"):  # the thesis's loop
        d.design_filters(
            beam, THREE, method="placement", zeta_target=0.1, feedthrough_compensation="none"
        )
    # past the DC loop-gain limit of the plant the loop sees, the compensated one
    unstable_gain = 1.2 / abs(beam.compensated(beam.D[0, 0]).control_dc_gain())
    unstable = dict(gains=[unstable_gain], feedthrough_compensation="plant")
    with pytest.raises(UnstableError, match="unstable"):
        d.design_filters(beam, [33.0], **unstable)
    result = d.design_filters(beam, [33.0], **unstable, allow_unstable=True)
    assert not result.stable and result.gain_margin < 1


def test_plant_without_static_gain_is_a_data_error():
    velocity_out = ([[0.0, 1.0], [-100.0, -1.0]], [[0.0], [100.0]], [[0.0, 1.0]], [[0.0]])
    with pytest.raises(DataError, match="DC gain"):
        d.design_filters(velocity_out, [1.59])
    A = np.zeros((3, 3))  # a rigid-body pole at s = 0 beside the mode
    A[:2, :2] = [[0.0, 1.0], [-100.0, -1.0]]
    with pytest.raises(DataError, match="DC gain"):
        d.design_filters((A, [[0.0], [100.0], [1.0]], [[1.0, 0.0, 1.0]], [[0.0]]), [1.59])


# ---- the record and the figure --------------------------------------------------------------


def test_record_holds_the_filters_the_controller_and_every_step(three_filters):
    record = d.design_record(three_filters, "model")
    assert record["plant"] == "model" and record["sign"] == three_filters.sign
    np.testing.assert_array_equal(record["filters"]["gain"], filter_gains(three_filters.filters))
    assert d.filters_from_record(record) == three_filters.filters
    np.testing.assert_array_equal(record["controller"]["A"], three_filters.controller.A)
    assert sorted(record["steps"]) == ["step0", "step1", "step2"]
    step = record["steps"]["step2"]
    assert step["poles"].shape == (step["gains"].size, step["kinds"].size)
    assert step["chosen_gain"] == three_filters.filters[2].gain
    assert "objective" not in record


def test_design_figure_says_which_disturbance_it_draws(beam, identified_beam, one_filter):
    model_fig = design_figure_data(beam, d.design_record(one_filter, "model"), points=50)
    assert model_fig.disturbance == "disturbance"
    ident = d.design_filters(identified_beam, [33.0])
    fig = design_figure_data(identified_beam, d.design_record(ident, "identified"), points=50)
    assert "modal part" in fig.disturbance
    # the open loop is the control path without its feedthrough; the closed loop is loop algebra
    expected = identified_beam.response(fig.freq_hz) - identified_beam.D[0, 0]
    np.testing.assert_allclose(fig.open_loop, expected, rtol=1e-9)
    K = sum(f.response(2j * np.pi * fig.freq_hz) for f in ident.filters)
    G = identified_beam.response(fig.freq_hz)
    np.testing.assert_allclose(fig.closed_loop, expected / (1 - ident.sign * G * K), rtol=1e-9)
