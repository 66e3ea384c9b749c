"""What every command shares: the input and output options, stage-file I/O, config files, the
progress bar and the small parsers of option text.

Commands import stage modules inside their bodies, so that ``ppftool --version`` and ``--help``
start without numpy's and numba's import time; this module imports none of them either.
"""

import sys
import tomllib
from typing import Annotated

import typer

from ppftool.errors import ParameterError

InputArg = Annotated[
    str, typer.Argument(help="Input stage file; '-' reads stdin.", show_default=True)
]
"""The positional input stage file of a command (``-``: stdin)."""

OutputOpt = Annotated[
    str, typer.Option("--output", "-o", help="Output stage file; '-' writes stdout.")
]
"""The ``--output/-o`` option of a command that writes a stage file (``-``: stdout)."""

_invocation: list[str] | None = None


def set_invocation(argv: list[str] | None) -> None:
    """Remember the arguments of this command line, for the provenance of what it writes.

    Parameters
    ----------
    argv : list of str or None
        The arguments after the program name; ``None``: the process's ``sys.argv[1:]``.
    """
    global _invocation
    _invocation = None if argv is None else [str(arg) for arg in argv]


def command_line() -> list[str]:
    """The command line being run, as stored in a stage file's ``command`` attribute.

    Examples
    --------
    >>> set_invocation(["model", "--modes", "8"])
    >>> command_line()
    ['ppftool', 'model', '--modes', '8']
    >>> set_invocation(None)
    """
    return ["ppftool", *(sys.argv[1:] if _invocation is None else _invocation)]


def check_output(output: str) -> None:
    """Refuse binary output to a terminal before any work is done.

    Raises
    ------
    ParameterError
        When ``output`` is ``-`` and stdout is a terminal.
    """
    if output == "-" and sys.stdout.isatty():
        raise ParameterError(
            "output",
            "refusing to write a binary HDF5 stage file to a terminal; "
            "use -o FILE or pipe into the next command",
        )


def read_input(path: str):
    """The stage file a command reads (``-``: stdin), as a :class:`ppftool.stagefile.StageFile`."""
    from ppftool.stagefile import read_stage_file

    return read_stage_file(path)


def write_stage(source, stage: str, content: dict, parameters: dict, output: str) -> None:
    """Write ``source`` with the group ``stage`` added (or replaced) to ``output``.

    Parameters
    ----------
    source : StageFile
        The input stage file (a new, empty one for ``model``).
    stage : str
        The group's name, the command's name.
    content : dict
        The stage's record (datasets, attributes, subgroups).
    parameters : dict
        The settings used, stored as JSON with the command line and the input's checksum.
    output : str
        The file to write; ``-`` writes stdout.
    """
    from ppftool.stagefile import with_stage, write_stage_file

    write_stage_file(with_stage(source, stage, content, parameters, command_line()), output)


def load_config(path: str | None, table: str) -> dict:
    """Options from a TOML file: the keys of its ``[table]`` (or its top level), spelt as the
    command's options (``support-stiffness = 50``).

    Parameters
    ----------
    path : str or None
        The TOML file; ``None`` gives no options.
    table : str
        The table to read, the command's name.

    Raises
    ------
    ParameterError
        On ``config`` when the file is missing, not TOML, or ``[table]`` is not a table.
    """
    if path is None:
        return {}
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError("config", f"{path}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError("config", f"{path} is not valid TOML ({exc})") from None
    section = data.get(table, data)
    if not isinstance(section, dict):
        raise ParameterError("config", f"{path}: [{table}] must be a table")
    return {k: v for k, v in section.items() if not isinstance(v, dict)}


def stage_plant(source, stage: str, needed_by: str):
    """The design plant (:func:`ppftool.numerics.plant.plant_from_state_space`) of the group
    ``stage``: ``/model``'s inputs [control, disturbance] or [control], ``/identify``'s control.

    Raises
    ------
    StageFileError
        Naming the group or the matrix the file lacks.
    DataError
        Naming the file and the group when the matrices are no design plant (sampled, not one
        output, more than two inputs).
    """
    from ppftool.errors import DataError
    from ppftool.numerics.plant import plant_from_state_space

    system = source.system(stage, needed_by)
    try:
        return plant_from_state_space(system)
    except ParameterError as exc:
        raise DataError(f"{source.name}: /{stage} is no design plant: {exc.message}") from None


def design_plant(source, plant: str):
    """The plant a design works on: the identified one or the model.

    ``/model``'s disturbance is its second input; a model with the control input alone (an
    imported plant) takes the control path's modal part, as the identified plant does.

    Parameters
    ----------
    source : StageFile
        The stage file holding ``/identify`` or ``/model``.
    plant : {"identified", "model"}
        Which plant.

    Raises
    ------
    ParameterError
        On ``plant`` for another name; :class:`ppftool.errors.StageFileError` when the group or
        one of its matrices is missing.
    """
    if plant == "model":
        return stage_plant(source, "model", "design --plant model")
    if plant == "identified":
        return stage_plant(source, "identify", "design")
    raise ParameterError("plant", f"must be identified or model (got {plant!r})")


class Progress:
    """A progress bar on stderr once a run has taken a second, on a terminal only (never when
    stderr is piped or with --quiet). The context yields the callback a stage function calls
    with the fraction done.

    Parameters
    ----------
    label : str
        The bar's label, the command's name.
    quiet : bool
        No bar at all.

    Examples
    --------
    >>> with Progress("measure", quiet=True) as report:
    ...     report(0.5)
    """

    def __init__(self, label: str, quiet: bool):
        self.label, self.enabled, self.bar, self.task = (
            label,
            not quiet and sys.stderr.isatty(),
            None,
            None,
        )

    def __enter__(self):
        import time

        if not self.enabled:
            return lambda fraction: None
        start = time.monotonic()

        def report(fraction: float) -> None:
            if self.bar is None and time.monotonic() - start > 1.0:
                from rich.console import Console
                from rich.progress import Progress

                self.bar = Progress(console=Console(stderr=True), transient=True)
                self.bar.start()
                self.task = self.bar.add_task(self.label, total=1.0)
            if self.bar is not None:
                self.bar.update(self.task, completed=fraction)

        return report

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False
