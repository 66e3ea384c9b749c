"""Universal file format (UFF/UNV) data set 58, "function at nodal DOF", through pyuff.

What modal-test software writes for FRFs (function type 4), coherences (6) and time responses
(1): one record per response/reference pair of node and direction, with its abscissa (Hz or s)
and its ordinate, real or complex. Reading accepts ASCII and binary (58b) records and skips the
file's other data sets. Writing keeps what the format can carry: binary records store every value
as float64, the abscissa too (uneven spacing), so they read back exactly; ASCII records hold 12
significant digits of the ordinate and, as the format has it, 6 of the abscissa (an even grid
as its first value and step, so the lines stay distinct and increasing; an uneven one value by
value).
"""

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.stagefile import read_file_bytes

FUNCTION_TYPES = {1: "time response", 4: "FRF", 6: "coherence"}
"""The UFF 58 function types ppftool reads and writes, by number."""

_ABSCISSA_DATA_TYPE = {1: 17, 4: 18, 6: 18}  # UFF record 8: 17 time, 18 frequency
_EVEN_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class Uff58Record:
    """One UFF 58 record: a function of frequency or time at a response/reference DOF pair.

    Attributes
    ----------
    function_type : int
        As UFF 58 numbers them: 1 time response, 4 FRF, 6 coherence (others are read as found).
    x : ndarray, shape (n,)
        The abscissa: Hz for FRFs and coherences, s for time responses.
    data : ndarray, shape (n,)
        The ordinate, real or complex.
    response_node, response_direction, reference_node, reference_direction : int
        The DOFs (directions: 0 scalar, +-1..+-3 translations, +-4..+-6 rotations).
    id1 : str
        ID line 1, the function's description.
    abscissa_unit, ordinate_unit : str
        The axis unit labels (``""`` when the file has none).
    id2 : str
        ID line 2 (``ppftool export`` puts the estimator and the number of averages there).
    """

    function_type: int
    x: np.ndarray
    data: np.ndarray
    response_node: int = 1
    response_direction: int = 0
    reference_node: int = 1
    reference_direction: int = 0
    id1: str = ""
    abscissa_unit: str = ""
    ordinate_unit: str = ""
    id2: str = ""

    @property
    def dofs(self) -> str:
        """``response NODE:DIR, reference NODE:DIR``, as messages name a record."""
        return (
            f"response {self.response_node}:{self.response_direction}, "
            f"reference {self.reference_node}:{self.reference_direction}"
        )


def read_uff58(path: str, data: bytes | None = None) -> list[Uff58Record]:
    """Every data set 58 of a UFF file, in file order.

    Parameters
    ----------
    path : str
        The file (ASCII or binary records; other data sets are skipped); with ``data``, the
        name messages give it.
    data : bytes, optional
        The file's content, already read (from stdin, say); by default the file is read.

    Returns
    -------
    list of Uff58Record

    Raises
    ------
    DataError
        Naming the file: missing or unreadable, damaged, or holding no data set 58.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "frf.uff")
    >>> f = np.linspace(1.0, 100.0, 8)
    >>> frf = Uff58Record(4, f, 1 / (1 + 1j * f), response_node=3, id1="drive point")
    >>> with open(path, "wb") as out:
    ...     _ = out.write(uff58_bytes([frf], binary=True))
    >>> (back,) = read_uff58(path)
    >>> back.function_type, back.dofs, back.id1, bool(np.array_equal(back.data, frf.data))
    (4, 'response 3:0, reference 1:0', 'drive point', True)
    """
    if data is None:
        read_file_bytes(path, "a UFF file", DataError)  # one message for missing or unreadable
        indices, sets = _read_sets(path, path)
    else:
        with tempfile.TemporaryDirectory() as folder:  # pyuff reads files only
            copy = os.path.join(folder, "data.uff")
            with open(copy, "wb") as out:
                out.write(data)
            indices, sets = _read_sets(copy, path)
    if not indices:
        raise DataError(
            f"{path}: no UFF data set 58 (function at nodal DOF) in it; an FRF or time record "
            "must be a type 58 set"
        )
    sets = [sets] if isinstance(sets, dict) else sets
    return [_record(s, path) for s in sets]


def _read_sets(path: str, name: str) -> tuple[list[int], list | dict]:
    """The indices of the file's data sets 58 and pyuff's reading of them; ``name`` for
    messages."""
    import pyuff

    try:
        uff = pyuff.UFF(path)
        indices = [int(i) for i in np.flatnonzero(np.asarray(uff.get_set_types()) == 58)]
        return indices, uff.read_sets(indices) if indices else []
    except Exception as exc:  # pyuff raises bare Exceptions for every kind of damage
        raise DataError(f"{name}: not a readable UFF file ({exc})") from None


def uff58_bytes(records: Sequence[Uff58Record], binary: bool = False) -> bytes:
    """A UFF file of data sets 58, as bytes (written by pyuff).

    Parameters
    ----------
    records : sequence of Uff58Record
        The records, written in order; each needs at least two abscissa values, increasing.
    binary : bool
        Binary (58b) records, exact to the last bit; ASCII ones keep 12 significant digits of
        the ordinate and 6 of the abscissa.

    Returns
    -------
    bytes
        What ``pyuff.UFF(path).read_sets()`` reads back.

    Raises
    ------
    ParameterError
        On ``records`` for a record pyuff cannot write.

    Examples
    --------
    >>> t = np.arange(4) / 2500.0
    >>> text = uff58_bytes([Uff58Record(1, t, np.array([0.0, 1.0, 0.5, -0.25]))])
    >>> text.decode().splitlines()[1].strip()
    '58'
    """
    import pyuff

    chunks = []
    with tempfile.TemporaryDirectory() as folder:
        for k, record in enumerate(records):
            path = os.path.join(folder, f"record{k}.uff")
            dataset = _dataset(record, binary, k)
            try:
                pyuff.UFF(path).write_sets([dataset], "add")
            except Exception as exc:
                raise ParameterError(
                    "records", f"record {k + 1}: pyuff cannot write it ({exc})"
                ) from None
            with open(path, "rb") as handle:
                chunk = handle.read()
            chunks.append(_with_byte_count(chunk, record) if binary else chunk)
    return b"".join(chunks)


def _record(dataset: dict, path: str) -> Uff58Record:
    def text(key: str) -> str:
        value = str(dataset.get(key, "")).strip()
        return "" if value.upper() == "NONE" else value

    try:
        return Uff58Record(
            function_type=int(dataset["func_type"]),
            x=np.asarray(dataset["x"], dtype=float),
            data=np.asarray(dataset["data"]),
            response_node=int(dataset["rsp_node"]),
            response_direction=int(dataset["rsp_dir"]),
            reference_node=int(dataset["ref_node"]),
            reference_direction=int(dataset["ref_dir"]),
            id1=text("id1"),
            abscissa_unit=text("abscissa_axis_units_lab"),
            ordinate_unit=text("ordinate_axis_units_lab"),
            id2=text("id2"),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: a damaged UFF data set 58 ({exc})") from None


def _dataset(record: Uff58Record, binary: bool, k: int) -> dict:
    """The pyuff dictionary of one record."""
    import pyuff

    x = np.asarray(record.x, dtype=float)
    data = np.asarray(record.data)
    data = data.astype(complex if np.iscomplexobj(data) else float)
    if x.ndim != 1 or x.shape != data.shape or x.size < 2:
        raise ParameterError(
            "records",
            f"record {k + 1}: x and data must be 1-D, of one length, at least 2 "
            f"(got {x.shape} and {data.shape})",
        )
    step = np.diff(x)
    even = not binary and bool(np.allclose(step, step[0], rtol=_EVEN_RTOL, atol=0.0))
    return pyuff.prepare_58(
        binary=int(binary),
        id1=record.id1[:80] or "NONE",
        id2=record.id2[:80] or "NONE",
        func_type=int(record.function_type),
        rsp_node=int(record.response_node),
        rsp_dir=int(record.response_direction),
        ref_node=int(record.reference_node),
        ref_dir=int(record.reference_direction),
        data=data,
        x=x,
        abscissa_spacing=int(even),
        abscissa_spec_data_type=_ABSCISSA_DATA_TYPE.get(int(record.function_type), 0),
        abscissa_axis_units_lab=record.abscissa_unit[:20] or "NONE",
        ordinate_axis_units_lab=record.ordinate_unit[:20] or "NONE",
        orddenom_spec_data_type=0,
    )


def _with_byte_count(chunk: bytes, record: Uff58Record) -> bytes:
    """Set the binary header's byte count (record 1, field 6) to the data's real size.

    pyuff counts one float64 per point, but an uneven complex record stores three (x, re, im)
    and an uneven real one two; a reader that trusts the count would stop early.
    """
    first, second, rest = chunk.split(b"\n", 2)
    per_point = 3 if np.iscomplexobj(record.data) else 2
    count = b"%12d" % (per_point * 8 * np.asarray(record.x).size)
    return b"\n".join([first, second[:31] + count + second[43:], rest])
