"""The project's exceptions: what the command line turns into one ``Error: ...`` line.

Stage modules raise these and nothing else on bad input; ``cli`` maps ``ParameterError`` to exit
status 2 (a usage error: an option's value is wrong) and every other ``PpfError`` to status 1
(the data or a file is wrong).
"""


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
    """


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

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        self.message = message
        super().__init__(f"{parameter}: {message}")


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
