"""The ``update`` stage (``ppftool.update`` and its parts, ``ppftool.cli.update``): beams the
tests build with random parameters, measured and identified, are fitted back to the truth within
the reported uncertainty; what the data cannot fix is said; the standard deviations match a
Monte-Carlo and a central-difference covariance written here; pairing, errors, show and the
schema."""

import json

import h5py
import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from ppftool.model import BeamParameters, build_model
from ppftool.stagefile import read_stage_file
from ppftool.update import UpdateSettings, update_model
from ppftool.update_pairing import Measurement, frequency_measurement, monotone_pairs

MODES = 8
RNG_SEED = 18


def _truths():
    """Three beams with E, rho, the support stiffness and the control patch's centre drawn at
    random (the sensor follows the patch, as ``model`` derives it); the third with a spring of
    its own at each end and an added mass, also random (the general beam, 5x slower to build:
    one such beam keeps the test near 10 s)."""
    rng = np.random.default_rng(RNG_SEED)
    beams = [
        {
            "youngs": rng.uniform(65e9, 75e9),
            "density": rng.uniform(2600, 2800),
            "support-stiffness": rng.uniform(20, 200),
            "actuator-at": rng.uniform(0.12, 0.20),
        }
        for _ in range(3)
    ]
    stiffness = beams[2].pop("support-stiffness")
    beams[2].update(
        {
            "support-stiffness-left": stiffness,
            "support-stiffness-right": rng.uniform(20, 200),
            "added-mass": rng.uniform(0.02, 0.06),
            "added-mass-at": rng.uniform(0.4, 0.7),
        }
    )
    return beams


def _fit_and_start(truth: dict) -> tuple[str, list]:
    """``--fit`` and ``--start`` for a beam: every parameter drawn but E and rho separately
    (their ratio). The nominal model starts every fit: the default beam but for its density,
    which an engineer weighs (the poles and zeros fix only E / rho and each spring against EI,
    so a wrong density biases the springs by as much). The general beam's fit also starts its
    springs, mass and positions off the truth (by 30 % and 20 %, 15 %, 5 mm and 3 cm): an added
    mass's position has local minima along the beam, and each fit there costs seconds (so from
    that start alone, --no-restarts)."""
    names = ["youngs/density", *(name for name in truth if name not in ("youngs", "density"))]
    if "added-mass" not in truth:
        return ",".join(names), []
    off = {"actuator-at": 0.005, "added-mass-at": -0.03}
    scale = {"support-stiffness-left": 1.3, "support-stiffness-right": 0.8, "added-mass": 1.15}
    start = [
        f"{name}={truth[name] * scale.get(name, 1) + off.get(name, 0):.6g}" for name in names[1:]
    ]
    return ",".join(names), ["--start", ",".join(start), "--no-restarts"]


@pytest.fixture(scope="module")
def pipelines(tmp_path_factory):
    """Each random beam through model | measure | identify | update, from a nominal model of
    the default beam with the truth's (weighed) density: (truth, update file)."""
    folder = tmp_path_factory.mktemp("update")
    out = []
    for k, truth in enumerate(_truths()):
        options = [x for name, value in truth.items() for x in (f"--{name}", value)]
        fit, start = _fit_and_start(truth)
        steps = (
            ("model", "--modes", MODES, *options, "-o", f"t{k}.h5"),
            ("measure", f"t{k}.h5", "--duration", 20, "--nperseg", 8192, "-q", "-o", f"f{k}.h5"),
            ("identify", f"f{k}.h5", "-q", "-o", f"i{k}.h5"),
            ("model", "--modes", MODES, "--density", truth["density"], "-o", f"n{k}.h5"),
            ("update", f"i{k}.h5", "--model", f"n{k}.h5", "--fit", fit, "--use", "poles,zeros",
             *start, "-o", f"u{k}.h5"),
        )  # fmt: skip
        for step in steps:
            result = run_cli(*step, cwd=folder)
            assert result.returncode == 0, (step, result.stderr.decode())
        out.append((truth, folder / f"u{k}.h5"))
    return out


def _update_group(path):
    return read_stage_file(str(path)).groups["model"]["update"]


POSITION_TOLERANCE_M = 2e-3


def _tolerance(name: str, truth: float) -> float:
    """The done-when's bounds: 2 mm for a position, 10 % for a spring (and the added mass),
    0.5 % for E / rho."""
    if name.endswith("-at"):
        return POSITION_TOLERANCE_M
    return (0.10 if "stiffness" in name or name == "added-mass" else 0.005) * truth


def test_random_beams_measured_and_identified_fit_back_to_the_truth(pipelines):
    for truth, path in pipelines:
        update = _update_group(path)
        expected = {**truth, "youngs/density": truth["youngs"] / truth["density"]}
        assert update["identifiable"].all(), update["notes"]
        for name, value, std in zip(update["names"], update["value"], update["std"]):
            error = value - expected[name]
            assert abs(error) <= 3 * std, (name, value, expected[name], std)
            assert abs(error) <= _tolerance(name, expected[name]), (name, value, expected[name])
        # the updated /model is the model of the fitted parameters, the measurement kept
        stored = read_stage_file(str(path))
        assert stored.stages == ["model", "measure", "identify"]
        params = json.loads(stored.groups["model"]["parameters"])
        names = update["names"].tolist()
        assert (
            params["sensor_at"]
            == params["actuator_at"]
            == update["value"][names.index("actuator-at")]
        )


def test_e_and_rho_from_the_poles_alone_are_not_identifiable_and_the_ratio_is_named(tmp_path):
    truth = build_model(BeamParameters(modes=MODES, youngs=72e9))
    model = run_cli("model", "--modes", MODES, "-o", tmp_path / "m.h5")
    assert model.returncode == 0
    listed = ",".join(f"{f:.12g}" for f in truth.freq_hz)
    result = run_cli(
        "update", tmp_path / "m.h5", "--fit", "youngs,density,adc-gain",
        "--frequencies", listed, "-o", tmp_path / "u.h5",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr.decode()
    err = result.stderr.decode()
    assert "only their ratio (youngs/density is identifiable" in err
    assert "adc-gain: the data do not depend on it" in err
    shown = run_cli("show", tmp_path / "u.h5", "--json")
    parameters = json.loads(shown.stdout)["model"]["update"]["parameters"]
    assert [p["identifiable"] for p in parameters] == [False, False, False]
    assert [p["std"] for p in parameters] == [None, None, None]
    assert [p["value"] for p in parameters] == [p["before"] for p in parameters]
    assert "not identifiable from this data" in run_cli("show", tmp_path / "u.h5").stdout.decode()


TRUTH = {"youngs": 71.3e9, "support_stiffness": 63.0}
NOMINAL = BeamParameters(modes=MODES, support_stiffness=40.0)


def _fit_frequencies(freq_hz, std_percent=0.5):
    return update_model(
        NOMINAL,
        frequency_measurement(freq_hz, std_percent),
        UpdateSettings(fit="youngs/density,support-stiffness"),
    )


@pytest.fixture(scope="module")
def exact():
    """The exact frequencies of a beam (from build_model itself), and their fit."""
    truth = build_model(BeamParameters(modes=MODES, **TRUTH))
    return truth.freq_hz, _fit_frequencies(truth.freq_hz)


def test_exact_frequencies_give_back_the_truth(exact):
    _, result = exact
    ratio, stiffness = (p.value for p in result.parameters)
    assert ratio == pytest.approx(TRUTH["youngs"] / 2700, rel=1e-6)
    assert stiffness == pytest.approx(TRUTH["support_stiffness"], rel=1e-6)
    assert result.chi_square < 1e-6 and not result.covariance_scaled
    assert np.abs(result.poles.residual_hz).max() < 1e-6


def test_zeros_and_the_dc_gain_fix_the_patch_position_and_d31_exactly():
    # the poles do not depend on the (massless) patch's place nor on d31: the zeros and the DC
    # gain do; exact zeros and gain of the truth give it back, d31 negative (log of |d31|)
    truth = build_model(BeamParameters(modes=MODES, actuator_at=0.17, d31=-210e-12, **TRUTH))
    zeros_hz = np.sort(np.abs(truth.zeros())) / (2 * np.pi)
    measurement = Measurement(
        "identify",
        truth.freq_hz,
        truth.freq_hz * 1e-4,
        np.sign(truth.b_control * truth.c_sensor),
        zeros_hz,
        zeros_hz * 1e-4,
        dc_gain=float(truth.dc_gain()[0]),
        feedthrough=float(truth.D[0, 0]),
    )
    settings = UpdateSettings(
        fit="youngs/density,support-stiffness,actuator-at,d31",
        use=("poles", "zeros", "dc", "feedthrough"),
    )
    result = update_model(NOMINAL, measurement, settings)
    values = [p.value for p in result.parameters]
    expected = [TRUTH["youngs"] / 2700, TRUTH["support_stiffness"], 0.17, -210e-12]
    np.testing.assert_allclose(values, expected, rtol=1e-6)
    assert [p.identifiable for p in result.parameters] == [True] * 4
    assert set(result.gains) == {"dc", "feedthrough"}
    assert result.gains["dc"][2] == pytest.approx(result.gains["dc"][0], rel=1e-9)
    without = update_model(NOMINAL, measurement, UpdateSettings(fit="actuator-at,d31"))
    assert [p.identifiable for p in without.parameters] == [False, False]


def _central_difference_covariance(freq_hz, std_percent=0.5):
    """The standard deviations of E/rho and K and their correlation, from a central-difference
    Jacobian in log(E/rho) and log(K) of the weighted frequency residuals at the truth, written
    here (not the stage's)."""
    sigma = freq_hz * std_percent / 100
    base = np.log([TRUTH["youngs"] / 2700, TRUTH["support_stiffness"]])
    columns = []
    for k in range(2):
        step = np.zeros(2)
        step[k] = 1e-5
        plus, minus = (
            build_model(
                BeamParameters(
                    modes=MODES, youngs=np.exp(t[0]) * 2700, support_stiffness=np.exp(t[1])
                )
            ).freq_hz
            for t in (base + step, base - step)
        )
        columns.append((plus - minus) / 2e-5 / sigma)
    jac = np.array(columns).T
    cov = np.linalg.inv(jac.T @ jac)
    std = np.sqrt(np.diag(cov))
    return std * np.exp(base), cov[0, 1] / std[0] / std[1]


def test_reported_std_and_correlation_are_the_central_difference_covariance(exact):
    freq_hz, result = exact
    std, correlation = _central_difference_covariance(freq_hz)
    np.testing.assert_allclose([p.std for p in result.parameters], std, rtol=1e-3)
    assert result.correlation[0, 1] == pytest.approx(correlation, abs=1e-4)
    assert abs(correlation) > 0.1  # E/rho and K trade off: a correlation worth checking


def test_reported_std_matches_the_scatter_of_fits_to_noisy_frequencies(exact):
    freq_hz, result = exact
    rng = np.random.default_rng(7)
    fitted = [
        [
            p.value
            for p in _fit_frequencies(freq_hz * (1 + 0.005 * rng.standard_normal(MODES))).parameters
        ]
        for _ in range(20)
    ]
    scatter = np.std(fitted, axis=0, ddof=1)
    reported = np.array([p.std for p in result.parameters])
    assert np.all(scatter / reported < 1.5) and np.all(scatter / reported > 1 / 1.5), (
        scatter / reported
    )


def test_pairing_skips_a_missing_mode_and_extra_model_modes_and_refuses_a_sign_mismatch():
    model = 8.3 * np.arange(1, 9) ** 2 * 1.03  # 3 % high: the common scale takes it out
    measured = 8.3 * np.array([1, 4, 16, 25, 36])  # mode 3 missing, modes 7, 8 not measured
    assert monotone_pairs(measured, model).tolist() == [0, 1, 3, 4, 5]
    signs = np.ones(8)
    signs[2] = -1  # model mode 3 of the other sign: measured mode 2 (9 x 8.3 Hz) is refused it
    paired = monotone_pairs(8.3 * np.array([1, 9, 16]), model, 0.15, np.ones(3), signs)
    assert paired.tolist() == [0, -1, 3]


def test_a_missing_measured_mode_is_stated_in_the_record_and_show(exact, tmp_path):
    freq_hz, _ = exact
    run_cli("model", "--modes", MODES, "--support-stiffness", 40, "-o", tmp_path / "m.h5")
    listed = ",".join(f"{f:.12g}" for k, f in enumerate(freq_hz[:6]) if k != 2)
    result = run_cli(
        "update", tmp_path / "m.h5", "--fit", "youngs/density,support-stiffness",
        "--frequencies", listed, "-o", tmp_path / "u.h5",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr.decode()
    update = json.loads(run_cli("show", tmp_path / "u.h5", "--json").stdout)["model"]["update"]
    assert [row["model_mode"] for row in update["modes"]] == [1, 2, 4, 5, 6]
    assert update["unpaired_model_modes"] == [3, 7, 8]
    assert len(update["residual_hz"]) == 5 and max(map(abs, update["residual_hz"])) < 1e-5
    assert set(update) >= {"parameters", "residual_hz", "correlation", "chi_square", "notes"}
    assert [set(p) for p in update["parameters"]] == [
        {"name", "before", "value", "std", "identifiable"}
    ] * 2
    text = run_cli("show", tmp_path / "u.h5").stdout.decode()
    assert "model modes no measured mode pairs with: 3, 7, 8" in text


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    """A 4-mode beam, its measurement and identification, and an imported plant."""
    folder = tmp_path_factory.mktemp("update_errors")
    for step in (
        ("model", "--modes", 4, "-o", "m.h5"),
        ("measure", "m.h5", "--duration", 10, "--nperseg", 4096, "-q", "-o", "f.h5"),
        ("identify", "f.h5", "-q", "-o", "i.h5"),
        ("export", "m.h5", "--what", "model", "-o", "plant.mat"),
        ("import", "plant", "plant.mat", "-o", "imported.h5"),
    ):
        result = run_cli(*step, cwd=folder)
        assert result.returncode == 0, (step, result.stderr.decode())
    return folder


ONE_RATIO = ("--fit", "youngs/density")
BAD_INPUT = [
    (("i.h5", "--fit", "youngs,stiffness"), 2, "--fit: unknown parameter 'stiffness' (known: "),
    (("m.h5", *ONE_RATIO), 1, "update needs /identify (made by 'ppftool identify') or --freq"),
    (("imported.h5", *ONE_RATIO, "--frequencies", "8,33"), 1, "imported plant"),
    (
        ("m.h5", "--fit", "youngs/density,support-stiffness", "--frequencies", "8.3"),
        1,
        "fewer than the 2 parameters",
    ),
    (("i.h5", *ONE_RATIO, "--use", "poles,phase"), 2, "--use: unknown data 'phase'"),
    (("m.h5", *ONE_RATIO, "--frequencies", "8.3", "--use", "zeros"), 2, "--use: zeros needs"),
]
"""Bad options and files: the arguments, the exit status and what the message says."""


@pytest.mark.parametrize("args, status, fragment", BAD_INPUT)
def test_bad_input_is_one_line_and_writes_nothing(small_files, args, status, fragment):
    result = run_cli("update", *args, "-o", "out.h5", cwd=small_files)
    assert_one_line_error(result, status, fragment)
    assert not (small_files / "out.h5").exists()


def test_a_fit_that_does_not_converge_is_refused(small_files, monkeypatch):
    import scipy.optimize

    real = scipy.optimize.least_squares

    def stopped(*args, **kwargs):
        return real(*args, **{**kwargs, "max_nfev": 1})

    monkeypatch.setattr(scipy.optimize, "least_squares", stopped)
    result = run_cli("update", "i.h5", "--fit", "youngs/density", "-o", "out.h5", cwd=small_files)
    assert_one_line_error(result, 1, "the fit did not converge")
    assert not (small_files / "out.h5").exists()


def test_another_nominal_model_and_the_groups_after_model_are_dropped(small_files):
    design = run_cli("design", "i.h5", "--target", 33, "-q", "-o", "d.h5", cwd=small_files)
    assert design.returncode == 0, design.stderr.decode()
    run_cli("model", "--modes", 4, "--youngs", "66GPa", "-o", "nominal.h5", cwd=small_files)
    result = run_cli(
        "update", "d.h5", "--fit", "youngs/density", "--model", "nominal.h5", "-o", "u.h5",
        cwd=small_files,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr.decode()
    assert "update: dropped /design: computed from the old /model" in result.stderr.decode()
    update = _update_group(small_files / "u.h5")
    assert update["before"][0] == pytest.approx(66e9 / 2700)
    assert update["value"][0] == pytest.approx(70e9 / 2700, rel=1e-3)


def test_a_damaged_update_group_is_refused_on_read(small_files, tmp_path):
    result = run_cli(
        "update", "i.h5", "--fit", "youngs/density", "-o", tmp_path / "u.h5", cwd=small_files
    )
    assert result.returncode == 0, result.stderr.decode()
    with h5py.File(tmp_path / "u.h5", "r+") as h5:
        del h5["model/update/std"]
        h5["model/update/std"] = np.zeros(3)
    result = run_cli("show", tmp_path / "u.h5")
    assert_one_line_error(result, 1, "/model/update/std: shape (3,), expected (U,) with U = 1")


def _exact(truth: BeamParameters, relative_std: float = 1e-4) -> Measurement:
    """The truth's own poles, residue signs and zeros, each known to ``relative_std``."""
    model = build_model(truth)
    zeros_hz = np.sort(np.abs(model.zeros())) / (2 * np.pi)
    return Measurement(
        "identify",
        model.freq_hz,
        model.freq_hz * relative_std,
        np.sign(model.b_control * model.c_sensor),
        zeros_hz,
        zeros_hz * relative_std,
    )


def test_unequal_end_springs_are_found_from_the_nominal_s_equal_ones():
    # the poles fix only the springs' joint effect (a curved valley in log kL, log kR); the
    # zeros of the patch near the left end tell the ends apart. The fit from the nominal (both
    # at kappa = 1) must follow the valley to the truth: with least_squares' default sqrt(eps)
    # difference step it stopped halfway (xtol), at many times the chi-square
    truth = BeamParameters(modes=MODES, support_stiffness_left=3.0, support_stiffness_right=8.0)
    settings = UpdateSettings(
        fit="support-stiffness-left,support-stiffness-right", use=("poles", "zeros"), restarts=False
    )
    result = update_model(BeamParameters(modes=MODES), _exact(truth), settings)
    values = [p.value for p in result.parameters]
    np.testing.assert_allclose(values, [3.0, 8.0], rtol=1e-4)


def test_a_mirror_image_that_fits_as_well_keeps_the_given_start_s_side_and_says_so():
    # equal springs: the beam with its (collocated) patch at x and at L - x has the same poles
    # and zeros; from a start on the left, the answer is the left one, and the tie is stated
    truth = BeamParameters(modes=MODES, actuator_at=0.17, support_stiffness=40.0)
    settings = UpdateSettings(fit="actuator-at", use=("poles", "zeros"))
    result = update_model(
        BeamParameters(modes=MODES, support_stiffness=40.0), _exact(truth), settings
    )
    assert result.parameters[0].value == pytest.approx(0.17, rel=1e-6)
    assert any("mirror image" in note for note in result.notes)
    alone = update_model(
        BeamParameters(modes=MODES, support_stiffness=40.0),
        _exact(truth),
        UpdateSettings(fit="actuator-at", use=("poles", "zeros"), restarts=False),
    )
    assert alone.parameters[0].value == pytest.approx(0.17, rel=1e-6)
    assert not any("starts" in note for note in alone.notes)


TABLE_6_1_HZ = (31.7, 73.4, 127.9, 200.7, 287.2)
MODE_1_HZ = 9.45


def test_the_thesis_measured_beam_is_what_update_fits_to_the_measured_modes():
    import tomllib
    from pathlib import Path

    from ppftool.update_pairing import frequency_measurement

    toml = Path(__file__).parent.parent / "examples" / "thesis_measured.toml"
    table = tomllib.loads(toml.read_text())["model"]
    measured = build_model(BeamParameters.from_options({**table, "modes": MODES}))
    # the five Table 6.1 poles (beam modes 2-6) within 1 % each, mode 1 too
    errors = measured.freq_hz[:6] / np.array([MODE_1_HZ, *TABLE_6_1_HZ]) - 1
    assert np.abs(errors).max() < 0.005, errors
    # the file's two fitted values are update's, from the nominal the file's comment names
    nominal = BeamParameters(modes=MODES, youngs=68.9e9, stepped_patches=True)
    settings = UpdateSettings(fit="thickness,support-coupling")
    six = update_model(nominal, frequency_measurement([MODE_1_HZ, *TABLE_6_1_HZ], 0.5), settings)
    thickness, coupling = six.parameters
    assert measured.parameters.thickness == pytest.approx(thickness.value, abs=thickness.std / 10)
    assert measured.parameters.support_coupling == pytest.approx(
        coupling.value, abs=coupling.std / 10
    )
    # fitted to the five poles alone, the same beam, and it predicts mode 1 within 0.1 %
    five = update_model(nominal, frequency_measurement(TABLE_6_1_HZ, 0.5), settings)
    assert five.parameters[0].value == pytest.approx(thickness.value, rel=1e-4)
    assert five.model.freq_hz[0] == pytest.approx(MODE_1_HZ, rel=1e-3)
    # a rotational spring instead of the coupling cannot: mode 2 at least 3 % off
    spring = update_model(
        BeamParameters(modes=MODES),
        frequency_measurement([MODE_1_HZ, *TABLE_6_1_HZ], 0.5),
        UpdateSettings(fit="youngs/density,support-stiffness"),
    )
    assert abs(spring.model.freq_hz[1] / TABLE_6_1_HZ[0] - 1) > 0.03


def test_the_update_figure_of_a_file_without_an_update_names_the_command_that_makes_one(tmp_path):
    assert run_cli("model", "--modes", 3, "-o", "m.h5", cwd=tmp_path).returncode == 0
    result = run_cli("plot", "m.h5", "--kind", "update", "-o", "u.png", cwd=tmp_path)
    assert_one_line_error(
        result, 1, "needs /model/update, which m.h5 lacks (written by 'ppftool update')"
    )
    assert not (tmp_path / "u.png").exists()
