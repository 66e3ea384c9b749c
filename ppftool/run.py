"""The ``run`` stage: the sampled PPF loop on the truth plant, as the thesis's real-time loop ran.

This module owns the stage's settings (:class:`RunSettings`), the disturbance grammar
(:func:`parse_disturbance`) and signal generation (:func:`disturbance_signal`), the simulation
driver (:func:`simulate`, the loop of appendix B's PPF_T8.C: ADC, ``u = sign (Cd x + Dd y)``,
switch-on, saturation, DAC, ``x = Ad x + Bd y``, zero-order hold after the computational delay,
the continuous plant integrated exactly between samples; the numerics are in :mod:`ppftool.loop`)
and the metrics of chapter 6: the reduction of a sine's response after switch-on (Figures 6.2,
6.4-6.6), RMS levels and the open- versus closed-loop FRF of a random run (Figure 6.7). It reads no
file: a ``file:`` disturbance's samples are loaded by the caller (:meth:`FileSignal.with_samples`).
"""

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft
from scipy.signal import chirp, csd, welch

from ppftool.errors import DataError, ParameterError
from ppftool.loop import (
    Converters,
    disturbance_response,
    fine_response,
    kernel_arguments,
    loop_kernel,
    loop_spectral_radius,
    modal_plant,
    sample_modes,
)
from ppftool.statespace import as_matrices, check_state_space

# PPF_T8.C: AD_SCALE = 4096 / (20 / ADCGAIN), ADCGAIN 3.005 (board amplifier), +-10 V converter
ADC_RANGE_V = 10.0
ADC_GAIN = 3.005
# PPF_T8.C: UTOINT16(x) = x * 204.7 + 2047, i.e. 4094 codes over +-10 V
DAC_RANGE_V = 10.0

DISTURBANCE_GRAMMAR = (
    "sine:FREQ_HZ:AMP_V | random:RMS_V[:FMAX_HZ] | chirp:F0_HZ:F1_HZ:AMP_V | file:PATH "
    "(one-column CSV or .npy at fs x oversample)"
)


# --------------------------------------------------------------------------------------------
# settings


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
        Converter resolution; 0 = ideal. ADC: ``2 * 10 V / 2**bits / 3.005`` sensor volts per code,
        clipped to its range; DAC: ``code = round((2**bits - 2) / 20 * u + 2**(bits-1) - 1)``
        clipped to ``0 .. 2**bits - 1`` (204.7 u + 2047 at 12 bits).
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
    """

    duration: float = 8.0
    t_on: float | None = 2.0
    saturation: float | None = 1.2
    adc_bits: int = 12
    dac_bits: int = 12
    noise: float = 0.0
    delay: float = 0.0
    oversample: int = 8
    seed: int = 0
    store_fine: bool = False
    decimate: int = 1
    nperseg: int | None = None
    divergence_bound: float = 1e6

    @property
    def switch_on(self) -> float | None:
        """``t_on`` with "never" as ``None``."""
        return None if self.t_on is None or math.isinf(self.t_on) else float(self.t_on)

    def validate(self) -> None:
        """Raise ``ParameterError`` naming the option of the first bad value."""
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ParameterError(
                "--duration", f"must be a positive time in s (got {self.duration})"
            )
        t_on = self.switch_on
        if t_on is not None:
            if not t_on >= 0:
                raise ParameterError("--t-on", f"must be a time >= 0 s or 'never' (got {t_on})")
            if t_on >= self.duration:
                raise ParameterError(
                    "--t-on",
                    f"{t_on} s is not before the end of the run (--duration {self.duration} s); "
                    "say --t-on never to run with the controller off",
                )
        sat = self.saturation
        if sat is not None and not sat > 0:
            raise ParameterError("--saturation", f"must be a positive voltage or none (got {sat})")
        for option, bits in (("--adc-bits", self.adc_bits), ("--dac-bits", self.dac_bits)):
            if not (isinstance(bits, int | np.integer) and (bits == 0 or 2 <= bits <= 24)):
                raise ParameterError(option, f"must be 0 (ideal) or 2..24 bits (got {bits!r})")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ParameterError("--noise", f"must be an RMS voltage >= 0 (got {self.noise})")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ParameterError("--delay", f"must be >= 0 samples (got {self.delay})")
        for option, value in (("--oversample", self.oversample), ("--decimate", self.decimate)):
            if not (isinstance(value, int | np.integer) and value >= 1):
                raise ParameterError(option, f"must be a whole number >= 1 (got {value!r})")
        if self.nperseg is not None and not (
            isinstance(self.nperseg, int | np.integer) and self.nperseg >= 16
        ):
            raise ParameterError(
                "--nperseg", f"must be a whole number >= 16 (got {self.nperseg!r})"
            )
        if not self.divergence_bound > 0:
            raise ParameterError(
                "--divergence-bound", f"must be positive (got {self.divergence_bound})"
            )

    def converters(self) -> Converters:
        """The converters and the saturation in the loop kernel's terms."""
        c = {}
        if self.adc_bits:
            half = 2 ** (self.adc_bits - 1)
            c.update(
                adc_step=2 * ADC_RANGE_V / 2**self.adc_bits / ADC_GAIN,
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


# --------------------------------------------------------------------------------------------
# disturbances


@dataclass(frozen=True)
class Sine:
    """``amplitude sin(2 pi freq_hz t)``, V."""

    freq_hz: float
    amplitude: float

    @property
    def spec(self) -> str:
        return f"sine:{self.freq_hz:g}:{self.amplitude:g}"


@dataclass(frozen=True)
class RandomSignal:
    """Gaussian noise of ``rms`` volts, flat from 0 to ``fmax_hz`` (``None``: fs / 2)."""

    rms: float
    fmax_hz: float | None = None

    @property
    def spec(self) -> str:
        tail = "" if self.fmax_hz is None else f":{self.fmax_hz:g}"
        return f"random:{self.rms:g}{tail}"


@dataclass(frozen=True)
class Chirp:
    """A linear sweep from ``f0_hz`` to ``f1_hz`` over the run, ``amplitude`` volts."""

    f0_hz: float
    f1_hz: float
    amplitude: float

    @property
    def spec(self) -> str:
        return f"chirp:{self.f0_hz:g}:{self.f1_hz:g}:{self.amplitude:g}"


@dataclass(frozen=True, eq=False)
class FileSignal:
    """A signal read from ``path`` by the caller: volts at ``fs * oversample`` from t = 0.

    Shorter than the run: zero afterwards; longer: cut.
    """

    path: str
    samples: np.ndarray | None = None

    @property
    def spec(self) -> str:
        return f"file:{self.path}"

    def with_samples(self, samples) -> "FileSignal":
        """The same spec with its samples (a 1-D array of finite volts)."""
        a = np.asarray(samples, dtype=float)
        if a.ndim == 2 and 1 in a.shape:
            a = a.ravel()
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
            raise DataError(f"{self.spec}: expected one column of finite values, got {a.shape}")
        return replace(self, samples=a)


Disturbance = Sine | RandomSignal | Chirp | FileSignal


def _bad_spec(spec: str, why: str) -> ParameterError:
    return ParameterError("--disturbance", f"{why} in {spec!r}; expected {DISTURBANCE_GRAMMAR}")


def _numbers(spec: str, fields: list[str], names: tuple[str, ...], required: int) -> list:
    if not required <= len(fields) <= len(names):
        raise _bad_spec(spec, f"{len(fields)} values where {'/'.join(names)} go")
    values = []
    for name, text in zip(names, fields):
        try:
            value = float(text)
        except ValueError:
            raise _bad_spec(spec, f"{name} {text!r} is not a number") from None
        if not math.isfinite(value):
            raise _bad_spec(spec, f"{name} must be finite")
        values.append(value)
    return values


def parse_disturbance(spec: str) -> Disturbance:
    """One ``--disturbance`` value as a disturbance.

    Parameters
    ----------
    spec : str
        ``sine:FREQ_HZ:AMP_V``, ``random:RMS_V[:FMAX_HZ]``, ``chirp:F0_HZ:F1_HZ:AMP_V`` or
        ``file:PATH``.

    Raises
    ------
    ParameterError
        For ``--disturbance``, showing the grammar.

    Examples
    --------
    >>> parse_disturbance("sine:33:0.3")
    Sine(freq_hz=33.0, amplitude=0.3)
    >>> parse_disturbance("random:0.1").spec
    'random:0.1'
    """
    kind, _, rest = str(spec).strip().partition(":")
    kind = kind.lower()
    if kind == "file":
        if not rest:
            raise _bad_spec(spec, "no PATH")
        return FileSignal(rest)
    fields = rest.split(":") if rest else []
    if kind == "sine":
        freq, amp = _numbers(spec, fields, ("FREQ_HZ", "AMP_V"), 2)
        if not (freq > 0 and amp > 0):
            raise _bad_spec(spec, "FREQ_HZ and AMP_V must be positive")
        return Sine(freq, amp)
    if kind == "random":
        values = _numbers(spec, fields, ("RMS_V", "FMAX_HZ"), 1)
        if not all(v > 0 for v in values):
            raise _bad_spec(spec, "RMS_V and FMAX_HZ must be positive")
        return RandomSignal(values[0], values[1] if len(values) > 1 else None)
    if kind == "chirp":
        f0, f1, amp = _numbers(spec, fields, ("F0_HZ", "F1_HZ", "AMP_V"), 3)
        if not (f0 >= 0 and f1 >= 0 and amp > 0):
            raise _bad_spec(spec, "F0_HZ and F1_HZ must be >= 0 and AMP_V positive")
        return Chirp(f0, f1, amp)
    raise _bad_spec(spec, f"unknown disturbance kind {kind!r}")


def _streams(seed: int, count: int) -> list[np.random.Generator]:
    """Independent generators: [0] for the sensor noise, [1 + i] for disturbance i."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(count + 1)]


def _band_limited_noise(rng, n: int, fine_fs: float, fmax: float, rms: float) -> np.ndarray:
    # Synthesised in the frequency domain: independent Gaussian bins, flat up to fmax and zero
    # above (an exact band limit), on an FFT-friendly length, then cut and scaled to the RMS.
    length = scipy.fft.next_fast_len(n, real=True)
    kmax = int(np.floor(fmax * length / fine_fs))
    if kmax < 1:
        raise ParameterError("--disturbance", f"FMAX_HZ {fmax:g} is below the run's resolution")
    spectrum = np.zeros(length // 2 + 1, dtype=complex)
    spectrum[1 : kmax + 1] = rng.standard_normal(kmax) + 1j * rng.standard_normal(kmax)
    x = scipy.fft.irfft(spectrum, n=length)[:n]
    return x * (rms / np.sqrt(np.mean(x**2)))


def _check_below_nyquist(spec: str, freq: float, fine_fs: float) -> None:
    if freq >= fine_fs / 2:
        raise ParameterError(
            "--disturbance",
            f"{spec}: {freq:g} Hz is not below the fine rate's Nyquist frequency "
            f"{fine_fs / 2:g} Hz (raise --oversample)",
        )


def disturbance_signal(
    disturbances, *, fs: float, oversample: int, n_samples: int, seed: int = 0
) -> np.ndarray:
    """The summed disturbance at ``fs * oversample``, ``n_samples * oversample + 1`` points.

    Parameters
    ----------
    disturbances : sequence of Disturbance
    fs : float
        Loop rate, Hz.
    oversample : int
        Fine points per loop step.
    n_samples : int
        Loop steps; the signal covers them and the end point of the last.
    seed : int
        Random disturbances draw from their own streams of ``SeedSequence(seed)``.

    Returns
    -------
    ndarray
        Volts at ``t = j / (fs * oversample)``.
    """
    fine_fs = fs * oversample
    n = n_samples * oversample + 1
    w = np.zeros(n)
    rngs = _streams(seed, len(disturbances))[1:]
    for item, rng in zip(disturbances, rngs):
        if isinstance(item, Sine):
            _check_below_nyquist(item.spec, item.freq_hz, fine_fs)
            cycles = item.freq_hz / fine_fs
            _add_by_chunks(w, lambda j, c=cycles, a=item.amplitude: a * np.sin(2 * np.pi * c * j))
        elif isinstance(item, RandomSignal):
            fmax = fs / 2 if item.fmax_hz is None else item.fmax_hz
            _check_below_nyquist(item.spec, fmax, fine_fs)
            w += _band_limited_noise(rng, n, fine_fs, fmax, item.rms)
        elif isinstance(item, Chirp):
            _check_below_nyquist(item.spec, max(item.f0_hz, item.f1_hz), fine_fs)
            end = (n - 1) / fine_fs
            _add_by_chunks(
                w,
                lambda j, c=item, e=end: (
                    c.amplitude * chirp(j / fine_fs, c.f0_hz, e, c.f1_hz, method="linear", phi=-90)
                ),
            )
        elif isinstance(item, FileSignal):
            if item.samples is None:
                raise DataError(f"{item.spec}: the file's samples were not loaded")
            m = min(n, item.samples.size)
            w[:m] += item.samples[:m]
        else:
            raise TypeError(f"not a disturbance: {item!r}")
    return w


def _add_by_chunks(w: np.ndarray, signal, chunk: int = 1 << 16) -> None:
    # a closed-form signal of the fine index, added a block at a time: full-length temporaries
    # cost more in fresh memory pages than in arithmetic
    for start in range(0, w.size, chunk):
        stop = min(w.size, start + chunk)
        w[start:stop] += signal(np.arange(start, stop, dtype=float))


# --------------------------------------------------------------------------------------------
# metrics


@dataclass(frozen=True)
class SineMetrics:
    """The response to one sine disturbance at its frequency, before and after switch-on."""

    freq_hz: float
    amplitude_before: float | None
    amplitude_after: float | None
    reduction_db: float | None


@dataclass(frozen=True)
class ModePeakChange:
    """Closed- over open-loop FRF peak of one mode, dB (negative: reduced)."""

    freq_hz: float
    change_db: float


@dataclass(frozen=True, eq=False)
class RunMetrics:
    """What the run measured; ``None`` where it does not apply.

    ``stable`` is false when the run diverged (``diverged``: the sensor or the unclipped control
    passed ``divergence_bound``, the run stopped there) or when the loop it ran, linearised, has
    a pole outside the unit circle (``spectral_radius >= 1``; clipping then holds it in a limit
    cycle instead of letting it diverge). ``saturated_fraction`` is the share of the samples
    after switch-on whose control was clipped. ``amplitude_before``, ``amplitude_after`` and
    ``reduction_db`` are those of the first sine disturbance (``sines`` holds every one);
    ``rms_*`` and the FRFs need a random disturbance.
    """

    stable: bool
    saturated_fraction: float
    diverged: bool = False
    spectral_radius: float | None = None
    sines: tuple[SineMetrics, ...] = ()
    amplitude_before: float | None = None
    amplitude_after: float | None = None
    reduction_db: float | None = None
    rms_before: float | None = None
    rms_after: float | None = None
    frf_freq_hz: np.ndarray | None = None
    frf_open: np.ndarray | None = None
    frf_closed: np.ndarray | None = None
    mode_peak_change_db: tuple[ModePeakChange, ...] | None = None


def sine_phasor(t, y, freq_hz: float) -> complex:
    """Phasor ``P`` of ``y ~ Im(P e^{j w t}) + c`` by least squares (a lock-in) over ``t``.

    ``|P|`` is the amplitude and ``angle(P)`` the phase relative to ``sin(w t)``; over whole
    periods this is the lock-in average, and exact for a pure sine over any span.

    Examples
    --------
    >>> t = np.arange(1000) / 1000
    >>> p = sine_phasor(t, 2 * np.sin(2 * np.pi * 5 * t + 0.3) + 1, 5.0)
    >>> round(abs(p), 12), round(float(np.angle(p)), 12)
    (2.0, 0.3)
    """
    t = np.asarray(t, dtype=float)
    arg = 2 * np.pi * freq_hz * t
    basis = np.column_stack([np.sin(arg), np.cos(arg), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(y, dtype=float), rcond=None)
    return complex(a, b)


def _latter(fs: float, start: float, stop: float, part: float) -> slice:
    """The samples of the last ``part`` of ``[start, stop)``."""
    first = stop - part * (stop - start)
    return slice(int(np.ceil(first * fs - 1e-9)), int(np.ceil(stop * fs - 1e-9)))


def _whole_periods(window: slice, fs: float, freq_hz: float) -> slice | None:
    """The last whole periods of ``freq_hz`` in ``window`` (``None`` if not one fits)."""
    periods = int(np.floor((window.stop - window.start) / fs * freq_hz + 1e-9))
    if periods < 1:
        return None
    return slice(window.stop - int(round(periods * fs / freq_hz)), window.stop)


def _amplitude(t, y, fs, window, freq_hz):
    if window is None:
        return None
    span = _whole_periods(window, fs, freq_hz)
    return None if span is None else abs(sine_phasor(t[span], y[span], freq_hz))


def _db(before, after):
    if before is None or after is None or before <= 0 or after <= 0:
        return None
    return float(20 * np.log10(before / after))


def _frf(d, y, fs, nperseg):
    f, pdd = welch(d, fs=fs, nperseg=nperseg)
    _, pdy = csd(d, y, fs=fs, nperseg=nperseg)
    return f, pdy / pdd


def _default_nperseg(length: int) -> int:
    # about four 50 %-overlapped Hann segments, a power of two: without measurement noise the
    # estimate of a lightly damped peak is limited by resolution far more than by averaging
    return max(64, 1 << max(0, int(np.floor(np.log2(max(length, 1) / 2.5)))))


def _mode_bands(freqs: np.ndarray):
    """Band edges around each mode: geometric midpoints, +-20 % at the ends."""
    f = np.sort(freqs)
    mids = np.sqrt(f[1:] * f[:-1])
    lo = np.concatenate([[f[0] / 1.2], mids])
    hi = np.concatenate([mids, [f[-1] * 1.2]])
    return f, lo, hi


def run_metrics(
    t,
    y,
    d,
    *,
    fs: float,
    t_on: float | None,
    n_requested: int,
    diverged: bool,
    saturated_fraction: float,
    spectral_radius: float | None = None,
    disturbances=(),
    mode_freq_hz=(),
    nperseg: int | None = None,
) -> RunMetrics:
    """Chapter 6's measures of one run, from the full-rate samples.

    The span before switch-on is the whole run when the controller never comes on. Sines: the
    amplitude at the sine's frequency by lock-in over whole periods, before switch-on in the last
    quarter of its span (a lightly damped mode is still building up: the nearer the switch-on the
    nearer its steady state) and after it in the latter half of the span after it; ``reduction_db
    = 20 log10(before / after)``. Random: the RMS and the H1 estimate ``S_dy / S_dd`` (Welch,
    Hann) of the disturbance -> sensor FRF in the latter half of each span, with, for each given
    mode in the random disturbances' band, the change of its FRF peak (the peak of ``|H|``
    between the geometric midpoints to the neighbouring modes, +-20 % at the ends). Nothing
    after switch-on is measured for a run that diverged.

    Parameters
    ----------
    t, y, d : ndarray
        Sample times (s), sensor and disturbance (V) at ``fs``, as simulated (possibly cut short).
    fs : float
    t_on : float or None
        Switch-on time, s (``None``: never).
    n_requested : int
        Loop steps the run was asked for (its windows are laid on the requested span).
    diverged, saturated_fraction, spectral_radius : bool, float, float or None
        Passed through (``stable`` follows from ``diverged`` and ``spectral_radius``).
    disturbances : sequence of Disturbance
    mode_freq_hz : sequence of float
        Open-loop mode frequencies whose FRF peak change is reported.
    nperseg : int, optional
        Welch segment length (default: a power of two, about four averages in the shorter
        window).
    """
    t, y, d = (np.asarray(a, dtype=float) for a in (t, y, d))
    n, end = t.size, n_requested / fs
    pre = (0.0, end if t_on is None else t_on)
    post = None if t_on is None else (t_on, end)

    def usable(window):
        return window if window.stop <= n and window.stop - window.start >= 2 else None

    settled_before = usable(_latter(fs, *pre, 0.5))
    sine_before = usable(_latter(fs, *pre, 0.25))
    settled_after = None if post is None or diverged else usable(_latter(fs, *post, 0.5))
    sines = []
    for item in disturbances:
        if isinstance(item, Sine):
            a0 = _amplitude(t, y, fs, sine_before, item.freq_hz)
            a1 = _amplitude(t, y, fs, settled_after, item.freq_hz)
            sines.append(SineMetrics(item.freq_hz, a0, a1, _db(a0, a1)))
    first = sines[0] if sines else SineMetrics(0.0, None, None, None)
    extra = {}
    randoms = [item for item in disturbances if isinstance(item, RandomSignal)]
    windows = (settled_before, settled_after)
    if randoms:
        rms = [None if w is None else float(np.sqrt(np.mean(y[w] ** 2))) for w in windows]
        extra.update(rms_before=rms[0], rms_after=rms[1])
        lengths = [w.stop - w.start for w in windows if w is not None]
        if lengths:
            seg = min(nperseg or _default_nperseg(min(lengths)), min(lengths))
            frfs = [None if w is None else _frf(d[w], y[w], fs, seg) for w in windows]
            f = next(r[0] for r in frfs if r is not None)
            extra.update(
                frf_freq_hz=f,
                frf_open=None if frfs[0] is None else frfs[0][1],
                frf_closed=None if frfs[1] is None else frfs[1][1],
            )
            fmax = max(fs / 2 if r.fmax_hz is None else r.fmax_hz for r in randoms)
            extra["mode_peak_change_db"] = _peak_changes(f, frfs, mode_freq_hz, fmax, fs)
    unstable = diverged or (spectral_radius is not None and not spectral_radius < 1)
    return RunMetrics(
        stable=not unstable,
        saturated_fraction=saturated_fraction,
        diverged=diverged,
        spectral_radius=spectral_radius,
        sines=tuple(sines),
        amplitude_before=first.amplitude_before,
        amplitude_after=first.amplitude_after,
        reduction_db=first.reduction_db,
        **extra,
    )


def _peak_changes(f, frfs, mode_freq_hz, fmax, fs):
    if frfs[0] is None or frfs[1] is None or len(mode_freq_hz) == 0:
        return None
    modes, lo, hi = _mode_bands(np.asarray(mode_freq_hz, dtype=float))
    top = min(fmax, fs / 2)
    df = f[1] - f[0]
    out = []
    for fm, a, b in zip(modes, lo, hi):
        if not 2 * df < fm < top:
            continue
        band = (f >= a) & (f <= min(b, top))
        if np.count_nonzero(band) < 2:
            continue
        peak_open = np.max(np.abs(frfs[0][1][band]))
        peak_closed = np.max(np.abs(frfs[1][1][band]))
        out.append(ModePeakChange(float(fm), float(20 * np.log10(peak_closed / peak_open))))
    return tuple(out)


# --------------------------------------------------------------------------------------------
# the simulation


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

    @property
    def stable(self) -> bool:
        return self.metrics.stable


def _abcd(system, name: str):
    if all(hasattr(system, k) for k in "ABCD"):
        system = (system.A, system.B, system.C, system.D)
    try:
        A, B, C, D = system
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be (A, B, C, D) or have A, B, C, D attributes") from None
    return as_matrices(A, B, C, D)


def _check_controller(Ad, Bd, Cd, Dd):
    check_state_space(Ad, Bd, Cd, Dd, 1, 1, "the controller")


def switch_on_step(t_on: float | None, fs: float, n_samples: int) -> int:
    """First loop step whose control is applied: ``k >= t_on fs`` (PPF_T8.C: ``k < 5000``: 0)."""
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
) -> RunResult:
    """Run the sampled PPF loop on a continuous plant (the ``run`` stage).

    Parameters
    ----------
    plant : (A, B, C, D) or an object with those attributes
        The continuous truth plant: inputs ``[control_volts, disturbance_volts]``, output
        ``[sensor_volts]``; any diagonalizable ``A``.
    controller : (Ad, Bd, Cd, Dd) or an object with those attributes
        The discrete controller at ``fs``, sensor in, control out.
    fs : float
        Loop rate, Hz.
    sign : float
        +1 or -1: the loop applies ``u = sign (Cd x + Dd y)`` (PPF_T8.C's ``u = -u``).
    disturbances : sequence of Disturbance
        Summed into the disturbance input (:func:`parse_disturbance`).
    settings : RunSettings, optional
    mode_freq_hz : sequence of float
        Open-loop mode frequencies for a random run's FRF peak changes.

    Returns
    -------
    RunResult
        ``metrics.stable`` is false when the loop diverged; the arrays then stop there.

    Raises
    ------
    ParameterError
        For a bad setting or disturbance.
    DataError
        For matrices of the wrong shape or a plant modal form cannot represent.
    """
    settings = settings or RunSettings()
    settings.validate()
    if not (math.isfinite(fs) and fs > 0):
        raise ParameterError("--fs", f"must be a positive sampling frequency in Hz (got {fs})")
    if sign not in (1, -1):
        raise ParameterError("sign", f"must be +1 or -1 (got {sign})")
    disturbances = tuple(disturbances)
    A, B, C, D = _abcd(plant, "plant")
    Ad, Bd, Cd, Dd = _abcd(controller, "controller")
    _check_controller(Ad, Bd, Cd, Dd)
    K = int(round(settings.duration * fs))
    M = settings.oversample
    if K < 2:
        raise ParameterError("--duration", f"{settings.duration} s is under two samples at {fs} Hz")

    w = disturbance_signal(disturbances, fs=fs, oversample=M, n_samples=K, seed=settings.seed)
    modal = modal_plant(A, B, C, D)
    modes = sample_modes(modal, fs, settings.delay)
    yd = disturbance_response(modal, w, fs, M, K)
    if settings.noise > 0:
        noise = settings.noise * _streams(settings.seed, len(disturbances))[0].standard_normal(K)
    else:
        noise = np.zeros(0)
    t_on = settings.switch_on
    k_on = switch_on_step(t_on, fs, K)
    args = kernel_arguments(
        modal,
        modes,
        Ad,
        Bd,
        Cd,
        Dd,
        sign,
        yd,
        noise,
        settings.converters(),
        k_on,
        settings.divergence_bound,
    )
    n, n_sat, diverged = loop_kernel(*args)
    y, u = args[-3][:n], args[-2][:n]
    d = w[: n * M : M].copy()
    t = np.arange(n) / fs
    on_steps = max(0, n - k_on)
    radius = None
    if k_on < K:
        radius = loop_spectral_radius(modal, modes, Ad, Bd, Cd, Dd, sign)
    metrics = run_metrics(
        t,
        y,
        d,
        fs=fs,
        t_on=t_on,
        n_requested=K,
        diverged=bool(diverged),
        saturated_fraction=n_sat / on_steps if on_steps else 0.0,
        spectral_radius=radius,
        disturbances=disturbances,
        mode_freq_hz=mode_freq_hz,
        nperseg=settings.nperseg,
    )
    t_fine = y_fine = None
    if settings.store_fine:
        y_fine = fine_response(modal, modes, u, w, fs, M)
        t_fine = np.arange(y_fine.size) / (fs * M)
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
    )


def run_summary(result: RunResult) -> dict:
    """The ``"run"`` object of ``ppftool show --json`` (keys that do not apply are ``None``)."""
    m, s = result.metrics, result.settings
    changes = m.mode_peak_change_db
    return {
        "fs": result.fs,
        "duration": s.duration,
        "t_on": s.switch_on,
        "disturbance": [item.spec for item in result.disturbances],
        "reduction_db": m.reduction_db,
        "amplitude_before": m.amplitude_before,
        "amplitude_after": m.amplitude_after,
        "rms_before": m.rms_before,
        "rms_after": m.rms_after,
        "mode_peak_change_db": None
        if changes is None
        else [{"freq_hz": c.freq_hz, "change_db": c.change_db} for c in changes],
        "stable": m.stable,
        "saturated_fraction": m.saturated_fraction,
        "diverged": m.diverged,
        "spectral_radius": m.spectral_radius,
    }


def run_record(result: RunResult) -> dict:
    """The ``/run`` group's content (see docs/FORMAT.md): the records, the metrics as attributes
    (``show --json``'s ``run`` keys; ``None`` where they do not apply) and the FRFs of a random
    run."""
    m = result.metrics
    summary = run_summary(result)
    changes = summary.pop("mode_peak_change_db")
    record = {
        "t": result.t,
        "y": result.y,
        "u": result.u,
        "d": result.d,
        "n_steps": int(result.n_steps),
        "decimate": int(result.settings.decimate),
        **summary,
        "sines": {
            "freq_hz": np.array([s.freq_hz for s in m.sines], dtype=float),
            "amplitude_before": np.array(
                [np.nan if s.amplitude_before is None else s.amplitude_before for s in m.sines]
            ),
            "amplitude_after": np.array(
                [np.nan if s.amplitude_after is None else s.amplitude_after for s in m.sines]
            ),
            "reduction_db": np.array(
                [np.nan if s.reduction_db is None else s.reduction_db for s in m.sines]
            ),
        },
    }
    if result.y_fine is not None:
        record["t_fine"], record["y_fine"] = result.t_fine, result.y_fine
    if m.frf_freq_hz is not None:
        record["frf"] = {"freq_hz": m.frf_freq_hz, "open": m.frf_open, "closed": m.frf_closed}
    if changes is not None:
        record["mode_peak_change"] = {
            "freq_hz": np.array([c["freq_hz"] for c in changes], dtype=float),
            "change_db": np.array([c["change_db"] for c in changes], dtype=float),
        }
    return record
