"""The compiled loop kernel against its plain-numpy reference and the sampled loop's eigenvalues.

The plant and controllers are ``run_plants``' (the 20-mode pinned-beam-like model, Tustin PPF
filters); the eigenvalue oracle assembles the causal sampled loop from ``cont2discrete`` ZOH
matrices, independently of the modal form the kernel runs on.
"""

import numpy as np
import pytest
from run_plants import (
    FS,
    MODE2,
    ONE_FILTER,
    TWO_FILTERS,
    beam_plant,
    closed_loop_eigenvalues,
    ppf_controller,
)

from ppftool.errors import DataError
from ppftool.numerics.discrete_loop import causal_loop
from ppftool.numerics.modal_sampling import disturbance_response, modal_plant, sample_modes
from ppftool.numerics.sampling import zoh_with_delay
from ppftool.numerics.simulation import (
    Converters,
    LoopInput,
    LoopOutput,
    _loop_kernel,
    loop_input,
    loop_kernel,
    loop_spectral_radius,
    reference_loop,
)
from ppftool.numerics.system import System
from ppftool.run import RunSettings
from ppftool.run_disturbances import RandomSignal, Sine, disturbance_signal


@pytest.fixture(scope="module")
def plant():
    return beam_plant()


def _loop(plant, filters, *, K=600, delay=0.0, k_on=100, noise=0.0, dc=0.0, **settings):
    """The kernel's argument for a run of ``K`` steps under the given RunSettings fields."""
    controller, sign = ppf_controller(plant, filters)
    s = RunSettings(delay=delay, noise=noise, **settings)
    modal = modal_plant(plant)
    modes = sample_modes(modal, FS, s.delay)
    M = s.oversample
    w = disturbance_signal(
        [Sine(MODE2, 0.5), RandomSignal(0.3)], fs=FS, oversample=M, n_samples=K, seed=1
    )
    return loop_input(
        modal,
        modes,
        controller,
        sign=sign,
        disturbance_response=disturbance_response(modal, w, FS, M, K),
        noise=noise * np.random.default_rng(7).standard_normal(K) if noise else np.zeros(0),
        converters=s.converters(),
        switch_on_step=k_on,
        divergence_bound=s.divergence_bound,
        feedthrough_compensation=dc,
    )


def _assert_same(compiled: LoopOutput, reference: LoopOutput):
    assert (compiled.n_steps, compiled.n_clipped, compiled.diverged) == (
        reference.n_steps,
        reference.n_clipped,
        reference.diverged,
    )
    for name in ("y", "u", "sensor"):
        a, b = getattr(compiled, name), getattr(reference, name)
        assert a.shape == b.shape == (compiled.n_steps,)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))


def test_compiled_loop_equals_reference_with_saturation_quantization_noise_and_delay(plant):
    p = _loop(plant, TWO_FILTERS, saturation=0.01, noise=2e-3, delay=0.4)
    compiled = loop_kernel(p)
    _assert_same(compiled, reference_loop(p))
    assert compiled.n_steps == 600 and compiled.n_clipped > 50 and not compiled.diverged
    step = 20 / 4096 / 3.005
    assert np.allclose(compiled.y / step, np.round(compiled.y / step), atol=1e-9)  # ADC codes
    assert np.allclose(compiled.u * 204.7, np.round(compiled.u * 204.7), atol=1e-9)  # DAC codes
    assert not np.any(compiled.u[:100])  # switched on at step 100
    # the sensor as read is the true sensor plus noise, quantized
    assert np.abs(compiled.y - compiled.sensor).max() < 4 * 2e-3 + step


@pytest.mark.parametrize("delay", [0.0, 1.0, 2.6])
def test_compiled_loop_equals_reference_ideal_with_whole_and_fractional_delays(plant, delay):
    p = _loop(plant, ONE_FILTER, delay=delay, saturation=None, adc_bits=0, dac_bits=0)
    compiled = loop_kernel(p)
    _assert_same(compiled, reference_loop(p))
    assert compiled.n_clipped == 0
    np.testing.assert_array_equal(compiled.y, compiled.sensor)  # ideal ADC, no noise


def test_both_loops_stop_at_the_same_step_when_the_loop_diverges(plant):
    p = _loop(plant, [(1.45 * MODE2, 0.15, 20.0)], K=3000, saturation=None, adc_bits=0, dac_bits=0)
    compiled = loop_kernel(p)
    _assert_same(compiled, reference_loop(p))
    assert compiled.diverged and 100 < compiled.n_steps < 3000
    assert max(abs(compiled.sensor[-1]), abs(compiled.u[-1])) > p.divergence_bound


def test_loop_input_fixes_every_fields_type_for_one_compiled_signature(plant):
    p = _loop(plant, ONE_FILTER)
    assert isinstance(p, LoopInput) and isinstance(p.converters, Converters)
    for name, value in p._asdict().items():
        if isinstance(value, np.ndarray):
            assert value.dtype == np.float64 and value.flags.c_contiguous, name
    assert isinstance(p.switch_on_step, np.int64) and isinstance(p.delay_whole, np.int64)
    assert all(isinstance(v, np.float64) for v in p.converters)
    assert p.Ad.shape == (2, 2) and p.Bd.shape == p.Cd.shape == (2,)
    assert len(_loop_kernel.dispatcher.signatures) == 1


def test_loop_input_refuses_a_controller_that_is_not_siso(plant):
    modal = modal_plant(plant)
    with pytest.raises(DataError, match="1 input and 1 output"):
        loop_input(
            modal,
            sample_modes(modal, FS),
            (np.eye(2), np.ones((2, 2)), np.ones((1, 2)), np.zeros((1, 2))),
            sign=1.0,
            disturbance_response=np.zeros(10),
            noise=np.zeros(0),
            converters=Converters(),
            switch_on_step=0,
            divergence_bound=1e6,
        )


@pytest.mark.parametrize("delay", [0.0, 0.5, 1.0, 2.25])
@pytest.mark.parametrize("filters", [ONE_FILTER, TWO_FILTERS], ids=["one", "two"])
def test_spectral_radius_is_that_of_the_sampled_loop_assembled_from_zoh(plant, filters, delay):
    p = _loop(plant, filters, delay=delay)
    controller, sign = ppf_controller(plant, filters)
    expected = np.max(np.abs(closed_loop_eigenvalues(plant, controller, sign, delay=delay)))
    assert loop_spectral_radius(p) == pytest.approx(expected, rel=1e-9)


def test_spectral_radius_exceeds_one_for_a_gain_past_the_stability_limit(plant):
    assert loop_spectral_radius(_loop(plant, [(1.45 * MODE2, 0.15, 20.0)])) > 1
    assert loop_spectral_radius(_loop(plant, ONE_FILTER)) < 1


def test_a_static_gain_controller_has_no_states_and_runs_the_same(plant):
    modal = modal_plant(plant)
    modes = sample_modes(modal, FS, 0.5)
    gain = System(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[2.0]], dt=1 / FS)
    p = loop_input(
        modal,
        modes,
        gain,
        sign=-1.0,
        disturbance_response=np.sin(np.arange(500) / 10.0),
        noise=np.zeros(0),
        converters=Converters(),
        switch_on_step=50,
        divergence_bound=1e6,
    )
    assert p.Ad.shape == (0, 0) and p.Bd.size == 0
    compiled = loop_kernel(p)
    _assert_same(compiled, reference_loop(p))
    np.testing.assert_allclose(compiled.u[50:], -2.0 * compiled.y[50:], rtol=1e-15)


@pytest.mark.parametrize("delay", [0.0, 1.4])
def test_compiled_loop_equals_reference_with_feedthrough_compensation(plant, delay):
    d_control = plant[3][0, 0]
    for dc, settings in ((d_control, {}), (2.5 * d_control, dict(saturation=0.02, noise=1e-3))):
        p = _loop(plant, TWO_FILTERS, delay=delay, dc=dc, **settings)
        assert p.feedthrough_compensation == dc != 0
        compiled = loop_kernel(p)
        _assert_same(compiled, reference_loop(p))
        if not settings:  # the record keeps the ADC reading: only the controller compensates
            step = 20 / 4096 / 3.005
            np.testing.assert_allclose(
                compiled.y, np.round(compiled.sensor / step) * step, rtol=0, atol=1e-12
            )
            assert np.abs(dc * compiled.u).max() > 3 * step
    # and it changes the control
    plain = loop_kernel(_loop(plant, TWO_FILTERS, delay=delay))
    assert np.abs(plain.u - compiled.u).max() > 1e-3


@pytest.mark.parametrize("delay", [0.0, 0.5, 2.25])
def test_spectral_radius_with_compensation_is_that_of_the_loop_on_the_plant_with_d_minus_dc(
    plant, delay
):
    A, B, C, D = plant
    controller, sign = ppf_controller(plant, TWO_FILTERS)
    for dc in (D[0, 0], -3.0 * D[0, 0]):
        p = _loop(plant, TWO_FILTERS, delay=delay, dc=dc)
        shifted = (A, B, C, D - [[dc, 0.0]])
        loop = causal_loop(
            zoh_with_delay(shifted, FS, delay),
            System(*controller, dt=1 / FS),
            sign,
            control_input=0,
            disturbance_input=1,
        )
        assert loop_spectral_radius(p) == pytest.approx(loop.max_abs_eigenvalue(), rel=1e-9)
    # the compensation moves the loop's poles: the radius differs from the uncompensated one
    assert loop_spectral_radius(p) != pytest.approx(
        loop_spectral_radius(_loop(plant, TWO_FILTERS, delay=delay)), rel=1e-6
    )
