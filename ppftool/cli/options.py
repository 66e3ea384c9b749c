"""The values the commands' options take beyond typer's own: physical quantities with unit
suffixes, lists of numbers given repeated or comma-separated, words with aliases, and a number or
a word; each a parser for ``typer.Option(parser=...)`` with the completion of its words.

Parsers raise ``ValueError`` with the message alone; :mod:`ppftool.cli.command` makes it the
option's error, which ``main`` prints after the flag (``Error: --fs: expected a frequency ...``).
Fixed sets of words are ``Literal`` annotations, which typer shows in help and completes itself.
"""

from typing import Literal

import typer

from ppftool.errors import ParameterError
from ppftool.units import UNITS, parse_quantity

METAVARS = {
    "length": "LENGTH",
    "pressure": "PA",
    "density": "KG/M^3",
    "frequency": "HZ",
    "voltage": "V",
    "time": "S",
    "stiffness": "N/M",
    "mass": "KG",
}
"""Quantity -> the metavar of its options in help."""


def _quantity(value, kind: str, finite: bool = True) -> float:
    try:
        return parse_quantity(value, "value", kind, finite=finite)
    except ParameterError as exc:
        raise ValueError(exc.message) from None


def quantity(kind: str, help: str, **option) -> typer.models.OptionInfo:
    """An option holding a physical quantity (a key of :data:`ppftool.units.UNITS`): a number in
    SI units or one with a unit suffix (``2.5kHz``), its value in SI units.

    ``help`` is followed by the units the option takes; ``option`` goes to ``typer.Option``.
    """
    return typer.Option(
        parser=lambda value: _quantity(value, kind),
        metavar=METAVARS[kind],
        help=f"{help} Units: {', '.join(UNITS[kind])}.",
        **option,
    )


def quantity_or_word(kind: str, words: dict, help: str, **option) -> typer.models.OptionInfo:
    """An option holding a quantity or one of ``words`` (word -> the value it stands for, e.g.
    ``{"never": None}``), completed with the words."""

    def parse(value):
        if isinstance(value, str) and value.strip().lower() in words:
            return words[value.strip().lower()]
        return _quantity(value, kind, finite=False)

    return typer.Option(
        parser=parse,
        metavar=f"{METAVARS[kind]}|{'|'.join(words)}",
        autocompletion=_completer(words),
        help=f"{help} Units: {', '.join(UNITS[kind])}.",
        **option,
    )


def numbers(kind: str | None, help: str, **option) -> typer.models.OptionInfo:
    """A repeatable option holding numbers (quantities of ``kind`` when given), each occurrence
    one or a comma list: ``--target 23.75,47.8 --target 133`` is three targets."""

    def parse(value) -> tuple[float, ...]:
        if isinstance(value, bool):
            raise ValueError(f"expected numbers separated by commas (got {value!r})")
        items = [value] if isinstance(value, int | float) else str(value).split(",")
        if kind is not None:
            return tuple(_quantity(item, kind) for item in items)
        try:
            return tuple(float(item) for item in items)
        except (TypeError, ValueError):
            raise ValueError(f"expected numbers separated by commas (got {value!r})") from None

    unit = METAVARS[kind] if kind else "X"
    units = f" Units: {', '.join(UNITS[kind])}." if kind else ""
    return typer.Option(
        parser=parse,
        callback=_flatten,
        metavar=f"{unit}[,{unit}...]",
        help=f"{help}{units}",
        **option,
    )


def _flatten(value):
    """One list of the numbers of every occurrence (``None`` when the option is not given)."""
    return [number for occurrence in value or () for number in occurrence] or None


def word(words: tuple[str, ...], help: str, *, aliases: dict | None = None, **option):
    """An option holding one of ``words``, also accepting ``aliases`` (old word -> word): for a
    vocabulary that changed, as ``run --plant truth`` for ``model``."""
    aliases = aliases or {}

    def parse(value) -> str:
        text = str(value).strip().lower()
        text = aliases.get(text, text)
        if text not in words:
            raise ValueError(f"must be one of {', '.join(words)} (got {value!r})")
        return text

    return typer.Option(
        parser=parse,
        metavar="|".join(words),
        autocompletion=_completer(words),
        help=help,
        **option,
    )


def number_or_word(words: tuple[str, ...], help: str, **option):
    """An option holding a plain number or one of ``words`` (kept as text, as the stage takes
    it: ``--feedthrough-compensation none|plant|VALUE``)."""

    def parse(value) -> str:
        text = str(value).strip()
        if text.lower() in words:
            return text.lower()
        try:
            float(text)
        except ValueError:
            raise ValueError(f"expected {', '.join(words)} or a number (got {value!r})") from None
        return text

    return typer.Option(
        parser=parse,
        metavar=f"{'|'.join(words)}|VALUE",
        autocompletion=_completer(words),
        help=help,
        **option,
    )


WINDOWS = (
    "hann",
    "hamming",
    "blackman",
    "blackmanharris",
    "flattop",
    "boxcar",
    "bartlett",
    "nuttall",
    "tukey",
)
"""The windows completion offers; ``--window`` takes any scipy.signal.get_window name (the stage
checks it)."""


def window(help: str, *, none: bool = False, **option):
    """``--window``: a scipy window name, completed with :data:`WINDOWS` (and ``none``)."""
    names = (*WINDOWS, "none") if none else WINDOWS
    return typer.Option(metavar="WINDOW", autocompletion=_completer(names), help=help, **option)


def _completer(words):
    def complete(incomplete: str) -> list[str]:
        return [w for w in words if w.startswith(incomplete.lower())]

    return complete


Estimator = Literal["H1", "H2"]
"""``--estimator``'s words."""


def estimator(help: str, **option) -> typer.models.OptionInfo:
    """``--estimator H1|H2``, in any case."""
    return typer.Option(help=help, case_sensitive=False, metavar="H1|H2", **option)


def plant_option(**option) -> typer.models.OptionInfo:
    """``--plant model|identified`` of ``design`` and ``run`` (``truth``: the old name of
    model, still taken)."""
    return word(
        ("model", "identified"),
        "The plant: model (/model: the analytic beam or an imported plant) or identified "
        "(/identify); 'truth' is model.",
        aliases={"truth": "model"},
        **option,
    )
