"""Bad input, table-driven (issue 15): every row a command line a careless user or script could
type, run in-process, and each must end the way docs/CLI.md promises: its exit status, exactly
one ``Error: ...`` line on stderr naming the bad value or option (or the file and the item), no
traceback, no "internal error", and nothing written or lost: the folder holds afterwards what it
held before (an existing output among it, byte for byte).

The rows' files come from one small pipeline (six modes, a short measure) built once; a row that
needs a damaged file or another tool's file makes it in its own folder.
"""

import os
import shutil
from pathlib import Path
from typing import NamedTuple

import h5py
import numpy as np
import pytest
from helpers import run_cli

pytestmark = pytest.mark.xdist_group("hostile_inputs")

PRECIOUS = b"an existing output the user keeps\n"


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    """model (6 modes) -> measure (60 s) -> identify -> design (model plant, 33 Hz) ->
    discretize (2500 Hz) -> run (2 s sine), as files."""
    folder = tmp_path_factory.mktemp("hostile_pipeline")
    steps = [
        ("m", ["model", "--modes", "6"]),
        ("me", ["measure", "{m}", "--duration", "60", "--nperseg", "16384"]),
        ("i", ["identify", "{me}"]),
        ("d", ["design", "{i}", "--plant", "model", "--target", "33"]),
        ("z", ["discretize", "{d}", "--fs", "2500"]),
        ("r", ["run", "{z}", "--disturbance", "sine:33.2:0.3", "--duration", "2", "--t-on", "1"]),
    ]
    files = {}
    for name, argv in steps:
        path = folder / f"{name}.h5"
        result = run_cli(*[a.format(**files) for a in argv], "-q", "-o", path)
        assert result.returncode == 0, (argv, result.stderr.decode())
        files[name] = str(path)
    return files


# --- what a row's setup makes in its folder -------------------------------------------------


def _copy(pipeline, folder, stage):
    target = folder / "bad.h5"
    shutil.copy(pipeline[stage], target)
    return target


def delete(stage, item):
    """The stage file of ``stage`` with ``item`` (a dataset, group or ``group@attribute``) gone."""

    def make(pipeline, folder):
        with h5py.File(_copy(pipeline, folder, stage), "r+") as h5:
            path, _, attribute = item.partition("@")
            if attribute:
                del h5[path].attrs[attribute]
            else:
                del h5[path]

    return make


def replace(stage, item, value):
    """The stage file of ``stage`` with the dataset ``item`` holding ``value`` instead."""

    def make(pipeline, folder):
        with h5py.File(_copy(pipeline, folder, stage), "r+") as h5:
            new = value(h5) if callable(value) else value
            del h5[item]
            h5[item] = new

    return make


def with_nan(stage, item):
    """The stage file of ``stage`` with one NaN in the dataset ``item``."""

    def make(pipeline, folder):
        with h5py.File(_copy(pipeline, folder, stage), "r+") as h5:
            data = h5[item][()]
            data.flat[0] = np.nan
            h5[item][...] = data

    return make


def root_attribute(stage, name, value):
    def make(pipeline, folder):
        with h5py.File(_copy(pipeline, folder, stage), "r+") as h5:
            h5.attrs[name] = value

    return make


def group_attribute(stage, group, name, value):
    def make(pipeline, folder):
        with h5py.File(_copy(pipeline, folder, stage), "r+") as h5:
            h5[group].attrs[name] = value

    return make


def junk_model(pipeline, folder):
    """A file that says it is a ppftool stage file, whose /model is a dataset."""
    with h5py.File(folder / "bad.h5", "w") as h5:
        h5.attrs["format"], h5.attrs["schema_version"] = "ppftool", 1
        h5["model"] = np.arange(4.0)


def junk_groups(pipeline, folder):
    """A ppftool-labelled file whose groups hold random datasets under the stages' names."""
    rng = np.random.default_rng(15)
    with h5py.File(folder / "bad.h5", "w") as h5:
        h5.attrs["format"], h5.attrs["schema_version"] = "ppftool", 1
        for stage in ("model", "measure", "identify", "design", "discretize"):
            group = h5.create_group(stage)
            group["A"] = rng.normal(size=(3, 2))
            group["freq_hz"] = "not numbers"
            group.attrs["parameters"] = "{not json"


def no_stage(pipeline, folder):
    with h5py.File(folder / "bad.h5", "w") as h5:
        h5.attrs["format"], h5.attrs["schema_version"] = "ppftool", 1


def truncated(pipeline, folder):
    data = Path(pipeline["m"]).read_bytes()
    (folder / "bad.h5").write_bytes(data[: len(data) // 2])


def text(name, content):
    def make(pipeline, folder):
        (folder / name).write_text(content)

    return make


def folder_named(name):
    def make(pipeline, folder):
        (folder / name).mkdir()

    return make


def toml(content):
    return text("c.toml", content)


def both(*makers):
    def make(pipeline, folder):
        for maker in makers:
            maker(pipeline, folder)

    return make


# --- the table ------------------------------------------------------------------------------


class Row(NamedTuple):
    id: str
    argv: list
    status: int
    names: tuple  # each must appear in the error line
    setup: object = None


def row(id, argv, status, *names, setup=None):
    return Row(id, argv.split() if isinstance(argv, str) else argv, status, names, setup)


ROWS = [
    # model: option values
    row("model-modes-float", "model --modes 2.5 -o out.h5", 2, "--modes", "2.5"),
    row("model-modes-zero", "model --modes 0 -o out.h5", 2, "--modes", "0"),
    row("model-modes-negative", "model --modes -3 -o out.h5", 2, "--modes", "-3"),
    row("model-modes-huge", "model --modes 2000 -o out.h5", 2, "--modes", "2000"),
    row("model-modes-word", "model --modes many -o out.h5", 2, "--modes", "many"),
    row("model-length-negative", "model --length -1 -o out.h5", 2, "--length"),
    row("model-length-huge", "model --length 1e30 -o out.h5", 2, "--length"),
    row("model-length-nan", "model --length nan -o out.h5", 2, "--length", "nan"),
    row("model-length-inf", "model --length inf -o out.h5", 2, "--length", "inf"),
    row("model-length-bad-unit", "model --length 3parsecs -o out.h5", 2, "--length", "3parsecs"),
    row("model-thickness-tiny", "model --thickness 1e-300 -o out.h5", 2, "--thickness", "1e-300"),
    row("model-youngs-word", "model --youngs abc -o out.h5", 2, "--youngs", "abc"),
    row("model-density-zero", "model --density 0 -o out.h5", 2, "--density"),
    row("model-zeta-negative", "model --zeta -0.1 -o out.h5", 2, "--zeta"),
    row("model-stiffness-negative", "model --support-stiffness -5 -o out.h5", 2,
        "--support-stiffness"),
    row("model-actuator-off-beam", "model --actuator-at 5 -o out.h5", 2, "--actuator-at"),
    row("model-sensor-negative", "model --sensor-at -0.1 -o out.h5", 2, "--sensor-at"),
    row("model-unknown-option", "model --frobnicate 3 -o out.h5", 2, "--frobnicate"),
    row("model-quiet-verbose", "model --quiet --verbose -o out.h5", 2, "--quiet"),
    # model: config files
    row("config-folder", "model --config adir -o out.h5", 2, "--config", "adir",
        setup=folder_named("adir")),
    row("config-missing", "model --config nothere.toml -o out.h5", 2, "--config", "nothere.toml"),
    row("config-not-toml", "model --config c.toml -o out.h5", 2, "--config", "c.toml",
        setup=toml("modes = = 3\n")),
    row("config-modes-float", "model --config c.toml -o out.h5", 2, "c.toml", "modes", "2.5",
        setup=toml("[model]\nmodes = 2.5\n")),
    row("config-modes-bool", "model --config c.toml -o out.h5", 2, "c.toml", "modes",
        setup=toml("[model]\nmodes = true\n")),
    row("config-youngs-bool", "model --config c.toml -o out.h5", 2, "c.toml", "youngs",
        setup=toml("[model]\nyoungs = true\n")),
    row("config-modes-whole-float", "model --config c.toml -o out.h5", 2, "c.toml", "modes",
        setup=toml("[model]\nmodes = 6.0\n")),
    row("config-length-list", "model --config c.toml -o out.h5", 2, "c.toml", "length",
        setup=toml("[model]\nlength = [1, 2]\n")),
    row("config-unknown-key", "model --config c.toml -o out.h5", 2, "c.toml", "colour",
        setup=toml("[model]\ncolour = 'red'\n")),
    row("config-table-not-table", "model --config c.toml -o out.h5", 2, "c.toml", "[model]",
        setup=toml("model = 3\n[design]\nfs = 2500\n")),
    row("config-misspelt-table", "model --config c.toml -o out.h5", 2, "c.toml", "[modle]",
        setup=toml("[modle]\nmodes = 3\n")),
    row("config-key-twice", "model --config c.toml -o out.h5", 2, "c.toml", "set twice",
        setup=toml("[model]\nactuator-at = '6in'\nactuator_at = '7in'\n")),
    row("config-no-table-bad-value", "model --config c.toml -o out.h5", 2, "c.toml", "modes",
        setup=toml("modes = 2.5\n")),
    # model: output paths
    row("output-folder", "model -o adir", 1, "adir", setup=folder_named("adir")),
    row("output-empty-name", ["model", "-o", ""], 2, "--output"),
    row("output-missing-folder", "model -o nothere/out.h5", 1, "nothere/out.h5"),
    row("output-under-a-file", "model -o out.h5/x.h5", 1, "out.h5/x.h5"),
    row("output-unwritable-folder", "model -o /proc/out.h5", 1, "/proc/out.h5"),  # root too
    row("output-name-too-long", ["model", "-o", "x" * 300 + ".h5"], 1, "File name too long"),
    row("output-newline-in-name", ["model", "-o", "no\nfolder/x.h5"], 1, "no\\nfolder"),
    # measure
    row("measure-missing-input", "measure nothere.h5 -o out.h5", 1, "nothere.h5"),
    row("measure-empty-stdin", "measure - -o out.h5", 1, "stdin"),
    row("measure-not-hdf5", "measure bad.h5 -o out.h5", 1, "bad.h5",
        setup=text("bad.h5", "freq,H\n1,2\n")),
    row("measure-truncated", "measure bad.h5 -o out.h5", 1, "bad.h5", setup=truncated),
    row("measure-input-folder", "measure adir -o out.h5", 1, "adir", setup=folder_named("adir")),
    row("measure-no-stage", "measure bad.h5 -o out.h5", 1, "bad.h5", "/model", setup=no_stage),
    row("measure-newer-schema", "measure bad.h5 -o out.h5", 1, "bad.h5", "schema_version",
        setup=root_attribute("m", "schema_version", 99)),
    row("measure-not-ppftool", "measure bad.h5 -o out.h5", 1, "bad.h5",
        setup=root_attribute("m", "format", "other")),
    row("measure-model-A-deleted", "measure bad.h5 -o out.h5", 1, "bad.h5", "/model/A",
        setup=delete("m", "model/A")),
    row("measure-model-A-nan", "measure bad.h5 -o out.h5", 1, "bad.h5", "/model/A",
        setup=with_nan("m", "model/A")),
    row("measure-model-A-string", "measure bad.h5 -o out.h5", 1, "bad.h5", "/model/A",
        setup=replace("m", "model/A", "a string")),
    row("measure-model-A-not-square", "measure bad.h5 -o out.h5", 1, "bad.h5", "/model/A",
        setup=replace("m", "model/A", lambda h5: h5["model/A"][:, :-1])),
    row("show-model-freq-deleted", "show bad.h5 --json", 1, "bad.h5", "/model/freq_hz",
        setup=delete("m", "model/freq_hz")),
    row("run-model-freq-deleted", "run bad.h5 --disturbance sine:33:0.3 -o out.h5", 1, "bad.h5",
        "/model/freq_hz", setup=delete("z", "model/freq_hz")),
    row("measure-model-is-dataset", "measure bad.h5 -o out.h5", 1, "bad.h5", "/model",
        setup=junk_model),
    row("measure-duration-huge", "measure {m} --duration 1e12 -o out.h5", 2, "--duration"),
    row("measure-fs-huge", "measure {m} --fs 1e9 -o out.h5", 2, "--fs"),
    row("measure-duration-negative", "measure {m} --duration -1 -o out.h5", 2, "--duration"),
    row("measure-fs-zero", "measure {m} --fs 0 -o out.h5", 2, "--fs"),
    row("measure-nperseg-float", "measure {m} --nperseg 3.5 -o out.h5", 2, "--nperseg", "3.5"),
    row("measure-window-unknown", "measure {m} --window nosuch -o out.h5", 2, "--window",
        "nosuch"),
    row("measure-estimator-unknown", "measure {m} --estimator H3 -o out.h5", 2, "--estimator",
        "H3"),
    row("measure-excitation-unknown", "measure {m} --excitation noise -o out.h5", 2,
        "--excitation", "noise"),
    row("measure-seed-negative", "measure {m} --seed -1 -o out.h5", 2, "--seed", "-1"),
    row("measure-seed-too-large", "measure {m} --seed 18446744073709551616 -o out.h5", 2,
        "--seed"),
    row("measure-excitation-huge", "measure {m} --excitation-rms 1e308 -o out.h5", 2,
        "--excitation-rms", "1e+308"),
    row("measure-overlap-one", "measure {m} --overlap 1 -o out.h5", 2, "--overlap"),
    # identify
    row("identify-no-measure", "identify {m} -o out.h5", 1, "/measure"),
    row("identify-coherence-deleted", "identify bad.h5 -o out.h5", 1, "bad.h5",
        "/measure/coherence", setup=delete("me", "measure/coherence")),
    row("identify-H-real", "identify bad.h5 -o out.h5", 1, "bad.h5", "/measure/H",
        setup=replace("me", "measure/H", lambda h5: h5["measure/H"][()].real)),
    row("identify-H-short", "identify bad.h5 -o out.h5", 1, "bad.h5", "/measure",
        setup=replace("me", "measure/H", lambda h5: h5["measure/H"][:-3])),
    row("identify-H-nan", "identify bad.h5 -o out.h5", 1, "bad.h5", "/measure/H",
        setup=with_nan("me", "measure/H")),
    row("identify-fs-deleted", "identify bad.h5 -o out.h5", 1, "bad.h5", "fs",
        setup=delete("me", "measure@fs")),
    row("identify-coherence-above-one", "identify bad.h5 -o out.h5", 1, "bad.h5",
        "/measure/coherence", setup=replace("me", "measure/coherence",
                                            lambda h5: h5["measure/coherence"][()] + 0.5)),
    row("identify-band-reversed", "identify {me} --fmin 1000 --fmax 10 -o out.h5", 2, "--fmin"),
    row("identify-fmax-negative", "identify {me} --fmax -5 -o out.h5", 2, "--fmax"),
    row("identify-max-modes-zero", "identify {me} --max-modes 0 -o out.h5", 2, "--max-modes"),
    # design
    row("design-target-word", "design {i} --target abc -o out.h5", 2, "--target", "abc"),
    row("design-target-negative", "design {i} --target -33 -o out.h5", 2, "--target"),
    row("design-gain-huge", "design {i} --plant model --target 33 --gain 1e6 -o out.h5", 2,
        "--gain"),
    row("design-zeta-f-above-one", "design {i} --plant model --target 33 --zeta-f 5 -o out.h5",
        2, "--zeta-f"),
    row("design-zeta-f-zero", "design {i} --plant model --target 33 --zeta-f 0 -o out.h5", 2,
        "--zeta-f"),
    row("design-method-unknown", "design {i} --target 33 --method fast -o out.h5", 2, "--method",
        "fast"),
    row("design-plant-unknown", "design {i} --target 33 --plant other -o out.h5", 2, "--plant",
        "other"),
    row("design-compensation-word", "design {i} --target 33 --feedthrough-compensation abc "
        "-o out.h5", 2, "--feedthrough-compensation", "abc"),
    row("design-margin-negative", "design {i} --plant model --target 33 --min-gain-margin -1 "
        "-o out.h5", 2, "--min-gain-margin"),
    row("design-identify-B-deleted", "design bad.h5 --target 33 -o out.h5", 1, "bad.h5",
        "/identify/B", setup=delete("i", "identify/B")),
    row("design-no-identify", "design {m} --target 33 -o out.h5", 1, "/identify"),
    row("design-junk-groups", "design bad.h5 --target 33 -o out.h5", 1, "bad.h5",
        setup=junk_groups),
    # discretize
    row("discretize-fs-zero", "discretize {d} --fs 0 -o out.h5", 2, "--fs"),
    row("discretize-fs-negative", "discretize {d} --fs -2500 -o out.h5", 2, "--fs"),
    row("discretize-delay-huge", "discretize {d} --delay 1e9 -o out.h5", 2, "--delay"),
    row("discretize-delay-negative", "discretize {d} --delay -1 -o out.h5", 2, "--delay"),
    row("discretize-method-unknown", "discretize {d} --method euler -o out.h5", 2, "--method",
        "euler"),
    row("discretize-sweep-word", "discretize {d} --sweep-fs 1000:5000:abc -o out.h5", 2,
        "--sweep-fs"),
    row("discretize-emit-c-folder", "discretize {d} --emit-c adir -o out.h5", 1, "adir",
        setup=folder_named("adir")),
    row("discretize-emit-c-missing-folder", "discretize {d} --emit-c nothere/f.h -o out.h5", 1,
        "nothere/f.h"),
    row("discretize-emit-c-unwritable", "discretize {d} --emit-c /proc/f.h -o out.h5", 1,
        "/proc/f.h"),
    row("discretize-emit-c-is-output", "discretize {d} --emit-c out.h5 -o out.h5", 2,
        "--emit-c", "--output"),
    row("discretize-filters-deleted", "discretize bad.h5 -o out.h5", 1, "bad.h5",
        "/design/filters", setup=delete("d", "design/filters")),
    row("discretize-gain-nan", "discretize bad.h5 -o out.h5", 1, "bad.h5", "/design/filters/gain",
        setup=with_nan("d", "design/filters/gain")),
    row("discretize-no-design", "discretize {i} -o out.h5", 1, "/design"),
    row("discretize-parameters-not-json", "discretize bad.h5 -o out.h5", 1, "bad.h5",
        "parameters", setup=group_attribute("d", "design", "parameters", "{not json")),
    # run
    row("run-huge-sine", "run {z} --disturbance sine:33:1e7 -o out.h5", 2, "--disturbance"),
    row("run-seed-negative", "run {z} --disturbance sine:33:0.3 --seed -1 -o out.h5", 2,
        "--seed", "-1"),
    row("run-file-empty", "run {z} --disturbance file:empty.csv -o out.h5", 2, "empty.csv",
        setup=text("empty.csv", "")),
    row("run-file-nan", "run {z} --disturbance file:nan.csv -o out.h5", 2, "nan.csv",
        setup=text("nan.csv", "0.1\nnan\n0.2\n")),
    row("run-seed-too-large", "run {z} --disturbance sine:33:0.3 --seed 18446744073709551616 "
        "-o out.h5", 2, "--seed", "18446744073709551616"),
    row("run-oversample-huge", "run {z} --disturbance sine:33:0.3 --oversample 1000000000 "
        "-o out.h5", 2, "--oversample"),
    row("run-random-above-nyquist", "run {z} --disturbance random:0.1:2000 -o out.h5", 2,
        "--disturbance", "2000"),
    row("run-chirp-above-nyquist", "run {z} --disturbance chirp:10:2000:0.1 -o out.h5", 2,
        "--disturbance", "2000"),
    row("run-file-two-columns", "run {z} --disturbance file:two_columns.csv -o out.h5", 2,
        "two_columns.csv", setup=text("two_columns.csv", "0.1,0.2\n0.3,0.4\n")),
    row("run-file-folder", "run {z} --disturbance file:adir -o out.h5", 2, "adir",
        setup=folder_named("adir")),
    row("run-noise-huge", "run {z} --disturbance sine:33:0.3 --noise 1e308 -o out.h5", 2,
        "--noise"),
    row("run-file-missing", "run {z} --disturbance file:nothere.csv -o out.h5", 2, "nothere.csv"),
    row("run-file-short", "run {z} --disturbance file:two.csv -o out.h5", 2, "two.csv",
        setup=text("two.csv", "0.1\n0.2\n")),
    row("run-file-words", "run {z} --disturbance file:words.csv -o out.h5", 2, "words.csv",
        setup=text("words.csv", "a\nb\n")),
    row("run-sine-above-nyquist", "run {z} --disturbance sine:2000:0.3 -o out.h5", 2,
        "--disturbance", "2000"),
    row("run-disturbance-kind", "run {z} --disturbance noise:1 -o out.h5", 2, "--disturbance",
        "noise"),
    row("run-sine-word", "run {z} --disturbance sine:abc:1 -o out.h5", 2, "--disturbance", "abc"),
    row("run-duration-huge", "run {z} --disturbance sine:33:0.3 --duration 1e12 -o out.h5", 2,
        "--duration"),
    row("run-duration-negative", "run {z} --disturbance sine:33:0.3 --duration -1 -o out.h5", 2,
        "--duration"),
    row("run-t-on-after-end", "run {z} --disturbance sine:33:0.3 --duration 2 --t-on 5 "
        "-o out.h5", 2, "--t-on"),
    row("run-plant-unknown", "run {z} --disturbance sine:33:0.3 --plant other -o out.h5", 2,
        "--plant", "other"),
    row("run-no-disturbance", "run {z} -o out.h5", 2, "--disturbance"),
    row("run-controller-deleted", "run bad.h5 --disturbance sine:33:0.3 -o out.h5", 1, "bad.h5",
        "/discretize/controller", setup=delete("z", "discretize/controller")),
    row("run-fs-deleted", "run bad.h5 --disturbance sine:33:0.3 -o out.h5", 1, "bad.h5", "fs",
        setup=delete("z", "discretize@fs")),
    row("run-no-discretize", "run {d} --disturbance sine:33:0.3 -o out.h5", 1, "/discretize"),
    # show, plot, export
    row("show-missing", "show nothere.h5", 1, "nothere.h5"),
    row("show-junk-groups", "show bad.h5", 1, "bad.h5", setup=junk_groups),
    row("show-json-junk-groups", "show bad.h5 --json", 1, "bad.h5", setup=junk_groups),
    row("show-model-is-dataset", "show bad.h5 --json", 1, "bad.h5", "/model", setup=junk_model),
    row("show-design-nan", "show bad.h5 --json", 1, "bad.h5", "/design/filters/gain",
        setup=with_nan("d", "design/filters/gain")),
    row("plot-unknown-format", "plot {m} -o out.xyz", 2, "out.xyz"),
    row("plot-output-folder", "plot {m} -o adir", 1, "adir", setup=folder_named("adir")),
    row("plot-missing-folder", "plot {m} -o nothere/x.png", 1, "nothere/x.png"),
    row("plot-unwritable-folder", "plot {m} -o /proc/x.png", 1, "/proc/x.png"),
    row("plot-dpi-too-low", "plot {m} --dpi 5 -o out.png", 2, "--dpi", "5"),
    row("plot-xlim-wrong-unit", "plot {m} --xlim 10s:20s -o out.png", 2, "--xlim", "time unit"),
    row("plot-run-time-nan", "plot bad.h5 -o out.png", 1, "bad.h5", "/run/t",
        setup=with_nan("r", "run/t")),
    row("plot-junk-groups", "plot bad.h5 -o out.png", 1, "bad.h5", setup=junk_groups),
    row("export-what-unknown", "export {z} --what everything -o out.txt", 2, "--what",
        "everything"),
    row("export-output-folder", "export {z} --what controller --format mat -o adir", 1, "adir",
        setup=folder_named("adir")),
    row("export-no-discretize", "export {m} --what controller -o out.mat", 1, "/discretize"),
    row("export-unknown-suffix", "export {z} --what frf -o out.xyz", 2, "out.xyz"),
    row("export-format-unknown", "export {z} --what frf --format xls -o out.csv", 2, "--format",
        "xls"),
    row("export-records-none", "export {z} --what records -o out.csv", 1, "/measure/time"),
    # import
    row("import-frf-missing", "import frf nothere.csv -o out.h5", 1, "nothere.csv"),
    row("import-frf-empty", "import frf empty.csv -o out.h5", 1, "empty.csv",
        setup=text("empty.csv", "")),
    row("import-frf-words", "import frf w.csv -o out.h5", 1, "w.csv",
        setup=text("w.csv", "freq,re,im\na,b,c\n")),
    row("import-plant-not-mat", "import plant p.mat -o out.h5", 1, "p.mat",
        setup=text("p.mat", "not a mat file")),
    row("import-records-fs-zero", "import records r.csv --fs 0 -o out.h5", 2, "--fs",
        setup=text("r.csv", "x,y\n1,2\n3,4\n")),
]  # fmt: skip


def _argv(row, pipeline):
    return [a.format(**pipeline) for a in row.argv]


def _contents(folder: Path) -> dict:
    """Every file under ``folder`` (hidden ones too) -> its bytes; folders -> None."""
    return {
        str(p.relative_to(folder)): (None if p.is_dir() else p.read_bytes())
        for p in sorted(folder.rglob("*"))
    }


def test_the_table_is_large_and_its_ids_unique():
    assert len(ROWS) >= 80
    assert len({r.id for r in ROWS}) == len(ROWS)


@pytest.mark.parametrize("case", ROWS, ids=[r.id for r in ROWS])
def test_bad_input_is_one_named_error_and_leaves_nothing(case, pipeline, tmp_path):
    if case.setup is not None:
        case.setup(pipeline, tmp_path)
    for name in (
        "out.h5",
        "out.png",
        "out.txt",
        "out.h",
        "out.mat",
        "out.csv",
    ):  # what the user had before
        if not (tmp_path / name).exists():
            (tmp_path / name).write_bytes(PRECIOUS)
    before = _contents(tmp_path)

    result = run_cli(*_argv(case, pipeline), cwd=tmp_path)

    err = result.stderr.decode()
    lines = err.splitlines()
    assert result.returncode == case.status, err
    assert len(lines) == 1 and lines[0].startswith("Error: "), err
    assert "internal error" not in err and "Traceback" not in err, err
    for name in case.names:
        assert name in lines[0], f"{name!r} not named in: {err}"
    assert result.stdout == b""
    assert _contents(tmp_path) == before, "the command left, changed or removed a file"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
