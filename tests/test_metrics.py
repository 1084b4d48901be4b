"""The summary of a run (safewing.metrics): its keys, the liveness figures, flattening."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import safewing as sw
from safewing.metrics import ON_TIME_FACTOR, ON_TIME_SLACK_S, Summary, flat_summary, summarize
from safewing.runs import summary_line
from safewing.scenarios import load_scenario


def test_the_summary_has_every_declared_key_and_is_json_ready():
    import json

    result = sw.simulate(load_scenario("head-on", ["sim.duration=2"]), record_every=50)
    summary = summarize(result)
    assert set(summary) == set(Summary.__required_keys__)  # the tracks_ keys: runs with tracks only
    assert json.loads(json.dumps(summary)) == summary
    assert summary["min_separation_m"] == float(result.min_separation.min())
    assert summary["separation_violations"] == int(np.count_nonzero(result.min_separation < 5.0))


def test_flat_summary_spreads_the_per_component_figures():
    flat = flat_summary({"a": 1, "bound_flips": {"v": 0, "omega": 2, "zeta": 0}})
    assert flat == {"a": 1, "bound_flips_v": 0, "bound_flips_omega": 2, "bound_flips_zeta": 0}


def test_on_time_is_counted_over_the_aircraft_due_within_the_run():
    result = sw.simulate(load_scenario("head-on", ["sim.duration=2"]), record_every=50)
    stats = dict(result.stats)
    # Two aircraft: one arrives just on time, one is never due (its deadline is after the end).
    direct = np.array([10.0, 10.0])
    deadline = ON_TIME_FACTOR * direct + ON_TIME_SLACK_S
    stats.update(
        arrived_at_s=np.array([deadline[0], np.nan]),
        spawned_at_s=np.zeros(2),
        requested_spawn_s=np.array([0.0, 1000.0]),
        direct_time_s=direct,
        route_length_m=np.array([200.0, 200.0]),
        path_length_m=np.array([220.0, np.nan]),
    )
    fake = dataclasses.replace(result, stats=stats, times=result.times, min_separation=result.min_separation)
    duration = float(deadline[0]) + 1.0
    steps = int(round(duration / result.scenario.sim.dt))
    fake = dataclasses.replace(fake, min_barrier=np.zeros(steps))
    summary = summarize(fake)
    assert summary["due_aircraft"] == 1 and summary["on_time_fraction"] == 1.0 and summary["arrivals"] == 1
    assert summary["path_stretch_mean"] == 1.1


def test_a_run_recorded_before_the_neighbour_recorder_reads_as_none():
    result = sw.simulate(load_scenario("head-on", ["sim.duration=0.5"]))
    old = dataclasses.replace(result, stats={k: v for k, v in result.stats.items() if k != "max_neighbours"})
    assert summarize(old)["max_neighbours"] is None


def test_the_summary_says_the_kinematic_plant_flew():
    summary = summarize(sw.simulate(load_scenario("head-on", ["sim.duration=0.5"])))
    assert (summary["plant"], summary["plant_aircraft"], summary["plant_rate_hz"]) == ("kinematic", None, None)
    assert "plant" not in summary_line(summary)  # the kinematic line is as it was


@pytest.mark.parametrize(("dt", "rate"), [(0.05, 120.0), (0.03, 4 / 0.03)])
def test_the_summary_names_the_jsbsim_aircraft_and_the_plant_rate_flown(dt, rate):
    pytest.importorskip("jsbsim", reason="the JSBSim plant needs the extra safewing[jsbsim]")
    overrides = [f"sim.dt={dt}", "sim.duration=0.3", 'vehicle.model="jsbsim"']
    summary = summarize(sw.simulate(load_scenario("head-on", overrides)))
    assert summary["plant"] == "jsbsim" and summary["plant_aircraft"] == "safewing_uav"
    assert summary["plant_rate_hz"] == pytest.approx(rate, rel=1e-12)  # round(120 dt) plant steps per filter step
    assert flat_summary(summary)["plant"] == "jsbsim"
    assert f"plant jsbsim safewing_uav at {rate:g} Hz" in summary_line(summary)
