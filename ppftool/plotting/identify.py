"""The ``/identify`` figure (``frf``): the measured FRF against the identified model's in the
fitted band, the identified poles (x) and zeros (o) marked on the model's magnitude at
``|s| / 2 pi``, the phase, and the fit's error ``20 log10 |H_fit / H|`` with each mode's band
(``/identify/modes``) shaded.
"""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ppftool.plotting.common import apply_limits, phase_deg, place_legend, source_style
from ppftool.units import db

NEEDED = "plot of /identify"
MEASURED, FITTED, POLE, ZERO = "C0", "C1", "C3", "C2"


def _on_curve(freq_hz, magnitude_db, at_hz):
    """``magnitude_db`` at the frequencies ``at_hz`` inside ``freq_hz``'s span (log-linear
    interpolation), with those frequencies."""
    at_hz = np.asarray(at_hz, float)
    at_hz = at_hz[(at_hz >= freq_hz[0]) & (at_hz <= freq_hz[-1])]
    return at_hz, np.interp(np.log(at_hz), np.log(freq_hz), magnitude_db)


def _error_limit(error_db) -> float:
    """A symmetric limit for the error axis: the 99.5th percentile of ``|error|`` with a
    margin, so one noisy line at an anti-resonance does not flatten the rest."""
    return max(0.2, 1.4 * float(np.percentile(np.abs(error_db), 99.5)))


def draw_frf(sources, options) -> Figure:
    """Measured against identified FRF in the fitted band (magnitude with the poles and zeros
    marked, phase, and the fit's error in dB with the mode bands). ``options.xlim/ylim``: the
    magnitude's axes (Hz, dB); overlays draw their measured and identified lines on the same
    axes in their own line style, their poles and zeros on their own model's curve."""
    fig = Figure(figsize=(11, 9), layout="constrained")
    mag, phase, error = fig.subplots(3, 1, sharex=True, height_ratios=[3, 1.6, 1.3])
    limit = 0.0
    for i, source in enumerate(sources):
        file = source.file
        freq_hz, H = file.items("measure", ("freq_hz", "H"), NEEDED)
        H_fit, poles, zeros, fmin, fmax = file.items(
            "identify", ("H_fit", "poles", "zeros", "fmin", "fmax"), NEEDED
        )
        band = (freq_hz >= fmin) & (freq_hz <= fmax) & (freq_hz > 0)
        f, h, h_fit = freq_hz[band], H[band], H_fit[band]
        suffix = f" ({source.label})" if len(sources) > 1 else ""
        style = source_style(i)
        fit_db = db(h_fit)
        mag.semilogx(
            f, db(h), color=MEASURED, lw=1.6, alpha=0.55, label=f"measured{suffix}", **style
        )
        mag.semilogx(f, fit_db, color=FITTED, lw=0.9, label=f"identified model{suffix}", **style)
        hidden = "_" if i else ""  # poles and zeros once in the legend: each on its file's curve
        at, level = _on_curve(f, fit_db, np.abs(poles) / (2 * np.pi))
        mag.plot(at, level, "x", color=POLE, ms=8, mew=1.8, label=f"{hidden}poles")
        at, level = _on_curve(f, fit_db, np.abs(zeros) / (2 * np.pi))
        mag.plot(at, level, "o", mfc="none", color=ZERO, ms=7, mew=1.4, label=f"{hidden}zeros")
        phase.semilogx(
            f,
            phase_deg(h, options.unwrap, reference=h),
            color=MEASURED,
            lw=1.6,
            alpha=0.55,
            **style,
        )
        phase.semilogx(
            f, phase_deg(h_fit, options.unwrap, reference=h), color=FITTED, lw=0.9, **style
        )
        error_db = db(h_fit / h)
        error.semilogx(f, error_db, color=FITTED, lw=0.7, **style)
        limit = max(limit, _error_limit(error_db))
    _shade_mode_bands(error, sources[0].file.groups["identify"])
    error.axhline(0, color="k", lw=0.8)
    error.set_ylim(-limit, limit)
    error.set_ylabel("fit error, dB\n20 log10 |H_fit / H|")
    error.set_xlabel("frequency, Hz")
    mag.set_ylabel("magnitude, dB (V/V)")
    phase.set_ylabel("phase, degrees")
    if not options.unwrap:  # wrapped: ticks every 90 (or 45) degrees, the data's own range kept
        lo, hi = phase.get_ylim()
        phase.set_yticks(np.arange(-360, 361, 90 if hi - lo > 180 else 45))
        phase.set_ylim(lo, hi)
    for ax in (mag, phase, error):
        ax.grid(True, which="both", alpha=0.3)
    handles, _ = mag.get_legend_handles_labels()
    handles += [Line2D([], [], color="0.8", lw=6, label="mode bands (fit error panel)")]
    place_legend(mag, handles=handles, fontsize=8)
    apply_limits(mag, options)
    record = sources[0].file.groups["identify"]
    default = (
        f"Identified model ({len(record['poles'])} modes) against the measured FRF: fit error "
        f"{float(record['fit_error_db']):.3f} dB (coherence-weighted RMS, {sources[0].label})"
    )
    fig.suptitle(options.title if options.title is not None else default, fontsize=11)
    return fig


def _shade_mode_bands(ax, record) -> None:
    """Each identified mode's band (where it was found and first fitted), alternately shaded,
    with the final fit's error there (``band_fit_error_db``, dB) at the top."""
    modes = record.get("modes")
    if modes is None:
        return
    for k, (lo, hi) in enumerate(zip(modes["band_lo_hz"], modes["band_hi_hz"])):
        ax.axvspan(lo, hi, color="0.8" if k % 2 == 0 else "0.9", lw=0, zorder=0)
        if "band_fit_error_db" in modes:  # alternately high and low: neighbours do not overlap
            ax.text(
                np.sqrt(lo * hi),
                0.97 - 0.12 * (k % 2),
                f"{modes['band_fit_error_db'][k]:.2f}",
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="top",
                fontsize=7,
                color="0.3",
            )
