"""The environments' compiled fast path flies exactly what the reference pipeline flies."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import envs_scenarios

import safewing as sw
from safewing.controllers import AltitudeLayers
from safewing.envs import SafewingEgoEnv, SafewingParallelEnv
from safewing.envs.core import OWN_FEATURES, observe, observe_egos
from safewing.scenarios.build import build_controller


def _reference(scenario):
    return dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, engine="reference"))


def _assert_outcomes_equal(fast, slow):
    for field in dataclasses.fields(fast):
        np.testing.assert_array_equal(getattr(fast, field.name), getattr(slow, field.name), err_msg=field.name)


# The product's nominal controller (altitude layers, arc approach: one engine call per physics
# step) and the bare point controller of the built-in scenarios (one compiled call per decision).
NOMINALS = {"product": {}, "point": {"nominal": {"layer_spacing": 0.0, "approach": "direct"}}}


@pytest.mark.parametrize("nominal", sorted(NOMINALS))
def test_the_ego_env_takes_the_compiled_path_and_flies_the_reference_bits(nominal):
    # 12 aircraft converging on 90 m: the shield acts, the traffic arrives and leaves (arrival
    # radius 60 m), the ego flies random commands; both paths give the same bits at every step.
    scenario = envs_scenarios.converging_circle(count=12, radius=90.0, duration=10.0, **NOMINALS[nominal])
    assert (type(build_controller(scenario)) is sw.PointController) == (nominal == "point")
    fast = SafewingEgoEnv(scenario, ego=3, decision_dt=0.05, arrival_radius=60.0)
    slow = SafewingEgoEnv(_reference(scenario), ego=3, decision_dt=0.05, arrival_radius=60.0)
    assert fast._shell.engine is not None and slow._shell.engine is None
    rng = np.random.default_rng(0)
    a, _ = fast.reset(seed=2)
    b, _ = slow.reset(seed=2)
    np.testing.assert_array_equal(a, b)
    changed = left = False
    done = False
    while not done:
        action = rng.uniform(fast.action_space.low, fast.action_space.high).astype(np.float32)
        one, two = fast.step(action), slow.step(action)
        np.testing.assert_array_equal(one[0], two[0])
        assert one[1:4] == two[1:4] and one[4] == two[4]
        _assert_outcomes_equal(fast.last_outcome, slow.last_outcome)
        np.testing.assert_array_equal(fast.states, slow.states)
        changed |= one[4]["shield_changed"]
        left |= bool(fast.last_outcome.arrived.any())
        done = one[2] or one[3]
    assert changed and left  # the test saw the shield act and aircraft leave


# A goal offset whose bearing lies on the edge at -pi/4 of 8 layer sectors, where numpy's arctan2
# and the C library's atan2 (numba's) differ by an ulp and put the goal in different sectors.
EDGE_DX, EDGE_DY = 2762.331578943161, -2762.331578943162


def _sector(bearing: float, sectors: int) -> float:
    return math.floor((bearing + math.pi) / (2.0 * math.pi) * sectors) % sectors


def test_the_layers_on_a_sector_edge_fly_the_reference_bits():
    # Beyond the 400 m handover the product's layers pick each goal's altitude by the bearing;
    # aircraft 1 starts on a sector's edge, where the one compiled call per decision must take
    # numpy's arctan2 (envs.fused.numpy_bearings), not numba's atan2, to fly the reference bits.
    from safewing.engine.nominal import settled_sector

    libm = math.atan2(EDGE_DY, EDGE_DX)
    numpy = float(np.arctan2(np.array([EDGE_DY]), np.array([EDGE_DX]))[0])
    assert _sector(libm, 8) != _sector(numpy, 8) and not settled_sector(EDGE_DX, EDGE_DY, libm, 8, 400.0)
    aircraft = [
        {"position": [0.0, 600.0, 0.0], "heading_deg": 0.0, "goal": [3000.0, 600.0, 0.0]},
        {"position": [0.0, 0.0, 40.0], "heading_deg": -45.0, "goal": [EDGE_DX, EDGE_DY, 0.0]},
        {"position": [-500.0, -100.0, 0.0], "heading_deg": 0.0, "goal": [2500.0, -100.0, 0.0]},
    ]
    scenario = envs_scenarios.scenario_from_dict(
        {"name": "edge", "sim": {"duration": 1.0}, "nominal": {"layer_sectors": 8}, "aircraft": aircraft}
    )
    assert isinstance(build_controller(scenario), AltitudeLayers)
    fast = SafewingEgoEnv(scenario, ego=0, decision_dt=0.05)
    slow = SafewingEgoEnv(_reference(scenario), ego=0, decision_dt=0.05)
    assert fast._shell.engine is not None and slow._shell.engine is None
    rng = np.random.default_rng(3)
    fast.reset(seed=0)
    slow.reset(seed=0)
    done = False
    while not done:
        action = rng.uniform(fast.action_space.low, fast.action_space.high).astype(np.float32)
        one, two = fast.step(action), slow.step(action)
        np.testing.assert_array_equal(one[0], two[0])
        _assert_outcomes_equal(fast.last_outcome, slow.last_outcome)
        np.testing.assert_array_equal(fast.states, slow.states)
        done = one[2] or one[3]


def test_a_settled_sector_is_numpys_sector():
    # Bearings within a few ulps of every edge of 4, 6 and 8 sectors (where the two libraries'
    # last bits can put a goal in different sectors: EDGE_DX, EDGE_DY) and random ones: wherever
    # settled_sector says the C library's atan2 settles the layer, numpy's arctan2 gives the same.
    from safewing.engine.nominal import settled_sector

    rng = np.random.default_rng(0)
    unsettled = 0
    for sectors in (4, 6, 8):
        edges = -math.pi + 2.0 * math.pi * np.arange(sectors + 1) / sectors
        bearings = np.concatenate([(edges[:, None] + rng.normal(0.0, 2e-15, (sectors + 1, 3000))).ravel(),
                                   rng.uniform(-math.pi, math.pi, 5000)])  # fmt: skip
        length = rng.uniform(401.0, 5000.0, bearings.size)
        dx, dy = length * np.cos(bearings), length * np.sin(bearings)
        numpy_sector = np.floor((np.arctan2(dy, dx) + math.pi) / (2.0 * math.pi) * sectors) % sectors
        for i in range(bearings.size):
            libm = math.atan2(dy[i], dx[i])
            if settled_sector(dx[i], dy[i], libm, sectors, 400.0):
                assert _sector(libm, sectors) == numpy_sector[i], (dx[i], dy[i], sectors)
            else:
                unsettled += 1
    assert unsettled  # the guard is exercised


def test_the_parallel_env_takes_the_compiled_path_and_flies_the_reference_bits():
    scenario = envs_scenarios.converging_circle(count=8, radius=80.0, duration=3.0)
    fast = SafewingParallelEnv(scenario, decision_dt=0.025, arrival_radius=40.0)
    slow = SafewingParallelEnv(_reference(scenario), decision_dt=0.025, arrival_radius=40.0)
    fast.reset(seed=1)
    slow.reset(seed=1)
    rng = np.random.default_rng(1)
    while fast.agents:
        actions = {
            agent: rng.uniform(fast.action_space(agent).low, fast.action_space(agent).high) for agent in fast.agents
        }
        one, two = fast.step(actions), slow.step(actions)
        for a, b in zip(one, two, strict=True):
            assert a.keys() == b.keys()
            for key in a:
                np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]))
        _assert_outcomes_equal(fast.last_outcome, slow.last_outcome)


@pytest.mark.parametrize("sensing_range", [120.0, math.inf])
def test_observe_egos_gives_observes_rows(sensing_range):
    # Three worlds of 9 aircraft in one 300 m box (so the worlds overlap), some departed; each
    # world's ego row must be the row observe() of that world alone gives, bit for bit.
    rng = np.random.default_rng(5)
    worlds, count = 3, 9
    states = np.column_stack(
        [
            rng.uniform(-150, 150, (worlds * count, 2)),
            rng.uniform(-4, 4, worlds * count),
            rng.uniform(0, 40, worlds * count),
        ]
    )
    states[4, :2] = states[3, :2] + [7.0, 0.0]  # a tie-free near pair
    goals = rng.uniform(-300, 300, (worlds * count, 3))
    visible = rng.uniform(size=worlds * count) > 0.25
    egos = np.array([0, 4, 8])
    visible[np.arange(worlds) * count + egos] = True
    packed = observe_egos(states, goals, egos, visible, sensing_range, 4)
    for w, ego in enumerate(egos.tolist()):
        rows = slice(w * count, (w + 1) * count)
        alone = observe(states[rows], goals[rows], np.ones(count, dtype=bool), visible[rows], sensing_range, 4)
        np.testing.assert_array_equal(packed[w], alone[ego])
    assert packed[:, OWN_FEATURES].sum() >= 2  # neighbours were seen
