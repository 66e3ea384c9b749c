"""Stage files: the HDF5 files that carry a pipeline's results from one stage to the next.

The only module that touches h5py. A stage file *accumulates*: each stage copies every group of
its input and adds its own (``/model``, ``/measure``, ...); re-running a stage replaces its group
and drops the groups downstream of it, which would be stale. Groups are read into plain nested
dictionaries (:class:`Record`): numpy arrays are datasets, nested dictionaries are subgroups,
everything else (numbers, strings, lists of them) is an attribute. Writing goes through memory
and then an atomic ``os.replace`` of a temporary file in the destination folder
(:mod:`ppftool.atomic_files`), so a failed or interrupted command leaves no output file and never
damages an existing one. Stage files too
long for memory (a long run's records) are written as they come and read lazily by
:mod:`ppftool.stagefile_stream`, with the same guarantees.
"""

import hashlib
import io
import json
import sys
from dataclasses import dataclass, field
from datetime import UTC, datetime

import h5py
import numpy as np

from ppftool import __version__
from ppftool.atomic_files import read_file_bytes, write_atomically
from ppftool.errors import DataError, StageFileError
from ppftool.stage_schema import check_groups

FORMAT = "ppftool"
"""The root attribute ``format`` of every stage file."""

SCHEMA_VERSION = 1
"""The root attribute ``schema_version``: the layout of docs/FORMAT.md."""

STAGES = ("model", "measure", "identify", "design", "discretize", "run")
"""Stage groups in pipeline order; each is made by the command of its name."""

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
"""The first bytes of every HDF5 file."""

Record = dict
"""A group in memory: a nested dict (ndarray -> dataset, dict -> subgroup, else -> attribute)."""

WRITTEN_BY = {
    "model": "'ppftool model' or 'ppftool import plant'",
    "measure": "'ppftool measure' or 'ppftool import frf'",
    **{stage: f"'ppftool {stage}'" for stage in ("identify", "design", "discretize", "run")},
    "model/update": "'ppftool update'",
}
"""The commands that write each stage group (and a part another command adds), as messages
about a missing item name them."""


@dataclass
class StageFile:
    """A stage file read into memory.

    Attributes
    ----------
    name : str
        How to call it in messages (the path, or ``stdin``).
    groups : dict[str, Record]
        Top-level groups by name, in file order.
    attrs : dict
        Root attributes.
    sha256 : str
        Digest of the file's bytes (the next stage's ``input_sha256``).
    """

    name: str
    groups: dict[str, Record] = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)
    sha256: str = ""

    @property
    def stages(self) -> list[str]:
        """The pipeline stages present, in pipeline order."""
        return [s for s in STAGES if s in self.groups]

    def require(self, stage: str, needed_by: str) -> Record:
        """The group ``stage``, or a StageFileError saying which command makes it."""
        if stage not in self.groups:
            held = ", ".join(self.stages) or "no ppftool stage"
            raise StageFileError(
                f"{needed_by} needs /{stage} (made by {WRITTEN_BY.get(stage, repr(stage))}); "
                f"{self.name} holds {held}"
            )
        return self.groups[stage]

    def item(self, stage: str, key: str, needed_by: str):
        """The dataset (or attribute, or subgroup) ``key`` of the group ``stage``.

        Parameters
        ----------
        stage : str
            The group, e.g. ``"measure"``; a missing group is reported as by :meth:`require`.
        key : str
            The item's name, or its path in the group (``"time/x"``).
        needed_by : str
            The command that needs it, for the message (``"run --plant identified"``).

        Raises
        ------
        StageFileError
            One line naming the group, the item and the commands that write the group
            (:data:`WRITTEN_BY`).

        Examples
        --------
        >>> sf = with_stage(new_stage_file(), "measure", {"freq_hz": np.ones(2)})
        >>> sf.item("measure", "freq_hz", "identify").tolist()
        [1.0, 1.0]
        >>> sf.item("measure", "H", "identify")
        Traceback (most recent call last):
        ...
        ppftool.errors.StageFileError: identify needs /measure/H, which (none) lacks (written by \
'ppftool measure' or 'ppftool import frf')
        """
        value = self.require(stage, needed_by)
        for part in key.split("/"):
            if not isinstance(value, dict) or part not in value:
                part_of = f"{stage}/{key.split('/')[0]}"
                how = WRITTEN_BY.get(part_of, WRITTEN_BY.get(stage, f"'ppftool {stage}'"))
                raise StageFileError(
                    f"{needed_by} needs /{stage}/{key}, which {self.name} lacks (written by {how})"
                )
            value = value[part]
        return value

    def items(self, stage: str, keys, needed_by: str) -> tuple:
        """Several items of one group, as :meth:`item` fetches each (``keys`` in order)."""
        return tuple(self.item(stage, key, needed_by) for key in keys)

    def system(self, stage: str, needed_by: str):
        """The state space ``A, B, C, D`` of the group ``stage``, as a
        :class:`~ppftool.numerics.system.System`.

        Raises
        ------
        StageFileError
            Naming the group or the matrix the file lacks (as :meth:`item`).
        DataError
            Naming the file and the group when the matrices do not make a system.

        Examples
        --------
        >>> record = {"A": -np.eye(1), "B": np.ones((1, 1)), "C": np.ones((1, 1))}
        >>> sf = with_stage(new_stage_file(), "model", record)
        >>> sf.system("model", "measure")
        Traceback (most recent call last):
        ...
        ppftool.errors.StageFileError: measure needs /model/D, which (none) lacks (written by \
'ppftool model' or 'ppftool import plant')
        """
        from ppftool.numerics.system import System  # scipy: only when a system is asked for

        A, B, C, D = self.items(stage, "ABCD", needed_by)
        try:
            return System(A, B, C, D)
        except DataError as exc:
            raise DataError(f"{self.name}: /{stage}/A, B, C, D: {exc}") from None


def read_stage_file(path: str) -> StageFile:
    """Read a stage file from a path, or from stdin when ``path`` is ``-``.

    Raises StageFileError for a missing file, empty stdin, a file that is not HDF5, is truncated
    or damaged, is not a ppftool file, or has a newer ``schema_version`` than this ppftool reads.

    :func:`ppftool.stagefile_stream.open_stage_file` reads one leaving its large datasets in
    the file until used.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "stage.h5")
    >>> record = {"freq_hz": np.array([8.3, 33.2]), "note": "two modes"}
    >>> write_stage_file(with_stage(new_stage_file(), "model", record), path)
    >>> back = read_stage_file(path).groups["model"]
    >>> back["freq_hz"].tolist(), back["note"]
    ([8.3, 33.2], 'two modes')
    """
    name = "stdin" if path == "-" else path
    if path == "-":
        if sys.stdin is None or sys.stdin.isatty():
            raise StageFileError(
                "no input: give a stage file, or pipe one in (stdin is a terminal)"
            )
        data = sys.stdin.buffer.read()
        if not data:
            raise StageFileError("no input on stdin: the previous command wrote nothing")
    else:
        data = read_file_bytes(path, "a ppftool stage file")
    return parse_stage_bytes(data, name)


def parse_stage_bytes(data: bytes, name: str) -> StageFile:
    """Decode the bytes of a stage file (see :func:`read_stage_file`)."""
    if not data.startswith(HDF5_SIGNATURE):
        raise StageFileError(f"{name} is not an HDF5 file (expected a ppftool stage file)")
    try:
        with h5py.File(io.BytesIO(data), "r") as h5:
            attrs, groups = _read_file(h5, name)
    except StageFileError:
        raise
    except Exception as exc:  # h5py reports damage as OSError, KeyError, RuntimeError, ...
        raise _damaged(name, exc) from None
    return StageFile(name, groups, attrs, hashlib.sha256(data).hexdigest())


def _damaged(name: str, exc: Exception) -> StageFileError:
    return StageFileError(f"{name} is truncated or damaged ({type(exc).__name__}: {exc})")


def _read_file(h5: h5py.File, name: str, defer=None) -> tuple[dict, dict]:
    attrs = _read_attrs(h5.attrs)
    if attrs.get("format") != FORMAT:
        raise StageFileError(f"{name} is an HDF5 file but not a ppftool stage file")
    version = attrs.get("schema_version")
    if not isinstance(version, int) or version > SCHEMA_VERSION:
        raise StageFileError(
            f"{name} has schema_version {version!r}; this ppftool ({__version__}) reads "
            f"up to {SCHEMA_VERSION}: upgrade ppftool"
        )
    groups = {}
    for key in h5.keys():
        item = h5[key]
        if not isinstance(item, h5py.Group):
            raise StageFileError(f"{name}: /{key}: a dataset, expected a group")
        try:
            groups[key] = _read_group(item, defer)
        except Exception as exc:  # an item h5py or numpy cannot read: say which group holds it
            raise StageFileError(
                f"{name}: /{key}: cannot be read ({type(exc).__name__}: {exc})"
            ) from None
    check_groups(name, groups)  # every stage group against its schema (stage_schema.py)
    return attrs, groups


def new_stage_file() -> StageFile:
    """An empty stage file (the input of the first stage)."""
    return StageFile("(none)")


def provenance(command: list[str], parameters: dict, source: StageFile | None) -> dict:
    """The attributes every stage group carries."""
    return {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": list(command),
        "parameters": json.dumps(parameters, sort_keys=True, default=_json_default),
        "input_sha256": source.sha256 if source is not None else "",
    }


def with_stage(
    source: StageFile,
    stage: str,
    record: Record,
    parameters: dict | None = None,
    command: list[str] | None = None,
) -> StageFile:
    """A copy of ``source`` with ``stage`` set to ``record`` and every downstream stage dropped.

    The group gets the provenance every stage group carries (:func:`provenance`): the settings
    used (``parameters``, stored as JSON), the command that made it (from Python, ``[]`` by
    default) and the input's checksum.

    Examples
    --------
    >>> from ppftool.model import BeamParameters, build_model, model_record
    >>> beam = build_model(BeamParameters(modes=4))
    >>> sf = with_stage(new_stage_file(), "model", model_record(beam), {"modes": 4})
    >>> sf.stages, json.loads(sf.groups["model"]["parameters"])
    (['model'], {'modes': 4})
    """
    downstream = set(STAGES[STAGES.index(stage) :])
    groups = {k: v for k, v in source.groups.items() if k not in downstream}
    upstream = source if source.sha256 else None
    groups[stage] = {**record, **provenance(command or [], parameters or {}, upstream)}
    return StageFile(source.name, groups, dict(source.attrs), "")


def stage_file_bytes(stage_file: StageFile) -> bytes:
    """Encode a stage file as HDF5 bytes (root attributes refreshed)."""
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as h5:
        _write_file(h5, stage_file)
    return buffer.getvalue()


def _write_file(h5: h5py.File, stage_file: StageFile) -> None:
    ordered = [s for s in STAGES if s in stage_file.groups]
    ordered += [s for s in stage_file.groups if s not in STAGES]  # foreign groups are kept
    for key in ordered:
        _write_group(h5.create_group(key), stage_file.groups[key])
    for key, value in stage_file.attrs.items():
        h5.attrs[key] = value
    h5.attrs["format"] = FORMAT
    h5.attrs["schema_version"] = SCHEMA_VERSION
    h5.attrs["ppftool_version"] = __version__


def write_stage_file(stage_file: StageFile, output: str) -> None:
    """Write atomically to ``output`` (a path, or ``-`` for stdout).

    The bytes are built in memory first; a file is written to a temporary name in the destination
    folder and moved into place with ``os.replace``, so an error or Ctrl-C at any point leaves the
    old file (if any) as it was and no partial file behind.

    Examples
    --------
    See :func:`read_stage_file`; an existing file is replaced whole or not at all:

    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "stage.h5")
    >>> write_stage_file(with_stage(new_stage_file(), "model", {"x": np.zeros(3)}), path)
    >>> sorted(os.listdir(os.path.dirname(path)))  # no temporary file left beside it
    ['stage.h5']
    """
    data = stage_file_bytes(stage_file)
    if output == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return
    write_atomically(output, data)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | set):
        return list(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _write_group(group: h5py.Group, record: Record) -> None:
    for key, value in record.items():
        if isinstance(value, dict):
            _write_group(group.create_group(key), value)
        elif isinstance(value, np.ndarray):
            if value.dtype.kind == "U":
                group.create_dataset(key, data=value.astype(object), dtype=h5py.string_dtype())
            else:
                group.create_dataset(key, data=value)
        elif value is None:
            group.attrs[key] = h5py.Empty("f8")
        elif isinstance(value, list | tuple) and value and all(isinstance(v, str) for v in value):
            group.attrs.create(key, list(value), dtype=h5py.string_dtype())
        elif isinstance(value, list | tuple):
            group.attrs[key] = np.asarray(value)
        else:
            group.attrs[key] = value


def _read_group(group: h5py.Group, defer=None) -> Record:
    """The group as a :data:`Record`; ``defer(dataset)``, if given, returns what stands for a
    numeric dataset left in the file, or ``None`` to read it."""
    record: Record = _read_attrs(group.attrs)
    for key, item in group.items():
        if isinstance(item, h5py.Group):
            record[key] = _read_group(item, defer)
            continue
        stand_in = None if defer is None or item.dtype.kind == "O" else defer(item)
        if stand_in is not None:
            record[key] = stand_in
        elif item.dtype.kind == "O":
            record[key] = np.array(item.asstr()[()], dtype=str)
        else:
            record[key] = item[()]
            if not isinstance(record[key], np.ndarray):
                record[key] = np.asarray(record[key])
    return record


def _read_attrs(attrs) -> dict:
    out = {}
    for key in attrs.keys():
        value = attrs[key]
        if isinstance(value, h5py.Empty):
            value = None
        elif isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.ndarray):
            value = [
                v.decode() if isinstance(v, bytes) else v.item() if isinstance(v, np.generic) else v
                for v in value.tolist()
            ]
        elif isinstance(value, np.bool_):
            value = bool(value)
        elif isinstance(value, np.integer):
            value = int(value)
        elif isinstance(value, np.floating):
            value = float(value)
        out[key] = value
    return out
