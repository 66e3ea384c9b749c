"""``ppftool.identify_peeling``: the noise gauge, the peak finder and the peeling of known pairs.

The FRFs here are closed forms (a product of quadratic factors), so the poles and zeros the
peeling must find are known exactly.
"""

import numpy as np
import pytest
import scipy.signal

from ppftool.identify import IdentifySettings
from ppftool.identify_peeling import Pair, Peeled, local_noise_db, peel, prominent_peaks
from ppftool.units import db


def test_a_pair_factor_has_unit_dc_gain_and_2j_zeta_at_its_frequency():
    pair = Pair(omega=2 * np.pi * 50.0, zeta=0.02)
    s = np.array([0.0, 1j * pair.omega])
    np.testing.assert_allclose(pair.factor(s), [1.0, 2j * 0.02], rtol=1e-14)


@pytest.mark.parametrize("sigma", [0.05, 0.5])
def test_local_noise_is_the_standard_deviation_of_white_scatter_on_a_smooth_curve(sigma):
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 1.0, 20000)
    smooth = 20 * np.sin(2 * np.pi * x) - 10 * x  # far smoother than the scatter over 8 lines
    noise = local_noise_db(smooth + rng.normal(0.0, sigma, x.size))
    assert np.median(noise) == pytest.approx(sigma, rel=0.05)


def test_local_noise_ignores_a_resonance_bending_the_curve():
    f = np.linspace(1.0, 200.0, 4000)
    s = 2j * np.pi * f
    w = 2 * np.pi * 100.0
    clean = db(w**2 / (s**2 + 2 * 0.01 * w * s + w**2))
    rng = np.random.default_rng(3)
    noise = local_noise_db(clean + rng.normal(0.0, 0.1, f.size))
    far = np.abs(f - 100.0) > 10.0
    assert np.median(noise[far]) == pytest.approx(0.1, rel=0.1)
    assert np.max(noise) < 0.3  # the running median is not fooled by the peak's bend


def test_peaks_on_a_fine_grid_are_those_of_scipy_with_their_heights():
    # 3 resonances on 50 000 lines: the max-pooled search must find scipy's peaks (same lines,
    # prominences within the curve's variation over a pooled block)
    f = np.linspace(1.0, 500.0, 50000)
    s = 2j * np.pi * f
    H = sum(
        w**2 / (s**2 + 2 * z * w * s + w**2)
        for w, z in (
            (2 * np.pi * 80.0, 0.01),
            (2 * np.pi * 210.0, 0.005),
            (2 * np.pi * 390.0, 0.02),
        )
    )
    level = db(H)
    ours, prominence = prominent_peaks(level, 1.0)
    theirs, props = scipy.signal.find_peaks(level, prominence=1.0)
    np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_allclose(prominence, props["prominences"], atol=0.01)


def two_mode_frf():
    """``H = (zero pair) / (two pole pairs)`` on 0.25 Hz lines to 500 Hz: truth in closed form."""
    f = np.arange(1, 2001) * 0.25
    s = 2j * np.pi * f
    p1, p2, z = (
        Pair(2 * np.pi * 100.0, 0.01),
        Pair(2 * np.pi * 230.0, 0.008),
        Pair(2 * np.pi * 160.0, 0.005),
    )
    H = z.factor(s) / (p1.factor(s) * p2.factor(s))
    return f, H, (p1, p2), z


def test_peeling_a_clean_two_mode_frf_finds_both_poles_and_the_zero_between():
    f, H, poles, zero = two_mode_frf()
    coherence = np.ones_like(f)
    weight = coherence / 1e-4
    peeled = Peeled([], [])
    assert peel(f, H, coherence, weight, local_noise_db(db(H)), peeled, IdentifySettings())
    sections = sorted(peeled.sections, key=lambda sec: sec.pole.omega)
    # band fits, before any global refinement: at the peaks (the skirt of the other mode, which
    # the band's background only approximates, biases the weaker fit a little)
    np.testing.assert_allclose([sec.pole.omega for sec in sections], [p.omega for p in poles],
                               rtol=1e-3)  # fmt: skip
    np.testing.assert_allclose([sec.pole.zeta for sec in sections], [p.zeta for p in poles],
                               rtol=0.2)  # fmt: skip
    assert sections[0].pole.omega == pytest.approx(poles[0].omega, rel=1e-6)  # alone in its band
    assert len(peeled.zeros) == 1
    assert peeled.zeros[0].omega == pytest.approx(zero.omega, rel=5e-3)
    for sec in sections:  # each band holds its peak
        assert sec.band[0] < sec.pole.omega / (2 * np.pi) < sec.band[1]
        assert 0 < sec.sigma_log_omega < 1e-3 and 0 < sec.sigma_zeta < 2e-3
    # the 230 Hz mode's wider band (with the zero) sees the 100 Hz mode's skirt and disagrees
    # with its own neighbourhood's fit: the pole is the latter's, near exact, its errors reach the
    # former, and the former (pole and zero together) is what was divided out
    second = sections[1]
    assert second.divisor is not None and second.divisor.zeta == pytest.approx(0.008, rel=0.2)
    assert second.pole.zeta == pytest.approx(0.008, rel=1e-3)
    assert second.sigma_zeta >= abs(second.divisor.zeta - second.pole.zeta)


def test_peeling_stops_at_max_modes_and_finds_nothing_in_a_flat_response():
    f, H, _, _ = two_mode_frf()
    coherence = np.ones_like(f)
    peeled = Peeled([], [])
    settings = IdentifySettings(max_modes=1)
    assert peel(f, H, coherence, coherence / 1e-4, local_noise_db(db(H)), peeled, settings)
    assert len(peeled.sections) == 1
    flat = np.full(f.size, 2.0 + 0j)
    nothing = Peeled([], [])
    assert not peel(f, flat, coherence, coherence, np.zeros(f.size), nothing, IdentifySettings())
    assert nothing.sections == [] and nothing.zeros == []
