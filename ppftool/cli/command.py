"""How a ppftool command parses and shows its options: typer's command with its help in the
panels its options declare (plain text, as git and sqlite-utils print it) and its option values
converted without pydantic.

typer converts every option value through a pydantic ``TypeAdapter``; importing pydantic and
building the adapters is about half of a command's start-up. The values ppftool's options take
(text, int, float, flags, ``Literal`` words and ``parser=`` functions) need none of it:
:class:`PlainValues` converts them, and a parameter of any other type keeps typer's conversion.
"""

import signal
from typing import get_args

import typer.core
from typer import BadParameter

from ppftool.errors import ParameterError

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


CONFIG_SOURCES = "ppftool.config"
"""The key of ``ctx.meta`` under which ``--config`` records where each option it set came
from: parameter name -> ``FILE: [TABLE] KEY``."""


class PlainValues:
    """The conversion of one typer parameter's values: its ``parser``, one of its ``Literal``
    words (case-insensitive unless the option says otherwise), or text, int, float or bool.

    Errors are :class:`typer.BadParameter` with the message alone; ``main`` prints
    ``Error: --flag: message``.
    """

    TYPES = (str, int, float, bool)

    def __init__(self, descriptor):
        info = descriptor.parameter_info
        self.parser, self.choices, self.base = info.parser, descriptor.choices, _base(descriptor)
        self.case_sensitive = info.case_sensitive

    @classmethod
    def applies(cls, descriptor) -> bool:
        """Whether this conversion covers the parameter's type (else typer keeps its own)."""
        info = descriptor.parameter_info
        plain = (
            info.parser is not None
            or descriptor.choices is not None
            or _base(descriptor) in cls.TYPES
        )
        return plain and not descriptor.is_file and not descriptor.is_path

    def coerce(self, value, param, ctx):
        """``value`` (text from the command line, or a config file's value) converted."""
        if param.multiple or param.nargs == -1:
            if value is None:
                return ()
            if isinstance(value, str):
                raise BadParameter("expected a list of values", ctx=ctx, param=param)
            return [self._one(item, param, ctx) for item in value]
        return None if value is None else self._one(value, param, ctx)

    def _one(self, value, param, ctx):
        try:
            return self._convert(value)
        except ParameterError as exc:
            raise BadParameter(exc.message, ctx=ctx, param=param) from None
        except ValueError as exc:
            raise BadParameter(str(exc), ctx=ctx, param=param) from None

    def _convert(self, value):
        if self.parser is not None:
            return self.parser(value)
        if self.choices is not None:
            fold = (lambda text: text) if self.case_sensitive else str.casefold
            for choice in self.choices:
                if fold(str(choice)) == fold(str(value)):
                    return choice
            known = ", ".join(str(c) for c in self.choices)
            raise ValueError(f"must be one of {known} (got {value!r})")
        if self.base is bool:
            if isinstance(value, bool):
                return value
            raise ValueError(f"expected true or false (got {value!r})")
        # A config file's values arrive typed, the command line's as text: a boolean is no
        # number, a float (6.0 too, as on the command line) no integer. A text option takes a
        # number as its text: the stage parses it (``length = 0.5``, as ``--length 0.5``).
        if isinstance(value, bool | list | dict) or (isinstance(value, float) and self.base is int):
            raise ValueError(f"expected {_NAMES[self.base]} (got {value!r})")
        if self.base is int:
            try:
                return int(value)
            except ValueError:
                raise ValueError(f"expected an integer (got {value!r})") from None
        if self.base is float:
            try:
                return float(value)
            except ValueError:
                raise ValueError(f"expected a number (got {value!r})") from None
        return str(value)


_NAMES = {int: "an integer", float: "a number", str: "text"}


def _base(descriptor):
    """The type of one value of the parameter (a list option's item type)."""
    return get_args(descriptor.annotation)[0] if descriptor.is_list else descriptor.annotation


def _config_origin(ctx, parameter: str) -> str | None:
    """``FILE: [TABLE] KEY:`` when the option of the Python name ``parameter`` took its value
    from ``--config``'s file (not from the command line), else ``None``."""
    sources = ctx.meta.get(CONFIG_SOURCES, {})
    flag = flag_for(parameter)
    for param in ctx.command.params:
        if flag in param.opts or param.name == parameter:
            source = ctx.get_parameter_source(param.name)
            if param.name in sources and source is not None and source.name == "DEFAULT_MAP":
                return sources[param.name] + ":"
    return None


def plain_values(params) -> list:
    """``params``, each typer parameter among them given :class:`PlainValues` where it covers
    its type (typer builds its own conversion lazily, on a parameter's first value)."""
    for param in params:
        descriptor = getattr(param, "type_descriptor", None)
        unset = getattr(param, "_runtime_param", False) is None
        if unset and descriptor is not None and PlainValues.applies(descriptor):
            param._runtime_param = PlainValues(descriptor)
    return params


class Command(typer.core.TyperCommand):
    """A ppftool command: typer's, with plain value conversion and help in panels.

    The help lists the arguments, then each panel the options name (``rich_help_panel``) in
    the order they first appear, then the remaining options under "Options". Paragraphs of the
    docstring that start with ``\\b`` (the examples) are printed verbatim.
    """

    def get_params(self, ctx) -> list:
        """The parameters, converted plainly (the help option is made after ``__init__``)."""
        return plain_values(super().get_params(ctx))

    def invoke(self, ctx):
        """Run the command; a value refused that ``--config``'s file gave is reported on
        ``--config``, naming the file, its table and key, as a refused type is."""
        try:
            return super().invoke(ctx)
        except ParameterError as exc:
            origin = _config_origin(ctx, exc.parameter)
            if origin is None:
                raise
            template = exc.template[len(exc.parameter) + 2 :]
            origin = origin.replace("{", "{{").replace("}", "}}")
            raise ParameterError("config", f"{origin} {template}", **exc.hints) from None

    def format_options(self, ctx, formatter) -> None:
        """The arguments, each panel's options, then the other options, each a section."""
        arguments, panels = [], {}
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if param.param_type_name == "argument":
                arguments.append(record)
            else:
                panel = getattr(param, "rich_help_panel", None) or "Options"
                panels.setdefault(panel, []).append(record)
        general = panels.pop("Options", [])
        for title, rows in (("Arguments", arguments), *panels.items(), ("Options", general)):
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)


class Interrupted(BaseException):
    """The command was interrupted by a signal: Ctrl-C (SIGINT) or SIGTERM.

    A ``BaseException``, as ``KeyboardInterrupt`` is, so that no ``except Exception`` takes it
    and every cleanup on the way out (the temporary output files) runs. ``main`` prints
    ``Error: interrupted`` and exits with ``128 + signum``, as a shell reports a signal.

    Parameters
    ----------
    signum : int
        The signal's number.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class Group(typer.core.TyperGroup):
    """The ``ppftool`` group (and ``import``), its own options converted plainly too."""

    def get_params(self, ctx) -> list:
        """The parameters, converted plainly (typer adds the completion options late)."""
        return plain_values(super().get_params(ctx))

    def invoke(self, ctx):
        """Run the command; Ctrl-C as :class:`Interrupted` (typer would turn its
        ``KeyboardInterrupt`` into a silent exit status 130 before ``main`` could tell it)."""
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise Interrupted(signal.SIGINT) from None
