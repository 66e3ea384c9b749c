"""Benchmark of ``run``: the compiled loop, the whole simulation, and the command on long runs.

The thesis beam (20 modes) under a three-filter PPF controller (chapter 6's 3-mode design shape:
filters at 166, 94 and 46 Hz, Tustin at the loop rate), 60 s at 17.5 kHz, the fastest rate the
thesis's transputer loop reached: 1.05 M loop steps. Rows, each side the best of
``timing.REPEATS`` runs:

- the compiled loop against the same equations as a plain numpy per-step loop
  (:func:`plain_loop`: one state vector, one matrix-vector product a step, as one would write
  it by hand; ``reference_loop``, the test oracle, is written for reading, not speed), run on the
  first ``BASELINE_STEPS`` steps, checked equal to the kernel there, and scaled per step;
- the whole ``simulate`` (disturbance, precompute, loop, metrics), a sine and a random
  disturbance, against python-control's ``forced_response`` of the same sampled closed loop:
  the plant ZOH-sampled at the loop rate (``c2d`` and ``feedback`` timed with it), the same
  controller, the same disturbance samples. The baseline has no converters, delay, switch-on or
  metrics and reads the disturbance once per step (``simulate`` 8 times), so its ratio is a
  lower bound;
- ``ppftool run`` at 17.5 kHz on a design of the thesis beam (``design --plant model``, three
  targets, ``discretize --fs 17500``) in a subprocess, 60 s and 600 s: the 600 s run's peak
  resident memory (target 300 MB; the 60 s run's beside it), its wall time beside the compiled
  loop's time for the same steps, and the command's marginal rate (the steps between the two
  runs over the difference of their wall times) beside the loop's own (target 10 M steps/s).

Not a test: nothing here asserts a time.
"""

import math

import numpy as np
from timing import (
    QUICK,
    REPEATS,
    TIMEOUT_S,
    at_least,
    at_most,
    best_command,
    best_of,
    ppftool_command,
    row,
    skipped,
)

from ppftool.model import build_model
from ppftool.numerics.modal_sampling import disturbance_response, modal_plant, sample_modes
from ppftool.numerics.simulation import LoopInput, LoopOutput, loop_input, loop_kernel
from ppftool.run import RunSettings, simulate
from ppftool.run_disturbances import disturbance_signal, parse_disturbance

FS = 17500.0
DURATION = 60.0
BASELINE_STEPS = 20000
#: the command's two run lengths, s, for its marginal rate
LONG_RUNS = (6.0, 60.0) if QUICK else (60.0, 600.0)
MEMORY_TARGET_MB = 300.0
RUN_TIMEOUT_S = max(TIMEOUT_S, 300.0)  # a guard against a hang, not a target
RATE_TARGET = 10.0  # M steps/s
# (frequency Hz, damping, share of the DC-gain stability bound) per filter, top-down as chapter 6
FILTERS = ((166.0, 0.18, 0.35), (94.0, 0.20, 0.15), (46.0, 0.20, 0.15))


def ppf_bank(dc_gain: float, fs: float):
    """Parallel Tustin PPF filters ``g w^2 / (s^2 + 2 zeta w s + w^2)``: (Ad, Bd, Cd, Dd)."""
    import scipy.linalg
    from scipy.signal import cont2discrete

    parts = []
    for f, zeta, share in FILTERS:
        w = 2 * np.pi * f
        g = share / abs(dc_gain)
        cont = tuple(
            np.array(m)
            for m in (
                [[0.0, 1.0], [-(w**2), -2 * zeta * w]],
                [[0.0], [g * w**2]],
                [[1.0, 0.0]],
                [[0.0]],
            )
        )
        parts.append(cont2discrete(cont, 1.0 / fs, method="bilinear")[:4])
    return (
        scipy.linalg.block_diag(*[p[0] for p in parts]),
        np.vstack([p[1] for p in parts]),
        np.hstack([p[2] for p in parts]),
        sum(p[3] for p in parts),
    )


def plain_loop(p: LoopInput) -> LoopOutput:
    """The kernel's equations (``reference_loop``'s list) as a plain numpy state-space loop.

    One real vector ``W = [Re z, Im z, x, u[k-m-1], u[k-m], yc]`` (modal states, controller
    state, then the step's inputs: the held control before and after the delay's fraction, the
    controller's reading) and one matrix ``G``, so that a step is two dot products, one
    matrix-vector product ``W[:n] = G W`` and the scalar logic in Python floats. The control
    record is padded with the ``m + 1`` zeros before the first step, so that ``u[k - m - 1]``
    is an index, not a test.
    """
    c = p.converters
    nm, nc = p.phi_re.size, p.Bd.size
    n = 2 * nm + nc
    G = np.zeros((n, n + 3))
    G[:nm, :nm], G[:nm, nm : 2 * nm] = np.diag(p.phi_re), -np.diag(p.phi_im)
    G[nm : 2 * nm, :nm], G[nm : 2 * nm, nm : 2 * nm] = np.diag(p.phi_im), np.diag(p.phi_re)
    G[2 * nm : n, 2 * nm : n] = p.Ad
    G[:nm, n], G[nm : 2 * nm, n] = p.gamma_a_re, p.gamma_a_im
    G[:nm, n + 1], G[nm : 2 * nm, n + 1] = p.gamma_b_re, p.gamma_b_im
    G[2 * nm : n, n + 2] = p.Bd
    sensor_row, control_row = np.zeros(n + 3), np.zeros(n + 3)
    sensor_row[:nm] = 1.0
    control_row[2 * nm : n] = p.Cd
    m, yd, noise = int(p.delay_whole), p.disturbance_response.tolist(), p.noise
    K = len(yd)
    y_out, sensor_out, u_pad = np.zeros(K), np.zeros(K), np.zeros(K + m + 1)
    W = np.zeros(n + 3)
    du, dc, Dd, sign = p.d_control, p.feedthrough_compensation, p.Dd, p.sign
    bound, k_on, sat = p.divergence_bound, p.switch_on_step, c.saturation
    n_sat = 0
    for k in range(K):
        ua = u_pad[k]  # u[k - m - 1]
        ytrue = yd[k] + sensor_row.dot(W) + du * ua
        ym = ytrue + noise[k] if noise.size else ytrue
        if c.adc_step > 0:
            ym = min(max(math.floor(ym / c.adc_step + 0.5), c.adc_lo), c.adc_hi) * c.adc_step
        yc = ym - dc * ua
        v = sign * (control_row.dot(W) + Dd * yc)
        diverged = not (abs(ytrue) <= bound and abs(v) <= bound)
        if k < k_on:
            v = 0.0
        clipped = abs(v) > sat
        v = min(max(v, -sat), sat)
        if c.dac_scale > 0:
            code = math.floor(c.dac_scale * v + c.dac_offset + 0.5)
            clipped = clipped or not 0.0 <= code <= c.dac_max
            v = (min(max(code, 0.0), c.dac_max) - c.dac_offset) / c.dac_scale
        n_sat += clipped
        y_out[k], u_pad[k + m + 1], sensor_out[k] = ym, v, ytrue
        if diverged:
            done = k + 1
            u_done = u_pad[m + 1 : m + 1 + done]
            return LoopOutput(y_out[:done], u_done, sensor_out[:done], done, n_sat, True)
        W[n], W[n + 1], W[n + 2] = ua, u_pad[k + 1], yc  # u_pad[k + 1] = u[k - m]
        W[:n] = G.dot(W)
    return LoopOutput(y_out, u_pad[m + 1 :], sensor_out, K, n_sat, False)


def _closed_loop_response(plant, controller, sign: float, w: np.ndarray) -> np.ndarray:
    """python-control's route: ZOH plant, positive feedback through ``sign K``, forced_response."""
    import control

    dt = 1.0 / FS
    plant_d = control.c2d(control.ss(*plant), dt, method="zoh")
    Ad, Bd, Cd, Dd = controller
    # the sensor to [control, disturbance] feedback: u = sign K y, nothing into the disturbance
    to_inputs = control.ss(
        Ad, Bd, sign * np.vstack([Cd, 0 * Cd]), sign * np.vstack([Dd, 0 * Dd]), dt
    )
    closed = control.feedback(plant_d, to_inputs, sign=1)
    inputs = np.vstack([np.zeros_like(w), w])
    return control.forced_response(closed, T=np.arange(w.size) * dt, U=inputs).outputs


def _case():
    model = build_model()
    plant = (model.A, model.B, model.C, model.D)
    dc = float(model.dc_gain()[0])
    return model, plant, ppf_bank(dc, FS), float(np.sign(dc))


def _loop_rows(plant, controller, sign):
    settings = RunSettings(duration=DURATION)
    K = int(round(DURATION * FS))
    disturbances = [parse_disturbance("sine:33.2:0.3")]

    # the loop alone, on the precomputed disturbance response
    modal = modal_plant(plant)
    modes = sample_modes(modal, FS, settings.delay)
    w = disturbance_signal(disturbances, fs=FS, oversample=settings.oversample, n_samples=K)
    yd = disturbance_response(modal, w, FS, settings.oversample, K)
    k_on = int(round(settings.t_on * FS))

    def arguments(n):
        return loop_input(
            modal,
            modes,
            controller,
            sign=sign,
            disturbance_response=yd[:n],
            noise=np.zeros(0),
            converters=settings.converters(),
            switch_on_step=min(k_on, n),
            divergence_bound=settings.divergence_bound,
        )

    loop_kernel(arguments(1000))  # compile or load from the cache
    full, short = arguments(K), arguments(BASELINE_STEPS)
    t_loop, _ = best_of(REPEATS, lambda: loop_kernel(full))
    t_plain, plain = best_of(REPEATS, lambda: plain_loop(short))
    compiled = loop_kernel(short)
    assert np.allclose(plain.y, compiled.y, rtol=1e-9, atol=1e-12)
    assert np.allclose(plain.u, compiled.u, rtol=1e-9, atol=1e-12)
    return K / t_loop, row(
        "run",
        f"loop: 20 modes + 3 filters, {K / 1e6:.2f} M steps",
        t_loop,
        f"plain numpy loop (x{K // BASELINE_STEPS} of {BASELINE_STEPS})",
        t_plain * K / BASELINE_STEPS,
        steps_per_s=K / t_loop,
        baseline_us_per_step=t_plain / BASELINE_STEPS * 1e6,
    )


def _simulate_rows(model, plant, controller, sign):
    rows = []
    K = int(round(DURATION * FS))
    oversample = RunSettings().oversample
    for spec in ("sine:33.2:0.3", "random:0.3"):
        case = f"simulate {spec}, 60 s @ 17.5 kHz"
        dist = [parse_disturbance(spec)]
        try:
            t_sim, result = best_of(
                REPEATS,
                lambda d=dist: simulate(
                    plant,
                    controller,
                    fs=FS,
                    sign=sign,
                    disturbances=d,
                    settings=RunSettings(duration=DURATION),
                    mode_freq_hz=model.freq_hz,
                ),
            )
            # the same signal at the loop steps (the fine one, every oversample-th point)
            fine = disturbance_signal(dist, fs=FS, oversample=oversample, n_samples=K)
            w = fine[::oversample][:K]
            t_base, _ = best_of(
                REPEATS, lambda w=w: _closed_loop_response(plant, controller, sign, w)
            )
        except Exception as error:  # a changed API must not stop the other rows
            rows.append(skipped("run", case, f"{type(error).__name__}: {error}"[:70]))
            continue
        baseline = "control c2d+feedback+forced_response"
        rows.append(row("run", case, t_sim, baseline, t_base, stable=result.stable))
    return rows


def _long_rows(loop_rate: float) -> list[dict]:
    """``ppftool run`` at 17.5 kHz for the two LONG_RUNS in a subprocess: memory, wall, rate."""
    from stages import folder, in_process

    work = folder() / "long"
    work.mkdir(exist_ok=True)
    short, long = LONG_RUNS
    case = f"ppftool run {long:g} s @ 17.5 kHz"
    try:
        in_process(["model", "-o", "beam.h5"], cwd=work)
        targets = ["--target", "33", "--target", "75", "--target", "133"]
        in_process(["design", "beam.h5", "--plant", "model", *targets, "-o", "d.h5"], cwd=work)
        in_process(["discretize", "d.h5", "--fs", f"{FS:g}", "-o", "z.h5"], cwd=work)
        # compiles the loop (or loads it) into the cache the subprocesses read
        sine = ["--disturbance", "sine:33.2:0.3"]
        in_process(["run", "z.h5", *sine, "--duration", "3", "-o", "run.h5"], cwd=work)
    except RuntimeError as error:
        return [skipped("run", case, str(error)[:70])]
    runs = {}
    for duration in LONG_RUNS:
        argv = [*ppftool_command(), "run", "z.h5", *sine, "--duration", f"{duration:g}"]
        argv += ["-o", "run.h5"]
        done = best_command(REPEATS, argv, cwd=work, memory=True, timeout=RUN_TIMEOUT_S)
        if not done.ok:
            why = f"timed out at {RUN_TIMEOUT_S:.0f} s" if done.timed_out else done.why()
            return [skipped("run", f"ppftool run {duration:g} s @ 17.5 kHz", why)]
        runs[duration] = done
    steps = {d: round(d * FS) for d in LONG_RUNS}
    memory = runs[long].max_rss_mb
    target, met = at_most(memory, MEMORY_TARGET_MB, "MB")
    rate = (steps[long] - steps[short]) / (runs[long].wall_s - runs[short].wall_s) / 1e6
    rate_target, rate_met = at_least(rate, RATE_TARGET, "M steps/s")
    return [
        row(
            "run",
            f"{case}: peak memory",
            memory,
            f"the {short:g} s run's",
            runs[short].max_rss_mb,
            target=target,
            met=met,
            unit="MB",
            ratio=math.nan,
        ),
        row(
            "run",
            f"{case}: wall",
            runs[long].wall_s,
            "compiled loop alone, same steps",
            steps[long] / loop_rate,
        ),
        row(
            "run",
            f"ppftool run: marginal rate {short:g} -> {long:g} s",
            rate,
            "compiled loop alone",
            loop_rate / 1e6,
            target=rate_target,
            met=rate_met,
            unit="M steps/s",
            ratio=rate / (loop_rate / 1e6),
        ),
    ]


def run() -> list[dict]:
    model, plant, controller, sign = _case()
    loop_rate, loop_row = _loop_rows(plant, controller, sign)
    return [loop_row, *_simulate_rows(model, plant, controller, sign), *_long_rows(loop_rate)]


if __name__ == "__main__":
    from run_all import print_table

    print_table(run())
