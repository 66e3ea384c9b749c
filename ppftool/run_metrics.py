"""The ``run`` stage's measures: chapter 6's reduction, RMS levels and open/closed-loop FRFs.

From the samples of one run (:func:`run_metrics`): the reduction of a sine's response after
switch-on (Figures 6.2, 6.4-6.6) by lock-in (:func:`sine_phasor`), the RMS before and after it
and the disturbance -> sensor FRF of a random run, open against closed loop (Figure 6.7), with
each mode's peak change in the bands :func:`~ppftool.numerics.spillover.mode_bands` lays
around the modes, and the band-limited reduction around each targeted mode
(:class:`BandReduction`); and the notes a run earns (:class:`RunNote`: a window too short for the
lowest mode).
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ppftool.errors import Hint
from ppftool.numerics.spillover import mode_bands
from ppftool.run_disturbances import RandomSignal, Sine

#: Periods of the lowest mode each measured window of a broadband run should hold.
MIN_PERIODS = 20


@dataclass(frozen=True)
class SineMetrics:
    """The response to one sine disturbance at its frequency, before and after switch-on.

    Attributes
    ----------
    freq_hz : float
        The sine's frequency.
    amplitude_before, amplitude_after : float or None
        The sensor's amplitude at it, V (``None`` where the span was not measured).
    reduction_db : float or None
        ``20 log10(before / after)`` (:func:`reduction_db`).
    """

    freq_hz: float
    amplitude_before: float | None
    amplitude_after: float | None
    reduction_db: float | None


@dataclass(frozen=True)
class ModePeakChange:
    """Closed- over open-loop FRF peak of one mode, dB (negative: reduced).

    Attributes
    ----------
    freq_hz : float
        The open-loop mode's frequency.
    change_db : float
        ``20 log10(peak closed / peak open)`` in the mode's band
        (:func:`~ppftool.numerics.spillover.mode_bands`).
    """

    freq_hz: float
    change_db: float


@dataclass(frozen=True)
class BandReduction:
    """The reduction of the sensor's power in the band of one targeted mode, dB.

    Attributes
    ----------
    freq_hz : float
        The open-loop mode nearest the target.
    lo_hz, hi_hz : float
        The band: the geometric midpoints to the neighbouring open-loop modes (+-20 % beyond the
        first and last mode, cut at the random disturbance's band edge,
        :func:`~ppftool.numerics.spillover.mode_bands`).
    reduction_db : float
        ``10 log10(int P_before / int P_after)`` over the band, ``P`` the Welch PSDs of the
        sensor before and after switch-on (positive: less power).
    """

    freq_hz: float
    lo_hz: float
    hi_hz: float
    reduction_db: float


class RunNote(NamedTuple):
    """A remark on a run whose text names settings, spelled for Python or the command line.

    Examples
    --------
    >>> note = RunNote("use {t_on}", {"t_on": Hint("t_on", "5", "5")})
    >>> note.text(), note.text({"t_on": "--t-on"}.get)
    ('use t_on=5', 'use --t-on 5')
    """

    template: str
    hints: dict

    def text(self, flag_for=None) -> str:
        """The note, each setting as Python spells it, or as ``flag_for(name)`` names it."""
        spelled = {
            key: hint.for_python() if flag_for is None else hint.for_command_line(flag_for)
            for key, hint in self.hints.items()
        }
        return self.template.format(**spelled)


@dataclass(frozen=True, eq=False)
class RunMetrics:
    """What the run measured; ``None`` where it does not apply.

    ``stable``: the loop the run closed, linearised, has no pole on or outside the unit circle
    (``spectral_radius < 1``; unknown, a closed loop that diverged counts as unstable); an
    unstable loop diverges or clipping holds it in a limit cycle. ``diverged``: the sensor or the
    unclipped control (``exceeded``: ``"sensor"`` or ``"control"``) passed ``divergence_bound``
    and the run stopped there; on a stable loop that is a disturbance too large for the bound.
    An unsettled run (unstable or diverged) measures nothing after switch-on. Of the samples after
    switch-on, ``saturated_fraction`` had their control clipped (saturation or the DAC); of all,
    ``clipped_fraction`` their ADC input beyond its range. ``amplitude_before``,
    ``amplitude_after``, ``reduction_db``: the first sine's (``sines`` holds every one); without
    a sine, with random or file disturbances and targets, ``reduction_db`` is the smallest
    ``band_reduction_db``. ``rms_*`` and the FRFs need a random or file disturbance.
    """

    stable: bool
    saturated_fraction: float
    diverged: bool = False
    spectral_radius: float | None = None
    clipped_fraction: float = 0.0
    exceeded: str | None = None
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
    band_reduction_db: tuple[BandReduction, ...] | None = None
    notes: tuple[RunNote, ...] = ()

    @property
    def settled(self) -> bool:
        """A stable loop that ran to the end: its measures after switch-on hold."""
        return self.stable and not self.diverged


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


def reduction_db(before: float | None, after: float | None) -> float | None:
    """How much ``after`` is below ``before``, ``20 log10(before / after)`` dB (positive: less).

    ``None`` when either amplitude is missing or not positive.

    Examples
    --------
    >>> reduction_db(1.0, 0.1), reduction_db(1.0, None)
    (20.0, None)
    """
    if before is None or after is None or before <= 0 or after <= 0:
        return None
    return float(20 * np.log10(before / after))


#: The longest default Welch segment: ``fs / 2**19`` resolves 0.033 Hz at 17.5 kHz (five lines
#: in the half-power band of a 1 %-damped mode at 8 Hz), and a long run's spectra then need a
#: bounded memory.
MAX_NPERSEG = 1 << 19


def default_nperseg(length: int) -> int:
    """A run's default Welch segment for ``length`` samples: about four half-overlapped Hann
    segments, a power of two (a lightly damped peak is limited by resolution, not averaging)."""
    return min(MAX_NPERSEG, max(64, 1 << max(0, int(np.floor(np.log2(max(length, 1) / 2.5))))))


class _LockIn:
    """:func:`sine_phasor` over a span, from its samples as they come: the normal equations of
    the least-squares fit of ``[sin, cos, 1]``, summed stretch by stretch."""

    def __init__(self, span: slice, fs: float, freq_hz: float):
        self.span, self.fs, self.freq_hz = span, fs, freq_hz
        self.gram, self.rhs = np.zeros((3, 3)), np.zeros(3)

    def add(self, start: int, y: np.ndarray) -> None:
        lo, hi = max(start, self.span.start), min(start + y.size, self.span.stop)
        if lo >= hi:
            return
        arg = 2 * np.pi * self.freq_hz * (np.arange(lo, hi) / self.fs)
        basis = np.column_stack([np.sin(arg), np.cos(arg), np.ones(hi - lo)])
        self.gram += basis.T @ basis
        self.rhs += basis.T @ y[lo - start : hi - start]

    def amplitude(self) -> float:
        a, b, _ = np.linalg.solve(self.gram, self.rhs)
        return float(abs(complex(a, b)))


class _Welch:
    """Welch's averages over one window, from its samples as they come: the cross spectrum of
    ``d`` and ``y`` and the PSDs of both, with scipy.signal.welch's and csd's defaults (Hann,
    half-overlapped segments of ``nperseg``, each segment's mean removed, one-sided density)."""

    def __init__(self, window: slice, fs: float, nperseg: int):
        self.window, self.fs, self.nperseg = window, fs, nperseg
        self.hop = nperseg - nperseg // 2
        n = np.arange(nperseg)
        self.taper = 0.5 - 0.5 * np.cos(2 * np.pi * n / nperseg)  # periodic Hann
        self.buffer = np.empty((2, nperseg))  # the next segment's samples so far (d, y) ...
        self.held = 0  # ... this many of them
        self.fed = window.start  # the first sample not yet taken
        self.count = 0
        self.sums = [0.0, 0.0, 0.0]  # conj(D) Y, |D|^2, |Y|^2

    def add(self, start: int, d: np.ndarray, y: np.ndarray) -> None:
        lo, hi = max(start, self.fed), min(start + y.size, self.window.stop)
        while lo < hi:
            take = min(hi - lo, self.nperseg - self.held)
            for row, signal in zip(self.buffer, (d, y)):
                row[self.held : self.held + take] = signal[lo - start : lo - start + take]
            self.held += take
            lo += take
            if self.held == self.nperseg:
                self._segment(*self.buffer)
                keep = self.nperseg - self.hop  # the next segment starts a hop later
                self.buffer[:, :keep] = self.buffer[:, self.hop :]
                self.held = keep
        self.fed = max(self.fed, hi)

    def _segment(self, d: np.ndarray, y: np.ndarray) -> None:
        D = np.fft.rfft((d - d.mean()) * self.taper)
        Y = np.fft.rfft((y - y.mean()) * self.taper)
        for i, value in enumerate((np.conj(D) * Y, D.real**2 + D.imag**2, Y.real**2 + Y.imag**2)):
            if self.count:
                self.sums[i] += value
            else:
                self.sums[i] = value
        self.count += 1

    def spectra(self):
        """``f``, the cross spectrum ``S_dy`` and the PSDs ``S_dd``, ``S_yy`` (densities)."""
        scale = np.full(self.nperseg // 2 + 1, 2.0 / (self.fs * np.sum(self.taper**2)))
        scale[0] /= 2
        if self.nperseg % 2 == 0:
            scale[-1] /= 2
        f = np.arange(self.nperseg // 2 + 1) * (self.fs / self.nperseg)
        return (f, *(total * scale / self.count for total in self.sums))


class RunMeasures:
    """Chapter 6's measures of one run (:func:`run_metrics`), from its samples as they come.

    Feed the loop's records stretch by stretch (:meth:`add`), then :meth:`finish`; the windows
    are laid on the requested span, so nothing but the measures' sums is kept: the lock-ins'
    normal equations, the RMS sums and Welch's spectra (for each segment length the FRFs may
    need: the default depends on which windows the run completes). The parameters are
    :func:`run_metrics`' (less the records and what is known only at the end).
    """

    def __init__(
        self,
        *,
        fs: float,
        t_on: float | None,
        n_requested: int,
        disturbances=(),
        mode_freq_hz=(),
        nperseg: int | None = None,
        target_hz=(),
    ):
        self.fs, self.t_on, self.n_requested = fs, t_on, n_requested
        self.disturbances, self.mode_freq_hz = tuple(disturbances), mode_freq_hz
        self.nperseg, self.target_hz = nperseg, target_hz
        end = n_requested / fs
        self.end = end
        pre = (0.0, end if t_on is None else t_on)
        post = None if t_on is None else (t_on, end)

        def planned(window):
            return window if window.stop - window.start >= 2 else None

        self.settled = (
            planned(_latter(fs, *pre, 0.5)),
            None if post is None else planned(_latter(fs, *post, 0.5)),
        )
        sine_before = planned(_latter(fs, *pre, 0.25))
        self.sines = []  # (freq_hz, lock-in before or None, lock-in after or None)
        for item in self.disturbances:
            if isinstance(item, Sine):
                locks = []
                for window in (sine_before, self.settled[1]):
                    span = None if window is None else _whole_periods(window, fs, item.freq_hz)
                    locks.append(None if span is None else _LockIn(span, fs, item.freq_hz))
                self.sines.append((item.freq_hz, *locks))
        self.randoms = [item for item in self.disturbances if isinstance(item, RandomSignal)]
        self.squares = [0.0, 0.0]
        self.welch = [{}, {}]  # per window: segment length -> _Welch
        if self.randoms:
            # the windows the run may complete: both, or the first alone (diverged, or never
            # switched on), or the second alone when the first is too short to measure
            for usable in ((0, 1), (0,)) if self.settled[0] else ((1,),):
                seg = self._segment_length(usable)
                for i in usable if seg else ():
                    self.welch[i].setdefault(seg, _Welch(self.settled[i], fs, seg))

    def _segment_length(self, usable) -> int | None:
        windows = [self.settled[i] for i in usable]
        if None in windows:
            return None
        shortest = min(w.stop - w.start for w in windows)
        return min(self.nperseg or default_nperseg(shortest), shortest)

    def add(self, start: int, y, d) -> None:
        """The sensor ``y`` and disturbance ``d`` of samples ``start .. start + y.size - 1``."""
        y, d = np.asarray(y, dtype=float), np.asarray(d, dtype=float)
        for _, *locks in self.sines:
            for lock in locks:
                if lock is not None:
                    lock.add(start, y)
        if not self.randoms:
            return
        for i, window in enumerate(self.settled):
            if window is None:
                continue
            lo, hi = max(start, window.start), min(start + y.size, window.stop)
            if lo < hi:
                part = y[lo - start : hi - start]
                self.squares[i] += float(np.dot(part, part))
            for welch in self.welch[i].values():
                welch.add(start, d, y)

    def finish(
        self,
        n: int,
        *,
        diverged: bool,
        saturated_fraction: float,
        spectral_radius: float | None = None,
        clipped_fraction: float = 0.0,
        adc_range_v: tuple[float, float] | None = None,
        exceeded: str | None = None,
    ) -> RunMetrics:
        """The measures, ``n`` samples fed; ``adc_range_v``: the ADC's lowest, highest reading."""
        fs = self.fs
        unknown = spectral_radius is None  # then a closed loop that diverged is unstable
        unstable = diverged and self.t_on is not None if unknown else not spectral_radius < 1
        unsettled = diverged or unstable  # nothing after switch-on is measured
        done = [
            w is not None and w.stop <= n and not (i == 1 and unsettled)
            for i, w in enumerate(self.settled)
        ]
        sines = []
        for freq_hz, *locks in self.sines:
            a0, a1 = (
                lock.amplitude() if lock is not None and lock.span.stop <= n and ok else None
                for lock, ok in zip(locks, (True, not unsettled))
            )
            sines.append(SineMetrics(freq_hz, a0, a1, reduction_db(a0, a1)))
        first = sines[0] if sines else SineMetrics(0.0, None, None, None)
        extra = {}
        windows = tuple(w if ok else None for w, ok in zip(self.settled, done))
        reduction = first.reduction_db
        if self.randoms:
            rms = [
                float(np.sqrt(self.squares[i] / (w.stop - w.start))) if w else None
                for i, w in enumerate(windows)
            ]
            extra.update(rms_before=rms[0], rms_after=rms[1])
            usable = tuple(i for i, w in enumerate(windows) if w is not None)
            if usable:
                seg = self._segment_length(usable)
                spectra = [
                    None if w is None else self.welch[i][seg].spectra()
                    for i, w in enumerate(windows)
                ]
                f = next(s[0] for s in spectra if s is not None)
                frfs = [None if s is None else (s[0], s[1] / s[2]) for s in spectra]
                extra.update(
                    frf_freq_hz=f,
                    frf_open=None if frfs[0] is None else frfs[0][1],
                    frf_closed=None if frfs[1] is None else frfs[1][1],
                )
                fmax = max(fs / 2 if r.fmax_hz is None else r.fmax_hz for r in self.randoms)
                extra["mode_peak_change_db"] = _peak_changes(f, frfs, self.mode_freq_hz, fmax, fs)
                if None not in windows and len(self.target_hz):
                    psds = (f, spectra[0][3], spectra[1][3])
                    bands = _band_reductions(psds, fs, self.mode_freq_hz, self.target_hz, fmax)
                    extra["band_reduction_db"] = bands
                    if not sines and bands:
                        reduction = min(b.reduction_db for b in bands)
        window = self.randoms and self.t_on is not None
        notes = (window and _window_note(fs, self.t_on, self.end, self.mode_freq_hz),)
        notes += (clipped_fraction > 0 and _clipping_note(clipped_fraction, adc_range_v),)
        extra["notes"] = tuple(note for note in notes if note)
        return RunMetrics(
            stable=not unstable,
            saturated_fraction=saturated_fraction,
            diverged=diverged,
            spectral_radius=spectral_radius,
            clipped_fraction=float(clipped_fraction),
            exceeded=exceeded,
            sines=tuple(sines),
            amplitude_before=first.amplitude_before,
            amplitude_after=first.amplitude_after,
            reduction_db=reduction,
            **extra,
        )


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
    target_hz=(),
) -> RunMetrics:
    """Chapter 6's measures of one run, from the full-rate samples.

    The span before switch-on is the whole run when the controller never comes on. Sines: the
    amplitude at the sine's frequency by lock-in over whole periods, before switch-on in the last
    quarter of its span (a sine started from rest on a lightly damped mode is still building up:
    the nearer the switch-on the nearer its steady state) and after it in the latter half of the
    span after it; ``reduction_db = 20 log10(before / after)``. Random: the RMS and the H1
    estimate ``S_dy / S_dd`` (Welch, Hann) of the disturbance -> sensor FRF in the latter half of
    each span, with, for each given mode in the random disturbances' band, the change of its FRF
    peak (the peak of ``|H|`` between the geometric midpoints to the neighbouring modes, +-20 %
    at the ends), and for each targeted mode the band-limited reduction of the sensor's power in
    that same band (:class:`BandReduction`; ``reduction_db`` is the smallest of them when the
    run has no sine). A random run whose measured windows (the latter halves) hold fewer than
    :data:`MIN_PERIODS` periods of the lowest mode below ``fs / 2`` gets a note saying which
    switch-on time and duration would. Nothing after switch-on is measured for a run that
    diverged. :class:`RunMeasures` computes the same from the samples a stretch at a time.

    Parameters
    ----------
    t, y, d : ndarray
        Sample times (s, ``k / fs`` from 0: only their number is read), sensor and disturbance
        (V) at ``fs``, as simulated (possibly cut short).
    fs : float
    t_on : float or None
        Switch-on time, s (``None``: never).
    n_requested : int
        Loop steps the run was asked for (its windows are laid on the requested span).
    diverged, saturated_fraction, spectral_radius : bool, float, float or None
        Passed through (``stable`` follows from ``diverged`` and ``spectral_radius``).
    disturbances : sequence of Disturbance
    mode_freq_hz : sequence of float
        Open-loop mode frequencies whose FRF peak change is reported, and which lay the bands.
    nperseg : int, optional
        Welch segment length (default: a power of two, about four averages in the shorter
        window, at most :data:`MAX_NPERSEG`).
    target_hz : sequence of float
        The targeted modes (``/design``'s ``filters/target_hz``): each one's band reduction is
        reported, in the band of the nearest of ``mode_freq_hz`` (of the targets themselves
        when no modes are given).
    """
    measures = RunMeasures(
        fs=fs,
        t_on=t_on,
        n_requested=n_requested,
        disturbances=disturbances,
        mode_freq_hz=mode_freq_hz,
        nperseg=nperseg,
        target_hz=target_hz,
    )
    measures.add(0, y, d)
    return measures.finish(
        np.size(t),
        diverged=diverged,
        saturated_fraction=saturated_fraction,
        spectral_radius=spectral_radius,
    )


def _peak_changes(f, frfs, mode_freq_hz, fmax, fs):
    if frfs[0] is None or frfs[1] is None or len(mode_freq_hz) == 0:
        return None
    modes, lo, hi = mode_bands(np.asarray(mode_freq_hz, dtype=float))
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


def _band_reductions(psds, fs, mode_freq_hz, target_hz, fmax):
    """Each targeted mode's :class:`BandReduction`, from the sensor's Welch PSDs (Hann)
    ``(f, before, after)``."""
    f, before, after = psds
    modes_hz = mode_freq_hz if len(mode_freq_hz) else target_hz
    modes, lo, hi = mode_bands(np.asarray(modes_hz, dtype=float))
    top = min(fmax, fs / 2)
    out, seen = [], set()
    for target in target_hz:
        i = int(np.argmin(np.abs(modes - target)))
        band = (f >= lo[i]) & (f <= min(hi[i], top))
        if i in seen or not modes[i] < top or np.count_nonzero(band) < 2:
            continue
        seen.add(i)
        power_before, power_after = np.sum(before[band]), np.sum(after[band])
        if not (power_before > 0 and power_after > 0):
            continue
        out.append(
            BandReduction(
                float(modes[i]),
                float(lo[i]),
                float(min(hi[i], top)),
                float(10 * np.log10(power_before / power_after)),
            )
        )
    return tuple(out)


def _clipping_note(fraction: float, adc_range_v) -> RunNote:
    where = "" if adc_range_v is None else f" ({adc_range_v[0]:.4g} to {adc_range_v[1]:.4g} V)"
    text = f"the sensor signal was beyond the ADC's range{where} on {fraction:.2%} of the samples"
    return RunNote(text + ": the controller read the range's end there", {})


def _seconds_up(x: float) -> float:
    """``x`` s rounded up to a whole second (to a tenth below one second)."""
    return math.ceil(x) if x >= 1 else math.ceil(10 * x) / 10


def _window_note(fs: float, t_on: float, end: float, mode_freq_hz) -> RunNote | None:
    """The note of a random run whose measured windows are short for its lowest mode."""
    low = [float(f) for f in mode_freq_hz if 0 < f < fs / 2]
    if not low:
        return None
    f_low = min(low)
    spans = {"before": t_on / 2, "after": (end - t_on) / 2}  # the measured latter halves
    short = {k: v for k, v in spans.items() if v * f_low < MIN_PERIODS}
    if not short:
        return None
    needed = _seconds_up(2 * MIN_PERIODS / f_low)  # a span whose latter half holds enough
    t_on_s = max(t_on, needed)
    duration_s = max(end, t_on_s + needed)
    held = " and ".join(
        f"the {span:.3g} s measured {side} switch-on holds {span * f_low:.3g}"
        for side, span in short.items()
    )
    return RunNote(
        f"{held} periods of the lowest mode ({f_low:.4g} Hz), fewer than {MIN_PERIODS}: its "
        "spectra, RMS and band reductions are not settled; use {t_on} and {duration} or longer",
        {
            "t_on": Hint("t_on", f"{t_on_s:g}", f"{t_on_s:g}"),
            "duration": Hint("duration", f"{duration_s:g}", f"{duration_s:g}"),
        },
    )
