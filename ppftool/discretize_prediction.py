"""Table 6.1: the causal sampled closed loop on one plant at one rate, and its pole table.

This module owns :func:`predict_loop`: the ZOH plant (with the computational delay) and the
z-plane filter bank closed by the causal convention (:mod:`ppftool.numerics.discrete_loop`),
each eigenvalue as an equivalent continuous pole ``s = ln z / Ts`` labelled by the open-loop pole
it came from, beside the open loop and the s-plane prediction of ``/design``; modes above the
Nyquist frequency keep their true frequency, the logarithm's branch followed along the gain. Also
its stability (largest |z|) and discrete gain margin. :mod:`ppftool.discretize` runs it on the
identified and the truth plant, :mod:`ppftool.discretize_sweep` at many rates.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.discretize_settings import DiscretizeSettings
from ppftool.numerics.continuous_loop import certify
from ppftool.numerics.discrete_loop import CausalLoop, causal_loop, with_structure
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.rootlocus import root_locus
from ppftool.numerics.sampling import zoh_with_delay
from ppftool.numerics.spillover import Spillover, sampled_spillover
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.numerics.system import System

#: Relative tolerance for matching a pole row to the s-plane table of ``/design``.
_MATCH_RTOL = 1e-6
#: Points of the gain homotopy (0 -> 1) that labels the closed-loop eigenvalues; the locus
#: follower halves a step wherever the assignment is ambiguous.
_HOMOTOPY_POINTS = 21


@dataclass(frozen=True)
class SampledPole:
    """One row of Table 6.1: a closed-loop pole (one per conjugate pair) beside its origins.

    Attributes
    ----------
    kind : str
        ``"structure"`` (from a plant pole) or ``"filter"``.
    source : int
        Index of the plant pole in :meth:`ppftool.numerics.plant.Plant.poles` or of the filter.
    open_loop_freq_hz, open_loop_zeta : float
        The continuous open-loop pole: the plant's, or the filter's own ``freq_hz``, ``zeta``.
    s_plane_freq_hz, s_plane_zeta : float
        The continuous closed loop's prediction (``/design``'s table); NaN when not matched.
    freq_hz, zeta : float
        The sampled closed loop's equivalent continuous pole ``s = ln z / Ts``, on the branch of
        the logarithm followed from the open-loop pole (the true frequency above Nyquist).
    undersampled : bool
        The pole's damped frequency is above the Nyquist frequency (``|arg| > pi`` on that
        branch): ``z`` alone would show it aliased.
    z : complex
        The closed-loop eigenvalue.
    """

    kind: str
    source: int
    open_loop_freq_hz: float
    open_loop_zeta: float
    s_plane_freq_hz: float
    s_plane_zeta: float
    freq_hz: float
    zeta: float
    undersampled: bool
    z: complex


@dataclass(frozen=True, eq=False)
class LoopPrediction:
    """The causal sampled closed loop on one plant.

    Attributes
    ----------
    plant : System
        The ZOH plant (with the delay line when ``delay > 0``), inputs [control, disturbance].
    loop : ppftool.numerics.discrete_loop.CausalLoop
    eigenvalues : ndarray of complex
        Every closed-loop eigenvalue (z-plane), plant, filters, held inputs and delay line.
    kinds : tuple of str
        Per eigenvalue, ``"structure"``, ``"filter"`` or ``"delay"`` (held inputs, delay line).
    poles : tuple of SampledPole
        The table: structural rows by open-loop frequency, then filter rows by filter frequency.
    max_abs_z : float
    gain_margin : float
        Factor all filter gains can be scaled by before a pole leaves the unit circle.
    spillover : Spillover or None
        The whole-band report of the sampled loop
        (:func:`ppftool.numerics.spillover.sampled_spillover`), when asked for.
    """

    plant: System
    loop: CausalLoop
    eigenvalues: np.ndarray
    kinds: tuple
    poles: tuple
    max_abs_z: float
    gain_margin: float
    spillover: Spillover | None = None

    @property
    def stable(self) -> bool:
        """Every closed-loop eigenvalue inside the unit circle."""
        return self.max_abs_z < 1.0

    def worst(self) -> tuple:
        """The largest-|z| eigenvalue and its kind."""
        j = int(np.argmax(np.abs(self.eigenvalues)))
        return complex(self.eigenvalues[j]), self.kinds[j]


def _open_loop_labels(plant, blocks, filters, loop, ts):
    """Open-loop eigenvalues of the loop matrix at zero gain, labelled.

    Returns start (z), kinds, sources, the continuous open-loop pole of each, and the angle the
    branch's logarithm starts from (``Im(lambda) T`` for a plant pole: its true, unaliased
    angle).
    """
    lam = plant.poles()
    start = [np.exp(lam * ts)]
    kinds = ["structure"] * lam.size
    sources = list(range(lam.size))
    s_open = [lam]
    angle = [lam.imag * ts]
    for i, (f, blk) in enumerate(zip(filters, blocks)):
        z = np.linalg.eigvals(blk.A)
        z = z[np.argsort(-z.imag, kind="stable")]
        p = np.roots([1.0, 2 * f.zeta * f.omega, f.omega**2]).astype(complex)
        p = p[np.argsort(-p.imag, kind="stable")]
        start.append(z)
        kinds += ["filter", "filter"]
        sources += [i, i]
        s_open.append(p)
        angle.append(np.angle(z))
    extra = loop.A0.shape[0] - lam.size - 2 * len(filters)
    start.append(np.zeros(extra, dtype=complex))
    kinds += ["delay"] * extra
    sources += list(range(extra))
    s_open.append(np.full(extra, np.nan, dtype=complex))
    angle.append(np.zeros(extra))
    return (
        np.concatenate(start),
        kinds,
        sources,
        np.concatenate(s_open),
        np.concatenate(angle),
    )


def _design_rows(design_poles) -> list[dict]:
    """``/design``'s pole table as rows, from a record group, a list of dicts or ClosedLoopPoles."""
    if design_poles is None:
        return []
    if isinstance(design_poles, dict):
        keys = ("freq_hz", "zeta", "kind", "open_loop_freq_hz")
        count = len(design_poles["freq_hz"])
        return [
            {
                k: (str(design_poles[k][i]) if k == "kind" else float(design_poles[k][i]))
                for k in keys
            }
            for i in range(count)
        ]
    rows = []
    for p in design_poles:
        get = p.get if isinstance(p, dict) else lambda k, p=p: getattr(p, k)
        rows.append(
            {
                "freq_hz": float(get("freq_hz")),
                "zeta": float(get("zeta")),
                "kind": str(get("kind")),
                "open_loop_freq_hz": float(get("open_loop_freq_hz")),
            }
        )
    return rows


def _match_s_plane(rows: list[dict], design_rows: list[dict]) -> list:
    """For each row, the ``/design`` row of the same kind and open-loop frequency (or None)."""
    used = set()
    out = []
    for r in rows:
        best, best_err = None, np.inf
        for k, d in enumerate(design_rows):
            if k in used or d["kind"] != r["kind"]:
                continue
            err = abs(d["open_loop_freq_hz"] - r["open_loop_freq_hz"])
            if err <= _MATCH_RTOL * max(abs(r["open_loop_freq_hz"]), 1e-300) and err < best_err:
                best, best_err = k, err
        if best is not None:
            used.add(best)
        out.append(None if best is None else design_rows[best])
    return out


def predict_loop(
    plant,
    filters,
    sign: float,
    settings: DiscretizeSettings,
    *,
    fs: float | None = None,
    design_poles=None,
    margin: bool = True,
    report: bool = False,
    compensation: float = 0.0,
) -> LoopPrediction:
    """The causal sampled closed loop of a plant and the filters at ``fs``, with its pole table.

    The eigenvalues are labelled by following them along the gain homotopy ``A0 + a E``,
    ``a`` from 0 (the open loop, whose eigenvalues are known by origin) to 1
    (:func:`ppftool.numerics.rootlocus.root_locus`), and along each branch the angle of ``z`` is
    unwrapped from the open-loop pole's true angle ``Im(lambda) T``: a mode above the Nyquist
    frequency keeps its true frequency instead of the alias ``ln z / Ts`` would give it.

    Parameters
    ----------
    plant : Plant, System, control.StateSpace or (A, B, C, D)
        Continuous plant, inputs [control, disturbance] or [control]
        (:func:`ppftool.numerics.plant.plant_from_state_space`).
    filters : sequence of PpfFilter
    sign : float
        ``u = sign * (Cd x + Dd y)``.
    settings : DiscretizeSettings
    fs : float, optional
        Overrides ``settings.fs`` (the sweep).
    design_poles : optional
        The s-plane table to match (``/design``'s ``closed_loop``); computed from the continuous
        loop (:func:`ppftool.numerics.continuous_loop.certify`) when None.
    margin : bool
        Compute the gain margin (NaN otherwise).
    report : bool
        Compute the whole-band report (:attr:`LoopPrediction.spillover`).
    compensation : float
        The controller's ``Dc`` when ``plant`` is the compensated plant: the report is then of
        the sensor reading, ``y_c + Dc u_held``.

    Returns
    -------
    LoopPrediction

    Examples
    --------
    >>> from ppftool.numerics.continuous_loop import PpfFilter
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> p = predict_loop(mode, [PpfFilter(10.0, 14.5, 0.15, 0.3)], 1, DiscretizeSettings(fs=500.0))
    >>> [(r.kind, round(r.open_loop_freq_hz, 6)) for r in p.poles], p.stable
    ([('structure', 10.0), ('filter', 14.5)], True)
    """
    fs = settings.fs if fs is None else float(fs)
    ts = 1.0 / fs
    p = plant_from_state_space(plant, parameter="plant")
    filters = list(filters)
    blocks, controller = settings.filter_bank(filters, fs)
    plant_d = zoh_with_delay(p, fs, settings.delay)
    loop = causal_loop(plant_d, controller, sign, control_input=0, disturbance_input=1)
    loop = with_structure(loop, plant_d, blocks, sign)
    start, kinds, sources, s_open, angle0 = _open_loop_labels(p, blocks, filters, loop, ts)
    homotopy = np.linspace(0.0, 1.0, _HOMOTOPY_POINTS)
    locus = root_locus(loop.A0, loop.E, homotopy, start=start, eigenvalues=loop.solver())
    z = locus.poles[-1]
    # the angle of each branch, unwrapped along the homotopy from its open-loop value
    raw = np.unwrap(np.angle(locus.poles), axis=0)
    turns = np.round((angle0 - raw[0]) / (2 * np.pi))
    theta = raw[-1] + 2 * np.pi * turns
    with np.errstate(divide="ignore", invalid="ignore"):  # z = 0: held inputs, delay line
        s = (np.log(np.abs(z)) + 1j * theta) / ts
    freq, zeta = pole_frequency_damping(s)
    f_open, z_open = pole_frequency_damping(s_open)

    rows = []
    for j, kind in enumerate(kinds):
        if kind == "delay" or angle0[j] < 0 or z[j] == 0:
            continue
        if kind == "filter":
            f_open_j, z_open_j = filters[sources[j]].freq_hz, filters[sources[j]].zeta
        else:
            f_open_j, z_open_j = float(f_open[j]), float(z_open[j])
        rows.append(
            {
                "j": j,
                "kind": kind,
                "source": int(sources[j]),
                "open_loop_freq_hz": float(f_open_j),
                "open_loop_zeta": float(z_open_j),
            }
        )
    rows.sort(key=lambda r: (r["kind"] != "structure", r["open_loop_freq_hz"]))
    if design_poles is None:
        band = (1e-3, fs / 2)
        design_poles = certify(p, filters, sign, band).poles if filters else ()
    matches = _match_s_plane(rows, _design_rows(design_poles))
    poles = tuple(
        SampledPole(
            kind=r["kind"],
            source=r["source"],
            open_loop_freq_hz=r["open_loop_freq_hz"],
            open_loop_zeta=r["open_loop_zeta"],
            s_plane_freq_hz=np.nan if m is None else m["freq_hz"],
            s_plane_zeta=np.nan if m is None else m["zeta"],
            freq_hz=float(freq[r["j"]]),
            zeta=float(zeta[r["j"]]),
            undersampled=bool(abs(theta[r["j"]]) > np.pi),
            z=complex(z[r["j"]]),
        )
        for r, m in zip(rows, matches)
    )
    return LoopPrediction(
        plant=plant_d,
        loop=loop,
        eigenvalues=z,
        kinds=tuple(kinds),
        poles=poles,
        max_abs_z=float(np.max(np.abs(z))),
        gain_margin=float(loop.gain_margin()) if margin else np.nan,
        spillover=sampled_spillover(
            p, plant_d, controller, filters, sign, poles, compensation, int(settings.delay) + 1
        )
        if report
        else None,
    )
