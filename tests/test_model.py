"""The analytic model against closed forms, the thesis's observations and python-control."""

import control
import numpy as np
import pytest

from ppftool.errors import ParameterError
from ppftool.model import BeamParameters, build_model, model_from_record, model_record
from ppftool.numerics.statespace import pole_frequency_damping, transmission_zeros


@pytest.fixture(scope="module")
def thesis_beam():
    return build_model()


def static_contributions(model, b):
    """|residue / omega^2| of each mode on the path with modal input b."""
    return np.abs(b * model.c_sensor / model.omega**2)


def test_default_beam_mode_20_is_3320_hz(thesis_beam):
    assert thesis_beam.freq_hz[19] == pytest.approx(3320, rel=0.005)


def test_default_frequencies_are_the_pinned_closed_form(thesis_beam):
    p = thesis_beam.parameters
    ei = p.youngs * p.width * p.thickness**3 / 12
    rho_a = p.density * p.width * p.thickness
    n = np.arange(1, 21)
    expected = (n * np.pi / p.length) ** 2 * np.sqrt(ei / rho_a) / (2 * np.pi)
    np.testing.assert_allclose(thesis_beam.freq_hz, expected, rtol=1e-9)


def test_mode6_is_nearly_unobservable_at_control_patch(thesis_beam):
    contribution = static_contributions(thesis_beam, thesis_beam.b_control)
    assert contribution[5] < 0.02 * contribution[2]


def test_mode1_is_weakly_controllable_compared_with_the_disturbance_path(thesis_beam):
    control_path = static_contributions(thesis_beam, thesis_beam.b_control)
    disturbance_path = static_contributions(thesis_beam, thesis_beam.b_disturbance)
    assert control_path[0] / control_path[1] < 0.5 * disturbance_path[0] / disturbance_path[1]


def assert_interlaced(model):
    poles = np.sort(model.freq_hz)
    zeros = np.sort(np.abs(model.zeros()) / (2 * np.pi))
    assert zeros.size == poles.size  # the static correction leaves one zero pair per mode
    merged = np.concatenate([poles, zeros])
    kind = np.concatenate([np.zeros(poles.size), np.ones(zeros.size)])[
        np.argsort(merged, kind="stable")
    ]
    # p z p z ...: no two poles without a zero between them
    np.testing.assert_array_equal(kind, np.tile([0, 1], poles.size))


def test_collocated_poles_and_zeros_interlace_pinned(thesis_beam):
    assert_interlaced(thesis_beam)


@pytest.mark.parametrize("stiffness", [30.0, 3000.0])
def test_collocated_poles_and_zeros_interlace_elastic_supports(stiffness):
    assert_interlaced(build_model(BeamParameters(support_stiffness=stiffness)))


def test_dc_gain_with_static_correction_converges_with_modes():
    dc20 = build_model(BeamParameters(modes=20)).dc_gain()[0]
    dc80 = build_model(BeamParameters(modes=80)).dc_gain()[0]
    assert abs(dc80 - dc20) < 0.01 * abs(dc80)


def test_static_correction_is_what_the_truncated_modes_would_give():
    """D of a 10-mode model equals the static share of modes 11..400 plus their tail (< 1 %)."""
    small = build_model(BeamParameters(modes=10))
    large = build_model(BeamParameters(modes=400))
    share = (large.b_control * large.c_sensor / large.omega**2)[
        10:
    ].sum() + large.static_correction[0]
    assert small.static_correction[0] == pytest.approx(share, rel=1e-9)


def test_state_space_agrees_with_python_control(thesis_beam):
    m = thesis_beam
    sys = control.ss(m.A, m.B, m.C, m.D)
    f = np.array([5.0, 33.0, 100.0, 1000.0])
    expected = np.array([sys(2j * np.pi * fi)[0, :] for fi in f])
    np.testing.assert_allclose(m.frf(f), expected, rtol=1e-9)
    np.testing.assert_allclose(m.dc_gain(), np.ravel(control.dcgain(sys)), rtol=1e-9, atol=1e-15)
    freq, zeta = pole_frequency_damping(np.linalg.eigvals(m.A))
    np.testing.assert_allclose(np.sort(freq)[::2], m.freq_hz, rtol=1e-9)


def test_zeros_are_where_the_frf_vanishes(thesis_beam):
    """Each undamped zero of the undamped plant is a root of the modal sum H(j w) = 0."""
    undamped = build_model(BeamParameters(zeta=(1e-9,)))
    omega = np.abs(undamped.zeros())
    r = undamped.b_control * undamped.c_sensor
    h = undamped.static_correction[0] + (
        r[None, :] / (undamped.omega**2 - omega[:, None] ** 2)
    ).sum(axis=1)
    scale = np.abs(r / undamped.omega**2).sum()
    assert np.max(np.abs(h)) < 1e-6 * scale


def test_pencil_zeros_match_python_control_on_a_small_system():
    A = np.array([[0, 1, 0, 0], [-4, -0.2, 0, 0], [0, 0, 0, 1], [0, 0, -25, -0.5]], dtype=float)
    B = np.array([[0], [1], [0], [2]], dtype=float)
    C = np.array([[1, 0, 0.5, 0]])
    D = np.array([[0.1]])
    ours = np.sort_complex(transmission_zeros(A, B, C, D))
    theirs = np.sort_complex(control.ss(A, B, C, D).zeros())
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)


def test_elastic_supports_raise_frequencies_and_change_the_dc_gain():
    stiff = build_model(BeamParameters(support_stiffness=100.0))
    pinned = build_model()
    assert np.all(stiff.freq_hz > pinned.freq_hz)
    assert stiff.dc_gain()[1] != pytest.approx(0.0, abs=1e-6)  # now the ends carry moment


def test_smoothing_filter_enters_the_state_space():
    plain = build_model()
    smooth = build_model(BeamParameters(smoothing_hz=500.0))
    assert smooth.A.shape == (42, 42)
    np.testing.assert_allclose(smooth.dc_gain(), plain.dc_gain(), rtol=1e-9, atol=1e-15)
    f = np.array([500.0])
    filt = (2 * np.pi * 500) ** 2 / (
        (2j * np.pi * 500) ** 2
        + 2 * 0.7071 * (2 * np.pi * 500) * (2j * np.pi * 500)
        + (2 * np.pi * 500) ** 2
    )
    np.testing.assert_allclose(smooth.frf(f)[0, 0], plain.frf(f)[0, 0] * filt, rtol=1e-9)
    np.testing.assert_allclose(smooth.frf(f)[0, 1], plain.frf(f)[0, 1], rtol=1e-9)


def test_system_names_the_ports_and_is_the_model_s_state_space(thesis_beam):
    m = thesis_beam
    system = m.system
    assert system.inputs == ("control", "disturbance") and system.outputs == ("sensor",)
    assert not system.is_discrete
    for ours, theirs in zip(system, (m.A, m.B, m.C, m.D)):
        np.testing.assert_array_equal(ours, theirs)
    f = np.array([5.0, 33.0, 1000.0])
    for k, port in enumerate(system.inputs):
        response = system.select(inputs=[port]).frequency_response(f)[:, 0, 0]
        np.testing.assert_allclose(response, m.frf(f)[:, k], rtol=1e-12)
    # and python-control reads the same ports and response
    sys = system.to_control()
    assert list(sys.input_labels) == ["control", "disturbance"]
    np.testing.assert_allclose(sys(2j * np.pi * 33.0)[0, :], m.frf([33.0])[0], rtol=1e-9)


def test_system_of_a_smoothed_model_carries_the_filter_states():
    smooth = build_model(BeamParameters(modes=4, smoothing_hz=500.0))
    assert smooth.system.n_states == 2 * 4 + 2
    assert smooth.system.inputs == ("control", "disturbance")


def test_record_round_trip_rebuilds_the_same_model(thesis_beam):
    import json
    from dataclasses import asdict

    record = model_record(thesis_beam)
    record["parameters"] = json.dumps(asdict(thesis_beam.parameters))
    again = model_from_record(record)
    assert again.parameters == thesis_beam.parameters
    np.testing.assert_array_equal(again.A, thesis_beam.A)
    assert again.system.inputs == thesis_beam.system.inputs
    np.testing.assert_array_equal(again.system.D, thesis_beam.D)


@pytest.mark.parametrize(
    "options, parameter",
    [
        ({"length": "-1"}, "length"),
        ({"modes": 0}, "modes"),
        ({"modes": "many"}, "modes"),
        ({"modes": 3.5}, "modes"),
        ({"modes": True}, "modes"),
        ({"length": "inf"}, "length"),
        ({"youngs": "nan"}, "youngs"),
        ({"length": "3furlongs"}, "length"),
        ({"actuator_at": "0.005"}, "actuator_at"),
        ({"disturbance-at": "37in"}, "disturbance_at"),
        ({"zeta": "0.5,2"}, "zeta"),
        ({"zeta": "0.01,x"}, "zeta"),
        ({"zeta": ",".join(["0.01"] * 9), "modes": 8}, "zeta"),
        ({"support_stiffness": -1}, "support_stiffness"),
        ({"smoothing_hz": 0}, "smoothing_hz"),
        ({"d31": 0}, "d31"),
        ({"gauge_length": "-1mm"}, "gauge_length"),
        ({"youngs": "stiff"}, "youngs"),
        ({"bogus": 1}, "bogus"),
        ({"--patch-widht": 1}, "patch_widht"),
    ],
)
def test_bad_values_name_the_parameter(options, parameter):
    with pytest.raises(ParameterError, match=f"^{parameter}: ") as info:
        BeamParameters.from_options(options)
    assert info.value.parameter == parameter


def test_whole_numbers_and_lists_are_read_from_text_and_toml_values():
    p = BeamParameters.from_options({"modes": "8", "zeta": "0.01, 0.02", "youngs": "69e9"})
    assert (p.modes, p.zeta, p.youngs) == (8, (0.01, 0.02), 69e9)
    q = BeamParameters.from_options({"modes": 8.0, "zeta": [0.01, 0.02], "smoothing_hz": None})
    assert (q.modes, q.zeta, q.smoothing_hz) == (8, (0.01, 0.02), None)


def test_lengths_accept_units():
    p = BeamParameters.from_options({"length": "940mm", "width": "3in", "patch_length": "2.54cm"})
    assert (p.length, p.width, p.patch_length) == pytest.approx((0.94, 0.0762, 0.0254))
