"""The checks every figure of ``ppftool plot`` passes, over every kind of every stage (#19).

Each figure is drawn from small stage files made once, in-process, and must:

- render as png and as svg;
- label both axes of every axes that draws data (``fig.axes``; a table's axes, with its axis
  off, draws none), each label with its unit, by this rule: a line of it ends in ``, UNIT`` or
  ``(UNIT)`` (at most 20 characters: ``frequency, Hz``, ``magnitude, dB (V/V)``, ``coherence
  (0 to 1)``), or it names a dimensionless quantity: a coordinate of the complex plane
  (``Re ...``, ``Im ...``), a damping ratio or a coherence. An axes whose x tick labels are
  hidden under another of its column (``sharex``) takes that one's x label, and likewise for y
  along a row;
- show every labelled line (a label not starting with ``_``) in its axes' legend or the
  figure's;
- keep every legend's box off the data: of the data points drawn (line vertices and
  collection offsets, in display coordinates after a draw, of every axes of the figure, each
  where its axes shows it) at most 5 % of its own axes' points fall inside the box;
- with one ``--overlay``: name both files in a legend; give every labelled data line (a
  ``Line2D`` or a bar container) naming the first file a twin, in the same axes, naming the
  overlay file instead (one line per file); and draw more data artists than with one file
  (a legend of proxy artists names the files without labelling the data).
"""

import importlib
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from helpers import SMALL_LOOP, run_commands

from ppftool.plotting import KINDS, PlotOptions, Source, draw
from ppftool.plotting.common import figure_bytes
from ppftool.stagefile import read_stage_file

PIPELINE = (
    *SMALL_LOOP,
    ("measure", "m.h5", "--duration", "20", "--nperseg", "8192", "-q", "-o", "frf.h5"),
    ("identify", "frf.h5", "-q", "-o", "id.h5"),
    ("update", "id.h5", "--fit", "youngs/density", "-q", "-o", "up.h5"),
    ("discretize", "d.h5", "--fs", "2500", "--sweep-fs", "1000:5000:3", "-o", "zs.h5"),
    ("run", "zs.h5", "--disturbance", "random:0.3", "--duration", "4", "--seed", "3", "-q",
     "-o", "rr.h5"),
)  # fmt: skip
"""Small stage files: a four-mode beam, its measurement and identification, a one-filter
design, its loop at 2500 Hz with a sweep, and a random run (which has the FRF figure too); the
model updated to the identification (up.h5)."""

FILE_OF = {
    "model": "m.h5",
    "measure": "frf.h5",
    "identify": "id.h5",
    "design": "d.h5",
    "discretize": "zs.h5",
    "run": "rr.h5",
}
"""The stage file each stage's figures are drawn from."""

KIND_FILE = {("model", "update"): "up.h5"}
"""The stage file a figure is drawn from where it is not its stage's (:data:`FILE_OF`)."""

MAX_COVERED = 0.05
"""The share of its axes' data points a legend's box may cover."""

UNIT = re.compile(
    r"(,\s*[^,\n]{1,20}|\([^()\n]{1,20}\))\s*$|^(Re |Im |damping ratio|coherence)", re.M
)
"""A label with its unit, or a dimensionless quantity's (the rule above), on any of its lines."""


CASES = [
    pytest.param(stage, kind, id=f"{stage}-{kind}")
    for stage, kinds in KINDS.items()
    for kind in kinds
]


@pytest.fixture(scope="module")
def stage_files(tmp_path_factory):
    """Stage (or (stage, kind), :data:`KIND_FILE`) -> its small stage file, read."""
    folder = tmp_path_factory.mktemp("figures")
    run_commands(folder, *PIPELINE)
    return {
        key: read_stage_file(str(folder / name)) for key, name in {**FILE_OF, **KIND_FILE}.items()
    }


_drawn = {}


def _figure(stage_files, stage, kind, labels=("first.h5",)):
    """The figure, drawn once per module (the checks only read it) and laid out as rendered."""
    key = (id(stage_files), stage, kind, labels)
    if key not in _drawn:
        file = stage_files.get((stage, kind), stage_files[stage])
        sources = [Source(label, file) for label in labels]
        fig = draw(sources, stage, kind, PlotOptions())
        fig.draw_without_rendering()  # the layout and every legend's place as rendered
        _drawn[key] = fig
    return _drawn[key]


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.axison and (ax.get_lines() or ax.collections)]


def _labelled(ax, artists=None) -> list[str]:
    """The labels of ``artists`` (default: every line, collection, patch and container of
    ``ax``) that a legend should show."""
    if artists is None:
        artists = [*ax.get_lines(), *ax.collections, *ax.patches, *ax.containers]
    return [a.get_label() for a in artists if a.get_label() and not a.get_label().startswith("_")]


def _data_artists(fig) -> int:
    """How many data lines (of more than two points), collections and bar containers the
    figure's axes draw."""
    return sum(
        sum(len(line.get_xydata()) > 2 for line in ax.get_lines())
        + len(ax.collections)
        + len(ax.containers)
        for ax in fig.axes
    )


def _points(ax) -> np.ndarray:
    """The data points ``ax`` shows, in display coordinates (those outside it are clipped)."""
    drawn = [line.get_transform().transform(line.get_xydata()) for line in ax.get_lines()]
    drawn += [c.get_offset_transform().transform(c.get_offsets()) for c in ax.collections]
    xy = np.concatenate([d.reshape(-1, 2) for d in drawn]) if drawn else np.empty((0, 2))
    xy = xy[np.isfinite(xy).all(axis=1)]
    return xy[_inside(xy, ax.get_window_extent())]


def _inside(xy, box) -> np.ndarray:
    return (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)


def _label_of(ax, axis: str) -> str:
    """The axes' ``axis`` label, or that of the axes it shares it with when its own tick labels
    are hidden (the lower axes of a column for x, the first of a row for y)."""
    own = ax.get_xlabel() if axis == "x" else ax.get_ylabel()
    if own:
        return own
    ticks = ax.get_xticklabels() if axis == "x" else ax.get_yticklabels()
    if any(t.get_visible() and t.get_text() for t in ticks):
        return own
    shared = ax.get_shared_x_axes() if axis == "x" else ax.get_shared_y_axes()
    for other in shared.get_siblings(ax):
        label = other.get_xlabel() if axis == "x" else other.get_ylabel()
        if other is not ax and label:
            return label
    return own


@pytest.mark.parametrize("stage, kind", CASES)
def test_every_figure_renders_as_png_and_svg(stage_files, stage, kind):
    fig = _figure(stage_files, stage, kind)
    assert figure_bytes(fig, "png").startswith(b"\x89PNG")
    assert figure_bytes(fig, "svg").lstrip().startswith(b"<?xml")


@pytest.mark.parametrize("stage, kind", CASES)
def test_every_axes_with_data_labels_both_axes_with_a_unit(stage_files, stage, kind):
    fig = _figure(stage_files, stage, kind)
    assert _data_axes(fig), "the figure draws nothing"
    for n, ax in enumerate(_data_axes(fig)):
        for axis in ("x", "y"):
            label = _label_of(ax, axis)
            assert UNIT.search(label), f"axes {n} ({ax.get_title()!r}): {axis} label {label!r}"


@pytest.mark.parametrize("stage, kind", CASES)
def test_every_labelled_line_is_in_a_legend(stage_files, stage, kind):
    fig = _figure(stage_files, stage, kind)
    in_figure = {t.get_text() for legend in fig.legends for t in legend.get_texts()}
    for n, ax in enumerate(fig.axes):
        legend = ax.get_legend()
        shown = in_figure | {t.get_text() for t in (legend.get_texts() if legend else ())}
        missing = set(_labelled(ax)) - shown
        assert not missing, f"axes {n} ({ax.get_title()!r}): not in a legend: {sorted(missing)}"


@pytest.mark.parametrize("stage, kind", CASES)
def test_no_legend_covers_more_than_five_percent_of_the_data(stage_files, stage, kind):
    fig = _figure(stage_files, stage, kind)
    shown = {ax: _points(ax) for ax in fig.axes}
    owned = [(ax.get_legend(), shown[ax]) for ax in fig.axes if ax.get_legend() is not None]
    everything = np.concatenate([*shown.values(), np.empty((0, 2))])
    owned += [(legend, everything) for legend in fig.legends]
    for legend, own in owned:
        box = legend.get_window_extent()
        covered = sum(int(np.count_nonzero(_inside(xy, box))) for xy in shown.values())
        names = [t.get_text() for t in legend.get_texts()]
        assert covered <= MAX_COVERED * max(len(own), 1), (
            f"the legend {names} covers {covered} of {len(own)} data points"
        )


@pytest.mark.parametrize("stage, kind", CASES)
def test_an_overlay_gives_every_line_of_the_first_file_a_twin(stage_files, stage, kind):
    fig = _figure(stage_files, stage, kind, labels=("first.h5", "second.h5"))
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
    shown = " ".join(t.get_text() for legend in legends for t in legend.get_texts())
    assert "first.h5" in shown and "second.h5" in shown, f"the legends show {shown!r}"
    for n, ax in enumerate(fig.axes):
        labels = _labelled(ax, [*ax.get_lines(), *ax.containers])
        twins = [label.replace("first.h5", "second.h5") for label in labels if "first.h5" in label]
        overlaid = [label for label in labels if "second.h5" in label]
        assert Counter(twins) == Counter(overlaid), f"axes {n} ({ax.get_title()!r}): {labels}"
    assert _data_artists(fig) > _data_artists(_figure(stage_files, stage, kind))


def test_importing_and_drawing_leave_the_backend_and_pyplot_alone(stage_files, tmp_path):
    # a fresh interpreter on a non-default backend, as a notebook on its own backend
    code = (
        "import sys\n"
        "import matplotlib; matplotlib.use('svg')\n"
        "import matplotlib.pyplot as plt\n"
        "from ppftool import plotting\n"
        "from ppftool.plotting.common import figure_bytes\n"
        "from ppftool.stagefile import read_stage_file\n"
        "sources = [plotting.Source('m.h5', read_stage_file(sys.argv[1]))]\n"
        "fig = plotting.draw(sources, 'model', 'frf', plotting.PlotOptions())\n"
        "data = figure_bytes(fig, 'png')\n"
        "print(matplotlib.get_backend(), plt.get_fignums(), data[:4] == b'\\x89PNG')\n"
    )
    model_file = tmp_path / "m.h5"
    model_file.write_bytes(Path(stage_files["model"].name).read_bytes())
    result = subprocess.run(
        [sys.executable, "-c", code, str(model_file)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["svg", "[]", "True"]


def test_no_module_of_the_package_selects_a_backend_or_uses_pyplot():
    package = Path(importlib.import_module("ppftool").__file__).parent
    for path in package.rglob("*.py"):
        source = path.read_text()
        assert "matplotlib.use(" not in source, path
        assert (
            "import matplotlib.pyplot" not in source
            and "from matplotlib import pyplot" not in source
        ), path


@pytest.mark.parametrize("fmt, magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_figure_bytes_renders_every_format(stage_files, fmt, magic):
    fig = _figure(stage_files, "model", "frf")
    assert figure_bytes(fig, fmt).startswith(magic)


def test_the_unit_rule_takes_units_and_refuses_bare_quantities():
    for label in ("frequency, Hz", "time, s", "magnitude, dB (V/V)", "Re z", "Im z",
                  "coherence (0 to 1)", "phase, deg (unwrapped)", "sensor, V",
                  "fit error, dB\n20 log10 |H_fit / H|", "damping ratio ζ"):  # fmt: skip
        assert UNIT.search(label), label
    for label in ("frequency", "", "phase", "magnitude dB", "Rez", "damping, open and closed "
                  "loop against the rate", "gain\nmeasured against the model"):  # fmt: skip
        assert not UNIT.search(label), label
