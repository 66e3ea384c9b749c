"""The discretize stage (ppftool.discretize and its parts discretize_settings,
discretize_prediction, discretize_sweep): the causal sampled loop against free responses
simulated here sample by sample, with and without a computational delay, Table 6.1 on the
thesis-like design, the sampling-rate study, the inputs the stage accepts, the stage group and
its summary, and bad input. The maps to the z-plane are tested in test_sampling.py, the C header
and the MATLAB file in test_emit.py."""

import control
import numpy as np
import pytest
from helpers import two_mode_plant

from ppftool import discretize as dz
from ppftool.design import design_filters, design_record
from ppftool.errors import HarmfulDesignError, ParameterError, UnstableError
from ppftool.model import BeamParameters, build_model
from ppftool.numerics.continuous_loop import PpfFilter
from ppftool.numerics.system import System
from ppftool.stagefile import StageFile, parse_stage_bytes, stage_file_bytes
from ppftool.summary import discretize_summary, discretize_text

FS = 2500.0
#: The thesis's Table 6.1 filters (two-mode controller), gains of the thesis's own plant.
THESIS_FILTERS = (PpfFilter(73.4, 95.4, 0.18, 0.34), PpfFilter(31.7, 46.0, 0.15, 0.2362))


@pytest.fixture(scope="module")
def model():
    return build_model(BeamParameters())


@pytest.fixture(scope="module")
def thesis_design(model):
    """The thesis's two-filter design on the model: 1.3 and 1.45 x the mode, zeta 0.18 and 0.15,
    top-down, at coalescence (gain margin 1.44 on this plant, the DC loop-gain limit), on the
    thesis's loop: no feedthrough compensation."""
    return design_filters(
        model.system,
        [74.7, 33.2],
        ratio=[1.3, 1.45],
        zeta_f=[0.18, 0.15],
        min_gain_margin=1.4,
        feedthrough_compensation="none",
    )


@pytest.fixture(scope="module")
def result(model, thesis_design):
    truth = (model.A, model.B, model.C, model.D)
    identified = (model.A, model.B[:, [0]], model.C, model.D[:, [0]])
    return dz.discretize_filters(
        thesis_design.filters,
        thesis_design.sign,
        identified,
        truth,
        thesis_design.pole_rows(),
        dz.DiscretizeSettings(fs=FS),
    )


def free_decay(signal, fs):
    """Natural frequency (Hz) and damping of a sampled free response ``a r^k cos(theta k + phi)``.

    Decay: the log decrement of the phase-free envelope ``e_k = s_k^2 - s_{k-1} s_{k+1}`` (which
    is ``|a|^2 r^(2k) sin^2 theta`` for such a sequence), fitted over the record. Frequency: the
    rate of zero crossings, each located by linear interpolation between samples.
    """
    s = np.asarray(signal, dtype=float)
    envelope = s[1:-1] ** 2 - s[:-2] * s[2:]
    k = np.arange(1, s.size - 1)
    slope = np.polyfit(k, np.log(envelope), 1)[0]  # 2 ln r per sample
    sigma = slope / 2 * fs
    sign_change = np.nonzero(np.signbit(s[:-1]) != np.signbit(s[1:]))[0]
    t = (sign_change + s[sign_change] / (s[sign_change] - s[sign_change + 1])) / fs
    half_period = np.polyfit(np.arange(t.size), t, 1)[0]
    omega_d = np.pi / half_period
    omega_n = np.hypot(sigma, omega_d)
    return omega_n / (2 * np.pi), -sigma / omega_n


def simulate_free_response(prediction, controller, sign, row, samples, in_place=False):
    """The loop of PPF_T8.C step by step, from the real part of the row's eigenvector.

    The per-sample equations are written here from the causal convention (ADC read before the
    DAC write: the feedthrough sees the control held since the previous step); only the initial
    state comes from the loop matrix (its layout [plant, controller, held control]). With
    ``in_place`` the filters' states are updated in the C code's own order, ``controller``
    holding the coefficients it holds: each filter's ``x1`` first, then its ``x2`` from the NEW
    ``x1``.
    """
    P, K = prediction.plant, controller
    loop = prediction.loop
    lam, V = np.linalg.eig(loop.matrix(1.0))
    v = V[:, int(np.argmin(np.abs(lam - row.z)))]
    n, nc = loop.n_plant, loop.n_controller
    x, xc = v[:n].real.copy(), v[n : n + nc].real.copy()
    held = v[n + nc].real if loop.A0.shape[0] > n + nc else 0.0
    a, b = K.A, K.B[:, 0]
    trace = np.empty((samples, n + nc))
    for k in range(samples):
        trace[k, :n], trace[k, n:] = x, xc
        y = (P.C @ x)[0] + P.D[0, 0] * held
        u = sign * ((K.C @ xc)[0] + K.D[0, 0] * y)
        x = P.A @ x + P.B[:, 0] * u
        if in_place:
            for i in range(0, nc, 2):  # x1 = a11 x1 + a12 x2 + b1 y; x2 = a21 x1 + a22 x2 + b2 y
                xc[i] = a[i, i] * xc[i] + a[i, i + 1] * xc[i + 1] + b[i] * y
                xc[i + 1] = a[i + 1, i] * xc[i] + a[i + 1, i + 1] * xc[i + 1] + b[i + 1] * y
        else:
            xc = a @ xc + b * y
        held = u
    return trace[:, int(np.argmax(np.abs(v[: n + nc])))]


def check_against_free_decay(result, prediction, row):
    periods = float(np.clip(3.0 / (2 * np.pi * row.zeta), 10, 60))
    samples = int(periods * FS / row.freq_hz)
    trace = simulate_free_response(prediction, result.controller, result.sign, row, samples)
    freq, zeta = free_decay(trace, FS)
    assert freq == pytest.approx(row.freq_hz, rel=0.01)
    assert zeta == pytest.approx(row.zeta, rel=0.01)


def structural(prediction, open_hz):
    rows = [p for p in prediction.poles if p.kind == "structure"]
    return min(rows, key=lambda p: abs(p.open_loop_freq_hz - open_hz))


def test_a_vanishing_delay_gives_the_undelayed_causal_loop():
    plant = two_mode_plant()
    f = [PpfFilter(31.7, 46.0, 0.15, 0.3)]
    eig = {}
    for delay in (0.0, 1e-9):
        p = dz.predict_loop(plant, f, -1, dz.DiscretizeSettings(fs=FS, delay=delay), margin=False)
        eig[delay] = np.sort_complex(p.eigenvalues[np.abs(p.eigenvalues) > 1e-6])
    np.testing.assert_allclose(eig[0.0], eig[1e-9], atol=1e-7)


# ---- the sampled closed loop ---------------------------------------------------------------


def test_closed_loop_poles_agree_with_free_decay_simulated_sample_by_sample(result):
    """Targeted, filter and untargeted in-band poles, on the identified and the truth plant."""
    for prediction in (result.identified, result.truth):
        rows = [structural(prediction, hz) for hz in (8.3, 33.2, 74.7, 132.8, 207.5, 298.8)]
        rows += [p for p in prediction.poles if p.kind == "filter"]
        for row in rows:
            check_against_free_decay(result, prediction, row)


def test_free_decay_holds_with_a_computational_delay(model, thesis_design):
    res = dz.discretize_filters(
        thesis_design.filters,
        thesis_design.sign,
        None,
        (model.A, model.B, model.C, model.D),
        thesis_design.pole_rows(),
        dz.DiscretizeSettings(fs=FS, delay=1.5),
    )
    assert res.identified is None
    for hz in (33.2, 74.7, 132.8):
        check_against_free_decay(res, res.truth, structural(res.truth, hz))


def test_thesis_design_at_2500_hz_multiplies_targeted_damping_and_tabulates_the_rest(result):
    """Table 6.1 on the model. Found (the z-plane values are pinned to the free-decay simulation
    above): the targeted modes' z-plane damping is 11.4x (33 Hz) and 3.1x (75 Hz) open loop and
    below the s-plane prediction, the filters' above it, as in the thesis. The untargeted modes'
    s-plane damping is at or above open loop, as the thesis says, but their z-plane damping is
    not uniformly below open loop: above it at 8.3 and 132.8 Hz (0.01282 > 0.0100, 0.01310 >
    0.0117), slightly below at 207.5 Hz (0.00843 < 0.0085) and 298.8 Hz (0.002998 < 0.0030)."""
    p = result.identified
    assert p.stable and p.max_abs_z < 1
    for hz, fold in ((33.2, 10.0), (74.7, 2.5)):
        row = structural(p, hz)
        assert row.zeta > fold * row.open_loop_zeta
        assert row.zeta < row.s_plane_zeta
    untargeted = [r for r in p.poles if r.kind == "structure" and not r.undersampled]
    untargeted = [
        r for r in untargeted if min(abs(r.open_loop_freq_hz - h) for h in (33.2, 74.7)) > 1
    ]
    assert len(untargeted) == 10
    for r in untargeted:
        assert np.isfinite([r.open_loop_zeta, r.s_plane_zeta, r.zeta]).all()
        assert r.s_plane_zeta >= r.open_loop_zeta * (1 - 1e-3)
    observed = {hz: structural(p, hz).zeta for hz in (8.3, 132.8, 207.5, 298.8)}
    assert observed[8.3] == pytest.approx(0.01282, abs=5e-6)
    assert observed[132.8] == pytest.approx(0.01310, abs=5e-6)
    assert observed[207.5] == pytest.approx(0.00843, abs=5e-6)
    assert observed[298.8] == pytest.approx(0.002998, abs=5e-7)
    filters = [r for r in p.poles if r.kind == "filter"]
    assert [round(r.open_loop_freq_hz, 1) for r in filters] == [48.1, 97.1]
    assert all(np.isfinite(r.s_plane_zeta) for r in filters)


def test_s_plane_column_is_read_from_the_design_group_as_stored(model, thesis_design, result):
    group = design_record(thesis_design, "model")["closed_loop"]
    p = dz.predict_loop((model.A, model.B, model.C, model.D), thesis_design.filters,
                        thesis_design.sign, dz.DiscretizeSettings(fs=FS), design_poles=group,
                        margin=False)  # fmt: skip
    got = [(r.s_plane_freq_hz, r.s_plane_zeta) for r in p.poles]
    assert got == [(r.s_plane_freq_hz, r.s_plane_zeta) for r in result.identified.poles]
    by_origin = {round(f, 6): z for f, z in zip(group["open_loop_freq_hz"], group["zeta"])}
    for r in p.poles:
        assert r.s_plane_zeta == by_origin[round(r.open_loop_freq_hz, 6)]


def test_modes_above_nyquist_keep_their_true_frequency(result):
    rows = [r for r in result.truth.poles if r.kind == "structure"]
    above = [r for r in rows if r.open_loop_freq_hz > FS / 2]
    assert len(above) == 8 and all(r.undersampled for r in above)
    assert not any(r.undersampled for r in rows if r.open_loop_freq_hz < FS / 2)
    for r in above:
        assert r.freq_hz == pytest.approx(r.open_loop_freq_hz, rel=1e-3)
        alias = pytest.approx(np.abs(np.log(r.z)) * FS / (2 * np.pi), rel=1e-6)
        assert r.freq_hz != alias  # not the principal logarithm's alias
    top = max(above, key=lambda r: r.open_loop_freq_hz)
    assert top.freq_hz == pytest.approx(3320.0, rel=2e-3)


def test_gain_margin_scales_every_filter_gain_to_the_unit_circle(result):
    p = result.truth
    g = p.gain_margin
    assert 1.0 < g < 2.0
    assert p.loop.max_abs_eigenvalue(g * (1 - 1e-6)) < 1 < p.loop.max_abs_eigenvalue(g * (1 + 1e-6))


def test_unstable_sampled_loop_is_refused_in_one_line_unless_allowed(model, thesis_design):
    loud = [f.with_gain(2 * f.gain) for f in thesis_design.filters]
    args = (loud, thesis_design.sign, None, (model.A, model.B, model.C, model.D), None)
    with pytest.raises(UnstableError, match="change fs, or pass allow_unstable=True") as info:
        dz.discretize_filters(*args, dz.DiscretizeSettings(fs=FS))
    assert "\n" not in str(info.value) and "truth" in str(info.value)
    res = dz.discretize_filters(*args, dz.DiscretizeSettings(fs=FS, allow_unstable=True))
    assert not res.truth.stable and res.truth.max_abs_z > 1 and res.truth.gain_margin < 1


# ---- the sampling-rate study -----------------------------------------------------------------


def test_sweep_tabulates_every_pole_against_fs_and_maps_the_two_thesis_rates(model, result):
    plant = (model.A, model.B, model.C, model.D)
    sweep = dz.sweep_fs(result.filters, result.sign, plant, *dz.parse_sweep("2500:17000:3"),
                        margins=False)  # fmt: skip
    assert sweep.freq_hz.shape == (3, len(result.truth.poles)) == sweep.zeta.shape
    np.testing.assert_allclose(sweep.fs, [2500.0, 9750.0, 17000.0])
    np.testing.assert_allclose(sweep.zeta[0], [r.zeta for r in result.truth.poles], rtol=1e-9)
    assert sweep.undersampled[0].sum() == 8 and not sweep.undersampled[-1].any()
    assert [m.fs for m in sweep.maps] == [3000.0, 17000.0]
    slow, fast = sweep.maps
    # faster sampling bunches the open-loop poles near z = 1 (Figures 3.7 and 3.8): the six
    # lowest modes (the first 12 poles, by frequency)
    assert (
        np.abs(fast.open_loop[:12] - 1).max() < 0.12 < 0.6 < np.abs(slow.open_loop[:12] - 1).max()
    )
    assert slow.closed_loop.size == result.truth.eigenvalues.size


@pytest.mark.parametrize(
    "spec", ["1000:2000", "a:2000:5", "2000:1000:5", "1000:2000:1", "0:1000:3", "1:2:3.5"]
)
def test_malformed_sweep_spec_is_a_parameter_error(spec):
    with pytest.raises(ParameterError) as info:
        dz.parse_sweep(spec)
    assert info.value.parameter == "sweep_fs"


# ---- the C header, the MATLAB dictionary, the stage group ----------------------------------


def test_record_survives_the_stage_file_and_gives_the_published_summary(model, result):
    plant = (model.A, model.B, model.C, model.D)
    sweep = dz.sweep_fs(result.filters, result.sign, plant, 3000.0, 17000.0, 2, margins=False)
    record = dz.discretize_record(result, sweep)
    data = stage_file_bytes(StageFile("z.h5", {"discretize": record}))
    group = parse_stage_bytes(data, "z.h5").groups["discretize"]
    assert group["fs"] == FS and group["method"] == "tustin" and group["delay"] == 0.0
    assert group["prewarp"] is False and group["sign"] == result.sign
    np.testing.assert_array_equal(group["controller"]["A"], result.controller.A)
    summary = discretize_summary(group)
    assert {"fs", "method", "closed_loop", "stable", "max_abs_z", "gain_margin", "truth"} <= set(
        summary
    )
    row_keys = {"freq_hz", "zeta", "kind", "open_loop_freq_hz", "undersampled"}
    assert all(row_keys <= set(r) for r in summary["closed_loop"] + summary["truth"]["closed_loop"])
    assert summary["closed_loop"][1]["zeta"] == pytest.approx(result.identified.poles[1].zeta)
    assert summary["stable"] is True and summary["truth"]["gain_margin"] > 1
    assert group["sweep"]["zeta"].shape == (2, len(result.truth.poles))
    assert group["sweep"]["undersampled"].dtype == bool
    np.testing.assert_array_equal(group["sweep"]["maps"]["map1"]["closed_loop"],
                                  sweep.maps[1].closed_loop)  # fmt: skip
    text = discretize_text(summary)
    assert "s-plane Hz" in text and "z-plane Hz" in text and "filter 2" in text
    assert "undersampled" in text and "truth plant" in text


# ---- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, parameter",
    [
        ({"method": "euler"}, "method"),
        ({"delay": -1.0}, "delay"),
        ({"delay": "abc"}, "delay"),
        ({"delay": float("nan")}, "delay"),
        ({"fs": -5.0}, "fs"),
        ({"fs": "fast"}, "fs"),
        ({"method": "zoh", "prewarp": True}, "prewarp"),
        ({"state_update": "gauss-seidel"}, "state_update"),
    ],
)
def test_bad_settings_are_parameter_errors_naming_the_parameter(kwargs, parameter):
    with pytest.raises(ParameterError) as info:
        dz.DiscretizeSettings(**kwargs)
    assert info.value.parameter == parameter and str(info.value).startswith(f"{parameter}: ")


def test_zero_delay_is_allowed_and_numeric_strings_are_read():
    assert dz.DiscretizeSettings(delay=0).delay == 0.0
    assert dz.DiscretizeSettings(delay="1.5").delay == 1.5


def test_fs_not_above_twice_the_highest_filter_names_both():
    with pytest.raises(ParameterError, match="^fs: ") as info:
        dz.discretize_filters(THESIS_FILTERS, 1, two_mode_plant(), None, None,
                      dz.DiscretizeSettings(fs=180.0))  # fmt: skip
    assert "180 Hz" in str(info.value) and "95.4 Hz" in str(info.value)


def test_sweep_below_twice_the_filters_names_the_sweep():
    with pytest.raises(ParameterError) as info:
        dz.sweep_fs(THESIS_FILTERS, 1, two_mode_plant(), 150.0, 2500.0, 3, margins=False)
    assert info.value.parameter == "sweep_fs" and "95.4 Hz" in str(info.value)


def test_system_control_statespace_and_matrices_discretize_alike():
    matrices = two_mode_plant()
    filters = [PpfFilter(31.7, 46.0, 0.15, 0.3)]
    settings = dz.DiscretizeSettings(fs=FS)
    ref = dz.discretize_filters(filters, 1, None, matrices, None, settings)
    sweep_ref = dz.sweep_fs(filters, 1, matrices, 1000.0, 3000.0, 2, map_fs=(3000.0,))
    map_ref = dz.pole_map(matrices, filters, 1, settings, 2000.0)
    for plant in (System(*matrices), control.ss(*matrices)):
        res = dz.discretize_filters(filters, 1, None, plant, None, settings)
        np.testing.assert_array_equal(res.truth.eigenvalues, ref.truth.eigenvalues)
        assert res.truth.poles == ref.truth.poles
        sweep = dz.sweep_fs(filters, 1, plant, 1000.0, 3000.0, 2, map_fs=(3000.0,))
        np.testing.assert_array_equal(sweep.zeta, sweep_ref.zeta)
        np.testing.assert_array_equal(sweep.gain_margin, sweep_ref.gain_margin)
        pm = dz.pole_map(plant, filters, 1, settings, 2000.0)
        np.testing.assert_array_equal(pm.closed_loop, map_ref.closed_loop)
        np.testing.assert_array_equal(pm.zeros, map_ref.zeros)


def test_the_design_result_s_own_pole_table_is_matched(model, thesis_design, result):
    again = dz.discretize_filters(
        thesis_design.filters,
        thesis_design.sign,
        identified_plant=(model.A, model.B[:, [0]], model.C, model.D[:, [0]]),
        design_poles=thesis_design.poles,
    )
    assert [(r.s_plane_freq_hz, r.s_plane_zeta) for r in again.identified.poles] == [
        (r.s_plane_freq_hz, r.s_plane_zeta) for r in result.identified.poles
    ]
    assert again.settings == dz.DiscretizeSettings() and again.truth is None


def test_a_discretization_needs_a_plant():
    with pytest.raises(ParameterError) as info:
        dz.discretize_filters(THESIS_FILTERS, 1)
    assert info.value.parameter == "identified_plant"


# ---- feedthrough compensation and the whole-band report ----------------------------------------


def small_loop(small_model, design, dc=None, **settings):
    """The design's filters on the small beam, identified (its one-input control path) and truth,
    compensated by ``dc`` (default the design's)."""
    m = small_model.system
    return dz.discretize_filters(
        design.filters, design.sign, (m.A, m.B[:, [0]], m.C, m.D[:, [0]]), m, design.poles,
        dz.DiscretizeSettings(fs=FS, **settings),
        feedthrough_compensation=design.feedthrough_compensation if dc is None else dc,
    )  # fmt: skip


def test_compensating_is_sampling_the_plant_whose_d_is_reduced_by_dc(small_model, small_design):
    """Both plants: the same eigenvalues and pole tables as the uncompensated loop on the plant
    with ``D[0, 0] - Dc``; and not those of the loop left uncompensated."""
    dc = small_design.feedthrough_compensation
    assert dc != 0
    compensated = small_loop(small_model, small_design)
    m = small_model.system
    shifted = (m.A, m.B, m.C, m.D - [[dc, 0.0]])
    oracle = dz.discretize_filters(
        small_design.filters, small_design.sign, (m.A, m.B[:, [0]], m.C, m.D[:, [0]] - dc),
        shifted, small_design.poles, dz.DiscretizeSettings(fs=FS),
    )  # fmt: skip
    assert compensated.feedthrough_compensation == dc and oracle.feedthrough_compensation == 0.0
    for got, want in (
        (compensated.identified, oracle.identified),
        (compensated.truth, oracle.truth),
    ):
        np.testing.assert_allclose(
            np.sort_complex(got.eigenvalues), np.sort_complex(want.eigenvalues), atol=1e-12
        )
        np.testing.assert_allclose(
            [(p.freq_hz, p.zeta) for p in got.poles], [(p.freq_hz, p.zeta) for p in want.poles],
            rtol=1e-9,
        )  # fmt: skip
        assert got.stable and got.gain_margin == pytest.approx(want.gain_margin, rel=1e-6)
    plain = small_loop(small_model, small_design, 0.0, allow_unstable=True)
    assert not plain.truth.stable  # the gains were designed for the compensated plant
    record = dz.discretize_record(compensated)
    assert record["feedthrough_compensation"] == dc
    assert discretize_summary(record)["feedthrough_compensation"] == dc


@pytest.mark.parametrize("delay", [0.0, 1.0])
def test_a_run_at_the_targeted_mode_is_reduced_as_the_truth_report_says(
    small_model, small_design, delay
):
    """``simulate`` (the compiled loop, compensating in the controller) with a sine at the
    targeted mode and ideal converters: the sensor's reduction is the truth report's change at
    the mode, within 0.05 dB; the controller's input ``y - Dc u_held`` drops by the causal loop's
    own closed/open ratio (the sensitivity alone), more than the reading does."""
    from ppftool import simulate
    from ppftool.run import RunSettings, Sine
    from ppftool.run_metrics import sine_phasor

    dc = small_design.feedthrough_compensation
    z = small_loop(small_model, small_design, delay=delay)
    mode = next(m for m in z.truth.spillover.modes if m.targeted)
    c = z.controller
    run = simulate(
        small_model.system,
        (c.A, c.B, c.C, c.D),
        fs=FS,
        sign=z.sign,
        disturbances=[Sine(mode.freq_hz, 0.1)],
        settings=RunSettings(
            duration=4.0, t_on=1.0, delay=delay, saturation=None, adc_bits=0, dac_bits=0
        ),
        feedthrough_compensation=dc,
    )
    assert run.stable and run.feedthrough_compensation == dc
    assert run.metrics.reduction_db == pytest.approx(-mode.change_at_mode_db, abs=0.05)
    m = int(np.floor(delay))
    held = np.concatenate([np.zeros(m + 1), run.u[: run.u.size - m - 1]])
    before, after = (run.t > 0.5) & (run.t < 1.0), run.t > 3.0
    read = [
        abs(sine_phasor(run.t[w], (run.y - dc * held)[w], mode.freq_hz)) for w in (before, after)
    ]
    loop = z.truth.loop
    S = loop.frequency_response([mode.freq_hz], 1.0) / loop.frequency_response([mode.freq_hz], 0.0)
    assert 20 * np.log10(read[0] / read[1]) == pytest.approx(-20 * np.log10(abs(S[0])), abs=0.05)
    assert 20 * np.log10(read[0] / read[1]) > run.metrics.reduction_db + 3


def test_the_sampled_loop_is_refused_over_the_amplification_limit_unless_allowed(
    small_model, small_design
):
    free = small_loop(small_model, small_design)
    lift = free.identified.spillover.max_amplification_db
    worst = max(lift, free.truth.spillover.max_amplification_db)
    with pytest.raises(HarmfulDesignError) as info:
        small_loop(small_model, small_design, max_amplification_db=worst - 0.1)
    message = str(info.value)
    assert "the sampled loop on the" in message and "plant at 2500 Hz amplifies" in message
    assert f"above max_amplification_db {worst - 0.1:g} dB" in message and "\n" not in message
    small_loop(small_model, small_design, max_amplification_db=worst + 0.1)
    allowed = small_loop(small_model, small_design, max_amplification_db=worst - 0.1,
                         allow_unstable=True)  # fmt: skip
    assert allowed.truth.spillover == free.truth.spillover
    assert dz.DiscretizeSettings(max_amplification_db="3").max_amplification_db == 3.0
    with pytest.raises(ParameterError) as info:
        dz.DiscretizeSettings(max_amplification_db="loud")
    assert info.value.parameter == "max_amplification_db"


def test_a_sampled_loop_that_does_not_reduce_its_targeted_mode_is_refused(small_model):
    weak = [PpfFilter(33.2, 48.1, 0.15, 1e-3)]  # stable, and nearly no loop at all
    m = small_model.system
    with pytest.raises(HarmfulDesignError, match=r"the sampled loop on the truth plant at 2500 Hz "
                       r"harms the targeted mode at 33\.2 Hz"):  # fmt: skip
        dz.discretize_filters(weak, -1, None, m, None, dz.DiscretizeSettings(fs=FS))
    allowed = dz.discretize_filters(weak, -1, None, m, None,
                                    dz.DiscretizeSettings(fs=FS, allow_unstable=True))  # fmt: skip
    assert allowed.truth.stable and allowed.truth.spillover.harmed_targets()


def test_the_record_and_summary_carry_both_plants_whole_band_reports(small_model, small_design):
    result = small_loop(small_model, small_design)
    record = dz.discretize_record(result)
    data = stage_file_bytes(StageFile("z.h5", {"discretize": record}))
    summary = discretize_summary(parse_stage_bytes(data, "z.h5").groups["discretize"])
    for part, prediction in ((summary, result.identified), (summary["truth"], result.truth)):
        report = prediction.spillover
        assert part["max_amplification_db"] == report.max_amplification_db
        assert part["max_amplification_hz"] == report.max_amplification_hz
        assert part["spillover"] == report.rows()
        assert all(isinstance(r["targeted"], bool) for r in part["spillover"])
    text = discretize_text(summary)
    assert text.count("whole band: largest amplification") == 2
    assert "feedthrough compensation" in text


# ---- PPF_T8.C's in-place state update --------------------------------------------------------


@pytest.fixture(scope="module")
def in_place(model, thesis_design):
    truth = (model.A, model.B, model.C, model.D)
    return dz.discretize_filters(
        thesis_design.filters, thesis_design.sign, None, truth, thesis_design.pole_rows(),
        dz.DiscretizeSettings(fs=FS, state_update="in-place"),
    )  # fmt: skip


def test_in_place_poles_are_the_free_decay_of_the_c_code_s_own_update_order(in_place, result):
    """The targeted and the filter poles of the in-place prediction against the C order's free
    decay; and the order matters: the poles move from the simultaneous update's."""
    for open_hz in (33.2, 74.7):
        row = structural(in_place.truth, open_hz)
        periods = float(np.clip(3.0 / (2 * np.pi * row.zeta), 10, 60))
        samples = int(periods * FS / row.freq_hz)
        trace = simulate_free_response(
            in_place.truth, in_place.coefficients(), in_place.sign, row, samples, in_place=True
        )
        freq, zeta = free_decay(trace, FS)
        assert freq == pytest.approx(row.freq_hz, rel=0.01)
        assert zeta == pytest.approx(row.zeta, rel=0.01)
        simultaneous = structural(result.truth, open_hz)
        assert abs(row.zeta / simultaneous.zeta - 1) > 0.02


def test_in_place_coefficients_are_the_filters_mapping_and_the_controller_their_update(
    in_place, result
):
    """The C loop keeps the simultaneous update's coefficients; the controller the prediction
    and run use is what the C order makes of them, output for output on a random input."""
    np.testing.assert_array_equal(in_place.coefficients().A, result.controller.A)
    np.testing.assert_array_equal(in_place.coefficients().B, result.controller.B)
    k, c = in_place.controller, in_place.coefficients()
    y = np.random.default_rng(3).standard_normal(400)
    x_lin, x_c = np.zeros(k.n_states), np.zeros(k.n_states)
    for yk in y:
        assert (k.C @ x_lin)[0] + k.D[0, 0] * yk == pytest.approx((c.C @ x_c)[0] + c.D[0, 0] * yk)
        x_lin = k.A @ x_lin + k.B[:, 0] * yk
        for i in (0, 2):
            x_c[i] = c.A[i, i] * x_c[i] + c.A[i, i + 1] * x_c[i + 1] + c.B[i, 0] * yk
            x_c[i + 1] = (
                c.A[i + 1, i] * x_c[i] + c.A[i + 1, i + 1] * x_c[i + 1] + c.B[i + 1, 0] * yk
            )
    np.testing.assert_allclose(x_lin, x_c, rtol=1e-12, atol=1e-12 * np.abs(x_c).max())


def test_the_state_update_is_recorded_only_when_in_place_and_read_back(in_place, result):
    assert "state_update" not in dz.discretize_record(result)
    record = dz.discretize_record(in_place)
    assert record["state_update"] == "in-place"
    back = dz.discretization_from_record(record)
    assert back.settings.state_update == "in-place"
    np.testing.assert_array_equal(back.controller.A, in_place.controller.A)
    np.testing.assert_array_equal(back.blocks[1].A, in_place.blocks[1].A)
    assert dz.discretization_from_record(dz.discretize_record(result)).settings.state_update == (
        "simultaneous"
    )
