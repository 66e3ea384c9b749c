"""Tests of ``ppftool.identify``: automatic pole/zero peeling, against plants whose truth is known.

Two kinds of FRF are identified. Synthetic ones are built here from the closed form of a pinned
beam driven and sensed by one collocated patch pair (residue of mode n proportional to
``(sin(n pi x_a / L) sin(n pi l_p / 2L))^2 w_n^2 / n^2``, the truncated modes as a static
feedthrough), with complex noise and the coherence it implies, ``g2 = |H|^2 / (|H|^2 + N^2)``,
which dips at the anti-resonances. The others are the project's own pipeline, ``build_model`` then
``measure_frf``. The truth is the plant's state space: its modes, and its transmission zeros from
``ppftool.numerics.statespace``.

Issue 4's accuracy, checked for each: every mode in the band whose peak is a resonance by the
settings' own definition (prominence of the noise-free ``|H|`` at least ``prominence_db``) and
stands at least 10 dB above the noise floor is found; frequencies within 0.1 %, damping within 10 %,
in-band zeros within 0.5 %, every pole within 1 % of a true one, ``fit_error_db`` below 0.5 dB;
within twice those with ten times the noise.
"""

from dataclasses import dataclass

import numpy as np
import pytest
import scipy.signal

from ppftool.errors import DataError, ParameterError
from ppftool.identify import IdentifySettings, identify_modes
from ppftool.numerics.statespace import (
    frequency_response,
    pole_frequency_damping,
    transmission_zeros,
)

THESIS_ZETA = [0.01, 0.0078, 0.0141, 0.0117, 0.0085, 0.0030] + [0.01] * 14
STEEL_ZETA = [0.02, 0.006, 0.012, 0.004, 0.009, 0.015] + [0.01] * 6


@dataclass(frozen=True)
class Plant:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray

    def frf(self, freq_hz):
        return frequency_response(self.A, self.B, self.C, self.D, freq_hz)[:, 0, 0]

    def zero_freq_hz(self):
        z = transmission_zeros(self.A, self.B, self.C, self.D)
        return np.sort(np.abs(z[z.imag > 0])) / (2 * np.pi)


def pinned_beam_plant(f1, zeta, actuator_at, patch_length, gain, weaken=None, tail_modes=4000):
    """A collocated pinned-beam plant: modes ``f1 n^2``, positions as fractions of the span.

    ``weaken`` maps a mode number to a factor on its residue (a mode nearly uncontrollable from
    the patch); the modes beyond the last, up to ``tail_modes``, enter statically through ``D``.
    """
    n_modes = len(zeta)

    def static_share(n):
        shape = np.sin(n * np.pi * actuator_at) * np.sin(n * np.pi * patch_length / 2)
        return gain * (2 * shape) ** 2 / n**2

    n = np.arange(1, n_modes + 1)
    omega = 2 * np.pi * f1 * n**2
    share = static_share(n)
    for mode, factor in (weaken or {}).items():
        share[mode - 1] *= factor
    residue = share * omega**2
    i = 2 * np.arange(n_modes)
    A = np.zeros((2 * n_modes, 2 * n_modes))
    A[i, i + 1] = 1.0
    A[i + 1, i] = -(omega**2)
    A[i + 1, i + 1] = -2 * np.asarray(zeta) * omega
    B = np.zeros((2 * n_modes, 1))
    C = np.zeros((1, 2 * n_modes))
    B[i + 1, 0] = np.sqrt(np.abs(residue))
    C[0, i] = np.sign(residue) * np.sqrt(np.abs(residue))
    D = np.array([[static_share(np.arange(n_modes + 1, tail_modes + 1)).sum()]])
    return Plant(A, B, C, D, omega / (2 * np.pi), np.asarray(zeta, dtype=float))


def thesis_like_plant():
    """The thesis beam's shape: 8.3 n^2 Hz, patch at x/L = 0.162 (near mode 6's node), negative
    DC gain, and mode 1 made ten times weaker (nearly uncontrollable from the control patch)."""
    return pinned_beam_plant(8.3, THESIS_ZETA, 0.162, 0.027, gain=-1.0, weaken={1: 0.1})


def steel_like_plant():
    """Another beam: other frequencies (21.7 n^2 Hz), patch at x/L = 0.23, positive DC gain,
    mode 3 made fifty times weaker."""
    return pinned_beam_plant(21.7, STEEL_ZETA, 0.23, 0.05, gain=2.5, weaken={3: 0.02})


def noisy_frf(plant, fs, nperseg, noise_ratio, seed, n_averages=29):
    """An analyzer-like FRF: lines from fs/nperseg to 0.4 fs, as ``ppftool measure`` returns.

    The noise floor ``N`` is ``noise_ratio`` times the lowest in-band ``|H|``; the H1 error of
    ``n_averages`` averages is complex Gaussian with ``E|e|^2 = N^2 / n``, and the coherence is
    the one that noise implies. Returns ``(freq_hz, H, coherence, noise_floor)``.
    """
    f = np.arange(1, nperseg // 2 + 1) * fs / nperseg
    f = f[f <= 0.4 * fs]
    H = plant.frf(f)
    floor = noise_ratio * np.abs(H).min()
    rng = np.random.default_rng(seed)
    error = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    error *= floor / np.sqrt(2 * n_averages)
    coherence = np.abs(H) ** 2 / (np.abs(H) ** 2 + floor**2)
    return f, H + error, coherence, floor


def required_modes(plant, freq_hz, noise_floor, ident, settings):
    """The true modes issue 4 requires: in the fitted band, a peak of the noise-free |H| of at
    least ``prominence_db``, standing at least 10 dB above the noise floor."""
    lines = (freq_hz >= ident.fmin) & (freq_hz <= ident.fmax)
    f, H = freq_hz[lines], plant.frf(freq_hz[lines])
    peaks, _ = scipy.signal.find_peaks(20 * np.log10(np.abs(H)), prominence=settings.prominence_db)
    floor = np.broadcast_to(noise_floor, freq_hz.shape)[lines]
    df = freq_hz[1] - freq_hz[0]
    required = []
    for fn, zn in zip(plant.freq_hz, plant.zeta):
        near = peaks[np.abs(f[peaks] - fn) <= max(2 * zn * fn, 2 * df)]
        if near.size and np.abs(H[near]).max() >= 10 ** (10 / 20) * floor[near].max():
            required.append(fn)
    return np.array(required)


def check_accuracy(plant, ident, required, scale=1.0):
    """Issue 4's tolerances, times ``scale``; returns the worst errors seen."""
    freq, zeta = ident.modes.freq_hz, ident.modes.zeta
    assert freq.size > 0
    nearest = np.array([np.argmin(np.abs(plant.freq_hz - fi)) for fi in freq])
    freq_error = np.abs(freq / plant.freq_hz[nearest] - 1)
    zeta_error = np.abs(zeta / plant.zeta[nearest] - 1)
    assert np.all(freq_error < 0.01), "a pole more than 1 % from every true one"
    assert len(set(nearest)) == nearest.size, "two poles for one mode"
    for fn in required:
        assert np.any(np.abs(freq / fn - 1) < 0.01), f"the mode at {fn:.1f} Hz was not found"
    assert np.all(freq_error < 1e-3 * scale), f"frequency errors {freq_error}"
    assert np.all(zeta_error < 0.1 * scale), f"damping errors {zeta_error}"
    true_zeros = plant.zero_freq_hz()
    zf = np.abs(ident.zeros) / (2 * np.pi)
    zf = zf[(zf >= ident.fmin) & (zf <= ident.fmax)]
    assert zf.size >= freq.size - 1
    zero_error = np.array([np.min(np.abs(true_zeros / z - 1)) for z in zf])
    assert np.all(zero_error < 5e-3 * scale), f"zero errors {zero_error}"
    assert ident.fit_error_db < 0.5 * scale
    return freq_error.max(), zeta_error.max(), zero_error.max(), ident.fit_error_db


def check_state_space(plant, ident, freq_hz):
    """Stable, minimal, SISO, and the response, DC gain and feedthrough of the fitted FRF."""
    A, B, C, D = ident.A, ident.B, ident.C, ident.D
    assert A.shape == (2 * ident.poles.size,) * 2 and B.shape[1] == 1 and C.shape[0] == 1
    assert np.all(np.linalg.eigvals(A).real < 0)
    # minimal: in the modal form every block must be both driven and seen
    blocks = [slice(2 * k, 2 * k + 2) for k in range(ident.poles.size)]
    assert all(np.linalg.norm(B[b]) > 0 and np.linalg.norm(C[0, b]) > 0 for b in blocks)
    np.testing.assert_allclose(frequency_response(A, B, C, D, freq_hz)[:, 0, 0], ident.H_fit)
    true_dc = (plant.D - plant.C @ np.linalg.solve(plant.A, plant.B))[0, 0]
    assert np.sign(ident.dc_gain) == np.sign(true_dc)
    assert ident.dc_gain == pytest.approx(true_dc, rel=0.02)
    assert ident.dc_gain == pytest.approx((D - C @ np.linalg.solve(A, B))[0, 0], rel=1e-9)
    freq, zeta = pole_frequency_damping(ident.poles)
    np.testing.assert_allclose(freq, ident.modes.freq_hz)
    np.testing.assert_allclose(zeta, ident.modes.zeta)


SYNTHETIC = {
    "thesis-like": (thesis_like_plant, 2500.0, 16384),
    "steel-like": (steel_like_plant, 2000.0, 8192),
}


@pytest.mark.parametrize("noise_scale", [1, 10], ids=["noise", "noise x10"])
@pytest.mark.parametrize("name", SYNTHETIC)
def test_synthetic_collocated_beam_is_identified_within_issue_tolerances(name, noise_scale):
    make, fs, nperseg = SYNTHETIC[name]
    plant = make()
    f, H, coherence, floor = noisy_frf(plant, fs, nperseg, 0.1 * noise_scale, seed=4)
    settings = IdentifySettings()
    ident = identify_modes(f, H, coherence, settings)
    required = required_modes(plant, f, floor, ident, settings)
    assert required.size >= 5
    check_accuracy(plant, ident, required, scale=1.0 if noise_scale == 1 else 2.0)
    check_state_space(plant, ident, f)


def test_weak_modes_are_neither_invented_nor_break_the_fit():
    """Mode 1 (residue / 10) and mode 6 (at the patch's node) of the thesis-like plant make bumps
    too small to be resonances; the steel-like plant's weakened mode 3 likewise. None of them is
    required, no pole appears near them, and the modes beside them are still accurate."""
    cases = (
        (thesis_like_plant(), 2500.0, 16384, (1, 6)),
        (steel_like_plant(), 2000.0, 8192, (3,)),
    )
    for plant, fs, nperseg, weak in cases:
        f, H, coherence, floor = noisy_frf(plant, fs, nperseg, 0.1, seed=11)
        settings = IdentifySettings()
        ident = identify_modes(f, H, coherence, settings)
        required = required_modes(plant, f, floor, ident, settings)
        for n in weak:
            fn = plant.freq_hz[n - 1]
            assert not np.any(np.isclose(required, fn))
            assert not np.any(np.abs(ident.modes.freq_hz / fn - 1) < 0.05)
        check_accuracy(plant, ident, required)


def test_identical_input_gives_identical_output():
    plant = thesis_like_plant()
    f, H, coherence, _ = noisy_frf(plant, 2500.0, 16384, 0.1, seed=5)
    first = identify_modes(f, H, coherence)
    second = identify_modes(f.copy(), H.copy(), coherence.copy())
    for name in ("poles", "zeros", "A", "B", "C", "D", "H_fit"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
    assert first.fit_error_db == second.fit_error_db
    assert first.gain == second.gain


def test_single_resonance_is_recovered_exactly_from_clean_data():
    f = np.arange(1, 4001) * 0.25
    s = 2j * np.pi * f
    wp, wz = 2 * np.pi * 300.0, 2 * np.pi * 330.0
    H = -0.7 * (s**2 + 2 * 0.004 * wz * s + wz**2) / (s**2 + 2 * 0.006 * wp * s + wp**2)
    ident = identify_modes(f, H, np.ones_like(f))
    np.testing.assert_allclose(ident.modes.freq_hz, [300.0], rtol=1e-9)
    np.testing.assert_allclose(ident.modes.zeta, [0.006], rtol=1e-7)
    zf, zz = pole_frequency_damping(ident.zeros)
    np.testing.assert_allclose([zf[0], zz[0]], [330.0, 0.004], rtol=1e-7)
    assert ident.gain == pytest.approx(-0.7, rel=1e-9)
    assert ident.D[0, 0] == pytest.approx(-0.7, rel=1e-9)
    assert ident.fit_error_db < 1e-6
    # the same plant as a System: named ports, and the closed form's response and DC gain
    plant = ident.system
    assert (plant.inputs, plant.outputs, plant.is_discrete) == (("control",), ("sensor",), False)
    np.testing.assert_allclose(plant.frequency_response(f[::50])[:, 0, 0], H[::50], rtol=1e-7)
    assert float(plant.dc_gain()[0, 0]) == pytest.approx(-0.7 * (330 / 300) ** 2, rel=1e-8)
    np.testing.assert_array_equal(plant.frequency_response(f)[:, 0, 0], ident.H_fit)


def test_explicit_band_limits_the_modes_to_it():
    plant = thesis_like_plant()
    f, H, coherence, _ = noisy_frf(plant, 2500.0, 16384, 0.1, seed=6)
    ident = identify_modes(f, H, coherence, IdentifySettings(fmin=20.0, fmax=300.0))
    assert (ident.fmin, ident.fmax) == (20.0, 300.0)
    np.testing.assert_allclose(ident.modes.freq_hz, [33.2, 74.7, 132.8, 207.5], rtol=1e-3)
    assert np.all((ident.modes.band_lo_hz >= 20.0) & (ident.modes.band_hi_hz <= 300.0))


# --- bad input -----------------------------------------------------------------------------


def _clean_thesis_frf():
    plant = thesis_like_plant()
    f, H, coherence, _ = noisy_frf(plant, 2500.0, 16384, 0.1, seed=1)
    return f, H, coherence


def test_nan_in_h_is_a_data_error():
    f, H, coherence = _clean_thesis_frf()
    H[100] = np.nan
    with pytest.raises(DataError, match=r"^H holds NaN or infinite values at 1 of \d+ lines$"):
        identify_modes(f, H, coherence)


def test_all_coherence_below_the_threshold_is_a_data_error():
    f, H, coherence = _clean_thesis_frf()
    with pytest.raises(DataError, match=r"^all coherence below 0\.9 in "):
        identify_modes(f, H, np.full_like(coherence, 0.5))


def test_fmin_not_below_fmax_is_a_parameter_error():
    f, H, coherence = _clean_thesis_frf()
    with pytest.raises(ParameterError, match=r"^fmin: must be below fmax") as info:
        identify_modes(f, H, coherence, IdentifySettings(fmin=500.0, fmax=400.0))
    assert info.value.parameter == "fmin"


def test_a_band_without_resonance_names_the_threshold_and_band():
    f, H, coherence = _clean_thesis_frf()
    settings = IdentifySettings(prominence_db=6.0, fmin=500.0, fmax=520.0)
    message = r"^no resonance above 6 dB prominence with coherence > 0\.9 in 500-520 Hz$"
    with pytest.raises(DataError, match=message):
        identify_modes(f, H, coherence, settings)


@pytest.mark.parametrize(
    "settings, parameter",
    [
        (IdentifySettings(prominence_db=0.0), "prominence_db"),
        (IdentifySettings(min_coherence=1.0), "min_coherence"),
        (IdentifySettings(fmax=5000.0), "fmax"),
        (IdentifySettings(fmin=-1.0), "fmin"),
        (IdentifySettings(fmin=400.0, fmax=400.5), "fmin"),  # fewer than 16 lines
        (IdentifySettings(max_modes=0), "max_modes"),
        (IdentifySettings(band_iterations=-1), "band_iterations"),
    ],
)
def test_bad_settings_name_their_parameter(settings, parameter):
    f, H, coherence = _clean_thesis_frf()
    with pytest.raises(ParameterError, match=f"^{parameter}: ") as info:
        identify_modes(f, H, coherence, settings)
    assert info.value.parameter == parameter


# --- end to end on the project's own simulated measurements ----------------------------------


def _pipeline_cases():
    from ppftool.model import BeamParameters

    steel = BeamParameters(
        length=0.6,
        width=0.03,
        thickness=0.002,
        youngs=200e9,
        density=7850.0,
        modes=16,
        zeta=(0.005,),
        actuator_at=0.13,
        patch_length=0.02,
    )
    return {
        "thesis beam": BeamParameters(),
        "elastic supports": BeamParameters(support_stiffness=200.0),
        "steel strip": steel,
    }


@pytest.mark.parametrize("noise_scale", [1, 10], ids=["default noise", "noise x10"])
@pytest.mark.parametrize("beam", ["thesis beam", "elastic supports", "steel strip"])
def test_measured_frf_of_the_model_is_identified_within_issue_tolerances(beam, noise_scale):
    from ppftool.measure import MeasureSettings, measure_frf
    from ppftool.model import build_model

    model = build_model(_pipeline_cases()[beam])
    measure = MeasureSettings()
    measure = MeasureSettings(noise=measure.noise * noise_scale)
    frf = measure_frf((model.A, model.B[:, :1], model.C, model.D[:, :1]), measure)
    settings = IdentifySettings()
    ident = identify_modes(frf.freq_hz, frf.H, frf.coherence, settings)
    plant = Plant(model.A, model.B[:, :1], model.C, model.D[:, :1], model.freq_hz, model.zeta)
    # the noise floor the coherence implies: |H|^2 (1 - g2) / g2
    g2 = np.clip(frf.coherence, 1e-12, 1 - 1e-12)
    floor = np.abs(frf.H) * np.sqrt((1 - g2) / g2)
    required = required_modes(plant, frf.freq_hz, floor, ident, settings)
    assert required.size >= 7
    check_accuracy(plant, ident, required, scale=1.0 if noise_scale == 1 else 2.0)
    check_state_space(plant, ident, frf.freq_hz)


def test_an_analyzers_400_lines_find_every_mode_even_one_line_wide():
    # a 400-line analyzer display over 200 Hz, no noise: the 12 Hz mode (the largest) holds one
    # line in its half-power band, 8 lines above the band's low edge, where the curvature of the
    # peaks would pass for noise without the coherence's cap on the gauge
    f = 0.5 * np.arange(1, 401)
    s = 2j * np.pi * f
    modes = [(12.0, 0.02, 1.0), (37.0, 0.015, 0.5), (81.0, 0.01, 0.3)]
    w = [2 * np.pi * fn for fn, _, _ in modes]
    H = 0.3 + sum(r * wn**2 / (s**2 + 2 * z * wn * s + wn**2) for wn, (_, z, r) in zip(w, modes))
    ident = identify_modes(f, H, np.full(f.size, 0.999))
    np.testing.assert_allclose(ident.modes.freq_hz, [m[0] for m in modes], rtol=1e-4)
    np.testing.assert_allclose(ident.modes.zeta, [m[1] for m in modes], rtol=0.02)
    assert all(ident.modes.poorly_resolved)
