"""Shared fixtures: how tests run the real command line in a subprocess."""

import os
import subprocess
import sys

import pytest


@pytest.fixture
def ppftool():
    """Run ``python -m ppftool ARGS`` in a subprocess; returns CompletedProcess (bytes)."""

    def run(*args, stdin: bytes | None = None, cwd=None):
        env = {**os.environ, "PPFTOOL_DEBUG": ""}
        return subprocess.run(
            [sys.executable, "-m", "ppftool", *map(str, args)],
            input=stdin if stdin is not None else b"",
            capture_output=True,
            cwd=cwd,
            env=env,
            timeout=300,
        )

    return run
