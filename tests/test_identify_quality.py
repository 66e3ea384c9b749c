"""identify's quality report (issue 17, item 3): uncertainties that cover the truth, the per-mode
columns, the notes and warnings, and their round trip through a stage file and ``show``.

The FRFs are made here with scipy, as an analyzer makes them: a continuous two-mode plant with a
feedthrough (residues + and -), its first-order-hold discrete equivalent driven by white noise,
white output noise, Welch H1 and coherence (``ppftool.measure.estimate_frf``: Hann, 50 %
overlap).
"""

import functools
import json

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from helpers import assert_one_line_error

from ppftool.errors import ParameterError
from ppftool.identify import identify_modes, identify_record
from ppftool.identify_quality import LINE_CORRELATION, ModeQuality, quality_notes
from ppftool.measure import MeasureSettings, estimate_frf
from ppftool.stagefile import (
    new_stage_file,
    parse_stage_bytes,
    stage_file_bytes,
    with_stage,
    write_stage_file,
)
from ppftool.summary_stages import identify_summary

FS, DURATION, FMAX, NOISE = 1000.0, 30.0, 100.0, 0.05
TRUE_HZ, TRUE_ZETA = np.array([30.0, 70.0]), np.array([0.04, 0.02])
RESIDUES, FEEDTHROUGH = np.array([1.0, -0.5]), 0.2


@functools.cache
def _plant_filter():
    """``(b, a)`` of ``D + sum r w^2 / (s^2 + 2 z w s + w^2)``, FOH-discretised at FS."""
    w = 2 * np.pi * TRUE_HZ
    A = scipy.linalg.block_diag(
        *[[[0.0, 1.0], [-(wk**2), -2 * zk * wk]] for wk, zk in zip(w, TRUE_ZETA)]
    )
    B = np.ravel([[0.0, r * wk**2] for r, wk in zip(RESIDUES, w)])[:, None]
    C = np.tile([1.0, 0.0], TRUE_HZ.size)[None, :]
    discrete = scipy.signal.cont2discrete((A, B, C, [[FEEDTHROUGH]]), 1 / FS, method="foh")
    b, a = scipy.signal.ss2tf(*discrete[:4])
    return b[0], a


def _frf(seed, nperseg=2048, noise=NOISE):
    """The plant's H1, coherence and number of averages from one noise realisation."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(int(DURATION * FS))
    y = scipy.signal.lfilter(*_plant_filter(), x) + noise * rng.standard_normal(x.size)
    return estimate_frf(x, y, MeasureSettings(fs=FS, duration=DURATION, nperseg=nperseg, fmax=FMAX))


def test_standard_deviations_cover_the_truth_over_noise_realisations():
    # 30 realisations, 204 lines, 5 and 6 lines per half-power band, 28 averages
    errors, stds = [], []
    for seed in range(30):
        f, H, g, n = _frf(seed)
        ident = identify_modes(f, H, g, n_averages=n)
        m = ident.modes
        assert m.freq_hz.size == 2, f"seed {seed}: {m.freq_hz} Hz"
        errors.append(np.concatenate([m.freq_hz - TRUE_HZ, m.zeta - TRUE_ZETA]))
        stds.append(np.concatenate([m.std_freq_hz, m.std_zeta]))
    errors, stds = np.array(errors), np.array(stds)
    z = errors / stds
    ratio = np.sqrt(np.mean(errors**2, axis=0) / np.mean(stds**2, axis=0))
    report = f"within 3 std: {np.mean(np.abs(z) <= 3):.3f}, rms error / rms std {ratio.round(2)}"
    assert np.mean(np.abs(z) <= 3) >= 0.99, report
    assert np.all((ratio >= 0.3) & (ratio <= 1.5)), report


def test_the_line_correlation_factor_is_what_a_hann_welch_estimate_shows():
    # a flat plant: the H1 error is pure noise, its variance (1 - g2) / (n g2) and its
    # correlation over neighbouring lines the window's
    rng = np.random.default_rng(5)
    x = rng.standard_normal(300_000)
    y = 0.5 * x + 0.3 * rng.standard_normal(x.size)
    settings = MeasureSettings(fs=FS, duration=300.0, nperseg=4096, fmax=400.0)
    _, H, g, n = estimate_frf(x, y, settings)
    e = H / 0.5 - 1
    power = np.mean(np.abs(e) ** 2)
    assert power == pytest.approx(np.mean((1 - g) / (n * g)), rel=0.1)
    lags = [np.mean(e[lag:] * np.conj(e[:-lag])).real / power for lag in (1, 2, 3)]
    assert lags[0] == pytest.approx(4 / 9, abs=0.05) and lags[1] == pytest.approx(1 / 36, abs=0.05)
    assert 1 + 2 * sum(lags) == pytest.approx(LINE_CORRELATION, rel=0.07)


def test_n_averages_moves_only_the_reported_deviations_by_the_h1_variance():
    f, H, g, _ = _frf(1)
    plain = identify_modes(f, H, g)
    runs = {n: identify_modes(f, H, g, n_averages=n) for n in (1, 4, 16)}
    for ident in runs.values():  # poles, zeros and fit are the data's alone
        np.testing.assert_array_equal(ident.poles, plain.poles)
        np.testing.assert_array_equal(ident.H_fit, plain.H_fit)
        assert np.all(ident.modes.std_zeta >= plain.modes.std_zeta)
    # the H1 floor 1 / (2 n) dominates at these n: each quartering of it adds variance in
    # proportion, the band's disagreement (independent of n) cancels in the differences
    var = {n: ident.modes.std_zeta**2 for n, ident in runs.items()}
    np.testing.assert_allclose((var[1] - var[4]) / (var[4] - var[16]), 4.0, rtol=1e-9)
    assert runs[4].n_averages == 4 and plain.n_averages is None


@pytest.mark.parametrize("bad", [0, 2.5, True, "7"])
def test_bad_n_averages_is_a_parameter_error(bad):
    f, H, g, _ = _frf(1)
    with pytest.raises(ParameterError) as error:
        identify_modes(f, H, g, n_averages=bad)
    assert error.value.parameter == "n_averages"


def _quality(lines, coherence):
    return ModeQuality(
        std_freq_hz=np.array([0.01]),
        std_zeta=np.array([1e-4]),
        coherence=np.array([coherence]),
        lines_in_band=np.array([lines]),
        poorly_resolved=np.array([lines < 5]),
    )


def test_each_note_names_its_problem_only_beyond_its_threshold():
    assert quality_notes([12.0], _quality(3.01, 0.801), 0.99) == ()
    notes = quality_notes([12.0], _quality(2.99, 0.799), 1.01, dropped_hz=[61.0])
    assert [n.split(":")[0] for n in notes] == [
        "fit error 1.01 dB is above 1 dB",
        "mode at 12 Hz",
        "mode at 12 Hz",
        "a pole pair at 61 Hz was dropped",
    ]
    assert "3.0 lines in its half-power band (fewer than 3)" in notes[1]
    assert "coherence 0.80 at its peak (below 0.8)" in notes[2]


def _measure_file(path, nperseg, n_averages=None):
    f, H, g, n = _frf(2, nperseg=nperseg)
    record = {"freq_hz": f, "H": H, "coherence": g, "n_averages": n_averages or n}
    write_stage_file(with_stage(new_stage_file(), "measure", record), str(path))
    return f, g, n


def test_identify_warns_of_coarse_lines_and_show_reports_the_quality(ppftool, tmp_path):
    # 0.98 Hz lines: 2.5 and 2.9 lines in the half-power bands
    f, g, n = _measure_file(tmp_path / "m.h5", nperseg=1024)
    result = ppftool("identify", tmp_path / "m.h5", "-o", tmp_path / "id.h5")
    assert result.returncode == 0, result.stderr.decode()
    warnings = result.stderr.decode().splitlines()
    assert warnings and all(w.startswith("identify: warning: ") for w in warnings)

    shown = json.loads(ppftool("show", tmp_path / "id.h5", "--json").stdout)["identify"]
    assert shown["notes"] == [w.removeprefix("identify: warning: ") for w in warnings]
    for mode in shown["modes"]:
        lines = f"mode at {mode['freq_hz']:.4g} Hz: {mode['lines_in_band']:.1f} lines in its"
        assert any(note.startswith(lines) for note in shown["notes"])
        assert {"freq_hz", "zeta", "band_hz", "band_fit_error_db"} <= set(mode)
        assert mode["lines_in_band"] == pytest.approx(
            2 * mode["zeta"] * mode["freq_hz"] / (f[1] - f[0]), rel=1e-12
        )
        assert mode["coherence"] == g[np.argmin(np.abs(f - mode["freq_hz"]))]
        assert mode["poorly_resolved"] is True
        assert 0 < mode["std_freq_hz"] < 1 and 0 < mode["std_zeta"] < mode["zeta"]
    groups = parse_stage_bytes((tmp_path / "id.h5").read_bytes(), "id.h5").groups
    assert groups["identify"]["n_averages"] == n

    text = ppftool("show", tmp_path / "id.h5").stdout.decode()
    assert "std Hz" in text and "lines" in text and "poorly resolved" in text
    assert f"  note: {shown['notes'][0]}" in text


def test_identify_of_well_resolved_modes_warns_of_nothing(ppftool, tmp_path):
    _measure_file(tmp_path / "m.h5", nperseg=4096)
    result = ppftool("identify", tmp_path / "m.h5", "-o", tmp_path / "id.h5")
    assert result.returncode == 0 and result.stderr == b""
    shown = json.loads(ppftool("show", tmp_path / "id.h5", "--json").stdout)["identify"]
    assert shown["notes"] == [] and not any(m["poorly_resolved"] for m in shown["modes"])


def test_a_bad_n_averages_in_measure_is_a_data_error_naming_the_file(ppftool, tmp_path):
    f, H, g, _ = _frf(2)
    record = {"freq_hz": f, "H": H, "coherence": g, "n_averages": 0}
    write_stage_file(with_stage(new_stage_file(), "measure", record), str(tmp_path / "m.h5"))
    result = ppftool("identify", tmp_path / "m.h5", "-o", tmp_path / "id.h5")
    assert_one_line_error(result, 1, "m.h5: /measure/n_averages: must be a whole number >= 1")
    assert not (tmp_path / "id.h5").exists()


def test_the_quality_round_trips_through_a_stage_file():
    f, H, g, n = _frf(3, nperseg=1024)
    record = identify_record(identify_modes(f, H, g, n_averages=n))
    assert record["notes"]  # the coarse lines are noted
    back = parse_stage_bytes(
        stage_file_bytes(with_stage(new_stage_file(), "identify", record)), "id.h5"
    ).groups["identify"]
    for key, column in record["modes"].items():
        assert back["modes"][key].dtype == column.dtype
        np.testing.assert_array_equal(back["modes"][key], column)
    assert back["notes"] == record["notes"] and back["n_averages"] == n
    assert identify_summary(back) == identify_summary(record)


def test_show_reads_an_identify_group_from_before_the_quality_columns():
    f, H, g, _ = _frf(3)
    record = identify_record(identify_modes(f, H, g))
    for key in ("std_freq_hz", "std_zeta", "coherence", "lines_in_band", "poorly_resolved"):
        del record["modes"][key]
    del record["notes"]
    summary = identify_summary(record)
    assert summary["notes"] == []
    assert all(mode["std_zeta"] is None for mode in summary["modes"])
