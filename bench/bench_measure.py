"""Benchmark of ``measure``: a 400 s random-excitation FRF test of the 20-mode thesis beam.

``measure_frf`` (exact modal simulation through the analyzer chain, then Welch H1 and coherence)
against the plain route: the same plant and the same 1 M-sample excitation record simulated with
python-control ``forced_response`` and with scipy ``lsim``, then the same Welch estimate
(scipy.signal.welch, welch, csd). The plain route simulates less (no anti-aliasing filters, no
internal rate), so the ratio is a lower bound. Both sides are the best of ``timing.REPEATS``
runs (``measure_frf``'s first call, untimed, loads its compiled kernel). Run alone
(``python bench/bench_measure.py``) it also prints the peak memory traced during
``measure_frf`` against the record's size.
"""

import tracemalloc
from dataclasses import replace

import control
import numpy as np
import scipy.signal
from timing import REPEATS, best_of, row

from ppftool.measure import MeasureSettings, measure_frf
from ppftool.model import build_model

SETTINGS = MeasureSettings(duration=400.0)  # 1 M samples at the default 2500 Hz


def _welch_h1(x, y, s: MeasureSettings):
    spectral = dict(fs=s.fs, window=s.window, nperseg=s.nperseg, noverlap=s.noverlap, detrend=False)
    _, pxx = scipy.signal.welch(x, **spectral)
    _, pyy = scipy.signal.welch(y, **spectral)
    _, pxy = scipy.signal.csd(x, y, **spectral)
    return pxy / pxx, np.abs(pxy) ** 2 / pxx / pyy


def _cases():
    model = build_model()
    A, B, C, D = model.A, model.B[:, :1], model.C, model.D[:, :1]
    measure_frf((A, B, C, D), SETTINGS)  # loads the compiled kernel
    ours, _ = best_of(REPEATS, lambda: measure_frf((A, B, C, D), SETTINGS))
    record = measure_frf((A, B, C, D), replace(SETTINGS, save_time=True))
    x = record.x
    t = np.arange(x.size) / SETTINGS.fs
    plant = control.ss(A, B, C, D)

    def with_control():
        y = control.forced_response(plant, t, x).outputs
        _welch_h1(x, y, SETTINGS)

    def with_lsim():
        _, y, _ = scipy.signal.lsim((A, B, C, D), x, t)
        _welch_h1(x, y, SETTINGS)

    case = f"20-mode beam, {x.size / 1e6:g} M samples, H1 + coherence"
    rows = []
    for name, func in (
        ("control.forced_response + welch", with_control),
        ("scipy.signal.lsim + welch", with_lsim),
    ):
        baseline, _ = best_of(REPEATS, func)
        rows.append(row("measure", case, ours, name, baseline))
    return rows, (A, B, C, D), x.size


def run() -> list[dict]:
    return _cases()[0]


def main() -> None:
    rows, plant, samples = _cases()
    for r in rows:
        print(
            f"{r['case']}: measure_frf {r['time_s']:.3f} s; {r['baseline']} "
            f"{r['baseline_s']:.2f} s; ratio {r['ratio']:.1f}x"
        )
    tracemalloc.start()
    measure_frf(plant, SETTINGS)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(
        f"peak traced memory {peak / 1e6:.0f} MB = {peak / (8 * samples):.1f} x the record "
        f"({8 * samples / 1e6:.0f} MB of float64)"
    )


if __name__ == "__main__":
    main()
