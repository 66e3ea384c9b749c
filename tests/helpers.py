"""Assertions shared by the command-line tests."""


def assert_one_line_error(result, status, fragment):
    """The command failed with ``status`` and one ``Error: ...`` line naming ``fragment``."""
    err = result.stderr.decode()
    assert result.returncode == status, err
    assert err.startswith("Error: ") and err.count("\n") == 1, err
    assert fragment in err
    assert "Traceback" not in err
