"""[[geofence]] tables: reading, one-line refusals, the round trip and the load-time checks."""

from __future__ import annotations

import tomllib

import pytest

from safewing.errors import ScenarioError
from safewing.scenarios import load_scenario, scenario_from_dict, to_toml

BASE = {
    "sim": {"duration": 10.0},
    "aircraft": [
        {"position": [-600.0, 0.0, 100.0], "heading_deg": 0.0, "goal": [600.0, 0.0, 100.0]},
        {"position": [600.0, 20.0, 100.0], "heading_deg": 180.0, "goal": [-600.0, 20.0, 100.0]},
    ],
    "geofence": [
        {
            "kind": "keep_in",
            "polygon": [[-1000, -1000], [1000, -1000], [1000, 1000], [-1000, 1000]],
            "floor": 0,
            "ceiling": 300,
            "name": "area",
        },
        {"kind": "keep_out", "circle": {"center": [0, 0], "radius": 100}},
    ],
}


def with_fence(index: int, **changes):
    fences = [dict(item) for item in BASE["geofence"]]
    fences[index].update(changes)
    for key, value in list(fences[index].items()):
        if value is None:
            del fences[index][key]
    return {**BASE, "geofence": fences}


def test_a_file_with_geofences_reads_and_writes_back_equal():
    scenario = scenario_from_dict(BASE)
    assert [item.kind for item in scenario.geofences] == ["keep_in", "keep_out"]
    assert scenario.geofences[1].region.radius == 100.0
    text = to_toml(scenario)
    assert "[[geofence]]" in text and "circle = { center = [0.0, 0.0], radius = 100.0 }" in text
    assert scenario_from_dict(tomllib.loads(text)) == scenario


def test_a_scenario_without_geofences_writes_no_geofence_table():
    scenario = load_scenario("head-on")
    assert scenario.geofences == ()
    assert "geofence" not in to_toml(scenario)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(kind="wall"), "geofence[1].kind: expected one of 'keep_out', 'keep_in', got 'wall'"),
        (dict(circle={"center": [0, 0], "radius": -5}), "geofence[1].circle: expected a radius in (0, 1e+07]"),
        (dict(circle={"center": [0, 0]}), "geofence[1].circle: expected a table { center = [x, y], radius = r }"),
        (dict(circle={"center": [0], "radius": 5}), "geofence.circle.center: expected a list of 2 finite numbers"),
        (dict(circle=None), "geofence[1].circle: expected a circle or a polygon for a keep_out region, got neither"),
        (dict(floor=200, ceiling=100), "geofence[1].ceiling: expected an altitude above floor = 200.0 m, got 100.0"),
        (dict(polygon=[[0, 0], [1, 1]]), "geofence[1].polygon: expected either a circle or a polygon, got both"),
    ],
)
def test_bad_keep_out_tables_are_refused_with_one_line(changes, message):
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(with_fence(1, **changes))
    assert str(caught.value).startswith(message)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(
    ("polygon", "message"),
    [
        ([[0, 0], [1, 1]], "geofence[0].polygon: expected at least 3 vertices [x, y]"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "geofence[0].polygon: expected a polygon with a positive area"),
        ([[0, 0], [2, 0], [2, 2], [1, 0.5], [0, 2]], "geofence[0].polygon: expected a convex polygon"),
        ([[0, 0], [1, 0], [2, 0]], "geofence[0].polygon: expected a polygon with a positive area"),
        ([[0, 0], [4, 0], [4, 4], [3, -2], [0, 4]], "geofence[0].polygon: expected a simple polygon"),
        ([[0, 0], [1, 0], ["a", 1]], "geofence.polygon[2]: expected a list of 2 finite numbers"),
    ],
)
def test_bad_polygons_are_refused(polygon, message):
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(with_fence(0, polygon=polygon))
    assert str(caught.value).startswith(message), str(caught.value)


def test_a_keep_in_area_too_narrow_for_the_evading_circle_is_refused():
    # 150 m wide: the evading circle (radius 78.35 m, diameter 156.7 m) fits nowhere
    narrow = [[-1000, -75], [1000, -75], [1000, 75], [-1000, 75]]
    with pytest.raises(ScenarioError, match=r"^geofence\[0\]\.polygon: expected a keep_in area that holds the evading"):
        scenario_from_dict(with_fence(0, polygon=narrow))
    wide = [[-1000, -80], [1000, -80], [1000, 80], [-1000, 80]]  # 160 m: room, but the starts do not fit
    with pytest.raises(ScenarioError, match=r"^aircraft\[0\]\.position: expected a start whose evading circle"):
        scenario_from_dict(with_fence(0, polygon=wide))


def test_a_start_too_close_to_a_keep_out_zone_is_refused_naming_the_aircraft_and_the_region():
    data = with_fence(1, circle={"center": [600, -140], "radius": 30}, name="tower")
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(data)
    assert str(caught.value).startswith("aircraft[1].position: expected a start whose evading circle")
    assert "geofence[1] ('tower')" in str(caught.value)


def test_goals_inside_a_keep_out_zone_or_outside_the_area_are_refused():
    data = with_fence(1, circle={"center": [600, 0], "radius": 30})
    data["aircraft"] = [dict(BASE["aircraft"][0]), dict(BASE["aircraft"][1], position=[600.0, 300.0, 100.0])]
    with pytest.raises(ScenarioError, match=r"^aircraft\[0\]\.goal: expected a point outside keep_out zones .*inside"):
        scenario_from_dict(data)
    data = with_fence(0, ceiling=150)
    data["aircraft"] = [dict(BASE["aircraft"][0], goal=[600.0, 0.0, 200.0]), BASE["aircraft"][1]]
    with pytest.raises(ScenarioError, match=r"^aircraft\[0\]\.goal: .*outside geofence\[0\] \('area'\)"):
        scenario_from_dict(data)


def test_geofences_need_the_turn_barrier():
    data = {**BASE, "barrier": {"kind": "straight"}}
    with pytest.raises(ScenarioError, match=r"^barrier.kind: expected 'turn' with \[\[geofence\]\] tables"):
        scenario_from_dict(data)


def test_one_keep_in_area_with_a_shape_at_most():
    data = {**BASE, "geofence": [*BASE["geofence"], {"kind": "keep_in", "circle": {"center": [0, 0], "radius": 5000}}]}
    with pytest.raises(ScenarioError, match=r"^geofence\[2\]\.kind: expected at most one keep_in area"):
        scenario_from_dict(data)
    bounds = {**BASE, "geofence": [*BASE["geofence"], {"kind": "keep_in", "floor": 10.0}]}
    assert len(scenario_from_dict(bounds).geofences) == 3


def test_geofence_overrides_name_the_table(tmp_path):
    path = tmp_path / "fenced.toml"
    path.write_text(to_toml(scenario_from_dict(BASE)), encoding="utf-8")
    assert load_scenario(path, overrides=["geofence[1].circle={center=[0,0],radius=50}"]).geofences[1].circle == (
        (0.0, 0.0),
        50.0,
    )
    with pytest.raises(ScenarioError, match=r"lists 2 \[\[geofence\]\] \(indices from 0\)"):
        load_scenario(path, overrides=["geofence[2].kind='keep_out'"])
    with pytest.raises(ScenarioError, match=r"^override geofence\[0\]\.colour: unknown key; expected one of kind"):
        load_scenario(path, overrides=["geofence[0].colour=3"])
