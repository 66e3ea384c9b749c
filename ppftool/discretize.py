"""The ``discretize`` stage: the PPF filters as the real-time loop runs them, and the sampled loop.

The stage maps each filter to the z-plane (Tustin, optionally prewarped at its own frequency, as
in the thesis; ZOH and matched pole-zero as alternatives:
:func:`ppftool.numerics.sampling.filter_bank`) and combines them in the form of the thesis's C
loop (appendix B, PPF_T8.C: block-diagonal ``Ad`` of 2x2 blocks ``Afd11, Afd12, ...``, stacked
``Bd``, side-by-side ``Cd``, one ``Dd``), then predicts the causal sampled closed loop on the
identified and the truth plant (Table 6.1, :mod:`ppftool.discretize_prediction`), optionally
across rates (chapter 3's study, :mod:`ppftool.discretize_sweep`); its options are
:class:`~ppftool.discretize_settings.DiscretizeSettings`. This module owns the stage function
(:func:`discretize_filters`), its result (:class:`Discretization`) and the ``/discretize``
group's record, written and read back (:func:`discretization_from_record`); :mod:`ppftool.emit`
writes the C header and the MATLAB file.

The loop is causal, as the hardware's was (:mod:`ppftool.numerics.discrete_loop`): at step k the
ADC reads the sensor before the DAC writes, so ``y_k`` sees through the plant's feedthrough the
input held since step k - 1. A computational delay of ``m + f`` samples (``m`` whole,
``0 <= f < 1``) holds ``u_{k-m-1}`` over ``[kT, kT + fT)`` and ``u_{k-m}`` over
``[kT + fT, (k+1)T)``, the convention of ``ppftool run``
(:func:`ppftool.numerics.sampling.zoh_with_delay`). The design's sign is applied outside the
controller: ``u = sign * (Cd x + Dd y)``. PPF_T8.C updated each filter's ``x1`` before computing
``x2`` from it; ``state_update="in-place"`` runs that order (``--state-update in-place``: the
controller stored, predicted and run is the linear filter it makes,
:func:`ppftool.discretize_settings.in_place_block`, and :meth:`Discretization.coefficients` the
C loop's own coefficients).
"""

from dataclasses import dataclass

import numpy as np

from ppftool.design import filters_from_record
from ppftool.design_checks import check_harm, spillover_record
from ppftool.discretize_prediction import LoopPrediction, SampledPole, predict_loop
from ppftool.discretize_settings import (
    DEFAULT_FS,
    METHODS,
    STATE_UPDATES,
    DiscretizeSettings,
    in_place_block,
)
from ppftool.discretize_sweep import (
    MAP_FS,
    SWEEP_GRAMMAR,
    FsSweep,
    PoleMap,
    parse_sweep,
    pole_map,
    sweep_fs,
)
from ppftool.errors import Hint, ParameterError, UnstableError, require_instance
from ppftool.numerics.continuous_loop import PpfFilter
from ppftool.numerics.discrete_loop import causal_loop
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.sampling import filter_bank
from ppftool.numerics.system import System

__all__ = [
    "DEFAULT_FS",
    "MAP_FS",
    "METHODS",
    "STATE_UPDATES",
    "SWEEP_GRAMMAR",
    "DiscretizeSettings",
    "Discretization",
    "FsSweep",
    "LoopPrediction",
    "PoleMap",
    "SampledPole",
    "discretization_from_record",
    "discretize_filters",
    "discretize_record",
    "in_place_block",
    "parse_sweep",
    "pole_map",
    "predict_loop",
    "sweep_fs",
]


@dataclass(frozen=True, eq=False)
class Discretization:
    """What ``discretize`` computed.

    Attributes
    ----------
    settings : DiscretizeSettings
    filters : tuple of PpfFilter
        In ``/design``'s order.
    sign : int
        The design's sign, applied outside the controller: ``u = sign * (Cd x + Dd y)``.
    blocks : tuple of System
        Each filter in the z-plane (2 states each, sampled), as the loop's update order makes it
        (:meth:`~ppftool.discretize_settings.DiscretizeSettings.filter_bank`).
    controller : System
        The bank in parallel (``Ad`` block diagonal), sensor in, the filters' sum out: what the
        prediction and ``run`` use.
    identified, truth : LoopPrediction or None
        The sampled loop on the identified plant and on the ``/model`` truth plant, each
        compensated by ``feedthrough_compensation``, with its whole-band report.
    feedthrough_compensation : float
        ``Dc``, V/V (the design's): the controller subtracts ``Dc * u_held`` from every sensor
        sample before the filters, ``u = sign * (Cd x + Dd (y - Dc u_held))``.

    Examples
    --------
    :func:`discretize_filters` returns one; its example shows the controller it holds.
    """

    settings: DiscretizeSettings
    filters: tuple
    sign: int
    blocks: tuple
    controller: System
    identified: LoopPrediction | None
    truth: LoopPrediction | None
    feedthrough_compensation: float = 0.0

    @property
    def primary(self) -> LoopPrediction:
        """The identified plant's prediction, or the truth's when there is no identified plant."""
        return self.identified if self.identified is not None else self.truth

    def coefficients(self) -> System:
        """The bank's coefficients as the C loop holds them (``ppf_fltl.h``'s ``Afd11 ...``):
        :attr:`controller` for the simultaneous update; for the in-place one the filters' own
        mapping, which PPF_T8.C's update order turns into :attr:`controller`.

        Examples
        --------
        >>> w = 2 * np.pi * 10.0
        >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
        >>> s = DiscretizeSettings(state_update="in-place")
        >>> z = discretize_filters([PpfFilter(10.0, 14.5, 0.15, 0.3)], 1, mode, settings=s)
        >>> bool(np.allclose(in_place_block(z.coefficients()).A, z.controller.A))
        True
        """
        if self.settings.state_update == "simultaneous":
            return self.controller
        s = self.settings
        return filter_bank(self.filters, s.fs, s.method, s.prewarp)[1]


def discretize_filters(
    filters,
    sign: float,
    identified_plant=None,
    truth_plant=None,
    design_poles=None,
    settings: DiscretizeSettings | None = None,
    feedthrough_compensation: float = 0.0,
) -> Discretization:
    """Map the filters to the z-plane and predict the sampled closed loop (the stage).

    Parameters
    ----------
    filters : sequence of PpfFilter
        The design's (:attr:`ppftool.design.PpfDesign.filters`, or
        :func:`ppftool.design.filters_from_record` of a ``/design`` group).
    sign : float
        The design's sign.
    identified_plant : Plant, System, control.StateSpace or (A, B, C, D), optional
        The identified control -> sensor plant (one input: the disturbance is its modal part,
        the control's B without the feedthrough D;
        :func:`ppftool.numerics.plant.plant_from_state_space`).
    truth_plant : Plant, System, control.StateSpace or (A, B, C, D), optional
        ``/model``'s plant, inputs [control, disturbance].
    design_poles : optional
        The design's s-plane pole table (:attr:`ppftool.design.PpfDesign.poles`, or a
        ``/design`` group's ``closed_loop``), matched against the first plant given (identified,
        else truth); the other plant's s-plane table, or both when None, is computed from its
        continuous loop.
    settings : DiscretizeSettings, optional
        The defaults when not given (2500 Hz, Tustin, no delay).
    feedthrough_compensation : float
        The design's ``Dc`` (:attr:`ppftool.design.PpfDesign.feedthrough_compensation`, or
        ``/design``'s attribute), applied to both plants: an identified D that differs from the
        true one is predicted as it will run.

    Returns
    -------
    Discretization

    Raises
    ------
    ParameterError
        ``fs`` not above twice the highest filter frequency, or no plant.
    UnstableError
        A sampled loop has a pole on or outside the unit circle (unless allowed).
    HarmfulDesignError
        A sampled loop leaves a targeted mode less damped or a sine at it not reduced, or
        amplifies more than ``settings.max_amplification_db`` (unless allowed).

    Examples
    --------
    >>> from ppftool.numerics.continuous_loop import PpfFilter
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> z = discretize_filters([PpfFilter(10.0, 14.5, 0.15, 0.3)], 1, identified_plant=mode,
    ...                        settings=DiscretizeSettings(fs=500.0))
    >>> z.controller.n_states, z.controller.dt, z.identified.stable
    (2, 0.002, True)
    """
    settings = DiscretizeSettings() if settings is None else settings
    require_instance(settings, DiscretizeSettings, "settings")
    filters = tuple(filters)
    if not filters:
        raise ParameterError("filters", "give at least one PpfFilter to discretize")
    if not all(isinstance(f, PpfFilter) for f in filters):
        raise ParameterError("filters", "expected PpfFilter objects (a design's filters)")
    if identified_plant is None and truth_plant is None:
        raise ParameterError(
            "identified_plant", "discretize needs the identified plant, the truth plant or both"
        )
    if not (isinstance(sign, int | float | np.integer | np.floating) and abs(sign) == 1):
        raise ParameterError("sign", f"must be +1 or -1, the design's sign (got {sign!r})")
    settings.check_filters(filters)
    sign = int(sign)
    dc = feedthrough_compensation
    if not (isinstance(dc, int | float | np.integer | np.floating) and np.isfinite(dc)):
        raise ParameterError(
            "feedthrough_compensation", f"must be a finite number in V/V (got {dc!r})"
        )
    dc = float(dc)
    if identified_plant is not None:
        identified_plant = plant_from_state_space(
            identified_plant, parameter="identified_plant"
        ).compensated(dc)
    if truth_plant is not None:
        truth_plant = plant_from_state_space(truth_plant, parameter="truth_plant").compensated(dc)
    blocks, controller = settings.filter_bank(filters)
    identified = truth = None
    if identified_plant is not None:
        identified = predict_loop(
            identified_plant,
            filters,
            sign,
            settings,
            design_poles=design_poles,
            report=True,
            compensation=dc,
        )
    if truth_plant is not None:
        truth = predict_loop(
            truth_plant,
            filters,
            sign,
            settings,
            design_poles=design_poles if identified_plant is None else None,
            report=True,
            compensation=dc,
        )
    result = Discretization(settings, filters, sign, blocks, controller, identified, truth, dc)
    if not settings.allow_unstable:
        for name, prediction in (("identified", identified), ("truth", truth)):
            if prediction is not None and not prediction.stable:
                z, kind = prediction.worst()
                raise UnstableError(
                    f"the sampled loop on the {name} plant is unstable at {settings.fs:g} Hz "
                    f"(|z| = {abs(z):.6g} for a {kind} pole, gain margin "
                    f"{prediction.gain_margin:.3g}); lower the gains, change {{fs}}, "
                    "or pass {allow}",
                    fs=Hint("fs"),
                    allow=Hint("allow_unstable", "True"),
                )
        for name, prediction in (("identified", identified), ("truth", truth)):
            if prediction is not None:
                check_harm(
                    prediction.spillover,
                    f"the sampled loop on the {name} plant at {settings.fs:g} Hz",
                    settings.max_amplification_db,
                )
    return result


# --------------------------------------------------------------------------------------------
# the stage group and its summary


def _prediction_record(pred: LoopPrediction) -> dict:
    """One plant's prediction as its ``identified/`` or ``truth/`` group."""
    rows = pred.poles
    report = {} if pred.spillover is None else spillover_record(pred.spillover)
    return report | {
        "stable": bool(pred.stable),
        "max_abs_z": float(pred.max_abs_z),
        "gain_margin": float(pred.gain_margin),
        "plant": {"A": pred.plant.A, "B": pred.plant.B, "C": pred.plant.C, "D": pred.plant.D},
        "eigenvalues": np.asarray(pred.eigenvalues, dtype=complex),
        "eigenvalue_kind": np.array(pred.kinds, dtype=str),
        "closed_loop": {
            "kind": np.array([r.kind for r in rows], dtype=str),
            "source": np.array([r.source for r in rows], dtype=int),
            "open_loop_freq_hz": np.array([r.open_loop_freq_hz for r in rows]),
            "open_loop_zeta": np.array([r.open_loop_zeta for r in rows]),
            "s_plane_freq_hz": np.array([r.s_plane_freq_hz for r in rows]),
            "s_plane_zeta": np.array([r.s_plane_zeta for r in rows]),
            "freq_hz": np.array([r.freq_hz for r in rows]),
            "zeta": np.array([r.zeta for r in rows]),
            "undersampled": np.array([r.undersampled for r in rows], dtype=bool),
            "z": np.array([r.z for r in rows], dtype=complex),
        },
    }


def _sweep_record(sweep: FsSweep) -> dict:
    """The sampling-rate study as the ``sweep/`` group."""
    record = {
        "fs": sweep.fs,
        "kind": sweep.kind,
        "open_loop_freq_hz": sweep.open_loop_freq_hz,
        "open_loop_zeta": sweep.open_loop_zeta,
        "freq_hz": sweep.freq_hz,
        "zeta": sweep.zeta,
        "undersampled": sweep.undersampled,
        "max_abs_z": sweep.max_abs_z,
        "gain_margin": sweep.gain_margin,
        "maps": {
            f"map{i}": {
                "fs": m.fs,
                "open_loop": m.open_loop,
                "zeros": m.zeros,
                "filter_poles": m.filter_poles,
                "closed_loop": m.closed_loop,
            }
            for i, m in enumerate(sweep.maps)
        },
    }
    return record


def discretize_record(result: Discretization, sweep: FsSweep | None = None) -> dict:
    """The ``/discretize`` group's content (nested dict for :mod:`ppftool.stagefile`).

    Attributes ``fs, method, prewarp, delay, sign, n_filters``, ``plant`` (``identified`` or
    ``truth``: which prediction the top-level summary reports), ``state_update`` when it is
    ``in-place`` (absent: simultaneous, as every file before the option); subgroups
    ``controller/{A,B,C,D}`` (the bank as it runs, sign not applied),
    ``filters/{target_hz, freq_hz, zeta, gain}``, ``identified/`` and ``truth/`` (each:
    ``plant/{A,B,C,D}`` the ZOH plant, ``closed_loop/`` the pole table, ``eigenvalues``,
    ``stable``, ``max_abs_z``, ``gain_margin``) and ``sweep/`` when given.
    """
    s = result.settings
    c = result.controller
    record = {
        "fs": float(s.fs),
        "method": s.method,
        "prewarp": bool(s.prewarp),
        "delay": float(s.delay),
        "sign": int(result.sign),
        "feedthrough_compensation": float(result.feedthrough_compensation),
        "n_filters": len(result.filters),
        "plant": "identified" if result.identified is not None else "truth",
        "controller": {"A": c.A, "B": c.B, "C": c.C, "D": c.D},
        "filters": {
            key: np.array([getattr(f, key) for f in result.filters], dtype=float)
            for key in ("target_hz", "freq_hz", "zeta", "gain")
        },
    }
    if s.state_update != "simultaneous":  # the default's record stays what it always was
        record["state_update"] = s.state_update
    if result.identified is not None:
        record["identified"] = _prediction_record(result.identified)
    if result.truth is not None:
        record["truth"] = _prediction_record(result.truth)
    if sweep is not None:
        record["sweep"] = _sweep_record(sweep)
    return record


def discretization_from_record(record: dict) -> Discretization:
    """The :class:`Discretization` a ``/discretize`` group stores (:func:`discretize_record`
    read back): its settings, filters, controller and predictions' tables as stored, the blocks
    and the loop matrices rebuilt from them; the whole-band reports are not kept (``None``).

    Examples
    --------
    >>> w = 2 * np.pi * 10.0
    >>> mode = ([[0, 1], [-(w**2), -0.2 * w]], [[0], [w**2]], [[1, 0]], [[0]])
    >>> z = discretize_filters([PpfFilter(10.0, 14.5, 0.15, 0.3)], 1, mode)
    >>> back = discretization_from_record(discretize_record(z))
    >>> bool(np.array_equal(back.controller.A, z.controller.A))
    True
    >>> back.identified.poles == z.identified.poles, back.identified.kinds == z.identified.kinds
    (True, True)
    """
    settings = DiscretizeSettings(
        fs=record["fs"],
        method=record["method"],
        prewarp=record["prewarp"],
        delay=record["delay"],
        state_update=str(record.get("state_update", "simultaneous")),
    )
    filters = filters_from_record(record)
    blocks, _ = settings.filter_bank(filters)
    c = record["controller"]
    controller = System(c["A"], c["B"], c["C"], c["D"], dt=settings.ts)
    sign = int(record["sign"])

    def prediction(group: dict | None) -> LoopPrediction | None:
        if group is None:
            return None
        q = group["plant"]
        plant = System(q["A"], q["B"], q["C"], q["D"], dt=settings.ts)
        table = group["closed_loop"]
        poles = tuple(
            SampledPole(**{k: v[row].item() for k, v in table.items()})
            for row in range(table["kind"].size)
        )
        return LoopPrediction(
            plant=plant,
            loop=causal_loop(plant, controller, sign, control_input=0, disturbance_input=1),
            eigenvalues=group["eigenvalues"],
            kinds=tuple(group["eigenvalue_kind"].tolist()),
            poles=poles,
            max_abs_z=float(group["max_abs_z"]),
            gain_margin=float(group["gain_margin"]),
        )

    return Discretization(
        settings=settings,
        filters=filters,
        sign=sign,
        blocks=blocks,
        controller=controller,
        identified=prediction(record.get("identified")),
        truth=prediction(record.get("truth")),
        # a /discretize written before compensation existed ran the thesis's loop
        feedthrough_compensation=float(record.get("feedthrough_compensation", 0.0)),
    )
