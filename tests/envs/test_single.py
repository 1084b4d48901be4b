"""The Gymnasium environment: check_env, the scripted traffic, the ego's shield."""

from __future__ import annotations

import doctest
import math
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import envs_scenarios
from gymnasium.utils.env_checker import check_env

import safewing as sw
import safewing.envs.single
from safewing.envs import SafewingEgoEnv
from safewing.errors import ParameterError


def test_check_env_passes():
    small_circle = envs_scenarios.small_circle()
    with warnings.catch_warnings():
        # Gymnasium recommends a normalised action Box; ours is the actuator box in SI units on purpose.
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
        # Without gymnasium.make there is no spec to build the other render modes from (there are none).
        warnings.filterwarnings("ignore", message=".*alternative render modes.*")
        check_env(SafewingEgoEnv(small_circle, decision_dt=0.05, render_mode="rgb_array"), skip_render_check=False)


def test_traffic_flies_the_scenario_like_simulate():
    # With decision_dt = dt and the ego commanding what the point controller would, the env is the
    # simulation loop: the same states as simulate (an independent loop) at every step.
    scenario = envs_scenarios.converging_circle(count=6, radius=150.0, duration=2.0)
    env = SafewingEgoEnv(scenario, ego=2, decision_dt=scenario.sim.dt)
    env.reset(seed=scenario.sim.seed)
    controller = sw.PointController(scenario.nominal.gain, scenario.nominal.offset)
    reference = sw.simulate(scenario)
    for k in range(scenario.steps):
        states = env.states
        np.testing.assert_allclose(states, reference.states[k], rtol=0, atol=1e-9)
        command = controller(k * scenario.sim.dt, states, scenario.goals())[2]
        env.step(command)
    np.testing.assert_allclose(env.states, reference.states[-1], rtol=0, atol=1e-9)


def test_unshielded_ego_collides_with_traffic_and_shielded_does_not():
    # Ego 0 flies straight across the circle at full speed; the traffic converges on the centre.
    scenario = envs_scenarios.converging_circle(count=8, radius=120.0, duration=10.0)
    straight = np.array([25.0, 0.0, 0.0], dtype=np.float32)

    def run(shield):
        env = SafewingEgoEnv(scenario, ego=0, shield=shield, decision_dt=0.05)
        env.reset(seed=1)
        lost, changed, closest = False, False, math.inf
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(straight)
            lost |= info["lost_separation"]
            changed |= info["shield_changed"]
            closest = min(closest, float(env.last_outcome.fleet_min_separation.min()))
            done = terminated or truncated
        return lost, changed, closest

    lost, changed, closest = run(True)
    assert not lost and changed and closest >= scenario.barrier.d_safe
    lost, changed, _ = run(False)
    assert lost and not changed


def test_reset_seed_and_render():
    scenario = envs_scenarios.converging_circle(count=5, radius=200.0, duration=1.0)
    env = SafewingEgoEnv(scenario, render_mode="rgb_array")
    first, _ = env.reset(seed=4)
    again, _ = env.reset(seed=4)
    np.testing.assert_array_equal(first, again)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3


def test_bad_ego_is_refused():
    small_circle = envs_scenarios.small_circle()
    with pytest.raises(ParameterError, match=r"ego: expected an aircraft index in \[0, 5\], got 6"):
        SafewingEgoEnv(small_circle, ego=6)
    env = SafewingEgoEnv(small_circle)
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="action: expected 3 finite numbers"):
        env.step(np.zeros(2))


def test_docstring_example():
    result = doctest.testmod(safewing.envs.single, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
