"""Resource limits checked before work: a command whose options ask for more memory than the
machine has free, or for more steps than any sensible run takes, is refused with the option named
(exit 2) before it allocates or computes anything.

The stage modules estimate what their options cost (samples, states, steps) and call
:func:`require_memory` and :func:`require_at_most`; the limits they use are documented in
docs/CLI.md ("Limits").
"""

import os

from ppftool.errors import ParameterError

MEMORY_SHARE = 0.8
"""The share of the memory available now (``MemAvailable``) one command may plan to use."""

MAX_DELAY_SAMPLES = 32
"""The longest computational delay ``discretize`` and ``run`` model, samples. Each whole sample
is one more state of every dense eigenvalue problem the prediction solves (the delay line): 64
samples took 17 s and 0.8 GB, 100 samples 37 s and 1.6 GB, 1e9 samples would need exabytes. 32
samples lag a mode at f by 32 x 360 f / fs degrees (the thesis's 33 Hz mode at 2500 Hz: 152
degrees), beyond any PPF loop that still damps it; the thesis's board had under one sample."""

MAX_VOLTS = 1e6
"""The largest voltage an option may ask for (an excitation's or a noise's RMS): ``run``'s
numeric bound on every signal; beyond it a record's squares and spectra overflow."""

MAX_SEED = 2**64 - 1
"""The largest seed of ``measure`` and ``run``: numpy's ``SeedSequence`` takes any whole number
>= 0, a seed here one 64-bit word of it, so that every seed is stored (JSON, HDF5 as uint64) and
typed back exactly."""


def available_memory_bytes() -> int:
    """The memory a new allocation can have without swapping: Linux's ``MemAvailable``, else the
    free physical pages (``sysconf``), else a very large number (no check where neither exists).

    Examples
    --------
    >>> available_memory_bytes() > 0
    True
    """
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return 2**62


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units, three significant figures.

    Examples
    --------
    >>> format_bytes(512), format_bytes(3 * 2**30), format_bytes(4e16)
    ('512 B', '3 GiB', '35.5 PiB')
    """
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def require_memory(parameter: str, needed_bytes: float, what: str) -> None:
    """Refuse a plan that needs more than :data:`MEMORY_SHARE` of the memory available now.

    Parameters
    ----------
    parameter : str
        The option that sets the size, as Python spells it (``"duration"``): the error names it.
    needed_bytes : float
        The estimate, bytes (a float, so that absurd sizes do not overflow).
    what : str
        What the memory holds, for the message (``"2 records of 2.5e15 samples"``).

    Raises
    ------
    ParameterError
        ``--duration: 2 records of 2.5e15 samples need 35.5 PiB; 19.2 GiB is available``.

    Examples
    --------
    >>> require_memory("duration", 1e3, "a small record")
    >>> require_memory("duration", 1e30, "two records")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: duration: two records need 8.88e+14 PiB; ... is available (...)
    """
    available = available_memory_bytes()
    if needed_bytes > MEMORY_SHARE * available:
        raise ParameterError(
            parameter,
            f"{what} need {format_bytes(needed_bytes)}; {format_bytes(available)} is available "
            f"(a command plans at most {MEMORY_SHARE:.0%} of it)",
        )


def require_at_most(parameter: str, value: float, limit: float, what: str, unit: str = "") -> None:
    """Refuse ``value`` (a count the option implies) above its documented ``limit``.

    Parameters
    ----------
    parameter : str
        The option, as Python spells it.
    value, limit : float
        The count asked for and the most allowed.
    what : str
        What is counted (``"simulation steps (duration x fs x oversample)"``).
    unit : str
        Appended to both numbers in the message.

    Raises
    ------
    ParameterError
        ``--duration: 2e+16 simulation steps (duration x fs x oversample) asked for; the limit
        is 4e+09``.

    Examples
    --------
    >>> require_at_most("modes", 20, 400, "modes")
    >>> require_at_most("modes", 2000, 400, "modes")
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: modes: 2000 modes asked for; the limit is 400
    """
    if not value <= limit:  # NaN too
        raise ParameterError(
            parameter, f"{value:.4g}{unit} {what} asked for; the limit is {limit:.4g}{unit}"
        )


def require_seed(seed) -> None:
    """Refuse a seed that is no whole number from 0 to :data:`MAX_SEED` (booleans included).

    Examples
    --------
    >>> require_seed(1993)
    >>> require_seed(-1)
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: seed: must be a whole number from 0 to 2**64 - 1 (got -1)
    """
    import numpy as np  # here: the CLI's start-up imports this module before numpy

    whole = isinstance(seed, int | np.integer) and not isinstance(seed, bool)
    if not (whole and 0 <= seed <= MAX_SEED):
        raise ParameterError("seed", f"must be a whole number from 0 to 2**64 - 1 (got {seed!r})")


def require_delay(delay: float) -> None:
    """Refuse a computational delay above :data:`MAX_DELAY_SAMPLES` (``discretize --delay``,
    ``run --delay``)."""
    require_at_most("delay", delay, MAX_DELAY_SAMPLES, "samples of computational delay")


def require_volts(parameter: str, volts: float) -> None:
    """Refuse a voltage above :data:`MAX_VOLTS` (``--excitation-rms``, ``--noise``).

    Examples
    --------
    >>> require_volts("noise", 1e-3)
    >>> require_volts("noise", 1e308)
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: noise: 1e+308 V asked for; the limit is 1e+06 V
    """
    if not volts <= MAX_VOLTS:
        raise ParameterError(parameter, f"{volts:.4g} V asked for; the limit is {MAX_VOLTS:.4g} V")
