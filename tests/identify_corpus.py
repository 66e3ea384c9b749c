"""The ``identify`` test corpus (issue 17, item 4): FRFs made as an analyzer makes them.

No ppftool code is used here. Each case is a continuous SISO plant

    H(s) = D + sum_k r_k w_k^2 / (s^2 + 2 z_k w_k s + w_k^2)

(``r_k`` is mode k's static gain; the truth is ``f_k = w_k / 2 pi`` and ``z_k`` exactly), excited
by white Gaussian noise of unit variance and simulated with ``scipy.signal.lfilter`` on each mode's
first-order-hold discrete equivalent (``scipy.signal.cont2discrete(..., method="foh")``: the
poles are ``exp(p T)`` exactly and there is no half-sample hold delay), plus white Gaussian output
noise. The FRF is then estimated as MATLAB's ``tfestimate`` and ``mscohere`` do: ``H1 =
csd(x, y) / welch(x)``, coherence ``|Pxy|^2 / (Pxx Pyy)``, Hann window, 50 % overlap,
``detrend=False``, the lines ``0 < f <= fmax``. ``n_averages`` is the number of Welch segments.
The input being the samples, not the held signal, the modes' part of the estimate is the
continuous one scaled by the FOH's ``sinc(f / fs)^2`` (real, no delay: -0.09 dB at 110 Hz of
2000 Hz, -1.1 dB at 196 Hz of 1000 Hz); poles and feedthrough are exact.

The cases (``CASES``; each named for what it tests, and otherwise benign):

``coarse``
    The issue's case: 4 collocated modes (12, 35, 61, 110 Hz; z = 0.01, 0.005, 0.003, 0.0015;
    r = 1, 0.6, 0.4, 0.3), D = 0.5, output noise RMS 0.02; 300 s at 2000 Hz in 16384-point
    segments, so 0.122 Hz lines and 2-3 lines inside each half-power band ``2 z f``. The
    resolution bias pulls the estimated peaks 1-2 dB below the truth (32-39 dB, 38-45 dB above the
    feedthrough) and the coherence there down to 0.78-0.90.
``noisy``
    Output noise at 20 dB SNR (noise RMS a tenth of the response RMS), fine lines (0.061 Hz, 5 to
    21 lines per half-power band): the coherence falls far below 0.9 between the resonances.
``close``
    Two modes 10 % apart (40 and 44 Hz, 7 lines per band) plus one well separated (130 Hz).
``noncollocated``
    Residues + - - +: no antiresonance between modes 1 and 2 nor between 3 and 4, one between 2
    and 3; 8-12 lines per band.
``feedthrough``
    D = 5.4, three times the modes' summed static gains (1.8): small peaks on a large flat
    response, each followed closely (3-8 % above) by its antiresonance.
``band_edge``
    The top mode (196 Hz, half-power band 1.96 Hz) peaks 2 half-power bands below ``fmax`` = 200 Hz.
``drift``
    The 70 Hz mode's frequency drifts linearly by 0.2 % over the record (simulated in 25 chunks
    with the mode's filter coefficients stepping, the filter state carried across). Its truth is
    the mean frequency; ``drift`` holds the relative span (0.002), which the tests add to its
    frequency tolerance.

Run as a script (``python tests/identify_corpus.py``) it regenerates the baselines of
``tests/data/identify_corpus_lscf.json``: sdypy-EMA's LSCF poles, handed the true frequencies
(``select_closest_poles``), and its LSFD modal constants, per case and mode.
"""

import contextlib
import functools
import inspect
import io
import json
import sys
import warnings
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

import numpy as np
import scipy.signal

BASELINES = Path(__file__).parent / "data" / "identify_corpus_lscf.json"
# a pole farther than this (relative) from a true frequency does not count as that mode
FOUND_WITHIN = 0.01


@dataclass(frozen=True)
class _Spec:
    name: str
    description: str
    freq_hz: tuple
    zeta: tuple
    residues: tuple
    D: float
    fs: float
    duration: float
    nperseg: int
    fmax: float
    seed: int
    noise_rms: float = 0.0
    snr_db: float | None = None  # when given, the output noise is set from the response's RMS
    drifting: int | None = None  # the index of the mode whose frequency drifts
    drift: float = 0.0  # its relative span over the record


@dataclass(frozen=True)
class CorpusCase:
    """One FRF of the corpus and the plant that made it.

    Attributes
    ----------
    name, description : str
        The case's id and what it tests, one line.
    freq_hz, H, coherence : ndarray
        The estimate: lines ``0 < f <= fmax``, H1 (complex) and magnitude-squared coherence.
    n_averages : int
        The number of Welch segments averaged.
    fs : float
        The sampling rate, Hz.
    nperseg : int
        The segment length (Hann window, 50 % overlap).
    window : str
        ``"hann"``.
    true_freq_hz, true_zeta, true_residues : ndarray
        The plant's modes (``true_residues`` are the static gains ``r_k``), by frequency.
    true_D : float
        Its feedthrough.
    drift : ndarray
        Per mode, the relative span its frequency drifted over the record (0: none).
    """

    name: str
    description: str
    freq_hz: np.ndarray = field(repr=False)
    H: np.ndarray = field(repr=False)
    coherence: np.ndarray = field(repr=False)
    n_averages: int
    fs: float
    nperseg: int
    window: str
    true_freq_hz: np.ndarray
    true_zeta: np.ndarray
    true_residues: np.ndarray
    true_D: float
    drift: np.ndarray

    def true_response(self, freq_hz) -> np.ndarray:
        """The continuous plant's ``H(j 2 pi f)`` (FOH: the estimate's modes are lower)."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)[:, None]
        w = 2 * np.pi * self.true_freq_hz
        terms = self.true_residues * w**2 / (s**2 + 2 * self.true_zeta * w * s + w**2)
        return self.true_D + terms.sum(axis=1)


_SPECS = (
    _Spec(
        "coarse",
        "4 collocated modes, feedthrough, 0.122 Hz lines: 2-3 lines per half-power band",
        (12.0, 35.0, 61.0, 110.0),
        (0.01, 0.005, 0.003, 0.0015),
        (1.0, 0.6, 0.4, 0.3),
        D=0.5,
        fs=2000.0,
        duration=300.0,
        nperseg=16384,
        fmax=200.0,
        seed=1701,
        noise_rms=0.02,
    ),
    _Spec(
        "noisy",
        "output noise at 20 dB SNR, fine 0.061 Hz lines",
        (15.0, 42.0, 90.0, 160.0),
        (0.01, 0.008, 0.005, 0.004),
        (1.0, 0.5, 0.4, 0.2),
        D=0.2,
        fs=1000.0,
        duration=600.0,
        nperseg=16384,
        fmax=250.0,
        seed=1702,
        snr_db=20.0,
    ),
    _Spec(
        "close",
        "two modes 10 % apart (40, 44 Hz) and one well separated (130 Hz)",
        (40.0, 44.0, 130.0),
        (0.01, 0.01, 0.005),
        (1.0, 0.5, 0.3),
        D=0.1,
        fs=1000.0,
        duration=300.0,
        nperseg=8192,
        fmax=250.0,
        seed=1703,
        noise_rms=0.005,
    ),
    _Spec(
        "noncollocated",
        "residues + - - +: no antiresonance between modes 1-2 nor 3-4",
        (12.0, 35.0, 61.0, 110.0),
        (0.02, 0.01, 0.006, 0.003),
        (1.0, -0.6, -0.4, 0.3),
        D=0.1,
        fs=1000.0,
        duration=300.0,
        nperseg=16384,
        fmax=200.0,
        seed=1704,
        noise_rms=0.005,
    ),
    _Spec(
        "feedthrough",
        "feedthrough 3x the summed static gains: small peaks on a large flat",
        (20.0, 55.0, 130.0),
        (0.01, 0.008, 0.006),
        (1.0, 0.5, 0.3),
        D=5.4,
        fs=1000.0,
        duration=300.0,
        nperseg=8192,
        fmax=250.0,
        seed=1705,
        noise_rms=0.02,
    ),
    _Spec(
        "band_edge",
        "top mode (196 Hz) 2 half-power bands below fmax = 200 Hz",
        (30.0, 85.0, 196.0),
        (0.01, 0.006, 0.005),
        (1.0, 0.5, 0.3),
        D=0.1,
        fs=1000.0,
        duration=300.0,
        nperseg=8192,
        fmax=200.0,
        seed=1706,
        noise_rms=0.005,
    ),
    _Spec(
        "drift",
        "the 70 Hz mode drifts linearly by 0.2 % over the record; truth: its mean frequency",
        (25.0, 70.0),
        (0.01, 0.005),
        (1.0, 0.5),
        D=0.1,
        fs=1000.0,
        duration=300.0,
        nperseg=16384,
        fmax=150.0,
        seed=1707,
        noise_rms=0.005,
        drifting=1,
        drift=0.002,
    ),
)

#: The case ids, in the corpus's order.
CASES = tuple(spec.name for spec in _SPECS)
_DRIFT_CHUNKS = 25


def _mode_filter(freq_hz, zeta, residue, dt):
    """``(b, a)`` of one mode's FOH discrete equivalent, ``r w^2 / (s^2 + 2 z w s + w^2)``."""
    w = 2 * np.pi * freq_hz
    A = np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    B = np.array([[0.0], [residue * w**2]])
    C = np.array([[1.0, 0.0]])
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), dt, method="foh")
    b, a = scipy.signal.ss2tf(Ad, Bd, Cd, Dd)
    return b[0], a


def _drifting_response(spec: _Spec, k: int, x: np.ndarray) -> np.ndarray:
    """Mode k's response while its frequency ramps by ``spec.drift`` across the record."""
    dt = 1 / spec.fs
    chunks = np.array_split(np.arange(x.size), _DRIFT_CHUNKS)
    y = np.empty_like(x)
    zi = np.zeros(2)
    for chunk in chunks:
        middle = (chunk[0] + chunk[-1]) / 2 / (x.size - 1)  # 0 .. 1 over the record
        f = spec.freq_hz[k] * (1 + spec.drift * (middle - 0.5))
        b, a = _mode_filter(f, spec.zeta[k], spec.residues[k], dt)
        y[chunk], zi = scipy.signal.lfilter(b, a, x[chunk], zi=zi)
    return y


@functools.cache
def corpus_case(name: str) -> CorpusCase:
    """The corpus case ``name`` (one of :data:`CASES`), generated once per process."""
    spec = next(s for s in _SPECS if s.name == name)
    rng = np.random.default_rng(spec.seed)
    n = int(round(spec.duration * spec.fs))
    x = rng.standard_normal(n)
    y = spec.D * x
    for k in range(len(spec.freq_hz)):
        if k == spec.drifting:
            y += _drifting_response(spec, k, x)
        else:
            b, a = _mode_filter(spec.freq_hz[k], spec.zeta[k], spec.residues[k], 1 / spec.fs)
            y += scipy.signal.lfilter(b, a, x)
    noise_rms = spec.noise_rms if spec.snr_db is None else np.std(y) * 10 ** (-spec.snr_db / 20)
    y += noise_rms * rng.standard_normal(n)

    welch = dict(
        fs=spec.fs, window="hann", nperseg=spec.nperseg, noverlap=spec.nperseg // 2, detrend=False
    )
    f, pxy = scipy.signal.csd(x, y, **welch)
    _, pxx = scipy.signal.welch(x, **welch)
    _, pyy = scipy.signal.welch(y, **welch)
    lines = (f > 0) & (f <= spec.fmax)
    drift = np.zeros(len(spec.freq_hz))
    if spec.drifting is not None:
        drift[spec.drifting] = spec.drift
    return CorpusCase(
        name=spec.name,
        description=spec.description,
        freq_hz=f[lines],
        H=pxy[lines] / pxx[lines],
        coherence=np.abs(pxy[lines]) ** 2 / (pxx[lines] * pyy[lines]),
        n_averages=(n - spec.nperseg // 2) // (spec.nperseg - spec.nperseg // 2),
        fs=spec.fs,
        nperseg=spec.nperseg,
        window="hann",
        true_freq_hz=np.array(spec.freq_hz),
        true_zeta=np.array(spec.zeta),
        true_residues=np.array(spec.residues),
        true_D=spec.D,
        drift=drift,
    )


def frf_arguments(case: CorpusCase, identify) -> dict:
    """The case as keyword arguments of ``identify`` (``ppftool.identify.identify_modes``).

    ``freq_hz``, ``H``, ``coherence``, and ``n_averages`` and ``window`` where ``identify`` has
    those parameters.
    """
    arguments = dict(freq_hz=case.freq_hz, H=case.H, coherence=case.coherence)
    parameters = inspect.signature(identify).parameters
    if "n_averages" in parameters:
        arguments["n_averages"] = case.n_averages
    if "window" in parameters:
        arguments["window"] = case.window
    return arguments


def fingerprint(case: CorpusCase) -> float:
    """A number that changes with the case's FRF: the baselines name the FRF they were made on."""
    return float(np.sum(np.abs(case.H)) / case.H.size)


#: sdypy-EMA's settings for the baselines: its default model order, the whole band, receptance.
LSCF_SETTINGS = dict(pol_order_high=100, frf_form="receptance")


@dataclass(frozen=True)
class LscfModes:
    """sdypy-EMA's LSCF poles picked nearest the true frequencies, and LSFD's static gains.

    ``freq_hz``, ``zeta`` are ``Model.nat_freq``, ``Model.nat_xi`` (0 where no stable pole was
    near); ``static_gain`` is each picked pole pair's ``-2 Re(A / p)`` from the LSFD modal
    constants ``A`` (lower and upper residuals fitted too).
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    static_gain: np.ndarray


def lscf_lsfd(case: CorpusCase) -> LscfModes:
    """Run sdypy-EMA's LSCF on the case's whole band, handed its true frequencies, then LSFD.

    ``Model(frf=H[None], freq=f, lower=f[0], upper=f[-1], **LSCF_SETTINGS)``,
    ``get_poles(show_progress=False)``, ``select_closest_poles(true_freq_hz)`` (its default
    stabilisation criteria), ``get_constants(method="lsfd")``. sdypy is imported here: only the
    baseline script and the benchmark need it.
    """
    from sdypy.EMA import Model

    model = Model(
        frf=case.H[None],
        freq=case.freq_hz,
        lower=case.freq_hz[0],
        upper=case.freq_hz[-1],
        **LSCF_SETTINGS,
    )
    # its stabilisation check draws a tqdm bar on stderr and warns on the poles it rejects
    with contextlib.redirect_stderr(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.get_poles(show_progress=False)
        model.select_closest_poles(case.true_freq_hz)
        _, constants = model.get_constants(method="lsfd")
    poles = np.array([model.all_poles[order][k] for order, k in model.pole_ind])
    return LscfModes(
        freq_hz=np.asarray(model.nat_freq, dtype=float),
        zeta=np.asarray(model.nat_xi, dtype=float),
        static_gain=-2 * (constants[0] / poles).real,
    )


def relative_errors(estimate, truth) -> list:
    """``estimate / truth - 1`` per mode, ``None`` (a miss) where the estimate is not finite."""
    errors = np.asarray(estimate, dtype=float) / np.asarray(truth, dtype=float) - 1
    return [float(e) if np.isfinite(e) else None for e in errors]


def baseline_record(case: CorpusCase) -> dict:
    """The JSON record of one case: its truth, its FRF's fingerprint and LSCF/LSFD's errors.

    A mode LSCF missed (no picked pole within ``FOUND_WITHIN`` of the truth) has ``found`` false
    and ``None`` (JSON ``null``) for its errors.
    """
    lscf = lscf_lsfd(case)
    found = np.abs(lscf.freq_hz / case.true_freq_hz - 1) <= FOUND_WITHIN
    hidden = np.where(found, 1.0, np.nan)
    return {
        "description": case.description,
        "fingerprint": fingerprint(case),
        "true_freq_hz": case.true_freq_hz.tolist(),
        "true_zeta": case.true_zeta.tolist(),
        "true_residues": case.true_residues.tolist(),
        "true_D": case.true_D,
        "lscf_freq_hz": lscf.freq_hz.tolist(),
        "lscf_zeta": lscf.zeta.tolist(),
        "found": found.tolist(),
        "freq_error": relative_errors(lscf.freq_hz * hidden, case.true_freq_hz),
        "zeta_error": relative_errors(lscf.zeta * hidden, case.true_zeta),
        "static_gain_error": relative_errors(lscf.static_gain * hidden, case.true_residues),
    }


def load_baselines() -> dict:
    """The stored baselines (``tests/data/identify_corpus_lscf.json``), ``cases`` by name."""
    return json.loads(BASELINES.read_text())


def main() -> int:
    """Regenerate the baselines file and print each case's LSCF errors."""
    cases = {}
    for name in CASES:
        cases[name] = record = baseline_record(corpus_case(name))
        print(f"{name}: frequency errors {record['freq_error']}", file=sys.stderr)
        print(f"{' ' * len(name)}  damping errors   {record['zeta_error']}", file=sys.stderr)
    document = {
        "about": (
            "sdypy-EMA LSCF + LSFD on the identify corpus (tests/identify_corpus.py), handed the "
            "true frequencies; errors are estimate / truth - 1, null where LSCF found no pole "
            "within found_within of the truth; static gains are LSFD's against the continuous "
            "plant's r_k (the estimate's modes carry the FOH's sinc(f/fs)^2). "
            "Regenerate: python tests/identify_corpus.py"
        ),
        "sdypy_ema_version": version("sdypy-ema"),
        "settings": {
            **LSCF_SETTINGS,
            "lower": "the first line",
            "upper": "the last line (fmax)",
            "get_poles": "method='lscf'",
            "select_closest_poles": "the true frequencies, default f_window, fn_temp, xi_temp",
            "get_constants": "method='lsfd', lower and upper residuals",
        },
        "found_within": FOUND_WITHIN,
        "cases": cases,
    }
    BASELINES.write_text(json.dumps(document, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
