"""Chapter 3's sampling-rate study: the sampled closed loop across rates, and z-plane maps.

This module owns :func:`sweep_fs` (each pole of Table 6.1's prediction against the loop rate,
with the largest |z| and the discrete gain margin at each rate), :func:`pole_map` (the z-plane at
one rate: open-loop poles and sampling zeros of the ZOH plant, filter poles, closed loop; the
thesis's Figures 3.7 and 3.8) and the ``--sweep-fs`` grammar (:func:`parse_sweep`).
"""

import math
from dataclasses import dataclass

import numpy as np

from ppftool.discretize_prediction import predict_loop
from ppftool.discretize_settings import DiscretizeSettings
from ppftool.errors import ParameterError
from ppftool.limits import require_at_most
from ppftool.numerics.discrete_loop import causal_loop, with_structure
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.sampling import sampled_zeros, zoh, zoh_with_delay

#: The rates of the thesis's z-plane pole maps (Figures 3.7 and 3.8).
MAP_FS = (3000.0, 17000.0)

SWEEP_GRAMMAR = "LO:HI:N (N rates from LO to HI Hz, evenly spaced, N >= 2)"


MAX_SWEEP_RATES = 1000
"""The most rates one ``--sweep-fs`` takes: each is a whole sampled-loop prediction (eigenvalues,
margins, the whole-band report), a fraction of a second to seconds, so 1000 rates already take
minutes (the examples use 9 to 20)."""


def parse_sweep(spec: str) -> tuple:
    """``"LO:HI:N"`` -> ``(lo, hi, n)``; ParameterError("sweep_fs", ...) when malformed.

    Examples
    --------
    >>> parse_sweep("1000:17000:9")
    (1000.0, 17000.0, 9)
    """
    parts = str(spec).split(":")
    if len(parts) != 3:
        raise ParameterError("sweep_fs", f"expected {SWEEP_GRAMMAR}, got {spec!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise ParameterError("sweep_fs", f"expected {SWEEP_GRAMMAR}, got {spec!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ParameterError("sweep_fs", f"needs 0 < LO < HI Hz (got {spec!r})")
    if n < 2:
        raise ParameterError("sweep_fs", f"needs N >= 2 rates (got {spec!r})")
    require_at_most("sweep_fs", n, MAX_SWEEP_RATES, "rates")
    return lo, hi, n


@dataclass(frozen=True, eq=False)
class PoleMap:
    """The z-plane at one rate (Figures 3.7, 3.8): open-loop poles and zeros, closed loop.

    Attributes
    ----------
    fs : float
    open_loop : ndarray of complex
        The ZOH plant's poles ``exp(lambda T)``.
    zeros : ndarray of complex
        Zeros of the sampled control -> sensor response (:func:`sampled_zeros`).
    filter_poles : ndarray of complex
        The discrete filters' poles.
    closed_loop : ndarray of complex
        Every eigenvalue of the causal sampled loop.
    """

    fs: float
    open_loop: np.ndarray
    zeros: np.ndarray
    filter_poles: np.ndarray
    closed_loop: np.ndarray


def pole_map(plant, filters, sign: float, settings: DiscretizeSettings, fs: float) -> PoleMap:
    """The :class:`PoleMap` at ``fs`` (method, prewarp and delay from ``settings``).

    Parameters
    ----------
    plant : Plant, System, control.StateSpace or (A, B, C, D)
        Continuous (:func:`ppftool.numerics.plant.plant_from_state_space`).
    filters : sequence of PpfFilter
    sign : float
        ``u = sign * (Cd x + Dd y)``.
    settings : DiscretizeSettings
    fs : float
        Hz.

    Examples
    --------
    >>> from ppftool.numerics.continuous_loop import PpfFilter
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> m = pole_map(mode, [PpfFilter(10.0, 14.5, 0.15, 0.3)], 1, DiscretizeSettings(), 200.0)
    >>> m.open_loop.size, m.zeros.size, m.filter_poles.size, bool(abs(m.closed_loop).max() < 1)
    (2, 1, 2, True)
    """
    p = plant_from_state_space(plant, parameter="plant")
    blocks, controller = settings.filter_bank(filters, fs)
    plant_d = zoh_with_delay(p, fs, settings.delay)
    loop = causal_loop(plant_d, controller, sign, control_input=0, disturbance_input=1)
    loop = with_structure(loop, plant_d, blocks, sign)
    return PoleMap(
        float(fs),
        np.exp(p.poles() / fs),
        sampled_zeros(zoh(p, fs)),
        np.concatenate([np.linalg.eigvals(b.A) for b in blocks]),
        loop.eigenvalues(),
    )


@dataclass(frozen=True, eq=False)
class FsSweep:
    """The sampled closed loop across rates: each table pole against fs.

    Attributes
    ----------
    fs : ndarray (N,)
    kind : ndarray of str (P,)
        Per pole row (as :attr:`~ppftool.discretize_prediction.LoopPrediction.poles`),
        ``structure`` or ``filter``.
    open_loop_freq_hz, open_loop_zeta : ndarray (P,)
    freq_hz, zeta : ndarray (N, P)
        Equivalent continuous frequency (true, above Nyquist too) and damping.
    undersampled : ndarray of bool (N, P)
    max_abs_z, gain_margin : ndarray (N,)
    maps : tuple of PoleMap
        At :data:`MAP_FS` (or the rates asked for).
    """

    fs: np.ndarray
    kind: np.ndarray
    open_loop_freq_hz: np.ndarray
    open_loop_zeta: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray
    undersampled: np.ndarray
    max_abs_z: np.ndarray
    gain_margin: np.ndarray
    maps: tuple


def sweep_fs(
    filters,
    sign: float,
    plant,
    lo: float,
    hi: float,
    n: int,
    *,
    settings: DiscretizeSettings | None = None,
    map_fs=MAP_FS,
    margins: bool = True,
    progress=None,
) -> FsSweep:
    """Chapter 3's sampling-rate study: the sampled closed loop at ``n`` rates from lo to hi.

    Parameters
    ----------
    filters : sequence of PpfFilter
    sign : float
    plant : Plant, System, control.StateSpace or (A, B, C, D)
        Continuous (:func:`ppftool.numerics.plant.plant_from_state_space`).
    lo, hi : float
        Hz, evenly spaced (``numpy.linspace``); ``lo`` must be above twice the highest filter
        frequency.
    n : int
    settings : DiscretizeSettings, optional
        Method, prewarp and delay (its ``fs`` is not used).
    map_fs : sequence of float
        Rates of the z-plane maps; those not above twice the highest filter are left out.
    margins : bool
        Compute the gain margin at every rate (the costliest part).
    progress : callable, optional
        Called with the fraction of the rates done (0..1), for a progress bar.

    Returns
    -------
    FsSweep

    Examples
    --------
    >>> from ppftool.numerics.continuous_loop import PpfFilter
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> sweep = sweep_fs([PpfFilter(10.0, 14.5, 0.15, 0.3)], 1, mode, 100.0, 400.0, 4,
    ...                  map_fs=(), margins=False)
    >>> sweep.fs.tolist(), sweep.freq_hz.shape
    ([100.0, 200.0, 300.0, 400.0], (4, 2))
    """
    settings = DiscretizeSettings() if settings is None else settings
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ParameterError("sweep_fs", f"needs 0 < lo < hi Hz (got {lo:g}, {hi:g})")
    if int(n) < 2:
        raise ParameterError("sweep_fs", f"needs n >= 2 rates (got {n})")
    filters = list(filters)
    settings.check_filters(filters, "sweep_fs", lo)
    settings.check_filters(filters, "sweep_fs", hi)
    p = plant_from_state_space(plant, parameter="plant")
    rates = np.linspace(lo, hi, int(n))
    runs = []
    for f in rates:
        runs.append(predict_loop(p, filters, sign, settings, fs=f, design_poles=(), margin=margins))
        if progress is not None:
            progress(len(runs) / (len(rates) + 1))  # the z-plane maps are the last share
    first = runs[0].poles
    top = max(f.freq_hz for f in filters)
    maps = tuple(pole_map(p, filters, sign, settings, f) for f in map_fs if f > 2 * top)
    if progress is not None:
        progress(1.0)
    return FsSweep(
        fs=rates,
        kind=np.array([r.kind for r in first], dtype=str),
        open_loop_freq_hz=np.array([r.open_loop_freq_hz for r in first]),
        open_loop_zeta=np.array([r.open_loop_zeta for r in first]),
        freq_hz=np.array([[r.freq_hz for r in run.poles] for run in runs]),
        zeta=np.array([[r.zeta for r in run.poles] for run in runs]),
        undersampled=np.array([[r.undersampled for r in run.poles] for run in runs]),
        max_abs_z=np.array([run.max_abs_z for run in runs]),
        gain_margin=np.array([run.gain_margin for run in runs]),
        maps=maps,
    )
