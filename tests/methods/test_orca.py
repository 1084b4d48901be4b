"""ORCA (:mod:`safewing.methods.orca`): the projection onto the fixed-wing limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import safewing as sw
from safewing.methods.orca import project


def test_projection_onto_fixed_wing_limits_is_the_closed_form():
    limits = sw.FixedWingLimits()
    dt = 0.01
    states = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 3.0, 0.0]])
    velocity = np.array([[30.0, 0.0], [10.0 * math.cos(0.501), 10.0 * math.sin(0.501)], [0.0, 20.0], [0.0, 0.0]])
    u = project(states, velocity, np.array([0.0, 1.0, -9.0, 0.0]), limits, dt)
    assert u[:, 0] == pytest.approx([25.0, 15.0, 20.0, 15.0])  # clipped into [15, 25]
    assert u[1, 1] == pytest.approx(0.001 / dt)  # a small change is flown exactly
    assert u[2, 1] == pytest.approx(limits.omega_max)  # pi/2 - 1 rad is more than one step's turn
    assert u[3, 1] == 0.0  # ORCA asks to stop: keep the heading
    assert u[:, 2] == pytest.approx([0.0, 1.0, -limits.zeta_max, 0.0])


@given(
    theta=st.floats(-10.0, 10.0),
    vx=st.floats(-40.0, 40.0),
    vy=st.floats(-40.0, 40.0),
    zeta=st.floats(-10.0, 10.0),
    dt=st.floats(1e-3, 0.5),
)
def test_projection_is_always_flyable(theta, vx, vy, zeta, dt):
    limits = sw.FixedWingLimits()
    states = np.array([[0.0, 0.0, theta, 0.0]])
    u = project(states, np.array([[vx, vy]]), np.array([zeta]), limits, dt)
    assert limits.contains(u).all()
