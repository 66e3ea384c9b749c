"""The ``discretize`` stage's options, checked once: loop rate, filter mapping, computational
delay, the order of the filter-state update.

:class:`DiscretizeSettings` is what every part of the stage reads (the z-plane filters, the
sampled-loop prediction of :mod:`ppftool.discretize_prediction`, the sampling-rate study of
:mod:`ppftool.discretize_sweep`); a bad value is a :class:`~ppftool.errors.ParameterError` naming
the field. :meth:`DiscretizeSettings.filter_bank` is the one place the filters become the bank the
loop runs, so every part runs the same one (:func:`in_place_block`: PPF_T8.C's update order).
"""

from dataclasses import dataclass

import numpy as np

from ppftool.design_checks import amplification_limit
from ppftool.design_targets import check_rate_ceiling
from ppftool.errors import ParameterError
from ppftool.limits import require_delay
from ppftool.numerics.sampling import FILTER_METHODS, filter_bank, parallel
from ppftool.numerics.system import System
from ppftool.units import parse_number

METHODS = FILTER_METHODS
DEFAULT_FS = 2500.0
#: How the loop updates each filter's two states: ``simultaneous`` (``x = Ad x + Bd y`` from the
#: old state) or ``in-place`` (PPF_T8.C's order: ``x1`` first, then ``x2`` from the new ``x1``).
STATE_UPDATES = ("simultaneous", "in-place")


def in_place_block(block: System) -> System:
    """The linear filter that a 2-state block's coefficients make when updated in place.

    PPF_T8.C (appendix B) updates ``x1 = a11 x1 + a12 x2 + b1 y`` and then
    ``x2 = a21 x1 + a22 x2 + b2 y`` with the *new* ``x1``; substituting it, the step is
    ``x' = Ad' x + Bd' y`` with ``Ad' = [[a11, a12], [a21 a11, a21 a12 + a22]]`` and
    ``Bd' = [b1, a21 b1 + b2]``; the output ``Cd x + Dd y`` (computed before the update) is
    unchanged.

    Examples
    --------
    >>> b = System([[0.5, 0.25], [-0.2, 0.9]], [[1.0], [2.0]], [[1.0, 0.0]], [[0.0]], dt=0.1)
    >>> p = in_place_block(b)
    >>> p.A.tolist(), p.B.ravel().tolist()
    ([[0.5, 0.25], [-0.1, 0.85]], [1.0, 1.8])
    """
    (a11, a12), (a21, a22) = block.A
    b1, b2 = block.B[:, 0]
    a = np.array([[a11, a12], [a21 * a11, a21 * a12 + a22]])
    b = np.array([[b1], [a21 * b1 + b2]])
    return System(a, b, block.C, block.D, block.dt, block.inputs, block.outputs)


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
    state_update : {"simultaneous", "in-place"}
        How the loop updates each filter's states (``--state-update``, :data:`STATE_UPDATES`):
        from the old state, or in PPF_T8.C's order (:func:`in_place_block`).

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
    state_update: str = "simultaneous"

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
        if self.state_update not in STATE_UPDATES:
            raise ParameterError(
                "state_update",
                f"must be one of {', '.join(STATE_UPDATES)} (got {self.state_update!r})",
            )
        object.__setattr__(self, "fs", fs)
        object.__setattr__(self, "delay", delay)
        limit = amplification_limit(self.max_amplification_db)
        object.__setattr__(self, "max_amplification_db", limit)

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return 1.0 / self.fs

    def filter_bank(self, filters, fs: float | None = None):
        """The filters as the loop runs them at ``fs`` (default: this ``fs``): each mapped by
        ``method`` (:func:`ppftool.numerics.sampling.filter_bank`), updated as ``state_update``
        says, and the bank in parallel.

        Returns
        -------
        blocks : tuple of System
            2 states each, the linear filter each block's update makes.
        bank : System
            The blocks in parallel, sensor in, the filters' sum out.

        Examples
        --------
        >>> from ppftool.numerics.continuous_loop import PpfFilter
        >>> f = [PpfFilter(30.0, 40.0, 0.2, 0.3)]
        >>> _, simultaneous = DiscretizeSettings(fs=1000.0).filter_bank(f)
        >>> _, in_place = DiscretizeSettings(fs=1000.0, state_update="in-place").filter_bank(f)
        >>> bool(np.allclose(simultaneous.A, in_place.A)), in_place.n_states
        (False, 2)
        """
        fs = self.fs if fs is None else fs
        blocks, bank = filter_bank(filters, fs, self.method, self.prewarp)
        if self.state_update == "simultaneous":
            return blocks, bank
        blocks = tuple(in_place_block(b) for b in blocks)
        return blocks, parallel(blocks)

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
