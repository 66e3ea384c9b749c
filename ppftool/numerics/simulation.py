"""The compiled real-time loop: the thesis's PPF_T8.C on the continuous plant, sample by sample.

This module owns how ``ppftool run`` steps the sampled loop (appendix B, PPF_T8.C). The plant is in
modal form and sampled exactly (:mod:`ppftool.numerics.modal_sampling`); its response to the
disturbance is computed before the loop, so only the control path runs in the compiled per-sample
loop (:func:`loop_kernel`): sample, ADC, feedthrough compensation ``y_c = y - Dc u_held``,
``u = sign (Cd x + Dd y_c)``, switch-on, saturation, DAC, ``x = Ad x + Bd y_c``, and the
zero-order hold of ``u``, split at the computational delay's fraction of a sample, into the modal
states.

The kernel reads one structured argument, :class:`LoopInput` (built by :func:`loop_input`: the
modal control path, the controller, the precomputed disturbance response and sensor noise, the
converters as a :class:`Converters` record, the switch-on step, the delay and the divergence
bound) and returns one :class:`LoopOutput`. :func:`reference_loop` runs the same equations on the
same argument as a plain numpy per-step loop (the test oracle and the benchmark's baseline), and
:func:`loop_spectral_radius` linearises the loop that argument describes. :class:`LoopStepper`
runs the kernel a stretch of steps at a time, its state carried over, so that a long run need not
hold its whole disturbance response at once (``loop_kernel`` is one stretch).

``LoopInput`` and ``Converters`` are named tuples: numba compiles functions of them (and caches
them, ``cache=True``) as it does of plain arrays and scalars, one signature for every call since
:func:`loop_input` fixes every field's type. numba is imported on the kernel's first call
(:func:`ppftool.numerics.jit.lazy_njit`), not with this module.
"""

from typing import NamedTuple

import numpy as np

from ppftool.errors import DataError
from ppftool.numerics.jit import lazy_njit
from ppftool.numerics.modal_sampling import ModalPlant, SampledModes
from ppftool.numerics.system import as_system


class Converters(NamedTuple):
    """The converters and limits of the loop, in the kernel's terms (0 or inf = ideal / none).

    Attributes
    ----------
    adc_step : float
        Sensor volts per ADC code (0 = ideal).
    adc_lo, adc_hi : float
        Lowest and highest ADC codes.
    saturation : float
        ``|u|`` limit, V (``inf`` = none).
    dac_scale, dac_offset, dac_max : float
        ``code = round(dac_scale u + dac_offset)`` clipped to ``0..dac_max`` (``dac_scale`` 0 =
        ideal).

    Examples
    --------
    >>> Converters(saturation=1.2).adc_step  # an ideal ADC
    0.0
    """

    adc_step: float = 0.0
    adc_lo: float = 0.0
    adc_hi: float = 0.0
    saturation: float = np.inf
    dac_scale: float = 0.0
    dac_offset: float = 0.0
    dac_max: float = 0.0


class LoopInput(NamedTuple):
    """Everything the loop kernel reads: the one argument of :func:`loop_kernel`.

    Build it with :func:`loop_input`, which fixes each field's type (float64 arrays, C order;
    float and int scalars).

    Attributes
    ----------
    phi_re, phi_im : ndarray, shape (modes,)
        ``e^{lam T}`` of the modes the control reaches, real and imaginary parts.
    gamma_a_re, gamma_a_im, gamma_b_re, gamma_b_im : ndarray, shape (modes,)
        The held control's weights before and after the delay's fraction of a step
        (:class:`ppftool.numerics.modal_sampling.SampledModes`).
    d_control : float
        The plant's control -> sensor feedthrough.
    feedthrough_compensation : float
        ``Dc``, V/V: the controller reads ``y_c = y - Dc u_held``, ``u_held = u[k-m-1]`` the
        control the sensor sees at sample ``k`` through ``d_control`` (0: none). With ``Dc =
        d_control`` it cancels the feedthrough exactly (ideal converters).
    Ad : ndarray, shape (nc, nc)
    Bd, Cd : ndarray, shape (nc,)
    Dd : float
        The discrete SISO controller.
    sign : float
        +1 or -1: ``u = sign (Cd x + Dd y)``.
    disturbance_response : ndarray, shape (K,)
        The sensor's response to the disturbance alone at each sample; ``K`` is the number of
        loop steps.
    noise : ndarray, shape (K,) or (0,)
        Sensor noise added before the ADC (empty: none).
    converters : Converters
    switch_on_step : int
        The first step whose control is applied.
    delay_whole : int
        Whole samples of computational delay.
    divergence_bound : float
        The loop stops when the sensor or the unclipped control exceeds it, V.
    """

    phi_re: np.ndarray
    phi_im: np.ndarray
    gamma_a_re: np.ndarray
    gamma_a_im: np.ndarray
    gamma_b_re: np.ndarray
    gamma_b_im: np.ndarray
    d_control: float
    feedthrough_compensation: float
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: float
    sign: float
    disturbance_response: np.ndarray
    noise: np.ndarray
    converters: Converters
    switch_on_step: int
    delay_whole: int
    divergence_bound: float


class LoopOutput(NamedTuple):
    """What the loop kernel returns.

    Attributes
    ----------
    y : ndarray, shape (n_steps,)
        The sensor as the ADC read it, V (before the feedthrough compensation, which only the
        controller sees).
    u : ndarray, shape (n_steps,)
        The control as the DAC wrote it, V.
    sensor : ndarray, shape (n_steps,)
        The true sensor at the samples (before noise and ADC), V.
    n_steps : int
        Steps done (fewer than asked when the loop diverged).
    n_clipped : int
        Steps whose control was clipped (saturation or the DAC's range).
    diverged : bool
        The loop passed the divergence bound and stopped.
    n_adc_clipped : int
        Steps whose ADC input (sensor plus noise) was beyond the ADC's range, so that the
        controller read the range's end (counted from the start of the run; 0 for an ideal ADC).
    """

    y: np.ndarray
    u: np.ndarray
    sensor: np.ndarray
    n_steps: int
    n_clipped: int
    diverged: bool
    n_adc_clipped: int = 0


def _real(a) -> np.ndarray:
    return np.ascontiguousarray(np.real(a), dtype=np.float64)


def _imag(a) -> np.ndarray:
    return np.ascontiguousarray(np.imag(a), dtype=np.float64)


def loop_input(
    plant: ModalPlant,
    modes: SampledModes,
    controller,
    *,
    sign: float,
    disturbance_response: np.ndarray,
    noise: np.ndarray,
    converters: Converters,
    switch_on_step: int,
    divergence_bound: float,
    feedthrough_compensation: float = 0.0,
) -> LoopInput:
    """The kernel's argument: the loop of ``controller`` on ``plant``, typed for the kernel.

    Only the modes the control reaches take part.

    Parameters
    ----------
    plant : ModalPlant
    modes : SampledModes
        ``plant`` sampled at the loop rate with the loop's delay.
    controller : System, control.StateSpace, scipy.signal system or (Ad, Bd, Cd, Dd)
        The discrete SISO controller at the loop rate, sensor in, control out.
    sign : float
        +1 or -1.
    disturbance_response : ndarray, shape (K,)
        The sensor's response to the disturbance alone
        (:func:`ppftool.numerics.modal_sampling.disturbance_response`).
    noise : ndarray, shape (K,) or (0,)
        Sensor noise, V (empty: none).
    converters : Converters
    switch_on_step : int
        First step whose control is applied (``K``: never).
    divergence_bound : float
        V.
    feedthrough_compensation : float
        ``Dc``, V/V: subtracted, times the held control, from each sensor sample the controller
        reads (0: none).

    Returns
    -------
    LoopInput

    Raises
    ------
    DataError
        When the controller is not SISO.
    """
    Ad, Bd, Cd, Dd = as_system(controller, "controller")
    if Dd.shape != (1, 1):
        raise DataError(
            f"the controller must have 1 input and 1 output, got {Dd.shape[1]} input(s) and "
            f"{Dd.shape[0]} output(s)"
        )
    used = plant.r_control != 0
    phi, ga, gb = modes.phi[used], modes.gamma_a[used], modes.gamma_b[used]
    f64 = np.float64
    return LoopInput(
        phi_re=_real(phi),
        phi_im=_imag(phi),
        gamma_a_re=_real(ga),
        gamma_a_im=_imag(ga),
        gamma_b_re=_real(gb),
        gamma_b_im=_imag(gb),
        d_control=f64(plant.d_control),
        feedthrough_compensation=f64(feedthrough_compensation),
        Ad=np.ascontiguousarray(np.atleast_2d(Ad), dtype=f64).reshape(Bd.size, Bd.size),
        Bd=np.ascontiguousarray(np.ravel(Bd), dtype=f64),
        Cd=np.ascontiguousarray(np.ravel(Cd), dtype=f64),
        Dd=f64(Dd[0, 0]),
        sign=f64(sign),
        disturbance_response=np.ascontiguousarray(disturbance_response, dtype=f64),
        noise=np.ascontiguousarray(noise, dtype=f64),
        converters=Converters(*(f64(value) for value in converters)),
        switch_on_step=np.int64(switch_on_step),
        delay_whole=np.int64(modes.delay_whole),
        divergence_bound=f64(divergence_bound),
    )


def loop_kernel(p: LoopInput) -> LoopOutput:
    """The compiled per-sample loop: the equations of :func:`reference_loop`.

    Modal states are kept as real and imaginary parts, i.e. 2x2 rotation-scaling blocks
    ``[[phi_re, -phi_im], [phi_im, phi_re]]``. One :class:`LoopStepper` pass over the whole run.

    Parameters
    ----------
    p : LoopInput

    Returns
    -------
    LoopOutput
    """
    return LoopStepper(p).advance(p.disturbance_response, p.noise)


class LoopStepper:
    """The compiled loop run a stretch of steps at a time, its state carried between stretches.

    The modal and controller states, the last ``m + 1`` controls (the held and delayed inputs),
    the step count and the clipped count carry over, so stretches give the numbers of one pass.

    Parameters
    ----------
    p : LoopInput
        The loop; its ``disturbance_response`` and ``noise`` are not read (each stretch brings
        its own).

    Attributes
    ----------
    n_steps, n_clipped, n_adc_clipped : int
        Steps done, steps whose control was clipped and steps whose ADC input was beyond its
        range, so far.
    diverged : bool
        The loop passed the divergence bound (nothing more is simulated).
    """

    def __init__(self, p: LoopInput):
        self._p = p
        nm, nc, m = p.phi_re.size, p.Bd.size, int(p.delay_whole)
        self._state = (np.zeros(nm), np.zeros(nm), np.zeros(nc), np.zeros(nc))
        self._held = np.zeros(m + 1)  # u[k0 - m - 1] .. u[k0 - 1]: none yet
        self.n_steps = 0
        self.n_clipped = 0
        self.n_adc_clipped = 0
        self.diverged = False

    def advance(self, disturbance_response: np.ndarray, noise: np.ndarray) -> LoopOutput:
        """The next stretch of steps: the disturbance response (and noise, or empty) of each.

        Returns
        -------
        LoopOutput
            This stretch's records (cut at divergence), ``n_steps`` and ``n_clipped`` counted
            from the start of the run.
        """
        if self.diverged:
            raise ValueError("the loop diverged: there is no next step")
        yd = np.ascontiguousarray(disturbance_response, dtype=np.float64)
        noise = np.ascontiguousarray(noise, dtype=np.float64)
        n, held = yd.size, self._held.size
        if noise.size not in (0, n):
            raise ValueError(f"noise has {noise.size} values for {n} steps")
        # the records come from numpy's allocator: it asks for huge pages for large arrays,
        # which the loop fills measurably faster than memory numba allocates
        y, sensor = np.empty(n), np.empty(n)
        u = np.empty(held + n)  # the held controls, then this stretch's
        u[:held] = self._held
        counts = np.array([self.n_steps, self.n_clipped, self.n_adc_clipped], dtype=np.int64)
        done = _loop_kernel(self._p, yd, noise, *self._state, counts, y, u, sensor)
        self.n_steps, self.n_clipped, self.n_adc_clipped = (int(c) for c in counts)
        self.diverged = done < n
        if self.diverged:
            done += 1  # the step that diverged is recorded
        self._held = u[done : done + held].copy()  # the last m + 1 controls
        u = u[held : held + done]
        return LoopOutput(
            y[:done],
            u,
            sensor[:done],
            self.n_steps,
            self.n_clipped,
            self.diverged,
            self.n_adc_clipped,
        )


@lazy_njit
def _loop_kernel(p, yd, noise, zr, zi, x, xn, counts, y_out, u_out, sensor_out):  # pragma: no cover
    """:class:`LoopStepper`'s stretch, compiled: the steps of ``yd``, writing the records.

    ``u_out`` starts with the ``m + 1`` controls held before the stretch; every later entry is
    written before it is read (``u[k - m - 1]``, ``m >= 0``). ``zr + j zi`` (modes), ``x``
    (controller) and ``counts`` (steps, clipped steps, ADC-clipped steps) are read and left for
    the next stretch.
    Returns the steps done, the diverging one not counted (``yd.size`` when none diverged).
    """
    phr = p.phi_re
    phi_im = p.phi_im
    gar = p.gamma_a_re
    gai = p.gamma_a_im
    gbr = p.gamma_b_re
    gbi = p.gamma_b_im
    du = p.d_control
    dc = p.feedthrough_compensation
    Ad = p.Ad
    Bd = p.Bd
    Cd = p.Cd
    Dd = p.Dd
    sign = p.sign
    adc_step = p.converters.adc_step
    adc_lo = p.converters.adc_lo
    adc_hi = p.converters.adc_hi
    saturation = p.converters.saturation
    dac_scale = p.converters.dac_scale
    dac_offset = p.converters.dac_offset
    dac_max = p.converters.dac_max
    k_on = p.switch_on_step
    m1 = p.delay_whole + 1
    bound = p.divergence_bound
    nm = phr.size
    nc = Bd.size
    k0 = counts[0]
    has_noise = noise.size > 0
    has_a = False
    for i in range(nm):
        if gar[i] != 0.0 or gai[i] != 0.0:
            has_a = True
    n_sat = counts[1]
    n_adc = counts[2]
    for j in range(yd.size):
        # 1. sample: the sensor sees the input held since the previous step
        ua = u_out[j]  # u[k - m - 1]
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        i = 0
        while i + 4 <= nm:
            s0 += zr[i]
            s1 += zr[i + 1]
            s2 += zr[i + 2]
            s3 += zr[i + 3]
            i += 4
        while i < nm:
            s0 += zr[i]
            i += 1
        ytrue = yd[j] + ((s0 + s1) + (s2 + s3)) + du * ua
        ym = ytrue
        if has_noise:
            ym += noise[j]
        if adc_step > 0.0:
            code = np.floor(ym / adc_step + 0.5)
            if code > adc_hi:
                code = adc_hi
                n_adc += 1
            elif code < adc_lo:
                code = adc_lo
                n_adc += 1
            ym = code * adc_step
        # 2. control, on the compensated reading
        yc = ym - dc * ua
        v = Dd * yc
        for q in range(nc):
            v += Cd[q] * x[q]
        v = sign * v
        diverged = not (abs(ytrue) <= bound and abs(v) <= bound)
        if k0 + j < k_on:
            v = 0.0
        clipped = False
        if v > saturation:
            v = saturation
            clipped = True
        elif v < -saturation:
            v = -saturation
            clipped = True
        if dac_scale > 0.0:
            code = np.floor(dac_scale * v + dac_offset + 0.5)
            if code > dac_max:
                code = dac_max
                clipped = True
            elif code < 0.0:
                code = 0.0
                clipped = True
            v = (code - dac_offset) / dac_scale
        if clipped:
            n_sat += 1
        y_out[j] = ym
        u_out[j + m1] = v
        sensor_out[j] = ytrue
        if diverged:
            counts[0] = k0 + j + 1
            counts[1] = n_sat
            counts[2] = n_adc
            return j
        # 3. controller state
        for q in range(nc):
            acc = Bd[q] * yc
            for r in range(nc):
                acc += Ad[q, r] * x[r]
            xn[q] = acc
        for q in range(nc):
            x[q] = xn[q]
        # 4. the held (and delayed) control into the plant over the step
        ub = u_out[j + 1]  # u[k - m]
        if has_a:
            for i in range(nm):
                a = zr[i]
                b = zi[i]
                zr[i] = phr[i] * a - phi_im[i] * b + gar[i] * ua + gbr[i] * ub
                zi[i] = phi_im[i] * a + phr[i] * b + gai[i] * ua + gbi[i] * ub
        else:
            for i in range(nm):
                a = zr[i]
                b = zi[i]
                zr[i] = phr[i] * a - phi_im[i] * b + gbr[i] * ub
                zi[i] = phi_im[i] * a + phr[i] * b + gbi[i] * ub
    counts[0] = k0 + yd.size
    counts[1] = n_sat
    counts[2] = n_adc
    return yd.size


def reference_loop(p: LoopInput) -> LoopOutput:
    """The loop's equations as a plain numpy per-step loop, on the kernel's argument.

    Per step ``k`` (PPF_T8.C's order: the ADC reads before the DAC writes)::

        y    = y_d[k] + Re sum_i s_i + Du u[k-m-1]      sensor, held input before the sample
        y    = ADC(y + noise[k])                        round to the code, clip to the range
                                                        (a step "ADC-clipped" when it was beyond)
        yc   = y - Dc u[k-m-1]                          feedthrough compensation
        u    = sign (Cd x + Dd yc);  0 when k < k_on;  clip to +-saturation;  DAC(u)
                                                        (a sample is "clipped" by either limit)
        x    = Ad x + Bd yc
        s    = phi s + gamma_a u[k-m-1] + gamma_b u[k-m]

    It takes the :class:`LoopInput` :func:`loop_kernel` takes and returns the
    :class:`LoopOutput` it returns, the same to rounding; ``y`` is the ADC reading ``y``, not
    ``yc``.
    """
    c = p.converters
    m_delay, yd, noise = p.delay_whole, p.disturbance_response, p.noise
    K = yd.size
    y_out, u_out, sensor_out = np.zeros(K), np.zeros(K), np.zeros(K)
    z = np.zeros(p.phi_re.size, dtype=complex)
    phi = p.phi_re + 1j * p.phi_im
    ga = p.gamma_a_re + 1j * p.gamma_a_im
    gb = p.gamma_b_re + 1j * p.gamma_b_im
    x = np.zeros(p.Bd.size)
    n_sat = n_adc = 0
    for k in range(K):
        ua = u_out[k - m_delay - 1] if k - m_delay - 1 >= 0 else 0.0
        ytrue = yd[k] + z.real.sum() + p.d_control * ua
        ym = ytrue + (noise[k] if noise.size else 0.0)
        if c.adc_step > 0:
            code = np.floor(ym / c.adc_step + 0.5)
            n_adc += not c.adc_lo <= code <= c.adc_hi
            ym = np.clip(code, c.adc_lo, c.adc_hi) * c.adc_step
        yc = ym - p.feedthrough_compensation * ua
        v = p.sign * (p.Cd @ x + p.Dd * yc)
        diverged = not (abs(ytrue) <= p.divergence_bound and abs(v) <= p.divergence_bound)
        if k < p.switch_on_step:
            v = 0.0
        clipped = abs(v) > c.saturation
        v = float(np.clip(v, -c.saturation, c.saturation))
        if c.dac_scale > 0:
            code = np.floor(c.dac_scale * v + c.dac_offset + 0.5)
            clipped = clipped or not 0.0 <= code <= c.dac_max
            v = (np.clip(code, 0.0, c.dac_max) - c.dac_offset) / c.dac_scale
        n_sat += bool(clipped)
        y_out[k], u_out[k], sensor_out[k] = ym, v, ytrue
        if diverged:
            n = k + 1
            return LoopOutput(y_out[:n], u_out[:n], sensor_out[:n], n, n_sat, True, n_adc)
        x = p.Ad @ x + p.Bd * yc
        ub = u_out[k - m_delay] if k - m_delay >= 0 else 0.0
        z = phi * z + ga * ua + gb * ub
    return LoopOutput(y_out, u_out, sensor_out, K, n_sat, False, n_adc)


def loop_spectral_radius(p: LoopInput) -> float:
    """Spectral radius of the loop the kernel runs, linearised (no clipping, ideal converters).

    State ``[Re s, Im s, x, u[k-1], ..., u[k-m-1]]`` over the modes the control reaches (the
    feedthrough compensation ``Dc`` enters as the controller input's ``-Dc u[k-m-1]``); the
    plant's other modes are open-loop poles the loop cannot move. Below 1: the linear loop is
    stable. A loop above 1 diverges unless clipping (saturation, converter ranges) bounds it in a
    limit cycle, which is why :func:`ppftool.run.simulate` reports it beside divergence.

    Parameters
    ----------
    p : LoopInput

    Returns
    -------
    float
    """
    nm, m, nc = p.phi_re.size, int(p.delay_whole), p.Bd.size
    ix, ip = 2 * nm, 2 * nm + nc  # offsets of x and of the past inputs p_j = u[k-j], j=1..m+1
    N = ip + m + 1
    # the controller's input y_k - Dc u[k-m-1] = Re sum s + (Du - Dc) u[k-m-1]
    y_row = np.zeros(N)
    y_row[:nm] = 1.0
    y_row[ip + m] += p.d_control - p.feedthrough_compensation
    u_row = p.sign * p.Dd * y_row  # u_k = sign (Cd x + Dd y_c)
    u_row[ix:ip] += p.sign * p.Cd
    ua = np.zeros(N)
    ua[ip + m] = 1.0
    ub = u_row if m == 0 else np.eye(N)[ip + m - 1]
    T = np.zeros((N, N))
    T[:nm, :nm] = np.diag(p.phi_re)
    T[:nm, nm:ix] = -np.diag(p.phi_im)
    T[nm:ix, :nm] = np.diag(p.phi_im)
    T[nm:ix, nm:ix] = np.diag(p.phi_re)
    T[:nm] += np.outer(p.gamma_a_re, ua) + np.outer(p.gamma_b_re, ub)
    T[nm:ix] += np.outer(p.gamma_a_im, ua) + np.outer(p.gamma_b_im, ub)
    T[ix:ip, ix:ip] = p.Ad
    T[ix:ip] += np.outer(p.Bd, y_row)
    T[ip] = u_row
    for j in range(1, m + 1):
        T[ip + j, ip + j - 1] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(T))))
