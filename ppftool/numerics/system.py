"""The one linear-system type of ppftool: state space, continuous or sampled, with named ports.

Every stage takes and returns :class:`System` for plants and controllers. :func:`as_system`
accepts what a user already has: a :class:`System`, a ``control.StateSpace`` (or any
python-control LTI system), a ``scipy.signal`` system (``lti``/``dlti``, state space, transfer
function or zeros-poles-gain), or the plain matrices ``(A, B, C, D)`` (and ``dt``).
"""

from dataclasses import dataclass, field

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.numerics.statespace import (
    frequency_response,
    sampled_frequency_response,
    transmission_zeros,
)


def _matrix(value) -> np.ndarray:
    return np.atleast_2d(np.asarray(value, dtype=float))


@dataclass(frozen=True, eq=False)
class System:
    """``x' = A x + B u``, ``y = C x + D u`` (continuous, ``dt is None``), or
    ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]`` sampled every ``dt`` seconds.

    The matrices are promoted to 2-D float arrays; a system without states has ``A`` of shape
    (0, 0), ``B`` (0, m) and ``C`` (p, 0). Ports are named (``inputs``, ``outputs``), by default
    ``u0, u1, ...`` and ``y0, y1, ...``. ``A, B, C, D = system`` unpacks the matrices.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices, SI units.
    dt : float, optional
        Sample time, s; ``None`` for a continuous system.
    inputs, outputs : tuple of str, optional
        Port names.

    Raises
    ------
    DataError
        When the shapes disagree or an entry is NaN or infinite.

    Examples
    --------
    >>> s = System([[-1.0]], [[1.0]], [[2.0]], [[0.0]], inputs=("force",))
    >>> s.n_states, s.inputs, s.outputs, s.is_discrete
    (1, ('force',), ('y0',), False)
    >>> A, B, C, D = s
    >>> float(s.dc_gain()[0, 0])
    2.0
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None = None
    inputs: tuple[str, ...] = field(default=())
    outputs: tuple[str, ...] = field(default=())

    def __post_init__(self):
        A, B, C, D = (_matrix(m) for m in (self.A, self.B, self.C, self.D))
        n = A.shape[0] if A.size else 0
        if not A.size:
            A = np.zeros((0, 0))
            B = np.zeros((0, D.shape[1])) if not B.size else B
            C = np.zeros((D.shape[0], 0)) if not C.size else C
        m, p = D.shape[1], D.shape[0]
        if A.shape != (n, n) or B.shape != (n, m) or C.shape != (p, n):
            raise DataError(
                f"a system with {m} input(s) and {p} output(s) needs A {n}x{n}, B {n}x{m}, "
                f"C {p}x{n}; got A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
            )
        if not all(np.all(np.isfinite(x)) for x in (A, B, C, D)):
            raise DataError("a system's matrices hold NaN or infinite entries")
        if self.dt is not None and not (np.isfinite(self.dt) and self.dt > 0):
            raise DataError(f"a sampled system's dt must be a positive time (got {self.dt})")
        inputs = tuple(self.inputs) or tuple(f"u{i}" for i in range(m))
        outputs = tuple(self.outputs) or tuple(f"y{i}" for i in range(p))
        if len(inputs) != m or len(outputs) != p:
            raise DataError(
                f"{len(inputs)} input and {len(outputs)} output names for a system with {m} "
                f"input(s) and {p} output(s)"
            )
        for name, value in zip("ABCD", (A, B, C, D)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "dt", None if self.dt is None else float(self.dt))
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "outputs", outputs)

    def __iter__(self):
        return iter((self.A, self.B, self.C, self.D))

    @property
    def n_states(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def is_discrete(self) -> bool:
        """True for a sampled system."""
        return self.dt is not None

    @property
    def fs(self) -> float:
        """Sampling frequency of a sampled system, Hz."""
        if self.dt is None:
            raise DataError("a continuous system has no sampling frequency")
        return 1.0 / self.dt

    def _index(self, port, names: tuple[str, ...], kind: str) -> int:
        if isinstance(port, int | np.integer) and not isinstance(port, bool):
            if 0 <= port < len(names):
                return int(port)
        elif port in names:
            return names.index(port)
        raise ParameterError(kind, f"no {kind} {port!r}: the system has {', '.join(names)}")

    def select(self, inputs=None, outputs=None) -> "System":
        """The subsystem from some inputs to some outputs, each given by name or index.

        Examples
        --------
        >>> s = System(np.zeros((1, 1)), [[1.0, 2.0]], [[1.0]], [[0.0, 0.5]],
        ...            inputs=("control", "disturbance"))
        >>> s.select(inputs=["disturbance"]).D
        array([[0.5]])
        """
        cols = range(len(self.inputs)) if inputs is None else inputs
        rows = range(len(self.outputs)) if outputs is None else outputs
        i = [self._index(c, self.inputs, "input") for c in cols]
        o = [self._index(r, self.outputs, "output") for r in rows]
        return System(
            self.A,
            self.B[:, i],
            self.C[o, :],
            self.D[np.ix_(o, i)],
            self.dt,
            tuple(self.inputs[k] for k in i),
            tuple(self.outputs[k] for k in o),
        )

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (rad/s for a continuous system, z for a sampled one)."""
        return np.linalg.eigvals(self.A)

    def zeros(self) -> np.ndarray:
        """Finite transmission zeros of a square system (the Rosenbrock pencil).

        Examples
        --------
        >>> s = System([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[3.0, 1.0]], [[0.0]])
        >>> np.round(s.zeros().real, 12)  # (s + 3) / (s^2 + 0.4 s + 4)
        array([-3.])
        """
        return transmission_zeros(self.A, self.B, self.C, self.D)

    def dc_gain(self) -> np.ndarray:
        """Gain at s = 0 (continuous) or z = 1 (sampled), shape (outputs, inputs).

        NaN where a pole sits at s = 0 (or z = 1)."""
        shifted = self.A if self.dt is None else self.A - np.eye(self.n_states)
        try:
            return self.D - self.C @ np.linalg.solve(shifted, self.B)
        except np.linalg.LinAlgError:
            return np.full(self.D.shape, np.nan)

    def frequency_response(self, freq_hz) -> np.ndarray:
        """Response at ``freq_hz`` (Hz), complex, shape (F, outputs, inputs).

        Continuous: ``C (j w I - A)^-1 B + D``; sampled: at ``z = exp(j w dt)``.

        Examples
        --------
        >>> s = System([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
        >>> complex(s.frequency_response([0.0])[0, 0, 0])
        (1+0j)
        """
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        if self.dt is None:
            return frequency_response(self.A, self.B, self.C, self.D, f)
        return sampled_frequency_response(self.A, self.B, self.C, self.D, f, self.dt)

    def to_control(self):
        """The system as a ``control.StateSpace`` (``dt = 0`` for a continuous one)."""
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            0 if self.dt is None else self.dt,
            inputs=list(self.inputs),
            outputs=list(self.outputs),
        )

    def to_scipy(self):
        """The system as a ``scipy.signal.StateSpace`` (``dlti`` when sampled)."""
        import scipy.signal

        if self.dt is None:
            return scipy.signal.StateSpace(self.A, self.B, self.C, self.D)
        return scipy.signal.StateSpace(self.A, self.B, self.C, self.D, dt=self.dt)


def as_system(value, parameter: str = "system", *, dt: float | None = None) -> System:
    """Any usual description of a linear system as a :class:`System`.

    Parameters
    ----------
    value : System, control.StateSpace or LTI, scipy.signal system, or (A, B, C, D[, dt])
        The system. A python-control or scipy system keeps its own ``dt`` (and, from
        python-control, its port names); transfer functions are realised in state space.
    parameter : str
        The parameter's name in error messages.
    dt : float, optional
        Sample time for plain matrices (``None``: continuous).

    Raises
    ------
    ParameterError
        When ``value`` is none of these.

    Examples
    --------
    >>> import control
    >>> s = as_system(control.tf([1.0], [1.0, 1.0]))
    >>> s.n_states, float(s.dc_gain()[0, 0])
    (1, 1.0)
    >>> as_system(([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.01)).dt
    0.01
    """
    if isinstance(value, System):
        return value
    module = type(value).__module__.split(".")[0]
    if module == "control":
        import control

        if not isinstance(value, control.StateSpace):
            value = control.ss(value)
        sampled = value.dt not in (0, None)
        if value.dt is True:
            raise ParameterError(
                parameter, "a python-control system with dt=True has no sample time"
            )
        return System(
            value.A,
            value.B,
            value.C,
            value.D,
            float(value.dt) if sampled else None,
            tuple(value.input_labels),
            tuple(value.output_labels),
        )
    if module == "scipy":
        import scipy.signal

        if isinstance(value, scipy.signal.lti | scipy.signal.dlti):
            ss = value.to_ss()
            return System(ss.A, ss.B, ss.C, ss.D, getattr(ss, "dt", None))
    if isinstance(value, tuple | list) and len(value) in (4, 5):
        matrices = value[:4]
        step = value[4] if len(value) == 5 else dt
        try:
            return System(*matrices, dt=step)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, DataError):
                raise ParameterError(parameter, str(exc)) from None
            raise ParameterError(parameter, f"cannot read (A, B, C, D): {exc}") from None
    raise ParameterError(
        parameter,
        "expected a ppftool System, a control.StateSpace, a scipy.signal system or (A, B, C, D); "
        f"got {type(value).__name__}",
    )
