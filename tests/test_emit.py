"""The controller for other tools (ppftool.emit): the C header compiled and run against the
Python filter bank, the thesis's coefficient names, and the MATLAB dictionary through savemat."""

import shutil
import subprocess

import numpy as np
import pytest
import scipy.io
from helpers import two_mode_plant

from ppftool import emit
from ppftool.discretize import DiscretizeSettings, discretize_filters
from ppftool.numerics.continuous_loop import PpfFilter

FS = 2500.0
FILTERS = (PpfFilter(73.4, 95.4, 0.18, 0.1), PpfFilter(31.7, 46.0, 0.15, 0.3))


@pytest.fixture(scope="module")
def result():
    """Two prewarped filters on the two-mode plant at 2500 Hz, sign -1 (what the header writes
    needs no stable loop)."""
    plant = two_mode_plant()
    identified = (plant[0], plant[1][:, :1], plant[2], plant[3][:, :1])
    settings = DiscretizeSettings(fs=FS, prewarp=True, allow_unstable=True)
    return discretize_filters(FILTERS, -1, identified, plant, None, settings)


def test_emitted_header_compiles_and_reproduces_the_python_filter(result, tmp_path):
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler")
    header = emit.emit_c_header(result, "ppftool discretize --fs 2500 (test) */ not a comment end")
    for name in ("Afd11", "Afd12", "Afd21", "Afd22", "Afd33", "Afd44", "Bfd1", "Bfd4", "Cfd1",
                 "Cfd4", "Dfd", "FS_HZ", "PPF_N_FILTERS 2", "PPF_SIGN (-1.0f)"):  # fmt: skip
        assert name in header
    assert "* / not a comment end" in header
    (tmp_path / "ppf_filters.h").write_text(header)
    rng = np.random.default_rng(11)
    y = np.sin(2 * np.pi * 33.0 * np.arange(3000) / FS) + 0.3 * rng.standard_normal(3000)
    values = ",\n".join(f"{v:.9e}f" for v in y)
    program = f"""#include <stdio.h>
#include "ppf_filters.h"
static const float signal[{y.size}] = {{{values}}};
int main(void)
{{
    float x[PPF_N_STATES] = {{0}};
    for (int k = 0; k < {y.size}; ++k)
        printf("%.9e\\n", (double)ppf_step(x, signal[k]));
    return 0;
}}
"""
    (tmp_path / "main.c").write_text(program)
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O1"]
    build = subprocess.run(
        [compiler, *flags, "main.c", "-o", "main"], cwd=tmp_path, capture_output=True, text=True
    )
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(tmp_path / "main")], capture_output=True, text=True, check=True)
    u_c = np.array(run.stdout.split(), dtype=float)
    c = result.controller
    x = np.zeros(c.n_states)
    u = np.empty(y.size)
    yf = y.astype(np.float32).astype(float)
    for k, yk in enumerate(yf):
        u[k] = (c.C @ x)[0] + c.D[0, 0] * yk
        x = c.A @ x + c.B[:, 0] * yk
    np.testing.assert_allclose(u_c, u, rtol=0, atol=1e-5 * np.abs(u).max())


def test_coefficient_names_follow_the_thesis_and_stay_unambiguous_past_nine():
    names = emit.coefficient_names(12)
    assert [names["A"][(i, j)] for i in (0, 1) for j in (0, 1)] == [
        "Afd11", "Afd12", "Afd21", "Afd22"
    ]  # fmt: skip
    assert names["A"][(8, 9)] == "Afd9_10" and names["A"][(10, 11)] == "Afd11_12"
    # only the 2x2 blocks are named, and no two coefficients share a name
    assert len(names["A"]) == 4 * 6
    every = list(names["A"].values()) + names["B"] + names["C"] + [names["D"]]
    assert len(set(every)) == len(every)


def test_mat_dict_round_trips_through_savemat(result, tmp_path):
    path = tmp_path / "z.mat"
    scipy.io.savemat(path, emit.mat_dict(result))
    back = scipy.io.loadmat(path)
    np.testing.assert_array_equal(back["Ad"], result.controller.A)
    np.testing.assert_array_equal(back["Cd"], result.controller.C)
    assert back["fs"].item() == FS and back["sign"].item() == result.sign
    assert str(back["method"][0]) == "tustin" and back["prewarp"].item() == 1.0
    np.testing.assert_array_equal(back["Ap_truth"], result.truth.plant.A)
    np.testing.assert_array_equal(back["Bp_identified"], result.identified.plant.B)
    np.testing.assert_array_equal(back["z_truth"].ravel(), result.truth.eigenvalues)
    np.testing.assert_array_equal(back["filter_gain"].ravel(), [f.gain for f in FILTERS])
