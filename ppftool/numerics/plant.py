"""The design plant: the collocated pair as a two-input System, and the one place it is assembled.

Owns :class:`Plant`, a continuous :class:`~ppftool.numerics.system.System` with inputs
``[control, disturbance]`` and the sensor as its one output, and :func:`plant_from_state_space`,
which builds it from ``/model``'s two-input or ``/identify``'s one-input state space (the
identified plant's disturbance is the control path's modal part, without feedthrough). The
design, the sampled loop and ``ppftool run`` all work on it.
"""

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import scipy.linalg

from ppftool.errors import DataError, ParameterError
from ppftool.numerics.secular import PoleChannel
from ppftool.numerics.statespace import frequency_response
from ppftool.numerics.system import System, as_system

#: The plant's port names.
PLANT_INPUTS = ("control", "disturbance")
PLANT_OUTPUTS = ("sensor",)


@dataclass(frozen=True, eq=False)
class Plant(System):
    """The collocated plant the design works on: a continuous :class:`System` with inputs
    ``[control, disturbance]`` and the sensor as its one output.

    ``A, B, C, D`` are the two-input system itself (what ``ppftool run`` simulates); the
    control -> sensor path is what the PPF loop closes, the disturbance -> sensor path what the
    optimiser's objective and the design figure measure. Build it with
    :func:`plant_from_state_space`.

    Attributes
    ----------
    A, B, C, D : ndarray
        Continuous state space, ``B`` (n, 2) and ``D`` (1, 2): columns ``[control, disturbance]``.
    separate_disturbance : bool
        False when the disturbance column is the control's without feedthrough (a plant with no
        other input, ``/identify``'s): the disturbance excites the modes as the actuator does,
        without the actuator's direct (quasi-static) strain at the sensor.

    Examples
    --------
    >>> p = plant_from_state_space(([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.0]]))
    >>> p.inputs, p.outputs, p.separate_disturbance
    (('control', 'disturbance'), ('sensor',), False)
    >>> round(p.control_dc_gain(), 12), p.B.shape
    (1.0, (2, 2))
    """

    inputs: tuple[str, ...] = PLANT_INPUTS
    outputs: tuple[str, ...] = PLANT_OUTPUTS
    separate_disturbance: bool = True

    def __post_init__(self):
        super().__post_init__()
        if self.dt is not None:
            raise DataError("a design plant is continuous (got a sampled system)")
        if self.D.shape != (1, 2):
            raise DataError(
                "a design plant has inputs [control, disturbance] and one output (got "
                f"{self.D.shape[1]} input(s) and {self.D.shape[0]} output(s))"
            )

    @cached_property
    def control_fractions(self):
        """The control -> sensor channel's partial fractions (a :class:`PoleChannel`).

        Computed once per plant (one eigen-decomposition): the loops' structured eigenvalue
        solver (:mod:`ppftool.numerics.secular`) evaluates the channel from it in O(n). None
        when ``A`` has no partial fractions (defective); the loops then use dense eigenvalues.
        """
        return PoleChannel.of_system(self.A, self.B_control, self.C, self.D[0, 0])

    @property
    def B_control(self) -> np.ndarray:
        """The control input's column of ``B``, shape (n, 1)."""
        return self.B[:, [0]]

    @property
    def D_control(self) -> np.ndarray:
        """The control -> sensor feedthrough, shape (1, 1)."""
        return self.D[:, [0]]

    @property
    def B_disturbance(self) -> np.ndarray:
        """The disturbance input's column of ``B``, shape (n, 1)."""
        return self.B[:, [1]]

    @property
    def D_disturbance(self) -> np.ndarray:
        """The disturbance -> sensor feedthrough, shape (1, 1)."""
        return self.D[:, [1]]

    def control_dc_gain(self) -> float:
        """Control -> sensor gain at s = 0, ``D - C A^-1 B`` (NaN with a pole at s = 0)."""
        try:
            return float(self.D[0, 0] - (self.C @ np.linalg.solve(self.A, self.B_control))[0, 0])
        except np.linalg.LinAlgError:
            return np.nan

    def modal_dc_gain(self) -> float:
        """The modes' share of :meth:`control_dc_gain`, ``G(0) - D``: without the feedthrough
        (which a fitted D of a non-collocated pair can make outweigh them).

        Examples
        --------
        >>> p = plant_from_state_space(([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.25]]))
        >>> round(p.modal_dc_gain(), 12)
        1.0
        """
        return self.control_dc_gain() - float(self.D[0, 0])

    def response(self, freq_hz) -> np.ndarray:
        """Control -> sensor frequency response, shape (F,)."""
        return frequency_response(self.A, self.B_control, self.C, self.D_control, freq_hz)[:, 0, 0]

    def poles(self) -> np.ndarray:
        """Open-loop eigenvalues, sorted by magnitude (then imaginary part)."""
        p = np.linalg.eigvals(self.A)
        return p[np.lexsort((p.imag, np.abs(p)))]

    def modes(self) -> np.ndarray:
        """Open-loop oscillatory poles (Im > 0), sorted by natural frequency."""
        p = self.poles()
        return p[p.imag > 0]

    def compensated(self, feedthrough: float) -> "Plant":
        """The plant a compensated controller sees: control feedthrough ``D - feedthrough``.

        The compensated controller subtracts ``feedthrough * u_held`` from every sensor sample
        (``u_held`` the control the DAC holds at the sample), so in every linear analysis it is
        the plant with its control feedthrough reduced by ``feedthrough``; the disturbance path is
        unchanged. A real constant has no imaginary part, so the compensated plant is
        negative-imaginary when the plant is.

        Examples
        --------
        >>> p = plant_from_state_space(([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.25]]))
        >>> q = p.compensated(0.25)
        >>> float(q.D[0, 0]), round(q.control_dc_gain(), 12), round(p.control_dc_gain(), 12)
        (0.0, 1.0, 1.25)
        """
        D = self.D.copy()
        D[0, 0] -= float(feedthrough)
        return replace(self, D=D)

    def frequency_scaled(self, factor: float) -> "Plant":
        """The plant with every natural frequency times ``factor``: ``G(s / factor)``.

        ``(A, B) -> factor (A, B)``: the poles scale, damping ratios and static gains stay.

        Examples
        --------
        >>> p = plant_from_state_space(([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.0]]))
        >>> q = p.frequency_scaled(1.5)
        >>> bool(np.allclose(q.poles(), 1.5 * p.poles())), round(q.control_dc_gain(), 12)
        (True, 1.0)
        """
        return replace(self, A=factor * self.A, B=factor * self.B)


def _input_column(system: System, port, parameter: str) -> int:
    """An input given by index or name, as a column index of ``system``."""
    if isinstance(port, str):
        if port in system.inputs:
            return system.inputs.index(port)
    elif isinstance(port, int | np.integer) and 0 <= port < len(system.inputs):
        return int(port)
    raise ParameterError(
        parameter, f"no input {port!r}: the system's inputs are {', '.join(system.inputs)}"
    )


def plant_from_state_space(
    system, *, control_input=None, disturbance_input=None, parameter: str = "system"
) -> Plant:
    """The design plant from a state space: the one place that assembles a :class:`Plant`.

    The disturbance is the system's other input when it has two (``/model``'s ``[control,
    disturbance]``, or the inputs so named); a one-input system (``/identify``'s) takes the
    control input's column without the feedthrough: a disturbance (a force, or a patch away from
    the sensor) drives the modes, but only the collocated actuator strains the gauge directly.
    Without that, the optimiser's objective would be ruled by PPF's lift of the feedthrough,
    ``1 / (1 - dc_loop_gain)``, which every tuning pays below its filters, rather than by the
    modes' peaks. The returned plant's ``A, B, C, D`` are the two-input system ``ppftool run``
    simulates.

    The realisation is balanced first (``scipy.linalg.matrix_balance``, a diagonal similarity):
    the transfer functions are unchanged and the eigenvalues of the loops built on it are as
    accurate as LAPACK can make them whatever the states' units.

    Parameters
    ----------
    system : System, control.StateSpace, scipy.signal system, or (A, B, C, D)
        Continuous, one output (the sensor). A :class:`Plant` is returned as it is.
    control_input : int or str, optional
        The input the actuator drives (index, or name for a named system). ``None``: the input
        named ``"control"``, else the first.
    disturbance_input : int or str, optional
        The disturbance's input. ``None``: the input named ``"disturbance"``, else the other
        input of a two-input system, else (one input) the control's modal part (its column,
        ``D = 0``). The control's own input asks for the modal part explicitly.
    parameter : str
        The caller's name for ``system`` in error messages (``"plant"``, ``"truth_plant"``).

    Returns
    -------
    Plant

    Raises
    ------
    ParameterError
        A sampled system, not one output, an unknown input, or more than two inputs without
        ``disturbance_input``.

    Examples
    --------
    >>> mode = ([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.1]])
    >>> p = plant_from_state_space(mode)  # identified: the disturbance is the modal part
    >>> p.D
    array([[0.1, 0. ]])
    >>> import control
    >>> q = plant_from_state_space(control.ss(*mode))
    >>> bool(np.allclose(q.response([1.0]), p.response([1.0])))
    True
    """
    if isinstance(system, Plant) and control_input is None and disturbance_input is None:
        return system
    s = as_system(system, parameter)
    if s.dt is not None:
        raise ParameterError(parameter, f"a design plant is continuous (got dt={s.dt})")
    if s.C.shape[0] != 1:
        raise ParameterError(
            parameter, f"a design plant has one output, the sensor (got {s.C.shape[0]})"
        )
    if control_input is None:
        control_input = PLANT_INPUTS[0] if PLANT_INPUTS[0] in s.inputs else 0
    if disturbance_input is None and PLANT_INPUTS[1] in s.inputs:
        disturbance_input = PLANT_INPUTS[1]
    u_col = _input_column(s, control_input, "control_input")
    if disturbance_input is not None:
        w_col = _input_column(s, disturbance_input, "disturbance_input")
    elif s.B.shape[1] == 1:
        w_col = u_col
    elif s.B.shape[1] == 2:
        w_col = 1 - u_col
    else:
        raise ParameterError(
            "disturbance_input",
            f"the system has {s.B.shape[1]} inputs: say which one is the disturbance",
        )
    A, B, C, D = s
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A = A * (1.0 / scale)[:, None] * scale[None, :]
    B = B / scale[:, None]
    C = C * scale[None, :]
    separate = w_col != u_col
    return Plant(
        A,
        np.hstack([B[:, [u_col]], B[:, [w_col]]]),
        C,
        np.hstack([D[:, [u_col]], D[:, [w_col]] if separate else np.zeros((1, 1))]),
        separate_disturbance=separate,
    )
