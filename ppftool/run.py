"""The ``run`` stage: the sampled PPF loop on the truth plant, as the thesis's real-time loop ran.

This module owns the stage's settings (:class:`RunSettings`), the simulation driver
(:func:`simulate`: the loop of appendix B's PPF_T8.C, ADC, feedthrough compensation ``y_c = y -
Dc u_held``, ``u = sign (Cd x + Dd y_c)``, switch-on, saturation, DAC, ``x = Ad x + Bd y_c``,
zero-order hold after the computational delay, the continuous plant integrated exactly between
samples; sine disturbances in their steady state from the start) and the ``/run`` group it writes
(:func:`run_record`). Its parts: the disturbances in :mod:`ppftool.run_disturbances`, the
measures of chapter 6 in :mod:`ppftool.run_metrics`, the numerics in
:mod:`ppftool.numerics.modal_sampling` and :mod:`ppftool.numerics.simulation`. It reads no file:
a ``file:`` disturbance's samples are loaded by the caller (:meth:`FileSignal.with_samples`).
"""

import math
from dataclasses import dataclass

import numpy as np

from ppftool.errors import Hint, ParameterError, require_instance
from ppftool.numerics.converters import ADC_GAIN, DAC_RANGE_V, adc_step
from ppftool.numerics.modal_sampling import (
    disturbance_response,
    fine_response,
    modal_plant,
    sample_modes,
    sine_steady_state,
)
from ppftool.numerics.simulation import (
    Converters,
    loop_input,
    loop_kernel,
    loop_spectral_radius,
)
from ppftool.numerics.system import as_system
from ppftool.run_disturbances import (
    DISTURBANCE_GRAMMAR,
    Chirp,
    Disturbance,
    FileSignal,
    RandomSignal,
    Sine,
    disturbance_signal,
    parse_disturbance,
    random_streams,
)
from ppftool.run_metrics import RunMetrics, run_metrics

#: The values of :attr:`RunSettings.sine_start`.
SINE_STARTS = ("steady", "rest")

__all__ = [
    "DISTURBANCE_GRAMMAR",
    "Chirp",
    "Disturbance",
    "FileSignal",
    "RandomSignal",
    "RunResult",
    "RunSettings",
    "Sine",
    "parse_disturbance",
    "run_record",
    "simulate",
    "switch_on_step",
]


@dataclass(frozen=True)
class RunSettings:
    """Every option of the run, SI units; defaults are the thesis's experiment.

    Attributes
    ----------
    duration : float
        Simulated time, s.
    t_on : float or None
        Controller switch-on time, s (PPF_T8.C: 5000 loops at 2500 Hz); ``None`` or ``inf``:
        never. Must lie below ``duration``.
    saturation : float or None
        ``|u|`` limit, V; ``None`` or ``inf``: none.
    adc_bits, dac_bits : int
        Converter resolution; 0 = ideal. ADC: ``2 * 10 V / 2**bits / adc_gain`` sensor volts per
        code, clipped to its range; DAC: ``code = round((2**bits - 2) / 20 * u + 2**(bits-1) -
        1)`` clipped to ``0 .. 2**bits - 1`` (204.7 u + 2047 at 12 bits).
    adc_gain : float
        The A/D board's gain in front of the converter (the model's ``adc_gain``; the thesis:
        3.005, a step of 1.625 mV at 12 bits).
    noise : float
        Sensor noise added before the ADC, V RMS (Gaussian, white at the loop rate).
    delay : float
        Computational delay between the ADC read and the DAC write, in samples (whole samples
        and/or a fraction).
    oversample : int
        Fine points of the disturbance per loop step (linear between them).
    seed : int
        Seeds every random signal (``numpy.random.default_rng``).
    store_fine : bool
        Also return the response at the fine rate.
    decimate : int
        Keep every ``decimate``-th sample of ``t, y, u, d`` (metrics use every sample).
    nperseg : int or None
        Welch segment length of the random-run FRFs; ``None``: a power of two giving about
        four averages.
    divergence_bound : float
        The run stops, unstable, when the sensor or the unclipped controller output exceeds it, V.
    sine_start : str
        ``steady``: each sine disturbance has run since long before t = 0 (the lab's shaker runs
        before the controller is switched on), so the sensor's response to it is its exact
        steady state from the first sample and the amplitude before switch-on is the open-loop
        steady state; ``rest``: the sine starts at t = 0 on the plant at rest and a lightly
        damped mode is still building up when the controller comes on. Other disturbances
        always start from rest.

    Examples
    --------
    >>> s = RunSettings(duration=3.0, t_on=1.0, saturation=None)
    >>> s.adc_bits, s.oversample, s.t_on
    (12, 8, 1.0)
    """

    duration: float = 8.0
    t_on: float | None = 2.0
    saturation: float | None = 1.2
    adc_bits: int = 12
    dac_bits: int = 12
    adc_gain: float = ADC_GAIN
    noise: float = 0.0
    delay: float = 0.0
    oversample: int = 8
    seed: int = 0
    store_fine: bool = False
    decimate: int = 1
    nperseg: int | None = None
    divergence_bound: float = 1e6
    sine_start: str = "steady"

    @property
    def switch_on(self) -> float | None:
        """``t_on`` with "never" as ``None``."""
        return None if self.t_on is None or math.isinf(self.t_on) else float(self.t_on)

    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the field of the first bad value.

        Examples
        --------
        >>> try:
        ...     RunSettings(duration=1.0, t_on=2.0).validate()
        ... except ParameterError as err:
        ...     print(err.parameter, "-", err.message[:38])
        t_on - 2.0 s is not before the end of the run
        """
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ParameterError("duration", f"must be a positive time in s (got {self.duration})")
        t_on = self.switch_on
        if t_on is not None:
            if not t_on >= 0:
                raise ParameterError("t_on", f"must be a time >= 0 s or never (got {t_on})")
            if t_on >= self.duration:
                raise ParameterError(
                    "t_on",
                    f"{t_on} s is not before the end of the run (duration {self.duration} s); "
                    "give {never} to run with the controller off",
                    never=Hint("t_on", "None", "never"),
                )
        sat = self.saturation
        if sat is not None and not sat > 0:
            raise ParameterError("saturation", f"must be a positive voltage or none (got {sat})")
        for name, bits in (("adc_bits", self.adc_bits), ("dac_bits", self.dac_bits)):
            if not (isinstance(bits, int | np.integer) and (bits == 0 or 2 <= bits <= 24)):
                raise ParameterError(name, f"must be 0 (ideal) or 2..24 bits (got {bits!r})")
        if not (math.isfinite(self.adc_gain) and self.adc_gain > 0):
            raise ParameterError("adc_gain", f"must be a positive gain (got {self.adc_gain})")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ParameterError("noise", f"must be an RMS voltage >= 0 (got {self.noise})")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ParameterError("delay", f"must be >= 0 samples (got {self.delay})")
        for name, value in (("oversample", self.oversample), ("decimate", self.decimate)):
            if not (isinstance(value, int | np.integer) and value >= 1):
                raise ParameterError(name, f"must be a whole number >= 1 (got {value!r})")
        if self.nperseg is not None and not (
            isinstance(self.nperseg, int | np.integer) and self.nperseg >= 16
        ):
            raise ParameterError("nperseg", f"must be a whole number >= 16 (got {self.nperseg!r})")
        if not self.divergence_bound > 0:
            raise ParameterError(
                "divergence_bound", f"must be positive (got {self.divergence_bound})"
            )
        if self.sine_start not in SINE_STARTS:
            raise ParameterError("sine_start", f"must be steady or rest (got {self.sine_start!r})")

    def converters(self) -> Converters:
        """The converters and the saturation in the loop kernel's terms.

        Examples
        --------
        >>> c = RunSettings().converters()
        >>> round(c.adc_step * 1e3, 3), c.adc_hi, round(c.dac_scale, 2), c.saturation
        (1.625, 2047, 204.7, 1.2)
        """
        c = {}
        if self.adc_bits:
            half = 2 ** (self.adc_bits - 1)
            c.update(
                adc_step=adc_step(self.adc_bits, gain=self.adc_gain),
                adc_lo=-half,
                adc_hi=half - 1,
            )
        if self.dac_bits:
            codes = 2**self.dac_bits
            c.update(
                dac_scale=(codes - 2) / (2 * DAC_RANGE_V),
                dac_offset=codes / 2 - 1,
                dac_max=codes - 1,
            )
        if self.saturation is not None:
            c["saturation"] = float(self.saturation)
        return Converters(**c)


@dataclass(frozen=True, eq=False)
class RunResult:
    """A simulated run.

    Attributes
    ----------
    fs : float
        The loop rate, Hz (``t, y, u, d`` are at ``fs / decimate``).
    t, y, u, d : ndarray
        Sample time (s), sensor as the ADC read it, control as the DAC wrote it, and the
        disturbance, V; cut short at divergence.
    t_fine, y_fine : ndarray or None
        The continuous sensor at ``fs * oversample`` (``store_fine``).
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
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    d: np.ndarray
    t_fine: np.ndarray | None
    y_fine: np.ndarray | None
    n_steps: int
    metrics: RunMetrics
    disturbances: tuple
    settings: RunSettings
    feedthrough_compensation: float = 0.0

    @property
    def stable(self) -> bool:
        """The loop neither diverged nor has a pole outside the unit circle."""
        return self.metrics.stable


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

    Returns
    -------
    RunResult
        ``metrics.stable`` is false when the loop diverged; the arrays then stop there.

    Raises
    ------
    ParameterError
        For a bad setting, disturbance, plant or controller.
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

    steady = settings.sine_start == "steady" and any(isinstance(i, Sine) for i in disturbances)
    # sines in steady state come in closed form, the rest of the disturbance from rest
    w = disturbance_signal(
        disturbances,
        fs=fs,
        oversample=M,
        n_samples=K,
        seed=settings.seed,
        include_sines=not steady,
    )
    modal = modal_plant(plant)
    modes = sample_modes(modal, fs, settings.delay)
    y_d = disturbance_response(modal, w, fs, M, K)
    if steady:
        y_d += _steady_sines(modal, disturbances, np.arange(K) / fs)
    if settings.noise > 0:
        stream = random_streams(settings.seed, len(disturbances))[0]
        noise = settings.noise * stream.standard_normal(K)
    else:
        noise = np.zeros(0)
    t_on = settings.switch_on
    k_on = switch_on_step(t_on, fs, K)
    loop = loop_input(
        modal,
        modes,
        controller,
        sign=sign,
        disturbance_response=y_d,
        noise=noise,
        converters=settings.converters(),
        switch_on_step=k_on,
        divergence_bound=settings.divergence_bound,
        feedthrough_compensation=feedthrough_compensation,
    )
    out = loop_kernel(loop)
    n, y, u = out.n_steps, out.y, out.u
    t = np.arange(n) / fs
    d = w[: n * M : M].copy()
    for item in _sines(disturbances) if steady else ():
        d += item.amplitude * np.sin(2 * np.pi * item.freq_hz * t)
    on_steps = max(0, n - k_on)
    radius = loop_spectral_radius(loop) if k_on < K else None
    metrics = run_metrics(
        t,
        y,
        d,
        fs=fs,
        t_on=t_on,
        n_requested=K,
        diverged=bool(out.diverged),
        saturated_fraction=out.n_clipped / on_steps if on_steps else 0.0,
        spectral_radius=radius,
        disturbances=disturbances,
        mode_freq_hz=mode_freq_hz,
        nperseg=settings.nperseg,
        target_hz=tuple(float(f) for f in target_hz),
    )
    t_fine = y_fine = None
    if settings.store_fine:
        y_fine = fine_response(modal, modes, u, w, fs, M)
        t_fine = np.arange(y_fine.size) / (fs * M)
        if steady:
            y_fine += _steady_sines(modal, disturbances, t_fine)
    step = settings.decimate
    return RunResult(
        fs=float(fs),
        t=t[::step],
        y=y[::step],
        u=u[::step],
        d=d[::step],
        t_fine=t_fine,
        y_fine=y_fine,
        n_steps=int(n),
        metrics=metrics,
        disturbances=disturbances,
        settings=settings,
        feedthrough_compensation=float(feedthrough_compensation),
    )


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

    The records, the metrics as attributes (the ``run`` keys of ``show --json``, which
    :func:`ppftool.summary.run_summary` reads back; ``None`` where they do not apply), the
    per-sine table (NaN where not measured), the FRFs, mode peak changes and band reductions of a
    random run, and the notes (newline-separated), their settings spelled as Python passes them
    or, given ``flag_for`` (setting name -> option), as the command line does.
    """
    m, s = result.metrics, result.settings
    record = {
        "t": result.t,
        "y": result.y,
        "u": result.u,
        "d": result.d,
        "n_steps": int(result.n_steps),
        "decimate": int(s.decimate),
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
        "diverged": m.diverged,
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
    if result.y_fine is not None:
        record["t_fine"], record["y_fine"] = result.t_fine, result.y_fine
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
