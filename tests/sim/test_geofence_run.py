"""Closed-loop runs with geofences: the rows keep every region and every pair; without them the
same encounters break the regions (so the rows do the work)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import safewing as sw
from safewing.errors import ParameterError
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


def test_a_short_run_reports_the_geofence_keys_on_the_reference_pipeline():
    scenario = scenario_from_dict(crossing(count=2, duration=3.0))
    result = sw.simulate(scenario)
    assert result.stats["engine"] == "reference"
    summary = sw.summarize(result)
    assert summary["geofence_violations"] == 0
    assert len(summary["min_geofence_distance_by_region_m"]) == 2
    assert summary["min_geofence_distance_m"] == min(summary["min_geofence_distance_by_region_m"])


def test_the_compiled_engine_refuses_geofences_in_one_line():
    data = crossing(count=2, duration=1.0)
    data["sim"]["engine"] = "compiled"
    with pytest.raises(ParameterError, match=r"^sim.engine: expected a run the compiled engine supports, got one "):
        sw.simulate(scenario_from_dict(data))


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
