"""The command line's conventions (issue 16): bare ``ppftool`` is help, shell completion, choices,
help panels and verbatim examples, --quiet/--verbose/--config on every command, one --plant
vocabulary, one --seed default, --target lists, unit suffixes, and options that do not apply
refused. In-process, but for the exit status of a real bare ``ppftool``."""

import json

import h5py
import pytest
import typer
from helpers import assert_one_line_error

from ppftool.cli import app


def commands():
    """(path, click command) of every command, those of ``import`` included."""
    group = typer.main.get_command(app)
    out = []
    for name, command in group.commands.items():
        subs = getattr(command, "commands", None)
        if subs:
            out += [((name, sub_name), sub) for sub_name, sub in subs.items()]
        else:
            out.append(((name,), command))
    return out


COMMAND_PATHS = [path for path, _ in commands()]


def parameters(path, stage):
    with h5py.File(path) as h5:
        return json.loads(h5[stage].attrs["parameters"])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A six-mode model, its one-filter design on 33 Hz and the sampled controller."""
    from helpers import run_cli

    folder = tmp_path_factory.mktemp("conventions")
    m, d, z = folder / "m.h5", folder / "d.h5", folder / "z.h5"
    assert run_cli("model", "--modes", "6", "-o", m).returncode == 0
    design = run_cli("design", m, "--plant", "model", "--target", "33", "-o", d)
    assert design.returncode == 0, design.stderr
    assert run_cli("discretize", d, "-o", z).returncode == 0
    return {"model": m, "design": d, "discretize": z}


# --- bare ppftool, help ---------------------------------------------------------------------


def test_bare_ppftool_prints_its_help_and_exits_0(ppftool):
    result = ppftool()
    assert result.returncode == 0 and result.stderr == b""
    out = result.stdout.decode()
    assert out.startswith("Usage: ppftool [OPTIONS] COMMAND") and "\nCommands:\n" in out
    assert "Error" not in out
    group = ppftool("import")
    assert group.returncode == 0 and "frf" in group.stdout.decode()


def test_a_real_bare_ppftool_exits_0(ppftool_subprocess):
    result = ppftool_subprocess()
    assert result.returncode == 0 and result.stdout.startswith(b"Usage: ppftool")


def test_help_draws_the_panels_the_options_declare(ppftool):
    for path, command in commands():
        out = ppftool(*path, "--help").stdout.decode()
        for param in command.params:
            panel = getattr(param, "rich_help_panel", None)
            if panel:
                assert f"\n{panel}:\n" in out, (path, panel)
        # the section of each option is the panel it declares
        if path == ("design",):
            method, certificates = out.index("\nMethod:\n"), out.index("\nCertificates:\n")
            assert method < out.index("--objective") < certificates
            assert certificates < out.index("--allow-unstable") < out.index("\nOptions:\n")


def test_help_keeps_the_examples_verbatim_and_the_defaults_as_text(ppftool):
    out = ppftool("model", "--help").stdout.decode()
    lines = out.splitlines()
    assert "  Examples:" in lines
    assert "    ppftool model --modes 30 --support-stiffness 50 -o beam.h5" in lines
    assert "    ppftool model --config examples/steel_strip.toml -o steel.h5" in lines
    design = " ".join(ppftool("design", "--help").stdout.decode().split())
    assert "[default: rule]" in design and "[1.45, stepped down to 1.10" in design


# --- completion and choices -----------------------------------------------------------------


def complete(ppftool, monkeypatch, words: str) -> list[str]:
    """What bash completion offers for the last word of ``words``."""
    monkeypatch.setenv("_PPFTOOL_COMPLETE", "complete_bash")
    monkeypatch.setenv("COMP_WORDS", words)
    n = len(words.split()) - (0 if words.endswith(" ") else 1)
    monkeypatch.setenv("COMP_CWORD", str(n))
    result = ppftool()
    assert result.returncode == 0, result.stderr
    return result.stdout.decode().split()


@pytest.mark.parametrize(
    "words, expected",
    [
        ("ppftool des", ["design"]),
        ("ppftool design --method ", ["rule", "placement", "optimize"]),
        ("ppftool design --objective ", ["band", "targeted"]),
        ("ppftool design --plant ", ["model", "identified"]),
        ("ppftool design --feedthrough-compensation ", ["none", "plant"]),
        ("ppftool run --plant i", ["identified"]),
        ("ppftool run --sine-start ", ["steady", "rest"]),
        ("ppftool run --t-on ", ["never"]),
        ("ppftool run --saturation ", ["none"]),
        ("ppftool measure --excitation ", ["random", "multisine", "chirp"]),
        ("ppftool measure --estimator ", ["H1", "H2"]),
        ("ppftool measure --window fl", ["flattop"]),
        ("ppftool identify --window n", ["none", "nuttall"]),
        ("ppftool discretize --method ", ["tustin", "zoh", "matched"]),
        ("ppftool export --what ", ["frf", "records", "model", "identified", "controller", "run"]),
        ("ppftool import frf --format ", ["csv", "mat", "npy", "npz", "uff"]),
    ],
)
def test_completion_offers_the_choices(ppftool, monkeypatch, words, expected):
    assert sorted(complete(ppftool, monkeypatch, words)) == sorted(expected)


def test_completion_can_be_installed(ppftool):
    out = ppftool("--help").stdout.decode()
    assert "--install-completion" in out and "--show-completion" in out


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["design", "--method", "bogus"], "--method: must be one of rule, placement, optimize"),
        (["design", "--objective", "peaks"], "--objective: must be one of band, targeted"),
        (["design", "--plant", "truthy"], "--plant: must be one of model, identified"),
        (["run", "--plant", "x"], "--plant: must be one of model, identified (got 'x')"),
        (["run", "--sine-start", "cold"], "--sine-start: must be one of steady, rest"),
        (["measure", "--excitation", "noise"], "--excitation: must be one of random, multisine"),
        (["measure", "--estimator", "H3"], "--estimator: must be one of H1, H2"),
        (["discretize", "--method", "euler"], "--method: must be one of tustin, zoh, matched"),
        (["design", "--feedthrough-compensation", "lots"], "none, plant or a number"),
        (["run", "--t-on", "later"], "--t-on: expected a time"),
        (["import", "frf", "x.csv", "--format", "xls"], "--format: must be one of csv, mat"),
    ],
)
def test_a_value_outside_the_choices_is_refused_with_the_list(ppftool, args, fragment):
    assert_one_line_error(ppftool(*args), 2, fragment)


def test_choices_take_any_case_where_the_words_are_names(ppftool, files, tmp_path):
    out = tmp_path / "f.h5"
    args = ["--duration", "1", "--nperseg", "256", "--estimator", "h2", "-o", out]
    assert ppftool("measure", files["model"], *args).returncode == 0
    assert parameters(out, "measure")["estimator"] == "H2"


# --- shared options -------------------------------------------------------------------------


@pytest.mark.parametrize("path", COMMAND_PATHS, ids=" ".join)
def test_every_command_has_quiet_verbose_and_config(path):
    command = dict(commands())[path]
    flags = {o for p in command.params for o in p.opts}
    assert {"--quiet", "-q", "--verbose", "-v", "--config"} <= flags


def test_quiet_silences_everything_but_errors(ppftool, files, tmp_path):
    args = [files["discretize"], "--disturbance", "sine:33:0.3", "--duration", "3", "--t-on", "1"]
    loud = ppftool("run", *args, "-o", tmp_path / "a.h5")
    assert loud.returncode == 0 and b"reduction" in loud.stderr
    quiet = ppftool("run", *args, "--quiet", "-o", tmp_path / "b.h5")
    assert quiet.returncode == 0 and quiet.stderr == b""
    failed = ppftool("run", *args[:-2], "--t-on", "9", "-q", "-o", tmp_path / "c.h5")
    assert_one_line_error(failed, 2, "--t-on")


def test_verbose_says_what_is_read_and_written_and_the_choices(ppftool, files, tmp_path):
    out = tmp_path / "d.h5"
    result = ppftool(
        "design", files["model"], "--plant", "model", "--target", "33", "-v", "-o", out
    )
    assert result.returncode == 0, result.stderr
    lines = result.stderr.decode().splitlines()
    assert f"design: read {files['model']}: /model" in lines
    assert "design: method rule on the model plant, targets 33 Hz" in lines
    assert f"design: wrote /design to {out}" in lines
    quiet = ppftool("design", files["model"], "--plant", "model", "--target", "33", "-o", out)
    assert "design: read" not in quiet.stderr.decode()
    measure = ppftool("measure", files["model"], "--duration", "1", "--nperseg", "256", "-v")
    assert measure.stderr.decode().startswith(f"measure: read {files['model']}: /model\n")


def test_quiet_and_verbose_together_are_refused(ppftool):
    assert_one_line_error(ppftool("model", "-q", "-v"), 2, "cannot be combined")


# --- --plant and --seed ---------------------------------------------------------------------


def test_run_takes_model_as_design_does_and_truth_as_its_old_name(ppftool, files, tmp_path):
    args = [files["discretize"], "--disturbance", "sine:33:0.3", "--duration", "2", "--t-on", "1"]
    runs = {}
    for word in ("model", "truth", "MODEL"):
        out = tmp_path / f"{word}.h5"
        assert ppftool("run", *args, "--plant", word, "-o", out).returncode == 0
        assert parameters(out, "run")["plant"] == "model"
        with h5py.File(out) as h5:
            runs[word] = h5["run/y"][()]
    assert (runs["model"] == runs["truth"]).all() and (runs["model"] == runs["MODEL"]).all()
    design = ppftool("design", files["model"], "--plant", "truth", "--target", "33", "-o", "-")
    assert design.returncode == 0, design.stderr


def test_one_seed_default_for_every_command_that_draws():
    from ppftool.measure import MeasureSettings

    defaults = {
        path: p.default for path, command in commands() for p in command.params if p.name == "seed"
    }
    assert set(defaults) == {("measure",), ("run",)}
    assert defaults[("run",)] == MeasureSettings().seed == 1993


def test_run_without_seed_is_run_with_the_default_seed(ppftool, files, tmp_path):
    args = [files["discretize"], "--disturbance", "random:0.3", "--duration", "2", "--t-on", "1"]
    y = {}
    for name, extra in (("none", []), ("1993", ["--seed", "1993"]), ("0", ["--seed", "0"])):
        out = tmp_path / f"{name}.h5"
        assert ppftool("run", *args, *extra, "-o", out).returncode == 0
        with h5py.File(out) as h5:
            y[name] = h5["run/y"][()]
    assert (y["none"] == y["1993"]).all() and not (y["none"] == y["0"]).all()


# --- --config -------------------------------------------------------------------------------


def test_config_sets_any_commands_options_and_the_command_line_wins(ppftool, files, tmp_path):
    config = tmp_path / "pipeline.toml"
    config.write_text(
        '[model]\nmodes = 4\n[design]\nplant = "model"\ntarget = [33]\nmethod = "placement"\n'
        'fs = "2kHz"\n[run]\nduration = "1500ms"\n'
    )
    out = tmp_path / "d.h5"
    result = ppftool("design", files["model"], "--config", config, "--method", "rule", "-o", out)
    assert result.returncode == 0, result.stderr
    p = parameters(out, "design")
    assert (p["method"], p["plant"], p["target"], p["fs"]) == ("rule", "model", [33.0], 2000.0)


def test_config_of_an_import_command_is_its_import_table(ppftool, tmp_path):
    import numpy as np

    f = np.linspace(1, 100, 64)
    csv = tmp_path / "frf.csv"
    np.savetxt(csv, np.column_stack([f, 1 / f, 0 * f]), delimiter=",", header="f,re,im")
    config = tmp_path / "c.toml"
    config.write_text('[import.frf]\ncolumns = "freq_hz=f,H_re=re,H_im=im"\nestimator = "h2"\n')
    out = tmp_path / "m.h5"
    result = ppftool("import", "frf", csv, "--config", config, "-v", "-o", out)
    assert result.returncode == 0, result.stderr
    assert f"import frf: wrote /measure to {out}" in result.stderr.decode()  # its whole name
    with h5py.File(out) as h5:
        assert h5["measure"].attrs["estimator"] == "H2"


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[design]\nbogus = 1\n", "[design] bogus: no such option of ppftool design"),
        ("[design]\nfs = true\n", "[design] fs: expected a frequency"),
        ("[design]\nmethod = 'fastest'\n", "[design] method: must be one of rule, placement"),
        ("[design]\nfs = '2mV'\n", "[design] fs: 'mV' is a unit of voltage"),
        ("design = 3\n[model]\nmodes = 2\n", "[design] must be a table"),
    ],
)
def test_config_refuses_unknown_keys_and_bad_values_naming_file_and_key(
    ppftool, files, tmp_path, text, fragment
):
    config = tmp_path / "bad.toml"
    config.write_text(text)
    result = ppftool("design", files["model"], "--config", config, "--target", "33")
    assert_one_line_error(result, 2, f"Error: --config: {config}: ")
    assert fragment in result.stderr.decode()


def test_config_counts_as_giving_an_option(ppftool, files, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('[design]\nobjective = "band"\n')
    result = ppftool(
        "design", files["model"], "--plant", "model", "--target", "33", "--config", config
    )
    assert_one_line_error(
        result, 2, f"--config: {config}: [design] objective: applies to --method optimize only"
    )


# --- --target lists and units ---------------------------------------------------------------


def test_targets_repeat_and_take_comma_lists_and_units(ppftool, files):
    # three targets (the gains' count says so) before any design work
    result = ppftool(
        "design",
        files["model"],
        "--plant",
        "model",
        "--target",
        "33,74",
        "--target",
        "0.133kHz",
        "--gain",
        "1,2",
    )
    assert_one_line_error(result, 2, "--gain: give one gain per target (3 targets), got 2")
    assert_one_line_error(ppftool("design", "--target", "33,,74"), 2, "--target: expected")


def test_physical_options_take_unit_suffixes(ppftool, files, tmp_path):
    steel = tmp_path / "steel.h5"
    args = ["--youngs", "200GPa", "--density", "7.85g/cm^3", "--patch-youngs", "66000MPa"]
    assert (
        ppftool("model", "--modes", "2", *args, "--bridge-volts", "5000mV", "-o", steel).returncode
        == 0
    )
    p = parameters(steel, "model")
    assert (p["youngs"], p["density"], p["patch_youngs"], p["bridge_volts"]) == (
        200e9,
        7850.0,
        66e9,
        5.0,
    )
    frf = tmp_path / "f.h5"
    units = ["--fs", "2.5kHz", "--duration", "1500ms", "--noise", "1mV", "--adc-range", "10V"]
    result = ppftool("measure", files["model"], *units, "--nperseg", "256", "-o", frf)
    assert result.returncode == 0, result.stderr
    p = parameters(frf, "measure")
    assert (p["fs"], p["duration"], p["noise"], p["adc_range_v"]) == (2500.0, 1.5, 0.001, 10.0)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["model", "--youngs", "200Hz"], "--youngs: 'Hz' is a unit of frequency, not of pressure"),
        (["model", "--density", "2.7kg"], "--density: 'kg' is a unit of mass, not of density"),
        (["measure", "--fs", "2.5ms"], "--fs: 'ms' is a unit of time, not of frequency"),
        (["measure", "--noise", "1mm"], "(takes V, mV)"),
        (["run", "--duration", "8Hz"], "--duration: 'Hz' is a unit of frequency"),
        (["discretize", "--fs", "fast"], "--fs: expected a frequency such as 2500, 2500Hz"),
    ],
)
def test_a_wrong_unit_is_refused_naming_the_option_and_its_units(ppftool, args, fragment):
    assert_one_line_error(ppftool(*args), 2, fragment)


# --- options that do not apply --------------------------------------------------------------


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--objective", "targeted"], "--objective: applies to --method optimize only"),
        (["--frequency-tolerance", "0.05"], "--frequency-tolerance: applies to --method optimize"),
        (["--zeta-target", "0.1"], "--zeta-target: applies to --method placement only"),
        (["--method", "placement", "--ratio", "1.3"], "--ratio: does not apply to --method"),
        (["--method", "placement", "--past", "0.1"], "--past: does not apply to --method"),
    ],
)
def test_design_options_of_another_method_are_refused(ppftool, files, args, fragment):
    result = ppftool("design", files["model"], "--plant", "model", "--target", "33", *args)
    assert_one_line_error(result, 2, fragment)


def test_plot_with_model_needs_a_measured_frf(ppftool, files, tmp_path):
    out = tmp_path / "x.png"
    result = ppftool("plot", files["design"], "--with-model", "-o", out)
    assert_one_line_error(result, 2, "--with-model: overlays the model on a measured FRF")
    assert "/design" in result.stderr.decode() and not out.exists()


@pytest.mark.parametrize("option", [["--window", "hann"], ["--overlap", "0.75"]])
def test_a_periodic_measurement_refuses_the_window_and_overlap(ppftool, files, option):
    result = ppftool("measure", files["model"], "--excitation", "multisine", *option)
    assert_one_line_error(result, 2, f"{option[0]}: applies to random excitation only")


# --- the progress bar -----------------------------------------------------------------------


def test_the_progress_bar_is_for_a_terminal_and_never_quiet(monkeypatch):
    from ppftool.cli import common

    monkeypatch.setattr(common.sys.stderr, "isatty", lambda: True, raising=False)
    common.reset_messages()
    assert common.Progress("run").enabled
    monkeypatch.setattr(common, "_quiet", True)
    assert not common.Progress("run").enabled
    monkeypatch.setattr(common, "_quiet", False)
    monkeypatch.setattr(common.sys.stderr, "isatty", lambda: False, raising=False)
    assert not common.Progress("run").enabled


def test_config_values_are_checked_as_strictly_as_the_command_line(ppftool, tmp_path):
    config = tmp_path / "beam.toml"
    for text, fragment in (
        ("modes = 6.5", "[model] modes: expected an integer (got 6.5)"),
        ("modes = true", "[model] modes: expected an integer (got True)"),
        ("youngs = '70GHz'", "[model] youngs: unknown unit 'GHz'"),
        ("length = [1, 2]", "[model] length: expected text"),
    ):
        config.write_text(f"[model]\n{text}\n")
        assert_one_line_error(ppftool("model", "--config", config), 2, fragment)
    config.write_text("[model]\nmodes = 6\nyoungs = '70GPa'\n")  # 6.0 is refused, as --modes 6.0 is
    assert ppftool("model", "--config", config).returncode == 0


# --- start-up -------------------------------------------------------------------------------


def test_a_command_converts_its_options_without_pydantic(tmp_path):
    # typer converts option values through pydantic, whose import is most of a command's
    # start-up; ppftool's options need none of it (a fresh interpreter: this one has it loaded)
    import subprocess
    import sys

    probe = (
        "import sys\nfrom ppftool.cli import main\n"
        "try:\n    main(sys.argv[1:])\nexcept SystemExit as stop:\n    assert not stop.code\n"
        "print(sorted(m for m in ('pydantic', 'typer._adapters') if m in sys.modules))"
    )
    argv = ["design", "--help"], ["model", "--modes", "2", "--youngs", "70GPa", "-o", "b.h5"]
    for args in argv:
        done = subprocess.run(
            [sys.executable, "-c", probe, *args], capture_output=True, cwd=tmp_path, timeout=120
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout.decode().splitlines()[-1] == "[]"


def test_design_hands_its_progress_to_the_bar(ppftool, files, monkeypatch):
    from ppftool import design

    fractions, real = [], design.design_filters

    def spy(*args, progress, **kwargs):
        return real(*args, progress=lambda f: (fractions.append(f), progress(f)), **kwargs)

    monkeypatch.setattr(design, "design_filters", spy)
    result = ppftool("design", files["model"], "--plant", "model", "--target", "33", "-o", "-")
    assert result.returncode == 0, result.stderr
    assert fractions and fractions[-1] == 1.0 and fractions == sorted(fractions)


def test_a_config_without_tables_gives_its_keys_to_the_command(ppftool, tmp_path):
    config, out = tmp_path / "flat.toml", tmp_path / "m.h5"
    config.write_text("modes = 3\nsupport-stiffness = 50\n")
    assert ppftool("model", "--config", config, "-o", out).returncode == 0
    assert parameters(out, "model")["modes"] == 3
    assert parameters(out, "model")["support_stiffness"] == 50


def test_a_byte_order_mark_is_no_error_in_a_config_or_a_disturbance_file(ppftool, files, tmp_path):
    config, out = tmp_path / "bom.toml", tmp_path / "m.h5"
    config.write_text("[model]\nmodes = 3\n", encoding="utf-8-sig")
    assert ppftool("model", "--config", config, "-o", out).returncode == 0
    assert parameters(out, "model")["modes"] == 3
    samples = tmp_path / "d.csv"  # 1 s at 2500 Hz x 8, as Excel saves a column
    samples.write_text("\n".join(["0.1"] * 20000) + "\n", encoding="utf-8-sig")
    args = ("--disturbance", f"file:{samples}", "--duration", "1", "--t-on", "0.5", "-q")
    assert ppftool("run", files["discretize"], *args, "-o", tmp_path / "r.h5").returncode == 0
