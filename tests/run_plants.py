"""The plants and controllers the tests of ``run`` and its numerics share.

A 20-mode pinned-beam-like model built from the closed form (modes at 8.30 n^2 Hz, the thesis's
damping, slope-difference patch coupling, collocated sensor, static correction of the truncated
modes as feedthrough, negative DC gain), optionally with a 2-pole smoothing filter on the control
input (then ``A`` is not block diagonal); Tustin PPF filters built with
``scipy.signal.cont2discrete``; and the eigenvalues of the sampled loop assembled from
``cont2discrete`` ZOH matrices (an oracle independent of the modal form).
"""

import numpy as np
import scipy.linalg
from scipy.signal import cont2discrete

FS = 2500.0
LENGTH = 37 * 0.0254
PATCH = 0.0254
THESIS_ZETA = {2: 0.0078, 3: 0.0141, 4: 0.0117, 5: 0.0085, 6: 0.0030}
IDEAL = dict(saturation=None, adc_bits=0, dac_bits=0)


def _slope_difference(n, centre):
    k = n * np.pi / LENGTH
    return k * (np.cos(k * (centre + PATCH / 2)) - np.cos(k * (centre - PATCH / 2)))


def beam_plant(modes=20, smoothing_hz=None, truncated=200):
    """(A, B, C, D) of the pinned beam, inputs [control, disturbance], DC gain -0.12 V/V."""
    n_all = np.arange(1, truncated + 1)
    w = 2 * np.pi * 8.30 * n_all**2
    zeta = np.array([THESIS_ZETA.get(int(n), 0.01) for n in n_all])
    b_u = _slope_difference(n_all, 6 * 0.0254)
    b_w = 0.8 * _slope_difference(n_all, LENGTH - 14 * 0.0254)
    c = -b_u * 0.12 / np.sum(b_u**2 / w**2)  # collocated: every residue c b_u < 0
    rest = slice(modes, None)
    d_u, d_w = (
        np.sum(c[rest] * b_u[rest] / w[rest] ** 2),
        np.sum(c[rest] * b_w[rest] / w[rest] ** 2),
    )
    n = modes
    i = 2 * np.arange(n)
    A = np.zeros((2 * n, 2 * n))
    A[i, i + 1] = 1.0
    A[i + 1, i] = -(w[:n] ** 2)
    A[i + 1, i + 1] = -2 * zeta[:n] * w[:n]
    B = np.zeros((2 * n, 2))
    B[i + 1, 0], B[i + 1, 1] = b_u[:n], b_w[:n]
    C = np.zeros((1, 2 * n))
    C[0, i] = c[:n]
    D = np.array([[d_u, d_w]])
    if smoothing_hz is None:
        return A, B, C, D
    wf, zf = 2 * np.pi * smoothing_hz, 0.7071
    A2 = scipy.linalg.block_diag(A, [[0.0, 1.0], [-(wf**2), -2 * zf * wf]])
    A2[: 2 * n, 2 * n] = B[:, 0]  # the filter output drives the control patch
    B2 = np.zeros((2 * n + 2, 2))
    B2[: 2 * n, 1], B2[-1, 0] = B[:, 1], wf**2
    return A2, B2, np.hstack([C, [[d_u, 0.0]]]), np.array([[0.0, d_w]])


def control_dc_gain(plant):
    A, B, C, D = plant
    return float((D[:, :1] - C @ np.linalg.solve(A, B[:, :1]))[0, 0])


def ppf_controller(plant, filters, fs=FS):
    """Parallel Tustin PPF filters (freq Hz, zeta, share of the DC-gain bound) and the sign."""
    dc = control_dc_gain(plant)
    parts = []
    for f, zeta, share in filters:
        w = 2 * np.pi * f
        cont = (
            np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]]),
            np.array([[0.0], [share / abs(dc) * w**2]]),
            np.array([[1.0, 0.0]]),
            np.zeros((1, 1)),
        )
        parts.append(cont2discrete(cont, 1.0 / fs, method="bilinear")[:4])
    controller = (
        scipy.linalg.block_diag(*[p[0] for p in parts]),
        np.vstack([p[1] for p in parts]),
        np.hstack([p[2] for p in parts]),
        sum(p[3] for p in parts),
    )
    return controller, float(np.sign(dc))


MODE2 = 8.30 * 4  # 33.2 Hz
ONE_FILTER = [(1.45 * MODE2, 0.15, 0.5)]
TWO_FILTERS = [(1.45 * MODE2, 0.15, 0.5), (1.3 * 8.30 * 9, 0.18, 0.2)]


def closed_loop_eigenvalues(plant, controller, sign, fs=FS, delay=0.0):
    """Eigenvalues of the causal sampled loop ``[x, xc, u[k-1], ..., u[k-m-1]]`` from ZOH
    matrices: over step k the plant holds ``u[k-m-1]`` for the delay's fraction ``f`` of the
    step and ``u[k-m]`` after it (``delay = m + f``); the sensor's feedthrough sees the input
    held at the sample, ``u[k-m-1]``."""
    A, B, C, D = plant
    Ad, Bd, Cd, Dd = controller
    T = 1.0 / fs
    m = int(np.floor(delay))
    f = delay - m
    sys_u = (A, B[:, :1], C, D[:, :1])
    Phi, Gb, *_ = cont2discrete(sys_u, T * (1 - f), method="zoh")
    if f > 0:
        Pf, Gf, *_ = cont2discrete(sys_u, T * f, method="zoh")
        Phi, Ga = Phi @ Pf, Phi @ Gf
    else:
        Ga = np.zeros_like(Gb)
    n, nc = A.shape[0], Ad.shape[0]
    ip = n + nc  # past inputs p_j = u[k-j], j = 1..m+1
    N = ip + m + 1
    cy = np.zeros(N)  # y_k
    cy[:n], cy[ip + m] = C[0], D[0, 0]
    cu = sign * Dd[0, 0] * cy  # u_k
    cu[n:ip] += sign * Cd[0]
    ua = np.eye(N)[ip + m]  # u[k-m-1]
    ub = cu if m == 0 else np.eye(N)[ip + m - 1]  # u[k-m]
    M = np.zeros((N, N))
    M[:n, :n] = Phi
    M[:n] += np.outer(Ga[:, 0], ua) + np.outer(Gb[:, 0], ub)
    M[n:ip, n:ip] = Ad
    M[n:ip] += np.outer(Bd[:, 0], cy)
    M[ip] = cu
    for j in range(1, m + 1):
        M[ip + j, ip + j - 1] = 1.0
    return np.linalg.eigvals(M)
