"""Closed-loop runs with geofences: the rows keep every region and every pair; without them the
same encounters break the regions (so the rows do the work)."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

import safewing as sw
from safewing.campaign.driver import expand
from safewing.campaign.spec import spec_from_dict
from safewing.filters import Unfiltered
from safewing.scenarios import load_scenario, scenario_from_dict
from safewing.scenarios.build import build_filter


def crossing(count: int = 6, duration: float = 40.0) -> dict:
    """``count`` aircraft on a 500 m circle flying to their antipodes across a keep-out circle of
    120 m at the centre, inside a 1.6 km keep-in square with altitude bounds."""
    rng = np.random.default_rng(4)
    crafts = []
    for k in range(count):
        angle = 2 * math.pi * k / count + rng.normal(0.0, 0.01)
        crafts.append(
            {
                "position": [500 * math.cos(angle), 500 * math.sin(angle), 100.0],
                "heading": angle + math.pi,
                "goal": [-500 * math.cos(angle), -500 * math.sin(angle), 100.0],
            }
        )
    return {
        "name": "crossing-zone",
        "sim": {"dt": 0.01, "duration": duration},
        "sensing": {"range": 350.0},
        "mission": {"on_arrival": "remove"},
        "aircraft": crafts,
        "geofence": [
            {
                "kind": "keep_in",
                "polygon": [[-800, -800], [800, -800], [800, 800], [-800, 800]],
                "floor": 20.0,
                "ceiling": 400.0,
            },
            {"kind": "keep_out", "circle": {"center": [0.0, 0.0], "radius": 120.0}, "name": "centre"},
        ],
    }


@pytest.mark.slow
def test_the_rows_keep_every_region_and_every_pair_and_without_them_the_zone_is_crossed():
    scenario = scenario_from_dict(crossing())
    filtered = sw.summarize(sw.simulate(scenario))
    assert filtered["geofence_violations"] == 0 and filtered["min_geofence_distance_m"] >= 0.0
    assert filtered["pairs_below_d_safe"] == 0 and filtered["min_separation_m"] >= scenario.barrier.d_safe
    assert filtered["geofence_constrained_steps"] > 0 and filtered["geofence_infeasible_steps"] == 0
    pair_only = build_filter(dataclasses.replace(scenario, geofences=()))
    for other in (pair_only, Unfiltered(scenario.vehicle)):
        summary = sw.summarize(sw.simulate(scenario, safety_filter=other))
        assert summary["geofence_violations"] > 100 and summary["min_geofence_distance_m"] < -50.0
        assert summary["geofence_constrained_steps"] == 0


def test_a_short_run_reports_the_geofence_keys_on_both_engines():
    scenario = scenario_from_dict(crossing(count=2, duration=3.0))
    assert sw.simulate(scenario).stats["engine"] == "compiled"  # sim.engine = "auto" flies geofences compiled
    for engine in ("compiled", "reference"):
        result = sw.simulate(dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, engine=engine)))
        assert result.stats["engine"] == engine
        summary = sw.summarize(result)
        assert summary["geofence_violations"] == 0
        assert len(summary["min_geofence_distance_by_region_m"]) == 2
        assert summary["min_geofence_distance_m"] == min(summary["min_geofence_distance_by_region_m"])


ARRAYS = ("times", "states", "u_nominal", "u_safe", "status", "min_separation", "min_barrier", "neighbours",
          "sensed_pairs")  # fmt: skip
GEOFENCE_KEYS = ("geofence_violations", "min_geofence_distance_m", "min_geofence_distance_by_region_m",
                 "geofence_constrained_steps", "geofence_infeasible_steps")  # fmt: skip


def assert_engines_agree(scenario) -> dict:
    """The compiled engine and the reference pipeline fly ``scenario`` to the same bits: every
    array of the result and the geofence keys of the summary. Returns the summary."""
    runs = {}
    for engine in ("compiled", "reference"):
        runs[engine] = sw.simulate(dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, engine=engine)))
        assert runs[engine].stats["engine"] == engine
    compiled, reference = runs["compiled"], runs["reference"]
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(compiled, name), getattr(reference, name), err_msg=name)
    assert compiled.extras.keys() == reference.extras.keys()
    for name in reference.extras:
        np.testing.assert_array_equal(compiled.extras[name], reference.extras[name], err_msg=name)
    ours, theirs = sw.summarize(compiled), sw.summarize(reference)
    for key in GEOFENCE_KEYS:
        assert ours[key] == theirs[key], key
    return theirs


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "duration", "constrained"),
    [("corridor", 12.0, False), ("circle-12-fenced", 12.0, False), ("circle-keep-in", 12.0, False),
     ("fenced-box", 24.0, True)],
)  # fmt: skip
def test_the_compiled_engine_flies_the_geofence_builtins_to_the_reference_bits(name, duration, constrained):
    scenario = load_scenario(name, ["sim.dt=0.02", f"sim.duration={duration}"])
    summary = assert_engines_agree(scenario)
    assert summary["geofence_violations"] == 0
    assert (summary["geofence_constrained_steps"] > 0) == constrained  # fenced-box: the rows bind


@pytest.mark.slow
def test_the_compiled_engine_flies_fenced_box_draws_to_the_reference_bits():
    text = (
        'name = "g"\nseed = 7\ndraws = 2\n[base]\nsim = { duration = 16.0, dt = 0.02 }\n'
        'mission = { on_arrival = "remove" }\n[[classes]]\nname = "f"\ngenerator = "fenced_box"\n'
        "count = { integers = [15, 25] }\nzones = { integers = [3, 8] }\n"
    )
    constrained = 0
    for item in expand(spec_from_dict(tomllib.loads(text))):
        constrained += assert_engines_agree(item.job.scenario)["geofence_constrained_steps"]
    assert constrained > 0


def test_aircraft_out_of_the_airspace_take_no_geofence_rows_on_either_engine():
    # 2 m above the keep-in floor every aircraft has a floor row that a descent breaks; the
    # aircraft out of the airspace (active False: not spawned, removed) take none on either
    # engine, and the steps are the same bits.
    from safewing.scenarios.build import plan
    from safewing.sim.step import CompiledStepper, ReferenceStepper

    data = crossing(count=6, duration=1.0)
    data["geofence"][0]["floor"] = 98.0
    scenario = scenario_from_dict(data)
    plans = [plan(scenario)]
    states = scenario.initial_states()
    u_hat = np.tile([20.0, 0.0, -3.0], (6, 1))  # descending
    active = np.array([True, False, True, True, False, True])
    compiled = CompiledStepper(plans).step(0, 0.0, states, u_hat, active)
    reference = ReferenceStepper(plans).step(0, 0.0, states, u_hat, active)
    assert reference.result is not None and reference.result.geofence is not None
    np.testing.assert_array_equal(compiled.geofence_rows, np.bincount(reference.result.geofence.owner, minlength=6))
    assert compiled.geofence_rows.tolist() == [1, 0, 1, 1, 0, 1]  # the floor row (exact under the hold: one row)
    np.testing.assert_array_equal(compiled.u, reference.u)
    np.testing.assert_array_equal(compiled.next_states, reference.next_states)
    assert compiled.geofence_active is not None and compiled.geofence_active.tolist() == active.tolist()


def test_a_run_without_geofences_has_no_geofence_key():
    summary = sw.summarize(sw.simulate(load_scenario("head-on", ["sim.duration=1"])))
    assert not [key for key in summary if "geofence" in key]


def test_pair_rows_only_measure_the_regions_and_cross_them_where_the_geofence_rows_do_not():
    # filter.geofence_rows = false: the same regions are measured, the filter has the pair rows
    # only (and the run may fly the compiled engine): the baseline of docs/geofences.md. The key is
    # written only when false, so files without it keep their text (and campaign job keys).
    from safewing.scenarios import to_toml

    overrides = ["sim.duration=24", "sim.dt=0.02"]
    fenced = load_scenario("fenced-box", overrides)
    pairs_only = load_scenario("fenced-box", [*overrides, "filter.geofence_rows=false"])
    assert "geofence_rows" not in to_toml(fenced) and "geofence_rows = false" in to_toml(pairs_only)
    with_rows, without = sw.summarize(sw.simulate(fenced)), sw.summarize(sw.simulate(pairs_only))
    assert with_rows["geofence_violations"] == 0 and with_rows["geofence_constrained_steps"] > 0
    assert without["geofence_violations"] > 0 and without["geofence_constrained_steps"] == 0
    assert without["min_geofence_distance_m"] < 0.0 <= with_rows["min_geofence_distance_m"]
    assert with_rows["pairs_below_d_safe"] == without["pairs_below_d_safe"] == 0
