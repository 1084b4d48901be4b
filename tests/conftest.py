"""Shared fixtures: the paper's aircraft and random pair states."""

from __future__ import annotations

import math

import numpy as np
import pytest

import safewing as sw

#: The scenario file of the simulator issue, verbatim (it must load and run).
ISSUE_TOML = """\
[vehicle]
v_min = 15.0
v_max = 25.0
turn_rate_max_deg = 13.0
climb_rate_max = 3.9

[barrier]
kind = "turn"              # "turn" | "straight"
d_safe = 5.0
delta = 0.01
margin = 0.1
sensor_compatible = true   # the paper's h~
beta = 0.5

[alpha]
kind = "cubic"             # "linear" | "cubic"
gain = 0.1

[sensing]
range = 319.0              # metres, or "inf"

[filter]
mode = "decentralized"     # | "centralized"

[nominal]
kind = "point"             # | "heading"
gain = 0.1
offset = 1.0

[sim]
dt = 0.005
duration = 20.0
seed = 1

[[aircraft]]
position = [-200.0, 0.0, 0.0]
heading_deg = 0.0
goal = [200.0, 0.0, 0.0]

[[aircraft]]
position = [200.0, 0.0, 0.0]
heading_deg = 180.0
goal = [-200.0, 0.0, 0.0]
"""


PAPER_LIMITS = sw.FixedWingLimits(v_min=15.0, v_max=25.0, omega_max=math.radians(13.0), zeta_max=3.9)


@pytest.fixture
def limits() -> sw.FixedWingLimits:
    return PAPER_LIMITS


@pytest.fixture
def turn() -> sw.TurnBarrier:
    return sw.TurnBarrier(PAPER_LIMITS, d_safe=5.0, delta=0.01, margin=0.1)


def random_pairs(seed: int, count: int, spread: float = 300.0, altitude: float = 20.0):
    """Random pair states (count, 4) each: positions in a box, any heading, altitude offsets."""
    rng = np.random.default_rng(seed)

    def one():
        return np.column_stack(
            [
                rng.uniform(-spread, spread, (count, 2)),
                rng.uniform(-2 * np.pi, 2 * np.pi, count),
                rng.uniform(-altitude, altitude, count),
            ]
        )

    return one(), one()


def finite_difference(fn, x1, x2, step=1e-6):
    """Central finite differences of a scalar pair function, shape (..., 8)."""
    pair = np.concatenate([x1, x2], axis=-1)
    out = np.empty(pair.shape)
    for k in range(8):
        bump = np.zeros(8)
        bump[k] = step
        plus, minus = pair + bump, pair - bump
        out[..., k] = (fn(plus[..., :4], plus[..., 4:]) - fn(minus[..., :4], minus[..., 4:])) / (2 * step)
    return out
