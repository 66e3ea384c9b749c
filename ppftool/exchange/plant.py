"""``import plant``: a continuous plant from another tool as a ``/model`` group.

Two forms. A state space ``A, B, C, D`` from ``.mat`` (MATLAB: ``[A, B, C, D] = ssdata(sys)``,
then ``save plant.mat A B C D -v7``) or ``.npz`` (python-control: ``np.savez("plant.npz", A=sys.A,
...)``): ``B``'s columns are the inputs ``[control]`` or ``[control, disturbance]`` (volts at the
DAC), ``C`` has one row, the sensor. A sampled system (a nonzero ``Ts`` or ``dt`` variable) is
refused: ``/model`` is the continuous plant. Or a modal table from CSV, one mode per row:
``freq_hz, zeta, residue[, residue_disturbance]``, meaning

    H(s) = D + sum_n residue_n / (s^2 + 2 zeta_n w_n s + w_n^2),   w_n = 2 pi freq_hz_n,

residues in V/V (rad/s)^2 (a mode's static gain is ``residue / w_n^2``); a one-input table may add
a column ``residue_rate`` (V/V rad/s), each mode's numerator then being ``residue_n +
residue_rate_n s`` (what ``identify`` fits, and ``export --what identified`` writes); the
feedthrough ``D`` (one value per input) from the ``feedthrough`` option or a ``# feedthrough =
D[, D_dist]`` comment line (the option wins; default 0). The state space is then
:func:`ppftool.numerics.modal.modal_blocks`'s, mode by mode in the table's order.

The group is :func:`ppftool.model_imported.imported_model_record`'s, with the source attributes.
"""

from collections.abc import Mapping, Sequence

import numpy as np

from ppftool.errors import DataError, ParameterError
from ppftool.exchange.checks import real_values, require_finite
from ppftool.exchange.csv_table import map_columns, read_csv_table
from ppftool.exchange.matfile import read_variables
from ppftool.exchange.provenance import (
    Imported,
    check_options_apply,
    file_format,
    read_source,
    source_attributes,
)
from ppftool.model_imported import imported_model_record
from ppftool.numerics.modal import modal_blocks
from ppftool.numerics.system import System

VARIABLES = ("A", "B", "C", "D")
"""The default ``.mat``/``.npz`` variables of the state space."""

SAMPLE_TIME_VARIABLES = ("Ts", "dt")
"""Variables that, nonzero, mark a sampled system (MATLAB's ``Ts``, python-control's ``dt``)."""

CSV_NAMES = ("freq_hz", "zeta", "residue", "residue_disturbance", "residue_rate")
"""The modal table's columns (``columns`` maps them to the file's own names)."""


def read_plant(
    path: str,
    fmt: str | None = None,
    *,
    variables: Sequence[str] | None = None,
    columns: Mapping[str, str] | None = None,
    feedthrough: Sequence[float] | None = None,
    adc_gain: float = 1.0,
    data: bytes | None = None,
) -> Imported:
    """Read a continuous plant into a ``/model`` group.

    Parameters
    ----------
    path : str
        The file.
    fmt : {"mat", "npz", "csv"}, optional
        Its format; by default from the suffix.
    variables : sequence of 4 str, optional
        ``.mat``/``.npz``: the names of A, B, C, D (default :data:`VARIABLES`).
    columns : mapping of str to str, optional
        CSV: ppftool name (:data:`CSV_NAMES`) to the file's column name.
    feedthrough : sequence of float, optional
        CSV: ``D`` of the control (and disturbance) input, V/V; by default the file's
        ``# feedthrough = ...`` line, else 0.
    adc_gain : float
        The A/D board's gain in front of the converter, stored for ``measure`` and ``run``.
    data : bytes, optional
        The file's content, already read (``path`` then only names it); by default the file is
        read.

    Returns
    -------
    Imported
        ``stage = "model"``.

    Raises
    ------
    ParameterError
        On ``format``, ``variables``, ``columns``, ``feedthrough`` or ``adc_gain`` when they do
        not fit the file.
    DataError
        Naming the file: unreadable, a sampled system, matrices of the wrong shape, complex or
        non-finite entries, a mode with a frequency that is not positive or a damping ratio
        outside (0, 1).

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "modes.csv")
    >>> with open(path, "w") as out:
    ...     _ = out.write("# feedthrough = 0.1\\nfreq_hz,zeta,residue\\n10,0.02,3947.8\\n")
    >>> m = read_plant(path).record
    >>> m["freq_hz"].round(9).tolist(), m["D"].tolist(), round(float(m["dc_gain"][0]), 4)
    ([10.0], [[0.1]], 1.1)
    """
    kind = file_format(path, fmt, ("mat", "npz", "csv"))
    check_options_apply(
        kind,
        path,
        {
            "variables": (variables, ("mat", "npz")),
            "columns": (columns, ("csv",)),
            "feedthrough": (feedthrough, ("csv",)),
        },
    )
    raw = read_source(path, kind, data)
    if kind == "csv":
        system, used = _from_table(path, raw, columns, feedthrough)
    else:
        system, used = _from_state_space(path, raw, kind, variables)
    record = {
        **imported_model_record(system, adc_gain=adc_gain),
        **source_attributes("plant", path, kind, raw),
    }
    parameters = {"file": path, "format": kind, **used, "adc_gain": adc_gain}
    return Imported("model", record, parameters)


def _from_state_space(path: str, raw: bytes, kind: str, variables: Sequence[str] | None):
    names = tuple(VARIABLES if variables is None else variables)
    if len(names) != 4:
        raise ParameterError(
            "variables", f"name A, B, C and D, in this order (got {','.join(names)})"
        )
    held = read_variables(
        path,
        kind,
        names,
        "from MATLAB save the matrices: [A, B, C, D] = ssdata(sys); "
        "save(file, 'A', 'B', 'C', 'D', '-v7')",
        raw,
    )
    for name in SAMPLE_TIME_VARIABLES:
        if name in held:
            step = real_values(held[name], name, path).ravel()
            if step.size != 1 or step[0] != 0:
                raise DataError(
                    f"{path}: {name} = {step.tolist()} marks a sampled system; import plant takes "
                    "a continuous one (convert it first, e.g. d2c in MATLAB)"
                )
    A, B, C, D = (_matrix(held[n], n, path) for n in names)
    A = A.reshape(1, 1) if A.ndim == 0 else A  # a squeezed 1x1
    n = A.shape[0] if A.ndim == 2 else 0
    if A.ndim != 2 or A.shape[1] != n or n == 0:
        raise DataError(f"{path}: {names[0]} has shape {A.shape}; expected a square matrix")
    B = _as_columns(B, n)
    C = C.reshape(1, -1) if C.ndim < 2 else C
    D = D.reshape(1, -1) if D.ndim < 2 else D
    expected = {
        names[1]: (B.ndim == 2 and B.shape[0] == n and B.shape[1] in (1, 2), f"({n}, 1 or 2)"),
        names[2]: (C.shape == (1, n), f"(1, {n}): one row, the sensor"),
        names[3]: (D.shape == (1, B.shape[-1]), f"(1, {B.shape[-1]})"),
    }
    for name, (fits, shape) in expected.items():
        if not fits:
            value = {names[1]: B, names[2]: C, names[3]: D}[name]
            raise DataError(f"{path}: {name} has shape {value.shape}; expected {shape}")
    return System(A, B, C, D), {"variables": list(names)}


def _matrix(value, name: str, path: str) -> np.ndarray:
    value = real_values(value, name, path)
    bad = np.argwhere(~np.isfinite(value))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        where = "(" + ",".join(str(i + 1) for i in index) + ")" if index else ""
        raise DataError(f"{path}: {name}{where} is {value[index]} (expected finite matrix entries)")
    return value


def _as_columns(B: np.ndarray, n: int) -> np.ndarray:
    """B as (n, inputs): a squeezed .mat vector is one input's column, or one state's row."""
    if B.ndim == 0:
        return B.reshape(1, 1)
    if B.ndim == 1:
        return B.reshape(n, 1) if B.size == n else B.reshape(1, -1)
    return B


def _from_table(path: str, raw: bytes, columns: Mapping[str, str] | None, feedthrough):
    table = read_csv_table(path, raw)
    expected = (
        "freq_hz,zeta,residue[,residue_disturbance or ,residue_rate] or a mapping such as "
        "freq_hz=Frequency,zeta=Damping,residue=Residue"
    )
    found = map_columns(table, columns, CSV_NAMES, CSV_NAMES[:3], expected)

    def position(i: int) -> str:
        return f"{path} line {table.line_of(i)}"

    values = {}
    for name, column in found.items():
        values[name] = table.column(column)
        require_finite(values[name], column, position)
    for name in ("freq_hz", "zeta"):
        bad = np.flatnonzero(values[name] <= 0)
        if bad.size:
            i = int(bad[0])
            raise DataError(
                f"{position(i)}: {found[name]} {values[name][i]:.6g} is not positive (a mode "
                "needs a frequency and damping above 0)"
            )
    overdamped = np.flatnonzero(values["zeta"] >= 1)
    if overdamped.size:
        i = int(overdamped[0])
        raise DataError(
            f"{position(i)}: {found['zeta']} {values['zeta'][i]:.6g} is not below 1 (a mode's "
            "damping ratio lies between 0 and 1; in percent? divide by 100)"
        )
    inputs = [n for n in CSV_NAMES[2:4] if n in found]
    d = _feedthrough(table, feedthrough, len(inputs), path)
    omega = 2 * np.pi * values["freq_hz"]
    if "residue_rate" in found:
        if len(inputs) > 1:
            raise DataError(
                f"{path}: a residue_rate column is read for a one-input table only (the "
                f"table has {found['residue_disturbance']} too)"
            )
        # the numerator residue + rate s: the mode's coordinate and its rate both seen
        ones = np.ones((omega.size, 1))
        rows = (values["residue"][None, :], values["residue_rate"][None, :])
        system = modal_blocks(omega, values["zeta"], ones, rows[0], [d], c_rate=rows[1])
    else:
        b = np.column_stack([values[n] for n in inputs])
        system = modal_blocks(omega, values["zeta"], b, np.ones((1, omega.size)), [d])
    return system, {"columns": found, "feedthrough": d}


def _feedthrough(table, option, inputs: int, path: str) -> list[float]:
    """D per input: the option, else the ``# feedthrough =`` line, else zeros."""
    if option is not None:
        values = [float(v) for v in option]
        if not 1 <= len(values) <= inputs or not np.all(np.isfinite(values)):
            raise ParameterError(
                "feedthrough",
                f"give 1 to {inputs} finite value(s), one per input of {path} "
                f"(got {','.join(map(str, option))})",
            )
    else:
        text = table.setting("feedthrough")
        if text is None:
            return [0.0] * inputs
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            values = []
        if not 1 <= len(values) <= inputs or not np.all(np.isfinite(values)):
            raise DataError(
                f"{path}: '# feedthrough = {text}' should give 1 to {inputs} number(s), one "
                "per input"
            )
    return values + [0.0] * (inputs - len(values))
