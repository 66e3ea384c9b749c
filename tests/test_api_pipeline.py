"""The public API: `help(ppftool)` lists it, and examples/api_pipeline.py run in-process gives the
command line's numbers."""

import importlib.util
import io
import pydoc
from pathlib import Path

import numpy as np
import pytest

import ppftool
from ppftool.stagefile import read_stage_file

EXAMPLE = Path(__file__).parents[1] / "examples" / "api_pipeline.py"
SMALL = {"modes": 12, "duration": 120.0, "nperseg": 32768, "run_duration": 4.0}


def _example():
    spec = importlib.util.spec_from_file_location("api_pipeline", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: The command line's side: the README pipelines' first chain (tests/reference_pipelines.py),
#: which runs SMALL's stages: model --modes 12, measure --duration 120 --nperseg 32768, identify,
#: design --target 33, discretize --fs 2500, run --disturbance sine:33.2:0.3 --duration 4.
FIRST_CHAIN = [
    ["model", "--modes", "12", "-o", "beam.h5"],
    ["measure", "beam.h5", "--duration", "120", "--nperseg", "32768", "--quiet", "-o", "frf.h5"],
    ["identify", "frf.h5", "-o", "id.h5"],
    ["design", "id.h5", "--target", "33", "-o", "d1.h5"],
    ["discretize", "d1.h5", "--fs", "2500", "--emit-c", "f1.h", "-o", "z1.h5"],
    ["run", "z1.h5", "--disturbance", "sine:33.2:0.3", "--duration", "4", "-o", "run1.h5"],
]


def test_the_first_chain_is_the_reference_pipelines_own():
    from reference_pipelines import PIPELINES

    assert all(argv in PIPELINES for argv in FIRST_CHAIN)


def _same(api, cli, what):
    api, cli = np.asarray(api), np.asarray(cli)
    scale = max(float(np.max(np.abs(cli))), 1e-300)
    assert api.shape == cli.shape, what
    assert np.max(np.abs(api - cli)) <= 1e-12 * scale, what


@pytest.mark.xdist_group("reference_pipelines")  # its files come from that group's fixture
def test_the_api_pipeline_gives_the_command_lines_numbers(reference_folder):
    stages = _example().pipeline(**SMALL)
    files = read_stage_file(str(reference_folder / "run1.h5")).groups
    _same(stages["model"].A, files["model"]["A"], "model A")
    _same(stages["measure"].H, files["measure"]["H"], "measured FRF")
    _same(stages["identify"].A, files["identify"]["A"], "identified A")
    _same(stages["identify"].modes.freq_hz, files["identify"]["modes"]["freq_hz"], "modes")
    gains = [f.gain for f in stages["design"].filters]
    _same(gains, files["design"]["filters"]["gain"], "filter gains")
    for m in "ABCD":
        _same(getattr(stages["discretize"].controller, m), files["discretize"]["controller"][m], m)
    _same(stages["run"].y, files["run"]["y"], "run y")
    _same(stages["run"].u, files["run"]["u"], "run u")
    sine = stages["run"].metrics.sines[0]
    _same(sine.reduction_db, files["run"]["reduction_db"], "reduction")
    assert sine.reduction_db > 6.0  # the one-filter design really reduces the mode


def test_help_lists_the_api_and_every_name_has_a_docstring():
    text = pydoc.render_doc(ppftool, renderer=pydoc.plaintext)
    for name in ("build_model", "measure_frf", "identify_modes", "design_filters",
                 "discretize_filters", "simulate", "System"):  # fmt: skip
        assert name in text
    for name in ppftool.__all__:
        if name != "__version__":
            assert getattr(ppftool, name).__doc__, name
    with pytest.raises(AttributeError):
        ppftool.no_such_name  # noqa: B018


def test_a_stage_file_written_from_python_goes_on_through_the_command_line(tmp_path):
    from dataclasses import asdict

    from helpers import run_cli

    from ppftool.model import model_record

    beam = ppftool.build_model(ppftool.BeamParameters(modes=6))
    stage_file = ppftool.with_stage(
        ppftool.new_stage_file(), "model", model_record(beam), asdict(beam.parameters)
    )
    ppftool.write_stage_file(stage_file, str(tmp_path / "beam.h5"))
    shown = run_cli("show", tmp_path / "beam.h5", "--json")
    assert shown.returncode == 0, shown.stderr
    measured = run_cli("measure", tmp_path / "beam.h5", "--duration", "20", "--nperseg", "8192",
                       "-o", tmp_path / "frf.h5")  # fmt: skip
    assert measured.returncode == 0, measured.stderr


def test_errors_from_python_name_the_parameter_and_the_command_line_the_flag():
    from helpers import run_cli

    with pytest.raises(ppftool.ParameterError, match="^fs: must be a positive number"):
        ppftool.MeasureSettings(fs=-1.0).validate()
    out = run_cli("measure", "--fs", "-1")
    assert out.returncode == 2
    assert out.stderr.decode().startswith("Error: --fs: must be a positive number")


_MODE = ([[0.0, 1.0], [-4.0, -0.1]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])


@pytest.mark.parametrize(
    "call, fragment",
    [
        (lambda: ppftool.build_model("x"), "params: expected BeamParameters"),
        (lambda: ppftool.BeamParameters(length="37in").resolved(), "length: must be a positive"),
        (lambda: ppftool.measure_frf(_MODE, "x"), "settings: expected MeasureSettings"),
        (lambda: ppftool.identify_modes([1.0], [1.0], [1.0], "x"), "settings: expected Identify"),
        (lambda: ppftool.design_filters("beam", [33.0]), "plant: expected a ppftool System"),
        (lambda: ppftool.discretize_filters([], 1, identified_plant=_MODE), "filters: give"),
        (lambda: ppftool.discretize_filters([ppftool.PpfFilter(1, 1.4, 0.1, 0.1)], 0,
                                            identified_plant=_MODE), "sign: must be +1 or -1"),
        (lambda: ppftool.discretize_filters([ppftool.PpfFilter(1, 1.4, 0.1, 0.1)], 1,
                                            truth_plant="x"), "truth_plant: expected"),
        (lambda: ppftool.simulate(_MODE, (*_MODE, 1e-3), fs=1e3, sign=1.0,
                                  disturbances="sine:33:0.3"), "disturbances: expected Sine"),
    ],
)  # fmt: skip
def test_bad_python_arguments_are_parameter_errors_naming_the_argument(call, fragment):
    with pytest.raises(ppftool.ParameterError) as info:
        call()
    assert fragment in str(info.value)
    assert "--" not in str(info.value)  # Python names, not command-line flags


def test_a_scalar_damping_applies_to_every_mode():
    beam = ppftool.build_model(ppftool.BeamParameters(modes=3, zeta=0.02))
    np.testing.assert_array_equal(beam.zeta, [0.02, 0.02, 0.02])


def test_the_import_and_export_functions_are_the_commands(tmp_path):
    import scipy.io
    from helpers import run_cli

    f = np.linspace(1.0, 100.0, 50)
    H = 1 / (1 - (f / 40) ** 2 + 0.04j * f / 40)
    np.savetxt(tmp_path / "a.csv", np.column_stack([f, H.real, H.imag]), delimiter=",",
               fmt="%.17g", header="freq_hz,H_re,H_im", comments="")  # fmt: skip
    imported = ppftool.read_frf(str(tmp_path / "a.csv"))
    assert imported.stage == "measure" and np.array_equal(imported.record["H"], H)
    sf = ppftool.with_stage(
        ppftool.new_stage_file(), imported.stage, imported.record, imported.parameters
    )
    from_python = scipy.io.loadmat(io.BytesIO(ppftool.export_bytes(sf, "frf", "mat")))
    assert np.array_equal(from_python["H"].ravel(), H)
    assert run_cli("import", "frf", tmp_path / "a.csv", "-o", tmp_path / "a.h5").returncode == 0
    done = run_cli("export", tmp_path / "a.h5", "--what", "frf", "-o", tmp_path / "b.mat")
    assert done.returncode == 0, done.stderr
    from_cli = scipy.io.loadmat(tmp_path / "b.mat")  # the header's timestamp aside, the same
    assert {k for k in from_cli if not k.startswith("__")} == {
        k for k in from_python if not k.startswith("__")
    }
    assert all(np.array_equal(from_cli[k], from_python[k]) for k in ("f", "H"))
