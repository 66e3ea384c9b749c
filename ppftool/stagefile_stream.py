"""Stage files too long for memory: written as their stage runs, read leaving data in the file.

A long run's records need not be held whole: :class:`StageWriter` writes a stage file while its
stage runs (the input's groups, then the new group's long records appended as they come, then the
rest of its record), with :func:`ppftool.stagefile.write_stage_file`'s guarantee that the output
appears only when complete; :func:`open_stage_file` reads one leaving its large datasets in the
file until used (:class:`LazyDataset`), so that a summary of it holds only what it prints.
"""

import hashlib
import shutil
import sys
import tempfile

import h5py
import numpy as np

from ppftool.atomic_files import (
    _open_input,
    is_special_file,
    put_in_place,
    remove_stale,
    remove_temporary,
    temporary_beside,
    temporary_in,
    writing,
)
from ppftool.errors import StageFileError
from ppftool.stagefile import (
    HDF5_SIGNATURE,
    Record,
    StageFile,
    _damaged,
    _read_file,
    _write_file,
    _write_group,
    with_stage,
)

LAZY_BYTES = 1 << 20
"""Datasets larger than this stay in the file until used (:func:`open_stage_file`)."""

SERIES_CHUNK = 1 << 16
"""Elements per HDF5 chunk of a dataset :class:`StageWriter` appends to."""

STDOUT_NAME = "ppftool-stdout"
"""The name :class:`StageWriter`'s temporary files for stdout are made after (in the temporary
folder: ``.ppftool-stdout.PID.XXXXXXXX.tmp``)."""


class StageWriter:
    """A stage file written while its stage runs: :func:`with_stage`'s file, the new group's
    long records appended as they come, the rest of its record when the stage is done.

    The file is built in a temporary file (in the destination's folder, or the temporary folder
    for ``-``, stdout) and appears only at :meth:`finish`: moved into place with ``os.replace``
    (or copied to stdout), so an error or Ctrl-C at any point leaves no partial output and the
    old file, if any, as it was. Use it as a context manager.

    Parameters
    ----------
    source : StageFile
        The input (its groups upstream of ``stage`` are copied, as :func:`with_stage` does).
    stage : str
        The new group.
    output : str
        The file to write; ``-`` writes stdout.
    parameters, command
        The provenance, as :func:`with_stage` takes them.

    Raises
    ------
    StageFileError
        One line naming ``output`` (never the temporary file): before anything is written, as
        :func:`ppftool.atomic_files.check_destination` says; while writing, when the folder
        refuses the file or the disk is full.

    Examples
    --------
    >>> import os, tempfile
    >>> from ppftool.stagefile import new_stage_file, read_stage_file
    >>> path = os.path.join(tempfile.mkdtemp(), "run.h5")
    >>> with StageWriter(new_stage_file(), "run", path) as out:
    ...     for start in (0, 3):
    ...         out.append("y", np.arange(start, start + 3.0))
    ...     out.finish({"n_steps": 6})
    >>> group = read_stage_file(path).groups["run"]
    >>> group["y"].tolist(), group["n_steps"]
    ([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], 6)
    """

    def __init__(
        self,
        source: StageFile,
        stage: str,
        output: str,
        parameters: dict | None = None,
        command: list[str] | None = None,
    ):
        self.output, self.stage = output, stage
        self._temporary = self._target = self._h5 = None
        # stdout, or a device or pipe (``-o /dev/null``): built in the temporary folder, copied
        # out at the end; a file: built beside it, moved into place
        self._copied = output == "-" or is_special_file(output)
        if self._copied:
            folder = tempfile.gettempdir()
            remove_stale(folder, STDOUT_NAME)
            self._temporary = temporary_in(folder, STDOUT_NAME, f"{self._name} (through {folder})")
        else:
            self._temporary, self._target = temporary_beside(output)
        try:
            with self._writing():
                self._h5 = h5py.File(self._temporary, "w")
                _write_file(self._h5, with_stage(source, stage, {}, parameters, command))
        except BaseException:
            self._discard()
            raise
        self._group = self._h5[stage]

    def __enter__(self) -> "StageWriter":
        return self

    def __exit__(self, *exc) -> None:
        self._discard()  # after finish: nothing left to discard

    def append(self, name: str, values) -> None:
        """Add ``values`` at the end of the group's one-dimensional dataset ``name``."""
        values = np.asarray(values)
        with self._writing():
            if name not in self._group:
                # a run shorter than one chunk (the first stretch is all of it) keeps its size
                chunk = max(1, min(SERIES_CHUNK, values.size))
                self._group.create_dataset(name, data=values, maxshape=(None,), chunks=(chunk,))
                return
            dataset = self._group[name]
            start = dataset.shape[0]
            dataset.resize((start + values.size,))
            dataset[start:] = values

    def finish(self, record: Record) -> None:
        """Write the rest of the group's ``record`` and put the file in place (or on stdout)."""
        with self._writing():
            _write_group(self._group, record)
            self._h5.close()
            self._h5 = None
            if not self._copied:
                put_in_place(self._temporary, self._target)
                self._temporary = None
            elif self.output != "-":
                with open(self.output, "wb") as device:
                    self._copy_to(device)
        if self.output == "-":  # outside _writing: a closed pipe is the reader's doing
            self._copy_to(sys.stdout.buffer)
        self._discard()

    def _copy_to(self, out) -> None:
        with open(self._temporary, "rb") as done:
            shutil.copyfileobj(done, out, 1 << 20)
        out.flush()

    @property
    def _name(self) -> str:
        return "stdout" if self.output == "-" else self.output

    def _writing(self):
        """Operating-system errors as one error naming the output (never the temporary)."""
        return writing(self._name)

    def _discard(self) -> None:
        if self._h5 is not None:
            self._h5.close()
            self._h5 = None
        remove_temporary(self._temporary)
        self._temporary = None


def open_stage_file(path: str) -> StageFile:
    """A stage file (``-``: stdin) whose datasets of more than :data:`LAZY_BYTES` are
    :class:`LazyDataset` s, read from the file (stdin: a temporary copy) when used.

    The same checks and errors as :func:`ppftool.stagefile.read_stage_file`; the file's bytes
    are hashed as they are read (``sha256``), never held whole.
    """
    name = "stdin" if path == "-" else path
    digest = hashlib.sha256()
    if path == "-":
        if sys.stdin is None or sys.stdin.isatty():
            raise StageFileError(
                "no input: give a stage file, or pipe one in (stdin is a terminal)"
            )
        source = sys.stdin.buffer
    else:
        source = _open_input(path, "a ppftool stage file", StageFileError)
    # a pipe or FIFO cannot seek: a copy HDF5 can read
    handle = source if source.seekable() else tempfile.TemporaryFile()
    size = 0
    for block in iter(lambda: source.read(1 << 20), b""):
        digest.update(block)
        size += len(block)
        if handle is not source:
            handle.write(block)
    if size == 0 and path == "-":
        raise StageFileError("no input on stdin: the previous command wrote nothing")
    handle.seek(0)
    if handle.read(len(HDF5_SIGNATURE)) != HDF5_SIGNATURE:
        raise StageFileError(f"{name} is not an HDF5 file (expected a ppftool stage file)")
    handle.seek(0)
    try:
        h5 = h5py.File(handle, "r")
        attrs, groups = _read_file(h5, name, _defer_large)
    except StageFileError:
        raise
    except Exception as exc:  # h5py reports damage as OSError, KeyError, RuntimeError, ...
        raise _damaged(name, exc) from None
    return StageFile(name, groups, attrs, digest.hexdigest())


def _defer_large(dataset: h5py.Dataset):
    # read when the module's LAZY_BYTES is looked up, so that a test may lower it
    return LazyDataset(dataset) if dataset.nbytes > LAZY_BYTES else None


class LazyDataset:
    """A dataset of a lazily read stage file, read when used: whole (``numpy.asarray``) or in
    part (indexing reads only the part).

    Attributes
    ----------
    shape : tuple of int
    dtype : numpy.dtype
    """

    def __init__(self, dataset: h5py.Dataset):
        self._dataset = dataset  # it holds the file open
        self.shape, self.dtype = dataset.shape, dataset.dtype

    @property
    def size(self) -> int:
        """The number of elements."""
        return int(np.prod(self.shape))

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key) -> np.ndarray:
        return np.asarray(self._dataset[key])

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        values = self._dataset[()]
        return values if dtype is None else values.astype(dtype)
