"""The continuous PPF loop and its certificates (ppftool.numerics.continuous_loop): the scalar
bound of chapter 3, the gain margin and the gain fractions against eigenvalues on either side,
negative-imaginary theory's ``margin = 1 / dc_loop_gain``, the pole table's labels, the bank's
response against the sum of the filters, and the loop's actuator -> sensor system against loop
algebra."""

import control
import numpy as np
import pytest

from ppftool.errors import DataError
from ppftool.model import BeamParameters, build_model
from ppftool.numerics import continuous_loop as cl
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.statespace import frequency_response, pole_frequency_damping
from ppftool.numerics.system import System


def single_mode(freq_hz=10.0, zeta=0.01, static_gain=1.0):
    """static_gain * w^2 / (s^2 + 2 zeta w s + w^2) as (A, B, C, D)."""
    w = 2 * np.pi * freq_hz
    return ([[0.0, 1.0], [-(w**2), -2 * zeta * w]], [[0.0], [w**2]], [[static_gain, 0.0]], [[0.0]])


@pytest.fixture(scope="module")
def beam():
    return plant_from_state_space(build_model(BeamParameters()).system)


@pytest.fixture(scope="module")
def bank(beam):
    """Three filters above the thesis beam's modes 2-4, each at a fifth of the reference gain:
    dc_loop_gain 0.6 (the beam's sign is -1)."""
    g = 0.2 * cl.reference_gain(beam)
    return [cl.PpfFilter(132.8, 160.0, 0.15, g), cl.PpfFilter(74.7, 90.0, 0.15, g),
            cl.PpfFilter(33.2, 40.0, 0.15, g)]  # fmt: skip


@pytest.fixture(scope="module")
def certificate(beam, bank):
    return cl.certify(beam, bank, -1, (0.8, 1250.0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scalar_ppf_loop_is_stable_exactly_below_unit_gain(seed):
    rng = np.random.default_rng(seed)
    fs, zs = rng.uniform(5, 200), rng.uniform(0.001, 0.05)
    plant = single_mode(fs, zs, static_gain=1.0)
    shape = cl.PpfFilter(fs, fs * rng.uniform(0.5, 2.0), rng.uniform(0.05, 0.5), 0.0)
    band = (fs / 10, 10 * fs)
    below = cl.certify(plant, [shape.with_gain(1 - 1e-6)], 1.0, band)
    above = cl.certify(plant, [shape.with_gain(1 + 1e-6)], 1.0, band)
    assert below.stable and not above.stable
    assert below.dc_loop_gain == pytest.approx(1 - 1e-6, rel=1e-12)
    assert below.negative_imaginary.negative_imaginary
    # gain margin = 1 / g, and the largest stable gain of the filter alone is 1
    half = cl.certify(plant, [shape.with_gain(0.5)], 1.0, band)
    assert half.gain_margin == pytest.approx(2.0, rel=1e-8)
    assert half.gain_fractions[0] == pytest.approx(0.5, rel=1e-8)


def test_negative_imaginary_beam_has_margin_one_over_the_dc_loop_gain(certificate):
    assert certificate.negative_imaginary.negative_imaginary
    assert certificate.dc_loop_gain == pytest.approx(0.6, rel=1e-12)
    assert certificate.gain_margin == pytest.approx(1 / 0.6, rel=1e-6)
    assert certificate.stable


def test_gain_margin_scales_every_gain_to_the_stability_boundary(beam, bank, certificate):
    loop = cl.continuous_loop(beam, bank, -1)
    g = cl.filter_gains(bank)
    m = certificate.gain_margin
    assert np.max(np.linalg.eigvals(loop.matrix(g * m * (1 - 1e-6))).real) < 0
    assert np.max(np.linalg.eigvals(loop.matrix(g * m * (1 + 1e-6))).real) > 0
    np.testing.assert_allclose(
        np.sort_complex(certificate.eigenvalues),
        np.sort_complex(np.linalg.eigvals(loop.matrix(g))),
        rtol=1e-9,
    )


def test_gain_fraction_is_gain_over_the_largest_stable_gain_alone(beam, bank, certificate):
    for f, fraction in zip(bank, certificate.gain_fractions):
        alone = cl.continuous_loop(beam, [f], -1)
        limit = f.gain / fraction
        assert np.max(np.linalg.eigvals(alone.matrix([limit * (1 - 1e-6)])).real) < 0
        assert np.max(np.linalg.eigvals(alone.matrix([limit * (1 + 1e-6)])).real) > 0


def test_pole_table_labels_every_open_loop_mode_and_filter(beam, bank, certificate):
    rows = certificate.poles
    structure = [p for p in rows if p.kind == "structure"]
    filters = [p for p in rows if p.kind == "filter"]
    open_hz, _ = pole_frequency_damping(beam.modes())
    assert sorted(p.open_loop_freq_hz for p in structure) == pytest.approx(
        sorted(open_hz), rel=1e-9
    )
    assert sorted(p.open_loop_freq_hz for p in filters) == pytest.approx(
        sorted(f.freq_hz for f in bank), rel=1e-9
    )
    assert sorted(p.source for p in filters) == [0, 1, 2]
    # modes far above the filters barely move; the table holds the closed loop's upper half
    top = max(structure, key=lambda p: p.open_loop_freq_hz)
    assert top.freq_hz == pytest.approx(top.open_loop_freq_hz, rel=1e-3)
    assert len(rows) == np.count_nonzero(certificate.eigenvalues.imag >= 0)
    closed_hz, _ = pole_frequency_damping(certificate.eigenvalues)
    for p in rows:
        assert np.min(np.abs(closed_hz - p.freq_hz)) < 1e-9 * p.freq_hz


def test_labels_at_a_tiny_gain_are_the_open_loop_poles(beam, bank):
    labelled = cl.label_closed_loop(beam, [f.with_gain(1e-9 * f.gain) for f in bank], -1)
    np.testing.assert_allclose(labelled.poles, labelled.start, rtol=1e-6)
    assert labelled.kinds.count("filter") == 6


def test_controller_is_the_sum_of_the_filters_in_parallel_2x2_blocks(bank):
    c = cl.controller_state_space(bank)
    assert c.A.shape == (6, 6) and c.inputs == ("sensor",)
    np.testing.assert_array_equal(c.A[:2, 2:], 0)
    f = np.geomspace(1, 1000, 200)
    expected = sum(flt.response(2j * np.pi * f) for flt in bank)
    np.testing.assert_allclose(c.frequency_response(f)[:, 0, 0], expected, rtol=1e-10)
    # and each block is its filter's transfer function (python-control's)
    tf = control.tf(
        [bank[0].gain * bank[0].omega ** 2], [1, 2 * 0.15 * bank[0].omega, bank[0].omega ** 2]
    )
    np.testing.assert_allclose(
        bank[0].block().frequency_response(f)[:, 0, 0], tf(2j * np.pi * f), rtol=1e-10
    )


def test_actuator_to_sensor_is_loop_algebra(beam, bank):
    loop = cl.continuous_loop(beam, bank, -1)
    closed = loop.actuator_to_sensor(cl.filter_gains(bank))
    f = np.geomspace(2, 500, 300)
    G = beam.response(f)
    K = sum(flt.response(2j * np.pi * f) for flt in bank)
    np.testing.assert_allclose(closed.frequency_response(f)[:, 0, 0], G / (1 + G * K), rtol=1e-8)


def test_the_non_negative_imaginary_plant_is_found_where_its_phase_leads():
    # the DAC smoothing filter adds phase lag: Im(sign G) turns positive above some frequency
    plant = plant_from_state_space(build_model(BeamParameters(smoothing_hz=400.0)).system)
    sign = np.sign(plant.control_dc_gain())
    check = cl.negative_imaginary_check(plant, sign, (0.8, 1250.0))
    assert not check.negative_imaginary and check.open_loop_stable
    G = sign * plant.response([check.worst_hz])[0]
    assert check.worst_ratio == pytest.approx(G.imag / abs(G), rel=1e-9) and check.worst_ratio > 0
    assert "not negative-imaginary" in check.describe()


def test_system_control_statespace_and_matrices_give_the_same_certificate():
    matrices = single_mode(12.0, 0.02)
    f = [cl.PpfFilter(12.0, 16.0, 0.2, 0.4)]
    ref = cl.certify(matrices, f, 1.0, (1.0, 100.0))
    for plant in (System(*matrices), control.ss(*matrices), plant_from_state_space(matrices)):
        other = cl.certify(plant, f, 1.0, (1.0, 100.0))
        np.testing.assert_array_equal(other.eigenvalues, ref.eigenvalues)
        assert other.gain_margin == ref.gain_margin and other.poles == ref.poles


def test_reference_gain_needs_a_static_gain():
    w = 2 * np.pi * 10.0
    velocity_out = ([[0.0, 1.0], [-(w**2), -1.0]], [[0.0], [w**2]], [[0.0, 1.0]], [[0.0]])
    with pytest.raises(DataError, match="DC gain"):
        cl.reference_gain(velocity_out)
    assert cl.reference_gain(single_mode(static_gain=-4.0)) == pytest.approx(0.25)
    # the frequency response helper agrees with the plant's own
    p = plant_from_state_space(single_mode())
    np.testing.assert_allclose(
        frequency_response(*single_mode(), [3.0])[0, 0, 0], p.response([3.0])[0], rtol=1e-12
    )
