"""Files, signals and config types on the command line (#15): every filesystem error one line
naming the user's path, symbolic links written through, Ctrl-C and SIGTERM as ``Error:
interrupted`` with no temporary file left, stale temporary files of a killed writer removed, and
``--config`` values held to the options' types.

Most run ``ppftool.cli.main`` in-process; the signal tests start real processes."""

import errno
import glob
import io
import os
import signal
import subprocess
import sys
import time

import h5py
import pytest
from helpers import SMALL_LOOP, assert_one_line_error, run_commands

from ppftool import atomic_files, stagefile


@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    """A small pipeline's files: m.h5 (4 modes), d.h5 (one filter), z.h5 (2500 Hz)."""
    folder = tmp_path_factory.mktemp("stages")
    run_commands(folder, *SMALL_LOOP)
    return {name: folder / f"{name}.h5" for name in "mdz"}


def _only(folder, *names):
    """The folder holds exactly ``names`` (no temporary file, no partial output)."""
    assert sorted(os.listdir(folder)) == sorted(names)


# --- filesystem errors ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, status, named",
    [
        (["model", "--modes", "4", "-o", "adir"], 1, "adir: is a folder, expected a file"),
        (["model", "--modes", "4", "-o", ""], 2, "--output: expected a file name (got '')"),
        (["model", "--modes", "4", "-o", "missing/x.h5"], 1, "missing/x.h5: folder "),
        (["model", "--modes", "4", "-o", "afile/x.h5"], 1, "afile/x.h5: "),
        (["model", "--modes", "4", "-o", "new/"], 1, "new/: names a folder"),
        (["model", "--config", "adir"], 2, "--config: adir is a folder"),
        (["plot", "{m}", "-o", "adir"], 1, "adir: is a folder, expected a file"),
        (["plot", "{m}", "-o", "fig.png"], 1, "fig.png: is a folder, expected a file"),
        (["plot", "{m}", "-o", "missing/x.png"], 1, "missing/x.png: folder "),
        (["plot", "{m}", "-o", ""], 2, "--output: expected a file name (got '')"),
        (["export", "{z}", "--what", "controller", "-o", "adir"], 1, "adir: is a folder"),
        (["export", "{z}", "--what", "controller", "-o", "afile/c.csv"], 1, "afile/c.csv: "),
        (["discretize", "{d}", "--fs", "2500", "--emit-c", "adir", "-o", "z.h5"], 1, "adir: "),
    ],
)
def test_a_file_that_cannot_be_written_is_one_line_naming_it(
    ppftool, stages, tmp_path, args, status, named
):
    (tmp_path / "adir").mkdir()
    (tmp_path / "fig.png").mkdir()
    (tmp_path / "afile").write_text("a file, not a folder")
    args = [str(stages[a[1]]) if a in ("{m}", "{d}", "{z}") else a for a in args]
    result = ppftool(*args, cwd=tmp_path)
    assert_one_line_error(result, status, named)
    assert ".tmp" not in result.stderr.decode()  # the user's path, never the temporary file
    _only(tmp_path, "adir", "fig.png", "afile")
    assert os.listdir(tmp_path / "adir") == []


def test_an_empty_emit_c_name_is_refused_naming_it(ppftool, stages, tmp_path):
    result = ppftool(
        "discretize", stages["d"], "--fs", "2500", "--emit-c", "", "-o", "z.h5", cwd=tmp_path
    )
    err = result.stderr.decode()
    assert result.returncode in (1, 2) and err.count("\n") == 1 and "''" in err, err
    assert "internal error" not in err and ".tmp" not in err
    _only(tmp_path)


@pytest.mark.parametrize("command", ["model", "plot"])
def test_a_read_only_folder_is_one_line_naming_the_output(
    ppftool, stages, tmp_path, monkeypatch, command
):
    # the tests run as root, whom no folder refuses: the folder's refusal is faked
    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", "/x/.out.h5.1.abcdefgh.tmp")

    monkeypatch.setattr(atomic_files.tempfile, "mkstemp", refuse)
    (tmp_path / "ro").mkdir()
    args = {
        "model": ["model", "--modes", "4", "-o", "ro/out.h5"],
        "plot": ["plot", stages["m"], "-o", "ro/out.png"],
    }[command]
    result = ppftool(*args, cwd=tmp_path)
    assert_one_line_error(result, 1, f"{args[-1]}: cannot create a file in ")
    assert "(Permission denied)" in result.stderr.decode()
    assert ".tmp" not in result.stderr.decode()
    assert os.listdir(tmp_path / "ro") == []


def test_a_full_disk_leaves_the_old_output_and_no_temporary_file(ppftool, tmp_path, monkeypatch):
    (tmp_path / "out.h5").write_bytes(b"old")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic_files.os, "fsync", full)
    result = ppftool("model", "--modes", "4", "-o", "out.h5", cwd=tmp_path)
    assert_one_line_error(result, 1, "out.h5: cannot write (No space left on device)")
    assert (tmp_path / "out.h5").read_bytes() == b"old"
    _only(tmp_path, "out.h5")


def test_a_full_disk_at_a_streamed_files_end_names_the_output(tmp_path, monkeypatch):
    from ppftool import stagefile_stream

    def full(temporary, target):
        raise OSError(errno.ENOSPC, "No space left on device", temporary)

    monkeypatch.setattr(stagefile_stream, "put_in_place", full)
    (tmp_path / "r.h5").write_bytes(b"old")
    with pytest.raises(stagefile.StageFileError) as info:
        with stagefile_stream.StageWriter(
            stagefile.new_stage_file(), "run", str(tmp_path / "r.h5")
        ) as out:
            out.append("y", [1.0, 2.0])
            out.finish({"n_steps": 2})
    assert str(info.value) == f"{tmp_path / 'r.h5'}: cannot write (No space left on device)"
    assert (tmp_path / "r.h5").read_bytes() == b"old"
    _only(tmp_path, "r.h5")


# --- symbolic links -------------------------------------------------------------------------


def test_an_output_link_is_written_through_and_kept(ppftool, tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "beam.h5").write_bytes(b"old")
    os.symlink("data/beam.h5", tmp_path / "latest.h5")
    assert ppftool("model", "--modes", "4", "-o", "latest.h5", cwd=tmp_path).returncode == 0
    assert os.readlink(tmp_path / "latest.h5") == "data/beam.h5"  # the link stays a link
    assert stagefile.read_stage_file(str(tmp_path / "data" / "beam.h5")).stages == ["model"]
    _only(tmp_path / "data", "beam.h5")


def test_a_dangling_output_link_creates_its_target(ppftool, tmp_path):
    os.symlink("new.h5", tmp_path / "link.h5")
    assert ppftool("model", "--modes", "4", "-o", "link.h5", cwd=tmp_path).returncode == 0
    assert os.path.islink(tmp_path / "link.h5")
    assert stagefile.read_stage_file(str(tmp_path / "new.h5")).stages == ["model"]
    os.symlink("nowhere/x.h5", tmp_path / "lost.h5")
    result = ppftool("model", "--modes", "4", "-o", "lost.h5", cwd=tmp_path)
    assert_one_line_error(result, 1, "lost.h5 (a link to ")
    assert "nowhere/x.h5" in result.stderr.decode()


@pytest.mark.parametrize("writer", ["model", "stream"])
def test_a_named_pipe_as_the_output_is_written_into_not_replaced(ppftool, tmp_path, writer):
    # as /dev/null is: replacing a device or a pipe with a file would break its other users
    import stat
    import threading

    from ppftool.stagefile_stream import StageWriter

    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    if writer == "model":
        assert ppftool("model", "--modes", "4", "-o", fifo, cwd=tmp_path).returncode == 0
    else:  # run's streamed writer
        with StageWriter(stagefile.new_stage_file(), "run", str(fifo)) as out:
            out.append("y", [1.0, 2.0])
            out.finish({"n_steps": 2})
    reader.join(timeout=30)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    with h5py.File(io.BytesIO(received[0]), "r") as h5:  # the whole file came through
        assert list(h5) == (["model"] if writer == "model" else ["run"])
    _only(tmp_path, "pipe.h5")


# --- stale temporary files ------------------------------------------------------------------


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", ""])
    child.wait()
    return child.pid


def test_a_killed_writers_temporary_files_are_removed_by_the_next_write(ppftool, tmp_path):
    dead = _dead_pid()
    stale = f".out.h5.{dead}.abcdefgh.tmp"
    kept = [
        ".out.h5.1.abcdefgh.tmp",  # pid 1 runs: a live writer's file
        f".other.h5.{dead}.abcdefgh.tmp",  # another output's
        ".out.h5.abcdefgh.tmp",  # no writer's pid: not ours to judge
        f"out.h5.{dead}.abcdefgh.tmp",  # not hidden: not our name
    ]
    for name in (stale, *kept):
        (tmp_path / name).write_bytes(b"partial")
    assert ppftool("model", "--modes", "4", "-o", "out.h5", cwd=tmp_path).returncode == 0
    _only(tmp_path, "out.h5", *kept)


def test_a_config_output_name_holding_a_nul_is_one_line(ppftool, tmp_path):
    (tmp_path / "c.toml").write_text('[model]\noutput = "a\\u0000b.h5"\n')
    result = ppftool("model", "--modes", "4", "--config", "c.toml", cwd=tmp_path)
    assert_one_line_error(result, 1, "a file name cannot hold a NUL character")
    _only(tmp_path, "c.toml")


def test_a_long_output_name_is_written_through_a_shorter_temporary_name(ppftool, tmp_path):
    name = "x" * 250 + ".h5"  # a name the file system takes, its temporary name would not be
    assert ppftool("model", "--modes", "4", "-o", name, cwd=tmp_path).returncode == 0
    _only(tmp_path, name)


def test_a_temporary_file_is_named_after_the_output_and_the_writers_pid(tmp_path, monkeypatch):
    seen = []
    real = atomic_files.put_in_place
    monkeypatch.setattr(atomic_files, "put_in_place", lambda t, p: (seen.append(t), real(t, p)))
    atomic_files.write_atomically(str(tmp_path / "x.h5"), b"data")
    name = os.path.basename(seen[0])
    assert name.startswith(f".x.h5.{os.getpid()}.") and name.endswith(".tmp")
    assert len(name) == len(f".x.h5.{os.getpid()}.") + 8 + len(".tmp")


# --- interruptions --------------------------------------------------------------------------


def test_ctrl_c_in_process_is_one_line_and_status_130(ppftool, tmp_path, monkeypatch):
    (tmp_path / "out.h5").write_bytes(b"old")

    def interrupt(temporary, path):
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic_files, "put_in_place", interrupt)  # during the final write
    result = ppftool("model", "--modes", "4", "-o", "out.h5", cwd=tmp_path)
    assert result.returncode == 130 and result.stderr == b"Error: interrupted\n"
    assert (tmp_path / "out.h5").read_bytes() == b"old"
    _only(tmp_path, "out.h5")


def _start_run(stages, folder):
    """A long ``run`` writing ``folder/out.h5``, returned once its temporary file exists (its
    records streaming in: the handlers are in place)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "ppftool", "run", str(stages["z"]), "--disturbance",
         "sine:33:0.3", "--duration", "3000", "-o", "out.h5"],
        cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env={**os.environ, "PPFTOOL_DEBUG": ""},
    )  # fmt: skip
    deadline = time.monotonic() + 20
    while not glob.glob(str(folder / ".out.h5.*.tmp")):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the run never started writing"
        time.sleep(0.02)
    time.sleep(0.1)
    return process


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_ends_a_run_with_one_line_and_no_temporary_file(stages, tmp_path, signum, status):
    (tmp_path / "out.h5").write_bytes(b"old")
    process = _start_run(stages, tmp_path)
    process.send_signal(signum)
    out, err = process.communicate(timeout=30)
    assert process.returncode == status, err
    assert err == b"Error: interrupted\n" and out == b""
    assert (tmp_path / "out.h5").read_bytes() == b"old"
    _only(tmp_path, "out.h5")


def test_a_killed_runs_temporary_file_goes_with_the_next_write(ppftool, stages, tmp_path):
    process = _start_run(stages, tmp_path)
    process.kill()  # SIGKILL: no handler runs, the temporary file stays
    process.communicate(timeout=30)
    assert len(glob.glob(str(tmp_path / ".out.h5.*.tmp"))) == 1
    assert ppftool("model", "--modes", "4", "-o", "out.h5", cwd=tmp_path).returncode == 0
    _only(tmp_path, "out.h5")


# --- --config values have the options' types ------------------------------------------------


@pytest.mark.parametrize(
    "command, line, fragment",
    [
        ("model", "modes = 2.5", "[model] modes: expected an integer (got 2.5)"),
        ("model", "modes = 6.0", "[model] modes: expected an integer (got 6.0)"),
        ("model", "modes = true", "[model] modes: expected an integer (got True)"),
        ("model", "modes = [4]", "[model] modes: expected an integer (got [4])"),
        ("model", "modes = {n = 4}", "[model] modes: expected an integer (got {'n': 4})"),
        ("model", "youngs = true", "[model] youngs: expected a pressure"),
        ("model", "youngs = [1, 2]", "[model] youngs: expected a pressure"),
        ("model", "length = true", "[model] length: expected text (got True)"),
        ("model", "modes = 0", "[model] modes: must be a whole number"),
        ("model", "length = -1", "[model] length: "),
        ("measure", "fs = true", "[measure] fs: expected a frequency"),
        ("measure", "seed = 1.5", "[measure] seed: expected an integer (got 1.5)"),
        ("measure", "estimator = 1", "[measure] estimator: must be one of H1, H2 (got 1)"),
        ("design", 'target = "abc"', "[design] target: expected a frequency"),
        ("design", "target = true", "[design] target: expected numbers"),
        ("show", "json = 1", "[show] json: expected true or false (got 1)"),
    ],
)
def test_a_config_value_is_refused_as_the_command_line_refuses_it(
    ppftool, stages, tmp_path, command, line, fragment
):
    config = tmp_path / "c.toml"
    config.write_text(f"[{command}]\n{line}\n")
    args = {
        "model": ["model", "-o", "out.h5"],
        "measure": ["measure", stages["m"], "-o", "out.h5"],
        "design": ["design", stages["m"], "--plant", "model", "-o", "out.h5"],
        "show": ["show", stages["m"]],
    }[command]
    result = ppftool(*args, "--config", config, cwd=tmp_path)
    assert_one_line_error(result, 2, f"Error: --config: {config}: {fragment}")
    _only(tmp_path, "c.toml")


def test_the_command_line_wins_over_a_refused_config_value(ppftool, tmp_path):
    (tmp_path / "c.toml").write_text("[model]\nmodes = 0\nlength = '37in'\n")
    result = ppftool("model", "--config", "c.toml", "--modes", "4", "-o", "out.h5", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    group = stagefile.read_stage_file(str(tmp_path / "out.h5")).groups["model"]
    assert group["freq_hz"].size == 4
