"""How :func:`ppftool.update.update_model` fits: ``scipy.optimize.least_squares`` from each
start, the covariance of the result and the parameters the data cannot fix.

The residuals (``problem.residuals(theta)``, from :func:`ppftool.update.update_model`'s problem)
are weighted by the measurement's own standard deviations: the fit minimises their chi-square.

Uncertainty: the covariance of ``theta`` is ``(J^T J)^-1`` of the weighted Jacobian at the
solution, multiplied by the reduced chi-square ``chi^2 / (n - p)`` when that exceeds 1 (the
measurement's standard deviations were too small to explain the misfit, or the model lacks
something); never scaled down. Standard deviations of the values follow to first order, and the
correlation matrix from the same covariance.

Identifiability, from the weighted Jacobian with each column scaled to unit norm: a parameter
whose column is zero (the data do not depend on it) is not identifiable; then, while the ratio
of the smallest singular value to the largest is below :data:`SINGULAR_RATIO`, every parameter
with a component above :data:`NULL_COMPONENT` in that weakest direction is not identifiable (E
and rho from the poles of a beam with massless patches: only E / rho is). After the fit, a
parameter whose standard deviation exceeds :data:`MAX_LOG_STD` in ``log`` (a factor e), or
:data:`MAX_POSITION_STD` of the beam's length for a position, is not identifiable either. A
parameter that is not identifiable keeps its start value and has no standard deviation; the
others are fitted (again) without it.

Starts: a local fit can settle in a mirror image's basin (a beam's poles do not tell its ends
apart), so the fit also runs from the starts :func:`restarts` adds (the beam mirrored end for end,
a left/right pair spread apart each way, a position mirrored about mid-span) and keeps the lowest
chi-square; a start whose fit is as good with other values (a mirror image the data cannot tell
from the given start's) leaves the given start's side, and a note says so.
"""

from typing import NamedTuple

import numpy as np

from ppftool.errors import DataError
from ppftool.update_parameters import RATIO, option_name

SINGULAR_RATIO = 1e-6
"""A direction of the scaled Jacobian weaker than this (relative to the strongest) is one the
data do not fix."""

NULL_COMPONENT = 0.3
"""A parameter with at least this share of such a direction is not identifiable."""

MAX_LOG_STD = 1.0
"""The largest standard deviation of ``log`` of a parameter still reported as fitted."""

MAX_POSITION_STD = 0.1
"""The same for a position, as a fraction of the beam's length."""

MAX_PAIRINGS = 4
"""Fits repeated at most this often while the pairing changes."""


TIE = 1e-6
"""Chi-squares within this (relative, and absolute) of the lowest fit equally well."""

RESTART_SPREAD = float(np.log(4.0))
"""A left/right pair fitted together is also started this far apart in ``log``, each way round."""


def restarts(coords) -> list[np.ndarray]:
    """The starts :func:`update_model` fits from: ``coords.start``; the beam mirrored end for
    end (each ``*_left`` / ``*_right`` pair swapped, each position ``x`` at ``L - x``); for each
    pair fitted together, the pair spread apart by :data:`RESTART_SPREAD` each way; and each
    position mirrored alone. A beam's poles do not tell its ends apart, so from a start with
    both ends alike a local fit can settle in the mirror image's basin; the zeros and gains
    that break the tie are weak next to the poles.

    Examples
    --------
    >>> from ppftool.model import BeamParameters
    >>> from ppftool.update_parameters import coordinates
    >>> c = coordinates(BeamParameters(modes=4),
    ...                 ("support_stiffness_left", "support_stiffness_right"), {})
    >>> [np.round(t - c.start, 3).tolist() for t in restarts(c)]
    [[0.0, 0.0], [-1.386, 1.386], [1.386, -1.386]]
    """
    names = list(coords.names)
    pairs = [
        (k, names.index(name[: -len("left")] + "right"))
        for k, name in enumerate(names)
        if name.endswith("_left") and name[: -len("left")] + "right" in names
    ]
    positions = [k for k in range(len(names)) if coords.is_position(k)]
    mirrored = coords.start.copy()
    for k, j in pairs:
        mirrored[[k, j]] = coords.start[[j, k]]
    mirrored[positions] = 1.0 - coords.start[positions]
    starts = [coords.start.copy(), mirrored]
    for k, j in pairs:
        for sign in (-1.0, 1.0):
            theta = coords.start.copy()
            theta[k] += sign * RESTART_SPREAD
            theta[j] -= sign * RESTART_SPREAD
            starts.append(theta)
    if len(positions) > 1 or pairs:
        for k in positions:
            theta = coords.start.copy()
            theta[k] = 1.0 - theta[k]
            starts.append(theta)
    starts = [np.clip(theta, coords.lower, coords.upper) for theta in starts]
    unique = [theta for i, theta in enumerate(starts) if not any(
        np.allclose(theta, other, rtol=0, atol=1e-9) for other in starts[:i]
    )]  # fmt: skip
    return unique


class Fit(NamedTuple):
    """What the fit from one start ended with (:func:`fit_from`)."""

    theta: np.ndarray
    free: np.ndarray  # which parameters stayed fitted (the others: not identifiable)
    jac: np.ndarray  # the weighted Jacobian at ``theta``
    chi2: float
    notes: list
    pairings: int  # how many times the modes were paired
    pole_pairs: np.ndarray
    zero_pairs: np.ndarray | None


def fit_from(problem, coords, theta) -> Fit:
    """The fit from the start ``theta``, the measurement paired afresh."""
    problem.pair(theta)
    free = np.ones(len(coords.names), dtype=bool)
    notes: list[str] = []
    pairings = 1
    while True:
        _require_enough(problem, int(np.count_nonzero(free)))
        jac = _jacobian(problem, theta, free)
        free &= ~_weak(jac, free, coords.names, notes)
        theta, jac, chi2 = _fit(problem, coords, theta, free)
        loose = _loose(coords, jac, free, chi2, problem.count())
        if loose.any():
            notes += [_loose_note(coords, theta, k) for k in np.flatnonzero(loose)]
            free &= ~loose
            theta = np.where(free, theta, coords.start)
            continue
        if pairings >= MAX_PAIRINGS or not problem.pair(theta):
            break
        pairings += 1
    return Fit(theta, free, jac, chi2, notes, pairings, problem.pole_pairs, problem.zero_pairs)


def _loose_note(coords, theta, k: int) -> str:
    """Why parameter ``k`` is not identifiable after the fit, and where it ran to if that was
    a bound (a spring or a mass the data want at 0)."""
    bound = f"{MAX_POSITION_STD:.0%} of the length" if coords.is_position(k) else "a factor e"
    note = f"{option_name(coords.names[k])}: the data leave it uncertain by more than {bound}"
    # trust-region reflective stays strictly inside: "at" a bound is within 1e-3 of it
    if min(theta[k] - coords.lower[k], coords.upper[k] - theta[k]) < 1e-3:
        value = coords.values(theta)[k]
        note += f" (it ran to its bound, {value:.3g}: the data want it there or beyond)"
    return note


def _require_enough(problem, needed: int) -> None:
    count = problem.count()
    if count < needed:
        raise DataError(
            f"{count} measured values pair with the model's, fewer than the {needed} parameters "
            "to fit: measure more modes, use more data (--use), or fit fewer parameters"
        )


DIFF_STEP = 1e-6
"""The forward-difference step of the Jacobian, relative (least_squares' ``diff_step``). The
model's zeros come from a dense eigenproblem whose rounding (about 1e-13 of a zero) would be a
large part of a difference taken at least_squares' default sqrt(eps) step: with it, a fit of two
end springs stopped (``xtol``) halfway along the valley the poles leave them, at ten times the
chi-square of the minimum it reaches with this step."""


def _jacobian(problem, theta, free) -> np.ndarray:
    """Forward differences of the weighted residuals in each free ``theta`` (the step
    least_squares takes)."""
    r0 = problem.residuals(theta)
    jac = np.zeros((r0.size, theta.size))
    for k in np.flatnonzero(free):
        step = DIFF_STEP * max(1.0, abs(theta[k]))
        moved = theta.copy()
        moved[k] += step
        jac[:, k] = (problem.residuals(moved) - r0) / step
    return jac


def _weak(jac, free, names, notes) -> np.ndarray:
    """The free parameters the data do not fix (see the module docstring), each said in
    ``notes``."""
    weak = np.zeros(free.size, dtype=bool)
    norms = np.linalg.norm(jac, axis=0)
    tiny = norms <= 1e-12 * max(norms[free].max(initial=0.0), 1e-300)
    for k in np.flatnonzero(free & tiny):
        weak[k] = True
        notes.append(f"{option_name(names[k])}: the data do not depend on it")
    while True:
        active = np.flatnonzero(free & ~weak)
        if active.size < 2:
            return weak
        scaled = jac[:, active] / norms[active]
        _, sv, vt = np.linalg.svd(scaled, full_matrices=False)
        if sv[-1] >= SINGULAR_RATIO * sv[0] and scaled.shape[0] >= active.size:
            return weak
        involved = active[np.abs(vt[-1]) >= NULL_COMPONENT]
        weak[involved] = True
        spelled = [option_name(names[k]) for k in involved]
        if set(spelled) >= {"youngs", "density"} and len(spelled) == 2:
            notes.append(
                f"youngs, density: the data fix only their ratio ({RATIO} is identifiable; "
                f"fit --fit {RATIO})"
            )
        else:
            notes.append(f"{', '.join(spelled)}: the data fix only a combination of them")


def _fit(problem, coords, theta, free):
    """``least_squares`` over the free parameters from ``theta``; the solution, its weighted
    Jacobian (all columns, zeros for the held ones) and its chi-square."""
    from scipy.optimize import least_squares

    index = np.flatnonzero(free)
    full = theta.copy()
    if index.size == 0:
        r = problem.residuals(full)
        return full, np.zeros((r.size, full.size)), float(r @ r)

    def residuals(x):
        full[index] = x
        return problem.residuals(full)

    result = least_squares(
        residuals,
        theta[index],
        bounds=(coords.lower[index], coords.upper[index]),
        x_scale="jac",
        diff_step=DIFF_STEP,
        ftol=1e-10,
        xtol=1e-10,
        gtol=1e-10,
        max_nfev=100 * (index.size + 1),
    )
    if result.status <= 0:
        raise DataError(
            f"the fit did not converge in {result.nfev} model evaluations ({result.message}): "
            "start nearer (--start), or fit fewer parameters"
        )
    solution = theta.copy()
    solution[index] = result.x
    jac = np.zeros((result.fun.size, theta.size))
    jac[:, index] = result.jac
    return solution, jac, float(result.fun @ result.fun)


def covariance(jac, free, chi2, count):
    """The covariance of the free ``theta`` (NaN elsewhere; infinite variance along a direction
    weaker than :data:`SINGULAR_RATIO`) and whether it was scaled by the reduced chi-square."""
    p = int(np.count_nonzero(free))
    cov = np.full((free.size, free.size), np.nan)
    if p == 0:
        return cov, False
    index = np.flatnonzero(free)
    norms = np.linalg.norm(jac[:, index], axis=0)
    norms = np.where(norms > 0, norms, 1e-300)
    _, sv, vt = np.linalg.svd(jac[:, index] / norms, full_matrices=False)
    with np.errstate(divide="ignore"):
        inverse = np.where(sv >= SINGULAR_RATIO * sv[0], 1 / sv**2, np.inf)
    inner = (vt.T * inverse) @ vt if np.all(np.isfinite(inverse)) else None
    if inner is None:  # a direction the data do not fix: every parameter in it unbounded
        inner = np.diag(np.where(np.abs(vt[np.isinf(inverse)]).max(axis=0) > 0, np.inf, 1.0))
    inner = inner / np.outer(norms, norms)
    dof = count - p
    reduced = chi2 / dof if dof > 0 else np.nan
    scaled = bool(np.isfinite(reduced) and reduced > 1)
    cov[np.ix_(index, index)] = inner * (reduced if scaled else 1.0)
    return cov, scaled


def _loose(coords, jac, free, chi2, count) -> np.ndarray:
    """The free parameters whose standard deviation exceeds the stated bounds."""
    cov, _ = covariance(jac, free, chi2, count)
    std = np.sqrt(np.abs(np.diag(cov)))
    bound = np.array(
        [MAX_POSITION_STD if coords.is_position(k) else MAX_LOG_STD for k in range(free.size)]
    )
    return free & (std > bound)
