"""The ``run`` stage's feedthrough compensation: the controller reads ``y - Dc u_held``.

With ideal converters that is, in every linear respect, the uncompensated loop on the plant whose
control -> sensor feedthrough is ``D - Dc`` (the sensor sample sees the held control through
``D``, so subtracting ``Dc`` times the same held control is the same as a smaller ``D``); the
oracle here runs that other plant, through the same ``simulate``, with the compensation off.
"""

import numpy as np
import pytest
from run_plants import FS, IDEAL, MODE2, ONE_FILTER, TWO_FILTERS, beam_plant, ppf_controller

from ppftool.errors import ParameterError
from ppftool.run import RandomSignal, RunSettings, Sine, run_record, simulate
from ppftool.summary import run_summary


@pytest.fixture(scope="module")
def plant():
    return beam_plant()


def _held(u, delay):
    """``u[k - m - 1]``: the control the sensor sees at sample k (0 before the first)."""
    m = int(np.floor(delay))
    return np.concatenate([np.zeros(m + 1), u[: u.size - m - 1]])


@pytest.mark.parametrize("delay", [0.0, 1.25])
def test_a_compensated_run_is_the_uncompensated_run_on_the_plant_with_d_minus_dc(plant, delay):
    A, B, C, D = plant
    controller, sign = ppf_controller(plant, TWO_FILTERS)
    dc = 1.7 * D[0, 0]
    shifted = (A, B, C, D - [[dc, 0.0]])
    kwargs = dict(
        fs=FS,
        sign=sign,
        disturbances=[Sine(MODE2, 0.3), RandomSignal(0.2)],
        settings=RunSettings(duration=1.0, t_on=0.3, delay=delay, seed=4, **IDEAL),
    )
    compensated = simulate(plant, controller, feedthrough_compensation=dc, **kwargs)
    oracle = simulate(shifted, controller, **kwargs)
    scale_u, scale_y = np.abs(oracle.u).max(), np.abs(oracle.y).max()
    assert scale_u > 0.01
    np.testing.assert_allclose(compensated.u, oracle.u, rtol=0, atol=1e-9 * scale_u)
    # the record keeps what the ADC read, the sensor of the plant as it is
    held = _held(compensated.u, delay)
    np.testing.assert_allclose(compensated.y - dc * held, oracle.y, rtol=0, atol=1e-9 * scale_y)
    assert np.abs(dc * held).max() > 1e-3 * scale_y
    assert compensated.metrics.spectral_radius == pytest.approx(
        oracle.metrics.spectral_radius, rel=1e-9
    )
    # not compensating is another loop
    plain = simulate(plant, controller, **kwargs)
    assert np.abs(plain.u - compensated.u).max() > 1e-3 * scale_u


def test_the_record_and_show_carry_the_compensation(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    dc = float(plant[3][0, 0])
    result = simulate(
        plant,
        controller,
        fs=FS,
        sign=sign,
        disturbances=[Sine(MODE2, 0.3)],
        settings=RunSettings(duration=0.5, t_on=0.2),
        feedthrough_compensation=dc,
    )
    assert result.feedthrough_compensation == dc
    record = run_record(result)
    assert record["feedthrough_compensation"] == dc
    summary = run_summary(record)
    assert summary["feedthrough_compensation"] == dc and summary["notes"] == []
    # a file written before compensation existed reads as none, its sines from rest
    old = {k: v for k, v in record.items() if k not in ("feedthrough_compensation", "sine_start")}
    assert run_summary(old)["feedthrough_compensation"] == 0.0
    assert run_summary(old)["sine_start"] == "rest"


def test_a_compensation_that_is_not_finite_names_its_parameter(plant):
    controller, sign = ppf_controller(plant, ONE_FILTER)
    with pytest.raises(ParameterError) as err:
        simulate(
            plant,
            controller,
            fs=FS,
            sign=sign,
            disturbances=[Sine(MODE2, 0.3)],
            settings=RunSettings(duration=0.2, t_on=0.1),
            feedthrough_compensation=float("nan"),
        )
    assert err.value.parameter == "feedthrough_compensation"
