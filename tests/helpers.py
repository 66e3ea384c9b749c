"""Assertions and small plants shared by the tests."""

import numpy as np


def assert_one_line_error(result, status, fragment):
    """The command failed with ``status`` and one ``Error: ...`` line naming ``fragment``."""
    err = result.stderr.decode()
    assert result.returncode == status, err
    assert err.startswith("Error: ") and err.count("\n") == 1, err
    assert fragment in err
    assert "Traceback" not in err


def two_mode_plant(feedthrough=0.05):
    """Collocated two-mode plant with a feedthrough, inputs [control, disturbance]."""
    w = 2 * np.pi * np.array([31.7, 73.4])
    zeta = np.array([0.0078, 0.0141])
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    C = np.zeros((1, 4))
    for k in range(2):
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[0.0, 1.0], [-(w[k] ** 2), -2 * zeta[k] * w[k]]]
        B[2 * k + 1] = [w[k] ** 2 * 0.3, w[k] ** 2 * (0.5 if k == 0 else -0.2)]
        C[0, 2 * k] = 1.0
    return A, B, C, np.array([[feedthrough, 0.02]])
