"""Benchmark of how ``design --plant model`` and ``discretize`` grow with the modes (issue 16).

The thesis beam with 20, 80 and 200 modes (``model --modes N``), three filters (33, 75 and
133 Hz). Each case runs the command through ``ppftool.cli.main`` in a subprocess of its own
(``scale_case.py``), after the same command on a 6-mode beam loaded what it imports, so the time
is the command's work without its start-up; a case past ``timing.TIMEOUT_S`` is killed and shown
as ``> T``, and the larger sizes of that series are not tried. Series, in this order:

- ``design --plant model`` with the rule (the default method), the whole ratio search;
- ``design --gain ...``: the rule's filters from the smallest size given as gains (no locus
  search: the certificate, margins and whole-band report alone), the input of
- ``discretize --fs 2500``;
- ``design --method placement`` and ``--method optimize``, while the bench's time budget for
  this script (``BENCH_SCALE_BUDGET``, s, default 360) lasts.

Each row's baseline is the series' smallest size scaled by ``(n / n0)^2``: a ratio above 1 grows
slower than n^2. Each series ends with the exponent of a least-squares fit of log time on log
modes; targets: under 10 s at 200 modes, exponent at most 2.2.
"""

import json
import math
import os
import sys
import time
from pathlib import Path

from stages import folder, in_process
from timing import QUICK, TIMEOUT_S, at_most, fit_exponent, row, run_command, skipped

SIZES = (10, 20, 40) if QUICK else (20, 80, 200)
WARM_MODES = 6
TARGETS = ["--target", "33", "--target", "75", "--target", "133"]
TIME_TARGET_S = 10.0
EXPONENT_TARGET = 2.2
BUDGET_S = float(os.environ.get("BENCH_SCALE_BUDGET", 120 if QUICK else 360))


class _Budget:
    """The time this script may still spend; each case's timeout is capped by it."""

    def __init__(self, seconds: float):
        self.end = time.perf_counter() + seconds

    def timeout(self) -> float:
        return min(TIMEOUT_S, self.end - time.perf_counter())


def _case(work: Path, warm: list, timed: list, budget: _Budget) -> tuple[float | str, float]:
    """The timed command's seconds (``inf`` when killed) or why it failed; and its timeout."""
    timeout = budget.timeout()
    if timeout <= 1:
        return "bench time budget spent", timeout
    script = Path(__file__).with_name("scale_case.py")
    done = run_command(
        [sys.executable, str(script), str(work), json.dumps(warm), json.dumps(timed)],
        timeout=timeout,
    )
    if done.timed_out:
        return math.inf, timeout
    if not done.ok:
        return done.why(), timeout
    return float(done.stdout.split()[-1]), timeout


def _series(stage: str, label: str, command, work: Path, budget: _Budget) -> list[dict]:
    """Rows of one series: ``command(n)`` is the argument list at ``n`` modes."""
    rows, times, killed = [], [], False  # times: seconds, or the timeout of a killed case
    for n in SIZES:
        case = f"{label}, {n} modes"
        if killed:
            rows.append(skipped(stage, case, "a smaller size timed out"))
            continue
        result, timeout = _case(work, command(WARM_MODES), command(n), budget)
        if isinstance(result, str):
            rows.append(skipped(stage, case, result))
            break
        killed = math.isinf(result)
        times.append(timeout if killed else result)
        # the smallest size's time, scaled: none when that size itself was killed
        quadratic = times[0] * (n / SIZES[0]) ** 2 if len(times) > 1 or not killed else math.nan
        target, met = at_most(result, TIME_TARGET_S) if n == 200 else ("", None)
        rows.append(
            row(
                stage,
                case,
                result,
                f"n^2 from {SIZES[0]} modes",
                quadratic,
                target=target,
                met=met,
                timeout_s=timeout,
            )
        )
    if len(times) >= 2:
        # a killed size enters at its timeout: the exponent is then a lower bound
        exponent = fit_exponent(SIZES[: len(times)], times)
        complete = len(times) == len(SIZES) and not killed
        target, met = at_most(exponent, EXPONENT_TARGET, "")
        sizes = "/".join(map(str, SIZES[: len(times)]))
        rows.append(
            row(
                stage,
                f"{label}: exponent {sizes}",
                exponent,
                "log-log least squares" + ("" if complete else " (lower bound)"),
                math.nan,
                target=f"exponent {target.rstrip()}",
                met=met and complete,
                unit="exponent",
            )
        )
    return rows


def _fixed_gains(path: Path) -> list[str]:
    """The rule design's ratio, damping and gains as ``design`` options (no locus search)."""
    import h5py

    with h5py.File(path, "r") as f:
        parameters = json.loads(f["design"].attrs["parameters"])
        gains = f["design/filters/gain"][()]
    options = []
    for name, values in (("--ratio", parameters["ratio"]), ("--zeta-f", parameters["zeta_f"])):
        for value in values:
            options += [name, repr(float(value))]
    for gain in gains:
        options += ["--gain", repr(float(gain))]
    return options


def run() -> list[dict]:
    work = folder() / "scale"
    work.mkdir(exist_ok=True)
    for n in (WARM_MODES, *SIZES):
        in_process(["model", "--modes", n, "-o", f"m{n}.h5"], cwd=work)
    budget = _Budget(BUDGET_S)

    def design(method, prefix, *extra):
        def command(n):
            return ["design", f"m{n}.h5", "--plant", "model", *TARGETS, *method, *extra,
                    "-o", f"{prefix}{n}.h5"]  # fmt: skip

        return command

    rows = _series("design", "--plant model rule", design([], "rule"), work, budget)
    try:
        gains = _fixed_gains(work / f"rule{SIZES[0]}.h5")
    except (OSError, KeyError, ValueError) as error:  # no rule design, or not the layout read
        rows.append(skipped("design", "rule's gains (no search)", f"no rule design: {error}"))
    else:
        fixed = design(["--allow-unstable"], "fixed", *gains)
        rows += _series("design", "rule's gains (no search)", fixed, work, budget)

    def discretize(n):
        return ["discretize", f"fixed{n}.h5", "--fs", "2500", "--allow-unstable", "-o", f"z{n}.h5"]

    if (work / f"fixed{SIZES[0]}.h5").exists():
        rows += _series("discretize", "--fs 2500", discretize, work, budget)
    else:
        rows.append(skipped("discretize", "--fs 2500", "no design to discretize"))
    for method in ("placement", "optimize"):
        command = design(["--method", method], method)
        rows += _series("design", f"--method {method}", command, work, budget)
    return rows


if __name__ == "__main__":
    from run_all import print_table

    print_table(run())
