"""ppftool's command line run in this process, and the folder the command-line rows work in.

:func:`in_process` is the warm side of the command-line rows: the same argument list the
subprocess side runs, through ``ppftool.cli.main`` in this process (imports and compiled kernels
already loaded after the first call), stdout and stderr discarded. :func:`folder` is a temporary
folder, removed when the process exits, where the stage files of those rows are written.
"""

import atexit
import contextlib
import functools
import io
import shutil
import sys
import tempfile
import time
from pathlib import Path


@functools.cache
def folder() -> Path:
    """This process's scratch folder for stage files (removed at exit)."""
    path = Path(tempfile.mkdtemp(prefix="ppftool-bench-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def in_process(args, cwd=None) -> float:
    """Run ``ppftool ARGS`` through ``ppftool.cli.main`` in this process; its wall time, s.

    Raises ``RuntimeError`` with the command's last stderr line when it exits non-zero.
    """
    from ppftool.cli import main

    argv = [str(a) for a in args]
    out = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")
    err = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", write_through=True)
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = out, err
    start = time.perf_counter()
    try:
        with contextlib.chdir(cwd or folder()):
            main(argv)
        status = 0
    except SystemExit as stop:
        status = stop.code if isinstance(stop.code, int) else int(stop.code is not None)
    finally:
        wall = time.perf_counter() - start
        sys.stdout, sys.stderr = saved
    if status:
        last = (err.buffer.getvalue().decode(errors="replace").strip().splitlines() or ["?"])[-1]
        raise RuntimeError(f"ppftool {argv[0]}: exit {status}: {last}")
    return wall
