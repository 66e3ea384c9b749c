"""Limits checked before work and plain messages (#15): model, measure, design, discretize.

Each refusal is checked through the command line in-process (exit 2, one ``Error:`` line naming
the option, no output file); the mode cap's accuracy claim against the closed forms.
"""

import re

import numpy as np
import pytest
from helpers import SMALL_LOOP, assert_one_line_error, run_commands

from ppftool import limits
from ppftool.design_checks import UnstableGainError
from ppftool.design_targets import MAX_RATE_RATIO
from ppftool.discretize_settings import DiscretizeSettings
from ppftool.discretize_sweep import MAX_SWEEP_RATES
from ppftool.errors import ParameterError, UnstableError
from ppftool.limits import MAX_DELAY_SAMPLES
from ppftool.measure import (
    BYTES_PER_SAMPLE,
    BYTES_PER_SEGMENT_SAMPLE,
    MeasureSettings,
    require_record_memory,
)
from ppftool.model import BeamParameters, beam_of
from ppftool.model_checks import MAX_MODES
from ppftool.numerics.beam import Beam, natural_frequencies, wavenumbers


def refused(ppftool, tmp_path, *args, fragments=()):
    """Run ``ppftool ARGS -o out.h5``; assert exit 2, one line naming each fragment, no file."""
    out = tmp_path / "out.h5"
    result = ppftool(*args, "-o", out, cwd=tmp_path)
    assert_one_line_error(result, 2, fragments[0])
    err = result.stderr.decode()
    for fragment in fragments[1:]:
        assert fragment in err, err
    assert "internal error" not in err
    assert not out.exists()
    return err


# --- model: the mode cap -------------------------------------------------------------------


def test_frequency_equation_matches_the_pinned_closed_form_at_the_mode_cap():
    """Support stiffness 0: f_n = (n pi / L)^2 sqrt(EI / rho A) / 2 pi, to 1e-13 up to the cap."""
    params = BeamParameters(modes=MAX_MODES).resolved()
    beam = beam_of(params)
    n = np.arange(1, MAX_MODES + 1)
    closed = (n * np.pi / beam.length) ** 2 * np.sqrt(beam.ei / beam.rho_a) / (2 * np.pi)
    computed = natural_frequencies(beam, MAX_MODES) / (2 * np.pi)
    assert np.max(np.abs(computed / closed - 1)) < 1e-13


def test_frequency_equation_reaches_the_clamped_limit_at_the_mode_cap():
    """A stiff spring (kappa 1e15): the clamped-clamped roots, 4.7300407449, 7.8532046241,
    10.9956078380 and (n + 1/2) pi to within 2 exp(-(n + 1/2) pi) above them, up to the cap."""
    beam = Beam(2.0, 1.0, 1.0, support_stiffness=1e15)  # kappa = K (L / 2) / EI = 1e15
    roots = wavenumbers(beam, MAX_MODES)
    np.testing.assert_allclose(roots[:3], [4.7300407449, 7.8532046241, 10.9956078380], rtol=1e-9)
    n = np.arange(10, MAX_MODES + 1)
    np.testing.assert_allclose(roots[9:], (n + 0.5) * np.pi, rtol=1e-11)


def test_modes_beyond_the_cap_are_refused_up_front(ppftool, tmp_path):
    err = refused(ppftool, tmp_path, "model", "--modes", "2000", fragments=("--modes", "2000"))
    assert f"the limit is {MAX_MODES}" in err
    BeamParameters(modes=MAX_MODES).resolved()  # the cap itself is allowed
    with pytest.raises(ParameterError, match="modes"):
        BeamParameters(modes=MAX_MODES + 1).resolved()


# --- model: messages name the option and repeat the value ----------------------------------


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["--length", "1e30"], ["--length", "1e+30 m"]),
        (["--thickness", "1e-300"], ["--thickness", "1e-300"]),
        (["--thickness", "1e300"], ["--thickness", "1e+300"]),
        (["--youngs", "1e300"], ["--youngs", "1e+300"]),
        (["--density", "1e-300"], ["--density", "1e-300"]),
        # the disturbance pair's default position (14 in from the right end) leaves a short beam
        (["--length", "0.3"], ["--length", "--disturbance-at"]),
        (["--gauge-length", "2"], ["--gauge-length", "2 m"]),
        (["--strain-gain", "1e300"], ["--strain-gain", "1e+300"]),
        (["--amp-gain", "1e300"], ["--amp-gain", "1e+300"]),
        (["--smoothing-hz", "1e-300"], ["--smoothing-hz", "1e-300"]),
    ],
)
def test_model_refusals_name_the_option_given(ppftool, tmp_path, args, fragments):
    err = refused(ppftool, tmp_path, "model", *args, fragments=fragments)
    assert "got 0.0" not in err and not re.search(r"\d{10}", err)  # %g: not rounded, not long


# --- measure: memory before the records ------------------------------------------------------


@pytest.mark.parametrize(
    "args, option", [(["--duration", "1e12"], "--duration"), (["--fs", "1e9"], "--fs")]
)
def test_measure_refuses_records_beyond_memory(ppftool, tmp_path, args, option):
    (tmp_path / "beam.h5").write_bytes(ppftool("model", "--modes", "2").stdout)
    refused(ppftool, tmp_path, "measure", "beam.h5", *args, fragments=(option, "need", "iB; "))


def test_measure_memory_estimate_allows_the_longest_documented_run(monkeypatch):
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 2**30)  # a 1 GiB machine
    require_record_memory(MeasureSettings())  # 800 s at 2500 Hz: 2e6 samples, 256 MB
    with pytest.raises(ParameterError, match="duration"):
        require_record_memory(MeasureSettings(duration=8000.0))


@pytest.mark.parametrize("overlap", [0.5, 0.9])
def test_measure_memory_estimate_covers_what_measure_allocates(overlap):
    """The peak of numpy's allocations (tracemalloc sees them) lies under the estimate, near it."""
    import tracemalloc

    from ppftool.measure import measure_frf
    from ppftool.model import build_model

    system = build_model(BeamParameters(modes=4)).system
    settings = MeasureSettings(duration=40.0, nperseg=4096, overlap=overlap)
    measure_frf(system, MeasureSettings(duration=4.0, nperseg=1024))  # imports and compiles
    tracemalloc.start()
    try:
        measure_frf(system, settings)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    n = settings.duration * settings.fs
    estimate = n * (BYTES_PER_SAMPLE + BYTES_PER_SEGMENT_SAMPLE / (1 - overlap))
    assert 0.6 * estimate < peak < estimate


# --- design ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    """A four-mode beam (m.h5) and its rule design on the 33 Hz mode (d.h5)."""
    folder = tmp_path_factory.mktemp("limits")
    run_commands(folder, *SMALL_LOOP[:2])
    return folder


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["--gain", "1e6"], ["--gain", "largest stable gain", "give a gain in (0, "]),
        (["--zeta-f", "5"], ["--zeta-f", "(0, 1)", "5"]),
        (["--zeta-f", "1"], ["--zeta-f", "(0, 1)"]),
        (["--ratio", "20"], ["--ratio", "[0.1, 10]"]),
        (["--past", "1e300"], ["--past", "1e+300"]),
        (["--max-amplification-db", "0"], ["--max-amplification-db", "positive"]),
        (["--fs", "1e300", "--method", "optimize"], ["--fs", "1e+300"]),
    ],
)
def test_design_refuses_out_of_range_options(ppftool, small_files, tmp_path, args, fragments):
    m = small_files / "m.h5"
    refused(ppftool, tmp_path, "design", m, "--plant", "model", "--target", "33", *args,
            fragments=fragments)  # fmt: skip


def test_given_gain_past_the_stability_limit_is_still_an_unstable_design(small_files):
    from ppftool.design import design_filters
    from ppftool.model import build_model

    plant = build_model(BeamParameters(modes=4)).system
    with pytest.raises(UnstableGainError, match="largest stable gain") as caught:
        design_filters(plant, [33.0], gains=[1e6])
    assert isinstance(caught.value, UnstableError) and caught.value.parameter == "gains"
    result = design_filters(plant, [33.0], gains=[1e6], allow_unstable=True)  # when asked for
    assert not result.stable


# --- discretize ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["--delay", "1e9"], ["--delay", "1e+09", f"the limit is {MAX_DELAY_SAMPLES}"]),
        (["--fs", "1e300"], ["--fs", "1e+300"]),
        (["--sweep-fs", "500:1e300:3"], ["--sweep-fs", "1e+300"]),
        (["--sweep-fs", "500:5000:100000"], ["--sweep-fs", f"the limit is {MAX_SWEEP_RATES}"]),
        (["--max-amplification-db", "-1"], ["--max-amplification-db", "positive"]),
    ],
)
def test_discretize_refuses_out_of_range_options(ppftool, small_files, tmp_path, args, fragments):
    refused(ppftool, tmp_path, "discretize", small_files / "d.h5", *args, fragments=fragments)


def test_discretize_limits_allow_their_edges():
    assert DiscretizeSettings(delay=MAX_DELAY_SAMPLES).delay == MAX_DELAY_SAMPLES
    from ppftool.numerics.continuous_loop import PpfFilter

    filters = [PpfFilter(33.0, 48.0, 0.15, 1.0)]
    DiscretizeSettings(fs=MAX_RATE_RATIO * 48.0).check_filters(filters)
    with pytest.raises(ParameterError, match="fs"):
        DiscretizeSettings(fs=1.01 * MAX_RATE_RATIO * 48.0).check_filters(filters)
