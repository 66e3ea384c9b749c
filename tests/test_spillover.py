"""The whole-band report (ppftool.numerics.spillover) and the compensated plant it is made on
(Plant.compensated): the continuous sensitivity against python-control's closed loop and a
single mode's closed form, the largest amplification against a brute-force scan, the sampled
report against the causal loop's own disturbance response closed and open, and the report's
parts (targets, damping rows, what counts as harmed)."""

import control
import numpy as np
import pytest
import scipy.optimize

from ppftool.numerics.continuous_loop import PpfFilter, certify, controller_state_space
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.sampling import frequency_response as sampled_frequency_response
from ppftool.numerics.spillover import (
    ModeChange,
    Spillover,
    closed_loop_damping,
    continuous_spillover,
    sampled_spillover,
    spillover_report,
    targeted_modes,
)
from ppftool.numerics.system import System

FS = 2500.0


def one_mode(f0=20.0, zeta=0.01, k=1.0, kw=0.4, d=0.3):
    """``k w0^2 / (s^2 + 2 zeta w0 s + w0^2) + d`` (control) and ``kw w0^2 / (...)``
    (disturbance), as a two-input plant."""
    w0 = 2 * np.pi * f0
    A = [[0.0, 1.0], [-(w0**2), -2 * zeta * w0]]
    B = [[0.0, 0.0], [k * w0**2, kw * w0**2]]
    return plant_from_state_space((A, B, [[1.0, 0.0]], [[d, 0.0]]))


def db(x):
    return 20 * np.log10(np.abs(x))


def modal_response(system, freq_hz):
    """``C (j w - A)^-1 B + D`` of a SISO python-control system on many frequencies, through its
    own eigen-decomposition (no ppftool code)."""
    lam, V = np.linalg.eig(system.A)
    b = np.linalg.solve(V, system.B)[:, 0]
    c = (system.C @ V)[0]
    s = 2j * np.pi * np.asarray(freq_hz)[:, None]
    return (c * b / (s - lam)).sum(axis=1) + system.D[0, 0]


# ---- the compensated plant -------------------------------------------------------------------


def test_the_compensated_plant_is_g_minus_dc_and_keeps_the_disturbance_path():
    f0, zeta, k, d = 20.0, 0.01, 1.0, 0.3
    plant = one_mode(f0, zeta, k, d=d)
    f = np.array([0.0, 3.0, 19.0, 20.0, 57.0, 400.0])
    w, w0 = 2 * np.pi * f, 2 * np.pi * f0
    G = k * w0**2 / (w0**2 - w**2 + 2j * zeta * w0 * w) + d  # closed form
    for dc in (0.3, 0.1, -0.2):
        q = plant.compensated(dc)
        np.testing.assert_allclose(q.response(f), G - dc, rtol=1e-12, atol=1e-12)
        assert q.control_dc_gain() == pytest.approx(k + d - dc, rel=1e-12)
        np.testing.assert_array_equal(q.B, plant.B)
        np.testing.assert_array_equal(q.D[:, 1], plant.D[:, 1])
    assert plant.D[0, 0] == d  # the plant itself is left alone


# ---- the continuous report -------------------------------------------------------------------


def test_continuous_report_is_python_control_s_closed_loop_over_the_open_loop(
    small_model, small_design
):
    """At every mode, the report's change against python-control's loop: the uncompensated
    plant (the sensor as read) closed by the compensated controller ``u = sign K (y - Dc u)``
    (an algebraic loop, solved by ``feedback``), disturbance -> sensor closed over open; and
    ``1 / (1 - sign G K)`` for the compensated input ``y - Dc u``. The largest change of the
    reading against a fine scan of python-control's closed/open ratio refined by a bounded search.
    """
    r = small_design
    dc = r.feedthrough_compensation
    assert r.compensation == "plant" and dc != 0
    raw = plant_from_state_space(small_model.system)
    P = control.ss(raw.A, raw.B, raw.C, raw.D)
    bank = controller_state_space(r.filters)
    K = control.ss(bank.A, bank.B, bank.C, bank.D)
    Kc = control.feedback(r.sign * K, dc, sign=-1)  # y -> u with y_c = y - Dc u
    on_control = control.ss(Kc.A, Kc.B, np.vstack([Kc.C, 0 * Kc.C]), np.vstack([Kc.D, [[0.0]]]))
    closed = control.feedback(P, on_control, sign=1)  # the disturbance input stays open
    G = control.ss(raw.A, raw.B[:, [0]], raw.C, raw.D[:, [0]] - dc)  # the compensated path

    closed_w, open_w = closed[0, 1], P[0, 1]

    def reading(f):
        f = np.atleast_1d(f)
        return modal_response(closed_w, f) / modal_response(open_w, f)

    report = r.spillover
    assert report is not None and len(report.modes) == 6
    for m in report.modes:
        s = 2j * np.pi * m.freq_hz
        assert db(reading(m.freq_hz)[0]) == pytest.approx(m.change_at_mode_db, abs=1e-6)
        # the controller's input changes by S alone, not what the sensor reads
        compensated_input = db(1.0 / (1.0 - r.sign * G(s) * K(s)))
        assert abs(compensated_input - m.change_at_mode_db) > 0.05
    targeted = [m for m in report.modes if m.targeted]
    assert [round(m.freq_hz, 1) for m in targeted] == [33.2]
    assert targeted[0].change_at_mode_db < -1 and not targeted[0].harmed

    top = report.band_hz[1]
    assert top == pytest.approx(min(FS / 2, 1.2 * max(m.freq_hz for m in report.modes)))
    # from 0.01 Hz: the model's disturbance patch has no static response (0/0 at DC)
    grid = np.linspace(0.01, top, 20001)
    lift = db(reading(grid))
    k = int(np.argmax(lift))
    best = scipy.optimize.minimize_scalar(
        lambda f: -db(reading(f))[0],
        bounds=(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]),
        method="bounded",
        options={"xatol": 1e-9},
    )
    assert report.max_amplification_db <= -best.fun + 1e-9
    assert report.max_amplification_db == pytest.approx(-best.fun, abs=0.01)
    assert report.max_amplification_hz == pytest.approx(best.x, abs=0.05)


@pytest.mark.parametrize("dc", [0.3, 0.0, 0.1])
def test_one_filter_on_one_mode_matches_the_closed_form(dc):
    """A mode ``k w0^2 / (s^2 + 2 zeta w0 s + w0^2)`` with feedthrough d = 0.3, compensated by
    ``dc`` (all of it, none, part): the reading changes by ``1 / (1 - G K')``, ``G`` the plant as
    read and ``K' = sign K / (1 + sign dc K)`` the compensated controller, with ``G(j w0) =
    -j k / (2 zeta) + d``; the peak change and the largest change against closed-form scans."""
    f0, zeta, k, kw, d = 20.0, 0.01, 1.0, 0.4, 0.3
    plant = one_mode(f0, zeta, k, kw, d).compensated(dc)
    flt = PpfFilter(f0, 1.1 * f0, 0.15, 0.3)
    sign = 1
    poles = certify(plant, [flt], sign, (1.0, 1000.0)).poles
    report = continuous_spillover(plant, [flt], sign, poles, 1000.0, dc)
    (mode,) = report.modes
    w0, wf = 2 * np.pi * f0, flt.omega

    def change(w):
        G = k * w0**2 / (w0**2 - w**2 + 2j * zeta * w0 * w) + d
        K = flt.gain * wf**2 / (wf**2 - w**2 + 2j * flt.zeta * wf * w)
        return 1 / (1 - G * sign * K / (1 + sign * dc * K))

    at_mode = 1 / (1 - (-1j * k / (2 * zeta) + d) * sign * flt.response(1j * w0) /
                   (1 + sign * dc * flt.response(1j * w0)))  # fmt: skip
    assert change(w0) == pytest.approx(at_mode, rel=1e-9)
    assert mode.change_at_mode_db == pytest.approx(db(at_mode), abs=1e-9)
    assert mode.targeted and mode.zeta_open == pytest.approx(zeta, rel=1e-9)
    assert mode.zeta_closed > 2 * zeta and not mode.harmed
    # the mode's band: within 20 % of it (no neighbour; the band's top is 1.2 f0)
    w = 2 * np.pi * np.linspace(f0 / 1.2, 1.2 * f0, 400001)
    T = kw * w0**2 / (w0**2 - w**2 + 2j * zeta * w0 * w)
    assert mode.peak_change_db == pytest.approx(db(T * change(w)).max() - db(T).max(), abs=0.01)
    # the largest change from DC to the band's top
    assert report.band_hz == pytest.approx((0.0, 1.2 * f0))
    f = np.linspace(0.0, 1.2 * f0, 200001)
    lift = db(change(2 * np.pi * f))
    j = int(np.argmax(lift))
    best = scipy.optimize.minimize_scalar(
        lambda x: -db(change(2 * np.pi * x)),
        bounds=(f[max(j - 1, 0)], f[min(j + 1, f.size - 1)]),
        method="bounded",
    )
    assert report.max_amplification_db == pytest.approx(-best.fun, abs=0.01)
    assert report.max_amplification_hz == pytest.approx(best.x, abs=0.05)
    assert report.max_amplification_db <= -best.fun + 1e-9


# ---- the sampled report ----------------------------------------------------------------------


def discretized(model, design, dc, **settings):
    from ppftool.discretize import DiscretizeSettings, discretize_filters

    return discretize_filters(
        design.filters, design.sign, None, model.system, None,
        DiscretizeSettings(fs=FS, **settings), feedthrough_compensation=dc,
    )  # fmt: skip


def loop_ratio(loop, freq_hz, output=None):
    """Disturbance -> ``output`` (default the loop's own, the controller's input) of the causal
    loop, closed over open (scale 1 over scale 0)."""
    C = loop.C if output is None else output
    ratio = []
    for scale in (1.0, 0.0):
        system = System(loop.matrix(scale), loop.B, C, np.zeros((1, 1)), loop.dt)
        ratio.append(sampled_frequency_response(system, freq_hz)[:, 0, 0])
    return ratio[0] / ratio[1]


def test_sampled_change_at_each_mode_is_the_causal_loop_s_closed_over_open_response(
    small_model, small_design
):
    """Uncompensated, the sensor is the loop's own output: at every mode the change is the
    causal loop's disturbance response at scale 1 over scale 0; the largest change against the
    ratio on a scan refined by a bounded search."""
    from ppftool.design import design_filters

    plain = design_filters(small_model.system, [33.0], feedthrough_compensation="none")
    z = discretized(small_model, plain, 0.0)
    report, loop = z.truth.spillover, z.truth.loop
    assert len(report.modes) == 6
    for m in report.modes:
        assert db(loop_ratio(loop, [m.freq_hz])[0]) == pytest.approx(m.change_at_mode_db, abs=1e-6)
    grid = np.linspace(0.5, report.band_hz[1], 8001)
    k = int(np.argmax(db(loop_ratio(loop, grid))))
    best = scipy.optimize.minimize_scalar(
        lambda f: -db(loop_ratio(loop, [f]))[0], bounds=(grid[k - 1], grid[k + 1]),
        method="bounded",
    )  # fmt: skip
    assert report.max_amplification_db == pytest.approx(-best.fun, abs=0.02)
    assert report.max_amplification_hz == pytest.approx(best.x, abs=0.05)


def test_compensated_sampled_report_is_of_the_reading_not_of_the_controller_input(small_model):
    """Compensated, the loop's output is the controller's input ``y - Dc u_held``; the report is
    of the reading ``y``: the loop's states read through the uncompensated feedthrough. Half the
    feedthrough is compensated, so the held control stays a state of the loop (with all of it
    the control feedthrough left is 0 and the loop drops it)."""
    from ppftool.design import design_filters

    dc = 0.5 * small_model.system.D[0, 0]
    design = design_filters(small_model.system, [33.0], feedthrough_compensation=dc)
    assert design.compensation == "value" and design.feedthrough_compensation == dc
    z = discretized(small_model, design, dc)
    loop = z.truth.loop
    n = loop.n_plant + loop.n_controller  # the held control, then the held disturbance
    reading = loop.C.copy()
    reading[0, n] += dc  # y = y_c + Dc u_held
    # the reading row is the uncompensated loop's (the same filters)
    as_read = discretized(small_model, design, 0.0, allow_unstable=True).truth.loop
    np.testing.assert_allclose(reading, as_read.C, rtol=0, atol=1e-15)
    for m in z.truth.spillover.modes:
        f = [m.freq_hz]
        assert db(loop_ratio(loop, f, reading)[0]) == pytest.approx(m.change_at_mode_db, abs=1e-6)
    targeted = next(m for m in z.truth.spillover.modes if m.targeted)
    assert abs(db(loop_ratio(loop, [targeted.freq_hz])[0]) - targeted.change_at_mode_db) > 0.5
    # near the continuous report at 2500 Hz, not equal to it
    designed = next(m for m in design.spillover.modes if m.targeted)
    assert targeted.change_at_mode_db == pytest.approx(designed.change_at_mode_db, abs=1.0)
    assert targeted.change_at_mode_db != designed.change_at_mode_db


def test_sampled_spillover_called_directly_is_the_stage_s(small_model, small_design):
    r = small_design
    dc = r.feedthrough_compensation
    z = discretized(small_model, r, dc)
    plant = plant_from_state_space(small_model.system).compensated(dc)
    again = sampled_spillover(
        plant, z.truth.plant, z.controller, r.filters, r.sign, z.truth.poles, dc, 1
    )
    assert again == z.truth.spillover


# ---- the parts -------------------------------------------------------------------------------


def test_each_target_takes_the_nearest_mode_within_five_percent():
    freq = [8.3, 33.2, 74.7, 132.8]
    assert targeted_modes(freq, [33.0, 75.0]).tolist() == [False, True, True, False]
    assert targeted_modes(freq, [33.2 * 1.049]).tolist() == [False, True, False, False]
    assert not targeted_modes(freq, [33.2 * 1.06]).any()
    assert targeted_modes([], [33.0]).tolist() == []


def test_closed_loop_damping_reads_the_structural_row_of_each_mode(small_design):
    rows = small_design.poles
    structural = [p for p in rows if p.kind == "structure"]
    freq = [p.open_loop_freq_hz for p in structural]
    np.testing.assert_array_equal(closed_loop_damping(freq, rows), [p.zeta for p in structural])
    # a frequency no row descends from is NaN; a filter row is never taken
    filt = next(p for p in rows if p.kind == "filter")
    assert np.isnan(closed_loop_damping([50.0, filt.open_loop_freq_hz], rows)).all()


@pytest.mark.parametrize(
    "zeta_closed, change, harmed",
    [
        (0.02, -1.0, False),  # exactly the minimum reduction
        (0.02, -0.99, True),  # a sine reduced by less than 1 dB
        (0.0099, -20.0, True),  # less damped than open loop
        (0.01, -3.0, False),  # as damped: not less
        (np.nan, -3.0, True),  # no branch matched: unknown damping counts as harm
    ],
)
def test_a_mode_is_harmed_when_less_damped_or_a_sine_at_it_drops_less_than_1_db(
    zeta_closed, change, harmed
):
    m = ModeChange(33.0, True, 0.01, zeta_closed, -5.0, change)
    assert m.harmed is harmed


def test_report_rows_amplified_and_harmed_targets():
    modes = (
        ModeChange(8.3, False, 0.01, 0.012, 1.9, -3.7),
        ModeChange(33.2, True, 0.0078, 0.05, -12.8, -19.4),
        ModeChange(74.7, True, 0.014, 0.02, -0.3, -0.5),
    )
    report = Spillover(modes, 10.0, 29.1, (0.0, 90.0))
    assert [r["freq_hz"] for r in report.rows()] == [8.3, 33.2, 74.7]
    assert set(report.rows()[0]) == {
        "freq_hz", "targeted", "zeta_open", "zeta_closed", "peak_change_db", "change_at_mode_db"
    }  # fmt: skip
    assert report.amplified() == modes[:1] and report.amplified(2.0) == ()
    assert report.harmed_targets() == modes[2:]


def test_a_constant_loop_gain_lifts_every_frequency_alike():
    """spillover_report on a made-up loop: T a lightly damped mode, S = 1 / (1 - 0.5)."""
    w0 = 2 * np.pi * 10.0

    def responses(f):
        w = 2 * np.pi * np.asarray(f)
        T = w0**2 / (w0**2 - w**2 + 2j * 0.01 * w0 * w)
        return T, np.full(w.shape, 2.0 + 0j)

    r = spillover_report([10.0], [0.01], [0.02], [True], responses, top=30.0)
    assert r.band_hz == (0.0, 30.0)
    (m,) = r.modes
    assert m.peak_change_db == pytest.approx(db(2.0), abs=1e-12)
    assert m.change_at_mode_db == pytest.approx(db(2.0), abs=1e-12)
    assert r.max_amplification_db == pytest.approx(db(2.0), abs=1e-12)
    assert m.harmed  # a targeted mode that a loop lifts
