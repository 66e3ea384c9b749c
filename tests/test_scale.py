"""The structured eigenvalue path (numerics/secular.py) that lets ``design`` scale, held to dense
oracles written here: ``numpy.linalg.eigvals`` of the loop matrix and the plain partial-fraction
sum, on a 60-mode beam (126 loop states, above the size where the structured path is taken)."""

import numpy as np
import pytest
from helpers import in_matched_order

from ppftool.design import design_filters
from ppftool.model import BeamParameters, build_model
from ppftool.numerics import discrete_loop, secular
from ppftool.numerics.continuous_loop import (
    PpfFilter,
    continuous_loop,
    gain_margin,
    reference_gain,
)
from ppftool.numerics.discrete_loop import plant_response, sampled_loop
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.rootlocus import discrete_stable, root_locus, stability_limit
from ppftool.numerics.sampling import zoh
from ppftool.numerics.statespace import sampled_frequency_response


@pytest.fixture(scope="module")
def beam60():
    return plant_from_state_space(build_model(BeamParameters(modes=60)).system)


@pytest.fixture(scope="module")
def filters():
    return [PpfFilter(133.0, 160.0, 0.15, 0.0), PpfFilter(33.0, 42.0, 0.15, 0.0)]


def same_set(a, b):
    """Largest distance between two sets of eigenvalues matched one to one, relative."""
    return float(np.abs(a - in_matched_order(a, b)).max() / np.abs(b).max())


def test_the_channel_series_agrees_with_the_plain_sum_near_and_far_from_every_pole(beam60):
    channel = beam60.control_fractions
    p, r, h = channel.poles, channel.residues, channel.feedthrough
    gap = np.sort(np.abs(p[:, None] - p[None, :]), axis=1)[:, 1]
    s = np.concatenate([p + gap * f * np.exp(1j * k) for k, f in enumerate([1e-9, 1e-5, 0.1, 2])])
    H, dH, S = channel.evaluate(s)
    t = 1.0 / (s[:, None] - p[None, :])
    scale = np.abs(r[None, :] * t).sum(axis=1)  # the sum's own rounding scale
    assert np.max(np.abs(H - (h + t @ r)) / (scale + abs(h))) < 1e-13
    assert np.max(np.abs(dH + (t * t) @ r) / np.abs(r[None, :] * t * t).sum(axis=1)) < 1e-13
    assert np.max(np.abs(S - t.sum(axis=1)) / np.abs(t).sum(axis=1)) < 1e-13


def test_structured_eigenvalues_are_the_loop_matrix_eigenvalues(beam60, filters):
    loop = continuous_loop(beam60, filters, 1.0)
    assert loop.structured.worthwhile
    g_ref = reference_gain(beam60)
    guess = loop.structured.open_loop()
    for scale in (0.0, 0.05, 0.2, 0.4):
        gains = np.array([scale, 0.5 * scale]) * g_ref
        found = loop.structured.eigenvalues(loop.sign * gains, guess)
        assert found is not None
        assert same_set(found, np.linalg.eigvals(loop.matrix(gains))) < 1e-12
        guess = found  # continued from the last gain, as a root locus does
    assert same_set(loop.eigenvalues(gains), np.linalg.eigvals(loop.matrix(gains))) < 1e-12


def test_root_locus_on_the_structured_solver_follows_the_dense_branches(beam60, filters):
    loop = continuous_loop(beam60, filters, 1.0)
    g_ref = reference_gain(beam60)
    base = np.array([0.2 * g_ref, 0.0])
    E = loop.derivative([0.0, 1.0])
    start = np.linalg.eigvals(loop.matrix(base))
    gains = np.linspace(0.0, 0.4 * g_ref, 41)
    dense = root_locus(loop.matrix(base), E, gains, start=start)
    fast = root_locus(
        loop.matrix(base), E, gains, start=start, eigenvalues=loop.solver(base, [0.0, 1.0])
    )
    np.testing.assert_array_equal(fast.gains, dense.gains)
    assert np.max(np.abs(fast.poles - dense.poles)) < 1e-10 * np.abs(dense.poles).max()


def test_stability_limit_on_the_structured_solver_equals_the_dense_one(beam60, filters):
    shapes = [f.with_gain(g) for f, g in zip(filters, (0.3, 0.2))]
    loop = continuous_loop(beam60, shapes, 1.0)
    g = np.array([0.3, 0.2])
    dense = stability_limit(lambda a: loop.matrix(a * g))
    fast = stability_limit(lambda a: loop.matrix(a * g), eigenvalues=loop.solver(0 * g, g))
    assert 1.0 < dense < np.inf
    assert fast == pytest.approx(dense, rel=1e-9)
    assert gain_margin(beam60, shapes, 1.0) == pytest.approx(dense, rel=1e-9)


def test_the_sampled_loop_s_structured_eigenvalues_and_margin_are_the_dense_ones(beam60, filters):
    shapes = [f.with_gain(g) for f, g in zip(filters, (0.3, 0.2))]
    loop = sampled_loop(beam60, shapes, 1.0, fs=2500.0)
    assert loop.structured is not None and loop.structured.worthwhile
    for scale in (0.5, 1.0):
        dense = np.linalg.eigvals(loop.matrix(scale))
        assert same_set(loop.eigenvalues(scale), dense) < 1e-12
    dense_margin = stability_limit(loop.matrix, discrete_stable)
    assert 1.0 < dense_margin < np.inf
    assert loop.gain_margin() == pytest.approx(dense_margin, rel=1e-9)


def test_sampled_responses_of_a_large_plant_are_the_lu_solves(beam60):
    plant_d = zoh(beam60, 2500.0)
    A, B, C, D = plant_d.A, plant_d.B, plant_d.C, plant_d.D
    f = np.geomspace(1.0, 1200.0, 40)
    z = np.exp(2j * np.pi * f / 2500.0)
    lu = np.stack([C @ np.linalg.solve(zk * np.eye(A.shape[0]) - A, B) + D for zk in z])
    fast = sampled_frequency_response(A, B, C, D, f, 1 / 2500.0)
    assert np.max(np.abs(fast - lu) / np.abs(lu)) < 1e-9
    control, disturbance = plant_response(plant_d, f[7:8], control_input=0, disturbance_input=1)
    assert plant_d in discrete_loop._MODAL  # one frequency at a time, from the cached modes
    held = D[0] * np.exp(-2j * np.pi * f[7] / 2500.0)  # the feedthrough sees the held input
    expected = lu[7, 0] - D[0] + held
    assert abs(control[0] - expected[0]) < 1e-9 * abs(expected[0])
    assert abs(disturbance[0] - expected[1]) < 1e-9 * abs(expected[1])


def test_the_rule_design_on_the_structured_path_equals_the_dense_design(beam, monkeypatch):
    def design():
        return design_filters(beam, [75.0, 33.0], ratio=[1.3], allow_unstable=True)

    dense = design()
    monkeypatch.setattr(secular, "STRUCTURED_FROM_STATES", 0)  # the 20-mode beam takes it too
    solve = secular.RankOneLoop.eigenvalues
    fallbacks = []

    def counted(loop, weights, guess=None):
        found = solve(loop, weights, guess)
        fallbacks.append(found is None)
        return found

    monkeypatch.setattr(secular.RankOneLoop, "eigenvalues", counted)
    fast = design()
    # every solve along the design converges: an iterate that rounding puts exactly on a root
    # (chi = 0) is a root, not a failure that falls back to the dense eigvals
    assert len(fallbacks) > 100 and not any(fallbacks)
    for a, b in zip(fast.filters, dense.filters):
        assert a.gain == pytest.approx(b.gain, rel=1e-9)
    assert fast.gain_margin == pytest.approx(dense.gain_margin, rel=1e-9)
    for a, b in zip(fast.poles, dense.poles):
        assert (a.freq_hz, a.zeta) == pytest.approx((b.freq_hz, b.zeta), rel=1e-9)


def test_design_reports_progress_up_to_one_on_the_optimiser_too():
    w = 2 * np.pi * 10.0
    mode = ([[0, 1], [-(w**2), -0.02 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    seen = []
    design_filters(mode, [10.0], fs=1000.0, method="optimize", progress=seen.append)
    assert len(seen) > 3 and seen[-1] == 1.0
    assert all(0 <= a <= b <= 1 for a, b in zip(seen, seen[1:]))
