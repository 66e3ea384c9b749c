"""An FRF ppftool did not make, from three file formats, through every stage with no /model.

The stand-in for an analyzer's export: a four-mode collocated plant with a feedthrough, written
here as a transfer function, excited by white noise and simulated by ``scipy.signal.lfilter`` on
its first-order-hold equivalent (the input interpolated linearly between samples: no hold delay, so
the sampled pair's ratio is the continuous FRF but for a real sinc^2 roll-off, as two matched
anti-aliased analyzer channels see it; a zero-order hold would add half a sample of delay), with
sensor noise; H1 and the coherence by ``scipy.signal.csd`` /
``welch`` (what MATLAB's ``tfestimate``/``mscohere`` compute). Nothing of ppftool's simulator or
estimator is involved. The three files are written by independent writers (``numpy.savetxt``,
``scipy.io.savemat``, ``pyuff``), then imported; the pipeline must see exactly the arrays a native
``/measure`` holding the same data would, and identify to the same poles.
"""

import json

import numpy as np
import pytest
import scipy.io
import scipy.signal

from ppftool.stagefile import new_stage_file, read_stage_file, with_stage, write_stage_file

FS = 1000.0
MODES_HZ = np.array([12.0, 31.0, 67.0, 140.0])
ZETA = np.array([0.03, 0.02, 0.015, 0.01])
RESIDUE_STATIC = np.array([1.0, 0.8, 0.6, 0.5])  # each mode's static gain, V/V
FEEDTHROUGH = 0.3


def _transfer_function():
    """sum_n r_n w_n^2 / (s^2 + 2 zeta_n w_n s + w_n^2) + D, as one numerator and denominator."""
    num, den = np.array([FEEDTHROUGH]), np.array([1.0])
    for f, z, r in zip(MODES_HZ, ZETA, RESIDUE_STATIC):
        w = 2 * np.pi * f
        mode_num, mode_den = np.array([r * w**2]), np.array([1.0, 2 * z * w, w**2])
        num = np.polyadd(np.polymul(num, mode_den), np.polymul(mode_num, den))
        den = np.polymul(den, mode_den)
    return num, den


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    """The FRF (f, H, coh up to 200 Hz) and its three files: CSV, .mat, binary UFF 58."""
    import pyuff

    num, den = _transfer_function()
    b, a, _ = scipy.signal.cont2discrete((num, den), 1 / FS, method="foh")
    rng = np.random.default_rng(7)
    x = rng.standard_normal(int(120 * FS))
    y = scipy.signal.lfilter(b.ravel(), a, x) + 0.01 * rng.standard_normal(x.size)
    spectral = dict(fs=FS, window="hann", nperseg=16384, noverlap=8192, detrend=False)
    f, pxx = scipy.signal.welch(x, **spectral)
    _, pyy = scipy.signal.welch(y, **spectral)
    _, pxy = scipy.signal.csd(x, y, **spectral)
    band = (f > 0) & (f <= 200)
    f, H, coh = f[band], (pxy / pxx)[band], (np.abs(pxy) ** 2 / pxx / pyy)[band]

    folder = tmp_path_factory.mktemp("foreign")
    csv = folder / "analyzer.csv"
    np.savetxt(
        csv, np.column_stack([f, H.real, H.imag, coh]), delimiter=",", fmt="%.17g",
        header="freq_hz,H_re,H_im,coherence", comments="",
    )  # fmt: skip
    mat = folder / "tfestimate.mat"
    scipy.io.savemat(mat, {"f": f[:, None], "H": H[:, None], "coh": coh[:, None]})
    uff = folder / "modal.uff"
    common = dict(binary=1, rsp_node=1, rsp_dir=3, ref_node=1, ref_dir=3, x=f, id2="",
                  id3="", id4="", id5="", abscissa_spec_data_type=18,
                  orddenom_spec_data_type=0)  # fmt: skip
    writer = pyuff.UFF(str(uff))
    writer.write_sets(
        [
            pyuff.prepare_58(func_type=4, id1="drive-point FRF", data=H, **common),
            pyuff.prepare_58(func_type=6, id1="coherence", data=coh, **common),
        ],
        mode="add",  # to a new file: pyuff's "overwrite" writes nothing to a file not there
    )
    native = folder / "native.h5"
    record = {"freq_hz": f, "H": H, "coherence": coh}
    write_stage_file(with_stage(new_stage_file(), "measure", record), str(native))
    return {"f": f, "H": H, "coh": coh, "csv": csv, "mat": mat, "uff": uff, "native": native}


@pytest.mark.parametrize("kind", ["csv", "mat", "uff"])
def test_each_format_imports_exactly_the_arrays_a_native_measure_holds(ppftool, foreign, kind,
                                                                       tmp_path):  # fmt: skip
    out = tmp_path / f"{kind}.h5"
    done = ppftool("import", "frf", foreign[kind], "-o", out)
    assert done.returncode == 0, done.stderr.decode()
    m = read_stage_file(str(out)).groups["measure"]
    assert np.array_equal(m["freq_hz"], foreign["f"])
    assert np.array_equal(m["H"], foreign["H"])
    assert np.array_equal(m["coherence"], foreign["coh"])
    assert m["source"] == "import frf" and m["source_file"] == str(foreign[kind])
    assert "model" not in read_stage_file(str(out)).groups


def test_the_imported_frf_goes_through_every_stage_with_no_model(ppftool, foreign, tmp_path):
    def stage(*args):
        done = ppftool(*args)
        assert done.returncode == 0, (args, done.stderr.decode())
        return done

    frf, native = tmp_path / "frf.h5", tmp_path / "native_id.h5"
    stage("import", "frf", foreign["csv"], "-o", frf)
    stage("identify", frf, "-o", tmp_path / "id.h5")
    stage("identify", foreign["native"], "-o", native)
    imported = read_stage_file(str(tmp_path / "id.h5")).groups["identify"]["poles"]
    reference = read_stage_file(str(native)).groups["identify"]["poles"]
    assert imported.shape == reference.shape
    assert np.max(np.abs(imported - reference) / np.abs(reference)) <= 1e-9
    # the four true modes are found (the identification's accuracy is identify's own tests')
    # every true mode is found within 1 % (a fifth pair fitted on the 85 Hz antiresonance, which
    # pulls its neighbours 0.4 % off, is issue 17)
    found_hz = np.abs(imported) / (2 * np.pi)
    assert all(np.min(np.abs(found_hz / f - 1)) < 0.01 for f in MODES_HZ)

    stage("design", tmp_path / "id.h5", "--target", "31", "-o", tmp_path / "design.h5")
    stage("discretize", tmp_path / "design.h5", "--fs", "1000", "--emit-c",
          tmp_path / "ppf.h", "-o", tmp_path / "z.h5")  # fmt: skip
    assert "#define" in (tmp_path / "ppf.h").read_text()
    ran = stage("run", tmp_path / "z.h5", "--plant", "identified", "--disturbance", "sine:31:0.1",
                "--duration", "4", "-o", tmp_path / "run.h5")  # fmt: skip
    assert b"reduction" in ran.stderr
    summary = json.loads(stage("show", tmp_path / "run.h5", "--json").stdout)
    assert summary["stages"] == ["measure", "identify", "design", "discretize", "run"]
    assert summary["measure"]["source"] == "import frf"
    assert summary["run"]["reduction_db"] > 1.0  # the targeted sine is reduced
    for name in ("frf", "id", "design", "z", "run"):
        stage("plot", tmp_path / f"{name}.h5", "-o", tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
