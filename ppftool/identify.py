"""The ``identify`` stage: peel pole/zero pairs from a measured FRF, with no human in the loop.

This automates the thesis's interactive procedure (chapter 5, appendix A: FRFID, FINDF, CRVFT,
SUBTF) and then improves on it:

1. *Find* resonances: peaks of ``|R|`` in dB (``R`` is the FRF with every pair found so far divided
   out) whose prominence over their local baseline is at least ``prominence_db``, where coherence
   is at least ``min_coherence`` within 3 lines of the peak (a window's leakage lowers it at a
   poorly resolved peak itself), and which stand 8 local noise standard deviations out of the
   scatter of the data (a noise wiggle is no resonance).
2. *Fit* each, most prominent first, with :func:`ppftool.numerics.ratfit.fit_rational` (Levy start,
   Sanathanan-Koerner refinement, weights from the coherence) on a band holding its pole pair and
   a neighbouring anti-resonance: a pole pair over a quartic, i.e. the mode, its zero pair and a
   background ``c0 + c1 s + c2 s^2`` for the skirts of the modes around it. The band above, the
   band below and the peak's own neighbourhood are all tried; among the fits that claim their
   anti-resonance's zero pair (else among all), the one whose pole has the smallest standard
   error wins, unless the fit on the peak's own neighbourhood disagrees with it by more than 5 %
   of the damping: the pole is then that fit's, its standard errors reach the other band's, and
   the winner's pole and zero are what is divided out. The pole pair is kept if it is complex
   (reflected into the left half plane if the fit put it in the right), lies at the peak and is no
   broader than it; the zero pair is kept if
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
   its band fit (half its damping with fewer than 5 lines in its half-power band): model error at
   the band's edges (modes beyond them) would otherwise pull every pole a little to buy a small
   gain there. With the estimate's ``window`` known, the refinement compares the window-smeared
   model with the data around the poorly resolved modes. Steps 1-4 run again on ``H / H_fit``,
   where modes hidden beside stronger ones show; what they add is kept only if it lowers the
   error.
5. *Stabilise*: a pair whose absence raises the weighted error by less than 100 times its
   parameters' share of the noise (a pair on an anti-resonance, a leftover) is dropped and the rest
   refined again; then each mode's quality (:mod:`ppftool.identify_quality`).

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
space (``ppftool.numerics.statespace``), not polynomial roots.

The stage's parts: steps 1-3 (peaks, band fits, division) are :mod:`ppftool.identify_peeling`,
step 4 (residues, the global refinement, the modal realisation) :mod:`ppftool.identify_refine`;
this module holds the settings, the band, the passes and the result.
"""

from dataclasses import dataclass

import numpy as np

from ppftool.errors import DataError, ParameterError, require_instance
from ppftool.identify_peeling import NOISE_GATE, Peeled, local_noise_db, peel, prominent_peaks
from ppftool.identify_quality import checked_averages, fit_error_db, mode_quality, quality_notes
from ppftool.identify_refine import (
    Leakage,
    ModalSum,
    fit_lines,
    fit_residues,
    least_supported,
    log_cost,
    refine,
)
from ppftool.numerics.statespace import pole_frequency_damping, transmission_zeros, upper_half
from ppftool.numerics.system import System
from ppftool.units import db

# 1 - coherence is floored here: weights stop growing above coherence 0.9999.
_INCOHERENCE_FLOOR = 1e-4
# DC-leakage lines of a Welch estimate that the default band leaves out
_LOW_EDGE_LINES = 16
# peeling passes: on H, then on H / H_fit (modes hidden beside stronger ones)
_PASSES = 2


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

    Examples
    --------
    >>> IdentifySettings(fmin=20.0, fmax=1000.0).validate()
    >>> IdentifySettings(fmin=1000.0, fmax=20.0).validate()
    Traceback (most recent call last):
        ...
    ppftool.errors.ParameterError: fmin: must be below fmax (got 1000 Hz >= 20 Hz)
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
        """Raise :class:`ParameterError` naming the field of the first bad value."""
        if not (np.isfinite(self.prominence_db) and self.prominence_db > 0):
            raise ParameterError(
                "prominence_db", f"must be a positive number of dB (got {self.prominence_db!r})"
            )
        if not (np.isfinite(self.min_coherence) and 0 <= self.min_coherence < 1):
            raise ParameterError(
                "min_coherence", f"must lie in [0, 1) (got {self.min_coherence!r})"
            )
        for name in ("fmin", "fmax"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value >= 0):
                raise ParameterError(name, f"must be a frequency >= 0 Hz (got {value!r})")
        if self.fmin is not None and self.fmax is not None and self.fmin >= self.fmax:
            raise ParameterError(
                "fmin", f"must be below fmax (got {self.fmin:g} Hz >= {self.fmax:g} Hz)"
            )
        if not (isinstance(self.max_modes, int) and self.max_modes >= 1):
            raise ParameterError(
                "max_modes", f"must be a whole number >= 1 (got {self.max_modes!r})"
            )
        if not (isinstance(self.band_iterations, int) and self.band_iterations >= 0):
            raise ParameterError(
                "band_iterations", f"must be a whole number >= 0 (got {self.band_iterations!r})"
            )


@dataclass(frozen=True)
class ModeTable:
    """One row per identified pole pair, by frequency.

    ``band_lo_hz``, ``band_hi_hz`` are the band the pair was found and first fitted in;
    ``band_fit_error_db`` is the final model's coherence-weighted RMS of ``20 log10 |H_fit / H|``
    over that band. The quality columns (:mod:`ppftool.identify_quality`): ``std_freq_hz``,
    ``std_zeta`` one standard deviation of the frequency and damping; ``coherence`` at the line
    nearest the pole's frequency; ``lines_in_band`` the lines inside the half-power band,
    ``2 zeta f / df``; ``poorly_resolved`` where those are fewer than 5.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    band_lo_hz: np.ndarray
    band_hi_hz: np.ndarray
    band_fit_error_db: np.ndarray
    std_freq_hz: np.ndarray
    std_zeta: np.ndarray
    coherence: np.ndarray
    lines_in_band: np.ndarray
    poorly_resolved: np.ndarray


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
        minimal; :attr:`system` is the same as a :class:`~ppftool.numerics.system.System`.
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
    notes : tuple of str
        One line per problem (:func:`ppftool.identify_quality.quality_notes`): a fit error above
        1 dB, a mode with fewer than 3 lines in its half-power band or a coherence below 0.8 at
        its peak, a pole pair the stabilisation check dropped.
    n_averages : int or None
        The number of averages of the estimate, as given.

    Examples
    --------
    >>> f = np.arange(1, 2001) * 0.25
    >>> s = 2j * np.pi * f
    >>> H = 1e4 / (s**2 + 0.02 * 628.3 * s + 628.3**2)
    >>> ident = identify_modes(f, H, np.ones_like(f))
    >>> ident.system.inputs, ident.system.outputs, ident.A.shape
    (('control',), ('sensor',), (2, 2))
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
    notes: tuple[str, ...] = ()
    n_averages: int | None = None

    @property
    def system(self) -> System:
        """The fitted plant as a :class:`~ppftool.numerics.system.System`, continuous, SISO.

        Input ``"control"``, output ``"sensor"``: the measured path.

        Examples
        --------
        >>> f = np.arange(1, 2001) * 0.25
        >>> s = 2j * np.pi * f
        >>> H = 1 / (s**2 + 0.02 * 628.3 * s + 628.3**2)
        >>> plant = identify_modes(f, H, np.ones_like(f)).system
        >>> plant.inputs, plant.outputs, plant.n_states
        (('control',), ('sensor',), 2)
        """
        return System(self.A, self.B, self.C, self.D, inputs=("control",), outputs=("sensor",))


def identify_modes(
    freq_hz,
    H,
    coherence,
    settings: IdentifySettings | None = None,
    *,
    n_averages: int | None = None,
    window: str | None = None,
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
    n_averages : int, optional
        The number of averages of the estimate (``/measure/n_averages``): the standard deviations
        are then at least the H1 estimator's (only the reported quality depends on it).
    window : str, optional
        The window of a Welch estimate (a scipy name, ``/measure/window`` for a random
        excitation): its leakage is then modelled in the refinement around the modes with fewer
        than ``COARSE_LINES`` lines in their half-power band (``identify_refine.Leakage``). None
        (a periodic, leakage-free excitation, or an unknown one) fits the FRF as it is.

    Returns
    -------
    Identification

    Raises
    ------
    ParameterError
        A bad setting, a band outside the data (``fmin``, ``fmax``), or ``n_averages`` not a
        whole number >= 1.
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
    settings = require_instance(settings or IdentifySettings(), IdentifySettings, "settings")
    settings.validate()
    n_averages = checked_averages(n_averages)
    f, H, coherence = _checked(freq_hz, H, coherence)
    lo, hi = _band(f, H, coherence, settings)
    inside = (f >= lo) & (f <= hi)
    fb, Hb, gb = f[inside], H[inside], coherence[inside]
    if not np.any(gb >= settings.min_coherence):
        raise DataError(f"all coherence below {settings.min_coherence:g} in {lo:g}-{hi:g} Hz")
    s = 2j * np.pi * fb
    weight = gb / np.maximum(1 - gb, _INCOHERENCE_FLOOR)
    # the scatter's gauge, capped by the random error the coherence implies (one average at
    # worst): on a coarse noise-free grid the curvature of the peaks themselves is no noise
    implied_db = (
        20 / np.log(10) * np.sqrt((1 - gb) / (2 * (n_averages or 1) * np.maximum(gb, 1e-3)))
    )
    noise_db = np.minimum(local_noise_db(db(Hb)), implied_db)
    # the global fits weigh each octave alike (see the module docstring)
    octave_weight = weight * (fb[0] / fb)
    df = float(np.median(np.diff(fb)))
    leakage = None if window is None else Leakage.on_grid(window, fb)

    peeled = Peeled([], [])
    modal, initial_error, refined = None, None, False
    residue = Hb
    for _ in range(_PASSES):
        known = len(peeled.sections)
        if not peel(fb, residue, gb, weight, noise_db, peeled, settings):
            break
        omega = np.array([sec.pole.omega for sec in peeled.sections])
        zeta = np.array([sec.pole.zeta for sec in peeled.sections])
        if modal is not None:  # keep the refined values of the pairs found before
            omega[:known], zeta[:known] = modal.omega, modal.zeta
        lines, share = fit_lines(fb, [sec.pole for sec in peeled.sections] + peeled.zeros)
        fit_s, fit_H, fit_w = s[lines], Hb[lines], octave_weight[lines] * share
        candidate = fit_residues(omega, zeta, fit_s, fit_H, fit_w, settings.residual)
        if initial_error is None:
            initial_error = fit_error_db(candidate.response(s), Hb, gb, settings.min_coherence)
        accepted = False
        if settings.refine:
            candidate, accepted = refine(
                candidate, peeled.sections, fit_s, fit_H, fit_w, df=df, leakage=leakage
            )
        if modal is not None and log_cost(candidate.response(s), Hb, octave_weight) >= log_cost(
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
    modal = _pruned(modal, peeled, s, Hb, octave_weight, fb, settings, df, leakage)
    quality = (weight, n_averages, window)
    return _result(
        modal, peeled, f, H, coherence, inside, lo, hi, settings, refined, initial_error, quality
    )


def _pruned(modal, peeled, s, H, weight, f, settings, df, leakage):
    """``modal`` without the pairs the data do not support (the stabilisation check), each left
    out in turn, the rest refitted and refined (:func:`least_supported`)."""
    while True:
        lines, share = fit_lines(f, [sec.pole for sec in peeled.sections] + peeled.zeros)
        fit_s, fit_H, fit_w = s[lines], H[lines], weight[lines] * share
        k = least_supported(modal, fit_s, fit_H, fit_w, f.size)
        if k is None:
            return modal
        peeled.dropped.append(peeled.sections.pop(k))
        keep = np.arange(modal.omega.size) != k
        modal = fit_residues(
            modal.omega[keep], modal.zeta[keep], fit_s, fit_H, fit_w, settings.residual
        )
        if settings.refine:
            modal, _ = refine(modal, peeled.sections, fit_s, fit_H, fit_w, df=df, leakage=leakage)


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
            "fmin", f"must lie in the measured {f[0]:g}-{f[-1]:g} Hz (got {lo:g} Hz)"
        )
    if settings.fmax is not None and not f[0] < hi <= f[-1]:
        raise ParameterError(
            "fmax", f"must lie in the measured {f[0]:g}-{f[-1]:g} Hz (got {hi:g} Hz)"
        )
    if lo >= hi:
        parameter = "fmin" if settings.fmin is not None else "fmax"
        raise ParameterError(
            parameter, f"the band {lo:g}-{hi:g} Hz is empty (fmin must be below fmax)"
        )
    if np.count_nonzero((f >= lo) & (f <= hi)) < 16:
        raise ParameterError(
            "fmin", f"the band {lo:g}-{hi:g} Hz holds fewer than 16 measured lines"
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
    level_db = db(H[lines])
    gate = NOISE_GATE * local_noise_db(level_db)
    peaks, prominence = prominent_peaks(level_db, settings.prominence_db)
    peaks = peaks[(prominence >= gate[peaks]) & (coherence[lines[peaks]] >= settings.min_coherence)]
    valleys, depth = prominent_peaks(-level_db, settings.prominence_db)
    valleys = valleys[depth >= gate[valleys]]
    if not valleys.size:
        return hi
    v = valleys[-1]
    below = peaks[peaks < v]
    if peaks[peaks > v].size or not below.size:
        return hi
    rising = level_db[v:]
    # the flank: the curve's highest point among its last 5 % of lines, well above the valley
    if (
        np.argmax(rising) >= rising.size * 0.95 - 1
        and rising[-1] - rising[0] >= settings.prominence_db
    ):
        return float(f[lines[v]] + (f[lines[v]] - f[lines[below[-1]]]) / 2)
    return hi


def _result(
    modal: ModalSum, peeled, f, H, coherence, inside, lo, hi, settings, refined, initial, quality
):
    """The :class:`Identification` of the final fit; ``initial`` is the error before the
    refinement, ``quality`` what :func:`mode_quality` needs besides: the band's weights and the
    number of averages."""
    sections = [peeled.sections[i] for i in np.argsort(modal.omega)]
    modal = modal.sorted()
    system = modal.system()
    A, B, C, D = system
    H_fit = system.frequency_response(f)[:, 0, 0]
    poles_all = system.poles()
    zeros_all = transmission_zeros(A, B, C, D)
    # zpk gain from one point of the response: H(s0) prod(s0 - p) / prod(s0 - z), in logs
    s0 = 2j * np.pi * np.sqrt(lo * hi)
    h0 = modal.response(np.array([s0]))[0]
    gain = float(
        (h0 * np.exp(np.sum(np.log(s0 - poles_all)) - np.sum(np.log(s0 - zeros_all)))).real
    )
    freq, zeta = pole_frequency_damping(upper_half(poles_all))
    band_errors = [
        fit_error_db(H_fit[lines], H[lines], coherence[lines], settings.min_coherence)
        for lines in ((f >= sec.band[0]) & (f <= sec.band[1]) for sec in sections)
    ]
    weight, n_averages, window = quality
    bands = np.array([sec.band for sec in sections], dtype=float).reshape(-1, 2)
    zeros = upper_half(zeros_all)
    per_mode = mode_quality(
        modal, bands, f[inside], H[inside], coherence[inside], weight, zeros, n_averages, window
    )
    table = ModeTable(
        freq_hz=freq,
        zeta=zeta,
        band_lo_hz=bands[:, 0],
        band_hi_hz=bands[:, 1],
        band_fit_error_db=np.array(band_errors),
        **vars(per_mode),
    )
    fit_error = fit_error_db(H_fit[inside], H[inside], coherence[inside], settings.min_coherence)
    return Identification(
        poles=upper_half(poles_all),
        zeros=zeros,
        gain=gain,
        dc_gain=float(modal.feedthrough + np.sum(modal.b0 / modal.omega**2)),
        A=A,
        B=B,
        C=C,
        D=D,
        freq_hz=f,
        H_fit=H_fit,
        modes=table,
        fit_error_db=fit_error,
        fmin=lo,
        fmax=hi,
        residual=modal.feedthrough,
        refined=refined,
        initial_fit_error_db=initial,
        notes=quality_notes(
            freq, per_mode, fit_error, [sec.pole.omega / (2 * np.pi) for sec in peeled.dropped]
        ),
        n_averages=n_averages,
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
            "std_freq_hz": m.std_freq_hz,
            "std_zeta": m.std_zeta,
            "coherence": m.coherence,
            "lines_in_band": m.lines_in_band,
            "poorly_resolved": m.poorly_resolved,
        },
        "notes": "\n".join(result.notes),
        "n_averages": result.n_averages,
        "fit_error_db": float(result.fit_error_db),
        "initial_fit_error_db": float(result.initial_fit_error_db),
        "fmin": float(result.fmin),
        "fmax": float(result.fmax),
        "residual": float(result.residual),
        "refined": bool(result.refined),
    }
