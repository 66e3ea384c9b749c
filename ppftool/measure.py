"""The ``measure`` stage: the drive-point FRF and coherence as a two-channel analyzer measures them.

Chapter 5's FRF test done on the simulator: an excitation voltage into the control input (loop
open, no disturbance), the sensor voltage recorded, H1 (or H2) and the coherence estimated by
Welch averaging. Every step is exact; nothing is time-stepped by an approximate integrator.

* **Excitation.** A staircase held at the internal rate ``oversample * fs`` (a fast DAC).
  ``random``: white Gaussian steps through a continuous 8th-order Butterworth low-pass at ``fmax``,
  so the voltage at the input is Gaussian and band-limited; ``multisine``: periodic random, a new
  random-phase multisine of period ``nperseg`` samples for every average, flat on the lines up to
  ``fmax``; ``chirp``: a periodic linear sweep from 0 to ``fmax`` once per ``nperseg`` samples.
* **Analyzer.** Both channels (the input voltage and the sensor voltage) pass through the same
  continuous anti-aliasing filter, elliptic of order 9 with its passband to 0.4 fs and 100 dB of
  attenuation from 0.6 fs on, so nothing folds into the band, and are sampled at ``fs``. The ratio
  of the two channels is therefore the continuous plant's FRF, not its zero-order-hold equivalent.
* **Integration.** The chain staircase -> [band limit] -> anti-alias -> plant is a product of SISO
  rational factors with simple poles (the plant's from
  :func:`ppftool.numerics.modal.modal_fractions`), so each channel is a sum of first-order modal
  terms integrated exactly under the held input (:mod:`ppftool.measure_chain`). Work and memory
  are linear in the record; no N x N matrix per sample.
* **Start.** Random records start in the stationary state, drawn from the exact state covariance;
  periodic ones start in the periodic steady state. No transient needs discarding.
* **Sensor.** White noise (``noise`` V RMS at ``fs``) and the ADC act on the response channel: a
  mid-tread quantizer of ``adc_bits`` bits over +-``adc_range_v`` at the board input, after the
  board gain ``adc_gain`` (the thesis: 12 bits, +-10 V, 3.005, i.e. a step of 1.625 mV and a range
  of +-3.328 sensor volts). Clipped samples are counted; more than ``MAX_CLIPPED_FRACTION`` of
  them raise :class:`ParameterError` on ``excitation_rms`` (an analyzer's overload: the FRF
  would be biased), fewer are reported in :attr:`MeasureResult.clipped_fraction`.

Estimates use :func:`scipy.signal.welch` and :func:`scipy.signal.csd` with ``detrend=False`` (an
analyzer does not detrend segments) and scipy's defaults otherwise; ``csd(x, y)`` averages
``conj(X) Y``, so ``H1 = Pxy / Pxx`` is Y/X, ``H2 = Pyy / conj(Pxy)``, and the coherence is
``|Pxy|^2 / Pxx / Pyy``, the very expression of :func:`scipy.signal.coherence`. Random records use
the ``window`` and ``overlap`` settings; periodic ones a rectangular window over whole periods with
no overlap (leakage-free). The lines returned are those from the first above DC up to ``fmax``.

Resolution: the Hann window lowers a resonance peak by about ``(df / sigma)^2 / 3`` of its modal
part, where ``sigma = zeta f`` is half the half-power bandwidth; the leakage also lowers the
coherence there, which flags the bias. The narrowest band of the thesis beam is not that of its
lightest in-band mode (zeta 0.003 at 299 Hz: 1.8 Hz) but mode 1's (zeta 0.01 at 8.3 Hz: 0.17 Hz)
and then mode 2's (zeta 0.0078 at 33 Hz: 0.52 Hz). The default ``nperseg`` (131072 at 2500 Hz,
0.019 Hz) puts 94, 27 and 9 lines in those bands. The thesis's own grid (``nperseg=5120``,
0.4883 Hz) stays available: it puts one line in mode 2's band, where the peak comes out about 3 dB
low with a coherence near 0.7.
"""

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError, Hint, ParameterError, require_instance
from ppftool.limits import require_memory, require_seed, require_volts
from ppftool.measure_chain import ANTI_ALIAS_PASSBAND, EXCITATIONS, analyzer_chain, analyzer_records
from ppftool.numerics.converters import ADC_GAIN, ADC_RANGE_V, adc_step
from ppftool.numerics.modal import modal_fractions
from ppftool.numerics.system import as_system
from ppftool.units import is_finite_number, shown

ESTIMATORS = ("H1", "H2")
#: Highest fmax as a fraction of fs: above it the anti-aliasing filter could not protect the band.
MAX_FMAX_FRACTION = ANTI_ALIAS_PASSBAND
#: More clipped response samples than this fraction is an overload (an error).
MAX_CLIPPED_FRACTION = 1e-4


@dataclass(frozen=True)
class MeasureSettings:
    """Every parameter of :func:`measure_frf`; the defaults reproduce the thesis's FRF test.

    Attributes
    ----------
    fs : float
        Analyzer sampling rate, Hz.
    duration : float
        Record length, s. The default 800 s (2 M samples) gives 29 averages of 131072 samples with
        50 % overlap: coherence above 0.99 on every resonance of the thesis beam, and H1 within
        0.5 dB and 3 degrees of the model wherever the coherence exceeds 0.98 (with margin: about
        0.2 dB and 1.5 degrees). Periodic excitations use the whole periods that fit.
    excitation : {'random', 'multisine', 'chirp'}
        Gaussian random (as in the thesis), periodic random multisine, or periodic chirp.
    excitation_rms : float
        RMS of the excitation voltage at the control input, V (DAC side for the ppftool model).
        1 V drives the default thesis beam to about 0.12 V RMS at the sensor, 0.6 V peak:
        well inside the ADC's +-3.3 V.
    fmax : float or None
        Top of the excited and reported band, Hz; ``None`` is 0.4 fs (the analyzer's 2.5x rule),
        also the highest allowed.
    nperseg : int
        Welch segment length (and the period of periodic excitations), samples. The default 131072
        is a 0.019 Hz line spacing at 2500 Hz (see the module's note on resolution).
    overlap : float
        Segment overlap for random excitation, a fraction in [0, 1).
    window : str
        Welch window for random excitation (any :func:`scipy.signal.get_window` name).
    estimator : {'H1', 'H2'}
        ``H1 = Gxy / Gxx`` (unbiased by output noise) or ``H2 = Gyy / Gyx``.
    noise : float
        Sensor noise on the response channel, V RMS, white at fs. The default 1 mV is 50 dB
        below the default response and dithers the 1.6 mV ADC step.
    adc_bits : int
        ADC resolution on the response channel; 0 is an ideal (unquantized, unclipped) channel.
    adc_range_v : float
        ADC input range +-V at the converter (the thesis board: +-10 V).
    adc_gain : float
        Board gain in front of the converter (the thesis: 3.005); the range in sensor volts is
        ``adc_range_v / adc_gain`` and the step ``2 adc_range_v / 2**adc_bits / adc_gain``.
    oversample : int
        Internal rate of the held excitation, as a multiple of fs.
    seed : int
        Seed of :func:`numpy.random.default_rng`: the same settings give the same numbers, bit
        for bit.
    save_time : bool
        Keep the sampled records ``x`` (excitation) and ``y`` (response) in the result.

    Examples
    --------
    >>> s = MeasureSettings(duration=100.0, nperseg=16384)
    >>> s.fs, round(s.fs / s.nperseg, 4)  # the analyzer's line spacing, Hz
    (2500.0, 0.1526)
    """

    fs: float = 2500.0
    duration: float = 800.0
    excitation: str = "random"
    excitation_rms: float = 1.0
    fmax: float | None = None
    nperseg: int = 131072
    overlap: float = 0.5
    window: str = "hann"
    estimator: str = "H1"
    noise: float = 1e-3
    adc_bits: int = 12
    adc_range_v: float = ADC_RANGE_V
    adc_gain: float = ADC_GAIN
    oversample: int = 4
    seed: int = 1993
    save_time: bool = False

    @property
    def fmax_hz(self) -> float:
        """The band's top, Hz (``fmax`` or 0.4 fs)."""
        return MAX_FMAX_FRACTION * self.fs if self.fmax is None else float(self.fmax)

    @property
    def periodic(self) -> bool:
        """True for the periodic excitations (multisine, chirp)."""
        return self.excitation != "random"

    @property
    def n_samples(self) -> int:
        """Record length in samples at fs (whole periods for periodic excitations)."""
        n = int(round(self.duration * self.fs))
        return n - n % self.nperseg if self.periodic else n

    @property
    def n_lines(self) -> int:
        """Number of reported (and, for periodic excitations, excited) lines: df, 2 df, ... fmax."""
        return int(math.floor(self.fmax_hz * self.nperseg / self.fs + 1e-9))

    @property
    def noverlap(self) -> int:
        """Welch segment overlap, samples (0 for periodic excitations)."""
        return 0 if self.periodic else int(round(self.overlap * self.nperseg))

    @property
    def welch_window(self) -> str:
        """The Welch window used: ``window``, or ``'boxcar'`` for periodic excitations."""
        return "boxcar" if self.periodic else self.window

    @property
    def adc_step_v(self) -> float:
        """Quantization step in sensor volts (0 for an ideal channel)."""
        return adc_step(self.adc_bits, self.adc_range_v, self.adc_gain)

    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the field of the first bad value.

        Examples
        --------
        >>> try:
        ...     MeasureSettings(fs=2000.0, fmax=1000.0).validate()
        ... except ParameterError as err:
        ...     print(err.parameter, "-", err.message[:35])
        fs - 2000 Hz is too low for fmax 1000 Hz
        """
        for name in ("fs", "duration", "excitation_rms", "adc_range_v", "adc_gain"):
            _require_positive(getattr(self, name), name)
        require_volts("excitation_rms", self.excitation_rms)
        if self.fmax is not None:
            _require_positive(self.fmax, "fmax")
            if self.fmax > MAX_FMAX_FRACTION * self.fs * (1 + 1e-12):
                raise ParameterError(
                    "fs",
                    f"{self.fs:g} Hz is too low for fmax {self.fmax:g} Hz: the anti-aliasing "
                    f"filter needs fs >= {1 / MAX_FMAX_FRACTION:g} x fmax = "
                    f"{self.fmax / MAX_FMAX_FRACTION:g} Hz",
                )
        if self.excitation not in EXCITATIONS:
            raise ParameterError(
                "excitation", f"must be one of {', '.join(EXCITATIONS)} (got {self.excitation!r})"
            )
        if self.estimator not in ESTIMATORS:
            raise ParameterError(
                "estimator", f"must be one of {', '.join(ESTIMATORS)} (got {self.estimator!r})"
            )
        if not (_is_int(self.nperseg) and self.nperseg >= 8):
            raise ParameterError("nperseg", f"must be a whole number >= 8 (got {self.nperseg!r})")
        if not (is_finite_number(self.overlap) and 0 <= self.overlap < 1):
            raise ParameterError("overlap", f"must lie in [0, 1) (got {shown(self.overlap)})")
        if not (is_finite_number(self.noise) and self.noise >= 0):
            raise ParameterError("noise", f"must be >= 0 V RMS (got {shown(self.noise)})")
        require_volts("noise", self.noise)
        if not (_is_int(self.adc_bits) and (self.adc_bits == 0 or 2 <= self.adc_bits <= 32)):
            raise ParameterError(
                "adc_bits", f"must be 0 (ideal) or a whole number 2..32 (got {self.adc_bits!r})"
            )
        if not (_is_int(self.oversample) and 1 <= self.oversample <= 64):
            raise ParameterError(
                "oversample", f"must be a whole number 1..64 (got {self.oversample!r})"
            )
        require_seed(self.seed)
        self._check_adc_scale()
        import scipy.signal  # here, not at the top: `import frf` reads ESTIMATORS from here

        try:
            scipy.signal.get_window(self.window, 16)
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                "window", f"{self.window!r} is not a scipy window: {exc}"
            ) from None
        record = int(round(self.duration * self.fs))
        if self.nperseg > record:
            raise ParameterError(
                "nperseg",
                f"{self.nperseg} samples is longer than the record ({record} samples = "
                f"duration {self.duration:g} s x fs {self.fs:g} Hz); lower it or raise the "
                "duration",
            )
        if self.n_lines < 1:
            raise ParameterError(
                "nperseg",
                f"its line spacing fs / nperseg = {self.fs / self.nperseg:g} Hz leaves no line "
                f"below fmax = {self.fmax_hz:g} Hz",
            )

    def _check_adc_scale(self) -> None:
        """Refuse an ADC range (in sensor volts) no response can use, and sensor noise that
        alone overloads it; an ideal channel (``adc_bits`` 0) takes any noise below 1e100 V."""
        full_scale = self.adc_range_v / self.adc_gain
        low, high = ADC_FULL_SCALE_RANGE_V
        if not low <= full_scale <= high:
            default = MeasureSettings()
            blamed = max(
                ("adc_range_v", "adc_gain"),
                key=lambda n: abs(math.log10(getattr(self, n) / getattr(default, n))),
            )
            raise ParameterError(
                blamed,
                f"{shown(getattr(self, blamed))} puts the ADC's range at +-{full_scale:g} V "
                f"at the sensor (adc_range / adc_gain), outside {low:g} to {high:g} V",
            )
        top, what = (
            (full_scale, "the ADC's range") if self.adc_bits else (1e100, "an ideal channel's")
        )
        if self.noise > top:
            raise ParameterError(
                "noise", f"{shown(self.noise)} V RMS exceeds {what} +-{top:g} V alone"
            )


ADC_FULL_SCALE_RANGE_V = (1e-9, 1e9)
"""The ADC ranges in sensor volts ``measure`` accepts (the thesis board: +-3.33 V): beyond them
the quantisation step and the spectra's squares leave double precision's range."""


@dataclass(frozen=True)
class MeasureResult:
    """An FRF measurement: what ``/measure`` holds.

    Attributes
    ----------
    freq_hz : ndarray (F,)
        The lines from fs / nperseg up to fmax, Hz.
    H : ndarray of complex (F,)
        The FRF estimate, sensor volts per excitation volt.
    coherence : ndarray (F,)
        Magnitude-squared coherence of the two channels.
    fs, nperseg, noverlap, window, n_averages, estimator, excitation
        How it was estimated (``window`` and ``noverlap`` as actually used: ``'boxcar'`` and 0 for
        periodic excitations), enough to re-estimate ``H`` from ``x`` and ``y`` with
        scipy.signal.csd / welch (``detrend=False``).
    clipped_fraction : float
        Fraction of response samples the ADC clipped (at most ``MAX_CLIPPED_FRACTION``).
    x, y : ndarray or None
        The sampled excitation and response records, V, when ``save_time`` was set.

    Examples
    --------
    >>> from ppftool.model import BeamParameters, build_model
    >>> beam = build_model(BeamParameters(modes=4))
    >>> r = measure_frf(beam.system, MeasureSettings(duration=20.0, nperseg=8192))
    >>> r.H.shape == r.freq_hz.shape == r.coherence.shape, bool(r.freq_hz[1] > r.freq_hz[0])
    (True, True)
    """

    freq_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    window: str
    n_averages: int
    estimator: str
    excitation: str
    clipped_fraction: float = 0.0
    x: np.ndarray | None = None
    y: np.ndarray | None = None


def measure_frf(
    plant,
    settings: MeasureSettings | None = None,
    progress: Callable[[float], None] | None = None,
) -> MeasureResult:
    """Measure the FRF from input 0 to output 0 of a continuous plant, as an analyzer would.

    Parameters
    ----------
    plant : System, control.StateSpace, scipy.signal system or (A, B, C, D)
        The continuous plant (SI units); the excitation drives input 0 (the control patch), the
        other inputs (disturbances) are zero, the response is output 0. The plant must be
        stable, its ``A`` diagonalizable.
    settings : MeasureSettings, optional
        Defaults to ``MeasureSettings()``.
    progress : callable, optional
        Called with the fraction done, in [0, 1], as the simulation proceeds (a progress bar).

    Returns
    -------
    MeasureResult

    Raises
    ------
    ParameterError
        For a bad setting or a ``plant`` that is no system.
    DataError
        For an unstable plant or one with a defective ``A``.

    Examples
    --------
    One mode at 100 Hz, damping 0.02, as a ``control.StateSpace``:

    >>> import control
    >>> A = np.array([[0.0, 1.0], [-(2 * np.pi * 100) ** 2, -2 * 0.02 * 2 * np.pi * 100]])
    >>> plant = control.ss(A, [[0.0], [1e5]], [[1.0, 0.0]], [[0.0]])
    >>> r = measure_frf(plant, MeasureSettings(duration=40, nperseg=10000))
    >>> i = np.argmin(abs(r.freq_hz - 100))  # the resonance: exactly 1e5 / w^2 / (2 zeta) = 6.333
    >>> round(float(abs(r.H[i])), 2), round(float(np.angle(r.H[i], deg=True))), r.n_averages
    (6.34, -91, 19)
    """
    s = require_instance(settings or MeasureSettings(), MeasureSettings, "settings")
    s.validate()
    require_record_memory(s)
    report = progress or (lambda fraction: None)
    fractions = _plant_fractions(plant)
    chain = analyzer_chain(fractions, s.fs, s.oversample, None if s.periodic else s.fmax_hz)
    x, y = analyzer_records(
        chain,
        excitation=s.excitation,
        rms=s.excitation_rms,
        n_samples=s.n_samples,
        period=s.nperseg,
        n_lines=s.n_lines,
        noise=s.noise,
        rng=np.random.default_rng(s.seed),
        progress=report,
    )
    y, clipped = _adc(y, s)
    report(0.95)
    freq_hz, H, coherence, n_averages = estimate_frf(x, y, s)
    report(1.0)
    return MeasureResult(
        freq_hz=freq_hz,
        H=H,
        coherence=coherence,
        fs=float(s.fs),
        nperseg=int(s.nperseg),
        noverlap=s.noverlap,
        window=s.welch_window,
        n_averages=n_averages,
        estimator=s.estimator,
        excitation=s.excitation,
        clipped_fraction=clipped,
        x=x if s.save_time else None,
        y=y if s.save_time else None,
    )


# --- validation helpers ---------------------------------------------------------------------

BYTES_PER_SAMPLE = 32
"""Memory per record sample at fs at a measurement's peak, bytes: the two records and the ADC's
codes and clipped copy. The held values at the oversampled rate are drawn a chunk at a time."""

BYTES_PER_SEGMENT_SAMPLE = 48
"""Memory per sample of the Welch segments (``duration x fs / (1 - overlap)`` of them), bytes:
their windowed copies and half-spectra in the three estimates run side by side. With
:data:`BYTES_PER_SAMPLE`, 128 bytes per sample at the default 50 % overlap; numpy's peak
allocation (tracemalloc) measured 127.6 (800 s, 131072, random), 75.5 (multisine, no overlap),
486 (overlap 0.9, estimate 512)."""


def require_record_memory(s: MeasureSettings) -> None:
    """Refuse a record whose estimate (:data:`BYTES_PER_SAMPLE` per sample and
    :data:`BYTES_PER_SEGMENT_SAMPLE` per segment sample) exceeds the memory available
    (:func:`ppftool.limits.require_memory`), naming ``duration`` or ``fs``, whichever the user
    raised more above its default.

    Examples
    --------
    >>> require_record_memory(MeasureSettings())  # 800 s at 2500 Hz: 256 MB
    >>> try:
    ...     require_record_memory(MeasureSettings(duration=1e12))
    ... except ParameterError as error:
    ...     print(error.message[:48])
    2 records of 2.5e+15 samples (duration 1e+12 s x
    """
    n = s.duration * s.fs  # a float: no overflow however large
    needed = n * (BYTES_PER_SAMPLE + BYTES_PER_SEGMENT_SAMPLE / (1 - s.noverlap / s.nperseg))
    default = MeasureSettings()
    blamed = "fs" if s.fs / default.fs > s.duration / default.duration else "duration"
    require_memory(
        blamed,
        needed,
        f"2 records of {n:.3g} samples (duration {s.duration:g} s x fs {s.fs:g} Hz) and their "
        "spectra",
    )


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _require_positive(value, name: str) -> None:
    if not (is_finite_number(value) and value > 0):
        raise ParameterError(name, f"must be a positive number (got {shown(value)})")


def _plant_fractions(plant):
    """Input 0 -> output 0 of a stable plant in partial fractions."""
    system = as_system(plant, "plant")
    if system.is_discrete:
        raise ParameterError("plant", "must be a continuous system (its dt is set)")
    fractions = modal_fractions(system.select(inputs=[0], outputs=[0]), "plant")
    unstable = fractions.poles.real >= 0
    if np.any(unstable):
        count = int(np.where(fractions.paired, 2, 1)[unstable].sum())
        raise DataError(
            f"the plant has {count} pole(s) with Re >= 0 (e.g. "
            f"{fractions.poles[unstable][0]:.4g}): an open-loop FRF measurement needs a stable "
            "plant"
        )
    return fractions


def _adc(y: np.ndarray, s: MeasureSettings) -> tuple[np.ndarray, float]:
    """Quantize and clip the response as the ADC does; raise on overload."""
    step = s.adc_step_v
    if step == 0:
        return y, 0.0
    codes = np.rint(y / step)
    top = 2 ** (s.adc_bits - 1)
    if not np.any(codes):
        raise ParameterError(
            "adc_range_v",
            f"the ADC's step {step:.3g} V (range +-{s.adc_range_v / s.adc_gain:.4g} V at the "
            f"sensor, {s.adc_bits} bits) exceeds twice the response's peak "
            f"{float(np.max(np.abs(y))):.3g} V: every sample reads 0; lower it or raise {{rms}}",
            rms=Hint("excitation_rms"),
        )
    clipped = np.count_nonzero((codes < -top) | (codes > top - 1)) / y.size
    if clipped > MAX_CLIPPED_FRACTION:
        peak = float(np.max(np.abs(y)))
        full_scale = s.adc_range_v / s.adc_gain
        raise ParameterError(
            "excitation_rms",
            f"{s.excitation_rms:g} V overloads the ADC on {clipped:.2%} of the response samples "
            f"(peak {peak:.3g} V, range +-{full_scale:.4g} V); lower it to about "
            f"{0.7 * s.excitation_rms * full_scale / peak:.2g} V",
        )
    return np.clip(codes, -top, top - 1) * step, clipped


def estimate_frf(x: np.ndarray, y: np.ndarray, s: MeasureSettings):
    """Welch H1/H2 and coherence of two sampled records on the lines up to fmax.

    The analyzer's estimate, shared by ``measure`` and ``import records``: ``s.fs``,
    ``s.nperseg``, ``s.noverlap``, ``s.welch_window``, ``s.estimator`` and ``s.fmax_hz`` are
    used (``detrend=False``).

    Returns
    -------
    freq_hz, H, coherence : ndarray (F,)
        Lines 1..F (DC left out), the FRF estimate ``Y/X`` and the magnitude-squared coherence.
    n_averages : int
        The number of Welch segments.
    """
    import scipy.signal

    spectral = dict(
        fs=s.fs, window=s.welch_window, nperseg=s.nperseg, noverlap=s.noverlap, detrend=False
    )
    with ThreadPoolExecutor(2) as pool:  # scipy.fft releases the GIL: use both cores
        auto = [pool.submit(scipy.signal.welch, v, **spectral) for v in (x, y)]
        _, pxy = scipy.signal.csd(x, y, **spectral)
        (freq, pxx), (_, pyy) = (job.result() for job in auto)
    band = slice(1, s.n_lines + 1)
    pxx, pyy, pxy = pxx[band], pyy[band], pxy[band]
    H = pxy / pxx if s.estimator == "H1" else pyy / np.conj(pxy)
    coherence = np.abs(pxy) ** 2 / pxx / pyy
    n_averages = (x.size - s.noverlap) // (s.nperseg - s.noverlap)
    return freq[band], H, coherence, n_averages


def measure_record(result: MeasureResult) -> dict:
    """The ``/measure`` group's content (see docs/FORMAT.md)."""
    record = {
        "freq_hz": result.freq_hz,
        "H": result.H,
        "coherence": result.coherence,
        "fs": float(result.fs),
        "nperseg": int(result.nperseg),
        "noverlap": int(result.noverlap),
        "window": result.window,
        "detrend": "none",
        "n_averages": int(result.n_averages),
        "estimator": result.estimator,
        "excitation": result.excitation,
        "clipped_fraction": float(result.clipped_fraction),
    }
    if result.x is not None:
        record["time"] = {"x": result.x, "y": result.y}
    return record
