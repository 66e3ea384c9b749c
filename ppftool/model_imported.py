"""An imported plant as a ``/model`` group: a state space from another tool in the layout every
stage reads.

``ppftool import plant`` brings a plant from MATLAB, python-control or a modal table; this module
turns its :class:`~ppftool.numerics.system.System` into the ``/model`` record of docs/FORMAT.md
("Imported /model"): the matrices with inputs ``[control]`` or ``[control, disturbance]`` and the
sensor as the one output, and what the stages read beside them, computed from the matrices
(the oscillatory poles as the mode table, the control path's zeros, the static gains). There are
no beam parameters: the ADC board's gain, which the beam's parameters carry for a native model,
is the record's own ``adc_gain`` attribute.
"""

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.model import INPUT_NAMES, OUTPUT_NAMES
from ppftool.numerics.statespace import pole_frequency_damping, transmission_zeros, upper_half
from ppftool.numerics.system import as_system
from ppftool.units import is_finite_number

IMPORTED_LAYOUT = "imported"
"""The ``state_layout`` attribute of an imported ``/model`` (its states mean what the source's
meant)."""


def imported_model_record(system, *, adc_gain: float = 1.0) -> dict:
    """The ``/model`` group's content for a plant given as a state space.

    Parameters
    ----------
    system : System, control.StateSpace, scipy.signal system or (A, B, C, D)
        The continuous plant: inputs ``[control]`` or ``[control, disturbance]`` (DAC-side
        volts), one output, the sensor.
    adc_gain : float
        The A/D board's gain in front of the converter, stored as the ``adc_gain`` attribute that
        ``measure`` and ``run`` use (1: the sensor volts reach the converter as they are).

    Returns
    -------
    dict
        Datasets ``A, B, C, D``; ``freq_hz``, ``zeta`` and ``mode_n`` (1, 2, ...) of the
        oscillatory poles of ``A``, one per conjugate pair, by frequency; ``zeros`` (control ->
        sensor, one per pair, Im > 0, rad/s); ``dc_gain`` (one per input, NaN with a pole at
        s = 0); attributes ``input_names``, ``output_names``, ``adc_gain`` and ``state_layout``
        (``"imported"``).

    Raises
    ------
    ParameterError
        On ``system`` when it is no system, on ``adc_gain`` when it is not a positive number.
    DataError
        A sampled system, not one output, or not one or two inputs.

    Examples
    --------
    One mode at 10 Hz, damping 0.02, control input only:

    >>> w = 2 * np.pi * 10.0
    >>> record = imported_model_record(([[0, 1], [-w**2, -2 * 0.02 * w]], [[0], [w**2]],
    ...                                 [[1.0, 0]], [[0.0]]))
    >>> record["freq_hz"].round(6).tolist(), record["zeta"].round(6).tolist()
    ([10.0], [0.02])
    >>> record["input_names"], record["dc_gain"].round(12).tolist(), record["adc_gain"]
    (['control_volts'], [1.0], 1.0)
    """
    s = as_system(system, "system")
    if not (is_finite_number(adc_gain) and adc_gain > 0):
        raise ParameterError("adc_gain", f"must be a positive number (got {adc_gain!r})")
    if s.is_discrete:
        raise DataError(f"a plant for /model is continuous (got a sampled system, dt={s.dt:g} s)")
    n_outputs, n_inputs = s.D.shape
    if n_outputs != 1:
        raise DataError(f"a plant for /model has one output, the sensor (got {n_outputs})")
    if n_inputs not in (1, 2):
        raise DataError(
            f"a plant for /model has the inputs [control] or [control, disturbance] (got "
            f"{n_inputs})"
        )
    A, B, C, D = s
    freq_hz, zeta = pole_frequency_damping(upper_half(s.poles()))
    return {
        "mode_n": np.arange(1, freq_hz.size + 1),
        "freq_hz": freq_hz,
        "zeta": zeta,
        "zeros": upper_half(transmission_zeros(A, B[:, :1], C, D[:, :1])),
        "dc_gain": s.dc_gain().ravel(),
        "A": A,
        "B": B,
        "C": C,
        "D": D,
        "input_names": list(INPUT_NAMES[:n_inputs]),
        "output_names": list(OUTPUT_NAMES),
        "adc_gain": float(adc_gain),
        "state_layout": IMPORTED_LAYOUT,
    }


def is_imported_model(record: dict) -> bool:
    """Whether a ``/model`` group holds an imported plant (no beam parameters)."""
    return record.get("state_layout") == IMPORTED_LAYOUT
