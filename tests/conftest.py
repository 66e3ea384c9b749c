"""Shared fixtures: how tests run the command line, in-process or in a real subprocess."""

import pytest
from helpers import THREE_TARGETS_HZ, run_cli, run_subprocess


@pytest.fixture
def ppftool():
    """Run ``ppftool ARGS`` in-process (:func:`helpers.run_cli`); returns CompletedProcess."""
    return run_cli


@pytest.fixture
def ppftool_subprocess():
    """Run ``python -m ppftool ARGS`` in a subprocess; for the tests of real pipes and signals."""
    return run_subprocess


# The thesis beam and its designs, shared by the design tests (frozen objects, built once).


@pytest.fixture(scope="session")
def model():
    """The analytic thesis beam (``model`` with its defaults)."""
    from ppftool.model import BeamParameters, build_model

    return build_model(BeamParameters())


@pytest.fixture(scope="session")
def beam(model):
    """The thesis beam as a design plant: control and disturbance patches."""
    from ppftool.numerics.plant import plant_from_state_space

    return plant_from_state_space(model.system)


@pytest.fixture(scope="session")
def one_filter(beam):
    """The rule's one-filter design on the 33 Hz mode."""
    from ppftool.design import design_filters

    return design_filters(beam, [33.0])


@pytest.fixture(scope="session")
def three_filters(beam):
    """The rule's three-filter design (no ratio: it steps down from 1.45 to the margin)."""
    from ppftool.design import design_filters

    return design_filters(beam, THREE_TARGETS_HZ)


@pytest.fixture(scope="session")
def identified_beam(model):
    """The thesis beam as the pipeline sees it: measured (200 s record) and identified."""
    from ppftool.identify import identify_modes
    from ppftool.measure import MeasureSettings, measure_frf
    from ppftool.numerics.plant import plant_from_state_space

    frf = measure_frf(model.system, MeasureSettings(duration=200, nperseg=65536))
    ident = identify_modes(frf.freq_hz, frf.H, frf.coherence)
    return plant_from_state_space(ident.system)


# A small beam (six modes) and its one-filter design, for the tests of the whole-band report and
# the feedthrough compensation (fast: the full beam's 20 modes are not needed there).


@pytest.fixture(scope="session")
def small_model():
    """The thesis beam with its six lowest modes."""
    from ppftool.model import BeamParameters, build_model

    return build_model(BeamParameters(modes=6))


@pytest.fixture(scope="session")
def small_design(small_model):
    """The rule's one-filter design on the small beam's 33 Hz mode (compensating the model's D)."""
    from ppftool.design import design_filters
    from ppftool.numerics.plant import plant_from_state_space

    return design_filters(
        plant_from_state_space(small_model.system), [33.0], feedthrough_compensation="plant"
    )


# The README's pipelines at smoke size, run once: the reference comparison holds every file they
# write, and the API example is held to their first chain (model .. run1.h5). Both tests are in
# the xdist group "reference_pipelines", so that one worker runs the pipelines once.


@pytest.fixture(scope="session")
def reference_folder(tmp_path_factory):
    """A folder holding every stage file of ``reference_pipelines.PIPELINES``, run in-process."""
    from reference_pipelines import run_pipelines

    folder = tmp_path_factory.mktemp("reference_pipelines")
    run_pipelines(folder)
    return folder
