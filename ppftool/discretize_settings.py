"""The ``discretize`` stage's options, checked once: loop rate, filter mapping, computational delay.

:class:`DiscretizeSettings` is what every part of the stage reads (the z-plane filters, the
sampled-loop prediction of :mod:`ppftool.discretize_prediction`, the sampling-rate study of
:mod:`ppftool.discretize_sweep`); a bad value is a :class:`~ppftool.errors.ParameterError` naming
the field.
"""

from dataclasses import dataclass

from ppftool.design_checks import amplification_limit
from ppftool.design_targets import check_rate_ceiling
from ppftool.errors import ParameterError
from ppftool.limits import require_delay
from ppftool.numerics.sampling import FILTER_METHODS
from ppftool.units import parse_number

METHODS = FILTER_METHODS
DEFAULT_FS = 2500.0


@dataclass(frozen=True)
class DiscretizeSettings:
    """Every option of the stage.

    Attributes
    ----------
    fs : float
        Loop rate, Hz (``--fs``); must be above twice the highest filter frequency.
    method : {"tustin", "zoh", "matched"}
        How each filter is mapped to the z-plane (``--method``).
    prewarp : bool
        Tustin only: prewarp each filter at its own frequency (``--prewarp``).
    delay : float
        Computational delay between the ADC read and the DAC write, samples (``--delay``;
        whole samples and/or a fraction, >= 0).
    allow_unstable : bool
        Return an unstable or harmful sampled loop instead of raising
        :class:`~ppftool.errors.UnstableError` or :class:`~ppftool.errors.HarmfulDesignError`.
    max_amplification_db : float, optional
        Refuse a sampled loop whose sensitivity exceeds this anywhere in
        ``0 .. min(fs/2, 1.2 x highest mode)`` (``--max-amplification-db``).

    Examples
    --------
    >>> s = DiscretizeSettings(fs="2000", prewarp=True)
    >>> s.fs, s.ts, s.method
    (2000.0, 0.0005, 'tustin')
    """

    fs: float = DEFAULT_FS
    method: str = "tustin"
    prewarp: bool = False
    delay: float = 0.0
    allow_unstable: bool = False
    max_amplification_db: float | None = None

    def __post_init__(self):
        fs = parse_number(self.fs, "fs")
        if fs <= 0:
            raise ParameterError("fs", f"must be a positive sampling rate in Hz (got {fs:g})")
        if self.method not in METHODS:
            raise ParameterError(
                "method", f"must be one of {', '.join(METHODS)} (got {self.method!r})"
            )
        if self.prewarp and self.method != "tustin":
            raise ParameterError(
                "prewarp", f"applies to method tustin only (got method {self.method})"
            )
        delay = parse_number(self.delay, "delay")
        if delay < 0:
            raise ParameterError("delay", f"must be a number of samples >= 0 (got {delay:g})")
        require_delay(delay)
        object.__setattr__(self, "fs", fs)
        object.__setattr__(self, "delay", delay)
        limit = amplification_limit(self.max_amplification_db)
        object.__setattr__(self, "max_amplification_db", limit)

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return 1.0 / self.fs

    def check_filters(self, filters, parameter: str = "fs", fs: float | None = None) -> None:
        """Raise ParameterError (naming ``parameter``) unless ``fs`` (default: this ``fs``) is
        above twice the highest filter frequency and at most
        :data:`~ppftool.design_targets.MAX_RATE_RATIO` times the lowest."""
        fs = self.fs if fs is None else fs
        top = max(f.freq_hz for f in filters)
        if not fs > 2 * top:
            raise ParameterError(
                parameter,
                f"{fs:g} Hz is not above twice the highest filter frequency "
                f"(2 x {top:.4g} Hz = {2 * top:.4g} Hz)",
            )
        check_rate_ceiling(parameter, fs, min(f.freq_hz for f in filters), "filter frequency")
