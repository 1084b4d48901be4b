"""Mission import on the project's own SCRIMMAGE missions (tests/data/missions, written for safewing).

They use the features of the authors' seven missions: numbers with trailing commas
(``barrier_certs_example.xml``), the straight barrier with ``vel_min = 0``
(``barrier_certs_sensing_ex1.xml``), ``entity_common`` inheritance with entity overrides, a
centralised QP with ``BarrierCertCentralized``, unlimited sensing (``-1``) and ``delta = 0``.
The authors' own files are tested in test_scrimmage.py when ../shared is present; the last test
here loads all seven of them (skipped, with the reason, when that folder is absent).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from safewing.dynamics import FixedWingLimits
from safewing.errors import ScenarioError
from safewing.scenarios import io as scenario_io
from safewing.scenarios import load_mission, load_scenario, scrimmage, to_toml
from safewing.sim import simulate

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
ROBOTS = DATA / "ground_robots_straight.xml"
CROSSING = DATA / "crossing_turn_centralized.xml"
SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "missions"


def edited(tmp_path: Path, source: Path, *replacements: tuple[str, str]) -> Path:
    """A copy of one of our missions with text replaced (each must occur exactly once)."""
    text = source.read_text(encoding="utf-8")
    for old, new in replacements:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / source.name
    path.write_text(text, encoding="utf-8")
    return path


def test_ground_robots_straight_with_v_min_zero_and_trailing_commas():
    scenario, ignored = load_mission(ROBOTS)
    assert scenario.name == "ground_robots_straight" and scenario.count == 3
    assert scenario.vehicle == FixedWingLimits(0.0, 2.0, math.radians(30.0), 1.0)
    b = scenario.barrier
    assert (b.kind, b.d_safe, b.margin, b.straight_speed_offset, b.sensor_compatible) == (
        "straight",
        1.5,
        0.5,
        0.1,
        False,
    )
    assert scenario.sensing.range == 40.0 and scenario.filter.mode == "decentralized"
    assert (scenario.sim.dt, scenario.sim.duration, scenario.sim.seed) == (0.01, 30.0, 7)
    assert (scenario.alpha.gain, scenario.nominal.gain, scenario.nominal.offset) == (0.2, 0.2, 0.5)
    first, second, third = scenario.aircraft
    # "-10.5," and "0.0," read as SCRIMMAGE reads them; z = 0.5 from the entity_common
    assert first.position == (-10.5, 0.0, 0.5) and first.goal == (10.5, 0.0, 0.5)  # wpt "10.5,0.0,0.5,"
    assert second.position == (10.5, 0.25, 0.5) and second.heading == math.pi  # "180,"
    assert third.position == (0.0, -12.0, -0.5)  # the entity's own <z> replaces the common one
    assert "entity_common[unused_sphere]" in ignored and "entity_common[robot]" not in ignored
    assert "entity/team_id" in ignored and "metrics[BarrierCertMetrics]" in ignored


def test_crossing_turn_centralized_with_zero_delta():
    scenario, ignored = load_mission(CROSSING)
    assert scenario.count == 2 and scenario.filter.mode == "centralized"
    assert scenario.sensing.range == math.inf and scenario.barrier.kind == "turn"
    assert scenario.barrier.delta == scrimmage.ZERO_DELTA == 1e-12
    assert "param_common/delta=0 (read as 1e-12 m^2: safewing's h_turn needs delta > 0)" in ignored
    assert [a.heading for a in scenario.aircraft] == [0.0, math.pi / 2]


@pytest.mark.parametrize("source", [ROBOTS, CROSSING], ids=["robots", "crossing"])
def test_round_trip_through_toml(tmp_path, source):
    scenario, _ = load_mission(source)
    path = tmp_path / "mission.toml"
    path.write_text(to_toml(scenario), encoding="utf-8")
    assert load_scenario(path) == scenario


@pytest.mark.parametrize("source", [ROBOTS, CROSSING], ids=["robots", "crossing"])
def test_our_missions_run_safely(source):
    scenario, _ = load_mission(source)
    result = simulate(scenario, record_every=100)
    assert result.min_separation.min() >= scenario.barrier.d_safe
    assert result.stats["fallback_steps"] == 0 and result.stats["infeasible_steps"] == 0


def test_mission_parameter_table_names_file_keys():
    for tag, key in scrimmage._PARAM_KEYS.items():
        section, _, name = key.partition(".")
        assert name in scenario_io.SECTION_KEYS[section], (tag, key)
    for key in scrimmage._SOURCE_TAG:
        section, _, name = key.partition(".")
        assert name in scenario_io.SECTION_KEYS[section], key


@pytest.mark.parametrize(
    "text, value",
    [("1.5", 1.5), (" 1.5 ", 1.5), ("1.5,", 1.5), ("-2e-3,", -2e-3), ("+.5;", 0.5), ("7.", 7.0), ("3,,", 3.0)],
)
def test_numbers_read_like_scrimmage(tmp_path, text, value):
    path = edited(tmp_path, CROSSING, ("<x>-150.0</x>", f"<x>{text}</x>"))
    scenario, _ = load_mission(path)
    assert scenario.aircraft[0].position[0] == value


@pytest.mark.parametrize(
    "replacement, message",
    [
        (
            ("<x>-150.0</x>", "<x>-150.0m</x>"),
            "crossing_turn_centralized.xml: <entity> 1 <x>: expected a number, got '-150.0m' "
            "(SCRIMMAGE would read -150.0 and ignore 'm')",
        ),
        (
            ("<x>-150.0</x>", "<x>east</x>"),
            "crossing_turn_centralized.xml: <entity> 1 <x>: expected a number, got 'east'",
        ),
        (
            ("<x>-150.0</x>", "<x>inf</x>"),
            "crossing_turn_centralized.xml: <entity> 1 <x>: expected a number, got 'inf'",
        ),
        (
            ("<x>-150.0</x>", "<x>1,5</x>"),
            "crossing_turn_centralized.xml: <entity> 1 <x>: expected a number, got '1,5' "
            "(SCRIMMAGE would read 1 and ignore ',5')",
        ),
        (
            ("<seed>3</seed>", "<seed>3.5</seed>"),
            "crossing_turn_centralized.xml: <seed>: expected an integer, got '3.5' "
            "(SCRIMMAGE would read 3 and ignore '.5')",
        ),
        (
            ("<vel_min>15</vel_min>", "<vel_min>0</vel_min>"),
            "crossing_turn_centralized.xml: vehicle.v_min: expected a number > 0 with barrier.kind = 'turn' "
            "(its evading circle is flown by an aircraft that cannot stop; v_min = 0 suits kind 'straight'), "
            "got 0.0 (from the mission's <vel_min>)",
        ),
        (
            ("<vel_max>25</vel_max>", "<vel_max>1e308</vel_max>"),
            "crossing_turn_centralized.xml: vehicle.v_max: expected a number <= 10000 m/s, got 1e+308 "
            "(from the mission's <vel_max>)",
        ),
        (
            ("<turn_rate_max>13</turn_rate_max>", "<turn_rate_max>-13</turn_rate_max>"),
            "crossing_turn_centralized.xml: vehicle.turn_rate_max_deg: expected a number > 0, got -13.0 "
            "(degrees; -0.22689280275926285 rad) (from the mission's <turn_rate_max>)",
        ),
        (
            ('end="12.0"', 'end="1e308"'),
            "crossing_turn_centralized.xml: sim.duration: expected at most 1e+08 steps of sim.dt = 0.005 s "
            "(a duration <= 500000 s), got 1e+308 (from the mission's <run end>)",
        ),
        (
            ("<x>-150.0</x>", "<x>-2e7</x>"),
            "crossing_turn_centralized.xml: aircraft[0].position: expected 3 coordinates in [-1e+07, 1e+07] m, "
            "got [-20000000.0, 0.0, 0.0]",
        ),
        (
            ('wpt="150.0,0.0,0.0"', 'wpt="150.0,,0.0"'),
            "crossing_turn_centralized.xml: <entity> 1: <autonomy> wpt expected 3 comma-separated numbers, "
            "got '150.0,,0.0'",
        ),
    ],
    ids=[
        "unit-suffix",
        "word",
        "inf",
        "decimal-comma",
        "fractional-seed",
        "turn-v-min-zero",
        "huge-speed",
        "negative-turn-rate",
        "huge-duration",
        "far-position",
        "empty-wpt-field",
    ],
)
def test_refusals_are_one_line_naming_the_tag_or_key(tmp_path, replacement, message):
    path = edited(tmp_path, CROSSING, replacement)
    with pytest.raises(ScenarioError) as info:
        load_mission(path)
    assert str(info.value) == message


def test_straight_with_v_min_zero_needs_a_moving_manoeuvre(tmp_path):
    path = edited(tmp_path, ROBOTS, ("<pct_offset>0.5</pct_offset>", "<pct_offset>0.0</pct_offset>"))
    with pytest.raises(
        ScenarioError, match=r"barrier\.margin: expected a number > 0 when vehicle\.v_min = 0.*pct_offset"
    ):
        load_mission(path)


def test_entity_tags_override_the_common_ones(tmp_path):
    path = edited(
        tmp_path,
        ROBOTS,
        (
            "<x>0.0</x>\n    <y>-12.0</y>",
            '<x>0.0</x>\n    <y>-12.0</y>\n    <controller param_common="robots" gain="0.2" l="0.5">'
            "UnicycleControllerPoint</controller>\n    <controller>UnicycleControllerBarrier</controller>",
        ),
    )
    # The entity's controllers replace the common ones together; without param_common its
    # barrier has none of the parameters, so it differs from the first entity's barrier.
    with pytest.raises(ScenarioError, match=r"<entity> 3: its barrier parameter <Ds> = None differs"):
        load_mission(path)


AUTHORS = {
    # file: (aircraft, barrier kind, filter mode, sensing range, duration s)
    "barrier_certs.xml": (2, "turn", "centralized", math.inf, 20.0),
    "barrier_certs_example.xml": (3, "turn", "centralized", math.inf, 20.0),
    "barrier_certs_sensing.xml": (20, "turn", "decentralized", 350.0, 120.0),
    "barrier_certs_sensing_ex1.xml": (2, "straight", "decentralized", 350.0, 120.0),
    "barrier_certs_sensing_ex2.xml": (2, "turn", "decentralized", 350.0, 120.0),
    "barrier_certs_start_on_left.xml": (2, "turn", "decentralized", math.inf, 19.0),
    "barrier_certs_start_on_right.xml": (2, "straight", "decentralized", math.inf, 20.0),
}


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"the authors' missions are not at {SHARED} (../shared absent)")
@pytest.mark.parametrize("name", sorted(AUTHORS))
def test_all_seven_authors_missions_load(name, tmp_path):
    scenario, _ = load_mission(SHARED / name)
    count, kind, mode, sensing_range, duration = AUTHORS[name]
    assert (scenario.count, scenario.barrier.kind, scenario.filter.mode) == (count, kind, mode)
    assert (scenario.sensing.range, scenario.sim.duration) == (sensing_range, duration)
    path = tmp_path / "mission.toml"
    path.write_text(to_toml(scenario), encoding="utf-8")
    assert load_scenario(path) == scenario


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"the authors' missions are not at {SHARED} (../shared absent)")
def test_authors_example_reads_trailing_commas_and_ex1_keeps_v_min_zero():
    example, _ = load_mission(SHARED / "barrier_certs_example.xml")
    assert [a.position for a in example.aircraft] == [
        (0.0, 0.0, 0.0),
        (1.0897247358851683, 0.25, 0.0),
        (1.0897247358851683, -0.25, 0.0),
    ]
    ex1, _ = load_mission(SHARED / "barrier_certs_sensing_ex1.xml")
    assert ex1.vehicle.v_min == 0.0 and ex1.barrier.kind == "straight"
    assert dataclasses.replace(ex1, name="x").vehicle == FixedWingLimits(0.0, 1.0, math.radians(13.0), 3.9)
