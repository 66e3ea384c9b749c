"""The ``ppftool`` command line: the only code that parses arguments and talks to the terminal.

Each command reads its input stage file, calls one stage function, and writes the result. Errors
become one line ``Error: ...`` on stderr: exit status 2 for a bad option value (a usage error),
1 for bad data or files, 130 for Ctrl-C; ``--debug`` shows the traceback instead.

The commands live by what they work on: :mod:`ppftool.cli.plant` (model, measure, identify),
:mod:`ppftool.cli.control` (design, discretize, run), :mod:`ppftool.cli.view` (show, plot); what
they share (options, stage-file I/O, config files, messages) is in :mod:`ppftool.cli.common`, the
option values beyond typer's (units, lists, words) in :mod:`ppftool.cli.options`, and how a
command converts its values and draws its help in :mod:`ppftool.cli.command`. This module builds
the application, maps parameter names to flags and errors to exit statuses.
"""

import os
import signal
import sys
import warnings
from typing import Annotated

import typer
from typer._click.exceptions import MissingParameter, NoArgsIsHelpError

from ppftool import __version__
from ppftool.cli import control, export, imports, plant, view
from ppftool.cli.command import Command, Group
from ppftool.cli.common import reset_messages, set_invocation
from ppftool.errors import ParameterError, PpfError

__all__ = ["app", "flag_for", "main"]

app = typer.Typer(
    name="ppftool",
    help="Positive Position Feedback vibration control: model, measure, identify, design, "
    "discretize and run, passing HDF5 stage files through pipes or files.",
    cls=Group,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help (cli.command draws the panels): "[default]" is text
    context_settings={"help_option_names": ["-h", "--help"]},
)
"""The typer application; :func:`main` runs it with ppftool's error handling."""

for _command in (
    plant.model,
    plant.measure,
    plant.identify,
    control.design,
    control.discretize,
    control.run,
    view.show,
    view.plot,
):
    app.command(cls=Command)(_command)
app.add_typer(imports.app, name="import")
app.command(cls=Command)(export.export)

# Python names of parameters whose flag is not "--" + name with "-" for "_": a settings field
# or function argument named for what it holds, beside the option named for what a user types.
FLAGS = {
    "targets_hz": "--target",
    "gains": "--gain",
    "adc_range_v": "--adc-range",
    "disturbances": "--disturbance",
}
"""Parameter names whose command-line flag differs from the rule of :func:`flag_for`."""


def flag_for(parameter: str) -> str:
    """The command-line flag of a parameter named as Python spells it.

    Parameters
    ----------
    parameter : str
        A function argument or settings field, as :class:`ppftool.errors.ParameterError`
        carries it (``"zeta_f"``); a name that already starts with ``-`` is kept.

    Returns
    -------
    str
        ``"--" + parameter`` with ``-`` for ``_``, or the flag :data:`FLAGS` gives.

    Examples
    --------
    >>> flag_for("zeta_f")
    '--zeta-f'
    >>> flag_for("targets_hz")
    '--target'
    """
    if parameter.startswith("-"):
        return parameter
    return FLAGS.get(parameter, "--" + parameter.replace("_", "-"))


_debug = False


def _version(value: bool):
    if value:
        typer.echo(f"ppftool {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show tracebacks instead of one-line errors.")
    ] = False,
):
    global _debug
    _debug = _debug or debug


def _flags(command) -> set[str]:
    """Every long option of the application's commands, those of command groups
    (``import frf``) included."""
    flags = set()
    for sub in getattr(command, "commands", {}).values():
        flags |= _flags(sub)
        for param in sub.params:
            flags |= {o for o in (*param.opts, *param.secondary_opts) if o.startswith("--")}
    return flags


def _spelling(command):
    """Parameter name -> its flag, or the bare name when no command has that flag (a function's
    argument fed from a stage file, e.g. ``sign``)."""
    flags = _flags(command)

    def spell(parameter: str) -> str:
        flag = flag_for(parameter)
        return flag if flag in flags else parameter

    return spell


def _named(exc: ParameterError, command) -> str:
    """The message of ``exc`` under the flag of its parameter, the parameters it suggests
    spelled as flags too."""
    spell = _spelling(command)
    return f"{spell(exc.parameter)}: {exc.worded_message(spell)}"


def _bad_value(exc) -> str:
    """``--flag: message`` for a value an option's type refused (click words it ``Invalid value
    for '--flag': message``)."""
    flags = [o for o in getattr(exc.param, "opts", ()) if o.startswith("--")]
    if not flags or isinstance(exc, MissingParameter):
        return exc.format_message().replace("\n", " ")
    return f"{flags[0]}: {exc.message}".replace("\n", " ")


def _fail(message: str, status: int) -> None:
    sys.stderr.write(f"Error: {message}\n")
    sys.exit(status)


def main(argv: list[str] | None = None) -> None:
    """Run one ``ppftool`` command line and exit with its status (the console script's entry).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; ``None`` (the console script) reads ``sys.argv``
        and lets a closed pipe end the process quietly (``ppftool show ... | head``). Given
        arguments run in-process, as the tests and notebooks do, without touching signals.

    Raises
    ------
    SystemExit
        Always: status 0 on success, 2 for a bad option value, 1 for bad data or a failed
        stage, 4 for an unstable run, 130 on Ctrl-C. Errors are one ``Error: ...`` line on
        stderr, naming the flag (``Error: --fs: must be positive``); ``--debug`` or
        ``PPFTOOL_DEBUG=1`` re-raise them with their traceback.
    """
    global _debug
    _debug = os.environ.get("PPFTOOL_DEBUG", "") not in ("", "0")
    if argv is None and hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `ppftool show ... | head` ends quietly
    set_invocation(argv)
    reset_messages()
    command = typer.main.get_command(app)
    try:
        with warnings.catch_warnings():  # --quiet silences them for this command line only
            status = command.main(args=argv, prog_name="ppftool", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        _fail("interrupted", 130)
    except NoArgsIsHelpError as exc:  # bare `ppftool` (or `ppftool import`): its help
        sys.stdout.write(exc.format_message() + "\n")
        sys.exit(0)
    except typer.BadParameter as exc:  # a value the option's type refuses
        _fail(_bad_value(exc), exc.exit_code)
    except typer.TyperException as exc:  # usage errors: unknown option, missing value
        _fail(exc.format_message().replace("\n", " "), exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except ParameterError as exc:
        if _debug:
            raise
        _fail(_named(exc, command), 2)
    except PpfError as exc:
        if _debug:
            raise
        _fail(exc.worded(_spelling(command)), 1)
    except Exception as exc:  # a bug: still one line, with the way to see more
        if _debug:
            raise
        _fail(
            f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", 1
        )
    finally:
        set_invocation(None)
    sys.exit(status if isinstance(status, int) else 0)
