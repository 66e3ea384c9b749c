"""Files of named variables: MATLAB/Octave ``.mat`` files (format 5, what ``save -v7`` writes),
through scipy.io, and numpy's ``.npz`` archives.

Read with ``squeeze_me=True``: a MATLAB column or row vector comes back 1-D, a 1x1 matrix as a
0-d array, so callers reshape matrices by what they know of them. Written in format 5 with 1-D
arrays as columns (as ``tfestimate`` returns them), loadable by :func:`scipy.io.loadmat` and by
MATLAB's and Octave's ``load``. MATLAB's ``-v7.3`` files are HDF5, which scipy does not read: they
get a message asking for ``-v7``.
"""

import io
import re
from collections.abc import Mapping, Sequence

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.exchange.checks import find_name
from ppftool.stagefile import read_file_bytes

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def read_mat(path: str, data: bytes | None = None) -> dict[str, np.ndarray]:
    """The variables of a ``.mat`` file, squeezed.

    Parameters
    ----------
    path : str
        The file (with ``data``: the name messages give it).
    data : bytes, optional
        The file's content, already read; by default the file is read.

    Returns
    -------
    dict of str to ndarray
        Each variable by name (MATLAB's ``__header__`` and the like left out); numbers as
        arrays (0-d for a scalar), text as 0-d string arrays.

    Raises
    ------
    DataError
        Naming the file: missing or unreadable, a ``-v7.3`` (HDF5) file, or not a ``.mat``
        file.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "frf.mat")
    >>> with open(path, "wb") as out:
    ...     _ = out.write(mat_bytes({"f": np.array([1.0, 2.0]), "fs": 2500.0}))
    >>> v = read_mat(path)
    >>> sorted(v), v["f"].shape, float(v["fs"])
    (['f', 'fs'], (2,), 2500.0)
    """
    raw = read_file_bytes(path, "a .mat file", DataError) if data is None else data
    if raw[512:520] == _HDF5_SIGNATURE or raw.startswith(b"MATLAB 7.3"):
        raise _v73(path)
    import scipy.io  # here, not at the top: export and import of CSV and UFF start without it

    try:
        variables = scipy.io.loadmat(io.BytesIO(raw), squeeze_me=True)
    except NotImplementedError:  # scipy's word for a v7.3 header
        raise _v73(path) from None
    except Exception as exc:  # scipy reports a damaged or foreign file in many ways
        raise DataError(f"{path}: not a readable .mat file ({type(exc).__name__}: {exc})") from None
    return {k: np.asarray(v) for k, v in variables.items() if not k.startswith("__")}


def read_npz(path: str, data: bytes | None = None) -> dict[str, np.ndarray]:
    """The arrays of a numpy ``.npz`` archive (``np.savez``), by name, as saved.

    ``path`` and ``data`` are as for :func:`read_mat`.

    Raises
    ------
    DataError
        Naming the file: missing, unreadable, not an ``.npz`` archive, or holding Python
        objects (which are not loaded, for safety).

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "plant.npz")
    >>> np.savez(path, A=np.eye(2), D=np.zeros((1, 1)))
    >>> {k: v.shape for k, v in read_npz(path).items()}
    {'A': (2, 2), 'D': (1, 1)}
    """
    raw = read_file_bytes(path, "an .npz file", DataError) if data is None else data
    try:
        archive = np.load(io.BytesIO(raw), allow_pickle=False)
    except Exception as exc:  # numpy reports foreign or damaged files in many ways
        raise DataError(f"{path}: not a readable .npz file ({type(exc).__name__}: {exc})") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise DataError(f"{path}: a single array, not an .npz archive of named arrays")
    with archive:
        try:
            return {k: archive[k] for k in archive.files}
        except Exception as exc:  # object arrays (pickles) and damaged members
            raise DataError(f"{path}: cannot read its arrays ({exc})") from None


def read_variables(
    path: str, kind: str, names: Sequence[str], advice: str, data: bytes | None = None
) -> dict[str, np.ndarray]:
    """The variables of a ``.mat`` or ``.npz`` file (:func:`read_mat`, :func:`read_npz`), with
    each of ``names`` among them.

    Parameters
    ----------
    path : str
        The file.
    kind : {"mat", "npz"}
        Its format.
    names : sequence of str
        The variables the caller needs.
    advice : str
        How to name them, for the message (``"name A, B, C, D in this order"``).
    data : bytes, optional
        The file's content, already read; by default the file is read.

    Raises
    ------
    ParameterError
        On ``variables``, naming the first of ``names`` the file lacks and listing what it holds.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "rec.npz")
    >>> np.savez(path, u=np.zeros(3))
    >>> read_variables(path, "npz", ("x", "y"), "x, y")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: variables: /...rec.npz has no variable 'x'; it holds u (x, y)
    """
    held = read_mat(path, data) if kind == "mat" else read_npz(path, data)
    require_variables(held, names, path, advice)
    return held


def require_variables(
    held: dict[str, np.ndarray], names: Sequence[str], path: str, advice: str
) -> None:
    """Refuse ``held`` (a file's variables) when it lacks one of ``names``.

    Raises
    ------
    ParameterError
        On ``variables``, naming the first of ``names`` missing and listing what ``held`` holds,
        with ``advice``.

    Examples
    --------
    >>> require_variables({"Txy": np.ones(2)}, ("f", "H"), "tfe.mat", "f, H")
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: variables: tfe.mat has no variable 'f'; it holds Txy (f, H)
    """
    for name in names:
        if name not in held:
            holds = ", ".join(sorted(held)) or "nothing"
            raise ParameterError(
                "variables", f"{path} has no variable {name!r}; it holds {holds} ({advice})"
            )


def default_variables(
    held: dict[str, np.ndarray],
    defaults: Sequence[str],
    path: str,
    advice: str,
    aliases: Mapping[str, Sequence[str]] | None = None,
) -> tuple[str, ...]:
    """The variables of ``held`` that default names find: each as it is, else ignoring case,
    else by its ``aliases``; a default none finds is kept as it is (for
    :func:`require_variables` to report, or for an optional one to be absent).

    Raises
    ------
    ParameterError
        On ``variables`` when two variables fit one default, differing only in case.

    Examples
    --------
    >>> held = {"F": np.ones(2), "H": np.ones(2), "Coherence": np.ones(2)}
    >>> default_variables(held, ("f", "H", "coh"), "tfe.mat", "f, H, coh", {"coh": ("coherence",)})
    ('F', 'H', 'Coherence')
    """
    aliases = dict(aliases or {})
    names = []
    for name in defaults:
        matches = find_name(held, (name, *aliases.get(name, ())))
        if len(matches) > 1:
            raise ParameterError(
                "variables",
                f"{path} has variables {', '.join(matches)}, which all fit {name}; {advice}",
            )
        names.append(matches[0] if matches else name)
    return tuple(names)


def mat_bytes(variables: dict[str, object]) -> bytes:
    """A ``.mat`` file (format 5) holding ``variables``, as bytes.

    Parameters
    ----------
    variables : dict of str to array_like or str
        Valid MATLAB names (a letter, then letters, digits, ``_``; at most 63 characters) to
        numbers, arrays (1-D ones become columns) or text.

    Returns
    -------
    bytes
        What ``scipy.io.savemat`` writes; MATLAB and Octave ``load`` it.

    Raises
    ------
    ParameterError
        On ``variables`` for a name MATLAB would refuse.

    Examples
    --------
    >>> import scipy.io
    >>> data = mat_bytes({"H": np.array([1 + 2j, 3.0])})
    >>> scipy.io.loadmat(io.BytesIO(data))["H"].shape  # a column, as tfestimate gives it
    (2, 1)
    """
    for name in variables:
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,62}", name):
            raise ParameterError("variables", f"{name!r} is not a valid MATLAB variable name")
    import scipy.io

    buffer = io.BytesIO()
    scipy.io.savemat(buffer, variables, format="5", oned_as="column")
    return buffer.getvalue()


def _v73(path: str) -> DataError:
    return DataError(
        f"{path}: a MATLAB -v7.3 (HDF5) file, which ppftool cannot read; save it with "
        "save(..., '-v7') instead"
    )
