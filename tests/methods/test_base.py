"""What every method shares (:mod:`safewing.methods.base`): the arrival recorder against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import safewing as sw
from safewing.methods.base import ARRIVAL_RADIUS, ArrivalRecorder, cruise_speed, plain_result
from safewing.sim import RunInfo, StepData


def test_arrival_time_of_a_straight_flight_is_the_closed_form():
    # One aircraft 1000 m from its goal, facing it, flying the heading controller at 20 m/s:
    # it arrives at (1000 - 50) / 20 = 47.5 s, so the delay is 0 to within a step.
    scenario = sw.load_scenario(
        "head-on", ["nominal.kind='heading'", "nominal.speed=20.0", "sim.duration=60.0", "sim.dt=0.01"]
    )
    scenario = sw.Scenario(**{**scenario.__dict__, "aircraft": scenario.aircraft[:1], "formation": None})
    start = scenario.initial_states()[0]
    goal = scenario.goals()[0]
    distance = float(np.linalg.norm(goal - start[[0, 1, 3]]))
    assert cruise_speed(scenario) == 20.0
    recorder = ArrivalRecorder()
    result = sw.simulate(scenario, safety_filter=sw.Unfiltered(scenario.vehicle), recorders=[recorder])
    arrival = float(result.extras["arrival.time_s"][0])
    assert arrival == pytest.approx((distance - ARRIVAL_RADIUS) / 20.0, abs=0.011)
    assert abs(result.stats["arrival.mean_delay_s"]) <= 0.011


def test_arrival_recorder_counts_only_aircraft_that_reach_the_radius():
    scenario = sw.load_scenario("head-on")
    recorder = ArrivalRecorder(radius=50.0)
    info = RunInfo(scenario, 2, 1, 0.1, 1, scenario.vehicle)
    recorder.start(info)
    states = scenario.initial_states()
    near = states.copy()
    near[0, [0, 1, 3]] = scenario.goals()[0] + np.array([30.0, 40.0, 0.0])  # exactly 50 m away
    recorder.record(StepData(0, 0.0, near, np.zeros((2, 3)), plain_result(np.zeros((2, 3)))))
    out = recorder.finish(states)
    assert out.stats["fraction"] == 0.5
    assert np.isnan(out.arrays["time_s"][1]) and out.arrays["time_s"][0] == 0.0
