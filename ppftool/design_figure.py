"""The design figures' data: each step's root locus and the disturbance response, open and
closed, computed from a ``/design`` record, and each mode's open- and closed-loop peak on it
(:mod:`ppftool.plotting.design` draws them)."""

from dataclasses import dataclass

import numpy as np

from ppftool.design import filters_from_record
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.spillover import MODE_WINDOW, mode_bands
from ppftool.numerics.statespace import pole_frequency_damping


@dataclass(frozen=True)
class DesignFigureData:
    """What the design figure draws: each step's locus and open vs closed-loop FRFs."""

    steps: tuple  # of dicts as in ppftool.design._step_record
    freq_hz: np.ndarray
    open_loop: np.ndarray  # disturbance -> sensor
    closed_loop: np.ndarray
    disturbance: str  # what the disturbance is, for the axis label


def design_figure_data(plant, record: dict, points: int = 3000) -> DesignFigureData:
    """Disturbance -> sensor with the loop open and closed, y = G_d d / (1 - sign G_u K).

    The grid runs from half the first mode (or below the largest amplification, when that lies
    lower) to the top of the whole-band report's band (``amplification_band_hz``, when the
    record has it), past 1.3 x the highest filter and 1.1 x the sixth mode.

    ``plant`` is the design's (a :class:`~ppftool.numerics.plant.Plant` or what
    :func:`~ppftool.numerics.plant.plant_from_state_space` takes), ``record`` its ``/design``
    group (:func:`design_record`).
    """
    plant = plant_from_state_space(plant, parameter="plant")
    filters = filters_from_record(record)
    f_hi = 1.3 * max(f.freq_hz for f in filters)
    modes_hz, _ = pole_frequency_damping(plant.modes())
    f_hi = max(f_hi, 1.1 * float(modes_hz[min(len(modes_hz), 6) - 1]))
    f_lo = 0.5 * float(modes_hz[0])
    if "amplification_band_hz" in record:
        f_hi = max(f_hi, float(record["amplification_band_hz"][1]))
    if record.get("max_amplification_hz", 0.0) > 0:
        f_lo = min(f_lo, 0.8 * float(record["max_amplification_hz"]))
    grid = np.geomspace(f_lo, f_hi, points)
    s = 2j * np.pi * grid
    both = plant.frequency_response(grid)[:, 0, :]
    K = sum(f.response(s) for f in filters)
    closed = both[:, 1] / (1 - record["sign"] * both[:, 0] * K)
    steps = tuple(record["steps"][k] for k in sorted(record["steps"], key=lambda k: int(k[4:])))
    disturbance = (
        "disturbance" if plant.separate_disturbance else "disturbance (control path's modal part)"
    )
    return DesignFigureData(steps, grid, both[:, 1], closed, disturbance)


def mode_peaks(freq_hz, response, modes_hz) -> tuple[np.ndarray, np.ndarray]:
    """Each mode's peak of ``|response|`` on ``freq_hz``, in the mode's band of the whole-band
    report (:func:`~ppftool.numerics.spillover.mode_bands`, within 1 -+ ``MODE_WINDOW`` of
    it): the peak's frequency, Hz, and ``|response|`` there (NaN for a band off the grid).

    Examples
    --------
    >>> f = np.linspace(1.0, 20.0, 191)
    >>> mode_peaks(f, 1 / (1 + (f - 10.3) ** 2), [10.0, 50.0])
    (array([10.3,  nan]), array([ 1., nan]))
    """
    modes_hz = np.asarray(modes_hz, float)
    order = np.argsort(modes_hz)
    _, lo, hi = mode_bands(modes_hz[order])
    lo = np.maximum(lo, modes_hz[order] / (1 + MODE_WINDOW))
    hi = np.minimum(hi, modes_hz[order] * (1 + MODE_WINDOW))
    at = np.full(len(modes_hz), np.nan)
    peak = np.full(len(modes_hz), np.nan)
    magnitude = np.abs(response)
    for k, lower, upper in zip(order, lo, hi):
        inside = np.flatnonzero((freq_hz >= lower) & (freq_hz <= upper))
        if len(inside):
            best = inside[np.argmax(magnitude[inside])]
            at[k], peak[k] = freq_hz[best], magnitude[best]
    return at, peak
