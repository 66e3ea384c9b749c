"""The whole-band report of a PPF loop: what the loop does to every mode, targeted or not.

For the single-sensor loop ``u = sign K y`` the closed-loop response of the sensor to a
disturbance entering anywhere is the open-loop one times the sensitivity
``S = 1 / (1 - sign G K)`` (``G`` the control -> sensor path): ``y = T_w w / (1 - sign G K)``.
So ``20 log10 |S(f)|`` is what the loop does to a sine at ``f`` wherever it enters, and the report
needs the disturbance path only for the peaks. With feedthrough compensation the loop closes on
``y_c = y - Dc u_held`` and ``G`` is the compensated plant; the report is of the sensor reading
``y = y_c + Dc u_held`` (what the ADC reads and ``ppftool run`` measures), which changes by
``S (1 + sign Dc K)``: the controller's own input changes by ``S`` alone, more than the sensor
shows, because the actuator's direct strain ``D u`` is in the reading. Below every filter ``K``
is nearly its DC value and ``|S|`` tends to ``1 / (1 - dc_loop_gain)``: PPF lifts what lies
below its filters.

This module owns the report (:class:`Spillover`, one :class:`ModeChange` per open-loop mode) and
its two loops: the continuous one of ``design`` (:func:`continuous_spillover`) and the causal
sampled one of ``discretize`` (:func:`sampled_spillover`, the response convention of
:mod:`ppftool.numerics.discrete_loop`).
"""

from dataclasses import dataclass

import numpy as np

from ppftool.numerics.statespace import frequency_response, pole_frequency_damping

# the loop algebra (ppftool.numerics.discrete_loop, and through it scipy.signal) is imported by
# the reports that use it: run's band measures need only mode_bands

#: A filter targets the open-loop mode nearest its ``target_hz`` when within this distance.
TARGET_MATCH = 0.05
#: A mode's peak is looked for within this relative distance of it: far enough for the two
#: closed-loop peaks of a targeted mode (its own and its filter's), near enough that PPF's lift of
#: the quasi-static response between modes (the ``max_amplification``) is not taken for it.
MODE_WINDOW = 0.2
#: A targeted mode whose sine is reduced by less than this, dB, is harmed (not helped).
MIN_REDUCTION_DB = 1.0
#: The amplification is searched up to this factor times the plant's highest mode.
BAND_FACTOR = 1.2


@dataclass(frozen=True)
class ModeChange:
    """What the loop does to one open-loop mode.

    Attributes
    ----------
    freq_hz, zeta_open : float
        The open-loop mode.
    targeted : bool
        A filter targets it.
    zeta_closed : float
        Damping of the closed-loop pole its branch ends on (NaN when no branch was matched).
    peak_change_db : float
        Closed-loop over open-loop peak of the disturbance -> sensor response over the mode's
        band (within 20 % of it, and not past the geometric midpoints to its neighbours), dB:
        negative is a reduction.
    change_at_mode_db : float
        ``20 log10 |S|`` at the open-loop frequency: the change of a sine there.
    """

    freq_hz: float
    targeted: bool
    zeta_open: float
    zeta_closed: float
    peak_change_db: float
    change_at_mode_db: float

    @property
    def harmed(self) -> bool:
        """Less damped than in open loop, or a sine at it reduced by less than ``MIN_REDUCTION_DB``
        (what a targeted mode must not be).

        The sine at the mode, not the band's peak, is the test: on ``/identify``'s plant the
        disturbance is a stand-in (the control path's modal part), whose band peak PPF's lift of
        the quasi-static background can set.
        """
        # written so that a NaN (no closed-loop branch matched) counts as harm, not as help
        return not (
            self.zeta_closed >= self.zeta_open and self.change_at_mode_db <= -MIN_REDUCTION_DB
        )


@dataclass(frozen=True)
class Spillover:
    """The whole-band report: every open-loop mode below the band's top, and the worst lift.

    Attributes
    ----------
    modes : tuple of ModeChange
        By frequency.
    max_amplification_db, max_amplification_hz : float
        Largest ``20 log10 |S|`` over ``band_hz`` and where (0 Hz: at DC).
    band_hz : (float, float)
        ``0 .. min(Nyquist, 1.2 x the highest mode)``.
    own_disturbance : bool
        The peaks are of the plant's own disturbance path (``/model``'s patch), not of
        ``/identify``'s stand-in (the control path's modal part), so a targeted peak that does
        not fall is harm too (:meth:`harmed_targets`).
    """

    modes: tuple
    max_amplification_db: float
    max_amplification_hz: float
    band_hz: tuple
    own_disturbance: bool = True

    def rows(self) -> list[dict]:
        """``show --json``'s ``spillover`` list."""
        return [
            {
                "freq_hz": m.freq_hz,
                "targeted": m.targeted,
                "zeta_open": m.zeta_open,
                "zeta_closed": m.zeta_closed,
                "peak_change_db": m.peak_change_db,
                "change_at_mode_db": m.change_at_mode_db,
            }
            for m in self.modes
        ]

    def amplified(self, threshold_db: float = 0.0) -> tuple:
        """The modes whose peak rises by more than ``threshold_db``."""
        return tuple(m for m in self.modes if m.peak_change_db > threshold_db)

    def harmed_targets(self) -> tuple:
        """The targeted modes the loop leaves less damped or hardly reduced
        (:attr:`ModeChange.harmed`), and, with :attr:`own_disturbance`, those whose peak does not
        fall."""
        return tuple(
            m
            for m in self.modes
            if m.targeted and (m.harmed or (self.own_disturbance and not m.peak_change_db < 0))
        )


def targeted_modes(freq_hz, target_hz) -> np.ndarray:
    """Per mode, whether a target lies within 5 % of it (the nearest mode takes each target).

    Examples
    --------
    >>> targeted_modes([8.3, 33.2, 74.7], [33.0]).tolist()
    [False, True, False]
    """
    freq = np.asarray(freq_hz, dtype=float)
    mask = np.zeros(freq.size, dtype=bool)
    for t in target_hz:
        if freq.size:
            k = int(np.argmin(np.abs(freq - t)))
            mask[k] |= abs(freq[k] - t) <= TARGET_MATCH * t
    return mask


def closed_loop_damping(freq_hz, poles) -> np.ndarray:
    """Per open-loop mode, the damping of the structural closed-loop row that descends from it.

    ``poles`` are rows with ``kind``, ``open_loop_freq_hz`` and ``zeta`` (``/design``'s
    ``ClosedLoopPole`` or ``discretize``'s ``SampledPole``); NaN where none matches to 1e-6.
    """
    rows = [p for p in poles if p.kind == "structure"]
    out = np.full(len(freq_hz), np.nan)
    for i, f in enumerate(freq_hz):
        for p in rows:
            if abs(p.open_loop_freq_hz - f) <= 1e-6 * f:
                out[i] = p.zeta
                break
    return out


def mode_bands(freqs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Band edges around each mode: geometric midpoints to the neighbours, +-20 % at the ends.

    Returns
    -------
    freq_hz, lo, hi : ndarray
        The modes sorted, and each one's band.

    Examples
    --------
    >>> [b.round(2).tolist() for b in mode_bands([4.0, 1.0])]
    [[1.0, 4.0], [0.83, 2.0], [2.0, 4.8]]
    """
    f = np.sort(freqs)
    mids = np.sqrt(f[1:] * f[:-1])
    lo = np.concatenate([[f[0] / 1.2], mids])
    hi = np.concatenate([mids, [f[-1] * 1.2]])
    return f, lo, hi


def _mode_bands(freq: np.ndarray, top: float):
    """Each mode's band (:func:`mode_bands`, ``freq`` sorted) within ``1 -+ MODE_WINDOW`` of it,
    and, for a mode below it, not past ``top``."""
    _, lo, hi = mode_bands(freq)
    lower = np.maximum(lo, freq / (1 + MODE_WINDOW))
    upper = np.minimum(hi, freq * (1 + MODE_WINDOW))
    return lower, np.where(freq < top, np.minimum(upper, top), upper)


def _band_grid(lo: float, hi: float, f0: float, zeta: float) -> np.ndarray:
    """A band's frequencies, finer than a fifth of the mode's half-power width, with its peak."""
    spacing = max(min(zeta, 0.01), 1e-4) / 5
    count = int(np.clip(np.log(hi / lo) / spacing, 200, 4000))
    peak = f0 * np.sqrt(max(1 - 2 * zeta**2, 0.0))
    return np.unique(np.append(np.geomspace(lo, hi, count), [f0, peak] if lo < peak < hi else f0))


def spillover_report(
    freq_hz, zeta_open, zeta_closed, targeted, responses, top, own_disturbance=True
):
    """The :class:`Spillover` of a loop given its open-loop and sensitivity responses.

    Parameters
    ----------
    freq_hz, zeta_open, zeta_closed : array_like
        The open-loop modes (by frequency, all below ``top``) and their closed-loop damping.
    targeted : array_like of bool
    responses : callable
        ``f(freq_hz) -> (T, S)``, complex arrays: the open-loop disturbance -> sensor response
        and the sensitivity ``S``.
    top : float
        The band's top, Hz (the report's ``band_hz`` is ``(0, top)``).
    own_disturbance : bool
        :attr:`Spillover.own_disturbance`.

    Examples
    --------
    A constant loop gain of 0.5 lifts every frequency by ``1 / (1 - 0.5)``, 6.02 dB:

    >>> def responses(f):
    ...     x = np.asarray(f) / 10
    ...     return 1 / (1 - x**2 + 0.02j * x), np.full(x.shape, 2.0 + 0j)
    >>> r = spillover_report([10.0], [0.01], [0.01], [False], responses, 20.0)
    >>> round(r.max_amplification_db, 2), round(r.modes[0].peak_change_db, 2)
    (6.02, 6.02)
    """
    freq = np.asarray(freq_hz, dtype=float)
    zeta = np.asarray(zeta_open, dtype=float)
    low = max(freq.min(), 1e-3) / 100 if freq.size else top / 1e4
    bands = []
    if freq.size:
        lower, upper = _mode_bands(freq, top)
        bands = [_band_grid(lower[i], upper[i], freq[i], zeta[i]) for i in range(freq.size)]
    grid = np.unique(np.concatenate([[0.0], np.geomspace(low, top, 2000), freq, *bands]))
    T, S = responses(grid)
    lift = 20 * np.log10(np.abs(S))
    modes = []
    for i in range(freq.size):
        inside = (grid >= bands[i][0]) & (grid <= bands[i][-1])
        peak_open = np.max(np.abs(T[inside]))
        peak_closed = np.max(np.abs(T[inside] * S[inside]))
        modes.append(
            ModeChange(
                freq_hz=float(freq[i]),
                targeted=bool(targeted[i]),
                zeta_open=float(zeta[i]),
                zeta_closed=float(zeta_closed[i]),
                peak_change_db=float(20 * np.log10(peak_closed / peak_open)),
                change_at_mode_db=float(lift[np.searchsorted(grid, freq[i])]),
            )
        )
    k = int(np.argmax(np.where(grid <= top, lift, -np.inf)))
    return Spillover(
        tuple(modes), float(lift[k]), float(grid[k]), (0.0, float(top)), bool(own_disturbance)
    )


def reading_factor(K, sign: float, compensation: float, lag=1.0):
    """``1 + sign Dc K lag``: the sensor reading ``y = y_c + Dc u_held`` changes by this times
    the change ``S`` of the compensated input ``y_c`` (``lag = z^-held`` in the sampled loop, 1
    in the continuous one; 1 without compensation).

    Examples
    --------
    >>> complex(reading_factor(2.0, -1.0, 0.25))
    (0.5+0j)
    """
    return 1.0 + sign * compensation * K * lag


def band_top(plant, fs: float) -> float:
    """``min(fs / 2, 1.2 x the plant's highest mode)``: the top of the amplification search."""
    freq, _ = pole_frequency_damping(plant.modes())
    return float(min(fs / 2, BAND_FACTOR * freq.max())) if freq.size else fs / 2


def _loop_report(plant, fs: float, filters, poles, responses) -> Spillover:
    """The report of a loop on ``plant`` at ``fs``: its modes below the band's top, each with the
    closed-loop damping of ``poles`` and whether a filter targets it."""
    top = band_top(plant, fs)
    freq, zeta = pole_frequency_damping(plant.modes())
    # a targeted mode stays in the report even above the band's top (a target at Nyquist may
    # select a mode up to 5 % above it), so that the harm checks see it
    keep = (freq < top) | targeted_modes(freq, [f.target_hz for f in filters])
    freq, zeta = freq[keep], zeta[keep]
    return spillover_report(
        freq,
        zeta,
        closed_loop_damping(freq, poles),
        targeted_modes(freq, [f.target_hz for f in filters]),
        responses,
        top,
        plant.separate_disturbance,
    )


def continuous_spillover(
    plant, filters, sign: float, poles, fs: float, compensation: float = 0.0
) -> Spillover:
    """The report of the continuous loop of ``design`` (``S = 1 / (1 - sign G K)`` at ``j w``).

    Parameters
    ----------
    plant : Plant
        Compensated when the controller compensates (what the loop sees).
    filters : sequence of PpfFilter
    sign : float
    poles : sequence of ClosedLoopPole
        The continuous closed loop's pole table (the certificate's).
    fs : float
        The loop rate: modes and amplification up to ``min(fs / 2, 1.2 x highest mode)``.
    compensation : float
        The controller's ``Dc``: the sensor reading is ``y_c + Dc u``, so it changes by
        ``S (1 + sign Dc K)`` where the compensated input ``y_c`` changes by ``S``.
    """

    from ppftool.numerics.discrete_loop import closed_loop_response

    def responses(f):
        T = frequency_response(plant.A, plant.B_disturbance, plant.C, plant.D_disturbance, f)
        K = sum(flt.response(2j * np.pi * f) for flt in filters)
        reading = reading_factor(K, sign, compensation)
        return T[:, 0, 0], closed_loop_response(plant.response(f), reading, K, sign)

    return _loop_report(plant, fs, filters, poles, responses)


def sampled_spillover(
    plant, plant_d, controller, filters, sign: float, poles, compensation: float = 0.0, held=1
) -> Spillover:
    """The report of the causal sampled loop of ``discretize`` at the controller's rate.

    Parameters
    ----------
    plant : Plant
        The continuous plant (compensated when the controller compensates): its modes.
    plant_d : System
        Its ZOH (with the computational delay), inputs ``[control, disturbance]``.
    controller : System
        The sampled filter bank, sign not applied.
    filters : sequence of PpfFilter
        For the targets.
    sign : float
    poles : sequence of SampledPole
        The sampled loop's pole table (equivalent continuous damping).
    compensation : float
        The controller's ``Dc``: the sensor reading is ``y_c + Dc u_held``, so it changes by
        ``S (1 + sign Dc K z^-held)``.
    held : int
        Samples by which the held control lags the sample: ``m + 1`` for a computational delay
        of ``m`` whole samples (and any fraction).
    """

    from ppftool.numerics.discrete_loop import closed_loop_response, plant_response
    from ppftool.numerics.sampling import frequency_response as sampled_frequency_response

    def responses(f):
        Pu, Pw = plant_response(plant_d, f, control_input=0, disturbance_input=1)
        K = sampled_frequency_response(controller, f)[:, 0, 0]
        lag = np.exp(-2j * np.pi * np.asarray(f) * held * plant_d.dt)
        return Pw, closed_loop_response(Pu, reading_factor(K, sign, compensation, lag), K, sign)

    return _loop_report(plant, 1.0 / plant_d.dt, filters, poles, responses)
