"""The project's exceptions: what the command line turns into one ``Error: ...`` line.

Stage modules raise these and nothing else on bad input; ``cli`` maps ``ParameterError`` to exit
status 2 (a usage error: an option's value is wrong) and every other ``PpfError`` to status 1
(the data or a file is wrong).
"""

from typing import NamedTuple


class Hint(NamedTuple):
    """A parameter a message names, spelled as Python passes it or as the command line does.

    Examples
    --------
    >>> h = Hint("allow_unstable", python="True")
    >>> h.for_python(), h.for_command_line(lambda name: "--" + name.replace("_", "-"))
    ('allow_unstable=True', '--allow-unstable')
    """

    parameter: str
    python: str | None = None
    command_line: str | None = None

    def for_python(self) -> str:
        """``parameter`` or ``parameter=python``."""
        return self.parameter if self.python is None else f"{self.parameter}={self.python}"

    def for_command_line(self, flag_for) -> str:
        """The flag ``flag_for(parameter)`` gives, followed by ``command_line`` when set."""
        flag = flag_for(self.parameter)
        return flag if self.command_line is None else f"{flag} {self.command_line}"


class PpfError(Exception):
    """Base class of every error ppftool reports to its user.

    Examples
    --------
    >>> import ppftool
    >>> try:
    ...     ppftool.System([[float("nan")]], [[1.0]], [[1.0]], [[0.0]])
    ... except ppftool.PpfError as error:
    ...     print(type(error).__name__, error)
    DataError a system's matrices hold NaN or infinite entries

    A message that suggests a parameter names it as a ``{field}`` filled from ``hints``
    (:class:`Hint`): ``str(error)`` spells it as Python passes it, :meth:`worded` as the command
    line does.

    >>> error = UnstableError("gain margin 1.2; pass {allow}", allow=Hint("allow_unstable", "True"))
    >>> str(error), error.worded(lambda name: "--" + name.replace("_", "-"))
    ('gain margin 1.2; pass allow_unstable=True', 'gain margin 1.2; pass --allow-unstable')
    """

    def __init__(self, message: str = "", **hints: Hint):
        self.template = message
        self.hints = hints
        spelled = {k: h.for_python() for k, h in hints.items()}
        super().__init__(message.format(**spelled) if hints else message)

    def worded(self, flag_for) -> str:
        """The message with each parameter it names spelled by ``flag_for`` (name -> flag)."""
        if not self.hints:
            return str(self)
        return self.template.format(
            **{k: h.for_command_line(flag_for) for k, h in self.hints.items()}
        )


class ParameterError(PpfError, ValueError):
    """A parameter (function argument, settings field, config key) has a bad value.

    Raised with the parameter's Python name, as the function or settings class spells it
    (``"fs"``, ``"zeta_f"``); the command line shows the flag instead (``--fs``, ``--zeta-f``;
    :func:`ppftool.cli.flag_for`).

    Parameters
    ----------
    parameter : str
        The parameter's name, e.g. ``"length"``.
    message : str
        What was expected, e.g. ``"must be positive (got -1)"``.

    Examples
    --------
    >>> str(ParameterError("fs", "must be positive (got -1)"))
    'fs: must be positive (got -1)'
    """

    def __init__(self, parameter: str, message: str, **hints: Hint):
        self.parameter = parameter
        super().__init__(f"{parameter}: {message}", **hints)
        self.message = str(self)[len(parameter) + 2 :]

    def worded_message(self, flag_for) -> str:
        """:attr:`message` with the parameters it suggests spelled by ``flag_for``."""
        return self.worded(flag_for)[len(self.parameter) + 2 :]


class DataError(PpfError, ValueError):
    """The data cannot support the computation (NaN in an FRF, no resonance in a band, ...).

    Examples
    --------
    >>> issubclass(DataError, ValueError), issubclass(DataError, PpfError)
    (True, True)
    """


class StageFileError(PpfError, OSError):
    """A stage file is missing, unreadable, not a ppftool file, or lacks a needed group.

    Examples
    --------
    >>> from ppftool.stagefile import read_stage_file
    >>> try:
    ...     read_stage_file("/nonexistent/beam.h5")
    ... except StageFileError as error:
    ...     print("cannot read" if "beam.h5" in str(error) else error)
    cannot read
    """


class UnstableError(PpfError):
    """A design or a sampled loop is unstable and the user did not allow it.

    The command line exits 1 with its message, which names the option that allows it.

    Examples
    --------
    >>> issubclass(UnstableError, PpfError), issubclass(UnstableError, ValueError)
    (True, False)
    """


class HarmfulDesignError(PpfError):
    """A design would harm the structure and the user did not allow it.

    A targeted mode ends less damped or its peak is not reduced, the amplification exceeds the
    limit asked for, or the plant is not negative-imaginary (so the certificate does not hold).
    The command line exits 1 with its message, which names the mode and the option.

    Examples
    --------
    >>> issubclass(HarmfulDesignError, PpfError), issubclass(HarmfulDesignError, UnstableError)
    (True, False)
    """


def require_instance(value, kind: type, parameter: str):
    """``value`` when it is a ``kind``; otherwise a :class:`ParameterError` naming ``parameter``.

    Examples
    --------
    >>> require_instance(3, int, "modes")
    3
    >>> require_instance("x", int, "modes")
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: modes: expected int (got str 'x')
    """
    if not isinstance(value, kind):
        raise ParameterError(
            parameter, f"expected {kind.__name__} (got {type(value).__name__} {value!r:.40})"
        )
    return value
