"""Start-up (issue 16): the commands that compute little import neither numba nor scipy.signal,
and design and discretize, which work on state-space matrices, not signals, skip scipy.signal.

Each case runs ``ppftool.cli.main`` in a new interpreter (the only honest way: this process has
imported everything already) and then reports which heavy modules ``sys.modules`` holds. Not a
timing: a module imported at the top of a stage module where a function would do fails it.
"""

import json
import subprocess
import sys

import pytest
from helpers import run_cli

#: What a command that never simulates, filters or fits should not pay for.
HEAVY = ("numba", "scipy.signal", "scipy.optimize", "matplotlib", "control")
#: What a command that only reads and writes files should not pay for: scipy at all.
NO_SCIPY = (*HEAVY, "scipy")
#: What a command that designs or samples filters should not pay for.
LIGHT_SIGNAL = ("numba", "scipy.signal", "matplotlib", "control")

#: Run ``main(argv)``, then print the heavy modules loaded as the last line of stdout.
PROBE = """
import json, sys
from ppftool.cli import main
try:
    main(sys.argv[1:])
    status = 0
except SystemExit as stop:
    status = stop.code or 0
heavy = {heavy!r}
print(json.dumps({{"status": status, "loaded": [m for m in heavy if m in sys.modules]}}))
"""


def loaded_after(*argv, cwd) -> list[str]:
    """The heavy modules a new interpreter holds after ``ppftool ARGV`` (which must succeed)."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=NO_SCIPY), *map(str, argv)],
        capture_output=True,
        cwd=cwd,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr.decode()
    report = json.loads(done.stdout.decode().splitlines()[-1])
    assert report["status"] == 0, done.stderr.decode()
    return report["loaded"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A small model file, its measured FRF exported to CSV and a design on it, made in this
    process."""
    folder = tmp_path_factory.mktemp("startup")
    for argv in (
        ["model", "--modes", "4", "-o", "beam.h5"],
        ["measure", "beam.h5", "--duration", "10", "--nperseg", "2048", "--quiet", "-o", "frf.h5"],
        ["export", "frf.h5", "--what", "frf", "-o", "frf.csv"],
        ["design", "beam.h5", "--plant", "model", "--target", "33", "-o", "design.h5"],
    ):
        assert run_cli(*argv, cwd=folder).returncode == 0
    return folder


@pytest.mark.parametrize(
    "argv, free_of",
    [
        (["--help"], NO_SCIPY),
        (["--version"], NO_SCIPY),
        (["model", "-o", "new.h5"], HEAVY),  # a pinned beam's roots are n pi: no root search
        (["show", "frf.h5"], NO_SCIPY),
        (["show", "frf.h5", "--json"], NO_SCIPY),
        (["export", "frf.h5", "--what", "frf", "-o", "again.csv"], NO_SCIPY),
        (["import", "frf", "frf.csv", "-o", "imported.h5"], NO_SCIPY),
        # scipy.signal imports scipy.stats (about 1 s); the sampled maps are scipy.linalg's
        (["design", "beam.h5", "--plant", "model", "--target", "33", "-o", "d.h5"], LIGHT_SIGNAL),
        (["discretize", "design.h5", "--fs", "2500", "-o", "z.h5"], LIGHT_SIGNAL),
    ],
    ids=[
        "help",
        "version",
        "model",
        "show",
        "show-json",
        "export-frf",
        "import-frf",
        "design",
        "discretize",
    ],
)
def test_light_commands_leave_the_heavy_modules_unimported(files, argv, free_of):
    loaded = loaded_after(*argv, cwd=files)
    assert not set(loaded) & set(free_of), loaded


def test_the_probe_sees_the_heavy_import_of_a_command_that_needs_it(files):
    # the check can fail: `plot` draws with matplotlib
    assert "matplotlib" in loaded_after("plot", "beam.h5", "-o", "beam.png", cwd=files)
