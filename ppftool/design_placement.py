"""``design --method placement``: closed-form PPF tuning to a requested closed-loop damping.

For each targeted mode the single-mode PPF characteristic equation (thesis eq. 3.16) is solved for
the filter that puts a double closed-loop pole pair at the requested damping; each filter is then
corrected on the loop closed with the others (a double root of the return difference, by Newton),
top-down first and then in sweeps until nothing moves. This module owns that tuning
(:func:`placement_filters`) and the single-mode solution it starts from
(:func:`single_mode_placement`); :mod:`ppftool.design` runs it.
"""

import numpy as np

from ppftool.errors import DataError
from ppftool.numerics.continuous_loop import PpfFilter, continuous_loop, filter_gains
from ppftool.numerics.modal import modal_fractions
from ppftool.numerics.plant import Plant, plant_from_state_space
from ppftool.numerics.statespace import pole_frequency_damping


def single_mode_placement(zeta_s: float, zeta_target: float):
    """Filter that gives the single-mode PPF loop a double pole pair at damping ``zeta_target``.

    Equates the coefficients of the normalised characteristic equation (thesis eq. 3.16, mode
    at 1 rad/s with unit static gain, filter ``r^2 / (s^2 + 2 zeta_f r s + r^2)`` with loop gain
    ``g``)::

        (s^2 + 2 zeta_s s + 1)(s^2 + 2 zeta_f r s + r^2) - g r^2 = (s^2 + 2 zeta_t W s + W^2)^2

    For ``zeta_s = 0`` the solution is closed form: ``W = 1``, ``r = sqrt(1 + 4 zeta_t^2)``,
    ``zeta_f = 2 zeta_t / r``, ``g = 4 zeta_t^2 / (1 + 4 zeta_t^2)``; a structural damping is then
    taken in by Newton's method from there (``scipy.optimize.fsolve``).

    Returns
    -------
    ratio, zeta_f, gain, closed_loop_ratio : float
        ``r``, ``zeta_f``, ``g`` (the loop gain at DC) and ``W`` (the double pair's natural
        frequency over the mode's).

    Examples
    --------
    >>> [round(v, 6) for v in single_mode_placement(0.0, 0.1)]
    [1.019804, 0.196116, 0.038462, 1.0]
    """
    r0 = np.sqrt(1 + 4 * zeta_target**2)
    guess = np.array([r0, 2 * zeta_target / r0, 4 * zeta_target**2 / r0**2, 1.0])
    if zeta_s == 0:
        return tuple(float(v) for v in guess)
    zt = zeta_target

    def equations(x):
        r, zf, g, W = x
        return [
            2 * zeta_s + 2 * zf * r - 4 * zt * W,
            1 + r**2 + 4 * zeta_s * zf * r - (2 + 4 * zt**2) * W**2,
            2 * zeta_s * r**2 + 2 * zf * r - 4 * zt * W**3,
            r**2 * (1 - g) - W**4,
        ]

    from scipy.optimize import fsolve  # here: design's other methods and discretize skip it

    x, _, ier, message = fsolve(equations, guess, full_output=True, xtol=1e-13)
    if ier != 1 or np.any(x <= 0):
        raise DataError(
            f"no single-mode placement for zeta_s={zeta_s:g}, zeta_target={zt:g}: {message}"
        )
    return tuple(float(v) for v in x)


def _modal_static_gain(plant: Plant, pole: complex) -> float:
    """The static gain of one mode's term of G: ``-2 Re(R / lambda)`` with R its residue.

    The term is the partial fraction (:func:`ppftool.numerics.modal.modal_fractions`) of the
    control -> sensor path at the plant's pole nearest ``pole``.
    """
    fractions = modal_fractions(plant, "plant")
    j = int(np.argmin(np.abs(fractions.poles - pole)))
    return float(fractions.static_gains()[j, 0, 0])


def _double_pair_on_loop(plant, sign, others, start: PpfFilter, zeta_target: float):
    """Retune ``start`` so the loop with the ``others`` closed gets a double pair at zeta_target.

    With ``H`` the loop so far (actuator -> sensor), the new filter closes
    ``f(s) = s^2 + 2 zeta w s + w^2 - sign g w^2 H(s)``; a double root at
    ``s_t = W (-zeta_t + j sqrt(1 - zeta_t^2))`` needs ``f(s_t) = f'(s_t) = 0``: four real
    equations in ``w, zeta, g, W``. Returns the filter, or None when Newton fails.
    """
    loop = continuous_loop(plant, others, sign)
    A, B, C, D = loop.actuator_to_sensor(filter_gains(others))
    eye = np.eye(A.shape[0])
    direction = -zeta_target + 1j * np.sqrt(1 - zeta_target**2)

    def residual(x):
        w, zeta, g, W = np.exp(x)
        s = W * direction
        v = np.linalg.solve(s * eye - A, B)
        H = (C @ v).item() + D[0, 0]
        dH = -(C @ np.linalg.solve(s * eye - A, v)).item()
        f = (s**2 + 2 * zeta * w * s + w**2 - sign * g * w**2 * H) / w**2
        df = (2 * s + 2 * zeta * w - sign * g * w**2 * dH) / w
        return [f.real, f.imag, df.real, df.imag]

    x0 = np.log([start.omega, start.zeta, start.gain, 2 * np.pi * start.target_hz])
    from scipy.optimize import fsolve

    x, _, ier, _ = fsolve(residual, x0, full_output=True, xtol=1e-12)
    if ier != 1 or np.max(np.abs(residual(x))) > 1e-8:
        return None
    w, zeta, g, _ = np.exp(x)
    return PpfFilter(start.target_hz, float(w / (2 * np.pi)), float(zeta), float(g))


def placement_filters(plant, sign: float, target_poles, zeta_targets, sweeps: int = 4):
    """Filters that give each targeted mode a double closed-loop pole pair at its zeta_target.

    Each filter starts from :func:`single_mode_placement` scaled by its mode's static gain, then
    is corrected on the loop closed with the other filters (:func:`_double_pair_on_loop`).

    Parameters
    ----------
    plant : Plant
        Or anything :func:`ppftool.numerics.plant.plant_from_state_space` takes.
    sign : float
        ``u = sign * K y``.
    target_poles : sequence of complex
        The targeted open-loop poles, in design order.
    zeta_targets : sequence of float
        The closed-loop damping asked of each, in (0, 1).
    sweeps : int
        Correction sweeps after the top-down pass (they stop early once nothing moves).

    Returns
    -------
    filters : list of PpfFilter
        In the order of ``target_poles``.
    notes : list of str
        Filters whose correction failed and kept their single-mode tuning.
    """
    plant = plant_from_state_space(plant)
    notes = []
    filters = []
    freq, zeta_s = pole_frequency_damping(np.asarray(target_poles))
    for f, zs, zt, pole in zip(freq, zeta_s, zeta_targets, target_poles):
        r, zf, g, _ = single_mode_placement(float(zs), zt)
        modal = _modal_static_gain(plant, pole)
        if sign * modal <= 0:
            raise DataError(
                f"the mode at {f:.4g} Hz has a static gain of the wrong sign for PPF "
                "(not collocated?): placement cannot tune it"
            )
        filters.append(PpfFilter(float(f), float(r * f), zf, g / (sign * modal)))
    # correct each filter on the loop with the others closed: first top-down with only the
    # filters above it (as the rule does), then sweeps with all others until nothing moves
    for sweep in range(sweeps + 1):
        change = 0.0
        for i in range(len(filters)):
            others = filters[:i] if sweep == 0 else filters[:i] + filters[i + 1 :]
            new = _double_pair_on_loop(plant, sign, others, filters[i], zeta_targets[i])
            if new is None:
                if sweep == 0:
                    notes.append(
                        f"placement kept the single-mode tuning of the {filters[i].target_hz:.4g}"
                        " Hz filter: no double pole pair on the full loop"
                    )
                continue
            change = max(
                change,
                abs(new.gain / filters[i].gain - 1),
                abs(new.freq_hz / filters[i].freq_hz - 1),
            )
            filters[i] = new
        if sweep > 0 and change < 1e-9:
            break
    return filters, notes
