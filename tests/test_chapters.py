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


def table_rows(page: str, first_header: str, which: int = 0) -> list[list[str]]:
    """The body rows of the Markdown table whose first header cell is ``first_header`` (the
    ``which``-th such table, from 0)."""
    lines = page.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |")]
    start = starts[which]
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
    # one compensation word on the command line (the page lists the command as run)
    assert words[-2:] == ["--feedthrough-compensation", "none"]
    compensated = options.design_options("three", stage, compensation="plant")
    assert compensated == [*words[:-1], "plant"]
    assert compensated.count("--feedthrough-compensation") == 1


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
        (
            "findings_by_cause",
            lambda: figures.findings_by_cause([("a", 15.0, {"m": 6.0}), ("b", None, {"m": 3.0})]),
            1,
        ),
        (
            "reduction_sweeps",
            lambda: figures.reduction_sweeps(
                ["a", "b"],
                [15.0, None],
                ("delay", [0.0, 1.0], [[6, 7], [3, 2]]),
                ("corner", ["none", "1 kHz"], [[6, 6], [3, 3]]),
            ),  # fmt: skip
            2,
        ),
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


# --------------------------------------------------------------------------------------------
# chapter 6 on both beams: the findings, the causes, the same-sample loop


def _sampled_two_filter_stage(feedthrough):
    """A ``two_rule_z``-like stage (only its ``/discretize`` group): two filters on the two-mode
    plant with control feedthrough ``feedthrough``, sampled at 2500 Hz."""
    from types import SimpleNamespace

    from helpers import two_mode_plant

    from ppftool import discretize as dz
    from ppftool.numerics.continuous_loop import PpfFilter

    filters = (PpfFilter(73.4, 95.4, 0.18, 0.2), PpfFilter(31.7, 46.0, 0.15, 0.2))
    settings = dz.DiscretizeSettings(fs=2500.0)
    plant = two_mode_plant(feedthrough)
    truth = dz.predict_loop(plant, filters, 1, settings, design_poles=(), margin=False)
    blocks, bank = settings.filter_bank(filters)
    z = dz.Discretization(settings, filters, 1, blocks, bank, None, truth)
    return SimpleNamespace(groups={"discretize": dz.discretize_record(z)}), z


def test_same_sample_feedthrough_is_python_control_s_algebraic_loop_and_none_without_d():
    import control

    from ppftool.chapters.chapter6_causes import same_sample_poles
    from ppftool.numerics.statespace import pole_frequency_damping

    stage, z = _sampled_two_filter_stage(0.05)
    poles = same_sample_poles(stage)
    # the oracle: python-control's feedback of the sampled plant's control channel and the bank,
    # positive feedback (sign +1), which solves y = C x + D u in the same sample
    p, k = z.truth.plant, z.controller
    plant = control.ss(p.A, p.B[:, :1], p.C, p.D[:, :1], 1 / 2500.0)
    bank = control.ss(k.A, k.B, k.C, k.D, 1 / 2500.0)
    closed = control.feedback(plant, bank, sign=+1)
    lam = np.linalg.eigvals(closed.A).astype(complex)
    freq, zeta = pole_frequency_damping(np.log(lam[lam.imag > 0]) * 2500.0)
    for row in z.truth.poles:
        if row.kind != "structure":
            continue
        causal, same = poles[row.open_loop_freq_hz]
        assert causal == pytest.approx(row.zeta / row.open_loop_zeta, rel=1e-12)
        j = np.argmin(np.abs(freq - row.freq_hz))
        assert same == pytest.approx(zeta[j] / row.open_loop_zeta, rel=1e-6)
        assert abs(same - causal) > 1e-4  # the feedthrough is seen: the two loops differ
    # without a feedthrough the two loops are one
    for causal, same in same_sample_poles(_sampled_two_filter_stage(0.0)[0]).values():
        assert same == pytest.approx(causal, rel=1e-7)


def _fake_files(runs=None, random_changes=None):
    """A Chapter6Files holding only sine runs ``{(case, mode): reduction_db}`` and a random run's
    peak changes ``[(freq_hz, change_db)]``."""
    from types import SimpleNamespace

    from ppftool.chapters.chapter6_files import Chapter6Files

    def stage(run):
        return SimpleNamespace(show={"run": run})

    sines = {
        (f"{case}_rule", m, "mode"): stage({"reduction_db": value, "stable": True})
        for (case, m), value in (runs or {}).items()
    }
    random = None
    if random_changes is not None:
        changes = [{"freq_hz": f, "change_db": c} for f, c in random_changes]
        random = stage({"mode_peak_change_db": changes})
    return Chapter6Files(None, None, None, {}, {}, sines, random)


def test_a_finding_is_reproduced_within_3_db_or_by_its_sign_and_the_cause_names_the_run():
    from ppftool.chapters.chapter6_causes import Beams, cause_text, findings

    by_label = {f.label.split(" (")[0]: f for f in findings()}
    sine = by_label["one-filter sine at mode 2"]  # the thesis's 15 dB
    grows = by_label["one-filter sine at mode 3"]  # the thesis saw it grow
    assert (sine.kind, sine.target, grows.kind) == ("sine", 15.0, "grows")
    assert [sine.holds(v) for v in (11.9, 12.0, 18.0, 18.1, None)] == [
        False, True, True, False, None
    ]  # fmt: skip
    assert [grows.holds(v) for v in (0.5, -0.5)] == [False, True]
    modes = [{"n": n, "freq_hz": f} for n, f in enumerate((9.5, 31.8, 73.4, 127.4, 201.0), 1)]
    rise = next(f for f in findings() if f.kind == "rise")  # Fig. 6.7's mode 6 at +3 dB
    unaffected = next(f for f in findings() if f.kind == "unaffected")  # mode 1
    files = _fake_files({("one", 2): 6.7, ("one", 3): 3.2}, [(9.5, 19.8), (73.4, -3.0)])
    assert sine.value(files, modes) == 6.7 and unaffected.value(files, modes) == 19.8
    assert rise.value(files, modes) is None  # the run has no mode 6
    # a cause that shows the growth is named with its number; else the closest tried
    beams = Beams(
        files, files,
        {"delay1": _fake_files({("one", 3): -0.4}), "in-place": _fake_files({("one", 3): 1.0})},
        modes, modes,
    )  # fmt: skip
    assert cause_text(grows, beams) == "shown by delay1 (-0.4 dB)"
    assert cause_text(sine, beams) == "none tried: closest measured (6.7 dB)"


@pytest.mark.slow  # the page built from two beams' and a cause's stage files
def test_chapter6_summary_numbers_are_the_stage_files_of_both_beams_and_the_cause(tmp_path):
    measured = tmp_path / "measured"
    delay1 = measured / "causes" / "delay1"
    delay1.mkdir(parents=True)
    for folder, extra in ((tmp_path, ()), (measured, ("--support-stiffness", "20"))):
        ppf("model", "--modes", "8", *extra, "-o", folder / "beam.h5")
        beam = load(folder, "beam.h5")
        design = options.design_options("one", beam)
        ppf("design", folder / "beam.h5", "--plant", "model", *design, "-o", folder / "one_rule.h5")
        ppf("discretize", folder / "one_rule.h5", "-o", folder / "one_rule_z.h5")
    ppf("discretize", measured / "one_rule.h5", "--delay", "1", "-o", delay1 / "one_rule_z.h5")
    runs = [(tmp_path, 2), (measured, 2), (measured, 3), (delay1, 3)]
    for folder, mode in runs:
        beam = load(folder, "one_rule_z.h5")
        ppf("run", folder / "one_rule_z.h5", *options.sine_options("one", mode, beam),
            "--duration", "3", "-o", folder / f"one_rule_mode{mode}.h5")  # fmt: skip
    page = build(6, tmp_path).read_text()
    assert_tables_well_formed(page)
    rows = {r[0].split(" (")[0]: r for r in table_rows(page, "finding")}

    def reduction(folder, mode):
        return show(folder / f"one_rule_mode{mode}.h5")["run"]["reduction_db"]

    row = rows["one-filter sine at mode 2"]
    assert row[1] == "15.0 dB"
    assert row[2].startswith(f"{fixed(reduction(tmp_path, 2), 1)} dB ")
    assert row[3].startswith(f"{fixed(reduction(measured, 2), 1)} dB ")
    spill = rows["one-filter sine at mode 3"]
    assert spill[2] == "–" and spill[3].startswith(f"{fixed(reduction(measured, 3), 1)} dB ")
    delayed = f"delay1 ({fixed(reduction(delay1, 3), 1)} dB)"
    assert delayed in spill[4]
    # the causes' table holds the same run beside the thesis's loop
    cause_row = next(r for r in table_rows(page, "finding", 1) if "mode 3" in r[0])
    assert cause_row[2].startswith(fixed(reduction(measured, 3), 1))
    assert cause_row[3].startswith(fixed(reduction(delay1, 3), 1))
    assert (tmp_path / "fig6_causes.png").stat().st_size > 0
    # the predicted sweep at no delay is the run on the measured beam, at one sample the delay1
    # run (the loop is linear: the runs' reductions are its response to within their estimate)
    sweep = {r[0].split(" (")[0]: r for r in table_rows(page, "sine test")}
    assert float(sweep["one-filter sine at mode 3"][2]) == pytest.approx(
        reduction(measured, 3), abs=0.11
    )
    assert float(sweep["one-filter sine at mode 3"][4]) == pytest.approx(
        reduction(delay1, 3), abs=0.11
    )


def test_chapter5_measured_beam_rows_are_the_model_file_s_modes_beside_table_6_1(tmp_path):
    ppf("model", "--config", "examples/thesis_measured.toml", "--modes", "8", "-o",
        tmp_path / "measured.h5")  # fmt: skip
    page = build(5, tmp_path).read_text()
    assert_tables_well_formed(page)
    rows = table_rows(page, "mode")
    modes = show(tmp_path / "measured.h5")["model"]["modes"]
    assert [r[1] for r in rows] == [fixed(m["freq_hz"], 2) for m in modes[:6]]
    assert [r[2] for r in rows] == ["9.45", "31.70", "73.40", "127.90", "200.70", "287.20"]
    assert all(r[5] == "not identified" for r in rows)  # measured_id.h5 was not built


def test_a_failed_options_call_prints_a_word_that_fails_the_stage_that_reads_it(capsys):
    # make cannot see a failed $(...) in a recipe's arguments: the stage must fail on its output
    from ppftool.chapters.__main__ import FAILED, main

    with pytest.raises(SystemExit):
        main(["options", "design", "one", "/no/such/folder/id.h5"])
    assert capsys.readouterr().out.split() == [FAILED]
    result = run_cli("design", "--chapters-options-failed")
    assert result.returncode == 2 and FAILED in result.stderr.decode()


def test_a_fast_build_s_figures_are_drawn_at_the_draft_resolution(tmp_path):
    from matplotlib.figure import Figure

    from ppftool.chapters import figures

    def width(path):  # a PNG's IHDR width
        return int.from_bytes(path.read_bytes()[16:20], "big")

    fig = Figure(figsize=(4, 2))
    figures.save(fig, tmp_path / "full.png")
    with figures.resolution(figures.DRAFT_DPI):
        figures.save(fig, tmp_path / "draft.png")
    figures.save(fig, tmp_path / "after.png")
    assert width(tmp_path / "draft.png") == 4 * figures.DRAFT_DPI
    assert width(tmp_path / "full.png") == width(tmp_path / "after.png") == 4 * figures.DEFAULT_DPI
