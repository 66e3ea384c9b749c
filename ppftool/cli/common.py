"""What every command shares: the input and output options, ``--config``, ``--quiet`` and
``--verbose``, stage-file I/O, the messages on stderr and the progress bar.

Commands import stage modules inside their bodies, so that ``ppftool --version`` and ``--help``
start without numpy's and numba's import time; this module imports none of them either.
"""

import sys
import tomllib
from typing import Annotated

import typer

from ppftool.cli.command import CONFIG_SOURCES
from ppftool.errors import ParameterError

InputArg = Annotated[
    str,
    typer.Argument(metavar="FILE", help="Input stage file; '-' reads stdin.", show_default=True),
]
"""The positional input stage file of a command (``-``: stdin)."""

OutputOpt = Annotated[
    str,
    typer.Option("--output", "-o", metavar="FILE", help="Output stage file; '-' writes stdout."),
]
"""The ``--output/-o`` option of a command that writes a stage file (``-``: stdout)."""

SHARED = ("ctx", "file", "config", "quiet", "verbose", "output")
"""The parameters of a command function that are no stage setting (not recorded as one)."""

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
    """Refuse, before any work is done, an ``--output`` no write could make: binary output to a
    terminal, and what :func:`check_file_option` refuses.

    Raises
    ------
    ParameterError
        When ``output`` is ``-`` and stdout is a terminal, or is empty.
    StageFileError
        As :func:`ppftool.atomic_files.check_destination`, naming the file.
    """
    if output == "-":
        if sys.stdout.isatty():
            raise ParameterError(
                "output",
                "refusing to write a binary HDF5 stage file to a terminal; "
                "use -o FILE or pipe into the next command",
            )
        return
    check_file_option(output, "output")


def check_distinct_outputs(paths: dict) -> None:
    """Refuse, before any work, two options that name one output file (``--emit-c`` as
    ``-o``): the second write would replace the first. ``paths``: parameter name -> path
    (``None`` or ``-``: not a file)."""
    import os

    from ppftool.cli.command import flag_for

    seen = {}
    for option, path in paths.items():
        if path is None or path == "-":
            continue
        real = os.path.realpath(path)  # links followed, as the writes follow them
        if real in seen:
            raise ParameterError(option, f"{path} is also the file of {flag_for(seen[real])}")
        seen[real] = option


def check_file_option(path: str | None, option: str) -> None:
    """Refuse, before any work is done, a file to write that no write could make: an empty
    name (a bad value, exit 2), a folder, in a folder that does not exist or is a file (a file
    problem, exit 1). ``None`` (the option not given) passes.

    Parameters
    ----------
    path : str or None
        The option's value.
    option : str
        The option, as :class:`ParameterError` names it (``"output"``, ``"emit_c"``).

    Raises
    ------
    ParameterError
        On ``option`` for an empty name.
    StageFileError
        As :func:`ppftool.atomic_files.check_destination`, naming the file.
    """
    if path is None:
        return
    if path == "":
        raise ParameterError(option, "expected a file name (got '')")
    from ppftool.atomic_files import check_destination

    check_destination(path)


def read_input(path: str):
    """The stage file a command reads (``-``: stdin), as a :class:`ppftool.stagefile.StageFile`."""
    from ppftool.stagefile import read_stage_file

    source = read_stage_file(path)
    stages = ", ".join(f"/{stage}" for stage in source.stages) or "no stage"
    detail(f"read {'stdin' if path == '-' else path}: {stages}")
    return source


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
    wrote(stage, output)


def wrote(stage: str, output: str) -> None:
    """``--verbose``'s line for a stage file written (``design: wrote /design to d.h5``)."""
    detail(f"wrote /{stage} to {'stdout' if output == '-' else output}")


def config_options(path: str, ctx) -> dict:
    """The options a TOML file gives the command ``ctx`` runs: its ``[COMMAND]`` table
    (``[design]``; ``[import.frf]`` for ``import frf``), or, in a file with no table at all, its
    keys; each key an option's name without its dashes (``support-stiffness = 50``).

    Parameters
    ----------
    path : str
        The TOML file.
    ctx : Context
        The command's context: its path names the table, its parameters the keys it takes.

    Returns
    -------
    dict
        Parameter name -> value, as click's ``default_map`` takes them (the command line wins).

    Raises
    ------
    ParameterError
        On ``config``, naming the file (and the key): missing, not TOML, ``[COMMAND]`` not a
        table, a key that is no option of the command, or a value the option refuses.
    """
    try:
        with open(path, "rb") as handle:  # utf-8-sig: a byte-order mark (Windows editors) is fine
            data = tomllib.loads(handle.read().decode("utf-8-sig"))
    except FileNotFoundError:
        raise ParameterError("config", f"{path}: no such file") from None
    except IsADirectoryError:
        raise ParameterError("config", f"{path} is a folder, not a TOML file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError("config", f"{path} is not valid TOML ({exc})") from None
    except OSError as exc:  # unreadable: permissions, a device, a name too long
        raise ParameterError("config", f"{path}: cannot read ({exc.strerror or exc})") from None
    names = ctx.command_path.split()[1:]  # "ppftool import frf" -> import, frf
    table = ".".join(names)
    tables = [key for key, value in data.items() if isinstance(value, dict)]
    commands = ctx.find_root().command.commands  # a table must name one (no typo passes)
    for key in tables:
        if key not in commands:
            raise ParameterError(
                "config", f"{path}: [{key}] is no ppftool command (tables: {', '.join(commands)})"
            )
    section = data
    if tables:  # one table per command; without any, the file's keys are this command's
        for name in names:
            section = section.get(name, {}) if isinstance(section, dict) else None
    if not isinstance(section, dict):
        raise ParameterError("config", f"{path}: [{table}] must be a table")
    if tables and section is data:
        return {}
    params = {}
    for param in ctx.command.params:
        if param.name in ("config", "help") or param.param_type_name != "option":
            continue
        for flag in (*param.opts, param.name):
            params[flag.lstrip("-")] = param
    options = {}
    for key, value in section.items():
        param = params.get(key, params.get(key.replace("_", "-")))
        if param is None:
            raise ParameterError(
                "config", f"{path}: [{table}] {key}: no such option of ppftool {' '.join(names)}"
            )
        if param.name in options:  # actuator-at and actuator_at: which one is meant?
            raise ParameterError("config", f"{path}: [{table}] {key}: that option is set twice")
        if param.multiple and not isinstance(value, list):
            value = [value]
        try:  # checked here, to name the file and key; click converts it again as a default
            param.process_value(ctx, value)
        except ParameterError as exc:
            raise ParameterError("config", f"{path}: [{table}] {key}: {exc.message}") from None
        except (ValueError, TypeError, typer.BadParameter) as exc:
            message = getattr(exc, "message", str(exc))
            raise ParameterError("config", f"{path}: [{table}] {key}: {message}") from None
        options[param.name] = value
        ctx.meta.setdefault(CONFIG_SOURCES, {})[param.name] = f"{path}: [{table}] {key}"
    return options


def _config(ctx: typer.Context, value: str | None) -> None:
    """``--config``'s callback (eager, so before the other options): the file's options become
    the defaults of the command's options."""
    if value is not None:
        ctx.default_map = {**(ctx.default_map or {}), **config_options(value, ctx)}


ConfigOpt = Annotated[
    str | None,
    typer.Option(
        "--config",
        metavar="FILE",
        help="TOML file of this command's options: a [COMMAND] table (e.g. [design]) whose keys "
        "are the option names; the command line wins.",
        callback=_config,
        is_eager=True,
        expose_value=False,
    ),
]
"""``--config FILE``: every command's options from a TOML file (handled by its callback)."""

_quiet = False
_verbose = False
_command = "ppftool"


def reset_messages() -> None:
    """Back to the default verbosity, before each command line (in-process runs share it)."""
    global _quiet, _verbose, _command
    _quiet = _verbose = False
    _command = "ppftool"


def _set_quiet(value: bool) -> None:
    global _quiet
    if value:
        if _verbose:
            raise ParameterError("quiet", "cannot be combined with --verbose")
        import warnings

        warnings.simplefilter("ignore")  # main restores the filters after the command
    _quiet = _quiet or value


def _set_verbose(ctx: typer.Context, value: bool) -> None:
    global _verbose, _command
    if value and _quiet:
        raise ParameterError("verbose", "cannot be combined with --quiet")
    _verbose = _verbose or value
    _command = ctx.command_path.removeprefix("ppftool ")  # "design", "import frf"


QuietOpt = Annotated[
    bool,
    typer.Option(
        "--quiet",
        "-q",
        help="No progress bar and no messages on stderr but errors.",
        callback=_set_quiet,
        expose_value=False,
    ),
]
"""``--quiet/-q`` of every command (handled by its callback)."""

VerboseOpt = Annotated[
    bool,
    typer.Option(
        "--verbose",
        "-v",
        help="Say on stderr what is read and written and the choices made.",
        callback=_set_verbose,
        expose_value=False,
    ),
]
"""``--verbose/-v`` of every command (handled by its callback)."""


def inform(line: str) -> None:
    """A message on stderr (a result, a note, a warning), unless ``--quiet``."""
    if not _quiet:
        sys.stderr.write(line + "\n")


def detail(line: str) -> None:
    """A message on stderr with ``--verbose`` only, after the command's name: what is read or
    written, a choice made (``design: read id.h5: /model, /measure, /identify``)."""
    if _verbose:
        sys.stderr.write(f"{_command}: {line}\n")


def refuse_given(ctx, names, reason: str) -> None:
    """Refuse the options among ``names`` (parameter names) that were given, on the command line
    or in ``--config``'s file, where they do not apply: ``reason`` says why (``applies to
    --method optimize only``).

    Raises
    ------
    ParameterError
        On the first such option.
    """
    for name in names:
        source = ctx.get_parameter_source(name)
        if source is not None and source.name != "DEFAULT":
            raise ParameterError(name, reason)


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

    Examples
    --------
    >>> with Progress("measure") as report:
    ...     report(0.5)
    """

    def __init__(self, label: str):
        self.label, self.enabled, self.bar, self.task = (
            label,
            not _quiet and sys.stderr.isatty(),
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
