"""Every example runs (so none rots), on short records, and reports the files' own numbers.

The scripts run in bash with real pipes; each ``$PPF`` command is a process forked from a server
that has imported ppftool once (tests/cli_server.py), not a new interpreter. Before it listens, the
server runs a tiny pipeline through every stage so that numba's kernels are loaded (from numba's
cache, or compiled) in the server, once, and each forked command inherits them: a cold ``run``
would spend seconds loading its kernels, ten times its compute on these short records.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import run_cli

EXAMPLES = Path(__file__).parent.parent / "examples"
HERE = Path(__file__).parent
FAST = {
    "MEASURE_OPTS": "--duration 120 --nperseg 32768",
    "RUN_OPTS": "--duration 4",
    "RANDOM_OPTS": "--t-on 10 --duration 20",
}
REDUCTION = re.compile(r"run: ([\d.]+) Hz sine: .* reduction (-?[\d.]+) dB")

#: Every test here runs a whole example script (`make test-fast` skips them), all on one pytest
#: worker (`--dist loadgroup`), which starts and warms the command server once.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("examples")]

#: The server's warm-up: every stage on a three-mode beam, in a scratch folder, then serve.
WARM_SERVER = """
import sys, tempfile
sys.path.insert(0, sys.argv[2])
import cli_server
from helpers import run_cli

with tempfile.TemporaryDirectory() as folder:
    for argv in (
        ["model", "--modes", "3", "-o", "beam.h5"],
        ["measure", "beam.h5", "--duration", "4", "--nperseg", "1024", "--quiet", "-o", "frf.h5"],
        ["design", "frf.h5", "--plant", "model", "--target", "33", "-o", "d.h5"],
        ["discretize", "d.h5", "--fs", "2500", "-o", "z.h5"],
        ["run", "z.h5", "--disturbance", "sine:33.2:0.3", "--t-on", "0.1", "--duration", "0.2",
         "-o", "r.h5"],
        ["show", "r.h5", "--json"],
        ["plot", "r.h5", "-o", "r.png"],
    ):
        done = run_cli(*argv, cwd=folder)
        assert done.returncode == 0, done.stderr.decode()
cli_server.serve(sys.argv[1])
"""


@pytest.fixture(scope="module")
def ppf(tmp_path_factory):
    """The ``$PPF`` of the scripts: a client of one ``cli_server`` that forks a process with
    ppftool already imported (and its kernels loaded) for each command, instead of a new
    interpreter each time."""
    path = tmp_path_factory.mktemp("server") / "ppftool.sock"
    server = subprocess.Popen(
        [sys.executable, "-c", WARM_SERVER, str(path), str(HERE)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert server.stdout.readline().strip() == "ready"
        yield f"{sys.executable} {HERE / 'cli_client.py'} {path}"
    finally:
        server.terminate()
        server.wait(timeout=60)


def run_example(name: str, out: Path, ppf: str, **extra) -> subprocess.CompletedProcess:
    env = {**os.environ, **FAST, **extra, "PPF": ppf, "PYTHON": sys.executable, "OUT": str(out)}
    env.pop("PPFTOOL_DEBUG", None)
    result = subprocess.run(
        ["bash", str(EXAMPLES / name)], capture_output=True, text=True, env=env, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def show(path: Path) -> dict:
    out = run_cli("show", path, "--json")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def reductions(stderr: str) -> dict:
    return {float(f): float(db) for f, db in REDUCTION.findall(stderr)}


@pytest.mark.parametrize(
    ("script", "sines", "filters"),
    [
        ("one_mode.sh", ("33.2", "74.7"), 1),
        ("two_modes.sh", ("33.2", "74.7", "132.8"), 2),
        ("three_modes.sh", ("33.2", "74.7", "132.8"), 3),
    ],
)
def test_mode_control_example_reduces_the_controlled_mode(ppf, tmp_path, script, sines, filters):
    result = run_example(script, tmp_path, ppf)
    reported = reductions(result.stderr)
    assert sorted(reported) == sorted(float(s) for s in sines)
    run = show(tmp_path / "run_sine_33.2_0.3.h5")
    assert len(run["design"]["filters"]) == filters
    assert run["run"]["reduction_db"] == pytest.approx(reported[33.2], abs=0.006)
    assert run["run"]["reduction_db"] > 3  # the targeted mode is damped
    assert run["run"]["stable"]


def test_sampling_rate_example_tabulates_each_rate_from_its_files(ppf, tmp_path):
    result = run_example("sampling_rate.sh", tmp_path, ppf, RATES="300 2500", SWEEP="300:17500:4")
    rows = [line.split() for line in result.stdout.splitlines() if re.match(r"\s+\d", line)]
    assert [r[0] for r in rows] == ["300", "2500"]
    for row in rows:
        data = show(tmp_path / f"run_{row[0]}.h5")
        assert row[1] == str(data["discretize"]["stable"])
        assert float(row[2]) == pytest.approx(data["discretize"]["max_abs_z"], abs=1e-6)
        assert float(row[4]) == pytest.approx(data["run"]["reduction_db"], abs=0.006)
    assert (tmp_path / "sweep.png").stat().st_size > 0


def test_robustness_example_reports_the_spread_over_the_perturbed_plants(ppf, tmp_path):
    result = run_example("robustness.sh", tmp_path, ppf, STIFFNESS="0 20", ZETAS="thesis")
    design = show(tmp_path / "design.h5")["design"]["filters"]
    values = []
    for k in ("0", "20"):
        carried = show(tmp_path / f"k{k}_zthesis_z.h5")
        # the same controller on every plant: the nominal filters, exactly
        for ours, nominal in zip(carried["design"]["filters"], design):
            assert ours["freq_hz"] == pytest.approx(nominal["freq_hz"], rel=1e-8)
            assert ours["gain"] == pytest.approx(nominal["gain"], rel=1e-8)
        assert carried["model"]["parameters"]["support_stiffness"] == float(k)
        values.append(show(tmp_path / f"k{k}_zthesis_mode2.h5")["run"]["reduction_db"])
    line = next(x for x in result.stdout.splitlines() if x.startswith("mode 2:"))
    lo, hi, spread = map(
        float, re.findall(r"(-?[\d.]+) to (-?[\d.]+) dB \(spread ([\d.]+)", line)[0]
    )
    assert lo == pytest.approx(min(values), abs=0.006)
    assert hi == pytest.approx(max(values), abs=0.006)
    assert spread == pytest.approx(max(values) - min(values), abs=0.011)
    assert "over 2 plants" in line


def test_frf_csv_example_goes_from_a_foreign_frf_to_the_c_header(ppf, tmp_path):
    result = run_example("frf_csv_to_c_header.sh", tmp_path, ppf)
    data = show(tmp_path / "run.h5")
    assert data["stages"] == ["measure", "identify", "design", "discretize", "run"]  # no /model
    # the stand-in's modes (21.4, 58.9, 121 Hz), found in the imported CSV
    poles = [p["freq_hz"] for p in data["identify"]["poles"]]
    assert poles == pytest.approx([21.4, 58.9, 121.0], rel=1e-5)
    header = (tmp_path / "ppf_filters.h").read_text()
    defines = [line for line in header.splitlines() if line.startswith("#define")]
    assert result.stdout.splitlines()[-len(defines) :] == defines
    assert "#define PPF_N_FILTERS 1" in defines
    assert data["run"]["stable"] and data["run"]["reduction_db"] > 3
