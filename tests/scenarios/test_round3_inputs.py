"""Numbers and tags from files that round 3 (issue #32) found read silently wrong: each refused
with one line naming the key, the value and what was expected, or read as documented."""

from pathlib import Path

import numpy as np
import pytest

from safewing import _validate
from safewing.dynamics import step
from safewing.errors import ParameterError, ScenarioError
from safewing.scenarios import load_scenario, scenario_from_dict
from safewing.scenarios.scrimmage import load_mission
from safewing.sim import simulate

MISSION = Path(__file__).parents[1] / "data" / "missions" / "crossing_turn_centralized.xml"


def two_aircraft(**sections):
    data = {
        "sim": {"duration": 2.0},
        "aircraft": [
            {"position": [0, 0, 0], "heading_deg": 0, "goal": [500, 0, 0]},
            {"position": [400, 0, 0], "heading_deg": 180, "goal": [-100, 0, 0]},
        ],
    }
    for key, value in sections.items():
        data[key] = value
    return data


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("aircraft[0].heading_deg=1e18", ("aircraft[0].heading_deg", "1e+18", "1e6 degrees")),
        ("aircraft[0].heading=1e16", ("aircraft[0].heading", "1e+16", "rad")),
        ("aircraft[1].heading_deg=-2e6", ("aircraft[1].heading_deg", "-2000000.0")),
    ],
)
def test_a_heading_beyond_1e6_degrees_is_refused(override, words):
    with pytest.raises(ScenarioError) as info:
        load_scenario("head-on", overrides=[override])
    message = str(info.value)
    assert "\n" not in message and all(word in message for word in words), message


def test_a_heading_within_1e6_degrees_is_kept_as_given():
    scenario = load_scenario("head-on", overrides=["aircraft[0].heading_deg=720"])
    assert scenario.aircraft[0].heading == np.radians(720.0)


def test_a_formation_heading_offset_beyond_the_bound_is_refused():
    data = {"formation": {"kind": "circle", "count": 4, "radius": 500.0, "heading_offset_deg": 1e18}}
    with pytest.raises(ScenarioError, match=r"^formation\.heading_offset_deg: expected a heading"):
        scenario_from_dict(data)


def test_every_aircraft_spawning_at_or_after_the_end_is_refused():
    data = two_aircraft()
    for craft in data["aircraft"]:
        craft["spawn_time"] = 2.0
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    message = str(info.value)
    assert "spawn_time" in message and "sim.duration = 2.0" in message and "2.0 s" in message


def test_one_aircraft_spawning_in_the_run_is_enough():
    data = two_aircraft()
    data["aircraft"][1]["spawn_time"] = 1.0
    data["aircraft"][0]["spawn_time"] = 5.0
    assert scenario_from_dict(data).count == 2


def flow_scenario(**flow):
    return {
        "sim": {"duration": 500.0},
        "flow": [{"origin": [0, 0, 0], "destination": [5000, 0, 0], **flow}],
    }


def test_a_flow_of_more_than_100000_aircraft_is_refused_with_its_count():
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(flow_scenario(rate_per_hour=1e6))  # 500 s at one every 3.6 ms
    message = str(info.value)
    assert message.startswith("flow[0]: ") and "100000" in message and "138889" in message, message


def test_a_poisson_flow_of_more_than_100000_aircraft_is_refused():
    with pytest.raises(ScenarioError, match=r"^flow\[0\]: expected at most 100000 aircraft per flow, got more"):
        scenario_from_dict(flow_scenario(rate_per_hour=1e6, poisson=True))


def test_a_flow_with_a_vanishing_spacing_is_refused_at_once():
    with pytest.raises(ScenarioError, match=r"^flow\[0\]: expected at most 100000 aircraft per flow, got more than"):
        scenario_from_dict(flow_scenario(spacing_m=1e-300))


@pytest.mark.parametrize("rate", [1e-320, 1e-12])
def test_an_update_rate_too_slow_for_the_run_is_refused(rate):
    with pytest.raises(ScenarioError, match=r"^sensing\.update_rate_hz: expected at least one update"):
        scenario_from_dict(two_aircraft(sensing={"update_rate_hz": rate}))


def test_a_latency_of_more_than_1e8_steps_is_refused():
    data = two_aircraft(sensing={"latency_s": 1e9}, sim={"duration": 2.0, "dt": 1e-3})
    with pytest.raises(ScenarioError, match=r"^sensing\.latency_s: expected at most 1e\+08 steps"):
        scenario_from_dict(data)


def test_autopilot_lag_0_means_none_as_documented():
    scenario = load_scenario("head-on", overrides=["sim.duration=0.5"])
    plain = simulate(scenario)
    assert np.array_equal(simulate(scenario, autopilot_lag_s=0).states, plain.states)
    assert np.array_equal(simulate(scenario, autopilot_lag_s=0.0).states, plain.states)


@pytest.mark.parametrize(
    "states",
    [
        np.array([[True, False, True, False]]),
        np.array([[1 + 2j, 0, 0, 0]]),
        [[0.0, 0.0, True, 0.0]],
        [[0.0, 0.0, 1j, 0.0]],
        [["1.0", 0.0, 0.0, 0.0]],
        np.array([["1.0", "0", "0", "0"]]),
    ],
)
def test_states_that_are_not_real_numbers_are_refused(states):
    with pytest.raises(ParameterError, match=r"^states: expected an array of numbers"):
        step(states, np.zeros((1, 3)), 0.1)


def test_real_states_step_as_before():
    states = np.array([[0.0, 0.0, 0.5, 10.0]])
    assert np.array_equal(step(states, np.array([[20.0, 0.1, 0.0]]), 0.1), step(states.tolist(), [[20, 0.1, 0]], 0.1))


@pytest.mark.parametrize("value", [["no", "no"], [1, 0], ["true", "false"], np.array([1.0, 0.0])])
def test_cooperative_flags_are_booleans_only(value):
    with pytest.raises(ParameterError, match=r"^cooperative: expected 2 booleans"):
        _validate.flags("cooperative", value, 2)


def test_cooperative_flags_take_python_and_numpy_booleans():
    assert _validate.flags("cooperative", [True, np.False_], 2).tolist() == [True, False]
    assert _validate.flags("cooperative", np.array([False, True]), 2).tolist() == [False, True]


def with_duplicate(tmp_path, old, new):
    text = MISSION.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "duplicated.xml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("old", "new", "tag"),
    [
        ("<x>-150.0</x>", "<x>-150.0</x>\n    <x>-90.0</x>", "<x>"),
        ("<heading>0.0</heading>", "<heading>0.0</heading><heading>90.0</heading>", "<heading>"),
        ("<Ds>5.0</Ds>", "<Ds>5.0</Ds><Ds>50.0</Ds>", "<Ds>"),
        ("<seed>3</seed>", "<seed>3</seed><seed>4</seed>", "<seed>"),
        ('<run start="0.0"', '<run start="0.0" end="1.0" dt="0.01" /><run start="0.0"', "<run>"),
        (
            '<entity_common name="plane">',
            '<entity_common name="plane"></entity_common><entity_common name="plane">',
            "<entity_common name='plane'>",
        ),
    ],
)
def test_a_duplicated_mission_tag_is_refused_naming_it(tmp_path, old, new, tag):
    with pytest.raises(ScenarioError) as info:
        load_mission(with_duplicate(tmp_path, old, new))
    message = str(info.value)
    assert tag in message and "appears 2 times" in message and "\n" not in message, message


def test_the_project_missions_still_load():
    scenario, _ = load_mission(MISSION)
    assert scenario.count == 2


def test_a_straight_speed_offset_beyond_1e6_is_refused():
    with pytest.raises(ScenarioError, match=r"^barrier\.straight_speed_offset: expected a number <= 1e\+06"):
        load_scenario("head-on", overrides=["barrier.straight_speed_offset=1e308"])
