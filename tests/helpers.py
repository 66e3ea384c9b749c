"""Assertions, small plants and the in-process command line shared by the tests."""

import contextlib
import io
import os
import subprocess
import sys
import traceback

import numpy as np

#: The three modes the thesis controls with three filters, Hz.
THREE_TARGETS_HZ = [33.0, 75.0, 133.0]


def run_cli(*args, stdin: bytes | None = None, cwd=None) -> subprocess.CompletedProcess:
    """Run ``ppftool ARGS`` in this process, as a subprocess would run it.

    ``ppftool.cli.main`` reads stdin and writes stdout and stderr through byte buffers (binary
    stage files included), with ``PPFTOOL_DEBUG`` unset; its ``SystemExit`` becomes the return
    code. Returns a ``CompletedProcess`` with ``returncode``, ``stdout`` and ``stderr`` (bytes).
    """
    from ppftool.cli import main

    argv = [str(arg) for arg in args]
    out, err = io.BytesIO(), io.BytesIO()
    streams = (
        io.TextIOWrapper(io.BytesIO(stdin or b""), encoding="utf-8"),
        io.TextIOWrapper(out, encoding="utf-8", write_through=True),
        io.TextIOWrapper(err, encoding="utf-8", write_through=True),
    )
    saved = sys.stdin, sys.stdout, sys.stderr
    debug = os.environ.pop("PPFTOOL_DEBUG", None)
    sys.stdin, sys.stdout, sys.stderr = streams
    try:
        with contextlib.chdir(cwd if cwd is not None else os.getcwd()):
            main(argv)
        status = 0
    except SystemExit as stop:
        if stop.code is None or isinstance(stop.code, int):
            status = stop.code or 0
        else:
            sys.stderr.write(f"{stop.code}\n")
            status = 1
    except BaseException:  # an uncaught exception, as the interpreter would report it
        traceback.print_exc()
        status = 1
    finally:
        for stream in streams[1:]:
            stream.flush()
        sys.stdin, sys.stdout, sys.stderr = saved
        if debug is not None:
            os.environ["PPFTOOL_DEBUG"] = debug
    return subprocess.CompletedProcess(["ppftool", *argv], status, out.getvalue(), err.getvalue())


SMALL_LOOP = (
    ("model", "--modes", "4", "-o", "m.h5"),
    ("design", "m.h5", "--plant", "model", "--target", "33", "-o", "d.h5"),
    ("discretize", "d.h5", "--fs", "2500", "-o", "z.h5"),
)
"""A four-mode beam (m.h5), its rule design on the 33 Hz mode (d.h5) and the loop at 2500 Hz
(z.h5), as :func:`run_commands` makes them."""


def run_commands(folder, *commands) -> None:
    """Run each command line (a tuple of arguments) in-process in ``folder``, in order; each
    must succeed."""
    for args in commands:
        result = run_cli(*args, cwd=folder)
        assert result.returncode == 0, (args, result.stderr.decode())


def run_subprocess(*args, stdin: bytes | None = None, cwd=None) -> subprocess.CompletedProcess:
    """Run ``python -m ppftool ARGS`` in a real subprocess (bytes out, ``PPFTOOL_DEBUG`` unset)."""
    env = {**os.environ, "PPFTOOL_DEBUG": ""}
    return subprocess.run(
        [sys.executable, "-m", "ppftool", *map(str, args)],
        input=stdin if stdin is not None else b"",
        capture_output=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


def in_matched_order(ours, theirs):
    """``theirs`` reordered to pair one to one with ``ours`` (an optimal assignment on the
    distances): two eigenvalue sets compared entry by entry, where sorting would pair a
    conjugate pair crosswise when rounding leaves their real parts unequal."""
    from scipy.optimize import linear_sum_assignment

    ours, theirs = np.asarray(ours), np.asarray(theirs)
    _, columns = linear_sum_assignment(np.abs(ours[:, None] - theirs[None, :]))
    return theirs[columns]


def assert_one_line_error(result, status, fragment):
    """The command failed with ``status`` and one ``Error: ...`` line naming ``fragment``."""
    err = result.stderr.decode()
    assert result.returncode == status, err
    assert err.startswith("Error: ") and err.count("\n") == 1, err
    assert fragment in err
    assert "Traceback" not in err


def two_mode_plant(feedthrough=0.05):
    """Collocated two-mode plant with a feedthrough, inputs [control, disturbance]."""
    w = 2 * np.pi * np.array([31.7, 73.4])
    zeta = np.array([0.0078, 0.0141])
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    C = np.zeros((1, 4))
    for k in range(2):
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[0.0, 1.0], [-(w[k] ** 2), -2 * zeta[k] * w[k]]]
        B[2 * k + 1] = [w[k] ** 2 * 0.3, w[k] ** 2 * (0.5 if k == 0 else -0.2)]
        C[0, 2 * k] = 1.0
    return A, B, C, np.array([[feedthrough, 0.02]])


def ppf_block(freq_hz, zeta, gain):
    """A PPF filter g w^2 / (s^2 + 2 zeta w s + w^2), controllable form (not the design's own)."""
    w = 2 * np.pi * freq_hz
    return (
        np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]]),
        np.array([[0.0], [1.0]]),
        np.array([[gain * w**2, 0.0]]),
        np.zeros((1, 1)),
    )
