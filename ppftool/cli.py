"""The ``ppftool`` command line: the only code that parses arguments and talks to the terminal.

Each command reads its input stage file, calls one stage function, and writes the result. Errors
become one line ``Error: ...`` on stderr: exit status 2 for a bad option value (a usage error),
1 for bad data or files, 130 for Ctrl-C; ``--debug`` shows the traceback instead.
"""

import os
import signal
import sys
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from ppftool import __version__
from ppftool.errors import ParameterError, PpfError

app = typer.Typer(
    name="ppftool",
    help="Positive Position Feedback vibration control: model, measure, identify, design, "
    "discretize and run, passing HDF5 stage files through pipes or files.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # "[default]" in help texts is text, not markup
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_debug = os.environ.get("PPFTOOL_DEBUG", "") not in ("", "0")

InputArg = Annotated[
    str, typer.Argument(help="Input stage file; '-' reads stdin.", show_default=True)
]
OutputOpt = Annotated[
    str, typer.Option("--output", "-o", help="Output stage file; '-' writes stdout.")
]


def _version(value: bool):
    if value:
        typer.echo(f"ppftool {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show tracebacks instead of one-line errors.")
    ] = False,
):
    global _debug
    _debug = _debug or debug


def _check_output(output: str) -> None:
    """Refuse binary output to a terminal before any work is done."""
    if output == "-" and sys.stdout.isatty():
        raise ParameterError(
            "--output",
            "refusing to write a binary HDF5 stage file to a terminal; "
            "use -o FILE or pipe into the next command",
        )


def _command_line() -> list[str]:
    return ["ppftool", *sys.argv[1:]]


def _read(path: str):
    from ppftool.stagefile import read_stage_file

    return read_stage_file(path)


def _write_stage(source, stage: str, content: dict, parameters: dict, output: str) -> None:
    from ppftool.stagefile import provenance, with_stage, write_stage_file

    record = {
        **content,
        **provenance(_command_line(), parameters, source if source.sha256 else None),
    }
    write_stage_file(with_stage(source, stage, record), output)


def _load_config(path: str | None, table: str) -> dict:
    """Options from a TOML file: keys of its ``[table]`` (or top level), as on the command line."""
    if path is None:
        return {}
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError("--config", f"{path}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError("--config", f"{path} is not valid TOML ({exc})") from None
    section = data.get(table, data)
    if not isinstance(section, dict):
        raise ParameterError("--config", f"{path}: [{table}] must be a table")
    return {k: v for k, v in section.items() if not isinstance(v, dict)}


LengthOpt = Annotated[
    str | None, typer.Option(help="Length (m; suffixes m, cm, mm, in, ft).", show_default=False)
]
_MODEL = "Beam"
_PATCH = "Patches and sensor"
_CHAIN = "Signal chain"


@app.command()
def model(
    length: Annotated[
        str | None, typer.Option(help="Span between supports [37in].", rich_help_panel=_MODEL)
    ] = None,
    width: Annotated[
        str | None, typer.Option(help="Beam width [3in].", rich_help_panel=_MODEL)
    ] = None,
    thickness: Annotated[
        str | None, typer.Option(help="Beam thickness [1/8 in].", rich_help_panel=_MODEL)
    ] = None,
    youngs: Annotated[
        float | None, typer.Option(help="Young's modulus, Pa [70e9].", rich_help_panel=_MODEL)
    ] = None,
    density: Annotated[
        float | None, typer.Option(help="Density, kg/m^3 [2700].", rich_help_panel=_MODEL)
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
    support_stiffness: Annotated[
        float | None,
        typer.Option(
            help="Rotational spring at each end, N m/rad: 0 pinned, large = clamped [0].",
            rich_help_panel=_MODEL,
        ),
    ] = None,
    actuator_at: Annotated[
        str | None,
        typer.Option(help="Control patch centre from the left end [6in].", rich_help_panel=_PATCH),
    ] = None,
    disturbance_at: Annotated[
        str | None,
        typer.Option(help="Disturbance patch centre [length - 14in].", rich_help_panel=_PATCH),
    ] = None,
    sensor_at: Annotated[
        str | None,
        typer.Option(help="Strain bridge centre [actuator centre].", rich_help_panel=_PATCH),
    ] = None,
    patch_length: Annotated[
        str | None, typer.Option(help="PZT patch length [1in].", rich_help_panel=_PATCH)
    ] = None,
    patch_width: Annotated[
        str | None, typer.Option(help="PZT patch width [beam width].", rich_help_panel=_PATCH)
    ] = None,
    patch_thickness: Annotated[
        str | None, typer.Option(help="PZT patch thickness [0.19mm].", rich_help_panel=_PATCH)
    ] = None,
    patch_youngs: Annotated[
        float | None, typer.Option(help="PZT Young's modulus, Pa [66e9].", rich_help_panel=_PATCH)
    ] = None,
    d31: Annotated[
        float | None,
        typer.Option(help="PZT strain constant d31, m/V [-190e-12].", rich_help_panel=_PATCH),
    ] = None,
    gauge_length: Annotated[
        str | None,
        typer.Option(
            help="Length the bridge averages strain over; 0 = point [patch length].",
            rich_help_panel=_PATCH,
        ),
    ] = None,
    gauge_factor: Annotated[
        float | None, typer.Option(help="Strain-gauge factor [2.165].", rich_help_panel=_PATCH)
    ] = None,
    bridge_volts: Annotated[
        float | None, typer.Option(help="Bridge excitation, V [5].", rich_help_panel=_CHAIN)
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
        typer.Option(
            help="2nd-order smoothing low-pass after the DAC, Hz [off].", rich_help_panel=_CHAIN
        ),
    ] = None,
    smoothing_zeta: Annotated[
        float | None,
        typer.Option(help="Smoothing filter damping [0.7071].", rich_help_panel=_CHAIN),
    ] = None,
    config: Annotated[
        str | None, typer.Option(help="TOML file of these options ([model] table); options win.")
    ] = None,
    output: OutputOpt = "-",
):
    """Build the analytic simply-supported beam model and write /model.

    Example: ppftool model --modes 30 --support-stiffness 50 -o beam.h5
    """
    given = {k: v for k, v in locals().items() if k not in ("config", "output") and v is not None}
    from ppftool.model import BeamParameters, build_model, model_record
    from ppftool.stagefile import new_stage_file

    _check_output(output)
    params = BeamParameters.from_options({**_load_config(config, "model"), **given})
    beam = build_model(params)
    _write_stage(new_stage_file(), "model", model_record(beam), asdict(beam.parameters), output)


_EXCITE = "Excitation"
_ANALYZER = "Analyzer"


@app.command()
def measure(
    file: InputArg = "-",
    excitation: Annotated[
        str | None,
        typer.Option(
            help="random (as the thesis), multisine or chirp [random].", rich_help_panel=_EXCITE
        ),
    ] = None,
    excitation_rms: Annotated[
        float | None,
        typer.Option(help="Excitation RMS at the control input, V [1].", rich_help_panel=_EXCITE),
    ] = None,
    fmax: Annotated[
        float | None,
        typer.Option(help="Top of the excited band, Hz [0.4 fs].", rich_help_panel=_EXCITE),
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="Record length, s [800].", rich_help_panel=_EXCITE)
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(help="Random seed: same seed, same numbers [1993].", rich_help_panel=_EXCITE),
    ] = None,
    fs: Annotated[
        float | None, typer.Option(help="Sampling rate, Hz [2500].", rich_help_panel=_ANALYZER)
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
        str | None,
        typer.Option(help="Welch window, a scipy name [hann].", rich_help_panel=_ANALYZER),
    ] = None,
    estimator: Annotated[
        str | None, typer.Option(help="H1 or H2 [H1].", rich_help_panel=_ANALYZER)
    ] = None,
    noise: Annotated[
        float | None, typer.Option(help="Sensor noise, V RMS [0.001].", rich_help_panel=_ANALYZER)
    ] = None,
    adc_bits: Annotated[
        int | None,
        typer.Option(help="ADC bits on the response; 0 = ideal [12].", rich_help_panel=_ANALYZER),
    ] = None,
    adc_range: Annotated[
        float | None,
        typer.Option(help="ADC range +-V at the converter [10].", rich_help_panel=_ANALYZER),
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
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    output: OutputOpt = "-",
):
    """Simulate the random-excitation FRF test (loop open) and write /measure: H1 and coherence.

    Example: ppftool model | ppftool measure --duration 200 -o frf.h5
    """
    given = {
        k: v for k, v in locals().items() if k not in ("file", "quiet", "output") and v is not None
    }
    from dataclasses import replace

    from ppftool.measure import MeasureSettings, measure_frf, measure_record
    from ppftool.model import model_from_record

    _check_output(output)
    if "adc_range" in given:
        given["adc_range_v"] = given.pop("adc_range")
    settings = replace(MeasureSettings(), **given)
    settings.validate()
    source = _read(file)
    plant = model_from_record(source.require("model", "measure"))
    if adc_gain is None:
        settings = replace(settings, adc_gain=plant.parameters.adc_gain)
    with _progress("measure", quiet) as report:
        result = measure_frf(plant.A, plant.B, plant.C, plant.D, settings, progress=report)
    if result.clipped_fraction > 0:
        sys.stderr.write(
            f"measure: warning: the ADC clipped {result.clipped_fraction:.3%} of samples\n"
        )
    _write_stage(source, "measure", measure_record(result), asdict(settings), output)


class _progress:
    """A progress bar on stderr once a run has taken a second, on a terminal only (never when
    stderr is piped or with --quiet). The context yields the callback a stage function calls
    with the fraction done."""

    def __init__(self, label: str, quiet: bool):
        self.label, self.enabled, self.bar, self.task = (
            label,
            not quiet and sys.stderr.isatty(),
            None,
            None,
        )

    def __enter__(self):
        import time

        if not self.enabled:
            return lambda fraction: None
        start = time.monotonic()

        def report(fraction: float) -> None:
            if self.bar is None and time.monotonic() - start > 1.0:
                from rich.console import Console
                from rich.progress import Progress

                self.bar = Progress(console=Console(stderr=True), transient=True)
                self.bar.start()
                self.task = self.bar.add_task(self.label, total=1.0)
            if self.bar is not None:
                self.bar.update(self.task, completed=fraction)

        return report

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False


@app.command()
def identify(
    file: InputArg = "-",
    fmin: Annotated[
        float | None, typer.Option(help="Bottom of the fitted band, Hz [first coherent line].")
    ] = None,
    fmax: Annotated[
        float | None, typer.Option(help="Top of the fitted band, Hz [last coherent line].")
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
    output: OutputOpt = "-",
):
    """Peel pole/zero pairs from the measured FRF, automatically, and write /identify.

    Example: ppftool model | ppftool measure | ppftool identify -o id.h5
    """
    given = {k: v for k, v in locals().items() if k not in ("file", "output") and v is not None}
    from dataclasses import replace

    from ppftool.identify import IdentifySettings, identify_modes, identify_record

    _check_output(output)
    settings = replace(IdentifySettings(), **given)
    settings.validate()
    source = _read(file)
    m = source.require("measure", "identify")
    result = identify_modes(m["freq_hz"], m["H"], m["coherence"], settings)
    _write_stage(source, "identify", identify_record(result), asdict(settings), output)


_METHOD = "Method"
_CERT = "Certificates"


@app.command()
def design(
    file: InputArg = "-",
    target: Annotated[
        list[float] | None,
        typer.Option(
            help="Mode to control, Hz (repeatable): the identified pole nearest it.",
            rich_help_panel=_METHOD,
        ),
    ] = None,
    method: Annotated[
        str, typer.Option(help="rule, placement or optimize.", rich_help_panel=_METHOD)
    ] = "rule",
    ratio: Annotated[
        list[float] | None,
        typer.Option(
            help="Filter/mode frequency ratio, one or one per target [1.45, stepped down to "
            "1.10 until --min-gain-margin is reached].",
            rich_help_panel=_METHOD,
        ),
    ] = None,
    zeta_f: Annotated[
        list[float] | None,
        typer.Option(help="Filter damping, one or one per target [0.15].", rich_help_panel=_METHOD),
    ] = None,
    gain: Annotated[
        list[float] | None,
        typer.Option(
            help="Filter gains, one per target (skips the locus search).", rich_help_panel=_METHOD
        ),
    ] = None,
    past: Annotated[
        float,
        typer.Option(help="Go this fraction past coalescence (rule).", rich_help_panel=_METHOD),
    ] = 0.0,
    zeta_target: Annotated[
        list[float] | None,
        typer.Option(
            help="Closed-loop damping to place, one or one per target [0.08].",
            rich_help_panel=_METHOD,
        ),
    ] = None,
    fs: Annotated[
        float,
        typer.Option(
            help="Sampling rate of the loop (optimize; Nyquist check), Hz.", rich_help_panel=_METHOD
        ),
    ] = 2500.0,
    frequency_tolerance: Annotated[
        float,
        typer.Option(
            help="optimize: the objective also covers every plant frequency scaled by 1 -+ this.",
            rich_help_panel=_METHOD,
        ),
    ] = 0.03,
    plant: Annotated[
        str,
        typer.Option(
            help="identified (from /identify) or model (the analytic /model).",
            rich_help_panel=_METHOD,
        ),
    ] = "identified",
    min_gain_margin: Annotated[
        float, typer.Option(help="Refuse designs with less gain margin.", rich_help_panel=_CERT)
    ] = 1.5,
    allow_unstable: Annotated[
        bool,
        typer.Option(
            "--allow-unstable",
            help="Write unstable or low-margin designs anyway.",
            rich_help_panel=_CERT,
        ),
    ] = False,
    output: OutputOpt = "-",
):
    """Tune PPF filters (top-down on the root locus, by placement, or optimized) and write /design.

    Example: ppftool identify frf.h5 | ppftool design --target 33 --target 75 -o d.h5
    """
    parameters = {k: v for k, v in locals().items() if k not in ("file", "output")}
    from ppftool import design as ppf

    # record the defaults actually used, not None (the ratio once the design has chosen it)
    parameters["zeta_f"] = zeta_f or [ppf.DEFAULT_ZETA_F]
    parameters["zeta_target"] = zeta_target or [ppf.DEFAULT_ZETA_TARGET]

    _check_output(output)
    if not target:
        raise ParameterError("--target", "give at least one mode to control, e.g. --target 33")
    source = _read(file)
    design_plant = _design_plant(source, plant)
    result = ppf.design(
        design_plant,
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
    )
    # the searched ratio is one value for every filter; placement uses none
    parameters["ratio"] = ratio or list(result.ratios[:1]) or None
    for note in result.notes:
        sys.stderr.write(f"design: {note}\n")
    _write_stage(source, "design", ppf.design_record(result, plant), parameters, output)


def _design_plant(source, plant: str):
    """The control -> sensor plant the design works on: the identified one or the model."""
    from ppftool.ppfloop import plant_from_state_space

    if plant == "model":
        m = source.require("model", "design --plant model")
        return plant_from_state_space(m["A"], m["B"], m["C"], m["D"], disturbance_input=1)
    if plant == "identified":
        i = source.require("identify", "design")
        return plant_from_state_space(i["A"], i["B"], i["C"], i["D"])
    raise ParameterError("--plant", f"must be identified or model (got {plant!r})")


_OUTPUTS = "Outputs"


@app.command()
def discretize(
    file: InputArg = "-",
    fs: Annotated[float, typer.Option(help="Loop rate, Hz.")] = 2500.0,
    method: Annotated[str, typer.Option(help="tustin (as the thesis), zoh or matched.")] = "tustin",
    prewarp: Annotated[
        bool, typer.Option("--prewarp", help="Prewarp each Tustin filter at its own frequency.")
    ] = False,
    delay: Annotated[
        float, typer.Option(help="Computational delay, samples (a fraction, or whole samples).")
    ] = 0.0,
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
    allow_unstable: Annotated[
        bool, typer.Option("--allow-unstable", help="Write an unstable sampled loop anyway.")
    ] = False,
    output: OutputOpt = "-",
):
    """Map the PPF filters to the z-plane (parallel 2x2 blocks) and predict the sampled loop.

    Example: ppftool design ... | ppftool discretize --fs 2500 --emit-c ppf_filters.h -o z.h5
    """
    parameters = {k: v for k, v in locals().items() if k not in ("file", "output")}
    from ppftool import discretize as dz
    from ppftool import emit
    from ppftool.design import filters_from_record

    _check_output(output)
    settings = dz.DiscretizeSettings(
        fs=fs, method=method, prewarp=prewarp, delay=delay, allow_unstable=allow_unstable
    )
    sweep_spec = dz.parse_sweep(sweep_fs) if sweep_fs is not None else None
    for path, option in ((emit_c, "--emit-c"), (emit_mat, "--emit-mat")):
        if path is not None and not os.path.isdir(os.path.dirname(os.path.abspath(path))):
            raise ParameterError(option, f"the folder of {path} does not exist")
    source = _read(file)
    d = source.require("design", "discretize")
    identified = _abcd(source.groups["identify"]) if "identify" in source.groups else None
    truth = _abcd(source.groups["model"]) if "model" in source.groups else None
    filters = filters_from_record(d)
    result = dz.discretize(filters, d["sign"], identified, truth, d["closed_loop"], settings)
    sweep = None
    if sweep_spec is not None:
        lo, hi, n = sweep_spec
        sweep = dz.sweep_fs(filters, d["sign"], identified or truth, lo, hi, n, settings=settings)
    record = dz.discretize_record(result, sweep)
    from ppftool.stagefile import write_atomically

    if emit_c is not None:
        provenance = f"{' '.join(_command_line())}; input {source.name} sha256 {source.sha256}"
        write_atomically(emit_c, emit.emit_c_header(result, provenance).encode())
    if emit_mat is not None:
        import io

        import scipy.io

        buffer = io.BytesIO()
        scipy.io.savemat(buffer, emit.mat_dict(result))
        write_atomically(emit_mat, buffer.getvalue())
    _write_stage(source, "discretize", record, parameters, output)


def _abcd(group: dict) -> tuple:
    return group["A"], group["B"], group["C"], group["D"]


_LOOP = "Loop"
_CONVERTERS = "Converters"


@app.command()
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
    duration: Annotated[
        float, typer.Option(help="Simulated time, s.", rich_help_panel=_LOOP)
    ] = 8.0,
    t_on: Annotated[
        str, typer.Option(help="Controller switch-on time, s, or 'never'.", rich_help_panel=_LOOP)
    ] = "2.0",
    fs: Annotated[
        float | None,
        typer.Option(
            help="Loop rate, Hz; must equal /discretize's [its fs].", rich_help_panel=_LOOP
        ),
    ] = None,
    plant: Annotated[
        str, typer.Option(help="truth (/model) or identified (/identify).", rich_help_panel=_LOOP)
    ] = "truth",
    seed: Annotated[int, typer.Option(help="Random seed.", rich_help_panel=_LOOP)] = 0,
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
        str, typer.Option(help="|u| limit, V, or 'none'.", rich_help_panel=_CONVERTERS)
    ] = "1.2",
    adc_bits: Annotated[
        int, typer.Option(help="ADC bits; 0 = ideal.", rich_help_panel=_CONVERTERS)
    ] = 12,
    dac_bits: Annotated[
        int, typer.Option(help="DAC bits; 0 = ideal.", rich_help_panel=_CONVERTERS)
    ] = 12,
    noise: Annotated[
        float, typer.Option(help="Sensor noise, V RMS.", rich_help_panel=_CONVERTERS)
    ] = 0.0,
    decimate: Annotated[
        int, typer.Option(help="Store every n-th sample.", rich_help_panel=_LOOP)
    ] = 1,
    store_fine: Annotated[
        bool, typer.Option("--store-fine", help="Also store the response at the fine rate.")
    ] = False,
    output: OutputOpt = "-",
):
    """Run the sampled closed loop as the real-time C loop ran it and write /run.

    Exit status 4 when the loop is unstable (the run stops at divergence and writes what it has).
    Example: ppftool discretize d.h5 | ppftool run --disturbance sine:33:0.3 -o r.h5
    """
    parameters = {k: v for k, v in locals().items() if k not in ("file", "output")}
    import numpy as np

    from ppftool import run as loop_run

    _check_output(output)
    if not disturbance:
        raise ParameterError("--disturbance", f"give at least one; {loop_run.DISTURBANCE_GRAMMAR}")
    switch_on = None if t_on.strip().lower() == "never" else _number(t_on, "--t-on")
    limit = None if saturation.strip().lower() == "none" else _number(saturation, "--saturation")
    disturbances = [_load_signal(loop_run.parse_disturbance(spec)) for spec in disturbance]
    source = _read(file)
    z = source.require("discretize", "run")
    model = source.require("model", "run")
    loop_fs = float(z["fs"])
    if fs is not None and not np.isclose(fs, loop_fs, rtol=1e-12):
        raise ParameterError(
            "--fs", f"{fs:g} Hz differs from the controller's {loop_fs:g} Hz in {source.name}"
        )
    if plant == "truth":
        matrices = (model["A"], model["B"], model["C"], model["D"])
    elif plant == "identified":
        i = source.require("identify", "run --plant identified")
        # no disturbance path identified: as in design, the control path's modal part (no D)
        matrices = (
            i["A"],
            np.hstack([i["B"], i["B"]]),
            i["C"],
            np.hstack([i["D"], np.zeros_like(i["D"])]),
        )
    else:
        raise ParameterError("--plant", f"must be truth or identified (got {plant!r})")
    settings = loop_run.RunSettings(
        duration=duration,
        t_on=switch_on,
        saturation=limit,
        adc_bits=adc_bits,
        dac_bits=dac_bits,
        noise=noise,
        delay=float(z["delay"]) if delay is None else delay,
        oversample=oversample,
        seed=seed,
        store_fine=store_fine,
        decimate=decimate,
    )
    settings.validate()
    parameters["delay"] = settings.delay
    c = z["controller"]
    result = loop_run.simulate(
        matrices,
        (c["A"], c["B"], c["C"], c["D"]),
        fs=loop_fs,
        sign=float(z["sign"]),
        disturbances=disturbances,
        settings=settings,
        mode_freq_hz=model["freq_hz"],
    )
    _write_stage(source, "run", loop_run.run_record(result), parameters, output)
    _report_run(result)
    if not result.stable:
        sys.exit(4)


def _number(text: str, option: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(option, f"expected a number (got {text!r})") from None


def _load_signal(item):
    """Read the samples of a file: disturbance (.npy, or a one-column CSV)."""
    from ppftool.run import FileSignal

    if not isinstance(item, FileSignal):
        return item
    import numpy as np

    try:
        if item.path.endswith(".npy"):
            samples = np.load(item.path, allow_pickle=False)
        else:
            samples = np.loadtxt(item.path, delimiter=",", ndmin=1)
    except (OSError, ValueError) as exc:
        raise ParameterError("--disturbance", f"cannot read {item.path}: {exc}") from None
    if samples.ndim != 1:
        raise ParameterError(
            "--disturbance", f"{item.path} must hold one column (got shape {samples.shape})"
        )
    return item.with_samples(samples)


def _report_run(result) -> None:
    """The run's headline on stderr: reductions, RMS, stability."""
    m = result.metrics
    for sine in m.sines:
        if sine.reduction_db is not None:
            sys.stderr.write(
                f"run: {sine.freq_hz:g} Hz sine: {sine.amplitude_before:.4g} V before, "
                f"{sine.amplitude_after:.4g} V after, reduction {sine.reduction_db:.2f} dB\n"
            )
    if m.rms_before is not None and m.rms_after is not None:
        sys.stderr.write(f"run: RMS {m.rms_before:.4g} V before, {m.rms_after:.4g} V after\n")
    if not m.stable:
        sys.stderr.write("run: the loop is UNSTABLE" + (" (diverged)" if m.diverged else "") + "\n")


@app.command()
def show(
    file: InputArg = "-",
    json: Annotated[
        bool, typer.Option("--json", help="Print a machine-readable JSON object.")
    ] = False,
):
    """Summarise a stage file: the stages it holds and their key tables.

    Example: ppftool model | ppftool show - --json
    """
    from ppftool.summary import render_text, summarize, to_json

    stage_file = _read(file)
    sys.stdout.write(to_json(summarize(stage_file)) + "\n" if json else render_text(stage_file))


@app.command()
def plot(
    file: InputArg = "-",
    output: Annotated[
        str, typer.Option("--output", "-o", help="Figure file: .png, .pdf or .svg.")
    ] = ...,
    with_model: Annotated[
        bool,
        typer.Option("--with-model", help="Overlay the analytic model's FRF on a measured one."),
    ] = False,
):
    """Draw the standard figure of the last stage in a stage file.

    Example: ppftool plot beam.h5 -o beam.png
    """
    from ppftool import plots
    from ppftool.stagefile import write_atomically

    fmt = Path(output).suffix.lower().lstrip(".")
    if fmt not in plots.FORMATS:
        raise ParameterError(
            "--output", f"expected a .png, .pdf or .svg file name (got {output!r})"
        )
    stage_file = _read(file)
    if not stage_file.stages:
        raise PpfError(f"{stage_file.name} holds no ppftool stage to plot")
    figure = _figure_of(stage_file, stage_file.stages[-1], with_model=with_model)
    write_atomically(output, plots.figure_bytes(figure, fmt))


def _figure_of(stage_file, stage: str, with_model: bool = False):
    from ppftool import plots
    from ppftool.model import model_figure_data, model_from_record

    groups = stage_file.groups
    if stage == "model":
        return plots.draw_model(model_figure_data(model_from_record(groups["model"])))
    if stage == "measure":
        m = groups["measure"]
        model_H = None
        if with_model:
            model_H = model_from_record(stage_file.require("model", "plot --with-model")).frf(
                m["freq_hz"]
            )[:, 0]
        return plots.draw_measure(m["freq_hz"], m["H"], m["coherence"], model_H)
    if stage == "identify":
        m, i = groups["measure"], groups["identify"]
        return plots.draw_identify(
            m["freq_hz"], m["H"], i["H_fit"], i["poles"], i["zeros"], i["fmin"], i["fmax"]
        )
    if stage == "design":
        from ppftool.design import design_figure_data

        record = groups["design"]
        plant = _design_plant(stage_file, record["plant"])
        return plots.draw_design(design_figure_data(plant, record))
    if stage == "discretize":
        z = groups["discretize"]
        return plots.draw_discretize(z[z["plant"]], z["fs"], z.get("sweep"))
    if stage == "run":
        r = groups["run"]
        frf = (r["frf"]["freq_hz"], r["frf"]["open"], r["frf"]["closed"]) if "frf" in r else None
        return plots.draw_run(r["t"], r["y"], r["u"], r.get("t_on"), frf)
    raise PpfError(f"no figure for /{stage} yet")


def _fail(message: str, status: int) -> None:
    sys.stderr.write(f"Error: {message}\n")
    sys.exit(status)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``ppftool`` console script."""
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `ppftool show ... | head` ends quietly
    command = typer.main.get_command(app)
    try:
        status = command.main(args=argv, prog_name="ppftool", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        _fail("interrupted", 130)
    except typer.TyperException as exc:  # usage errors: unknown option, bad type, missing value
        _fail(exc.format_message().replace("\n", " "), exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except ParameterError as exc:
        if _debug:
            raise
        _fail(str(exc), 2)
    except PpfError as exc:
        if _debug:
            raise
        _fail(str(exc), 1)
    except Exception as exc:  # a bug: still one line, with the way to see more
        if _debug:
            raise
        _fail(
            f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", 1
        )
    sys.exit(status if isinstance(status, int) else 0)
