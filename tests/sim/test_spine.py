"""The spine of a run: a plan built once, one loop, world-aware recorders, D_s and its buffer."""

from __future__ import annotations

import numpy as np
import pytest

import safewing as sw
from safewing.errors import ParameterError
from safewing.metrics import summarize
from safewing.scenarios import build, load_scenario
from safewing.sim import NeighbourRecorder, fly, simulate_many, stepper_for


def test_a_run_resolves_its_scenario_once(monkeypatch):
    calls = []
    real = build.resolve

    def counting(scenario):
        calls.append(scenario.name)
        return real(scenario)

    monkeypatch.setattr(build, "resolve", counting)
    sw.simulate(load_scenario("head-on", ["sim.duration=0.5", "robustness.margin=auto"]))
    assert len(calls) == 1
    calls.clear()
    simulate_many([load_scenario("head-on", ["sim.duration=0.2", f"sim.seed={s}"]) for s in range(3)])
    assert len(calls) == 3


def test_the_plan_is_what_the_loop_reads():
    scenario = load_scenario(
        "head-on", ["sim.duration=0.5", "sensing.range=500", "robustness.margin=2.5", "vehicle.autopilot_lag_s=0.2"]
    )
    plan = build.plan(scenario)
    assert plan.d_safe == scenario.barrier.d_safe == 5.0
    assert plan.safety_filter.barrier.d_safe == 5.0 and plan.safety_filter.barrier.buffer_m == 2.5
    assert plan.safety_filter.barrier.certified_distance == 7.5
    assert plan.autopilot_lag_s == 0.2 and plan.steps == scenario.sim.steps
    assert plan.packing_key is not None
    # A caller's own controller or filter makes a plan fly alone.
    assert build.plan(scenario, controller=build.build_controller(scenario)).packing_key is None
    (result,) = fly([plan])
    np.testing.assert_array_equal(result.states, sw.simulate(scenario).states)


def test_the_buffer_is_certified_and_d_safe_is_measured():
    limits = sw.FixedWingLimits(15.0, 25.0, np.radians(13.0), 3.9)
    plain = sw.TurnBarrier(limits)
    buffered = plain.with_buffer(3.0)
    assert buffered.d_safe == 5.0 and buffered.certified_distance == 8.0
    # The buffer is D_s + buffer in every formula: value, R_min, xi.
    inflated = sw.TurnBarrier(limits, d_safe=8.0)
    x1 = np.array([[0.0, 0.0, 0.3, 0.0], [10.0, -40.0, 1.0, 3.0]])
    x2 = np.array([[60.0, 5.0, 3.0, 0.0], [-30.0, 20.0, -2.0, 0.0]])
    np.testing.assert_array_equal(buffered.value(x1, x2), inflated.value(x1, x2))
    assert buffered.min_sensing_range() == inflated.min_sensing_range()
    assert buffered.derived()["d_safe_m"] == 5.0 and buffered.derived()["buffer_m"] == 3.0
    wrapped = sw.SensorCompatible(buffered, sensing_range=400.0)
    assert wrapped.d_safe == 5.0 and wrapped.buffer_m == 3.0
    with pytest.raises(ParameterError, match="buffer_m"):
        sw.TurnBarrier(limits, buffer_m=-1.0)


def test_the_summary_measures_d_safe_with_a_margin():
    scenario = load_scenario("head-on", ["sim.duration=0.5", "sensing.range=500", "robustness.margin=3.0"])
    summary = summarize(sw.simulate(scenario))
    assert summary["d_safe_m"] == 5.0 and summary["margin_m"] == 3.0


def test_a_new_statistic_is_one_recorder_and_one_summary_field():
    # NeighbourRecorder is the errand done: measured every step, alone and packed alike.
    scenario = load_scenario("circle-20", ["sim.duration=0.2", "sensing.range=inf"])
    every = sw.simulate(scenario, record_every=1)
    sparse = sw.simulate(scenario, record_every=50)
    assert summarize(every)["max_neighbours"] == int(every.neighbours.max()) == 19
    assert summarize(sparse)["max_neighbours"] == 19
    near = load_scenario("head-on", ["sim.duration=20", "sensing.range=350"])
    late = sw.simulate(near, record_every=10_000)  # only step 0 recorded: far apart, nobody sensed
    assert int(late.neighbours.max()) == 0 and late.stats["max_neighbours"] == 1
    pairs = [load_scenario("head-on", [f"sim.seed={s}", "sim.duration=0.3", "sensing.range=inf"]) for s in range(3)]
    packed = simulate_many([*pairs, scenario])
    assert [r.stats["max_neighbours"] for r in packed] == [1, 1, 1, 19]
    assert isinstance(NeighbourRecorder(), sw.Recorder)


def test_packed_worlds_refuse_single_world_recorders():
    plans = [build.plan(load_scenario("head-on", [f"sim.seed={s}", "sim.duration=0.2"])) for s in range(2)]

    class Single:
        name = "single"

        def start(self, info): ...

        def record(self, step): ...

        def finish(self, final_states):
            return None

    with pytest.raises(ParameterError, match="worlds_aware"):
        fly(plans, recorders=[Single()], controller=build.packed_controller(plans))


def test_the_stepper_rule_is_one_place():
    ideal = build.plan(load_scenario("head-on", ["sim.duration=0.2"]))
    noisy = build.plan(load_scenario("head-on", ["sim.duration=0.2", "sensing.position_noise_m=1"]))
    assert stepper_for([ideal]).name == "compiled"
    assert stepper_for([ideal], wants_internals=True).name == "reference"
    assert stepper_for([noisy]).name == "reference"
    forced = build.plan(
        load_scenario("head-on", ["sim.duration=0.2", "sensing.position_noise_m=1", "sim.engine=compiled"])
    )
    with pytest.raises(ParameterError, match="a sensor model"):
        stepper_for([forced])


def test_cooperative_flags_are_booleans_only():
    scenario = load_scenario("head-on", ["sim.duration=0.1"])
    with pytest.raises(ParameterError, match="cooperative: expected"):
        sw.simulate(scenario, cooperative=["no", "no"])
    assert sw.simulate(scenario, cooperative=np.array([True, False])).stats["engine"] == "reference"
