"""The ``run`` stage's disturbances: the ``--disturbance`` grammar and the signals it names.

A disturbance is a voltage on the beam's disturbance patch: a sine, band-limited Gaussian noise, a
linear chirp, or samples from a file (read by the caller: :meth:`FileSignal.with_samples`; this
module reads no file). :func:`parse_disturbance` reads one ``--disturbance`` value and
:func:`disturbance_signal` sums a list of them at the simulation's fine rate.
"""

import math
from dataclasses import dataclass, replace

import numpy as np

from ppftool.errors import DataError, Hint, ParameterError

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

        Longer than the run: cut; shorter: zero afterwards when the run pads
    (:attr:`ppftool.run.RunSettings.pad`), refused otherwise.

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
            When ``samples`` is not one column of finite real numbers, saying what it holds.
        """
        expected = f"{self.spec}: expected one column of finite values"
        raw = np.asarray(samples)
        if raw.dtype.kind not in "biuf":  # text, complex, objects: no float cast to warn
            raise DataError(f"{expected}, got {raw.dtype.name} values")
        a = raw.astype(float)
        if a.ndim == 2 and 1 in a.shape:
            a = a.ravel()
        if a.ndim != 1:
            raise DataError(f"{expected}, got shape {a.shape}")
        if a.size == 0:
            raise DataError(f"{expected}, got none")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(
                f"{expected}, got {a[bad[0]]} at sample {bad[0] + 1} ({bad.size} not finite)"
            )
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


#: Fine points of random noise synthesised in one FFT: a longer random disturbance is made of
#: such blocks, each drawn in turn from the disturbance's stream, cross-faded over
#: :data:`RANDOM_FADE` points (so that a long run never holds its whole fine-rate disturbance).
RANDOM_BLOCK = 1 << 20
#: Points over which consecutive random blocks cross-fade (power-complementary cos / sin ramps:
#: two independent blocks of one RMS keep it through the fade).
RANDOM_FADE = RANDOM_BLOCK // 16


def _band_limited_noise(rng, n: int, fine_fs: float, fmax: float, rms: float) -> np.ndarray:
    # Synthesised in the frequency domain: independent Gaussian bins, flat up to fmax and zero
    # above (an exact band limit), on an FFT-friendly length, then cut and scaled to the RMS.
    import scipy.fft

    length = scipy.fft.next_fast_len(n, real=True)
    kmax = int(np.floor(fmax * length / fine_fs))
    if kmax < 1:
        raise ParameterError("disturbances", f"FMAX_HZ {fmax:g} is below the run's resolution")
    spectrum = np.zeros(length // 2 + 1, dtype=complex)
    spectrum[1 : kmax + 1] = rng.standard_normal(kmax) + 1j * rng.standard_normal(kmax)
    x = scipy.fft.irfft(spectrum, n=length)[:n]
    del spectrum
    x *= rms / np.sqrt(np.mean(x**2))
    return x


class _RandomNoise:
    """One random disturbance's fine samples, handed out by :meth:`fine` in increasing order.

    Up to :data:`RANDOM_BLOCK` points: one block, the whole signal. Longer: block ``j`` covers
    fine points ``j H .. j H + B`` (``H = B - F``), each scaled to the RMS over its own points,
    and the ``F`` points two blocks share are ``cos(pi tau / 2) a + sin(pi tau / 2) b``.
    """

    def __init__(self, rng, n: int, fine_fs: float, fmax: float, rms: float):
        self._draw = lambda size: _band_limited_noise(rng, size, fine_fs, fmax, rms)
        self._single = n <= RANDOM_BLOCK
        self._blocks: dict[int, np.ndarray] = {}
        self._drawn = 0  # blocks drawn so far (in order: they share the stream)
        if self._single:
            self._blocks[0] = self._draw(n)
        else:
            hop = RANDOM_BLOCK - RANDOM_FADE
            self._last = max(1, -(-(n - RANDOM_FADE) // hop)) - 1

    def _block(self, j: int) -> np.ndarray:
        """Block ``j``, its first ``RANDOM_BLOCK - len`` points dropped once passed."""
        while self._drawn <= j:
            for i, block in self._blocks.items():  # passed but for the fade into the next
                self._blocks[i] = block[-RANDOM_FADE:].copy()
            self._blocks[self._drawn] = self._draw(RANDOM_BLOCK)
            self._drawn += 1
        return self._blocks[j]

    def add_to(self, out: np.ndarray, start: int) -> None:
        """Add points ``start .. start + out.size`` to ``out`` (asked in order: each stretch
        starts at or after the previous one's last point)."""
        stop = start + out.size
        if self._single:
            out += self._blocks[0][start:stop]
            return
        B, F = RANDOM_BLOCK, RANDOM_FADE
        H = B - F
        first = max(0, (start - F) // H)
        for j in [j for j in self._blocks if j < first]:
            del self._blocks[j]  # passed: no later request reaches it
        for j in range(first, min(self._last, (stop - 1) // H) + 1):
            lo, hi = max(start, j * H), min(stop, j * H + B)
            if lo >= hi:
                continue
            i = np.arange(lo, hi)
            block = self._block(j)
            offset = j * H + B - block.size  # the fine index of the block's first point kept
            part = block[lo - offset : hi - offset].copy()
            if j > 0:  # fading in over its first F points
                head = i < j * H + F
                part[head] *= np.sin(0.5 * np.pi * (i[head] - j * H + 0.5) / F)
            if j < self._last:  # fading out over its last F points
                tail = i >= (j + 1) * H
                part[tail] *= np.cos(0.5 * np.pi * (i[tail] - (j + 1) * H + 0.5) / F)
            out[lo - start : hi - start] += part


def _check_below_nyquist(
    spec: str, freq: float, fs: float, fine_fs: float, band_edge: bool = False
) -> None:
    # At or above the loop's Nyquist frequency the ADC reads a sine aliased, and the run's
    # lock-in and spectra, at the loop rate, would measure the alias: refused rather than
    # misreported. A random disturbance's band may end at it (its default). At or above the fine
    # rate's (one fine point per step), the disturbance itself is not represented.
    if freq > fs / 2 if band_edge else freq >= fs / 2:
        folded = (
            "folds the band above it back"
            if band_edge
            else f"reads it aliased at {abs(freq - fs * round(freq / fs)):.4g} Hz"
        )
        raise ParameterError(
            "disturbances",
            f"{spec}: {freq:g} Hz is {'above' if band_edge else 'not below'} the loop's Nyquist "
            f"frequency fs/2 = {fs / 2:g} Hz "
            f"(the ADC at {fs:g} Hz {folded})",
        )
    if freq >= fine_fs / 2:
        raise ParameterError(
            "disturbances",
            f"{spec}: {freq:g} Hz is not below the fine rate's Nyquist frequency "
            f"{fine_fs / 2:g} Hz (raise the oversample setting)",
        )


def _file_points(item: "FileSignal", n: int, pad: bool, fs: float, oversample: int):
    """A file's samples for ``n`` fine points; refused when shorter than the run's fine points
    unless ``pad`` (the end point of the last step, one more, is never required)."""
    if item.samples is None:
        raise DataError(f"{item.spec}: the file's samples were not loaded")
    needed = n - 1
    if item.samples.size < needed and not pad:
        raise ParameterError(
            "disturbances",
            f"{item.spec} holds {item.samples.size} samples; the run needs {needed} (duration x "
            f"fs x oversample = {needed // oversample} steps at {fs:g} Hz x {oversample}): give "
            "a longer file, or {pad} to zero-pad it",
            pad=Hint("pad", "True"),
        )
    return item.samples[:n]


class DisturbanceStream:
    """The summed disturbance at ``fs * oversample``, handed out a stretch at a time.

    The signal of :func:`disturbance_signal` (whose parameters it takes), point for point,
    without holding it whole: a sine or chirp is computed where asked, a file's samples sliced
    and a random disturbance drawn block by block (:data:`RANDOM_BLOCK`). Stretches are asked in
    order: each starts at or after the previous one's last point.

    Attributes
    ----------
    size : int
        ``n_samples * oversample + 1``, the points it covers.
    silent : bool
        No item contributes (every one a sine left out): every point is zero.

    Raises
    ------
    ParameterError
        For ``disturbances`` with a frequency above the loop's Nyquist frequency ``fs / 2`` (or
        at or above the fine rate's), a file shorter than the run's ``n_samples * oversample``
        points without ``pad``, or items that are no disturbance.
    DataError
        For a :class:`FileSignal` without its samples.

    Examples
    --------
    >>> stream = DisturbanceStream([Sine(1.0, 2.0)], fs=4.0, oversample=1, n_samples=4)
    >>> stream.fine(0, 3).round(12), stream.fine(2, 5).round(12)
    (array([0., 2., 0.]), array([ 0., -2., -0.]))
    """

    def __init__(
        self,
        disturbances,
        *,
        fs: float,
        oversample: int,
        n_samples: int,
        seed: int = 0,
        include_sines: bool = True,
        pad: bool = True,
    ):
        fine_fs = fs * oversample
        n = self.size = n_samples * oversample + 1
        self._parts = []  # functions adding points start .. start + out.size to out
        rngs = random_streams(seed, len(disturbances))[1:]
        for item, rng in zip(disturbances, rngs):
            if isinstance(item, Sine):
                _check_below_nyquist(item.spec, item.freq_hz, fs, fine_fs)
                if include_sines:
                    cycles = item.freq_hz / fine_fs
                    self._parts.append(
                        _closed_form(
                            lambda j, c=cycles, a=item.amplitude: a * np.sin(2 * np.pi * c * j)
                        )
                    )
            elif isinstance(item, RandomSignal):
                fmax = fs / 2 if item.fmax_hz is None else item.fmax_hz
                _check_below_nyquist(item.spec, fmax, fs, fine_fs, band_edge=True)
                self._parts.append(_RandomNoise(rng, n, fine_fs, fmax, item.rms).add_to)
            elif isinstance(item, Chirp):
                _check_below_nyquist(item.spec, max(item.f0_hz, item.f1_hz), fs, fine_fs)
                self._parts.append(_closed_form(_chirp(item, fine_fs, (n - 1) / fine_fs)))
            elif isinstance(item, FileSignal):
                self._parts.append(_file_part(_file_points(item, n, pad, fs, oversample)))
            else:
                raise ParameterError(
                    "disturbances",
                    f"expected Sine, RandomSignal, Chirp or FileSignal objects (got "
                    f"{item!r:.40}); parse_disturbance turns a spec such as 'sine:33:0.3' "
                    "into one",
                )

    @property
    def silent(self) -> bool:
        """Every point is zero (no item contributes)."""
        return not self._parts

    def fine(self, start: int, stop: int) -> np.ndarray:
        """The points ``start .. stop - 1`` (volts at ``t = j / (fs * oversample)``)."""
        stop = min(stop, self.size)
        out = np.zeros(max(0, stop - start))
        for add in self._parts:
            add(out, start)
        return out


def _closed_form(signal):
    """A part adding ``signal(j)`` (a function of the fine index as float) a block at a time:
    full-length temporaries cost more in fresh memory pages than in arithmetic."""

    def add(out, start, chunk=1 << 16):
        for lo in range(0, out.size, chunk):
            hi = min(out.size, lo + chunk)
            out[lo:hi] += signal(np.arange(start + lo, start + hi, dtype=float))

    return add


def _chirp(item: Chirp, fine_fs: float, end: float):
    from scipy.signal import chirp  # scipy.signal only for a chirp

    def signal(j):
        return item.amplitude * chirp(
            j / fine_fs, item.f0_hz, end, item.f1_hz, method="linear", phi=-90
        )

    return signal


def _file_part(samples: np.ndarray):
    def add(out, start):
        part = samples[start : start + out.size]
        out[: part.size] += part

    return add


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
        Volts at ``t = j / (fs * oversample)``; :class:`DisturbanceStream` hands out the same
        points a stretch at a time.

    Raises
    ------
    ParameterError
        As :class:`DisturbanceStream`.

    Examples
    --------
    >>> w = disturbance_signal([Sine(1.0, 2.0)], fs=4.0, oversample=1, n_samples=4)
    >>> w.round(12)
    array([ 0.,  2.,  0., -2., -0.])
    """
    stream = DisturbanceStream(
        disturbances,
        fs=fs,
        oversample=oversample,
        n_samples=n_samples,
        seed=seed,
        include_sines=include_sines,
    )
    return stream.fine(0, stream.size)
