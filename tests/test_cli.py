"""The command line as a user runs it: options, exit codes and one-line errors (in-process), and
a few real subprocesses for what only a process shows: pipes, a terminal, signals, tracebacks."""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_line_error

COMMANDS = ["model", "measure", "identify", "design", "discretize", "run", "update", "show", "plot"]


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_every_command_has_help_with_an_example(ppftool, command):
    result = ppftool(*([command] if command else []), "--help")
    assert result.returncode == 0
    out = result.stdout.decode()
    assert "Usage" in out
    if command:
        assert "Example" in out


def test_model_pipes_into_show_json(ppftool):
    model = ppftool("model")
    assert model.returncode == 0 and model.stdout.startswith(b"\x89HDF")
    shown = ppftool("show", "-", "--json", stdin=model.stdout)
    assert shown.returncode == 0, shown.stderr
    data = json.loads(shown.stdout)
    assert data["stages"] == ["model"]
    modes = data["model"]["modes"]
    assert [m["n"] for m in modes] == list(range(1, 21))
    assert modes[19]["freq_hz"] == pytest.approx(3320, rel=0.005)
    assert set(modes[0]) == {"n", "freq_hz", "zeta"}
    assert len(data["model"]["zeros"]) == 20 and set(data["model"]["zeros"][0]) == {
        "freq_hz",
        "zeta",
    }
    assert data["model"]["dc_gain"] < 0
    assert data["model"]["parameters"]["modes"] == 20


def test_stage_file_records_provenance(ppftool, tmp_path):
    import h5py

    out = tmp_path / "beam.h5"
    assert ppftool("model", "--modes", "8", "--length", "1m", "-o", out).returncode == 0
    with h5py.File(out) as h5:
        attrs = h5["model"].attrs
        assert json.loads(attrs["parameters"])["length"] == 1.0
        assert list(attrs["command"])[:2] == ["ppftool", "model"]
        assert attrs["input_sha256"] == ""
        assert attrs["created"].endswith("+00:00")
        assert h5["model/A"].shape == (16, 16) and h5["model/B"].shape == (16, 2)
        assert list(h5["model"].attrs["input_names"]) == ["control_volts", "disturbance_volts"]


def test_config_file_sets_options_and_options_win(ppftool, tmp_path):
    config = tmp_path / "beam.toml"
    config.write_text('[model]\nlength = "1m"\nmodes = 6\nsupport-stiffness = 10.0\n')
    result = ppftool("model", "--config", config, "--modes", "4")
    data = json.loads(ppftool("show", "-", "--json", stdin=result.stdout).stdout)["model"]
    assert data["parameters"]["length"] == 1.0
    assert data["parameters"]["support_stiffness"] == 10.0
    assert len(data["modes"]) == 4


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--length", "-2"], "--length"),
        (["--modes", "0"], "--modes"),
        (["--length", "3parsec"], "unknown unit"),
        (["--actuator-at", "0.001"], "--actuator-at"),
        (["--modes", "many"], "--modes"),
        (["--no-such-option"], "--no-such-option"),
    ],
)
def test_bad_model_options_exit_2_with_one_line(ppftool, tmp_path, args, fragment):
    out = tmp_path / "beam.h5"
    result = ppftool("model", *args, "-o", out)
    assert_one_line_error(result, 2, fragment)
    assert not out.exists()


def test_malformed_toml_exits_2(ppftool, tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text("[model\nlength = ")
    assert_one_line_error(ppftool("model", "--config", config), 2, "--config")


def test_failed_command_keeps_the_existing_output(ppftool, tmp_path):
    out = tmp_path / "beam.h5"
    assert ppftool("model", "-o", out).returncode == 0
    before = out.read_bytes()
    assert ppftool("model", "--length", "-1", "-o", out).returncode == 2
    assert out.read_bytes() == before


@pytest.mark.parametrize(
    "content, status, fragment",
    [
        (b"", 1, "no input on stdin"),
        (b"not hdf5 at all", 1, "is not an HDF5 file"),
    ],
)
def test_bad_stdin_gives_one_line(ppftool, content, status, fragment):
    assert_one_line_error(ppftool("show", "-", stdin=content), status, fragment)


def test_truncated_input_gives_one_line(ppftool, tmp_path):
    data = ppftool("model").stdout
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 3])
    assert_one_line_error(ppftool("show", cut), 1, "truncated or damaged")


def test_debug_shows_the_traceback(ppftool):
    result = ppftool("--debug", "show", "-", stdin=b"junk")
    assert result.returncode != 0 and b"Traceback" in result.stderr
    assert b"StageFileError" in result.stderr


def test_in_process_runs_do_not_inherit_debug(ppftool):
    assert ppftool("--debug", "show", "-", stdin=b"junk").returncode == 1
    assert_one_line_error(ppftool("show", "-", stdin=b"junk"), 1, "is not an HDF5 file")


def test_stages_chain_through_real_pipes(ppftool, tmp_path):
    import shutil
    import subprocess
    import sys

    script = shutil.which("ppftool", path=str(Path(sys.executable).parent))
    ppf = script or f"{sys.executable} -m ppftool"  # the console script when installed
    chain = (
        f"set -o pipefail; {ppf} model --modes 8 | {ppf} measure --duration 60 --nperseg 16384"
        f" --quiet | {ppf} identify"
    )
    result = subprocess.run(
        ["bash", "-c", chain], capture_output=True, cwd=tmp_path, timeout=300, check=False
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(ppftool("show", "-", "--json", stdin=result.stdout).stdout)
    assert data["stages"] == ["model", "measure", "identify"]
    truth = [m["freq_hz"] for m in data["model"]["modes"]]
    for pole in data["identify"]["poles"][:3]:
        assert min(abs(f - pole["freq_hz"]) for f in truth) < 1e-3 * pole["freq_hz"]


def test_a_closed_pipe_ends_the_command_quietly(ppftool):
    import signal
    import subprocess
    import sys

    beam = ppftool("model").stdout
    reader = subprocess.Popen(
        [sys.executable, "-m", "ppftool", "show", "-"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    reader.stdout.close()  # `| head` gone before the table is written
    _, err = reader.communicate(beam, timeout=120)
    assert reader.returncode == -signal.SIGPIPE, err  # killed by the signal: no BrokenPipeError
    assert err == b""


def test_plot_draws_the_model_figure(ppftool, tmp_path):
    beam = tmp_path / "beam.h5"
    assert ppftool("model", "--modes", "10", "-o", beam).returncode == 0
    for suffix, magic in ((".png", b"\x89PNG"), (".svg", b"<?xml"), (".pdf", b"%PDF")):
        out = tmp_path / f"beam{suffix}"
        result = ppftool("plot", beam, "-o", out)
        assert result.returncode == 0, result.stderr
        assert out.read_bytes().startswith(magic)
    assert_one_line_error(ppftool("plot", beam, "-o", tmp_path / "x.gif"), 2, "--output")


def test_model_output_matches_the_library(ppftool, tmp_path):
    from ppftool.model import BeamParameters, build_model
    from ppftool.stagefile import read_stage_file

    out = tmp_path / "beam.h5"
    ppftool("model", "--support-stiffness", "50", "-o", out)
    stored = read_stage_file(str(out)).groups["model"]
    expected = build_model(BeamParameters(support_stiffness=50.0))
    np.testing.assert_array_equal(stored["A"], expected.A)
    np.testing.assert_array_equal(stored["D"], expected.D)


@pytest.mark.parametrize(
    "name", ["thesis_beam", "imperfect_clamp", "steel_strip", "thesis_measured"]
)
def test_example_configs_build_models(ppftool, name):
    config = Path(__file__).parent.parent / "examples" / f"{name}.toml"
    result = ppftool("model", "--config", config)
    assert result.returncode == 0, result.stderr
    data = json.loads(ppftool("show", "-", "--json", stdin=result.stdout).stdout)["model"]
    if name == "thesis_beam":  # the commented file is exactly the defaults
        default = json.loads(ppftool("show", "-", "--json", stdin=ppftool("model").stdout).stdout)
        expected = default["model"]["parameters"]
        assert data["parameters"].keys() == expected.keys()
        for key, value in expected.items():
            assert data["parameters"][key] == pytest.approx(value), key


def test_binary_output_to_a_terminal_is_refused(tmp_path):
    import os
    import pty
    import subprocess
    import sys

    leader, follower = pty.openpty()
    try:
        result = subprocess.run(
            [sys.executable, "-m", "ppftool", "model"],
            stdout=follower,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            timeout=60,
        )
    finally:
        os.close(follower)
        os.close(leader)
    assert result.returncode == 2
    assert result.stderr.decode().startswith("Error: --output: refusing to write")
    assert "-o FILE" in result.stderr.decode()


def test_flag_for_maps_python_names_to_the_flags_the_commands_have():
    import typer

    from ppftool.cli import FLAGS, app, flag_for

    assert flag_for("fs") == "--fs" and flag_for("zeta_f") == "--zeta-f"
    assert flag_for("targets_hz") == "--target" and flag_for("gains") == "--gain"
    assert flag_for("--sweep-fs") == "--sweep-fs"  # already a flag
    command = typer.main.get_command(app)
    flags = {o for sub in command.commands.values() for p in sub.params for o in p.opts}
    assert set(FLAGS.values()) <= flags  # no entry names a flag that does not exist


def test_parameter_errors_name_the_flag_the_user_typed(ppftool):
    result = ppftool("model", "--gauge-length", "-1mm")
    assert_one_line_error(result, 2, "Error: --gauge-length: ")
