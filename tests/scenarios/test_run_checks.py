"""Checks before a run: the memory/time estimate and aircraft that start unsafe."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from safewing.errors import ParameterError, ScenarioError
from safewing.results import SimResult
from safewing.scenarios import (
    AircraftConfig,
    RunSize,
    check_run_size,
    estimate_run_size,
    load_scenario,
    unsafe_start_pairs,
)
from safewing.scenarios.build import build_barrier
from safewing.sim import simulate

COUNTED = ("times", "states", "u_nominal", "u_safe", "status", "min_separation", "min_barrier", "neighbours")


@pytest.mark.parametrize("record_every", [1, 3, 7, 40])
def test_estimate_matches_the_arrays_of_a_real_run(record_every):
    scenario = load_scenario("head-on", ["sim.duration=0.2"])  # 40 steps
    result = simulate(scenario, record_every=record_every)
    size = estimate_run_size(scenario, record_every)
    assert set(COUNTED) == set(SimResult.ARRAYS) - {"sensed_pairs"}  # the model covers every fixed-size array
    assert size.bytes == sum(getattr(result, name).nbytes for name in COUNTED)
    assert size.recorded == len(result.times) == result.states.shape[0]
    assert (size.steps, size.aircraft) == (40, 2)


def test_estimate_by_hand_and_time_grows_with_the_fleet():
    size = estimate_run_size(load_scenario("circle-20"), record_every=50)
    steps, count, recorded = 24000, 20, 481
    floats = recorded + recorded * count * 4 + 2 * (recorded - 1) * count * 3 + (steps + 1) + steps
    assert size == RunSize(steps, count, recorded, 8 * floats + 3 * (recorded - 1) * count, size.seconds)
    bigger = estimate_run_size(load_scenario("circle-20", ["formation.count=200"]), record_every=50)
    assert bigger.seconds > size.seconds > 0.0


def test_check_refuses_an_absurd_run_before_allocating():
    scenario = load_scenario("circle-20", ["formation.count=30000", "sim.duration=5000"])
    with pytest.raises(ScenarioError) as info:
        check_run_size(scenario, record_every=1)
    message = str(info.value)
    assert message.startswith("sim.duration: expected a run of at most 4.29 GB of arrays, got an estimated ")
    assert message.endswith("(1000000 steps x 30000 aircraft, record_every = 1)") and "\n" not in message
    with pytest.raises(ScenarioError, match=r"^sim\.duration: expected a run of at most 10 s, got an estimated"):
        check_run_size(load_scenario("circle-20"), record_every=50, max_seconds=10.0)
    assert check_run_size(load_scenario("head-on"), record_every=1) == estimate_run_size(load_scenario("head-on"))


@pytest.mark.parametrize("record_every", [0, -1, 1.5, True, "2"])
def test_estimate_refuses_a_bad_record_every(record_every):
    with pytest.raises(ParameterError, match=r"^record_every: expected an integer >= 1, got "):
        estimate_run_size(load_scenario("head-on"), record_every)


# --------------------------------------------------------------------------- unsafe starts


def brute_force(scenario, barrier):
    """Every pair checked in a double loop (the oracle of unsafe_start_pairs)."""
    states = scenario.initial_states()
    found = []
    for i, j in itertools.combinations(range(scenario.count), 2):
        distance = float(np.linalg.norm(states[i, [0, 1, 3]] - states[j, [0, 1, 3]]))
        h = math.nan
        if barrier is not None and distance <= scenario.sensing.range:
            h = float(barrier.for_pairs(np.array([i]), np.array([j])).value(states[[i]], states[[j]])[0])
        if distance < scenario.barrier.d_safe or h < 0.0:
            found.append((i, j, distance, h))
    return found


def test_head_on_three_metres_apart_is_too_close():
    scenario = load_scenario("head-on", ["aircraft[1].position=[-197, 0, 0]"])
    (pair,) = unsafe_start_pairs(scenario)
    assert (pair.first, pair.second, pair.distance, pair.too_close) == (0, 1, 3.0, True)
    assert math.isnan(pair.h) and not pair.negative_barrier  # no barrier given: distance only
    (pair,) = unsafe_start_pairs(scenario, build_barrier(scenario))
    assert pair.h == -5.0 and pair.negative_barrier  # h_turn clamps to -D_s deep inside


def test_head_on_twenty_metres_apart_has_negative_h_but_is_not_too_close():
    scenario = load_scenario("head-on", ["aircraft[1].position=[-180, 0, 0]"])
    barrier = build_barrier(scenario)
    (pair,) = unsafe_start_pairs(scenario, barrier)
    assert pair.distance == 20.0 and not pair.too_close
    assert pair.negative_barrier and pair.h < 0.0
    assert pair.h == pytest.approx(barrier.value(scenario.initial_states()[[0]], scenario.initial_states()[[1]])[0])
    assert unsafe_start_pairs(scenario) == ()  # the distance alone does not flag it


@pytest.mark.parametrize("name", ["head-on", "circle-20", "circle-20-unlimited", "random-100"])
def test_builtins_start_safe(name):
    scenario = load_scenario(name)
    assert unsafe_start_pairs(scenario, build_barrier(scenario)) == ()


@pytest.mark.parametrize("seed", range(6))
def test_matches_a_brute_force_double_loop(seed):
    rng = np.random.default_rng(seed)
    base = load_scenario("head-on", ["sensing.range=400"])
    aircraft = tuple(
        AircraftConfig((*rng.uniform(-60.0, 60.0, 2), rng.uniform(-3.0, 3.0)), rng.uniform(-np.pi, np.pi), (0, 0, 0))
        for _ in range(12)
    )
    scenario = dataclasses.replace(base, aircraft=aircraft)
    barrier = build_barrier(scenario)
    expected = brute_force(scenario, barrier)
    got = unsafe_start_pairs(scenario, barrier)
    assert [(p.first, p.second) for p in got] == [(i, j) for i, j, _, _ in expected]
    for pair, (_, _, distance, h) in zip(got, expected, strict=True):
        assert pair.distance == pytest.approx(distance, rel=1e-12)
        assert pair.h == pytest.approx(h, rel=1e-9, abs=1e-12)
        assert pair.too_close == (distance < scenario.barrier.d_safe)
        assert pair.negative_barrier == (h < 0.0)
    assert got, "the random fleet should contain unsafe pairs"


def test_barrier_only_judges_pairs_within_sensing_range():
    # Head-on 20 m apart (h < 0) but with a plain barrier and a 10 m range: not sensed, not judged.
    scenario = load_scenario(
        "head-on", ["aircraft[1].position=[-180, 0, 0]", "barrier.sensor_compatible=false", "sensing.range=10"]
    )
    assert unsafe_start_pairs(scenario, build_barrier(scenario)) == ()
    wider = load_scenario(
        "head-on", ["aircraft[1].position=[-180, 0, 0]", "barrier.sensor_compatible=false", "sensing.range=30"]
    )
    assert len(unsafe_start_pairs(wider, build_barrier(wider))) == 1


def test_refuses_what_is_not_a_scenario():
    with pytest.raises(ParameterError, match=r"^scenario: expected a Scenario, got dict$"):
        unsafe_start_pairs({})
