"""The ``measure`` stage: the drive-point FRF and coherence as a two-channel analyzer measures them.

Chapter 5's FRF test done on the simulator: an excitation voltage into the control input (loop
open, no disturbance), the sensor voltage recorded, H1 (or H2) and the coherence estimated by
Welch averaging. Every step is exact; nothing is time-stepped by an approximate integrator.

* **Excitation.** A staircase held at the internal rate ``oversample * fs`` (a fast DAC).
  ``random``: white Gaussian steps through a continuous 8th-order Butterworth low-pass at ``fmax``,
  so the voltage at the input is Gaussian and band-limited; ``multisine``: periodic random, a new
  random-phase multisine of period ``nperseg`` samples for every average, flat on the lines up to
  ``fmax``; ``chirp``: a periodic linear sweep from 0 to ``fmax`` once per ``nperseg`` samples.
* **Analyzer.** Both channels (the input voltage and the sensor voltage) pass through the same
  continuous anti-aliasing filter, elliptic of order 9 with its passband to 0.4 fs and 100 dB of
  attenuation from 0.6 fs on, so nothing folds into the band, and are sampled at ``fs``. The ratio
  of the two channels is therefore the continuous plant's FRF, not its zero-order-hold equivalent.
* **Integration.** The chain staircase -> [band limit] -> anti-alias -> plant is a product of SISO
  rational factors with simple poles, so each channel is a sum of first-order modal terms
  ``r / (s - p)``: the poles of every factor, each with the residue of the product (its own
  residue times the other factors at that pole; no high-order polynomial, no eigenvectors of the
  cascade). A held input integrates exactly through each term, ``z <- e^{pT} z + (e^{pT} - 1)/p u``
  (zero-order-hold exact); the kernel :func:`_run_modes` steps all terms at ``fs`` with the
  ``oversample`` held values of each interval folded in (polyphase), reading the outputs at the
  sampling instants. Work and memory are linear in the record; no N x N matrix per sample.
* **Start.** Random records start in the stationary state, drawn from the exact state covariance;
  periodic ones start in the periodic steady state. No transient needs discarding.
* **Sensor.** White noise (``noise`` V RMS at ``fs``) and the ADC act on the response channel: a
  mid-tread quantizer of ``adc_bits`` bits over +-``adc_range_v`` at the board input, after the
  board gain ``adc_gain`` (the thesis: 12 bits, +-10 V, 3.005, i.e. a step of 1.625 mV and a range
  of +-3.328 sensor volts). Clipped samples are counted; more than ``MAX_CLIPPED_FRACTION`` of
  them raise :class:`ParameterError` on ``--excitation-rms`` (an analyzer's overload: the FRF
  would be biased), fewer are reported in :attr:`MeasureResult.clipped_fraction`.

Estimates use :func:`scipy.signal.welch` and :func:`scipy.signal.csd` with ``detrend=False`` (an
analyzer does not detrend segments) and scipy's defaults otherwise; ``csd(x, y)`` averages
``conj(X) Y``, so ``H1 = Pxy / Pxx`` is Y/X, ``H2 = Pyy / conj(Pxy)``, and the coherence is
``|Pxy|^2 / Pxx / Pyy``, the very expression of :func:`scipy.signal.coherence`. Random records use
the ``window`` and ``overlap`` settings; periodic ones a rectangular window over whole periods with
no overlap (leakage-free). The lines returned are those from the first above DC up to ``fmax``.

Resolution: the Hann window lowers a resonance peak by about ``(df / sigma)^2 / 3`` of its modal
part, where ``sigma = zeta f`` is half the half-power bandwidth; the leakage also lowers the
coherence there, which flags the bias. The narrowest band of the thesis beam is not that of its
lightest in-band mode (zeta 0.003 at 299 Hz: 1.8 Hz) but mode 1's (zeta 0.01 at 8.3 Hz: 0.17 Hz)
and then mode 2's (zeta 0.0078 at 33 Hz: 0.52 Hz). The default ``nperseg`` (131072 at 2500 Hz,
0.019 Hz) puts 94, 27 and 9 lines in those bands. The thesis's own grid (``nperseg=5120``,
0.4883 Hz) stays available: it puts one line in mode 2's band, where the peak comes out about 3 dB
low with a coherence near 0.7.
"""

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg
import scipy.signal

from ppftool.errors import DataError, ParameterError
from ppftool.statespace import as_matrices

EXCITATIONS = ("random", "multisine", "chirp")
ESTIMATORS = ("H1", "H2")

#: The anti-aliasing filter: elliptic, passband edge 0.4 fs, at least 100 dB down from 0.6 fs.
ANTI_ALIAS_ORDER = 9
ANTI_ALIAS_PASSBAND = 0.4  # x fs
ANTI_ALIAS_RIPPLE_DB = 0.1
ANTI_ALIAS_STOP_DB = 100.0
#: The random excitation's band limit: Butterworth low-pass at fmax.
BAND_LIMIT_ORDER = 8
#: Highest fmax as a fraction of fs: above it the anti-aliasing filter could not protect the band.
MAX_FMAX_FRACTION = ANTI_ALIAS_PASSBAND
#: More clipped response samples than this fraction is an overload (an error).
MAX_CLIPPED_FRACTION = 1e-4
# fs samples simulated per kernel call (bounds the excitation buffer; drives the progress bar)
_CHUNK = 1 << 16


@dataclass(frozen=True)
class MeasureSettings:
    """Every parameter of :func:`measure_frf`; the defaults reproduce the thesis's FRF test.

    Attributes
    ----------
    fs : float
        Analyzer sampling rate, Hz.
    duration : float
        Record length, s. The default 800 s (2 M samples) gives 29 averages of 131072 samples with
        50 % overlap: coherence above 0.99 on every resonance of the thesis beam, and H1 within
        0.5 dB and 3 degrees of the model wherever the coherence exceeds 0.98 (with margin: about
        0.2 dB and 1.5 degrees). Periodic excitations use the whole periods that fit.
    excitation : {'random', 'multisine', 'chirp'}
        Gaussian random (as in the thesis), periodic random multisine, or periodic chirp.
    excitation_rms : float
        RMS of the excitation voltage at the control input, V (DAC side for the ppftool model).
        1 V drives the default thesis beam to about 0.12 V RMS at the sensor, 0.6 V peak:
        well inside the ADC's +-3.3 V.
    fmax : float or None
        Top of the excited and reported band, Hz; ``None`` is 0.4 fs (the analyzer's 2.5x rule),
        also the highest allowed.
    nperseg : int
        Welch segment length (and the period of periodic excitations), samples. The default 131072
        is a 0.019 Hz line spacing at 2500 Hz (see the module's note on resolution).
    overlap : float
        Segment overlap for random excitation, a fraction in [0, 1).
    window : str
        Welch window for random excitation (any :func:`scipy.signal.get_window` name).
    estimator : {'H1', 'H2'}
        ``H1 = Gxy / Gxx`` (unbiased by output noise) or ``H2 = Gyy / Gyx``.
    noise : float
        Sensor noise on the response channel, V RMS, white at fs. The default 1 mV is 50 dB
        below the default response and dithers the 1.6 mV ADC step.
    adc_bits : int
        ADC resolution on the response channel; 0 is an ideal (unquantized, unclipped) channel.
    adc_range_v : float
        ADC input range +-V at the converter (the thesis board: +-10 V).
    adc_gain : float
        Board gain in front of the converter (the thesis: 3.005); the range in sensor volts is
        ``adc_range_v / adc_gain`` and the step ``2 adc_range_v / 2**adc_bits / adc_gain``.
    oversample : int
        Internal rate of the held excitation, as a multiple of fs.
    seed : int
        Seed of :func:`numpy.random.default_rng`: the same settings give the same numbers, bit
        for bit.
    save_time : bool
        Keep the sampled records ``x`` (excitation) and ``y`` (response) in the result.
    """

    fs: float = 2500.0
    duration: float = 800.0
    excitation: str = "random"
    excitation_rms: float = 1.0
    fmax: float | None = None
    nperseg: int = 131072
    overlap: float = 0.5
    window: str = "hann"
    estimator: str = "H1"
    noise: float = 1e-3
    adc_bits: int = 12
    adc_range_v: float = 10.0
    adc_gain: float = 3.005
    oversample: int = 4
    seed: int = 1993
    save_time: bool = False

    @property
    def fmax_hz(self) -> float:
        """The band's top, Hz (``fmax`` or 0.4 fs)."""
        return MAX_FMAX_FRACTION * self.fs if self.fmax is None else float(self.fmax)

    @property
    def periodic(self) -> bool:
        return self.excitation != "random"

    @property
    def n_samples(self) -> int:
        """Record length in samples at fs (whole periods for periodic excitations)."""
        n = int(round(self.duration * self.fs))
        return n - n % self.nperseg if self.periodic else n

    @property
    def n_lines(self) -> int:
        """Number of reported (and, for periodic excitations, excited) lines: df, 2 df, ... fmax."""
        return int(math.floor(self.fmax_hz * self.nperseg / self.fs + 1e-9))

    @property
    def noverlap(self) -> int:
        return 0 if self.periodic else int(round(self.overlap * self.nperseg))

    @property
    def welch_window(self) -> str:
        return "boxcar" if self.periodic else self.window

    @property
    def adc_step_v(self) -> float:
        """Quantization step in sensor volts (0 for an ideal channel)."""
        if self.adc_bits == 0:
            return 0.0
        return 2 * self.adc_range_v / 2**self.adc_bits / self.adc_gain

    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the option of the first bad value."""
        for name, option in (
            ("fs", "--fs"),
            ("duration", "--duration"),
            ("excitation_rms", "--excitation-rms"),
            ("adc_range_v", "--adc-range"),
            ("adc_gain", "--adc-gain"),
        ):
            _require_positive(getattr(self, name), option)
        if self.fmax is not None:
            _require_positive(self.fmax, "--fmax")
            if self.fmax > MAX_FMAX_FRACTION * self.fs * (1 + 1e-12):
                raise ParameterError(
                    "--fs",
                    f"{self.fs:g} Hz is too low for --fmax {self.fmax:g} Hz: the anti-aliasing "
                    f"filter needs fs >= {1 / MAX_FMAX_FRACTION:g} x fmax = "
                    f"{self.fmax / MAX_FMAX_FRACTION:g} Hz",
                )
        if self.excitation not in EXCITATIONS:
            raise ParameterError(
                "--excitation", f"must be one of {', '.join(EXCITATIONS)} (got {self.excitation!r})"
            )
        if self.estimator not in ESTIMATORS:
            raise ParameterError(
                "--estimator", f"must be one of {', '.join(ESTIMATORS)} (got {self.estimator!r})"
            )
        if not (_is_int(self.nperseg) and self.nperseg >= 8):
            raise ParameterError("--nperseg", f"must be a whole number >= 8 (got {self.nperseg!r})")
        if not (_is_real(self.overlap) and 0 <= self.overlap < 1):
            raise ParameterError("--overlap", f"must lie in [0, 1) (got {self.overlap!r})")
        if not (_is_real(self.noise) and self.noise >= 0):
            raise ParameterError("--noise", f"must be >= 0 V RMS (got {self.noise!r})")
        if not (_is_int(self.adc_bits) and (self.adc_bits == 0 or 2 <= self.adc_bits <= 32)):
            raise ParameterError(
                "--adc-bits", f"must be 0 (ideal) or a whole number 2..32 (got {self.adc_bits!r})"
            )
        if not (_is_int(self.oversample) and 1 <= self.oversample <= 64):
            raise ParameterError(
                "--oversample", f"must be a whole number 1..64 (got {self.oversample!r})"
            )
        if not (_is_int(self.seed) and self.seed >= 0):
            raise ParameterError("--seed", f"must be a whole number >= 0 (got {self.seed!r})")
        try:
            scipy.signal.get_window(self.window, 16)
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                "--window", f"{self.window!r} is not a scipy window: {exc}"
            ) from None
        record = int(round(self.duration * self.fs))
        if self.nperseg > record:
            raise ParameterError(
                "--nperseg",
                f"{self.nperseg} samples is longer than the record ({record} samples = "
                f"--duration {self.duration:g} s x --fs {self.fs:g} Hz); lower it or raise "
                f"--duration",
            )
        if self.n_lines < 1:
            raise ParameterError(
                "--nperseg",
                f"its line spacing fs / nperseg = {self.fs / self.nperseg:g} Hz leaves no line "
                f"below fmax = {self.fmax_hz:g} Hz",
            )


@dataclass(frozen=True)
class MeasureResult:
    """An FRF measurement: what ``/measure`` holds.

    Attributes
    ----------
    freq_hz : ndarray (F,)
        The lines from fs / nperseg up to fmax, Hz.
    H : ndarray of complex (F,)
        The FRF estimate, sensor volts per excitation volt.
    coherence : ndarray (F,)
        Magnitude-squared coherence of the two channels.
    fs, nperseg, noverlap, window, n_averages, estimator, excitation
        How it was estimated (``window`` and ``noverlap`` as actually used: ``'boxcar'`` and 0 for
        periodic excitations), enough to re-estimate ``H`` from ``x`` and ``y`` with
        scipy.signal.csd / welch (``detrend=False``).
    clipped_fraction : float
        Fraction of response samples the ADC clipped (at most ``MAX_CLIPPED_FRACTION``).
    x, y : ndarray or None
        The sampled excitation and response records, V, when ``save_time`` was set.
    """

    freq_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    window: str
    n_averages: int
    estimator: str
    excitation: str
    clipped_fraction: float = 0.0
    x: np.ndarray | None = None
    y: np.ndarray | None = None


def measure_frf(
    A,
    B,
    C,
    D,
    settings: MeasureSettings | None = None,
    progress: Callable[[float], None] | None = None,
) -> MeasureResult:
    """Measure the FRF from input 0 to output 0 of a continuous plant, as an analyzer would.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous state space of the plant (SI units); the excitation drives input 0 (the
        control patch), the other inputs (disturbances) are zero, the response is output 0.
        The plant must be stable.
    settings : MeasureSettings, optional
        Defaults to ``MeasureSettings()``.
    progress : callable, optional
        Called with the fraction done, in [0, 1], as the simulation proceeds (a progress bar).

    Returns
    -------
    MeasureResult

    Examples
    --------
    >>> A = np.array([[0.0, 1.0], [-(2 * np.pi * 100) ** 2, -2 * 0.02 * 2 * np.pi * 100]])
    >>> B, C, D = np.array([[0.0], [1e5]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    >>> r = measure_frf(A, B, C, D, MeasureSettings(duration=40, nperseg=10000))
    >>> i = np.argmin(abs(r.freq_hz - 100))  # the resonance: exactly 1e5 / w^2 / (2 zeta) = 6.333
    >>> round(float(abs(r.H[i])), 2), round(float(np.angle(r.H[i], deg=True))), r.n_averages
    (6.34, -91, 19)
    """
    s = settings or MeasureSettings()
    s.validate()
    report = progress or (lambda fraction: None)
    chain = _analyzer_chain(_plant_fractions(A, B, C, D), s)
    rng = np.random.default_rng(s.seed)
    if s.periodic:
        x, y = _periodic_record(chain, s, rng)
    else:
        x, y = _random_record(chain, s, rng, report)
    y, clipped = _adc(y, s)
    report(0.95)
    freq_hz, H, coherence, n_averages = _estimate(x, y, s)
    report(1.0)
    return MeasureResult(
        freq_hz=freq_hz,
        H=H,
        coherence=coherence,
        fs=float(s.fs),
        nperseg=int(s.nperseg),
        noverlap=s.noverlap,
        window=s.welch_window,
        n_averages=n_averages,
        estimator=s.estimator,
        excitation=s.excitation,
        clipped_fraction=clipped,
        x=x if s.save_time else None,
        y=y if s.save_time else None,
    )


# --- validation helpers ---------------------------------------------------------------------


def _is_real(value) -> bool:
    numeric = isinstance(value, int | float | np.integer | np.floating)
    return numeric and not isinstance(value, bool) and math.isfinite(value)


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _require_positive(value, option: str) -> None:
    if not (_is_real(value) and value > 0):
        raise ParameterError(option, f"must be a positive number (got {value!r})")


# --- rational factors in partial fractions --------------------------------------------------


@dataclass(frozen=True)
class _Fractions:
    """A real SISO rational function ``sum_k r_k / (s - p_k) + d`` with simple poles.

    Only one pole of each conjugate pair is stored (``Im p > 0``; its partner carries
    ``conj(r)``), plus the real poles (``Im p == 0``, real residue).
    """

    poles: np.ndarray
    residues: np.ndarray
    direct: float = 0.0

    def __call__(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=complex)[..., None]
        p, r = self.poles, self.residues
        partner = np.where(p.imag > 0, np.conj(r) / (s - np.conj(p)), 0.0)
        return (r / (s - p) + partner).sum(axis=-1) + self.direct


def _upper_half(poles, residues) -> tuple[np.ndarray, np.ndarray]:
    """Keep one pole per conjugate pair (Im > 0) and the real poles (snapped to the real axis)."""
    real = np.abs(poles.imag) <= 1e-12 * np.abs(poles)
    keep = real | (poles.imag > 0)
    p = np.where(real, poles.real, poles)[keep]
    r = np.where(real, residues.real, residues)[keep]
    return p.astype(complex), r.astype(complex)


def _zpk_fractions(z, p, k) -> _Fractions:
    """Partial fractions of ``k prod(s - z) / prod(s - p)`` (simple poles, len(z) <= len(p))."""
    z, p = np.asarray(z, dtype=complex), np.asarray(p, dtype=complex)
    others = p[:, None] - p[None, :]
    np.fill_diagonal(others, 1.0)
    residues = k * np.prod(p[:, None] - z[None, :], axis=1) / np.prod(others, axis=1)
    return _Fractions(*_upper_half(p, residues), direct=float(k) if z.size == p.size else 0.0)


def _plant_fractions(A, B, C, D) -> _Fractions:
    """Input 0 -> output 0 of the plant in partial fractions, from the eigenvectors of ``A``."""
    A, B, C, D = as_matrices(A, B, C, D)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (p, m) or m * p == 0:
        raise DataError(
            f"inconsistent state space: A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
        )
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > 1e10:
        raise DataError("the plant's modes are not distinct (A is not diagonalizable)")
    unstable = lam[lam.real >= 0]
    if unstable.size:
        raise DataError(
            f"the plant has {unstable.size} pole(s) with Re >= 0 (e.g. {unstable[0]:.4g}): an "
            "open-loop FRF measurement needs a stable plant"
        )
    residues = (C[0] @ V) * np.linalg.solve(V, B[:, 0])
    return _Fractions(*_upper_half(lam, residues), direct=float(D[0, 0]))


# --- the simulated analyzer chain -----------------------------------------------------------


@dataclass(frozen=True)
class _Chain:
    """The modal terms of both analyzer channels, on one set of poles.

    ``outputs[k, m]`` is channel k's residue at pole m, doubled for a conjugate pair, so that the
    channel is ``sum_m Re(outputs[k, m] z_m)``; channel 0 is x, 1 is y. ``voltage`` holds the same
    for the band-limited voltage at the input (random excitation only; it sets the scale).
    """

    poles: np.ndarray
    outputs: np.ndarray
    voltage: np.ndarray | None
    fs: float
    oversample: int

    @property
    def held_step(self) -> float:
        """Duration of one held value, s."""
        return 1 / (self.fs * self.oversample)

    @property
    def hold(self) -> np.ndarray:
        """Each mode's response to one held unit step, ``(e^{p Ti} - 1) / p`` (ZOH exact)."""
        return np.expm1(self.poles * self.held_step) / self.poles

    @property
    def step(self) -> np.ndarray:
        """Each mode's factor over one fs interval, ``e^{p Ts}``."""
        return np.exp(self.poles / self.fs)

    @property
    def inputs(self) -> np.ndarray:
        """``(oversample, n)``: weight of the j-th held value of an fs interval on each mode."""
        later = np.arange(self.oversample - 1, -1, -1)[:, None]
        return np.exp(self.poles[None, :] * self.held_step * later) * self.hold[None, :]

    def run(self, u: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Channels at the fs instants for the held values ``u``; advances ``state`` in place."""
        n_out = u.size // self.oversample
        out = np.empty((self.outputs.shape[0], n_out))
        inputs, step = self.inputs, self.step
        z_re, z_im = state.real.copy(), state.imag.copy()
        _run_modes(
            u,
            self.oversample,
            step.real.copy(),
            step.imag.copy(),
            np.ascontiguousarray(inputs.real),
            np.ascontiguousarray(inputs.imag),
            np.ascontiguousarray(self.outputs.real),
            np.ascontiguousarray(self.outputs.imag),
            z_re,
            z_im,
            out,
        )
        state[:] = z_re + 1j * z_im
        return out


@numba.njit(cache=True, nogil=True)
def _run_modes(u, oversample, step_re, step_im, in_re, in_im, out_re, out_im, z_re, z_im, out):
    """out[k, i] = sum_m Re(out_km z_m[i]); z_m[i + 1] = step_m z_m[i] + sum_j in_jm u[i M + j]."""
    n_modes = step_re.size
    n_out = out.shape[0]
    w_re = np.empty(n_modes)
    w_im = np.empty(n_modes)
    for i in range(out.shape[1]):
        for k in range(n_out):
            acc = 0.0
            for m in range(n_modes):
                acc += out_re[k, m] * z_re[m] - out_im[k, m] * z_im[m]
            out[k, i] = acc
        for m in range(n_modes):
            w_re[m] = step_re[m] * z_re[m] - step_im[m] * z_im[m]
            w_im[m] = step_re[m] * z_im[m] + step_im[m] * z_re[m]
        base = i * oversample
        for j in range(oversample):
            uj = u[base + j]
            for m in range(n_modes):
                w_re[m] += in_re[j, m] * uj
                w_im[m] += in_im[j, m] * uj
        for m in range(n_modes):
            z_re[m] = w_re[m]
            z_im[m] = w_im[m]


def _product(factors: list[_Fractions]) -> tuple[np.ndarray, np.ndarray]:
    """Poles and residues of a strictly proper product of factors with distinct simple poles.

    The residue at a pole of one factor is that factor's residue times the others there. (A plant
    pole on top of a filter pole would make the product's pole double; a beam's light damping
    keeps its poles far from the filters' well-damped ones.)
    """
    poles, residues = [], []
    for i, factor in enumerate(factors):
        rest = np.ones(factor.poles.size, dtype=complex)
        for j, other in enumerate(factors):
            if j != i:
                rest *= other(factor.poles)
        poles.append(factor.poles)
        residues.append(factor.residues * rest)
    return np.concatenate(poles), np.concatenate(residues)


def _analyzer_chain(plant: _Fractions, s: MeasureSettings) -> _Chain:
    """Excitation staircase -> [band limit] -> anti-alias -> plant, as modal terms of x and y."""
    wp = 2 * np.pi * ANTI_ALIAS_PASSBAND * s.fs
    anti_alias = _zpk_fractions(
        *scipy.signal.ellip(
            ANTI_ALIAS_ORDER,
            ANTI_ALIAS_RIPPLE_DB,
            ANTI_ALIAS_STOP_DB,
            wp,
            analog=True,
            output="zpk",
        )
    )
    filters = [anti_alias]
    if not s.periodic:
        band_limit = scipy.signal.butter(
            BAND_LIMIT_ORDER, 2 * np.pi * s.fmax_hz, analog=True, output="zpk"
        )
        filters.append(_zpk_fractions(*band_limit))
    poles, y = _product([*filters, plant])
    _, x = _product(filters)
    weight = np.where(poles.imag > 0, 2.0, 1.0)
    x = np.concatenate([x, np.zeros(plant.poles.size)])
    voltage = None
    if not s.periodic:
        before, after = anti_alias.poles.size, plant.poles.size
        voltage = np.concatenate([np.zeros(before), filters[1].residues, np.zeros(after)]) * weight
    return _Chain(poles, np.array([x, y]) * weight, voltage, float(s.fs), int(s.oversample))


# --- records --------------------------------------------------------------------------------


def _stationary_covariance(chain: _Chain) -> np.ndarray:
    """Covariance of ``[Re z, Im z]`` for unit-variance white held values, in the steady state.

    From ``z <- a z + b u``: ``E[z_i conj z_j] = b_i conj(b_j) / (1 - a_i conj a_j)`` and
    ``E[z_i z_j] = b_i b_j / (1 - a_i a_j)`` summed over the held steps.
    """
    ti, p, b = chain.held_step, chain.poles, chain.hold
    herm = np.outer(b, np.conj(b)) / -np.expm1(ti * (p[:, None] + np.conj(p)[None, :]))
    pseudo = np.outer(b, b) / -np.expm1(ti * (p[:, None] + p[None, :]))
    re_re = (herm.real + pseudo.real) / 2
    im_im = (herm.real - pseudo.real) / 2
    re_im = (pseudo.imag - herm.imag) / 2
    return np.block([[re_re, re_im], [re_im.T, im_im]])


def _random_record(chain: _Chain, s: MeasureSettings, rng, report) -> tuple[np.ndarray, np.ndarray]:
    """x and y (with sensor noise) of a stationary random test."""
    cov = _stationary_covariance(chain)
    n = chain.poles.size
    # the band-limited voltage v = g . [Re z, Im z] fixes the scale of the held white values
    g = np.concatenate([chain.voltage.real, -chain.voltage.imag])
    scale = s.excitation_rms / math.sqrt(g @ cov @ g)
    eigval, eigvec = scipy.linalg.eigh(cov)
    start = eigvec @ (np.sqrt(np.clip(eigval, 0.0, None)) * rng.standard_normal(2 * n))
    state = scale * (start[:n] + 1j * start[n:])
    total = s.n_samples
    out = np.empty((2, total))
    bounds = [(b, min(b + _CHUNK, total)) for b in range(0, total, _CHUNK)]

    def held_values(begin, stop):
        return scale * rng.standard_normal((stop - begin) * s.oversample)

    # the next chunk's excitation (after the last, the sensor noise) is drawn on the second core
    # while the kernel runs this chunk; the draws stay in order, so timing cannot change them
    with ThreadPoolExecutor(1) as pool:
        pending = pool.submit(held_values, *bounds[0])
        for i, (begin, stop) in enumerate(bounds):
            u = pending.result()
            if i + 1 < len(bounds):
                pending = pool.submit(held_values, *bounds[i + 1])
            else:
                pending = pool.submit(_sensor_noise, s, rng, total)
            out[:, begin:stop] = chain.run(u, state)
            report(0.9 * stop / total)
        return out[0], out[1] + pending.result()


def _sensor_noise(s: MeasureSettings, rng, n: int):
    """White sensor noise on the response channel (drawn after the excitation)."""
    return s.noise * rng.standard_normal(n) if s.noise > 0 else 0.0


def _periodic_excitation(s: MeasureSettings, rng) -> np.ndarray:
    """One period of held values at the internal rate, RMS ``excitation_rms``."""
    period = s.nperseg * s.oversample
    lines = s.n_lines
    if s.excitation == "multisine":
        spectrum = np.zeros(period // 2 + 1, dtype=complex)
        spectrum[1 : lines + 1] = np.exp(2j * np.pi * rng.random(lines))
        u = np.fft.irfft(spectrum, n=period)
    else:
        # a linear sweep 0 -> f1 over the period, f1 T even so that the period closes smoothly
        t_period = s.nperseg / s.fs
        f1 = 2 * max(lines // 2, 1) / t_period
        t = np.arange(period) / (s.fs * s.oversample)
        u = scipy.signal.chirp(t, f0=0.0, t1=t_period, f1=f1, method="linear")
    return u * (s.excitation_rms / np.sqrt(np.mean(u**2)))


def _periodic_steady_state(chain: _Chain, u: np.ndarray) -> np.ndarray:
    """Both channels over one period of the periodic input ``u``, in the steady state."""
    state = np.zeros(chain.poles.size, dtype=complex)
    chain.run(u, state)  # one period from rest: the steady state is z = z(T) / (1 - e^{pT})
    periods = u.size / chain.oversample / chain.fs
    state /= -np.expm1(chain.poles * periods)
    return chain.run(u, state)


def _periodic_record(chain: _Chain, s: MeasureSettings, rng) -> tuple[np.ndarray, np.ndarray]:
    n_periods = s.n_samples // s.nperseg
    if s.excitation == "chirp":
        one = _periodic_steady_state(chain, _periodic_excitation(s, rng))
        x, y = np.tile(one[0], n_periods), np.tile(one[1], n_periods)
    else:  # periodic random: a fresh multisine for every average, each in its own steady state
        blocks = [
            _periodic_steady_state(chain, _periodic_excitation(s, rng)) for _ in range(n_periods)
        ]
        x, y = np.concatenate([b[0] for b in blocks]), np.concatenate([b[1] for b in blocks])
    return x, y + _sensor_noise(s, rng, y.size)


def _adc(y: np.ndarray, s: MeasureSettings) -> tuple[np.ndarray, float]:
    """Quantize and clip the response as the ADC does; raise on overload."""
    step = s.adc_step_v
    if step == 0:
        return y, 0.0
    codes = np.rint(y / step)
    top = 2 ** (s.adc_bits - 1)
    clipped = np.count_nonzero((codes < -top) | (codes > top - 1)) / y.size
    if clipped > MAX_CLIPPED_FRACTION:
        peak = float(np.max(np.abs(y)))
        full_scale = s.adc_range_v / s.adc_gain
        raise ParameterError(
            "--excitation-rms",
            f"{s.excitation_rms:g} V overloads the ADC on {clipped:.2%} of the response samples "
            f"(peak {peak:.3g} V, range +-{full_scale:.4g} V); lower it to about "
            f"{0.7 * s.excitation_rms * full_scale / peak:.2g} V",
        )
    return np.clip(codes, -top, top - 1) * step, clipped


def _estimate(x: np.ndarray, y: np.ndarray, s: MeasureSettings):
    """Welch H1/H2 and coherence on the lines up to fmax, and the number of averages."""
    spectral = dict(
        fs=s.fs, window=s.welch_window, nperseg=s.nperseg, noverlap=s.noverlap, detrend=False
    )
    with ThreadPoolExecutor(2) as pool:  # scipy.fft releases the GIL: use both cores
        auto = [pool.submit(scipy.signal.welch, v, **spectral) for v in (x, y)]
        _, pxy = scipy.signal.csd(x, y, **spectral)
        (freq, pxx), (_, pyy) = (job.result() for job in auto)
    band = slice(1, s.n_lines + 1)
    pxx, pyy, pxy = pxx[band], pyy[band], pxy[band]
    H = pxy / pxx if s.estimator == "H1" else pyy / np.conj(pxy)
    coherence = np.abs(pxy) ** 2 / pxx / pyy
    n_averages = (x.size - s.noverlap) // (s.nperseg - s.noverlap)
    return freq[band], H, coherence, n_averages


def measure_record(result: MeasureResult) -> dict:
    """The ``/measure`` group's content (see docs/FORMAT.md)."""
    record = {
        "freq_hz": result.freq_hz,
        "H": result.H,
        "coherence": result.coherence,
        "fs": float(result.fs),
        "nperseg": int(result.nperseg),
        "noverlap": int(result.noverlap),
        "window": result.window,
        "detrend": "none",
        "n_averages": int(result.n_averages),
        "estimator": result.estimator,
        "excitation": result.excitation,
        "clipped_fraction": float(result.clipped_fraction),
    }
    if result.x is not None:
        record["time"] = {"x": result.x, "y": result.y}
    return record
