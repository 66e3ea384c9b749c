"""The controller for other tools (ppftool.emit): the C header compiled and run against the
Python filter bank, the thesis's coefficient names, and the MATLAB dictionary through savemat."""

import dataclasses
import re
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


def _run_c(header, y, body, tmp_path):
    """Compile a program that includes ``header`` (as ``ppf_filters.h``) and runs ``body`` once
    per sample of ``y`` (``signal[k]`` is the sample, float32), strict C99 with every warning an
    error; its output, one row of printed numbers per sample. Skips when there is no C
    compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler")
    (tmp_path / "ppf_filters.h").write_text(header)
    values = ",\n".join(f"{v:.9e}f" for v in y)
    program = f"""#include <stdio.h>
#include "ppf_filters.h"
static const float signal[{y.size}] = {{{values}}};
int main(void)
{{
    float x[PPF_N_STATES] = {{0}};
    float x2[PPF_N_STATES] = {{0}};
    float x3[PPF_N_STATES] = {{0}};
    float u_prev = 0.0f, u2 = 0.0f;
    (void)x2; (void)x3; (void)u_prev; (void)u2;
    for (int k = 0; k < {y.size}; ++k) {{
{body}
    }}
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
    return np.array([line.split() for line in run.stdout.splitlines()], dtype=float)


def _sensor(n=3000):
    """A recorded-like sensor sequence: a 33 Hz sine in noise, rounded to float32 as the C
    program's table holds it."""
    rng = np.random.default_rng(11)
    y = np.sin(2 * np.pi * 33.0 * np.arange(n) / FS) + 0.3 * rng.standard_normal(n)
    return y.astype(np.float32).astype(float)


def _reference_loop(z, y, dc):
    """The compensated controller in float64 from the Discretization's matrices:
    ``u_k = sign * (Cd x + Dd yc)``, ``x <- Ad x + Bd yc``, ``yc = y_k - dc * u_{k-1}``."""
    c = z.controller
    x = np.zeros(c.n_states)
    u = np.empty(y.size)
    u_prev = 0.0
    for k, yk in enumerate(y):
        yc = yk - dc * u_prev
        u[k] = z.sign * ((c.C @ x)[0] + c.D[0, 0] * yc)
        x = c.A @ x + c.B[:, 0] * yc
        u_prev = u[k]
    return u


def test_emitted_header_compiles_and_reproduces_the_python_filter(result, tmp_path):
    header = emit.emit_c_header(result, "ppftool discretize --fs 2500 (test) */ not a comment end")
    for name in ("Afd11", "Afd12", "Afd21", "Afd22", "Afd33", "Afd44", "Bfd1", "Bfd4", "Cfd1",
                 "Cfd4", "Dfd", "FS_HZ", "PPF_N_FILTERS 2", "PPF_SIGN (-1.0f)"):  # fmt: skip
        assert name in header
    assert "* / not a comment end" in header
    y = _sensor()
    body = '        printf("%.9e\\n", (double)ppf_step(x, signal[k]));'
    u_c = _run_c(header, y, body, tmp_path)[:, 0]
    c = result.controller
    x = np.zeros(c.n_states)
    u = np.empty(y.size)
    for k, yk in enumerate(y):
        u[k] = (c.C @ x)[0] + c.D[0, 0] * yk
        x = c.A @ x + c.B[:, 0] * yk
    np.testing.assert_allclose(u_c, u, rtol=0, atol=1e-5 * np.abs(u).max())


# the documented loop (the header's comment) with its own state x, ppf_control with x2, and the
# uncompensated loop with x3, one line per sample
_COMPENSATED_BODY = """\
        const float yc = ppf_compensate(signal[k], u_prev);
        const float u = PPF_SIGN * ppf_step(x, yc);
        u_prev = u;
        u2 = ppf_control(x2, signal[k], u2);
        printf("%.9e %.9e %.9e\\n", (double)u, (double)u2,
               (double)(PPF_SIGN * ppf_step(x3, signal[k])));"""


def test_emitted_header_runs_the_compensated_loop_as_numpy_does(result, tmp_path):
    dc = 0.3  # V/V
    z = dataclasses.replace(result, feedthrough_compensation=dc)
    # the controller with its held output fed back through -dc is a stable recursion, so the
    # float32 rounding stays at float32 size over the 3000 samples
    c = z.controller
    loop = np.block([[c.A, -dc * c.B], [z.sign * c.C, -dc * z.sign * c.D]])
    assert np.abs(np.linalg.eigvals(loop)).max() < 0.99
    header = emit.emit_c_header(z, "test")
    literal = re.search(r"#define PPF_FEEDTHROUGH_COMPENSATION \((\S+)f\)", header).group(1)
    assert np.float32(float(literal)) == np.float32(dc)
    # the documented per-sample loop names the constant and the held control
    assert "yc = ppf_compensate(y, u_prev);    y - PPF_FEEDTHROUGH_COMPENSATION * u_prev" in header
    y = _sensor()
    out = _run_c(header, y, _COMPENSATED_BODY, tmp_path)
    u = _reference_loop(z, y, dc)
    tol = 1e-5 * np.abs(u).max()
    np.testing.assert_allclose(out[:, 0], u, rtol=0, atol=tol)
    np.testing.assert_array_equal(out[:, 1], out[:, 0])  # ppf_control is the documented lines
    # the compensation is not lost in the tolerance: the uncompensated loop is far from it
    u_plain = _reference_loop(z, y, 0.0)
    np.testing.assert_allclose(out[:, 2], u_plain, rtol=0, atol=tol)
    assert np.abs(u - u_plain).max() > 1e3 * tol


def test_emitted_header_without_compensation_is_the_uncompensated_loop(result, tmp_path):
    z = dataclasses.replace(result, feedthrough_compensation=0.0)
    header = emit.emit_c_header(z, "test")
    assert "#define PPF_FEEDTHROUGH_COMPENSATION (0.0f)" in header
    assert "Feedthrough compensation Dc 0 V/V (none)." in header
    out = _run_c(header, _sensor(), _COMPENSATED_BODY, tmp_path)
    # y - 0.0f * u_prev is y exactly: the same float operations, the same bits
    np.testing.assert_array_equal(out[:, 0], out[:, 2])
    np.testing.assert_array_equal(out[:, 1], out[:, 2])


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
    scipy.io.savemat(path, emit.mat_dict(dataclasses.replace(result, feedthrough_compensation=0.3)))
    back = scipy.io.loadmat(path)
    assert back["feedthrough_compensation"].shape == (1, 1)
    assert back["feedthrough_compensation"].dtype == np.float64
    assert back["feedthrough_compensation"].item() == 0.3
    np.testing.assert_array_equal(back["Ad"], result.controller.A)
    np.testing.assert_array_equal(back["Cd"], result.controller.C)
    assert back["fs"].item() == FS and back["sign"].item() == result.sign
    assert str(back["method"][0]) == "tustin" and back["prewarp"].item() == 1.0
    np.testing.assert_array_equal(back["Ap_truth"], result.truth.plant.A)
    np.testing.assert_array_equal(back["Bp_identified"], result.identified.plant.B)
    np.testing.assert_array_equal(back["z_truth"].ravel(), result.truth.eigenvalues)
    np.testing.assert_array_equal(back["filter_gain"].ravel(), [f.gain for f in FILTERS])


def test_in_place_header_runs_the_c_code_s_update_order_which_is_the_stored_controller(tmp_path):
    """With ``state_update="in-place"`` the header holds the filters' own coefficients and its
    ppf_step updates x2 from the new x1 (PPF_T8.C); compiled, it gives the outputs of the
    controller the prediction and run use (the linear filter that order makes), and not those of
    the same coefficients updated simultaneously."""
    plant = two_mode_plant()
    settings = DiscretizeSettings(fs=FS, allow_unstable=True, state_update="in-place")
    z = discretize_filters(FILTERS, -1, None, plant, None, settings)
    header = emit.emit_c_header(z, "test")
    assert "#define PPF_STATE_UPDATE_IN_PLACE 1" in header
    assert "x[1] = Afd21 * x[0] + Afd22 * x2 + Bfd2 * y;" in header
    assert "PPF_STATE_UPDATE_IN_PLACE" not in emit.emit_c_header(result_of(z), "test")
    y = _sensor()
    u_c = _run_c(header, y, '        printf("%.9e\\n", (double)ppf_step(x, signal[k]));', tmp_path)
    u = _reference_loop(z, y, 0.0) / z.sign
    np.testing.assert_allclose(u_c[:, 0], u, rtol=0, atol=1e-5 * np.abs(u).max())
    u_simultaneous = _reference_loop(result_of(z), y, 0.0) / z.sign
    assert np.abs(u_simultaneous - u).max() > 100 * 1e-5 * np.abs(u).max()


def result_of(z):
    """``z`` discretized again with the simultaneous update."""
    settings = dataclasses.replace(z.settings, state_update="simultaneous")
    return discretize_filters(z.filters, z.sign, None, two_mode_plant(), None, settings)
