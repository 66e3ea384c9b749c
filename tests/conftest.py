"""Shared fixtures: how tests run the command line, in-process or in a real subprocess."""

import pytest
from helpers import run_cli, run_subprocess


@pytest.fixture
def ppftool():
    """Run ``ppftool ARGS`` in-process (:func:`helpers.run_cli`); returns CompletedProcess."""
    return run_cli


@pytest.fixture
def ppftool_subprocess():
    """Run ``python -m ppftool ARGS`` in a subprocess; for the tests of real pipes and signals."""
    return run_subprocess
