"""The stage groups' schema (``ppftool.stage_schema``), checked on every read: a damaged or
foreign file is one ``Error: FILE: /group/item: ...`` line and exit 1 for every command that reads
it, never a traceback or an internal error; and a fuzz of random damage to a valid file."""

import copy
import shutil

import h5py
import hypothesis
import numpy as np
import pytest
from helpers import run_cli

from ppftool.errors import PpfError, StageFileError
from ppftool.stage_schema import check_stage_file
from ppftool.stagefile import parse_stage_bytes, read_stage_file, stage_file_bytes


@pytest.fixture(scope="session")
def full_file(tmp_path_factory):
    """A small beam (six modes, a 20 s measurement with its time records) through every stage:
    one file holding /model .. /run."""
    folder = tmp_path_factory.mktemp("schema")
    steps = [
        ("model", "--modes", 6),
        ("measure", "-", "--duration", 20, "--nperseg", 4096, "--save-time"),
        ("identify", "-"),
        ("design", "-", "--target", 33),
        ("discretize", "-"),
        ("run", "-", "--disturbance", "sine:33.2:0.3", "--duration", 1, "--t-on", 0.5),
    ]
    data = None
    for step in steps:
        result = run_cli(*step, stdin=data)
        assert result.returncode == 0, result.stderr
        data = result.stdout
    path = folder / "full.h5"
    path.write_bytes(data)
    return path


def _delete(path):
    def damage(h5):
        group, _, name = path.rpartition("/")
        if name in h5[group]:
            del h5[group][name]
        else:
            del h5[group].attrs[name]

    return damage


def _replace(path, value):
    def damage(h5):
        group, _, name = path.rpartition("/")
        del h5[group][name]
        h5[group][name] = value

    return damage


def _set_attr(path, value):
    def damage(h5):
        group, _, name = path.rpartition("/")
        h5[group].attrs[name] = value

    return damage


def _nan_at(path, index):
    def damage(h5):
        values = h5[path][()]
        values[index] = np.nan
        _replace(path, values)(h5)

    return damage


def _model_as_dataset(h5):
    del h5["model"]
    h5["model"] = np.arange(3.0)


def _model_of_random_datasets(h5):
    del h5["model"]
    group = h5.create_group("model")
    group["x"], group["junk"] = np.ones(4), np.array([b"a", b"b"])


_RUN = ("run", "--disturbance", "sine:33.2:0.3", "--duration", "0.5", "--t-on", "0.2")

DAMAGES = {
    # (damage, what the message names, the commands that must fail: None for every reader)
    # a hand-built group may lack items: the command that needs one names it (show needs no A)
    "no /model/A": (
        _delete("model/A"),
        "needs /model/A, which",
        [("measure",), ("design", "--plant", "model", "--target", "33"), _RUN],
    ),
    "no /model/freq_hz": (_delete("model/freq_hz"), "/model/freq_hz, which", [("show",), _RUN]),
    "no /measure/coherence": (
        _delete("measure/coherence"),
        "/measure/coherence, which",
        [("show",), ("identify",)],
    ),
    # the rest is caught on read, for every command
    "no /measure@fs": (_delete("measure/fs"), "/measure/fs: missing"),
    "no /identify/B": (
        _delete("identify/B"),
        "needs /identify/B, which",
        [("design", "--target", "33")],
    ),
    "no /design/filters": (_delete("design/filters"), "/design/filters: missing"),
    "no /discretize/controller": (_delete("discretize/controller"), "/discretize/controller"),
    "no /discretize@fs": (_delete("discretize/fs"), "/discretize/fs: missing"),
    "NaN in /model/A": (_nan_at("model/A", (1, 0)), "/model/A: holds NaN"),
    "NaN in /design/filters/gain": (_nan_at("design/filters/gain", 0), "/design/filters/gain"),
    "string /model/A": (_replace("model/A", np.array([b"x"] * 3)), "/model/A: a dataset of str"),
    "/model a dataset": (_model_as_dataset, "/model: a dataset, expected a group"),
    "/model of random datasets": (_model_of_random_datasets, "/model/"),
    "parameters not JSON": (_set_attr("design/parameters", "{oops"), "/design/parameters: not"),
    "command a number": (_set_attr("discretize/command", 5), "/discretize/command: int"),
    "A not square": (_replace("model/A", np.eye(12)[:, :11]), "/model/A: shape (12, 11)"),
    "B rows": (_replace("model/B", np.ones((11, 2))), "/model/B: shape (11, 2)"),
    "C with 2 rows": (_replace("model/C", np.ones((2, 12))), "/model/C: shape (2, 12)"),
    "H shorter": (_replace("measure/H", np.ones(5, complex)), "/measure/H: shape (5,)"),
    "H real": (_replace("measure/H", np.ones(2048)), "/measure/H: a dataset of real"),
    "controller B rows": (
        _replace("discretize/controller/B", np.ones((3, 1))),
        "/discretize/controller/B: shape (3, 1)",
    ),
    "design sign 0": (_set_attr("design/sign", 0), "/design/sign: must be +1 or -1"),
    "filters of two lengths": (
        _replace("design/filters/zeta", np.ones(2) * 0.1),
        "/design/filters/zeta: shape (2,)",
    ),
    "/run/t without y": (_delete("run/y"), "/run/y: missing, and /run/t needs it"),
    "/run/sines a dataset": (_replace("run/sines", np.ones(3)), "/run/sines: a dataset"),
}
TEXT_TOO = ("/model a dataset", "no /design/filters", "/run/t without y")
"""The rows also shown as text (``show``, not only ``show --json``)."""

COMMANDS = {
    # the commands that read each group besides show: the command and its options
    "model": [
        ("measure",),
        ("design", "--plant", "model", "--target", "33"),
        _RUN,
        ("export", "--what", "model"),
    ],
    "measure": [("identify",), ("export", "--what", "frf"), ("export", "--what", "records")],
    "identify": [
        ("design", "--target", "33"),
        (*_RUN, "--plant", "identified"),
        ("export", "--what", "identified"),
    ],
    "design": [("discretize",), ("plot",)],
    "discretize": [_RUN, ("export", "--what", "controller")],
    "run": [("plot",), ("export", "--what", "run")],
}
SUFFIX = {"plot": ".png", "export": ".csv"}


def _argv(command, source, out):
    name, *options = command
    return [name, source, *options, "-o", out]


@pytest.mark.parametrize("case", DAMAGES)
def test_a_damaged_file_is_one_line_naming_the_file_and_the_item(case, full_file, tmp_path):
    damage, fragment, *named = DAMAGES[case]
    source = tmp_path / "damaged.h5"
    shutil.copy(full_file, source)
    with h5py.File(source, "r+") as h5:
        damage(h5)
    group = fragment.split("/")[1].split(":")[0]
    shown = ("show",) if case in TEXT_TOO else ("show", "--json")
    commands = named[0] if named else [shown, *COMMANDS[group]]
    for command in commands:
        out = tmp_path / f"out{SUFFIX.get(command[0], '.h5')}"
        argv = [command[0], source, *command[1:]]
        if command[0] != "show":
            argv = _argv(command, source, out)
        result = run_cli(*argv)
        err = result.stderr.decode()
        assert result.returncode == 1, (command, err)
        assert err.startswith("Error: ") and err.count("\n") == 1, (command, err)
        assert str(source) in err and fragment in err, (command, err)
        assert "internal error" not in err and "Traceback" not in err
        assert not out.exists() and result.stdout == b""


def test_the_valid_file_passes_and_the_check_is_cheap(full_file):
    import time

    stage_file = read_stage_file(str(full_file))
    start = time.process_time()
    for _ in range(10):
        check_stage_file(stage_file)
    assert stage_file.stages == ["model", "measure", "identify", "design", "discretize", "run"]
    assert (time.process_time() - start) / 10 < 0.05  # generous: about 2 ms on the bench


def test_an_import_is_checked_before_it_is_written(tmp_path):
    from ppftool.exchange.provenance import Imported

    record = {"freq_hz": np.array([1.0, 2.0]), "H": np.ones(3, complex), "coherence": np.ones(2)}
    with pytest.raises(StageFileError, match=r"f.csv: /measure/H: shape \(3,\)"):
        Imported("measure", {**record, "source_file": "f.csv"}, {})


# --------------------------------------------------------------------------------------------
# the fuzz: random damage to a valid file never ends in anything but success or a PpfError

st = hypothesis.strategies


def _paths(record, prefix=""):
    for key, value in record.items():
        yield f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _paths(value, f"{prefix}{key}/")


JUNK = [
    np.array([np.nan, 1.0]),
    np.array(["a", "b"]),
    np.zeros((3, 3, 2)),
    np.zeros(0),
    np.array(7),
    np.array([True, False]),
    np.ones(4, complex),
    "junk",
    "{not json",
    -1,
    0,
    2.5,
    float("nan"),
    ["x", "y"],
    [1.0, 2.0],
    None,
    {"x": np.ones(2)},
]


def _damaged(groups, data):
    groups = copy.deepcopy(groups)
    stage = data.draw(st.sampled_from(sorted(groups)))
    path = data.draw(st.sampled_from(sorted(_paths(groups[stage]))))
    parent = groups[stage]
    *folders, name = path.split("/")
    for folder in folders:
        parent = parent[folder]
    action = data.draw(st.sampled_from(["delete", "junk", "nan", "shape", "dtype"]))
    value = parent[name]
    if action == "delete":
        del parent[name]
    elif action == "junk" or not isinstance(value, np.ndarray):
        parent[name] = data.draw(st.sampled_from(JUNK))
    elif action == "nan" and value.dtype.kind in "fc" and value.size:
        value = value.copy()
        value.flat[data.draw(st.integers(0, value.size - 1))] = np.nan
        parent[name] = value
    elif action == "shape" and value.size:
        parent[name] = value.ravel()[: data.draw(st.integers(0, value.size - 1))]
    else:
        kind = data.draw(st.sampled_from(["int64", "float64", "complex128", "bool", "str"]))
        parent[name] = value.real.astype(kind) if value.dtype.kind != "U" else np.ones(2)
    return groups


@pytest.fixture(scope="module")
def fuzz_source(full_file):
    source = read_stage_file(str(full_file))
    time = source.groups["measure"]["time"]  # shorter records: each example copies them
    time["x"], time["y"] = time["x"][:500], time["y"][:500]
    return source


@hypothesis.settings(max_examples=60, deadline=None, derandomize=True)
@hypothesis.given(data=st.data())
def test_random_damage_reads_and_shows_or_is_a_ppftool_error(fuzz_source, data):
    from ppftool.summary import render_text, summarize, to_json

    damaged = copy.copy(fuzz_source)
    damaged.groups = _damaged(fuzz_source.groups, data)
    try:  # what show and show --json do, without the command line's start
        stage_file = parse_stage_bytes(stage_file_bytes(damaged), "fuzz.h5")
        to_json(summarize(stage_file))
        render_text(stage_file)
    except PpfError:
        pass


@hypothesis.settings(max_examples=20, deadline=None, derandomize=True)
@hypothesis.given(data=st.data(), command=st.sampled_from(["design", "discretize", "run"]))
def test_random_damage_never_breaks_design_discretize_or_run(fuzz_source, data, command):
    damaged = copy.copy(fuzz_source)
    damaged.groups = _damaged(fuzz_source.groups, data)
    options = {
        "design": ("--target", "33"),
        "discretize": (),
        "run": ("--disturbance", "sine:33.2:0.3", "--duration", "0.3", "--t-on", "0.1"),
    }[command]
    result = run_cli(command, "-", *options, "-o", "-", stdin=stage_file_bytes(damaged))
    err = result.stderr.decode()
    assert "internal error" not in err and "Traceback" not in err, err
    assert result.returncode in (0, 1, 4), err
