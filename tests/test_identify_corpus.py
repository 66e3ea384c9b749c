"""``identify`` on FRFs it did not make (issue 17's Done-when), one test id per corpus case.

The corpus is :mod:`identify_corpus` (scipy simulations estimated as ``tfestimate`` does). On
each case ``identify_modes`` with its default settings must find every true mode (a pole within
1 % of it) and no spurious pole (as many pole pairs as modes), with frequency and damping errors
no worse than sdypy-EMA's LSCF handed the true frequencies
(``tests/data/identify_corpus_lscf.json``, written by ``python tests/identify_corpus.py``), or
within 2e-4 and 5 % where that is looser (alone where LSCF missed the mode); where the mode
table reports ``std_freq_hz`` and ``std_zeta``, the truth must lie within 3 of them. The drifting
mode's truth is its mean frequency: its frequency tolerances grow by the drift's span.
"""

import numpy as np
import pytest
import scipy.signal
from identify_corpus import (
    CASES,
    FOUND_WITHIN,
    corpus_case,
    fingerprint,
    frf_arguments,
    load_baselines,
)

from ppftool.errors import DataError
from ppftool.identify import identify_modes

FREQ_FLOOR = 2e-4
ZETA_FLOOR = 0.05
COVERAGE_SIGMAS = 3.0
BASELINES = load_baselines()


def _allowed(lscf_errors, floor):
    """Per mode, the looser of LSCF's error and ``floor`` (``floor`` where LSCF missed)."""
    return np.array([floor if e is None else max(abs(e), floor) for e in lscf_errors])


def _lscf_note(baseline, k) -> str:
    """What LSCF got on mode ``k``, for a failure message."""
    f_err, z_err = baseline["freq_error"][k], baseline["zeta_error"][k]
    return "LSCF missed it" if f_err is None else f"LSCF {f_err:+.1e}, {z_err:+.1%}"


def _shortfalls(case, ident, baseline) -> list[str]:
    """Every way ``ident`` falls short of the Done-when on ``case``, one line each."""
    freq, zeta = np.asarray(ident.modes.freq_hz), np.asarray(ident.modes.zeta)
    std_freq = getattr(ident.modes, "std_freq_hz", None)
    std_zeta = getattr(ident.modes, "std_zeta", None)
    problems = []
    if freq.size != case.true_freq_hz.size:
        problems.append(
            f"{freq.size} pole pairs for {case.true_freq_hz.size} modes: "
            f"{np.array2string(freq, precision=3)} Hz"
        )
    freq_allowed = np.maximum(_allowed(baseline["freq_error"], FREQ_FLOOR), case.drift)
    zeta_allowed = _allowed(baseline["zeta_error"], ZETA_FLOOR)
    for k, (f0, z0) in enumerate(zip(case.true_freq_hz, case.true_zeta)):
        if not freq.size:
            problems.append(f"mode {f0:g} Hz missed (no pole at all)")
            continue
        i = int(np.argmin(np.abs(freq - f0)))
        f_err, z_err = freq[i] / f0 - 1, zeta[i] / z0 - 1
        if abs(f_err) > FOUND_WITHIN:
            problems.append(f"mode {f0:g} Hz missed (nearest pole {freq[i]:.3f} Hz)")
            continue
        lscf = _lscf_note(baseline, k)
        if abs(f_err) > freq_allowed[k]:
            problems.append(
                f"mode {f0:g} Hz: frequency error {f_err:+.2e} "
                f"beyond {freq_allowed[k]:.1e} ({lscf})"
            )
        if abs(z_err) > zeta_allowed[k]:
            problems.append(
                f"mode {f0:g} Hz: damping error {z_err:+.1%} beyond {zeta_allowed[k]:.1%} ({lscf})"
            )
        if std_freq is not None and abs(freq[i] - f0) > (
            COVERAGE_SIGMAS * std_freq[i] + case.drift[k] * f0
        ):
            problems.append(
                f"mode {f0:g} Hz: frequency off by {freq[i] - f0:+.2e} Hz, std {std_freq[i]:.1e} Hz"
            )
        if std_zeta is not None and abs(zeta[i] - z0) > COVERAGE_SIGMAS * std_zeta[i]:
            problems.append(
                f"mode {f0:g} Hz: damping off by {zeta[i] - z0:+.2e}, std {std_zeta[i]:.1e}"
            )
    return problems


@pytest.mark.parametrize("name", CASES)
def test_identify_finds_every_mode_and_no_other_as_well_as_lscf(name):
    case = corpus_case(name)
    try:
        ident = identify_modes(**frf_arguments(case, identify_modes))
    except DataError as error:
        pytest.fail(f"{name} ({case.description}): every mode missed: {error}")
    problems = _shortfalls(case, ident, BASELINES["cases"][name])
    assert not problems, f"{name} ({case.description}):\n" + "\n".join(problems)


@pytest.mark.parametrize("name", CASES)
def test_corpus_case_is_the_plant_its_truth_and_baseline_describe(name):
    case = corpus_case(name)
    baseline = BASELINES["cases"][name]
    # the stored LSCF errors were computed on this very FRF and truth
    assert baseline["fingerprint"] == pytest.approx(fingerprint(case), rel=1e-9)
    np.testing.assert_array_equal(baseline["true_freq_hz"], case.true_freq_hz)
    np.testing.assert_array_equal(baseline["true_zeta"], case.true_zeta)

    # away from the resonances (leakage) and below fs / 20 (the FOH's sinc^2, under 1 %), the
    # estimate is the continuous plant's response within a few of its random errors: each part of
    # H1 / H - 1 has the variance (1 - g2) / (2 n g2) (Bendat & Piersol, Random Data, ch. 9),
    # whose modulus has the median 1.18 sigma (1.2-4.7 here); a 5 % error in a residue or in D
    # gives 8 to 140, except in `noisy`, whose random error hides it
    f = case.freq_hz
    clear = np.all(
        np.abs(f[:, None] - case.true_freq_hz) > 10 * case.true_zeta * case.true_freq_hz, 1
    )
    lines = clear & (f <= case.fs / 20) & (case.coherence >= 0.5)
    g2 = case.coherence[lines]
    sigma = np.sqrt((1 - g2) / (2 * case.n_averages * g2))
    deviation = np.abs(case.H[lines] / case.true_response(f[lines]) - 1) / sigma
    assert np.count_nonzero(lines) > 100 and np.median(deviation) < 6.0

    # every mode's peak stands 6 dB out of its surroundings: the "every mode found" holds
    level_db = 20 * np.log10(np.abs(case.H))
    df = f[1] - f[0]
    for f0, z0 in zip(case.true_freq_hz, case.true_zeta):
        near = np.flatnonzero(np.abs(f - f0) <= max(2 * z0 * f0, 2 * df))
        peak = near[np.argmax(level_db[near])]
        assert scipy.signal.peak_prominences(level_db, [peak])[0][0] >= 6.0, f0
