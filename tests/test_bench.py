"""The bench's helpers (bench/timing.py, bench/run_all.py) and its plain loop baseline.

No timing is asserted: these check what the bench computes from its timings (the growth
exponent, ratios, targets), that a slow case is killed at its timeout, that a subprocess's peak
memory is its own, and that the baseline loop runs the kernel's equations.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).parents[1] / "bench"


@pytest.fixture(scope="module")
def bench(request):
    """The bench folder on ``sys.path`` (its scripts import each other by name)."""
    sys.path.insert(0, str(BENCH))
    request.addfinalizer(lambda: sys.path.remove(str(BENCH)))
    import run_all
    import timing

    return timing, run_all


@pytest.mark.parametrize("exponent", [1.0, 2.0, 2.2, 4.0])
def test_fit_exponent_recovers_a_power_law(bench, exponent):
    timing, _ = bench
    sizes = [20, 80, 200]
    assert timing.fit_exponent(sizes, [0.003 * n**exponent for n in sizes]) == pytest.approx(
        exponent, rel=1e-9
    )


def test_fit_exponent_is_least_squares_and_skips_missing_times(bench):
    timing, _ = bench
    sizes, times = [20, 80, 200], [1.0, 10.0, 30.0]
    # closed form: the slope of the least-squares line through (log n, log t)
    x, y = np.log(sizes), np.log(times)
    slope = np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2)
    assert timing.fit_exponent(sizes, times) == pytest.approx(slope, rel=1e-12)
    assert timing.fit_exponent(sizes, [1.0, 16.0, math.nan]) == pytest.approx(2.0)
    assert math.isnan(timing.fit_exponent(sizes, [1.0, math.inf, math.nan]))


def test_rows_ratio_and_targets(bench):
    timing, run_all = bench
    r = timing.row("run", "case", 2.0, "plain", 10.0)
    assert r["ratio"] == pytest.approx(5.0)
    killed = timing.row("design", "200 modes", math.inf, "n^2", 4.0, timeout_s=120.0)
    assert math.isnan(killed["ratio"])
    assert "> 120" in run_all.format_row(killed)
    assert timing.at_most(0.34, 0.35) == ("<= 0.35 s", True)
    assert timing.at_most(0.36, 0.35)[1] is False
    assert timing.at_least(9.9, 10, "M steps/s") == (">= 10 M steps/s", False)
    line = run_all.format_row(timing.row("pipe", "six", 5.0, "in", 2.0, target="<= 4 s", met=False))
    assert line.endswith("<= 4 s MISSED")


def test_run_command_kills_a_slow_pipe_at_its_timeout(bench):
    timing, _ = bench
    done = timing.run_command("sleep 30 | sleep 30", timeout=0.5)
    assert done.timed_out and not done.ok and math.isinf(done.wall_s)
    assert done.why() == "timed out"
    failed = timing.run_command([sys.executable, "-c", "import sys; sys.exit('bad input')"])
    assert failed.returncode == 1 and failed.why() == "exit 1: bad input"


def test_run_command_reports_the_child_s_own_peak_memory(bench):
    timing, _ = bench
    held = np.ones(40_000_000)  # 320 MB in this process: a forked child inherits its mark
    held[::4096] = 2.0
    small = timing.run_command([sys.executable, "-c", "pass"], memory=True)
    allocate = "import numpy; a = numpy.ones(25_000_000); a[::512] = 2"
    large = timing.run_command([sys.executable, "-c", allocate], memory=True)
    assert small.max_rss_mb < 100
    assert 200 < large.max_rss_mb < 300  # 200 MB of array and the interpreter with numpy
    del held


def test_plain_loop_runs_the_kernel_s_equations(bench):
    import bench_run

    from ppftool.numerics.modal_sampling import disturbance_response, modal_plant, sample_modes
    from ppftool.numerics.simulation import loop_input, loop_kernel
    from ppftool.run import RunSettings
    from ppftool.run_disturbances import disturbance_signal, parse_disturbance

    _, plant, controller, sign = bench_run._case()
    settings = RunSettings(duration=1.0, delay=1.5)
    modal = modal_plant(plant)
    modes = sample_modes(modal, bench_run.FS, settings.delay)
    K = 3000
    w = disturbance_signal(
        [parse_disturbance("sine:33.2:0.3")], fs=bench_run.FS, oversample=8, n_samples=K
    )
    yd = disturbance_response(modal, w, bench_run.FS, 8, K)

    def arguments(bound):
        return loop_input(
            modal,
            modes,
            controller,
            sign=sign,
            disturbance_response=yd,
            noise=np.zeros(0),
            converters=settings.converters(),
            switch_on_step=500,
            divergence_bound=bound,
        )

    for bound in (settings.divergence_bound, 0.05):  # the whole run, and one that diverges
        p = arguments(bound)
        plain, kernel = bench_run.plain_loop(p), loop_kernel(p)
        assert (plain.n_steps, plain.diverged) == (kernel.n_steps, kernel.diverged)
        assert plain.n_clipped == kernel.n_clipped
        np.testing.assert_allclose(plain.y, kernel.y, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(plain.u, kernel.u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(plain.sensor, kernel.sensor, rtol=1e-9, atol=1e-12)
        assert np.abs(kernel.u).max() > 0  # the control acts
