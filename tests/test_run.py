"""Tests of the ``run`` stage's numerics: the sampled loop of PPF_T8.C on a continuous plant.

The plant is a 20-mode pinned-beam-like model built here from the closed form (modes at 8.30 n^2
Hz, the thesis's damping, slope-difference patch coupling, collocated sensor, static correction of
the truncated modes as feedthrough, negative DC gain), optionally with a 2-pole smoothing filter
on the control input (then ``A`` is not block diagonal). The controllers are Tustin PPF filters
built with ``scipy.signal.cont2discrete``. The oracles are independent: the analytic frequency
response, a fine-rate step-by-step simulation from ``cont2discrete`` (ZOH for the control, FOH for
the disturbance), the eigenvalues of the closed loop assembled from the same matrices, and the
plain numpy reference loop.
"""

import numpy as np
import pytest
import scipy.linalg
from scipy.signal import cont2discrete, welch

from ppftool.errors import ParameterError
from ppftool.loop import (
    disturbance_response,
    kernel_arguments,
    loop_kernel,
    modal_plant,
    reference_loop,
    sample_modes,
)
from ppftool.run import (
    DISTURBANCE_GRAMMAR,
    Chirp,
    FileSignal,
    RandomSignal,
    RunSettings,
    Sine,
    disturbance_signal,
    parse_disturbance,
    run_summary,
    simulate,
    sine_phasor,
)
from ppftool.statespace import frequency_response, pole_frequency_damping, upper_half

FS = 2500.0
LENGTH = 37 * 0.0254
PATCH = 0.0254
THESIS_ZETA = {2: 0.0078, 3: 0.0141, 4: 0.0117, 5: 0.0085, 6: 0.0030}
IDEAL = dict(saturation=None, adc_bits=0, dac_bits=0)


def _slope_difference(n, centre):
    k = n * np.pi / LENGTH
    return k * (np.cos(k * (centre + PATCH / 2)) - np.cos(k * (centre - PATCH / 2)))


def beam_plant(modes=20, smoothing_hz=None, truncated=200):
    """(A, B, C, D) of the pinned beam, inputs [control, disturbance], DC gain -0.12 V/V."""
    n_all = np.arange(1, truncated + 1)
    w = 2 * np.pi * 8.30 * n_all**2
    zeta = np.array([THESIS_ZETA.get(int(n), 0.01) for n in n_all])
    b_u = _slope_difference(n_all, 6 * 0.0254)
    b_w = 0.8 * _slope_difference(n_all, LENGTH - 14 * 0.0254)
    c = -b_u * 0.12 / np.sum(b_u**2 / w**2)  # collocated: every residue c b_u < 0
    rest = slice(modes, None)
    d_u, d_w = (
        np.sum(c[rest] * b_u[rest] / w[rest] ** 2),
        np.sum(c[rest] * b_w[rest] / w[rest] ** 2),
    )
    n = modes
    i = 2 * np.arange(n)
    A = np.zeros((2 * n, 2 * n))
    A[i, i + 1] = 1.0
    A[i + 1, i] = -(w[:n] ** 2)
    A[i + 1, i + 1] = -2 * zeta[:n] * w[:n]
    B = np.zeros((2 * n, 2))
    B[i + 1, 0], B[i + 1, 1] = b_u[:n], b_w[:n]
    C = np.zeros((1, 2 * n))
    C[0, i] = c[:n]
    D = np.array([[d_u, d_w]])
    if smoothing_hz is None:
        return A, B, C, D
    wf, zf = 2 * np.pi * smoothing_hz, 0.7071
    A2 = scipy.linalg.block_diag(A, [[0.0, 1.0], [-(wf**2), -2 * zf * wf]])
    A2[: 2 * n, 2 * n] = B[:, 0]  # the filter output drives the control patch
    B2 = np.zeros((2 * n + 2, 2))
    B2[: 2 * n, 1], B2[-1, 0] = B[:, 1], wf**2
    return A2, B2, np.hstack([C, [[d_u, 0.0]]]), np.array([[0.0, d_w]])


def control_dc_gain(plant):
    A, B, C, D = plant
    return float((D[:, :1] - C @ np.linalg.solve(A, B[:, :1]))[0, 0])


def ppf_controller(plant, filters, fs=FS):
    """Parallel Tustin PPF filters (freq Hz, zeta, share of the DC-gain bound) and the sign."""
    dc = control_dc_gain(plant)
    parts = []
    for f, zeta, share in filters:
        w = 2 * np.pi * f
        cont = (
            np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]]),
            np.array([[0.0], [share / abs(dc) * w**2]]),
            np.array([[1.0, 0.0]]),
            np.zeros((1, 1)),
        )
        parts.append(cont2discrete(cont, 1.0 / fs, method="bilinear")[:4])
    controller = (
        scipy.linalg.block_diag(*[p[0] for p in parts]),
        np.vstack([p[1] for p in parts]),
        np.hstack([p[2] for p in parts]),
        sum(p[3] for p in parts),
    )
    return controller, float(np.sign(dc))


MODE2 = 8.30 * 4  # 33.2 Hz
ONE_FILTER = [(1.45 * MODE2, 0.15, 0.5)]
TWO_FILTERS = [(1.45 * MODE2, 0.15, 0.5), (1.3 * 8.30 * 9, 0.18, 0.2)]


@pytest.fixture(scope="module")
def plant():
    return beam_plant()


def fine_step_simulation(plant, controller, sign, w, fs, M, K, k_on, delay):
    """The causal loop stepped at the fine rate from ``cont2discrete`` matrices (the oracle).

    ZOH for the control (held over each loop step, switching ``delay`` samples late), FOH for
    the disturbance (scipy's state ``xi = x - G w``, so ``x = xi + G w``), sensor read before the
    DAC writes. The delay's fraction must fall on the fine grid.
    """
    A, B, C, D = plant
    Ad, Bd, Cd, Dd = controller
    h = 1.0 / (fs * M)
    n = A.shape[0]
    Phi, Gu, *_ = cont2discrete((A, B[:, :1], C, D[:, :1]), h, method="zoh")
    Pf, Bf, _, G, _ = cont2discrete((A, B[:, 1:], np.eye(n), np.zeros((n, 1))), h, method="foh")
    whole = int(np.floor(delay))
    early = round((delay - whole) * M)
    xi, xu, xc = -G[:, 0] * w[0], np.zeros(n), np.zeros(Ad.shape[0])
    u, y, y_fine = np.zeros(K), np.zeros(K), np.zeros(K * M)
    held = 0.0
    for k in range(K):
        for j in range(M):
            jj = k * M + j
            out = (C @ (xi + G[:, 0] * w[jj] + xu))[0] + D[0, 1] * w[jj] + D[0, 0] * held
            y_fine[jj] = out
            if j == 0:
                y[k] = out
                u[k] = sign * ((Cd @ xc)[0] + Dd[0, 0] * out) if k >= k_on else 0.0
                xc = Ad @ xc + Bd[:, 0] * out
            i = k - whole - 1 if j < early else k - whole
            held = u[i] if i >= 0 else 0.0
            xi = Pf @ xi + Bf[:, 0] * w[jj]
            xu = Phi @ xu + Gu[:, 0] * held
    return y, u, y_fine


def closed_loop_eigenvalues(plant, controller, sign, fs=FS):
    """Eigenvalues of the causal sampled loop ``[x, xc, held u]`` from ZOH matrices."""
    A, B, C, D = plant
    Ad, Bd, Cd, Dd = controller
    Phi, Gam, *_ = cont2discrete((A, B[:, :1], C, D[:, :1]), 1.0 / fs, method="zoh")
    n, nc = A.shape[0], Ad.shape[0]
    N = n + nc + 1
    cy = np.zeros(N)
    cy[:n], cy[-1] = C[0], D[0, 0]
    cu = sign * Dd[0, 0] * cy
    cu[n : n + nc] += sign * Cd[0]
    T = np.zeros((N, N))
    T[:n, :n] = Phi
    T[:n] += np.outer(Gam[:, 0], cu)
    T[n : n + nc, n : n + nc] = Ad
    T[n : n + nc] += np.outer(Bd[:, 0], cy)
    T[-1] = cu
    return np.linalg.eigvals(T)


def era_poles(y, fs, rows=400, tol=1e-9):
    """Discrete poles of a free decay by the eigensystem realisation algorithm (Juang 1985)."""
    H0 = np.array([y[i : i + rows] for i in range(rows)])
    H1 = np.array([y[i + 1 : i + 1 + rows] for i in range(rows)])
    U, S, Vt = np.linalg.svd(H0)
    r = int(np.sum(S > tol * S[0]))
    root = np.diag(S[:r] ** -0.5)
    return np.linalg.eigvals(root @ U[:, :r].T @ H1 @ Vt[:r].T @ root)


# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("freq_hz", [40.0, 750.0])
def test_controller_off_sine_response_equals_analytic_steady_state(plant, freq_hz):
    gain = frequency_response(*plant, [freq_hz])[0, 0, 1]
    amplitude = 0.5 / abs(gain)  # about 0.5 V at the sensor: the 12-bit ADC is active
    controller, sign = ppf_controller(plant, ONE_FILTER)
    result = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[Sine(freq_hz, amplitude)],
        settings=RunSettings(duration=6.0, t_on=None),
    )
    last = slice(-int(2 * FS), None)
    measured = sine_phasor(result.t[last], result.y[last], freq_hz)
    expected = gain * amplitude
    assert abs(abs(measured) / abs(expected) - 1) < 0.005
    assert abs(np.degrees(np.angle(measured / expected))) < 1.0
    assert result.metrics.amplitude_after is None and result.metrics.reduction_db is None
    assert result.metrics.amplitude_before == pytest.approx(abs(expected), rel=0.005)
    assert not np.any(result.u)


@pytest.mark.parametrize("smoothing_hz", [None, 1500.0])
@pytest.mark.parametrize("delay", [0.0, 1.25])
def test_ideal_closed_loop_equals_fine_step_linear_simulation(smoothing_hz, delay):
    plant = beam_plant(smoothing_hz=smoothing_hz)
    controller, sign = ppf_controller(plant, TWO_FILTERS)
    disturbances = [Sine(40.0, 0.3), RandomSignal(0.2)]
    settings = RunSettings(duration=0.4, t_on=0.1, delay=delay, seed=3, store_fine=True, **IDEAL)
    result = simulate(
        plant, controller, fs=FS, sign=sign, disturbances=disturbances, settings=settings
    )
    K, M = result.n_steps, settings.oversample
    assert K == 1000 and result.stable
    w = disturbance_signal(disturbances, fs=FS, oversample=M, n_samples=K, seed=3)
    y, u, y_fine = fine_step_simulation(plant, controller, sign, w, FS, M, K, 250, delay)
    scale = np.abs(y).max()
    assert np.abs(result.y - y).max() < 1e-9 * scale
    assert np.abs(result.u - u).max() < 1e-9 * np.abs(u).max()
    assert np.abs(result.y_fine - y_fine).max() < 1e-9 * scale
    np.testing.assert_array_equal(result.d, w[: K * M : M])
    assert result.t_fine[M] == pytest.approx(1 / FS)


def test_free_decay_matches_closed_loop_eigenvalue_damping(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    t = np.arange(int(0.1 * FS * 8)) / (FS * 8)
    burst = FileSignal("burst.npy").with_samples(0.5 * np.sin(2 * np.pi * MODE2 * t))
    result = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[burst],
        settings=RunSettings(duration=1.2, t_on=0.0, **IDEAL),
    )
    decay = result.y[int(0.15 * FS) :]
    f_era, zeta_era = pole_frequency_damping(upper_half(np.log(era_poles(decay, FS) + 0j) * FS))
    s_loop = np.log(closed_loop_eigenvalues(plant, controller, sign) + 0j) * FS
    f_cl, zeta_cl = pole_frequency_damping(upper_half(s_loop))
    near_mode2 = np.flatnonzero(np.abs(f_cl - MODE2) < 3.0)
    assert near_mode2.size == 2  # the structural mode and the filter, coupled
    for i in near_mode2:
        j = np.argmin(np.abs(f_era - f_cl[i]))
        assert f_era[j] == pytest.approx(f_cl[i], rel=1e-6)
        assert zeta_era[j] == pytest.approx(zeta_cl[i], rel=1e-4)
    # the controller multiplies the targeted mode's damping (0.0078 open loop)
    assert zeta_cl[near_mode2].min() > 5 * THESIS_ZETA[2]


def test_compiled_loop_equals_reference_with_saturation_quantization_noise_and_delay(plant):
    controller, sign = ppf_controller(plant, TWO_FILTERS)
    settings = RunSettings(saturation=0.01, noise=2e-3, delay=0.4)
    K, M = 600, settings.oversample
    modal = modal_plant(*plant)
    modes = sample_modes(modal, FS, settings.delay)
    w = disturbance_signal(
        [Sine(MODE2, 0.5), RandomSignal(0.3)], fs=FS, oversample=M, n_samples=K, seed=1
    )
    yd = disturbance_response(modal, w, FS, M, K)
    noise = settings.noise * np.random.default_rng(7).standard_normal(K)
    args = kernel_arguments(
        modal,
        modes,
        *controller,
        sign,
        yd,
        noise,
        settings.converters(),
        100,
        settings.divergence_bound,
    )
    compiled = loop_kernel(*args)
    y, u = args[-3].copy(), args[-2].copy()
    reference = reference_loop(*args)
    assert compiled == reference
    assert compiled[0] == K and compiled[1] > 50  # saturation bit
    np.testing.assert_allclose(args[-3], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(args[-2], u, rtol=0, atol=1e-12)
    step = 20 / 4096 / 3.005
    assert np.allclose(y / step, np.round(y / step), atol=1e-9)  # on the ADC's codes
    assert np.allclose(u * 204.7, np.round(u * 204.7), atol=1e-9)  # on the DAC's codes


def test_large_disturbance_saturates_and_changes_the_result(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)

    def run(amplitude, saturation, dac_bits=12):
        settings = RunSettings(duration=1.0, t_on=0.5, saturation=saturation, dac_bits=dac_bits)
        return simulate(
            plant,
            controller,
            fs=FS,
            sign=sign,
            disturbances=[Sine(MODE2, amplitude)],
            settings=settings,
        )

    small = run(0.3, 1.2)
    assert small.metrics.saturated_fraction == 0.0
    # the DAC's +-10 V range clips too: the unclipped run needs an ideal DAC
    large, unclipped = run(30.0, 1.2), run(30.0, None, dac_bits=0)
    assert large.metrics.saturated_fraction > 0.1
    assert np.abs(large.u).max() == pytest.approx(1.2, abs=1 / 204.7)
    assert np.abs(unclipped.u).max() > 2.0
    assert np.abs(large.y - unclipped.y).max() > 0.05 * np.abs(unclipped.y).max()
    assert unclipped.metrics.saturated_fraction == 0.0


def test_converter_quantization_changes_the_result(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)

    def run(**bits):
        return simulate(
            plant,
            controller,
            fs=FS,
            sign=sign,
            disturbances=[Sine(MODE2, 0.05)],
            settings=RunSettings(duration=1.0, t_on=0.5, saturation=None, **bits),
        )

    ideal, adc, dac = (
        run(adc_bits=0, dac_bits=0),
        run(adc_bits=8, dac_bits=0),
        run(adc_bits=0, dac_bits=8),
    )
    step8 = 20 / 256 / 3.005
    assert np.allclose(adc.y / step8, np.round(adc.y / step8), atol=1e-9)
    assert np.abs(adc.y - ideal.y).max() > 0.1 * step8
    dac_scale = 254 / 20
    assert np.allclose(dac.u * dac_scale, np.round(dac.u * dac_scale), atol=1e-9)
    assert np.abs(dac.u - ideal.u).max() > 0.1 / dac_scale


def sampled_sensitivity(plant, controller, sign, freq_hz, fs=FS):
    """``1 - sign P_u K`` on the unit circle: P_u the ZOH control -> sensor response whose
    feedthrough sees the input held since the last sample, K the controller."""
    A, B, C, D = plant
    Ad, Bd, Cd, Dd = controller
    Phi, Gam, *_ = cont2discrete((A, B[:, :1], C, D[:, :1]), 1 / fs, method="zoh")
    out = []
    for z in np.exp(2j * np.pi * np.atleast_1d(freq_hz) / fs):
        p_u = (C @ np.linalg.solve(z * np.eye(A.shape[0]) - Phi, Gam))[0, 0] + D[0, 0] / z
        k = (Cd @ np.linalg.solve(z * np.eye(Ad.shape[0]) - Ad, Bd))[0, 0] + Dd[0, 0]
        out.append(1 - sign * p_u * k)
    return np.array(out)


def test_sine_reduction_matches_the_sampled_loop_sensitivity(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    result = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[Sine(MODE2, 0.3)],
        settings=RunSettings(duration=8.0, **IDEAL),
    )
    sensitivity = sampled_sensitivity(plant, controller, sign, MODE2)[0]
    g_w = frequency_response(*plant, [MODE2])[0, 0, 1]
    m = result.metrics
    assert m.amplitude_after == pytest.approx(abs(g_w / sensitivity) * 0.3, rel=1e-3)
    steady_db = 20 * np.log10(abs(sensitivity))
    assert steady_db > 6  # the mode is well damped ...
    # ... and the measured reduction is that, less the build-up missing at switch-on (2 s)
    assert steady_db - 1.0 < m.reduction_db < steady_db
    assert m.stable and m.spectral_radius < 1 and m.sines[0].freq_hz == MODE2


def test_random_run_measures_rms_and_frf_change_at_the_controlled_mode(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    modes_hz = 8.30 * np.arange(1, 21) ** 2
    result = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[RandomSignal(0.3, fmax_hz=400.0)],
        settings=RunSettings(duration=40.0, t_on=20.0, seed=5, **IDEAL),
        mode_freq_hz=modes_hz,
    )
    m = result.metrics
    # RMS over the settled halves of the spans before and after switch-on
    y = result.y
    assert m.rms_before == pytest.approx(np.sqrt(np.mean(y[int(10 * FS) : int(20 * FS)] ** 2)))
    assert m.rms_after == pytest.approx(np.sqrt(np.mean(y[int(30 * FS) :] ** 2)))
    f = m.frf_freq_hz
    band = (f > 42) & (f < 66)  # between modes 2 and 3, away from the peaks (a zero near 55 Hz)
    g_w = frequency_response(*plant, f[band])[:, 0, 1]
    g_closed = g_w / sampled_sensitivity(plant, controller, sign, f[band])
    assert np.abs(m.frf_open[band] - g_w).max() < 0.05 * np.abs(g_w).max()
    assert np.abs(m.frf_closed[band] - g_closed).max() < 0.05 * np.abs(g_closed).max()
    changes = {round(c.freq_hz, 1): c.change_db for c in m.mode_peak_change_db}
    assert max(changes) < 400  # only modes in the random band are reported
    assert changes[MODE2] < -5
    # positive feedback softens the beam below the filter: mode 1 grows, by at most the
    # DC loop gain's 1 / (1 - 0.5) = 6 dB plus estimation error
    assert 2 < changes[8.3] < 9
    summary = run_summary(result)
    assert summary["mode_peak_change_db"][1]["freq_hz"] == pytest.approx(MODE2)
    assert summary["reduction_db"] is None and summary["rms_before"] == m.rms_before


def test_divergence_stops_the_run_and_clipping_holds_an_unstable_loop(plant):
    controller, sign = ppf_controller(plant, [(1.45 * MODE2, 0.15, 20.0)])  # 20 x the DC bound
    settings = RunSettings(duration=2.0, t_on=0.5, **IDEAL)
    diverged = simulate(
        plant, controller, fs=FS, sign=sign, disturbances=[Sine(MODE2, 0.3)], settings=settings
    )
    m = diverged.metrics
    assert m.diverged and not m.stable and m.spectral_radius > 1
    assert int(0.5 * FS) < diverged.n_steps < int(2.0 * FS)
    assert diverged.y.size == diverged.n_steps
    assert max(abs(diverged.y[-1]), abs(diverged.u[-1])) > settings.divergence_bound
    assert m.amplitude_after is None and m.amplitude_before is not None
    # with the thesis's saturation and converters the same loop cannot diverge: it limit-cycles
    clipped = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[Sine(MODE2, 0.3)],
        settings=RunSettings(duration=2.0, t_on=0.5),
    )
    c = clipped.metrics
    assert not c.diverged and not c.stable and clipped.n_steps == int(2.0 * FS)
    assert c.saturated_fraction > 0.5
    assert run_summary(clipped)["stable"] is False


@pytest.mark.parametrize(
    "spec",
    [
        "sine:abc:1",
        "sine:30",
        "sine:30:1:2",
        "sine:-3:1",
        "random:",
        "random:0",
        "chirp:1:2",
        "noise:1",
        "",
        "file:",
        "sine:nan:1",
    ],
)
def test_bad_disturbance_spec_is_refused_with_the_grammar(spec):
    with pytest.raises(ParameterError) as err:
        parse_disturbance(spec)
    assert err.value.option == "--disturbance"
    assert DISTURBANCE_GRAMMAR in str(err.value)


def test_disturbance_specs_parse_and_print_back():
    for spec, expected in [
        ("sine:33:0.3", Sine(33.0, 0.3)),
        ("random:0.1:500", RandomSignal(0.1, 500.0)),
        ("random:0.1", RandomSignal(0.1)),
        ("chirp:5:300:0.2", Chirp(5.0, 300.0, 0.2)),
    ]:
        assert parse_disturbance(spec) == expected
        assert parse_disturbance(spec).spec == spec
    assert parse_disturbance("file:C:/runs/d.npy").path == "C:/runs/d.npy"


def test_random_disturbance_has_its_rms_no_power_above_fmax_and_follows_the_seed():
    def signal(seed):
        return disturbance_signal(
            [RandomSignal(0.2, 300.0)], fs=FS, oversample=4, n_samples=20000, seed=seed
        )

    w = signal(1)
    assert np.sqrt(np.mean(w**2)) == pytest.approx(0.2, rel=1e-12)
    f, p = welch(w, fs=4 * FS, nperseg=4096)
    assert p[f > 400].max() < 1e-6 * p[f < 250].mean()
    np.testing.assert_array_equal(w, signal(1))
    assert not np.array_equal(w, signal(2))


def test_file_signal_is_zero_after_its_end_and_chirp_sweeps():
    samples = np.arange(1.0, 6.0)
    w = disturbance_signal(
        [FileSignal("d.csv").with_samples(samples[:, None])], fs=FS, oversample=2, n_samples=5
    )
    np.testing.assert_array_equal(w, [1, 2, 3, 4, 5, 0, 0, 0, 0, 0, 0])
    sweep = disturbance_signal([Chirp(10.0, 100.0, 0.5)], fs=FS, oversample=1, n_samples=5000)
    assert np.abs(sweep).max() == pytest.approx(0.5, rel=1e-3) and sweep[0] == pytest.approx(0)


@pytest.mark.parametrize(
    "settings, option",
    [
        (RunSettings(duration=1.0, t_on=2.0), "--t-on"),
        (RunSettings(t_on=-1.0), "--t-on"),
        (RunSettings(duration=0.0), "--duration"),
        (RunSettings(adc_bits=1), "--adc-bits"),
        (RunSettings(saturation=0.0), "--saturation"),
        (RunSettings(delay=-0.5), "--delay"),
        (RunSettings(oversample=0), "--oversample"),
    ],
)
def test_bad_settings_name_their_option(settings, option):
    with pytest.raises(ParameterError) as err:
        settings.validate()
    assert err.value.option == option


def test_t_on_never_runs_open_loop_and_decimation_keeps_every_nth_sample(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    full = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[Sine(MODE2, 0.3)],
        settings=RunSettings(duration=1.0, t_on=float("inf")),
    )
    tenth = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[Sine(MODE2, 0.3)],
        settings=RunSettings(duration=1.0, t_on=None, decimate=10),
    )
    np.testing.assert_array_equal(tenth.y, full.y[::10])
    np.testing.assert_array_equal(tenth.t, full.t[::10])
    assert full.metrics.spectral_radius is None and full.metrics.stable
    assert run_summary(tenth)["t_on"] is None


def test_thesis_beam_one_filter_rule_design_reduces_its_mode_as_predicted():
    """Chapter 6.1: one filter on the ~33 Hz mode at 2500 Hz; the measured sine reduction is at
    least the sampled loop's predicted |T_open / T_closed| less 1 dB; the ~75 Hz mode changes by
    a small amount (the thesis saw slight growth there; on this model it is reduced)."""
    from ppftool import design as ppf
    from ppftool import ppfloop, sampled
    from ppftool.model import build_model

    m = build_model()
    plant = ppfloop.plant_from_state_space(m.A, m.B, m.C, m.D, disturbance_input=1)
    result = ppf.design(plant, [33.0])
    ctrl = ppfloop.discrete_controller(result.filters, 2500.0, False)
    loop = sampled.causal_loop(
        ppfloop.zoh_plant(plant, 2500.0), ctrl, result.sign, control_input=0, disturbance_input=1
    )
    f = np.array([33.2, 74.7])
    predicted = 20 * np.log10(
        np.abs(loop.frequency_response(f, scale=0.0) / loop.frequency_response(f))
    )
    measured = []
    for freq in f:
        run_result = simulate(
            m,
            (ctrl.A, ctrl.B, ctrl.C, ctrl.D),
            fs=2500.0,
            sign=result.sign,
            disturbances=[parse_disturbance(f"sine:{freq}:0.3")],
        )
        assert run_result.stable
        measured.append(run_result.metrics.reduction_db)
    assert measured[0] >= predicted[0] - 1.0
    assert measured[0] > 6  # the controlled mode, reduced several-fold
    assert abs(measured[1]) < 6 and abs(measured[1] - predicted[1]) < 1.0
