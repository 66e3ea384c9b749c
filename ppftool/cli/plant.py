"""The plant's commands: ``model`` builds it, ``measure`` tests it, ``identify`` fits it."""

from dataclasses import asdict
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
    check_output,
    detail,
    inform,
    read_input,
    write_stage,
)
from ppftool.cli.options import Estimator, estimator, quantity, window
from ppftool.errors import DataError, ParameterError

_MODEL = "Beam"
_SUPPORTS = "Supports and masses"
_PATCH = "Patches and sensor"
_CHAIN = "Signal chain"


_MANY_MODES = 200
"""Above this many modes ``model`` says that it will take a while (200 modes: about 10 s on a
busy two-core machine)."""


def model(
    length: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH", help="Span between supports [37in].", rich_help_panel=_MODEL
        ),
    ] = None,
    width: Annotated[
        str | None, typer.Option(metavar="LENGTH", help="Beam width [3in].", rich_help_panel=_MODEL)
    ] = None,
    thickness: Annotated[
        str | None,
        typer.Option(metavar="LENGTH", help="Beam thickness [1/8 in].", rich_help_panel=_MODEL),
    ] = None,
    youngs: Annotated[
        float | None,
        quantity("pressure", "Young's modulus [70GPa].", rich_help_panel=_MODEL),
    ] = None,
    density: Annotated[
        float | None, quantity("density", "Density [2700kg/m^3].", rich_help_panel=_MODEL)
    ] = None,
    modes: Annotated[
        int | None, typer.Option(help="Number of modes kept [20].", rich_help_panel=_MODEL)
    ] = None,
    zeta: Annotated[
        str | None,
        typer.Option(
            help="Modal damping: one value, or a comma list for modes 1..k (others 0.01) "
            "[thesis: 0.01,0.0078,0.0141,0.0117,0.0085,0.0030].",
            rich_help_panel=_MODEL,
        ),
    ] = None,
    zeta_file: Annotated[
        str | None,
        typer.Option(
            metavar="FILE",
            help="Modal damping from a file: one ratio a line, or a CSV with a zeta column "
            "(and mode_n); # comments. Not with --zeta.",
            rich_help_panel=_MODEL,
        ),
    ] = None,
    support_stiffness: Annotated[
        float | None,
        typer.Option(
            help="Rotational spring at each end, N m/rad: 0 pinned, large = clamped [0].",
            rich_help_panel=_SUPPORTS,
        ),
    ] = None,
    support_stiffness_left: Annotated[
        float | None,
        typer.Option(
            help="Rotational spring at x = 0, N m/rad [--support-stiffness].",
            rich_help_panel=_SUPPORTS,
        ),
    ] = None,
    support_stiffness_right: Annotated[
        float | None,
        typer.Option(
            help="Rotational spring at x = L, N m/rad [--support-stiffness].",
            rich_help_panel=_SUPPORTS,
        ),
    ] = None,
    support_coupling: Annotated[
        float | None,
        typer.Option(
            help="End coupling Kc, N m/rad: energy Kc (w'(L) - w'(0))^2 / 2, the clamps' axial "
            "grip off the neutral axis; stiffens the symmetric modes alone [0].",
            rich_help_panel=_SUPPORTS,
        ),
    ] = None,
    translational_stiffness_left: Annotated[
        float | None,
        quantity("stiffness", "Translational spring at x = 0 [rigid].", rich_help_panel=_SUPPORTS),
    ] = None,
    translational_stiffness_right: Annotated[
        float | None,
        quantity("stiffness", "Translational spring at x = L [rigid].", rich_help_panel=_SUPPORTS),
    ] = None,
    added_mass: Annotated[
        float | None,
        quantity(
            "mass",
            "A point mass on the beam (glue, wires, a clamp) [0].",
            rich_help_panel=_SUPPORTS,
        ),
    ] = None,
    added_mass_at: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH",
            help="Where the point mass sits, from the left end [mid-span].",
            rich_help_panel=_SUPPORTS,
        ),
    ] = None,
    actuator_at: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH",
            help="Control patch centre from the left end [6in].",
            rich_help_panel=_PATCH,
        ),
    ] = None,
    disturbance_at: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH",
            help="Disturbance patch centre [length - 14in].",
            rich_help_panel=_PATCH,
        ),
    ] = None,
    sensor_at: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH", help="Strain bridge centre [actuator centre].", rich_help_panel=_PATCH
        ),
    ] = None,
    patch_length: Annotated[
        str | None,
        typer.Option(metavar="LENGTH", help="PZT patch length [1in].", rich_help_panel=_PATCH),
    ] = None,
    patch_width: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH", help="PZT patch width [beam width].", rich_help_panel=_PATCH
        ),
    ] = None,
    patch_thickness: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH", help="PZT patch thickness [0.19mm].", rich_help_panel=_PATCH
        ),
    ] = None,
    patch_youngs: Annotated[
        float | None,
        quantity("pressure", "PZT Young's modulus [66GPa].", rich_help_panel=_PATCH),
    ] = None,
    d31: Annotated[
        float | None,
        typer.Option(help="PZT strain constant d31, m/V [-190e-12].", rich_help_panel=_PATCH),
    ] = None,
    stepped_patches: Annotated[
        bool,
        typer.Option(
            "--stepped-patches/--massless-patches",
            help="Give both patch pairs their mass and stiffness (the beam stepped under each) "
            "[massless, as the thesis].",
            rich_help_panel=_PATCH,
        ),
    ] = False,
    patch_density: Annotated[
        float | None,
        quantity(
            "density", "PZT density, with --stepped-patches [7800kg/m^3].", rich_help_panel=_PATCH
        ),
    ] = None,
    gauge_length: Annotated[
        str | None,
        typer.Option(
            metavar="LENGTH",
            help="Length the bridge averages strain over; 0 = point [patch length].",
            rich_help_panel=_PATCH,
        ),
    ] = None,
    gauge_factor: Annotated[
        float | None, typer.Option(help="Strain-gauge factor [2.165].", rich_help_panel=_PATCH)
    ] = None,
    bridge_volts: Annotated[
        float | None, quantity("voltage", "Bridge excitation [5V].", rich_help_panel=_CHAIN)
    ] = None,
    strain_gain: Annotated[
        float | None, typer.Option(help="Strain amplifier gain [1000].", rich_help_panel=_CHAIN)
    ] = None,
    adc_gain: Annotated[
        float | None, typer.Option(help="A/D board gain [3.005].", rich_help_panel=_CHAIN)
    ] = None,
    amp_gain: Annotated[
        float | None,
        typer.Option(help="Power amplifier and transformer, V/V [30].", rich_help_panel=_CHAIN),
    ] = None,
    smoothing_hz: Annotated[
        float | None,
        quantity(
            "frequency", "2nd-order smoothing low-pass after the DAC [off].", rich_help_panel=_CHAIN
        ),
    ] = None,
    smoothing_zeta: Annotated[
        float | None,
        typer.Option(help="Smoothing filter damping [0.7071].", rich_help_panel=_CHAIN),
    ] = None,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Build the analytic beam model (simply supported by default) and write /model.

    Lengths take m, cm, mm, in or ft (a bare number is metres). Any option of "Supports and
    masses" beyond --support-stiffness and --support-coupling, or --stepped-patches, makes the
    beam a general one, solved exactly section by section.

    \b
    Examples:
      ppftool model --modes 30 --support-stiffness 50 -o beam.h5
      ppftool model --stepped-patches --support-stiffness-left 40 --added-mass 5g -o real.h5
      ppftool model --stepped-patches --thickness 3.075mm --support-coupling 7.7 -o fit.h5
      ppftool model --length 600mm --youngs 200GPa --density 7850kg/m^3 -o steel.h5
      ppftool model --config examples/steel_strip.toml -o steel.h5
    """
    given = {k: v for k, v in locals().items() if k not in SHARED and v is not None}
    from ppftool.model import BeamParameters, build_model, model_record
    from ppftool.model_beam import parameters_record
    from ppftool.stagefile import new_stage_file

    check_output(output)
    params = BeamParameters.from_options(given)
    if params.modes > _MANY_MODES:  # the zeros' dense eigenproblem grows as modes^3
        inform(
            f"model: {params.modes} modes: the zeros of {2 * params.modes + 2} states take a while "
            f"(about half a minute at 400 modes)"
        )
    beam = build_model(params)
    detail(f"{params.modes} modes, {params.length:g} m span")
    record = parameters_record(beam.parameters)
    write_stage(new_stage_file(), "model", model_record(beam), record, output)


_EXCITE = "Excitation"
_ANALYZER = "Analyzer"


def measure(
    file: InputArg = "-",
    excitation: Annotated[
        Literal["random", "multisine", "chirp"] | None,
        typer.Option(
            help="random (as the thesis), multisine or chirp [random].", rich_help_panel=_EXCITE
        ),
    ] = None,
    excitation_rms: Annotated[
        float | None,
        quantity("voltage", "Excitation RMS at the control input [1V].", rich_help_panel=_EXCITE),
    ] = None,
    fmax: Annotated[
        float | None,
        quantity("frequency", "Top of the excited band [0.4 fs].", rich_help_panel=_EXCITE),
    ] = None,
    duration: Annotated[
        float | None, quantity("time", "Record length [800s].", rich_help_panel=_EXCITE)
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(help="Random seed: same seed, same numbers [1993].", rich_help_panel=_EXCITE),
    ] = None,
    fs: Annotated[
        float | None, quantity("frequency", "Sampling rate [2500Hz].", rich_help_panel=_ANALYZER)
    ] = None,
    nperseg: Annotated[
        int | None,
        typer.Option(
            help="Welch segment, samples [131072: 0.019 Hz]; the thesis's 5120 (0.4883 Hz) "
            "biases lightly damped modes.",
            rich_help_panel=_ANALYZER,
        ),
    ] = None,
    overlap: Annotated[
        float | None,
        typer.Option(help="Segment overlap fraction [0.5].", rich_help_panel=_ANALYZER),
    ] = None,
    window: Annotated[
        str | None, window("Welch window, a scipy name [hann].", rich_help_panel=_ANALYZER)
    ] = None,
    estimator: Annotated[
        Estimator | None,
        estimator("H1 or H2 [H1].", rich_help_panel=_ANALYZER),
    ] = None,
    noise: Annotated[
        float | None, quantity("voltage", "Sensor noise RMS [1mV].", rich_help_panel=_ANALYZER)
    ] = None,
    adc_bits: Annotated[
        int | None,
        typer.Option(help="ADC bits on the response; 0 = ideal [12].", rich_help_panel=_ANALYZER),
    ] = None,
    adc_range: Annotated[
        float | None,
        quantity("voltage", "ADC range +- at the converter [10V].", rich_help_panel=_ANALYZER),
    ] = None,
    adc_gain: Annotated[
        float | None,
        typer.Option(
            help="Board gain before the ADC [the model's adc_gain].", rich_help_panel=_ANALYZER
        ),
    ] = None,
    oversample: Annotated[
        int | None,
        typer.Option(
            help="Internal rate of the held excitation, x fs [4].", rich_help_panel=_ANALYZER
        ),
    ] = None,
    save_time: Annotated[
        bool, typer.Option("--save-time", help="Also store the time records.")
    ] = False,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Simulate the random-excitation FRF test (loop open) and write /measure: H1 and coherence.

    \b
    Examples:
      ppftool model | ppftool measure --duration 200 -o frf.h5
      ppftool measure beam.h5 --fs 5kHz --noise 2mV --excitation multisine -o frf.h5
    """
    given = {k: v for k, v in locals().items() if k not in SHARED and v is not None}
    from dataclasses import replace

    from ppftool.measure import MeasureSettings, measure_frf, measure_record
    from ppftool.model import model_adc_gain

    check_output(output)
    if "adc_range" in given:
        given["adc_range_v"] = given.pop("adc_range")
    settings = replace(MeasureSettings(), **given)
    settings.validate()
    for name in ("window", "overlap"):  # a periodic record is whole periods, unwindowed
        if settings.periodic and name in given:
            raise ParameterError(
                name,
                f"applies to random excitation only; {settings.excitation} is estimated over "
                "whole periods with no window and no overlap",
            )
    source = read_input(file)
    # input 0 is the control input of a native and an imported /model alike
    plant = source.system("model", "measure")
    if adc_gain is None:
        settings = replace(settings, adc_gain=model_adc_gain(source.groups["model"]))
    detail(
        f"{settings.excitation} excitation, {settings.duration:g} s at "
        f"{settings.fs:g} Hz, {settings.estimator} with nperseg {settings.nperseg}, "
        f"seed {settings.seed}"
    )
    with Progress("measure") as report:
        try:
            result = measure_frf(plant, settings, progress=report)
        except DataError as exc:  # an unstable or defective plant: say whose
            raise DataError(f"{source.name}: /model: {exc}") from None
    if result.clipped_fraction > 0:
        inform(f"measure: warning: the ADC clipped {result.clipped_fraction:.3%} of samples")
    write_stage(source, "measure", measure_record(result), asdict(settings), output)


def identify(
    file: InputArg = "-",
    fmin: Annotated[
        float | None, quantity("frequency", "Bottom of the fitted band [first coherent line].")
    ] = None,
    fmax: Annotated[
        float | None, quantity("frequency", "Top of the fitted band [last coherent line].")
    ] = None,
    prominence_db: Annotated[
        float | None,
        typer.Option(help="How far a peak must stand above its local baseline, dB [1]."),
    ] = None,
    min_coherence: Annotated[
        float | None, typer.Option(help="Peaks count only where coherence is at least this [0.9].")
    ] = None,
    max_modes: Annotated[int | None, typer.Option(help="Most pole pairs to identify [60].")] = None,
    residual: Annotated[
        bool, typer.Option("--residual/--no-residual", help="Allow a quasi-static residual term.")
    ] = True,
    refine: Annotated[
        bool, typer.Option("--refine/--no-refine", help="Global nonlinear refinement.")
    ] = True,
    window: Annotated[
        str | None,
        window(
            "The estimate's window, whose leakage the refinement models around poorly "
            "resolved modes; none to fit the FRF as it is [/measure's window for a random or "
            "recorded excitation; none for a periodic one or an imported FRF].",
            none=True,
        ),
    ] = None,
    config: ConfigOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    output: OutputOpt = "-",
):
    """Peel pole/zero pairs from the measured FRF, automatically, and write /identify.

    Each mode gets standard deviations of its frequency and damping, its coherence and lines per
    half-power band (ppftool show); a doubtful result is warned of on stderr.

    \b
    Examples:
      ppftool model | ppftool measure | ppftool identify -o id.h5
      ppftool identify frf.h5 --fmin 20Hz --fmax 400Hz -o id.h5
    """
    given = {k: v for k, v in locals().items() if k not in (*SHARED, "window") and v is not None}
    from dataclasses import replace

    from ppftool.identify import IdentifySettings, identify_modes, identify_record
    from ppftool.identify_quality import checked_averages

    check_output(output)
    settings = replace(IdentifySettings(), **given)
    settings.validate()
    source = read_input(file)
    freq_hz, H, coherence = source.items("measure", ("freq_hz", "H", "coherence"), "identify")
    try:  # the H1 variance's floor under the standard deviations, when the estimate says it
        n_averages = checked_averages(source.groups["measure"].get("n_averages"))
    except ParameterError as exc:
        raise DataError(f"{source.name}: /measure/n_averages: {exc.message}") from None
    m = source.groups["measure"]
    if window is None:  # a periodic excitation over whole periods has no leakage
        window = None if m.get("excitation") in ("multisine", "chirp") else m.get("window")
    elif window.strip().lower() == "none":
        window = None
    result = identify_modes(freq_hz, H, coherence, settings, n_averages=n_averages, window=window)
    detail(f"{len(result.poles)} pole pairs, window {window}")
    for note in result.notes:
        inform(f"identify: warning: {note}")
    parameters = {**asdict(settings), "window": window}
    write_stage(source, "identify", identify_record(result), parameters, output)
