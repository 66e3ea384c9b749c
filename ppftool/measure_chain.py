"""The FRF test's analyzer chain, simulated exactly: the records an analyzer would capture.

The chain staircase -> [band limit] -> anti-alias -> plant is a product of SISO rational factors
with simple poles, so each channel (the excitation voltage x and the sensor voltage y, both
through the same anti-aliasing filter) is a sum of first-order modal terms ``r / (s - p)``: the
poles of every factor, each with the residue of the product (its own residue times the other
factors at that pole; no high-order polynomial, no eigenvectors of the cascade)
(:func:`analyzer_chain`). A held input integrates exactly through each term,
``z <- e^{pT} z + (e^{pT} - 1)/p u`` (zero-order-hold exact); one compiled kernel steps all terms
at ``fs`` with the ``oversample`` held values of each interval folded in (polyphase), reading the
outputs at the sampling instants (:meth:`AnalyzerChain.run`). Work and memory are linear in the
record; no N x N matrix per sample.

Random records start in the stationary state, drawn from the exact state covariance
(:func:`stationary_covariance`); periodic ones start in the periodic steady state. No transient
needs discarding (:func:`analyzer_records`). :mod:`ppftool.measure` owns the settings, the ADC
and the Welch estimates.
"""

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ppftool.numerics.jit import lazy_njit
from ppftool.numerics.modal import ModalFractions, zpk_fractions

#: The anti-aliasing filter: elliptic, passband edge 0.4 fs, at least 100 dB down from 0.6 fs.
ANTI_ALIAS_ORDER = 9
ANTI_ALIAS_PASSBAND = 0.4  # x fs
ANTI_ALIAS_RIPPLE_DB = 0.1
ANTI_ALIAS_STOP_DB = 100.0
#: The random excitation's band limit: Butterworth low-pass at fmax.
BAND_LIMIT_ORDER = 8
#: The excitations the chain can generate.
EXCITATIONS = ("random", "multisine", "chirp")
# fs samples simulated per kernel call (bounds the excitation buffer; drives the progress bar)
_CHUNK = 1 << 16


@dataclass(frozen=True)
class AnalyzerChain:
    """The modal terms of both analyzer channels, on one set of poles.

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        One member of each conjugate pair (``Im > 0``) and the real poles of every factor.
    outputs : ndarray of complex, shape (channels, n)
        ``outputs[k, m]`` is channel k's residue at pole m, doubled for a conjugate pair, so that
        the channel is ``sum_m Re(outputs[k, m] z_m)``; channel 0 is x, 1 is y.
    voltage : ndarray of complex or None
        The same for the band-limited voltage at the input (random excitation only; it sets the
        scale).
    fs : float
        Sampling rate of the channels, Hz.
    oversample : int
        Held values of the excitation per sample.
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
        """Channels at the fs instants for the held values ``u``; advances ``state`` in place.

        Parameters
        ----------
        u : ndarray
            Held values, a whole number of fs intervals (``oversample`` each).
        state : ndarray of complex, shape (n,)
            The modal states at the first instant; left at the instant after the last.

        Returns
        -------
        ndarray, shape (channels, u.size // oversample)
        """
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


@lazy_njit(nogil=True)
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


def _product(factors: list[ModalFractions]) -> tuple[np.ndarray, np.ndarray]:
    """Poles and residues of a strictly proper product of SISO factors with distinct poles.

    The residue at a pole of one factor is that factor's residue times the others there. (A plant
    pole on top of a filter pole would make the product's pole double; a beam's light damping
    keeps its poles far from the filters' well-damped ones.)
    """
    poles, residues = [], []
    for i, factor in enumerate(factors):
        rest = np.ones(factor.poles.size, dtype=complex)
        for j, other in enumerate(factors):
            if j != i:
                rest *= other.evaluate(factor.poles)[:, 0, 0]
        poles.append(factor.poles)
        residues.append(factor.residues[:, 0, 0] * rest)
    return np.concatenate(poles), np.concatenate(residues)


def analyzer_chain(
    plant: ModalFractions, fs: float, oversample: int, band_limit_hz: float | None
) -> AnalyzerChain:
    """Excitation staircase -> [band limit] -> anti-alias -> plant, as modal terms of x and y.

    Parameters
    ----------
    plant : ModalFractions
        The plant's SISO fractions, excitation input to sensor output.
    fs : float
        The analyzer's sampling rate, Hz (the anti-aliasing filter's passband ends at 0.4 fs).
    oversample : int
        Held values of the excitation per sample.
    band_limit_hz : float or None
        The random excitation's Butterworth band limit; ``None`` for periodic excitations.

    Returns
    -------
    AnalyzerChain
    """
    import scipy.signal  # here, not at the top: the stages' start-up does not pay for it

    wp = 2 * np.pi * ANTI_ALIAS_PASSBAND * fs
    anti_alias = zpk_fractions(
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
    if band_limit_hz is not None:
        band_limit = scipy.signal.butter(
            BAND_LIMIT_ORDER, 2 * np.pi * band_limit_hz, analog=True, output="zpk"
        )
        filters.append(zpk_fractions(*band_limit))
    poles, y = _product([*filters, plant])
    _, x = _product(filters)
    weight = np.where(poles.imag > 0, 2.0, 1.0)
    x = np.concatenate([x, np.zeros(plant.poles.size)])
    voltage = None
    if band_limit_hz is not None:
        before, after = anti_alias.poles.size, plant.poles.size
        band = filters[1].residues[:, 0, 0]
        voltage = np.concatenate([np.zeros(before), band, np.zeros(after)]) * weight
    return AnalyzerChain(poles, np.array([x, y]) * weight, voltage, float(fs), int(oversample))


def stationary_covariance(chain: AnalyzerChain) -> np.ndarray:
    """Covariance of ``[Re z, Im z]`` for unit-variance white held values, in the steady state.

    From ``z <- a z + b u``: ``E[z_i conj z_j] = b_i conj(b_j) / (1 - a_i conj a_j)`` and
    ``E[z_i z_j] = b_i b_j / (1 - a_i a_j)`` summed over the held steps.

    Returns
    -------
    ndarray, shape (2n, 2n)
    """
    ti, p, b = chain.held_step, chain.poles, chain.hold
    herm = np.outer(b, np.conj(b)) / -np.expm1(ti * (p[:, None] + np.conj(p)[None, :]))
    pseudo = np.outer(b, b) / -np.expm1(ti * (p[:, None] + p[None, :]))
    re_re = (herm.real + pseudo.real) / 2
    im_im = (herm.real - pseudo.real) / 2
    re_im = (pseudo.imag - herm.imag) / 2
    return np.block([[re_re, re_im], [re_im.T, im_im]])


def analyzer_records(
    chain: AnalyzerChain,
    *,
    excitation: str,
    rms: float,
    n_samples: int,
    period: int,
    n_lines: int,
    noise: float,
    rng: np.random.Generator,
    progress: Callable[[float], None],
) -> tuple[np.ndarray, np.ndarray]:
    """The two sampled records of one test: the excitation x and the response y (with noise).

    Parameters
    ----------
    chain : AnalyzerChain
        From :func:`analyzer_chain` (with a band limit for ``random``).
    excitation : {'random', 'multisine', 'chirp'}
        Stationary Gaussian random; or periodic: a fresh random-phase multisine every period,
        flat on the lines 1..n_lines, or a linear sweep from 0 over each period.
    rms : float
        RMS of the excitation voltage at the input, V.
    n_samples : int
        Record length at fs (a whole number of periods for periodic excitations).
    period : int
        Samples per period of a periodic excitation.
    n_lines : int
        Lines excited by a periodic excitation (of spacing fs / period).
    noise : float
        White sensor noise on y, V RMS (drawn after the excitation).
    rng : numpy.random.Generator
    progress : callable
        Called with the fraction done (up to 0.9) as the random simulation proceeds.

    Returns
    -------
    x, y : ndarray, shape (n_samples,)
    """
    if excitation == "random":
        return _random_record(chain, rms, n_samples, noise, rng, progress)
    return _periodic_record(chain, excitation, rms, n_samples, period, n_lines, noise, rng)


def _random_record(chain, rms, total, noise, rng, report) -> tuple[np.ndarray, np.ndarray]:
    """x and y (with sensor noise) of a stationary random test."""
    cov = stationary_covariance(chain)
    n = chain.poles.size
    # the band-limited voltage v = g . [Re z, Im z] fixes the scale of the held white values
    g = np.concatenate([chain.voltage.real, -chain.voltage.imag])
    scale = rms / math.sqrt(g @ cov @ g)
    # the start is drawn through the covariance's unique symmetric square root: eigh's
    # eigenvectors are fixed only up to sign, which LAPACK's kernels choose differently on
    # different CPUs (AVX-512 against AVX2), and the seed must give the same record on both
    import scipy.linalg  # here: `import frf` reads this module's names and starts without it

    eigval, eigvec = scipy.linalg.eigh(cov)
    root = (eigvec * np.sqrt(np.clip(eigval, 0.0, None))) @ eigvec.T
    start = root @ rng.standard_normal(2 * n)
    state = scale * (start[:n] + 1j * start[n:])
    out = np.empty((2, total))
    bounds = [(b, min(b + _CHUNK, total)) for b in range(0, total, _CHUNK)]

    def held_values(begin, stop):
        return scale * rng.standard_normal((stop - begin) * chain.oversample)

    # the next chunk's excitation (after the last, the sensor noise) is drawn on the second core
    # while the kernel runs this chunk; the draws stay in order, so timing cannot change them
    with ThreadPoolExecutor(1) as pool:
        pending = pool.submit(held_values, *bounds[0])
        for i, (begin, stop) in enumerate(bounds):
            u = pending.result()
            if i + 1 < len(bounds):
                pending = pool.submit(held_values, *bounds[i + 1])
            else:
                pending = pool.submit(_sensor_noise, noise, rng, total)
            out[:, begin:stop] = chain.run(u, state)
            report(0.9 * stop / total)
        return out[0], out[1] + pending.result()


def _sensor_noise(noise: float, rng, n: int):
    """White sensor noise on the response channel (drawn after the excitation)."""
    return noise * rng.standard_normal(n) if noise > 0 else 0.0


def _periodic_excitation(chain, excitation, rms, period, n_lines, rng) -> np.ndarray:
    """One period of held values at the internal rate, RMS ``rms``."""
    import scipy.signal

    held = period * chain.oversample
    if excitation == "multisine":
        spectrum = np.zeros(held // 2 + 1, dtype=complex)
        spectrum[1 : n_lines + 1] = np.exp(2j * np.pi * rng.random(n_lines))
        u = np.fft.irfft(spectrum, n=held)
    else:
        # a linear sweep 0 -> f1 over the period, f1 T even so that the period closes smoothly
        t_period = period / chain.fs
        f1 = 2 * max(n_lines // 2, 1) / t_period
        t = np.arange(held) / (chain.fs * chain.oversample)
        u = scipy.signal.chirp(t, f0=0.0, t1=t_period, f1=f1, method="linear")
    return u * (rms / np.sqrt(np.mean(u**2)))


def _periodic_steady_state(chain: AnalyzerChain, u: np.ndarray) -> np.ndarray:
    """Both channels over one period of the periodic input ``u``, in the steady state."""
    state = np.zeros(chain.poles.size, dtype=complex)
    chain.run(u, state)  # one period from rest: the steady state is z = z(T) / (1 - e^{pT})
    periods = u.size / chain.oversample / chain.fs
    state /= -np.expm1(chain.poles * periods)
    return chain.run(u, state)


def _periodic_record(chain, excitation, rms, n_samples, period, n_lines, noise, rng):
    n_periods = n_samples // period

    def one_period():
        u = _periodic_excitation(chain, excitation, rms, period, n_lines, rng)
        return _periodic_steady_state(chain, u)

    if excitation == "chirp":
        one = one_period()
        x, y = np.tile(one[0], n_periods), np.tile(one[1], n_periods)
    else:  # periodic random: a fresh multisine for every average, each in its own steady state
        blocks = [one_period() for _ in range(n_periods)]
        x, y = np.concatenate([b[0] for b in blocks]), np.concatenate([b[1] for b in blocks])
    return x, y + _sensor_noise(noise, rng, y.size)
