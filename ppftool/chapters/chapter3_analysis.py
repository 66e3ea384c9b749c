"""The computations of the chapter 3 page that no stage does.

The scalar PPF loop's root locus and gain bound (Eqns. 3.14-3.17), one pole's z-plane path as the
rate falls (Fig. 3.9), the excess (sampling) zeros' paths with their Ts -> 0 limits (Fig. 3.10),
and the stage-file data they start from (the modal part of a ``/model``, a sweep merged from two
files). Zeros of the sampled plant come from the Rosenbrock pencil of its delta-operator form,
``(Ad - I) / Ts``, computed without cancellation from the integral of ``exp(A t)`` (Middleton &
Goodwin 1990): the shift form's pencil loses the sampling zeros at fast rates.
:mod:`ppftool.chapters.chapter3` renders the page.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from ppftool.numerics.rootlocus import root_locus, stability_limit
from ppftool.numerics.statespace import transmission_zeros

#: omega_max * Ts at the three rates the excess zeros' Ts -> 0 limit is extrapolated from
#: (Richardson, quadratic in Ts): fast enough for the limit's series, slow enough for the pencil.
_LIMIT_STEPS = (0.2, 0.15, 0.1)
#: The rate (as omega_max * Ts) where the excess-zero paths start.
_PATH_START = 0.1
#: A step of the excess-zero paths is accepted when each zero moved less than this fraction of
#: its distance to the next nearest zero; otherwise it is halved, at most _MAX_HALVINGS times.
_SAFE_FRACTION = 0.3
_MAX_HALVINGS = 8


# --------------------------------------------------------------------------------------------
# the scalar PPF loop (Eqns. 3.14-3.17)


def scalar_loop(omega_s, zeta_s, omega_f, zeta_f):
    """``(A0, E)`` of q'' + 2 zs ws q' + ws^2 q = g ws^2 z, z'' + 2 zf wf z' + wf^2 z = wf^2 q,
    state ``[q, q', z, z']``: the loop matrix is ``A0 + g E``."""
    A0 = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(omega_s**2), -2 * zeta_s * omega_s, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [omega_f**2, 0.0, -(omega_f**2), -2 * zeta_f * omega_f],
        ]
    )
    E = np.zeros((4, 4))
    E[1, 2] = omega_s**2
    return A0, E


def scalar_locus(zeta_s: float, zeta_f: float, freq_ratio, g_max: float = 1.2, points=241):
    """The scalar loop's locus over ``0 <= g <= g_max`` and its stability limit (w_s = 1).

    ``freq_ratio`` is w_f / w_s, or ``"tuned"``: equal damped natural frequencies (Fig. 3.4).
    """
    if freq_ratio == "tuned":
        freq_ratio = np.sqrt(1 - zeta_s**2) / np.sqrt(1 - zeta_f**2)
    A0, E = scalar_loop(1.0, zeta_s, float(freq_ratio), zeta_f)
    locus = root_locus(A0, E, np.linspace(0.0, g_max, points))
    limit = stability_limit(lambda g: A0 + g * E, lower=1e-3, upper=1e3, rtol=1e-12)
    return {
        "ratio": float(freq_ratio),
        "gains": locus.gains,
        "poles": locus.poles,
        "limit": limit,
        "omega": 1.0,
    }


# --------------------------------------------------------------------------------------------
# sampling: a pole's path and the excess zeros


def pole_path(pole: complex, fs):
    """``z = exp(pole / fs)`` along the rates ``fs`` (Fig. 3.9)."""
    return np.exp(pole / np.asarray(fs, dtype=float))


def _balanced(A, B, C):
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * (1 / scale)[:, None] * scale[None, :], B / scale[:, None], C * scale[None, :]


def sampled_plant_zeros(A, B, C, fs: float) -> np.ndarray:
    """Zeros of the ZOH-sampled ``C (sI - A)^-1 B`` (no feedthrough) at ``fs``, via the delta
    operator: ``Gamma = int_0^T exp(A t) dt``, ``A_delta = A Gamma / T``, ``B_delta = Gamma B / T``,
    zeros ``gamma`` of the delta system, ``z = 1 + T gamma``."""
    n = A.shape[0]
    ts = 1.0 / fs
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = A * ts
    block[:n, n:] = np.eye(n) * ts
    gamma_t = scipy.linalg.expm(block)[:n, n:]
    gam = transmission_zeros(A @ gamma_t / ts, gamma_t @ B / ts, C, np.zeros((1, 1)))
    return 1.0 + ts * gam


@dataclass(frozen=True, eq=False)
class ExcessZeros:
    """The sampling zeros of a relative-degree-r plant: paths as fs falls and Ts -> 0 limits."""

    relative_degree: int
    fs: np.ndarray  # (K,), falling
    z: np.ndarray  # (K, r - 1) complex, each column one zero followed by continuity
    limits: np.ndarray  # (r - 1,) Ts -> 0, extrapolated
    limit_rates: tuple  # fs used for the extrapolation


def _excess(A, B, C, fs, continuous_zeros, count):
    """The ``count`` sampled zeros farthest from the images exp(z_c Ts) of the continuous zeros."""
    z = sampled_plant_zeros(A, B, C, fs)
    images = np.exp(continuous_zeros / fs)
    distance = np.min(np.abs(z[:, None] - images[None, :]), axis=1) if images.size else np.abs(z)
    return z, z[np.argsort(-distance)[:count]]


def excess_at(A, B, C, fs: float) -> np.ndarray:
    """The excess zeros of the ZOH-sampled ``(A, B, C)`` at ``fs``: the sampled zeros farthest
    from the images ``exp(z_c / fs)`` of the continuous zeros, as many as the relative degree
    less one."""
    A, B, C = _balanced(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float))
    zc = transmission_zeros(A, B, C, np.zeros((1, 1)))
    return _excess(A, B, C, fs, zc, A.shape[0] - zc.size - 1)[1]


def excess_zeros(A, B, C, fs_low: float, points: int = 400) -> ExcessZeros:
    """Follow the excess zeros of the ZOH-sampled ``(A, B, C)`` from fast sampling down to
    ``fs_low`` and extrapolate their Ts -> 0 limits (the roots of the Euler-Frobenius polynomial,
    z^3 + 11 z^2 + 11 z + 1 for relative degree 4: Astrom, Hagander & Sternby 1984)."""
    A, B, C = _balanced(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float))
    zc = transmission_zeros(A, B, C, np.zeros((1, 1)))
    count = A.shape[0] - zc.size - 1
    omega_max = float(np.max(np.abs(np.linalg.eigvals(A))))
    # Ts -> 0: quadratic Richardson extrapolation in Ts, columns sorted by real part
    rates = tuple(omega_max / step for step in _LIMIT_STEPS)
    samples = np.array([np.sort_complex(_excess(A, B, C, f, zc, count)[1]) for f in rates])
    ts = 1.0 / np.array(rates)
    limits = np.linalg.solve(np.vander(ts, 3), samples)[-1]
    # paths: geometric steps down in fs, each step halved where it is ambiguous
    grid = np.geomspace(omega_max / _PATH_START, fs_low, points)
    fs, path = [grid[0]], [np.sort_complex(_excess(A, B, C, grid[0], zc, count)[1])]
    for f in grid[1:]:
        _follow_zeros(A, B, C, fs, path, f, _MAX_HALVINGS)
    return ExcessZeros(count + 1, np.array(fs), np.array(path), limits, rates)


def _follow_zeros(A, B, C, fs: list, path: list, f1: float, halvings: int) -> None:
    """Continue the tracked zeros ``path[-1]`` (at ``fs[-1]``) to ``f1``, appending to both.

    The zeros at ``f1`` are assigned to the tracked ones' linear predictions (optimal
    assignment); where a tracked zero's match is not within :data:`_SAFE_FRACTION` of the
    distance to the next nearest zero (it passes close to a structural zero's image, where a
    coarse step would swap the two) the
    step is halved geometrically, up to ``halvings`` times, and the points in between are kept.
    """
    current = path[-1]
    if len(path) > 1:  # predicted linearly in log fs from the last two points
        step = np.log(f1 / fs[-1]) / np.log(fs[-1] / fs[-2])
        current = current + step * (current - path[-2])
    z = sampled_plant_zeros(A, B, C, f1)
    distance = np.abs(current[:, None] - z[None, :])
    rows, cols = linear_sum_assignment(distance)
    moved = distance[rows, cols]
    others = np.sort(distance, axis=1)[:, 1] if z.size > 1 else np.full(current.size, np.inf)
    if halvings > 0 and np.any(moved > _SAFE_FRACTION * others[rows]):
        middle = float(np.sqrt(fs[-1] * f1))
        _follow_zeros(A, B, C, fs, path, middle, halvings - 1)
        _follow_zeros(A, B, C, fs, path, f1, halvings - 1)
        return
    fs.append(f1)
    path.append(z[cols[np.argsort(rows)]])


# --------------------------------------------------------------------------------------------
# from the stage files


def modal_part(model_group) -> tuple:
    """``(A, B_control, C)`` of a ``/model`` with a smoothing filter, the static correction left
    out of the sensor row: the thesis's truncated modal model with its actuator dynamics."""
    A, B, C = model_group["A"], model_group["B"][:, :1], np.array(model_group["C"], dtype=float)
    n_modal = 2 * len(model_group["freq_hz"])
    C[0, n_modal:] = 0.0
    return A, B, C


def merged_sweep(*stages) -> dict:
    """The ``/discretize/sweep`` groups of several stage files as one sweep, by rising fs (pole
    rows matched by kind and open-loop frequency)."""
    parts = [s.groups["discretize"]["sweep"] for s in stages if s is not None]
    first = parts[0]
    keys = list(zip(first["kind"], np.round(first["open_loop_freq_hz"], 6)))
    columns = {key: j for j, key in enumerate(keys)}
    rows = {"fs": [], "zeta": [], "freq_hz": [], "max_abs_z": [], "gain_margin": []}
    for part in parts:
        order = [columns[k] for k in zip(part["kind"], np.round(part["open_loop_freq_hz"], 6))]
        inverse = np.argsort(order)
        rows["fs"].append(part["fs"])
        rows["zeta"].append(part["zeta"][:, inverse])
        rows["freq_hz"].append(part["freq_hz"][:, inverse])
        rows["max_abs_z"].append(part["max_abs_z"])
        rows["gain_margin"].append(part["gain_margin"])
    out = {k: np.concatenate(v) for k, v in rows.items()}
    fs, keep = np.unique(out["fs"], return_index=True)
    out = {k: v[keep] for k, v in out.items()}
    out["fs"] = fs
    out["kind"], out["open_loop_freq_hz"] = first["kind"], first["open_loop_freq_hz"]
    return out
