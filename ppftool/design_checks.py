"""What ``design`` refuses, and the feedthrough compensation it designs with.

A design is refused (nothing is written) when it is unstable or short of gain margin
(:class:`~ppftool.errors.UnstableError`), and when it would harm the structure
(:class:`~ppftool.errors.HarmfulDesignError`): a targeted mode left less damped or a sine at it
reduced by less than 1 dB, an amplification above ``max_amplification_db``, or a plant that is not
negative-imaginary over the band, for which PPF's certificate does not hold (unless
``allow_non_ni``: each filter then takes the sign of its own mode's residue). Each message names
the mode and the parameter that changes the outcome, spelled for Python or the command line
(:class:`~ppftool.errors.Hint`). This module also resolves ``feedthrough_compensation`` and
writes the whole-band report's record (``spillover/``, in ``/design`` and ``/discretize``).
"""

import numpy as np

from ppftool.design_rule import DEFAULT_RATIO_STEPS
from ppftool.errors import HarmfulDesignError, Hint, ParameterError, UnstableError
from ppftool.numerics.continuous_loop import negative_imaginary_check
from ppftool.numerics.modal import modal_fractions
from ppftool.numerics.spillover import MIN_REDUCTION_DB, Spillover
from ppftool.numerics.statespace import pole_frequency_damping
from ppftool.units import parse_number

#: ``feedthrough_compensation``'s words; any other value is the compensation itself, V/V.
COMPENSATIONS = ("none", "plant")

# The parameters a refusal suggests, spelled by the error for Python or for the command line.
_HINTS = {
    "allow": Hint("allow_unstable", "True"),
    "allow_non_ni": Hint("allow_non_ni", "True"),
    "max_amplification_db": Hint("max_amplification_db"),
    "min_gain_margin": Hint("min_gain_margin"),
    "zeta_target": Hint("zeta_target"),
    "ratio": Hint("ratio"),
    "past": Hint("past"),
    "past_example": Hint("past", "-0.2", "-0.2"),
}


class UnstableGainError(ParameterError, UnstableError):
    """A given gain at or beyond its loop's stability limit: a bad option value (exit 2 on the
    command line) and, from Python, an unstable design as any other."""


def check_given_gains(steps, allow_unstable: bool) -> None:
    """Refuse given gains (``gains``) at or above each design step's largest stable gain, naming
    the range that works, unless ``allow_unstable``.

    Raises
    ------
    UnstableGainError
        ``gains: 1e+06 for the filter at 48.1 Hz is at or above the largest stable gain 3.2 of
        its loop: give a gain in (0, 3.2) ...``.
    """
    if allow_unstable:
        return
    for step in steps:
        if np.isfinite(step.stable_gain) and 0 < step.stable_gain <= step.chosen_gain:
            raise UnstableGainError(
                "gains",
                f"{step.chosen_gain:g} for the filter at {step.filter.freq_hz:.4g} Hz is at or "
                f"above the largest stable gain {step.stable_gain:.4g} of its loop: give a gain "
                f"in (0, {step.stable_gain:.4g}) (the rule's, at coalescence: "
                f"{step.coalescence_gain:.4g}), or pass {{allow}}",
                allow=_HINTS["allow"],
            )


def amplification_limit(value) -> float | None:
    """``max_amplification_db`` as a number, refused unless positive: no loop attenuates the
    sensor response at every frequency (Bode's sensitivity integral: what the filters take off
    near their modes comes back elsewhere), so a limit of 0 dB or less can never be met.

    Examples
    --------
    >>> amplification_limit("6"), amplification_limit(None)
    (6.0, None)
    """
    if value is None:
        return None
    limit = parse_number(value, "max_amplification_db")
    if not limit > 0:
        raise ParameterError(
            "max_amplification_db",
            f"must be a positive number of dB (got {limit:g}): every feedback loop amplifies "
            "somewhere (Bode's sensitivity integral)",
        )
    return limit


def resolve_compensation(plant, value) -> tuple[float, str]:
    """The compensation ``Dc`` (V/V) and its kind for ``feedthrough_compensation``.

    ``"none"``: 0; ``"plant"``: the design plant's control feedthrough ``D`` (``/identify``'s
    fitted D, or ``/model``'s); a number (or numeric text): that value.

    Raises
    ------
    ParameterError
        An unknown word, a non-finite value, or a value that leaves the compensated static gain
        ``G(0) - Dc`` zero or of the other sign than the modes' static gain ``G(0) - D`` (the
        feedback sign would flip).

    Examples
    --------
    >>> from ppftool.numerics.plant import plant_from_state_space
    >>> p = plant_from_state_space(([[0, 1], [-4.0, -0.4]], [[0], [4.0]], [[1.0, 0]], [[0.5]]))
    >>> resolve_compensation(p, "plant"), resolve_compensation(p, "none")
    ((0.5, 'plant'), (0.0, 'none'))
    >>> resolve_compensation(p, "0.25")
    (0.25, 'value')
    """
    if isinstance(value, str) and value.strip().lower() in COMPENSATIONS:
        word = value.strip().lower()
        dc = float(plant.D_control[0, 0]) if word == "plant" else 0.0
        return dc, word
    if isinstance(value, str):
        try:
            dc = parse_number(value, "feedthrough_compensation")
        except ParameterError:
            raise ParameterError(
                "feedthrough_compensation",
                f"must be none, plant or a number in V/V (got {value!r})",
            ) from None
    elif isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool):
        dc = float(value)
    else:
        raise ParameterError(
            "feedthrough_compensation", f"must be none, plant or a number in V/V (got {value!r})"
        )
    if not np.isfinite(dc):
        raise ParameterError("feedthrough_compensation", f"must be finite (got {dc:g})")
    d = float(plant.D_control[0, 0])
    if dc != 0 and dc * d <= 0:
        raise ParameterError(
            "feedthrough_compensation",
            f"{dc:g} V/V does not have the sign of the plant's feedthrough D = {d:.4g} V/V: it "
            "would add feedthrough, not cancel it (give a value between 0 and D, or plant)",
        )
    modal = plant.modal_dc_gain()
    left = plant.control_dc_gain() - dc
    if not np.isfinite(left) or left * modal <= 0:
        raise ParameterError(
            "feedthrough_compensation",
            f"{dc:g} V/V leaves the static gain G(0) - Dc = {left:.4g} V/V, not of the sign of "
            f"the modes' static gain {modal:.4g} V/V: give at most the plant's feedthrough "
            f"{d:.4g} V/V (or plant)",
        )
    return dc, "value"


def mode_directions(plant, sign: float, poles) -> np.ndarray:
    """Per targeted pole, +1 when its mode's static gain has the sign of ``sign``, else -1.

    The static gain ``-2 Re(r / p)`` of the pair ``(p, conj p)`` with residue ``r`` is the mode's
    contribution to ``G(0)``; on a collocated (negative-imaginary) plant all have one sign.
    """
    fractions = modal_fractions(plant.select(inputs=[0]), "plant")
    gains = fractions.static_gains()[:, 0, 0]
    out = []
    for p in poles:
        k = int(np.argmin(np.abs(fractions.poles - p)))
        out.append(1.0 if sign * gains[k] >= 0 else -1.0)
    return np.array(out)


def other_sign_modes(plant, sign: float, band_hz) -> list[float]:
    """Frequencies (Hz) of the in-band modes whose residue has the other sign than ``sign``."""
    modes = plant.modes()
    freq, _ = pole_frequency_damping(modes)
    inband = (freq >= band_hz[0]) & (freq <= band_hz[1])
    directions = mode_directions(plant, sign, modes[inband])
    return [float(f) for f, d in zip(freq[inband], directions) if d < 0]


def check_negative_imaginary(plant, sign: float, band_hz, allow_non_ni: bool):
    """The :class:`NegativeImaginaryCheck` of the compensated plant; refuse a plant that is not.

    Raises
    ------
    HarmfulDesignError
        The plant is not negative-imaginary over the band and ``allow_non_ni`` is False.
    """
    check = negative_imaginary_check(plant, sign, band_hz)
    if check.negative_imaginary or allow_non_ni:
        return check
    lo, hi = check.band_hz
    if not check.open_loop_stable:
        why = "it is not open-loop stable"
    else:
        # against the modes' summed static gain: a fitted D can outweigh it in G(0)
        others = other_sign_modes(plant, float(np.sign(plant.modal_dc_gain())) or sign, band_hz)
        why = (
            "the modes at " + ", ".join(f"{f:.4g}" for f in others) + " Hz have residues of "
            "the other sign than the modes' summed static gain (actuator and sensor are not "
            "collocated)"
            if others
            else f"Im(sign G)/|G| = {check.worst_ratio:.3g} at {check.worst_hz:.4g} Hz"
        )
    raise HarmfulDesignError(
        f"the plant is not negative-imaginary over {lo:.3g}-{hi:.4g} Hz: {why}, so PPF's "
        "stability certificate does not hold; pass {allow_non_ni} to design each filter with "
        "its own mode's sign, certified by eigenvalues and gain margin only",
        **_HINTS,
    )


def check_design(result, min_gain_margin: float, remedy: str = "") -> None:
    """Raise a one-line :class:`UnstableError` for an unstable design or one short of margin.

    ``remedy`` is what the message suggests first (it depends on the method and the options);
    it may name parameters as the ``{fields}`` of ``_HINTS``.
    """
    c = result.certificate
    remedy = f"{remedy}, or pass {{allow}}" if remedy else "pass {allow}"
    if not c.stable:
        worst = c.eigenvalues[np.argmax(c.eigenvalues.real)]
        raise UnstableError(
            f"the {result.method} design is unstable (pole at {worst.real:.4g}{worst.imag:+.4g}j "
            f"rad/s, gain margin {c.gain_margin:.3g}, dc_loop_gain {c.dc_loop_gain:.3g}); "
            + remedy,
            **_HINTS,
        )
    if c.gain_margin < min_gain_margin:
        raise UnstableError(
            f"the {result.method} design's gain margin {c.gain_margin:.3g} is below "
            f"{{min_gain_margin}} {min_gain_margin:g} (dc_loop_gain {c.dc_loop_gain:.3g}); "
            + remedy,
            **_HINTS,
        )


def check_harm(spillover, loop: str, max_amplification_db: float | None = None) -> None:
    """Refuse a loop that harms a targeted mode or amplifies more than allowed.

    ``loop`` names the loop in the message (``"the rule design"``, ``"the sampled loop on the
    truth plant"``).

    Where the report's disturbance is the plant's own (``/model``'s patch, not ``/identify``'s
    stand-in: :attr:`~ppftool.numerics.spillover.Spillover.own_disturbance`), a targeted mode
    whose peak is not reduced is harmed too.

    Raises
    ------
    HarmfulDesignError
        A targeted mode ends less damped than it was, a sine at it is hardly reduced (or, with
        the plant's own disturbance, its peak is not); or the largest amplification exceeds
        ``max_amplification_db``.
    """
    for m in spillover.harmed_targets():
        if not np.isfinite(m.zeta_closed):
            what = "has no closed-loop pole that descends from it"
        elif m.zeta_closed < m.zeta_open:
            what = (
                f"ends with damping {m.zeta_closed:.3g}, {m.zeta_closed / m.zeta_open:.2f} "
                "times its open-loop damping"
            )
        elif m.change_at_mode_db > -MIN_REDUCTION_DB:
            what = (
                f"is hardly reduced (a sine there changes by {m.change_at_mode_db:+.2f} dB; "
                f"a targeted mode must drop by {MIN_REDUCTION_DB:g} dB at least)"
            )
        else:
            what = f"has a higher peak than in open loop ({m.peak_change_db:+.1f} dB)"
        raise HarmfulDesignError(
            f"{loop} harms the targeted mode at {m.freq_hz:.4g} Hz: it {what}; target other "
            "modes, check that actuator and sensor are collocated, or pass {allow}",
            **_HINTS,
        )
    if max_amplification_db is not None and spillover.max_amplification_db > max_amplification_db:
        hz = spillover.max_amplification_hz
        nearest = min(spillover.modes, key=lambda m: abs(m.freq_hz - hz), default=None)
        near = "" if nearest is None else f" (near the mode at {nearest.freq_hz:.4g} Hz)"
        raise HarmfulDesignError(
            f"{loop} amplifies the sensor response by {spillover.max_amplification_db:.1f} dB "
            f"at {hz:.4g} Hz{near}, above {{max_amplification_db}} "
            f"{max_amplification_db:g} dB; target fewer modes, lower the gains, or raise the limit",
            **_HINTS,
        )


def remedy(method: str, gains_given: bool, ratio_searched: bool) -> str:
    """What a refusal suggests: the knob that spends less of the DC loop-gain budget."""
    if gains_given:
        return "lower the gains"
    if method == "placement":
        return "ask for less damping ({zeta_target})"
    if ratio_searched:
        return (
            f"no ratio from {DEFAULT_RATIO_STEPS[0]:g} down to {DEFAULT_RATIO_STEPS[-1]:g} "
            "reaches the margin: target fewer modes or stop short of coalescence "
            "(e.g. {past_example})"
        )
    return (
        "lower {ratio} or {past} (filters nearer their modes spend less of the DC budget), or "
        "leave {ratio} out: the rule then steps it down until the margin is reached"
    )


def spillover_record(report: Spillover) -> dict:
    """A whole-band report as the ``spillover/`` group and its attributes (``/design``'s and
    ``/discretize``'s)."""
    rows = report.rows()
    columns = {key: np.array([r[key] for r in rows]) for key in rows[0]} if rows else {}
    if rows:
        columns["targeted"] = columns["targeted"].astype(bool)
    return {
        "spillover": columns,
        "max_amplification_db": float(report.max_amplification_db),
        "max_amplification_hz": float(report.max_amplification_hz),
        "amplification_band_hz": np.array(report.band_hz, dtype=float),
    }
