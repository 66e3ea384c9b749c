"""The ``identify`` stage: peel pole/zero pairs from a measured FRF, with no human in the loop.

This automates the thesis's interactive procedure (chapter 5, appendix A: FRFID, FINDF, CRVFT,
SUBTF) and then improves on it:

1. *Find* resonances: peaks of ``|R|`` in dB (``R`` is the FRF with every pair found so far divided
   out) whose prominence over their local baseline is at least ``prominence_db``, where coherence
   is at least ``min_coherence``, and which stand 8 local noise standard deviations out of the
   scatter of the data (a noise wiggle is no resonance).
2. *Fit* each, most prominent first, with :func:`ppftool.ratfit.fit_rational` (Levy start,
   Sanathanan-Koerner refinement, weights from the coherence) on a band holding its pole pair and
   a neighbouring anti-resonance: a pole pair over a quartic, i.e. the mode, its zero pair and a
   background ``c0 + c1 s + c2 s^2`` for the skirts of the modes around it. The band above, the
   band below and the peak's own neighbourhood are all tried; among the fits that claim their
   anti-resonance's zero pair (else among all), the one whose pole has the smallest standard
   error wins. The pole pair is kept if it is complex (reflected into the left half plane if the
   fit put it in the right), lies at the peak and is no broader than it; the zero pair is kept if
   it is lightly damped and lies at the anti-resonance. A fit that does not beat a constant on
   its band (an F statistic of 25, and 60 % of the deviation explained) is rejected: no pole
   without a peak to show it.
3. *Divide* the kept pairs out of ``R`` and go on until no qualifying peak remains (a peak next
   to a pair already found is that pair's leftover, not a new mode).
4. Fit the residues of all the poles found, and a constant quasi-static residual for the modes out
   of band when it lowers the error by 1 %, by weighted linear least squares on the whole band;
   then refine poles, residues and residual together by nonlinear least squares (Levenberg-
   Marquardt) on the complex log of ``H``, keeping the result only if it lowers the weighted error.
   Residues and residual fix the zeros and the gain, so this refines poles, zeros and gain together
   in a form whose realisation is direct. Each pole may move only within two standard errors of
   its band fit: model error at the band's edges (modes beyond them) would otherwise pull every
   pole a little to buy a small gain there. Steps 1-4 run again on ``H / H_fit``, where modes
   hidden beside stronger ones show; what they add is kept only if it lowers the error.

Weights: the variance of ``ln H1`` from ``n`` averages is about ``(1 - g2) / (2 n g2)`` in each of
its real and imaginary parts (the random error of a frequency-response estimate, Bendat &
Piersol, *Random Data*, chapter 9), so the fits weight ``ln H`` by ``g2 / (1 - g2)`` (``1 - g2``
floored at ``1e-4``: noise-free data weigh equally). The global fits also weigh each octave alike
(a factor ``1 / f``): on an analyzer's linear grid the top octave holds half the lines and would
otherwise trade errors in the low modes for tiny gains at the top. They run on a subset of lines,
every line near a pole or zero and sparser ones between (each weighted by the lines it stands
for), which keeps them fast on fine grids.

The model is returned as a real *modal (parallel)* state space, one 2x2 block per pole pair in
the order of the mode table: ``A_k = [[0, 1], [-w_k^2, -2 zeta_k w_k]]``, ``B_k = [0, beta_k]``,
``C_k = [b0_k / beta_k, b1_k / beta_k]`` where ``(b1_k s + b0_k) / (s^2 + 2 zeta_k w_k s + w_k^2)``
is mode k's partial fraction and ``beta_k = sqrt(|b0_k|)``; ``D`` is the quasi-static residual. Its
DC gain ``D + sum b0_k / w_k^2`` and its feedthrough are those of the fitted FRF, signs included,
which is what a positive-feedback design needs. Zeros are the transmission zeros of that state
space (``ppftool.statespace``), not polynomial roots.
"""

from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.signal

from ppftool.errors import DataError, ParameterError
from ppftool.ratfit import fit_rational
from ppftool.statespace import (
    frequency_response,
    pole_frequency_damping,
    transmission_zeros,
    upper_half,
)

# 1 - coherence is floored here: weights stop growing above coherence 0.9999.
_INCOHERENCE_FLOOR = 1e-4
# a peak must stand this many local noise standard deviations (in dB) above its baseline; noise
# peaks of 5 sigma occur among the tens of thousands of lines of a fine analyzer grid
_NOISE_GATE = 8.0
# a band fit must beat a constant with an F statistic at least this large (pure noise gives ~1),
# and explain at least this share of the band's deviation from a constant (1 - 1 / 2.5 = 60 %)
_SIGNIFICANCE = 25.0
_RELEVANCE = 2.5
# DC-leakage lines of a Welch estimate that the default band leaves out
_LOW_EDGE_LINES = 16
_PASSES = 2
# the most damping a resonance peak of a lightly damped structure can have
_MAX_ZETA = 0.2
# band fits: a pole pair over a quartic, i.e. the mode, its zeros and a background c0 + c1 s +
# c2 s^2 for the skirts of the modes around (a constant would bias a weak mode on a slope)
_BAND_NUM_ORDER = 4
# the global refinement moves a pole at most this many band-fit standard errors
_TRUST = 2.0


@dataclass(frozen=True)
class IdentifySettings:
    """Parameters of :func:`identify_modes`; defaults suit a ``ppftool measure`` FRF.

    Attributes
    ----------
    prominence_db : float
        How far (dB) a peak of ``|H|`` must stand above its local baseline to count as a resonance.
    fmin, fmax : float or None
        The band to identify in, Hz. ``None``: the measured band minus its edges, i.e. from the
        lowest line with coherence >= ``min_coherence`` but at least 16 lines above DC (the Welch
        window's leakage), to the highest coherent line; a default top that would cut the
        flank of a resonance beyond it moves off that flank (see ``_uncut_top``).
    min_coherence : float
        Peaks are resonances only where the coherence is at least this.
    max_modes : int
        Most pole pairs to identify (a guard; the data decide the number).
    residual : bool
        Allow the constant quasi-static residual for out-of-band modes (kept only if it helps).
    refine : bool
        Run the global nonlinear refinement.
    band_iterations : int
        Most Sanathanan-Koerner iterations per band fit.
    """

    prominence_db: float = 1.0
    fmin: float | None = None
    fmax: float | None = None
    min_coherence: float = 0.9
    max_modes: int = 60
    residual: bool = True
    refine: bool = True
    band_iterations: int = 30

    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the option of the first bad value."""
        if not (np.isfinite(self.prominence_db) and self.prominence_db > 0):
            raise ParameterError(
                "--prominence-db", f"must be a positive number of dB (got {self.prominence_db!r})"
            )
        if not (np.isfinite(self.min_coherence) and 0 <= self.min_coherence < 1):
            raise ParameterError(
                "--min-coherence", f"must lie in [0, 1) (got {self.min_coherence!r})"
            )
        for name in ("fmin", "fmax"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value >= 0):
                raise ParameterError(f"--{name}", f"must be a frequency >= 0 Hz (got {value!r})")
        if self.fmin is not None and self.fmax is not None and self.fmin >= self.fmax:
            raise ParameterError(
                "--fmin", f"must be below --fmax (got {self.fmin:g} Hz >= {self.fmax:g} Hz)"
            )
        if not (isinstance(self.max_modes, int) and self.max_modes >= 1):
            raise ParameterError(
                "--max-modes", f"must be a whole number >= 1 (got {self.max_modes!r})"
            )
        if not (isinstance(self.band_iterations, int) and self.band_iterations >= 0):
            raise ParameterError(
                "--band-iterations", f"must be a whole number >= 0 (got {self.band_iterations!r})"
            )


@dataclass(frozen=True)
class ModeTable:
    """One row per identified pole pair, by frequency.

    ``band_lo_hz``, ``band_hi_hz`` are the band the pair was found and first fitted in;
    ``band_fit_error_db`` is the final model's coherence-weighted RMS of ``20 log10 |H_fit / H|``
    over that band.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    band_lo_hz: np.ndarray
    band_hi_hz: np.ndarray
    band_fit_error_db: np.ndarray


@dataclass(frozen=True)
class Identification:
    """What :func:`identify_modes` found.

    Attributes
    ----------
    poles, zeros : ndarray of complex
        One per conjugate pair, positive imaginary part, rad/s, by frequency. ``zeros`` are the
        transmission zeros of the state space (real zeros, if any, are not listed).
    gain : float
        ``H_fit(s) = gain * prod(s - z) / prod(s - p)`` over every finite zero and pole, conjugates
        included.
    dc_gain : float
        ``H_fit(0)``.
    A, B, C, D : ndarray
        The fitted plant as a real modal state space (see the module docstring), SISO, stable,
        minimal.
    freq_hz : ndarray
        The measurement grid.
    H_fit : ndarray of complex
        The state space's response on ``freq_hz``.
    modes : ModeTable
        The per-mode table (rows in the order of ``poles`` and of the state-space blocks).
    fit_error_db : float
        Coherence-weighted RMS of ``20 log10 |H_fit / H|`` over the fitted band (weights: the
        coherence, on lines with coherence >= ``min_coherence``).
    fmin, fmax : float
        The fitted band, Hz.
    residual : float
        The constant quasi-static residual of the out-of-band modes, which is ``D`` (0 when it
        did not lower the error).
    refined : bool
        Whether the global refinement was kept.
    initial_fit_error_db : float
        ``fit_error_db`` before the global refinement.
    """

    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    dc_gain: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    freq_hz: np.ndarray
    H_fit: np.ndarray
    modes: ModeTable
    fit_error_db: float
    fmin: float
    fmax: float
    residual: float
    refined: bool
    initial_fit_error_db: float


@dataclass(frozen=True)
class _Pair:
    """A quadratic factor ``s^2 + 2 zeta w s + w^2`` (w in rad/s)."""

    omega: float
    zeta: float

    def factor(self, s):
        """The factor normalised to unit DC gain."""
        return (s * s + 2 * self.zeta * self.omega * s + self.omega**2) / self.omega**2


@dataclass(frozen=True)
class _Section:
    """A pole pair found by a band fit, with the band and the fit's standard errors."""

    pole: _Pair
    band: tuple[float, float]
    sigma_log_omega: float
    sigma_zeta: float


@dataclass
class _Peeled:
    """What peeling found: pole pairs (with their bands) and the zero pairs divided with them."""

    sections: list
    zeros: list


@dataclass(frozen=True)
class _Modal:
    """``sum_k (b1_k s + b0_k) / (s^2 + 2 zeta_k w_k s + w_k^2) + feedthrough``, w in rad/s."""

    omega: np.ndarray
    zeta: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    feedthrough: float

    def response(self, s):
        q = s[:, None] ** 2 + 2 * self.zeta * self.omega * s[:, None] + self.omega**2
        return ((self.b1 * s[:, None] + self.b0) / q).sum(axis=1) + self.feedthrough


def identify_modes(
    freq_hz, H, coherence, settings: IdentifySettings | None = None
) -> Identification:
    """Identify the poles, zeros and gain of a SISO plant from its measured FRF.

    Parameters
    ----------
    freq_hz : array_like of float, shape (F,)
        The measurement grid, Hz, increasing.
    H : array_like of complex, shape (F,)
        The FRF (e.g. ``/measure/H``).
    coherence : array_like of float, shape (F,)
        Its magnitude-squared coherence.
    settings : IdentifySettings, optional

    Returns
    -------
    Identification

    Raises
    ------
    ParameterError
        A bad setting, or a band outside the data (``--fmin``, ``--fmax``).
    DataError
        Non-finite ``H``, no coherent line in the band, or no resonance in it.

    Examples
    --------
    >>> f = np.arange(1, 2001) * 0.25
    >>> s = 2j * np.pi * f
    >>> w, wz = 2 * np.pi * 100, 2 * np.pi * 120
    >>> H = (s**2 + 0.02 * wz * s + wz**2) / (s**2 + 0.02 * w * s + w**2)
    >>> ident = identify_modes(f, H, np.ones_like(f))
    >>> round(float(ident.modes.freq_hz[0]), 6), round(float(ident.modes.zeta[0]), 6)
    (100.0, 0.01)
    """
    settings = settings or IdentifySettings()
    settings.validate()
    f, H, coherence = _checked(freq_hz, H, coherence)
    lo, hi = _band(f, H, coherence, settings)
    inside = (f >= lo) & (f <= hi)
    fb, Hb, gb = f[inside], H[inside], coherence[inside]
    if not np.any(gb >= settings.min_coherence):
        raise DataError(f"all coherence below {settings.min_coherence:g} in {lo:g}-{hi:g} Hz")
    s = 2j * np.pi * fb
    weight = gb / np.maximum(1 - gb, _INCOHERENCE_FLOOR)
    noise_db = _local_noise_db(20 * np.log10(np.abs(Hb)))
    # the global fits weigh each octave alike (see the module docstring)
    octave_weight = weight * (fb[0] / fb)

    peeled = _Peeled([], [])
    modal, initial_error, refined = None, None, False
    residue = Hb
    for _ in range(_PASSES):
        known = len(peeled.sections)
        if not _peel(fb, residue, gb, weight, noise_db, peeled, settings):
            break
        omega = np.array([sec.pole.omega for sec in peeled.sections])
        zeta = np.array([sec.pole.zeta for sec in peeled.sections])
        if modal is not None:  # keep the refined values of the pairs found before
            omega[:known], zeta[:known] = modal.omega, modal.zeta
        lines, share = _fit_lines(fb, [sec.pole for sec in peeled.sections] + peeled.zeros)
        fit_s, fit_H, fit_w = s[lines], Hb[lines], octave_weight[lines] * share
        candidate = _residues(omega, zeta, fit_s, fit_H, fit_w, settings.residual)
        if initial_error is None:
            initial_error = _fit_error_db(candidate.response(s), Hb, gb, settings.min_coherence)
        accepted = False
        if settings.refine:
            candidate, accepted = _refine(candidate, peeled.sections, fit_s, fit_H, fit_w)
        if modal is not None and _log_cost(candidate.response(s), Hb, octave_weight) >= _log_cost(
            modal.response(s), Hb, octave_weight
        ):
            del peeled.sections[known:]  # the pairs found on H / H_fit did not improve the fit
            break
        modal, refined = candidate, refined or accepted
        residue = Hb / modal.response(s)
    if modal is None:
        raise DataError(
            f"no resonance above {settings.prominence_db:g} dB prominence with coherence > "
            f"{settings.min_coherence:g} in {lo:g}-{hi:g} Hz"
        )
    return _result(
        modal, peeled.sections, f, H, coherence, inside, lo, hi, settings, refined, initial_error
    )


def _checked(freq_hz, H, coherence):
    f = np.asarray(freq_hz, dtype=float)
    H = np.asarray(H, dtype=complex)
    g = np.asarray(coherence, dtype=float)
    if f.ndim != 1 or H.shape != f.shape or g.shape != f.shape:
        raise DataError(
            "freq_hz, H and coherence must be 1-D of one length "
            f"(got {f.shape}, {H.shape}, {g.shape})"
        )
    if f.size < 16 or not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0):
        raise DataError("freq_hz must hold at least 16 finite, increasing frequencies")
    bad = ~np.isfinite(H)
    if np.any(bad):
        raise DataError(
            f"H holds NaN or infinite values at {np.count_nonzero(bad)} of {H.size} lines"
        )
    if not np.all(np.isfinite(g)):
        raise DataError("coherence holds NaN or infinite values")
    return f, H, np.clip(g, 0.0, 1.0)


def _band(f, H, coherence, settings):
    coherent = np.flatnonzero((coherence >= settings.min_coherence) & (f > 0))
    df = f[1] - f[0]
    if coherent.size:
        lo = (
            settings.fmin
            if settings.fmin is not None
            else max(f[coherent[0]], _LOW_EDGE_LINES * df)
        )
        hi = settings.fmax if settings.fmax is not None else f[coherent[-1]]
    else:
        lo = settings.fmin if settings.fmin is not None else _LOW_EDGE_LINES * df
        hi = settings.fmax if settings.fmax is not None else f[-1]
    if settings.fmin is not None and not f[0] <= lo < f[-1]:
        raise ParameterError(
            "--fmin", f"must lie in the measured {f[0]:g}-{f[-1]:g} Hz (got {lo:g} Hz)"
        )
    if settings.fmax is not None and not f[0] < hi <= f[-1]:
        raise ParameterError(
            "--fmax", f"must lie in the measured {f[0]:g}-{f[-1]:g} Hz (got {hi:g} Hz)"
        )
    if lo >= hi:
        option = "--fmin" if settings.fmin is not None else "--fmax"
        raise ParameterError(
            option, f"the band {lo:g}-{hi:g} Hz is empty (fmin must be below fmax)"
        )
    if np.count_nonzero((f >= lo) & (f <= hi)) < 16:
        raise ParameterError(
            "--fmin", f"the band {lo:g}-{hi:g} Hz holds fewer than 16 measured lines"
        )
    if settings.fmax is None and coherent.size:
        hi = _uncut_top(f, H, coherence, lo, hi, settings)
    return float(lo), float(hi)


def _uncut_top(f, H, coherence, lo, hi, settings):
    """Move a default band top off the flank of a resonance beyond the data.

    A band that ends on the rising flank of a resonance it does not hold cannot be fitted without
    that resonance, and the resonance cannot be identified without its peak (the thesis beam's
    mode 11, 1004 Hz, just beyond the default 1000 Hz analyzer band). If the response rises from
    the last anti-resonance below ``hi`` to the top of the data, with no resonance in between, the
    top moves back to that anti-resonance plus half its distance to the resonance below it.
    """
    lines = np.flatnonzero((f >= lo) & (f <= hi))
    db = 20 * np.log10(np.abs(H[lines]))
    gate = _NOISE_GATE * _local_noise_db(db)
    peaks, prominence = _peaks(db, settings.prominence_db)
    peaks = peaks[(prominence >= gate[peaks]) & (coherence[lines[peaks]] >= settings.min_coherence)]
    valleys, depth = _peaks(-db, settings.prominence_db)
    valleys = valleys[depth >= gate[valleys]]
    if not valleys.size:
        return hi
    v = valleys[-1]
    below = peaks[peaks < v]
    if peaks[peaks > v].size or not below.size:
        return hi
    rising = db[v:]
    # the flank: the curve's highest point among its last 5 % of lines, well above the valley
    if (
        np.argmax(rising) >= rising.size * 0.95 - 1
        and rising[-1] - rising[0] >= settings.prominence_db
    ):
        return float(f[lines[v]] + (f[lines[v]] - f[lines[below[-1]]]) / 2)
    return hi


def _local_noise_db(db, lag=4, half_window=128):
    """Local standard deviation of the scatter of a dB curve, from its second differences.

    For independent errors of standard deviation sigma the second difference has variance
    6 sigma^2; a running median of its magnitude ignores the few lines where a resonance bends the
    curve. The differences span ``lag`` lines because a windowed (Welch) estimate's errors are
    correlated over the window's main lobe, which would hide them from adjacent-line differences.
    """
    d2 = np.abs(db[2 * lag :] - 2 * db[lag:-lag] + db[: -2 * lag])
    d2 = np.concatenate([np.full(lag, d2[0]), d2, np.full(lag, d2[-1])])
    med = scipy.ndimage.median_filter(d2, size=2 * half_window + 1, mode="nearest")
    return 1.4826 * med / np.sqrt(6.0)


def _peel(f, R, coherence, weight, noise_db, peeled: _Peeled, settings: IdentifySettings) -> bool:
    """Steps 1-3 of the module docstring on the residual ``R``; adds to ``peeled``.

    Returns whether any pole pair was added.
    """
    s = 2j * np.pi * f
    df = f[1] - f[0]
    R = R.copy()
    rejected: list[float] = []
    added = False
    while len(peeled.sections) < settings.max_modes:
        db = 20 * np.log10(np.abs(R))
        peaks, prominence = _peaks(db, settings.prominence_db)
        resonant = [
            k
            for k, p in sorted(zip(peaks, prominence), key=lambda kp: -kp[1])
            if coherence[k] >= settings.min_coherence and p >= _NOISE_GATE * noise_db[k]
        ]
        found = [sec.pole for sec in peeled.sections]
        qualifying = [
            k
            for k in resonant
            if not _near(f[k], found + peeled.zeros, df)
            and not any(abs(f[k] - r) <= 2 * df for r in rejected)
        ]
        if not qualifying:
            break
        k = qualifying[0]
        # the band of a peak stops short of the other resonances, found or still to find
        barriers = np.array(
            [f[j] for j in resonant if j != k] + [p.omega / (2 * np.pi) for p in found]
        )
        fitted = _fit_peak(f, R, db, weight, k, barriers, settings)
        if fitted is None:
            rejected.append(f[k])
            continue
        section, zero = fitted
        peeled.sections.append(section)
        R = R * section.pole.factor(s)
        if zero is not None:
            peeled.zeros.append(zero)
            R = R / zero.factor(s)
        added = True
    return added


def _peaks(db, prominence_db):
    """Peaks of a dB curve and their prominences.

    On a grid of more than 8192 lines the curve is first max-pooled over blocks of ``q`` lines
    (``q`` the ratio, rounded down): prominence is a walk from each local maximum to the next
    higher one, and on a fine noisy grid the walks from noise wiggles on a flank, down to the
    valley and up again, cost more than all the rest of the identification. Pooling keeps every
    peak's height and changes a valley's depth by at most the curve's variation over ``q`` lines.
    """
    q = max(1, db.size // 8192)
    if q == 1:
        peaks, props = scipy.signal.find_peaks(db, prominence=prominence_db)
        return peaks, props["prominences"]
    blocks = db[: db.size // q * q].reshape(-1, q)
    pooled, props = scipy.signal.find_peaks(blocks.max(axis=1), prominence=prominence_db)
    return pooled * q + blocks[pooled].argmax(axis=1), props["prominences"]


def _near(freq, pairs, df) -> bool:
    """Whether ``freq`` (Hz) lies within the exclusion zone of one of ``pairs``."""
    return any(abs(freq - pair.omega / (2 * np.pi)) <= _exclusion(pair, df) for pair in pairs)


def _exclusion(pair: _Pair, df) -> float:
    """Half-width (Hz) around a pair within which another peak is taken for its own leftover."""
    return max(3 * df, 3 * abs(pair.zeta) * pair.omega / (2 * np.pi))


def _fit_peak(f, R, db, weight, k, barriers, settings):
    """Fit the peak at line ``k`` and a neighbouring anti-resonance; None if it is no resonance."""
    df = f[1] - f[0]
    fpk = f[k]
    below, above = barriers[barriers < fpk], barriers[barriers > fpk]
    il = int(np.searchsorted(f, below.max())) if below.size else 0
    ir = int(np.searchsorted(f, above.min())) if above.size else f.size - 1
    left = _valley(db, il, k, settings.prominence_db, side=-1)
    right = _valley(db, k, ir, settings.prominence_db, side=+1)
    measured_width = _half_width(f, db, k, il, ir)
    nearest = min((abs(f[v] - fpk) for v in (left, right) if v is not None), default=4 * df)
    half_width = max(measured_width if measured_width is not None else nearest / 2, df)
    # the core every band holds: the peak and its flanks, within half-way to the next peak
    core = (
        max(fpk - 2.5 * half_width, (f[il] + fpk) / 2),
        min(fpk + 2.5 * half_width, (f[ir] + fpk) / 2),
    )
    # bands with either neighbouring anti-resonance (unless the other one crowds the peak), and the
    # peak's own neighbourhood alone; the fit that pins the pole best wins
    variants = [
        (valley, side, other)
        for valley, side, other in ((right, +1, left), (left, -1, right))
        if valley is not None and (other is None or not core[0] < f[other] < core[1])
    ]
    if not variants and (left is not None or right is not None):  # both crowd the peak: the nearer
        nearer_left = right is None or (left is not None and fpk - f[left] < f[right] - fpk)
        variants = [(left, -1, None) if nearer_left else (right, +1, None)]
    fits = []
    for valley, side, other in [*variants, (None, 0, None)]:
        band = _peak_band(f, k, il, ir, core, valley, side, other, half_width)
        near = [valley] if valley is not None else [v for v in (left, right) if v is not None]
        found = _fit_band(f, R, weight, band, fpk, near, measured_width, half_width, settings)
        if found is not None:
            fits.append(found)
    # a fit that claims its anti-resonance's zero pair comes first: dividing out a pole without
    # its zero would leave a hump between the neighbouring anti-resonances, a peak of nothing
    with_zero = [fit for fit in fits if fit[1] is not None]
    if not fits:
        return None
    section, zero = min(with_zero or fits, key=lambda fit: _pole_uncertainty(fit[0]))
    return section, zero


def _pole_uncertainty(section: _Section) -> float:
    """How loosely a band fit pins its pole: standard errors relative to the damping."""
    zeta = max(section.pole.zeta, 1e-9)
    return (section.sigma_log_omega / zeta) ** 2 + (section.sigma_zeta / zeta) ** 2


def _valley(db, i0, i1, prominence_db, side):
    """The lowest line strictly between ``i0`` and ``i1`` if the curve rises again beyond it."""
    if i1 - i0 < 2:
        return None
    v = i0 + 1 + int(np.argmin(db[i0 + 1 : i1]))
    far = db[i0 : v + 1] if side < 0 else db[v : i1 + 1]
    return v if far.max() - db[v] >= prominence_db else None


def _half_width(f, db, k, il, ir):
    """Half the -3 dB width of the peak at ``k`` (Hz), or None if it is shallower than 3 dB."""
    level = db[k] - 3.0
    lo = np.flatnonzero(db[il : k + 1] < level)
    hi = np.flatnonzero(db[k : ir + 1] < level)
    if not lo.size or not hi.size:
        return None
    return (f[k + hi[0]] - f[il + lo[-1]]) / 2


def _peak_band(f, k, il, ir, core, valley, side, other, half_width):
    """Lines of the band for the peak at ``k``: its core and the anti-resonance ``valley``.

    The band reaches beyond the valley by half its distance from the peak, stops half-way to a
    neighbouring peak, and never reaches the anti-resonance ``other`` on the far side.
    """
    df = f[1] - f[0]
    fpk = f[k]
    lo_limit, hi_limit = (f[il] + fpk) / 2, (f[ir] + fpk) / 2
    if valley is None:
        lo, hi = fpk - 6 * half_width, fpk + 6 * half_width
    else:
        fv = f[valley]
        beyond = max(abs(fv - fpk) / 2, 2 * half_width, 3 * df)
        if side > 0:
            lo, hi = min(core[0], 2 * fpk - fv), fv + beyond
            hi_limit = (fv + f[ir]) / 2 if ir < f.size - 1 else f[ir]
        else:
            lo, hi = fv - beyond, max(core[1], 2 * fpk - fv)
            lo_limit = (fv + f[il]) / 2 if il > 0 else f[il]
        if other is not None:
            if side > 0:
                lo_limit = max(lo_limit, (f[other] + core[0]) / 2)
            else:
                hi_limit = min(hi_limit, (f[other] + core[1]) / 2)
    return np.flatnonzero((f >= max(lo, lo_limit)) & (f <= min(hi, hi_limit)))


def _fit_band(f, R, weight, lines, fpk, valleys, measured_width, half_width, settings):
    """The band fit on ``lines``: (section, zero pair or None), or None if it shows no resonance.

    ``valleys`` are the lines of the anti-resonances whose zero pair the fit may claim.
    """
    if lines.size < 8:
        return None
    df = f[1] - f[0]
    # on a fine grid, every few lines suffice: at most ~400 of them, 8 or more per half-width
    stride = max(1, min(lines.size // 400, int(half_width / (8 * df))))
    lines = lines[::stride]
    fb, Rb = f[lines], R[lines]
    wb = weight[lines] * stride / np.abs(Rb) ** 2  # inverse variance of R, from that of ln R
    try:
        fit = fit_rational(
            2 * np.pi * fb, Rb, wb, _BAND_NUM_ORDER, 2, iterations=settings.band_iterations
        )
    except (ValueError, np.linalg.LinAlgError):
        return None
    complex_poles = fit.poles[fit.poles.imag > 0]
    if complex_poles.size != 1:
        return None
    p = complex(-abs(complex_poles[0].real), complex_poles[0].imag)  # reflect an unstable pair
    freq, zeta = (float(v[0]) for v in pole_frequency_damping([p]))
    tolerance = max(2 * df, 2 * half_width)
    if valleys:
        tolerance = max(tolerance, 0.6 * min(abs(f[v] - fpk) for v in valleys))
    if not (fb[0] <= freq <= fb[-1] and abs(freq - fpk) <= tolerance and zeta < _MAX_ZETA):
        return None
    if measured_width is not None and zeta * freq > 2 * measured_width + df:
        return None  # far broader than the peak seen: not its pole pair
    error = np.abs(1 - fit.response(2 * np.pi * fb) / Rb) ** 2
    const = np.sum(wb * Rb) / np.sum(wb)
    error_const = np.abs(1 - const / Rb) ** 2
    sse, sse_const = np.sum(weight[lines] * error), np.sum(weight[lines] * error_const)
    # F statistic of the extra coefficients over a constant; a windowed estimate's errors are
    # correlated over adjacent lines, so of consecutive lines only every other one counts
    dof = max(lines.size / (2 if stride == 1 else 1) - fit.num.size - 2, 1.0)
    extra = fit.num.size + 1  # coefficients beyond the constant
    if not (
        sse_const >= _RELEVANCE * sse and (sse_const - sse) / extra >= _SIGNIFICANCE * sse / dof
    ):
        return None
    # the anti-resonance's zero pair, so that dividing it out with the pole leaves no hump between
    # valleys: lightly damped, inside the band, on a valley's side and at that valley (the quartic's
    # other roots shape the background and are no zeros of the plant)
    candidates = []
    for v in valleys:
        reach = max(3 * df, 0.5 * abs(f[v] - fpk))
        for z in fit.zeros[fit.zeros.imag > 0]:
            zf = abs(z) / (2 * np.pi)
            if fb[0] <= zf <= fb[-1] and abs(zf - f[v]) <= reach and (zf - fpk) * (f[v] - fpk) > 0:
                if abs(z.real) < _MAX_ZETA * abs(z):
                    candidates.append((abs(zf - f[v]), z))
    zero = None
    if candidates:
        z = min(candidates, key=lambda c: c[0])[1]
        zero = _Pair(abs(z), -z.real / abs(z))
    sigma_log_omega, sigma_zeta = _pole_standard_errors(fit, 2j * np.pi * fb, Rb, wb)
    band = (float(fb[0]), float(fb[-1]))
    section = _Section(_Pair(2 * np.pi * freq, zeta), band, sigma_log_omega, sigma_zeta)
    return section, zero


def _pole_standard_errors(fit, s, R, wb):
    """Standard errors of ``ln w`` and ``zeta`` of a band fit's pole pair (first-order theory).

    The fit ``N(s) / Q(s)``, ``Q = s^2 + 2 zeta w s + w^2``, is linearised in ``ln w``, ``zeta`` and
    the numerator's coefficients; the covariance is ``sigma^2 (J^T J)^-1`` with ``sigma^2`` the
    weighted residual variance, so that model error as well as noise widens it.
    """
    p = fit.poles[np.argmax(fit.poles.imag)]
    omega, zeta = abs(p), -p.real / abs(p)
    model = fit.response(s.imag)
    q = s * s + 2 * zeta * omega * s + omega**2
    columns = [-model * (2 * zeta * omega * s + 2 * omega**2) / q, -model * 2 * omega * s / q]
    columns += [(s / fit.omega_scale) ** k / q for k in range(fit.num.size)]
    J = np.stack(columns, axis=1) * np.sqrt(wb)[:, None]
    J = np.vstack([J.real, J.imag])
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    dof = max(J.shape[0] - J.shape[1], 1)
    variance = np.sum(wb * np.abs(model - R) ** 2) / dof
    covariance = np.linalg.pinv((J / scale).T @ (J / scale)) / np.outer(scale, scale) * variance
    return float(np.sqrt(max(covariance[0, 0], 0.0))), float(np.sqrt(max(covariance[1, 1], 0.0)))


def _fit_lines(f, pairs):
    """The lines the global fits use, and how many lines of the grid each stands for.

    Near a pole or zero pair every line is kept; farther away, where the response is smooth, the
    spacing grows to 1/8 of the distance to the nearest pair (plus its half-power half-width), and
    each kept line's weight counts the lines it stands for, so the sums still approximate the
    whole band's. On a fine analyzer grid this keeps a tenth of the lines.
    """
    df = f[1] - f[0]
    centre = np.array([p.omega for p in pairs]) / (2 * np.pi)
    width = np.abs([p.zeta * p.omega for p in pairs]) / (2 * np.pi)
    distance = np.min(np.abs(f[:, None] - centre) + width, axis=1)
    wanted = np.cumsum(df / np.maximum(distance / 8, df))
    lines = np.flatnonzero(np.diff(np.floor(wanted), prepend=-1.0) > 0)
    return lines, np.diff(np.append(lines, f.size)).astype(float)


def _modal_columns(omega, zeta, s):
    """``w^2 / Q`` and ``w s / Q`` for every pair (Q its quadratic): the residue regressors."""
    q = s[:, None] ** 2 + 2 * zeta * omega * s[:, None] + omega**2
    return omega**2 / q, omega * s[:, None] / q, q


def _residues(omega, zeta, s, H, weight, allow_residual: bool) -> _Modal:
    """Residues (and the quasi-static residual) for fixed poles by weighted linear least squares.

    Minimises ``sum w |H - H_fit|^2 / |H|^2``, the linearisation of the log error at ``H``; the
    constant term is kept only if it lowers that error by more than 1 %.
    """
    c0, c1, _ = _modal_columns(omega, zeta, s)
    sqrt_wr = np.sqrt(weight) / np.abs(H)
    best = None
    for with_residual in (False, True) if allow_residual else (False,):
        columns = [c0, c1] + ([np.ones((s.size, 1))] if with_residual else [])
        M = np.hstack(columns) * sqrt_wr[:, None]
        A = np.vstack([M.real, M.imag])
        b = np.concatenate([(H * sqrt_wr).real, (H * sqrt_wr).imag])
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        theta = np.linalg.lstsq(A / scale, b, rcond=None)[0] / scale
        sse = float(np.sum((A @ theta - b) ** 2))
        if best is None or sse < 0.99 * best[0]:
            best = (sse, theta, with_residual)
    _, theta, with_residual = best
    n = omega.size
    return _Modal(
        omega=omega,
        zeta=zeta,
        b0=theta[:n] * omega**2,
        b1=theta[n : 2 * n] * omega,
        feedthrough=float(theta[2 * n]) if with_residual else 0.0,
    )


def _log_cost(H_fit, H, weight) -> float:
    return float(np.sum(weight * np.abs(np.log(H_fit / H)) ** 2))


def _refine(modal: _Modal, sections, s, H, weight) -> tuple[_Modal, bool]:
    """Refine poles, residues and residual together on the complex log of ``H``.

    The residues fix the zeros and the gain, so this refines all of them at once. Each pole stays
    within ``_TRUST`` standard errors of its band fit (``sections``, in ``modal``'s order), so that
    it remains the pole its peak supports: the global fit polishes what each peak says and cannot
    buy a small gain elsewhere by leaving it (model error at the band's edges, from modes beyond
    them, would otherwise pull every pole). Returns the model and whether the refinement lowered
    the weighted error (if not, ``modal`` itself).
    """
    sqrt_w = np.sqrt(weight)
    n = modal.omega.size
    with_residual = modal.feedthrough != 0.0

    def unpack(theta):
        omega, zeta = np.exp(theta[:n]), theta[n : 2 * n]
        d = float(theta[4 * n]) if with_residual else 0.0
        return _Modal(omega, zeta, theta[2 * n : 3 * n] * omega**2, theta[3 * n : 4 * n] * omega, d)

    def residual(theta):
        return sqrt_w * np.log(unpack(theta).response(s) / H)

    def jacobian(theta):
        m = unpack(theta)
        c0, c1, q = _modal_columns(m.omega, m.zeta, s)
        term = (m.b1 * s[:, None] + m.b0) / q
        d_log_w = (
            (m.b1 * s[:, None] + 2 * m.b0)
            - term * (2 * m.zeta * m.omega * s[:, None] + 2 * m.omega**2)
        ) / q
        d_zeta = -term * 2 * m.omega * s[:, None] / q
        blocks = [d_log_w, d_zeta, c0, c1] + ([np.ones((s.size, 1))] if with_residual else [])
        return np.hstack(blocks) * (sqrt_w / m.response(s))[:, None]

    log_w = np.log([sec.pole.omega for sec in sections])
    zeta = np.array([sec.pole.zeta for sec in sections])
    reach_w = _TRUST * np.array([sec.sigma_log_omega for sec in sections])
    reach_z = _TRUST * np.array([sec.sigma_zeta for sec in sections])
    free = np.full(2 * n + with_residual, np.inf)
    lower = np.concatenate([log_w - reach_w, np.maximum(zeta - reach_z, 1e-6), -free])
    upper = np.concatenate([log_w + reach_w, np.minimum(zeta + reach_z, 0.5), free])
    theta0 = np.concatenate(
        [np.log(modal.omega), modal.zeta, modal.b0 / modal.omega**2, modal.b1 / modal.omega]
        + ([[modal.feedthrough]] if with_residual else [])
    )
    theta = _levenberg_marquardt(residual, jacobian, np.clip(theta0, lower, upper), lower, upper)
    candidate = unpack(theta)
    if _log_cost(candidate.response(s), H, weight) < _log_cost(modal.response(s), H, weight):
        return candidate, True
    return modal, False


def _levenberg_marquardt(residual, jacobian, theta, lower, upper, iterations=10, tol=1e-6):
    """Minimise ``sum |residual(theta)|^2`` (complex residuals) within box bounds.

    Levenberg-Marquardt with Marquardt's diagonal scaling on the normal equations, steps projected
    onto the box. ``scipy.optimize.least_squares`` does the same job, but its SVD of the tall
    Jacobian (two rows per line, tens of thousands of lines) costs ten times more per step than
    these p x p normal equations.
    """
    r = residual(theta)
    cost = float(np.vdot(r, r).real)
    damping = 1e-3
    for _ in range(iterations):
        J = jacobian(theta)
        Jr = np.vstack([J.real, J.imag])  # real BLAS on the stacked parts: 5x faster than complex
        normal = Jr.T @ Jr
        gradient = Jr.T @ np.concatenate([r.real, r.imag])
        diagonal = np.maximum(np.diag(normal), 1e-300)
        while True:
            try:
                step = np.linalg.solve(normal + damping * np.diag(diagonal), -gradient)
            except np.linalg.LinAlgError:
                step = None
            if step is not None:
                trial = np.clip(theta + step, lower, upper)
                r_trial = residual(trial)
                cost_trial = float(np.vdot(r_trial, r_trial).real)
                if cost_trial < cost:
                    break
            damping *= 10
            if damping > 1e12:
                return theta
        decrease = cost - cost_trial
        theta, r, cost = trial, r_trial, cost_trial
        damping = max(damping / 10, 1e-9)
        if decrease <= tol * cost:
            break
    return theta


def _fit_error_db(H_fit, H, coherence, min_coherence) -> float:
    """Coherence-weighted RMS of ``20 log10 |H_fit / H|`` over coherent lines (all, if none is)."""
    e = 20 * np.log10(np.abs(H_fit / H))
    w = np.where(coherence >= min_coherence, coherence, 0.0)
    if not np.any(w > 0):
        w = coherence + 1e-300
    return float(np.sqrt(np.sum(w * e**2) / np.sum(w)))


def _state_space(modal: _Modal):
    """The modal realisation of the module docstring: a 2x2 block per pair, in ``modal``'s order."""
    n = modal.omega.size
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 1))
    C = np.zeros((1, 2 * n))
    i = 2 * np.arange(n)
    beta = np.sqrt(np.abs(modal.b0))
    beta[beta == 0] = 1.0
    A[i, i + 1] = 1.0
    A[i + 1, i] = -(modal.omega**2)
    A[i + 1, i + 1] = -2 * modal.zeta * modal.omega
    B[i + 1, 0] = beta
    C[0, i] = modal.b0 / beta
    C[0, i + 1] = modal.b1 / beta
    return A, B, C, np.array([[modal.feedthrough]])


def _result(modal, sections, f, H, coherence, inside, lo, hi, settings, refined, initial_error):
    order = np.argsort(modal.omega)
    modal = _Modal(
        modal.omega[order], modal.zeta[order], modal.b0[order], modal.b1[order], modal.feedthrough
    )
    sections = [sections[i] for i in order]
    A, B, C, D = _state_space(modal)
    H_fit = frequency_response(A, B, C, D, f)[:, 0, 0]
    poles_all = np.linalg.eigvals(A)
    zeros_all = transmission_zeros(A, B, C, D)
    # zpk gain from one point of the response: H(s0) prod(s0 - p) / prod(s0 - z), in logs
    s0 = 2j * np.pi * np.sqrt(lo * hi)
    h0 = modal.response(np.array([s0]))[0]
    gain = float(
        (h0 * np.exp(np.sum(np.log(s0 - poles_all)) - np.sum(np.log(s0 - zeros_all)))).real
    )
    freq, zeta = pole_frequency_damping(upper_half(poles_all))
    band_errors = [
        _fit_error_db(H_fit[lines], H[lines], coherence[lines], settings.min_coherence)
        for lines in ((f >= sec.band[0]) & (f <= sec.band[1]) for sec in sections)
    ]
    table = ModeTable(
        freq_hz=freq,
        zeta=zeta,
        band_lo_hz=np.array([sec.band[0] for sec in sections]),
        band_hi_hz=np.array([sec.band[1] for sec in sections]),
        band_fit_error_db=np.array(band_errors),
    )
    return Identification(
        poles=upper_half(poles_all),
        zeros=upper_half(zeros_all),
        gain=gain,
        dc_gain=float(modal.feedthrough + np.sum(modal.b0 / modal.omega**2)),
        A=A,
        B=B,
        C=C,
        D=D,
        freq_hz=f,
        H_fit=H_fit,
        modes=table,
        fit_error_db=_fit_error_db(
            H_fit[inside], H[inside], coherence[inside], settings.min_coherence
        ),
        fmin=lo,
        fmax=hi,
        residual=modal.feedthrough,
        refined=refined,
        initial_fit_error_db=initial_error,
    )


def identify_record(result: Identification) -> dict:
    """The ``/identify`` group's content (see docs/FORMAT.md)."""
    m = result.modes
    return {
        "poles": result.poles,
        "zeros": result.zeros,
        "gain": float(result.gain),
        "dc_gain": float(result.dc_gain),
        "A": result.A,
        "B": result.B,
        "C": result.C,
        "D": result.D,
        "H_fit": result.H_fit,
        "modes": {
            "freq_hz": m.freq_hz,
            "zeta": m.zeta,
            "band_lo_hz": m.band_lo_hz,
            "band_hi_hz": m.band_hi_hz,
            "band_fit_error_db": m.band_fit_error_db,
        },
        "fit_error_db": float(result.fit_error_db),
        "initial_fit_error_db": float(result.initial_fit_error_db),
        "fmin": float(result.fmin),
        "fmax": float(result.fmax),
        "residual": float(result.residual),
        "refined": bool(result.refined),
    }
