"""simulate_many's packed reference path: sensor models, lag, intruders, unfiltered runs.

The oracle is :func:`safewing.simulate` of each scenario alone; packed worlds must give the same
arrays, number for number. The sensor's draws are counter-based, so a world's reports must not
depend on what is packed with it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_many import assert_same

import safewing as sw
import safewing.sensing.worlds as sensing_worlds
from safewing.filters import Unfiltered
from safewing.scenarios import load_scenario
from safewing.sensing import Sensor, SensorModel, Worlds, counter_uniforms, nearest_distance, sensed_pairs
from safewing.sim import simulate_many

# Settings of the sensor, vehicle and aircraft; each is flown by several encounters (a group).
SETTINGS = [
    ["sensing.position_noise_m=2.0", "sensing.heading_noise_deg=2.0"],
    ["sensing.dropout=0.3", "sensing.burst_s=0.1"],
    ["sensing.dropout=0.2"],
    ["sensing.latency_s=0.05", "sensing.update_rate_hz=20"],
    ["sensing.falloff_m=60", "sensing.edge_probability=0.3", "sensing.position_noise_m=0.5"],
    ["vehicle.autopilot_lag_s=0.3", "sim.engine=reference"],  # lag alone flies compiled by default
    ["vehicle.autopilot_lag_s=0.2", "sensing.position_noise_m=1.0", "sensing.latency_s=0.02"],
    ["intruder"],
]


def encounter(n: int, rng: np.random.Generator, setting: list[str]) -> sw.Scenario:
    duration = f"sim.duration={rng.uniform(3.0, 6.0):.2f}"
    kind = n % 3
    overrides = [o for o in setting if o != "intruder"]
    if kind == 0:
        scenario = load_scenario("head-on", [duration, "sensing.range=350", *overrides])
    elif kind == 1:
        count = int(rng.integers(2, 6))
        scenario = load_scenario(
            "circle-20", [f"formation.count={count}", "formation.radius=120", duration, "sensing.range=350", *overrides]
        )
    else:
        scenario = load_scenario(
            "random-100",
            [
                "formation.count=5",
                "formation.size=700",
                "formation.min_spacing=150",
                duration,
                "sensing.range=350",
                *overrides,
            ],
        )
    if "intruder" in setting:
        scenario = sw.scenarios.build.resolve(scenario)
        aircraft = list(scenario.aircraft)
        aircraft[0] = dataclasses.replace(aircraft[0], cooperative=False)
        scenario = dataclasses.replace(scenario, aircraft=tuple(aircraft), formation=None)
    return dataclasses.replace(scenario, name=f"e{n}")


def mixed(per_setting: int = 3):
    rng = np.random.default_rng(11)
    batch = [encounter(n, rng, setting) for setting in SETTINGS for n in range(per_setting)]
    seeds = [int(s) for s in rng.integers(0, 2**31, len(batch))]
    return batch, seeds


@pytest.mark.slow  # long; CI's slow step runs it
def test_twenty_four_mixed_scenarios_packed_equal_each_alone():
    batch, seeds = mixed()
    assert len(batch) >= 24
    packed = simulate_many(batch, seeds, record_every=5)
    assert all(r.stats["engine"] == "reference" for r in packed)
    close = 0
    for scenario, seed, result in zip(batch, seeds, packed, strict=True):
        alone = sw.simulate(scenario, seed, record_every=5)
        assert_same(result, alone)
        close += int(result.min_separation.min() < 200.0)
    assert close >= len(batch) // 2  # the encounters do interact


@pytest.mark.slow  # long; CI's slow step runs it
def test_unfiltered_twins_packed_equal_each_alone_and_mix_with_filtered_ones():
    batch, seeds = mixed(2)
    flags = [n % 2 == 0 for n in range(len(batch))]
    packed = simulate_many(batch, seeds, record_every=9, filtered=flags)
    for scenario, seed, flag, result in zip(batch, seeds, flags, packed, strict=True):
        chosen = None if flag else Unfiltered(scenario.vehicle)
        assert_same(result, sw.simulate(scenario, seed, safety_filter=chosen, record_every=9))


@pytest.mark.slow  # long; CI's slow step runs it
def test_a_world_does_not_see_the_others_even_when_they_overlap():
    # Every world is the same head-on encounter at the same place: packed, each must still see
    # only its own partner (else the neighbour counts and the commands change).
    scenario = load_scenario("head-on", ["sim.duration=10", "sensing.range=350", "sensing.position_noise_m=1.0"])
    packed = simulate_many([scenario] * 6, [5, 5, 6, 6, 7, 7])
    for result, seed in zip(packed, [5, 5, 6, 6, 7, 7], strict=True):
        assert result.neighbours.max() == 1
        assert_same(result, sw.simulate(scenario, seed))
    # The barrier is evaluated on the reports: another seed, other noise.
    assert not np.array_equal(packed[0].min_barrier, packed[2].min_barrier)
    np.testing.assert_array_equal(packed[0].min_barrier, packed[1].min_barrier)


def test_unfiltered_run_with_a_sensor_model_is_not_refused():
    scenario = load_scenario("head-on", ["sim.duration=1", "sensing.position_noise_m=0.5"])
    result = sw.simulate(scenario, safety_filter=Unfiltered(scenario.vehicle))
    assert result.neighbours.max() == 0 and result.stats["engine"] == "reference"


def random_worlds(rng, counts, spread=400.0):
    states = np.column_stack(
        [
            rng.uniform(-spread, spread, sum(counts)),
            rng.uniform(-spread, spread, sum(counts)),
            rng.uniform(-math.pi, math.pi, sum(counts)),
            rng.uniform(-20, 20, sum(counts)),
        ]
    )
    return states


@pytest.mark.parametrize("search", ["every pair", "kd-tree"])
@pytest.mark.parametrize("sensing_range", [150.0, 350.0, math.inf])
def test_world_pairs_and_distances_are_those_of_each_world_alone(sensing_range, search, monkeypatch):
    if search == "kd-tree":  # small worlds test every pair; force the KD-tree search of large ones
        monkeypatch.setattr(sensing_worlds, "BRUTE_FORCE_PAIRS_PER_AIRCRAFT", 0)
    rng = np.random.default_rng(3)
    counts = [int(c) for c in rng.integers(1, 25, 40)] + [2, 2, 3]
    worlds = Worlds(counts)
    for _ in range(5):
        states = random_worlds(rng, counts)
        pairs = worlds.pairs(states, sensing_range)
        distance, close = worlds.nearest(states, 60.0)
        for w, count in enumerate(counts):
            block = slice(worlds.offsets[w], worlds.offsets[w] + count)
            mine = pairs[worlds.world[pairs[:, 0]] == w] - worlds.offsets[w]
            np.testing.assert_array_equal(mine, sensed_pairs(states[block], sensing_range))
            assert np.all(worlds.world[pairs[:, 1]] == worlds.world[pairs[:, 0]])
            alone, alone_close = nearest_distance(states[block], 60.0)
            assert distance[w] == alone
            mine_close = close[worlds.world[close[:, 0]] == w] - worlds.offsets[w]
            assert set(map(tuple, mine_close.tolist())) == set(map(tuple, alone_close.tolist()))


MODEL = SensorModel(position_noise_m=2.0, heading_noise=0.01, dropout=0.2, burst_steps=5.0, latency_steps=2)


def test_a_packed_sensor_reports_to_each_world_what_it_reports_alone():
    rng = np.random.default_rng(4)
    counts, seeds = [3, 2, 5, 1, 4], [10, 11, 12, 13, 14]
    packed = Sensor(MODEL, 350.0, counts, seeds)
    alone = [Sensor(MODEL, 350.0, count, seed) for count, seed in zip(counts, seeds, strict=True)]
    worlds = packed.worlds
    states = random_worlds(rng, counts, 200.0)
    for k in range(30):
        states = states + rng.normal(0.0, 1.0, states.shape)
        seen = packed.observe(k, states)
        for w, sensor in enumerate(alone):
            block = slice(worlds.offsets[w], worlds.offsets[w] + counts[w])
            own = sensor.observe(k, states[block])
            mine = worlds.world[seen.observer] == w
            np.testing.assert_array_equal(seen.observer[mine] - worlds.offsets[w], own.observer)
            np.testing.assert_array_equal(seen.target[mine] - worlds.offsets[w], own.target)
            np.testing.assert_array_equal(seen.states[mine], own.states)


def test_counter_uniforms_are_uniform_and_independent():
    k = np.arange(200_000)
    u = counter_uniforms(7, k, 0, 1, 0)
    assert abs(u.mean() - 0.5) < 0.003 and abs(u.var() - 1.0 / 12.0) < 0.002
    histogram = np.bincount((u * 20).astype(int), minlength=20)
    expected = len(u) / 20
    assert ((histogram - expected) ** 2 / expected).sum() < 45.0  # chi-square, 19 dof, p ~ 0.001
    v = counter_uniforms(7, k, 0, 1, 1)  # another draw index
    w = counter_uniforms(8, k, 0, 1, 0)  # another seed
    assert abs(np.corrcoef(u, v)[0, 1]) < 0.01 and abs(np.corrcoef(u, w)[0, 1]) < 0.01
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.01
    np.testing.assert_array_equal(u, counter_uniforms(7, k, 0, 1, 0))
