"""Continuous to sampled (ppftool.numerics.sampling): ZOH and Tustin against scipy's
cont2discrete and python-control's sample_system, prewarping exact at its frequency, the matched
filter's poles and zeros, the parallel bank against the sum of its filters, ZOH against the exact
step response, the sampling zeros against their Euler-Frobenius limit, and the delayed plant
against lsim of the continuous plant driven by the delayed control."""

import control
import numpy as np
import pytest
import scipy.linalg
from helpers import ppf_block, two_mode_plant
from scipy.signal import cont2discrete, lsim, tf2ss

from ppftool.errors import ParameterError
from ppftool.numerics import sampling
from ppftool.numerics.continuous_loop import PpfFilter
from ppftool.numerics.system import System

FS = 2500.0
#: The thesis's Table 6.1 filters (two-mode controller).
THESIS_FILTERS = (PpfFilter(73.4, 95.4, 0.18, 0.34), PpfFilter(31.7, 46.0, 0.15, 0.2362))


def continuous_response(A, B, C, D, freq_hz):
    s = 2j * np.pi * np.asarray(freq_hz)
    return np.array([(C @ np.linalg.solve(si * np.eye(A.shape[0]) - A, B) + D)[0, 0] for si in s])


# ---- Tustin and ZOH ---------------------------------------------------------------------------


@pytest.mark.parametrize("prewarp_hz", [None, 46.0])
def test_tustin_equals_scipy_bilinear_and_python_control(prewarp_hz):
    A, B, C, D = ppf_block(46.0, 0.15, 0.46)
    d = sampling.tustin((A, B, C, D), FS, prewarp_hz=prewarp_hz)
    ts = 1 / FS
    if prewarp_hz is None:
        ref = cont2discrete((A, B, C, D), ts, method="bilinear")
        for ours, theirs in zip(d, ref[:4]):
            np.testing.assert_allclose(
                ours, theirs, rtol=0, atol=1e-12 * max(1, np.abs(theirs).max())
            )
    kwargs = {} if prewarp_hz is None else {"prewarp_frequency": 2 * np.pi * prewarp_hz}
    ctl = control.sample_system(control.ss(A, B, C, D), ts, method="tustin", **kwargs)
    # same realization up to a state change: compare the transfer function on the unit circle
    f = np.linspace(1, 1200, 300)
    theirs = ctl(np.exp(2j * np.pi * f * ts))
    np.testing.assert_allclose(d.frequency_response(f)[:, 0, 0], np.ravel(theirs), rtol=1e-12,
                               atol=1e-14)  # fmt: skip
    assert d.dt == ts and d.is_discrete


@pytest.mark.parametrize("prewarp", [False, True])
def test_each_design_filter_equals_scipy_bilinear_and_python_control(prewarp):
    blocks, _ = sampling.filter_bank(THESIS_FILTERS, FS, "tustin", prewarp)
    ts = 1 / FS
    for f, block in zip(THESIS_FILTERS, blocks):
        w0 = f.omega if prewarp else None
        ctl = control.sample_system(f.block().to_control(), ts, "tustin", prewarp_frequency=w0)
        ts_map = 2 * np.tan(f.omega * ts / 2) / f.omega if prewarp else ts
        ref = cont2discrete(tuple(f.block()), ts_map, method="bilinear")[:4]
        for mine, scipy_m, ctl_m in zip(block, ref, (ctl.A, ctl.B, ctl.C, ctl.D)):
            np.testing.assert_allclose(mine, scipy_m, rtol=0, atol=1e-12)
            np.testing.assert_allclose(mine, ctl_m, rtol=0, atol=1e-12)
        assert block.dt == ts and block.inputs == ("sensor",)


def test_prewarped_filters_have_exactly_the_continuous_gain_at_their_own_frequency():
    warped, _ = sampling.filter_bank(THESIS_FILTERS, FS, prewarp=True)
    plain, _ = sampling.filter_bank(THESIS_FILTERS, FS)
    for f, w, p in zip(THESIS_FILTERS, warped, plain):
        exact = f.response(2j * np.pi * f.freq_hz)
        assert w.frequency_response([f.freq_hz])[0, 0, 0] == pytest.approx(exact, rel=1e-12)
        assert abs(p.frequency_response([f.freq_hz])[0, 0, 0] - exact) > 1e-4 * abs(exact)


def test_tustin_s_gives_the_discrete_response_of_the_continuous_filter():
    A, B, C, D = ppf_block(95.4, 0.18, 0.34)
    f = np.linspace(0.5, 1249, 500)
    for prewarp in (None, 95.4):
        d = sampling.tustin((A, B, C, D), FS, prewarp_hz=prewarp)
        w = 2 * np.pi * 95.4
        s = sampling.tustin_s(f, FS, prewarp)
        np.testing.assert_allclose(
            d.frequency_response(f)[:, 0, 0],
            0.34 * w**2 / (s**2 + 2 * 0.18 * w * s + w**2),
            rtol=1e-10,
            atol=1e-13,
        )  # the response vanishes at Nyquist


def test_zoh_matches_the_continuous_step_response_at_the_samples():
    A, B, C, D = two_mode_plant()
    d = sampling.zoh((A, B[:, :1], C, D[:, :1]), FS)
    # exact continuous step response y(t) = C A^-1 (e^{At} - I) B + D, sampled
    k = np.arange(40)
    x, ys = np.zeros((4, 1)), []
    for _ in k:
        ys.append((d.C @ x + d.D)[0, 0])  # the step has been applied since t = 0
        x = d.A @ x + d.B
    exact = [
        (C @ np.linalg.solve(A, scipy.linalg.expm(A * kk / FS) - np.eye(4)) @ B[:, :1])[0, 0]
        + D[0, 0]
        for kk in k
    ]
    np.testing.assert_allclose(ys, exact, rtol=1e-9, atol=1e-12)


def test_zoh_filter_equals_scipy_zoh():
    f = THESIS_FILTERS[0]
    block = sampling.discrete_filter(f, FS, "zoh")
    ref = cont2discrete(tuple(f.block()), 1 / FS, method="zoh")[:4]
    for a, b in zip(block, ref):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["zoh", "bilinear"])
def test_a_multi_input_plant_samples_as_scipy_cont2discrete(method):
    # sampling writes cont2discrete's formulas itself (scipy.signal's import costs start-up)
    A, B, C, D = two_mode_plant()
    ours = (sampling.zoh if method == "zoh" else sampling.tustin)((A, B, C, D), FS)
    ref = cont2discrete((A, B, C, D), 1 / FS, method=method)[:4]
    for a, b in zip(ours, ref):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


def test_system_control_statespace_and_matrices_sample_alike():
    A, B, C, D = two_mode_plant()
    ref = sampling.zoh((A, B, C, D), FS)
    named = System(A, B, C, D, inputs=("control", "disturbance"))
    for system in (named, control.ss(A, B, C, D)):
        for a, b in zip(sampling.zoh(system, FS), ref):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(sampling.tustin(system, FS, 40.0), sampling.tustin((A, B, C, D), FS, 40.0)):
            np.testing.assert_array_equal(a, b)
    assert sampling.zoh(named, FS).inputs == ("control", "disturbance")


def test_matched_filter_has_the_mapped_poles_of_python_control_and_the_dc_gain():
    for f in THESIS_FILTERS:
        block = sampling.matched_filter(f, FS)
        tf = control.tf([f.gain * f.omega**2], [1.0, 2 * f.zeta * f.omega, f.omega**2])
        ref = control.sample_system(tf, 1 / FS, "matched")
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(block.A)), np.sort_complex(ref.poles()), rtol=1e-12
        )
        dc = block.frequency_response([0.0])[0, 0, 0]
        assert dc.real == pytest.approx(f.gain, rel=1e-12)
        # both zeros at z = -1 (Franklin & Powell): no response at Nyquist
        assert abs(block.frequency_response([FS / 2])[0, 0, 0]) < 1e-12 * f.gain
        # the controllable canonical form, as scipy's tf2ss realises the same K(z)
        den = np.real(np.poly(np.linalg.eigvals(block.A)))
        num = np.polymul([1.0, 2.0, 1.0], [f.gain * den.sum() / 4.0])
        for mine, theirs in zip(block, tf2ss(num, den)):
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-12)


# ---- the bank ------------------------------------------------------------------------------


@pytest.mark.parametrize("method", sampling.FILTER_METHODS)
def test_parallel_bank_response_is_the_sum_of_the_filters(method):
    blocks, bank = sampling.filter_bank(THESIS_FILTERS, FS, method)
    f = np.linspace(0.5, FS / 2 - 1, 400)
    total = sum(b.frequency_response(f)[:, 0, 0] for b in blocks)
    np.testing.assert_allclose(
        bank.frequency_response(f)[:, 0, 0], total, rtol=0, atol=1e-12 * abs(total).max()
    )
    assert bank.A.shape == (4, 4)
    np.testing.assert_array_equal(bank.A[:2, 2:], 0.0)
    np.testing.assert_array_equal(bank.A[2:, :2], 0.0)
    assert bank.D[0, 0] == pytest.approx(sum(b.D[0, 0] for b in blocks))


def test_parallel_rejects_mixed_sample_times_and_no_system():
    a = sampling.tustin(ppf_block(46.0, 0.15, 0.46), 2500.0)
    b = sampling.tustin(ppf_block(46.0, 0.15, 0.46), 2000.0)
    with pytest.raises(ParameterError, match="sample time"):
        sampling.parallel([a, b])
    with pytest.raises(ParameterError, match="at least one"):
        sampling.parallel([])


@pytest.mark.parametrize(
    "call, parameter",
    [
        (lambda: sampling.tustin(ppf_block(46.0, 0.15, 0.46), 0.0), "fs"),
        (lambda: sampling.tustin(ppf_block(46.0, 0.15, 0.46), 2500.0, 1300.0), "prewarp_hz"),
        (lambda: sampling.zoh(ppf_block(46.0, 0.15, 0.46), -1.0), "fs"),
        (lambda: sampling.discrete_filter(THESIS_FILTERS[0], FS, "euler"), "method"),
        (lambda: sampling.discrete_filter(THESIS_FILTERS[0], FS, "zoh", True), "prewarp"),
        (lambda: sampling.zoh_with_delay(ppf_block(46.0, 0.15, 0.46), FS), "plant"),
        (lambda: sampling.zoh_with_delay(two_mode_plant(), FS, -1.0), "delay"),
    ],
)
def test_bad_arguments_are_parameter_errors(call, parameter):
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.parameter == parameter


# ---- sampling zeros and the computational delay -------------------------------------------


def test_zoh_zeros_of_a_relative_degree_4_chain_converge_to_the_euler_frobenius_roots():
    """A mode times a second-order actuator: the three zeros at infinity of the continuous plant
    map, as Ts -> 0, to the roots of z^3 + 11 z^2 + 11 z + 1 (Astrom & Wittenmark)."""
    w1, w2 = 2 * np.pi * 30.0, 2 * np.pi * 500.0
    mode = control.ss([[0, 1], [-(w1**2), -2 * 0.01 * w1]], [[0], [w1**2]], [[1, 0]], [[0]])
    actuator = control.ss([[0, 1], [-(w2**2), -2 * 0.5 * w2]], [[0], [w2**2]], [[1, 0]], [[0]])
    chain = control.series(mode, actuator)
    limit = np.array([-9.898979485566356, -1.0, -0.10102051443364379])
    np.testing.assert_allclose(np.sort(np.roots([1, 11, 11, 1]).real), limit, rtol=1e-12)
    errors = []
    for fs in (1e4, 1e5, 1e6, 1e7):
        zeros = sampling.sampled_zeros(sampling.zoh(chain, fs))
        assert zeros.size == 3
        assert np.max(np.abs(zeros.imag)) < 1e-9
        errors.append(np.max(np.abs(np.sort(zeros.real) - limit) / np.abs(limit)))
    assert all(b < a / 5 for a, b in zip(errors, errors[1:]))  # first order in Ts
    assert errors[-1] < 2e-4


@pytest.mark.parametrize("delay", [0.5, 1.0, 2.5])
def test_delayed_plant_samples_the_continuous_plant_driven_by_the_delayed_control(delay):
    """lsim of the continuous plant on a half-sample grid, the control applied delay samples
    late (ZOH), read at the sample instants just before the DAC writes."""
    A, B, C, D = two_mode_plant()
    rng = np.random.default_rng(6)
    n = 200
    u, w = rng.standard_normal(n), rng.standard_normal(n)
    d = sampling.zoh_with_delay((A, B, C, D), FS, delay)
    x = np.zeros(d.n_states)
    y = np.empty(n)
    for k in range(n):
        y[k] = (d.C @ x)[0] + (d.D @ [u[k], w[k]])[0]
        x = d.A @ x + d.B @ np.array([u[k], w[k]])
    half = 2 * n
    t = np.arange(half) / (2 * FS)
    shift = int(round(2 * delay))  # the delay in half samples
    u_fine = np.concatenate([np.zeros(shift), np.repeat(u, 2)])[:half]
    w_fine = np.repeat(w, 2)
    inputs = np.column_stack([u_fine, w_fine])
    _, _, states = lsim((A, B, C, np.zeros((1, 2))), inputs, t, interp=False)
    # the sample at kT sees the inputs held just before kT (the DAC writes after the ADC reads)
    before = np.vstack([[0.0, 0.0], inputs[:-1]])
    expected = states @ C[0] + before @ D[0]
    np.testing.assert_allclose(y, expected[::2], rtol=0, atol=1e-9 * np.abs(expected).max())


def test_no_delay_is_the_plain_zoh():
    plant = two_mode_plant()
    for a, b in zip(sampling.zoh_with_delay(plant, FS, 0.0), sampling.zoh(plant, FS)):
        np.testing.assert_array_equal(a, b)


# ---- sampled responses and poles -------------------------------------------------------------


def test_sampled_frequency_response_is_the_transfer_function_on_the_unit_circle():
    d = sampling.zoh(two_mode_plant(), FS)
    f = np.array([3.0, 31.7, 400.0])
    z = np.exp(2j * np.pi * f / FS)
    by_hand = [d.C @ np.linalg.solve(zk * np.eye(4) - d.A, d.B) + d.D for zk in z]
    np.testing.assert_allclose(sampling.frequency_response(d, f), by_hand, rtol=1e-12)


def test_s_plane_equivalent_inverts_z_equals_exp_s_t():
    s = np.array([-2.0 + 2j * np.pi * 30, -0.5 + 2j * np.pi * 400])
    back, f, zeta = sampling.s_plane_equivalent(np.exp(s / FS), 1 / FS)
    np.testing.assert_allclose(back, s, rtol=1e-12)
    np.testing.assert_allclose(f, np.abs(s) / (2 * np.pi), rtol=1e-12)
    np.testing.assert_allclose(zeta, -s.real / np.abs(s), rtol=1e-10)
    assert np.isneginf(sampling.s_plane_equivalent([0.0], 1 / FS)[0][0].real)
