"""Chapter 3.2.2's sampled PPF loci: where the highest modes leave the unit circle (Fig. 3.6), a
filter designed in the z-plane against the Tustin-mapped one (Figs. 3.11, 3.12) and the
undersampled poles in quadrants I and II (Fig. 3.13).

The plant is the thesis's truncated modal model with its actuator dynamics (``smooth.h5``'s modal
part, :func:`ppftool.chapters.chapter3_analysis.modal_part`: relative degree 4), sampled with a
zero-order hold (:func:`ppftool.numerics.sampling.zoh`) and closed with one PPF filter in the causal
loop (:func:`ppftool.numerics.discrete_loop.causal_loop`). Every locus is in the filter's DC gain
``g`` (the loop is affine in it) and every gain is reported over the DC bound ``1 / |G(0)|``.
A "design gain" is the thesis's rule applied to the locus drawn: the gain where the target's
branch and the filter's come closest (:func:`ppftool.numerics.rootlocus.closest_approach`), in
the s-plane for the s-plane design and in the z-plane for the z-plane one.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.chapters.chapter3_analysis import sampled_plant_zeros
from ppftool.chapters.chapter3_dvf import ppf_feedback
from ppftool.numerics.continuous_loop import PpfFilter
from ppftool.numerics.discrete_loop import causal_loop
from ppftool.numerics.rootlocus import (
    RootLocus,
    closest_approach,
    discrete_stable,
    root_locus,
    stability_limit,
)
from ppftool.numerics.sampling import discrete_filter, zoh
from ppftool.numerics.system import System

#: How far the sampled loci are followed: this many DC bounds (the highest modes of ppftool's
#: beam leave the unit circle far beyond the DC bound).
LOCUS_SPAN = 1e4
#: The rate of the z-plane design and the undersampled poles (Figs. 3.11-3.13, ppftool's choice:
#: the thesis states none): the controlled modes 2 and 3 at 24 and 54 degrees, spread over
#: quadrant I as the thesis recommends, and beam modes 6 and 7 above Nyquist, folded into
#: quadrants II and I.
Z_DESIGN_FS = 500.0


def z_damping(z) -> np.ndarray:
    """The damping ratio of the s-plane pole ``log(z) / Ts`` (independent of Ts).

    Examples
    --------
    >>> s = -0.1 + 1j
    >>> round(float(z_damping(np.exp(s * 0.01))), 6) == round(0.1 / abs(s), 6)
    True
    """
    s = np.log(np.asarray(z, dtype=complex))
    return -s.real / np.abs(s)


@dataclass(frozen=True, eq=False)
class ZLocus:
    """The sampled one-filter loop's locus in the filter gain, and what the page reads off it."""

    fs: float
    method: str  # the filter's map to the z-plane (tustin, matched)
    dc_bound: float  # 1 / |G(0)|
    locus: RootLocus
    start_hz: np.ndarray  # each branch's open-loop frequency, Hz (unfolded)
    kinds: np.ndarray  # "structure" or "filter", per branch
    zeros: np.ndarray  # the sampled plant's zeros
    target_branch: int
    filter_branch: int
    design_gain: float  # z-plane closest approach of the target's and the filter's branches
    limit: float  # the gain where the loop first leaves the unit circle
    exits: tuple  # (branch, gain): each upper-half branch's first gain on the unit circle


def _exit_gain(A0, E, lo: RootLocus, j: int, k: int) -> float:
    """The gain, between grid points ``k - 1`` and ``k``, where branch ``j`` reaches |z| = 1:
    two levels of sub-loci, then linear interpolation in |z|."""
    for _ in range(2):
        sub = root_locus(
            A0, E, np.linspace(lo.gains[k - 1], lo.gains[k], 17), start=lo.poles[k - 1]
        )
        m = np.abs(sub.poles[:, j])
        k = max(int(np.argmax(m >= 1)), 1)
        lo = sub
    m0, m1 = np.abs(lo.poles[k - 1, j]), np.abs(lo.poles[k, j])
    g0, g1 = lo.gains[k - 1], lo.gains[k]
    return float(g0 + (1 - m0) / (m1 - m0) * (g1 - g0))


def z_locus(
    A,
    B,
    C,
    filt: PpfFilter,
    fs: float,
    method: str = "tustin",
    points: int = 300,
    span: float = LOCUS_SPAN,
    n_modal=None,
) -> ZLocus:
    """The locus of the ZOH-sampled ``(A, B, C)`` closed by ``filt`` (its gain ignored: the
    locus is in it) mapped by ``method``, ``0 <= g <= span / |G(0)|`` geometrically spaced.

    The first ``n_modal`` states (all by default) are the structure's, the rest the actuator's
    (``A`` block upper triangular: the actuator drives the modes)."""
    plant = System(A, B, C, np.zeros((1, 1)))
    dc = float(plant.dc_gain()[0, 0])
    sign = float(np.sign(dc))  # PPF: a positive loop gain at DC
    plant_d = zoh(plant, fs)
    controller = discrete_filter(filt.with_gain(1.0), fs, method)
    loop = causal_loop(plant_d, controller, sign)
    n = A.shape[0] if n_modal is None else n_modal
    modal, actuator = np.linalg.eigvals(A[:n, :n]), np.linalg.eigvals(A[n:, n:])
    s_poles = np.concatenate([modal, actuator])
    start = np.concatenate([np.exp(s_poles / fs), np.linalg.eigvals(controller.A)])
    start_hz = np.concatenate([np.abs(s_poles), np.full(2, filt.omega)]) / (2 * np.pi)
    kinds = np.array(["structure"] * n + ["actuator"] * actuator.size + ["filter"] * 2)
    bound = 1.0 / abs(dc)
    gains = np.concatenate([[0.0], np.geomspace(1e-3 * bound, span * bound, points)])
    lo = root_locus(loop.A0, loop.E, gains, start=start)
    w = 2 * np.pi * filt.target_hz
    target = int(
        np.argmin(np.where(kinds == "structure", np.abs(start - np.exp(1j * w / fs)), np.inf))
    )
    filt_branch = int(np.argmax(np.where(kinds == "filter", start.imag, -np.inf)))
    design, _, lo = closest_approach(loop.A0, loop.E, lo, target, filt_branch, max_gain=bound)
    limit = stability_limit(loop.matrix, discrete_stable, lower=1e-3 * bound, upper=span * bound)
    exits = []
    for j in np.flatnonzero(start.imag >= 0):
        outside = np.abs(lo.poles[:, j]) >= 1
        if outside.any():
            exits.append((int(j), _exit_gain(loop.A0, loop.E, lo, j, int(np.argmax(outside)))))
    exits.sort(key=lambda e: e[1])
    zeros = sampled_plant_zeros(A, B, C, fs)
    return ZLocus(
        fs,
        method,
        bound,
        lo,
        start_hz,
        kinds,
        zeros,
        target,
        filt_branch,
        design,
        limit,
        tuple(exits),
    )


def s_design_gain(A, B, C, filt: PpfFilter, points: int = 200) -> float:
    """The s-plane design's gain on the continuous loop of ``(A, B, C)`` and ``filt``: where the
    target's branch and the filter's come closest, below the DC bound."""
    plant = System(A, B, C, np.zeros((1, 1)))
    dc = float(plant.dc_gain()[0, 0])
    A0, E = ppf_feedback(A, np.sign(dc) * B, C, filt.freq_hz, filt.zeta)
    bound = 1.0 / abs(dc)
    lo = root_locus(A0, E, np.linspace(0.0, bound, points))
    p0 = lo.poles[0]
    w, wf = 2 * np.pi * filt.target_hz, filt.omega
    target = int(np.argmin(np.abs(p0 - 1j * w)))
    filt_branch = int(
        np.argmin(np.abs(p0 - complex(-filt.zeta * wf, wf * np.sqrt(1 - filt.zeta**2))))
    )
    return closest_approach(A0, E, lo, target, filt_branch, max_gain=bound)[0]


def at_gain(zl: ZLocus, gain: float) -> np.ndarray:
    """The branches at the locus gain nearest ``gain``."""
    return zl.locus.poles[int(np.argmin(np.abs(zl.locus.gains - gain)))]


def quadrant(z: complex) -> str:
    """``I`` or ``II``: the quadrant of the upper-half z-plane (on the real axis: ``real``)."""
    if abs(z.imag) <= 1e-9:
        return "real"
    return "I" if z.real >= 0 else "II"


@dataclass(frozen=True)
class Undersampled:
    """An undersampled mode's z-pole and what it pairs with (Fig. 3.13)."""

    freq_hz: float
    z: complex  # the open-loop pole's upper-half representative
    nearest_zero: complex
    zero_distance: float
    excess: bool  # the nearest zero is one of the tracked excess zeros
    exit_ratio: float  # the gain where it leaves the unit circle over the design gain (inf: not)


def undersampled(zl: ZLocus, excess_z) -> list:
    """The structural branches above Nyquist at ``zl.fs``: their z-pole, nearest sampled zero
    (``excess_z``: the excess zeros at ``zl.fs``, tracked from fast sampling), exit gain."""
    exits = dict(zl.exits)
    rows = []
    zeros = np.asarray(zl.zeros)
    excess_z = np.asarray(excess_z)
    for j in np.flatnonzero((zl.kinds == "structure") & (zl.start_hz > zl.fs / 2)):
        z = complex(zl.locus.poles[0, j])
        if z.imag < 0 or (z.imag == 0 and j in exits):
            continue
        k = int(np.argmin(np.abs(zeros - z)))
        nearest = complex(zeros[k])
        excess = bool(
            np.min(np.abs(excess_z - nearest), initial=np.inf) < 1e-4 * max(1.0, abs(nearest))
        )
        ratio = exits[j] / zl.design_gain if j in exits else np.inf
        rows.append(
            Undersampled(float(zl.start_hz[j]), z, nearest, abs(nearest - z), excess, float(ratio))
        )
    return sorted(rows, key=lambda r: r.freq_hz)
