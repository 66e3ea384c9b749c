"""The commands that look at a stage file: ``show`` its tables, ``plot`` its figure."""

import math
import sys
from pathlib import Path
from typing import Annotated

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
from ppftool.cli.options import quantity
from ppftool.errors import ParameterError, PpfError, StageFileError
from ppftool.plotting import KINDS, kinds_help


def show(
    file: InputArg = "-",
    json: Annotated[
        bool, typer.Option("--json", help="Print a machine-readable JSON object.")
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
):
    """Summarise a stage file: the stages it holds and their key tables.

    \b
    Examples:
      ppftool show run.h5
      ppftool model | ppftool show - --json
    """
    from ppftool.stagefile_stream import open_stage_file
    from ppftool.summary import render_text, summarize, to_json

    stage_file = open_stage_file(file)  # long records stay on disk: show reads what it prints
    sys.stdout.write(to_json(summarize(stage_file)) + "\n" if json else render_text(stage_file))


def _limits(value) -> tuple[tuple[float, str | None], tuple[float, str | None]]:
    """``--xlim`` / ``--ylim`` ``A:B``: two finite numbers, A < B, each plain (in the axis's
    unit) or with a frequency or time unit suffix (``1kHz:2kHz``, ``500ms:1.5s``); each bound
    comes with the quantity its unit names (``None``: plain), checked against the figure's axis
    by :func:`_axis_limits` once the figure is known."""
    from ppftool.units import parse_number, parse_quantity

    parts = str(value).split(":")
    if len(parts) != 2:
        raise ValueError(f"expected A:B, two numbers (got {value!r})")
    bounds = []
    for part in parts:
        try:
            bounds.append((parse_number(part, "limits"), None))
            continue
        except (ParameterError, ValueError):
            pass
        for unit_of in ("frequency", "time"):
            try:
                bounds.append((parse_quantity(part, "limits", unit_of), unit_of))
                break
            except ParameterError:
                continue
        else:
            raise ValueError(
                f"expected A:B, two finite numbers, plain or with a frequency or time unit "
                f"(got {value!r})"
            )
    if not all(map(math.isfinite, (bounds[0][0], bounds[1][0]))):
        raise ValueError(f"expected A:B, two finite numbers (got {value!r})")
    if not bounds[0][0] < bounds[1][0]:
        raise ValueError(f"expected A:B with A < B (got {value!r})")
    return bounds[0], bounds[1]


def _axis_limits(option: str, limits, quantity: str | None, figure: str):
    """``(A, B)`` of a parsed ``--xlim``/``--ylim`` whose units must be of ``quantity`` (the
    figure's axis: ``frequency``, ``time``, or ``None`` for an axis without such a unit)."""
    if limits is None:
        return None
    for _, unit_of in limits:
        if unit_of is not None and unit_of != quantity:
            axis = f"is {quantity}" if quantity else "has no frequency or time unit"
            fix = f"plain numbers or {quantity} units" if quantity else "plain numbers"
            raise ParameterError(
                option, f"a {unit_of} unit, but the {figure} figure's axis {axis}: give {fix}"
            )
    return limits[0][0], limits[1][0]


def _complete_kind(incomplete: str) -> list[str]:
    kinds = dict.fromkeys(kind for stage in KINDS.values() for kind in stage)
    return [kind for kind in kinds if kind.startswith(incomplete.lower())]


def plot(
    file: InputArg = "-",
    output: Annotated[
        str, typer.Option("--output", "-o", help="Figure file: .png, .pdf or .svg.")
    ] = ...,
    kind: Annotated[
        str | None,
        typer.Option(
            metavar="KIND",
            autocompletion=_complete_kind,
            rich_help_panel="Figure",
            help="Which figure (the kinds below; default: the last stage's first): drawn from "
            "the last stage of the file that has it.",
        ),
    ] = None,
    # --xlim, --ylim: str as typer sees them (a tuple would take two words); _limits gives (A, B)
    xlim: Annotated[
        str | None,
        typer.Option(
            parser=_limits,
            metavar="A:B",
            rich_help_panel="Figure",
            help="Limits of the main axes' x: Hz, s or Re z as the figure's axis is (a "
            "frequency or time may carry its unit: 1kHz:2kHz, 500ms:2s).",
        ),
    ] = None,
    ylim: Annotated[
        str | None,
        typer.Option(
            parser=_limits,
            metavar="A:B",
            rich_help_panel="Figure",
            help="Limits of the main axes' y, in its unit (dB, V, Im z, ...).",
        ),
    ] = None,
    overlay: Annotated[
        list[str] | None,
        typer.Option(
            metavar="FILE",
            rich_help_panel="Figure",
            help="Another stage file whose same figure is drawn on the same axes, dashed, "
            "the legend naming the files; repeatable.",
        ),
    ] = None,
    title: Annotated[
        str | None,
        typer.Option(rich_help_panel="Figure", help="The figure's title, for the default."),
    ] = None,
    dpi: Annotated[
        int,
        typer.Option(
            rich_help_panel="Figure",
            help="Resolution of a .png (and of the images in a .pdf or .svg), dots per inch, "
            "10 to 1200.",
        ),
    ] = 120,
    unwrap: Annotated[
        bool,
        typer.Option(
            "--unwrap",
            rich_help_panel="Figure",
            help="Phase unwrapped (default: wrapped to +-180 degrees).",
        ),
    ] = False,
    window: Annotated[
        float | None,
        quantity(
            "time",
            "--kind time of /run: the length of the zoomed views just before the switch-on "
            "and at the end of the run, where it has settled (default: a few periods).",
            rich_help_panel="Figure",
        ),
    ] = None,
    with_model: Annotated[
        bool,
        typer.Option(
            "--with-model",
            rich_help_panel="Figure",
            help="Overlay /model's FRF on the measured one (the /measure figure).",
        ),
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
):
    """Draw a figure of a stage file: its last stage's standard one, or --kind's.

    \b
    Examples:
      ppftool plot beam.h5 -o beam.png
      ppftool plot frf.h5 --with-model --xlim 10:500 -o frf.pdf
      ppftool plot z.h5 --kind zplane -o z.png
      ppftool plot r1.h5 --overlay r2.h5 --kind time --xlim 1.5:3 -o cmp.pdf
    """
    from ppftool import plotting
    from ppftool.atomic_files import write_atomically
    from ppftool.plotting.common import FORMATS, MAX_DPI, MIN_DPI, figure_bytes

    check_file_option(output, "output")  # first: a folder is a folder, whatever its name
    fmt = Path(output).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ParameterError("output", f"expected a .png, .pdf or .svg file name (got {output!r})")
    if not MIN_DPI <= dpi <= MAX_DPI:
        raise ParameterError(
            "dpi", f"expected dots per inch from {MIN_DPI} to {MAX_DPI} (got {dpi})"
        )
    if window is not None and not window > 0:
        raise ParameterError("window", f"expected a duration above 0 s (got {window:g})")
    stage_file = read_input(file)
    if not stage_file.stages:
        raise PpfError(f"{stage_file.name} holds no ppftool stage to plot")
    kinds = plotting.drawable({s: stage_file.groups[s] for s in stage_file.stages})
    stage, kind = plotting.resolve(stage_file.stages, kind, kinds)
    if with_model and stage != "measure":
        raise ParameterError(
            "with_model",
            f"overlays the model on a measured FRF; the figure drawn is /{stage}'s {kind}, "
            "which has no measured FRF",
        )
    if window is not None and (stage, kind) != ("run", "time"):
        raise ParameterError("window", f"applies to /run's time figure; this is /{stage}'s {kind}")
    if file == "-" and "-" in (overlay or ()):
        raise ParameterError("overlay", "stdin is the input already: name the overlay's file")
    sources = [plotting.Source("stdin" if file == "-" else file, stage_file)]
    for path in overlay or ():
        sources.append(plotting.Source(path, _overlay_file(path, stage, kind)))
    if with_model:
        for source in sources:
            source.file.require("model", "plot --with-model")
    figure_name = f"/{stage} {kind}"
    xlim = _axis_limits("xlim", xlim, plotting.X_QUANTITY.get(kind, "frequency"), figure_name)
    ylim = _axis_limits("ylim", ylim, None, figure_name)  # dB, V, ratios: no unit suffix
    options = plotting.PlotOptions(xlim, ylim, title, unwrap, window, with_model)
    figure = plotting.draw(sources, stage, kind, options)
    write_atomically(output, figure_bytes(figure, fmt, dpi))
    detail(f"wrote the {kind} figure of /{stage} to {output}")


plot.__doc__ += "\n\n    \b\n    Kinds (--kind), by stage, the first its default:\n" + "".join(
    f"      {line}\n" for line in kinds_help().splitlines()
)


def _overlay_file(path: str, stage: str, kind: str):
    """The ``--overlay`` file ``path`` read (schema-checked); it must hold ``stage``."""
    from ppftool.stagefile import read_stage_file

    overlay = read_stage_file(path)
    if stage not in overlay.groups:
        held = ", ".join(f"/{s}" for s in overlay.stages) or "no ppftool stage"
        raise StageFileError(
            f"--overlay {path}: the {kind} figure of /{stage} needs /{stage}; {path} holds {held}"
        )
    detail(f"read {path} (--overlay)")
    return overlay
