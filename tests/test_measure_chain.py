"""The analyzer chain of the FRF test against scipy: ZOH sampling, Lyapunov, filter products.

The plant is test_measure's 20-mode pinned beam in modal form; the oracles are
``scipy.signal.cont2discrete`` + ``dlsim`` (the held excitation through the plant),
``scipy.linalg.solve_discrete_lyapunov`` (the stationary start) and ``scipy.signal.freqs_zpk``
(the anti-aliasing and band-limit filters).
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from test_measure import pinned_beam

from ppftool.measure_chain import (
    ANTI_ALIAS_ORDER,
    ANTI_ALIAS_PASSBAND,
    ANTI_ALIAS_RIPPLE_DB,
    ANTI_ALIAS_STOP_DB,
    BAND_LIMIT_ORDER,
    AnalyzerChain,
    analyzer_chain,
    analyzer_records,
    stationary_covariance,
)
from ppftool.numerics.modal import modal_fractions
from ppftool.numerics.statespace import frequency_response


@pytest.fixture(scope="module")
def pinned():
    return pinned_beam()


def _control_fractions(plant):
    A, B, C, D = plant
    return modal_fractions((A, B[:, :1], C, D[:, :1]))


def test_modal_kernel_is_the_zero_order_hold_discretization(pinned):
    A, B, C, _ = pinned
    plant = modal_fractions((A, B[:, :1], C, np.zeros((1, 1))))
    weight = np.where(plant.paired, 2.0, 1.0)
    fs, oversample = 2500.0, 4
    outputs = np.array([plant.residues[:, 0, 0] * weight])
    chain = AnalyzerChain(plant.poles, outputs, None, fs, oversample)
    u = np.random.default_rng(5).standard_normal(3000 * oversample)
    ours = chain.run(u, np.zeros(plant.poles.size, dtype=complex))[0]
    dt = 1 / (fs * oversample)
    discrete = scipy.signal.cont2discrete((A, B[:, :1], C, np.zeros((1, 1))), dt, method="zoh")
    _, expected, _ = scipy.signal.dlsim((*discrete[:4], dt), u)
    np.testing.assert_allclose(
        ours, expected[::oversample, 0], rtol=0, atol=1e-12 * np.abs(expected).max()
    )


def test_stationary_covariance_solves_the_discrete_lyapunov_equation(pinned):
    plant = _control_fractions(pinned)
    chain = AnalyzerChain(plant.poles, np.ones((2, plant.poles.size)), None, 2500.0, 4)
    a = np.exp(chain.poles * chain.held_step)
    n = a.size
    # z <- a z + b u in real coordinates [Re z, Im z]
    Ad = np.block([[np.diag(a.real), -np.diag(a.imag)], [np.diag(a.imag), np.diag(a.real)]])
    Bd = np.concatenate([chain.hold.real, chain.hold.imag])[:, None]
    expected = scipy.linalg.solve_discrete_lyapunov(Ad, Bd @ Bd.T)
    cov = stationary_covariance(chain)
    assert cov.shape == (2 * n, 2 * n)
    np.testing.assert_allclose(cov, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())


def _channel(chain: AnalyzerChain, residues, freq_hz):
    """``sum_m Re``-weighted terms back to a transfer function: doubled pairs split again."""
    s = 2j * np.pi * np.asarray(freq_hz)[:, None]
    p = chain.poles[None, :]
    half = np.where(chain.poles.imag > 0, residues / 2, residues)[None, :]
    partner = np.where(chain.poles.imag > 0, np.conj(half) / (s - np.conj(p)), 0.0)
    return (half / (s - p) + partner).sum(axis=1)


@pytest.mark.parametrize("band_limit_hz", [None, 500.0])
def test_both_channels_are_the_filters_and_the_plant_in_series(pinned, band_limit_hz):
    fs = 2500.0
    chain = analyzer_chain(_control_fractions(pinned), fs, 4, band_limit_hz)
    f = np.array([3.0, 33.0, 120.0, 480.0, 990.0])
    anti_alias = scipy.signal.ellip(
        ANTI_ALIAS_ORDER,
        ANTI_ALIAS_RIPPLE_DB,
        ANTI_ALIAS_STOP_DB,
        2 * np.pi * ANTI_ALIAS_PASSBAND * fs,
        analog=True,
        output="zpk",
    )
    filters = scipy.signal.freqs_zpk(*anti_alias, 2 * np.pi * f)[1]
    if band_limit_hz is not None:
        band = scipy.signal.butter(
            BAND_LIMIT_ORDER, 2 * np.pi * band_limit_hz, analog=True, output="zpk"
        )
        filters = filters * scipy.signal.freqs_zpk(*band, 2 * np.pi * f)[1]
        voltage = scipy.signal.freqs_zpk(*band, 2 * np.pi * f)[1]
        np.testing.assert_allclose(_channel(chain, chain.voltage, f), voltage, rtol=1e-9)
    else:
        assert chain.voltage is None
    A, B, C, D = pinned
    plant = frequency_response(A, B[:, :1], C, D[:, :1], f)[:, 0, 0]
    np.testing.assert_allclose(_channel(chain, chain.outputs[0], f), filters, rtol=1e-9)
    np.testing.assert_allclose(_channel(chain, chain.outputs[1], f), filters * plant, rtol=1e-8)


def test_random_record_does_not_depend_on_the_eigenvectors_signs(pinned, monkeypatch):
    # eigh fixes each eigenvector only up to sign, and LAPACK kernels (AVX2, AVX-512) choose
    # differently: the same seed must still draw the same stationary start and record
    plant = _control_fractions(pinned)
    chain = analyzer_chain(plant, 2500.0, 4, 1000.0)

    def record():
        return analyzer_records(
            chain, excitation="random", rms=1.0, n_samples=4096, period=4096, n_lines=0,
            noise=0.0, rng=np.random.default_rng(7), progress=lambda _: None,
        )  # fmt: skip

    x, y = record()
    eigh = scipy.linalg.eigh

    def flipped(a):
        w, v = eigh(a)
        return w, v * np.where(np.arange(w.size) % 2, -1.0, 1.0)

    monkeypatch.setattr(scipy.linalg, "eigh", flipped)
    x_flipped, y_flipped = record()
    np.testing.assert_allclose(x_flipped, x, rtol=0, atol=1e-12 * np.abs(x).max())
    np.testing.assert_allclose(y_flipped, y, rtol=0, atol=1e-12 * np.abs(y).max())
