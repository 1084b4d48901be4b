import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import safewing as sw
from safewing.dynamics import state_derivative, step


@pytest.mark.parametrize("omega", [0.0, 0.2, -0.15, 1e-9])
def test_step_is_exact_against_a_tight_ode_solve(omega):
    x0 = np.array([10.0, -5.0, 0.7, 3.0])
    u = np.array([21.0, omega, -1.5])
    sol = solve_ivp(lambda t, x: state_derivative(x, u), (0, 2.0), x0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(step(x0, u, 2.0), sol.y[:, -1], atol=1e-8)


def test_step_composes_and_broadcasts():
    x0 = np.zeros((5, 4))
    u = np.tile([20.0, 0.1, 1.0], (5, 1))
    twice = step(step(x0, u, 0.5), u, 0.5)
    np.testing.assert_allclose(twice, step(x0, u, 1.0), atol=1e-12)


def test_limits_box_and_validation():
    lim = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    np.testing.assert_allclose(lim.lower, [15.0, -math.radians(13.0), -3.9])
    assert lim.contains(lim.clip(np.array([100.0, -5.0, 0.0])))
    with pytest.raises(ValueError, match="v_min.*25.0.*30.0"):
        sw.FixedWingLimits(30.0, 25.0, 0.2, 3.9)
    with pytest.raises(ValueError, match="omega_max.*-1"):
        sw.FixedWingLimits(15.0, 25.0, -1.0, 3.9)
    with pytest.raises(ValueError, match="zeta_max.*nan"):
        sw.FixedWingLimits(15.0, 25.0, 0.2, float("nan"))
    with pytest.raises(ValueError, match="v_max.*True"):
        sw.FixedWingLimits(15.0, True, 0.2, 3.9)
