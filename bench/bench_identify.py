"""Benchmark of ``identify`` against sdypy-EMA's LSCF + LSFD, the route a modal analyst takes.

Two rows, each side the best of ``timing.REPEATS`` runs on the same FRF:

- the default FRF (thesis beam, default ``measure`` settings): ``identify_modes`` (peeling band
  by band, then the global refinement) against sdypy-EMA's LSCF at order 60 (as issue 16
  measured it) on the same band, its poles picked nearest the beam's true frequencies in the
  band (``select_closest_poles``: the baseline is handed what it could not find alone), then
  its LSFD modal constants;
- the identify corpus's issue case (``coarse`` in ``tests/identify_corpus.py``: an FRF made by
  scipy as an analyzer makes it, 2-3 lines per half-power band) against the corpus's own
  baseline, ``identify_corpus.lscf_lsfd`` (order 100, handed the true frequencies, LSFD).

The rows are skipped where sdypy-EMA is not installed (``make bench`` installs it from
``bench/requirements.txt``). Run alone, the script also prints both sides' frequency errors.
"""

import contextlib
import importlib.util
import io
import warnings
from pathlib import Path

import numpy as np
from run_all import load
from timing import REPEATS, best_of, row, skipped

from ppftool.identify import IdentifySettings, identify_modes
from ppftool.measure import MeasureSettings, measure_frf
from ppftool.model import build_model
from ppftool.numerics.statespace import pole_frequency_damping

LSCF_ORDER = 60


def _default_frf():
    model = build_model()
    frf = measure_frf(model.system.select(inputs=["control"]), MeasureSettings())
    return model, frf


def lscf_lsfd(freq_hz, H, pick_hz, order: int):
    """sdypy-EMA's LSCF on ``H`` over ``freq_hz`` (order ``order``), poles picked nearest
    ``pick_hz`` (those it has a stable pole near), then LSFD's constants.

    Returns each ``pick_hz``'s frequency (Hz) and damping ratio, 0 where LSCF had no pole.
    """
    from sdypy.EMA import Model

    model = Model(
        frf=H[None],
        freq=freq_hz,
        lower=freq_hz[0],
        upper=freq_hz[-1],
        pol_order_high=order,
        frf_form="receptance",
    )
    # its stabilisation check draws a tqdm bar on stderr and warns on the poles it rejects
    with contextlib.redirect_stderr(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.get_poles(show_progress=False)
        model.select_closest_poles(pick_hz)
        found = np.asarray(model.nat_freq) > 0  # 0: no stable pole near that frequency
        if not found.all():  # as one picks on the stabilisation chart: the poles it has
            model.select_closest_poles(np.asarray(pick_hz)[found])
        model.get_constants(method="lsfd")
    freq_hz, zeta = np.zeros(found.size), np.zeros(found.size)
    freq_hz[found], zeta[found] = model.nat_freq, model.nat_xi
    return freq_hz, zeta


def _cases():
    model, frf = _default_frf()
    settings = IdentifySettings()
    ours, ident = best_of(
        REPEATS, lambda: identify_modes(frf.freq_hz, frf.H, frf.coherence, settings)
    )
    case = f"thesis beam, {frf.freq_hz.size} lines, {ident.poles.size} modes"
    if not _have_sdypy_ema():
        return [skipped("identify", case, "sdypy-EMA not installed")], None
    band = (frf.freq_hz >= ident.fmin) & (frf.freq_hz <= ident.fmax)
    true_hz = model.freq_hz[(model.freq_hz >= ident.fmin) & (model.freq_hz <= ident.fmax)]
    theirs, lscf = best_of(
        REPEATS, lambda: lscf_lsfd(frf.freq_hz[band], frf.H[band], true_hz, LSCF_ORDER)
    )
    result = row("identify", case, ours, f"sdypy-EMA LSCF+LSFD, order {LSCF_ORDER}", theirs)
    return [result], (true_hz, ident, lscf)


def _have_sdypy_ema() -> bool:
    try:
        return importlib.util.find_spec("sdypy.EMA") is not None
    except ModuleNotFoundError:  # no sdypy namespace at all
        return False


def _corpus_cases():
    """The ``coarse`` corpus case: ``identify_modes`` against sdypy-EMA LSCF + LSFD."""
    if not _have_sdypy_ema():
        return [skipped("identify", "corpus coarse", "sdypy-EMA not installed")], None
    corpus = load(Path(__file__).parents[1] / "tests" / "identify_corpus.py")
    case = corpus.corpus_case("coarse")
    arguments = corpus.frf_arguments(case, identify_modes)
    ours, ident = best_of(REPEATS, lambda: identify_modes(**arguments))
    theirs, lscf = best_of(REPEATS, lambda: corpus.lscf_lsfd(case))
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
    from run_all import print_table

    rows, thesis = _cases()
    corpus_rows, corpus_result = _corpus_cases()
    print_table(rows + corpus_rows)
    if thesis is not None:
        true_hz, ident, (lscf_hz, _) = thesis
        ours = _nearest_errors(true_hz, ident.poles)
        print(f"thesis beam, true modes in the band: {np.array2string(true_hz, precision=1)} Hz")
        print(f"identify, frequency errors: {np.array2string(ours, precision=1)}")
        theirs = np.array2string(lscf_hz / true_hz - 1, precision=1)
        print(f"LSCF (0: missed), frequency errors: {theirs}")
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
