"""How a ppftool command parses and shows its options: typer's command with its help in the
panels its options declare (plain text, as git and sqlite-utils print it) and its option values
converted without pydantic.

typer converts every option value through a pydantic ``TypeAdapter``; importing pydantic and
building the adapters is about half of a command's start-up. The values ppftool's options take
(text, int, float, flags, ``Literal`` words and ``parser=`` functions) need none of it:
:class:`PlainValues` converts them, and a parameter of any other type keeps typer's conversion.
"""

from typing import get_args

import typer.core
from typer import BadParameter

from ppftool.errors import ParameterError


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
        if isinstance(value, bool) or isinstance(value, list | dict):
            raise ValueError(f"expected {_NAMES[self.base]} (got {value!r})")
        if self.base is int:
            try:  # a config file's 6.0 is 6, its 6.5 no integer (int() would truncate it)
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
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


class Group(typer.core.TyperGroup):
    """The ``ppftool`` group (and ``import``), its own options converted plainly too."""

    def get_params(self, ctx) -> list:
        """The parameters, converted plainly (typer adds the completion options late)."""
        return plain_values(super().get_params(ctx))
