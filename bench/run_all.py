"""Run every stage's benchmark and print one table: stage, case, time, baseline, ratio, target.

Each ``bench/bench_<name>.py`` defines ``run() -> list[dict]`` of rows made by
:func:`timing.row` (keys ``stage, case, time_s, baseline, baseline_s, ratio, target, met,
unit``); the baseline is a plain implementation of the same work timed in the same process with
the same repeats. A script that fails gives one row saying so, and the others still run; the
table ends with the issue's targets missed. ``BENCH_ONLY=startup,scale`` runs only those
scripts. The exit status is 0 whatever the numbers: the bench reports, it does not judge.
"""

import importlib.util
import math
import os
import sys
import time
from pathlib import Path

from timing import skipped

#: the scripts' order in the table (others follow, sorted)
ORDER = ("startup", "measure", "identify", "design", "scale", "run")


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _scripts(here: Path) -> list[Path]:
    found = {p.stem.removeprefix("bench_"): p for p in here.glob("bench_*.py")}
    names = [n for n in ORDER if n in found] + sorted(set(found) - set(ORDER))
    only = [n for n in os.environ.get("BENCH_ONLY", "").split(",") if n]
    return [found[n] for n in names if not only or n in only]


def _value(value: float, unit: str, timeout_s: float | None = None) -> str:
    """A time or other value as the table shows it (``> T`` for a timed-out case)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if math.isinf(value):
        return f"> {timeout_s:.0f}" if timeout_s else "> limit"
    if unit == "s":
        return f"{value:.4f}" if value < 10 else f"{value:.2f}"
    if unit == "exponent":
        return f"n^{value:.2f}"
    return f"{value:.1f} {unit}"


def format_row(r: dict) -> str:
    unit, timeout = r.get("unit", "s"), r.get("timeout_s")
    ratio = "-" if math.isnan(r["ratio"]) else f"{r['ratio']:.2f}"
    mark = {True: "ok", False: "MISSED", None: ""}[r.get("met")]
    return (
        f"{r['stage']:<10} {r['case']:<44} {_value(r['time_s'], unit, timeout):>11} "
        f"{r['baseline']:<36} {_value(r['baseline_s'], unit):>11} {ratio:>7}  "
        f"{r.get('target', '')} {mark}".rstrip()
    )


def print_table(rows: list[dict]) -> None:
    header = (
        f"{'stage':<10} {'case':<44} {'time s':>11} {'baseline':<36} {'base s':>11} "
        f"{'ratio':>7}  target"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(format_row(r))
    missed = [r for r in rows if r.get("met") is False]
    met = sum(r.get("met") is True for r in rows)
    print(f"\nissue targets: {met} met, {len(missed)} missed")
    for r in missed:
        print(f"  missed: {r['stage']} {r['case']}: {r['target']}")


def main() -> int:
    here = Path(__file__).parent
    rows = []
    start = time.perf_counter()
    for path in _scripts(here):
        print(f"running {path.name} ...", file=sys.stderr, flush=True)
        try:
            rows.extend(load(path).run())
        except Exception as error:  # one broken script must not hide the others' rows
            reason = f"failed: {type(error).__name__}: {error}"
            rows.append(skipped(path.stem, "(whole script)", reason[:80]))
            print(f"{path.name}: {reason}", file=sys.stderr)
    print_table(rows)
    print(f"bench: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
