"""`ppftool measure` from the command line: the stage group, show --json keys, errors."""

import json

import numpy as np
import pytest
import scipy.signal
from helpers import assert_one_line_error, run_cli

from ppftool.model import model_from_record
from ppftool.stagefile import read_stage_file


@pytest.fixture(scope="module")
def beam_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("beam") / "beam.h5"
    assert run_cli("model", "-o", path).returncode == 0
    return path


def test_measured_frf_matches_the_model_and_saves_records(ppftool, beam_file, tmp_path):
    out = tmp_path / "frf.h5"
    result = ppftool(
        "measure", beam_file, "--duration", "200", "--nperseg", "65536", "--save-time", "-o", out
    )
    assert result.returncode == 0, result.stderr
    stage = read_stage_file(str(out))
    m = stage.groups["measure"]
    assert stage.stages == ["model", "measure"]
    truth = model_from_record(stage.groups["model"]).frf(m["freq_hz"])[:, 0]
    good = (m["coherence"] > 0.98) & (m["freq_hz"] > 5)
    error_db = 20 * np.log10(np.abs(m["H"][good] / truth[good]))
    error_deg = np.degrees(np.angle(m["H"][good] / truth[good]))
    assert np.max(np.abs(error_db)) < 0.5 and np.max(np.abs(error_deg)) < 3
    x, y = m["time"]["x"], m["time"]["y"]
    kw = dict(
        fs=m["fs"], window=m["window"], nperseg=m["nperseg"], noverlap=m["noverlap"], detrend=False
    )
    _, pxy = scipy.signal.csd(x, y, **kw)
    _, pxx = scipy.signal.welch(x, **kw)
    lines = slice(1, 1 + m["freq_hz"].size)
    np.testing.assert_allclose(m["H"], (pxy / pxx)[lines], rtol=1e-12)
    data = json.loads(ppftool("show", out, "--json").stdout)["measure"]
    assert set(data) >= {"fs", "df_hz", "nperseg", "n_averages", "estimator", "freq_range_hz"}
    assert data["df_hz"] == pytest.approx(2500 / 65536)
    assert data["freq_range_hz"][1] == pytest.approx(1000, abs=data["df_hz"])
    assert ppftool("plot", out, "--with-model", "-o", tmp_path / "frf.png").returncode == 0


def test_same_command_same_numbers(ppftool, beam_file, tmp_path):
    args = ["measure", beam_file, "--duration", "60", "--nperseg", "16384"]
    a, b = ppftool(*args, "-o", tmp_path / "a.h5"), ppftool(*args, "-o", tmp_path / "b.h5")
    assert a.returncode == b.returncode == 0
    ha = read_stage_file(str(tmp_path / "a.h5")).groups["measure"]["H"]
    hb = read_stage_file(str(tmp_path / "b.h5")).groups["measure"]["H"]
    np.testing.assert_array_equal(ha, hb)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--fs", "1000", "--fmax", "600"], "--fs"),
        (["--duration", "10", "--nperseg", "65536"], "--nperseg"),
        (["--duration", "-1"], "--duration"),
        (["--excitation-rms", "0"], "--excitation-rms"),
        (["--noise", "-0.1"], "--noise"),
        (["--estimator", "H3"], "--estimator"),
    ],
)
def test_bad_measure_options_exit_2_and_write_nothing(ppftool, beam_file, tmp_path, args, fragment):
    out = tmp_path / "frf.h5"
    assert_one_line_error(ppftool("measure", beam_file, *args, "-o", out), 2, fragment)
    assert not out.exists()


def test_measure_needs_a_model(ppftool, tmp_path):
    import h5py

    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as h5:
        h5.attrs["format"] = "ppftool"
        h5.attrs["schema_version"] = 1
    assert_one_line_error(
        ppftool("measure", empty),
        1,
        "measure needs /model (made by 'ppftool model' or 'ppftool import plant')",
    )
