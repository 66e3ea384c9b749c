"""``ppftool plot``'s options (#19): --kind, --xlim, --ylim, --overlay, --title, --dpi, --unwrap,
--window, --with-model, the formats; every value checked before any drawing, errors one line.

What the CLI hands the figure functions is read from a stub of ``plotting.draw``; the figures
themselves are tested in test_figures.py and the stage modules' own tests.
"""

import struct

import pytest
from helpers import SMALL_LOOP, assert_one_line_error, run_cli, run_commands
from matplotlib.figure import Figure

from ppftool import plotting
from ppftool.plotting import KINDS


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """m.h5, d.h5, z.h5 (SMALL_LOOP), frf.h5 (m.h5 measured), m2.h5 (another beam), r1.h5 and
    r2.h5 (two sine runs of z.h5)."""
    path = tmp_path_factory.mktemp("plot_cli")
    run_commands(
        path,
        *SMALL_LOOP,
        ("measure", "m.h5", "--duration", "20", "--nperseg", "8192", "-q", "-o", "frf.h5"),
        ("model", "--modes", "4", "--support-stiffness", "50", "-o", "m2.h5"),
        ("run", "z.h5", "--disturbance", "sine:33.2:0.3", "--duration", "3", "-q", "-o", "r1.h5"),
        ("run", "z.h5", "--disturbance", "sine:33.2:0.2", "--duration", "3", "-q", "-o", "r2.h5"),
    )
    return path


@pytest.fixture
def drawn(monkeypatch):
    """The calls of ``plotting.draw`` (sources, stage, kind, options), each drawing a small
    empty figure."""
    calls = []

    def stub(sources, stage, kind, options):
        calls.append((sources, stage, kind, options))
        fig = Figure(figsize=(2, 1))
        fig.add_subplot().plot([0, 1], [0, 1])
        return fig

    monkeypatch.setattr(plotting, "draw", stub)
    return calls


def plot(folder, *args):
    return run_cli("plot", *args, cwd=folder)


def png_size(path) -> tuple[int, int]:
    """A PNG file's width and height, pixels, from its IHDR chunk."""
    return struct.unpack(">II", path.read_bytes()[16:24])


def test_help_lists_every_kind_of_every_stage(folder):
    text = plot(folder, "--help").stdout.decode()
    for stage, kinds in KINDS.items():
        assert f"{stage}: {', '.join(kinds)}" in text
    for option in ("--kind", "--xlim", "--ylim", "--overlay", "--title", "--dpi", "--unwrap",
                   "--window", "--with-model"):  # fmt: skip
        assert option in text


@pytest.mark.parametrize(
    "file, kind, stage",
    [
        ("m.h5", None, "model"),
        ("frf.h5", None, "measure"),
        ("frf.h5", "frf", "measure"),  # the last stage with the kind
        ("z.h5", None, "discretize"),
        ("z.h5", "zplane", "discretize"),
        ("z.h5", "locus", "design"),
        ("r1.h5", "time", "run"),
        ("r1.h5", "spillover", "discretize"),
    ],
)
def test_kind_picks_the_last_stage_that_draws_it(folder, drawn, file, kind, stage):
    result = plot(folder, file, *(["--kind", kind] if kind else []), "-o", "out.png")
    assert result.returncode == 0, result.stderr.decode()
    (sources, drawn_stage, drawn_kind, _), = drawn  # fmt: skip
    assert (drawn_stage, drawn_kind) == (stage, kind or next(iter(KINDS[stage])))
    assert [s.label for s in sources] == [file]
    assert (folder / "out.png").read_bytes().startswith(b"\x89PNG")


def test_an_unknown_kind_names_the_kinds_the_file_draws(folder, drawn):
    result = plot(folder, "frf.h5", "--kind", "zplane", "-o", "no.png")
    assert_one_line_error(result, 2, "--kind: no stage of the file draws 'zplane'")
    assert "/model: frf; /measure: frf" in result.stderr.decode()
    assert not drawn and not (folder / "no.png").exists()


def test_options_reach_the_figure_as_plot_options(folder, drawn):
    args = ["--xlim", "1.5:3", "--ylim", "-2:2", "--title", "Before and after", "--unwrap"]
    result = plot(folder, "r1.h5", "--kind", "time", *args, "--window", "100ms", "-o", "o.pdf")
    assert result.returncode == 0, result.stderr.decode()
    options = drawn[0][3]
    assert options == plotting.PlotOptions(
        xlim=(1.5, 3.0), ylim=(-2.0, 2.0), title="Before and after", unwrap=True, window=0.1
    )
    assert (folder / "o.pdf").read_bytes().startswith(b"%PDF")


@pytest.mark.parametrize(
    "file, value, limits",
    [("m.h5", "1kHz:2kHz", (1000.0, 2000.0)), ("r1.h5", "500ms:2s", (0.5, 2.0)),
     ("m.h5", "-1.5:-1", (-1.5, -1.0)), ("m.h5", "10:2.5e3", (10.0, 2500.0)),
     ("m.h5", "10:2kHz", (10.0, 2000.0))],
)  # fmt: skip
def test_xlim_takes_numbers_and_the_units_of_the_figures_axis(folder, drawn, file, value, limits):
    result = plot(folder, file, f"--xlim={value}", "-o", "o.svg")
    assert result.returncode == 0, result.stderr.decode()
    assert drawn[0][3].xlim == limits


@pytest.mark.parametrize(
    "args, status, fragment",
    [
        (["--xlim", "3:1"], 2, "--xlim: expected A:B with A < B (got '3:1')"),
        (["--xlim", "2:2"], 2, "--xlim: expected A:B with A < B"),
        (["--xlim", "1"], 2, "--xlim: expected A:B, two numbers (got '1')"),
        (["--xlim", "1:2:3"], 2, "--xlim: expected A:B"),
        (
            ["--ylim", "a:b"],
            2,
            "--ylim: expected A:B, two finite numbers, plain or with a "
            "frequency or time unit (got 'a:b')",
        ),
        (
            ["--xlim", "500ms:2s"],
            2,
            "--xlim: a time unit, but the /model frf figure's axis is "
            "frequency: give plain numbers or frequency units",
        ),
        (
            ["--ylim", "1kHz:2kHz"],
            2,
            "--ylim: a frequency unit, but the /model frf figure's axis "
            "has no frequency or time unit: give plain numbers",
        ),
        (["--dpi", "5"], 2, "--dpi: expected dots per inch from 10 to 1200 (got 5)"),
        (["--ylim", "0:inf"], 2, "--ylim: expected A:B, two finite numbers"),
        (["--ylim", "nan:1"], 2, "--ylim: expected A:B, two finite numbers"),
        (["--xlim", "1V:2V"], 2, "--xlim: expected A:B, two finite numbers"),
        (["--dpi", "0"], 2, "--dpi: expected dots per inch from 10 to 1200 (got 0)"),
        (["--dpi", "5000"], 2, "--dpi: expected dots per inch from 10 to 1200"),
        (["--dpi", "1.5"], 2, "--dpi: expected an integer"),
        (["--window", "0"], 2, "--window: expected a duration above 0 s"),
        (["--window", "-1ms"], 2, "--window: expected a duration above 0 s"),
        (["--window", "1s"], 2, "--window: applies to /run's time figure; this is /model's frf"),
        (["--with-model"], 2, "--with-model: overlays the model on a measured FRF"),
        (["--kind", "frf", "-o", "x.jpg"], 2, "--output: expected a .png, .pdf or .svg file"),
        (["--overlay", "missing.h5"], 1, "missing.h5"),
        (["--overlay", "m.h5", "--overlay", "frf.h5", "--kind", "frf"], 0, ""),
    ],
)
def test_bad_values_are_one_line_errors_before_any_drawing(folder, drawn, args, status, fragment):
    out = "x.jpg" if "x.jpg" in args else "bad.png"
    args = [a for a in args if a not in ("-o", "x.jpg")]
    result = plot(folder, "m.h5", *args, "-o", out)
    if status == 0:  # the control: two overlays holding /model
        assert result.returncode == 0, result.stderr.decode()
        assert [s.label for s in drawn[0][0]] == ["m.h5", "m.h5", "frf.h5"]
        (folder / out).unlink()
        return
    assert_one_line_error(result, status, fragment)
    assert not drawn and not (folder / out).exists()


def test_an_overlay_without_the_stage_drawn_names_the_file_and_the_stage(folder, drawn):
    result = plot(folder, "frf.h5", "--overlay", "m.h5", "-o", "bad.png")
    assert_one_line_error(
        result, 1, "--overlay m.h5: the frf figure of /measure needs /measure; m.h5 holds /model"
    )
    assert not drawn and not (folder / "bad.png").exists()


def test_overlays_are_sources_labelled_as_typed_after_the_file(folder, drawn):
    result = plot(folder, "r1.h5", "--overlay", "./r2.h5", "--kind", "time", "-o", "cmp.pdf")
    assert result.returncode == 0, result.stderr.decode()
    sources = drawn[0][0]
    assert [s.label for s in sources] == ["r1.h5", "./r2.h5"]
    assert sources[1].file.groups["run"]["t"].size == sources[0].file.groups["run"]["t"].size


def test_dpi_scales_a_png(folder):
    sizes = []
    for dpi in (50, 100):
        result = plot(folder, "m.h5", "--dpi", dpi, "-o", f"beam{dpi}.png")
        assert result.returncode == 0, result.stderr.decode()
        sizes.append(png_size(folder / f"beam{dpi}.png"))
    assert sizes[1] == (2 * sizes[0][0], 2 * sizes[0][1])


def test_a_limit_at_zero_on_a_logarithmic_axis_is_refused_and_nothing_written(folder):
    result = plot(folder, "m.h5", "--xlim", "0:100", "-o", "bad.png")
    assert_one_line_error(result, 2, "--xlim: this axis is logarithmic: expected limits above 0")
    assert not (folder / "bad.png").exists()


@pytest.mark.parametrize(
    "args",
    [
        ("m.h5", "--overlay", "m2.h5", "--xlim", "5:200", "--title", "Two beams", "-o", "b.svg"),
        ("frf.h5", "--with-model", "--unwrap", "--ylim", "-40:0", "-o", "f.png"),
        ("z.h5", "--kind", "zplane", "-o", "z.png"),
        ("r1.h5", "--overlay", "r2.h5", "--kind", "time", "--xlim", "1.5:3", "-o", "cmp.pdf"),
    ],
    ids=["model-overlay", "measure-with-model", "zplane", "run-overlay"],
)
def test_the_issues_command_lines_draw_real_figures(folder, args):
    result = plot(folder, *args)
    assert result.returncode == 0, result.stderr.decode()
    assert (folder / args[-1]).stat().st_size > 1000


def test_kind_completion_offers_every_kind_once():
    from ppftool.cli.view import _complete_kind

    every = [kind for kinds in KINDS.values() for kind in kinds]
    assert sorted(_complete_kind("")) == sorted(set(every))
    assert _complete_kind("s") == ["spillover", "sweep", "spectrum"]


def test_stdin_is_labelled_stdin_and_cannot_be_an_overlay_too(folder, drawn):
    data = (folder / "m.h5").read_bytes()
    result = run_cli("plot", "-", "--overlay", "m2.h5", "-o", "in.png", stdin=data, cwd=folder)
    assert result.returncode == 0, result.stderr.decode()
    assert [s.label for s in drawn[0][0]] == ["stdin", "m2.h5"]
    twice = run_cli("plot", "-", "--overlay", "-", "-o", "bad2.png", stdin=data, cwd=folder)
    assert_one_line_error(twice, 2, "--overlay: stdin is the input already")
    assert len(drawn) == 1 and not (folder / "bad2.png").exists()


def test_with_model_needs_model_in_every_file_before_drawing(folder, drawn, tmp_path):
    from ppftool.stagefile import read_stage_file, stage_file_bytes

    measured = read_stage_file(str(folder / "frf.h5"))
    del measured.groups["model"]
    (tmp_path / "alone.h5").write_bytes(stage_file_bytes(measured))
    result = run_cli(
        "plot", folder / "frf.h5", "--overlay", tmp_path / "alone.h5", "--with-model", "-o",
        tmp_path / "x.png",
    )  # fmt: skip
    assert_one_line_error(result, 1, "plot --with-model needs /model")
    assert "alone.h5 holds measure" in result.stderr.decode()
    assert not drawn and not (tmp_path / "x.png").exists()
