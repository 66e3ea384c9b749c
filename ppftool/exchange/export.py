"""What ``ppftool export`` takes out of a stage file, for other tools.

Each ``what`` is one group's results: ``frf`` and ``records`` come from ``/measure``, ``model``
from ``/model``, ``identified`` from ``/identify``, ``controller`` from ``/discretize`` and
``run`` from ``/run``. Each has up to three forms: named columns for a CSV file (:class:`Table`),
named variables for a ``.mat`` file (a dict for :func:`~ppftool.exchange.matfile.mat_bytes`) and
UFF type 58 records (:class:`~ppftool.exchange.uff.Uff58Record`); :func:`export_bytes` encodes
one with the writers of :mod:`ppftool.exchange`. The names are those ``ppftool import`` reads by
default, so an export imports back to the same datasets.

A plant's CSV form is its modal table, the form ``import plant`` reads: per mode ``freq_hz``,
``zeta`` and a real ``residue`` per input, ``H(s) = D + sum residue / (s^2 + 2 zeta w s + w^2)``
with ``w = 2 pi freq_hz``, the feedthrough ``D`` in a ``# feedthrough = ...`` comment line. A
plant with real poles, or whose modes have a term in ``s`` in their numerators (not a sum of
such modes), is refused rather than written approximately.

Units are those of the stage files (docs/FORMAT.md): SI, Hz where a name ends in ``_hz``, volts
for the signals, rad/s for poles and zeros.
"""

import os
from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError, Hint, ParameterError, StageFileError
from ppftool.exchange.csv_table import csv_table_bytes
from ppftool.exchange.matfile import mat_bytes
from ppftool.exchange.uff import Uff58Record, uff58_bytes
from ppftool.model import model_adc_gain
from ppftool.numerics.modal import modal_fractions
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.numerics.system import System
from ppftool.stagefile import StageFile

SUFFIXES = {".csv": "csv", ".mat": "mat", ".uff": "uff", ".unv": "uff"}
"""The format an output file's suffix implies when no format is given."""

SENSOR_NODE, EXCITATION_NODE, DISTURBANCE_NODE = 1, 2, 3
"""The UFF node numbers of the signals: the sensor (response), the excitation or control patch
(reference) and the disturbance patch; every direction is 0 (a scalar: volts)."""

FUNCTION_TIME, FUNCTION_FRF, FUNCTION_COHERENCE = 1, 4, 6
"""UFF 58 function types: a time response, a frequency response function, a coherence."""

MEASURE_ATTRIBUTES = (
    "fs",
    "nperseg",
    "noverlap",
    "window",
    "detrend",
    "n_averages",
    "estimator",
    "excitation",
    "clipped_fraction",
)
"""The ``/measure`` attributes an FRF export carries, where the group has them."""

# Above this, a mode's term in s (relative to the largest residue of its input, at the mode's
# frequency) is real content, not the rounding of an eigen-decomposition: the modal table would
# misrepresent the plant.
MAX_RATE_TERM = 1e-9


@dataclass(frozen=True)
class Table:
    """Named columns of one length, for a CSV file with a header line.

    Attributes
    ----------
    names : tuple of str
        The header's column names.
    columns : tuple of ndarray
        One float64 array per name, all of one length.
    comments : tuple of str
        Lines written first as ``# ...`` comments (units, conventions, attributes).
    """

    names: tuple
    columns: tuple
    comments: tuple = ()


def export_format(what: str, output: str, format: str | None = None) -> str:
    """The format to write: ``format`` when given, else the one ``output``'s suffix implies.

    Parameters
    ----------
    what : str
        One of :data:`WHATS`.
    output : str
        The output file (``-``: stdout, which needs ``format``).
    format : {"csv", "mat", "uff"}, optional

    Raises
    ------
    ParameterError
        On ``what`` for an unknown one; on ``format`` for an unknown format, a suffix that names
        none, or a format this ``what`` is not written in.

    Examples
    --------
    >>> export_format("frf", "beam_frf.unv"), export_format("model", "-", "mat")
    ('uff', 'mat')
    """
    if what not in WHATS:
        raise ParameterError("what", f"must be one of {', '.join(WHATS)} (got {what!r})")
    if format is None:
        suffix = os.path.splitext(output)[1].lower()
        if suffix not in SUFFIXES:
            raise ParameterError(
                "format",
                f"cannot tell the format from the output {output!r}: give csv, mat or uff, or "
                f"an output ending .csv, .mat, .uff or .unv",
            )
        format = SUFFIXES[suffix]
    format = format.lower()
    formats = WHATS[what][1]
    if format not in ("csv", "mat", "uff"):
        raise ParameterError("format", f"must be csv, mat or uff (got {format!r})")
    if format not in formats:
        raise ParameterError(
            "format",
            f"{{what}} is written as {' or '.join(formats)}, not {format}",
            what=Hint("what", python=repr(what), command_line=what),
        )
    return format


def export_content(stage_file: StageFile, what: str, format: str):
    """What ``what`` takes out of ``stage_file`` in ``format``, before encoding.

    Parameters
    ----------
    stage_file : StageFile
    what : str
        One of :data:`WHATS`.
    format : {"csv", "mat", "uff"}

    Returns
    -------
    Table, dict or list of Uff58Record
        For ``csv``, ``mat`` and ``uff``.

    Raises
    ------
    StageFileError
        Naming the group or the dataset the file lacks (for ``records``, ``/measure/time``).
    DataError
        For a plant's CSV when it is not a sum of second-order modes.
    ParameterError
        As :func:`export_format`.
    """
    format = export_format(what, "-", format)
    stage, forms = _EXPORTERS[what]
    group = stage_file.require(stage, f"export --what {what}")
    if what == "run" and "t" not in group:
        raise DataError(
            f"{stage_file.name}: /run holds no time records (run --store none): nothing to export"
        )
    return forms[format](stage_file, group)


def export_bytes(stage_file: StageFile, what: str, format: str, *, binary: bool = True) -> bytes:
    """The file ``export`` writes: :func:`export_content`, encoded.

    Parameters
    ----------
    stage_file, what, format
        As for :func:`export_content`.
    binary : bool
        UFF only: binary 58 records (doubles, exact) rather than ASCII ones (the writer's
        fixed-width fields, about 12 significant digits).

    Returns
    -------
    bytes
        A CSV file with a header line (numbers to 17 significant digits, exact), a ``.mat`` file
        (MATLAB 5 format, loadable by MATLAB/Octave ``load`` and ``scipy.io.loadmat``) or a UFF
        file of type 58 records.
    """
    format = export_format(what, "-", format)
    content = export_content(stage_file, what, format)
    if format == "csv":
        return csv_table_bytes(content.names, content.columns, content.comments)
    if format == "mat":
        return mat_bytes(content)
    return uff58_bytes(content, binary=binary)


# --------------------------------------------------------------------------------------------
# /measure: the FRF and the records


def _present(group: dict, names) -> dict:
    """The attributes of ``group`` among ``names`` that hold a value."""
    return {k: group[k] for k in names if group.get(k) is not None}


def _attribute_lines(attributes: dict) -> tuple:
    return tuple(f"{k} = {v}" for k, v in attributes.items())


def _frf(stage_file: StageFile) -> tuple:
    """``freq_hz``, ``H`` and ``{"coherence": ...}`` of ``/measure`` (or a StageFileError naming
    the dataset it lacks); no coherence for an imported FRF that came without one (its coherence
    is ones), so that it imports back as it was."""
    needed = "export --what frf"
    freq_hz, H = stage_file.items("measure", ("freq_hz", "H"), needed)
    given = stage_file.groups["measure"].get("coherence_given", True)
    coherence = {"coherence": stage_file.item("measure", "coherence", needed)} if given else {}
    return freq_hz, H, coherence


def _frf_table(stage_file: StageFile, m: dict) -> Table:
    freq_hz, H, coherence = _frf(stage_file)
    return Table(
        ("freq_hz", "H_re", "H_im", *coherence),
        (freq_hz, H.real, H.imag, *coherence.values()),
        (
            f"ppftool export --what frf of {stage_file.name} /measure",
            "freq_hz: Hz; H = H_re + j H_im: sensor volts per excitation volt (V/V), Y/X"
            + ("; coherence: magnitude-squared" if coherence else ""),
            *_attribute_lines(_present(m, MEASURE_ATTRIBUTES)),
        ),
    )


def _frf_variables(stage_file: StageFile, m: dict) -> dict:
    freq_hz, H, coherence = _frf(stage_file)
    coh = {"coh": coherence["coherence"]} if coherence else {}
    return {"f": freq_hz, "H": H} | coh | _present(m, MEASURE_ATTRIBUTES)


def _frf_records(stage_file: StageFile, m: dict) -> list:
    freq_hz, H, coherence = _frf(stage_file)
    common = dict(
        x=freq_hz,
        response_node=SENSOR_NODE,
        response_direction=0,
        reference_node=EXCITATION_NODE,
        reference_direction=0,
        abscissa_unit="Hz",
    )
    frf = Uff58Record(
        function_type=FUNCTION_FRF,
        data=H,
        id1="ppftool FRF: sensor volts per excitation volt",
        ordinate_unit="V/V",
        id2=", ".join(_attribute_lines(_present(m, ("estimator", "n_averages")))),
        **common,
    )
    return [frf] + [
        Uff58Record(
            function_type=FUNCTION_COHERENCE,
            data=c,
            id1="ppftool coherence: sensor and excitation",
            ordinate_unit="",
            **common,
        )
        for c in coherence.values()
    ]


def _time_records(stage_file: StageFile, m: dict) -> tuple:
    """``t, x, y, fs`` of ``/measure/time``, or the StageFileError saying how to get them."""
    time = m.get("time")
    if not isinstance(time, dict) or "x" not in time or "y" not in time:
        raise StageFileError(
            f"export --what records needs /measure/time/x and y; {stage_file.name} has none: "
            f"run 'ppftool measure --save-time' (or 'ppftool import records')"
        )
    if m.get("fs") is None:
        raise StageFileError(
            f"export --what records needs the sampling rate, /measure's fs attribute; "
            f"{stage_file.name} has none"
        )
    fs = float(m["fs"])
    return np.arange(time["x"].size) / fs, time["x"], time["y"], fs


def _records_table(stage_file: StageFile, m: dict) -> Table:
    t, x, y, fs = _time_records(stage_file, m)
    return Table(
        ("t", "x", "y"),
        (t, x, y),
        (
            f"ppftool export --what records of {stage_file.name} /measure/time",
            "t: s (sample index / fs); x: excitation, V; y: sensor, V",
            f"fs = {fs!r}",
        ),
    )


def _records_variables(stage_file: StageFile, m: dict) -> dict:
    _, x, y, fs = _time_records(stage_file, m)
    return {"x": x, "y": y, "fs": fs}


def _records_records(stage_file: StageFile, m: dict) -> list:
    t, x, y, _ = _time_records(stage_file, m)
    return [
        _time_record(t, x, EXCITATION_NODE, "ppftool record x: excitation volts"),
        _time_record(t, y, SENSOR_NODE, "ppftool record y: sensor volts"),
    ]


def _time_record(t, values, node: int, description: str) -> Uff58Record:
    return Uff58Record(
        function_type=FUNCTION_TIME,
        x=t,
        data=values,
        response_node=node,
        response_direction=0,
        reference_node=EXCITATION_NODE,
        reference_direction=0,
        id1=description,
        abscissa_unit="s",
        ordinate_unit="V",
    )


# --------------------------------------------------------------------------------------------
# plants: /model and /identify


def _poles(system: System) -> np.ndarray:
    """One member of each conjugate pair (Im > 0) and every real pole, by |p| (rad/s)."""
    p = system.poles()
    p = p[p.imag >= 0]
    return p[np.argsort(np.abs(p), kind="stable")]


def _model_variables(stage_file: StageFile, m: dict) -> dict:
    system = stage_file.system("model", "export --what model")
    out = {
        "A": system.A,
        "B": system.B,
        "C": system.C,
        "D": system.D,
        "poles": _poles(system).astype(complex),
        **_present(m, ("freq_hz", "zeta", "dc_gain")),
        "adc_gain": model_adc_gain(m),
    }
    if m.get("zeros") is not None:
        out["zeros"] = np.asarray(m["zeros"], dtype=complex)
    for key in ("input_names", "output_names"):
        if m.get(key) is not None:
            out[key] = np.array(list(m[key]), dtype=object)
    return out


def _identified_variables(stage_file: StageFile, i: dict) -> dict:
    out = {
        "A": i["A"],
        "B": i["B"],
        "C": i["C"],
        "D": i["D"],
        "poles": np.asarray(i["poles"], dtype=complex),
        "zeros": np.asarray(i["zeros"], dtype=complex),
        "freq_hz": i["modes"]["freq_hz"],
        "zeta": i["modes"]["zeta"],
        "H_fit": i["H_fit"],
    }
    if "measure" in stage_file.groups:
        out["f"] = stage_file.groups["measure"]["freq_hz"]  # the lines of H_fit
    return out | _present(i, ("gain", "dc_gain", "fmin", "fmax", "fit_error_db", "residual"))


def _model_table(stage_file: StageFile, m: dict) -> Table:
    return _modal_table(stage_file, "model", stage_file.system("model", "export --what model"))


def _identified_table(stage_file: StageFile, i: dict) -> Table:
    system = stage_file.system("identify", "export --what identified")
    return _modal_table(stage_file, "identify", system)


def _modal_table(stage_file: StageFile, stage: str, system: System) -> Table:
    """The plant's modal table, or a DataError when the plant is not a sum of second-order
    modes with real residues."""
    where = f"{stage_file.name} /{stage}"
    outputs, inputs = system.D.shape
    if outputs != 1 or inputs not in (1, 2):
        raise DataError(
            f"{where}: the modal table holds one output and one or two inputs "
            f"(the plant has {outputs} and {inputs}); write the plant with {{format}}",
            format=Hint("format", python="'mat'", command_line="mat"),
        )
    fractions = modal_fractions(system, f"{where}'s plant")
    if not fractions.paired.all():
        real = fractions.poles[~fractions.paired].real
        raise DataError(
            f"{where}: the plant has real poles ({', '.join(f'{p:.6g}' for p in real)} rad/s), "
            f"which a modal table of second-order modes cannot hold; write it with {{format}}",
            format=Hint("format", python="'mat'", command_line="mat"),
        )
    p = fractions.poles
    R = fractions.residues[:, 0, :]  # (modes, inputs)
    # R / (s - p) + conj(R) / (s - conj(p)) = (2 Re(R) s - 2 Re(R conj(p))) / (s^2 + ...)
    residue = -2 * (R * np.conj(p)[:, None]).real
    rate = 2 * R.real
    scale = np.abs(residue).max(axis=0, initial=0.0)
    # a term in s beyond rounding is real content: a one-input table holds it as residue_rate
    with_rate = bool((np.abs(rate) * np.abs(p)[:, None] > MAX_RATE_TERM * scale).any())
    if with_rate and inputs > 1:
        raise DataError(
            f"{where}: the plant's modes have terms in s in their numerators (complex residues), "
            "which a two-input modal table cannot hold; write the plant with {format}",
            format=Hint("format", python="'mat'", command_line="mat"),
        )
    freq_hz, zeta = pole_frequency_damping(p)
    order = np.argsort(freq_hz, kind="stable")
    names = ("freq_hz", "zeta", "residue", "residue_disturbance")[: 2 + inputs]
    columns = (freq_hz[order], zeta[order], *(residue[order, k] for k in range(inputs)))
    if with_rate:
        names, columns = (*names, "residue_rate"), (*columns, rate[order, 0])
    feedthrough = ", ".join(f"{d:.17g}" for d in system.D[0])
    return Table(
        names,
        columns,
        (
            f"ppftool export of {where}: the plant as a sum of second-order modes",
            "H(s) = feedthrough + sum (residue + residue_rate s) / (s^2 + 2 zeta w s + w^2), "
            "w = 2 pi freq_hz; freq_hz: Hz; residue: V/V rad^2/s^2; residue_rate (when there): "
            "V/V rad/s; " + ("inputs [control, disturbance]" if inputs == 2 else "input [control]"),
            f"feedthrough = {feedthrough}",
        ),
    )


# --------------------------------------------------------------------------------------------
# /discretize: the controller


def _controller_variables(stage_file: StageFile, z: dict) -> dict:
    # here, not at the top: the design and discretize stack (scipy.signal, scipy.optimize) is for
    # the controller alone, and `export --what frf` should start as fast as `show`
    from ppftool.discretize import discretization_from_record
    from ppftool.emit import mat_dict

    return mat_dict(discretization_from_record(z))


def _controller_table(stage_file: StageFile, z: dict) -> Table:
    t = z["filters"]
    return Table(
        ("target_hz", "freq_hz", "zeta", "gain"),
        (t["target_hz"], t["freq_hz"], t["zeta"], t["gain"]),
        (
            f"ppftool export --what controller of {stage_file.name} /discretize",
            "each filter gain w^2 / (s^2 + 2 zeta w s + w^2), w = 2 pi freq_hz (Hz), mapped to "
            "the z-plane; u = sign (sum of the filters)(y - feedthrough_compensation u_held)",
            *_attribute_lines(
                {
                    "fs": float(z["fs"]),
                    "method": z["method"],
                    "prewarp": bool(z["prewarp"]),
                    "delay": float(z["delay"]),
                    "sign": int(z["sign"]),
                    "feedthrough_compensation": float(z.get("feedthrough_compensation", 0.0)),
                }
            ),
        ),
    )


# --------------------------------------------------------------------------------------------
# /run: the time history

RUN_SIGNALS = {
    "d": (DISTURBANCE_NODE, "disturbance volts"),
    "y": (SENSOR_NODE, "sensor volts as the ADC read them"),
    "u": (EXCITATION_NODE, "control volts as the DAC wrote them"),
}
"""The ``/run`` signals an export carries, beside the time ``t``: UFF node and meaning."""

RUN_ATTRIBUTES = ("fs", "decimate", "t_on", "duration", "feedthrough_compensation")
"""The ``/run`` attributes a ``.mat`` or CSV export of the run carries, where present."""


def _run_table(stage_file: StageFile, r: dict) -> Table:
    return Table(
        ("t", *RUN_SIGNALS),
        (r["t"], *(r[k] for k in RUN_SIGNALS)),
        (
            f"ppftool export --what run of {stage_file.name} /run",
            "t: s; " + "; ".join(f"{k}: {meaning}" for k, (_, meaning) in RUN_SIGNALS.items()),
            *_attribute_lines(_present(r, RUN_ATTRIBUTES)),
        ),
    )


def _run_variables(stage_file: StageFile, r: dict) -> dict:
    fine = {k: r[k] for k in ("t_fine", "y_fine") if k in r}
    return {k: r[k] for k in ("t", *RUN_SIGNALS)} | fine | _present(r, RUN_ATTRIBUTES)


def _run_records(stage_file: StageFile, r: dict) -> list:
    return [
        _time_record(r["t"], r[k], node, f"ppftool run {k}: {meaning}")
        for k, (node, meaning) in RUN_SIGNALS.items()
    ]


_EXPORTERS = {
    "frf": ("measure", {"csv": _frf_table, "mat": _frf_variables, "uff": _frf_records}),
    "records": (
        "measure",
        {"csv": _records_table, "mat": _records_variables, "uff": _records_records},
    ),
    "model": ("model", {"csv": _model_table, "mat": _model_variables}),
    "identified": ("identify", {"csv": _identified_table, "mat": _identified_variables}),
    "controller": ("discretize", {"csv": _controller_table, "mat": _controller_variables}),
    "run": ("run", {"csv": _run_table, "mat": _run_variables, "uff": _run_records}),
}

WHATS = {what: (stage, tuple(forms)) for what, (stage, forms) in _EXPORTERS.items()}
"""Each ``what``: the stage group it comes from and the formats it can be written in."""
