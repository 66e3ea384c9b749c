"""Benchmark of the ``run`` stage's sampled loop (issue 7).

The thesis beam (20 modes) under a three-filter PPF controller (chapter 6's 3-mode design shape:
filters at 166, 94 and 46 Hz, Tustin at the loop rate), 60 s at 17.5 kHz, the fastest rate the
thesis's transputer loop reached: 1.05 M loop steps. Rows: the compiled loop against the same
equations as a plain numpy per-step loop (timed on a shorter stretch in the same process and
scaled per step), and the whole ``simulate`` (disturbance, precompute, loop, metrics) against
real time. Not a test: nothing here asserts a time.
"""

import numpy as np
import scipy.linalg
from scipy.signal import cont2discrete
from timing import best_of, row

from ppftool.model import build_model
from ppftool.numerics.modal_sampling import disturbance_response, modal_plant, sample_modes
from ppftool.numerics.simulation import loop_input, loop_kernel, reference_loop
from ppftool.run import RunSettings, simulate
from ppftool.run_disturbances import disturbance_signal, parse_disturbance

FS = 17500.0
DURATION = 60.0
BASELINE_STEPS = 20000
# (frequency Hz, damping, share of the DC-gain stability bound) per filter, top-down as chapter 6
FILTERS = ((166.0, 0.18, 0.35), (94.0, 0.20, 0.15), (46.0, 0.20, 0.15))


def ppf_bank(dc_gain: float, fs: float):
    """Parallel Tustin PPF filters ``g w^2 / (s^2 + 2 zeta w s + w^2)``: (Ad, Bd, Cd, Dd)."""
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


def _case():
    model = build_model()
    plant = (model.A, model.B, model.C, model.D)
    dc = float(model.dc_gain()[0])
    return plant, ppf_bank(dc, FS), float(np.sign(dc))


def run() -> list[dict]:
    plant, controller, sign = _case()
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
    t_loop, _ = best_of(3, lambda: loop_kernel(full))
    t_base, _ = best_of(1, lambda: reference_loop(short))
    t_base_full = t_base * K / BASELINE_STEPS

    # the whole simulation, a sine and a random disturbance
    rows = [
        row(
            "run",
            f"loop: 20 modes + 3 filters, {K / 1e6:.2f} M steps",
            t_loop,
            f"numpy per-step loop (x{K // BASELINE_STEPS} of {BASELINE_STEPS})",
            t_base_full,
            steps_per_s=K / t_loop,
        )
    ]
    for spec in ("sine:33.2:0.3", "random:0.3"):
        run_settings = RunSettings(duration=DURATION)
        dist = [parse_disturbance(spec)]
        t_sim, result = best_of(
            2,
            lambda d=dist, s=run_settings: simulate(
                plant,
                controller,
                fs=FS,
                sign=sign,
                disturbances=d,
                settings=s,
                mode_freq_hz=build_model().freq_hz,
            ),
        )
        rows.append(
            row(
                "run",
                f"simulate {spec}, 60 s @ 17.5 kHz",
                t_sim,
                "real time (60 s)",
                DURATION,
                stable=result.stable,
            )
        )
    return rows


if __name__ == "__main__":
    for result in run():
        extra = f"  {result['steps_per_s'] / 1e6:.1f} M steps/s" if "steps_per_s" in result else ""
        print(
            f"{result['case']:<44} {result['time_s']:8.3f} s   {result['baseline']:<36} "
            f"{result['baseline_s']:8.3f} s   ratio {result['ratio']:7.1f}{extra}"
        )
