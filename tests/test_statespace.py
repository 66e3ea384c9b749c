"""State-space helpers (ppftool.numerics.statespace): transmission zeros against python-control
and scipy's tf2zpk, the frequency response against python-control and, on a defective A (the
linear-solve path), against its closed form, and pole frequency and damping in closed form."""

import control
import numpy as np
import pytest
import scipy.signal
from helpers import in_matched_order

from ppftool.errors import ParameterError
from ppftool.numerics import statespace as ss


def assert_same_roots(ours, theirs, tol=1e-7):
    """The same multiset of complex numbers, each matched to its nearest (by assignment)."""
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.size == theirs.size
    paired = in_matched_order(ours, theirs)
    scale = np.maximum(np.abs(paired), 1.0)
    assert np.all(np.abs(ours - paired) <= tol * scale), (ours, theirs)


def random_stable(rng, n, m, p):
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_siso_zeros_agree_with_tf2zpk_and_python_control(seed):
    A, B, C, D = random_stable(np.random.default_rng(seed), 5, 1, 1)
    ours = ss.transmission_zeros(A, B, C, D)
    num, den = scipy.signal.ss2tf(A, B, C, D)
    z, _, _ = scipy.signal.tf2zpk(num[0], den)
    assert_same_roots(ours, z)
    assert_same_roots(ours, control.zeros(control.ss(A, B, C, D)))


def test_strictly_proper_zeros_and_a_square_mimo_system():
    rng = np.random.default_rng(7)
    A, B, C, _ = random_stable(rng, 4, 1, 1)
    D = np.zeros((1, 1))  # relative degree >= 1: fewer finite zeros than states
    ours = ss.transmission_zeros(A, B, C, D)
    assert ours.size == 3
    assert_same_roots(ours, control.zeros(control.ss(A, B, C, D)))
    A, B, C, D = random_stable(rng, 5, 2, 2)
    ours = ss.transmission_zeros(A, B, C, D)
    assert_same_roots(ours, control.zeros(control.ss(A, B, C, D)))
    # at a transmission zero the system matrix loses rank
    for z in ours:
        rosenbrock = np.block([[z * np.eye(5) - A, -B], [C, D]])
        assert np.linalg.svd(rosenbrock, compute_uv=False)[-1] < 1e-8 * np.linalg.norm(rosenbrock)


def test_zeros_need_a_square_system():
    A, B, C, D = random_stable(np.random.default_rng(1), 3, 2, 1)
    with pytest.raises(ParameterError, match="square"):
        ss.transmission_zeros(A, B, C, D)


def test_frequency_response_agrees_with_python_control():
    A, B, C, D = random_stable(np.random.default_rng(4), 6, 2, 3)
    f = np.geomspace(0.01, 10, 40)
    ours = ss.frequency_response(A, B, C, D, f)
    assert ours.shape == (40, 3, 2)
    theirs = control.frequency_response(control.ss(A, B, C, D), 2 * np.pi * f).complex
    np.testing.assert_allclose(ours, np.moveaxis(theirs, -1, 0), rtol=1e-10)


def test_defective_a_takes_the_solve_path_and_matches_the_closed_form():
    # a Jordan block: eigenvectors parallel, cond(V) infinite; C (sI - A)^-1 B = 1 / (s + 1)^2
    f = np.geomspace(0.01, 10, 25)
    s = 2j * np.pi * f
    jordan = ss.frequency_response([[-1.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0, f)
    np.testing.assert_allclose(jordan[:, 0, 0], 1 / (s + 1) ** 2, rtol=1e-12)
    # split the double pole a little: the eigenvector path, the same response to that order
    split = ss.frequency_response(
        [[-1.0, 1.0], [0.0, -1.0 - 1e-6]], [[0.0], [1.0]], [[1.0, 0.0]], 0, f
    )
    np.testing.assert_allclose(split[:, 0, 0], 1 / ((s + 1) * (s + 1 + 1e-6)), rtol=1e-8)
    np.testing.assert_allclose(split, jordan, rtol=1e-5)


def test_pole_frequency_and_damping_in_closed_form():
    wn = 2 * np.pi * np.array([1.0, 30.0, 300.0])
    zeta = np.array([0.001, 0.1, 0.7])
    poles = wn * (-zeta + 1j * np.sqrt(1 - zeta**2))
    f, z = ss.pole_frequency_damping(np.concatenate([poles, poles.conj()]))
    np.testing.assert_allclose(f, np.tile(wn / (2 * np.pi), 2), rtol=1e-12)
    np.testing.assert_allclose(z, np.tile(zeta, 2), rtol=1e-9)
    f0, z0 = ss.pole_frequency_damping([0.0, -5.0, 5.0])
    np.testing.assert_allclose(f0, [0.0, 5 / (2 * np.pi), 5 / (2 * np.pi)])
    np.testing.assert_allclose(z0, [1.0, 1.0, -1.0])


def test_upper_half_keeps_one_of_each_pair_by_magnitude():
    values = np.array([-1 + 5j, -1 - 5j, -3.0, -0.2 + 1j, -0.2 - 1j, -0.1 + 1e-12j])
    np.testing.assert_array_equal(ss.upper_half(values, tol=1e-9), [-0.2 + 1j, -1 + 5j])


def test_sampled_frequency_response_agrees_with_python_control():
    A, B, C, D = random_stable(np.random.default_rng(5), 4, 2, 1)
    Ad, Bd, Cd, Dd, dt = scipy.signal.cont2discrete((A, B, C, D), 0.05, method="zoh")
    f = np.linspace(0.0, 9.9, 30)  # up to just below Nyquist (10 Hz)
    ours = ss.sampled_frequency_response(Ad, Bd, Cd, Dd, f, dt)
    theirs = control.frequency_response(control.ss(Ad, Bd, Cd, Dd, dt), 2 * np.pi * f).complex
    np.testing.assert_allclose(ours, np.moveaxis(theirs, -1, 0), rtol=1e-10)
