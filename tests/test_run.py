"""Tests of the ``run`` stage: the sampled loop of PPF_T8.C on a continuous plant, end to end.

The plants and controllers are ``run_plants``' (a 20-mode pinned-beam-like model from the closed
form, Tustin PPF filters from ``scipy.signal.cont2discrete``). The oracles are independent: the
analytic frequency response, a fine-rate step-by-step simulation from ``cont2discrete`` (ZOH for
the control, FOH for the disturbance), the eigenvalues of the closed loop assembled from the same
matrices and the sampled loop's sensitivity. The numerics' own tests are in test_simulation.py
and test_modal_sampling.py, the disturbances' in test_run_disturbances.py.
"""

import control
import numpy as np
import pytest
from run_plants import (
    FS,
    IDEAL,
    MODE2,
    ONE_FILTER,
    THESIS_ZETA,
    TWO_FILTERS,
    beam_plant,
    closed_loop_eigenvalues,
    ppf_controller,
)
from scipy.signal import cont2discrete

from ppftool.errors import DataError, ParameterError
from ppftool.numerics.statespace import frequency_response, pole_frequency_damping, upper_half
from ppftool.numerics.system import System
from ppftool.run import (
    FileSignal,
    RandomSignal,
    RunSettings,
    Sine,
    run_record,
    simulate,
)
from ppftool.run_disturbances import disturbance_signal
from ppftool.run_metrics import sine_phasor
from ppftool.summary import run_summary


@pytest.fixture(scope="module")
def plant():
    return beam_plant()


def run_loop(plant, controller, sign, disturbances, **settings):
    """``simulate`` at the test rate with the given RunSettings fields."""
    return simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=disturbances,
        settings=RunSettings(**settings),
    )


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
    result = run_loop(plant, controller, sign, [Sine(freq_hz, amplitude)], duration=6.0, t_on=None)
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
    settings = RunSettings(
        duration=0.4, t_on=0.1, delay=delay, seed=3, store_fine=True, sine_start="rest", **IDEAL
    )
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
    result = run_loop(plant, controller, sign, [burst], duration=1.2, t_on=0.0, **IDEAL)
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
        return run_loop(
            plant,
            controller,
            sign,
            [Sine(MODE2, 0.05)],
            duration=1.0,
            t_on=0.5,
            saturation=None,
            **bits,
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
    sensitivity = sampled_sensitivity(plant, controller, sign, MODE2)[0]
    g_w = frequency_response(*plant, [MODE2])[0, 0, 1]
    steady_db = 20 * np.log10(abs(sensitivity))
    assert steady_db > 6  # the mode is well damped
    for start in ("steady", "rest"):
        result = run_loop(
            plant, controller, sign, [Sine(MODE2, 0.3)], duration=8.0, sine_start=start, **IDEAL
        )
        m = result.metrics
        assert m.amplitude_after == pytest.approx(abs(g_w / sensitivity) * 0.3, rel=1e-3)
        assert m.stable and m.spectral_radius < 1 and m.sines[0].freq_hz == MODE2
        if start == "steady":  # the open-loop steady state before, the closed-loop one after
            assert m.amplitude_before == pytest.approx(abs(g_w) * 0.3, rel=1e-6)
            assert m.reduction_db == pytest.approx(steady_db, abs=0.01)
        else:  # less the build-up missing at switch-on (2 s)
            assert steady_db - 1.0 < m.reduction_db < steady_db - 0.05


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
    summary = run_summary(run_record(result))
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
    clipped = run_loop(plant, controller, sign, [Sine(MODE2, 0.3)], duration=2.0, t_on=0.5)
    c = clipped.metrics
    assert not c.diverged and not c.stable and clipped.n_steps == int(2.0 * FS)
    assert c.saturated_fraction > 0.5
    assert run_summary(run_record(clipped))["stable"] is False


@pytest.mark.parametrize(
    "settings, parameter",
    [
        (RunSettings(duration=1.0, t_on=2.0), "t_on"),
        (RunSettings(t_on=-1.0), "t_on"),
        (RunSettings(duration=0.0), "duration"),
        (RunSettings(adc_bits=1), "adc_bits"),
        (RunSettings(adc_gain=0.0), "adc_gain"),
        (RunSettings(saturation=0.0), "saturation"),
        (RunSettings(delay=-0.5), "delay"),
        (RunSettings(oversample=0), "oversample"),
        (RunSettings(decimate=0), "decimate"),
        (RunSettings(nperseg=8), "nperseg"),
        (RunSettings(divergence_bound=0.0), "divergence_bound"),
    ],
)
def test_bad_settings_name_their_field(settings, parameter):
    with pytest.raises(ParameterError) as err:
        settings.validate()
    assert err.value.parameter == parameter
    assert str(err.value).startswith(f"{parameter}: ")


def test_t_on_never_runs_open_loop_and_decimation_keeps_every_nth_sample(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    full = run_loop(plant, controller, sign, [Sine(MODE2, 0.3)], duration=1.0, t_on=float("inf"))
    tenth = run_loop(
        plant, controller, sign, [Sine(MODE2, 0.3)], duration=1.0, t_on=None, decimate=10
    )
    np.testing.assert_array_equal(tenth.y, full.y[::10])
    np.testing.assert_array_equal(tenth.t, full.t[::10])
    assert full.metrics.spectral_radius is None and full.metrics.stable
    assert run_summary(run_record(tenth))["t_on"] is None


def test_plant_and_controller_may_be_control_scipy_or_system_objects(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    kwargs = dict(fs=FS, sign=sign, disturbances=[Sine(MODE2, 0.3)])
    settings = RunSettings(duration=0.6, t_on=0.2)
    reference = simulate(plant, controller, settings=settings, **kwargs)
    as_objects = simulate(
        control.ss(*plant),
        System(*controller, dt=1 / FS),
        settings=settings,
        **kwargs,
    )
    np.testing.assert_array_equal(as_objects.y, reference.y)
    np.testing.assert_array_equal(as_objects.u, reference.u)


@pytest.mark.parametrize(
    "change, parameter",
    [
        (dict(fs=0.0), "fs"),
        (dict(sign=0.5), "sign"),
        (dict(plant="beam"), "plant"),
        (dict(controller=System([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=1e-3)), "controller"),
        (dict(disturbances=[Sine(12000.0, 0.1)]), "disturbances"),
    ],
)
def test_bad_arguments_name_their_parameter(plant, change, parameter):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    arguments = dict(
        plant=plant, controller=controller, fs=FS, sign=sign, disturbances=[Sine(MODE2, 0.3)]
    )
    with pytest.raises(ParameterError) as err:
        simulate(**{**arguments, **change}, settings=RunSettings(duration=0.2, t_on=0.1))
    assert err.value.parameter == parameter


def test_a_plant_without_two_inputs_is_a_data_error(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    A, B, C, D = plant
    with pytest.raises(DataError, match="2 inputs"):
        simulate(
            (A, B[:, :1], C, D[:, :1]),
            controller,
            fs=FS,
            sign=sign,
            disturbances=[Sine(MODE2, 0.3)],
            settings=RunSettings(duration=0.2, t_on=0.1),
        )


def test_the_adc_gain_sets_the_quantization_step(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)

    def run(adc_gain):
        settings = RunSettings(duration=0.4, t_on=0.2, adc_bits=8, dac_bits=0, adc_gain=adc_gain)
        return simulate(
            plant, controller, fs=FS, sign=sign, disturbances=[Sine(MODE2, 3.0)], settings=settings
        ).y

    for gain in (3.005, 12.0):
        step = 20 / 256 / gain
        y = run(gain)
        assert np.allclose(y / step, np.round(y / step), atol=1e-9)
        assert np.unique(np.round(y / step)).size > 20
    coarse, fine_step = run(3.005), 20 / 256 / 12.0
    assert not np.allclose(coarse / fine_step, np.round(coarse / fine_step), atol=1e-6)


def test_thesis_beam_one_filter_reduces_its_mode_as_the_sampled_loop_predicts():
    """Chapter 6.1 on the analytic model: one filter at 1.45 x the ~33 Hz mode at 2500 Hz; the
    measured sine reduction is at least the sampled loop's predicted |S| less 1 dB (the build-up
    missing at switch-on); the ~75 Hz mode changes by a small amount, as predicted."""
    from ppftool.model import build_model

    m = build_model()
    beam = (m.A, m.B, m.C, m.D)
    mode2, mode3 = float(m.freq_hz[1]), float(m.freq_hz[2])
    controller, sign = ppf_controller(beam, [(1.45 * mode2, 0.15, 0.5)])
    measured, predicted = [], []
    for freq in (mode2, mode3):
        result = simulate(beam, controller, fs=FS, sign=sign, disturbances=[Sine(freq, 0.3)])
        assert result.stable
        measured.append(result.metrics.reduction_db)
        sensitivity = sampled_sensitivity(beam, controller, sign, freq)[0]
        predicted.append(20 * np.log10(abs(sensitivity)))
    assert measured[0] >= predicted[0] - 1.0
    assert measured[0] > 6  # the controlled mode, reduced several-fold
    assert abs(measured[1]) < 6 and abs(measured[1] - predicted[1]) < 1.0


# ------------------------------------------------------------------------------------------
# sines in steady state from the start


def one_mode_plant(f0=10.0, zeta=0.01, d_w=0.02):
    """One collocated mode, inputs [control, disturbance], a disturbance feedthrough."""
    w = 2 * np.pi * f0
    A = np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    B = np.array([[0.0, 0.0], [w**2, 0.7 * w**2]])
    return A, B, np.array([[0.1, 0.0]]), np.array([[0.03, d_w]])


def test_a_steady_sine_has_its_closed_form_response_from_the_first_sample():
    plant = one_mode_plant()
    A, B, C, D = plant
    freq, amplitude = 10.3, 0.4
    jw = 2j * np.pi * freq
    gain = amplitude * ((C @ np.linalg.solve(jw * np.eye(2) - A, B[:, 1]))[0] + D[0, 1])
    controller, sign = ppf_controller(plant, [(14.0, 0.2, 0.5)])
    result = run_loop(
        plant, controller, sign, [Sine(freq, amplitude)], duration=1.0, t_on=None, store_fine=True,
        **IDEAL,
    )  # fmt: skip
    expected = np.imag(gain * np.exp(jw * result.t))
    np.testing.assert_allclose(result.y, expected, rtol=0, atol=1e-12 * abs(gain))
    fine = np.imag(gain * np.exp(jw * result.t_fine))
    np.testing.assert_allclose(result.y_fine, fine, rtol=0, atol=1e-12 * abs(gain))
    first_period = slice(0, int(round(FS / freq)))
    assert abs(sine_phasor(result.t[first_period], result.y[first_period], freq)) == (
        pytest.approx(abs(gain), rel=1e-3)
    )
    assert result.metrics.amplitude_before == pytest.approx(abs(gain), rel=1e-9)
    np.testing.assert_allclose(result.d, amplitude * np.sin(2 * np.pi * freq * result.t))
    # from rest the lightly damped mode (time constant 1.6 s) is far from there after 0.25 s
    rest = run_loop(
        plant, controller, sign, [Sine(freq, amplitude)], duration=1.0, t_on=None,
        sine_start="rest", **IDEAL,
    )  # fmt: skip
    assert np.abs(rest.y[: int(0.25 * FS)]).max() < 0.6 * abs(gain)


def test_a_rest_start_runs_the_loop_on_the_disturbance_simulated_from_rest(plant):
    """``sine_start='rest'`` is the code path before steady sines: the whole disturbance signal,
    sines included, through the modal plant from rest, then the loop."""
    from ppftool.numerics.modal_sampling import disturbance_response, modal_plant, sample_modes
    from ppftool.numerics.simulation import loop_input, loop_kernel

    controller, sign = ppf_controller(plant, TWO_FILTERS)
    disturbances = [Sine(MODE2, 0.3), RandomSignal(0.1), Sine(75.0, 0.2)]
    settings = RunSettings(duration=0.8, t_on=0.3, delay=0.5, sine_start="rest", seed=2)
    result = simulate(
        plant, controller, fs=FS, sign=sign, disturbances=disturbances, settings=settings
    )
    K, M = 2000, settings.oversample
    w = disturbance_signal(disturbances, fs=FS, oversample=M, n_samples=K, seed=2)
    modal = modal_plant(plant)
    out = loop_kernel(
        loop_input(
            modal,
            sample_modes(modal, FS, 0.5),
            controller,
            sign=sign,
            disturbance_response=disturbance_response(modal, w, FS, M, K),
            noise=np.zeros(0),
            converters=settings.converters(),
            switch_on_step=750,
            divergence_bound=settings.divergence_bound,
        )
    )
    np.testing.assert_array_equal(result.y, out.y)
    np.testing.assert_array_equal(result.u, out.u)
    np.testing.assert_array_equal(result.d, w[: K * M : M])
    steady = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=disturbances,
        settings=RunSettings(duration=0.8, t_on=0.3, delay=0.5, seed=2),
    )
    assert np.abs(steady.y - result.y).max() > 0.1 * np.abs(result.y).max()
    record = run_record(steady)
    assert record["sine_start"] == "steady" and run_record(result)["sine_start"] == "rest"
    assert run_summary(record)["sine_start"] == "steady"


def test_sine_start_must_be_steady_or_rest():
    with pytest.raises(ParameterError) as err:
        RunSettings(sine_start="warm").validate()
    assert err.value.parameter == "sine_start"
