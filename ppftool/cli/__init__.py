"""The ``ppftool`` command line: the only code that parses arguments and talks to the terminal.

Each command reads its input stage file, calls one stage function, and writes the result. Errors
become one line ``Error: ...`` on stderr: exit status 2 for a bad option value (a usage error),
1 for bad data or files, 130 for Ctrl-C and 143 for SIGTERM (``Error: interrupted``); ``--debug``
shows the traceback instead.

The commands live by what they work on: :mod:`ppftool.cli.plant` (model, measure, identify),
:mod:`ppftool.cli.control` (design, discretize, run), :mod:`ppftool.cli.view` (show, plot); what
they share (options, stage-file I/O, config files, messages) is in :mod:`ppftool.cli.common`, the
option values beyond typer's (units, lists, words) in :mod:`ppftool.cli.options`, and how a
command converts its values, draws its help and spells a parameter as its flag (:func:`flag_for`)
in :mod:`ppftool.cli.command`. This module builds the application and maps errors to exit
statuses.
"""

import os
import signal
import sys
import warnings
from typing import Annotated

import typer
from typer._click.exceptions import MissingParameter, NoArgsIsHelpError

from ppftool import __version__
from ppftool.cli import control, export, imports, plant, update, view
from ppftool.cli.command import FLAGS, Command, Group, Interrupted, flag_for
from ppftool.cli.common import reset_messages, set_invocation
from ppftool.errors import ParameterError, PpfError

__all__ = ["FLAGS", "app", "flag_for", "main"]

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
    update.update,
    control.design,
    control.discretize,
    control.run,
    view.show,
    view.plot,
):
    app.command(cls=Command)(_command)
app.add_typer(imports.app, name="import")
app.command(cls=Command)(export.export)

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
    one_line = message.replace("\r", "\\r").replace("\n", "\\n")  # a path may hold a newline
    sys.stderr.write(f"Error: {one_line}\n")
    sys.exit(status)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A library's warning as one line on stderr, without the source line (``--debug`` shows
    Python's own form)."""
    text = str(message).replace("\n", " ")
    sys.stderr.write(f"ppftool: warning: {category.__name__}: {text}\n")


def _system_error(exc: OSError) -> str:
    """One line for an operating-system error: the file it names and what the system said
    (``out.h5: File name too long``), or, for a standard stream, which one (``No space left on
    device`` writing stdout)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.filename is not None:
        return f"{exc.filename}: {reason}"
    return f"cannot read the input or write the output ({reason})"


STOPPING_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name)
)
"""The signals that end a command with ``Error: interrupted``, its temporary files removed."""


_stopping: int | None = None


def _interrupt(signum, frame) -> None:
    """The handler of :data:`STOPPING_SIGNALS` in the console script: the first one ends the
    command (:class:`Interrupted`); later ones are ignored, so that the cleanup it starts runs
    to its end."""
    global _stopping
    if _stopping is None:
        _stopping = signum
        raise Interrupted(signum)


def _unraisable(unraisable) -> None:
    """``sys.unraisablehook``: an :class:`Interrupted` that the signal raised inside a finalizer
    (a weak reference's callback, a ``__del__``), where Python prints and drops it, is sent again
    a moment later, to land in the command's own code; any other goes to Python's hook."""
    global _stopping
    if not isinstance(unraisable.exc_value, Interrupted):
        sys.__unraisablehook__(unraisable)
        return
    import threading

    _stopping = None
    again = threading.Timer(0.01, signal.raise_signal, (unraisable.exc_value.signum,))
    again.daemon = True
    again.start()


def _handle_signals() -> None:
    """The console script's signals: a closed pipe ends the process quietly (``ppftool show
    ... | head``: status 141 in the shell), SIGINT and SIGTERM raise :class:`Interrupted`."""
    global _stopping
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    _stopping = None
    sys.unraisablehook = _unraisable
    for stopping in STOPPING_SIGNALS:
        if signal.getsignal(stopping) is not signal.SIG_IGN:  # nohup's choice stands
            signal.signal(stopping, _interrupt)


def main(argv: list[str] | None = None) -> None:
    """Run one ``ppftool`` command line and exit with its status (the console script's entry).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; ``None`` (the console script) reads ``sys.argv``
        and handles signals: a closed pipe ends the process quietly (``ppftool show ... |
        head``), SIGINT and SIGTERM end the command with ``Error: interrupted``. Given
        arguments run in-process, as the tests and notebooks do, without touching signals
        (Ctrl-C still ends the command as SIGINT does).

    Raises
    ------
    SystemExit
        Always: status 0 on success, 2 for a bad option value, 1 for bad data or a failed
        stage, 4 for an unstable run, 130 on Ctrl-C (SIGINT), 143 on SIGTERM; the temporary
        output files are removed first. Errors are one ``Error: ...`` line on
        stderr, naming the flag (``Error: --fs: must be positive``); ``--debug`` or
        ``PPFTOOL_DEBUG=1`` re-raise them with their traceback.
    """
    global _debug, _stopping
    _debug = os.environ.get("PPFTOOL_DEBUG", "") not in ("", "0")
    if argv is None:
        _handle_signals()
    set_invocation(argv)
    reset_messages()
    command = typer.main.get_command(app)
    try:
        with warnings.catch_warnings():  # --quiet silences them for this command line only
            if not _debug:
                warnings.showwarning = _one_line_warning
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
        _fail("interrupted", 128 + signal.SIGINT)
    except Interrupted as exc:
        _fail("interrupted", 128 + exc.signum)
    except ParameterError as exc:
        if _debug:
            raise
        _fail(_named(exc, command), 2)
    except PpfError as exc:
        if _debug:
            raise
        _fail(exc.worded(_spelling(command)), 1)
    except OSError as exc:  # the system refused a read or write the checks could not foresee
        if _debug:
            raise
        _fail(_system_error(exc), 1)
    except Exception as exc:  # a bug: still one line, with the way to see more
        if _debug:
            raise
        _fail(
            f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", 1
        )
    finally:
        set_invocation(None)
        _stopping = _stopping or 0  # the command is over: a signal now changes nothing
    sys.exit(status if isinstance(status, int) else 0)
