"""A random run's band-limited reduction around each targeted mode, and its window note.

The oracle is loop algebra on the sampled loop (:mod:`ppftool.numerics.discrete_loop`): the
sensor's PSD under white-in-band noise is ``|P_w|^2`` open loop and ``|P_w / (1 - sign P_u K)|^2``
closed loop, so the reduction in a band is the ratio of their integrals over it.
"""

import numpy as np
import pytest
from run_plants import IDEAL, ppf_controller

from ppftool.numerics.discrete_loop import closed_loop_response, plant_response
from ppftool.numerics.sampling import frequency_response, zoh_with_delay
from ppftool.numerics.system import System
from ppftool.run import RandomSignal, RunSettings, Sine, run_record, simulate
from ppftool.run_metrics import MIN_PERIODS
from ppftool.summary import run_summary, run_text

FS = 1000.0
F0 = 20.0


def one_mode_plant(f0=F0, zeta=0.02):
    """One collocated mode, inputs [control, disturbance], positive DC gain."""
    w = 2 * np.pi * f0
    A = np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    B = np.array([[0.0, 0.0], [w**2, 0.7 * w**2]])
    return A, B, np.array([[0.1, 0.0]]), np.array([[0.02, 0.0]])


def predicted_band_reduction(plant, controller, sign, lo, hi, fs=FS):
    f = np.linspace(lo, hi, 20001)
    p_u, p_w = plant_response(zoh_with_delay(plant, fs), f, control_input=0, disturbance_input=1)
    k = frequency_response(System(*controller, dt=1 / fs), f)[:, 0, 0]
    closed = closed_loop_response(p_u, p_w, k, sign)
    return 10 * np.log10(np.trapezoid(np.abs(p_w) ** 2, f) / np.trapezoid(np.abs(closed) ** 2, f))


def _run(plant, controller, sign, disturbances, **settings):
    return simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=disturbances,
        settings=RunSettings(**settings),
        mode_freq_hz=[F0],
        target_hz=[F0 * 1.01],
    )


def test_the_band_reduction_of_a_random_run_is_the_ratio_of_the_loops_band_powers():
    plant = one_mode_plant()
    controller, sign = ppf_controller(plant, [(1.4 * F0, 0.2, 0.5)], fs=FS)
    result = _run(
        plant, controller, sign, [RandomSignal(0.3, fmax_hz=100.0)], duration=600.0,
        t_on=300.0, seed=3, nperseg=4096, **IDEAL,
    )  # fmt: skip
    m = result.metrics
    (band,) = m.band_reduction_db
    assert band.freq_hz == F0  # the open-loop mode nearest the target
    assert (band.lo_hz, band.hi_hz) == pytest.approx((F0 / 1.2, F0 * 1.2))
    expected = predicted_band_reduction(plant, controller, sign, band.lo_hz, band.hi_hz)
    assert expected > 6  # the loop reduces the band's power several-fold ...
    assert band.reduction_db == pytest.approx(expected, abs=1.0)  # ... as the run measures
    assert m.reduction_db == band.reduction_db  # no sine: the worst band is the headline
    assert m.notes == ()
    summary = run_summary(run_record(result))
    assert summary["reduction_db"] == band.reduction_db
    (row,) = summary["band_reduction_db"]
    assert row["freq_hz"] == F0 and row["reduction_db"] == band.reduction_db
    assert row["band_hz"] == pytest.approx([F0 / 1.2, F0 * 1.2])
    assert "power in 16.67-24 Hz reduced" in run_text(summary)


def test_a_sine_keeps_the_headline_and_a_band_beyond_the_noise_is_not_reported():
    plant = one_mode_plant()
    controller, sign = ppf_controller(plant, [(1.4 * F0, 0.2, 0.5)], fs=FS)
    mixed = _run(
        plant, controller, sign, [Sine(F0, 0.05), RandomSignal(0.1)], duration=4.0, t_on=2.0,
        **IDEAL,
    )  # fmt: skip
    m = mixed.metrics
    assert m.reduction_db == m.sines[0].reduction_db and len(m.band_reduction_db) == 1
    above = _run(
        plant, controller, sign, [RandomSignal(0.1, fmax_hz=10.0)], duration=4.0, t_on=2.0,
        **IDEAL,
    )  # fmt: skip
    assert above.metrics.band_reduction_db == () and above.metrics.reduction_db is None
    never = _run(plant, controller, sign, [RandomSignal(0.1)], duration=4.0, t_on=None)
    assert never.metrics.band_reduction_db is None and never.metrics.notes == ()
    assert run_summary(run_record(never))["band_reduction_db"] is None


def test_a_short_window_before_switch_on_earns_a_note_naming_the_settings_that_fix_it():
    plant = one_mode_plant()
    controller, sign = ppf_controller(plant, [(1.4 * F0, 0.2, 0.5)], fs=FS)
    short = _run(plant, controller, sign, [RandomSignal(0.1)], duration=8.0, t_on=1.0)
    (note,) = short.metrics.notes
    # the measured window, the latter half of the 1 s before switch-on, holds 10 periods
    assert "the 0.5 s measured before switch-on holds 10 periods" in note.text()
    need = 2 * MIN_PERIODS / F0  # 2 s before switch-on, and as much after
    assert note.text().endswith(f"use t_on={need:g} and duration=8 or longer")
    flags = {"t_on": "--t-on", "duration": "--duration"}.get
    assert note.text(flags).endswith(f"use --t-on {need:g} and --duration 8 or longer")
    assert run_record(short, flags)["notes"] == note.text(flags)
    assert run_summary(run_record(short))["notes"] == [note.text()]
    # both windows short: the suggestion lengthens both
    both = _run(plant, controller, sign, [RandomSignal(0.1)], duration=1.5, t_on=1.0)
    assert both.metrics.notes[0].text().endswith("use t_on=2 and duration=4 or longer")
    # long enough, or a sine run: no note
    assert (
        _run(plant, controller, sign, [RandomSignal(0.1)], duration=8.0, t_on=4.0).metrics.notes
        == ()
    )
    assert (
        _run(plant, controller, sign, [Sine(F0, 0.1)], duration=2.0, t_on=1.0).metrics.notes == ()
    )
