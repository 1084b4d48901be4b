"""The environments honour what the scenario says, or refuse it with one line (issue #32).

A sensor model, non-cooperative aircraft and autopilot lag fly through the episode plan's
:class:`~safewing.sim.ReferenceStepper`: fed the nominal commands at every physics step, the env
is the simulation loop (the oracle is :func:`safewing.simulate` with the reference engine).
Spawn times (``[[flow]]`` entries) and waypoints are refused at construction. Steps before
``reset`` or after the end, and actions that are not three finite numbers, are refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import safewing as sw
from safewing.envs import SafewingEgoEnv, SafewingParallelEnv
from safewing.errors import ParameterError
from safewing.scenarios import scenario_from_dict

TWO = [
    {"position": [-150.0, 0.0, 0.0], "heading": 0.0, "goal": [150.0, 0.0, 0.0]},
    {"position": [150.0, 0.0, 0.0], "heading": math.pi, "goal": [-150.0, 0.0, 0.0]},
]


def _circle(*overrides):
    """Six aircraft converging on an 80 m circle: the shield acts within the first second."""
    base = ["formation.count=6", "formation.radius=80", "sim.duration=3", "sensing.range=350"]
    return sw.load_scenario("circle-20", [*base, "sim.engine=reference", *overrides])


def _fly_like_simulate(scenario):
    """Max |env - simulate| over the run, the env fed the nominal commands at every physics step."""
    env = SafewingParallelEnv(scenario, decision_dt=scenario.sim.dt, arrival_radius=1e-6)
    env.reset(seed=scenario.sim.seed)
    reference = sw.simulate(scenario)
    controller = sw.PointController(scenario.nominal.gain, scenario.nominal.offset)
    worst = 0.0
    for k in range(scenario.steps):
        states = env.states
        worst = max(worst, float(np.abs(states - reference.states[k]).max()))
        commands = controller(k * scenario.sim.dt, states, scenario.goals())
        env.step({agent: commands[i] for i, agent in enumerate(env.agents)})
    return max(worst, float(np.abs(env.states - reference.states[-1]).max()))


@pytest.mark.parametrize(
    "overrides",
    [
        ["sensing.position_noise_m=3.0"],
        ["sensing.dropout=0.5"],
        ["sensing.latency_s=0.05"],
        ["vehicle.autopilot_lag_s=0.3"],
        ["sensing.position_noise_m=1.0", "vehicle.autopilot_lag_s=0.2"],
    ],
    ids=["noise", "dropout", "latency", "lag", "noise-and-lag"],
)
def test_sensor_models_and_lag_fly_as_in_simulate(overrides):
    scenario = _circle(*overrides)
    assert _fly_like_simulate(scenario) <= 1e-9
    # ... and they matter: the ideal scenario's trajectory is not this one.
    ideal = sw.simulate(_circle())
    assert np.abs(ideal.states - sw.simulate(scenario).states).max() > 1e-6


def test_non_cooperative_aircraft_fly_their_nominal_as_in_simulate():
    aircraft = [dict(TWO[0], cooperative=False), TWO[1]]
    data = {"sensing": {"range": 350.0}, "sim": {"duration": 8.0, "engine": "reference"}, "aircraft": aircraft}
    scenario = scenario_from_dict(data)
    assert _fly_like_simulate(scenario) <= 1e-9


def test_the_ideal_scenario_still_flies_as_in_simulate():
    assert _fly_like_simulate(_circle()) <= 1e-9


@pytest.mark.parametrize(
    ("aircraft", "message"),
    [
        ([TWO[0], dict(TWO[1], spawn_time=2.0)], r"aircraft\[1\]\.spawn_time: expected 0 .* got 2 s"),
        ([dict(TWO[0], waypoints=[[0.0, 50.0, 0.0]]), TWO[1]], r"aircraft\[0\]\.waypoints: expected none .* got 1"),
    ],
    ids=["spawn-time", "waypoints"],
)
@pytest.mark.parametrize("env_class", [SafewingParallelEnv, SafewingEgoEnv])
def test_what_the_envs_cannot_fly_is_refused_at_construction(env_class, aircraft, message):
    scenario = scenario_from_dict({"sensing": {"range": 350.0}, "sim": {"duration": 1.0}, "aircraft": aircraft})
    with pytest.raises(ParameterError, match=message):
        env_class(scenario)


def test_a_flow_scenario_is_refused_rather_than_started_all_at_once():
    # It used to start every aircraft of its flows at t = 0 (hundreds of pairs closer than D_s).
    with pytest.raises(ParameterError, match=r"aircraft\[\d+\]\.spawn_time: expected 0 .*\[\[flow\]\]"):
        SafewingParallelEnv("crossing-streams")


@pytest.mark.parametrize("env_class", [SafewingParallelEnv, SafewingEgoEnv])
def test_a_step_before_reset_is_refused(env_class):
    env = env_class("head-on", overrides=["sim.duration=0.1"])
    action = {} if env_class is SafewingParallelEnv else np.array([20.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match=r"step: expected reset\(\) before the first step"):
        env.step(action)


def test_a_step_after_truncation_is_refused():
    env = SafewingParallelEnv("head-on", overrides=["sim.duration=0.1"], decision_dt=0.1)
    env.reset(seed=0)
    env.step({agent: env.action_space(agent).high for agent in env.agents})
    assert env.agents == []
    with pytest.raises(ParameterError, match=r"step: expected reset\(\) after the episode ended"):
        env.step({})
    env.reset(seed=0)  # a reset starts again
    env.step({agent: env.action_space(agent).high for agent in env.agents})

    ego = SafewingEgoEnv("head-on", overrides=["sim.duration=0.1"], decision_dt=0.1)
    ego.reset(seed=0)
    *_, truncated, _ = ego.step(ego.action_space.high)
    assert truncated
    with pytest.raises(ParameterError, match=r"step: expected reset\(\) after the episode ended"):
        ego.step(ego.action_space.high)


BAD_ACTIONS = [
    ("string", "abc"),
    ("digit-strings", ["1", "2", "3"]),
    ("bools", [True, False, True]),
    ("complex", [1 + 1j, 0.0, 0.0]),
    ("short", [1.0, 2.0]),
    ("column", [[20.0], [0.0], [0.0]]),
    ("nan", [math.nan, 0.0, 0.0]),
    ("none", None),
    ("dict", {"v": 1.0}),
]


@pytest.mark.parametrize(("label", "action"), BAD_ACTIONS, ids=[label for label, _ in BAD_ACTIONS])
def test_an_action_that_is_not_three_finite_numbers_is_named(label, action):
    env = SafewingParallelEnv("head-on", overrides=["sim.duration=0.1"])
    env.reset(seed=0)
    actions = {"aircraft_0": action, "aircraft_1": env.action_space("aircraft_1").high}
    with pytest.raises(ParameterError, match=r"actions\['aircraft_0'\]: expected 3 finite numbers"):
        env.step(actions)
    ego = SafewingEgoEnv("head-on", overrides=["sim.duration=0.1"])
    ego.reset(seed=0)
    with pytest.raises(ParameterError, match=r"action: expected 3 finite numbers \[v, omega, zeta\]"):
        ego.step(action)


def test_actions_that_are_not_a_dict_are_named():
    env = SafewingParallelEnv("head-on", overrides=["sim.duration=0.1"])
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="actions: expected a dict of agent -> action, got list"):
        env.step([[20.0, 0.0, 0.0]] * 2)


@pytest.mark.parametrize("neighbours", [10**9, 4097, 2.0, -1, True])
def test_neighbour_slots_are_bounded(neighbours):
    # 10**9 used to attempt a 22.4 GiB allocation for the observation bounds.
    with pytest.raises(ParameterError, match=r"neighbours: expected an integer >= 0 and <= 4096"):
        SafewingParallelEnv("head-on", neighbours=neighbours)
