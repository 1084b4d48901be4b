"""The geofence built-ins: the corridor, the converging circle in a keep-in area just large
enough, the random box with keep-out zones (issue 29). (circle-12-fenced and the corridor's
flight are tested with the core, tests/sim/test_geofence_run.py.)"""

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


def test_corridor_flies_both_ways_through_the_gap():
    scenario = load_scenario("corridor")
    area, north, south = (item.region for item in scenario.geofences)
    assert area.kind == "keep_in" and north.kind == south.kind == "keep_out"
    assert north.center[1] - north.radius - (south.center[1] + south.radius) == 400.0  # the gap
    states = scenario.initial_states()
    east = np.cos(states[:, 2]) > 0.5
    assert east.sum() == 4 and (~east).sum() == 4  # from both ends
    for craft, eastbound in zip(scenario.aircraft, east, strict=True):
        assert np.sign(craft.goal[0]) == (1 if eastbound else -1) == -np.sign(craft.position[0])
    barriers = _barriers(scenario)
    assert all(np.all(barrier.value(states) > 0.0) for barrier in barriers)
    # At the gap's middle (x = 0) on their start lines, the aircraft whose evading circle (a left
    # turn) lies towards the nearer zone cannot fly straight on: the filter moves them.
    through = states.copy()
    through[:, 0] = 0.0
    fits = np.min([barrier.value(through) for barrier in barriers], axis=0) >= 0.0
    assert fits.tolist() == [y * np.cos(t) < 0.0 for y, t in zip(states[:, 1], states[:, 2], strict=True)]
    # A line hugging a zone does not: 150 m north of the centre line, heading east (circle to the north).
    hugging = np.array([[0.0, 150.0, 0.0, 100.0]])
    assert np.min([barrier.value(hugging) for barrier in barriers]) < 0.0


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


@pytest.mark.parametrize("name", ["circle-keep-in", "fenced-box"])
def test_geofence_builtins_fly_product_defaults(name):
    scenario = load_scenario(name)
    # product defaults apart from the traffic: the discrete-time barrier, range weights, clipping
    assert scenario.barrier.eps == "auto" and scenario.filter.weights == "range" and scenario.filter.clip_nominal
    assert scenario.sim.dt == 0.005 and scenario.barrier.kind == "turn"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle-keep-in", "corridor"])
def test_geofence_builtins_are_safe(name):
    summary = summarize(sw.simulate(load_scenario(name)))
    assert summary["geofence_violations"] == 0 and summary["min_geofence_distance_m"] >= 0.0
    assert summary["separation_violations"] == 0 and summary["min_separation_m"] >= 5.0
    assert summary["geofence_infeasible_steps"] == 0
    assert summary["on_time_fraction"] == 1.0
