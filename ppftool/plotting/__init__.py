"""The figures of ``ppftool plot``: every stage's figures by kind, drawn from stage files.

Each stage module (:mod:`ppftool.plotting.model`, ``measure``, ``identify``, ``design``,
``discretize``, ``run``) has one function per kind, ``draw_<kind>(sources, options)``: it takes
the :class:`Source` list (the file asked for first, then each ``--overlay`` file, drawn on the
same axes with a legend of their labels) and the :class:`PlotOptions`, and returns a
:class:`matplotlib.figure.Figure`. :data:`KINDS` lists them, the first of each stage its default;
:func:`draw` finds and calls one. Figures are built without pyplot (no backend or global state is
touched); :func:`ppftool.plotting.common.figure_bytes` renders them.
"""

import importlib
from dataclasses import dataclass

from ppftool.errors import ParameterError


@dataclass(frozen=True)
class Source:
    """One stage file to draw: ``label`` (its name as typed, for legends) and ``file`` (a
    :class:`ppftool.stagefile.StageFile`)."""

    label: str
    file: object


@dataclass(frozen=True)
class PlotOptions:
    """What ``plot`` asks of a figure beyond its data.

    Attributes
    ----------
    xlim, ylim : (float, float) or None
        Limits of the figure's main axes (frequency in Hz, time in s, or the z-plane's real
        part; the main quantity's unit for ``ylim``); ``None``: the figure's own.
    title : str or None
        Replaces the figure's title.
    unwrap : bool
        Phase unwrapped (default: wrapped to +-180 degrees).
    window : float or None
        ``run --kind time``: the length, s, of the zoomed views just before the switch-on and
        at the end of the run (settled); ``None``: the figure's choice (a few periods).
    with_model : bool
        ``measure``: overlay ``/model``'s FRF.
    """

    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    title: str | None = None
    unwrap: bool = False
    window: float | None = None
    with_model: bool = False


KINDS = {
    "model": {
        "frf": "magnitude and phase of each input -> sensor, with the mode table",
        "update": "an updated model (ppftool update): measured against nominal and updated FRF, "
        "each mode's frequency error before and after",
    },
    "measure": {"frf": "measured FRF, phase and coherence (--with-model: the model's too)"},
    "identify": {"frf": "measured against identified FRF, poles and zeros, the fit's error"},
    "design": {
        "locus": "each design step's root locus, and the open- and closed-loop FRF",
        "frf": "disturbance -> sensor FRF, open and closed loop, the largest rise marked",
        "spillover": "every mode's peak change and damping, open against closed loop",
    },
    "discretize": {
        "zplane": "sampled closed-loop poles on a z-plane grid, open loop against closed",
        "spillover": "every mode's peak change in the sampled loop",
        "sweep": "damping against the loop rate and z-maps at the swept rates (--sweep-fs)",
    },
    "run": {
        "time": "sensor and control against time: switch-on, envelopes, saturation, zooms",
        "spectrum": "the sensor's spectrum before and after switch-on",
        "frf": "random runs: disturbance -> sensor FRF before and after switch-on",
    },
}
"""Stage -> kind -> what the figure shows; the first kind of each stage is its default."""

MODULE_OF = {("model", "update"): "update"}
"""The module (of ``ppftool.plotting``) drawing a figure that is not its stage module's."""

X_QUANTITY = {"time": "time", "zplane": None}
"""The quantity of a kind's main x axis where it is not a frequency in Hz (``--xlim``'s units
are checked against it): time in s; ``None``, the z-plane's Re z."""


def kinds_help() -> str:
    """The kinds, stage by stage, as ``plot --help`` lists them.

    Examples
    --------
    >>> kinds_help().splitlines()[0]
    'model: frf, update'
    """
    return "\n".join(f"{stage}: {', '.join(kinds)}" for stage, kinds in KINDS.items())


#: Kinds drawn only from an optional part of their stage's group: (stage, kind) -> that part.
OPTIONAL_PARTS = {("model", "update"): "update", ("discretize", "sweep"): "sweep"}


def drawable(groups: dict) -> dict[str, list[str]]:
    """The kinds each stage group of a file can draw (``groups``: stage -> group, as a stage
    file holds them): :data:`KINDS`, less those whose optional part the group lacks.

    Examples
    --------
    >>> drawable({"model": {}, "discretize": {"sweep": {}}})
    {'model': ['frf'], 'discretize': ['zplane', 'spillover', 'sweep']}
    """
    return {
        stage: [
            kind
            for kind in KINDS[stage]
            if (stage, kind) not in OPTIONAL_PARTS or OPTIONAL_PARTS[stage, kind] in group
        ]
        for stage, group in groups.items()
        if stage in KINDS
    }


def resolve(stages: list[str], kind: str | None, kinds: dict | None = None) -> tuple[str, str]:
    """The stage and kind to draw for a file holding ``stages`` (pipeline order): the last
    stage's default kind, or the last stage that has ``kind``; ``kinds`` (:func:`drawable`),
    what each stage of this file can draw, is what an unknown ``kind``'s error lists (default:
    :data:`KINDS`).

    Raises
    ------
    ParameterError
        On ``kind`` when no stage of the file has it (naming the kinds it has).

    Examples
    --------
    >>> resolve(["model", "measure"], None)
    ('measure', 'frf')
    >>> resolve(["model", "design", "discretize", "run"], "zplane")
    ('discretize', 'zplane')
    """
    if not stages:
        raise ParameterError("kind", "the file holds no ppftool stage to plot")
    if kind is None:
        return stages[-1], next(iter(KINDS[stages[-1]]))
    for stage in reversed(stages):
        if kind in KINDS[stage]:  # a missing optional part: the figure names what makes it
            return stage, kind
    kinds = kinds or {stage: list(KINDS[stage]) for stage in stages}
    held = "; ".join(f"/{s}: {', '.join(kinds[s])}" for s in stages)
    raise ParameterError("kind", f"no stage of the file draws {kind!r}; it can draw {held}")


def draw(sources: list[Source], stage: str, kind: str, options: PlotOptions):
    """The figure ``kind`` of ``stage``, for ``sources`` (the first the file asked for)."""
    from ppftool.plotting.common import layout_warnings_ignored

    module = importlib.import_module(f"ppftool.plotting.{MODULE_OF.get((stage, kind), stage)}")
    with layout_warnings_ignored():
        return getattr(module, f"draw_{kind}")(sources, options)
