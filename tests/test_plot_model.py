"""The /model and /measure figures (``frf``) and what every figure shares (plotting.common):
the numbers drawn against the stage file's state space solved here, the phase wrapped or
unwrapped, the modes marked and tabled, overlays, limits, the legend's place."""

import numpy as np
import pytest
from helpers import run_commands
from matplotlib.figure import Figure

from ppftool.errors import ParameterError, StageFileError
from ppftool.plotting import PlotOptions, Source, common, measure, model
from ppftool.stagefile import read_stage_file


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """m.h5 (four modes), m2.h5 (the same beam on springs), frf.h5 (m.h5 measured), read."""
    folder = tmp_path_factory.mktemp("plot_model")
    run_commands(
        folder,
        ("model", "--modes", "4", "-o", "m.h5"),
        ("model", "--modes", "4", "--support-stiffness", "50", "-o", "m2.h5"),
        ("measure", "m.h5", "--duration", "20", "--nperseg", "8192", "-q", "-o", "frf.h5"),
    )
    return {name: read_stage_file(str(folder / name)) for name in ("m.h5", "m2.h5", "frf.h5")}


def frf(record, freq_hz, column):
    """C (j w I - A)^-1 B + D of one input, solved directly."""
    A, B, C, D = (np.asarray(record[k]) for k in "ABCD")
    eye = np.eye(A.shape[0])
    return np.array(
        [
            (C @ np.linalg.solve(2j * np.pi * f * eye - A, B[:, column]) + D[:, column])[0]
            for f in freq_hz
        ]
    )


def labelled(ax):
    return {
        line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")
    }


def data_lines(ax):
    """The lines drawn in data coordinates (not the lines across the axes at the modes)."""
    return [line for line in ax.get_lines() if line.get_transform() == ax.transData]


def test_model_magnitude_is_each_inputs_frf_solved_from_the_state_space(files):
    record = files["m.h5"].groups["model"]
    mag, phase, _ = model.draw_frf([Source("m.h5", files["m.h5"])], PlotOptions()).axes
    lines = labelled(mag)
    assert set(lines) == {"control -> sensor", "disturbance -> sensor"}
    for column, label in enumerate(("control -> sensor", "disturbance -> sensor")):
        f = lines[label].get_xdata()
        np.testing.assert_allclose(
            lines[label].get_ydata(), 20 * np.log10(np.abs(frf(record, f, column))), atol=1e-9
        )
    assert (
        mag.get_xscale() == "log"
        and mag.get_xlabel() == ""
        and phase.get_xlabel() == "frequency, Hz"
    )


def test_model_phase_is_wrapped_by_default_and_unwrapped_on_request(files):
    record = files["m.h5"].groups["model"]
    source = [Source("m.h5", files["m.h5"])]
    wrapped = data_lines(model.draw_frf(source, PlotOptions()).axes[1])
    unwrapped = data_lines(model.draw_frf(source, PlotOptions(unwrap=True)).axes[1])
    for column in (0, 1):
        f = wrapped[column].get_xdata()
        H = frf(record, f, column)
        y = wrapped[column].get_ydata()
        drawn = np.isfinite(y)
        # the same angle, within one 360-degree window about the DC phase (180: a negative gain)
        np.testing.assert_allclose(
            np.exp(1j * np.radians(y[drawn])), (H / np.abs(H))[drawn], atol=1e-9
        )
        assert y[drawn].min() >= 0.0 - 1e-9 and y[drawn].max() <= 360.0 + 1e-9
        # broken (NaN) exactly where the wrapped phase jumps, so no vertical strokes are drawn
        jumps = np.abs(np.diff(np.degrees(np.angle(H)) % 360)) > 180
        assert np.count_nonzero(~drawn) == np.count_nonzero(jumps)
        np.testing.assert_allclose(
            unwrapped[column].get_ydata(), np.degrees(np.unwrap(np.angle(H))), atol=1e-9
        )
    # the disturbance path turns through more than a full circle: only unwrapped shows it
    assert (
        np.ptp(unwrapped[1].get_ydata())
        > 360
        >= np.nanmax(wrapped[1].get_ydata()) - np.nanmin(wrapped[1].get_ydata())
    )


def test_model_marks_numbers_and_tables_every_mode(files):
    freq_hz = files["m.h5"].groups["model"]["freq_hz"]
    mag, _, table_axes = model.draw_frf([Source("m.h5", files["m.h5"])], PlotOptions()).axes
    marks = [
        line.get_xdata()[0] for line in mag.get_lines() if line.get_transform() != mag.transData
    ]
    np.testing.assert_allclose(marks, freq_hz)
    assert [t.get_text() for t in mag.texts] == ["1", "2", "3", "4"]
    (table,) = table_axes.tables
    cells = table.get_celld()
    assert [cells[(n + 1, 1)].get_text().get_text() for n in range(4)] == [
        f"{f:.1f}" for f in freq_hz
    ]


def test_model_overlay_draws_each_file_dashed_and_tables_both(files):
    sources = [Source("m.h5", files["m.h5"]), Source("m2.h5", files["m2.h5"])]
    mag, phase, table_axes = model.draw_frf(sources, PlotOptions()).axes
    lines = labelled(mag)
    assert set(lines) == {
        f"{p} -> sensor, {f}" for p in ("control", "disturbance") for f in ("m.h5", "m2.h5")
    }
    assert lines["control -> sensor, m2.h5"].get_linestyle() == "--"
    assert (
        lines["control -> sensor, m.h5"].get_color()
        == lines["control -> sensor, m2.h5"].get_color()
    )
    assert len(data_lines(phase)) == 4
    cells = table_axes.tables[0].get_celld()
    assert cells[(0, 3)].get_text().get_text() == "Hz (2)"
    second = files["m2.h5"].groups["model"]["freq_hz"][0]
    assert cells[(1, 3)].get_text().get_text() == f"{second:.1f}"
    assert "(1) m.h5\n(2) m2.h5" in [t.get_text() for t in table_axes.texts]


def test_model_xlim_refits_y_to_what_it_shows_and_title_replaces_the_default(files):
    source = [Source("m.h5", files["m.h5"])]
    whole = model.draw_frf(source, PlotOptions()).axes[0]
    zoom = model.draw_frf(source, PlotOptions(xlim=(20.0, 50.0), title="Mode 2")).axes[0]
    assert zoom.get_xlim() == (20.0, 50.0) and zoom.get_title() == "Mode 2"
    shown = np.concatenate(
        [
            line.get_ydata()[(line.get_xdata() >= 20) & (line.get_xdata() <= 50)]
            for line in data_lines(zoom)
        ]
    )
    low, high = zoom.get_ylim()
    assert low <= shown.min() and shown.max() <= high
    assert high - low < 0.8 * np.subtract(*whole.get_ylim()[::-1])
    assert [t.get_text() for t in zoom.texts] == ["2"]  # the 33 Hz mode alone is in range
    kept = model.draw_frf(source, PlotOptions(xlim=(20.0, 50.0), ylim=(-60.0, 0.0))).axes[0]
    assert kept.get_ylim() == (-60.0, 0.0)


def test_measure_figure_draws_the_files_lines_and_the_model_solved_here(files):
    record = files["frf.h5"].groups["measure"]
    freq_hz, H = record["freq_hz"], record["H"]
    mag, phase, coh = measure.draw_frf(
        [Source("frf.h5", files["frf.h5"])], PlotOptions(with_model=True)
    ).axes
    lines = labelled(mag)
    assert set(lines) == {"measured (H1)", "model (/model)"}
    np.testing.assert_allclose(lines["measured (H1)"].get_ydata(), 20 * np.log10(np.abs(H)))
    model_H = frf(files["frf.h5"].groups["model"], freq_hz, 0)
    np.testing.assert_allclose(
        lines["model (/model)"].get_ydata(), 20 * np.log10(np.abs(model_H)), rtol=1e-9
    )
    np.testing.assert_array_equal(coh.get_lines()[0].get_ydata(), record["coherence"])
    assert coh.get_ylim() == (0, 1.05) and mag.get_xlim()[0] == pytest.approx(1.0)
    assert "H1" in mag.get_title() and f"{record['n_averages']} averages" in mag.get_title()
    assert mag.get_legend() is not None and coh.get_legend() is None


def test_measure_with_model_needs_model(files):
    record = {k: v for k, v in files["frf.h5"].groups.items() if k != "model"}
    alone = type(files["frf.h5"])(name="alone.h5", groups=record)
    measure.draw_frf([Source("alone.h5", alone)], PlotOptions())  # without the model: fine
    with pytest.raises(
        StageFileError, match="plot --with-model needs /model .* alone.h5 holds measure"
    ):
        measure.draw_frf([Source("alone.h5", alone)], PlotOptions(with_model=True))


def test_measure_overlay_labels_every_files_coherence_in_a_legend(files):
    sources = [Source("a.h5", files["frf.h5"]), Source("b.h5", files["frf.h5"])]
    mag, _, coh = measure.draw_frf(sources, PlotOptions()).axes
    assert set(labelled(coh)) == {"coherence, a.h5", "coherence, b.h5"}
    assert {t.get_text() for t in coh.get_legend().get_texts()} == set(labelled(coh))
    assert set(labelled(mag)) == {"measured (H1), a.h5", "measured (H1), b.h5"}


def _axes_with(points_xy):
    fig = Figure(figsize=(4, 3), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(*points_xy, ".", label="data")
    return fig, ax


def test_place_legend_stays_inside_where_a_corner_is_empty():
    rng = np.random.default_rng(1)
    fig, ax = _axes_with(rng.uniform(0, 0.5, (2, 400)))  # the lower left quarter only
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    legend = common.place_legend(ax)
    fig.draw_without_rendering()
    box, axes_box = legend.get_window_extent(), ax.get_window_extent()
    assert axes_box.x0 <= box.x0 and box.x1 <= axes_box.x1
    assert common.count_points(ax, box) == (400, 0)


def test_place_legend_goes_outside_when_every_place_inside_covers_data():
    rng = np.random.default_rng(2)
    fig, ax = _axes_with(rng.uniform(0, 1, (2, 4000)))  # everywhere
    legend = common.place_legend(ax)
    fig.draw_without_rendering()
    box, axes_box = legend.get_window_extent(), ax.get_window_extent()
    assert box.x0 >= axes_box.x1
    assert common.count_points(ax, box)[1] == 0
    inside = ax.legend(loc="best")  # the best matplotlib finds inside covers plenty
    fig.draw_without_rendering()
    assert common.count_points(ax, inside.get_window_extent())[1] > 0.01 * 4000


def test_apply_limits_refuses_a_non_positive_limit_on_a_log_axis():
    ax = Figure().add_subplot()
    ax.semilogx([1.0, 10.0], [1.0, 2.0])
    with pytest.raises(ParameterError, match="this axis is logarithmic: expected limits above 0"):
        common.apply_limits(ax, PlotOptions(xlim=(0.0, 5.0)))
    common.apply_limits(ax, PlotOptions(xlim=(2.0, 5.0), ylim=(-1.0, 3.0)))  # linear y: fine
    assert ax.get_xlim() == (2.0, 5.0) and ax.get_ylim() == (-1.0, 3.0)


def test_phase_line_breaks_at_wraps_only():
    phase = np.array([0.0, 90.0, 179.0, -179.0, -90.0, 10.0])
    np.testing.assert_array_equal(common.phase_line(phase), [0.0, 90.0, 179.0, np.nan, -90.0, 10.0])
    np.testing.assert_array_equal(common.phase_line(phase[:3]), phase[:3])
