"""The ``run`` stage: the sampled PPF loop on the truth plant, as the thesis's real-time loop ran.

This module owns the simulation driver (:func:`simulate`: the loop of appendix B's PPF_T8.C,
ADC, feedthrough compensation ``y_c = y - Dc u_held``, ``u = sign (Cd x + Dd y_c)``, switch-on,
saturation, DAC, ``x = Ad x + Bd y_c``, zero-order hold after the computational delay, the
continuous plant integrated exactly between samples; sine disturbances in their steady state
from the start; a long run simulated, measured and handed on :data:`CHUNK_STEPS` steps at a
time) and the ``/run`` group it writes (:func:`run_record`). Its parts: the settings in
:mod:`ppftool.run_settings` (re-exported here), the disturbances in
:mod:`ppftool.run_disturbances`, the measures of chapter 6 in :mod:`ppftool.run_metrics` (kept
as sums while the run goes), the numerics in :mod:`ppftool.numerics.modal_sampling` and
:mod:`ppftool.numerics.simulation`. It reads no file: a ``file:`` disturbance's samples are
loaded by the caller (:meth:`FileSignal.with_samples`).
"""

import math
import shutil
from dataclasses import dataclass

import numpy as np

from ppftool.errors import Hint, ParameterError, require_instance
from ppftool.limits import format_bytes, require_at_most, require_memory
from ppftool.numerics.modal_sampling import (
    DisturbanceResponse,
    FineResponse,
    disturbance_phasor,
    modal_plant,
    sample_modes,
    sine_steady_state,
)
from ppftool.numerics.simulation import (
    LoopStepper,
    loop_input,
    loop_spectral_radius,
)
from ppftool.numerics.system import as_system
from ppftool.run_disturbances import (
    DISTURBANCE_GRAMMAR,
    Chirp,
    Disturbance,
    DisturbanceStream,
    FileSignal,
    RandomSignal,
    Sine,
    parse_disturbance,
    random_streams,
)
from ppftool.run_metrics import RunMeasures, RunMetrics
from ppftool.run_settings import SINE_STARTS, STORE_MODES, RunSettings

#: Loop steps simulated, measured and handed on at a time: a run holds a few such stretches of
#: its records and of its fine-rate disturbance, whatever its duration.
CHUNK_STEPS = 1 << 16

#: The most fine points (``duration x fs x oversample``) one run simulates: about 120 times the
#: 600 s run at 17.5 kHz (oversample 8), an hour or more at the few million fine points a second
#: the loop and its disturbance response take on one core; beyond it a run is a typing error
#: (``--duration 1e12``) far more often than an experiment.
MAX_FINE_POINTS = 1e10

#: Bytes one stretch of :data:`CHUNK_STEPS` steps holds per fine point: the disturbance, its
#: response's temporaries and the fine-rate records (an estimate, generous).
STRETCH_BYTES_PER_POINT = 64

#: The records a run hands on, in the order of each stretch.
RECORDS = ("t", "y", "u", "d")
FINE_RECORDS = ("t_fine", "y_fine")

__all__ = [
    "DISTURBANCE_GRAMMAR",
    "Chirp",
    "Disturbance",
    "FileSignal",
    "RandomSignal",
    "RunResult",
    "RunSettings",
    "SINE_STARTS",
    "STORE_MODES",
    "Sine",
    "parse_disturbance",
    "require_resources",
    "run_record",
    "simulate",
    "switch_on_step",
]


@dataclass(frozen=True, eq=False)
class RunResult:
    """A simulated run.

    Attributes
    ----------
    fs : float
        The loop rate, Hz (``t, y, u, d`` are at ``fs / decimate``).
    t, y, u, d : ndarray or None
        Sample time (s), sensor as the ADC read it, control as the DAC wrote it, and the
        disturbance, V; cut short at divergence. ``None`` when the run handed them to its
        ``records`` (:func:`simulate`) or kept none (``store="none"``).
    t_fine, y_fine : ndarray or None
        The continuous sensor at ``fs * oversample`` (``store_fine``; ``None`` also when handed
        to ``records``).
    n_steps : int
        Loop steps simulated (fewer than asked when the loop diverged).
    metrics : RunMetrics
    disturbances : tuple of Disturbance
    settings : RunSettings
    feedthrough_compensation : float
        ``Dc`` the controller applied, V/V.

    Examples
    --------
    See :func:`simulate`, whose example runs a loop; the result's arrays share one time base:

    >>> w = 2 * np.pi * 10.0
    >>> plant = ([[0, 1], [-w**2, -0.02 * w]], [[0, 0], [w**2, w**2]], [[1, 0]], [[0, 0]])
    >>> no_control = ([[0.0]], [[0.0]], [[0.0]], [[0.0]], 1e-3)
    >>> r = simulate(plant, no_control, fs=1000.0, sign=1.0, disturbances=[Sine(10.0, 0.01)],
    ...              settings=RunSettings(duration=1.0, t_on=None))
    >>> r.t.shape == r.y.shape == r.u.shape, float(np.abs(r.u).max())
    (True, 0.0)
    """

    fs: float
    t: np.ndarray | None
    y: np.ndarray | None
    u: np.ndarray | None
    d: np.ndarray | None
    t_fine: np.ndarray | None
    y_fine: np.ndarray | None
    n_steps: int
    metrics: RunMetrics
    disturbances: tuple
    settings: RunSettings
    feedthrough_compensation: float = 0.0

    @property
    def stable(self) -> bool:
        """The loop is linearly stable (:attr:`RunMetrics.stable`); it may still have
        :attr:`diverged` (a response beyond the numeric bound)."""
        return self.metrics.stable

    @property
    def diverged(self) -> bool:
        """The run stopped early: a response passed ``divergence_bound``."""
        return self.metrics.diverged

    @property
    def verdict(self) -> str | None:
        """What went wrong, in a sentence: the loop unstable (it diverged, or clipping holds it
        in a limit cycle) or a response past the bound on a stable loop; ``None``: it settled."""
        m = self.metrics
        radius = "" if m.spectral_radius is None else f" (spectral radius {m.spectral_radius:.6g})"
        what = "the sensor" if m.exceeded == "sensor" else "the controller's output"
        stop = (
            f"response exceeded {self.settings.divergence_bound:g} V at t = "
            f"{self.stopped_at_s:.6g} s ({what}), the run stopped there"
        )
        if not m.stable:
            why = stop if m.diverged else "clipping holds it in a limit cycle"
            return f"the loop is UNSTABLE{radius}: {why}"
        if m.diverged:
            return f"{stop}; the loop is linearly stable{radius}: the disturbance is too large"
        return None

    @property
    def stopped_at_s(self) -> float:
        """When the run stopped, s: the time of its last sample when it diverged, else the
        duration asked for."""
        if self.metrics.diverged:
            return (self.n_steps - 1) / self.fs
        return float(self.settings.duration)


def switch_on_step(t_on: float | None, fs: float, n_samples: int) -> int:
    """First loop step whose control is applied: ``k >= t_on fs`` (PPF_T8.C: ``k < 5000``: 0).

    ``n_samples`` (never) when ``t_on`` is ``None``.

    Examples
    --------
    >>> switch_on_step(2.0, 2500.0, 20000), switch_on_step(None, 2500.0, 20000)
    (5000, 20000)
    """
    if t_on is None:
        return n_samples
    return min(n_samples, int(np.ceil(t_on * fs - 1e-9)))


def simulate(
    plant,
    controller,
    *,
    fs: float,
    sign: float,
    disturbances,
    settings: RunSettings | None = None,
    mode_freq_hz=(),
    feedthrough_compensation: float = 0.0,
    target_hz=(),
    records=None,
    progress=None,
) -> RunResult:
    """Run the sampled PPF loop on a continuous plant (the ``run`` stage).

    Parameters
    ----------
    plant : System, control.StateSpace, scipy.signal system or (A, B, C, D)
        The continuous truth plant: inputs ``[control_volts, disturbance_volts]``, output
        ``[sensor_volts]``; any diagonalizable ``A``.
    controller : System, control.StateSpace, scipy.signal system or (Ad, Bd, Cd, Dd)
        The discrete controller at ``fs``, sensor in, control out.
    fs : float
        Loop rate, Hz.
    sign : float
        +1 or -1: the loop applies ``u = sign (Cd x + Dd y)`` (PPF_T8.C's ``u = -u``).
    disturbances : sequence of Disturbance
        Summed into the disturbance input (:func:`parse_disturbance`).
    settings : RunSettings, optional
    mode_freq_hz : sequence of float
        Open-loop mode frequencies for a random run's FRF peak changes, band edges and the
        note on its windows.
    feedthrough_compensation : float
        ``Dc``, V/V: the controller reads ``y - Dc u_held`` (``u_held`` the control the sensor
        sees through the plant's feedthrough at the sample), as designed for the design plant's
        feedthrough; applied to ``plant`` as it is, so a ``Dc`` other than this plant's
        feedthrough is simulated as the mismatch it is. 0: none.
    target_hz : sequence of float
        The targeted modes, Hz: a random run reports each one's band reduction
        (:class:`ppftool.run_metrics.BandReduction`).
    records : object with ``append(name, values)``, optional
        Where the kept samples go as they are simulated, a stretch of :data:`CHUNK_STEPS` loop
        steps at a time: ``append("t", ...)``, then ``"y"``, ``"u"``, ``"d"`` and with
        ``store_fine`` ``"t_fine"``, ``"y_fine"`` (:data:`RECORDS`, :data:`FINE_RECORDS`), each
        stretch's values in order. A run handed its records holds only a few stretches of them
        and of its disturbance at once, whatever its duration
        (:class:`ppftool.stagefile.StageWriter` writes them to a stage file as they come); its
        result's arrays are then ``None``. Default: the result holds them.
    progress : callable, optional
        Called as ``progress(steps_done, steps_asked)`` after each stretch (a progress bar).

    Returns
    -------
    RunResult
        ``metrics.stable`` is false when the loop, linearised, is unstable; ``diverged`` when a
        response passed ``settings.divergence_bound`` (the arrays then stop there,
        ``stopped_at_s`` says when); ``verdict`` words either.

    Raises
    ------
    ParameterError
        For a bad setting, disturbance, plant or controller; a run past the resource limits
        (:func:`require_resources`); a sine whose steady state passes the bound before switch-on.
    DataError
        For systems of the wrong shape or a plant modal form cannot represent.

    Examples
    --------
    One mode at 10 Hz under a PPF filter at 15 Hz (Tustin at 1 kHz), a sine at the mode's
    frequency (in steady state from the start), the controller on after 1 s of 3: the response
    drops by about 33 dB.

    >>> import scipy.signal
    >>> w = 2 * np.pi * 10.0
    >>> plant = ([[0, 1], [-w**2, -0.02 * w]], [[0, 0], [w**2, w**2]], [[1, 0]], [[0, 0]])
    >>> wf = 2 * np.pi * 15.0
    >>> filter_ = scipy.signal.StateSpace([[0, 1], [-wf**2, -0.3 * wf]], [[0], [0.5 * wf**2]],
    ...                                   [[1, 0]], [[0]])
    >>> controller = filter_.to_discrete(1e-3, method="bilinear")  # a scipy dlti, dt = 1 ms
    >>> settings = RunSettings(duration=3.0, t_on=1.0, saturation=None)
    >>> r = simulate(plant, controller, fs=1000.0, sign=1.0, disturbances=[Sine(10.0, 0.01)],
    ...              settings=settings)
    >>> r.stable, round(r.metrics.reduction_db, 1)
    (True, 32.9)
    """
    settings = require_instance(settings or RunSettings(), RunSettings, "settings")
    settings.validate()
    if not (math.isfinite(fs) and fs > 0):
        raise ParameterError("fs", f"must be a positive sampling frequency in Hz (got {fs})")
    if sign not in (1, -1):
        raise ParameterError("sign", f"must be +1 or -1 (got {sign})")
    if not math.isfinite(feedthrough_compensation):
        raise ParameterError(
            "feedthrough_compensation", f"must be a finite V/V (got {feedthrough_compensation})"
        )
    disturbances = tuple(disturbances)
    plant = as_system(plant, "plant")
    controller = as_system(controller, "controller", dt=1.0 / fs)
    if controller.dt is None or not math.isclose(controller.dt * fs, 1.0, rel_tol=1e-9):
        raise ParameterError(
            "controller", f"must be sampled at fs = {fs:g} Hz (its dt is {controller.dt})"
        )
    K = int(round(settings.duration * fs))
    M = settings.oversample
    if K < 2:
        raise ParameterError("duration", f"{settings.duration} s is under two samples at {fs} Hz")
    require_resources(settings, fs, in_memory=records is None)

    steady = settings.sine_start == "steady" and any(isinstance(i, Sine) for i in disturbances)
    # sines in steady state come in closed form, the rest of the disturbance from rest
    stream = DisturbanceStream(
        disturbances,
        fs=fs,
        oversample=M,
        n_samples=K,
        seed=settings.seed,
        include_sines=not steady,
        pad=settings.pad,
    )
    modal = modal_plant(plant)
    _require_sines_within_bound(modal, controller, disturbances, settings, fs)
    modes = sample_modes(modal, fs, settings.delay)
    response = None if stream.silent else DisturbanceResponse(modal, fs, M)
    noise = random_streams(settings.seed, len(disturbances))[0] if settings.noise > 0 else None
    t_on = settings.switch_on
    k_on = switch_on_step(t_on, fs, K)
    loop = loop_input(
        modal,
        modes,
        controller,
        sign=sign,
        disturbance_response=np.zeros(0),  # each stretch brings its own
        noise=np.zeros(0),
        converters=settings.converters(),
        switch_on_step=k_on,
        divergence_bound=settings.divergence_bound,
        feedthrough_compensation=feedthrough_compensation,
    )
    stepper = LoopStepper(loop)
    fine = FineResponse(modal, modes, fs, M) if settings.store_fine else None
    measures = RunMeasures(
        fs=fs,
        t_on=t_on,
        n_requested=K,
        disturbances=disturbances,
        mode_freq_hz=mode_freq_hz,
        nperseg=settings.nperseg,
        target_hz=tuple(float(f) for f in target_hz),
    )
    kept = _Collected() if records is None else records
    every = settings.kept_every
    for k0 in range(0, K, CHUNK_STEPS):
        n = min(CHUNK_STEPS, K - k0)
        w = stream.fine(k0 * M, (k0 + n) * M + 1)
        y_d = np.zeros(n) if response is None else response.advance(w, n)
        t = np.arange(k0, k0 + n) / fs
        if steady:
            y_d += _steady_sines(modal, disturbances, t)
        out = stepper.advance(
            y_d, np.zeros(0) if noise is None else settings.noise * noise.standard_normal(n)
        )
        n = out.y.size
        t = t[:n]
        d = w[: n * M : M].copy()
        for item in _sines(disturbances) if steady else ():
            d += item.amplitude * np.sin(2 * np.pi * item.freq_hz * t)
        measures.add(k0, out.y, d)
        if every:
            first = -k0 % every  # the stretch's first kept sample (every-th of the run)
            for name, values in zip(RECORDS, (t, out.y, out.u, d)):
                kept.append(name, values[first::every])
        if fine is not None:
            t_fine = np.arange(k0 * M, (k0 + n) * M) / (fs * M)
            y_fine = fine.advance(out.u, w[: n * M + 1])
            if steady:
                y_fine += _steady_sines(modal, disturbances, t_fine)
            kept.append("t_fine", t_fine)
            kept.append("y_fine", y_fine)
        if progress is not None:
            progress(stepper.n_steps, K)
        if out.diverged:
            break
    n = stepper.n_steps
    on_steps = max(0, n - k_on)
    converters = loop.converters
    metrics = measures.finish(
        n,
        diverged=stepper.diverged,
        saturated_fraction=stepper.n_clipped / on_steps if on_steps else 0.0,
        spectral_radius=loop_spectral_radius(loop) if k_on < K else None,
        clipped_fraction=stepper.n_adc_clipped / n,
        adc_range_v=(
            (converters.adc_lo * converters.adc_step, converters.adc_hi * converters.adc_step)
            if converters.adc_step > 0
            else None
        ),
        exceeded=(
            ("sensor" if not abs(out.sensor[-1]) <= settings.divergence_bound else "control")
            if stepper.diverged
            else None
        ),
    )
    arrays = kept.arrays() if records is None else {}
    return RunResult(
        fs=float(fs),
        t=arrays.get("t"),
        y=arrays.get("y"),
        u=arrays.get("u"),
        d=arrays.get("d"),
        t_fine=arrays.get("t_fine"),
        y_fine=arrays.get("y_fine"),
        n_steps=int(n),
        metrics=metrics,
        disturbances=disturbances,
        settings=settings,
        feedthrough_compensation=float(feedthrough_compensation),
    )


def require_resources(
    settings: RunSettings, fs: float, *, in_memory: bool = False, folder: str | None = None
) -> None:
    """Refuse, before any work, a run beyond :data:`MAX_FINE_POINTS`, whose stretches would not
    fit in the memory available, or whose records (those ``settings`` keep) would not fit in
    memory (``in_memory``) or in the free space of ``folder`` (where they stream to).

    Raises
    ------
    ParameterError
        Naming ``duration`` (or ``oversample`` when it alone is the excess).

    Examples
    --------
    >>> require_resources(RunSettings(duration=600.0), 17500.0)
    >>> require_resources(RunSettings(duration=1e12), 2500.0)
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: duration: 2e+16 fine points (...) asked for; the limit is 1e+10
    """
    K = int(round(settings.duration * fs))
    M = settings.oversample
    points = float(K) * M
    # the option to blame: oversample when it alone takes the run past the limit
    blamed = "oversample" if M > 8 and K * 8.0 <= MAX_FINE_POINTS else "duration"
    require_at_most(
        blamed, points, MAX_FINE_POINTS, f"fine points (duration x fs x oversample, at {fs:g} Hz)"
    )
    require_memory(
        "oversample",
        STRETCH_BYTES_PER_POINT * min(K, CHUNK_STEPS) * (M + 1.0),
        f"the run's stretches of {min(K, CHUNK_STEPS)} steps x {M} fine points",
    )
    every = settings.kept_every
    kept = 4.0 * (-(-K // every) if every else 0) + (2.0 * points if settings.store_fine else 0)
    what = f"the records kept ({kept:.4g} values)"
    if in_memory:
        require_memory("duration", 8 * kept, what)
    if folder is not None:
        try:
            free = shutil.disk_usage(folder).free
        except OSError:  # the folder's own errors are the writer's to report
            return
        if 8 * kept > free:
            raise ParameterError(
                "duration",
                f"{what} need {format_bytes(8 * kept)}; {format_bytes(free)} is free in {folder} "
                "(give {none}, or {decimated} with a larger {decimate})",
                none=Hint("store", "'none'", "none"),
                decimated=Hint("store", "'decimated'", "decimated"),
                decimate=Hint("decimate"),
            )


def _require_sines_within_bound(modal, controller, disturbances, settings, fs) -> None:
    """Refuse a sine whose open-loop steady state, which a run in steady state shows before
    switch-on, takes the sensor or the controller's output past ``divergence_bound``.

    Exact for one sine (the sensor's amplitude is ``|T_w(j w)| AMP_V``, the controller's that
    times its own gain at ``e^{j w T}``, an ideal ADC assumed there: a real one's reading is
    clipped to its range). Checked when the sines start steady and at least one period of each
    runs before switch-on; otherwise the run reports where the response passed the bound.
    """
    if settings.sine_start != "steady":
        return
    Ad, Bd, Cd, Dd = (np.atleast_2d(np.asarray(m, dtype=float)) for m in controller)
    bound, t_on = settings.divergence_bound, settings.switch_on
    for item in disturbances:
        if not isinstance(item, Sine) or (t_on is not None and t_on * item.freq_hz < 1):
            continue
        sensor = abs(item.amplitude * disturbance_phasor(modal, item.freq_hz))
        control = sensor * _controller_gain(Ad, Bd, Cd, Dd, item.freq_hz / fs)
        control = control if settings.adc_bits == 0 else 0.0
        peak, what = max((sensor, "the sensor"), (control, "the controller's output"))
        if peak > bound:
            raise ParameterError(
                "disturbances",
                f"{item.spec} drives {what} to {peak:.4g} V (its open-loop steady state, before "
                f"switch-on), beyond the run's numeric bound {bound:g} V: give AMP_V below "
                f"{item.amplitude * bound / peak:.4g} V",
            )


def _controller_gain(Ad, Bd, Cd, Dd, cycles: float) -> float:
    """``|Cd (z I - Ad)^-1 Bd + Dd|`` at ``z = e^{2 pi j cycles}`` (0 on a pole: not checked)."""
    if Bd.size == 0:
        return float(abs(Dd[0, 0]))
    z = np.exp(2j * np.pi * cycles)
    try:
        return float(abs((Cd @ np.linalg.solve(z * np.eye(Bd.shape[0]) - Ad, Bd) + Dd)[0, 0]))
    except np.linalg.LinAlgError:
        return 0.0


class _Collected:
    """The records of a run kept in memory (:func:`simulate` without ``records``)."""

    def __init__(self):
        self.parts: dict[str, list] = {}

    def append(self, name: str, values: np.ndarray) -> None:
        self.parts.setdefault(name, []).append(values)

    def arrays(self) -> dict:
        return {name: np.concatenate(parts) for name, parts in self.parts.items()}


def _sines(disturbances) -> list:
    return [item for item in disturbances if isinstance(item, Sine)]


def _steady_sines(modal, disturbances, t) -> np.ndarray:
    """The sensor's summed steady-state response to the sines among ``disturbances`` at ``t``."""
    out = np.zeros(np.size(t))
    for item in _sines(disturbances):
        out += sine_steady_state(modal, item.freq_hz, item.amplitude, t)
    return out


def _nan_for_none(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def run_record(result: RunResult, flag_for=None) -> dict:
    """The ``/run`` group's content (see docs/FORMAT.md).

    The records (those the result holds: a run that handed them to ``records`` has had them
    written already), the store mode, the metrics as attributes (the ``run`` keys of ``show
    --json``, which :func:`ppftool.summary.run_summary` reads back; ``None`` where they do not
    apply), the per-sine table (NaN where not measured), the FRFs, mode peak changes and band
    reductions of a random run, and the notes (newline-separated), their settings spelled as
    Python passes them or, given ``flag_for`` (setting name -> option), as the command line does.
    """
    m, s = result.metrics, result.settings
    record = {
        "n_steps": int(result.n_steps),
        "decimate": int(s.decimate),
        "store": s.store_mode,
        "fs": result.fs,
        "duration": s.duration,
        "t_on": s.switch_on,
        "disturbance": [item.spec for item in result.disturbances],
        "reduction_db": m.reduction_db,
        "amplitude_before": m.amplitude_before,
        "amplitude_after": m.amplitude_after,
        "rms_before": m.rms_before,
        "rms_after": m.rms_after,
        "stable": m.stable,
        "saturated_fraction": m.saturated_fraction,
        "clipped_fraction": m.clipped_fraction,
        "diverged": m.diverged,
        "stopped_at_s": result.stopped_at_s,
        "divergence_bound": float(s.divergence_bound),
        "spectral_radius": m.spectral_radius,
        "feedthrough_compensation": float(result.feedthrough_compensation),
        "sine_start": s.sine_start,
        "notes": "\n".join(note.text(flag_for) for note in m.notes),
        "sines": {
            "freq_hz": np.array([sine.freq_hz for sine in m.sines], dtype=float),
            "amplitude_before": _nan_for_none(sine.amplitude_before for sine in m.sines),
            "amplitude_after": _nan_for_none(sine.amplitude_after for sine in m.sines),
            "reduction_db": _nan_for_none(sine.reduction_db for sine in m.sines),
        },
    }
    for name in RECORDS + FINE_RECORDS:
        if getattr(result, name) is not None:
            record[name] = getattr(result, name)
    if m.frf_freq_hz is not None:
        record["frf"] = {"freq_hz": m.frf_freq_hz, "open": m.frf_open, "closed": m.frf_closed}
    if m.mode_peak_change_db is not None:
        record["mode_peak_change"] = {
            "freq_hz": np.array([c.freq_hz for c in m.mode_peak_change_db], dtype=float),
            "change_db": np.array([c.change_db for c in m.mode_peak_change_db], dtype=float),
        }
    if m.band_reduction_db is not None:
        bands = m.band_reduction_db
        record["band_reduction"] = {
            name: np.array([getattr(b, name) for b in bands], dtype=float)
            for name in ("freq_hz", "lo_hz", "hi_hz", "reduction_db")
        }
    return record
