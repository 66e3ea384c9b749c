"""The sampled loop (ppftool.sampled): Tustin against scipy and python-control, the parallel bank,
and the causal loop against a step-by-step simulation written here from the per-sample equations."""

import control
import numpy as np
import pytest
from helpers import two_mode_plant
from scipy.signal import cont2discrete

from ppftool import sampled
from ppftool.rootlocus import discrete_stable

FS = 2500.0


def ppf_block(freq_hz, zeta, gain):
    """A PPF filter g w^2 / (s^2 + 2 zeta w s + w^2), controllable form (not design's own)."""
    w = 2 * np.pi * freq_hz
    return (
        np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]]),
        np.array([[0.0], [1.0]]),
        np.array([[gain * w**2, 0.0]]),
        np.zeros((1, 1)),
    )


def continuous_response(A, B, C, D, freq_hz):
    s = 2j * np.pi * np.asarray(freq_hz)
    return np.array([(C @ np.linalg.solve(si * np.eye(A.shape[0]) - A, B) + D)[0, 0] for si in s])


@pytest.mark.parametrize("prewarp_hz", [None, 46.0])
def test_tustin_filter_equals_scipy_bilinear_and_python_control(prewarp_hz):
    A, B, C, D = ppf_block(46.0, 0.15, 0.46)
    d = sampled.tustin(A, B, C, D, FS, prewarp_hz=prewarp_hz)
    ts = 1 / FS
    if prewarp_hz is None:
        ref = cont2discrete((A, B, C, D), ts, method="bilinear")
        for ours, theirs in zip((d.A, d.B, d.C, d.D), ref[:4]):
            np.testing.assert_allclose(
                ours, theirs, rtol=0, atol=1e-12 * max(1, np.abs(theirs).max())
            )
    sys_c = control.ss(A, B, C, D)
    kwargs = {} if prewarp_hz is None else {"prewarp_frequency": 2 * np.pi * prewarp_hz}
    ctl = control.sample_system(sys_c, ts, method="tustin", **kwargs)
    # same realization up to a state change: compare the transfer function on the unit circle
    f = np.linspace(1, 1200, 300)
    ours = sampled.frequency_response(d, f)[:, 0, 0]
    theirs = ctl(np.exp(2j * np.pi * f * ts))
    np.testing.assert_allclose(ours, np.ravel(theirs), rtol=1e-12, atol=1e-14)
    assert d.dt == ts


def test_prewarped_filter_has_the_continuous_gain_at_its_own_frequency():
    A, B, C, D = ppf_block(300.0, 0.2, 0.7)
    d = sampled.tustin(A, B, C, D, FS, prewarp_hz=300.0)
    plain = sampled.tustin(A, B, C, D, FS)
    exact = continuous_response(A, B, C, D, [300.0])[0]
    assert sampled.frequency_response(d, [300.0])[0, 0, 0] == pytest.approx(exact, rel=1e-12)
    assert abs(sampled.frequency_response(plain, [300.0])[0, 0, 0] - exact) > 1e-3 * abs(exact)


def test_tustin_s_gives_the_discrete_response_of_the_continuous_filter():
    A, B, C, D = ppf_block(95.4, 0.18, 0.34)
    f = np.linspace(0.5, 1249, 500)
    for prewarp in (None, 95.4):
        d = sampled.tustin(A, B, C, D, FS, prewarp_hz=prewarp)
        w = 2 * np.pi * 95.4
        s = sampled.tustin_s(f, FS, prewarp)
        np.testing.assert_allclose(
            sampled.frequency_response(d, f)[:, 0, 0],
            0.34 * w**2 / (s**2 + 2 * 0.18 * w * s + w**2),
            rtol=1e-10,
            atol=1e-13,
        )  # the response vanishes at Nyquist


def test_parallel_bank_response_is_the_sum_of_the_filters_and_keeps_2x2_blocks():
    filters = [
        sampled.tustin(*ppf_block(f, z, g), FS)
        for f, z, g in [(166.0, 0.18, 0.3779), (94.0, 0.20, 0.1465), (46.0, 0.20, 0.1436)]
    ]
    bank = sampled.parallel(filters)
    f = np.geomspace(1, 1249, 400)
    total = sum(sampled.frequency_response(x, f)[:, 0, 0] for x in filters)
    np.testing.assert_allclose(
        sampled.frequency_response(bank, f)[:, 0, 0], total, rtol=1e-12, atol=1e-15
    )  # near Nyquist the response tends to zero
    assert bank.A.shape == (6, 6) and bank.B.shape == (6, 1) and bank.C.shape == (1, 6)
    np.testing.assert_array_equal(bank.A[0:2, 2:], 0.0)
    np.testing.assert_array_equal(bank.A[2:4, 4:], 0.0)
    assert bank.D[0, 0] == pytest.approx(sum(x.D[0, 0] for x in filters))


def test_parallel_rejects_mixed_sample_times():
    a = sampled.tustin(*ppf_block(46.0, 0.15, 0.46), 2500.0)
    b = sampled.tustin(*ppf_block(46.0, 0.15, 0.46), 2000.0)
    with pytest.raises(ValueError, match="sample time"):
        sampled.parallel([a, b])


def test_zoh_plant_matches_the_continuous_step_response_at_the_samples():
    A, B, C, D = two_mode_plant()
    d = sampled.zoh(A, B[:, :1], C, D[:, :1], FS)
    # exact continuous step response y(t) = C A^-1 (e^{At} - I) B + D, sampled
    import scipy.linalg

    k = np.arange(40)
    x, ys = np.zeros((4, 1)), []
    for _ in k:
        ys.append((d.C @ x + d.D)[0, 0])  # the step has been applied since t = 0
        x = d.A @ x + d.B
    exact = [
        (C @ np.linalg.solve(A, scipy.linalg.expm(A * kk / FS) - np.eye(4)) @ B[:, :1] + D[:, :1])[
            0, 0
        ]
        for kk in k
    ]
    np.testing.assert_allclose(ys, exact, rtol=1e-9, atol=1e-12)


def simulate(plant_d, controller_d, sign, x0, xc0, h0, steps, w=None):
    """The real-time loop, one sample at a time: read y (sees the held input), compute u, write."""
    x, xc, held = x0.copy(), xc0.copy(), h0.copy()  # held = [u_{k-1}, w_{k-1}]
    ys = []
    for k in range(steps):
        wk = 0.0 if w is None else w[k]
        y = plant_d.C @ x + plant_d.D @ held
        u = sign * (controller_d.C @ xc + controller_d.D @ y)[0]
        ys.append(y[0])
        x = plant_d.A @ x + plant_d.B @ np.array([u, wk])
        xc = controller_d.A @ xc + controller_d.B @ y
        held = np.array([u, wk])
    return np.array(ys)


def loop_and_parts(sign=1.0):
    A, B, C, D = two_mode_plant()
    plant_d = sampled.zoh(A, B, C, D, FS)
    bank = sampled.parallel(
        [
            sampled.tustin(*ppf_block(46.0, 0.15, 0.46 / 0.8), FS),
            sampled.tustin(*ppf_block(95.4, 0.18, 0.1), FS),
        ]
    )
    return (
        plant_d,
        bank,
        sampled.causal_loop(plant_d, bank, sign, control_input=0, disturbance_input=1),
    )


def test_causal_loop_output_equals_the_step_by_step_simulation():
    plant_d, bank, loop = loop_and_parts()
    rng = np.random.default_rng(5)
    X0 = rng.standard_normal(loop.A0.shape[0])
    n, nc = loop.n_plant, loop.n_controller
    ys = simulate(plant_d, bank, 1.0, X0[:n], X0[n : n + nc], X0[n + nc :], 400)
    M = loop.matrix()
    X, predicted = X0.copy(), []
    for _ in range(400):
        predicted.append((loop.C @ X)[0])
        X = M @ X
    np.testing.assert_allclose(ys, predicted, rtol=0, atol=1e-9 * np.abs(ys).max())


def test_causal_loop_eigenvalues_agree_with_the_free_decay_of_a_simulation():
    plant_d, bank, loop = loop_and_parts()
    z = loop.eigenvalues()
    n, nc = loop.n_plant, loop.n_controller
    for target in (31.7, 73.4):
        _, f_eq, _ = sampled.s_plane_equivalent(z, loop.dt)
        k = int(np.argmin(np.where(z.imag > 0, np.abs(f_eq - target), np.inf)))
        _, V = np.linalg.eig(loop.matrix())
        X0 = np.real(V[:, k])  # excite that pole pair only
        y = simulate(plant_d, bank, 1.0, X0[:n], X0[n : n + nc], X0[n + nc :], 3000)
        # a free damped sinusoid obeys y[k+1] = 2 r cos(theta) y[k] - r^2 y[k-1] exactly
        coef, *_ = np.linalg.lstsq(np.column_stack([y[1:-1], y[:-2]]), y[2:], rcond=None)
        r = np.sqrt(-coef[1])
        theta = np.arccos(coef[0] / (2 * r))
        decay_sim = -np.log(r) * FS  # 1/s
        decay_eig = -np.log(abs(z[k])) * FS
        assert decay_sim == pytest.approx(decay_eig, rel=0.01)
        assert theta * FS / (2 * np.pi) == pytest.approx(
            np.angle(z[k]) * FS / (2 * np.pi), rel=0.01
        )
        # and the classical log decrement over whole cycles
        period = int(round(2 * np.pi / theta))
        cycles = 10
        peaks = [np.abs(y[i * period : (i + 1) * period]).max() for i in (0, cycles)]
        delta = np.log(peaks[0] / peaks[1]) / cycles
        assert delta == pytest.approx(decay_eig * 2 * np.pi / (theta * FS), rel=0.01)


def test_causal_loop_frequency_response_equals_loop_algebra_and_a_simulated_sine():
    plant_d, bank, loop = loop_and_parts()
    f = np.array([20.0, 31.7, 46.0, 73.4, 140.0])
    Pu, Pw = sampled.plant_response(plant_d, f, control_input=0, disturbance_input=1)
    K = sampled.frequency_response(bank, f)[:, 0, 0]
    np.testing.assert_allclose(
        loop.frequency_response(f), sampled.closed_loop_response(Pu, Pw, K, 1.0), rtol=1e-10
    )
    # steady state of a simulated sampled sine at 46 Hz
    k = np.arange(20000)
    w = np.cos(2 * np.pi * 46.0 * k / FS)
    y = simulate(
        plant_d,
        bank,
        1.0,
        np.zeros(loop.n_plant),
        np.zeros(loop.n_controller),
        np.zeros(2),
        k.size,
        w,
    )
    tail = slice(15000, None)
    basis = np.exp(2j * np.pi * 46.0 * k[tail] / FS)
    amplitude = 2 * np.mean(y[tail] * np.conj(basis))
    assert amplitude == pytest.approx(loop.frequency_response([46.0])[0], rel=1e-3)


def test_the_held_input_makes_the_loop_differ_from_an_algebraic_loop():
    # with no feedthrough there is nothing held, and the loop has exactly plant + controller states
    A, B, C, _ = two_mode_plant()
    plant_d = sampled.zoh(A, B, C, np.zeros((1, 2)), FS)
    bank = sampled.tustin(*ppf_block(46.0, 0.15, 0.4), FS)
    loop = sampled.causal_loop(plant_d, bank, 1.0, disturbance_input=1)
    assert loop.A0.shape == (6, 6)
    _, _, with_d = loop_and_parts()
    assert with_d.A0.shape == (4 + 4 + 2, 4 + 4 + 2)


def test_discrete_gain_margin_is_where_a_pole_leaves_the_unit_circle():
    _, _, loop = loop_and_parts()
    margin = loop.gain_margin()
    assert 0 < margin < np.inf
    assert discrete_stable(loop.eigenvalues(margin * (1 - 1e-6)))
    assert not discrete_stable(loop.eigenvalues(margin * (1 + 1e-6)))
    scan = np.linspace(0, margin * 0.999, 200)
    assert all(loop.max_abs_eigenvalue(a) < 1 for a in scan)


def test_negative_sign_flips_the_feedback():
    _, _, plus = loop_and_parts(1.0)
    _, _, minus = loop_and_parts(-1.0)
    np.testing.assert_allclose(plus.E, -minus.E)
    np.testing.assert_array_equal(plus.A0, minus.A0)


def test_s_plane_equivalent_inverts_z_equals_exp_s_t():
    s = np.array([-2.0 + 2j * np.pi * 30, -0.5 + 2j * np.pi * 400])
    back, f, zeta = sampled.s_plane_equivalent(np.exp(s / FS), 1 / FS)
    np.testing.assert_allclose(back, s, rtol=1e-12)
    np.testing.assert_allclose(f, np.abs(s) / (2 * np.pi), rtol=1e-12)
    np.testing.assert_allclose(zeta, -s.real / np.abs(s), rtol=1e-10)


def test_bad_sampling_frequency_and_prewarp_are_rejected():
    A, B, C, D = ppf_block(46.0, 0.15, 0.46)
    with pytest.raises(ValueError, match="fs"):
        sampled.tustin(A, B, C, D, 0.0)
    with pytest.raises(ValueError, match="Nyquist"):
        sampled.tustin(A, B, C, D, 2500.0, prewarp_hz=1300.0)
