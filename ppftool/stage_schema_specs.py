"""The vocabulary of the stage groups' schema tables (:data:`ppftool.stage_schema.SCHEMAS`):
a dataset (:class:`Data`), an attribute (:class:`Attr`) and a subgroup (:class:`Sub`), each with
what it must be and what it needs beside it."""

from dataclasses import dataclass


@dataclass(frozen=True)
class Data:
    """A dataset: ``kind`` one of ``real`` (any integer or float dtype), ``int``, ``bool``,
    ``complex``, ``str``; ``shape`` a tuple of sizes (an int, a letter bound on first use, a
    ``group.letter`` shared with another group, or ``None`` for any), or ``None`` for any shape;
    ``finite`` whether NaN and infinity are refused; ``check(values)`` returns a complaint or
    ``None``; ``required`` whether the item must be present when its parent group is;
    ``needs`` the other items (paths in the stage group) that must be present with it."""

    kind: str
    shape: tuple | None = None
    finite: bool = True
    check: object = None
    required: bool = False
    needs: tuple = ()


@dataclass(frozen=True)
class Attr:
    """An attribute: ``kind`` one of ``str``, ``strs`` (a list of strings), ``text`` (either),
    ``int``, ``float`` (an int is fine), ``bool``, ``json`` (a string holding a JSON object);
    ``empty`` whether an empty attribute (``None``, "does not apply") is fine: by default for
    the text kinds only; the rest as for :class:`Data`."""

    kind: str
    finite: bool = False
    check: object = None
    required: bool = False
    needs: tuple = ()
    empty: bool | None = None


@dataclass(frozen=True)
class Sub:
    """A subgroup; ``*`` in a path stands for each of its subgroups (``steps/*/poles``)."""

    required: bool = False
    needs: tuple = ()
