"""Where imported data came from, and what an import hands back.

Every group ``ppftool import`` writes carries the source attributes (:func:`source_attributes`):
which command made it, from which file (its name as given and the SHA-256 of its bytes) and in
which format, so ``show`` can say where the data came from and a changed file is noticed. The
options used go in the usual ``parameters`` attribute, as for every stage.
"""

import hashlib
import os
from dataclasses import dataclass, field

from ppftool.errors import DataError, ParameterError
from ppftool.stage_schema import check_group
from ppftool.stagefile import read_file_bytes

SOURCE_FORMATS = ("csv", "mat", "npy", "npz", "uff58")
"""The ``source_format`` values: the file formats ``import`` reads."""

SUFFIXES = {
    ".csv": "csv",
    ".txt": "csv",
    ".mat": "mat",
    ".npy": "npy",
    ".npz": "npz",
    ".uff": "uff58",
    ".unv": "uff58",
    ".uf": "uff58",
}
"""File suffixes (lower case) and the format they mean."""

FORMAT_OPTIONS = {"csv": "csv", "mat": "mat", "npy": "npy", "npz": "npz", "uff": "uff58"}
"""The values of ``--format`` and the format each means."""

_DESCRIPTIONS = {
    "csv": "a CSV file",
    "mat": "a .mat file",
    "npy": "an .npy file",
    "npz": "an .npz file",
    "uff58": "a UFF file",
}


@dataclass(frozen=True, eq=False)
class Imported:
    """A file read into a stage group.

    Attributes
    ----------
    stage : str
        The group it makes: ``"measure"`` or ``"model"``.
    record : dict
        The group's content (datasets, attributes, the source attributes).
    parameters : dict
        The options used, resolved (the file's own choices included), for the ``parameters``
        attribute.
    notes : tuple of str
        Remarks for the user (a line dropped, a value taken from the file).
    """

    stage: str
    record: dict
    parameters: dict
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self):
        # the group another tool's file made is held to the schema a stage file's is on read
        name = self.record.get("source_file", f"import into /{self.stage}")
        check_group(name, self.stage, self.record)


def read_source(path: str, fmt: str, data: bytes | None = None) -> bytes:
    """The bytes of the file to import: ``data`` when given (read from stdin, say), else the
    file's, or one :class:`DataError` naming it (missing, a folder, unreadable).

    Examples
    --------
    >>> read_source("frf.csv", "csv", b"freq_hz,H_re,H_im")
    b'freq_hz,H_re,H_im'
    """
    if data is not None:
        return data
    return read_file_bytes(path, _DESCRIPTIONS.get(fmt, "a file to import"), DataError)


def source_attributes(kind: str, path: str, fmt: str, data: bytes | None = None) -> dict:
    """The attributes every imported group carries.

    Parameters
    ----------
    kind : {"frf", "records", "plant"}
        The import command.
    path : str
        The file read, as given.
    fmt : str
        Its format, one of :data:`SOURCE_FORMATS`.
    data : bytes, optional
        The file's content, already read; by default the file is read.

    Returns
    -------
    dict
        ``source`` (``"import frf"``, ...), ``source_file``, ``source_sha256`` (of the file's
        bytes) and ``source_format``.

    Raises
    ------
    DataError
        When the file cannot be read.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "frf.csv")
    >>> with open(path, "w") as out:
    ...     _ = out.write("abc")
    >>> attrs = source_attributes("frf", path, "csv")
    >>> attrs["source"], attrs["source_format"], attrs["source_sha256"][:12]
    ('import frf', 'csv', 'ba7816bf8f01')
    """
    digest = hashlib.sha256(read_source(path, fmt, data))
    return {
        "source": f"import {kind}",
        "source_file": str(path),
        "source_sha256": digest.hexdigest(),
        "source_format": fmt,
    }


def file_format(path: str, fmt: str | None, accepted: tuple[str, ...]) -> str:
    """The format of ``path``: ``fmt`` (a ``--format`` value) or the one its suffix means.

    Parameters
    ----------
    path : str
        The file.
    fmt : str or None
        ``csv``, ``mat``, ``npy``, ``npz`` or ``uff``; ``None`` reads the suffix.
    accepted : tuple of str
        The formats (of :data:`SOURCE_FORMATS`) the caller reads.

    Raises
    ------
    ParameterError
        On ``format`` for an unknown value, a format the caller does not read, or an unknown
        suffix without ``fmt``.

    Examples
    --------
    >>> file_format("run3/frf.UNV", None, ("csv", "mat", "uff58"))
    'uff58'
    """
    options = [k for k, v in FORMAT_OPTIONS.items() if v in accepted]
    if fmt is None:
        suffix = os.path.splitext(path)[1].lower()
        found = SUFFIXES.get(suffix)
        if found is None or found not in accepted:
            known = ", ".join(s for s, f in SUFFIXES.items() if f in accepted)
            raise ParameterError(
                "format",
                f"cannot tell the format of {path} from its suffix {suffix or '(none)'!r} "
                f"(known: {known}); give one of {', '.join(options)}",
            )
        return found
    found = FORMAT_OPTIONS.get(fmt.lower())
    if found is None or found not in accepted:
        raise ParameterError("format", f"must be one of {', '.join(options)} (got {fmt!r})")
    return found


def check_options_apply(kind: str, path: str, options: dict) -> None:
    """Refuse an option given for a format it does not apply to (``record`` on a CSV file).

    Parameters
    ----------
    kind : str
        The file's format (of :data:`SOURCE_FORMATS`).
    path : str
        The file, for the message.
    options : dict
        Parameter name -> ``(value, formats it applies to)``; ``None`` values are not given.

    Raises
    ------
    ParameterError
        On the first option given whose formats do not include ``kind``.

    Examples
    --------
    >>> check_options_apply("csv", "frf.csv", {"record": (2, ("uff58",))})
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: record: applies to uff58 files, not to frf.csv (csv)
    """
    for name, (value, formats) in options.items():
        if value is not None and kind not in formats:
            raise ParameterError(
                name, f"applies to {'/'.join(formats)} files, not to {path} ({kind})"
            )
