"""CSV tables: a header line naming the columns, then one row of numbers per line.

What analyzers, spreadsheets and ``numpy.savetxt`` write. Lines starting with ``#`` are comments,
kept (a table can carry a setting such as ``# feedthrough = 0.05``: :meth:`CsvTable.setting`);
blank lines are skipped. The cells are separated by commas, or by semicolons, tabs or blanks when
the header has no comma; a UTF-8 byte-order mark (as Excel writes) is ignored. A table separated
by semicolons or tabs may use decimal commas (``0,05``, as a European spreadsheet writes them),
then in every cell. When the first line that is not a comment is all numbers, the header is the
last comment line with as many names (``np.savetxt(..., header="f,re,im")`` writes it so). A
column name appears once. Numbers are written as ``%.17g``: the text holds every float64 exactly,
so a table read back gives the very same arrays.
"""

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.exchange.checks import find_name
from ppftool.stagefile import read_file_bytes

COMMENT = "#"
"""The first character of a comment line."""


@dataclass(frozen=True, eq=False)
class CsvTable:
    """A table read from a CSV file.

    Attributes
    ----------
    names : tuple of str
        The column names, as the header spells them (blanks and quotes stripped).
    data : ndarray, shape (rows, columns)
        The cells, float64 (``nan`` and ``inf`` cells are kept as such).
    path : str
        The file, for messages.
    comments : tuple of str
        The comment lines, without the ``#`` and surrounding blanks, in file order.
    lines : ndarray of int, shape (rows,)
        The line number (1-based) of each row in the file, for messages.
    """

    names: tuple[str, ...]
    data: np.ndarray
    path: str
    comments: tuple[str, ...] = ()
    lines: np.ndarray | None = None

    def column(self, name: str) -> np.ndarray:
        """The column called ``name`` (a KeyError when the header has no such column)."""
        return self.data[:, self.names.index(name)]

    def line_of(self, row: int) -> int:
        """The file's line number of row ``row`` (0-based)."""
        return int(self.lines[row]) if self.lines is not None else row + 2

    def setting(self, key: str) -> str | None:
        """The value of the last comment line ``key = value`` (``None`` when there is none).

        Examples
        --------
        >>> CsvTable(("t",), np.zeros((1, 1)), "r.csv", ("fs = 2500", "note")).setting("fs")
        '2500'
        """
        values = [
            c.split("=", 1)[1].strip()
            for c in self.comments
            if "=" in c and c.split("=", 1)[0].strip() == key
        ]
        return values[-1] if values else None


def read_csv_table(path: str, data: bytes | None = None) -> CsvTable:
    """Read a CSV table: a header line, then rows of numbers.

    Parameters
    ----------
    path : str
        The file (with ``data``: the name messages give it).
    data : bytes, optional
        The file's content, already read (from stdin, say); by default the file is read.

    Returns
    -------
    CsvTable

    Raises
    ------
    DataError
        Naming the file: it cannot be read or is not text, has no header or no row, names a
        column twice, or a cell is missing, empty or not a number (naming its line and column).

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "frf.csv")
    >>> with open(path, "w") as out:
    ...     _ = out.write("# from the analyzer\\nfreq_hz,H_re,H_im\\n1.5,0.25,-1e-3\\n2,0.5,nan\\n")
    >>> table = read_csv_table(path)
    >>> table.names, table.data.shape, table.comments
    (('freq_hz', 'H_re', 'H_im'), (2, 3), ('from the analyzer',))
    >>> table.column("H_re").tolist(), table.line_of(1)
    ([0.25, 0.5], 4)
    """
    text = _read_text(path, data)
    comments, rows, numbers = [], [], []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith(COMMENT):
            comments.append(stripped[len(COMMENT) :].strip())
        else:
            rows.append(stripped)
            numbers.append(number)
    if not rows:
        raise DataError(f"{path}: no header line naming the columns and no data rows")
    separator = _separator(rows[0])
    # a decimal comma cannot be told from a separator in a comma-separated table
    decimal_comma = separator in (";", "\t") and any("," in row for row in rows[1:])
    header = [cell.strip().strip("\"'") for cell in rows[0].split(separator)]
    if all(_is_number(cell, decimal_comma) for cell in header):
        header = _header_from_comments(comments, len(header), path)
    else:
        rows, numbers = rows[1:], numbers[1:]
    repeated = [name for k, name in enumerate(header) if name in header[:k]]
    if repeated:
        first, second = [k + 1 for k, name in enumerate(header) if name == repeated[0]][:2]
        raise DataError(
            f"{path}: the header names the column {repeated[0]!r} twice (columns {first} and "
            f"{second}); each column needs a name of its own"
        )
    if not rows:
        raise DataError(f"{path}: a header ({','.join(header)}) but no data rows")
    values = np.empty((len(rows), len(header)))
    for i, (row, line) in enumerate(zip(rows, numbers)):
        values[i] = _parse_row(row.split(separator), header, f"{path} line {line}", decimal_comma)
    return CsvTable(tuple(header), values, path, tuple(comments), np.asarray(numbers))


def map_columns(
    table: CsvTable,
    mapping: Mapping[str, str] | None,
    names: Sequence[str],
    required: Sequence[str] = (),
    expected: str = "",
    aliases: Mapping[str, Sequence[str]] | None = None,
) -> dict[str, str]:
    """Which column of ``table`` holds each of ppftool's ``names``.

    Parameters
    ----------
    table : CsvTable
        The table read.
    mapping : mapping of str to str, optional
        ppftool name -> the file's column name, for columns named otherwise. A name not mapped
        is looked up among the columns not mapped: as it is, else ignoring case, else by its
        ``aliases`` (as it is, else ignoring case).
    names : sequence of str
        The names a column can be given.
    required : sequence of str
        The names that must be found.
    expected : str
        What the file should hold, for the message (``"x,y[,t]"``).
    aliases : mapping of str to sequence of str, optional
        Other names a column may have (``{"coherence": ("coh",)}``).

    Returns
    -------
    dict of str to str
        ppftool name -> column name, for each name found (in the order of ``names``).

    Raises
    ------
    ParameterError
        On ``columns``: a name not among ``names``, two names mapped to one column, a mapped
        column the table lacks, a name that two columns fit ignoring case, a required name not
        found (listing the table's columns).

    Examples
    --------
    >>> table = CsvTable(("Time", "F", "Y"), np.zeros((1, 3)), "r.csv")
    >>> map_columns(table, {"x": "F", "t": "Time"}, ("x", "y", "t"), ("x", "y"))
    {'x': 'F', 'y': 'Y', 't': 'Time'}
    """
    mapping = dict(mapping or {})
    aliases = dict(aliases or {})
    unknown = [name for name in mapping if name not in names]
    if unknown:
        raise ParameterError(
            "columns", f"unknown name {unknown[0]!r}; ppftool's names are {', '.join(names)}"
        )
    shared = [n for k, n in enumerate(mapping) if mapping[n] in list(mapping.values())[:k]]
    if shared:
        column = mapping[shared[0]]
        both = " and ".join(n for n in mapping if mapping[n] == column)
        raise ParameterError(
            "columns", f"{both} are mapped to one column, {column!r}; map each to its own column"
        )
    free = [column for column in table.names if column not in mapping.values()]
    found = {}
    for name in names:
        if name in mapping:
            found[name] = mapping[name]
            continue
        matches = find_name(free, (name, *aliases.get(name, ())))
        if len(matches) > 1:
            raise ParameterError(
                "columns",
                f"{table.path} has columns {', '.join(matches)}, which all fit {name}; map one "
                f"(e.g. {name}={matches[0]})",
            )
        if matches:
            found[name] = matches[0]
    wanted = [*mapping.values(), *(found.get(n, n) for n in required)]
    absent = [column for column in wanted if column not in table.names]
    if absent:
        raise ParameterError(
            "columns",
            f"{table.path} has no column {absent[0]!r}; its columns: {', '.join(table.names)}"
            + (f" (expected {expected})" if expected else ""),
        )
    return found


def csv_table_bytes(
    names: Sequence[str], columns: Sequence[np.ndarray], comments: Sequence[str] = ()
) -> bytes:
    """A CSV table as bytes: ``# comment`` lines, a header line, rows of ``%.17g`` numbers.

    Parameters
    ----------
    names : sequence of str
        The column names (no comma, quote or line break in them).
    columns : sequence of array_like, each shape (rows,)
        The columns, real numbers of one length.
    comments : sequence of str
        Lines written first, each after ``# ``.

    Returns
    -------
    bytes
        UTF-8 text, lines ended by ``\\n``; :func:`read_csv_table` gives the arrays back exactly.

    Raises
    ------
    ParameterError
        On ``names`` or ``columns`` when they do not make a table.

    Examples
    --------
    >>> print(csv_table_bytes(["t", "y"], [[0.0, 0.5], [0.1, 1 / 3]], ["run 1"]).decode(), end="")
    # run 1
    t,y
    0,0.10000000000000001
    0.5,0.33333333333333331
    """
    if len(names) != len(columns) or not names:
        raise ParameterError(
            "columns", f"{len(columns)} column(s) for {len(names)} name(s); give one per name"
        )
    bad = [name for name in names if not name or re.search(r"[,\"'\r\n]", name)]
    if bad:
        raise ParameterError("names", f"{bad[0]!r} cannot be a CSV column name")
    arrays = [np.asarray(column) for column in columns]
    if any(a.ndim != 1 or a.size != arrays[0].size for a in arrays):
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise ParameterError("columns", f"need 1-D columns of one length (got {shapes})")
    if any(np.iscomplexobj(a) for a in arrays):
        raise ParameterError("columns", "complex column: write its real and imaginary parts")
    lines = [f"{COMMENT} {line}" for comment in comments for line in str(comment).splitlines()]
    lines.append(",".join(names))
    table = np.column_stack([a.astype(float) for a in arrays])
    lines.extend(",".join(f"{value:.17g}" for value in row) for row in table)
    return ("\n".join(lines) + "\n").encode()


def _read_text(path: str, data: bytes | None) -> str:
    raw = read_file_bytes(path, "a CSV file", DataError) if data is None else data
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a text file (expected a CSV table)") from None
    if "\x00" in text:
        raise DataError(f"{path}: not a text file (expected a CSV table)")
    return text


def _separator(header: str) -> str | None:
    """The cell separator the header uses: comma, else semicolon, tab, else runs of blanks
    (``None``, as :meth:`str.split` takes it)."""
    return next((s for s in (",", ";", "\t") if s in header), None)


def _number(text: str, decimal_comma: bool) -> float:
    """``text`` as a float; with ``decimal_comma``, ``0,5`` is one half and ``0.5`` refused
    (a ValueError, as :func:`float` raises)."""
    if decimal_comma:
        if "." in text:
            raise ValueError(text)
        text = text.replace(",", ".")
    return float(text)


def _is_number(cell: str, decimal_comma: bool = False) -> bool:
    try:
        _number(cell, decimal_comma)
    except ValueError:
        return False
    return True


def _header_from_comments(comments: list[str], width: int, path: str) -> list[str]:
    if comments:
        line = comments[-1]
        names = [cell.strip().strip("\"'") for cell in line.split(_separator(line))]
        if len(names) == width and not any(_is_number(name) for name in names):
            return names
    raise DataError(
        f"{path}: the first line is numbers, not a header naming the columns "
        "(expected e.g. freq_hz,H_re,H_im)"
    )


def _parse_row(cells: list[str], header: list[str], where: str, decimal_comma: bool) -> list[float]:
    if len(cells) != len(header):
        raise DataError(
            f"{where}: {len(cells)} cell(s) where the header names {len(header)} "
            f"({','.join(header)})"
        )
    values = []
    for k, cell in enumerate(cells):
        text = cell.strip().strip("\"'")
        try:
            values.append(_number(text, decimal_comma))
        except ValueError:
            if not text:
                problem = "is empty"
            elif decimal_comma:
                problem = f"is {text!r}, not a number written with a decimal comma as the others"
            else:
                problem = f"is {text!r}, not a number"
            raise DataError(f"{where}, column {k + 1} ({header[k]}) {problem}") from None
    return values
