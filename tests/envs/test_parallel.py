"""The PettingZoo environment: the API and seed tests, observations, infos, arrival and truncation."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import envs_scenarios
from pettingzoo.test import parallel_api_test, parallel_seed_test, seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import safewing.envs.parallel
from safewing.envs import Rewards, SafewingParallelEnv
from safewing.envs.core import observation_size
from safewing.errors import ParameterError
from safewing.scenarios import scenario_from_dict


def test_parallel_api_test_passes():
    small_circle = envs_scenarios.small_circle()
    env = SafewingParallelEnv(small_circle, decision_dt=0.05)
    parallel_api_test(env, num_cycles=200)


def test_parallel_api_test_with_arrivals():
    # Goals 60 m ahead: agents terminate one by one (arrival radius 50 m) before the horizon.
    scenario = scenario_from_dict(
        {
            "sensing": {"range": 350.0},
            "sim": {"duration": 10.0},
            "aircraft": [
                {"position": [0.0, 400.0 * k, 0.0], "heading": 0.0, "goal": [60.0 + 40.0 * k, 400.0 * k, 0.0]}
                for k in range(4)
            ],
        }
    )
    env = SafewingParallelEnv(scenario, decision_dt=0.1)
    parallel_api_test(env, num_cycles=200)


def test_seed_tests_pass():
    small_circle = envs_scenarios.small_circle()
    parallel_seed_test(lambda: SafewingParallelEnv(small_circle, decision_dt=0.05), num_cycles=30)
    seed_test(lambda: parallel_to_aec(SafewingParallelEnv(small_circle, decision_dt=0.05)), num_cycles=30)


def _rollout(env, seed, steps):
    env.reset(seed=seed)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    trace = []
    for _ in range(steps):
        if not env.agents:
            break
        env.step({agent: env.action_space(agent).sample() for agent in env.agents})
        trace.append(env.states)
    return np.array(trace)


def test_identical_seeds_identical_trajectories_and_seed_reexpands_formation():
    # Random traffic: the seed draws the formation, so two seeds give two fleets.
    scenario = scenario_from_dict(
        {
            "sensing": {"range": 350.0},
            "sim": {"duration": 1.0},
            "formation": {"kind": "random", "count": 5, "size": 3000.0, "min_spacing": 400.0},
        }
    )
    one, two = SafewingParallelEnv(scenario), SafewingParallelEnv(scenario)
    np.testing.assert_array_equal(_rollout(one, 7, 5), _rollout(two, 7, 5))
    first = one.reset(seed=7)[0]["aircraft_0"]
    other = one.reset(seed=8)[0]["aircraft_0"]
    assert not np.array_equal(first, other)
    assert one.scenario.sim.seed == 8
    # reset() without a seed continues a sequence fixed by the last seed.
    one.reset(seed=3)
    two.reset(seed=3)
    np.testing.assert_array_equal(one.reset()[0]["aircraft_0"], two.reset()[0]["aircraft_0"])


def _body(offset, theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1], offset[2]])


def test_observation_layout_by_hand():
    # Aircraft 0 at the origin heading 90 deg; 1 is 100 m north (ahead), 2 is 200 m east (to its
    # right), 3 is 500 m away (outside R = 350 m): only 1 and 2 are sensed, nearest first.
    aircraft = [
        {"position": [0.0, 0.0, 10.0], "heading": math.pi / 2, "goal": [1000.0, 0.0, 0.0]},
        {"position": [0.0, 100.0, 20.0], "heading": math.pi, "goal": [0.0, 1000.0, 0.0]},
        {"position": [200.0, 0.0, 10.0], "heading": 0.0, "goal": [0.0, -1000.0, 0.0]},
        {"position": [0.0, -500.0, 10.0], "heading": 0.0, "goal": [-1000.0, 0.0, 0.0]},
    ]
    scenario = scenario_from_dict({"sensing": {"range": 350.0}, "sim": {"duration": 1.0}, "aircraft": aircraft})
    env = SafewingParallelEnv(scenario, neighbours=3)
    obs = env.reset(seed=1)[0]["aircraft_0"]
    assert obs.shape == (observation_size(3),) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[:9], [-1000.0, 0.0, 10.0, 0.0, 1.0, 10.0, 1000.0, 0.0, 0.0], atol=1e-6)
    first = obs[9:15]
    np.testing.assert_allclose(first[1:4], _body([0.0, 100.0, 10.0], math.pi / 2), atol=1e-5)
    np.testing.assert_allclose(first[[0, 4, 5]], [1.0, math.cos(math.pi / 2), math.sin(math.pi / 2)], atol=1e-6)
    second = obs[15:21]
    np.testing.assert_allclose(second[1:4], [0.0, -200.0, 0.0], atol=1e-4)  # to the right: y_b < 0
    np.testing.assert_allclose(second[[0, 4, 5]], [1.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_array_equal(obs[21:27], np.zeros(6))  # aircraft 3 is not sensed: padded
    assert obs in env.observation_space("aircraft_0")


def test_a_far_aircraft_does_not_change_an_observation():
    # Sensing is structural: moving an out-of-range aircraft leaves the others' observations alone.
    def observations(far_x):
        aircraft = [
            {"position": [0.0, 0.0, 0.0], "heading": 0.0, "goal": [1000.0, 0.0, 0.0]},
            {"position": [150.0, 50.0, 0.0], "heading": 1.0, "goal": [0.0, 1000.0, 0.0]},
            {"position": [far_x, 0.0, 0.0], "heading": 0.0, "goal": [0.0, -1000.0, 0.0]},
        ]
        scenario = scenario_from_dict({"sensing": {"range": 350.0}, "sim": {"duration": 1.0}, "aircraft": aircraft})
        return SafewingParallelEnv(scenario).reset(seed=1)[0]["aircraft_0"]

    np.testing.assert_array_equal(observations(-900.0), observations(-2500.0))


def test_infos_report_the_shield():
    # Head-on at 120 m, both flying straight at full speed: the shield must turn them.
    aircraft = [
        {"position": [-60.0, 0.0, 0.0], "heading": 0.0, "goal": [1000.0, 0.0, 0.0]},
        {"position": [60.0, 0.0, 0.0], "heading": math.pi, "goal": [-1000.0, 0.0, 0.0]},
    ]
    scenario = scenario_from_dict({"sensing": {"range": 350.0}, "sim": {"duration": 10.0}, "aircraft": aircraft})
    env = SafewingParallelEnv(scenario, decision_dt=0.1)
    env.reset(seed=1)
    straight = np.array([25.0, 0.0, 0.0], dtype=np.float32)
    changed = []
    for _ in range(60):
        _, rewards, _, _, infos = env.step({agent: straight for agent in env.agents})
        info = infos["aircraft_0"]
        assert set(info) == {
            "shield_changed",
            "shield_change",
            "shield_change_max",
            "min_barrier",
            "status",
            "min_separation",
            "lost_separation",
            "arrived",
        }
        changed.append(info["shield_changed"])
        assert info["status"] in ("unconstrained", "optimal")
        assert info["min_barrier"] >= 0.0 and not info["lost_separation"]
        assert 0.0 <= info["shield_change"] <= info["shield_change_max"] <= math.sqrt(3.0)
        # The applied commands differ from the action by exactly the reported norm (range units).
        applied = env.last_outcome.applied[:, 0]
        scale = env.safety_filter.limits.upper - env.safety_filter.limits.lower
        norms = np.linalg.norm((applied - straight) / scale, axis=1)
        assert math.isclose(norms.max(), info["shield_change_max"], rel_tol=1e-9, abs_tol=1e-12)
        assert math.isclose(norms.mean(), info["shield_change"], rel_tol=1e-9, abs_tol=1e-12)
    assert any(changed)
    # Unshielded, the same actions change nothing and collide.
    bare = SafewingParallelEnv(scenario, decision_dt=0.1, shield=False)
    bare.reset(seed=1)
    lost = False
    for _ in range(60):
        _, _, _, _, infos = bare.step({agent: straight for agent in bare.agents})
        assert not infos["aircraft_0"]["shield_changed"] and infos["aircraft_0"]["min_barrier"] == math.inf
        lost |= infos["aircraft_0"]["lost_separation"]
    assert lost


def test_rewards_add_up_from_their_terms():
    aircraft = [
        {"position": [0.0, 0.0, 0.0], "heading": 0.0, "goal": [120.0, 0.0, 0.0]},
        {"position": [0.0, 1000.0, 0.0], "heading": 0.0, "goal": [2000.0, 1000.0, 0.0]},
    ]
    scenario = scenario_from_dict({"sensing": {"range": 350.0}, "sim": {"duration": 20.0}, "aircraft": aircraft})
    weights = Rewards(progress=0.5, arrival=7.0, intervention=3.0, separation_loss=11.0)
    env = SafewingParallelEnv(scenario, decision_dt=0.5, arrival_radius=50.0, rewards=weights)
    env.reset(seed=1)
    action = np.array([20.0, 0.0, 0.0], dtype=np.float32)
    _, rewards, terminations, _, _ = env.step({agent: action for agent in env.agents})
    # 0.5 s at 20 m/s straight at the goal: 10 m of progress each, nobody sensed, no arrival.
    assert rewards["aircraft_0"] == pytest.approx(0.5 * 10.0)
    assert rewards["aircraft_1"] == pytest.approx(0.5 * 10.0)
    total = 0.0
    while "aircraft_0" in env.agents:
        _, rewards, terminations, _, infos = env.step({agent: action for agent in env.agents})
        total += rewards["aircraft_0"]
    assert terminations["aircraft_0"] and infos["aircraft_0"]["arrived"]
    # Arrival at 50 m from the goal at the first physics step past it; progress is what was flown.
    distance = np.linalg.norm(env.states[0, :2] - [120.0, 0.0])
    assert distance <= 50.0
    assert total == pytest.approx(0.5 * (110.0 - distance) + 7.0)
    # The departed aircraft is out of the fleet: the other one keeps flying, alone.
    assert env.agents == ["aircraft_1"]
    before = env.states
    observations, rewards, _, _, _ = env.step({"aircraft_1": action})
    assert set(observations) == set(rewards) == {"aircraft_1"}
    assert np.isnan(env.last_outcome.applied[:, 0]).all() and not np.isnan(env.last_outcome.applied[:, 1]).any()
    np.testing.assert_array_equal(env.states[0], before[0])


def test_truncation_at_the_scenario_duration():
    scenario = envs_scenarios.converging_circle(count=4, radius=1000.0, duration=1.0)
    env = SafewingParallelEnv(scenario, decision_dt=0.15)  # 30 physics steps; 200 = 6 x 30 + 20
    env.reset(seed=1)
    steps = 0
    while env.agents:
        _, _, terminations, truncations, _ = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    assert steps == 7 == env.max_decisions
    assert all(truncations.values()) and not any(terminations.values())
    assert env.last_outcome.physics_steps == 20
    # Issue #32: a step after the episode ended is refused (it used to return five empty dicts).
    with pytest.raises(ParameterError, match=r"step: expected reset\(\) after the episode ended"):
        env.step({})


def test_render_returns_a_frame():
    small_circle = envs_scenarios.small_circle()
    env = SafewingParallelEnv(small_circle, render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: env.action_space(a).sample() for a in env.agents})
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.min() < 128 < frame.max()  # something is drawn on a light background
    assert SafewingParallelEnv(small_circle).render() is None


def test_bad_arguments_are_refused():
    small_circle = envs_scenarios.small_circle()
    with pytest.raises(ParameterError, match="decision_dt: expected a whole multiple of sim.dt"):
        SafewingParallelEnv(small_circle, decision_dt=0.0123)
    with pytest.raises(ParameterError, match="neighbours: expected an integer >= 0"):
        SafewingParallelEnv(small_circle, neighbours=-1)
    with pytest.raises(ParameterError, match="render_mode"):
        SafewingParallelEnv(small_circle, render_mode="ansi")
    with pytest.raises(ParameterError, match="rewards.arrival: expected a number >= 0"):
        Rewards(arrival=-1.0)
    env = SafewingParallelEnv(small_circle)
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="expected an action for every live agent"):
        env.step({"aircraft_0": env.action_space("aircraft_0").sample()})
    with pytest.raises(ParameterError, match="aircraft_99"):
        env.step({"aircraft_99": np.zeros(3)})
    actions = {a: env.action_space(a).sample() for a in env.agents}
    actions["aircraft_1"] = np.array([np.nan, 0.0, 0.0])
    with pytest.raises(ParameterError, match=r"actions\['aircraft_1'\]: expected 3 finite numbers"):
        env.step(actions)


def test_builtin_name_and_overrides():
    env = SafewingParallelEnv("circle-20", overrides=["sim.duration=2"])
    assert len(env.possible_agents) == 20 and env.max_decisions == 20


def test_docstring_example():
    result = doctest.testmod(safewing.envs.parallel, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_an_arrived_aircraft_leaves_the_fleet_the_shield_sees():
    # Aircraft 0 starts 10 m from its goal (behind it), head-on to aircraft 1 on 1's straight path. With a
    # 20 m arrival radius 0 leaves at once, and 1 flies straight through where 0 stopped with its
    # command untouched; when 0 cannot arrive (1 mm radius) the shield turns 1 away from it.
    aircraft = [
        {"position": [110.0, 0.0, 0.0], "heading": math.pi, "goal": [120.0, 0.0, 0.0]},
        {"position": [-150.0, 0.0, 0.0], "heading": 0.0, "goal": [2000.0, 0.0, 0.0]},
    ]
    scenario = scenario_from_dict({"sensing": {"range": 350.0}, "sim": {"duration": 15.0}, "aircraft": aircraft})
    straight = np.array([20.0, 0.0, 0.0], dtype=np.float32)

    def fly(arrival_radius):
        env = SafewingParallelEnv(scenario, decision_dt=0.5, arrival_radius=arrival_radius)
        env.reset(seed=1)
        changed = []
        while "aircraft_1" in env.agents:
            actions = {agent: straight for agent in env.agents}
            _, _, _, _, infos = env.step(actions)
            changed.append(infos["aircraft_1"]["shield_changed"])
        return env, changed

    env, changed = fly(arrival_radius=20.0)
    assert not any(changed)
    assert abs(env.states[1, 1]) < 1e-9 and env.states[1, 0] > 120.0  # straight along x, through 0's last place
    _, changed = fly(arrival_radius=1e-3)
    assert any(changed)


def _observe_by_loops(states, goals, flying, sensing_range, neighbours):
    """The observation layout written out aircraft by aircraft (an independent oracle)."""
    rows = []
    for i in range(len(states)):
        px, py, theta, pz = states[i]
        row = [px - goals[i, 0], py - goals[i, 1], pz - goals[i, 2], math.cos(theta), math.sin(theta), pz, *goals[i]]
        others = []
        for j in range(len(states)):
            if j == i or not flying[j]:
                continue
            offset = np.array([states[j, 0] - px, states[j, 1] - py, states[j, 3] - pz])
            distance = float(np.linalg.norm(offset))
            if distance <= sensing_range:
                others.append((distance, j, offset))
        others.sort(key=lambda item: (item[0], item[1]))
        for _, j, offset in others[:neighbours]:
            turn = states[j, 2] - theta
            row += [1.0, *_body(offset, theta), math.cos(turn), math.sin(turn)]
        row += [0.0] * (6 * (neighbours - min(neighbours, len(others))))
        rows.append(row)
    return np.array(rows)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_observations_match_a_loop_over_aircraft(seed):
    from safewing.envs.core import observe

    rng = np.random.default_rng(seed)
    count = 30
    states = np.column_stack(
        [rng.uniform(0, 900, (count, 2)), rng.uniform(-math.pi, math.pi, count), rng.uniform(-30, 30, count)]
    )
    goals = rng.uniform(-2000, 2000, (count, 3))
    flying = rng.random(count) < 0.8
    for sensing_range, neighbours in ((350.0, 4), (math.inf, 3), (200.0, 0)):
        got = observe(states, goals, np.ones(count, dtype=bool), flying, sensing_range, neighbours)
        expected = _observe_by_loops(states, goals, flying, sensing_range, neighbours)
        np.testing.assert_allclose(got, expected.astype(np.float32), rtol=1e-6, atol=1e-3)
