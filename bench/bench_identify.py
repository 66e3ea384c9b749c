"""Benchmark of ``identify``: the default FRF (thesis beam, default ``measure`` settings).

``identify_modes`` (peeling band by band, then the global refinement) against the plain route an
``invfreqs`` user would take without peeling: one Sanathanan-Koerner rational fit
(:func:`ppftool.numerics.ratfit.fit_rational`, the same code the bands use) of the whole band at
once, of the order the peeling found (2N over 2N for N modes), on the same lines with the same
coherence weights. The baseline is given its model order, which it could not find by itself;
its pole errors are printed beside the timing when the script runs alone.

A second row: the identify corpus's issue case (``coarse`` in ``tests/identify_corpus.py``: an FRF
made by scipy as an analyzer makes it, 2-3 lines per half-power band) against sdypy-EMA's LSCF
(order 100, handed the true frequencies) and LSFD, the baseline of
``tests/data/identify_corpus_lscf.json``. The row is left out where sdypy-EMA is not installed.
"""

import importlib.util
from pathlib import Path

import numpy as np
from run_all import load
from timing import best_of, row

from ppftool.identify import IdentifySettings, identify_modes
from ppftool.measure import MeasureSettings, measure_frf
from ppftool.model import build_model
from ppftool.numerics.ratfit import fit_rational
from ppftool.numerics.statespace import pole_frequency_damping


def _default_frf():
    model = build_model()
    frf = measure_frf(model.system.select(inputs=["control"]), MeasureSettings())
    return model, frf


def _cases():
    model, frf = _default_frf()
    settings = IdentifySettings()
    ours, ident = best_of(3, lambda: identify_modes(frf.freq_hz, frf.H, frf.coherence, settings))
    band = (frf.freq_hz >= ident.fmin) & (frf.freq_hz <= ident.fmax)
    g2 = frf.coherence[band]
    weights = g2 / np.maximum(1 - g2, 1e-4) / np.abs(frf.H[band]) ** 2
    order = 2 * ident.poles.size

    def global_fit():
        return fit_rational(2 * np.pi * frf.freq_hz[band], frf.H[band], weights, order, order)

    baseline, fit = best_of(1, global_fit)
    case = f"thesis beam, {frf.freq_hz.size} lines, {ident.poles.size} modes"
    result = row("identify", case, ours, f"one global SK fit, order {order}/{order}", baseline)
    return [result], (model, ident, fit)


def _have_sdypy_ema() -> bool:
    try:
        return importlib.util.find_spec("sdypy.EMA") is not None
    except ModuleNotFoundError:  # no sdypy namespace at all
        return False


def _corpus_cases():
    """The ``coarse`` corpus case: ``identify_modes`` against sdypy-EMA LSCF + LSFD."""
    if not _have_sdypy_ema():
        return [], None
    corpus = load(Path(__file__).parents[1] / "tests" / "identify_corpus.py")
    case = corpus.corpus_case("coarse")
    arguments = corpus.frf_arguments(case, identify_modes)
    ours, ident = best_of(3, lambda: identify_modes(**arguments))
    theirs, lscf = best_of(1, lambda: corpus.lscf_lsfd(case))
    order = corpus.LSCF_SETTINGS["pol_order_high"]
    result = row(
        "identify",
        f"corpus coarse, {case.freq_hz.size} lines, {case.true_freq_hz.size} modes",
        ours,
        f"sdypy-EMA LSCF+LSFD, order {order}",
        theirs,
    )
    return [result], (case, ident, lscf)


def _nearest_errors(reference_hz, poles):
    """For each reference frequency, the relative distance to the nearest pole's frequency."""
    freq, _ = pole_frequency_damping(poles[poles.imag > 0])
    return np.array([np.min(np.abs(freq / f - 1)) for f in reference_hz])


def run() -> list[dict]:
    rows, _ = _cases()
    corpus_rows, _ = _corpus_cases()
    return rows + corpus_rows


if __name__ == "__main__":
    rows, (model, ident, fit) = _cases()
    corpus_rows, corpus_result = _corpus_cases()
    for r in rows + corpus_rows:
        print(
            f"{r['stage']}: {r['case']}: {r['time_s']:.3f} s; {r['baseline']}: "
            f"{r['baseline_s']:.3f} s; ratio {r['ratio']:.1f}"
        )
    true_hz = model.freq_hz[[np.argmin(np.abs(model.freq_hz - f)) for f in ident.modes.freq_hz]]
    ours = _nearest_errors(true_hz, ident.poles)
    theirs = _nearest_errors(true_hz, fit.poles)
    print(f"modes found: {np.array2string(true_hz, precision=1)} Hz")
    print(f"identify, pole frequency errors:   {np.array2string(ours, precision=1)}")
    print(f"global fit, pole frequency errors: {np.array2string(theirs, precision=1)}")
    if corpus_result is not None:
        case, ident, lscf = corpus_result
        nearest = [np.argmin(np.abs(ident.modes.freq_hz - f)) for f in case.true_freq_hz]
        print(f"corpus coarse, true modes: {np.array2string(case.true_freq_hz, precision=1)} Hz")
        for label, f, z in (
            ("identify", ident.modes.freq_hz[nearest], ident.modes.zeta[nearest]),
            ("LSCF (0: missed)", lscf.freq_hz, lscf.zeta),
        ):
            f_err = np.array2string(f / case.true_freq_hz - 1, precision=1)
            z_err = np.array2string(z / case.true_zeta - 1, precision=2)
            print(f"{label}: frequency errors {f_err}, damping errors {z_err}")
