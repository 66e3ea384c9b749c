"""The design figure's data: each step's root locus and the disturbance response, open and
closed, computed from a ``/design`` record (:func:`ppftool.plots.draw_design` draws it)."""

from dataclasses import dataclass

import numpy as np

from ppftool.design import filters_from_record
from ppftool.numerics.plant import plant_from_state_space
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

    ``plant`` is the design's (a :class:`~ppftool.numerics.plant.Plant` or what
    :func:`~ppftool.numerics.plant.plant_from_state_space` takes), ``record`` its ``/design``
    group (:func:`design_record`).
    """
    plant = plant_from_state_space(plant, parameter="plant")
    filters = filters_from_record(record)
    f_hi = 1.3 * max(f.freq_hz for f in filters)
    modes_hz, _ = pole_frequency_damping(plant.modes())
    f_hi = max(f_hi, 1.1 * float(modes_hz[min(len(modes_hz), 6) - 1]))
    grid = np.geomspace(0.5 * float(modes_hz[0]), f_hi, points)
    s = 2j * np.pi * grid
    both = plant.frequency_response(grid)[:, 0, :]
    K = sum(f.response(s) for f in filters)
    closed = both[:, 1] / (1 - record["sign"] * both[:, 0] * K)
    steps = tuple(record["steps"][k] for k in sorted(record["steps"], key=lambda k: int(k[4:])))
    disturbance = (
        "disturbance" if plant.separate_disturbance else "disturbance (control path's modal part)"
    )
    return DesignFigureData(steps, grid, both[:, 1], closed, disturbance)
