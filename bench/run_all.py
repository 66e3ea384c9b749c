"""Run every stage's benchmark and print one table: stage, case, time, baseline, ratio.

Each ``bench/bench_<stage>.py`` defines ``run() -> list[dict]`` with keys ``stage, case, time_s,
baseline, baseline_s, ratio``; the baseline is a plain implementation timed in the same process.
"""

import importlib.util
import sys
from pathlib import Path


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> int:
    here = Path(__file__).parent
    rows = []
    for path in sorted(here.glob("bench_*.py")):
        print(f"running {path.name} ...", file=sys.stderr, flush=True)
        rows.extend(load(path).run())
    header = f"{'stage':<11} {'case':<44} {'time s':>9} {'baseline':<34} {'base s':>9} {'ratio':>8}"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['stage']:<11} {r['case']:<44} {r['time_s']:>9.4f} {r['baseline']:<34} "
            f"{r['baseline_s']:>9.4f} {r['ratio']:>8.1f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
