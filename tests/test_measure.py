"""The simulated FRF test against the analytic FRF, scipy's estimators and the physics of coherence.

Two kinds of plant: a synthetic 20-mode thesis-like pinned beam in modal form (sine modes,
f_n = 8.30 n^2 Hz, the thesis's damping, a collocated patch/bridge pair, so every residue is
positive) with an elastically-supported-like variant (frequencies shifted up, a feedthrough),
and the real analytic model (``ppftool.model``), default and on rotational springs.
"""

from dataclasses import replace

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from ppftool.errors import DataError, ParameterError
from ppftool.measure import MeasureSettings, measure_frf
from ppftool.model import THESIS_ZETA, BeamParameters, build_model
from ppftool.numerics.statespace import frequency_response, transmission_zeros, upper_half
from ppftool.numerics.system import System

#: `measured` is a default measurement (800 s, records kept) of each plant, used by several
#: tests: one pytest worker runs them all (`--dist loadgroup`), so that each is made once.
pytestmark = pytest.mark.xdist_group("measure")

BEAM_LENGTH_IN = 37.0


def pinned_beam(shift=0.0, feedthrough=0.0):
    """A modal 20-mode beam: wavenumbers (n + shift) pi / L, the patch pair at 5.5-6.5 in.

    ``shift = 0`` is the pinned beam (8.30 n^2 Hz); ``shift > 0`` moves every mode up as
    rotational restraint at the supports does. The sensor averages the curvature over the patch,
    so ``c_n`` is proportional to ``b_n`` and every control->sensor residue is positive.
    """
    n = np.arange(1, 21) + shift
    omega = 2 * np.pi * 8.30 * n**2
    zeta = np.full(n.size, 0.01)
    zeta[: len(THESIS_ZETA)] = THESIS_ZETA

    def slope_change(a_in, b_in):
        a, b = a_in / BEAM_LENGTH_IN, b_in / BEAM_LENGTH_IN
        return n * np.pi * (np.cos(n * np.pi * b) - np.cos(n * np.pi * a))

    control = slope_change(5.5, 6.5)
    disturbance = slope_change(BEAM_LENGTH_IN - 14.5, BEAM_LENGTH_IN - 13.5)
    k = 2 * np.arange(n.size)
    A = np.zeros((2 * n.size, 2 * n.size))
    B = np.zeros((2 * n.size, 2))
    C = np.zeros((1, 2 * n.size))
    A[k, k + 1] = 1.0
    A[k + 1, k] = -(omega**2)
    A[k + 1, k + 1] = -2 * zeta * omega
    B[k + 1, 0] = control * omega[0] ** 2
    B[k + 1, 1] = disturbance * omega[0] ** 2
    C[0, k] = 0.25 * control  # about 0.2 V RMS at the sensor for 1 V RMS in
    return A, B, C, np.array([[feedthrough, 0.0]])


PLANTS = {
    "pinned": lambda: pinned_beam(),
    "elastic-like": lambda: pinned_beam(shift=0.25, feedthrough=0.05),
    "model-default": lambda: _model_plant(BeamParameters()),
    "model-springs": lambda: _model_plant(BeamParameters(support_stiffness=50.0)),
}


def _model_plant(params):
    m = build_model(params)
    return m.A, m.B, m.C, m.D


@pytest.fixture(scope="module", params=sorted(PLANTS))
def measured(request):
    """(plant, default measurement with the records kept) for each plant."""
    plant = PLANTS[request.param]()
    return plant, measure_frf(plant, MeasureSettings(save_time=True))


@pytest.fixture(scope="module")
def pinned():
    return pinned_beam()


def analytic(plant, freq_hz):
    return frequency_response(*plant, freq_hz)[:, 0, 0]


def resonances_hz(plant, fmax):
    f = np.abs(upper_half(np.linalg.eigvals(plant[0]))) / (2 * np.pi)
    return f[f < fmax]


def line_at(result, freq_hz):
    return int(np.argmin(np.abs(result.freq_hz - freq_hz)))


def spectra(result):
    """Pxx, Pyy, Pxy re-estimated from the saved records with scipy, on the result's lines."""
    kw = dict(
        fs=result.fs,
        window=result.window,
        nperseg=result.nperseg,
        noverlap=result.noverlap,
        detrend=False,
    )
    f, pxx = scipy.signal.welch(result.x, **kw)
    _, pyy = scipy.signal.welch(result.y, **kw)
    _, pxy = scipy.signal.csd(result.x, result.y, **kw)
    lines = np.isin(f, result.freq_hz)
    assert lines.sum() == result.freq_hz.size
    return pxx[lines], pyy[lines], pxy[lines]


# --- accuracy ---------------------------------------------------------------------------------


def test_frf_within_half_db_and_3_degrees_of_the_model_wherever_coherent(measured):
    plant, r = measured
    band = (r.freq_hz >= 5) & (r.freq_hz <= 0.4 * r.fs)
    coherent = band & (r.coherence > 0.98)
    assert coherent.sum() > 0.9 * band.sum()  # the criterion covers nearly the whole band
    ratio = r.H[coherent] / analytic(plant, r.freq_hz[coherent])
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.5
    assert np.max(np.abs(np.angle(ratio, deg=True))) < 3.0


def test_default_resolution_puts_several_lines_in_the_lightest_modes_band():
    s = MeasureSettings()
    df = s.fs / s.nperseg
    assert 2 * 0.003 * 298.8 / df > 90  # mode 6, the lightest damped
    assert 2 * 0.0078 * 33.2 / df > 25  # mode 2
    assert 2 * 0.01 * 8.3 / df > 8  # mode 1, the narrowest band


@pytest.mark.parametrize("excitation", ["multisine", "chirp"])
def test_periodic_excitation_is_leakage_free_and_exact_without_noise(pinned, excitation):
    s = MeasureSettings(excitation=excitation, noise=0.0, adc_bits=0, nperseg=10240, duration=50)
    r = measure_frf(pinned, s)
    assert (r.window, r.noverlap) == ("boxcar", 0)
    np.testing.assert_allclose(r.H, analytic(pinned, r.freq_hz), rtol=1e-5)
    assert r.coherence.min() > 1 - 1e-9


def test_thesis_grid_is_biased_at_mode_2_and_the_coherence_says_so():
    model = build_model()
    r = measure_frf(
        (model.A, model.B, model.C, model.D), MeasureSettings(nperseg=5120, duration=100)
    )
    i = line_at(r, model.freq_hz[1])
    true_peak = np.abs(model.frf([model.freq_hz[1]])[0, 0])
    assert 20 * np.log10(np.abs(r.H[i]) / true_peak) < -2.0
    assert r.coherence[i] < 0.8


# --- coherence ----------------------------------------------------------------------------------


def test_coherence_is_near_one_on_resonances(measured):
    plant, r = measured
    f = resonances_hz(plant, r.freq_hz[-1])
    coherence = np.array([r.coherence[line_at(r, fn)] for fn in f])
    assert coherence[0] > 0.97  # mode 1: the narrowest band (0.17 Hz), leakage shows first
    assert np.all(coherence[1:] > 0.99)


def test_coherence_dips_at_anti_resonances(pinned):
    r = measure_frf(pinned, MeasureSettings(noise=0.03))
    poles = resonances_hz(pinned, r.freq_hz[-1])
    A, B, C, D = pinned
    zeros = np.abs(upper_half(transmission_zeros(A, B[:, :1], C, D[:, :1]))) / (2 * np.pi)
    checked = 0
    for fz in zeros[(zeros > 5) & (zeros < poles[-1])]:
        if np.min(np.abs(poles - fz)) < 0.01 * fz:
            continue  # mode 6's zero almost cancels its pole: no anti-resonance to see
        below, above = poles[poles < fz].max(), poles[poles > fz].min()
        dip = r.coherence[line_at(r, fz)]
        assert dip < r.coherence[line_at(r, below)] - 0.02
        assert dip < r.coherence[line_at(r, above)] - 0.02
        checked += 1
    assert checked >= 7


def test_coherence_falls_when_noise_rises(pinned):
    means = [
        measure_frf(
            pinned, MeasureSettings(noise=noise, duration=100, nperseg=16384)
        ).coherence.mean()
        for noise in (1e-4, 1e-3, 1e-2, 3e-2, 1e-1)
    ]
    assert np.all(np.diff(means) < 0)
    assert means[0] > 0.999 and means[-1] < 0.7


def test_coherence_is_exactly_scipys_on_the_saved_records(measured):
    _, r = measured
    f, expected = scipy.signal.coherence(
        r.x, r.y, fs=r.fs, window=r.window, nperseg=r.nperseg, noverlap=r.noverlap, detrend=False
    )
    np.testing.assert_array_equal(r.coherence, expected[np.isin(f, r.freq_hz)])


# --- re-estimation and conventions ------------------------------------------------------------


def test_h1_re_estimated_from_the_saved_records_with_scipy(measured):
    _, r = measured
    pxx, _, pxy = spectra(r)
    np.testing.assert_allclose(r.H, pxy / pxx, rtol=1e-12, atol=0)


@pytest.mark.parametrize("excitation", ["random", "multisine"])
def test_h2_re_estimated_from_the_saved_records_and_h1_is_coherence_times_h2(pinned, excitation):
    s = MeasureSettings(excitation=excitation, estimator="H2", duration=60, nperseg=8192)
    r2 = measure_frf(pinned, replace(s, save_time=True))
    _, pyy, pxy = spectra(r2)
    np.testing.assert_allclose(r2.H, pyy / np.conj(pxy), rtol=1e-12, atol=0)
    r1 = measure_frf(pinned, replace(s, estimator="H1"))
    np.testing.assert_allclose(r1.H, r2.coherence * r2.H, rtol=1e-12, atol=0)


def test_drive_point_phase_lies_between_minus_180_and_0_on_resonances(pinned):
    # positive residues (collocated, same-sign b and c): Im H < 0, so H1 must be Y/X, not X/Y
    r = measure_frf(pinned)
    for fn in resonances_hz(pinned, r.freq_hz[-1]):
        assert -180 < np.angle(r.H[line_at(r, fn)], deg=True) < 0


def test_model_drive_point_phase_has_the_sign_of_its_residues():
    # the model's negative d31 makes every residue negative: the phase lies in (0, 180) instead
    model = build_model()
    assert np.all(model.b_control * model.c_sensor < 0)
    r = measure_frf((model.A, model.B, model.C, model.D))
    for fn in model.freq_hz[model.freq_hz < r.freq_hz[-1]]:
        assert 0 < np.angle(r.H[line_at(r, fn)], deg=True) < 180


def test_lines_and_metadata():
    s = MeasureSettings()
    r = measure_frf(pinned_beam(), s)
    df = s.fs / s.nperseg
    np.testing.assert_allclose(r.freq_hz, df * np.arange(1, r.freq_hz.size + 1))
    assert r.freq_hz[-1] <= 0.4 * s.fs < r.freq_hz[-1] + df
    assert (r.fs, r.nperseg, r.noverlap, r.window) == (2500.0, 131072, 65536, "hann")
    assert (r.estimator, r.excitation, r.n_averages) == ("H1", "random", 29)
    assert r.x is None and r.y is None and r.clipped_fraction == 0.0


def test_excitation_rms_is_the_voltage_at_the_input(measured):
    _, r = measured
    # x is that voltage after the analyzer's anti-aliasing filter, which trims the band's top
    assert 0.95 < np.std(r.x) < 1.0


def test_response_is_quantized_on_the_thesis_adc_step(measured):
    _, r = measured
    step = 20 / 4096 / 3.005
    codes = r.y / step
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-6)


# --- determinism, progress ----------------------------------------------------------------------


def test_same_seed_gives_the_same_numbers_bit_for_bit(pinned):
    s = MeasureSettings(duration=60, nperseg=8192, save_time=True)
    a, b = measure_frf(pinned, s), measure_frf(pinned, s)
    for name in ("H", "coherence", "x", "y"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = measure_frf(pinned, replace(s, seed=s.seed + 1))
    assert not np.array_equal(a.y, c.y)


def test_progress_reports_increasing_fractions_up_to_one(pinned):
    seen = []
    measure_frf(pinned, MeasureSettings(duration=100), progress=seen.append)
    assert len(seen) > 3
    assert np.all(np.diff(seen) >= 0) and seen[-1] == 1.0 and 0 <= seen[0]


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "parameter"),
    [
        (dict(fs=2000.0, fmax=1000.0), "fs"),
        (dict(fs=0.0), "fs"),
        (dict(fmax=-5.0), "fmax"),
        (dict(nperseg=10**7), "nperseg"),
        (dict(nperseg=4096.5), "nperseg"),
        (dict(nperseg=16, fmax=100.0), "nperseg"),  # 156 Hz lines: none below 100 Hz
        (dict(duration=0.0), "duration"),
        (dict(duration=-1.0), "duration"),
        (dict(duration=float("nan")), "duration"),
        (dict(excitation_rms=0.0), "excitation_rms"),
        (dict(excitation_rms=-1.0), "excitation_rms"),
        (dict(noise=-1e-3), "noise"),
        (dict(overlap=1.0), "overlap"),
        (dict(overlap=-0.1), "overlap"),
        (dict(estimator="H3"), "estimator"),
        (dict(excitation="sine"), "excitation"),
        (dict(adc_bits=1), "adc_bits"),
        (dict(adc_bits=12.0), "adc_bits"),
        (dict(adc_range_v=0.0), "adc_range_v"),
        (dict(adc_gain=-3.0), "adc_gain"),
        (dict(window="nonesuch"), "window"),
        (dict(seed=-1), "seed"),
        (dict(oversample=0), "oversample"),
    ],
)
def test_bad_settings_raise_parameter_error_naming_the_field(pinned, changes, parameter):
    with pytest.raises(ParameterError) as info:
        measure_frf(pinned, replace(MeasureSettings(), **changes))
    assert info.value.parameter == parameter
    assert str(info.value).startswith(f"{parameter}: ")


def test_an_overloaded_adc_is_an_error_naming_the_excitation_level(pinned):
    with pytest.raises(ParameterError, match="overloads the ADC") as info:
        measure_frf(pinned, MeasureSettings(excitation_rms=20.0, duration=30, nperseg=8192))
    assert info.value.parameter == "excitation_rms"
    # an ideal channel does not clip
    r = measure_frf(
        pinned, MeasureSettings(excitation_rms=20.0, duration=30, nperseg=8192, adc_bits=0)
    )
    assert r.clipped_fraction == 0.0


def test_an_unstable_plant_is_a_data_error():
    A = np.array([[0.0, 1.0], [-100.0, 0.1]])
    with pytest.raises(DataError, match="stable"):
        measure_frf((A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]))


def test_inconsistent_matrices_are_a_parameter_error_naming_the_plant(pinned):
    A, B, C, D = pinned
    with pytest.raises(ParameterError, match="needs A") as info:
        measure_frf((A, B[:-1], C, D))
    assert info.value.parameter == "plant"
    with pytest.raises(ParameterError, match="continuous") as info:
        measure_frf(System(A, B, C, D, dt=1e-3))
    assert info.value.parameter == "plant"


def test_a_control_statespace_a_system_and_matrices_measure_the_same(pinned):
    s = MeasureSettings(duration=20, nperseg=8192, fmax=400.0)
    reference = measure_frf(pinned, s)
    for plant in (control.ss(*pinned), System(*pinned), scipy.signal.StateSpace(*pinned)):
        np.testing.assert_allclose(measure_frf(plant, s).H, reference.H, rtol=1e-12)


def test_a_defective_plant_is_a_data_error():
    A = np.array([[-1.0, 1.0], [0.0, -1.0]])  # a double pole with one eigenvector
    with pytest.raises(DataError, match="defective"):
        measure_frf((A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]))
