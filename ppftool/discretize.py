"""The ``discretize`` stage: the PPF filters as the real-time loop runs them, and the sampled loop.

This module owns the stage's settings (:class:`DiscretizeSettings`), the mapping of each filter to
the z-plane (Tustin, optionally prewarped at its own frequency, as in the thesis; ZOH and matched
pole-zero as alternatives) and their parallel combination in the form of the thesis's C loop
(appendix B, PPF_T8.C: block-diagonal ``Ad`` of 2x2 blocks ``Afd11, Afd12, ...``, stacked ``Bd``,
side-by-side ``Cd``, one ``Dd``), the zero-order-hold plant with a computational delay
(:func:`zoh_with_delay`), the prediction of the causal sampled closed loop (Table 6.1: each
eigenvalue as an equivalent continuous pole ``s = ln z / Ts``, labelled by the open-loop pole it
came from, beside the open loop and the s-plane prediction of ``/design``; modes above the Nyquist
frequency keep their true frequency, the logarithm's branch followed along the gain), its stability
(largest |z|, discrete gain margin), the sampling-rate study of chapter 3 (:func:`sweep_fs`, the
z-plane maps of Figures 3.7 and 3.8), the C header and the MATLAB dictionary of the controller, and
the ``/discretize`` group and its ``show`` summary.

The loop is causal, as the hardware's was (:mod:`ppftool.sampled`): at step k the ADC reads the
sensor before the DAC writes, so ``y_k`` sees through the plant's feedthrough the input held since
step k - 1. A computational delay of ``m + f`` samples (``m`` whole, ``0 <= f < 1``) holds
``u_{k-m-1}`` over ``[kT, kT + fT)`` and ``u_{k-m}`` over ``[kT + fT, (k+1)T)``, the convention of
``ppftool run`` (:func:`ppftool.loop.sample_modes`). The design's sign is applied outside the
controller: ``u = sign * (Cd x + Dd y)``.
"""

import math
from dataclasses import dataclass

import numpy as np

from ppftool import sampled
from ppftool.errors import DataError, ParameterError, UnstableError
from ppftool.ppfloop import PpfFilter, certify, plant_from_state_space, zoh_plant
from ppftool.rootlocus import root_locus
from ppftool.statespace import as_matrices, pole_frequency_damping, transmission_zeros

METHODS = ("tustin", "zoh", "matched")
DEFAULT_FS = 2500.0
#: The rates of the thesis's z-plane pole maps (Figures 3.7 and 3.8).
MAP_FS = (3000.0, 17000.0)
#: Relative tolerance for matching a pole row to the s-plane table of ``/design``.
_MATCH_RTOL = 1e-6
#: Points of the gain homotopy (0 -> 1) that labels the closed-loop eigenvalues; the locus
#: follower halves a step wherever the assignment is ambiguous.
_HOMOTOPY_POINTS = 21

SWEEP_GRAMMAR = "LO:HI:N (N rates from LO to HI Hz, evenly spaced, N >= 2)"


# --------------------------------------------------------------------------------------------
# settings


def _number(value, option: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(option, f"must be a number (got {value!r})") from None
    if not math.isfinite(number):
        raise ParameterError(option, f"must be a finite number (got {value!r})")
    return number


@dataclass(frozen=True)
class DiscretizeSettings:
    """Every option of the stage.

    Attributes
    ----------
    fs : float
        Loop rate, Hz (``--fs``); must be above twice the highest filter frequency.
    method : {"tustin", "zoh", "matched"}
        How each filter is mapped to the z-plane (``--method``).
    prewarp : bool
        Tustin only: prewarp each filter at its own frequency (``--prewarp``).
    delay : float
        Computational delay between the ADC read and the DAC write, samples (``--delay``;
        whole samples and/or a fraction, >= 0).
    allow_unstable : bool
        Return an unstable sampled loop instead of raising :class:`UnstableError`.
    """

    fs: float = DEFAULT_FS
    method: str = "tustin"
    prewarp: bool = False
    delay: float = 0.0
    allow_unstable: bool = False

    def __post_init__(self):
        fs = _number(self.fs, "--fs")
        if fs <= 0:
            raise ParameterError("--fs", f"must be a positive sampling rate in Hz (got {fs:g})")
        if self.method not in METHODS:
            raise ParameterError(
                "--method", f"must be one of {', '.join(METHODS)} (got {self.method!r})"
            )
        if self.prewarp and self.method != "tustin":
            raise ParameterError(
                "--prewarp", f"applies to --method tustin only (got --method {self.method})"
            )
        delay = _number(self.delay, "--delay")
        if delay < 0:
            raise ParameterError("--delay", f"must be a number of samples >= 0 (got {delay:g})")
        object.__setattr__(self, "fs", fs)
        object.__setattr__(self, "delay", delay)

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return 1.0 / self.fs

    def check_filters(self, filters, option: str = "--fs", fs: float | None = None) -> None:
        """Raise ParameterError unless ``fs`` is above twice the highest filter frequency."""
        fs = self.fs if fs is None else fs
        top = max(f.freq_hz for f in filters)
        if not fs > 2 * top:
            raise ParameterError(
                option,
                f"{fs:g} Hz is not above twice the highest filter frequency "
                f"(2 x {top:.4g} Hz = {2 * top:.4g} Hz)",
            )


# --------------------------------------------------------------------------------------------
# the filters


def matched_filter(f: PpfFilter, fs: float) -> sampled.DiscreteStateSpace:
    """Matched pole-zero mapping of one PPF filter (Franklin, Powell & Workman, *Digital Control
    of Dynamic Systems*, 3rd ed., sec. 6.3.2).

    Poles ``z = exp(p T)``; both zeros at ``s = infinity`` map to ``z = -1`` and the DC gain is
    kept, so ``K(z) = g (1 + a1 + a0) / 4 * (z + 1)^2 / (z^2 + a1 z + a0)``. Written here because
    python-control's ``sample_system(..., 'matched')`` leaves the zeros at infinity, which adds two
    samples of delay to the filter. Realised in the controllable canonical form of
    ``scipy.signal.tf2ss``.
    """
    from scipy.signal import tf2ss

    poles = np.exp(np.roots([1.0, 2 * f.zeta * f.omega, f.omega**2]) / fs)
    den = np.real(np.poly(poles))
    num = f.gain * den.sum() / 4.0 * np.array([1.0, 2.0, 1.0])
    A, B, C, D = tf2ss(num, den)
    return sampled.DiscreteStateSpace(A, B, C, D, 1.0 / fs)


def discrete_filter(f: PpfFilter, settings: DiscretizeSettings, fs: float | None = None):
    """One filter in the z-plane by ``settings.method`` (at ``fs``, default ``settings.fs``).

    Tustin and ZOH go through ``scipy.signal.cont2discrete`` (:func:`ppftool.sampled.tustin`,
    :func:`ppftool.sampled.zoh`) on the filter's balanced 2x2 block (:meth:`PpfFilter.block`).

    Returns
    -------
    DiscreteStateSpace
        2 states, sensor in, filter output out (the design's sign not applied).
    """
    fs = settings.fs if fs is None else fs
    if settings.method == "tustin":
        return sampled.tustin(*f.block(), fs, prewarp_hz=f.freq_hz if settings.prewarp else None)
    if settings.method == "zoh":
        return sampled.zoh(*f.block(), fs)
    return matched_filter(f, fs)


def discrete_filters(filters, settings: DiscretizeSettings, fs: float | None = None):
    """Each filter mapped separately and the bank combined in parallel.

    Returns
    -------
    blocks : tuple of DiscreteStateSpace
    controller : DiscreteStateSpace
        :func:`ppftool.sampled.parallel` of the blocks: the thesis's ``x1..x2F`` bank.
    """
    blocks = tuple(discrete_filter(f, settings, fs) for f in filters)
    return blocks, sampled.parallel(blocks)


# --------------------------------------------------------------------------------------------
# the plant


def _as_plant(plant):
    """A :class:`ppftool.ppfloop.Plant` from (A, B, C, D): inputs [control, disturbance] when B has
    two columns, otherwise the disturbance is the control path's modal part (no feedthrough)."""
    if hasattr(plant, "B_disturbance"):
        return plant
    A, B, C, D = as_matrices(*plant)
    return plant_from_state_space(A, B, C, D, disturbance_input=1 if B.shape[1] > 1 else None)


def zoh_with_delay(plant, fs: float, delay: float = 0.0) -> sampled.DiscreteStateSpace:
    """The ZOH plant, inputs ``[control, disturbance]``, with a computational delay on the control.

    With ``delay = 0`` this is :func:`ppftool.ppfloop.zoh_plant` (feedthrough ``D`` kept: the
    causal loop holds the inputs it needs). With ``delay = m + f > 0`` the control reaches the
    plant as in ``ppftool run``: over step k it holds ``u_{k-m-1}`` until ``kT + fT`` and
    ``u_{k-m}`` after, so::

        x_{k+1} = Ad x_k + Ga u_{k-m-1} + Gb u_{k-m} + Bw w_k
        Gb = int_0^{(1-f)T} e^{A t} dt Bu,   Ga = e^{A (1-f) T} int_0^{fT} e^{A t} dt Bu
        y_k     = C x_k + Du u_{k-m-1} + Dw w_{k-1}

    The past inputs are states (a delay line ``u_{k-1} .. u_{k-m-1}``, and ``w_{k-1}`` when
    ``Dw != 0``) and the returned system has ``D = 0``: the sensor sample depends on no input of
    its own step, which is the causal convention itself. (General sampled-data code: a candidate
    for :mod:`ppftool.sampled`.)

    Parameters
    ----------
    plant : ppftool.ppfloop.Plant or (A, B, C, D)
    fs : float
        Hz.
    delay : float
        Samples, >= 0.
    """
    p = _as_plant(plant)
    if delay == 0:
        return zoh_plant(p, fs)
    ts = 1.0 / fs
    m = int(math.floor(delay))
    f = float(delay - m)
    n = p.n_states
    full = zoh_plant(p, fs)
    Phi, Bw = full.A, full.B[:, [1]]
    Du, Dw = float(p.D[0, 0]), float(p.D_disturbance[0, 0])
    zero_c = np.zeros((1, n))
    if f > 0:
        after = sampled.zoh(p.A, p.B, zero_c, [[0.0]], 1.0 / ((1 - f) * ts))
        before = sampled.zoh(p.A, p.B, zero_c, [[0.0]], 1.0 / (f * ts))
        Gb, Ga = after.B, after.A @ before.B
    else:
        Gb, Ga = full.B[:, [0]], np.zeros((n, 1))
    # delay line q_j = u_{k-j}, j = 1 .. L; q_{m+1} only when something reads u_{k-m-1}
    L = m + int(f > 0 or Du != 0)
    held_w = Dw != 0
    N = n + L + int(held_w)
    A = np.zeros((N, N))
    B = np.zeros((N, 2))
    C = np.zeros((1, N))
    A[:n, :n] = Phi
    C[0, :n] = p.C[0]
    if m == 0:
        B[:n, [0]] = Gb
    else:
        A[:n, [n + m - 1]] = Gb
    if L > m:  # the state u_{k-m-1}
        A[:n, [n + m]] += Ga
        C[0, n + m] = Du
    if L > 0:
        B[n, 0] = 1.0
        for j in range(1, L):
            A[n + j, n + j - 1] = 1.0
    B[:n, [1]] = Bw
    if held_w:
        B[N - 1, 1] = 1.0
        C[0, N - 1] = Dw
    return sampled.DiscreteStateSpace(A, B, C, np.zeros((1, 2)), ts)


def sampled_zeros(plant_d: sampled.DiscreteStateSpace, control_input: int = 0) -> np.ndarray:
    """Zeros of the sampled control -> sensor response ``C (zI - Ad)^-1 Bd + D / z``.

    The feedthrough is seen one sample late (causal convention), so the held input is a state:
    ``[[Ad, Bd], [0, 0]]``, ``[0; 1]``, ``[C, D]``. Computed from the Rosenbrock pencil
    (:func:`ppftool.statespace.transmission_zeros`), never from polynomial roots.
    """
    A, C = plant_d.A, plant_d.C
    b = plant_d.B[:, [control_input]]
    d = plant_d.D[:, [control_input]]
    if np.any(d != 0):
        n = A.shape[0]
        A = np.block([[A, b], [np.zeros((1, n + 1))]])
        b = np.vstack([np.zeros((n, 1)), [[1.0]]])
        C = np.hstack([C, d])
    return transmission_zeros(A, b, C, np.zeros((1, 1)))


# --------------------------------------------------------------------------------------------
# the sampled closed loop and its pole table


@dataclass(frozen=True)
class SampledPole:
    """One row of Table 6.1: a closed-loop pole (one per conjugate pair) beside its origins.

    Attributes
    ----------
    kind : str
        ``"structure"`` (from a plant pole) or ``"filter"``.
    source : int
        Index of the plant pole in :meth:`ppftool.ppfloop.Plant.poles` or of the filter.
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
    plant : DiscreteStateSpace
        The ZOH plant (with the delay line when ``delay > 0``), inputs [control, disturbance].
    loop : ppftool.sampled.CausalLoop
    eigenvalues : ndarray of complex
        Every closed-loop eigenvalue (z-plane), plant, filters, held inputs and delay line.
    kinds : tuple of str
        Per eigenvalue, ``"structure"``, ``"filter"`` or ``"delay"`` (held inputs, delay line).
    poles : tuple of SampledPole
        The table: structural rows by open-loop frequency, then filter rows by filter frequency.
    max_abs_z : float
    gain_margin : float
        Factor all filter gains can be scaled by before a pole leaves the unit circle.
    """

    plant: sampled.DiscreteStateSpace
    loop: sampled.CausalLoop
    eigenvalues: np.ndarray
    kinds: tuple
    poles: tuple
    max_abs_z: float
    gain_margin: float

    @property
    def stable(self) -> bool:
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
) -> LoopPrediction:
    """The causal sampled closed loop of a plant and the filters at ``fs``, with its pole table.

    The eigenvalues are labelled by following them along the gain homotopy ``A0 + a E``,
    ``a`` from 0 (the open loop, whose eigenvalues are known by origin) to 1
    (:func:`ppftool.rootlocus.root_locus`), and along each branch the angle of ``z`` is
    unwrapped from the open-loop pole's true angle ``Im(lambda) T``: a mode above the Nyquist
    frequency keeps its true frequency instead of the alias ``ln z / Ts`` would give it.

    Parameters
    ----------
    plant : ppftool.ppfloop.Plant or (A, B, C, D)
        Continuous plant, inputs [control, disturbance] or [control].
    filters : sequence of PpfFilter
    sign : float
        ``u = sign * (Cd x + Dd y)``.
    settings : DiscretizeSettings
    fs : float, optional
        Overrides ``settings.fs`` (the sweep).
    design_poles : optional
        The s-plane table to match (``/design``'s ``closed_loop``); computed from the continuous
        loop (:func:`ppftool.ppfloop.certify`) when None.
    margin : bool
        Compute the gain margin (NaN otherwise).

    Returns
    -------
    LoopPrediction
    """
    fs = settings.fs if fs is None else float(fs)
    ts = 1.0 / fs
    p = _as_plant(plant)
    filters = list(filters)
    blocks, controller = discrete_filters(filters, settings, fs)
    plant_d = zoh_with_delay(p, fs, settings.delay)
    loop = sampled.causal_loop(plant_d, controller, sign, control_input=0, disturbance_input=1)
    start, kinds, sources, s_open, angle0 = _open_loop_labels(p, blocks, filters, loop, ts)
    locus = root_locus(loop.A0, loop.E, np.linspace(0.0, 1.0, _HOMOTOPY_POINTS), start=start)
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
    )


# --------------------------------------------------------------------------------------------
# the stage


@dataclass(frozen=True, eq=False)
class Discretization:
    """What ``discretize`` computed.

    Attributes
    ----------
    settings : DiscretizeSettings
    filters : tuple of PpfFilter
        In ``/design``'s order.
    sign : int
        The design's sign, applied outside the controller: ``u = sign * (Cd x + Dd y)``.
    blocks : tuple of DiscreteStateSpace
        Each filter in the z-plane (2 states each).
    controller : DiscreteStateSpace
        The bank in parallel (``Ad`` block diagonal).
    identified, truth : LoopPrediction or None
        The sampled loop on the identified plant and on the ``/model`` truth plant.
    """

    settings: DiscretizeSettings
    filters: tuple
    sign: int
    blocks: tuple
    controller: sampled.DiscreteStateSpace
    identified: LoopPrediction | None
    truth: LoopPrediction | None

    @property
    def primary(self) -> LoopPrediction:
        """The identified plant's prediction, or the truth's when there is no identified plant."""
        return self.identified if self.identified is not None else self.truth


def discretize(
    filters,
    sign: float,
    identified_plant,
    truth_plant,
    design_poles,
    settings: DiscretizeSettings,
) -> Discretization:
    """Map the filters to the z-plane and predict the sampled closed loop (the stage).

    Parameters
    ----------
    filters : sequence of PpfFilter
        ``/design``'s (:func:`ppftool.design.filters_from_record`).
    sign : float
        ``/design``'s sign.
    identified_plant : (A, B, C, D) or None
        The identified control -> sensor plant (one input: the disturbance is its modal part,
        the control's B without the feedthrough D).
    truth_plant : (A, B, C, D) or None
        ``/model``'s plant, inputs [control, disturbance].
    design_poles : optional
        ``/design``'s s-plane pole table (its ``closed_loop`` group, or rows), matched against
        the first plant given (identified, else truth); the other plant's s-plane table is
        computed from its continuous loop.
    settings : DiscretizeSettings

    Returns
    -------
    Discretization

    Raises
    ------
    ParameterError
        ``--fs`` not above twice the highest filter frequency.
    UnstableError
        A sampled loop has a pole on or outside the unit circle (unless allowed).
    """
    filters = tuple(filters)
    if not filters:
        raise DataError("the /design group holds no filter to discretize")
    if identified_plant is None and truth_plant is None:
        raise ValueError("discretize needs the identified plant, the truth plant or both")
    settings.check_filters(filters)
    sign = int(np.sign(sign)) or 1
    blocks, controller = discrete_filters(filters, settings)
    identified = truth = None
    if identified_plant is not None:
        identified = predict_loop(
            identified_plant, filters, sign, settings, design_poles=design_poles
        )
    if truth_plant is not None:
        truth = predict_loop(
            truth_plant,
            filters,
            sign,
            settings,
            design_poles=design_poles if identified_plant is None else None,
        )
    result = Discretization(settings, filters, sign, blocks, controller, identified, truth)
    if not settings.allow_unstable:
        for name, prediction in (("identified", identified), ("truth", truth)):
            if prediction is not None and not prediction.stable:
                z, kind = prediction.worst()
                raise UnstableError(
                    f"the sampled loop on the {name} plant is unstable at {settings.fs:g} Hz "
                    f"(|z| = {abs(z):.6g} for a {kind} pole, gain margin "
                    f"{prediction.gain_margin:.3g}); lower the gains, change --fs, "
                    "or pass --allow-unstable"
                )
    return result


# --------------------------------------------------------------------------------------------
# the sampling-rate study (chapter 3)


def parse_sweep(spec: str) -> tuple:
    """``"LO:HI:N"`` -> ``(lo, hi, n)``; ParameterError("--sweep-fs", ...) when malformed.

    Examples
    --------
    >>> parse_sweep("1000:17000:9")
    (1000.0, 17000.0, 9)
    """
    parts = str(spec).split(":")
    if len(parts) != 3:
        raise ParameterError("--sweep-fs", f"expected {SWEEP_GRAMMAR}, got {spec!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise ParameterError("--sweep-fs", f"expected {SWEEP_GRAMMAR}, got {spec!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ParameterError("--sweep-fs", f"needs 0 < LO < HI Hz (got {spec!r})")
    if n < 2:
        raise ParameterError("--sweep-fs", f"needs N >= 2 rates (got {spec!r})")
    return lo, hi, n


@dataclass(frozen=True, eq=False)
class PoleMap:
    """The z-plane at one rate (Figures 3.7, 3.8): open-loop poles and zeros, closed loop.

    Attributes
    ----------
    fs : float
    open_loop : ndarray of complex
        The ZOH plant's poles ``exp(lambda T)``.
    zeros : ndarray of complex
        Zeros of the sampled control -> sensor response (:func:`sampled_zeros`).
    filter_poles : ndarray of complex
        The discrete filters' poles.
    closed_loop : ndarray of complex
        Every eigenvalue of the causal sampled loop.
    """

    fs: float
    open_loop: np.ndarray
    zeros: np.ndarray
    filter_poles: np.ndarray
    closed_loop: np.ndarray


def pole_map(plant, filters, sign: float, settings: DiscretizeSettings, fs: float) -> PoleMap:
    """The :class:`PoleMap` at ``fs`` (method, prewarp and delay from ``settings``)."""
    p = _as_plant(plant)
    blocks, controller = discrete_filters(filters, settings, fs)
    plant_d = zoh_with_delay(p, fs, settings.delay)
    loop = sampled.causal_loop(plant_d, controller, sign, control_input=0, disturbance_input=1)
    return PoleMap(
        float(fs),
        np.exp(p.poles() / fs),
        sampled_zeros(zoh_plant(p, fs)),
        np.concatenate([np.linalg.eigvals(b.A) for b in blocks]),
        loop.eigenvalues(),
    )


@dataclass(frozen=True, eq=False)
class FsSweep:
    """The sampled closed loop across rates: each table pole against fs.

    Attributes
    ----------
    fs : ndarray (N,)
    kind : ndarray of str (P,)
        Per pole row (as :attr:`LoopPrediction.poles`), ``structure`` or ``filter``.
    open_loop_freq_hz, open_loop_zeta : ndarray (P,)
    freq_hz, zeta : ndarray (N, P)
        Equivalent continuous frequency (true, above Nyquist too) and damping.
    undersampled : ndarray of bool (N, P)
    max_abs_z, gain_margin : ndarray (N,)
    maps : tuple of PoleMap
        At :data:`MAP_FS` (or the rates asked for).
    """

    fs: np.ndarray
    kind: np.ndarray
    open_loop_freq_hz: np.ndarray
    open_loop_zeta: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray
    undersampled: np.ndarray
    max_abs_z: np.ndarray
    gain_margin: np.ndarray
    maps: tuple


def sweep_fs(
    filters,
    sign: float,
    plant,
    lo: float,
    hi: float,
    n: int,
    *,
    settings: DiscretizeSettings | None = None,
    map_fs=MAP_FS,
    margins: bool = True,
) -> FsSweep:
    """Chapter 3's sampling-rate study: the sampled closed loop at ``n`` rates from lo to hi.

    Parameters
    ----------
    filters : sequence of PpfFilter
    sign : float
    plant : ppftool.ppfloop.Plant or (A, B, C, D)
    lo, hi : float
        Hz, evenly spaced (``numpy.linspace``); ``lo`` must be above twice the highest filter
        frequency.
    n : int
    settings : DiscretizeSettings, optional
        Method, prewarp and delay (its ``fs`` is not used).
    map_fs : sequence of float
        Rates of the z-plane maps; those not above twice the highest filter are left out.
    margins : bool
        Compute the gain margin at every rate (the costliest part).
    """
    settings = DiscretizeSettings() if settings is None else settings
    filters = list(filters)
    settings.check_filters(filters, "--sweep-fs", lo)
    p = _as_plant(plant)
    rates = np.linspace(lo, hi, int(n))
    runs = [predict_loop(p, filters, sign, settings, fs=f, design_poles=(), margin=margins)
            for f in rates]  # fmt: skip
    first = runs[0].poles
    top = max(f.freq_hz for f in filters)
    maps = tuple(pole_map(p, filters, sign, settings, f) for f in map_fs if f > 2 * top)
    return FsSweep(
        fs=rates,
        kind=np.array([r.kind for r in first], dtype=str),
        open_loop_freq_hz=np.array([r.open_loop_freq_hz for r in first]),
        open_loop_zeta=np.array([r.open_loop_zeta for r in first]),
        freq_hz=np.array([[r.freq_hz for r in run.poles] for run in runs]),
        zeta=np.array([[r.zeta for r in run.poles] for run in runs]),
        undersampled=np.array([[r.undersampled for r in run.poles] for run in runs]),
        max_abs_z=np.array([run.max_abs_z for run in runs]),
        gain_margin=np.array([run.gain_margin for run in runs]),
        maps=maps,
    )


# --------------------------------------------------------------------------------------------
# the stage group and its summary


def _prediction_record(pred: LoopPrediction) -> dict:
    rows = pred.poles
    return {
        "stable": bool(pred.stable),
        "max_abs_z": float(pred.max_abs_z),
        "gain_margin": float(pred.gain_margin),
        "plant": {"A": pred.plant.A, "B": pred.plant.B, "C": pred.plant.C, "D": pred.plant.D},
        "eigenvalues": np.asarray(pred.eigenvalues, dtype=complex),
        "eigenvalue_kind": np.array(pred.kinds, dtype=str),
        "closed_loop": {
            "kind": np.array([r.kind for r in rows], dtype=str),
            "source": np.array([r.source for r in rows], dtype=int),
            "open_loop_freq_hz": np.array([r.open_loop_freq_hz for r in rows]),
            "open_loop_zeta": np.array([r.open_loop_zeta for r in rows]),
            "s_plane_freq_hz": np.array([r.s_plane_freq_hz for r in rows]),
            "s_plane_zeta": np.array([r.s_plane_zeta for r in rows]),
            "freq_hz": np.array([r.freq_hz for r in rows]),
            "zeta": np.array([r.zeta for r in rows]),
            "undersampled": np.array([r.undersampled for r in rows], dtype=bool),
            "z": np.array([r.z for r in rows], dtype=complex),
        },
    }


def _sweep_record(sweep: FsSweep) -> dict:
    record = {
        "fs": sweep.fs,
        "kind": sweep.kind,
        "open_loop_freq_hz": sweep.open_loop_freq_hz,
        "open_loop_zeta": sweep.open_loop_zeta,
        "freq_hz": sweep.freq_hz,
        "zeta": sweep.zeta,
        "undersampled": sweep.undersampled,
        "max_abs_z": sweep.max_abs_z,
        "gain_margin": sweep.gain_margin,
        "maps": {
            f"map{i}": {
                "fs": m.fs,
                "open_loop": m.open_loop,
                "zeros": m.zeros,
                "filter_poles": m.filter_poles,
                "closed_loop": m.closed_loop,
            }
            for i, m in enumerate(sweep.maps)
        },
    }
    return record


def discretize_record(result: Discretization, sweep: FsSweep | None = None) -> dict:
    """The ``/discretize`` group's content (nested dict for :mod:`ppftool.stagefile`).

    Attributes ``fs, method, prewarp, delay, sign, n_filters``, ``plant`` (``identified`` or
    ``truth``: which prediction the top-level summary reports); subgroups ``controller/{A,B,C,D}``
    (the bank, sign not applied), ``filters/{target_hz, freq_hz, zeta, gain}``, ``identified/``
    and ``truth/`` (each: ``plant/{A,B,C,D}`` the ZOH plant, ``closed_loop/`` the pole table,
    ``eigenvalues``, ``stable``, ``max_abs_z``, ``gain_margin``) and ``sweep/`` when given.
    """
    s = result.settings
    c = result.controller
    record = {
        "fs": float(s.fs),
        "method": s.method,
        "prewarp": bool(s.prewarp),
        "delay": float(s.delay),
        "sign": int(result.sign),
        "n_filters": len(result.filters),
        "plant": "identified" if result.identified is not None else "truth",
        "controller": {"A": c.A, "B": c.B, "C": c.C, "D": c.D},
        "filters": {
            key: np.array([getattr(f, key) for f in result.filters], dtype=float)
            for key in ("target_hz", "freq_hz", "zeta", "gain")
        },
    }
    if result.identified is not None:
        record["identified"] = _prediction_record(result.identified)
    if result.truth is not None:
        record["truth"] = _prediction_record(result.truth)
    if sweep is not None:
        record["sweep"] = _sweep_record(sweep)
    return record
