"""What every chapter page shares: the thesis's numbers, the stage files, Markdown and formatting.

The thesis's own numbers live in one data file, ``ppftool/data/thesis.json``, each with the table,
figure or section (and the OCR line) it comes from; :func:`thesis` reads it. Every other number on
a chapter page comes from a stage file (:func:`load`, the ``ppftool show --json`` object plus the
raw groups for what ``show`` does not summarise) or is computed from one. :class:`Page` collects
the Markdown; :func:`table` renders rows; :func:`num`, :func:`pct` and :func:`db_diff` are the one
place numbers are turned into text, so a test can format a file's number the same way and find it
on the page.
"""

import json
import math
import shlex
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

from ppftool.stagefile import read_stage_file
from ppftool.summary import summarize, to_json


@cache
def thesis() -> dict:
    """The thesis's numbers (``ppftool/data/thesis.json``), with their sources."""
    text = resources.files("ppftool").joinpath("data", "thesis.json").read_text(encoding="utf-8")
    return json.loads(text)


# --------------------------------------------------------------------------------------------
# stage files


@dataclass(frozen=True, eq=False)
class Stage:
    """One stage file: its ``show --json`` object, its raw groups and its provenance."""

    path: Path
    show: dict
    groups: dict

    @property
    def name(self) -> str:
        """The file's name."""
        return self.path.name

    def command(self, stage: str | None = None) -> str:
        """The command line that wrote ``stage`` (the last stage by default), paths shortened."""
        stage = stage or self.show["stages"][-1]
        words = [Path(w).name if "/" in w else w for w in self.groups[stage]["command"]]
        return shlex.join(words)

    def parameters(self, stage: str | None = None) -> dict:
        """The options the stage ran with (its group's ``parameters`` attribute)."""
        stage = stage or self.show["stages"][-1]
        return json.loads(self.groups[stage]["parameters"])


def load(directory, name: str) -> Stage | None:
    """The stage file ``directory/name``, or None when it was not built."""
    path = Path(directory) / name
    if not path.exists():
        return None
    stage_file = read_stage_file(str(path))
    # through strict JSON, so the numbers are exactly those `ppftool show --json` prints
    show = json.loads(to_json(summarize(stage_file)))
    return Stage(path, show, stage_file.groups)


# --------------------------------------------------------------------------------------------
# numbers as text


def num(value, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits (fixed point; exponent form outside
    1e-4 .. 1e7), an en dash when missing."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    value = float(value)
    if value == 0:
        return "0"
    if not 1e-4 <= abs(value) < 1e7:
        return f"{value:.{digits - 1}e}"
    decimals = max(0, digits - 1 - int(math.floor(math.log10(abs(value)))))
    return f"{value:.{decimals}f}"


def fixed(value, decimals: int) -> str:
    """``value`` with a fixed number of decimals, an en dash when missing."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{float(value):.{decimals}f}"


def pct(ours, theirs, decimals: int = 1) -> str:
    """The relative difference of ppftool's number from the thesis's, e.g. ``+4.7 %``."""
    if ours is None or theirs in (None, 0):
        return "–"
    return f"{100 * (float(ours) - float(theirs)) / float(theirs):+.{decimals}f} %"


def db_diff(ours, theirs, decimals: int = 1) -> str:
    """ppftool's dB minus the thesis's, e.g. ``-3.2 dB``."""
    if ours is None or theirs is None:
        return "–"
    return f"{float(ours) - float(theirs):+.{decimals}f} dB"


def ratio(ours, theirs, decimals: int = 2) -> str:
    """``ours / theirs`` as ``1.23x``."""
    if ours is None or theirs in (None, 0):
        return "–"
    return f"{float(ours) / float(theirs):.{decimals}f}x"


def cite(item: dict) -> str:
    """A thesis item's source as text: section, table or figure, and the OCR line."""
    line = f", OCR line {item['line']}" if item.get("line") else ""
    return f"{item['source']}{line}"


# --------------------------------------------------------------------------------------------
# Markdown


def _cell(text) -> str:
    return str(text).replace("|", "\\|")  # a literal bar (|z|) must not end the cell


def table(headers, rows) -> str:
    """A Markdown table; every cell is already text (bars in it are escaped)."""
    head = "| " + " | ".join(_cell(h) for h in headers) + " |"
    rule = "|" + "|".join("---" for _ in headers) + "|"
    body = ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join([head, rule, *body])


@dataclass
class Page:
    """A chapter README under construction."""

    title: str
    parts: list = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        """Add a heading (``##`` by default)."""
        self.parts.append(f"{'#' * level} {text}")

    def para(self, text: str) -> None:
        """Add a paragraph."""
        self.parts.append(text.strip())

    def bullets(self, items) -> None:
        """Add a bulleted list."""
        self.parts.append("\n".join(f"- {item}" for item in items))

    def table(self, headers, rows) -> None:
        """Add a table (see :func:`table`)."""
        self.parts.append(table(headers, rows))

    def figure(self, filename: str, caption: str) -> None:
        """Add an image with its caption in italics below."""
        self.parts.append(f"![{caption}]({filename})\n\n*{caption}*")

    def code(self, lines) -> None:
        """Add a fenced code block of ``lines``."""
        self.parts.append("```\n" + "\n".join(lines) + "\n```")

    def missing(self, what: str) -> None:
        """Say that ``what`` was not built."""
        self.parts.append(f"*({what} was not built.)*")

    def markdown(self) -> str:
        """The page as Markdown: the title, then every part."""
        return f"# {self.title}\n\n" + "\n\n".join(self.parts) + "\n"


def commands(stages) -> list[str]:
    """The command lines that wrote the given stage files (those built)."""
    return [s.command() for s in stages if s is not None]
