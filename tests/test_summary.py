"""ppftool.summary on small hand-built groups: the published keys, strict JSON, the text tables."""

import json

import numpy as np
import pytest

from ppftool import summary
from ppftool.stagefile import StageFile, parse_stage_bytes, stage_file_bytes


def pole(freq_hz, zeta):
    """The upper s-plane pole of a resonance at ``freq_hz`` with damping ``zeta``."""
    w = 2 * np.pi * freq_hz
    return complex(-zeta * w, w * np.sqrt(1 - zeta**2))


PARAMETERS = {
    "modes": 2,
    "length": 0.9398,
    "width": 0.0762,
    "thickness": 0.003175,
    "youngs": 70e9,
    "density": 2700.0,
    "support_stiffness": 0.0,
    "actuator_at": 0.1524,
    "disturbance_at": 0.5842,
    "sensor_at": 0.1524,
}


def model_group():
    return {
        "mode_n": np.array([1, 2]),
        "freq_hz": np.array([8.3, 33.2]),
        "zeta": np.array([0.01, 0.0078]),
        "zeros": np.array([pole(20.0, 0.01)]),
        "parameters": json.dumps(PARAMETERS),
        "dc_gain": np.array([-0.1165, 2e-18]),
        "static_correction": np.array([-0.097, 0.01]),
    }


def closed_loop_columns(**extra):
    return {
        "freq_hz": np.array([33.0, 48.0]),
        "zeta": np.array([0.06, 0.1]),
        "kind": np.array(["structure", "filter"]),
        "open_loop_freq_hz": np.array([33.2, 48.1]),
        "open_loop_zeta": np.array([0.0078, 0.15]),
        **extra,
    }


def design_group(objective=False):
    group = {
        "method": "rule",
        "plant": "identified",
        "sign": 1,
        "filters": {
            "target_hz": np.array([33.0]),
            "freq_hz": np.array([48.1]),
            "zeta": np.array([0.15]),
            "gain": np.array([0.42]),
            "gain_fraction": np.array([0.7]),
        },
        "closed_loop": closed_loop_columns(),
        "stable": np.bool_(True),
        "gain_margin": 2.5,
        "dc_loop_gain": 0.4,
        "negative_imaginary": True,
        "notes": "ratio 1.3, not the default 1.45\nsecond note",
    }
    if objective:
        group["objective"] = {
            "fs": 2500.0,
            "objective_db": -3.0,
            "rule_objective_db": 1.0,
            "open_loop_objective_db": 20.0,
            "improved": True,
        }
    return group


def prediction(stable=True):
    return {
        "closed_loop": closed_loop_columns(
            undersampled=np.array([False, True]),
            s_plane_freq_hz=np.array([33.1, np.nan]),
            s_plane_zeta=np.array([0.061, np.nan]),
        ),
        "stable": stable,
        "max_abs_z": 0.999,
        "gain_margin": 2.0,
    }


def run_record():
    """A ``/run`` record as ``run_record`` makes it: numpy scalars, NaN in the sine table."""
    return {
        "fs": np.float64(2500.0),
        "duration": 4.0,
        "t_on": 2.0,
        "disturbance": ["sine:33.2:0.3"],
        "reduction_db": np.float64(12.5),
        "amplitude_before": 0.5,
        "amplitude_after": 0.12,
        "rms_before": None,
        "rms_after": None,
        "stable": np.bool_(True),
        "saturated_fraction": np.float64(0.0),
        "diverged": False,
        "spectral_radius": np.float64(0.9995),
        "sines": {
            "freq_hz": np.array([33.2, 74.7]),
            "amplitude_before": np.array([0.5, np.nan]),
            "amplitude_after": np.array([0.12, np.nan]),
            "reduction_db": np.array([12.5, np.nan]),
        },
    }


def test_model_summary_keys_and_pole_pairs():
    s = summary.model_summary(model_group())
    assert set(s) == {
        "modes",
        "zeros",
        "parameters",
        "dc_gain",
        "disturbance_dc_gain",
        "static_correction",
    }
    assert s["modes"] == [
        {"n": 1, "freq_hz": 8.3, "zeta": 0.01},
        {"n": 2, "freq_hz": 33.2, "zeta": 0.0078},
    ]
    assert s["zeros"][0] == pytest.approx({"freq_hz": 20.0, "zeta": 0.01}, rel=1e-12)
    assert s["dc_gain"] == -0.1165 and s["disturbance_dc_gain"] == 2e-18
    assert s["parameters"] == PARAMETERS


def test_design_summary_rows_follow_the_columns_and_the_objective_is_optional():
    s = summary.design_summary(design_group())
    assert s["filters"] == [
        {"target_hz": 33.0, "freq_hz": 48.1, "zeta": 0.15, "gain": 0.42, "gain_fraction": 0.7}
    ]
    assert [row["kind"] for row in s["closed_loop"]] == ["structure", "filter"]
    assert list(s["closed_loop"][0]) == [
        "freq_hz",
        "zeta",
        "kind",
        "open_loop_freq_hz",
        "open_loop_zeta",
    ]
    assert s["stable"] is True and s["objective"] is None
    assert s["notes"] == ["ratio 1.3, not the default 1.45", "second note"]
    optimized = summary.design_summary(design_group(objective=True))["objective"]
    assert optimized["improved"] is True and optimized["frequency_tolerance"] == 0.0


def test_discretize_summary_reports_the_identified_plant_and_the_truth_beside():
    record = {
        "fs": 2500.0,
        "method": "tustin",
        "prewarp": False,
        "delay": 0.0,
        "identified": prediction(),
        "truth": prediction(stable=False),
    }
    s = summary.discretize_summary(record)
    assert s["plant"] == "identified" and s["stable"] is True and s["truth"]["stable"] is False
    row = s["closed_loop"][1]
    assert row["undersampled"] is True and row["s_plane_freq_hz"] is None  # NaN: no s-plane pole
    only_truth = summary.discretize_summary({k: v for k, v in record.items() if k != "identified"})
    assert only_truth["plant"] == "truth" and "truth" not in only_truth
    # the filters' state update: the default unsaid in text, in-place said
    assert s["state_update"] == "simultaneous" and "in place" not in summary.discretize_text(s)
    in_place = summary.discretize_summary({**record, "state_update": "in-place"})
    assert in_place["state_update"] == "in-place"
    assert "updated in place (PPF_T8.C's order)" in summary.discretize_text(in_place)


def test_run_summary_is_the_same_from_the_record_and_from_the_file_read_back():
    record = run_record()
    direct = summary.run_summary(record)
    stage_file = StageFile("x", {"run": record})
    read_back = summary.run_summary(
        parse_stage_bytes(stage_file_bytes(stage_file), "x").groups["run"]
    )
    assert json.dumps(direct) == json.dumps(read_back)
    assert type(direct["stable"]) is bool and type(direct["fs"]) is float
    assert direct["sines"][1] == {
        "freq_hz": 74.7,
        "amplitude_before": None,
        "amplitude_after": None,
        "reduction_db": None,
    }
    assert direct["mode_peak_change_db"] is None
    one = summary.run_summary({**record, "disturbance": "random:0.3"})
    assert one["disturbance"] == ["random:0.3"]


def test_to_json_is_strict_json_with_nan_and_infinity_as_null():
    def refuse(constant):
        raise AssertionError(f"{constant} in the output")

    text = summary.to_json({"a": float("nan"), "b": [1.0, float("-inf")], "c": {"d": np.inf}})
    assert json.loads(text, parse_constant=refuse) == {
        "a": None,
        "b": [1.0, None],
        "c": {"d": None},
    }


def test_summarize_and_render_text_of_a_two_stage_file():
    groups = {"model": model_group(), "design": design_group()}
    stage_file = StageFile("two.h5", groups)
    whole = summary.summarize(stage_file)
    assert whole["stages"] == ["model", "design"] and set(whole) == {"stages", "model", "design"}
    text = summary.render_text(stage_file)
    assert text.startswith("two.h5: stages model, design\n\nmodel: 2-mode beam, 939.8 x 76.2")
    assert "  note: second note" in text and text.endswith("\n")
    # the damping table: 0.06 / 0.0078 = 7.69 times the open-loop damping
    structure = next(line for line in text.splitlines() if line.lstrip().startswith("structure"))
    assert structure.split() == ["structure", "33.20", "0.0078", "33.00", "0.0600", "7.69"]


def test_text_tables_align_every_column_right_under_its_header():
    text = summary.model_text(summary.model_summary(model_group()))
    header, rule, *rows = text.splitlines()[3:]
    assert header.split() == ["mode", "freq", "Hz", "zeta", "zero", "Hz", "zero", "zeta"]
    assert set(rule) <= {"-", " "} and len(rule) == len(header)
    assert all(len(row) == len(header) for row in rows)
    assert rows[1].split() == ["2", "33.20", "0.0078"]  # one zero: the second row has none
    assert rows[0].split() == ["1", "8.30", "0.0100", "20.00", "0.0100"]


def test_identify_text_puts_each_pole_beside_the_nearest_model_mode():
    group = {
        "poles": np.array([pole(33.3, 0.008)]),
        "zeros": np.array([pole(40.0, 0.01)]),
        "gain": 1.0,
        "dc_gain": -0.11,
        "fit_error_db": 0.05,
        "fmin": 5.0,
        "fmax": 500.0,
        "residual": 0.01,
        "modes": {
            "freq_hz": np.array([33.3]),
            "zeta": np.array([0.008]),
            "band_lo_hz": np.array([30.0]),
            "band_hi_hz": np.array([36.0]),
            "band_fit_error_db": np.array([0.02]),
        },
    }
    s = summary.identify_summary(group)
    assert s["modes"][0]["band_hz"] == [30.0, 36.0]
    row = summary.identify_text(s, summary.model_summary(model_group())).splitlines()[-1]
    # pole, its damping, the model's 33.2 Hz mode, the error in %, the zero, the model's zero
    assert row.split()[:7] == [
        "33.300",
        "0.00800",
        "33.200",
        "0.00780",
        "+0.301",
        "40.000",
        "20.000",
    ]


def spillover_group(lifted_db=1.9):
    """A hand-built whole-band report: the mode below the filter lifted by ``lifted_db``."""
    return {
        "spillover": {
            "freq_hz": np.array([8.3, 33.2]),
            "targeted": np.array([False, True]),
            "zeta_open": np.array([0.01, 0.0078]),
            "zeta_closed": np.array([0.0118, np.nan]),
            "peak_change_db": np.array([lifted_db, -12.8]),
            "change_at_mode_db": np.array([-3.7, -19.4]),
        },
        "max_amplification_db": 10.0,
        "max_amplification_hz": 29.1,
        "amplification_band_hz": np.array([0.0, 39.8]),
    }


def test_files_before_the_whole_band_report_read_as_uncompensated_and_unreported():
    s = summary.design_summary(design_group())
    assert s["feedthrough_compensation"] == 0.0 and s["feedthrough_compensation_mode"] == "none"
    assert s["certified_by"] == "negative-imaginary"
    assert s["spillover"] is None and s["max_amplification_db"] is None
    assert "whole band" not in summary.design_text(s)
    record = {"fs": 2500.0, "method": "tustin", "prewarp": False, "delay": 0.0,
              "identified": prediction(), "truth": prediction()}  # fmt: skip
    z = summary.discretize_summary(record)
    assert z["feedthrough_compensation"] == 0.0
    assert z["spillover"] is None and z["truth"]["max_amplification_hz"] is None
    assert "whole band" not in summary.discretize_text(z)


def test_the_whole_band_report_through_a_stage_file_and_its_text():
    group = design_group() | spillover_group() | {
        "feedthrough_compensation": -0.097, "feedthrough_compensation_mode": "plant",
        "certified_by": "eigenvalues",
    }  # fmt: skip
    data = stage_file_bytes(StageFile("d.h5", {"design": group}))
    s = summary.design_summary(parse_stage_bytes(data, "d.h5").groups["design"])
    assert s["feedthrough_compensation"] == -0.097 and s["certified_by"] == "eigenvalues"
    assert s["spillover"][0] == {"freq_hz": 8.3, "targeted": False, "zeta_open": 0.01,
                                 "zeta_closed": 0.0118, "peak_change_db": 1.9,
                                 "change_at_mode_db": -3.7}  # fmt: skip
    assert s["spillover"][1]["targeted"] is True and np.isnan(s["spillover"][1]["zeta_closed"])
    assert (s["max_amplification_db"], s["max_amplification_hz"]) == (10.0, 29.1)
    assert json.loads(summary.to_json(s))["spillover"][1]["zeta_closed"] is None
    text = summary.design_text(s)
    assert "whole band: largest amplification +10.0 dB at 29.1 Hz" in text
    assert "AMPLIFIED: mode 8.3 Hz peak +1.9 dB" in text
    assert "feedthrough compensation -0.097 V/V (plant)" in text
    # a lift of 0.5 dB or less is not named
    quiet = summary.design_summary(design_group() | spillover_group(lifted_db=0.5))
    assert "AMPLIFIED" not in summary.design_text(quiet)
    z = {"fs": 2500.0, "method": "tustin", "prewarp": False, "delay": 0.0,
         "feedthrough_compensation": -0.097, "identified": prediction() | spillover_group(),
         "truth": prediction() | spillover_group(0.2)}  # fmt: skip
    zs = summary.discretize_summary(z)
    assert zs["feedthrough_compensation"] == -0.097
    assert zs["spillover"][0]["peak_change_db"] == 1.9
    assert zs["truth"]["spillover"][0]["peak_change_db"] == 0.2
    assert summary.discretize_text(zs).count("AMPLIFIED") == 1


def test_the_beam_line_names_every_support_and_mass_the_model_was_built_with():
    from ppftool.model import BeamParameters, build_model, model_record
    from ppftool.model_beam import parameters_record

    params = BeamParameters(
        modes=3,
        support_stiffness_left=3.0,
        support_stiffness_right=8.0,
        translational_stiffness_right=2e5,
        support_coupling=7.7,
        stepped_patches=True,
        added_mass=0.012,
        added_mass_at=0.3,
    )
    model = build_model(params)
    group = {**model_record(model), "parameters": json.dumps(parameters_record(model.parameters))}
    line = summary.model_text(summary.model_summary(group)).splitlines()[0]
    assert "support stiffness 3 (left), 8 (right) N m/rad" in line
    assert "right end on 2e+05 N/m" in line and "end coupling 7.7 N m/rad" in line
    assert "stepped patches (7800 kg/m^3)" in line and "12 g at 300.0 mm" in line
    plain = BeamParameters(modes=3).resolved()
    default = {
        **model_record(build_model(plain)),
        "parameters": json.dumps(parameters_record(plain)),
    }
    first = summary.model_text(summary.model_summary(default)).splitlines()[0]
    assert first.endswith("rho = 2700 kg/m^3, support stiffness 0 N m/rad")
