"""The /discretize figures (ppftool.plotting.discretize): the z-plane, the whole-band report and
the sampling-rate sweep, each checked against what it draws from: the file's eigenvalues, the
ZOH plant's and the Tustin filters' poles in closed form, the grid's curves by their damping and
frequency."""

import numpy as np
import pytest
from helpers import SMALL_LOOP, run_cli, run_commands
from matplotlib.colors import to_rgba

from ppftool.errors import StageFileError
from ppftool.plotting import PlotOptions, Source, draw
from ppftool.plotting.common import figure_bytes
from ppftool.plotting.discretize import z_grid
from ppftool.stagefile import read_stage_file

FS = 2500.0


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """z.h5 (SMALL_LOOP's loop at 2500 Hz), z3.h5 (at 3000 Hz), zs.h5 (with a sweep from 2500 to
    3200 Hz), zlow.h5 (at 200 Hz: the 133 Hz mode above Nyquist) and ch3.h5 (a sweep from 3000
    to 17000 Hz), read."""
    folder = tmp_path_factory.mktemp("plot_discretize")
    run_commands(
        folder,
        *SMALL_LOOP,
        ("discretize", "d.h5", "--fs", "3000", "-o", "z3.h5"),
        ("discretize", "d.h5", "--fs", "2500", "--sweep-fs", "2500:3200:3", "-o", "zs.h5"),
        ("discretize", "d.h5", "--fs", "200", "--allow-unstable", "-o", "zlow.h5"),
        # chapter 3's sweep with its maps (3000 and 17000 Hz) among its rates
        ("discretize", "d.h5", "--sweep-fs", "3000:17000:8", "-o", "ch3.h5"),
    )
    names = ("z", "z3", "zs", "zlow", "ch3")
    return {n: read_stage_file(str(folder / f"{n}.h5")) for n in names} | {"folder": folder}


def _figure(files, kind, *names, **options):
    sources = [Source(f"{n}.h5", files[n]) for n in names]
    fig = draw(sources, "discretize", kind, PlotOptions(**options))
    assert figure_bytes(fig, "png")[:4] == b"\x89PNG"  # it renders
    return fig


def _points(ax, prefix: str) -> np.ndarray:
    """Every vertex of the lines of ``ax`` whose label starts with ``prefix``, as complex."""
    parts = [
        np.asarray(line.get_xdata(), float) + 1j * np.asarray(line.get_ydata(), float)
        for line in ax.get_lines()
        if line.get_label().startswith(prefix)
    ]
    return np.concatenate(parts) if parts else np.zeros(0, complex)


def _same_set(a, b, tol=1e-9) -> bool:
    """``a`` and ``b`` hold the same points (each within ``tol`` of one of the other's)."""
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    if a.size != b.size:
        return False
    return all(np.min(np.abs(b - x)) < tol for x in a) and all(
        np.min(np.abs(a - x)) < tol for x in b
    )


def _prediction(file) -> dict:
    z = file.groups["discretize"]
    return z[z["plant"]]


def _legend_labels(fig) -> set:
    return {t.get_text() for legend in fig.legends for t in legend.get_texts()} | {
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()
    }


# --------------------------------------------------------------------------------------------
# zplane


def test_zplane_draws_every_closed_loop_eigenvalue(files):
    fig = _figure(files, "zplane", "z")
    whole = fig.axes[0]
    p = _prediction(files["z"])
    drawn = _points(whole, "closed loop")
    assert _same_set(drawn, p["eigenvalues"])  # both half planes, filters and held inputs
    # structure and filter eigenvalues in their own colours
    colours = {line.get_label(): line.get_color() for line in whole.get_lines()}
    assert colours["closed loop, structure"] != colours["closed loop, filter"]
    assert colours["open loop, structure"] == colours["closed loop, structure"]


def test_zplane_open_loop_poles_are_the_zoh_plant_and_tustin_filters(files):
    """x: the ZOH plant's poles (the stored sampled plant's eigenvalues) and each filter's
    Tustin pole z = (1 + s T / 2) / (1 - s T / 2), both computed here independently."""
    fig = _figure(files, "zplane", "z")
    whole = fig.axes[0]
    p = _prediction(files["z"])
    plant_z = np.linalg.eigvals(p["plant"]["A"])
    assert _same_set(_points(whole, "open loop, structure"), plant_z[np.abs(plant_z) > 1e-12])
    f = files["z"].groups["discretize"]["filters"]
    w = 2 * np.pi * f["freq_hz"]
    s = np.concatenate([np.roots([1, 2 * zt * wi, wi**2]) for zt, wi in zip(f["zeta"], w)])
    tustin = (1 + s / (2 * FS)) / (1 - s / (2 * FS))
    assert _same_set(_points(whole, "open loop, filter"), tustin, tol=1e-9)


def test_zplane_zoom_holds_the_controlled_poles_and_labels(files):
    fig = _figure(files, "zplane", "z")
    whole, zoom = fig.axes[:2]
    rows = _prediction(files["z"])["closed_loop"]
    target = rows["z"][np.argmin(np.abs(rows["open_loop_freq_hz"] - 33.2))]
    x0, x1 = zoom.get_xlim()
    y0, y1 = zoom.get_ylim()
    assert x0 < target.real < x1 and y0 < target.imag < y1
    assert (x1 - x0) < 0.5 * np.ptp(whole.get_xlim())  # a zoom, not the whole plane
    texts = " ".join(t.get_text() for t in zoom.texts)
    assert "Hz" in texts and "ζ" in texts  # the grid's labels and the modes' moves
    for ax in (whole, zoom):
        assert ax.get_xlabel() == "Re z" and ax.get_ylabel() == "Im z"
    title = fig.get_suptitle()
    assert "2500 Hz" in title and "upper half plane rows" not in title
    # every labelled line in the legend, the legend outside the axes
    labels = [line.get_label() for line in whole.get_lines() if not line.get_label()[0] == "_"]
    assert labels and set(labels) <= _legend_labels(fig)
    assert not [line for line in zoom.get_lines() if not line.get_label().startswith("_")]


def test_zplane_rings_modes_above_nyquist(files):
    fig = _figure(files, "zplane", "zlow")
    whole = fig.axes[0]
    rows = _prediction(files["zlow"])["closed_loop"]
    under = rows["undersampled"]
    assert under.sum() >= 1  # the 133 Hz mode at 200 Hz
    (ring,) = [line for line in whole.get_lines() if line.get_label().startswith("above Nyquist")]
    assert _same_set(_points(whole, "above Nyquist"), np.concatenate(
        [rows["z"][under], np.conj(rows["z"][under])]))  # fmt: skip
    texts = [t.get_text() for t in whole.texts]
    for f in rows["freq_hz"][under]:
        assert f"{f:.0f} Hz" in texts  # the true frequency beside the aliased pole
    assert "above Nyquist" in fig.get_suptitle()


def test_zplane_overlay_twins_every_labelled_line(files):
    fig = _figure(files, "zplane", "z", "z3")
    whole = fig.axes[0]
    labels = [line.get_label() for line in whole.get_lines() if line.get_label()[0] != "_"]
    main = [label for label in labels if label.endswith(", z.h5")]
    assert main
    for label in main:
        assert label.replace(", z.h5", ", z3.h5 at 3000 Hz") in labels
    assert set(labels) <= _legend_labels(fig)
    p3 = _prediction(files["z3"])
    assert _same_set(_points(whole, "closed loop, structure, z3"),
                     p3["eigenvalues"][p3["eigenvalue_kind"] == "structure"])  # fmt: skip


def test_zplane_options(files):
    fig = _figure(files, "zplane", "z", xlim=(0.5, 1.05), ylim=(-0.5, 0.5), title="T")
    assert fig.axes[0].get_xlim() == (0.5, 1.05) and fig.axes[0].get_ylim() == (-0.5, 0.5)
    assert fig.get_suptitle() == "T"


@pytest.mark.parametrize("fs", [500.0, 2500.0])
def test_z_grid_curves_have_their_damping_and_frequency(fs):
    """Each dashed curve is one damping ratio, each dotted one natural frequency:
    s = fs ln z has -Re s / |s| = zeta, |s| / 2 pi = f."""
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    zetas, freqs = (0.1, 0.5, 0.9), (fs / 20, fs / 4, fs / 2)
    z_grid(ax, fs, freqs, zetas, (-1.1, 1.1, -1.1, 1.1))
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    dotted = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    assert len(dashed) == 2 * len(zetas) and len(dotted) == 2 * len(freqs)
    for lines, values, measure in (
        (dashed, zetas, lambda s: -s.real / np.abs(s)),
        (dotted, freqs, lambda s: np.abs(s) / (2 * np.pi)),
    ):
        for k, line in enumerate(lines):
            z = np.asarray(line.get_xdata()) + 1j * np.asarray(line.get_ydata())
            z = z[1:-1]  # the ends: z = 1 (s = 0) and the branch cut
            s = fs * (np.log(np.abs(z)) + 1j * np.abs(np.angle(z)))
            assert np.allclose(measure(s), values[k // 2], rtol=1e-9, atol=1e-12)
    labels = [t.get_text() for t in ax.texts]
    assert {f"ζ {z:g}" for z in zetas} <= set(labels)
    assert {f"{f:.4g} Hz" for f in freqs} <= set(labels)


# --------------------------------------------------------------------------------------------
# spillover


def test_spillover_bars_are_the_sampled_loops_report(files):
    fig = _figure(files, "spillover", "z")
    bars = fig.axes[0]
    report = _prediction(files["z"])["spillover"]
    heights = sorted(p.get_height() for p in bars.patches)
    assert np.allclose(heights, sorted(report["peak_change_db"]))
    assert "2500 Hz" in fig.get_suptitle()
    assert f"{float(_prediction(files['z'])['max_amplification_db']):+.1f} dB" in fig.get_suptitle()


# --------------------------------------------------------------------------------------------
# sweep


def test_sweep_maps_at_the_sweeps_own_rates(files):
    """The z-maps at the sweep's first and last rates; at the first (2500 Hz, the file's own
    rate) the closed-loop poles rebuilt from the sweep's rows are the prediction's table."""
    fig = _figure(files, "sweep", "zs")
    first, last, zoom, damping = fig.axes[:4]
    sweep = files["zs"].groups["discretize"]["sweep"]
    assert "2500 Hz" in first.get_title() and "3200 Hz" in last.get_title()
    rows = _prediction(files["zs"])["closed_loop"]
    table = np.concatenate([rows["z"], np.conj(rows["z"][np.abs(rows["z"].imag) > 0])])
    assert _same_set(_points(first, "closed loop"), table, tol=1e-9)
    # damping: one line per row, no colour twice, every row in the legend beside the axes
    lines = [
        line for line in damping.get_lines() if line.get_label().startswith(("struct", "filt"))
    ]
    assert len(lines) == len(sweep["kind"])
    colours = {to_rgba(line.get_color()) for line in lines}
    assert len(colours) == len(lines)
    for line, zeta in zip(lines, sweep["zeta"].T):
        assert np.array_equal(line.get_ydata(), zeta)
    legend = damping.get_legend()
    assert {line.get_label() for line in lines} <= {t.get_text() for t in legend.get_texts()}
    fig.draw_without_rendering()
    assert legend.get_window_extent().x0 >= damping.get_window_extent().x1  # beside the curves
    assert damping.get_xlabel() == "loop rate fs, Hz"


def test_sweep_needs_the_sweep_group(files):
    with pytest.raises(StageFileError, match="--sweep-fs"):
        draw([Source("z.h5", files["z"])], "discretize", "sweep", PlotOptions())
    result = run_cli("plot", "z.h5", "--kind", "sweep", "-o", "s.png", cwd=files["folder"])
    assert result.returncode == 1
    assert b"--sweep-fs" in result.stderr and not (files["folder"] / "s.png").exists()


def test_sweep_overlay_twins_every_row(files):
    fig = _figure(files, "sweep", "zs", "ch3")
    damping = fig.axes[3]
    labels = [line.get_label() for line in damping.get_lines()]
    main = [label for label in labels if label.endswith(", zs.h5")]
    assert len(main) == len(files["zs"].groups["discretize"]["sweep"]["kind"])
    for label in main:
        twin = label.replace(", zs.h5", ", ch3.h5")
        assert twin in labels
        line = next(x for x in damping.get_lines() if x.get_label() == twin)
        assert np.array_equal(line.get_xdata(), files["ch3"].groups["discretize"]["sweep"]["fs"])


# --------------------------------------------------------------------------------------------
# chapter 3's z-maps and damping against the rate


def test_chapter3_page_names_the_rates_its_maps_were_drawn_at(files, tmp_path):
    """The z-maps section says the rates of the maps it draws, and whether they are among the
    sweep's (3000:17000:8 holds 3000 and 17000 Hz; 2500:3200:3 does not)."""
    import shutil

    from ppftool.chapters import chapter3

    for name, among in (("ch3", True), ("zs", False)):
        folder = tmp_path / name
        folder.mkdir()
        shutil.copy(files["folder"] / f"{name}.h5", folder / "sweep.h5")
        page = chapter3.render(chapter3.read_files(folder), folder, fast=True)
        assert "## z-plane pole maps at 3000 and 17000 Hz" in page
        rates = len(files[name].groups["discretize"]["sweep"]["fs"])
        said = (
            f"two of the {rates} rates of the sweep" if among else f"not among the sweep's {rates}"
        )
        assert said in page
        first, last = files[name].groups["discretize"]["sweep"]["fs"][[0, -1]]
        assert f"first and last rates ({first:g} and {last:g} Hz)" in page


def test_chapter3_pole_maps_draw_each_map_on_a_grid(files):
    from ppftool.chapters import figures

    sweep = files["ch3"].groups["discretize"]["sweep"]
    maps = [sweep["maps"][k] for k in sorted(sweep["maps"])]
    fig = figures.pole_maps(maps, [0.1, 0.02])
    assert len(fig.axes) == 4
    for i, m in enumerate(maps):
        whole, zoom = fig.axes[i], fig.axes[2 + i]
        assert _same_set(_points(whole, "closed loop" if i == 0 else "_closed loop"),
                         m["closed_loop"])  # fmt: skip
        assert f"{m['fs']:g} Hz" in whole.get_title() and "ζ 0.5" in [
            t.get_text() for t in whole.texts
        ]
        y0, y1 = zoom.get_ylim()
        assert y0 < 0 < y1 < 0.5 and zoom.get_xlim()[1] > 1  # the upper half near z = 1
    (legend,) = fig.legends  # one, outside the axes
    assert [t.get_text() for t in legend.get_texts()] == [
        "open-loop poles", "zeros", "filter poles", "closed loop"]  # fmt: skip


def test_chapter3_damping_against_rate_has_distinct_rows_and_a_legend_beside(files):
    from ppftool.chapters import figures

    sweep = files["ch3"].groups["discretize"]["sweep"]
    rows = list(range(len(sweep["kind"])))
    fig = figures.damping_vs_rate(sweep, rows, 200.0, marks=(3000.0,))
    zeta_ax = fig.axes[0]
    lines = [
        line for line in zeta_ax.get_lines() if line.get_label().startswith(("struct", "filt"))
    ]
    assert len(lines) == len(rows)
    assert len({to_rgba(line.get_color()) for line in lines}) == len(rows)
    fig.draw_without_rendering()
    assert zeta_ax.get_legend().get_window_extent().x0 >= zeta_ax.get_window_extent().x1
