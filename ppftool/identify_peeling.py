"""Steps 1-3 of :mod:`ppftool.identify`: find resonances, fit each on its band, divide it out.

Peaks of ``|R|`` in dB (``R`` the FRF with every pair found so far divided out) are resonances
when they stand ``prominence_db`` over their baseline, where the coherence is at least
``min_coherence``, and :data:`NOISE_GATE` local noise standard deviations out of the scatter.
Each, most prominent first, is fitted with :func:`ppftool.numerics.ratfit.fit_rational` on a band
holding its pole pair and a neighbouring anti-resonance (a pole pair over a quartic: the mode, its
zero pair and a background for the skirts of the modes around it); the band above, the band below
and the peak's own neighbourhood are all tried, and the fit that pins the pole best wins. A fit
that does not beat a constant on its band (an F statistic of 25, and 60 % of the deviation
explained) is rejected: no pole without a peak to show it. The kept pole pair (and zero pair) is
divided out of ``R``, and the search goes on until no qualifying peak remains.
"""

from dataclasses import dataclass, field

import numpy as np

from ppftool.numerics.ratfit import fit_rational
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.units import db

#: A peak must stand this many local noise standard deviations (in dB) above its baseline; noise
#: peaks of 5 sigma occur among the tens of thousands of lines of a fine analyzer grid.
NOISE_GATE = 8.0
# a band fit must beat a constant with an F statistic at least this large (pure noise gives ~1),
# and explain at least this share of the band's deviation from a constant (1 - 1 / 2.5 = 60 %)
_SIGNIFICANCE = 25.0
_RELEVANCE = 2.5
# lines either side of a peak over which its coherence is judged: more than the half-width of a
# Hann window's main lobe (2 lines), where leakage lowers the coherence
_LOBE_LINES = 3
# band fits of one peak on two bands that agree to this share of its damping confirm each other
_CONFIRMED = 0.05
# a band fit within this share of the band's width from its end is at the data's edge
_EDGE_SHARE = 0.02
# the most damping a resonance peak of a lightly damped structure can have
_MAX_ZETA = 0.2
# band fits: a pole pair over a quartic, i.e. the mode, its zeros and a background c0 + c1 s +
# c2 s^2 for the skirts of the modes around (a constant would bias a weak mode on a slope)
_BAND_NUM_ORDER = 4


@dataclass(frozen=True)
class Pair:
    """A quadratic factor ``s^2 + 2 zeta w s + w^2`` (w in rad/s): a pole or a zero pair.

    Examples
    --------
    >>> pair = Pair(omega=2.0, zeta=0.1)
    >>> complex(pair.factor(2j))
    0.2j
    """

    omega: float
    zeta: float

    def factor(self, s):
        """The factor normalised to unit DC gain."""
        return (s * s + 2 * self.zeta * self.omega * s + self.omega**2) / self.omega**2


@dataclass(frozen=True)
class Section:
    """A pole pair found by a band fit, with the band and the fit's standard errors.

    Attributes
    ----------
    pole : Pair
        The pole pair.
    band : tuple of float
        The band's lowest and highest line, Hz.
    sigma_log_omega, sigma_zeta : float
        Standard errors of ``ln w`` and of ``zeta`` (first-order theory, ``_pole_standard_errors``),
        widened to the nearest other band's fit where the bands disagree.
    divisor : Pair or None
        The pole divided out with the zero pair, when it is another band's fit than ``pole``
        (the estimate): None when they are one.
    """

    pole: Pair
    band: tuple[float, float]
    sigma_log_omega: float
    sigma_zeta: float
    divisor: Pair | None = None


@dataclass
class Peeled:
    """What peeling found: pole pairs (with their bands) and the zero pairs divided with them.

    Attributes
    ----------
    sections : list of Section
        The pole pairs, in the order found.
    zeros : list of Pair
        The zero pairs divided out with them.
    dropped : list of Section
        Pairs found and then dropped by the stabilisation check (the data did not support them).
    """

    sections: list
    zeros: list
    dropped: list = field(default_factory=list)


def local_noise_db(level_db, lag=4, half_window=128):
    """Local standard deviation of the scatter of a dB curve, from its second differences.

    For independent errors of standard deviation sigma the second difference has variance
    6 sigma^2; a running median of its magnitude ignores the few lines where a resonance bends the
    curve. The differences span ``lag`` lines because a windowed (Welch) estimate's errors are
    correlated over the window's main lobe, which would hide them from adjacent-line differences.

    Parameters
    ----------
    level_db : ndarray, shape (F,)
        The curve, dB.
    lag : int
        Lines spanned by each difference.
    half_window : int
        Half the running median's window, lines.

    Returns
    -------
    ndarray, shape (F,)
        The standard deviation at each line, dB.
    """
    import scipy.ndimage  # here, not at the top: the stages' start-up does not pay for it

    d2 = np.abs(level_db[2 * lag :] - 2 * level_db[lag:-lag] + level_db[: -2 * lag])
    d2 = np.concatenate([np.full(lag, d2[0]), d2, np.full(lag, d2[-1])])
    med = scipy.ndimage.median_filter(d2, size=2 * half_window + 1, mode="nearest")
    return 1.4826 * med / np.sqrt(6.0)


def peel(f, R, coherence, weight, noise_db, peeled: Peeled, settings) -> bool:
    """Steps 1-3 of :mod:`ppftool.identify` on the residual ``R``; adds to ``peeled``.

    Parameters
    ----------
    f : ndarray, shape (F,)
        The band's lines, Hz, evenly spaced.
    R : ndarray of complex, shape (F,)
        The FRF with what is known so far divided out.
    coherence, weight : ndarray, shape (F,)
        The coherence and the weight of ``ln R`` on each line.
    noise_db : ndarray, shape (F,)
        The local noise of ``|H|`` in dB (:func:`local_noise_db`).
    peeled : Peeled
        What was found before; the new pairs are appended.
    settings : IdentifySettings
        Its ``prominence_db``, ``min_coherence``, ``max_modes`` and ``band_iterations``.

    Returns
    -------
    bool
        Whether any pole pair was added.
    """
    import scipy.ndimage

    s = 2j * np.pi * f
    df = f[1] - f[0]
    R = R.copy()
    # a windowed estimate's leakage lowers the coherence at a lightly damped peak itself (its bias
    # looks like noise to the coherence): a peak qualifies on the best coherence of its main lobe
    near_coherence = scipy.ndimage.maximum_filter1d(coherence, 2 * _LOBE_LINES + 1, mode="nearest")
    rejected: list[float] = []
    added = False
    while len(peeled.sections) < settings.max_modes:
        level_db = db(R)
        peaks, prominence = prominent_peaks(level_db, settings.prominence_db)
        resonant = [
            k
            for k, p in sorted(zip(peaks, prominence), key=lambda kp: -kp[1])
            if near_coherence[k] >= settings.min_coherence and p >= NOISE_GATE * noise_db[k]
        ]
        found = [sec.pole for sec in peeled.sections]
        qualifying = [
            k
            for k in resonant
            if not _near(f[k], found, df)
            and not any(abs(f[k] - z.omega / (2 * np.pi)) <= 3 * df for z in peeled.zeros)
            and not any(abs(f[k] - r) <= 2 * df for r in rejected)
        ]
        if not qualifying:
            break
        k = qualifying[0]
        # the band of a peak stops short of the other resonances, found or still to find
        barriers = np.array(
            [f[j] for j in resonant if j != k] + [p.omega / (2 * np.pi) for p in found]
        )
        fitted = _fit_peak(f, R, level_db, weight, k, barriers, settings)
        if fitted is None:
            rejected.append(f[k])
            continue
        section, zero = fitted
        peeled.sections.append(section)
        R = R * (section.divisor or section.pole).factor(s)
        if zero is not None:
            peeled.zeros.append(zero)
            R = R / zero.factor(s)
        added = True
    return added


def prominent_peaks(level_db, prominence_db):
    """Peaks of a dB curve and their prominences (``scipy.signal.find_peaks``), as two arrays.

    On a grid of more than 8192 lines the curve is first max-pooled over blocks of ``q`` lines
    (``q`` the ratio, rounded down): prominence is a walk from each local maximum to the next
    higher one, and on a fine noisy grid the walks from noise wiggles on a flank, down to the
    valley and up again, cost more than all the rest of the identification. Pooling keeps every
    peak's height and changes a valley's depth by at most the curve's variation over ``q`` lines.
    """
    import scipy.signal

    q = max(1, level_db.size // 8192)
    if q == 1:
        peaks, props = scipy.signal.find_peaks(level_db, prominence=prominence_db)
        return peaks, props["prominences"]
    blocks = level_db[: level_db.size // q * q].reshape(-1, q)
    pooled, props = scipy.signal.find_peaks(blocks.max(axis=1), prominence=prominence_db)
    return pooled * q + blocks[pooled].argmax(axis=1), props["prominences"]


def _near(freq, pairs, df) -> bool:
    """Whether ``freq`` (Hz) lies within the exclusion zone of one of ``pairs``."""
    return any(abs(freq - pair.omega / (2 * np.pi)) <= _exclusion(pair, df) for pair in pairs)


def _exclusion(pair: Pair, df) -> float:
    """Half-width (Hz) around a pair within which another peak is taken for its own leftover."""
    return max(3 * df, 3 * abs(pair.zeta) * pair.omega / (2 * np.pi))


def _fit_peak(f, R, level_db, weight, k, barriers, settings):
    """Fit the peak at line ``k`` and a neighbouring anti-resonance; None if it is no resonance."""
    df = f[1] - f[0]
    fpk = f[k]
    below, above = barriers[barriers < fpk], barriers[barriers > fpk]
    il = int(np.searchsorted(f, below.max())) if below.size else 0
    ir = int(np.searchsorted(f, above.min())) if above.size else f.size - 1
    left = _valley(level_db, il, k, settings.prominence_db, side=-1)
    right = _valley(level_db, k, ir, settings.prominence_db, side=+1)
    measured_width = _half_width(f, level_db, k, il, ir)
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
    fits, own = [], None
    for valley, side, other in [*variants, (None, 0, None)]:
        band = _peak_band(f, k, il, ir, core, valley, side, other, half_width)
        near = [valley] if valley is not None else [v for v in (left, right) if v is not None]
        found = _fit_band(f, R, weight, band, fpk, near, measured_width, half_width, settings)
        if found is not None:
            fits.append(found)
            own = found if side == 0 else own
    # a fit that claims its anti-resonance's zero pair comes first: dividing out a pole without
    # its zero would leave a hump between the neighbouring anti-resonances, a peak of nothing
    with_zero = [fit for fit in fits if fit[1] is not None]
    if not fits:
        return None
    section, zero = min(with_zero or fits, key=lambda fit: _pole_uncertainty(fit[0]))
    variants = [fit[0] for fit in fits]
    if _confirmed(section, variants):
        return section, zero
    # where the bands disagree, the pole is estimated on the peak's own neighbourhood, where the
    # background's quartic has the least to absorb (the wider bands' fits are biased by the skirts
    # of the modes around by up to a third of the half-power half-width on the corpus); the wider
    # band's pole and zero are what is divided out
    estimate = own[0] if own is not None else section
    return _widened(estimate, variants, (f[0], f[-1]), section.pole), zero


def _spread(section: Section, variants: list) -> tuple[float, float]:
    """How far the nearest other band's fit of the peak lies: in ``ln w`` and in ``zeta``."""
    others = [v for v in variants if v is not section]
    if not others:
        return 0.0, 0.0
    return (
        min(abs(np.log(v.pole.omega / section.pole.omega)) for v in others),
        min(abs(v.pole.zeta - section.pole.zeta) for v in others),
    )


def _confirmed(section: Section, variants: list) -> bool:
    """Whether a second band's fit of the peak agrees with ``section`` (or there is none).

    Agreement is within :data:`_CONFIRMED` of the damping (a twentieth of the half-power
    half-width): on a fine grid the bands agree to 1e-5, and there the chosen fit, on the most
    lines, is the best estimate.
    """
    return max(_spread(section, variants)) <= _CONFIRMED * section.pole.zeta


def _widened(estimate: Section, variants: list, edges, divisor: Pair) -> Section:
    """``estimate`` with standard errors that reach the nearest other band's fit of its peak.

    A band fit's standard errors measure its noise, not its model's error (the background's
    quartic against the skirts of overlapping modes, a window's leakage). Where the bands
    disagree, the pole is known only to within the distance to the nearest second opinion, and the
    global refinement may move it that far. Not at the data's edge: a global fit there is pulled by
    the modes beyond it, which nothing models, and the band fit that stops short of them is the
    better estimate.
    """
    spread_w, spread_z = _spread(estimate, variants)
    reach = _EDGE_SHARE * (edges[1] - edges[0])
    if any(v.band[1] > edges[1] - reach or v.band[0] < edges[0] + reach for v in variants):
        spread_w = spread_z = 0.0
    return Section(
        estimate.pole,
        estimate.band,
        float(np.hypot(estimate.sigma_log_omega, spread_w)),
        float(np.hypot(estimate.sigma_zeta, spread_z)),
        divisor=divisor if divisor != estimate.pole else None,
    )


def _pole_uncertainty(section: Section) -> float:
    """How loosely a band fit pins its pole: standard errors relative to the damping."""
    zeta = max(section.pole.zeta, 1e-9)
    return (section.sigma_log_omega / zeta) ** 2 + (section.sigma_zeta / zeta) ** 2


def _valley(level_db, i0, i1, prominence_db, side):
    """The lowest line strictly between ``i0`` and ``i1`` if the curve rises again beyond it."""
    if i1 - i0 < 2:
        return None
    v = i0 + 1 + int(np.argmin(level_db[i0 + 1 : i1]))
    far = level_db[i0 : v + 1] if side < 0 else level_db[v : i1 + 1]
    return v if far.max() - level_db[v] >= prominence_db else None


def _half_width(f, level_db, k, il, ir):
    """Half the -3 dB width of the peak at ``k`` (Hz), or None if it is shallower than 3 dB."""
    level = level_db[k] - 3.0
    lo = np.flatnonzero(level_db[il : k + 1] < level)
    hi = np.flatnonzero(level_db[k : ir + 1] < level)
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
        zero = Pair(abs(z), -z.real / abs(z))
    sigma_log_omega, sigma_zeta = _pole_standard_errors(fit, 2j * np.pi * fb, Rb, wb)
    band = (float(fb[0]), float(fb[-1]))
    section = Section(Pair(2 * np.pi * freq, zeta), band, sigma_log_omega, sigma_zeta)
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
