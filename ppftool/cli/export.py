"""``ppftool export``: a stage file's FRF, records, plants, controller or run as CSV, ``.mat``
or UFF 58 for other tools."""

import sys
from typing import Annotated, Literal

import typer

from ppftool.cli.common import (
    ConfigOpt,
    InputArg,
    QuietOpt,
    VerboseOpt,
    check_file_option,
    detail,
    read_input,
)
from ppftool.errors import ParameterError


def export(
    file: InputArg = "-",
    what: Annotated[
        Literal["frf", "records", "model", "identified", "controller", "run"],
        typer.Option(
            help="What to export: frf, records (/measure), model, identified, controller "
            "(/discretize) or run."
        ),
    ] = ...,
    format: Annotated[
        Literal["csv", "mat", "uff"] | None,
        typer.Option(
            help="csv, mat or uff (UFF 58); default: from the output's suffix (.csv, .mat, "
            ".uff, .unv).",
            case_sensitive=False,
        ),
    ] = None,
    ascii: Annotated[
        bool,
        typer.Option(
            "--ascii",
            help="UFF: ASCII records (12 significant digits, 6 for the abscissa) instead of "
            "binary ones (exact).",
        ),
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: Annotated[
        str, typer.Option("--output", "-o", metavar="FILE", help="Output file; '-' writes stdout.")
    ] = "-",
):
    """Write a stage file's results in a format other tools read (CSV, .mat, UFF 58).

    \b
    Examples:
      ppftool export z.h5 --what frf -o frf.csv
      ppftool export z.h5 --what controller --format mat -o ppf.mat
    """
    from ppftool.atomic_files import write_atomically
    from ppftool.exchange.export import export_bytes, export_format

    if output != "-":
        check_file_option(output, "output")  # first: a folder is a folder, whatever its name
    fmt = export_format(what, output, format)
    if ascii and fmt != "uff":
        raise ParameterError("ascii", f"applies to UFF output only (the format is {fmt})")
    if output == "-" and fmt != "csv" and sys.stdout.isatty():
        raise ParameterError(
            "output", f"refusing to write a binary {fmt} file to a terminal; use -o FILE"
        )
    data = export_bytes(read_input(file), what, fmt, binary=not ascii)
    if output == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        write_atomically(output, data)
    detail(f"wrote {what} as {fmt} to {'stdout' if output == '-' else output}")
