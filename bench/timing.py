"""What the benchmark scripts share: a best-of-N timer and the row ``run_all`` prints."""

import time


def best_of(repeats: int, func):
    """The shortest of ``repeats`` timed calls of ``func`` (s), and the last call's value."""
    best, value = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        value = func()
        best = min(best, time.perf_counter() - start)
    return best, value


def row(stage: str, case: str, time_s: float, baseline: str, baseline_s: float, **extra) -> dict:
    """One benchmark row: ``ratio`` is ``baseline_s / time_s`` (greater is faster)."""
    return dict(
        stage=stage,
        case=case,
        time_s=time_s,
        baseline=baseline,
        baseline_s=baseline_s,
        ratio=baseline_s / time_s,
        **extra,
    )
