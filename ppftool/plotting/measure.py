"""The ``/measure`` stage's figure: ``frf``, the measured FRF's magnitude, phase and coherence
(thesis Fig. 5.5), with the model's FRF on the same lines (``--with-model``, Fig. 5.7), for the
file and each ``--overlay``."""

import numpy as np
from matplotlib.figure import Figure

from ppftool.plotting.common import (
    apply_limits,
    line_label,
    phase_axis,
    phase_deg,
    phase_line,
    place_legend,
    plain_log_ticks,
    source_style,
)
from ppftool.units import db

_NEEDS = "plot of /measure"


def draw_frf(sources, options) -> Figure:
    """Measured FRF magnitude, phase and coherence; with ``options.with_model`` the FRF of
    each file's ``/model`` on the same lines.

    Parameters
    ----------
    sources : list of ppftool.plotting.Source
        The file asked for, then each ``--overlay`` file (dashed, dotted, ...).
    options : ppftool.plotting.PlotOptions
        ``with_model``, ``unwrap`` (phase wrapped about the DC phase by default), ``xlim`` (Hz),
        ``ylim`` (dB), ``title``.

    Raises
    ------
    StageFileError
        Naming the file, with ``with_model``, when a file holds no ``/model``.
    """
    fig = Figure(figsize=(10, 8), layout="constrained")
    mag, phase, coh = fig.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1.3])
    given, reference = [], None
    span = [np.inf, 0.0]
    for i, source in enumerate(sources):
        freq_hz, H, coherence = source.file.items("measure", ("freq_hz", "H", "coherence"), _NEEDS)
        record = source.file.groups["measure"]
        model_H = None
        if options.with_model:
            truth = source.file.system("model", "plot --with-model")
            model_H = truth.frequency_response(freq_hz)[:, 0, 0]
        span = [min(span[0], freq_hz[0]), max(span[1], freq_hz[-1])]
        style = {"lw": 0.8, **source_style(i)}
        measured = f"measured ({record.get('estimator', 'H1')})"
        mag.semilogx(freq_hz, db(H), color="C0", label=line_label(measured, sources, i), **style)
        reference = H if reference is None else reference  # one wrap for every file
        drawn = phase_line(phase_deg(H, options.unwrap, reference=reference))
        phase.semilogx(freq_hz, drawn, color="C0", **style)
        if model_H is not None:
            label = line_label("model (/model)", sources, i)
            # dashed on one file's figure, where it would hide the measured line it matches
            model_style = {**style, "ls": "--"} if len(sources) == 1 else style
            mag.semilogx(freq_hz, db(model_H), color="C1", label=label, **model_style)
            drawn = phase_line(phase_deg(model_H, options.unwrap, reference=reference))
            phase.semilogx(freq_hz, drawn, color="C1", **model_style)
        # one coherence line per file: labelled (for the legend) only when there are several
        label = line_label("coherence", sources, i) if len(sources) > 1 else None
        coh.semilogx(freq_hz, coherence, color="C2", label=label, **style)
        given.append(bool(record.get("coherence_given", True)))
    mag.set_ylabel("magnitude, dB (V/V)")
    phase_axis(phase, options.unwrap)
    coh.set_ylabel("coherence (0 to 1)" if all(given) else "coherence\n(not in the file)")
    coh.set_ylim(0, 1.05)
    coh.set_xlabel("frequency, Hz")
    mag.set_xlim(max(span[0], 1.0), span[1])  # below 1 Hz: a few lines of the static gain
    for ax in (mag, phase, coh):
        ax.grid(True, which="both", alpha=0.3)
        plain_log_ticks(ax.xaxis)
    mag.set_title(options.title or _title(sources[0].file.groups["measure"]))
    apply_limits(mag, options)
    place_legend(mag)
    if len(sources) > 1:
        place_legend(coh)
    return fig


def _title(record) -> str:
    """What was measured and how: the estimator, the averages and the window, when known."""
    known = {k: record.get(k) for k in ("estimator", "n_averages", "window")}  # None: not known
    how = [known["estimator"]] if known["estimator"] else []
    if known["n_averages"]:
        how.append(f"{int(known['n_averages'])} averages")
    if known["window"]:
        how.append(f"{known['window']} window")
    detail = f" ({', '.join(how)})" if how else ""
    return f"Drive-point FRF, control patch -> strain bridge{detail}"
