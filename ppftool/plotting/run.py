"""The figures of ``/run``: the sensor and control against time, the sensor's spectrum before
and after switch-on, and a random run's FRF.

A run's record is thousands of periods long: drawn sample by sample it is a solid block. The
whole-run panels draw its envelope instead (each block's lowest and highest sample,
:func:`envelope`), and panels a few periods long show the waveform before and after the
switch-on. The spectra are Welch's over the windows the run measured in (the latter half of each
span, :func:`measured_windows`), with the segment length the run used, so the band reductions
marked on them are the ones these spectra give.
"""

import json

import numpy as np
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from ppftool.errors import StageFileError
from ppftool.plotting.common import apply_limits, place_legend, source_style
from ppftool.units import db

PERIODS_SHOWN = 5
"""How many periods of the first sine (or the lowest targeted mode) the zoomed panels show
unless ``--window`` says otherwise."""

ENVELOPE_BLOCKS = 400
"""At most this many envelope blocks across a panel: finer than the eye, far coarser than the
samples."""

_SENSOR, _CONTROL, _SATURATION = "C0", "C1", "C3"


def envelope(t, y, block: float):
    """Each ``block`` seconds of ``y``: its middle time, lowest and highest sample, and RMS
    (a shorter last block dropped: it may miss the peaks).

    Examples
    --------
    >>> t = np.arange(8) / 4.0
    >>> mid, lo, hi, rms = envelope(t, np.array([0, 1, 0, -1, 0, 2, 0, -2.0]), 1.0)
    >>> mid.tolist(), lo.tolist(), hi.tolist(), np.round(rms**2, 12).tolist()
    ([0.375, 1.375], [-1.0, -2.0], [1.0, 2.0], [0.5, 2.0])
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    dt = (t[-1] - t[0]) / max(t.size - 1, 1)
    n = min(t.size, max(1, int(round(block / dt))) if dt > 0 else 1)
    whole = t.size // n * n
    tb, yb = t[:whole].reshape(-1, n), y[:whole].reshape(-1, n)
    mid = (tb[:, 0] + tb[:, -1]) / 2
    return mid, yb.min(axis=1), yb.max(axis=1), np.sqrt(np.mean(yb * yb, axis=1))


def envelope_block(span_s: float, freq_hz=None, blocks: int = ENVELOPE_BLOCKS) -> float:
    """The envelope's block, s: about ``blocks`` across ``span_s``, whole periods of
    ``freq_hz`` when given (each block then holds the sine's peaks: a flat envelope).

    Examples
    --------
    >>> envelope_block(8.0, blocks=400), envelope_block(8.0, 33.0, blocks=400) * 33
    (0.02, 1.0)
    """
    block = span_s / blocks
    return max(1, int(np.ceil(block * freq_hz - 1e-9))) / freq_hz if freq_hz else block


def switched_envelopes(t, y, t_on, block: float):
    """:func:`envelope` of ``y`` before and from the switch-on ``t_on`` separately (no block
    straddles it: the step shows where it is), one ``(mid, lo, hi, rms)`` per span."""
    split = len(t) if t_on is None else int(np.searchsorted(t, t_on - 1e-12))
    spans = [p for p in (slice(0, split), slice(split, len(t))) if p.stop - p.start > 1]
    return [envelope(t[p], y[p], block) for p in spans]


def measured_windows(t_on, duration: float, fs: float, n: int):
    """The sample slices (of ``n`` records at ``fs``) the run measured in: the latter half of
    the span before switch-on and of the span after it (``run_metrics``' windows); ``None``
    for a span the records do not hold (never switched on: no second window).

    Examples
    --------
    >>> measured_windows(2.0, 8.0, 10.0, 80)
    (slice(10, 20, None), slice(50, 80, None))
    """

    def latter_half(start, stop):
        first = int(np.ceil((start + stop) / 2 * fs - 1e-9))
        last = min(int(np.ceil(stop * fs - 1e-9)), n)
        return slice(first, last) if last - first >= 2 else None

    if t_on is None:
        return latter_half(0.0, duration), None
    return latter_half(0.0, t_on), latter_half(t_on, duration)


class _Run:
    """What the figures read of one source's ``/run`` group, fetched once, named in errors."""

    def __init__(self, source, kind: str):
        self.label, self.file = source.label, source.file
        self.needs = f"plot --kind {kind}"
        self.group = self.file.require("run", self.needs)
        self.t_on = self.group.get("t_on")
        self.fs = float(self.file.item("run", "fs", self.needs))

    def item(self, key):
        return self.file.item("run", key, self.needs)

    def records(self):
        """``t, y, u`` and their rate, or one error naming the file and ``--store none``."""
        if self.group.get("store") == "none" or "t" not in self.group:
            raise StageFileError(
                f"{self.file.name}: /run holds no time records (written with run --store "
                f"none), which {self.needs} draws: run again with --store full or decimated"
            )
        t, y, u = (np.asarray(self.item(k), dtype=float) for k in ("t", "y", "u"))
        return t, y, u, self.fs / int(self.group.get("decimate", 1) or 1)

    def saturation(self):
        """The run's ``|u|`` limit, V (``None``: no limit, or a file that does not say)."""
        try:
            value = json.loads(self.group.get("parameters") or "{}").get("saturation")
        except (ValueError, AttributeError):
            return None
        return float(value) if isinstance(value, (int, float)) else None

    def sines(self):
        """``(freq_hz, before, after, reduction_db)`` of each sine (NaN where not measured)."""
        s = self.group.get("sines") or {}
        if "freq_hz" not in s:
            return []
        keys = ("amplitude_before", "amplitude_after", "reduction_db")
        columns = [np.asarray(s.get(k, np.full(len(s["freq_hz"]), np.nan))) for k in keys]
        return list(zip(np.asarray(s["freq_hz"], dtype=float), *columns))

    def bands(self):
        """``(freq_hz, lo_hz, hi_hz, reduction_db)`` of each targeted mode of a random run."""
        b = self.group.get("band_reduction") or {}
        if "freq_hz" not in b:
            return []
        keys = ("freq_hz", "lo_hz", "hi_hz", "reduction_db")
        return list(zip(*(np.asarray(b[k], dtype=float) for k in keys)))

    def lowest_frequency(self):
        """The first sine's frequency, else the lowest targeted mode's, Hz (``None``: none)."""
        sines = self.sines()
        if sines:
            return float(sines[0][0])
        design = self.file.groups.get("design") or {}
        targets = (design.get("filters") or {}).get("target_hz")
        if targets is not None and len(targets):
            return float(np.min(targets))
        bands = self.bands()
        return float(min(b[0] for b in bands)) if bands else None

    def outcome(self) -> str:
        """How much the vibration fell, in words: per sine, or per targeted band."""
        g = self.group
        if not g.get("stable", True) or g.get("diverged"):
            return "UNSTABLE" + (" (diverged)" if g.get("diverged") else "")
        parts = []
        for freq, before, after, red in self.sines():
            if np.isfinite(red):
                parts.append(f"{freq:g} Hz: {before:.3g} V -> {after:.3g} V, {_change(red)}")
            elif np.isfinite(before):  # never switched on: the open loop's amplitude alone
                parts.append(f"{freq:g} Hz: {before:.3g} V")
        bands = self.bands()
        if bands:
            parts.append(
                "in the mode bands: "
                + ", ".join(f"{f:.1f} Hz {_change(red)}" for f, _, _, red in bands)
            )
        if g.get("rms_before") is not None and g.get("rms_after") is not None:
            parts.append(f"RMS {g['rms_before']:.3g} V -> {g['rms_after']:.3g} V")
        if g.get("saturated_fraction"):
            share = 100 * g["saturated_fraction"]
            parts.append(f"control saturated in {share:.2g} % of the samples after switch-on")
        return "; ".join(parts) or "no reduction measured"


def _change(reduction_db: float) -> str:
    return f"{reduction_db:.1f} dB less" if reduction_db >= 0 else f"{-reduction_db:.1f} dB MORE"


def _runs(sources, kind):
    return [_Run(source, kind) for source in sources]


def _title(runs, what: str, options) -> str:
    if options.title is not None:
        return options.title
    first = runs[0]
    disturbance = ", ".join(np.atleast_1d(first.group.get("disturbance", [])))
    on = "control never on" if first.t_on is None else f"control on at {first.t_on:g} s"
    lines = [f"{what}: {disturbance}, {on}"]
    lines += [(f"{r.label}: " if len(runs) > 1 else "") + r.outcome() for r in runs]
    return "\n".join(lines)


def _label(run, runs, what: str = "") -> str:
    """A line's legend label: the file's name once there are several sources."""
    if len(runs) == 1:
        return what or "_nolegend_"
    return f"{run.label}: {what}" if what else run.label


def _mark_switch_on(ax, t_on, text: bool = True):
    if t_on is None:
        return
    ax.axvline(t_on, color="k", ls="--", lw=0.9)
    if text:  # left of the line, near the top: where the control is still off
        where = blended_transform_factory(ax.transData, ax.transAxes)
        ax.text(t_on, 0.95, "control on ", transform=where, fontsize=8, ha="right", va="top")


def _mark_saturation(ax, limit, label: bool = True):
    """The ``+-limit`` lines on the control axes ``ax``, its scale set to hold them and every
    drawn sample (symmetric: a clipped side shows as clipped)."""
    if limit is None:
        return
    peak = max(
        (np.nanmax(np.abs(line.get_ydata()), initial=0.0) for line in ax.get_lines()), default=0.0
    )
    top = max(1.15 * limit, 1.05 * peak)
    ax.set_ylim(-top, top)
    for sign in (1, -1):
        ax.axhline(sign * limit, color=_SATURATION, ls="--", lw=0.9)
    if label:
        where = blended_transform_factory(ax.transAxes, ax.transData)
        ax.text(
            1.0,
            limit,
            f"saturation \u00b1{limit:g} V ",
            transform=where,
            color=_SATURATION,
            fontsize=8,
            ha="right",
            va="bottom",
            clip_on=True,
        )


def _decimation_note(run, rate: float) -> str:
    """What a decimated record means for its waveform: its rate, and aliasing if it is below
    twice the first sine's (or lowest targeted mode's) frequency."""
    decimate = int(run.group.get("decimate", 1) or 1)
    if decimate == 1:
        return ""
    f = run.lowest_frequency()
    aliased = f"; ALIASED: below 2 x {f:g} Hz" if f and rate < 2 * f else ""
    return f"\nrecords: one sample in {decimate} ({rate:g} Hz){aliased}"


def _zoom_spans(run, t, options):
    """The zoomed windows, s, and what the first is: the last ``window`` before switch-on
    (or, with no span before it, the run's first), and the run's last (settled)."""
    if options.window is not None:
        window = float(options.window)
    else:
        f = run.lowest_frequency()
        window = PERIODS_SHOWN / f if f else 0.05 * (t[-1] - t[0])
    t0, t1 = float(t[0]), float(t[-1])
    after = (max(t0, t1 - window), t1)
    if run.t_on is None or not t0 < run.t_on <= t1:
        return (t0, min(t1, t0 + window)), after, "at the start"
    return (max(t0, run.t_on - window), float(run.t_on)), after, "before switch-on"


def draw_time(sources, options) -> Figure:
    """Sensor and control against time: the whole run as envelopes (switch-on marked, the
    saturation limit drawn), and a few periods before the switch-on and at the end drawn
    sample by sample; the title says the disturbance and how much the vibration fell."""
    runs = _runs(sources, "time")
    records = [run.records() for run in runs]
    fig = Figure(figsize=(11, 10), layout="constrained")
    grid = fig.add_gridspec(3, 3, height_ratios=[3, 2, 2.2])
    sensor = fig.add_subplot(grid[0, :])
    control = fig.add_subplot(grid[1, :], sharex=sensor)
    zoom_before = fig.add_subplot(grid[2, 0])
    zoom_after = fig.add_subplot(grid[2, 1], sharey=zoom_before)
    zoom_control = fig.add_subplot(grid[2, 2])
    t_main = records[0][0]
    shown = options.xlim or (float(t_main[0]), float(t_main[-1]))
    block = envelope_block(shown[1] - shown[0], runs[0].lowest_frequency())
    *spans, first_zoom = _zoom_spans(runs[0], t_main, options)
    random = not runs[0].sines()
    for i, (run, (t, y, u, _)) in enumerate(zip(runs, records)):
        style = {**source_style(i), "lw": 0.9}
        colours = (_SENSOR, _CONTROL) if i == 0 else (f"C{i + 1}", f"C{i + 1}")
        for ax, signal, colour in ((sensor, y, colours[0]), (control, u, colours[1])):
            for k, (mid, lo, hi, rms) in enumerate(switched_envelopes(t, signal, run.t_on, block)):
                if i == 0:
                    ax.fill_between(mid, lo, hi, color=colour, alpha=0.2, lw=0)
                if random:  # noise-like: its RMS reads better than its peaks
                    lo, hi = -rms, rms
                label = _label(run, runs) if k == 0 else "_nolegend_"
                ax.plot(mid, hi, color=colour, label=label, **style)
                ax.plot(mid, lo, color=colour, label="_nolegend_", **style)
        for ax, signal, (a, b), colour in (
            (zoom_before, y, spans[0], colours[0]),
            (zoom_after, y, spans[1], colours[0]),
            (zoom_control, u, spans[1], colours[1]),
        ):
            part = (t >= a - 1e-12) & (t <= b + 1e-12)
            ax.plot(
                t[part],
                signal[part],
                color=colour,
                label=_label(run, runs),
                **style,
                marker="." if np.count_nonzero(part) < 200 else None,
                ms=2,
            )
    for a, b in spans:
        sensor.axvspan(a, b, color="0.5", alpha=0.15, lw=0)
    for ax in (sensor, control):
        _mark_switch_on(ax, runs[0].t_on, text=ax is control)
    limit = runs[0].saturation()
    _mark_saturation(control, limit)
    zoomed = np.abs(zoom_control.get_lines()[0].get_ydata())
    if limit is not None and np.nanmax(zoomed, initial=0.0) > 0.5 * limit:
        _mark_saturation(zoom_control, limit, label=False)  # else: the waveform's own scale
    sensor.set_ylabel("sensor, V")
    control.set_ylabel("control, V")
    control.set_xlabel("time, s")
    sensor.tick_params(labelbottom=False)
    sensor.set_title(
        f"shaded: each {block * 1e3:.3g} ms block's lowest to highest sample; lines: "
        + ("\u00b1its RMS" if random else "its envelope")
        + " (grey: the zoomed windows)"
        + _decimation_note(runs[0], records[0][3]),
        fontsize=9,
    )
    for ax, what, (a, b) in (
        (zoom_before, f"sensor {first_zoom}", spans[0]),
        (zoom_after, "sensor at the end", spans[1]),
        (zoom_control, "control at the end", spans[1]),
    ):
        ax.set_title(f"{what}, {a:.4g}-{b:.4g} s", fontsize=9)
    zoom_before.set_ylabel("sensor, V")
    zoom_after.set_ylabel("sensor, V")
    zoom_control.set_ylabel("control, V")
    for ax in (sensor, control, zoom_before, zoom_after, zoom_control):
        ax.grid(True, alpha=0.3)
        if ax in (zoom_before, zoom_after, zoom_control):
            ax.set_xlabel("time, s")
            ax.tick_params(axis="x", labelsize=8)
    apply_limits(sensor, options)
    fig.suptitle(_title(runs, "Sensor and control", options), fontsize=10)
    if len(runs) > 1:  # last: each legend placed on the figure as it will be drawn
        for ax in (sensor, control, zoom_before, zoom_after, zoom_control):
            place_legend(ax, fontsize=8)
    return fig


def sensor_spectra(run):
    """The sensor's Welch PSDs ``(f, before, after)`` (V^2/Hz; ``None`` for a window the
    records do not hold) over the windows the run measured in, from its stored records, with
    the run's own segment length (that of the shorter window): the spectra its band
    reductions came from."""
    from scipy.signal import welch

    from ppftool.run_metrics import default_nperseg

    t, y, _, fs = run.records()
    duration = float(run.group.get("duration") or t.size / fs)
    windows = measured_windows(run.t_on, duration, fs, t.size)
    sizes = [w.stop - w.start for w in windows if w is not None]
    if not sizes:
        raise StageFileError(f"{run.file.name}: /run's records are too short for a spectrum")
    seg = min(default_nperseg(min(sizes)), min(sizes))
    spectra = [None if w is None else welch(y[w], fs, nperseg=seg) for w in windows]
    f = next(s[0] for s in spectra if s is not None)
    return (f, *(None if s is None else s[1] for s in spectra))


def _mark_modes(ax, run):
    """Each targeted mode's band shaded and its reduction written above the axes (a sine
    run: each sine's)."""
    where = blended_transform_factory(ax.transData, ax.transAxes)
    marks = [(f, lo, hi, red) for f, lo, hi, red in run.bands()]
    marks += [(f, None, None, red) for f, _, _, red in run.sines()]
    for k, (f, lo, hi, red) in enumerate(marks):
        if lo is not None:
            ax.axvspan(lo, hi, color="0.5", alpha=0.08 if k % 2 else 0.16, lw=0)
        rose = np.isfinite(red) and red < 0
        ax.axvline(f, color="C3" if rose else "0.3", ls=":", lw=0.8)
        text = f"{f:.1f} Hz" + (f"\n{_change(red)}" if np.isfinite(red) else "")
        ax.text(
            f,
            1.01,
            text,
            transform=where,
            fontsize=7,
            ha="center",
            va="bottom",
            color="C3" if rose else "k",
        )


def _frequency_axes(ax, f, fs):
    ax.set_xscale("log")
    ax.set_xlim(max(f[1], 1e-3), fs / 2)
    ax.set_xlabel("frequency, Hz")
    ax.grid(True, which="both", alpha=0.3)


def draw_spectrum(sources, options) -> Figure:
    """The sensor's power spectral density before and after switch-on (Welch, dB V^2/Hz), the
    targeted modes' bands shaded and each band's reduction written above it."""
    runs = _runs(sources, "spectrum")
    fig = Figure(figsize=(11, 6), layout="constrained")
    ax = fig.subplots()
    for i, run in enumerate(runs):
        f, before, after = sensor_spectra(run)
        style = {**source_style(i), "lw": 0.9}
        colours = ("C0", "C1") if i == 0 else (f"C{2 * i}", f"C{2 * i + 1}")
        for p, colour, what in (
            (before, colours[0], "before switch-on"),
            (after, colours[1], "after switch-on"),
        ):
            if p is not None:
                keep = f > 0
                ax.plot(
                    f[keep],
                    10 * np.log10(p[keep]),
                    color=colour,
                    label=_label(run, runs, what) if len(runs) > 1 else what,
                    **style,
                )
    _mark_modes(ax, runs[0])
    _frequency_axes(ax, f, runs[0].records()[3])
    ax.set_ylabel("sensor PSD, dB (V^2/Hz)")
    apply_limits(ax, options)
    fig.suptitle(
        _title(runs, "Sensor spectrum (Welch, latter half of each span)", options), fontsize=10
    )
    place_legend(ax, fontsize=8)
    return fig


def draw_frf(sources, options) -> Figure:
    """A random run's disturbance -> sensor FRF magnitude (H1) before and after switch-on
    (thesis Fig. 6.7), each mode's peak change written above it, the rises in red."""
    runs = _runs(sources, "frf")
    fig = Figure(figsize=(11, 6), layout="constrained")
    ax = fig.subplots()
    for i, run in enumerate(runs):
        if "frf" not in run.group:
            raise StageFileError(
                f"{run.file.name}: /run holds no FRF (a sine run measures amplitudes; run a "
                "random disturbance for one, e.g. --disturbance random:0.3)"
            )
        f, h_open, h_closed = (
            np.asarray(run.item(f"frf/{k}")) for k in ("freq_hz", "open", "closed")
        )
        style = {**source_style(i), "lw": 0.9}
        colours = ("C0", "C1") if i == 0 else (f"C{2 * i}", f"C{2 * i + 1}")
        keep = f > 0
        for h, colour, what in (
            (h_open, colours[0], "open loop (before switch-on)"),
            (h_closed, colours[1], "closed loop (after)"),
        ):
            label = _label(run, runs, what) if len(runs) > 1 else what
            ax.plot(f[keep], db(h[keep]), color=colour, label=label, **style)
    where = blended_transform_factory(ax.transData, ax.transAxes)
    changes = runs[0].group.get("mode_peak_change") or {}
    modes = np.asarray(changes.get("freq_hz", ()), dtype=float)
    for fm, change in zip(modes, changes.get("change_db", ())):
        rose = change > 0.5  # more than the estimate's scatter: say it
        ax.axvline(fm, color="C3" if rose else "0.3", ls=":", lw=0.7)
        ax.text(
            fm,
            1.01,
            f"{change:+.1f} dB",
            transform=where,
            fontsize=7,
            rotation=90,
            ha="center",
            va="bottom",
            color="C3" if rose else "k",
            fontweight="bold" if rose else "normal",
        )
    _frequency_axes(ax, f, runs[0].fs)
    if modes.size:  # below half the lowest mode the few lines of H1 are noise
        ax.set_xlim(max(f[1], 0.5 * modes.min()), runs[0].fs / 2)
    ax.set_ylabel("disturbance -> sensor, dB (V/V)")
    apply_limits(ax, options)
    fig.suptitle(
        _title(runs, "Disturbance -> sensor FRF (H1; above: each mode's peak change)", options),
        fontsize=10,
    )
    place_legend(ax, fontsize=8)
    return fig
