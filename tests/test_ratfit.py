"""Tests of ``ppftool.numerics.ratfit``: the invfreqs-style complex rational fit scipy lacks."""

import numpy as np
import pytest

from ppftool.errors import ParameterError
from ppftool.numerics.ratfit import fit_rational
from ppftool.numerics.statespace import pole_frequency_damping

F_POLE, ZETA_POLE, F_ZERO, ZETA_ZERO, GAIN = 100.0, 0.01, 112.0, 0.012, -3.0


def _second_over_second(omega):
    s = 1j * omega
    wp, wz = 2 * np.pi * F_POLE, 2 * np.pi * F_ZERO
    return GAIN * (s**2 + 2 * ZETA_ZERO * wz * s + wz**2) / (s**2 + 2 * ZETA_POLE * wp * s + wp**2)


def _band(lo_hz=80.0, hi_hz=125.0, lines=400):
    return 2 * np.pi * np.linspace(lo_hz, hi_hz, lines)


@pytest.mark.parametrize("method", ["levy", "sk", "gn"])
def test_recovers_a_second_over_second_transfer_function_exactly_from_clean_data(method):
    omega = _band()
    fit = fit_rational(omega, _second_over_second(omega), num_order=2, den_order=2, method=method)
    wp, wz = 2 * np.pi * F_POLE, 2 * np.pi * F_ZERO
    expected_num = GAIN * np.array([1.0, 2 * ZETA_ZERO * wz, wz**2])
    expected_den = np.array([1.0, 2 * ZETA_POLE * wp, wp**2])
    np.testing.assert_allclose(fit.num, expected_num, rtol=1e-9)
    np.testing.assert_allclose(fit.den, expected_den, rtol=1e-9)
    freq, zeta = pole_frequency_damping(fit.poles[fit.poles.imag > 0])
    np.testing.assert_allclose([freq[0], zeta[0]], [F_POLE, ZETA_POLE], rtol=1e-9)
    freq, zeta = pole_frequency_damping(fit.zeros[fit.zeros.imag > 0])
    np.testing.assert_allclose([freq[0], zeta[0]], [F_ZERO, ZETA_ZERO], rtol=1e-9)
    assert fit.gain == pytest.approx(GAIN, rel=1e-9)
    assert fit.den[0] == 1.0
    assert fit.converged
    np.testing.assert_allclose(fit.response(omega), _second_over_second(omega), rtol=1e-9)


def test_conditioning_holds_at_kilohertz_frequencies():
    """Normalising frequency keeps a 4th-order fit at ~6000 rad/s exact (raw powers reach 1e15)."""
    omega = 2 * np.pi * np.linspace(700.0, 1100.0, 600)
    s = 1j * omega
    w1, w2 = 2 * np.pi * 800.0, 2 * np.pi * 1000.0
    H = (s**2 + 30 * s + (2 * np.pi * 900.0) ** 2) / (
        (s**2 + 2 * 0.01 * w1 * s + w1**2) * (s**2 + 2 * 0.02 * w2 * s + w2**2)
    )
    fit = fit_rational(omega, H, num_order=2, den_order=4)
    freq, zeta = pole_frequency_damping(fit.poles[fit.poles.imag > 0])
    np.testing.assert_allclose(freq, [800.0, 1000.0], rtol=1e-9)
    np.testing.assert_allclose(zeta, [0.01, 0.02], rtol=1e-7)


def test_weights_of_zero_ignore_corrupted_samples():
    omega = _band()
    H = _second_over_second(omega)
    weights = np.ones_like(omega)
    H[::7] += 5.0  # grossly wrong samples...
    weights[::7] = 0.0  # ...that carry no weight
    fit = fit_rational(omega, H, weights, 2, 2)
    freq, zeta = pole_frequency_damping(fit.poles[fit.poles.imag > 0])
    np.testing.assert_allclose([freq[0], zeta[0]], [F_POLE, ZETA_POLE], rtol=1e-9)


def test_sanathanan_koerner_is_unbiased_under_noise_where_levy_is_biased():
    """Seeded Monte-Carlo: 40 noisy records of one 2nd-over-2nd FRF, complex white noise.

    Levy's equation error weights the fit by |D|^2 and has the noisy H as a regressor, so its noise
    term sum |D|^2 sigma^2 pulls the poles towards the band's centre: its mean frequency error is
    many standard errors from zero. The SK fixed point weighs the output error, and its mean error
    stays within the noise (a few standard errors of the mean), in frequency and in damping.
    """
    rng = np.random.default_rng(20240611)
    omega = 2 * np.pi * np.linspace(90.0, 125.0, 400)
    clean = _second_over_second(omega)
    sigma = 0.3 * np.median(np.abs(clean))
    errors = {"levy": [], "sk": []}
    for _ in range(40):
        noise = sigma * (rng.standard_normal(omega.size) + 1j * rng.standard_normal(omega.size))
        for method, found in errors.items():
            fit = fit_rational(
                omega, clean + noise / np.sqrt(2), num_order=2, den_order=2, method=method
            )
            freq, zeta = pole_frequency_damping(fit.poles[fit.poles.imag > 0])
            found.append((freq[0] / F_POLE - 1, zeta[0] / ZETA_POLE - 1))
    stats = {}
    for method, found in errors.items():
        e = np.array(found)
        stats[method] = (e.mean(axis=0), e.std(axis=0, ddof=1) / np.sqrt(len(e)))
    (sk_mean, sk_sem), (levy_mean, levy_sem) = stats["sk"], stats["levy"]
    assert np.all(np.abs(sk_mean) < 3 * sk_sem)  # unbiased: frequency and damping
    assert abs(levy_mean[0]) > 8 * levy_sem[0]  # Levy's frequency bias stands out of its noise
    assert abs(levy_mean[0]) > 10 * abs(sk_mean[0])
    assert abs(sk_mean[0]) < 5e-5 and abs(levy_mean[0]) > 1e-4  # seen: 1.5e-5 and 2.7e-4


def test_gauss_newton_never_returns_a_worse_fit_than_its_sanathanan_koerner_start():
    rng = np.random.default_rng(7)
    omega = _band()
    clean = _second_over_second(omega)
    noisy = clean + 0.5 * (rng.standard_normal(omega.size) + 1j * rng.standard_normal(omega.size))
    sk = fit_rational(omega, noisy, method="sk")
    gn = fit_rational(omega, noisy, method="gn")
    assert gn.error <= sk.error


def test_den_order_zero_fits_a_polynomial():
    omega = _band()
    s = 1j * omega
    H = 2.0 * (s**2 + 40 * s + 7e5)
    fit = fit_rational(omega, H, num_order=2, den_order=0, method="levy")
    np.testing.assert_allclose(fit.num, [2.0, 80.0, 1.4e6], rtol=1e-9)
    np.testing.assert_array_equal(fit.den, [1.0])


@pytest.mark.parametrize(
    "change, parameter, match",
    [
        (dict(H=np.full(10, np.nan)), "H", "finite"),
        (dict(omega=-np.ones(10)), "omega", "positive"),
        (dict(omega=np.ones((2, 5))), "omega", "1-D"),
        (dict(weights=-np.ones(10)), "weights", "non-negative"),
        (dict(H=np.ones(9)), "H", "omega's length 10"),
        (dict(method="invfreqz"), "method", "'levy', 'sk' or 'gn'"),
        (dict(num_order=-1), "num_order", ">= 0"),
        (dict(weights=np.r_[1.0, np.zeros(9)]), "weights", "cannot determine"),
    ],
)
def test_bad_input_raises_a_parameter_error_naming_it(change, parameter, match):
    args = dict(omega=np.linspace(1.0, 2.0, 10), H=np.ones(10, complex), weights=np.ones(10))
    args.update(change)
    method = args.pop("method", "sk")
    num_order = args.pop("num_order", 2)
    with pytest.raises(ParameterError, match=f"^{parameter}: .*{match}") as info:
        fit_rational(args["omega"], args["H"], args["weights"], num_order, 2, method=method)
    assert info.value.parameter == parameter
    assert isinstance(info.value, ValueError)  # callers catching ValueError still do
