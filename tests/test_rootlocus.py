"""Root loci of ``A0 + g E`` (ppftool.numerics.rootlocus): a one-degree-of-freedom loop whose
locus is known in closed form, the closest approach at its coalescence, branches kept through a
crossing, and the stability limit against a brute-force eigenvalue scan, continuous and sampled."""

import numpy as np
import pytest

from ppftool.errors import ParameterError
from ppftool.numerics import rootlocus as rl

# s^2 + c s + (k + g): poles -c/2 -+ sqrt(c^2/4 - k - g), real until g = c^2/4 - k, then a
# conjugate pair of constant real part -c/2
K, C_DAMP = 1.0, 3.0
A0 = np.array([[0.0, 1.0], [-K, -C_DAMP]])
E = np.array([[0.0, 0.0], [-1.0, 0.0]])
COALESCENCE = C_DAMP**2 / 4 - K  # 1.25


def closed_form(g):
    root = np.sqrt(complex(C_DAMP**2 / 4 - K - g))
    return np.array([-C_DAMP / 2 - root, -C_DAMP / 2 + root])


def test_one_dof_locus_follows_the_closed_form_through_coalescence():
    gains = np.linspace(0.0, 3.0, 31)
    locus = rl.root_locus(A0, E, gains)
    assert set(gains) <= set(locus.gains)
    for g, poles in zip(locus.gains, locus.poles):
        np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(closed_form(g)),
                                   atol=1e-6)  # fmt: skip
    # branch 0 starts as the faster real pole: it stays at or left of -c/2 before coalescence
    first = locus.poles[locus.gains < COALESCENCE, 0]
    branch = 0 if first[0].real < first[1].real else 1
    before = locus.poles[locus.gains < COALESCENCE - 1e-9, branch]
    assert np.all(before.real <= -C_DAMP / 2 + 1e-9)


def test_closest_approach_finds_the_coalescence_gain():
    locus = rl.root_locus(A0, E, np.linspace(0.0, 3.0, 31))
    gain, distance, refined = rl.closest_approach(A0, E, locus, 0, 1)
    # the branches meet at g* = c^2/4 - k, where the distance 2 sqrt|g* - g| vanishes
    assert gain == pytest.approx(COALESCENCE, abs=1e-3)
    assert distance == pytest.approx(2 * np.sqrt(abs(COALESCENCE - gain)), abs=1e-6)
    assert refined.gains.size > locus.gains.size and np.all(np.diff(refined.gains) > 0)


def test_closest_approach_respects_max_gain():
    locus = rl.root_locus(A0, E, np.linspace(0.0, 3.0, 31))
    gain, _, _ = rl.closest_approach(A0, E, locus, 0, 1, max_gain=1.0)
    assert gain < 1.0 and gain == pytest.approx(1.0, abs=0.11)  # the nearest allowed point
    with pytest.raises(ParameterError) as info:
        rl.closest_approach(A0, E, locus, 0, 1, max_gain=0.0)
    assert info.value.parameter == "max_gain"


def test_root_locus_follows_branches_through_a_crossing():
    # two undamped oscillators whose frequencies cross as the gain grows: branches keep identity
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 0], A[3, 2] = -1.0, -4.0
    dA = np.zeros((4, 4))
    dA[1, 0], dA[3, 2] = -4.0, 2.0  # first stiffens 1 -> 5, second softens 4 -> 2
    locus = rl.root_locus(A, dA, np.linspace(0, 1, 11))
    first = np.argmin(np.abs(locus.poles[0] - 1j))
    assert locus.poles[-1][first] == pytest.approx(1j * np.sqrt(5), rel=1e-9)


def test_start_orders_the_branches():
    start = closed_form(0.0)[::-1]
    locus = rl.root_locus(A0, E, [0.0, 0.5], start=start)
    np.testing.assert_allclose(locus.poles[0], start, rtol=1e-12)


def test_match_eigenvalues_undoes_a_permutation():
    rng = np.random.default_rng(3)
    previous = rng.standard_normal(6) + 1j * rng.standard_normal(6)
    current = previous + 1e-3 * (rng.standard_normal(6) + 1j * rng.standard_normal(6))
    order = rng.permutation(6)
    ordered, unambiguous = rl.match_eigenvalues(previous, current[order])
    np.testing.assert_array_equal(ordered, current)
    assert unambiguous
    # two eigenvalues moved onto each other's place: the assignment cannot be trusted
    _, ambiguous = rl.match_eigenvalues([0.0, 1.0], [0.5, 0.5 + 1e-9])
    assert not ambiguous


@pytest.mark.parametrize("spread", [1e-3, 0.1, 0.4, 1.0])
def test_match_eigenvalues_is_the_optimal_assignment_with_or_without_its_shortcut(spread):
    # the nearest pairing is taken without scipy's assignment only where it is unambiguous;
    # it must then be the assignment's own, and where it is not, the assignment decides
    from scipy.optimize import linear_sum_assignment

    rng = np.random.default_rng(11)
    for _ in range(40):
        previous = rng.standard_normal(30) + 1j * rng.standard_normal(30)
        current = rng.permutation(previous + spread * rng.standard_normal(30) * np.exp(2j))
        ordered, unambiguous = rl.match_eigenvalues(previous, current)
        _, columns = linear_sum_assignment(np.abs(previous[:, None] - current[None, :]))
        np.testing.assert_array_equal(ordered, current[columns])
        separation = np.abs(previous[:, None] - previous[None, :]) + np.diag([np.inf] * 30)
        safe = np.abs(ordered - previous) <= 0.3 * separation.min(axis=1) + 1e-12 * 3
        assert unambiguous == bool(np.all(safe))


def test_merged_locus_is_sorted_by_gain_without_repeats():
    a = rl.root_locus(A0, E, [0.0, 0.2, 0.4])  # well short of the coalescence: no halving
    b = rl.root_locus(A0, E, [0.2, 0.3], start=a.poles[1])
    merged = a.merged(b)
    np.testing.assert_array_equal(merged.gains, [0.0, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(merged.poles[2], b.poles[1])


def brute_force_limit(matrix_at, is_stable, scales):
    """The first scale of a grid at which the matrix is unstable."""
    stable = np.array([is_stable(np.linalg.eigvals(matrix_at(a))) for a in scales])
    return scales[int(np.argmin(stable))]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stability_limit_agrees_with_an_eigenvalue_scan(seed):
    rng = np.random.default_rng(seed)
    n = 6
    M = rng.standard_normal((n, n))
    base = M - (np.max(np.linalg.eigvals(M).real) + 1.0) * np.eye(n)  # stable, margin 1
    b, c = rng.standard_normal((n, 1)), rng.standard_normal((1, n))
    direction = b @ c
    limit = rl.stability_limit(lambda a: base + a * direction, upper=1e6)
    scales = np.linspace(0.0, 2 * limit, 20001)
    scan = brute_force_limit(lambda a: base + a * direction, rl.continuous_stable, scales)
    assert limit == pytest.approx(scan, abs=2 * (scales[1] - scales[0]))
    assert rl.continuous_stable(np.linalg.eigvals(base + limit * (1 - 1e-8) * direction))
    assert not rl.continuous_stable(np.linalg.eigvals(base + limit * (1 + 1e-8) * direction))


def test_discrete_stability_limit_of_a_scalar_loop_is_closed_form():
    # z = 0.5 - 0.3 a leaves the unit circle at a = 5
    limit = rl.stability_limit(lambda a: np.array([[0.5 - 0.3 * a]]), rl.discrete_stable)
    assert limit == pytest.approx(5.0, rel=1e-9)


def test_stability_limit_edge_cases():
    assert rl.stability_limit(lambda a: np.array([[1.0]])) == 0.0  # unstable from the start
    assert rl.stability_limit(lambda a: np.array([[-1.0]])) == np.inf  # never unstable


def test_nearest_other_is_the_dense_nearest_distance_on_loci_clouds_and_lines():
    # the sorted-window search must be exact, its dense fallback included
    rng = np.random.default_rng(5)
    w = 2 * np.pi * np.sort(rng.uniform(5, 5000, 203))
    for zeta in (0.01, 0.3):  # light damping: the window decides; heavy: the fallback does
        upper = w * (-zeta + 1j * np.sqrt(1 - zeta**2))
        clouds = [
            np.concatenate([upper, upper.conj()]),
            rng.standard_normal(500) + 1j * rng.standard_normal(500),
            rng.standard_normal(300) + 0j,  # all on the real axis
            np.concatenate([rng.standard_normal(200) * 100 + 1j * np.repeat(np.arange(20), 10),
                            np.full(5, 1 + 1j)]),  # rows of points, and a repeated point
        ]  # fmt: skip
        for points in clouds:
            dense = np.abs(points[:, None] - points[None, :])
            np.fill_diagonal(dense, np.inf)
            np.testing.assert_array_equal(rl._nearest_other(points), dense.min(axis=1))
