"""The project's exceptions: what the command line turns into one ``Error: ...`` line.

Stage modules raise these and nothing else on bad input; ``cli`` maps ``ParameterError`` to exit
status 2 (a usage error: an option's value is wrong) and every other ``PpfError`` to status 1
(the data or a file is wrong).
"""


class PpfError(Exception):
    """Base class of every error ppftool reports to its user."""


class ParameterError(PpfError, ValueError):
    """A parameter (command-line option or config key) has a bad value.

    Parameters
    ----------
    option : str
        The option's name as the user types it, e.g. ``"--length"``.
    message : str
        What was expected, e.g. ``"must be positive (got -1)"``.
    """

    def __init__(self, option: str, message: str):
        self.option = option
        super().__init__(f"{option}: {message}")


class DataError(PpfError, ValueError):
    """The data cannot support the computation (NaN in an FRF, no resonance in a band, ...)."""


class StageFileError(PpfError, OSError):
    """A stage file is missing, unreadable, not a ppftool file, or lacks a needed group."""


class UnstableError(PpfError):
    """A design or a sampled loop is unstable and the user did not allow it."""
