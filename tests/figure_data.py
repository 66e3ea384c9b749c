"""Tiny, hand-built inputs for the chapter figures' functions."""

from types import SimpleNamespace

import numpy as np

F = np.geomspace(1.0, 500.0, 64)
S = 2j * np.pi * F


def second_order(f_hz, zeta, s=S):
    """A unit-DC-gain resonance at ``f_hz``."""
    w = 2 * np.pi * f_hz
    return w**2 / (s**2 + 2 * zeta * w * s + w**2)


H = second_order(33.0, 0.01) - 0.5 * second_order(75.0, 0.02)


def z_map(fs):
    return {
        "fs": fs,
        "open_loop": np.exp(np.array([-0.01 + 0.3j, -0.01 - 0.3j])),
        "zeros": np.array([-1.0, 0.5, -20.0]),
        "filter_poles": np.exp(np.array([-0.05 + 0.5j])),
        "closed_loop": np.exp(np.array([-0.03 + 0.31j, -0.04 + 0.45j])),
    }


def discretize_sweep():
    fs = np.array([500.0, 1000.0, 2500.0])
    return {
        "maps": {"map1": z_map(2500.0), "map0": z_map(500.0)},
        "fs": fs,
        "kind": np.array(["structure", "filter"]),
        "zeta": np.array([[0.05, 0.1], [0.06, 0.12], [0.07, 0.13]]),
        "freq_hz": np.array([[32.0, 47.0], [32.5, 47.5], [33.0, 48.0]]),
        "open_loop_freq_hz": np.array([33.0, 48.0]),
    }


def scalar_loci(n=2):
    g = np.linspace(0.0, 1.5, 20)
    poles = np.stack(
        [
            -0.02 + 1j * (1 - 0.3 * g),
            -0.02 - 1j * (1 - 0.3 * g),
            -0.2 + 1j * (1.4 + 0.2 * g),
            -0.2 - 1j * (1.4 + 0.2 * g),
        ],
        axis=1,
    )
    return [
        {"label": f"case {k}", "gains": g, "poles": poles, "omega": 1.0, "limit": 1.0}
        for k in range(n)
    ]


def pole_path():
    return {
        "z": np.exp((-0.01 + 1j) * np.linspace(0.1, 3, 30)),
        "fs": np.geomspace(5000, 100, 30),
        "freq_hz": 33.0,
        "zeta": 0.01,
        "marks": [
            {"z": np.exp(-0.01 + 1j), "label": "2 f"},
            {"z": np.exp(-0.01 + 1.01j), "label": "f"},
        ],
    }


def excess_zeros():
    paths = {
        "fs": np.array([4000.0, 2000.0, 1000.0]),
        "z": np.array([[-3.7, -0.27], [-3.5, -0.3], [-3.0, -0.35]]),
    }
    return paths, np.array([-3.73, -0.268]), [-3.7, -0.27]


def mode_shape_facts():
    x = np.linspace(0.0, 1.0, 50)
    return SimpleNamespace(
        x=x,
        shapes=[np.sin(np.pi * n * x) for n in (1, 2, 6)],
        actuator_at=0.15,
        patch_length=0.025,
        mode6_node=1 / 6,
    )


def sine_panels(n=2):
    t = np.linspace(0.0, 1.0, 101)
    y = np.sin(2 * np.pi * 33 * t)
    traces = [("controlled", t, y), ("uncontrolled", t, 0.5 * y)]
    return [{"title": f"panel {k}", "traces": traces, "t_on": 0.5} for k in range(n)]
