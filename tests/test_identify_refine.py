"""``ppftool.identify_refine``: residues, the bounded refinement and the modal realisation.

The responses are partial-fraction sums whose residues are chosen here, so the fits must return
them; the realisation is checked against python-control's own response of the same matrices.
"""

import control
import numpy as np
import pytest
import scipy.optimize
import scipy.signal

from ppftool.identify_peeling import Pair, Section
from ppftool.identify_refine import (
    Leakage,
    ModalSum,
    fit_lines,
    fit_residues,
    least_supported,
    levenberg_marquardt,
    log_cost,
    refine,
)

OMEGA = 2 * np.pi * np.array([100.0, 230.0, 410.0])
ZETA = np.array([0.01, 0.008, 0.015])
# residues of both signs, a rate term on one mode, and a quasi-static residual
TRUTH = ModalSum(OMEGA, ZETA, np.array([4e4, -1.5e5, 6e5]), np.array([0.0, 30.0, 0.0]), 0.02)


def grid():
    f = np.arange(1, 2401) * 0.25
    return f, 2j * np.pi * f


def test_the_realisation_has_the_sum_s_response_dc_gain_and_feedthrough():
    f, s = grid()
    system = TRUTH.system()
    assert (system.inputs, system.outputs, system.n_states) == (("control",), ("sensor",), 6)
    theirs = control.ss(*system)(s[::97])  # python-control's evaluation of the same matrices
    np.testing.assert_allclose(np.ravel(theirs), TRUTH.response(s[::97]), rtol=1e-10)
    dc = TRUTH.feedthrough + np.sum(TRUTH.b0 / OMEGA**2)
    assert float(system.dc_gain()[0, 0]) == pytest.approx(dc, rel=1e-12)
    assert float(system.D[0, 0]) == TRUTH.feedthrough


def test_a_zero_residue_is_realised_without_dividing_by_zero():
    m = ModalSum(OMEGA[:1], ZETA[:1], np.array([0.0]), np.array([5.0]), 0.0)
    _, s = grid()
    np.testing.assert_allclose(m.system().frequency_response(s.imag / (2 * np.pi))[:, 0, 0],
                               m.response(s), rtol=1e-12)  # fmt: skip


def test_sorted_orders_the_terms_by_frequency():
    backwards = ModalSum(OMEGA[::-1], ZETA[::-1], TRUTH.b0[::-1], TRUTH.b1[::-1], 0.02)
    again = backwards.sorted()
    for name in ("omega", "zeta", "b0", "b1"):
        np.testing.assert_array_equal(getattr(again, name), getattr(TRUTH, name))


def test_residues_of_known_poles_are_recovered_from_clean_data():
    _, s = grid()
    H = TRUTH.response(s)
    fit = fit_residues(OMEGA, ZETA, s, H, np.ones(s.size), allow_residual=True)
    np.testing.assert_allclose(fit.b0, TRUTH.b0, rtol=1e-8)
    np.testing.assert_allclose(fit.b1, TRUTH.b1, atol=1e-6 * np.abs(TRUTH.b1).max())
    assert fit.feedthrough == pytest.approx(TRUTH.feedthrough, rel=1e-8)


def test_the_residual_is_left_out_unless_it_lowers_the_error():
    _, s = grid()
    without = ModalSum(OMEGA, ZETA, TRUTH.b0, TRUTH.b1, 0.0)
    fit = fit_residues(OMEGA, ZETA, s, without.response(s), np.ones(s.size), allow_residual=True)
    assert fit.feedthrough == 0.0
    forbidden = fit_residues(OMEGA, ZETA, s, TRUTH.response(s), np.ones(s.size), False)
    assert forbidden.feedthrough == 0.0


def sections_around(omega, zeta, sigma):
    return [Section(Pair(w, z), (0.0, 1.0), sigma, sigma) for w, z in zip(omega, zeta)]


def test_refinement_moves_perturbed_poles_back_to_the_truth():
    _, s = grid()
    H = TRUTH.response(s)
    weight = np.ones(s.size)
    omega, zeta = OMEGA * (1 + np.array([2e-4, -3e-4, 1e-4])), ZETA * 1.05
    start = fit_residues(omega, zeta, s, H, weight, allow_residual=True)
    refined, accepted = refine(start, sections_around(omega, zeta, 1e-3), s, H, weight, df=0.25)
    assert accepted
    np.testing.assert_allclose(refined.omega, OMEGA, rtol=1e-7)
    np.testing.assert_allclose(refined.zeta, ZETA, rtol=1e-4)
    assert log_cost(refined.response(s), H, weight) < 1e-6 * log_cost(start.response(s), H, weight)


def test_refinement_keeps_each_pole_within_two_standard_errors_of_its_band_fit():
    _, s = grid()
    H = TRUTH.response(s)
    weight = np.ones(s.size)
    omega = OMEGA * (1 + 1e-3)  # the truth is 1e-3 away in ln w; the band fits claim 1e-5
    start = fit_residues(omega, ZETA, s, H, weight, allow_residual=True)
    refined, _ = refine(start, sections_around(omega, ZETA, 1e-5), s, H, weight, df=0.25)
    assert np.all(np.abs(np.log(refined.omega / omega)) <= 2e-5 * (1 + 1e-9))


def decay_problem():
    t = np.linspace(0.0, 2.0, 40)
    y = 3.0 * np.exp(-1.5 * t) + 0.5 * np.sin(4 * t)  # no exact fit: a true least-squares minimum

    def residual(p):
        return (p[0] * np.exp(-p[1] * t) - y).astype(complex)

    def jacobian(p):
        e = np.exp(-p[1] * t)
        return np.stack([e, -p[0] * t * e], axis=1).astype(complex)

    return residual, jacobian


def cost(residual, p):
    return float(np.sum(np.abs(residual(p)) ** 2))


def test_levenberg_marquardt_finds_scipy_s_minimum_when_the_box_does_not_bind():
    residual, jacobian = decay_problem()
    lower, upper = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    ours = levenberg_marquardt(residual, jacobian, np.array([1.0, 1.0]), lower, upper, 200, 1e-15)
    theirs = scipy.optimize.least_squares(
        lambda p: residual(p).real, [1.0, 1.0], xtol=1e-15, ftol=1e-15, gtol=1e-15
    ).x
    np.testing.assert_allclose(ours, theirs, rtol=1e-6)


def test_levenberg_marquardt_stays_in_a_binding_box_and_only_lowers_the_cost():
    residual, jacobian = decay_problem()
    lower, upper = np.array([0.0, 0.0]), np.array([2.5, 10.0])  # the amplitude's bound binds
    start = np.array([1.0, 1.0])
    ours = levenberg_marquardt(residual, jacobian, start, lower, upper, 200, 1e-15)
    best = scipy.optimize.least_squares(
        lambda p: residual(p).real, start, bounds=(lower, upper), xtol=1e-15, ftol=1e-15
    ).x
    assert np.all((lower <= ours) & (ours <= upper)) and ours[0] == 2.5
    # a projected method, not an exact bounded one: between the start and the bounded optimum
    assert cost(residual, best) <= cost(residual, ours) < 0.25 * cost(residual, start)
    assert cost(residual, ours) == pytest.approx(cost(residual, best), rel=0.01)


def test_fit_lines_keep_every_line_near_a_pair_and_account_for_all_the_others():
    f, _ = grid()
    df = f[1] - f[0]
    pairs = [Pair(w, z) for w, z in zip(OMEGA, ZETA)]
    lines, share = fit_lines(f, pairs)
    assert share.sum() == f.size
    assert np.all(np.diff(lines) > 0) and lines[0] == 0
    # distance to the nearest pair plus its half-power half-width (Hz): every line within 8 lines
    # of that is kept, and elsewhere the gap stays below an eighth of it
    distance = np.min(
        [np.abs(f - p.omega / (2 * np.pi)) + p.zeta * p.omega / (2 * np.pi) for p in pairs], axis=0
    )
    assert np.isin(np.flatnonzero(distance <= 8 * df), lines).all()
    gaps = np.diff(lines) * df
    widest = [distance[a : b + 1].max() for a, b in zip(lines[:-1], lines[1:])]
    assert np.all(gaps <= np.array(widest) / 8 + df + 1e-9)
    assert lines.size < 0.5 * f.size


def test_the_leakage_kernel_is_the_windows_power_spectrum_convolved_by_brute_force():
    # the expected H1 of a Welch estimate with N-point Hann segments, for a white input, is the
    # FRF convolved with |W(nu)|^2 / integral |W|^2; brute force on the real window (N = 4096,
    # 64 points a line over +-40 lines) against the kernel's 1024-point, 1/8-line, +-4-line one
    fs, n = 1000.0, 4096
    df = fs / n
    mode = ModalSum(
        np.array([2 * np.pi * 50.0]), np.array([0.0025]), np.array([1e5]), np.array([0.0]), 0.1
    )  # fmt: skip  (half-power band: 2.05 lines)
    f = 50.0 + df * np.arange(-6, 7)
    nu = np.arange(-40 * 64, 40 * 64 + 1) / 64 * df
    taper = scipy.signal.get_window("hann", n)
    W = np.exp(-2j * np.pi * np.outer(nu, np.arange(n)) / fs) @ taper
    kernel = np.abs(W) ** 2 / np.sum(np.abs(W) ** 2)
    brute = np.array([np.sum(kernel * mode.response(2j * np.pi * (fk + nu))) for fk in f])
    smeared = Leakage.of_window("hann", df).smeared(mode, 2j * np.pi * f)
    np.testing.assert_allclose(smeared, brute, rtol=2e-3)
    peak = np.abs(mode.response(np.array([2j * np.pi * 50.0])))[0]
    assert np.abs(smeared[6]) < 0.85 * peak  # and leakage does lower a 2-line peak


def test_the_smeared_jacobian_is_the_derivative_of_the_smeared_log_residual():
    leakage = Leakage.of_window("hann", 0.25)
    f, s = grid()
    s = s[390:410]  # around the 100 Hz mode
    H = TRUTH.response(s)
    weight = np.linspace(1.0, 2.0, s.size)
    theta = np.array([*np.log(OMEGA), *ZETA, *(TRUTH.b0 / OMEGA**2), *(TRUTH.b1 / OMEGA), 0.02])

    def residual(t):
        n = OMEGA.size
        m = ModalSum(np.exp(t[:n]), t[n : 2 * n], t[2 * n : 3 * n] * np.exp(t[:n]) ** 2,
                     t[3 * n : 4 * n] * np.exp(t[:n]), t[4 * n])  # fmt: skip
        return np.sqrt(weight) * np.log(leakage.smeared(m, s) / H)

    numeric = np.stack(
        [(residual(theta + h) - residual(theta - h)) / (2 * 1e-7)
         for h in np.eye(theta.size) * 1e-7], axis=1,
    )  # fmt: skip
    analytic = leakage.smeared_log_jacobian(TRUTH, s, weight, True)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max())


def test_a_weak_pair_fitted_at_a_dip_is_the_least_supported_and_unsupported():
    f, s = grid()
    rng = np.random.default_rng(3)
    H = TRUTH.response(s) * np.exp(0.01 * (rng.standard_normal(s.size)
                                           + 1j * rng.standard_normal(s.size)))  # fmt: skip
    weight = np.ones(s.size)
    assert least_supported(TRUTH, s, H, weight, s.size) is None
    # a fourth pair at the dip of |H| between 100 and 230 Hz, with a residue that buys little
    between = (f > 100) & (f < 230)
    dip = f[between][np.argmin(np.abs(TRUTH.response(s[between])))]
    spurious = ModalSum(
        np.append(OMEGA, 2 * np.pi * dip), np.append(ZETA, 0.01),
        np.append(TRUTH.b0, 1e2), np.append(TRUTH.b1, 0.0), TRUTH.feedthrough,
    )  # fmt: skip
    assert least_supported(spurious, s, H, weight, s.size) == 3
