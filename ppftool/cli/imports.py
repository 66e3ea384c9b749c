"""``ppftool import frf|records|plant``: a measured FRF, two recorded channels or a plant from
another tool's file, written as a stage file the pipeline takes as it takes its own.

Each command parses its options, calls one reader of :mod:`ppftool.exchange` and writes the
group it returns (``/measure`` or ``/model``) to a new stage file, or with ``--into`` added to an
existing one's groups as a re-run of that stage would (the later stages' groups are dropped).
Notes (a 0 Hz line dropped, a rate read from the file) go to stderr as ``import: note: ...``.
The file ``-`` is read from stdin, in the format ``--format`` names.
"""

import sys
from typing import Annotated, Literal

import typer

from ppftool.cli.command import Command, Group
from ppftool.cli.common import (
    ConfigOpt,
    OutputOpt,
    QuietOpt,
    VerboseOpt,
    check_output,
    inform,
    read_input,
    write_stage,
)
from ppftool.cli.options import Estimator, estimator, quantity, window
from ppftool.errors import DataError, ParameterError

app = typer.Typer(
    cls=Group,
    help="Bring a measured FRF, recorded time series or a plant from another tool into a stage "
    "file.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
"""The ``import`` command group."""

FileArg = Annotated[
    str, typer.Argument(help="The file to import ('-': stdin, with --format).", show_default=False)
]
FormatOpt = Annotated[
    Literal["csv", "mat", "npy", "npz", "uff"] | None,
    typer.Option("--format", help="The file's format [from its suffix].", case_sensitive=False),
]
IntoOpt = Annotated[
    str | None,
    typer.Option(
        help="Add the group to this stage file's groups ('-': stdin), as re-running the stage "
        "does: the later stages' groups are dropped [a new stage file]."
    ),
]
ColumnsOpt = Annotated[
    str | None,
    typer.Option(help="CSV: ppftool name=file column pairs, e.g. freq_hz=Frequency,H_re=Real."),
]

_UFF = "UFF 58"
_WELCH = "Estimate (as measure)"


@app.command(cls=Command)
def frf(
    file: FileArg,
    format_: FormatOpt = None,
    columns: ColumnsOpt = None,
    variables: Annotated[
        str | None,
        typer.Option(
            help=".mat: the frequency (Hz), FRF and coherence variables [f,H,coh; coh optional]."
        ),
    ] = None,
    record: Annotated[
        int | None,
        typer.Option(
            help="The FRF record, 1-based among the file's FRF records.", rich_help_panel=_UFF
        ),
    ] = None,
    response: Annotated[
        str | None,
        typer.Option(help="Pick the FRF record by response NODE:DIR.", rich_help_panel=_UFF),
    ] = None,
    reference: Annotated[
        str | None,
        typer.Option(help="... and by reference NODE:DIR.", rich_help_panel=_UFF),
    ] = None,
    conjugate: Annotated[
        bool,
        typer.Option(
            "--conjugate", help="Conjugate H: data from a tool using the e^{-j w t} convention."
        ),
    ] = False,
    estimator: Annotated[
        Estimator | None,
        estimator("H1 or H2, how the FRF was estimated [the file's, else H1]."),
    ] = None,
    averages: Annotated[
        int | None,
        typer.Option(help="The number of averages, stored as n_averages [the file's, else none]."),
    ] = None,
    into: IntoOpt = None,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Import a measured FRF (CSV, .mat or UFF 58) as /measure, for identify and the rest.

    CSV: a header line naming the columns freq_hz (or freq_rad_s), H_re and H_im (or H_db or
    H_mag with H_deg), optionally coherence (or coh), in any case. H is response / excitation,
    e^{+j w t} (MATLAB's tfestimate); frequencies in Hz; any grid, increasing; at least 16 lines.

    \b
    Examples:
      ppftool import frf analyzer.csv --columns freq_hz=Hz,H_db=Mag,H_deg=Phase -o frf.h5
      ppftool import frf test.uff --response 12:3 --reference 1:3 -o frf.h5
    """
    options = locals()
    from ppftool.exchange.frf import read_frf

    _import(read_frf, options)


@app.command(cls=Command)
def records(
    file: FileArg,
    fs: Annotated[
        float | None,
        quantity("frequency", "Sampling rate [the file's: a t column, fs variable, UFF abscissa]."),
    ] = None,
    format_: FormatOpt = None,
    columns: Annotated[
        str | None,
        typer.Option(help="CSV: ppftool name=file column pairs, e.g. x=Force,y=Strain[,t=Time]."),
    ] = None,
    variables: Annotated[
        str | None,
        typer.Option(help=".mat/.npz: the excitation, response and rate variables [x,y,fs]."),
    ] = None,
    x_record: Annotated[
        int | None,
        typer.Option(help="The excitation's time record, 1-based [1].", rich_help_panel=_UFF),
    ] = None,
    y_record: Annotated[
        int | None,
        typer.Option(help="The response's time record, 1-based [2].", rich_help_panel=_UFF),
    ] = None,
    nperseg: Annotated[
        int | None,
        typer.Option(
            help="Welch segment, samples [largest power of 2 giving >= 8 averages, <= 131072].",
            rich_help_panel=_WELCH,
        ),
    ] = None,
    overlap: Annotated[
        float, typer.Option(help="Segment overlap fraction.", rich_help_panel=_WELCH)
    ] = 0.5,
    window: Annotated[str, window("Welch window, a scipy name.", rich_help_panel=_WELCH)] = "hann",
    estimator: Annotated[Estimator, estimator("H1 or H2.", rich_help_panel=_WELCH)] = "H1",
    fmax: Annotated[
        float | None,
        quantity("frequency", "Top of the reported band [0.4 fs].", rich_help_panel=_WELCH),
    ] = None,
    into: IntoOpt = None,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Import recorded excitation x and response y and estimate /measure as measure does.

    Sources: CSV columns x,y[,t]; .mat/.npz variables x,y[,fs]; .npy an (n, 2) array [x, y];
    UFF 58 time records. The time records are kept (/measure/time/x, y).

    \b
    Examples:
      ppftool import records shaker.csv --fs 2.5kHz --nperseg 8192 -o frf.h5
      ppftool import records shaker.mat --variables force,strain,rate -o frf.h5
    """
    options = locals()
    from ppftool.exchange.records import read_records

    _import(read_records, options)


@app.command(cls=Command)
def plant(
    file: FileArg,
    format_: FormatOpt = None,
    variables: Annotated[
        str | None, typer.Option(help=".mat/.npz: the names of A, B, C, D [A,B,C,D].")
    ] = None,
    columns: Annotated[
        str | None,
        typer.Option(
            help="CSV: ppftool name=file column pairs, e.g. freq_hz=f,zeta=damping,residue=r."
        ),
    ] = None,
    feedthrough: Annotated[
        str | None,
        typer.Option(
            help="CSV: D of the control[,disturbance] input, V/V [the '# feedthrough =' line, "
            "else 0]."
        ),
    ] = None,
    adc_gain: Annotated[
        float, typer.Option(help="A/D board gain before the converter, for measure and run.")
    ] = 1.0,
    into: IntoOpt = None,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Import a continuous plant as /model: A, B, C, D (.mat, .npz) or a modal table (CSV).

    B's columns are the inputs [control] or [control, disturbance], C's one row the sensor. CSV:
    freq_hz,zeta,residue[,residue_disturbance], H(s) = D + sum residue / (s^2 + 2 zeta w s +
    w^2), w = 2 pi freq_hz.

    \b
    Examples:
      ppftool import plant plant.mat -o plant.h5
      ppftool import plant modes.csv --feedthrough 0.05 -o plant.h5
    """
    options = locals()
    from ppftool.exchange.plant import read_plant

    _import(read_plant, options)


def _import(read, options: dict) -> None:
    """What every import command does: parse the option texts (``--columns``, ``--variables``,
    ``--response``, ``--reference``, ``--feedthrough``), call ``read`` (a reader of
    :mod:`ppftool.exchange`) with the options as its keyword arguments, print its notes and
    write its group."""
    from ppftool.stagefile import new_stage_file

    options = dict(options)
    for shared in ("config", "quiet", "verbose"):
        options.pop(shared)
    file, format_, into, output = (options.pop(k) for k in ("file", "format_", "into", "output"))
    check_output(output)
    parsed = {k: _PARSERS[k](v, k) if k in _PARSERS else v for k, v in options.items()}
    data = None
    if file == "-":
        data = _stdin_bytes(format_, into)
        file = "stdin"
    imported = read(file, format_, **parsed, data=data)
    source = read_input(into) if into is not None else new_stage_file()
    for note in imported.notes:
        inform(f"import: note: {note}")
    write_stage(source, imported.stage, imported.record, imported.parameters, output)


def _stdin_bytes(format_: str | None, into: str | None) -> bytes:
    """The file to import, piped in: it needs ``--format``, and stdin cannot carry ``--into``'s
    stage file too."""
    if format_ is None:
        raise ParameterError(
            "format", "reading the file from stdin ('-') needs it: there is no suffix to tell"
        )
    if into == "-":
        raise ParameterError(
            "into", "stdin carries the file to import; give the stage file as a path"
        )
    if sys.stdin is None or sys.stdin.isatty():
        raise DataError("stdin: no input (stdin is a terminal); pipe the file in, or name it")
    data = sys.stdin.buffer.read()
    if not data:
        raise DataError("stdin: no input; pipe the file in, or name it")
    return data


def _names(text: str | None, parameter: str) -> tuple[str, ...] | None:
    """``a,b,c`` as ``("a", "b", "c")``."""
    if text is None:
        return None
    names = tuple(name.strip() for name in text.split(","))
    if not all(names):
        raise ParameterError(parameter, f"expected names separated by commas (got {text!r})")
    return names


def _pairs(text: str | None, parameter: str) -> dict[str, str] | None:
    """``a=b,c=d`` as ``{"a": "b", "c": "d"}``."""
    if text is None:
        return None
    pairs = {}
    for item in text.split(","):
        name, _, column = (part.strip() for part in item.partition("="))
        if not name or not column:
            raise ParameterError(
                parameter, f"expected name=column pairs separated by commas (got {text!r})"
            )
        pairs[name] = column
    return pairs


def _dof(text: str | None, parameter: str) -> tuple[int, int] | None:
    """``NODE:DIR`` as ``(node, direction)``."""
    if text is None:
        return None
    node, _, direction = text.partition(":")
    try:
        return int(node), int(direction)
    except ValueError:
        raise ParameterError(
            parameter, f"expected NODE:DIR, e.g. 12:3 or 12:-3 (got {text!r})"
        ) from None


def _numbers(text: str | None, parameter: str) -> tuple[float, ...] | None:
    """``0.1,0.02`` as ``(0.1, 0.02)``."""
    from ppftool.units import parse_number

    if text is None:
        return None
    return tuple(parse_number(v.strip(), parameter) for v in text.split(","))


_PARSERS = {
    "columns": _pairs,
    "variables": _names,
    "response": _dof,
    "reference": _dof,
    "feedthrough": _numbers,
}
"""The options given as text, and the parser of each."""
