"""Chapter 6's measures of a run, on signals whose answers are known in closed form."""

import numpy as np
import pytest
from scipy.signal import freqz, lfilter

from ppftool.numerics.spillover import mode_bands
from ppftool.run_disturbances import RandomSignal, Sine
from ppftool.run_metrics import reduction_db, run_metrics, sine_phasor

FS = 1000.0


def test_sine_phasor_is_exact_for_a_sine_on_any_span_and_ignores_an_offset():
    t = np.arange(1234) / FS  # not whole periods
    p = sine_phasor(t, 0.7 * np.sin(2 * np.pi * 12.3 * t - 1.1) + 0.2, 12.3)
    assert abs(p) == pytest.approx(0.7, rel=1e-12)
    assert np.angle(p) == pytest.approx(-1.1, abs=1e-12)


def test_a_sine_ten_times_smaller_after_switch_on_is_a_20_db_reduction():
    n = int(4 * FS)
    t = np.arange(n) / FS
    y = np.where(t < 2.0, 1.0, 0.1) * np.sin(2 * np.pi * 25.0 * t + 0.3)
    m = run_metrics(
        t,
        y,
        np.zeros(n),
        fs=FS,
        t_on=2.0,
        n_requested=n,
        diverged=False,
        saturated_fraction=0.0,
        spectral_radius=0.99,
        disturbances=[Sine(25.0, 1.0)],
    )
    assert m.amplitude_before == pytest.approx(1.0, rel=1e-9)
    assert m.amplitude_after == pytest.approx(0.1, rel=1e-9)
    assert m.reduction_db == pytest.approx(20.0, abs=1e-7)
    assert m.sines[0].reduction_db == m.reduction_db and m.stable
    assert m.rms_before is None and m.frf_freq_hz is None


def test_a_random_run_measures_rms_and_the_frf_of_a_known_filter():
    n = int(64 * FS)
    rng = np.random.default_rng(1)
    d = rng.standard_normal(n)
    b, a = [0.2], [1.0, -0.8]  # H(z) = 0.2 / (1 - 0.8 z^-1) before, half of it after
    y = lfilter(b, a, d)
    y[n // 2 :] = 0.5 * lfilter(b, a, d[n // 2 :])
    t = np.arange(n) / FS
    m = run_metrics(
        t,
        y,
        d,
        fs=FS,
        t_on=32.0,
        n_requested=n,
        diverged=False,
        saturated_fraction=0.0,
        disturbances=[RandomSignal(1.0)],
        mode_freq_hz=[100.0],
    )
    z = np.exp(2j * np.pi * m.frf_freq_hz / FS)
    H = 0.2 / (1 - 0.8 / z)
    band = (m.frf_freq_hz > 5) & (m.frf_freq_hz < 450)
    assert np.abs(m.frf_open[band] / H[band] - 1).max() < 0.05
    assert np.abs(m.frf_closed[band] / (0.5 * H[band]) - 1).max() < 0.05
    assert m.rms_after / m.rms_before == pytest.approx(0.5, rel=0.02)
    (change,) = m.mode_peak_change_db
    assert change.freq_hz == 100.0 and change.change_db == pytest.approx(-6.02, abs=0.3)


def test_nothing_after_switch_on_is_measured_for_a_diverged_run():
    n = int(2 * FS)
    t = np.arange(n) / FS
    m = run_metrics(
        t[: n - 300],
        np.sin(2 * np.pi * 10 * t[: n - 300]),
        np.zeros(n - 300),
        fs=FS,
        t_on=1.0,
        n_requested=n,
        diverged=True,
        saturated_fraction=0.5,
        disturbances=[Sine(10.0, 1.0)],
    )
    assert not m.stable and m.diverged
    assert m.amplitude_before == pytest.approx(1.0) and m.amplitude_after is None
    assert m.reduction_db is None


def test_reduction_db_and_mode_bands():
    assert reduction_db(2.0, 1.0) == pytest.approx(20 * np.log10(2))
    assert reduction_db(None, 1.0) is None and reduction_db(1.0, 0.0) is None
    f, lo, hi = mode_bands([75.0, 8.3, 33.2])
    np.testing.assert_allclose(f, [8.3, 33.2, 75.0])
    np.testing.assert_allclose(lo, [8.3 / 1.2, np.sqrt(8.3 * 33.2), np.sqrt(33.2 * 75.0)])
    np.testing.assert_allclose(hi, [np.sqrt(8.3 * 33.2), np.sqrt(33.2 * 75.0), 75.0 * 1.2])


def test_band_reductions_are_the_power_ratios_in_each_targeted_modes_band():
    n = int(64 * FS)
    rng = np.random.default_rng(2)
    d = rng.standard_normal(n)
    h_before = ([0.2], [1.0, -0.8])
    h_after = ([0.1, 0.1], [1.0, 0.5])  # another filter after switch-on: less, unevenly
    y = lfilter(*h_before, d)
    y[n // 2 :] = lfilter(*h_after, d[n // 2 :])
    t = np.arange(n) / FS
    m = run_metrics(
        t,
        y,
        d,
        fs=FS,
        t_on=32.0,
        n_requested=n,
        diverged=False,
        saturated_fraction=0.0,
        disturbances=[RandomSignal(1.0)],
        mode_freq_hz=[50.0, 100.0, 200.0],
        target_hz=[101.0, 49.0, 99.0],
    )
    bands = m.band_reduction_db
    assert [b.freq_hz for b in bands] == [100.0, 50.0]  # one per mode, in target order
    assert (bands[0].lo_hz, bands[0].hi_hz) == pytest.approx((np.sqrt(5000), np.sqrt(20000)))
    assert (bands[1].lo_hz, bands[1].hi_hz) == pytest.approx((50 / 1.2, np.sqrt(5000)))
    for b in bands:
        f = np.linspace(b.lo_hz, b.hi_hz, 4001)
        power = [np.trapezoid(np.abs(freqz(*h, f, fs=FS)[1]) ** 2, f) for h in (h_before, h_after)]
        assert b.reduction_db == pytest.approx(10 * np.log10(power[0] / power[1]), abs=0.2)
    assert abs(bands[0].reduction_db - bands[1].reduction_db) > 1
    assert m.reduction_db == min(b.reduction_db for b in bands)
    assert m.notes == ()  # 16 s windows hold 800 periods of 50 Hz
