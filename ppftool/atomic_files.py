"""Files replaced whole or not at all: written to a temporary file beside the destination and
moved into place with one ``os.replace``, so that a failed or interrupted command leaves no partial
output and an existing file as it was.

The destination is checked before any work (:func:`check_destination`); a symbolic link is
written through, as the shell's ``>`` does. Every operating-system error while writing becomes
one :class:`~ppftool.errors.StageFileError` naming the path the user gave, never the temporary
file. Temporary files carry their writer's process id (``.NAME.PID.XXXXXXXX.tmp``), so that the
next write to the same output removes those a killed writer left (:func:`remove_stale`).
:mod:`ppftool.stagefile` and :mod:`ppftool.stagefile_stream` write stage files through it,
``plot``, ``export`` and ``discretize --emit-c`` their files.
"""

import contextlib
import os
import re
import stat
import tempfile

from ppftool.errors import PpfError, StageFileError


def write_atomically(path: str, data: bytes) -> None:
    """Replace ``path`` with ``data`` through a temporary file in the same folder.

    A symbolic link at ``path`` is written through: the file it points to is replaced (created,
    for a dangling link), the link kept, as the shell's ``>`` does. A device or a named pipe
    (``/dev/null``) is written into (:func:`is_special_file`).

    Raises
    ------
    StageFileError
        One line naming ``path`` (never the temporary file): before anything is written, when
        ``path`` is empty, a folder, or its folder does not exist (:func:`check_destination`);
        when the folder refuses a new file or the disk is full.
    """
    if is_special_file(path):  # /dev/null, a named pipe: written into, never replaced
        with writing(path), open(path, "wb") as out:
            out.write(data)
        return
    temporary, target = temporary_beside(path)
    try:
        with writing(path):
            with open(temporary, "wb") as out:
                out.write(data)
            put_in_place(temporary, target)
    except BaseException:
        remove_temporary(temporary)
        raise


def check_destination(path: str) -> str:
    """The file a write to ``path`` replaces, after the checks any write makes first.

    Parameters
    ----------
    path : str
        The output the user named; a symbolic link stands for the file it points to.

    Returns
    -------
    str
        The absolute path of the file to replace (a link's target, resolved).

    Raises
    ------
    StageFileError
        Naming ``path``: an empty name, a folder (or a name ending with ``/``), a folder that
        does not exist or is a file.

    Examples
    --------
    >>> import tempfile
    >>> check_destination(os.path.join(tempfile.mkdtemp(), "no", "x.h5"))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ppftool.errors.StageFileError: /.../no/x.h5: folder /.../no does not exist
    """
    if path == "":
        raise StageFileError("'': an empty file name, expected the path of a file")
    if "\0" in path:  # from a config file: no file name holds one
        raise StageFileError(f"{path!r}: a file name cannot hold a NUL character")
    target = os.path.realpath(path)
    name = f"{path} (a link to {target})" if os.path.islink(path) else path
    if os.path.isdir(target):
        raise StageFileError(f"{name}: is a folder, expected a file")
    if path.endswith(("/", os.sep)):  # "out/": a folder meant, no file named "out"
        raise StageFileError(f"{path}: names a folder (it ends with /), expected a file")
    folder = os.path.dirname(target)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise StageFileError(f"{name}: {folder} is a file, not a folder")
    if not os.path.isdir(folder):
        raise StageFileError(f"{name}: folder {folder} does not exist")
    return target


def is_special_file(path: str) -> bool:
    """Whether ``path`` (after :func:`check_destination`'s checks) is a device or a named pipe,
    as ``/dev/null``: written into, never replaced (replacing ``/dev/null`` with a file, as root
    can, would break every program that writes to it)."""
    target = check_destination(path)
    try:
        return not stat.S_ISREG(os.stat(target).st_mode)
    except FileNotFoundError:
        return False


def temporary_beside(path: str) -> tuple[str, str]:
    """A new empty temporary file beside the file a write to ``path`` replaces, and that file
    (:func:`check_destination`, whose errors it raises).

    The temporary file is ``.NAME.PID.XXXXXXXX.tmp``: the writer's process id in the name lets
    the next write to the same output remove what a killed writer left (:func:`remove_stale`).
    """
    target = check_destination(path)
    folder, name = os.path.split(target)
    remove_stale(folder, name)
    return temporary_in(folder, name, path), target


NAME_KEPT = 200
"""The characters of the output's name a temporary file's name keeps: with the dot, the pid, the
random part and ``.tmp`` (at most 27 more) it stays under the 255 bytes a file name can have, so
that any name that can be written can be written through a temporary file."""


def _prefix(name: str) -> str:
    return f".{name[:NAME_KEPT]}."


def temporary_in(folder: str, name: str, path: str) -> str:
    """A new empty ``.NAME.PID.XXXXXXXX.tmp`` in ``folder``; errors name ``path``."""
    try:
        handle, temporary = tempfile.mkstemp(
            dir=folder, prefix=f"{_prefix(name)}{os.getpid()}.", suffix=".tmp"
        )
    except OSError as exc:  # a read-only folder or file system, a folder taking no new file
        raise StageFileError(f"{path}: cannot create a file in {folder} ({_reason(exc)})") from None
    os.close(handle)
    return temporary


def remove_stale(folder: str, name: str) -> None:
    """Remove the temporary files of earlier writes to ``folder/name`` whose writer is gone.

    Only files named as :func:`temporary_in` names them for this output are touched, and only
    when no process of their id runs on this machine (a killed writer: SIGKILL cannot be caught,
    and a signal arriving between the file's creation and its cleanup leaves one too). A live
    writer's file is left alone; a pid reused since is a file left for a later write.
    """
    pattern = re.compile(re.escape(_prefix(name)) + r"(\d+)\.[a-z0-9_]{8}\.tmp")
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return  # an unlistable folder: the write itself says what is wrong
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match and not _running(int(match.group(1))):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)


def _running(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (``kill(pid, 0)``: no signal is sent)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OverflowError:  # an id no process can have
        return False
    return True


@contextlib.contextmanager
def writing(path: str):
    """Operating-system errors while writing become one :class:`StageFileError` naming ``path``
    (the user's name for the output, never the temporary file)."""
    try:
        yield
    except StageFileError:
        raise
    except OSError as exc:
        raise StageFileError(f"{path}: cannot write ({_reason(exc)})") from None


def _reason(exc: OSError) -> str:
    """What went wrong, without the file name ``str(exc)`` carries (a temporary one)."""
    number = exc.errno
    if number is None:  # h5py's errors carry the number in their text, beside the file's name
        match = re.search(r"errno = (\d+)", str(exc))
        number = int(match.group(1)) if match else None
    return os.strerror(number) if number else f"{type(exc).__name__}: the write failed"


def remove_temporary(temporary: str | None) -> None:
    """Remove ``temporary`` if it is there (cleanup on failure or interruption)."""
    if temporary is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)


def put_in_place(temporary: str, target: str) -> None:
    """Move a complete ``temporary`` (from :func:`temporary_beside`) to ``target``: synced to
    disk first, with the permissions a new file gets, in one ``os.replace``."""
    with open(temporary, "rb+") as done:
        os.fsync(done.fileno())
    os.chmod(temporary, 0o666 & ~_umask())
    os.replace(temporary, target)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_file_bytes(path: str, expected: str, error: type[PpfError] = StageFileError) -> bytes:
    """The bytes of the file ``path``, or one ``error`` naming it: missing, a folder, unreadable.

    Parameters
    ----------
    path : str
        The file.
    expected : str
        What it should be, for the message about a folder (``"a CSV file"``).
    error : type
        The error to raise: :class:`StageFileError` for a stage file, :class:`DataError` for
        another tool's file.

    Examples
    --------
    >>> import tempfile
    >>> from ppftool.errors import DataError
    >>> read_file_bytes(tempfile.mkdtemp(), "a CSV file", DataError)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ppftool.errors.DataError: /...: is a folder, expected a CSV file
    """
    with _open_input(path, expected, error) as handle:
        return handle.read()


def _open_input(path: str, expected: str, error: type[PpfError]):
    """``open(path, "rb")``, or the one ``error`` of :func:`read_file_bytes`."""
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, expected {expected}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
