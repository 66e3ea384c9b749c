"""The ``run`` stage's disturbances: the ``--disturbance`` grammar and the signals it names.

A disturbance is a voltage on the beam's disturbance patch: a sine, band-limited Gaussian noise, a
linear chirp, or samples from a file (read by the caller: :meth:`FileSignal.with_samples`; this
module reads no file). :func:`parse_disturbance` reads one ``--disturbance`` value and
:func:`disturbance_signal` sums a list of them at the simulation's fine rate.
"""

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft
from scipy.signal import chirp

from ppftool.errors import DataError, ParameterError

DISTURBANCE_GRAMMAR = (
    "sine:FREQ_HZ:AMP_V | random:RMS_V[:FMAX_HZ] | chirp:F0_HZ:F1_HZ:AMP_V | file:PATH "
    "(one-column CSV or .npy at fs x oversample)"
)


@dataclass(frozen=True)
class Sine:
    """``amplitude sin(2 pi freq_hz t)``, V.

    Examples
    --------
    >>> Sine(33.0, 0.3).spec
    'sine:33:0.3'
    """

    freq_hz: float
    amplitude: float

    @property
    def spec(self) -> str:
        """The ``--disturbance`` value that names this signal."""
        return f"sine:{self.freq_hz:g}:{self.amplitude:g}"


@dataclass(frozen=True)
class RandomSignal:
    """Gaussian noise of ``rms`` volts, flat from 0 to ``fmax_hz`` (``None``: fs / 2).

    Examples
    --------
    >>> RandomSignal(0.3, 400.0).spec
    'random:0.3:400'
    """

    rms: float
    fmax_hz: float | None = None

    @property
    def spec(self) -> str:
        """The ``--disturbance`` value that names this signal."""
        tail = "" if self.fmax_hz is None else f":{self.fmax_hz:g}"
        return f"random:{self.rms:g}{tail}"


@dataclass(frozen=True)
class Chirp:
    """A linear sweep from ``f0_hz`` to ``f1_hz`` over the run, ``amplitude`` volts.

    Examples
    --------
    >>> Chirp(5.0, 300.0, 0.2).spec
    'chirp:5:300:0.2'
    """

    f0_hz: float
    f1_hz: float
    amplitude: float

    @property
    def spec(self) -> str:
        """The ``--disturbance`` value that names this signal."""
        return f"chirp:{self.f0_hz:g}:{self.f1_hz:g}:{self.amplitude:g}"


@dataclass(frozen=True, eq=False)
class FileSignal:
    """A signal read from ``path`` by the caller: volts at ``fs * oversample`` from t = 0.

    Shorter than the run: zero afterwards; longer: cut.

    Examples
    --------
    >>> FileSignal("d.npy").with_samples([0.0, 0.1, 0.2]).samples
    array([0. , 0.1, 0.2])
    """

    path: str
    samples: np.ndarray | None = None

    @property
    def spec(self) -> str:
        """The ``--disturbance`` value that names this signal."""
        return f"file:{self.path}"

    def with_samples(self, samples) -> "FileSignal":
        """The same spec with its samples (a 1-D array of finite volts).

        Raises
        ------
        DataError
            When ``samples`` is not one column of finite numbers.
        """
        a = np.asarray(samples, dtype=float)
        if a.ndim == 2 and 1 in a.shape:
            a = a.ravel()
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
            raise DataError(f"{self.spec}: expected one column of finite values, got {a.shape}")
        return replace(self, samples=a)


#: Any disturbance :func:`disturbance_signal` takes.
Disturbance = Sine | RandomSignal | Chirp | FileSignal


def _bad_spec(spec: str, why: str) -> ParameterError:
    return ParameterError("disturbance", f"{why} in {spec!r}; expected {DISTURBANCE_GRAMMAR}")


def _numbers(spec: str, fields: list[str], names: tuple[str, ...], required: int) -> list:
    if not required <= len(fields) <= len(names):
        raise _bad_spec(spec, f"{len(fields)} values where {'/'.join(names)} go")
    values = []
    for name, text in zip(names, fields):
        try:
            value = float(text)
        except ValueError:
            raise _bad_spec(spec, f"{name} {text!r} is not a number") from None
        if not math.isfinite(value):
            raise _bad_spec(spec, f"{name} must be finite")
        values.append(value)
    return values


def parse_disturbance(disturbance: str) -> Disturbance:
    """One ``--disturbance`` value as a disturbance.

    Parameters
    ----------
    disturbance : str
        ``sine:FREQ_HZ:AMP_V``, ``random:RMS_V[:FMAX_HZ]``, ``chirp:F0_HZ:F1_HZ:AMP_V`` or
        ``file:PATH``.

    Returns
    -------
    Sine, RandomSignal, Chirp or FileSignal
        A ``FileSignal`` without its samples (see :meth:`FileSignal.with_samples`).

    Raises
    ------
    ParameterError
        For ``disturbance``, showing the grammar.

    Examples
    --------
    >>> parse_disturbance("sine:33:0.3")
    Sine(freq_hz=33.0, amplitude=0.3)
    >>> parse_disturbance("random:0.1").spec
    'random:0.1'
    """
    spec = disturbance
    kind, _, rest = str(spec).strip().partition(":")
    kind = kind.lower()
    if kind == "file":
        if not rest:
            raise _bad_spec(spec, "no PATH")
        return FileSignal(rest)
    fields = rest.split(":") if rest else []
    if kind == "sine":
        freq, amp = _numbers(spec, fields, ("FREQ_HZ", "AMP_V"), 2)
        if not (freq > 0 and amp > 0):
            raise _bad_spec(spec, "FREQ_HZ and AMP_V must be positive")
        return Sine(freq, amp)
    if kind == "random":
        values = _numbers(spec, fields, ("RMS_V", "FMAX_HZ"), 1)
        if not all(v > 0 for v in values):
            raise _bad_spec(spec, "RMS_V and FMAX_HZ must be positive")
        return RandomSignal(values[0], values[1] if len(values) > 1 else None)
    if kind == "chirp":
        f0, f1, amp = _numbers(spec, fields, ("F0_HZ", "F1_HZ", "AMP_V"), 3)
        if not (f0 >= 0 and f1 >= 0 and amp > 0):
            raise _bad_spec(spec, "F0_HZ and F1_HZ must be >= 0 and AMP_V positive")
        return Chirp(f0, f1, amp)
    raise _bad_spec(spec, f"unknown disturbance kind {kind!r}")


def random_streams(seed: int, count: int) -> list[np.random.Generator]:
    """Independent generators: ``[0]`` for the sensor noise, ``[1 + i]`` for disturbance ``i``.

    Examples
    --------
    >>> a, b = random_streams(0, 1)
    >>> bool(a.standard_normal() != b.standard_normal())
    True
    """
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(count + 1)]


def _band_limited_noise(rng, n: int, fine_fs: float, fmax: float, rms: float) -> np.ndarray:
    # Synthesised in the frequency domain: independent Gaussian bins, flat up to fmax and zero
    # above (an exact band limit), on an FFT-friendly length, then cut and scaled to the RMS.
    length = scipy.fft.next_fast_len(n, real=True)
    kmax = int(np.floor(fmax * length / fine_fs))
    if kmax < 1:
        raise ParameterError("disturbances", f"FMAX_HZ {fmax:g} is below the run's resolution")
    spectrum = np.zeros(length // 2 + 1, dtype=complex)
    spectrum[1 : kmax + 1] = rng.standard_normal(kmax) + 1j * rng.standard_normal(kmax)
    x = scipy.fft.irfft(spectrum, n=length)[:n]
    return x * (rms / np.sqrt(np.mean(x**2)))


def _check_below_nyquist(spec: str, freq: float, fine_fs: float) -> None:
    if freq >= fine_fs / 2:
        raise ParameterError(
            "disturbances",
            f"{spec}: {freq:g} Hz is not below the fine rate's Nyquist frequency "
            f"{fine_fs / 2:g} Hz (raise the oversample setting)",
        )


def disturbance_signal(
    disturbances,
    *,
    fs: float,
    oversample: int,
    n_samples: int,
    seed: int = 0,
    include_sines: bool = True,
) -> np.ndarray:
    """The summed disturbance at ``fs * oversample``, ``n_samples * oversample + 1`` points.

    Parameters
    ----------
    disturbances : sequence of Disturbance
    fs : float
        Loop rate, Hz.
    oversample : int
        Fine points per loop step.
    n_samples : int
        Loop steps; the signal covers them and the end point of the last.
    seed : int
        Random disturbances draw from their own streams of ``SeedSequence(seed)``
        (:func:`random_streams`).
    include_sines : bool
        False: leave the :class:`Sine` items out (a run that starts them in steady state adds
        their response in closed form); the other items' signals are unchanged, random streams
        included.

    Returns
    -------
    ndarray
        Volts at ``t = j / (fs * oversample)``.

    Raises
    ------
    ParameterError
        For ``disturbances`` with a frequency at or above the fine rate's Nyquist frequency.

    Examples
    --------
    >>> w = disturbance_signal([Sine(1.0, 2.0)], fs=4.0, oversample=1, n_samples=4)
    >>> w.round(12)
    array([ 0.,  2.,  0., -2., -0.])
    """
    fine_fs = fs * oversample
    n = n_samples * oversample + 1
    w = np.zeros(n)
    rngs = random_streams(seed, len(disturbances))[1:]
    for item, rng in zip(disturbances, rngs):
        if isinstance(item, Sine):
            _check_below_nyquist(item.spec, item.freq_hz, fine_fs)
            if not include_sines:
                continue
            cycles = item.freq_hz / fine_fs
            _add_by_chunks(w, lambda j, c=cycles, a=item.amplitude: a * np.sin(2 * np.pi * c * j))
        elif isinstance(item, RandomSignal):
            fmax = fs / 2 if item.fmax_hz is None else item.fmax_hz
            _check_below_nyquist(item.spec, fmax, fine_fs)
            w += _band_limited_noise(rng, n, fine_fs, fmax, item.rms)
        elif isinstance(item, Chirp):
            _check_below_nyquist(item.spec, max(item.f0_hz, item.f1_hz), fine_fs)
            end = (n - 1) / fine_fs
            _add_by_chunks(
                w,
                lambda j, c=item, e=end: (
                    c.amplitude * chirp(j / fine_fs, c.f0_hz, e, c.f1_hz, method="linear", phi=-90)
                ),
            )
        elif isinstance(item, FileSignal):
            if item.samples is None:
                raise DataError(f"{item.spec}: the file's samples were not loaded")
            m = min(n, item.samples.size)
            w[:m] += item.samples[:m]
        else:
            raise ParameterError(
                "disturbances",
                f"expected Sine, RandomSignal, Chirp or FileSignal objects (got {item!r:.40}); "
                "parse_disturbance turns a spec such as 'sine:33:0.3' into one",
            )
    return w


def _add_by_chunks(w: np.ndarray, signal, chunk: int = 1 << 16) -> None:
    # a closed-form signal of the fine index, added a block at a time: full-length temporaries
    # cost more in fresh memory pages than in arithmetic
    for start in range(0, w.size, chunk):
        stop = min(w.size, start + chunk)
        w[start:stop] += signal(np.arange(start, stop, dtype=float))
