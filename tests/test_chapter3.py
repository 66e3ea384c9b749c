"""Chapter 3's velocity-feedback and sampled-locus computations, against closed forms and
python-control."""

import control
import numpy as np
import pytest

from ppftool.chapters import chapter3_analysis, chapter3_dvf, chapter3_sampled, figures
from ppftool.numerics.continuous_loop import PpfFilter

# three collocated modes, rad/s, with the actuator between modes 2 and 3
OMEGA = 2 * np.pi * np.array([10.0, 40.0, 90.0])
ZETA = np.array([0.01, 0.02, 0.01])
PHI = np.array([1.0, 3.0, 5.0])
ACTUATOR_HZ = 60.0


def test_ideal_velocity_feedback_never_crosses_the_axis():
    A0, E = chapter3_dvf.velocity_feedback(*chapter3_dvf.structure(OMEGA, ZETA, PHI, True))
    assert chapter3_dvf.stability_limit(lambda g: A0 + g * E, upper=1e6) == np.inf


def test_velocity_feedback_through_an_actuator_goes_unstable_where_python_control_says():
    A, B, C = chapter3_dvf.structure(OMEGA, ZETA, PHI, True, ACTUATOR_HZ, 0.3)
    A0, E = chapter3_dvf.velocity_feedback(A, B, C)
    limit = chapter3_dvf.stability_limit(lambda g: A0 + g * E, lower=1e-8, rtol=1e-12)
    assert np.isfinite(limit)
    plant = control.ss(A, B, C, 0)
    for scale, stable in ((1 - 1e-6, True), (1 + 1e-6, False)):
        poles = control.feedback(plant, scale * limit).poles()  # negative feedback u = -g y
        assert (np.max(poles.real) < 0) == stable
    # the mode above the actuator's corner is the one that crosses
    loop = chapter3_dvf.Loop("dvf", A0, E, None, limit)
    assert abs(chapter3_dvf.first_unstable(loop).imag) == pytest.approx(OMEGA[2], rel=0.05)


def test_ppf_with_the_actuator_cancelled_in_its_numerator_has_the_dc_bound_of_eqn_3_24():
    A, B, C = chapter3_dvf.structure(OMEGA, ZETA, PHI, False, ACTUATOR_HZ, 0.3)
    A0, E = chapter3_dvf.ppf_feedback(A, B, C, 15.0, 0.15, ACTUATOR_HZ, 0.3)
    limit = chapter3_dvf.stability_limit(lambda g: A0 + g * E, rtol=1e-12)
    assert limit == pytest.approx(1 / np.sum(PHI**2 / OMEGA**2), rel=1e-8)
    # and the actuator's poles are closed-loop poles at any gain (cancelled, not moved)
    wa = 2 * np.pi * ACTUATOR_HZ
    actuator = complex(-0.3 * wa, wa * np.sqrt(1 - 0.09))
    assert np.min(np.abs(np.linalg.eigvals(A0 + 0.5 * limit * E) - actuator)) < 1e-6 * wa


def test_ppf_through_the_actuator_matches_python_control_closed_loop():
    A, B, C = chapter3_dvf.structure(OMEGA, ZETA, PHI, False, ACTUATOR_HZ, 0.3)
    A0, E = chapter3_dvf.ppf_feedback(A, B, C, 15.0, 0.15)
    wf = 2 * np.pi * 15.0
    k = control.tf([wf**2], [1, 2 * 0.15 * wf, wf**2])
    g = 0.3 / np.sum(PHI**2 / OMEGA**2)
    closed = control.feedback(control.ss(A, B, C, 0) * k, g, sign=1).poles()
    ours = np.linalg.eigvals(A0 + g * E)
    assert np.sort_complex(ours) == pytest.approx(np.sort_complex(closed), rel=1e-7)


def one_mode_with_actuator():
    w, wa = 2 * np.pi * 30.0, 2 * np.pi * 400.0
    A = np.array(
        [[0, 1, 0, 0], [-(w**2), -0.02 * w, 1.0, 0], [0, 0, 0, 1], [0, 0, -(wa**2), -1.4 * wa]]
    )
    B = np.array([[0.0], [0.0], [0.0], [wa**2]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    return A, B, C


def test_sampled_locus_limit_and_exits_agree_with_python_controls_sampled_loop():
    A, B, C = one_mode_with_actuator()
    filt = PpfFilter(30.0, 40.0, 0.15, 1.0)
    fs = 1000.0
    zl = chapter3_sampled.z_locus(A, B, C, filt, fs, points=80, span=50.0, n_modal=2)
    assert 0 < zl.design_gain < zl.limit
    plant = control.sample_system(control.ss(A, B, C, 0), 1 / fs, "zoh")
    wf = filt.omega
    k = control.sample_system(control.tf([wf**2], [1, 2 * 0.15 * wf, wf**2]), 1 / fs, "tustin")
    sign = np.sign(control.dcgain(plant))
    for scale, stable in ((1 - 1e-5, True), (1 + 1e-5, False)):
        poles = control.feedback(plant * k, sign * scale * zl.limit, sign=1).poles()
        assert (np.max(np.abs(poles)) < 1) == stable
    # the mode's own DC crossing: the ZOH plant's DC gain is the continuous one's
    assert zl.limit == pytest.approx(zl.dc_bound, rel=1e-6)
    for _, gain in zl.exits:  # each exit gain puts an eigenvalue on the unit circle
        closed = control.feedback(plant * k, sign * gain, sign=1).poles()
        assert np.min(np.abs(np.abs(closed) - 1)) < 1e-3


def test_z_plane_and_tustin_designs_share_the_plant_and_differ_in_the_filter_pole():
    A, B, C = one_mode_with_actuator()
    filt = PpfFilter(30.0, 40.0, 0.15, 1.0)
    tustin = chapter3_sampled.z_locus(A, B, C, filt, 500.0, "tustin", 40, 20.0, n_modal=2)
    matched = chapter3_sampled.z_locus(A, B, C, filt, 500.0, "matched", 40, 20.0, n_modal=2)
    zf = matched.locus.poles[0, matched.filter_branch]
    s_f = complex(-0.15 * filt.omega, filt.omega * np.sqrt(1 - 0.15**2))
    assert zf == pytest.approx(np.exp(s_f / 500.0), abs=1e-9)  # placed directly in z
    assert abs(tustin.locus.poles[0, tustin.filter_branch] - zf) > 1e-3
    np.testing.assert_allclose(tustin.zeros, matched.zeros)


def test_undersampled_poles_land_where_the_folded_angle_says():
    A, B, C = one_mode_with_actuator()
    zl = chapter3_sampled.z_locus(
        A, B, C, PpfFilter(30.0, 40.0, 0.15, 1.0), 35.0, "tustin", 30, 5.0, n_modal=2
    )
    (row,) = chapter3_sampled.undersampled(zl, chapter3_analysis.excess_at(A, B, C, 35.0))
    s = complex(-0.01 * 2 * np.pi * 30, 2 * np.pi * 30 * np.sqrt(1 - 1e-4))
    assert row.z == pytest.approx(np.conj(np.exp(s / 35.0)), abs=1e-9)  # 309 deg, mirrored: 51
    assert chapter3_sampled.quadrant(row.z) == "I"
    assert chapter3_sampled.quadrant(-0.5 + 0.1j) == "II"


def test_excess_zero_paths_do_not_depend_on_the_grid():
    # the adaptive steps follow each zero wherever the base grid is coarse
    A, B, C = one_mode_with_actuator()
    coarse = chapter3_analysis.excess_zeros(A, B, C, fs_low=300.0, points=12)
    fine = chapter3_analysis.excess_zeros(A, B, C, fs_low=300.0, points=200)
    np.testing.assert_allclose(coarse.z[-1], fine.z[-1], atol=1e-9)
    assert coarse.fs.size > 12  # steps were halved
    assert np.all(np.diff(coarse.fs) < 0)


def test_root_loci_figure_draws_every_panel():
    poles = np.array([[-1 + 1j, -1 - 1j], [-2 + 1j, -2 - 1j]])
    panel = {"title": "t", "poles": poles, "marks": [("m", poles[1])], "box": (-3, 1, -2, 2)}
    fig = figures.root_loci([panel, dict(panel, zeros=np.array([0.5]))], z_plane=True)
    assert len(fig.axes) == 2
    line = next(x for x in fig.axes[0].get_lines() if x.get_label() == "m")
    np.testing.assert_allclose(line.get_xdata(), poles[1].real)
