"""ppftool.plots: each figure on tiny data, its axes and what it draws; no pyplot state."""

import subprocess
import sys
from pathlib import Path

import figure_data as fd
import numpy as np
import pytest
from matplotlib.figure import Figure

from ppftool import plots


def db(h):
    return 20 * np.log10(np.abs(h))


def labelled(ax):
    return {
        line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")
    }


def test_importing_and_drawing_leave_the_backend_and_pyplot_alone():
    # a fresh interpreter on a non-default backend, as a notebook on its own backend
    code = (
        "import matplotlib; matplotlib.use('svg')\n"
        "import matplotlib.pyplot as plt\n"
        "import numpy as np\n"
        "import ppftool.plots\n"
        "fig = ppftool.plots.draw_run(np.arange(3.0), np.ones(3), np.zeros(3), None)\n"
        "data = ppftool.plots.figure_bytes(fig, 'png')\n"
        "print(matplotlib.get_backend(), plt.get_fignums(), data[:4] == b'\\x89PNG')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["svg", "[]", "True"]


def test_no_module_of_the_package_selects_a_backend_or_uses_pyplot():
    package = Path(plots.__file__).parent
    for path in package.rglob("*.py"):
        source = path.read_text()
        assert "matplotlib.use(" not in source, path
        assert (
            "import matplotlib.pyplot" not in source
            and "from matplotlib import pyplot" not in source
        ), path


def test_model_figure_draws_both_paths_the_modes_and_the_table():
    fig = plots.draw_model(fd.model_data())
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    mag, phase, table = fig.axes
    lines = labelled(mag)
    assert set(lines) == {"control -> sensor", "disturbance -> sensor"}
    np.testing.assert_allclose(lines["control -> sensor"].get_ydata(), db(fd.H))
    np.testing.assert_allclose(lines["disturbance -> sensor"].get_ydata(), db(0.3 * fd.H))
    assert len(mag.get_lines()) == 2 + 2  # the two paths and a line at each mode
    assert len(phase.get_lines()) == 2 and phase.get_xscale() == "log"
    assert not table.axison and len(table.tables) == 1


@pytest.mark.parametrize("with_model", [False, True])
def test_measure_figure_is_magnitude_phase_and_coherence(with_model):
    coherence = np.linspace(0.5, 1.0, fd.F.size)
    fig = plots.draw_measure(fd.F, fd.H, coherence, 1.1 * fd.H if with_model else None)
    mag, phase, coh = fig.axes
    assert len(mag.get_lines()) == (2 if with_model else 1)
    np.testing.assert_allclose(mag.get_lines()[0].get_ydata(), db(fd.H))
    if with_model:
        np.testing.assert_allclose(mag.get_lines()[1].get_ydata(), db(1.1 * fd.H))
    np.testing.assert_array_equal(coh.get_lines()[0].get_ydata(), coherence)
    assert coh.get_ylim() == (0, 1.05)


@pytest.mark.parametrize("steps", [1, 3])
def test_design_figure_has_one_locus_per_step_and_the_open_and_closed_loop(steps):
    data = fd.design_data(steps)
    fig = plots.draw_design(data)
    assert len(fig.axes) == steps + 1
    frf = fig.axes[-1]
    lines = labelled(frf)
    assert set(lines) == {"open loop", "closed loop (predicted)"}
    np.testing.assert_allclose(lines["closed loop (predicted)"].get_ydata(), db(0.5 * fd.H))
    locus = fig.axes[0]
    # branches in the upper half plane (two of three) with their start marks, and the chosen +
    assert len(locus.get_lines()) == 2 * 2 + 1
    chosen = locus.get_lines()[-1]
    upper = data.steps[0]["chosen_poles"][data.steps[0]["chosen_poles"].imag > 0]
    np.testing.assert_allclose(chosen.get_ydata(), upper.imag / (2 * np.pi))


@pytest.mark.parametrize("with_frf", [False, True])
def test_run_figure_marks_the_switch_on(with_frf):
    t, y, u, t_on, frf = fd.run_data(with_frf)
    fig = plots.draw_run(t, y, u, t_on, frf)
    assert len(fig.axes) == (3 if with_frf else 2)
    sensor, control = fig.axes[:2]
    np.testing.assert_array_equal(sensor.get_lines()[0].get_ydata(), y)
    np.testing.assert_array_equal(control.get_lines()[0].get_ydata(), u)
    assert list(labelled(sensor)) == ["control on"]
    assert labelled(sensor)["control on"].get_xdata()[0] == t_on
    if with_frf:
        np.testing.assert_allclose(fig.axes[2].get_lines()[1].get_ydata(), db(0.5 * fd.H))


def test_identify_figure_is_limited_to_the_band_and_marks_poles_and_zeros():
    freq, H, H_fit, poles, zeros, fmin, fmax = fd.identify_data()
    mag, phase = plots.draw_identify(freq, H, H_fit, poles, zeros, fmin, fmax).axes
    band = (freq >= fmin) & (freq <= fmax)
    np.testing.assert_array_equal(mag.get_lines()[0].get_xdata(), freq[band])
    marks = [line.get_xdata()[0] for line in mag.get_lines()[2 : 2 + len(poles) + len(zeros)]]
    np.testing.assert_allclose(marks, np.abs(np.concatenate([poles, zeros])) / (2 * np.pi))
    assert {"measured", "identified model", "poles", "zeros"} == set(labelled(mag))


def test_discretize_figure_without_and_with_a_sweep():
    single = plots.draw_discretize(fd.discretize_prediction(), 2500.0)
    assert len(single.axes) == 1
    (ax,) = single.axes
    assert ax.get_aspect() == 1.0
    z = fd.discretize_prediction()["closed_loop"]["z"]
    filter_mark = labelled(ax)["closed loop (filter)"]
    np.testing.assert_allclose(filter_mark.get_xdata(), z[1:].real)
    swept = plots.draw_discretize(fd.discretize_prediction(), 2500.0, fd.discretize_sweep())
    assert len(swept.axes) == 3
    # the maps in rate order (map0 at 500 Hz first), then damping against fs per pole
    assert swept.axes[0].get_title() == "z-plane at 500 Hz"
    damping = swept.axes[2]
    assert damping.get_yscale() == "log" and len(damping.get_lines()) == 2
    np.testing.assert_array_equal(damping.get_lines()[1].get_ydata(), [0.1, 0.12, 0.13])


@pytest.mark.parametrize("fmt, magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_figure_bytes_renders_every_format(fmt, magic):
    assert fmt in plots.FORMATS
    assert plots.figure_bytes(plots.draw_run(*fd.run_data()), fmt).startswith(magic)
