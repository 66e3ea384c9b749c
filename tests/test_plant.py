"""The design plant (ppftool.numerics.plant): the identified plant's disturbance is its modal
part (the control path less its feedthrough), the model's is its second input, the balanced
realisation keeps the transfer functions of the matrices given, and every form of a system
(matrices, System, control.StateSpace, scipy.signal) gives the same plant."""

import control
import numpy as np
import pytest
import scipy.signal

from ppftool.errors import DataError, ParameterError
from ppftool.numerics.plant import Plant, plant_from_state_space
from ppftool.numerics.system import System


def two_mode(scale=1.0):
    """Two modes, inputs [control, disturbance], feedthrough on both; the states in units a
    factor ``scale`` apart (a badly balanced realisation when scale is far from 1)."""
    w = 2 * np.pi * np.array([20.0, 55.0])
    A = np.zeros((4, 4))
    for k in range(2):
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[0.0, 1.0], [-(w[k] ** 2), -0.03 * w[k]]]
    B = np.array([[0.0, 0.0], [w[0] ** 2, 0.4 * w[0] ** 2], [0.0, 0.0], [w[1] ** 2, -(w[1] ** 2)]])
    C = np.array([[1.0, 0.0, 0.5, 0.0]])
    D = np.array([[0.08, 0.01]])
    T = np.diag([1.0, 1.0, scale, scale])  # x = T z
    return np.linalg.solve(T, A @ T), np.linalg.solve(T, B), C @ T, D


def direct_response(A, B, C, D, f):
    """C (j w I - A)^-1 B + D by one solve per frequency."""
    n = A.shape[0]
    return np.array([C @ np.linalg.solve(2j * np.pi * x * np.eye(n) - A, B) + D for x in f])


def test_identified_plant_disturbance_is_the_control_path_without_feedthrough():
    A, B, C, D = two_mode()
    p = plant_from_state_space((A, B[:, :1], C, D[:, :1]))
    assert isinstance(p, Plant) and not p.separate_disturbance
    assert p.inputs == ("control", "disturbance") and p.outputs == ("sensor",)
    f = np.array([5.0, 20.0, 33.0, 300.0])
    both = p.frequency_response(f)[:, 0, :]
    np.testing.assert_allclose(both[:, 0] - both[:, 1], D[0, 0], rtol=1e-9)
    np.testing.assert_allclose(both[:, 0], direct_response(A, B, C, D, f)[:, 0, 0], rtol=1e-10)
    assert p.D_disturbance[0, 0] == 0.0 and p.D_control[0, 0] == D[0, 0]


def test_model_plant_keeps_its_disturbance_input_and_its_transfer_functions():
    A, B, C, D = two_mode(scale=1e-4)  # states 1e4 apart: balancing must not change the response
    p = plant_from_state_space((A, B, C, D))
    assert p.separate_disturbance
    f = np.geomspace(1, 500, 50)
    np.testing.assert_allclose(
        p.frequency_response(f), direct_response(A, B, C, D, f), rtol=1e-9, atol=1e-15
    )
    # the balanced A is a diagonal similarity of the given one: same eigenvalues
    np.testing.assert_allclose(
        np.sort_complex(p.poles()), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-12
    )
    assert p.control_dc_gain() == pytest.approx((D - C @ np.linalg.solve(A, B))[0, 0], rel=1e-10)


def test_every_form_of_a_system_gives_the_same_plant():
    A, B, C, D = two_mode()
    ref = plant_from_state_space((A, B, C, D))
    forms = [
        System(A, B, C, D),
        control.ss(A, B, C, D),
        scipy.signal.StateSpace(A, B, C, D),
        ref,
    ]
    for form in forms:
        p = plant_from_state_space(form)
        for mine, theirs in zip(p, ref):
            np.testing.assert_array_equal(mine, theirs)
        assert p.separate_disturbance


def test_named_inputs_choose_the_columns():
    A, B, C, D = two_mode()
    swapped = control.ss(A, B[:, ::-1], C, D[:, ::-1], inputs=["disturbance", "control"])
    p = plant_from_state_space(swapped)
    ref = plant_from_state_space((A, B, C, D))
    np.testing.assert_array_equal(p.B, ref.B)
    np.testing.assert_array_equal(p.D, ref.D)
    # explicit choices: by index, and the modal part on a two-input system
    q = plant_from_state_space((A, B, C, D), control_input=1, disturbance_input=0)
    np.testing.assert_array_equal(q.B, ref.B[:, ::-1])
    modal = plant_from_state_space((A, B, C, D), disturbance_input=0)
    assert not modal.separate_disturbance and modal.D[0, 1] == 0.0


def test_frequency_scaled_plant_scales_the_poles_and_keeps_the_static_gains():
    p = plant_from_state_space(two_mode())
    q = p.frequency_scaled(1.03)
    np.testing.assert_allclose(q.poles(), 1.03 * p.poles(), rtol=1e-12)
    np.testing.assert_allclose(q.dc_gain(), p.dc_gain(), rtol=1e-12)
    # G_q(j w) = G_p(j w / 1.03)
    np.testing.assert_allclose(q.response([30.9]), p.response([30.0]), rtol=1e-10)
    assert q.separate_disturbance and isinstance(q, Plant)


def test_modes_are_the_upper_half_poles_by_frequency():
    p = plant_from_state_space(two_mode())
    modes = p.modes()
    assert modes.size == 2 and np.all(modes.imag > 0)
    np.testing.assert_allclose(np.abs(modes) / (2 * np.pi), [20.0, 55.0], rtol=1e-12)


@pytest.mark.parametrize(
    "system, kwargs, parameter",
    [
        ("sampled", {}, "system"),
        ("two outputs", {}, "system"),
        ("three inputs", {}, "disturbance_input"),
        ("model", {"control_input": "force"}, "control_input"),
        ("model", {"disturbance_input": 2}, "disturbance_input"),
    ],
)
def test_what_is_no_design_plant_is_a_parameter_error(system, kwargs, parameter):
    A, B, C, D = two_mode()
    value = {
        "sampled": System(np.eye(4) * 0.5, B, C, D, dt=0.01),
        "two outputs": (A, B, np.vstack([C, C]), np.vstack([D, D])),
        "three inputs": (A, np.hstack([B, B[:, :1]]), C, np.hstack([D, D[:, :1]])),
        "model": (A, B, C, D),
    }[system]
    with pytest.raises(ParameterError) as info:
        plant_from_state_space(value, **kwargs)
    assert info.value.parameter == parameter


def test_a_plant_has_two_inputs_and_one_output():
    A, B, C, D = two_mode()
    with pytest.raises(DataError, match="input"):
        Plant(A, B[:, :1], C, D[:, :1])
    with pytest.raises(DataError, match="continuous"):
        Plant(A, B, C, D, dt=0.001)
