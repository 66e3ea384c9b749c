"""Stage files: round trips, accumulation, atomic writes and the one-line errors for bad inputs."""

import os

import h5py
import numpy as np
import pytest

from ppftool import stagefile
from ppftool.errors import StageFileError
from ppftool.stagefile import (
    SCHEMA_VERSION,
    new_stage_file,
    parse_stage_bytes,
    read_stage_file,
    stage_file_bytes,
    with_stage,
    write_stage_file,
)

RECORD = {
    "M": np.arange(6.0).reshape(2, 3),
    "H": np.array([1 + 2j, 3 - 4j]),
    "names": ["control_volts", "disturbance_volts"],
    "count": 3,
    "fs": 2500.0,
    "stable": True,
    "nothing": None,
    "sub": {"x": np.array([1, 2, 3]), "label": "inner"},
}


def assert_same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            assert_same(a[key], b[key])
        elif isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key])
            assert a[key].dtype == b[key].dtype
        else:
            assert a[key] == b[key]


def test_write_read_round_trip_keeps_every_value(tmp_path):
    path = tmp_path / "s.h5"
    write_stage_file(with_stage(new_stage_file(), "model", RECORD), str(path))
    back = read_stage_file(str(path))
    assert back.stages == ["model"]
    assert back.attrs["format"] == "ppftool" and back.attrs["schema_version"] == SCHEMA_VERSION
    provenance = {"created", "command", "parameters", "input_sha256"}
    assert provenance <= set(back.groups["model"])  # every group carries its provenance
    assert_same(RECORD, {k: v for k, v in back.groups["model"].items() if k not in provenance})


def test_rerunning_a_stage_replaces_it_and_drops_downstream_groups():
    sf = with_stage(new_stage_file(), "model", {"v": 1})
    sf = with_stage(sf, "measure", {"v": 2})
    sf = with_stage(sf, "identify", {"v": 3})
    sf.groups["notes"] = {"kept": "yes"}  # a foreign group travels along
    again = with_stage(sf, "measure", {"v": 4})
    assert again.stages == ["model", "measure"]
    assert again.groups["measure"]["v"] == 4
    assert "notes" in parse_stage_bytes(stage_file_bytes(again), "x").groups


def test_interrupted_write_leaves_no_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    path = tmp_path / "s.h5"
    write_stage_file(with_stage(new_stage_file(), "model", {"v": 1}), str(path))
    before = path.read_bytes()

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_stage_file(with_stage(new_stage_file(), "model", {"v": 2}), str(path))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["s.h5"]  # no temporary file left behind


def test_missing_group_names_the_command_that_makes_it(tmp_path):
    path = tmp_path / "frf.h5"
    sf = with_stage(with_stage(new_stage_file(), "model", {"v": 1}), "measure", {"v": 2})
    write_stage_file(sf, str(path))
    with pytest.raises(StageFileError) as info:
        read_stage_file(str(path)).require("identify", "design")
    assert str(info.value) == (
        f"design needs /identify (made by 'ppftool identify'); {path} holds model, measure"
    )


def test_not_hdf5_truncated_foreign_and_newer_files_are_refused(tmp_path):
    good = stage_file_bytes(with_stage(new_stage_file(), "model", RECORD))
    (tmp_path / "text.h5").write_text("hello")
    (tmp_path / "cut.h5").write_bytes(good[: len(good) // 2])
    with h5py.File(tmp_path / "foreign.h5", "w") as h5:
        h5["x"] = 1
    with h5py.File(tmp_path / "newer.h5", "w") as h5:
        h5.attrs["format"] = "ppftool"
        h5.attrs["schema_version"] = SCHEMA_VERSION + 1
    messages = {
        "text.h5": "is not an HDF5 file",
        "cut.h5": "is truncated or damaged",
        "foreign.h5": "is an HDF5 file but not a ppftool stage file",
        "newer.h5": f"has schema_version {SCHEMA_VERSION + 1}",
        "missing.h5": "no such file",
    }
    for name, fragment in messages.items():
        with pytest.raises(StageFileError) as info:
            read_stage_file(str(tmp_path / name))
        assert fragment in str(info.value)
        assert "\n" not in str(info.value)


def test_a_folder_as_the_output_is_refused_before_anything_is_written(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    with pytest.raises(StageFileError) as info:
        stagefile.write_atomically(str(folder), b"data")
    assert str(info.value) == f"{folder}: is a folder, expected a file"
    assert os.listdir(tmp_path) == ["out"] and os.listdir(folder) == []
