"""Benchmark of ``design`` on the 20-mode thesis beam (40 states, 46 with three filters).

Cases, each against a plain route timed in the same process:

- one rule step's root locus (121 gains, branches followed by continuity on state-space
  eigenvalues) against python-control's ``root_locus_map`` on the same loop and gains, which goes
  through the characteristic polynomial; run alone the script also prints how far that
  polynomial route's poles are from the eigenvalues;
- the gain margin by march and bisection on eigenvalues against a brute-force scan of 2000 scales
  (resolution 1e-3 of the margin, where the bisection gives 1e-10);
- the optimiser's sampled disturbance -> sensor response (loop algebra on the plant's sampled
  response) against the state-space sampled loop's response on the same grid: first with the
  precompute (``SampledObjective``'s construction against the loop's own ZOH sampling of the
  plant), then one evaluation after it (both sides given the sampled plant);
- the whole ``--method optimize`` design of three filters against the ``rule`` design it starts
  from (the ratio says what the optimiser costs; one run each).

Every other side is the best of ``timing.REPEATS`` runs.
"""

import control
import numpy as np
from timing import REPEATS, best_of, row

from ppftool import design as d
from ppftool.design_optimize import SampledObjective
from ppftool.model import build_model
from ppftool.numerics import continuous_loop, discrete_loop
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.rootlocus import root_locus, stability_limit

TARGETS = [33.0, 75.0, 133.0]
RULE = dict(ratio=1.2, zeta_f=0.1)


def _plant():
    m = build_model()
    return plant_from_state_space((m.A, m.B, m.C, m.D), disturbance_input=1)


def _locus_case(plant, rule):
    """Last rule step: the 33 Hz filter's gain on the loop with the two higher filters closed."""
    closed, new = list(rule.filters[:2]), rule.filters[2].with_gain(0.0)
    loop = continuous_loop.continuous_loop(plant, closed + [new], rule.sign)
    A_base = loop.matrix(np.append(continuous_loop.filter_gains(closed), 0.0))
    E = loop.derivative([0.0, 0.0, 1.0])
    gains = np.linspace(0, rule.steps[2].stable_gain, 121)
    ours, locus = best_of(REPEATS, lambda: root_locus(A_base, E, gains))
    # the same loop for python-control: loop gain L = -K_unit(s) H(s), negative feedback with gain g
    # on L is positive feedback with g on sign * K_unit * H (sign folded into E above)
    H = loop.actuator_to_sensor(np.append(continuous_loop.filter_gains(closed), 0.0)).to_control()
    K = new.with_gain(1.0).block().to_control()
    L = -rule.sign * K * H
    base, roots = best_of(REPEATS, lambda: control.root_locus_map(L, gains).loci)
    exact = np.array([np.linalg.eigvals(A_base + g * E) for g in gains[[30, 60, 90]]])
    error = 0.0
    for eig, poly in zip(exact, roots[[30, 60, 90]]):
        # every polynomial root's distance to the nearest eigenvalue, relative to its magnitude
        dist = np.abs(poly[:, None] - eig[None, :]).min(axis=1) / np.maximum(np.abs(eig).max(), 1)
        error = max(error, float(dist.max()))
    return row(
        "design", "root locus, 46 states x 121 gains", ours, "control.root_locus_map", base
    ), error


def _margin_case(plant, rule):
    loop = continuous_loop.continuous_loop(plant, rule.filters, rule.sign)
    g = continuous_loop.filter_gains(rule.filters)
    ours, margin = best_of(REPEATS, lambda: stability_limit(lambda a: loop.matrix(a * g)))

    def scan():
        scales = np.linspace(0, 2 * margin, 2000)
        stable = [np.max(np.linalg.eigvals(loop.matrix(a * g)).real) < 0 for a in scales]
        return scales[int(np.argmin(stable))]

    base, _ = best_of(REPEATS, scan)
    return row(
        "design", "gain margin, 3 filters (bisection)", ours, "eigenvalue scan, 2000 scales", base
    )


def _objective_cases(plant, rule):
    """The optimiser's sampled response with its precompute, and one evaluation after it."""
    poles = d.select_targets(plant, TARGETS, d.DEFAULT_FS)
    filters = list(rule.filters)

    def precompute_and_evaluate():
        obj = SampledObjective(plant, rule.sign, poles, d.DEFAULT_FS, False)
        return obj, obj.response(filters)

    first, (obj, fast) = best_of(REPEATS, precompute_and_evaluate)

    def state_space(plant_d=None):
        return discrete_loop.sampled_loop(
            plant, filters, rule.sign, d.DEFAULT_FS, plant_d=plant_d
        ).frequency_response(obj.grid)

    base_first, slow = best_of(REPEATS, state_space)
    assert np.allclose(fast, slow, rtol=1e-8)
    ours, _ = best_of(REPEATS, lambda: obj.response(filters))
    base, _ = best_of(REPEATS, lambda: state_space(obj.plant_d))
    points = obj.grid.size
    return [
        row(
            "design",
            f"sampled T(f), {points} points, with precompute",
            first,
            "state-space sampled loop (own ZOH)",
            base_first,
        ),
        row(
            "design",
            f"sampled T(f), {points} points, 1 evaluation",
            ours,
            "state-space sampled loop",
            base,
        ),
    ]


def _optimize_case(plant):
    ours, result = best_of(1, lambda: d.design_filters(plant, TARGETS, method="optimize", **RULE))
    base, _ = best_of(1, lambda: d.design_filters(plant, TARGETS, **RULE))
    gain = result.objective.rule_objective_db - result.objective.objective_db
    return row("design", f"optimize 3 filters (-{gain:.1f} dB)", ours, "design --method rule", base)


def _cases():
    plant = _plant()
    rule = d.design_filters(plant, TARGETS, **RULE)
    locus_row, locus_error = _locus_case(plant, rule)
    rows = [
        locus_row,
        _margin_case(plant, rule),
        *_objective_cases(plant, rule),
        _optimize_case(plant),
    ]
    return rows, locus_error


def run() -> list[dict]:
    return _cases()[0]


def main() -> None:
    rows, locus_error = _cases()
    for r in rows:
        print(
            f"{r['case']}: {r['time_s']:.4f} s; {r['baseline']} {r['baseline_s']:.4f} s; "
            f"ratio {r['ratio']:.1f}x"
        )
    print(
        f"control.root_locus_map's roots are up to {locus_error:.1e} (relative) from the "
        "eigenvalues of the same loop"
    )


if __name__ == "__main__":
    main()
