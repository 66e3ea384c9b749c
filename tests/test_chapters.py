"""The chapter pages: built from small stage files, their numbers are the files' numbers."""

import json
import os
import re

import figure_data as fd
import numpy as np
import pytest
from helpers import run_cli

from ppftool.chapters import build, chapter3_analysis, figures, options, summary_lines
from ppftool.chapters.common import fixed, load, num, thesis


def ppf(*args):
    result = run_cli(*args)
    assert result.returncode == 0, result.stderr.decode()
    return result


def show(path):
    return json.loads(ppf("show", path, "--json").stdout)


def table_rows(page: str, first_header: str) -> list[list[str]]:
    """The body rows of the Markdown table whose first header cell is ``first_header``."""
    lines = page.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = re.split(r"(?<!\\)\|", line.strip()[1:-1])
        rows.append([c.strip().replace("\\|", "|") for c in cells])
    return rows


def assert_tables_well_formed(page: str) -> None:
    """Every Markdown table row has as many cells as its header (a bare | would add one)."""
    width = None
    for line in page.splitlines():
        if not line.startswith("|"):
            width = None
            continue
        cells = len(re.split(r"(?<!\\)\|", line.strip()[1:-1]))
        width = cells if width is None else width
        assert cells == width, line


# --------------------------------------------------------------------------------------------
# the thesis's numbers


def test_every_thesis_number_has_a_cited_source():
    def walk(item, cited, path):
        if isinstance(item, dict):
            cited = cited or "source" in item
            numbers = [k for k, v in item.items() if isinstance(v, int | float)]
            assert cited or not numbers, f"{path}: {numbers} without a source"
            for key, value in item.items():
                walk(value, cited, f"{path}/{key}")
        elif isinstance(item, list):
            for k, value in enumerate(item):
                walk(value, cited, f"{path}/{k}")

    for chapter in ("chapter3", "chapter4", "chapter5", "chapter6"):
        walk(thesis()[chapter], False, chapter)


def test_design_options_carry_the_thesis_ratios_of_table_6_2(tmp_path):
    ppf("model", "--modes", "8", "-o", tmp_path / "beam.h5")
    stage = load(tmp_path, "beam.h5")
    words = options.design_options("three", stage)
    ratios = [float(words[i + 1]) for i, w in enumerate(words) if w == "--ratio"]
    # Table 6.2's frequencies over Table 6.1's open-loop poles
    assert ratios == pytest.approx([166.0 / 127.9, 94.0 / 73.4, 46.0 / 31.7], rel=1e-5)
    targets = [float(words[i + 1]) for i, w in enumerate(words) if w == "--target"]
    modes = {m["n"]: m["freq_hz"] for m in stage.show["model"]["modes"]}
    assert targets == pytest.approx([modes[4], modes[3], modes[2]], rel=1e-5)


def test_sine_options_use_the_thesis_amplitude_or_the_stated_assumption(tmp_path):
    ppf("model", "--modes", "8", "-o", tmp_path / "beam.h5")
    stage = load(tmp_path, "beam.h5")
    mode2 = stage.show["model"]["modes"][1]["freq_hz"]
    assert options.sine_options("one", 2, stage) == ["--disturbance", f"sine:{mode2:.6g}:0.3"]
    assert options.sine_options("one", 2, stage, thesis_frequency=True) == [
        "--disturbance",
        "sine:32:0.3",
    ]
    amp = options.ASSUMED_AMPLITUDE_V
    assert options.sine_options("three", 4, stage)[1].endswith(f":{amp:g}")


def test_clamp_stiffness_puts_mode_1_at_the_measured_9_45_hz(tmp_path):
    ppf("model", "--modes", "8", "-o", tmp_path / "beam.h5")
    words = options.clamp_options(load(tmp_path, "beam.h5"))
    ppf("model", "--modes", "8", *words, "-o", tmp_path / "clamp.h5")
    assert show(tmp_path / "clamp.h5")["model"]["modes"][0]["freq_hz"] == pytest.approx(
        9.45, abs=1e-4
    )


# --------------------------------------------------------------------------------------------
# chapter 3's own computations


@pytest.mark.parametrize("ratio", ["tuned", 0.6, 1.45, 2.5])
def test_scalar_ppf_loop_is_stable_exactly_below_unit_gain(ratio):
    # Eqn. 3.17: Routh-Hurwitz on (s^2 + 2 zs ws s + ws^2)(s^2 + 2 zf wf s + wf^2) = g ws^2 wf^2
    locus = chapter3_analysis.scalar_locus(0.02, 0.2, ratio)
    assert locus["limit"] == pytest.approx(1.0, abs=1e-9)


def test_excess_zeros_of_a_relative_degree_4_plant_tend_to_the_euler_frobenius_roots():
    # one mode through a second-order actuator: relative degree 4, three sampling zeros whose
    # Ts -> 0 limits are the roots of z^3 + 11 z^2 + 11 z + 1 (Astrom, Hagander & Sternby 1984)
    w, wa = 2 * np.pi * 30.0, 2 * np.pi * 400.0
    A = np.array(
        [[0, 1, 0, 0], [-(w**2), -0.02 * w, 1.0, 0], [0, 0, 0, 1], [0, 0, -(wa**2), -1.4 * wa]]
    )
    B = np.array([[0.0], [0.0], [0.0], [wa**2]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    ex = chapter3_analysis.excess_zeros(A, B, C, fs_low=2000.0, points=40)
    assert ex.relative_degree == 4
    expected = np.sort(np.roots([1, 11, 11, 1]).real)
    assert np.sort(ex.limits.real) == pytest.approx(expected, abs=2e-3)
    assert np.abs(ex.limits.imag).max() < 1e-6


# --------------------------------------------------------------------------------------------
# pages built from small stage files


def test_chapter4_page_numbers_are_the_model_files_numbers(tmp_path):
    ppf("model", "--modes", "8", "-o", tmp_path / "beam.h5")
    page = build(4, tmp_path).read_text()
    assert_tables_well_formed(page)
    data = show(tmp_path / "beam.h5")["model"]
    rows = table_rows(page, "mode")
    assert [r[0] for r in rows] == [str(m["n"]) for m in data["modes"]]
    for row, mode, zero in zip(rows, data["modes"], data["zeros"]):
        assert row[1] == fixed(mode["freq_hz"], 2)
        assert row[4] == fixed(mode["zeta"], 4)
        assert row[5] == fixed(zero["freq_hz"], 2)
    # the thesis's own number beside: the n^2 law through its 3320 Hz mode 20
    assert rows[7][2] == fixed(3320.0 * (8 / 20) ** 2, 2)
    assert f"DC gain {num(data['dc_gain'])} V/V" in page
    assert (tmp_path / "fig4_mode_shapes.png").stat().st_size > 0


def one_filter_design(folder, name):
    """An 8-mode beam.h5 and the thesis's one-filter design on it in ``name``; the beam's stage."""
    ppf("model", "--modes", "8", "-o", folder / "beam.h5")
    beam = load(folder, "beam.h5")
    design = options.design_options("one", beam)
    ppf("design", folder / "beam.h5", "--plant", "model", *design, "-o", folder / name)
    return beam


@pytest.mark.slow  # a whole page built from its stage files
def test_chapter3_page_bound_and_margins_are_the_design_files_numbers(tmp_path):
    one_filter_design(tmp_path, "one.h5")
    page = build(3, tmp_path).read_text()
    assert_tables_well_formed(page)
    d = show(tmp_path / "one.h5")["design"]
    row = table_rows(page, "design")[0]
    assert row[:5] == [
        "one",
        "1",
        fixed(d["dc_loop_gain"], 4),
        fixed(1 / d["dc_loop_gain"], 4),
        fixed(d["gain_margin"], 4),
    ]
    # the scalar bound against the thesis's g < 1
    for scalar in table_rows(page, "case"):
        assert scalar[2] == "1.000000000" and scalar[3] == "1.0"
    assert "*(sweep.h5 was not built.)*" in page


@pytest.mark.slow  # a whole page built from its stage files
def test_chapter6_page_reductions_and_margins_are_the_run_files_numbers(tmp_path):
    beam = one_filter_design(tmp_path, "one_rule.h5")
    ppf("discretize", tmp_path / "one_rule.h5", "-o", tmp_path / "one_rule_z.h5")
    for mode in (2, 3):
        ppf(
            "run",
            tmp_path / "one_rule_z.h5",
            *options.sine_options("one", mode, beam),
            "--duration",
            "3",
            "-o",
            tmp_path / f"one_rule_mode{mode}.h5",
        )
    page = build(6, tmp_path).read_text()
    assert_tables_well_formed(page)

    runs = [r for r in table_rows(page, "filters") if r[0] == "one"]
    assert len(runs) == 2
    for row, mode in zip(runs, (2, 3)):
        r = show(tmp_path / f"one_rule_mode{mode}.h5")["run"]
        assert row[4] == fixed(r["reduction_db"], 1)
    # beside the thesis's 15 dB, with the difference stated
    reduction = show(tmp_path / "one_rule_mode2.h5")["run"]["reduction_db"]
    assert runs[0][2] == "15.0"
    assert runs[0][5] == f"{reduction - 15.0:+.1f} dB"
    d = show(tmp_path / "one_rule.h5")["design"]
    assert f"`one_rule`: gain margin {fixed(d['gain_margin'], 3)}" in page
    design_row = table_rows(page, "design")[0]
    assert design_row[4] == fixed(d["filters"][0]["freq_hz"], 2)
    assert design_row[6] == num(d["filters"][0]["gain"])
    assert design_row[8] == "46.0 / 1.450"  # the thesis's filter, its ratio
    assert "*(two_rule_z.h5 was not built.)*" in page
    assert re.search(r"!\[[^]]*\]\(fig6_one_filter_sines\.png\)", page)
    assert (tmp_path / "fig6_one_filter_sines.png").stat().st_size > 0


# --------------------------------------------------------------------------------------------
# the chapter figures (ppftool.chapters.figures) on tiny data


@pytest.mark.parametrize(
    "name, make, n_axes",
    [
        ("scalar_locus", lambda: figures.scalar_locus(fd.scalar_loci(2)), 2),
        ("scalar_locus_one", lambda: figures.scalar_locus(fd.scalar_loci(1)), 1),
        (
            "pole_maps",
            lambda: figures.pole_maps([fd.z_map(500.0), fd.z_map(2500.0)], [0.2, 0.1]),
            4,
        ),
        ("pole_maps_one", lambda: figures.pole_maps([fd.z_map(500.0)], [0.2]), 2),
        ("pole_path", lambda: figures.pole_path(fd.pole_path()), 2),  # and its colour bar
        ("excess_zeros", lambda: figures.excess_zero_paths(*fd.excess_zeros()), 2),
        ("damping", lambda: figures.damping_vs_rate(fd.discretize_sweep(), [0, 1], 100.0), 2),
        ("mode_shapes", lambda: figures.mode_shapes(fd.mode_shape_facts()), 1),
        (
            "model_against_measured",
            lambda: figures.model_against_measured(
                fd.F, fd.H, np.ones(fd.F.size), 1.1 * fd.H, ("measured", "model")
            ),
            2,
        ),
        ("sine_tests", lambda: figures.sine_tests(fd.sine_panels(3), "sines"), 3),
        ("open_closed_frf", lambda: figures.open_closed_frf(fd.F, fd.H, 0.5 * fd.H), 1),
    ],
)
def test_each_chapter_figure_is_a_figure_that_saves_as_png(tmp_path, name, make, n_axes):
    from matplotlib.figure import Figure

    fig = make()
    assert isinstance(fig, Figure) and len(fig.axes) == n_axes
    figures.save(fig, tmp_path / f"{name}.png")
    assert (tmp_path / f"{name}.png").read_bytes().startswith(b"\x89PNG")


def labelled_line(ax, label):
    return next(line for line in ax.get_lines() if line.get_label() == label)


def test_chapter_figures_draw_the_data_they_are_given():
    mag = figures.open_closed_frf(fd.F, fd.H, 0.5 * fd.H, (fd.F, fd.H, 0.25 * fd.H)).axes[0]
    lines = {line.get_label(): line.get_ydata() for line in mag.get_lines()}
    np.testing.assert_allclose(lines["closed loop (predicted)"], 20 * np.log10(0.25 * np.abs(fd.H)))
    panels = fd.sine_panels(1)
    sensor = figures.sine_tests(panels, "sines").axes[0]
    # the first trace is drawn last (on top), the legend keeps the given order
    assert sensor.get_lines()[1].get_label() == "controlled"
    assert [t.get_text() for t in sensor.get_legend().get_texts()] == ["controlled", "uncontrolled"]
    loci = fd.scalar_loci(1)
    ax = figures.scalar_locus(loci).axes[0]
    at_one = labelled_line(ax, "g = 1")
    g = loci[0]["gains"]
    np.testing.assert_allclose(at_one.get_xdata(), loci[0]["poles"][np.argmin(np.abs(g - 1))].real)


def test_summary_has_one_line_per_chapter_with_its_files_and_span(tmp_path):
    folder = tmp_path / "chapter3"
    folder.mkdir()
    for name, made in [("beam.h5", 1000.0), ("one.h5", 1010.0), ("one.png", 1030.0)]:
        (folder / name).write_bytes(b"")
        os.utime(folder / name, (made, made))
    (folder / "README.md").write_text("# Chapter 3")
    os.utime(folder / "README.md", (1042.0, 1042.0))
    lines = summary_lines(tmp_path)
    assert len(lines) == 4
    assert lines[0] == (
        f"chapter3: {folder / 'README.md'} from 2 stage files and 1 figure, "
        "42 s from the oldest to the page"
    )
    assert lines[1] == f"chapter4: not built (no {tmp_path / 'chapter4' / 'README.md'})"
