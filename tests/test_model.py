"""The analytic model against closed forms, the thesis's observations and python-control."""

import json
from dataclasses import asdict, replace

import control
import h5py
import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from ppftool.errors import ParameterError
from ppftool.model import BeamParameters, build_model, model_from_record, model_record
from ppftool.model_beam import GENERAL_BEAM_DEFAULTS, beam_of, is_uniform, parameters_record
from ppftool.numerics.beam import Beam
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
        ({"support_stiffness_left": -1}, "support_stiffness_left"),
        ({"translational_stiffness_right": "-5N/m"}, "translational_stiffness_right"),
        ({"translational_stiffness_left": "5kg"}, "translational_stiffness_left"),
        ({"added_mass": "-1g"}, "added_mass"),
        ({"added_mass": "1g", "added_mass_at": "-1mm"}, "added_mass_at"),
        ({"added_mass_at": "0.2"}, "added_mass_at"),  # a position for no mass
        ({"stepped_patches": "maybe"}, "stepped_patches"),
        ({"patch_density": 0}, "patch_density"),
        ({"stepped_patches": True, "disturbance_at": "6.5in"}, "disturbance_at"),  # overlap
        (
            {"translational_stiffness_left": 0, "translational_stiffness_right": 0},
            "translational_stiffness_left",
        ),
        ({"translational_stiffness_right": 0}, "translational_stiffness_right"),  # turns, pinned
        ({"zeta": "0.02", "zeta_file": "z.txt"}, "zeta_file"),
        ({"--patch-widht": 1}, "patch_widht"),
        ({"support_coupling": -1}, "support_coupling"),
        ({"support-coupling": "nan"}, "support_coupling"),
        ({"support_coupling": 200}, "support_coupling"),  # over E b h^3 / L = 182 N m/rad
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


def test_a_beam_that_is_uniform_keeps_the_analytic_path_and_its_record():
    uniform = BeamParameters(support_stiffness=40.0).resolved()
    spelled = BeamParameters(
        support_stiffness=40.0,
        support_stiffness_left=40.0,
        support_stiffness_right=40.0,
        patch_density=5000.0,  # acts only on stepped patches
    ).resolved()
    assert is_uniform(spelled) and isinstance(beam_of(spelled), Beam)
    a, b = build_model(uniform), build_model(spelled)
    for ours, theirs in zip(a.system, b.system):
        np.testing.assert_array_equal(ours, theirs)
    old_keys = set(asdict(uniform)) - set(GENERAL_BEAM_DEFAULTS)
    old_keys -= {"support_stiffness_left", "support_stiffness_right"}
    assert set(parameters_record(uniform)) == old_keys  # the files of issue 17 and before


@pytest.mark.parametrize("coupling", [0.0, 8.0])
def test_the_general_path_on_an_almost_uniform_beam_gives_the_analytic_model(coupling):
    """Unequal springs by 1e-12 take the sectioned solver: modes, gains, statics, zeros agree
    (with an end coupling too, which the closed form puts in the symmetric modes' spring)."""
    analytic = build_model(
        BeamParameters(modes=8, support_stiffness=50.0, support_coupling=coupling)
    )
    general = build_model(
        BeamParameters(
            modes=8,
            support_stiffness=50.0,
            support_stiffness_right=50.0 * (1 + 1e-12),
            support_coupling=coupling,
        )
    )
    assert is_uniform(analytic.parameters) and not is_uniform(general.parameters)
    np.testing.assert_allclose(general.freq_hz, analytic.freq_hz, rtol=1e-10)
    for name in ("b_control", "b_disturbance", "c_sensor", "static_correction"):
        ours, theirs = getattr(general, name), getattr(analytic, name)
        np.testing.assert_allclose(ours, theirs, rtol=1e-8, atol=1e-8 * np.abs(theirs).max())
    np.testing.assert_allclose(general.dc_gain(), analytic.dc_gain(), rtol=1e-8)
    np.testing.assert_allclose(np.abs(general.zeros()), np.abs(analytic.zeros()), rtol=1e-8)


THESIS_MEASURED_HZ = [9.45, 31.7, 73.4, 127.9, 200.7, 287.2]  # beam modes 1-6 (issue 18)


def test_thickness_and_end_coupling_put_the_modes_on_the_thesis_s_measured_ones():
    """h = 3.075 mm, 6061 aluminium, stepped patches and Kc = 7.70 N m/rad: every one of modes
    1-6 within 0.5 % of the measured poles (the research FE beam: at most 0.45 %); the uncoupled
    beam's mode 1 is 16 % low."""
    fitted = BeamParameters(
        modes=6, thickness=3.075e-3, youngs=68.9e9, stepped_patches=True, support_coupling=7.70
    )
    freq_hz = beam_of(fitted.resolved()).modes(6).omega / (2 * np.pi)
    np.testing.assert_allclose(freq_hz, THESIS_MEASURED_HZ, rtol=0.005)
    # the research FE beam's numbers (/tmp/c18/febeam.py, 160 elements, converged to 1e-7)
    research = [9.448883, 31.841366, 73.361935, 127.356466, 201.046779, 286.970136]
    np.testing.assert_allclose(freq_hz, research, rtol=1e-6)
    uncoupled = beam_of(replace(fitted, support_coupling=0.0).resolved()).modes(2)
    assert uncoupled.omega[0] / (2 * np.pi) < 0.85 * THESIS_MEASURED_HZ[0]
    # mode 2 is nearly antisymmetric (the patches are off-centre): the coupling barely moves it
    assert uncoupled.omega[1] / (2 * np.pi) == pytest.approx(freq_hz[1], rel=1e-5)


def test_a_uniform_beam_with_end_coupling_keeps_the_analytic_path_and_records_it():
    import json

    p = BeamParameters(modes=4, support_stiffness=5.0, support_coupling=7.7).resolved()
    assert isinstance(beam_of(p), Beam) and beam_of(p).coupling == 7.7
    record = parameters_record(p)
    assert record["support_coupling"] == 7.7 and "support_stiffness_left" not in record
    model = build_model(p)
    stored = model_record(model)
    stored["parameters"] = json.dumps(record)
    assert model_from_record(stored).parameters == p


GENERAL = BeamParameters(
    modes=10,
    stepped_patches=True,
    support_stiffness_left=20.0,
    support_stiffness_right=900.0,
    translational_stiffness_left=3e5,
    added_mass=0.02,
    added_mass_at=0.3,
)


def test_a_general_collocated_beam_still_interlaces_poles_and_zeros():
    assert_interlaced(build_model(GENERAL))


def test_a_general_beam_s_record_round_trips():
    import json

    model = build_model(GENERAL)
    record = model_record(model)
    record["parameters"] = json.dumps(parameters_record(model.parameters))
    again = model_from_record(record)
    assert again.parameters == model.parameters
    assert json.loads(record["parameters"])["translational_stiffness_right"] is None  # rigid


def test_zeta_file_options_and_refusals_on_the_command_line(tmp_path):
    (tmp_path / "z.csv").write_text("# measured\nmode_n,zeta\n2,0.015\n1,0.02\n3,0.012\n")
    (tmp_path / "one.txt").write_text("0.03\n")
    (tmp_path / "bad.txt").write_text("# ratios\n0.02\n\n1.5\n")
    (tmp_path / "beam.toml").write_text(
        '[model]\nzeta-file = "z.csv"\nstepped-patches = true\nadded-mass = "5g"\nmodes = 4\n'
    )

    def zeta_of(*args):
        result = run_cli("model", "--modes", "4", *args, "-o", "m.h5", cwd=tmp_path)
        assert result.returncode == 0, result.stderr.decode()
        with h5py.File(tmp_path / "m.h5") as h5:
            return json.loads(h5["model"].attrs["parameters"]), h5["model/zeta"][()]

    parameters, zeta = zeta_of("--zeta-file", "z.csv")
    assert parameters["zeta"] == [0.02, 0.015, 0.012]  # values, not the path
    np.testing.assert_array_equal(zeta, [0.02, 0.015, 0.012, 0.01])
    np.testing.assert_array_equal(zeta_of("--zeta-file", "one.txt")[1], [0.03, 0.01, 0.01, 0.01])
    parameters, _ = zeta_of("--config", "beam.toml")
    assert parameters["stepped_patches"] and parameters["added_mass"] == 0.005
    for args, status, fragment in (
        (["--zeta-file", "bad.txt"], 1, "bad.txt line 4: damping ratio 1.5"),
        (["--zeta-file", "nothere.txt"], 1, "nothere.txt: no such file"),
        (["--zeta-file", "z.csv", "--zeta", "0.01"], 2, "--zeta-file"),
        (["--added-mass", "2g", "--added-mass-at", "40in"], 2, "--added-mass-at"),
        (["--translational-stiffness-left", "0", "--translational-stiffness-right", "0"], 2,
         "--translational-stiffness-left"),
    ):  # fmt: skip
        result = run_cli("model", *args, "-o", "x.h5", cwd=tmp_path)
        assert_one_line_error(result, status, fragment)
        assert not (tmp_path / "x.h5").exists()


def test_support_coupling_on_the_command_line_and_in_toml(tmp_path):
    (tmp_path / "beam.toml").write_text("[model]\nsupport-coupling = 7.7\nmodes = 3\n")
    result = run_cli("model", "--config", "beam.toml", "-o", "m.h5", cwd=tmp_path)
    assert result.returncode == 0, result.stderr.decode()
    with h5py.File(tmp_path / "m.h5") as h5:
        assert json.loads(h5["model"].attrs["parameters"])["support_coupling"] == 7.7
        freq_hz = h5["model/freq_hz"][()]
    expected = build_model(BeamParameters(modes=3, support_coupling=7.7)).freq_hz
    np.testing.assert_array_equal(freq_hz, expected)
    for value, fragment in (("-1", "must be >= 0"), ("1e4", "10000 N m/rad exceeds E b h^3 / L")):
        result = run_cli("model", "--support-coupling", value, "-o", "x.h5", cwd=tmp_path)
        assert_one_line_error(result, 2, f"Error: --support-coupling: {fragment}")
        assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize(
    "field, text, value",
    [
        ("youngs", "68.9GPa", 68.9e9),
        ("density", "2.7g/cm^3", 2700.0),
        ("patch_youngs", "66GPa", 66e9),
        ("bridge_volts", "500mV", 0.5),
        ("smoothing_hz", "5kHz", 5000.0),
        ("translational_stiffness_left", "2kN/m", 2000.0),
        ("added_mass", "12g", 0.012),
        ("actuator_at", "6in", 0.1524),
    ],
)
def test_a_field_typed_with_its_unit_parses_as_the_model_option_takes_it(field, text, value):
    from ppftool.model_options import parse_field

    assert parse_field(field, text, "start") == pytest.approx(value, rel=1e-12)
