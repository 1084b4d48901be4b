"""The geofence built-ins: the corridor, the converging circle in a keep-in area just large
enough, the random box with keep-out zones (issue 29)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import safewing as sw
from safewing.barriers.geofence import GeofenceBarrier
from safewing.campaign.encounters import encounter
from safewing.campaign.spec import load_spec
from safewing.errors import ScenarioError
from safewing.metrics import summarize
from safewing.scenarios import load_scenario

CAMPAIGNS = Path(__file__).resolve().parents[2] / "campaigns"


def _barriers(scenario):
    margin = scenario.barrier.margin
    return [GeofenceBarrier(item.region, scenario.vehicle, margin=margin) for item in scenario.geofences]


def _keep_in_radius(scenario) -> float:
    """The smallest keep-in circle about the centre that holds every start's evading circle."""
    (rho,) = {abs(b.radius) for b in _barriers(scenario)}
    centres = _barriers(scenario)[0].circle_centres(scenario.initial_states())
    return float(np.max(np.hypot(centres[:, 0], centres[:, 1]))) + rho


def test_circle_keep_in_is_just_large_enough():
    scenario = load_scenario("circle-keep-in")
    (fence,) = scenario.geofences
    assert fence.kind == "keep_in" and fence.circle == ((0.0, 0.0), 885.0)
    smallest = _keep_in_radius(scenario)
    assert smallest == pytest.approx(math.hypot(800.0, 78.35320275293309) + 78.35320275293309, abs=1e-9)
    assert 0.0 < 885.0 - smallest < 3.0  # accepted with less than 3 m to spare

    def circle(radius: float) -> list[str]:
        return [f"geofence[0].circle={{ center = [0.0, 0.0], radius = {radius!r} }}"]

    accepted = load_scenario("circle-keep-in", circle(smallest + 1e-6))
    assert accepted.geofences[0].circle[1] == smallest + 1e-6
    # One metre smaller: a start's evading circle would leave the area, refused in one line naming it.
    refused = r"^aircraft\[\d+\]\.position: expected a start whose evading circle"
    with pytest.raises(ScenarioError, match=refused) as info:
        load_scenario("circle-keep-in", circle(smallest - 1.0))
    assert "operating area" in str(info.value) and "\n" not in str(info.value)
    # Far too small for the turning circle at all: the keep-in room check.
    with pytest.raises(ScenarioError, match=r"^geofence\[0\]\.circle: expected a keep_in area that holds the evading"):
        load_scenario("circle-keep-in", circle(70.0))


def test_corridor_lanes_and_blocks():
    scenario = load_scenario("corridor")
    assert [item.name for item in scenario.geofences] == ["north block", "south block"]
    assert all(item.kind == "keep_out" and len(item.polygon) == 4 for item in scenario.geofences)
    ys = [item.region.vertices[:, 1] for item in scenario.geofences]
    assert (ys[0].min(), ys[1].max()) == (150.0, -150.0)  # a 300 m gap
    states = scenario.initial_states()
    east = np.cos(states[:, 2]) > 0.5
    assert east.sum() == 3 and (~east).sum() == 3  # three from each end
    # Each flies through: its goal on the far side, on its own lane, every start's barriers >= 0.
    for craft, eastbound in zip(scenario.aircraft, east, strict=True):
        assert np.sign(craft.goal[0]) == (1 if eastbound else -1) == -np.sign(craft.position[0])
        assert craft.goal[1] == craft.position[1] == (-75.0 if eastbound else 75.0)
    north, south = _barriers(scenario)
    assert np.all(north.value(states) > 0.0) and np.all(south.value(states) > 0.0)
    # In the gap (x = 0) each lane is the band where the evading circle (a left turn) clears both
    # blocks: an eastbound aircraft on its own lane may be there, on the westbound lane it may not.
    mid = states[:, [0]] * 0.0
    inside = np.column_stack([mid, states[:, 1:]])
    assert np.all(north.value(inside) >= 0.0) and np.all(south.value(inside) >= 0.0)
    swapped = inside.copy()
    swapped[:, 1] *= -1.0
    assert np.all(np.minimum(north.value(swapped), south.value(swapped)) < 0.0)


def test_fenced_box_is_draw_zero_of_the_campaign():
    spec = load_spec(CAMPAIGNS / "geofence.toml")
    point = spec.points()[0]
    drawn, parameters = encounter(spec, spec.classes[0], point, 0, spec.frame(point))
    builtin = load_scenario("fenced-box")
    assert builtin.aircraft == drawn.aircraft
    assert builtin.geofences == drawn.geofences
    assert (builtin.sim.duration, builtin.sensing.range, builtin.mission.on_arrival) == (
        drawn.sim.duration,
        drawn.sensing.range,
        drawn.mission.on_arrival,
    )
    zones = [item for item in builtin.geofences if item.kind == "keep_out"]
    assert 3 <= len(zones) == parameters["zones"] <= 8 and builtin.count == 20


@pytest.mark.parametrize("name", ["circle-keep-in", "corridor", "fenced-box"])
def test_geofence_builtins_fly_product_defaults(name):
    scenario = load_scenario(name)
    # product defaults apart from the traffic: the discrete-time barrier, range weights, clipping
    assert scenario.barrier.eps == "auto" and scenario.filter.weights == "range" and scenario.filter.clip_nominal
    assert scenario.sim.dt == 0.005 and scenario.barrier.kind == "turn"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["corridor", "circle-keep-in"])
def test_geofence_builtins_are_safe(name):
    summary = summarize(sw.simulate(load_scenario(name)))
    assert summary["geofence_violations"] == 0 and summary["min_geofence_distance_m"] >= 0.0
    assert summary["separation_violations"] == 0 and summary["min_separation_m"] >= 5.0
    assert summary["geofence_infeasible_steps"] == 0
    assert summary["on_time_fraction"] == 1.0
