"""What the benchmark scripts share: the repeats, a best-of-N timer, commands run in a subprocess
with a timeout and their peak memory, the fitted growth exponent, and the row ``run_all`` prints.

Fairness rules every script keeps: both sides of a ratio are timed with the same number of
repeats (:data:`REPEATS`, best of), in the same process, on the same input; a precompute is timed
with the work that needs it; a side that fails or times out gives a row that says so instead of
stopping the bench.

``BENCH_QUICK=1`` runs one repeat, smaller scale sizes and shorter runs (a check that the bench
works, not numbers to quote); ``BENCH_TIMEOUT`` (s) caps each subprocess case (default 120, 30
when quick).
"""

import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

QUICK = os.environ.get("BENCH_QUICK", "") not in ("", "0")
#: timed calls on each side of every ratio (the best is kept)
REPEATS = 1 if QUICK else 3
TIMEOUT_S = float(os.environ.get("BENCH_TIMEOUT", 30 if QUICK else 120))


def best_of(repeats: int, func):
    """The shortest of ``repeats`` timed calls of ``func`` (s), and the last call's value."""
    best, value = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        value = func()
        best = min(best, time.perf_counter() - start)
    return best, value


def row(
    stage: str,
    case: str,
    time_s: float,
    baseline: str,
    baseline_s: float,
    *,
    target: str = "",
    met: bool | None = None,
    unit: str = "s",
    ratio: float | None = None,
    **extra,
) -> dict:
    """One benchmark row.

    ``ratio`` is ``baseline_s / time_s`` unless given (greater is faster); ``nan`` where either
    side is missing or infinite (timed out). ``unit`` says what ``time_s`` and ``baseline_s``
    hold when they are not seconds (``"MB"``, ``"M steps/s"``, ``"exponent"``); ``target`` is the
    issue's target as text and ``met`` whether this row reaches it (``None``: no target).
    """
    if ratio is None:
        finite = all(v is not None and math.isfinite(v) for v in (time_s, baseline_s))
        ratio = baseline_s / time_s if finite and time_s > 0 else math.nan
    return dict(
        stage=stage,
        case=case,
        time_s=time_s,
        baseline=baseline,
        baseline_s=baseline_s,
        ratio=ratio,
        target=target,
        met=met,
        unit=unit,
        **extra,
    )


def skipped(stage: str, case: str, reason: str) -> dict:
    """A row for a case that could not be run (a missing library, a failed input), with why."""
    return row(stage, case, math.nan, f"skipped: {reason}", math.nan)


def at_most(value: float, limit: float, unit: str = "s") -> tuple[str, bool]:
    """The ``target`` and ``met`` of a row whose value must not exceed ``limit``."""
    return f"<= {limit:g} {unit}", bool(value <= limit)


def at_least(value: float, limit: float, unit: str) -> tuple[str, bool]:
    """The ``target`` and ``met`` of a row whose value must reach ``limit``."""
    return f">= {limit:g} {unit}", bool(value >= limit)


def fit_exponent(sizes, times) -> float:
    """The exponent ``p`` of ``time ~ c size^p``: least squares on ``log time`` against
    ``log size`` (``nan`` with fewer than two finite positive times).

    >>> round(fit_exponent([20, 80, 200], [0.1 * n**2 for n in (20, 80, 200)]), 6)
    2.0
    """
    sizes, times = np.asarray(sizes, dtype=float), np.asarray(times, dtype=float)
    keep = np.isfinite(times) & (times > 0)
    if keep.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(sizes[keep]), np.log(times[keep]), 1)[0])


def ppftool_command() -> list[str]:
    """The installed ``ppftool`` console script beside this interpreter (as the README runs it),
    else ``python -m ppftool``."""
    script = Path(sys.executable).with_name("ppftool")
    return [str(script)] if script.exists() else [sys.executable, "-m", "ppftool"]


@dataclass(frozen=True)
class Completed:
    """A finished (or killed) subprocess: wall time, peak resident memory, status, output.

    ``wall_s`` is ``inf`` and ``timed_out`` true when it was killed at its timeout;
    ``max_rss_mb`` is the command's largest resident set, MiB (``nan`` unless asked for).
    """

    wall_s: float
    max_rss_mb: float
    returncode: int
    timed_out: bool
    stdout: str
    stderr: str

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and not self.timed_out

    def why(self) -> str:
        """Why the command did not succeed, in a few words (for a skipped row)."""
        if self.timed_out:
            return "timed out"
        last = self.stderr.strip().splitlines()[-1:] or ["no message"]
        return f"exit {self.returncode}: {last[0][:60]}"


# Runs the command and writes its peak memory (KiB) to the file argv[1]. A process started from
# this (large) bench process inherits its high-water mark through fork and exec, so its own
# ru_maxrss would report the bench's memory; started from this small interpreter it reports
# its own (floored at the wrapper's few MB).
_MEMORY_WRAPPER = """
import resource, subprocess, sys
status = subprocess.run(sys.argv[2:]).returncode
with open(sys.argv[1], "w") as f:
    f.write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
sys.exit(status if status >= 0 else 128 - status)
"""


def run_command(argv, *, timeout: float = TIMEOUT_S, cwd=None, memory: bool = False) -> Completed:
    """Run ``argv`` (a list, or a string for ``bash -o pipefail -c``) with no stdin; time it.

    The process runs in a session of its own so that a timeout kills it and every process it
    started (a pipe's stages). ``memory``: also measure its peak resident memory, through a
    small wrapper interpreter (about 20 ms more wall time).
    """
    if isinstance(argv, str):
        argv = ["bash", "-o", "pipefail", "-c", argv]
    with (
        tempfile.TemporaryFile() as out,
        tempfile.TemporaryFile() as err,
        tempfile.NamedTemporaryFile("r") as rss,
    ):
        if memory:
            argv = [sys.executable, "-c", _MEMORY_WRAPPER, rss.name, *argv]
        start = time.perf_counter()
        proc = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err, cwd=cwd, start_new_session=True
        )
        killed = threading.Event()

        def kill():
            killed.set()
            try:
                os.killpg(proc.pid, 9)
            except ProcessLookupError:
                pass

        timer = threading.Timer(timeout, kill)
        timer.start()
        try:
            proc.wait()
        finally:
            timer.cancel()
        wall = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        peak_kib = rss.read().strip() if memory else ""
        return Completed(
            wall_s=math.inf if killed.is_set() else wall,
            max_rss_mb=int(peak_kib) / 1024 if peak_kib else math.nan,  # Linux reports KiB
            returncode=proc.returncode,
            timed_out=killed.is_set(),
            stdout=out.read().decode(errors="replace"),
            stderr=err.read().decode(errors="replace"),
        )


def best_command(repeats: int, argv, **kwargs) -> Completed:
    """The fastest of ``repeats`` runs of :func:`run_command` (the first failure, if any)."""
    best = None
    for _ in range(repeats):
        done = run_command(argv, **kwargs)
        if not done.ok:
            return done
        if best is None or done.wall_s < best.wall_s:
            best = done
    return best
