"""The modal plant's exact sampling against scipy: expm, cont2discrete (ZOH, FOH), quadrature.

The plant is ``run_plants``' 20-mode pinned-beam-like model, with and without the smoothing
filter that couples into its modes (then ``A`` is not block diagonal).
"""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from run_plants import FS, beam_plant
from scipy.signal import cont2discrete, dlsim

from ppftool.errors import DataError
from ppftool.numerics.modal_sampling import (
    ModalPlant,
    disturbance_phasor,
    disturbance_response,
    fine_response,
    foh_weights,
    hold_integral,
    modal_plant,
    phi_functions,
    sample_modes,
    sine_steady_state,
)
from ppftool.numerics.statespace import frequency_response


@pytest.fixture(scope="module", params=[None, 1500.0], ids=["modal", "smoothed"])
def plant(request):
    return beam_plant(smoothing_hz=request.param)


MU = np.array([0.0, 1e-9, -1e-4 + 2e-4j, 0.3j, -0.49, 0.5, -2.0 + 7.0j, 8.0, -30.0 - 1j])


def test_phi_functions_are_the_first_row_of_the_augmented_exponential():
    # Van Loan: expm([[mu, 1, 0], [0, 0, 1], [0, 0, 0]]) = [[e^mu, phi1, phi2], ...]
    e, p1, p2 = phi_functions(MU)
    for k, mu in enumerate(MU):
        row = scipy.linalg.expm(np.array([[mu, 1, 0], [0, 0, 1], [0, 0, 0]], dtype=complex))[0]
        np.testing.assert_allclose([e[k], p1[k], p2[k]], row, rtol=1e-13)


def test_phi_functions_keep_full_accuracy_for_slow_modes():
    mu = np.array([1e-12, -1e-8j, 1e-5])
    _, p1, p2 = phi_functions(mu)
    np.testing.assert_allclose(p1, 1 + mu / 2 + mu**2 / 6, rtol=1e-15)
    np.testing.assert_allclose(p2, 0.5 + mu / 6 + mu**2 / 24, rtol=1e-15)


def test_hold_integral_is_the_integral_of_the_exponential():
    lam = np.array([-3.0 + 40.0j, -0.5 + 0j])
    tau = 0.013
    expected = [
        scipy.integrate.quad(lambda s, a=a: np.exp(a * s).real, 0, tau, epsabs=1e-15)[0]
        + 1j * scipy.integrate.quad(lambda s, a=a: np.exp(a * s).imag, 0, tau, epsabs=1e-15)[0]
        for a in lam
    ]
    np.testing.assert_allclose(hold_integral(lam, tau), expected, rtol=1e-12)
    assert not np.any(hold_integral(lam, 0.0))


def test_modal_plant_has_the_plants_frequency_response(plant):
    modal = modal_plant(plant)
    f = np.array([0.0, 5.0, 33.2, 333.0, 1200.0])
    s = 2j * np.pi * f[:, None]
    lam = modal.lam[None, :]
    paired = (modal.lam.imag > 0)[None, :]

    def response(residues, feedthrough):
        # a doubled pair is r / 2 / (s - lam) + conj(r) / 2 / (s - conj(lam))
        half = np.where(paired, residues / 2, residues)
        partner = np.where(paired, np.conj(half) / (s - np.conj(lam)), 0.0)
        return (half / (s - lam) + partner).sum(axis=1) + feedthrough

    expected = frequency_response(*plant, f)[:, 0, :]
    scale = np.abs(expected).max(axis=0)
    got_u = response(modal.r_control[None, :], modal.d_control)
    got_w = response(modal.r_disturbance[None, :], modal.d_disturbance)
    np.testing.assert_allclose(got_u, expected[:, 0], rtol=0, atol=1e-10 * scale[0])
    np.testing.assert_allclose(got_w, expected[:, 1], rtol=0, atol=1e-10 * scale[1])


def test_modal_plant_refuses_a_defective_or_misshapen_plant():
    jordan = np.array([[-1.0, 1.0], [0.0, -1.0]])
    with pytest.raises(DataError, match="defective"):
        modal_plant((jordan, np.ones((2, 2)), np.ones((1, 2)), np.zeros((1, 2))))
    with pytest.raises(DataError, match="2 inputs and 1 output"):
        modal_plant((-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1))))


@pytest.mark.parametrize("delay", [0.0, 0.3, 1.0, 2.75])
def test_sampled_modes_are_the_zoh_discretization_with_the_delay_split(plant, delay):
    A, B, C, _ = plant
    modal = modal_plant(plant)
    modes = sample_modes(modal, FS, delay)
    m, f = int(np.floor(delay)), delay - np.floor(delay)
    assert (modes.delay_whole, modes.delay_fraction) == (m, pytest.approx(f))
    # the oracle: two ZOH steps, u[k-m-1] for f T then u[k-m] for (1 - f) T
    T = 1 / FS
    P_b, G_b, *_ = cont2discrete((A, B[:, :1], C, np.zeros((1, 1))), (1 - f) * T, method="zoh")
    if f > 0:
        P_a, G_a, *_ = cont2discrete((A, B[:, :1], C, np.zeros((1, 1))), f * T, method="zoh")
        Phi, Ga = P_b @ P_a, P_b @ G_a
    else:
        Phi, Ga = P_b, np.zeros_like(G_b)
    u = np.random.default_rng(3).standard_normal(400)
    K = u.size
    x = np.zeros(A.shape[0])
    z = np.zeros(modal.lam.size, dtype=complex)
    y_oracle, y_modal = np.empty(K), np.empty(K)
    for k in range(K):
        y_oracle[k] = C[0] @ x
        y_modal[k] = z.real.sum()
        ua = u[k - m - 1] if k - m - 1 >= 0 else 0.0
        ub = u[k - m] if k - m >= 0 else 0.0
        x = Phi @ x + Ga[:, 0] * ua + G_b[:, 0] * ub
        z = modes.phi * z + modes.gamma_a * ua + modes.gamma_b * ub
    np.testing.assert_allclose(y_modal, y_oracle, rtol=0, atol=1e-10 * np.abs(y_oracle).max())


def test_foh_weights_integrate_a_piecewise_linear_input_exactly():
    lam = np.array([-4.0 + 60.0j, -2.0 + 0j])
    h, J = 0.01, 5
    w = np.array([0.3, -1.0, 0.5, 2.0, 0.0, 1.0])
    q = foh_weights(lam, h, J)
    assert q.shape == (J + 1, 2)

    def w_at(t):
        return np.interp(t, h * np.arange(J + 1), w)

    end = J * h
    for i, a in enumerate(lam):
        parts = [
            scipy.integrate.quad(
                lambda s, a=a, part=part: getattr(np.exp(a * (end - s)) * w_at(s), part),
                0,
                end,
                points=h * np.arange(1, J),
                epsabs=1e-14,
            )[0]
            for part in ("real", "imag")
        ]
        assert q[:, i] @ w == pytest.approx(complex(*parts), rel=1e-10)


def test_disturbance_and_fine_responses_are_the_foh_discretization(plant):
    A, B, C, D = plant
    M, K = 4, 300
    rng = np.random.default_rng(11)
    w = rng.standard_normal(K * M + 1)
    h = 1 / (FS * M)
    # scipy's FOH propagates xi = x - G w: from rest, xi starts at -G w[0]
    n = A.shape[0]
    *_, G, _ = cont2discrete((A, B[:, 1:], np.eye(n), np.zeros((n, 1))), h, method="foh")
    Pf, Bf, Cf, Df, _ = cont2discrete((A, B[:, 1:], C, D[:, 1:]), h, method="foh")
    _, fine_oracle, _ = dlsim((Pf, Bf, Cf, Df, h), w[: K * M], x0=-G[:, 0] * w[0])
    modal = modal_plant(plant)
    scale = np.abs(fine_oracle).max()
    sampled = disturbance_response(modal, w, FS, M, K)
    np.testing.assert_allclose(sampled, fine_oracle[::M, 0], rtol=0, atol=1e-10 * scale)
    fine = fine_response(modal, sample_modes(modal, FS), np.zeros(K), w, FS, M)
    np.testing.assert_allclose(fine, fine_oracle[:, 0], rtol=0, atol=1e-10 * scale)


def test_short_disturbances_are_refused():
    modal = ModalPlant(np.array([-1.0 + 0j]), np.ones(1), np.ones(1), 0.0, 0.0)
    with pytest.raises(ValueError, match="needed"):
        disturbance_response(modal, np.zeros(8), 1.0, 2, 4)
    with pytest.raises(ValueError, match="needed"):
        fine_response(modal, sample_modes(modal, 1.0), np.zeros(4), np.zeros(8), 1.0, 2)


def test_a_sines_steady_state_is_the_state_space_response_at_its_frequency(plant):
    modal = modal_plant(plant)
    freqs = [0.7, 33.0, 74.7, 400.0]
    expected = frequency_response(*plant, freqs)[:, 0, 1]
    got = np.array([disturbance_phasor(modal, f) for f in freqs])
    np.testing.assert_allclose(got, expected, rtol=1e-10)
    # and in time: the state-space steady state Im(A (jw I - A)^-1 B_w e^{jwt}) + D_w w(t)
    A, B, C, D = plant
    t = np.linspace(0.0, 0.05, 7)
    jw = 2j * np.pi * 33.0
    x = np.linalg.solve(jw * np.eye(A.shape[0]) - A, B[:, 1]) * 0.4
    y = np.imag((C @ x)[0] * np.exp(jw * t)) + D[0, 1] * 0.4 * np.sin(np.imag(jw) * t)
    np.testing.assert_allclose(sine_steady_state(modal, 33.0, 0.4, t), y, atol=1e-10 * abs(y).max())


def test_a_sine_on_an_undamped_mode_has_no_steady_state():
    plant = ModalPlant(np.array([2j * np.pi]), np.zeros(1), np.array([1.0 + 0j]), 0.0, 0.0)
    with np.errstate(all="ignore"), pytest.raises(DataError, match="no steady state"):
        sine_steady_state(plant, 1.0, 1.0, [0.0])
