"""What design refuses and the compensation it designs with (ppftool.design_checks): the
compensation's words, values and errors; the other-sign modes of a non-collocated pair against
each mode's own static gain; the refusals of a plant that is not negative-imaginary, of a harmed
targeted mode and of an amplification over the limit, from Python and through design_filters
(allow_unstable and allow_non_ni let them through); the spillover record."""

import numpy as np
import pytest

from ppftool.design import design_filters, design_record
from ppftool.design_checks import (
    check_harm,
    check_negative_imaginary,
    mode_directions,
    other_sign_modes,
    resolve_compensation,
    spillover_record,
)
from ppftool.errors import HarmfulDesignError, ParameterError
from ppftool.model import BeamParameters, build_model
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.spillover import ModeChange, Spillover

#: The issue's steel beam: actuator at 12 cm, sensor at 20 cm (not collocated); six modes.
STEEL = BeamParameters(
    length=0.8,
    width=0.04,
    thickness=0.003,
    youngs=200e9,
    density=7850,
    support_stiffness=20,
    actuator_at=0.12,
    sensor_at=0.20,
    disturbance_at=0.55,
    modes=6,
)


@pytest.fixture(scope="module")
def steel():
    return plant_from_state_space(build_model(STEEL).system)


def one_mode(d=0.25):
    """``4 / (s^2 + 0.4 s + 4) + d``: static gain ``1 + d``, the modes' ``1``."""
    return plant_from_state_space(([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[d]]))


def block_static_gains(plant):
    """Per mode (the beam's state is modal: one 2x2 block per mode, by frequency), its
    contribution ``-C_k A_k^-1 B_k`` to the static gain, and its natural frequency, Hz."""
    gains, freq = [], []
    for k in range(plant.A.shape[0] // 2):
        i = slice(2 * k, 2 * k + 2)
        A = plant.A[i, i]
        assert np.count_nonzero(plant.A[i, :]) == np.count_nonzero(A)  # the blocks decouple
        gains.append(-(plant.C[:, i] @ np.linalg.solve(A, plant.B[i, :1]))[0, 0])
        freq.append(np.sqrt(np.linalg.det(A)) / (2 * np.pi))
    return np.array(gains), np.array(freq)


# ---- the compensation ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, expected",
    [
        ("plant", (0.25, "plant")),
        (" Plant ", (0.25, "plant")),
        ("NONE", (0.0, "none")),
        (0.1, (0.1, "value")),
        (1, (1.0, "value")),
        ("0.125", (0.125, "value")),
        (1.2, (1.2, "value")),  # leaves G(0) - Dc = 0.05, still of the modes' sign
    ],
)
def test_compensation_words_and_values(value, expected):
    assert resolve_compensation(one_mode(), value) == expected


@pytest.mark.parametrize(
    "value, text",
    [
        ("auto", "must be none, plant or a number in V/V (got 'auto')"),
        ("nan", "none, plant or a number"),
        (float("nan"), "must be finite"),
        (float("inf"), "must be finite"),
        (True, "none, plant or a number"),
        ([0.1], "none, plant or a number"),
        (1.25, "G(0) - Dc = 0 V/V"),  # the static gain vanishes
        (2.0, "G(0) - Dc = -0.75 V/V, not of the sign of the modes' static gain 1 V/V"),
        (np.float64(-0.5), "does not have the sign of the plant's feedthrough D = 0.25 V/V"),
    ],
)
def test_bad_compensation_is_a_parameter_error_naming_it(value, text):
    with pytest.raises(ParameterError) as info:
        resolve_compensation(one_mode(), value)
    assert info.value.parameter == "feedthrough_compensation"
    assert text in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ParameterError) as info:  # the stage checks it before designing
        design_filters(one_mode(), [0.3183], feedthrough_compensation=value)
    assert info.value.parameter == "feedthrough_compensation"


def test_the_design_s_compensation_is_the_one_its_plant_and_record_carry(small_model):
    plant = plant_from_state_space(small_model.system)
    d = plant.D[0, 0]
    for value, dc, mode in (("plant", d, "plant"), ("none", 0.0, "none"), (d / 2, d / 2, "value")):
        result = design_filters(plant, [33.0], feedthrough_compensation=value)
        assert (result.feedthrough_compensation, result.compensation) == (dc, mode)
        record = design_record(result, "model")
        assert record["feedthrough_compensation"] == dc
        assert record["feedthrough_compensation_mode"] == mode
        # the design is of the compensated plant: its DC loop gain is its static gain times
        # the filters' gains
        static = plant.control_dc_gain() - dc
        gains = sum(f.gain for f in result.filters)
        assert result.dc_loop_gain == pytest.approx(result.sign * static * gains, rel=1e-9)


# ---- the non-collocated pair ------------------------------------------------------------------


@pytest.mark.parametrize("compensate", [False, True])
def test_other_sign_modes_are_those_whose_static_gain_opposes_the_loop_sign(steel, compensate):
    """Against each mode's own 2x2 block, independent of the modal fractions; the loop's sign is
    that of the (compensated) plant's static gain, which the feedthrough sets on this pair."""
    plant = steel.compensated(steel.D[0, 0]) if compensate else steel
    sign = 1 if plant.control_dc_gain() > 0 else -1
    gains, freq = block_static_gains(plant)
    assert np.sum(gains) + plant.D[0, 0] == pytest.approx(plant.control_dc_gain(), rel=1e-9)
    expected = sorted(freq[sign * gains < 0])
    assert 0 < len(expected) < len(freq)  # both signs: not collocated
    got = other_sign_modes(plant, sign, (1.0, 1250.0))
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    directions = mode_directions(plant, sign, plant.modes())
    np.testing.assert_array_equal(directions, np.where(sign * gains >= 0, 1.0, -1.0))
    # the band limits the list
    np.testing.assert_allclose(
        other_sign_modes(plant, sign, (expected[0] + 1, 1250.0)), expected[1:]
    )


def test_a_plant_that_is_not_negative_imaginary_is_refused_naming_its_other_sign_modes(steel):
    sign = 1 if steel.control_dc_gain() > 0 else -1
    # the message compares with the modes' summed static gain, which a fitted D can outweigh
    modal = steel.control_dc_gain() - float(steel.D_control[0, 0])
    others = other_sign_modes(steel, 1 if modal > 0 else -1, (1.24, 1250.0))
    with pytest.raises(HarmfulDesignError) as info:
        check_negative_imaginary(steel, sign, (1.24, 1250.0), allow_non_ni=False)
    message = str(info.value)
    assert "not negative-imaginary" in message and "\n" not in message
    assert "the modes at " + ", ".join(f"{f:.4g}" for f in others) + " Hz" in message
    assert "pass allow_non_ni=True" in message
    check = check_negative_imaginary(steel, sign, (1.24, 1250.0), allow_non_ni=True)
    assert not check.negative_imaginary and check.open_loop_stable
    # a collocated plant passes
    beam = plant_from_state_space(build_model(BeamParameters(modes=6)).system)
    assert check_negative_imaginary(beam, -1, (0.8, 1250.0), False).negative_imaginary


def test_the_stage_refuses_the_non_collocated_pair_unless_allowed(steel):
    with pytest.raises(HarmfulDesignError, match=r"Hz have residues of the other sign.*"
                       r"pass allow_non_ni=True"):  # fmt: skip
        design_filters(steel, [270.1])
    allowed = design_filters(steel, [270.1], allow_non_ni=True)
    assert allowed.non_ni and allowed.stable and allowed.gain_margin >= 1.5
    assert design_record(allowed, "model")["certified_by"] == "eigenvalues"
    assert not allowed.certificate.negative_imaginary.negative_imaginary
    # the filter takes its own mode's sign: the mode's static gain times the loop's sign times
    # the filter's gain is positive (positive feedback on that mode)
    gains, freq = block_static_gains(steel)
    k = int(np.argmin(np.abs(freq - 270.1)))
    assert allowed.sign * gains[k] * allowed.filters[0].gain > 0
    assert not allowed.spillover.harmed_targets()
    with pytest.raises(ParameterError) as info:
        design_filters(steel, [270.1], method="placement", allow_non_ni=True)
    assert info.value.parameter == "allow_non_ni"
    unchecked = design_filters(steel, [270.1], allow_unstable=True)
    assert unchecked.non_ni


# ---- harm and amplification --------------------------------------------------------------------


def report(*modes, peak_db=4.0, peak_hz=29.0, own_disturbance=False):
    return Spillover(tuple(modes), peak_db, peak_hz, (0.0, 400.0), own_disturbance)


@pytest.mark.parametrize(
    "mode, text",
    [
        (
            ModeChange(33.2, True, 0.0078, 0.0052, -3.0, -4.0),
            "ends with damping 0.0052, 0.67 times",
        ),
        (ModeChange(33.2, True, 0.0078, 0.05, -3.0, -0.4), "changes by -0.40 dB"),
    ],
)
def test_a_harmed_targeted_mode_is_refused_naming_it(mode, text):
    with pytest.raises(HarmfulDesignError) as info:
        check_harm(report(ModeChange(8.3, False, 0.01, 0.005, 6.0, 5.0), mode), "the rule design")
    message = str(info.value)
    assert message.startswith("the rule design harms the targeted mode at 33.2 Hz")
    assert text in message and "pass allow_unstable=True" in message and "\n" not in message


def test_untargeted_modes_and_a_lift_under_the_limit_pass():
    lifted = ModeChange(8.3, False, 0.01, 0.005, 6.0, 5.0)  # untargeted: reported, not refused
    helped = ModeChange(33.2, True, 0.0078, 0.05, -12.0, -19.0)
    check_harm(report(lifted, helped), "the rule design")
    check_harm(report(lifted, helped, peak_db=4.0), "the rule design", max_amplification_db=4.0)
    with pytest.raises(HarmfulDesignError) as info:
        check_harm(report(lifted, helped, peak_db=4.0, peak_hz=29.0), "the loop", 3.5)
    message = str(info.value)
    assert "amplifies the sensor response by 4.0 dB at 29 Hz (near the mode at 33.2 Hz)" in message
    assert "above max_amplification_db 3.5 dB" in message


def test_the_stage_refuses_an_amplification_over_the_limit_unless_allowed(small_model):
    plant = plant_from_state_space(small_model.system)
    free = design_filters(plant, [33.0])
    lift, where = free.spillover.max_amplification_db, free.spillover.max_amplification_hz
    assert lift > 1
    with pytest.raises(HarmfulDesignError) as info:
        design_filters(plant, [33.0], max_amplification_db=lift - 0.1)
    message = str(info.value)
    assert f"by {lift:.1f} dB at {where:.4g} Hz" in message
    assert f"above max_amplification_db {lift - 0.1:g} dB" in message
    kept = design_filters(plant, [33.0], max_amplification_db=lift + 0.1)
    assert kept.filters == free.filters
    allowed = design_filters(plant, [33.0], max_amplification_db=lift - 0.1, allow_unstable=True)
    assert allowed.filters == free.filters
    with pytest.raises(ParameterError) as info:
        design_filters(plant, [33.0], max_amplification_db=float("nan"))
    assert info.value.parameter == "max_amplification_db"


def test_the_stage_refuses_gains_too_small_to_reduce_the_targeted_mode(small_model):
    """A gain of 1e-4 of the stable one hardly moves the mode: a sine there drops by far less than
    1 dB (stable, with margin: only the harm check refuses it)."""
    plant = plant_from_state_space(small_model.system)
    tiny = 1e-4 / abs(plant.control_dc_gain())
    with pytest.raises(HarmfulDesignError, match=r"harms the targeted mode at 33\.2 Hz: it is "
                       r"hardly reduced"):  # fmt: skip
        design_filters(plant, [33.0], gains=[tiny])
    result = design_filters(plant, [33.0], gains=[tiny], allow_unstable=True)
    assert result.stable and result.gain_margin > 100
    (harmed,) = result.spillover.harmed_targets()
    assert harmed.freq_hz == pytest.approx(33.2, abs=0.05)
    assert -1.0 < harmed.change_at_mode_db < 0


# ---- the record ------------------------------------------------------------------------------


def test_spillover_record_holds_one_column_per_row_key(small_design):
    rec = spillover_record(small_design.spillover)
    rows = small_design.spillover.rows()
    assert set(rec["spillover"]) == set(rows[0])
    for key, column in rec["spillover"].items():
        np.testing.assert_array_equal(column, [r[key] for r in rows])
    assert rec["spillover"]["targeted"].dtype == bool
    assert rec["max_amplification_db"] == small_design.spillover.max_amplification_db
    assert rec["max_amplification_hz"] == small_design.spillover.max_amplification_hz
    np.testing.assert_array_equal(rec["amplification_band_hz"], small_design.spillover.band_hz)
    empty = spillover_record(Spillover((), 0.0, 0.0, (0.0, 10.0)))
    assert empty["spillover"] == {} and empty["max_amplification_db"] == 0.0


def test_with_the_plants_own_disturbance_a_targeted_peak_that_rises_is_refused():
    # a sine at the mode falls, but the peak moved and rose: harm when the report's disturbance
    # is the plant's own (discretize's truth plant, design on /model), not /identify's stand-in
    moved = ModeChange(33.2, True, 0.0078, 0.05, +2.0, -8.0)
    check_harm(report(moved), "the rule design")
    with pytest.raises(HarmfulDesignError, match="has a higher peak than in open loop"):
        check_harm(report(moved, own_disturbance=True), "the rule design")


def test_a_report_without_modes_refuses_an_amplification_in_one_line():
    with pytest.raises(HarmfulDesignError) as info:
        check_harm(report(peak_db=4.0, peak_hz=29.0), "the loop", 3.5)
    assert "by 4.0 dB at 29 Hz, above max_amplification_db 3.5 dB" in str(info.value)


def test_a_targeted_mode_above_the_band_top_stays_in_the_report():
    # one mode at 1040 Hz targeted at 1000 Hz (within 5 %) with fs 2000: the band's top is the
    # Nyquist frequency, below the mode, yet the harm checks must see it
    w = 2 * np.pi * 1040.0
    plant = plant_from_state_space(
        ([[0, 1], [-(w**2), -0.02 * w]], [[0], [w**2]], [[1.0, 0]], [[0.0]])
    )
    result = design_filters(plant, [1000.0], fs=2000.0, ratio=0.9, allow_unstable=True)
    (row,) = result.spillover.modes
    assert row.targeted and row.freq_hz == pytest.approx(1040.0, rel=1e-9)
    assert result.spillover.band_hz == (0.0, 1000.0)
    assert result.spillover.max_amplification_hz <= 1000.0


@pytest.mark.parametrize("value", ["x", [1.0], "nan"])
def test_a_bad_amplification_limit_is_a_parameter_error(small_model, value):
    with pytest.raises(ParameterError) as info:
        design_filters(
            plant_from_state_space(small_model.system), [33.0], max_amplification_db=value
        )
    assert info.value.parameter == "max_amplification_db"


def test_a_mirrored_filter_reports_the_ratio_it_has(steel):
    result = design_filters(steel, [270.1], allow_non_ni=True, ratio=1.3, allow_unstable=True)
    (f,) = result.filters
    assert result.ratios[0] == pytest.approx(f.freq_hz / f.target_hz, rel=1e-12)
    if f.freq_hz < f.target_hz:
        assert any("sit below their modes" in n for n in result.notes)
