"""Every stage, ``show`` and ``plot`` on what a user can give them: a ``/measure`` of only
``freq_hz``, ``H``, ``coherence`` (no ``/model``), and an imported ``/model`` (A, B, C, D with
the mode table ``imported_model_record`` computes); and one clear line for what a file lacks."""

import json

import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from ppftool import run as loop_run
from ppftool.errors import DataError, ParameterError
from ppftool.model import BeamParameters, build_model, model_record
from ppftool.model_imported import imported_model_record
from ppftool.numerics.converters import ADC_GAIN
from ppftool.numerics.plant import plant_from_state_space
from ppftool.numerics.statespace import upper_half
from ppftool.stagefile import new_stage_file, read_stage_file, with_stage, write_stage_file

ppf = run_cli
BEAM = build_model(BeamParameters(modes=6))
LINES = np.geomspace(2.0, 400.0, 2000)  # an analyzer's log grid: the spacing is not uniform
SOURCE = {  # what 'ppftool import' adds to a group it writes
    "source_file": "bench.csv",
    "source_sha256": "0123456789abcdef" * 4,
    "source_format": "csv",
}


def write(path, stage, record, parameters=None):
    """A one-group stage file, as a hand-built or imported file is."""
    write_stage_file(with_stage(new_stage_file(), stage, record, parameters or {}), str(path))
    return path


def hand_built_measure():
    """The beam's exact control -> sensor FRF with unit coherence: the three datasets only."""
    return {"freq_hz": LINES, "H": BEAM.frf(LINES)[:, 0], "coherence": np.ones(LINES.size)}


def imported_model(inputs=2, **extra):
    """The beam's A, B, C, D as ``import plant`` writes them, with the beam's board gain."""
    system = BEAM.system.select(inputs=list(range(inputs)))
    return {**imported_model_record(system, adc_gain=BEAM.parameters.adc_gain), **extra}


def ok(result):
    assert result.returncode == 0, result.stderr.decode()
    return result


RUN = ("--disturbance", "sine:33:0.3", "--duration", "1.5", "--t-on", "0.75")


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """identify -> design -> discretize -> run --plant identified on a file with no /model."""
    folder = tmp_path_factory.mktemp("imported_chain")
    write(folder / "frf.h5", "measure", hand_built_measure())
    ok(ppf("identify", folder / "frf.h5", "-o", folder / "id.h5"))
    ok(ppf("design", folder / "id.h5", "--target", "33", "-o", folder / "d.h5"))
    ok(ppf("discretize", folder / "d.h5", "-o", folder / "z.h5"))
    ok(ppf("run", folder / "z.h5", "--plant", "identified", *RUN, "-o", folder / "r.h5"))
    return folder


def test_identify_on_a_hand_built_measure_finds_the_beams_poles(chain):
    poles = read_stage_file(str(chain / "id.h5")).groups["identify"]["poles"]
    truth = upper_half(np.linalg.eigvals(BEAM.A))  # mode 6 is all but unobservable
    np.testing.assert_allclose(poles, truth[: poles.size], rtol=1e-5)
    assert poles.size >= 5


def test_run_identified_without_model_is_the_loop_the_api_simulates(chain):
    sf = read_stage_file(str(chain / "r.h5"))
    z, i, r = sf.groups["discretize"], sf.groups["identify"], sf.groups["run"]
    settings = loop_run.RunSettings(
        duration=1.5, t_on=0.75, adc_gain=ADC_GAIN, delay=float(z["delay"])
    )
    c = z["controller"]
    expected = loop_run.simulate(
        plant_from_state_space((i["A"], i["B"], i["C"], i["D"])),
        (c["A"], c["B"], c["C"], c["D"]),
        fs=float(z["fs"]),
        sign=float(z["sign"]),
        disturbances=[loop_run.parse_disturbance("sine:33:0.3")],
        settings=settings,
        mode_freq_hz=i["modes"]["freq_hz"],
    )
    np.testing.assert_allclose(r["y"], expected.y, rtol=0, atol=1e-12)
    assert json.loads(r["parameters"])["adc_gain"] == ADC_GAIN  # no /model: the thesis board


def test_show_reports_an_imported_measure_from_its_grid(chain):
    data = json.loads(ok(ppf("show", chain / "r.h5", "--json")).stdout)
    m = data["measure"]
    assert data["stages"] == ["measure", "identify", "design", "discretize", "run"]
    assert m["fs"] is None and m["nperseg"] is None and m["n_averages"] is None
    assert m["df_hz"] == pytest.approx(np.median(np.diff(LINES)), rel=1e-15)
    assert m["grid_uniform"] is False and m["coherence_given"] is True
    assert m["freq_range_hz"] == [2.0, 400.0] and "source" not in m
    text = ok(ppf("show", chain / "r.h5")).stdout.decode()
    assert "non-uniform lines (median df 0.07497 Hz)" in text
    assert "fs None" not in text and "run: 1.5 s at 2500 Hz" in text


@pytest.mark.parametrize("stage_file", ["frf.h5", "r.h5"])  # the imported FRF, the chain's end
def test_plot_draws_the_imported_measure_and_the_chains_end(chain, stage_file, tmp_path):
    out = tmp_path / "figure.svg"
    ok(ppf("plot", chain / stage_file, "-o", out))
    assert out.read_bytes().startswith(b"<?xml")


@pytest.fixture(scope="module")
def beams(tmp_path_factory):
    """measure, design --plant model, discretize and run on the native and the imported /model."""
    folder = tmp_path_factory.mktemp("imported_model")
    write(folder / "native.h5", "model", model_record(BEAM), {"modes": 6})
    write(folder / "imported.h5", "model", imported_model(), {"adc_gain": ADC_GAIN})
    for name in ("native", "imported"):
        given = folder / f"{name}.h5"
        measure = ("--duration", "10", "--nperseg", "4096", "--seed", "7", "-q")
        ok(ppf("measure", given, *measure, "-o", folder / f"{name}_m.h5"))
        ok(
            ppf(
                "design", given, "--plant", "model", "--target", "33", "-o", folder / f"{name}_d.h5"
            )
        )
        ok(ppf("discretize", folder / f"{name}_d.h5", "-o", folder / f"{name}_z.h5"))
        ok(ppf("run", folder / f"{name}_z.h5", *RUN, "-o", folder / f"{name}_r.h5"))
    return folder


def group(folder, name, stage):
    return read_stage_file(str(folder / name)).groups[stage]


def test_measure_on_an_imported_model_equals_measure_on_the_native_file(beams):
    native, imported = (group(beams, f"{n}_m.h5", "measure") for n in ("native", "imported"))
    assert np.array_equal(native["H"], imported["H"])
    assert np.array_equal(native["coherence"], imported["coherence"])


def test_design_on_an_imported_model_equals_design_on_the_native_file(beams):
    native, imported = (group(beams, f"{n}_d.h5", "design") for n in ("native", "imported"))
    for key in ("freq_hz", "zeta", "gain"):
        assert np.array_equal(native["filters"][key], imported["filters"][key]), key
    assert native["sign"] == imported["sign"] and imported["plant"] == "model"


def test_run_on_an_imported_model_equals_run_on_the_native_file(beams):
    native, imported = (group(beams, f"{n}_r.h5", "run") for n in ("native", "imported"))
    np.testing.assert_allclose(imported["y"], native["y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(imported["u"], native["u"], rtol=0, atol=1e-12)


def test_one_input_imported_model_designs_on_the_control_path(tmp_path):
    from ppftool.design import design_filters

    path = write(tmp_path / "plant.h5", "model", imported_model(inputs=1))
    ok(ppf("design", path, "--plant", "model", "--target", "33", "-o", tmp_path / "d.h5"))
    filters = group(tmp_path, "d.h5", "design")["filters"]
    control_path = plant_from_state_space(BEAM.system.select(inputs=[0]))
    assert not control_path.separate_disturbance  # the disturbance is the control's modal part
    expected = design_filters(control_path, [33.0])
    np.testing.assert_array_equal(filters["gain"], [f.gain for f in expected.filters])
    np.testing.assert_array_equal(filters["freq_hz"], [f.freq_hz for f in expected.filters])
    ok(ppf("plot", tmp_path / "d.h5", "-o", tmp_path / "d.svg"))


def test_imported_model_record_holds_the_beams_modes_zeros_and_gains():
    record = imported_model()
    native = model_record(BEAM)
    np.testing.assert_allclose(record["freq_hz"], BEAM.freq_hz, rtol=1e-14)
    np.testing.assert_allclose(record["zeta"], BEAM.zeta, rtol=1e-12)
    np.testing.assert_array_equal(record["mode_n"], np.arange(1, 7))
    np.testing.assert_array_equal(record["zeros"], native["zeros"])
    np.testing.assert_array_equal(record["dc_gain"], native["dc_gain"])
    assert record["input_names"] == native["input_names"] and record["adc_gain"] == ADC_GAIN
    assert record["state_layout"] == "imported"
    one = imported_model(inputs=1)
    assert one["input_names"] == ["control_volts"] and one["dc_gain"].shape == (1,)
    assert imported_model_record(BEAM.system)["adc_gain"] == 1.0


@pytest.mark.parametrize(
    "system, error, fragment",
    [
        ((BEAM.A, BEAM.B, np.vstack([BEAM.C, BEAM.C]), np.zeros((2, 2))), DataError, "one output"),
        ((BEAM.A, np.hstack([BEAM.B, BEAM.B]), BEAM.C, np.zeros((1, 4))), DataError, "[control]"),
        ((BEAM.A, BEAM.B, BEAM.C, BEAM.D, 0.001), DataError, "continuous"),
        ("A.mat", ParameterError, "system"),
    ],
)
def test_imported_model_record_refuses_what_no_stage_takes(system, error, fragment):
    with pytest.raises(error, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        imported_model_record(system)
    with pytest.raises(ParameterError, match="adc_gain"):
        imported_model_record(BEAM.system, adc_gain=0.0)


def test_show_and_plot_an_imported_model_say_where_it_came_from(tmp_path):
    path = write(tmp_path / "plant.h5", "model", imported_model(1, source="import plant", **SOURCE))
    m = json.loads(ok(ppf("show", path, "--json")).stdout)["model"]
    assert {k: m[k] for k in SOURCE} == SOURCE and m["source"] == "import plant"
    assert m["disturbance_dc_gain"] is None and m["static_correction"] is None
    assert m["inputs"] == ["control_volts"] and m["adc_gain"] == ADC_GAIN
    assert m["feedthrough"] == [float(BEAM.D[0, 0])]
    assert [mode["n"] for mode in m["modes"]] == list(range(1, 7))
    text = ok(ppf("show", path)).stdout.decode()
    assert "model: imported plant, 6 modes, inputs control_volts" in text
    assert (
        "imported by 'ppftool import plant' from bench.csv (csv, sha256 0123456789abcdef...)"
        in text
    )
    ok(ppf("plot", path, "-o", tmp_path / "plant.svg"))


def test_show_says_where_an_imported_measure_came_from(tmp_path):
    imported = {
        **hand_built_measure(),
        "estimator": "H1",
        "excitation": "unknown",
        "n_averages": None,
        "coherence_given": False,
        "source": "import frf",
        **SOURCE,
    }
    path = write(tmp_path / "frf.h5", "measure", imported)
    m = json.loads(ok(ppf("show", path, "--json")).stdout)["measure"]
    assert m["coherence_given"] is False and m["source_sha256"] == SOURCE["source_sha256"]
    text = ok(ppf("show", path)).stdout.decode()
    assert "H1 FRF from unknown excitation" in text and "no coherence in the file" in text
    assert "imported by 'ppftool import frf' from bench.csv" in text


def without(record, *keys):
    return {k: v for k, v in record.items() if k not in keys}


def chain_without(chain, tmp_path, stage):
    """The chain's run input with one group taken out (as a hand-edited file might be)."""
    sf = read_stage_file(str(chain / "z.h5"))
    del sf.groups[stage]
    write_stage_file(sf, str(tmp_path / "in.h5"))
    return tmp_path / "in.h5"


@pytest.mark.parametrize(
    "make, command, fragment",
    [
        (
            lambda d: write(d / "in.h5", "measure", without(hand_built_measure(), "coherence")),
            ("show",),
            "show needs /measure/coherence, which",
        ),
        (
            lambda d: write(d / "in.h5", "model", without(imported_model(), "B")),
            ("measure", "--duration", "5", "--nperseg", "4096"),
            "measure needs /model/B, which",
        ),
        (
            lambda d: write(d / "in.h5", "model", without(imported_model(), "D")),
            ("design", "--plant", "model", "--target", "33"),
            "design --plant model needs /model/D, which",
        ),
        (
            lambda d: write(d / "in.h5", "model", {"A": BEAM.A, "B": BEAM.B, "C": BEAM.C}),
            ("show",),
            "show needs /model/mode_n, which",
        ),
        (
            lambda d: write(d / "in.h5", "model", without(imported_model(), "zeros")),
            ("plot",),
            "plot of /model needs /model/zeros, which",
        ),
    ],
)
def test_a_file_lacking_a_dataset_gets_one_line_naming_it(make, command, fragment, tmp_path):
    path = make(tmp_path)
    out = tmp_path / ("out.svg" if command[0] == "plot" else "out.h5")
    result = ppf(command[0], path, *command[1:], *(() if command == ("show",) else ("-o", out)))
    assert_one_line_error(result, 1, fragment)
    assert "written by 'ppftool" in result.stderr.decode() and not out.exists()


def test_run_without_model_names_it_and_suggests_the_identified_plant(chain, tmp_path):
    out = tmp_path / "r.h5"
    result = ppf("run", chain / "z.h5", *RUN, "-o", out)
    assert_one_line_error(result, 1, "run --plant model needs /model")
    assert "--plant identified" in result.stderr.decode() and not out.exists()
    result = ppf("run", chain_without(chain, tmp_path, "identify"), "--plant", "identified", *RUN)
    assert_one_line_error(result, 1, "run --plant identified needs /identify")


def test_run_on_an_imported_model_lacking_its_modes_names_the_dataset(beams, tmp_path):
    sf = read_stage_file(str(beams / "imported_z.h5"))
    sf.groups["model"] = without(sf.groups["model"], "freq_hz")
    write_stage_file(sf, str(tmp_path / "in.h5"))
    result = ppf("run", tmp_path / "in.h5", *RUN, "-o", tmp_path / "r.h5")
    assert_one_line_error(result, 1, "run needs /model/freq_hz")
    assert not (tmp_path / "r.h5").exists()


def test_run_adc_gain_option_overrides_the_models(beams, tmp_path):
    out = tmp_path / "r.h5"
    ok(ppf("run", beams / "imported_z.h5", *RUN, "--adc-gain", "1", "-o", out))
    assert json.loads(group(tmp_path, "r.h5", "run")["parameters"])["adc_gain"] == 1.0
    native = group(beams, "native_r.h5", "run")
    assert json.loads(native["parameters"])["adc_gain"] == BEAM.parameters.adc_gain
    # a coarser ADC step (3.005 times larger) reads the same sensor differently
    assert not np.array_equal(group(tmp_path, "r.h5", "run")["y"], native["y"])
