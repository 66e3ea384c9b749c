"""The ``update`` command: fit the model's parameters to the measurement and write /model with
/model/update."""

from typing import Annotated

import typer

from ppftool.cli.common import (
    ConfigOpt,
    InputArg,
    OutputOpt,
    QuietOpt,
    VerboseOpt,
    check_output,
    command_line,
    detail,
    inform,
    read_input,
    wrote,
)
from ppftool.cli.options import numbers
from ppftool.errors import DataError, ParameterError, StageFileError

_KEPT = ("measure", "identify")
"""The groups the updated file keeps: they are the measurement, not computed from /model."""


def update(
    file: InputArg = "-",
    fit: Annotated[
        str,
        typer.Option(
            metavar="NAME[,NAME...]",
            help="The parameters to fit, as the model options spell them (youngs, density, "
            "support-stiffness, actuator-at, ...), or youngs/density (E/rho, density held).",
        ),
    ] = ...,
    use: Annotated[
        str | None,
        typer.Option(
            metavar="DATA[,DATA...]",
            help="What to fit: poles (always), zeros, dc (the DC gain), feedthrough [poles].",
        ),
    ] = None,
    frequencies: Annotated[
        list[float] | None,
        numbers(
            "frequency",
            "Measured natural frequencies (a published table) instead of /identify.",
        ),
    ] = None,
    frequency_std: Annotated[
        float | None,
        typer.Option(
            metavar="PCT",
            help="One standard deviation of each --frequencies value (and of an identified "
            "mode without its own), percent [0.5].",
        ),
    ] = None,
    gain_std: Annotated[
        float | None,
        typer.Option(
            metavar="PCT",
            help="One standard deviation of the DC gain and the feedthrough, percent of the "
            "DC gain [1].",
        ),
    ] = None,
    pair_tolerance: Annotated[
        float | None,
        typer.Option(
            metavar="FRACTION",
            help="Farthest relative frequency difference (after a common scale) at which a "
            "measured and a model mode pair [0.15].",
        ),
    ] = None,
    model: Annotated[
        str | None,
        typer.Option(
            "--model",
            metavar="NOMINAL.h5",
            help="The stage file whose /model is the nominal model [FILE's own /model].",
        ),
    ] = None,
    start: Annotated[
        str | None,
        typer.Option(
            metavar="NAME=VALUE[,...]",
            help="Start values overriding the nominal model's (with units, as model takes them).",
        ),
    ] = None,
    restarts: Annotated[
        bool,
        typer.Option(
            "--restarts/--no-restarts",
            help="Also fit from the beam mirrored end for end, each end's springs spread "
            "apart and each position mirrored, and keep the best fit (a beam's poles do not "
            "tell its ends apart); --no-restarts fits from the start alone.",
        ),
    ] = True,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Fit the model's parameters to the measured poles (and zeros, gains) and write the
    updated /model, with /model/update: the parameters before and after, their standard errors
    and correlation, the residual per mode, and what the data cannot fix.

    \b
    Examples:
      ppftool model --stepped-patches | ppftool update --fit thickness,support-coupling \
        --frequencies 9.45,31.7,73.4,127.9,200.7,287.2 -o thesis_measured.h5
      ppftool update id.h5 --fit youngs/density,support-stiffness --use poles,zeros -o u.h5
      ppftool update beam.h5 --fit youngs/density --frequencies 31.7,73.4,127.9 -o u.h5
    """
    from dataclasses import asdict

    from ppftool.model import model_record
    from ppftool.stagefile import with_stage, write_stage_file
    from ppftool.update import UpdateSettings, update_model, update_record
    from ppftool.update_pairing import frequency_measurement, identified_measurement

    check_output(output)
    words = (use or "poles").split(",")
    uses = tuple(dict.fromkeys(["poles", *(u.strip() for u in words if u.strip())]))
    given = {"frequency_std": frequency_std, "gain_std": gain_std, "pair_tolerance": pair_tolerance}
    settings = UpdateSettings(
        fit=fit,
        use=uses,
        start=start or {},
        restarts=restarts,
        **{k: v for k, v in given.items() if v is not None},
    )
    settings.validate()
    if frequencies is not None and len(uses) > 1:
        raise ParameterError("use", f"{','.join(uses[1:])} needs /identify, not --frequencies")
    if model == "-" and file == "-":
        raise ParameterError("model", "stdin is the input already: name the nominal model's file")
    source = read_input(file)
    nominal_file = read_input(model) if model is not None else source
    nominal = _nominal(nominal_file, "--model " + model if model else file)
    if frequencies is not None:
        measurement = frequency_measurement(frequencies, settings.frequency_std)
    else:
        if "identify" not in source.groups:
            raise StageFileError(
                f"update needs /identify (made by 'ppftool identify') or --frequencies; "
                f"{source.name} holds {', '.join(source.stages) or 'no ppftool stage'}"
            )
        source.items("identify", ("modes/freq_hz",), "update")
        measurement = identified_measurement(source.groups["identify"], settings.frequency_std)
    result = update_model(nominal, measurement, settings)
    for note in result.notes:
        inform(f"update: {note}")
    detail(
        f"{len(result.parameters)} parameter(s), {result.evaluations} model evaluations, "
        f"chi-square {result.chi_square:.4g}"
    )
    record = {**model_record(result.model), "update": update_record(result)}
    out = with_stage(source, "model", record, asdict(result.model.parameters), command_line())
    dropped = [s for s in source.stages if s not in (*_KEPT, "model")]
    for stage in _KEPT:
        if stage in source.groups:
            out.groups[stage] = source.groups[stage]
    if dropped:
        inform(
            f"update: dropped {', '.join('/' + s for s in dropped)}: computed from the old "
            "/model; run them again"
        )
    write_stage_file(out, output)
    wrote("model", output)


def _nominal(stage_file, where: str):
    """The beam parameters of ``stage_file``'s ``/model`` (``where`` names it in messages)."""
    import json

    import numpy as np

    from ppftool.model import BeamParameters
    from ppftool.model_imported import is_imported_model

    group = stage_file.require("model", "update")
    if is_imported_model(group):
        raise DataError(
            f"{stage_file.name}: /model is an imported plant, with no beam parameters to fit: "
            "give a beam's model with --model NOMINAL.h5"
        )
    try:
        stored = json.loads(group.get("parameters") or "{}")
        stored["zeta"] = tuple(np.atleast_1d(stored.get("zeta", BeamParameters().zeta)).tolist())
        return BeamParameters(**stored).resolved()
    except (TypeError, ParameterError) as exc:
        raise DataError(f"{where}: /model/parameters: not a beam's parameters ({exc})") from None
