"""The ``run`` stage's settings: every option of a simulated run, validated (:class:`RunSettings`).

The loop's converters in the compiled kernel's terms (:meth:`RunSettings.converters`), which
samples the run keeps (:attr:`RunSettings.store_mode`), and the one :class:`ParameterError` per
bad value, naming its field. :mod:`ppftool.run` re-exports them.
"""

import math
from dataclasses import dataclass

import numpy as np

from ppftool.errors import Hint, ParameterError
from ppftool.limits import require_delay, require_seed, require_volts
from ppftool.numerics.converters import ADC_GAIN, DAC_RANGE_V, adc_step
from ppftool.numerics.simulation import Converters

#: The values of :attr:`RunSettings.sine_start`.
SINE_STARTS = ("steady", "rest")

#: The values of :attr:`RunSettings.store`: every sample of ``t, y, u, d``, every
#: ``decimate``-th, or none (the measures only).
STORE_MODES = ("full", "decimated", "none")


@dataclass(frozen=True)
class RunSettings:
    """Every option of the run, SI units; defaults are the thesis's experiment.

    Attributes
    ----------
    duration : float
        Simulated time, s.
    t_on : float or None
        Controller switch-on time, s (PPF_T8.C: 5000 loops at 2500 Hz); ``None`` or ``inf``:
        never. Must lie below ``duration``.
    saturation : float or None
        ``|u|`` limit, V; ``None`` or ``inf``: none.
    adc_bits, dac_bits : int
        Converter resolution; 0 = ideal. ADC: ``2 * 10 V / 2**bits / adc_gain`` sensor volts per
        code, clipped to its range; DAC: ``code = round((2**bits - 2) / 20 * u + 2**(bits-1) -
        1)`` clipped to ``0 .. 2**bits - 1`` (204.7 u + 2047 at 12 bits).
    adc_gain : float
        The A/D board's gain in front of the converter (the model's ``adc_gain``; the thesis:
        3.005, a step of 1.625 mV at 12 bits).
    noise : float
        Sensor noise added before the ADC, V RMS (Gaussian, white at the loop rate).
    delay : float
        Computational delay between the ADC read and the DAC write, in samples (whole samples
        and/or a fraction).
    oversample : int
        Fine points of the disturbance per loop step (linear between them).
    seed : int
        Seeds every random signal (``numpy.random.default_rng``), 0 to 2**64 - 1
        (:data:`ppftool.limits.MAX_SEED`).
    store_fine : bool
        Also return the response at the fine rate.
    decimate : int
        Keep every ``decimate``-th sample of ``t, y, u, d`` (metrics use every sample); with
        ``store="decimated"`` only.
    store : str or None
        Which samples of ``t, y, u, d`` the run keeps (:data:`STORE_MODES`): ``full`` (every
        one), ``decimated`` (every ``decimate``-th) or ``none`` (the measures alone); ``None``:
        ``decimated`` when ``decimate`` is above 1, else ``full``.
    nperseg : int or None
        Welch segment length of the random-run FRFs; ``None``: a power of two giving about
        four averages.
    divergence_bound : float
        The run stops, unstable, when the sensor or the unclipped controller output exceeds it, V.
    pad : bool
        A ``file:`` disturbance shorter than the run is zero-padded (true, the default from
        Python) or refused (false: the command line's default, ``--pad`` sets it).
    sine_start : str
        ``steady``: each sine disturbance has run since long before t = 0 (the lab's shaker runs
        before the controller is switched on), so the sensor's response to it is its exact
        steady state from the first sample and the amplitude before switch-on is the open-loop
        steady state; ``rest``: the sine starts at t = 0 on the plant at rest and a lightly
        damped mode is still building up when the controller comes on. Other disturbances
        always start from rest.

    Examples
    --------
    >>> s = RunSettings(duration=3.0, t_on=1.0, saturation=None)
    >>> s.adc_bits, s.oversample, s.t_on
    (12, 8, 1.0)
    """

    duration: float = 8.0
    t_on: float | None = 2.0
    saturation: float | None = 1.2
    adc_bits: int = 12
    dac_bits: int = 12
    adc_gain: float = ADC_GAIN
    noise: float = 0.0
    delay: float = 0.0
    oversample: int = 8
    seed: int = 0
    store_fine: bool = False
    decimate: int = 1
    nperseg: int | None = None
    divergence_bound: float = 1e6
    sine_start: str = "steady"
    store: str | None = None
    pad: bool = True

    @property
    def store_mode(self) -> str:
        """``store``, its default resolved: ``decimated`` when ``decimate`` > 1, else ``full``.

        Examples
        --------
        >>> RunSettings().store_mode, RunSettings(decimate=10).store_mode
        ('full', 'decimated')
        """
        if self.store is not None:
            return self.store
        return "decimated" if self.decimate > 1 else "full"

    @property
    def kept_every(self) -> int:
        """Every how many samples of ``t, y, u, d`` are kept (0: none)."""
        return {"full": 1, "decimated": self.decimate, "none": 0}[self.store_mode]

    @property
    def switch_on(self) -> float | None:
        """``t_on`` with "never" as ``None``."""
        return None if self.t_on is None or math.isinf(self.t_on) else float(self.t_on)

    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the field of the first bad value.

        Examples
        --------
        >>> try:
        ...     RunSettings(duration=1.0, t_on=2.0).validate()
        ... except ParameterError as err:
        ...     print(err.parameter, "-", err.message[:38])
        t_on - 2.0 s is not before the end of the run
        """
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ParameterError("duration", f"must be a positive time in s (got {self.duration})")
        t_on = self.switch_on
        if t_on is not None:
            if not t_on >= 0:
                raise ParameterError("t_on", f"must be a time >= 0 s or never (got {t_on})")
            if t_on >= self.duration:
                raise ParameterError(
                    "t_on",
                    f"{t_on} s is not before the end of the run (duration {self.duration} s); "
                    "give {never} to run with the controller off",
                    never=Hint("t_on", "None", "never"),
                )
        sat = self.saturation
        if sat is not None and not sat > 0:
            raise ParameterError("saturation", f"must be a positive voltage or none (got {sat})")
        for name, bits in (("adc_bits", self.adc_bits), ("dac_bits", self.dac_bits)):
            if not (isinstance(bits, int | np.integer) and (bits == 0 or 2 <= bits <= 24)):
                raise ParameterError(name, f"must be 0 (ideal) or 2..24 bits (got {bits!r})")
        if not (math.isfinite(self.adc_gain) and self.adc_gain > 0):
            raise ParameterError("adc_gain", f"must be a positive gain (got {self.adc_gain})")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ParameterError("noise", f"must be an RMS voltage >= 0 (got {self.noise})")
        require_volts("noise", self.noise)
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ParameterError("delay", f"must be >= 0 samples (got {self.delay})")
        require_delay(self.delay)
        for name, value in (("oversample", self.oversample), ("decimate", self.decimate)):
            if not (isinstance(value, int | np.integer) and value >= 1):
                raise ParameterError(name, f"must be a whole number >= 1 (got {value!r})")
        if self.nperseg is not None and not (
            isinstance(self.nperseg, int | np.integer) and self.nperseg >= 16
        ):
            raise ParameterError("nperseg", f"must be a whole number >= 16 (got {self.nperseg!r})")
        require_seed(self.seed)
        if not self.divergence_bound > 0:
            raise ParameterError(
                "divergence_bound", f"must be positive (got {self.divergence_bound})"
            )
        if self.sine_start not in SINE_STARTS:
            raise ParameterError("sine_start", f"must be steady or rest (got {self.sine_start!r})")
        self._validate_store()

    def _validate_store(self) -> None:
        if self.store is not None and self.store not in STORE_MODES:
            raise ParameterError("store", f"must be full, decimated or none (got {self.store!r})")
        mode = self.store_mode
        decimated = Hint("store", "'decimated'", "decimated")
        if mode == "decimated" and self.decimate < 2:
            raise ParameterError(
                "decimate",
                f"{{decimated}} keeps every n-th sample: give n >= 2 (got {self.decimate})",
                decimated=decimated,
            )
        if mode != "decimated" and self.decimate != 1:
            kept = "every sample" if mode == "full" else "no sample"
            raise ParameterError(
                "decimate",
                f"applies to {{decimated}} only; {{mode}} keeps {kept}",
                decimated=decimated,
                mode=Hint("store", repr(mode), mode),
            )
        if mode == "none" and self.store_fine:
            raise ParameterError(
                "store_fine",
                "stores the fine-rate response beside the records, which {none} leaves out",
                none=Hint("store", "'none'", "none"),
            )

    def converters(self) -> Converters:
        """The converters and the saturation in the loop kernel's terms.

        Examples
        --------
        >>> c = RunSettings().converters()
        >>> round(c.adc_step * 1e3, 3), c.adc_hi, round(c.dac_scale, 2), c.saturation
        (1.625, 2047, 204.7, 1.2)
        """
        c = {}
        if self.adc_bits:
            half = 2 ** (self.adc_bits - 1)
            c.update(
                adc_step=adc_step(self.adc_bits, gain=self.adc_gain),
                adc_lo=-half,
                adc_hi=half - 1,
            )
        if self.dac_bits:
            codes = 2**self.dac_bits
            c.update(
                dac_scale=(codes - 2) / (2 * DAC_RANGE_V),
                dac_offset=codes / 2 - 1,
                dac_max=codes - 1,
            )
        if self.saturation is not None:
            c["saturation"] = float(self.saturation)
        return Converters(**c)
