"""The ``fenced_box`` generator: random keep-out zones and a keep-in area, every start and goal valid."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from safewing.barriers.geofence import GeofenceBarrier
from safewing.campaign.driver import expand
from safewing.campaign.encounters import GENERATORS, encounter
from safewing.campaign.spec import spec_from_dict
from safewing.errors import ScenarioError

TEXT = (
    'name = "g"\nseed = 5\ndraws = 6\nbaseline = true\n[base]\nsim = { duration = 1.0 }\n'
    '[[classes]]\nname = "f"\ngenerator = "fenced_box"\ncount = { integers = [20, 30] }\n'
    "zones = { integers = [3, 8] }\n"
)


def _spec(text: str = TEXT):
    return spec_from_dict(tomllib.loads(text))


def test_every_draw_has_valid_zones_starts_and_goals():
    spec = _spec()
    jobs = expand(spec)
    assert len(jobs) == 12  # six draws and their unfiltered twins
    for item in jobs:
        scenario, p = item.job.scenario, item.parameters
        keep_in, *zones = scenario.geofences
        assert keep_in.kind == "keep_in" and keep_in.name == "operating area"
        assert 3 <= len(zones) == p["zones"] <= 8 and all(z.kind == "keep_out" for z in zones)
        half = 0.5 * p["size"]
        assert p["size"] == pytest.approx(1000.0 * math.sqrt(scenario.count / 4.0))
        assert np.allclose(np.abs(keep_in.region.vertices), half + 400.0)
        assert p["polygons"] == sum(z.polygon is not None for z in zones)
        circles = []
        for zone in zones:
            region = zone.region
            if region.shape == "circle":
                centre, radius = np.array(region.center), region.radius
            else:  # vertices on the zone's circle
                centre = region.vertices.mean(axis=0)
                radius = None
            if radius is not None:
                assert 100.0 <= radius <= 250.0 and np.all(np.abs(centre) + radius <= half + 1e-9)
                circles.append((centre, radius))
            else:
                assert 3 <= len(region.vertices) <= 7 and np.all(np.abs(region.vertices) <= half + 1e-9)
        for k, (a, ra) in enumerate(circles):
            for b, rb in circles[k + 1 :]:
                assert math.dist(a, b) >= ra + rb + 300.0
        states = scenario.initial_states()
        for zone in scenario.geofences:
            barrier = GeofenceBarrier(zone.region, scenario.vehicle, margin=scenario.barrier.margin)
            assert np.all(barrier.value(states) >= 0.0)  # every start's evading circle clear
        goals = np.array([craft.goal for craft in scenario.aircraft])
        for zone in zones:
            assert np.all(zone.region.clearance(goals) >= 200.0)
        assert np.all(np.abs(goals[:, :2]) <= half)
        xy = states[:, :2]
        gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))[np.triu_indices(len(xy), 1)]
        assert gaps.min() >= 100.0


def test_draws_are_reproducible_and_independent():
    spec = _spec()
    point = spec.points()[0]
    first, _ = encounter(spec, spec.classes[0], point, 3)
    again, _ = encounter(spec, spec.classes[0], point, 3)
    other, _ = encounter(spec, spec.classes[0], point, 4)
    assert first.geofences == again.geofences and first.aircraft == again.aircraft
    assert first.geofences != other.geofences


def test_other_generators_place_no_regions():
    text = TEXT.replace('generator = "fenced_box"', 'generator = "box"')
    spec = _spec(text.replace("zones = { integers = [3, 8] }\n", ""))
    assert all(item.job.scenario.geofences == () for item in expand(spec))
    assert "zones" not in GENERATORS["box"].parameters  # box keeps its parameters (ledgers as before)


@pytest.mark.parametrize(
    "change, message",
    [
        (("zones = { integers = [3, 8] }", "zones = 40"), r"classes.f draw 0: zones: expected zones that fit"),
        (("zones = { integers = [3, 8] }", "zones = 65"), r"zones: expected an integer"),
        (("zones = { integers = [3, 8] }", "zone_radius_min = 300.0\nzone_radius_max = 200.0"), r"zone_radius_max"),
        (("zones = { integers = [3, 8] }", "polygon_share = 1.5"), r"polygon_share: expected a probability"),
        (("zones = { integers = [3, 8] }", "goal_clearance = 5000.0"), r"goal_clearance: expected a clearance"),
        (("zones = { integers = [3, 8] }", "min_spacing = 2000.0"), r"count: expected aircraft that fit"),
    ],
)
def test_bad_parameters_are_refused_in_one_line(change, message):
    with pytest.raises(ScenarioError, match=message) as info:
        expand(_spec(TEXT.replace(*change)))
    assert "\n" not in str(info.value)
