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
from scipy.signal import csd, welch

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

    ``stable`` is false when the run diverged (``diverged``: the sensor or the unclipped control
    passed ``divergence_bound``, the run stopped there) or when the loop it ran, linearised, has
    a pole outside the unit circle (``spectral_radius >= 1``; clipping then holds it in a limit
    cycle instead of letting it diverge). ``saturated_fraction`` is the share of the samples
    after switch-on whose control was clipped. ``amplitude_before``, ``amplitude_after`` and
    ``reduction_db`` are those of the first sine disturbance (``sines`` holds every one); a run
    without a sine but with a random or file disturbance and targeted modes has as
    ``reduction_db`` the smallest of its ``band_reduction_db``. ``rms_*`` and the FRFs need a
    random or file disturbance. ``notes``: :class:`RunNote` s.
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
    band_reduction_db: tuple[BandReduction, ...] | None = None
    notes: tuple[RunNote, ...] = ()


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


def _frf(d, y, fs, nperseg):
    f, pdd = welch(d, fs=fs, nperseg=nperseg)
    _, pdy = csd(d, y, fs=fs, nperseg=nperseg)
    return f, pdy / pdd


def _default_nperseg(length: int) -> int:
    # about four 50 %-overlapped Hann segments, a power of two: without measurement noise the
    # estimate of a lightly damped peak is limited by resolution far more than by averaging
    return max(64, 1 << max(0, int(np.floor(np.log2(max(length, 1) / 2.5)))))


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
    diverged.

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
        Open-loop mode frequencies whose FRF peak change is reported, and which lay the bands.
    nperseg : int, optional
        Welch segment length (default: a power of two, about four averages in the shorter
        window).
    target_hz : sequence of float
        The targeted modes (``/design``'s ``filters/target_hz``): each one's band reduction is
        reported, in the band of the nearest of ``mode_freq_hz`` (of the targets themselves
        when no modes are given).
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
            sines.append(SineMetrics(item.freq_hz, a0, a1, reduction_db(a0, a1)))
    first = sines[0] if sines else SineMetrics(0.0, None, None, None)
    extra = {}
    randoms = [item for item in disturbances if isinstance(item, RandomSignal)]
    windows = (settled_before, settled_after)
    reduction = first.reduction_db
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
            if None not in windows and len(target_hz):
                bands = _band_reductions(y, windows, fs, seg, mode_freq_hz, target_hz, fmax)
                extra["band_reduction_db"] = bands
                if not sines and bands:
                    reduction = min(b.reduction_db for b in bands)
        if t_on is not None:
            note = _window_note(fs, t_on, end, mode_freq_hz)
            extra["notes"] = (note,) if note else ()
    unstable = diverged or (spectral_radius is not None and not spectral_radius < 1)
    return RunMetrics(
        stable=not unstable,
        saturated_fraction=saturated_fraction,
        diverged=diverged,
        spectral_radius=spectral_radius,
        sines=tuple(sines),
        amplitude_before=first.amplitude_before,
        amplitude_after=first.amplitude_after,
        reduction_db=reduction,
        **extra,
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


def _band_reductions(y, windows, fs, seg, mode_freq_hz, target_hz, fmax):
    """Each targeted mode's :class:`BandReduction`, from the sensor's Welch PSDs (Hann)."""
    f, before = welch(y[windows[0]], fs=fs, nperseg=seg)
    _, after = welch(y[windows[1]], fs=fs, nperseg=seg)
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
