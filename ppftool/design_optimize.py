"""``ppftool design --method optimize``: every filter's frequency, damping and gain chosen jointly.

The objective is the largest peak of the *sampled* disturbance -> sensor response over the
targeted modes (an H-infinity-style objective; the thesis's chapter 7 asked for "an optimizing
routine"), on the causal loop ``discretize`` builds (ZOH plant, Tustin filters). The disturbance
is the plant's own (``/model``'s patch) or, on ``/identify``'s one-input plant, the modal part of
the control path (see :func:`ppftool.numerics.plant.plant_from_state_space`). With a frequency
tolerance the objective is the worst peak over the plant and the plant with every natural
frequency scaled by ``1 -+ tolerance`` (:meth:`ppftool.numerics.plant.Plant.frequency_scaled`): a
filter tuned onto its mode must keep working when the structure drifts or was identified a little
off. Constraints: the loop stays stable with every gain doubled (continuous and sampled), and no
untargeted in-band mode's peak rises more than ``OPTIMIZE_MAX_RISE_DB``. With the ``band``
objective (the default) the search covers the whole band too, a hundredth of the lowest mode to
min(fs/2, 1.2 x the highest mode): the amplification ``20 log10 |S|``, ``S = 1 / (1 - sign Pu
K)`` the change of the sensor response, may nowhere exceed the rule design's largest, so the
targeted peaks cannot be bought with a rise between the modes or below the filters. With
feedthrough compensation every response is the sensor *reading*'s (``run``'s). The search starts
from the rule design (SLSQP on the epigraph form) and never returns a design worse than it. This
module owns the objective (:class:`SampledObjective`), the search and its report
(:class:`OptimizeReport`).
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ppftool.design_rule import top_down
from ppftool.errors import ParameterError
from ppftool.numerics import sampling
from ppftool.numerics.continuous_loop import (
    PpfFilter,
    continuous_loop,
    filter_gains,
    gain_margin,
    reference_gain,
)
from ppftool.numerics.discrete_loop import closed_loop_response, plant_response, sampled_loop
from ppftool.numerics.plant import Plant, plant_from_state_space
from ppftool.numerics.spillover import band_top, reading_factor
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.units import db

#: The optimiser's constraints: gain margin and the rise allowed on untargeted in-band modes.
OPTIMIZE_GAIN_MARGIN = 2.0
OPTIMIZE_MAX_RISE_DB = 1.0
#: The optimiser's objective covers the plant with its frequencies 3 % low and high too: tuned
#: for the nominal plant alone it puts filters onto their modes with little damping, and a 3 %
#: shift of the thesis beam then costs its 133 Hz filter about 3 dB (docs/CLI.md).
DEFAULT_FREQUENCY_TOLERANCE = 0.03
#: ``targeted``: the targeted peaks and the untargeted windows only; ``band``: the amplification
#: over the whole band is held to the rule's too.
OBJECTIVES = ("targeted", "band")
DEFAULT_OBJECTIVE = "band"
#: Slack (dB) the response constraints keep below their limits on the grid, for the peaks between.
_GRID_SLACK_DB = 0.05
#: The band constraint: one SLSQP row per chunk of its grid, a smooth maximum (sharpness 1/dB,
#: chunk length, slack dB; it overestimates the chunk's maximum by at most ln(chunk) / rho).
_KS_RHO, _BAND_CHUNK, _KS_SLACK_DB = 50.0, 16, 0.02


@dataclass(frozen=True)
class OptimizeReport:
    """What ``--method optimize`` achieved, on the sampled loop at ``fs`` (causal, ZOH, Tustin).

    Peaks are ``20 log10 |T|`` of the disturbance -> sensor response (sensor volts per
    disturbance volt), the largest over each targeted mode's band or untargeted mode's window.
    Targeted peaks are the worst over the plant and its frequency-scaled copies (``1 -+
    frequency_tolerance``); untargeted peaks are the nominal plant's.

    Attributes
    ----------
    fs : float
        The loop rate, Hz.
    objective_db, rule_objective_db, open_loop_objective_db : float
        The largest targeted peak of the returned design, of the rule design, of the open loop.
    target_peaks_db, rule_target_peaks_db, open_loop_target_peaks_db : tuple of float
        Per target, in design order.
    untargeted_hz : tuple of float
        The untargeted in-band (below Nyquist) modes; ``*_untargeted_peaks_db`` their peaks.
    max_untargeted_rise_db : float
        Largest rise of an untargeted peak over open loop (returned design).
    max_untargeted_excess_db : float
        Largest rise over the constraint's reference, max(open loop, rule): at most 1 dB.
    gain_margin, sampled_gain_margin : float
        Of the returned design, continuous and sampled: at least 2 when ``improved``.
    improved : bool
        False when the rule design was returned (nothing feasible beat it).
    iterations : int
    message : str
        SLSQP's.
    frequency_tolerance : float
        The relative frequency shift the objective covers (0: the nominal plant only).
    objective_kind : str
        ``targeted`` or ``band`` (see :func:`optimized_design`).
    max_amplification_db, max_amplification_hz : float
        The returned design's largest amplification ``20 log10 |S|`` over the band (the nominal
        plant, sampled loop; ``S`` the change of the sensor response) and where it is.
    rule_max_amplification_db : float
        The rule design's: with ``band`` the returned design's is at most this.
    band_hz : tuple of float
        The band the amplification covers, ``(lowest mode / 100, min(fs/2, 1.2 x highest))``.
    """

    fs: float
    objective_db: float
    rule_objective_db: float
    open_loop_objective_db: float
    target_peaks_db: tuple
    rule_target_peaks_db: tuple
    open_loop_target_peaks_db: tuple
    untargeted_hz: tuple
    untargeted_peaks_db: tuple
    rule_untargeted_peaks_db: tuple
    open_loop_untargeted_peaks_db: tuple
    max_untargeted_rise_db: float
    max_untargeted_excess_db: float
    gain_margin: float
    sampled_gain_margin: float
    improved: bool
    iterations: int
    message: str
    frequency_tolerance: float = 0.0
    objective_kind: str = "targeted"
    max_amplification_db: float = float("nan")
    max_amplification_hz: float = float("nan")
    rule_max_amplification_db: float = float("nan")
    band_hz: tuple = ()


class SampledObjective:
    """The sampled loop's disturbance -> sensor response on fixed grids, by loop algebra.

    The plant's sampled responses (causal convention,
    :func:`ppftool.numerics.discrete_loop.plant_response`) are computed once; a Tustin filter's
    response on the unit circle is ``K(s)`` at :func:`ppftool.numerics.sampling.tustin_s`, so one
    evaluation costs O(grid x filters).

    Grids: each in-band mode (below Nyquist) owns the band between the geometric midpoints to its
    neighbours. A targeted mode's whole band is sampled (relative spacing 0.2 %); an untargeted
    mode's window is its band within +-15 %, sampled finer than a fifth of its half-power width.
    The amplification's grid (``band_grid``) covers ``band_hz``, from a hundredth of the lowest
    mode (where ``|S|`` tends to ``1 / (1 - dc_loop_gain)``) to min(fs/2, 1.2 x the highest mode):
    log-spaced (0.5 %) and, within +-15 % of every mode in it, as fine as the windows.

    Parameters
    ----------
    plant : Plant
        Inputs ``[control, disturbance]`` (or anything
        :func:`~ppftool.numerics.plant.plant_from_state_space` takes).
    sign : float
        ``u = sign * K y``.
    target_poles : sequence of complex
        The targeted open-loop poles.
    fs : float
        The loop rate, Hz.
    prewarp : bool
        Prewarp each Tustin filter at its own frequency.
    compensation : float
        The controller's feedthrough compensation ``Dc`` when ``plant`` is the compensated plant:
        the sensor reading is then ``y_c + Dc u_held``, so every response measured here is
        multiplied by ``1 + sign Dc K z^-1`` (the reading's change, not ``y_c``'s; 0: none).

    Attributes
    ----------
    plant_d : System
        The ZOH plant at ``fs``.
    grid : ndarray
        Every band's and window's frequencies, Hz, concatenated.
    target_slices, window_slices : list of slice
        Each targeted band's and untargeted window's part of ``grid``.
    window_hz : list of float
        The untargeted in-band modes' frequencies.
    Pu, Pw : ndarray of complex
        The sampled plant's control -> sensor and disturbance -> sensor responses on ``grid``.
    band_hz, band_grid, band_Pu : tuple, ndarray, ndarray
        The amplification's band, its grid (Hz) and the control -> sensor response there.
    open_target_peaks, open_window_peaks : ndarray
        The open loop's peaks (dB), as :meth:`SampledObjective.measure` returns them.
    """

    def __init__(self, plant: Plant, sign, target_poles, fs, prewarp, compensation=0.0):
        plant = plant_from_state_space(plant)
        self.sign, self.fs, self.prewarp, self.compensation = sign, fs, prewarp, compensation
        self.plant_d = sampling.zoh(plant, fs)
        modes = plant.modes()
        freq, zeta = pole_frequency_damping(modes)
        top = band_top(plant, fs)  # the band design's whole-band report covers
        inband = freq < fs / 2
        freq, zeta, modes = freq[inband], zeta[inband], modes[inband]
        targets = [int(np.argmin(np.abs(modes - p))) for p in target_poles]
        edges = np.sqrt(freq[1:] * freq[:-1])
        first = freq[0] ** 2 / edges[0] if edges.size else freq[0] / 1.5
        last = min(fs / 2, freq[-1] ** 2 / edges[-1] if edges.size else freq[-1] * 1.5)
        lower, upper = np.append(first, edges), np.append(edges, last)
        grids, slices, count = [], {}, 0
        self.window_hz = []
        for m in range(freq.size):
            if m in targets:
                lo, hi, spacing = lower[m], upper[m], 0.002
            else:
                lo, hi = max(lower[m], freq[m] / 1.15), min(upper[m], freq[m] * 1.15)
                spacing = min(zeta[m], 0.01) / 5
                self.window_hz.append(float(freq[m]))
            g = np.geomspace(lo, hi, int(np.clip(np.log(hi / lo) / spacing, 50, 2000)))
            slices[m] = slice(count, count + g.size)
            count += g.size
            grids.append(g)
        self.target_slices = [slices[m] for m in targets]
        self.window_slices = [slices[m] for m in range(freq.size) if m not in targets]
        self.grid = np.concatenate(grids)
        self.Pu, self.Pw = self._plant(self.grid)
        self.open_target_peaks, self.open_window_peaks = self.measure(None)
        self.band_hz = (float(freq[0] / 100), top)
        self.band_grid = _band_grid(self.band_hz, freq, zeta)
        self.band_Pu = self._plant(self.band_grid)[0]

    def _plant(self, freq_hz):
        return plant_response(self.plant_d, freq_hz, control_input=0, disturbance_input=1)

    def _controller(self, filters, freq_hz):
        """The Tustin filter bank's response at ``freq_hz``."""
        K = np.zeros(np.shape(freq_hz), dtype=complex)
        for f in filters:
            K += f.response(
                sampling.tustin_s(freq_hz, self.fs, f.freq_hz if self.prewarp else None)
            )
        return K

    def _reading(self, K, freq_hz):
        """The sensor reading's change over ``y_c``'s: ``1 + sign Dc K z^-1``."""
        lag = np.exp(-2j * np.pi * freq_hz / self.fs)
        return reading_factor(K, self.sign, self.compensation, lag)

    def response(self, filters, freq_hz=None):
        """Closed-loop response on the grid (or at ``freq_hz``); open loop for ``filters=None``."""
        if freq_hz is None:
            freq_hz, Pu, Pw = self.grid, self.Pu, self.Pw
        else:
            Pu, Pw = self._plant(freq_hz)
        if filters is None:
            return Pw
        K = self._controller(filters, freq_hz)
        T = closed_loop_response(Pu, Pw, K, self.sign)
        return T * self._reading(K, freq_hz) if self.compensation else T

    def peak(self, filters, sl: slice) -> float:
        """Largest |T| in dB over a grid slice, refined between the grid maximum's neighbours."""
        values = db(self.response(filters)[sl] if filters is not None else self.Pw[sl])
        return _refined_max(lambda f: db(self.response(filters, f)), self.grid[sl], values)[0]

    def measure(self, filters):
        """Peaks (dB) of each target's band, in target order, and of each untargeted window."""
        return (
            np.array([self.peak(filters, sl) for sl in self.target_slices]),
            np.array([self.peak(filters, sl) for sl in self.window_slices]),
        )

    def sensitivity(self, filters, freq_hz=None):
        """``S = 1 / (1 - sign Pu K)`` on ``band_grid`` (or at ``freq_hz``), times the reading's
        factor: the loop's change of the sensor response whatever the disturbance's input (this
        SISO loop's disturbance -> sensor response is ``Pw S``). Ones for ``filters=None``."""
        if freq_hz is None:
            freq_hz, Pu = self.band_grid, self.band_Pu
        else:
            Pu = self._plant(freq_hz)[0]
        if filters is None:
            return np.ones(np.shape(freq_hz), dtype=complex)
        K = self._controller(filters, freq_hz)
        return closed_loop_response(Pu, 1.0, K, self.sign) * self._reading(K, freq_hz)

    def amplification(self, filters) -> tuple[float, float]:
        """Largest ``20 log10 |S|`` over the band, dB, and where, Hz (refined as :meth:`peak`)."""
        values = db(self.sensitivity(filters))
        return _refined_max(lambda f: db(self.sensitivity(filters, f)), self.band_grid, values)


def _refined_max(fun_db, grid, values):
    """``(max, where)`` of ``values = fun_db(grid)``, refined between the maximum's neighbours."""
    k = int(np.argmax(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    from scipy.optimize import minimize_scalar

    best = minimize_scalar(
        lambda f: -float(fun_db(np.array([f]))[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-7 * lo},
    )
    if -float(best.fun) > values[k]:
        return -float(best.fun), float(best.x)
    return float(values[k]), float(grid[k])


def _band_grid(band_hz, freq, zeta):
    """The amplification's grid: log-spaced over ``band_hz`` at 0.5 %, and within +-15 % of each
    mode in the band finer than a fifth of its half-power width (as the windows)."""
    lo, hi = band_hz
    parts = [np.geomspace(lo, hi, max(int(np.log(hi / lo) / 0.005), 50))]
    for f, z in zip(freq, zeta):
        a, b = max(lo, f / 1.15), min(hi, f * 1.15)
        if a < b:
            spacing = min(z, 0.01) / 5
            parts.append(np.geomspace(a, b, int(np.clip(np.log(b / a) / spacing, 50, 2000))))
    return np.unique(np.concatenate(parts))


def _constraint_points(obj: SampledObjective, window_limit):
    """One objective's grid indices: the targeted bands', and the windows' with their limits."""
    index = np.arange(obj.grid.size)
    targeted = np.concatenate([index[sl] for sl in obj.target_slices])
    windows = [index[sl] for sl in obj.window_slices]
    limits = [np.full(w.size, lim - _GRID_SLACK_DB) for w, lim in zip(windows, window_limit)]
    return targeted, np.concatenate(windows + [np.zeros(0, int)]), np.concatenate(limits + [[]])


def _smooth_max(values, jac, starts):
    """Kreisselmeier-Steinhauser maximum ``m + ln(sum exp(rho (v - m))) / rho`` of each chunk
    ``values[starts[i]:starts[i+1]]`` (``m`` the chunk's maximum) and its Jacobian."""
    if starts.size == 0:
        return np.zeros(0), np.zeros((0, jac.shape[1]))
    top = np.maximum.reduceat(values, starts)
    which = np.repeat(np.arange(starts.size), np.diff(np.append(starts, values.size)))
    weight = np.exp(_KS_RHO * (values - top[which]))
    total = np.add.reduceat(weight, starts)
    smooth_jac = np.add.reduceat(weight[:, None] * jac, starts) / total[:, None]
    return top + np.log(total) / _KS_RHO, smooth_jac


def _optimize(objs, plant, sign, start, window_limits, fs, prewarp, band_limits, progress):
    """Minimise the largest targeted peak of the sampled loop from ``start`` (SLSQP).

    ``objs`` are the nominal plant's :class:`SampledObjective` first, then those of its
    frequency-scaled copies; ``window_limits`` one array per objective, ``band_limits`` (the
    ``band`` objective) one amplification limit (dB) per objective. Epigraph form: minimise
    ``t`` subject to ``|T(f)|_dB <= t`` on every objective's targeted bands,
    ``|T(f)|_dB <= window_limit`` on every untargeted in-band mode's window,
    ``|S(f)|_dB <= band_limit`` on every objective's band grid, and stability of the
    continuous and the sampled loop with every gain multiplied by 2 (plus ``2 dc_loop_gain < 1``,
    necessary for any stable positive-feedback loop of stable parts). Variables:
    ``ln(freq / target)``, ``ln zeta``, ``ln(g |G(0)|)`` per filter, and ``t``. The response
    constraints' Jacobian is analytic; the eigenvalue constraints' by forward differences.
    Stability is required of the nominal plant: for a negative-imaginary plant it does not
    depend on the frequency scale (the DC gain does not move).
    """
    n = len(start)
    g_ref = reference_gain(plant)
    target_hz = np.array([f.target_hz for f in start])
    parts = [_constraint_points(o, lim) for o, lim in zip(objs, window_limits)]
    # every objective's targeted points first, then every window point: all loop algebra is
    # pointwise, so the plants' grids simply stack
    order = [(o, t) for o, (t, _, _) in zip(objs, parts)] + [
        (o, w) for o, (_, w, _) in zip(objs, parts)
    ]
    freq_pts = np.concatenate([o.grid[i] for o, i in order])
    Pu = np.concatenate([o.Pu[i] for o, i in order])
    Pw = np.concatenate([o.Pw[i] for o, i in order])
    limits = np.concatenate([lim for _, _, lim in parts])
    nr = freq_pts.size
    starts, band_limit = np.zeros(0, int), np.zeros(0)
    if band_limits is not None:  # |S| is the response with Pw = 1: the same algebra and Jacobian
        freq_pts = np.concatenate([freq_pts] + [o.band_grid for o in objs])
        Pu = np.concatenate([Pu] + [o.band_Pu for o in objs])
        Pw = np.concatenate([Pw] + [np.ones(o.band_grid.size) for o in objs])
        sizes = [o.band_grid.size for o in objs]
        offsets = np.cumsum([0] + sizes[:-1])
        chunks = [off + np.arange(0, size, _BAND_CHUNK) for off, size in zip(offsets, sizes)]
        starts = np.concatenate(chunks)
        band_limit = np.concatenate([np.full(c.size, b) for c, b in zip(chunks, band_limits)])
    nt = sum(t.size for t, _, _ in parts)
    n_points = freq_pts.size
    compensation = objs[0].compensation
    c = sign * compensation * np.exp(-2j * np.pi * freq_pts / fs)
    nominal_d = objs[0].plant_d
    scale = OPTIMIZE_GAIN_MARGIN * (1 + 1e-3)
    w_low = 2 * np.pi * float(pole_frequency_damping(plant.modes())[0].min())

    def filters_of(x):
        return [
            PpfFilter(float(t), float(t * np.exp(u)), float(np.exp(v)), float(g_ref * np.exp(q)))
            for t, u, v, q in zip(target_hz, x[:n], x[n : 2 * n], x[2 * n :])
        ]

    def response_db(x):
        """dB on the constraint points and its Jacobian with respect to x."""
        K = np.zeros(n_points, dtype=complex)
        dK = np.zeros((n_points, 3 * n), dtype=complex)
        for i, f in enumerate(filters_of(x)):
            s = sampling.tustin_s(freq_pts, fs, f.freq_hz if prewarp else None)
            w = f.omega
            den = s**2 + 2 * f.zeta * w * s + w**2
            Ki = f.gain * w**2 / den
            K += Ki
            dK[:, i] = Ki * (2 - (2 * f.zeta * w * s + 2 * w**2) / den)
            if prewarp:  # s moves with the prewarp frequency: d s / d ln w = s (1 - wT / sin wT)
                wt = w / fs
                dK[:, i] -= Ki * (2 * s + 2 * f.zeta * w) / den * s * (1 - wt / np.sin(wt))
            dK[:, n + i] = -Ki * 2 * f.zeta * w * s / den
            dK[:, 2 * n + i] = Ki
        return_difference = 1.0 - sign * Pu * K
        T, dlnT = Pw / return_difference, sign * Pu / return_difference
        if compensation:  # the sensor reading: times 1 + c K, c = sign Dc z^-1
            T, dlnT = T * (1.0 + c * K), dlnT + c / (1.0 + c * K)
        return db(T), (20 / np.log(10)) * (dlnT[:, None] * dK).real

    def stability(x):
        filters = filters_of(x)
        g = filter_gains(filters)
        cont = -np.max(continuous_loop(plant, filters, sign).eigenvalues(scale * g).real)
        loop_d = sampled_loop(plant, filters, sign, fs, prewarp, nominal_d)
        disc = 1 - loop_d.max_abs_eigenvalue(scale)
        return np.array(
            [cont / w_low, 100 * disc, 1 - scale * sign * plant.control_dc_gain() * g.sum()]
        )

    cache, evaluations = {}, [0]

    def constraints(y):
        key = y.tobytes()
        if key not in cache:
            evaluations[0] += 1
            progress(evaluations[0] / (evaluations[0] + 60))
            x, t = y[:-1], y[-1]
            peaks_db, jac = response_db(x)
            base = stability(x)
            ks, ks_jac = _smooth_max(peaks_db[nr:], jac[nr:], starts)
            values = np.concatenate(
                [t - peaks_db[:nt], limits - peaks_db[nt:nr], band_limit - _KS_SLACK_DB - ks, base]
            )
            J = np.zeros((values.size, y.size))
            J[:nr, :-1] = -jac[:nr]
            J[nr : nr + ks.size, :-1] = -ks_jac
            J[:nt, -1] = 1.0
            for k in range(x.size):
                step = np.zeros_like(x)
                step[k] = 1e-6
                J[nr + ks.size :, k] = (stability(x + step) - base) / 1e-6
            cache.clear()
            cache[key] = (values, J)
            if values[nt:].min() >= -1e-6 and peaks_db[:nt].max() < best[0]:
                best[:] = [float(peaks_db[:nt].max()), x.copy()]
        return cache[key]

    best = [np.inf, None]  # the best point SLSQP visited that meets every other constraint

    ratio_hi = np.log(np.minimum(2.5, 0.9 * (fs / 2) / target_hz))
    lo = np.concatenate(
        [np.full(n, np.log(0.5)), np.full(n, np.log(0.01)), np.full(n, np.log(1e-4))]
    )
    hi = np.concatenate([ratio_hi, np.zeros(n), np.zeros(n)])
    start_x = [[f.freq_hz / f.target_hz for f in start], [f.zeta for f in start]]
    x0 = np.clip(np.log(np.concatenate(start_x + [filter_gains(start) / g_ref])), lo, hi)
    ineq = {"type": "ineq", "fun": lambda y: constraints(y)[0], "jac": lambda y: constraints(y)[1]}
    # floor for t: out of the stable region SLSQP's relaxed subproblem would send it to -1e7
    t_floor = float(np.max(response_db(x0)[0][:nt])) - 60.0

    from scipy.optimize import minimize

    def search(x_start):
        return minimize(
            lambda y: y[-1],
            np.append(x_start, float(np.max(response_db(x_start)[0][:nt]))),
            jac=lambda y: np.eye(y.size)[-1],
            method="SLSQP",
            bounds=list(zip(np.append(lo, t_floor), np.append(hi, np.inf))),
            constraints=[ineq],
            options={"maxiter": 200, "ftol": 1e-6},
        )

    result = search(x0)
    # SLSQP can leave the stable region in one step (the eigenvalue constraints are only piecewise
    # smooth) and not find its way back: search again from the best point it visited, and keep
    # that point if the second search fails too
    if not result.success and best[1] is not None:
        result = search(best[1])
    if not result.success and best[1] is not None:
        return filters_of(best[1]), result
    return filters_of(result.x[:-1]), result


def optimized_design(
    plant,
    sign,
    rule_filters,
    rule_steps,
    poles,
    fs,
    prewarp,
    tolerance=0.0,
    objective: str = DEFAULT_OBJECTIVE,
    compensation: float = 0.0,
    progress: Callable[[float], None] | None = None,
):
    """Run the optimiser from the rule design; keep its result only if feasible and better.

    Returns ``(filters, steps, report, notes)``: the optimised filters (or the rule's), the
    root locus steps of their design, the :class:`OptimizeReport` and notes for the user.

    ``objective`` is ``band`` (default) or ``targeted``. Both minimise the largest targeted peak
    under the constraints below; ``band`` adds the whole band: the amplification
    ``20 log10 |S|`` on :attr:`SampledObjective.band_grid` may not exceed the rule design's
    largest (on each plant the objective covers), so the returned design's
    ``max_amplification_db`` is never above the rule's. ``targeted`` is the objective without it
    (a design may then raise the sensor between the modes, below the filters, by more than the
    rule does); the report gives the amplification either way. ``compensation`` is the
    controller's ``Dc`` when ``plant`` is the compensated plant: every peak and amplification is
    then of the sensor reading ``y_c + Dc u_held`` (:class:`SampledObjective`), as ``run``
    measures it and :mod:`ppftool.numerics.spillover` reports it.

    The untargeted windows may not rise more than 1 dB above the larger of their open-loop peak
    and the rule design's: below every filter the loop gain is nearly its DC value, so PPF lifts
    the sensor response there by about ``1 / (1 - dc_loop_gain)`` whatever the tuning (the mode
    below the lowest target rises by several dB under the rule too); the optimiser must not add to
    that, nor spill more than 1 dB onto any other mode. With ``tolerance`` > 0 the objective and
    the window constraints cover the plant with its frequencies scaled by ``1 -+ tolerance`` too;
    the report's targeted peaks are then the worst over the three plants, its untargeted peaks
    the nominal plant's. ``progress`` (optional) gets an estimate of the fraction done at every
    evaluation of SLSQP's constraints: k / (k + 60) after k (their count is not known before).
    """
    if objective not in OBJECTIVES:
        raise ParameterError(
            "objective", f"must be one of {', '.join(OBJECTIVES)} (got {objective!r})"
        )
    plant = plant_from_state_space(plant)
    scales = (1.0,) if tolerance == 0 else (1.0, 1.0 - tolerance, 1.0 + tolerance)
    objs = [
        SampledObjective(
            plant.frequency_scaled(k), sign, np.asarray(poles) * k, fs, prewarp, compensation
        )
        for k in scales
    ]
    nominal = objs[0]

    def measure(filters):
        """Worst targeted peaks over the plants, and each plant's untargeted windows."""
        each = [o.measure(filters) for o in objs]
        return np.max([p for p, _ in each], axis=0), [w for _, w in each]

    rule_peaks, rule_windows = measure(rule_filters)
    references = [np.maximum(o.open_window_peaks, w) for o, w in zip(objs, rule_windows)]
    limits = [r + OPTIMIZE_MAX_RISE_DB for r in references]
    rule_amplification = [o.amplification(rule_filters)[0] for o in objs]
    band_limits = rule_amplification if objective == "band" else None

    def margins(filters):
        sampled = sampled_loop(plant, filters, sign, fs, prewarp, nominal.plant_d)
        return gain_margin(plant, filters, sign), sampled.gain_margin()

    args = objs, plant, sign, rule_filters, limits, fs, prewarp, band_limits
    candidate, result = _optimize(*args, progress or (lambda fraction: None))
    peaks, windows = measure(candidate)
    margin, d_margin = margins(candidate)
    within = all(bool(np.all(w <= lim + 1e-9)) for w, lim in zip(windows, limits))
    feasible = min(margin, d_margin) >= OPTIMIZE_GAIN_MARGIN and within
    pairs = zip(objs, band_limits or [])
    feasible &= all(o.amplification(candidate)[0] <= b + 1e-9 for o, b in pairs)
    improved = feasible and peaks.max() < rule_peaks.max()
    notes = []
    if improved:
        filters, shapes = candidate, [f.with_gain(0.0) for f in candidate]
        _, steps = top_down(plant, sign, shapes, poles, 0.0, [f.gain for f in filters])
    else:
        filters, steps, peaks, windows = rule_filters, rule_steps, rule_peaks, rule_windows
        margin, d_margin = margins(filters)
        notes.append(
            "the optimiser found no feasible design better than the rule's, which is "
            f"returned (SLSQP: {result.message})"
        )
    open_peaks = np.max([o.open_target_peaks for o in objs], axis=0)
    amplification_db, amplification_hz = nominal.amplification(filters)
    rise = windows[0] - nominal.open_window_peaks
    report = OptimizeReport(
        fs=float(fs),
        objective_db=float(peaks.max()),
        rule_objective_db=float(rule_peaks.max()),
        open_loop_objective_db=float(open_peaks.max()),
        target_peaks_db=tuple(peaks.tolist()),
        rule_target_peaks_db=tuple(rule_peaks.tolist()),
        open_loop_target_peaks_db=tuple(open_peaks.tolist()),
        untargeted_hz=tuple(nominal.window_hz),
        untargeted_peaks_db=tuple(windows[0].tolist()),
        rule_untargeted_peaks_db=tuple(rule_windows[0].tolist()),
        open_loop_untargeted_peaks_db=tuple(nominal.open_window_peaks.tolist()),
        max_untargeted_rise_db=float(rise.max(initial=-np.inf)),
        max_untargeted_excess_db=float(
            max((w - r).max(initial=-np.inf) for w, r in zip(windows, references))
        ),
        gain_margin=float(margin),
        sampled_gain_margin=float(d_margin),
        improved=bool(improved),
        iterations=int(result.nit),
        message=str(result.message),
        frequency_tolerance=float(tolerance),
        objective_kind=objective,
        max_amplification_db=float(amplification_db),
        max_amplification_hz=float(amplification_hz),
        rule_max_amplification_db=float(rule_amplification[0]),
        band_hz=nominal.band_hz,
    )
    return filters, steps, report, notes
