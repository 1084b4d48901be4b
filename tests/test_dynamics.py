import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import safewing as sw
from safewing.dynamics import state_derivative, step, step_unchecked
from safewing.errors import ParameterError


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


# --------------------------------------------------------------------------- validation


def test_v_min_zero_is_a_valid_box():
    lim = sw.FixedWingLimits(0.0, 1.0, 0.2, 3.9)
    np.testing.assert_array_equal(lim.lower, [0.0, -0.2, -3.9])
    assert lim.contains(np.array([0.0, 0.0, 0.0]))


@pytest.mark.parametrize(
    "arguments, message",
    [
        ((-1.0, 25.0, 0.2, 3.9), "v_min: expected a number >= 0, got -1.0"),
        ((15.0, 1e308, 0.2, 3.9), "v_max: expected a number <= 10000 m/s, got 1e+308"),
        ((15.0, 25.0, 1e308, 3.9), "omega_max: expected a number <= 1000 rad/s, got 1e+308"),
        ((15.0, 25.0, 0.2, 1e308), "zeta_max: expected a number <= 10000 m/s, got 1e+308"),
        ((15.0, 25.0, 0.0, 3.9), "omega_max: expected a number > 0, got 0.0"),
        ((25.0, 25.0, 0.2, 3.9), "v_min: expected a value below v_max = 25.0, got 25.0"),
        ((15.0, 25.0, 0.2, math.inf), "zeta_max: expected a finite number, got inf"),
        ((15.0, 10**400, 0.2, 3.9), "v_max: expected a finite number, got 100000... (401 digits)"),
    ],
)
def test_limits_refuse_in_one_line(arguments, message):
    with pytest.raises(ParameterError) as info:
        sw.FixedWingLimits(*arguments)
    assert str(info.value) == message


X2 = np.array([[0.0, 0.0, 0.0, 0.0], [5.0, 1.0, 2.0, -3.0]])
U2 = np.array([[20.0, 0.1, 0.0], [18.0, -0.2, 1.0]])


def with_value(array, index, value):
    out = np.array(array, dtype=float)
    out[index] = value
    return out


@pytest.mark.parametrize(
    "states, inputs, dt, message",
    [
        (with_value(X2, (1, 2), np.nan), U2, 0.1, "states: expected finite values, got nan at index (1, 2)"),
        (with_value(X2, (0, 0), np.inf), U2, 0.1, "states: expected finite values, got inf at index (0, 0)"),
        (X2, with_value(U2, (1, 0), np.nan), 0.1, "inputs: expected finite values, got nan at index (1, 0)"),
        (X2[:, :3], U2, 0.1, "states: expected an array of shape (..., 4), got shape (2, 3)"),
        (X2, U2[:, :2], 0.1, "inputs: expected an array of shape (..., 3), got shape (2, 2)"),
        (
            X2,
            np.zeros((3, 3)),
            0.1,
            "states, inputs: expected leading axes that broadcast, got shapes (2, 4) and (3, 3)",
        ),
        (X2, U2, 0.0, "dt: expected a number > 0, got 0.0"),
        (X2, U2, -0.1, "dt: expected a number > 0, got -0.1"),
        (X2, U2, math.nan, "dt: expected a finite number, got nan"),
        (X2, U2, True, "dt: expected a finite number, got True"),
        (X2, U2, np.array([0.1, -0.1]), "dt: expected step lengths > 0 s, got -0.1"),
        (
            X2,
            U2,
            np.array([0.1, 0.1, 0.1]),
            "dt: expected a shape that broadcasts against the states' leading axes (2,), got (3,)",
        ),
        ("north", U2, 0.1, "states: expected an array of numbers of shape (..., 4), got str 'north'"),
    ],
    ids=[
        "nan-state",
        "inf-state",
        "nan-input",
        "state-width",
        "input-width",
        "no-broadcast",
        "dt-zero",
        "dt-negative",
        "dt-nan",
        "dt-bool",
        "dt-array-negative",
        "dt-array-shape",
        "states-word",
    ],
)
def test_step_refuses_bad_inputs_in_one_line(states, inputs, dt, message):
    with pytest.raises(ParameterError) as info:
        step(states, inputs, dt)
    assert str(info.value) == message


def test_step_unchecked_is_step_without_the_checks():
    rng = np.random.default_rng(0)
    states = rng.uniform(-100.0, 100.0, (50, 4))
    inputs = rng.uniform(-2.0, 25.0, (50, 3))
    np.testing.assert_array_equal(step_unchecked(states, inputs, 0.005), step(states, inputs, 0.005))
    # NaN passes straight through the fast path: that is what the checked step is for.
    assert np.isnan(step_unchecked(with_value(X2, (0, 0), np.nan), U2, 0.1)[0, 0])
    assert sw.step is step


def test_step_with_one_dt_per_state_is_each_step_alone():
    dts = np.array([0.1, 2.5])
    both = step(X2, U2, dts)
    for k in range(2):
        np.testing.assert_array_equal(both[k], step(X2[k], U2[k], float(dts[k])))
