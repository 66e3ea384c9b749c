"""The causal sampled loop (ppftool.numerics.discrete_loop): the loop matrix against a
step-by-step simulation written here from the per-sample equations, its eigenvalues against the
free decay of that simulation, its response against loop algebra and a simulated sine, the held
inputs, the discrete gain margin, and the sampled loop of a design."""

import numpy as np
import pytest
from helpers import ppf_block, two_mode_plant

from ppftool.errors import ParameterError
from ppftool.numerics import discrete_loop, sampling
from ppftool.numerics.continuous_loop import PpfFilter
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.rootlocus import discrete_stable
from ppftool.numerics.system import System

FS = 2500.0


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
    plant_d = sampling.zoh(two_mode_plant(), FS)
    bank = sampling.parallel(
        [
            sampling.tustin(ppf_block(46.0, 0.15, 0.46 / 0.8), FS),
            sampling.tustin(ppf_block(95.4, 0.18, 0.1), FS),
        ]
    )
    return (
        plant_d,
        bank,
        discrete_loop.causal_loop(plant_d, bank, sign, control_input=0, disturbance_input=1),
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
        _, f_eq, _ = sampling.s_plane_equivalent(z, loop.dt)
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
    Pu, Pw = discrete_loop.plant_response(plant_d, f, control_input=0, disturbance_input=1)
    K = bank.frequency_response(f)[:, 0, 0]
    np.testing.assert_allclose(
        loop.frequency_response(f), discrete_loop.closed_loop_response(Pu, Pw, K, 1.0), rtol=1e-10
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
    plant_d = sampling.zoh((A, B, C, np.zeros((1, 2))), FS)
    bank = sampling.tustin(ppf_block(46.0, 0.15, 0.4), FS)
    loop = discrete_loop.causal_loop(plant_d, bank, 1.0, disturbance_input=1)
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


def test_sampled_loop_is_the_causal_loop_of_the_zoh_plant_and_the_tustin_bank():
    plant = plant_from_state_space(two_mode_plant())
    filters = [PpfFilter(31.7, 46.0, 0.15, 0.3), PpfFilter(73.4, 95.4, 0.18, 0.1)]
    loop = discrete_loop.sampled_loop(plant, filters, -1.0, FS, prewarp=True)
    _, bank = sampling.filter_bank(filters, FS, "tustin", prewarp=True)
    ref = discrete_loop.causal_loop(sampling.zoh(two_mode_plant(), FS), bank, -1.0,
                                    control_input=0, disturbance_input=1)  # fmt: skip
    # the same loop up to the plant's balancing, a change of state coordinates
    np.testing.assert_allclose(
        np.sort_complex(loop.eigenvalues()), np.sort_complex(ref.eigenvalues()), rtol=1e-10
    )
    f = np.array([10.0, 31.7, 73.4])
    np.testing.assert_allclose(loop.frequency_response(f), ref.frequency_response(f), rtol=1e-9)
    # with every gain zero the loop is the open sampled plant's disturbance path
    opened = discrete_loop.sampled_loop(plant, [x.with_gain(0.0) for x in filters], -1.0, FS)
    _, Pw = discrete_loop.plant_response(
        sampling.zoh(plant, FS), f, control_input=0, disturbance_input=1
    )
    np.testing.assert_allclose(opened.frequency_response(f), Pw, rtol=1e-10)


def test_control_statespace_plant_and_controller_close_the_same_loop():
    plant_d, bank, loop = loop_and_parts()
    other = discrete_loop.causal_loop(plant_d.to_control(), bank.to_control(), 1.0,
                                      control_input=0, disturbance_input=1)  # fmt: skip
    np.testing.assert_array_equal(other.A0, loop.A0)
    np.testing.assert_array_equal(other.E, loop.E)


def test_loop_of_mismatched_or_continuous_systems_is_refused():
    plant_d, bank, _ = loop_and_parts()
    slow = System(*bank, dt=2 * bank.dt)
    with pytest.raises(ParameterError, match="differs"):
        discrete_loop.causal_loop(plant_d, slow)
    with pytest.raises(ParameterError, match="sampled"):
        discrete_loop.causal_loop(two_mode_plant(), bank)
