"""How well the data pin each mode :mod:`ppftool.identify` found, and what the user should know.

Per mode (:func:`mode_quality`): one standard deviation of its frequency and damping, the coherence
at its peak, the lines inside its half-power band and whether that is too few to resolve it; per
identification (:func:`quality_notes`): one note per problem, which ``ppftool identify`` prints
as a warning.

The standard deviations add two parts in quadrature.

1. *Random error*, from the final fit's Jacobian ``J`` of the weighted log residual
   (:func:`~ppftool.identify_refine.log_jacobian`, weights ``g2 / (1 - g2)``) on the fit's
   lines, each counting the lines it stands for: the covariance ``c sigma^2 (J^T J)^-1``.
   ``sigma^2`` is the larger of the weighted residual variance per real degree of freedom over
   the band the mode was found in (noise, and any model error there) and, when the number of
   averages ``n`` is known, the H1 estimator's own ``1 / (2 n)`` (the variance
   ``(1 - g2) / (2 n g2)`` of each part of ``ln H``, Bendat & Piersol, *Random Data*, chapter
   9). ``c`` is :data:`LINE_CORRELATION`.
2. *The band's disagreement*: the Gauss-Newton step the mode's own four parameters would take on
   the lines of its band, towards the data as a Hann-windowed estimate of the fitted model would
   be (the model smeared by the window's kernel, :class:`~ppftool.identify_refine.Leakage`, on a
   uniform grid), with a quadratic in frequency free beside them in the log error, as the band
   fit's background is (a smooth misfit across the band, from modes or dynamics beyond it, is no
   doubt about the resonance). It is the bias a fit leaves where its model does not follow the
   data at the resonance: the window's leakage on a poorly resolved mode (which raises the
   damping by about ``0.6 / L^2`` at ``L`` lines per half-power band), a pole the refinement's
   trust region holds back. Where the fit is right it is of the size of the random error, so it
   makes the deviation at most ``sqrt(2)`` times too large.

Checked on 30 noise realisations of a two-mode FRF (scipy, Hann, 28 averages, 5 and 6 lines per
half-power band; tests/test_identify_quality.py): the truth lay within 3 standard deviations in
every case, the RMS error over the RMS deviation 0.5-0.9 per parameter. The random part alone
covers the frequencies (0.8-1.0) but not the damping (1.7-1.9: the leakage's bias); without the
line correlation it covers neither (1.1-2.6).
"""

from dataclasses import dataclass

import numpy as np

from ppftool.errors import ParameterError
from ppftool.identify_peeling import Pair
from ppftool.identify_refine import COARSE_LINES, Leakage, ModalSum, fit_lines, log_jacobian
from ppftool.units import db

#: The variance of a sum over many lines of a Hann-windowed Welch estimate, over that of as many
#: independent lines. The window's spectral kernel ``[-1/4, 1/2, -1/4]`` mixes neighbouring DFT
#: lines; the H1 error ``N X* / |X|^2`` multiplies two such mixtures (noise and input), so adjacent
#: lines' errors correlate by ``(2/3)^2 = 4/9`` and lines two apart by ``(1/6)^2 = 1/36`` (0.44 and
#: 0.03 measured on Welch estimates with 50 % overlap): ``1 + 2 (4/9 + 1/36) = 35/18``.
LINE_CORRELATION = 35 / 18
#: The window assumed for the disagreement's smeared model: ppftool measure's and most analyzers'.
WINDOW = "hann"
#: A note when the fit error exceeds this, dB.
NOTE_FIT_ERROR_DB = 1.0
#: A note when a mode's half-power band holds fewer lines than this.
NOTE_LINES = 3.0
#: A note when the coherence at a mode's peak is below this.
NOTE_COHERENCE = 0.8


@dataclass(frozen=True)
class ModeQuality:
    """Per mode, in the order of the modal sum given to :func:`mode_quality`.

    Attributes
    ----------
    std_freq_hz, std_zeta : ndarray
        One standard deviation of the natural frequency (Hz) and of the damping ratio.
    coherence : ndarray
        The coherence at the line nearest the mode's frequency.
    lines_in_band : ndarray
        ``2 zeta f / df``: the lines inside the half-power band (``df`` the spacing there).
    poorly_resolved : ndarray of bool
        ``lines_in_band < COARSE_LINES`` (:data:`ppftool.identify_refine.COARSE_LINES`).
    """

    std_freq_hz: np.ndarray
    std_zeta: np.ndarray
    coherence: np.ndarray
    lines_in_band: np.ndarray
    poorly_resolved: np.ndarray


def mode_quality(
    modal: ModalSum,
    bands,
    f,
    H,
    coherence,
    weight,
    zeros,
    n_averages: int | None = None,
    window: str | None = None,
) -> ModeQuality:
    """The quality of each mode of a fitted modal sum (see the module docstring).

    Parameters
    ----------
    modal : ModalSum
        The final fit.
    bands : array_like, shape (n, 2)
        Per mode, the band (Hz) it was found and first fitted in.
    f, H, coherence, weight : ndarray, shape (F,)
        The fitted band's lines (Hz), the FRF, its coherence and the weight of ``ln H`` on each
        (``g2 / (1 - g2)``, floored as the fit floors it).
    zeros : ndarray of complex
        The fit's zeros, one per pair, rad/s (the fit's lines crowd around them too).
    n_averages : int, optional
        The number of averages of the estimate, when known.
    window : str, optional
        The estimate's window, when known (else :data:`WINDOW`, the usual one, is assumed).

    Returns
    -------
    ModeQuality

    Examples
    --------
    >>> f = np.arange(1, 401) * 0.25
    >>> s = 2j * np.pi * f
    >>> w = 2 * np.pi * 50
    >>> modal = ModalSum(np.array([w]), np.array([0.02]), np.array([w**2]), np.array([0.0]), 0.0)
    >>> q = mode_quality(modal, [[40, 60]], f, modal.response(s), np.ones(400), np.full(400, 1e4),
    ...                  np.array([]), n_averages=50)
    >>> float(q.lines_in_band[0]), bool(q.poorly_resolved[0]), float(q.coherence[0])
    (8.0, False, 1.0)
    >>> # the floor of 50 averages, and the bias a Hann window would leave at 8 lines
    >>> round(float(q.std_freq_hz[0]), 4), round(float(q.std_zeta[0]), 5)
    (0.0009, 0.00033)
    """
    n_averages = checked_averages(n_averages)
    bands = np.asarray(bands, dtype=float).reshape(-1, 2)
    freq = modal.omega / (2 * np.pi)
    n = freq.size
    nearest = np.abs(f[:, None] - freq).argmin(axis=0)
    lines_in_band = 2 * modal.zeta * freq / np.diff(f)[np.minimum(nearest, f.size - 2)]

    pairs = [Pair(w, z) for w, z in zip(modal.omega, modal.zeta)]
    pairs += [Pair(abs(z), -z.real / abs(z)) for z in np.asarray(zeros) if abs(z) > 0]
    lines, share = fit_lines(f, pairs)
    fl, s, w = f[lines], 2j * np.pi * f[lines], weight[lines] * share
    J = log_jacobian(modal, s, w, modal.feedthrough != 0.0)
    residual = np.sqrt(w) * np.log(modal.response(s) / H[lines])
    covariance = _inverse_normal(J)
    inside = (fl >= bands[:, :1]) & (fl <= bands[:, 1:])  # (n, K): each mode's band
    smeared = _windowed(modal, f, s, inside.any(axis=0), window or WINDOW)
    towards = np.sqrt(w) * np.log(smeared / H[lines])
    floor = 0.0 if n_averages is None else 1 / (2 * n_averages)

    std_log_w, std_zeta = np.empty(n), np.empty(n)
    for k in range(n):
        band = inside[k]
        fitted_there = np.count_nonzero((freq >= bands[k, 0]) & (freq <= bands[k, 1]))
        dof = max(2 * float(np.sum(share[band])) - 4 * fitted_there, 1.0)
        variance = LINE_CORRELATION * max(float(np.sum(np.abs(residual[band]) ** 2)) / dof, floor)
        x = (fl[band] - freq[k]) / max(bands[k, 1] - bands[k, 0], 1e-300)
        step = _band_step(J[band][:, [k, n + k, 2 * n + k, 3 * n + k]], towards[band], w[band], x)
        std_log_w[k] = np.sqrt(variance * covariance[k, k] + step[0] ** 2)
        std_zeta[k] = np.sqrt(variance * covariance[n + k, n + k] + step[1] ** 2)
    return ModeQuality(
        std_freq_hz=freq * std_log_w,
        std_zeta=std_zeta,
        coherence=coherence[nearest].astype(float),
        lines_in_band=lines_in_band,
        poorly_resolved=lines_in_band < COARSE_LINES,
    )


def fit_error_db(H_fit, H, coherence, min_coherence) -> float:
    """Coherence-weighted RMS of ``20 log10 |H_fit / H|`` over coherent lines (all, if none is)."""
    e = db(H_fit / H)
    w = np.where(coherence >= min_coherence, coherence, 0.0)
    if not np.any(w > 0):
        w = coherence + 1e-300
    return float(np.sqrt(np.sum(w * e**2) / np.sum(w)))


def checked_averages(n_averages) -> int | None:
    """``n_averages`` as an int (a numpy integer from a stage file too), or None.

    Raises
    ------
    ParameterError
        On ``n_averages`` when it is not None nor a whole number >= 1.

    Examples
    --------
    >>> checked_averages(np.int64(72)), checked_averages(None)
    (72, None)
    >>> checked_averages(0.5)
    Traceback (most recent call last):
        ...
    ppftool.errors.ParameterError: n_averages: must be a whole number >= 1 (got 0.5)
    """
    if n_averages is None:
        return None
    if (
        isinstance(n_averages, bool)
        or not isinstance(n_averages, int | np.integer)
        or n_averages < 1
    ):
        raise ParameterError("n_averages", f"must be a whole number >= 1 (got {n_averages!r})")
    return int(n_averages)


def _inverse_normal(J):
    """``(J^T J)^-1`` of a complex Jacobian's real and imaginary rows, scaled for conditioning."""
    normal = J.real.T @ J.real + J.imag.T @ J.imag
    scale = np.sqrt(np.maximum(np.diag(normal), 1e-300))
    return np.linalg.pinv(normal / np.outer(scale, scale), hermitian=True) / np.outer(scale, scale)


def _windowed(modal, f, s, where, window: str):
    """The model as an estimate with ``window`` would see it on ``s`` (only ``where``: elsewhere,
    and on a grid that is not uniform, the model itself)."""
    out = modal.response(s)
    leakage = Leakage.on_grid(window, f) if np.any(where) else None
    if leakage is not None:
        out[where] = leakage.smeared(modal, s[where])
    return out


def _band_step(J, residual, weight, x):
    """The Gauss-Newton step ``argmin |J d + residual|`` (complex rows, real parameters) of one
    mode's parameters (``J``'s columns) on its band, a quadratic in ``x`` (the lines' offsets from
    the mode over the band's width) free beside them in both parts of the log residual."""
    powers = x[:, None] ** np.arange(3) * np.sqrt(weight)[:, None]
    J = np.hstack([J, powers, 1j * powers])
    A = np.vstack([J.real, J.imag])
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    b = -np.concatenate([residual.real, residual.imag])
    return np.linalg.lstsq(A / scale, b, rcond=None)[0] / scale


def quality_notes(
    freq_hz, quality: ModeQuality, fit_error_db: float, dropped_hz=()
) -> tuple[str, ...]:
    """One line per problem an analyst should know of, for ``identify``'s warnings and notes.

    A fit error above :data:`NOTE_FIT_ERROR_DB`; each mode with fewer than :data:`NOTE_LINES`
    lines in its half-power band, or a coherence at its peak below :data:`NOTE_COHERENCE`; each
    pole pair the stabilisation check dropped (``dropped_hz``).

    Examples
    --------
    >>> q = ModeQuality(np.array([0.01]), np.array([1e-4]), np.array([0.7]), np.array([2.0]),
    ...                 np.array([True]))
    >>> notes = quality_notes(np.array([12.0]), q, 2.5, dropped_hz=[61.0])
    >>> for note in notes:
    ...     print(note.split(":")[0])
    fit error 2.50 dB is above 1 dB
    mode at 12 Hz
    mode at 12 Hz
    a pole pair at 61 Hz was dropped
    """
    notes = []
    if fit_error_db > NOTE_FIT_ERROR_DB:
        notes.append(
            f"fit error {fit_error_db:.2f} dB is above {NOTE_FIT_ERROR_DB:g} dB: the model misses "
            "part of the FRF (a mode not found, the band's edges, noise); see the per-band "
            "errors in 'ppftool show'"
        )
    for f, lines, std_zeta, g in zip(
        freq_hz, quality.lines_in_band, quality.std_zeta, quality.coherence
    ):
        if lines < NOTE_LINES:
            notes.append(
                f"mode at {f:.4g} Hz: {lines:.1f} lines in its half-power band (fewer than "
                f"{NOTE_LINES:g}): the window's leakage biases its damping (std {std_zeta:.2g}); "
                "finer lines (a longer segment) resolve it"
            )
        if g < NOTE_COHERENCE:
            notes.append(
                f"mode at {f:.4g} Hz: coherence {g:.2f} at its peak (below {NOTE_COHERENCE:g}): "
                "noise or leakage there; more averages or finer lines"
            )
    notes += [
        f"a pole pair at {f:.4g} Hz was dropped: it did not lower the weighted error by more "
        "than its noise (the stabilisation check)"
        for f in dropped_hz
    ]
    return tuple(notes)
