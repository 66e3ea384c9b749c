"""The System type against python-control and scipy.signal, which it converts from and to."""

import control
import numpy as np
import pytest
import scipy.signal

from ppftool.errors import DataError, ParameterError
from ppftool.numerics.system import System, as_system


def _two_mode():
    w = 2 * np.pi * np.array([10.0, 30.0])
    A = np.zeros((4, 4))
    for k in range(2):
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[0.0, 1.0], [-(w[k] ** 2), -0.04 * w[k]]]
    B = np.array([[0.0, 0.0], [1.0, 0.5], [0.0, 0.0], [-2.0, 1.0]])
    C = np.array([[1.0, 0.0, 1.0, 0.0]])
    D = np.array([[0.01, 0.0]])
    return A, B, C, D


def test_frequency_response_and_dc_gain_agree_with_python_control():
    s = System(*_two_mode(), inputs=("control", "disturbance"), outputs=("sensor",))
    f = np.array([0.0, 3.0, 10.0, 47.0])
    ours = s.frequency_response(f)
    theirs = control.frequency_response(s.to_control(), 2 * np.pi * f)
    np.testing.assert_allclose(ours[:, 0, :], np.moveaxis(theirs.complex[0], -1, 0), rtol=1e-12)
    np.testing.assert_allclose(s.dc_gain(), control.dcgain(s.to_control()).reshape(1, 2))


def test_sampled_system_response_and_dc_gain_agree_with_scipy():
    A, B, C, D = _two_mode()
    Ad, Bd, Cd, Dd, dt = scipy.signal.cont2discrete((A, B, C, D), 1e-3, method="zoh")
    s = System(Ad, Bd, Cd, Dd, dt)
    f = np.array([1.0, 10.0, 200.0])
    theirs = control.frequency_response(control.ss(Ad, Bd, Cd, Dd, dt), 2 * np.pi * f).complex
    np.testing.assert_allclose(s.frequency_response(f)[:, 0, :], np.moveaxis(theirs[0], -1, 0),
                               rtol=1e-10)  # fmt: skip
    # and by hand at one frequency: C (zI - A)^-1 B + D
    z = np.exp(2j * np.pi * f[1] * dt)
    by_hand = Cd @ np.linalg.solve(z * np.eye(4) - Ad, Bd) + Dd
    np.testing.assert_allclose(s.frequency_response(f[1:2])[0], by_hand, rtol=1e-12)
    # ZOH keeps the static gain: z = 1 of the sampled system is s = 0 of the continuous one
    np.testing.assert_allclose(s.dc_gain(), System(A, B, C, D).dc_gain(), rtol=1e-10)
    assert s.fs == pytest.approx(1000.0)


def test_round_trips_through_control_and_scipy_keep_matrices_names_and_dt():
    s = System(*_two_mode(), dt=None, inputs=("control", "disturbance"), outputs=("sensor",))
    back = as_system(s.to_control())
    assert back.inputs == ("control", "disturbance") and back.outputs == ("sensor",)
    assert back.dt is None
    for x, y in zip(s, back):
        np.testing.assert_array_equal(x, y)
    d = as_system(scipy.signal.StateSpace(*_two_mode(), dt=0.01))
    assert d.dt == 0.01 and d.is_discrete
    assert as_system(s.to_scipy()).dt is None


def test_transfer_functions_are_realised_with_the_same_response():
    tf = control.tf([2.0, 1.0], [1.0, 0.3, 9.0])
    s = as_system(tf)
    f = np.array([0.1, 0.5, 2.0])
    np.testing.assert_allclose(s.frequency_response(f)[:, 0, 0], tf(2j * np.pi * f), rtol=1e-10)
    z = as_system(scipy.signal.ZerosPolesGain([-1.0], [-2.0, -3.0], 4.0))
    assert float(z.dc_gain()[0, 0]) == pytest.approx(4.0 * 1.0 / 6.0)


def test_select_takes_ports_by_name_or_index():
    s = System(*_two_mode(), inputs=("control", "disturbance"))
    sub = s.select(inputs=["disturbance"])
    np.testing.assert_array_equal(sub.B, s.B[:, [1]])
    assert sub.inputs == ("disturbance",) and sub.D.shape == (1, 1)
    assert s.select(inputs=[1]).inputs == ("disturbance",)
    with pytest.raises(ParameterError, match="no input 'force'"):
        s.select(inputs=["force"])


def test_a_static_gain_has_no_states():
    s = System([], [], [], [[2.0]])
    assert s.n_states == 0 and s.B.shape == (0, 1) and s.C.shape == (1, 0)
    assert float(s.dc_gain()[0, 0]) == 2.0


@pytest.mark.parametrize(
    "matrices, fragment",
    [
        (([[0.0, 1.0]], [[1.0]], [[1.0]], [[0.0]]), "needs A"),
        (([[np.nan]], [[1.0]], [[1.0]], [[0.0]]), "NaN"),
    ],
)
def test_bad_matrices_are_data_errors(matrices, fragment):
    with pytest.raises(DataError, match=fragment):
        System(*matrices)


def test_bad_values_name_the_parameter():
    with pytest.raises(ParameterError, match="^plant: expected a ppftool System"):
        as_system(42, "plant")
    with pytest.raises(ParameterError, match="^plant: .*needs A"):
        as_system(([[0.0, 1.0]], [[1.0]], [[1.0]], [[0.0]]), "plant")
    with pytest.raises(DataError, match="dt"):
        System([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=-1.0)
    with pytest.raises(DataError, match="names"):
        System([[0.5]], [[1.0]], [[1.0]], [[0.0]], inputs=("a", "b"))


def test_zeros_agree_with_python_control():
    s = System(*_two_mode()).select(inputs=[0])
    ours, theirs = s.zeros(), control.zeros(s.to_control())
    assert ours.size == theirs.size == 4  # the feedthrough makes it biproper
    for z in ours:  # each zero has its counterpart (a conjugate pair: order does not matter)
        assert np.min(np.abs(theirs - z)) < 1e-9 * abs(z)
