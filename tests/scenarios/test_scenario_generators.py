"""Circle and random-traffic generators: geometry, spacing, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safewing.errors import ScenarioError
from safewing.scenarios import FormationConfig, circle_formation, expand_formation, random_traffic


def circle(**fields):
    return FormationConfig(kind="circle", **{"count": 20, "radius": 1500.0, **fields})


def box(**fields):
    return FormationConfig(kind="random", **{"count": 60, "size": 4000.0, "min_spacing": 350.0, **fields})


def test_aircraft_zero_is_west_heading_east():
    first = circle_formation(circle(), seed=1)[0]
    assert first.position == (-1500.0, 0.0, 0.0)
    assert first.heading == 0.0
    assert first.goal == (1500.0, 0.0, 0.0)


@pytest.mark.parametrize("count", [2, 3, 7, 20, 101])
def test_circle_geometry(count):
    center = np.array([250.0, -40.0])
    aircraft = circle_formation(circle(count=count, radius=900.0, altitude=30.0, center=tuple(center)), seed=5)
    assert len(aircraft) == count
    for k, craft in enumerate(aircraft):
        p, g = np.array(craft.position), np.array(craft.goal)
        angle = math.pi + 2.0 * math.pi * k / count
        np.testing.assert_allclose(p[:2], center + 900.0 * np.array([math.cos(angle), math.sin(angle)]), atol=1e-9)
        np.testing.assert_allclose(g[:2], 2.0 * center - p[:2], atol=1e-9)  # antipode
        assert p[2] == g[2] == 30.0
        to_center = (center - p[:2]) / 900.0
        np.testing.assert_allclose([math.cos(craft.heading), math.sin(craft.heading)], to_center, atol=1e-12)


def test_circle_matches_the_authors_twenty_vehicle_mission():
    # barrier_certs_sensing.xml: entity k at 18 k deg on from (-1500, 0), headings 18 k deg.
    aircraft = circle_formation(circle(), seed=1)
    assert [round(math.degrees(a.heading), 9) for a in aircraft] == [18.0 * k for k in range(20)]
    assert aircraft[1].position[:2] == pytest.approx((-1426.58, -463.53), abs=0.005)
    assert aircraft[1].goal[:2] == pytest.approx((1426.58477444, 463.525491562), abs=1e-8)


def test_heading_offset_and_noise():
    plain = circle_formation(circle(), seed=1)
    offset = circle_formation(circle(heading_offset=0.25), seed=1)
    assert [b.heading - a.heading for a, b in zip(plain, offset, strict=True)] == pytest.approx([0.25] * 20)
    noisy = circle_formation(circle(count=4000, radius=1.0e5, heading_noise=math.radians(2.0)), seed=3)
    base = 2.0 * math.pi * np.arange(4000) / 4000
    noise = np.array([a.heading for a in noisy]) - base
    assert np.std(noise) == pytest.approx(math.radians(2.0), rel=0.05)
    assert circle_formation(circle(heading_noise=0.1), seed=3) == circle_formation(circle(heading_noise=0.1), seed=3)
    assert circle_formation(circle(heading_noise=0.1), seed=3) != circle_formation(circle(heading_noise=0.1), seed=4)
    assert circle_formation(circle(), seed=3) == circle_formation(circle(), seed=4)  # nothing drawn without noise


def test_random_traffic_respects_min_spacing_and_box():
    formation = box(altitude_span=200.0)
    aircraft = random_traffic(formation, seed=7)
    xy = np.array([a.position[:2] for a in aircraft])
    gaps = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    assert gaps[np.triu_indices(len(xy), 1)].min() >= 350.0
    for craft in aircraft:
        assert all(abs(c) <= 2000.0 for c in craft.position[:2] + craft.goal[:2])
        assert abs(craft.position[2]) <= 100.0 and abs(craft.goal[2]) <= 100.0
        assert -math.pi <= craft.heading < math.pi
    assert len({a.position[2] for a in aircraft}) == len(aircraft)  # altitudes drawn


def test_random_traffic_flat_without_span():
    assert all(a.position[2] == 0.0 and a.goal[2] == 0.0 for a in random_traffic(box(), seed=1))


def test_random_traffic_is_deterministic_in_the_seed():
    assert random_traffic(box(), seed=11) == random_traffic(box(), seed=11)
    assert random_traffic(box(), seed=11) != random_traffic(box(), seed=12)


def test_random_traffic_unsatisfiable_spacing():
    with pytest.raises(ScenarioError, match=r"^formation\.min_spacing: .*got 900\.0"):
        random_traffic(box(count=40, size=1000.0, min_spacing=900.0), seed=1)


def test_expand_dispatches_on_kind():
    assert expand_formation(circle(), 1) == circle_formation(circle(), 1)
    assert expand_formation(box(), 2) == random_traffic(box(), 2)
    with pytest.raises(ScenarioError, match="formation.kind"):
        random_traffic(circle(), 1)
