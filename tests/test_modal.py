"""Modal form against closed forms and scipy: modal blocks, partial fractions of state spaces and
of zeros-poles-gain."""

import control
import numpy as np
import pytest
import scipy.signal

from ppftool.errors import DataError
from ppftool.numerics.modal import modal_blocks, modal_fractions, zpk_fractions
from ppftool.numerics.system import System


def test_modal_blocks_respond_as_one_degree_of_freedom_oscillators():
    omega, zeta = np.array([2.0, 30.0]), np.array([0.05, 0.01])
    b = np.array([[1.0, 0.5], [-2.0, 3.0]])
    c = np.array([[0.7, 0.2]])
    c_rate = np.array([[0.0, 0.01]])
    d = np.array([[0.1, 0.0]])
    s = modal_blocks(omega, zeta, b, c, d, c_rate, inputs=("u", "w"), outputs=("y",))
    assert s.inputs == ("u", "w") and s.outputs == ("y",) and s.n_states == 4
    f = np.array([0.0, 0.3, 4.77, 11.0])
    jw = 2j * np.pi * f[:, None, None]
    # q_k = b_k u / (w_k^2 - w^2 + 2 j zeta_k w_k w); y = sum (c + j w c_rate) q + d u
    modal = (c[0] + jw[..., 0] * c_rate[0])[:, :, None] * b[None, :, :]
    modal /= (omega**2 + 2 * zeta * omega * jw[..., 0] + jw[..., 0] ** 2)[:, :, None]
    expected = modal.sum(axis=1)[:, None, :] + d
    np.testing.assert_allclose(s.frequency_response(f), expected, rtol=1e-12)


def _mixed_system():
    """Two modes, a real pole and a smoothing-like coupling: A not block diagonal, 2 in, 2 out."""
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [-400.0, -0.8, 0.0, 0.0, 3.0],
            [0.0, 0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, -1.0e4, -2.0, 1.0],
            [0.0, 0.0, 0.0, 0.0, -50.0],
        ]
    )
    B = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, -2.0], [50.0, 0.0]])
    C = np.array([[1.0, 0.0, 2.0, 0.0, 0.0], [0.0, 0.1, 0.0, 0.0, 1.0]])
    D = np.array([[0.0, 0.01], [0.0, 0.0]])
    return A, B, C, D


def test_partial_fractions_have_the_systems_frequency_response_and_dc_gain():
    system = System(*_mixed_system())
    fractions = modal_fractions(system)
    assert fractions.poles.size == 3 and np.count_nonzero(fractions.paired) == 2
    assert fractions.residues.shape == (3, 2, 2)
    f = np.array([0.0, 1.0, 3.18, 15.9, 100.0])
    np.testing.assert_allclose(
        fractions.frequency_response(f), system.frequency_response(f), rtol=1e-11, atol=1e-14
    )
    static = fractions.static_gains().sum(axis=0) + fractions.feedthrough
    np.testing.assert_allclose(static, system.dc_gain(), rtol=1e-11, atol=1e-15)


def test_partial_fractions_agree_with_scipy_residue():
    A, B, C, D = _mixed_system()
    fractions = modal_fractions(control.ss(A, B, C, D)).channel(0, 1)
    num, den = scipy.signal.ss2tf(A, B, C, D, input=1)
    r, p, k = scipy.signal.residue(num[0], den)
    assert np.allclose(k, [D[0, 1]]) or (k.size == 0 and D[0, 1] == 0)
    for pole, residue in zip(fractions.poles, fractions.residues[:, 0, 0]):
        j = np.argmin(np.abs(p - pole))
        assert p[j] == pytest.approx(pole, rel=1e-10)
        assert r[j] == pytest.approx(residue, rel=1e-8)
    assert float(fractions.feedthrough[0, 0]) == D[0, 1]


def test_a_defective_a_has_no_partial_fractions():
    jordan = np.array([[-1.0, 1.0], [0.0, -1.0]])
    with pytest.raises(DataError, match="defective"):
        modal_fractions((jordan, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]), "plant")


def test_repeated_poles_with_a_full_set_of_eigenvectors_are_fine():
    fractions = modal_fractions((-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
    np.testing.assert_allclose(fractions.evaluate(1.0), np.eye(2) / 2)


@pytest.mark.parametrize(
    "zpk",
    [
        scipy.signal.ellip(9, 0.1, 100.0, 2 * np.pi * 1000.0, analog=True, output="zpk"),
        scipy.signal.butter(8, 2 * np.pi * 300.0, analog=True, output="zpk"),
        scipy.signal.cheby1(4, 1.0, 2 * np.pi * 50.0, btype="highpass", analog=True, output="zpk"),
    ],
    ids=["ellip9", "butter8", "cheby1-highpass"],
)
def test_zpk_fractions_have_the_filters_response(zpk):
    fractions = zpk_fractions(*zpk)
    assert np.all(fractions.poles.imag >= 0)
    w = 2 * np.pi * np.array([1.0, 40.0, 299.0, 999.0, 3000.0])
    _, expected = scipy.signal.freqs_zpk(*zpk, w)
    got = fractions.evaluate(1j * w)[:, 0, 0]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
