"""The ``/model/update`` figure (``plot --kind update``): the measured FRF (``/measure``), or the
measured frequencies without one, against the nominal (start) and the updated model's control
-> sensor FRF; below, each measured mode's frequency error before and after the update, with
its measured standard deviation."""

import json

import numpy as np
from matplotlib.figure import Figure

from ppftool.model import BeamParameters, build_model, group_figure_data
from ppftool.plotting.common import (
    apply_limits,
    line_label,
    place_legend,
    plain_log_ticks,
    source_style,
)
from ppftool.units import db
from ppftool.update_parameters import with_values

NEEDED = "plot --kind update"
MEASURED, NOMINAL, UPDATED = "C0", "C7", "C3"


def _nominal_response(group: dict, freq_hz) -> np.ndarray:
    """The start model's control -> sensor FRF: ``/model``'s parameters with the fitted ones
    back at their values before the update."""
    stored = json.loads(group["parameters"])
    stored["zeta"] = tuple(np.atleast_1d(stored["zeta"]).tolist())
    update = group["update"]
    params = with_values(BeamParameters(**stored), update["names"].tolist(), update["before"])
    return build_model(params).frf(freq_hz)[:, 0]


def draw_update(sources, options) -> Figure:
    """Measured against nominal and updated FRF (magnitude, the measured modes marked), and
    each measured mode's frequency error, nominal and updated, in percent. ``options.xlim/ylim``:
    the magnitude's axes (Hz, dB); overlays draw in their own line style."""
    fig = Figure(figsize=(11, 8), layout="constrained")
    mag, error = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1.6])
    for i, source in enumerate(sources):
        file = source.file
        group = file.require("model", NEEDED)
        update = file.item("model", "update", NEEDED)
        style = source_style(i)
        if "measure" in file.groups:
            freq_hz, H = file.items("measure", ("freq_hz", "H"), NEEDED)
            modes = update["modes"]["measured_hz"]
            band = (freq_hz >= 0.5 * modes.min()) & (freq_hz <= 1.15 * modes.max())
            freq_hz, H = freq_hz[band], H[band]
            mag.semilogx(
                freq_hz,
                db(H),
                color=MEASURED,
                lw=1.6,
                alpha=0.55,
                label=line_label("measured", sources, i),
                **style,
            )
        else:
            freq_hz = group_figure_data(group, points=1500).freq_hz
        updated = file.system("model", NEEDED).frequency_response(freq_hz)[:, 0, 0]
        nominal = _nominal_response(group, freq_hz)
        mag.semilogx(
            freq_hz, db(nominal), color=NOMINAL, lw=0.9, label=line_label("nominal", sources, i),
            **style,
        )  # fmt: skip
        mag.semilogx(
            freq_hz, db(updated), color=UPDATED, lw=0.9, label=line_label("updated", sources, i),
            **style,
        )  # fmt: skip
        _mode_errors(error, update["modes"], sources, i)
        if i == 0:
            for f in update["modes"]["measured_hz"]:
                mag.axvline(f, color="0.85", lw=0.6, zorder=0)
    mag.set_ylabel("magnitude, dB (V/V)")
    error.axhline(0, color="k", lw=0.8)
    error.set_ylabel("frequency error, %\nmodel / measured - 1")
    error.set_xlabel("frequency, Hz")
    for ax in (mag, error):
        ax.grid(True, which="both", alpha=0.3)
        plain_log_ticks(ax.xaxis)
    place_legend(mag, fontsize=8)
    place_legend(error, fontsize=8)
    apply_limits(mag, options)
    update = sources[0].file.groups["model"]["update"]
    names = ", ".join(update["names"].tolist())
    default = (
        f"Model updated to the measured modes ({names}): chi-square "
        f"{float(update['chi_square']):.4g} ({sources[0].label})"
    )
    mag.set_title(options.title if options.title is not None else default, fontsize=11)
    return fig


def _mode_errors(ax, modes: dict, sources, i: int) -> None:
    """Each paired mode's error before and after, in percent, with the measured standard
    deviation as the after-error's bar."""
    paired = np.asarray(modes["model_mode"]) > 0
    measured = modes["measured_hz"][paired]
    before = 100 * (modes["nominal_hz"][paired] / measured - 1)
    after = 100 * (modes["updated_hz"][paired] / measured - 1)
    spread = 100 * modes["measured_std_hz"][paired] / measured
    marker = ("o", "^", "v", "D")[i % 4]  # markers, not line styles: the points stand alone
    ax.plot(
        measured, before, marker, ls="none", color=NOMINAL, mfc="none",
        label=line_label("nominal", sources, i),
    )  # fmt: skip
    ax.errorbar(
        measured, after, yerr=spread, fmt=marker, color=UPDATED, ms=4, capsize=2,
        label=line_label("updated (+- measured std)", sources, i),
    )  # fmt: skip
