"""The commands that look at a stage file: ``show`` its tables, ``plot`` its figure."""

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
    design_plant,
    detail,
    read_input,
)
from ppftool.errors import ParameterError, PpfError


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


def plot(
    file: InputArg = "-",
    output: Annotated[
        str, typer.Option("--output", "-o", help="Figure file: .png, .pdf or .svg.")
    ] = ...,
    with_model: Annotated[
        bool,
        typer.Option(
            "--with-model",
            help="Overlay /model's FRF on the measured one (a file whose last stage is /measure).",
        ),
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
):
    """Draw the standard figure of the last stage in a stage file.

    \b
    Examples:
      ppftool plot beam.h5 -o beam.png
      ppftool plot frf.h5 --with-model -o frf.pdf
    """
    from ppftool import plots
    from ppftool.atomic_files import write_atomically

    check_file_option(output, "output")  # first: a folder is a folder, whatever its name
    fmt = Path(output).suffix.lower().lstrip(".")
    if fmt not in plots.FORMATS:
        raise ParameterError("output", f"expected a .png, .pdf or .svg file name (got {output!r})")
    stage_file = read_input(file)
    if not stage_file.stages:
        raise PpfError(f"{stage_file.name} holds no ppftool stage to plot")
    last = stage_file.stages[-1]
    if with_model and last != "measure":
        raise ParameterError(
            "with_model",
            f"overlays the model on a measured FRF; the last stage of {stage_file.name} is "
            f"/{last}, whose figure has no FRF to overlay",
        )
    figure = _figure_of(stage_file, last, with_model=with_model)
    write_atomically(output, plots.figure_bytes(figure, fmt))
    detail(f"wrote the figure of /{last} to {output}")


def _figure_of(stage_file, stage: str, with_model: bool = False):
    from ppftool import plots
    from ppftool.model import group_figure_data
    from ppftool.model_imported import is_imported_model

    groups = stage_file.groups
    needs = f"plot of /{stage}"
    if stage == "model":
        keys = ("A", "B", "C", "D", "freq_hz", "zeta", "zeros")
        stage_file.items("model", keys, needs)
        title = "Imported plant" if is_imported_model(groups["model"]) else "Analytic beam model"
        return plots.draw_model(group_figure_data(groups["model"]), title=title)
    if stage == "measure":
        freq_hz, H, coherence = stage_file.items("measure", ("freq_hz", "H", "coherence"), needs)
        model_H = None
        if with_model:
            truth = stage_file.system("model", "plot --with-model")
            model_H = truth.frequency_response(freq_hz)[:, 0, 0]
        given = bool(groups["measure"].get("coherence_given", True))
        return plots.draw_measure(freq_hz, H, coherence, model_H, coherence_given=given)
    if stage == "identify":
        freq_hz, H = stage_file.items("measure", ("freq_hz", "H"), needs)
        fitted = stage_file.items("identify", ("H_fit", "poles", "zeros", "fmin", "fmax"), needs)
        return plots.draw_identify(freq_hz, H, *fitted)
    if stage == "design":
        from ppftool.design_figure import design_figure_data

        record = groups["design"]
        stage_file.item("design", "steps", needs)
        plant = design_plant(stage_file, record["plant"])
        return plots.draw_design(design_figure_data(plant, record))
    if stage == "discretize":
        z = groups["discretize"]
        return plots.draw_discretize(z[z["plant"]], z["fs"], z.get("sweep"))
    if stage == "run":
        r = groups["run"]
        if "t" not in r:
            raise PpfError(
                f"{stage_file.name}: /run holds no time records (run --store none): nothing to plot"
            )
        frf = (r["frf"]["freq_hz"], r["frf"]["open"], r["frf"]["closed"]) if "frf" in r else None
        return plots.draw_run(r["t"], r["y"], r["u"], r.get("t_on"), frf)
    raise PpfError(f"no figure for /{stage} yet")
