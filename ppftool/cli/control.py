"""The controller's commands: ``design`` tunes the PPF filters, ``discretize`` samples them,
``run`` closes the sampled loop."""

import os
import sys
from typing import Annotated, Literal

import typer

from ppftool.cli.common import (
    SHARED,
    ConfigOpt,
    InputArg,
    OutputOpt,
    Progress,
    QuietOpt,
    VerboseOpt,
    check_distinct_outputs,
    check_file_option,
    check_output,
    command_line,
    design_plant,
    detail,
    inform,
    read_input,
    refuse_given,
    stage_plant,
    write_stage,
    wrote,
)
from ppftool.cli.options import number_or_word, numbers, plant_option, quantity, quantity_or_word
from ppftool.errors import DataError, ParameterError, StageFileError

_METHOD = "Method"
_CERT = "Certificates"


def design(
    ctx: typer.Context,
    file: InputArg = "-",
    target: Annotated[
        list[float] | None,
        numbers(
            "frequency",
            "Modes to control (repeatable, or a comma list): the identified pole nearest each.",
            rich_help_panel=_METHOD,
        ),
    ] = None,
    method: Annotated[
        Literal["rule", "placement", "optimize"],
        typer.Option(help="rule, placement or optimize.", rich_help_panel=_METHOD),
    ] = "rule",
    ratio: Annotated[
        list[float] | None,
        numbers(
            None,
            "Filter/mode frequency ratio, one or one per target [1.45, stepped down to "
            "1.10 until --min-gain-margin is reached].",
            rich_help_panel=_METHOD,
        ),
    ] = None,
    zeta_f: Annotated[
        list[float] | None,
        numbers(None, "Filter damping, one or one per target [0.15].", rich_help_panel=_METHOD),
    ] = None,
    gain: Annotated[
        list[float] | None,
        numbers(
            None, "Filter gains, one per target (skips the locus search).", rich_help_panel=_METHOD
        ),
    ] = None,
    past: Annotated[
        float,
        typer.Option(help="Go this fraction past coalescence (rule).", rich_help_panel=_METHOD),
    ] = 0.0,
    zeta_target: Annotated[
        list[float] | None,
        numbers(
            None,
            "placement: closed-loop damping to place, one or one per target [0.08].",
            rich_help_panel=_METHOD,
        ),
    ] = None,
    fs: Annotated[
        float,
        quantity(
            "frequency",
            "Sampling rate of the loop (optimize; Nyquist check).",
            rich_help_panel=_METHOD,
        ),
    ] = 2500.0,
    frequency_tolerance: Annotated[
        float,
        typer.Option(
            help="optimize: the objective also covers every plant frequency scaled by 1 -+ this.",
            rich_help_panel=_METHOD,
        ),
    ] = 0.03,
    objective: Annotated[
        Literal["band", "targeted"],
        typer.Option(
            help="optimize: band (the targeted peaks, the amplification over the whole band held "
            "at the rule's) or targeted (the peaks alone).",
            rich_help_panel=_METHOD,
        ),
    ] = "band",
    plant: Annotated[str, plant_option(rich_help_panel=_METHOD)] = "identified",
    min_gain_margin: Annotated[
        float, typer.Option(help="Refuse designs with less gain margin.", rich_help_panel=_CERT)
    ] = 1.5,
    feedthrough_compensation: Annotated[
        str,
        number_or_word(
            ("none", "plant"),
            "Subtract Dc times the held control from each sensor sample: none (the "
            "thesis's loop), plant (the design plant's feedthrough D), or a value in V/V.",
            rich_help_panel=_METHOD,
        ),
    ] = "none",
    allow_non_ni: Annotated[
        bool,
        typer.Option(
            "--allow-non-ni",
            help="Design on a plant that is not negative-imaginary (rule): each filter with its "
            "own mode's sign, certified by eigenvalues and gain margin only.",
            rich_help_panel=_CERT,
        ),
    ] = False,
    max_amplification_db: Annotated[
        float | None,
        typer.Option(
            help="Refuse designs that amplify the sensor response by more than this, dB.",
            rich_help_panel=_CERT,
        ),
    ] = None,
    allow_unstable: Annotated[
        bool,
        typer.Option(
            "--allow-unstable",
            help="Write unstable, low-margin or harmful designs anyway.",
            rich_help_panel=_CERT,
        ),
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Tune PPF filters (top-down on the root locus, by placement, or optimized) and write /design.

    \b
    Examples:
      ppftool identify frf.h5 | ppftool design --target 33,75 -o d.h5
      ppftool design id.h5 --target 33 --method optimize --fs 2.5kHz -o d.h5
      ppftool design beam.h5 --plant model --target 33 --gain 4.0 -o d.h5
    """
    parameters = {k: v for k, v in locals().items() if k not in SHARED}
    from ppftool import design as stage

    # record the defaults actually used, not None (the ratio once the design has chosen it)
    parameters["zeta_f"] = zeta_f or [stage.DEFAULT_ZETA_F]
    parameters["zeta_target"] = zeta_target or [stage.DEFAULT_ZETA_TARGET]

    check_output(output)
    if not target:
        raise ParameterError("target", "give at least one mode to control, e.g. --target 33")
    if method != "optimize":
        refuse_given(
            ctx,
            ("objective", "frequency_tolerance"),
            f"applies to --method optimize only (the method is {method})",
        )
    if method != "placement":
        refuse_given(
            ctx, ("zeta_target",), f"applies to --method placement only (the method is {method})"
        )
    else:
        refuse_given(
            ctx,
            ("ratio", "zeta_f", "past"),
            "does not apply to --method placement, which "
            "places each filter's frequency, damping and gain itself",
        )
    source = read_input(file)
    working_plant = design_plant(source, plant)
    detail(f"method {method} on the {plant} plant, targets {_hz(target)}")
    # an identified plant is known up to the top of the band it was fitted in, no further
    known_hz = source.groups["identify"].get("fmax") if plant == "identified" else None
    with Progress("design") as report:  # optimize takes seconds to minutes
        result = stage.design_filters(
            working_plant,
            target,
            method=method,
            ratio=ratio,
            zeta_f=zeta_f,
            gains=gain,
            past=past,
            zeta_target=zeta_target,
            fs=fs,
            frequency_tolerance=frequency_tolerance,
            min_gain_margin=min_gain_margin,
            allow_unstable=allow_unstable,
            feedthrough_compensation=feedthrough_compensation,
            allow_non_ni=allow_non_ni,
            max_amplification_db=max_amplification_db,
            objective=objective,
            band_hz=None if known_hz is None else (None, min(fs / 2, float(known_hz))),
            progress=report,
        )
    # the searched ratio is one value for every filter; placement uses none
    parameters["ratio"] = ratio or list(result.ratios[:1]) or None
    for note in result.notes:
        inform(f"design: {note}")
    write_stage(source, "design", stage.design_record(result, plant), parameters, output)


def _hz(values) -> str:
    return ", ".join(f"{v:g}" for v in values) + " Hz"


_OUTPUTS = "Outputs"


def discretize(
    file: InputArg = "-",
    fs: Annotated[float, quantity("frequency", "Loop rate.")] = 2500.0,
    method: Annotated[
        Literal["tustin", "zoh", "matched"],
        typer.Option(help="tustin (as the thesis), zoh or matched."),
    ] = "tustin",
    prewarp: Annotated[
        bool, typer.Option("--prewarp", help="Prewarp each Tustin filter at its own frequency.")
    ] = False,
    delay: Annotated[
        float, typer.Option(help="Computational delay, samples (a fraction, or whole samples).")
    ] = 0.0,
    state_update: Annotated[
        Literal["simultaneous", "in-place"],
        typer.Option(help="in-place: x2 from new x1 (PPF_T8.C)."),
    ] = "simultaneous",
    sweep_fs: Annotated[
        str | None,
        typer.Option(help="LO:HI:N: the sampled loop across N rates (chapter 3's study)."),
    ] = None,
    emit_c: Annotated[
        str | None,
        typer.Option(
            help="Write the coefficients as a C header (Afd11 ... Dfd).", rich_help_panel=_OUTPUTS
        ),
    ] = None,
    emit_mat: Annotated[
        str | None,
        typer.Option(
            help="Write the matrices as a MATLAB/Octave .mat file.", rich_help_panel=_OUTPUTS
        ),
    ] = None,
    max_amplification_db: Annotated[
        float | None,
        typer.Option(help="Refuse a sampled loop that amplifies the sensor by more than this, dB."),
    ] = None,
    allow_unstable: Annotated[
        bool,
        typer.Option("--allow-unstable", help="Write an unstable or harmful sampled loop anyway."),
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Map the PPF filters to the z-plane (parallel 2x2 blocks) and predict the sampled loop.

    \b
    Examples:
      ppftool design ... | ppftool discretize --fs 2500 --emit-c ppf_filters.h -o z.h5
      ppftool discretize d.h5 --fs 2.5kHz --method zoh --delay 1 --state-update in-place -o z.h5
      ppftool discretize d.h5 --sweep-fs 500:5000:20 -o sweep.h5
    """
    parameters = {k: v for k, v in locals().items() if k not in SHARED}
    if state_update == "simultaneous":  # the default's record stays what it was before it
        del parameters["state_update"]
    from ppftool import discretize as dz
    from ppftool import emit
    from ppftool.design import filters_from_record

    check_output(output)
    settings = dz.DiscretizeSettings(
        fs=fs, method=method, prewarp=prewarp, delay=delay, allow_unstable=allow_unstable,
        max_amplification_db=max_amplification_db, state_update=state_update,
    )  # fmt: skip
    sweep_spec = dz.parse_sweep(sweep_fs) if sweep_fs is not None else None
    for path, option in ((emit_c, "emit_c"), (emit_mat, "emit_mat")):
        check_file_option(path, option)  # before any work: empty, a folder, no such folder
    check_distinct_outputs({"output": output, "emit_c": emit_c, "emit_mat": emit_mat})
    source = read_input(file)
    d = source.require("design", "discretize")
    identified, truth = (
        stage_plant(source, stage, "discretize") if stage in source.groups else None
        for stage in ("identify", "model")
    )
    filters = filters_from_record(d)
    if not filters:
        raise DataError(f"{source.name}: the /design group holds no filter to discretize")
    for rate in sweep_spec[:2] if sweep_spec is not None else ():
        settings.check_filters(filters, "sweep_fs", rate)  # before the work, not after it
    plants = [f"/{n}" for n, p in (("identify", identified), ("model", truth)) if p is not None]
    detail(f"{len(filters)} filters, {method} at {fs:g} Hz, delay {delay:g} samples, "
           f"{state_update} update, predicted on {' and '.join(plants)}")  # fmt: skip
    result = dz.discretize_filters(
        filters,
        d["sign"],
        identified,
        truth,
        d["closed_loop"],
        settings,
        # a /design written before compensation existed ran the thesis's loop
        feedthrough_compensation=float(d.get("feedthrough_compensation", 0.0)),
    )
    sweep = None
    if sweep_spec is not None:
        lo, hi, n = sweep_spec
        with Progress("discretize") as report:
            sweep = dz.sweep_fs(
                filters, d["sign"], identified or truth, lo, hi, n, settings=settings,
                progress=report,
            )  # fmt: skip
    record = dz.discretize_record(result, sweep)
    from ppftool.stagefile import write_atomically

    if emit_c is not None:
        provenance = f"{' '.join(command_line())}; input {source.name} sha256 {source.sha256}"
        write_atomically(emit_c, emit.emit_c_header(result, provenance).encode())
        detail(f"wrote the C header {emit_c}")
    if emit_mat is not None:
        from ppftool.exchange.matfile import mat_bytes

        write_atomically(emit_mat, mat_bytes(emit.mat_dict(result)))
        detail(f"wrote the matrices {emit_mat}")
    write_stage(source, "discretize", record, parameters, output)


_LOOP = "Loop"
_CONVERTERS = "Converters"


def run(
    file: InputArg = "-",
    disturbance: Annotated[
        list[str] | None,
        typer.Option(
            help="sine:FREQ_HZ:AMP_V, random:RMS_V[:FMAX_HZ], chirp:F0:F1:AMP_V or "
            "file:PATH (repeatable, summed).",
            rich_help_panel=_LOOP,
        ),
    ] = None,
    duration: Annotated[float, quantity("time", "Simulated time.", rich_help_panel=_LOOP)] = 8.0,
    t_on: Annotated[
        float | None,
        quantity_or_word(
            "time", {"never": None}, "Controller switch-on time, or never.", rich_help_panel=_LOOP
        ),
    ] = 2.0,
    fs: Annotated[
        float | None,
        quantity(
            "frequency", "Loop rate; must equal /discretize's [its fs].", rich_help_panel=_LOOP
        ),
    ] = None,
    plant: Annotated[str, plant_option(rich_help_panel=_LOOP)] = "model",
    adc_gain: Annotated[
        float | None,
        typer.Option(
            help="Board gain before the ADC [/model's adc_gain, else the thesis board's 3.005].",
            rich_help_panel=_CONVERTERS,
        ),
    ] = None,
    seed: Annotated[
        int, typer.Option(help="Random seed: same seed, same numbers.", rich_help_panel=_LOOP)
    ] = 1993,
    oversample: Annotated[
        int, typer.Option(help="Disturbance points per loop step.", rich_help_panel=_LOOP)
    ] = 8,
    delay: Annotated[
        float | None,
        typer.Option(
            help="Computational delay, samples [the one /discretize predicted with].",
            rich_help_panel=_LOOP,
        ),
    ] = None,
    saturation: Annotated[
        float | None,
        quantity_or_word(
            "voltage", {"none": None}, "|u| limit, or none.", rich_help_panel=_CONVERTERS
        ),
    ] = 1.2,
    adc_bits: Annotated[
        int, typer.Option(help="ADC bits; 0 = ideal.", rich_help_panel=_CONVERTERS)
    ] = 12,
    dac_bits: Annotated[
        int, typer.Option(help="DAC bits; 0 = ideal.", rich_help_panel=_CONVERTERS)
    ] = 12,
    noise: Annotated[
        float, quantity("voltage", "Sensor noise RMS.", rich_help_panel=_CONVERTERS)
    ] = 0.0,
    decimate: Annotated[
        int,
        typer.Option(
            help="With --store decimated (implied when given alone): store every n-th sample.",
            rich_help_panel=_LOOP,
        ),
    ] = 1,
    store_fine: Annotated[
        bool, typer.Option("--store-fine", help="Also store the response at the fine rate.")
    ] = False,
    pad: Annotated[
        bool,
        typer.Option(
            "--pad",
            help="Zero-pad a file: disturbance shorter than the run (refused without it).",
            rich_help_panel=_LOOP,
        ),
    ] = False,
    store: Annotated[
        Literal["full", "decimated", "none"] | None,
        typer.Option(
            help="Which samples of t, y, u, d /run keeps: full, decimated (every --decimate-th) "
            "or none (the measures alone) [full; decimated when --decimate > 1].",
            rich_help_panel=_LOOP,
        ),
    ] = None,
    sine_start: Annotated[
        Literal["steady", "rest"],
        typer.Option(
            help="steady: sines have run long before t = 0 (their steady state from the first "
            "sample); rest: they start at t = 0 on the plant at rest.",
            rich_help_panel=_LOOP,
        ),
    ] = "steady",
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Run the sampled closed loop as the real-time C loop ran it and write /run.

    Exit status 4 when the loop is unstable (linearly: a pole outside the unit circle, whether it
    diverges or clipping holds it in a limit cycle) or a response exceeded the numeric bound (the
    run stops there and writes the record up to then, with diverged and stopped_at_s).

    \b
    Examples:
      ppftool discretize d.h5 | ppftool run --disturbance sine:33:0.3 -o r.h5
      ppftool run z.h5 --disturbance random:0.3 --duration 60 --noise 1mV -o rr.h5
      ppftool run z.h5 --disturbance sine:74:0.4 --t-on never -o open.h5
    """
    parameters = {k: v for k, v in locals().items() if k not in SHARED}
    import tempfile

    import numpy as np

    from ppftool import run as loop_run
    from ppftool.model import model_adc_gain
    from ppftool.numerics.converters import ADC_GAIN
    from ppftool.stagefile import WRITTEN_BY
    from ppftool.stagefile_stream import StageWriter

    check_output(output)
    if not disturbance:
        raise ParameterError("disturbance", f"give at least one; {loop_run.DISTURBANCE_GRAMMAR}")
    disturbances = [_load_signal(loop_run.parse_disturbance(spec)) for spec in disturbance]
    source = read_input(file)
    z = source.require("discretize", "run")
    loop_fs = float(z["fs"])
    if fs is not None and not np.isclose(fs, loop_fs, rtol=1e-12):
        raise ParameterError(
            "fs", f"{fs:g} Hz differs from the controller's {loop_fs:g} Hz in {source.name}"
        )
    model = source.groups.get("model")
    if plant == "model":
        if model is None:
            raise StageFileError(
                f"run --plant model needs /model (written by {WRITTEN_BY['model']}), which "
                f"{source.name} lacks; pass --plant identified to run the loop on /identify's plant"
            )
        run_plant = stage_plant(source, "model", "run")
    else:  # identified: no disturbance path, so as in design the control path's modal part
        run_plant = stage_plant(source, "identify", "run --plant identified")
    # the truth's modes where the file has them, else the identified ones
    mode_freq_hz = (
        source.item("model", "freq_hz", "run")
        if model is not None
        else source.item("identify", "modes/freq_hz", "run --plant identified")
    )
    if adc_gain is None:
        adc_gain = ADC_GAIN if model is None else model_adc_gain(model)
    parameters["adc_gain"] = adc_gain
    settings = loop_run.RunSettings(
        duration=duration,
        t_on=t_on,
        saturation=saturation,
        adc_bits=adc_bits,
        dac_bits=dac_bits,
        noise=noise,
        adc_gain=adc_gain,
        delay=float(z["delay"]) if delay is None else delay,
        oversample=oversample,
        seed=seed,
        store_fine=store_fine,
        decimate=decimate,
        store=store,
        sine_start=sine_start,
        pad=pad,
    )
    settings.validate()
    parameters["delay"] = settings.delay
    # the records stream to the output's folder (stdout's: the temporary folder it is built in)
    folder = tempfile.gettempdir() if output == "-" else os.path.dirname(os.path.abspath(output))
    loop_run.require_resources(settings, loop_fs, folder=folder)
    # the compensation the controller was designed with (none in files older than it), applied
    # to whichever plant runs; the targets' band reductions when the file has the design
    compensation = float(z.get("feedthrough_compensation", 0.0))
    design = source.groups.get("design")
    targets = [] if design is None else [float(f) for f in design["filters"]["target_hz"]]
    c = z["controller"]
    detail(
        f"{duration:g} s at {loop_fs:g} Hz on the {plant} plant, switch-on "
        f"{'never' if t_on is None else f'{t_on:g} s'}, seed {seed}"
    )
    flags = {"t_on": "--t-on", "duration": "--duration"}.get  # the options a note suggests
    # the records stream into the output as the loop runs: memory stays bounded however long
    with StageWriter(source, "run", output, parameters, command_line()) as out:
        with Progress("run") as report:
            result = loop_run.simulate(
                run_plant,
                (c["A"], c["B"], c["C"], c["D"]),
                fs=loop_fs,
                sign=float(z["sign"]),
                disturbances=disturbances,
                settings=settings,
                mode_freq_hz=mode_freq_hz,
                feedthrough_compensation=compensation,
                target_hz=targets,
                records=out,
                progress=lambda done, total: report(done / total),
            )
        out.finish(loop_run.run_record(result, flags))
    wrote("run", output)
    _report_run(result, flags)
    if not result.metrics.settled:
        sys.exit(4)


def _load_signal(item):
    """Read the samples of a file: disturbance (.npy, or a one-column CSV)."""
    from ppftool.run import FileSignal

    if not isinstance(item, FileSignal):
        return item
    import warnings

    import numpy as np

    # every problem with the file is the option's value: exit 2, the file named, one line
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy's "input contained no data" and the like
            if item.path.endswith(".npy"):
                samples = np.load(item.path, allow_pickle=False)
            else:
                samples = np.loadtxt(item.path, delimiter=",", ndmin=1, encoding="utf-8-sig")
    except (OSError, ValueError, EOFError, UserWarning) as exc:
        said = {UserWarning: "it holds no data", EOFError: "it holds no data"}
        said.update({IsADirectoryError: "it is a folder", FileNotFoundError: "no such file"})
        why = said.get(type(exc)) or (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ParameterError("disturbance", f"cannot read {item.spec}: {why}") from None
    try:
        return item.with_samples(samples)
    except DataError as exc:
        raise ParameterError("disturbance", str(exc)) from None


def _report_run(result, flags) -> None:
    """The run's headline on stderr: reductions, RMS, band reductions, stability, warnings."""
    m = result.metrics
    for note in m.notes:
        inform(f"run: warning: {note.text(flags)}")
    for sine in m.sines:
        if sine.reduction_db is not None:
            inform(
                f"run: {sine.freq_hz:g} Hz sine: {sine.amplitude_before:.4g} V before, "
                f"{sine.amplitude_after:.4g} V after, reduction {sine.reduction_db:.2f} dB"
            )
    if m.rms_before is not None and m.rms_after is not None:
        inform(f"run: RMS {m.rms_before:.4g} V before, {m.rms_after:.4g} V after")
    for band in m.band_reduction_db or ():
        inform(
            f"run: {band.freq_hz:.4g} Hz mode: power in {band.lo_hz:.4g}-{band.hi_hz:.4g} Hz "
            f"reduced {band.reduction_db:.2f} dB"
        )
    if result.verdict is not None:
        inform(f"run: {result.verdict}")
