"""Bounds that keep derived quantities finite, v_min = 0, keys from the dataclasses, one validation.

Every refusal is one line that starts with the file's dotted key and ends with the value as
the file wrote it; the table gives the exact message.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from safewing.dynamics import FixedWingLimits
from safewing.errors import ScenarioError
from safewing.scenarios import (
    AircraftConfig,
    AlphaConfig,
    BarrierConfig,
    FilterConfig,
    FormationConfig,
    MissionConfig,
    NominalConfig,
    RobustnessConfig,
    SensingConfig,
    SimConfig,
    WindConfig,
    io,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    schema,
    to_toml,
)

# (override on circle-20 or head-on, exact message)
BOUNDS = [
    ("circle-20", "formation.radius=1e308", "formation.radius: expected a number <= 1e+07 m, got 1e+308"),
    (
        "circle-20",
        "formation.center=[9999000.0, 0.0]",
        "formation.radius: expected a circle within +-1e+07 m (|center| + radius = 1.00005e+07 m), got 1500.0",
    ),
    ("circle-20", "formation.altitude=1e308", "formation.altitude: expected a number in [-1e+07, 1e+07] m, got 1e+308"),
    ("circle-20", "formation.count=2000000", "formation.count: expected an integer in [2, 1048576], got 2000000"),
    (
        "circle-20",
        "formation.heading_noise_deg=1000",
        "formation.heading_noise_deg: expected a number <= 6.28319 rad, got 1000 (degrees; 17.453292519943297 rad)",
    ),
    (
        "random-100",
        "formation.size=1e308",
        "formation.size: expected a number <= 1e+07 m, got 1e+308",
    ),
    (
        "random-100",
        "formation.altitude_span=1e9",
        "formation.altitude_span: expected a number <= 1e+07 m, got 1000000000.0",
    ),
    ("circle-20", "vehicle.climb_rate_max=1e308", "vehicle.climb_rate_max: expected a number <= 10000 m/s, got 1e+308"),
    ("circle-20", "vehicle.v_max=1e308", "vehicle.v_max: expected a number <= 10000 m/s, got 1e+308"),
    ("circle-20", "vehicle.v_min=-1", "vehicle.v_min: expected a number >= 0, got -1"),
    (
        "circle-20",
        "vehicle.turn_rate_max_deg=1e308",
        "vehicle.turn_rate_max_deg: expected a number <= 1000 rad/s, got 1e+308 (degrees; 1.7453292519943295e+306 rad)",
    ),
    (
        "circle-20",
        "vehicle.turn_rate_max_deg=-13",
        "vehicle.turn_rate_max_deg: expected a number > 0, got -13 (degrees; -0.22689280275926285 rad)",
    ),
    ("circle-20", "vehicle.turn_rate_max=2000.0", "vehicle.turn_rate_max: expected a number <= 1000 rad/s, got 2000.0"),
    (
        "circle-20",
        "sim.duration=1e308",
        "sim.duration: expected at most 1e+08 steps of sim.dt = 0.005 s (a duration <= 500000 s), got 1e+308",
    ),
    (
        "circle-20",
        "sim.seed=99999999999999999999",
        "sim.seed: expected an integer in [0, 9223372036854775807], got 99999999999999999999",
    ),
    (
        "circle-20",
        "sim.seed=9223372036854775808",
        "sim.seed: expected an integer in [0, 9223372036854775807], got 9223372036854775808",
    ),
    ("circle-20", "alpha.gain=1e308", "alpha.gain: expected a number <= 1e+06, got 1e+308"),
    ("circle-20", "nominal.gain=1e308", "nominal.gain: expected a number <= 1e+06 1/s, got 1e+308"),
    ("circle-20", "nominal.offset=1e-9", "nominal.offset: expected a number in [1e-06, 1e+07] m, got 1e-09"),
    ("circle-20", "nominal.speed=1e308", "nominal.speed: expected a number <= 10000 m/s, got 1e+308"),
    ("circle-20", "sensing.range=1e308", 'sensing.range: expected a number <= 1e+07 m or "inf", got 1e+308'),
    ("circle-20", "barrier.delta=1e308", "barrier.delta: expected a number <= 1e+14 m^2, got 1e+308"),
    ("circle-20", "barrier.eps=1e308", "barrier.eps: expected a number <= 1e+14 m^2, got 1e+308"),
    ("circle-20", "barrier.d_safe=1e308", "barrier.d_safe: expected a number <= 1e+07 m, got 1e+308"),
    (
        "head-on",
        "aircraft[0].position=[1e308, 0, 0]",
        "aircraft[0].position: expected 3 coordinates in [-1e+07, 1e+07] m, got [1e+308, 0, 0]",
    ),
    (
        "head-on",
        "aircraft[1].goal=[0, 0, 2e7]",
        "aircraft[1].goal: expected 3 coordinates in [-1e+07, 1e+07] m, got [0, 0, 20000000.0]",
    ),
    (
        "circle-20",
        "vehicle.turn_rate_max=1e-300",
        "vehicle.turn_rate_max_deg: expected a turn rate giving the evading turn a radius <= 1e+07 m "
        "(r = v / ((1 - margin) omega_max) = 1.77778e+301 m), got 5.729577951308232e-299",
    ),
    (
        "circle-20",
        "barrier.margin=0.9999999999",
        "barrier.margin: expected a margin giving the evading turn a radius <= 1e+07 m "
        "(r = v / ((1 - margin) omega_max) = 1.10184e+12 m), got 0.9999999999",
    ),
    (
        "head-on",
        "vehicle.v_min=0",
        "vehicle.v_min: expected a number > 0 with barrier.kind = 'turn' (its evading circle is flown by an "
        "aircraft that cannot stop; v_min = 0 suits kind 'straight'), got 0.0",
    ),
]


# Integers beyond any float (TOML integers have no size limit in tomllib): refused, not an OverflowError.
HUGE = "9" * 400
BOUNDS += [
    (
        "head-on",
        f"aircraft[0].heading_deg={HUGE}",
        "aircraft[0].heading_deg: expected a finite number, got 999999... (400 digits)",
    ),
    ("head-on", f"sim.dt={HUGE}", "sim.dt: expected a finite number, got 999999... (400 digits)"),
    (
        "head-on",
        f"aircraft[0].position=[{HUGE}, 0, 0]",
        "aircraft[0].position: expected a list of 3 finite numbers, got [999999... (400 digits), 0, 0]",
    ),
    ("head-on", f"vehicle.v_max={HUGE}", "vehicle.v_max: expected a finite number, got 999999... (400 digits)"),
    ("head-on", f"sensing.range={HUGE}", 'sensing.range: expected a number > 0 or "inf", got 999999... (400 digits)'),
    (
        "circle-20",
        f"formation.radius=-{HUGE}",
        "formation.radius: expected a finite number, got -999999... (400 digits)",
    ),
    (
        "head-on",
        f"sim.seed={'9' * 50}",
        "sim.seed: expected an integer in [0, 9223372036854775807], got 999999... (50 digits)",
    ),
]


@pytest.mark.parametrize("source, override, message", BOUNDS, ids=[case[1][:40] for case in BOUNDS])
def test_extreme_values_are_refused_with_one_line(source, override, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, [override])
    assert str(info.value) == message


def test_bounds_cases_are_distinct():
    assert len({case[1] for case in BOUNDS}) == len(BOUNDS)


def test_values_at_the_bounds_are_accepted():
    scenario = load_scenario(
        "head-on",
        [
            "aircraft[0].position=[-1e7, 0, 0]",
            "aircraft[1].goal=[1e7, -1e7, 1e7]",
            "vehicle.v_max=1e4",
            "vehicle.climb_rate_max=1e4",
            "sim.seed=9223372036854775807",
            "sim.duration=500000",  # exactly MAX_STEPS steps of 0.005 s
            "sensing.range=1e7",
        ],
    )
    assert scenario.sim.seed == 2**63 - 1 and scenario.steps == schema.MAX_STEPS
    assert scenario.aircraft[0].position == (-1e7, 0.0, 0.0) and scenario.vehicle.v_max == 1e4


def test_duration_check_does_not_overflow():
    # duration / dt = inf in floating point: the check compares duration with MAX_STEPS * dt.
    with pytest.raises(ScenarioError, match=r"^sim\.duration: expected at most 1e\+08 steps"):
        SimConfig(dt=1e-300, duration=1e10)
    assert SimConfig(dt=1e-300, duration=1e-300).steps == 1


# --------------------------------------------------------------------------- v_min = 0


def straight_ground_robots() -> dict:
    return {
        "vehicle": {"v_min": 0.0, "v_max": 1.0, "turn_rate_max_deg": 13.0},
        "barrier": {"kind": "straight", "d_safe": 2.95, "margin": 0.8, "straight_speed_offset": 0.125},
        "sensing": {"range": 350.0},
        "aircraft": [
            {"position": [1.45, 0.9, 0.0], "heading_deg": -90.0, "goal": [10.0, 0.0, 0.0]},
            {"position": [-1.5, 1.0, 0.0], "heading_deg": -90.0, "goal": [-10.0, 0.0, 0.0]},
        ],
    }


def test_v_min_zero_is_a_valid_box_and_a_valid_straight_scenario(tmp_path):
    assert FixedWingLimits(0.0, 1.0, 0.2, 3.9).lower[0] == 0.0
    scenario = scenario_from_dict(straight_ground_robots())
    assert scenario.vehicle.v_min == 0.0 and scenario.barrier.kind == "straight"
    path = tmp_path / "robots.toml"
    path.write_text(to_toml(scenario), encoding="utf-8")
    assert load_scenario(path) == scenario


def test_v_min_zero_is_refused_for_the_turn_barrier_and_for_a_standing_manoeuvre():
    data = straight_ground_robots()
    data["barrier"]["kind"] = "turn"
    with pytest.raises(ScenarioError, match=r"^vehicle\.v_min: .*turn.*cannot stop.*got 0\.0$"):
        scenario_from_dict(data)
    data = straight_ground_robots()
    data["barrier"]["margin"] = 0.0
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    assert str(info.value) == (
        "barrier.margin: expected a number > 0 when vehicle.v_min = 0 (the straight manoeuvre flies at "
        "v_min + margin (v_max - v_min), which must be > 0), got 0.0"
    )


# --------------------------------------------------------------------------- keys from the dataclasses


SECTIONS = {
    "vehicle": FixedWingLimits,
    "barrier": BarrierConfig,
    "alpha": AlphaConfig,
    "sensing": SensingConfig,
    "filter": FilterConfig,
    "nominal": NominalConfig,
    "sim": SimConfig,
    "mission": MissionConfig,
    "robustness": RobustnessConfig,
    "wind": WindConfig,
}


def test_file_keys_are_the_fields_plus_the_declared_spellings():
    assert io.SECTION_CLASSES == SECTIONS
    for section, cls in SECTIONS.items():
        expected = []
        for spec in dataclasses.fields(cls):
            spelling = io.SPELLINGS.get((section, spec.name))
            names = [spec.name] if spelling is None else [spelling.key, spelling.radians_key]
            expected.extend(name for name in names if name is not None)
        assert io.SECTION_KEYS[section] == tuple(expected), section
    # The keys every earlier version of the format accepted are all still there.
    # (new keys come after them: autopilot_lag_s, the aircraft's waypoints, spawn_time, cooperative)
    old_vehicle = ("v_min", "v_max", "turn_rate_max_deg", "turn_rate_max", "climb_rate_max")
    assert io.SECTION_KEYS["vehicle"][: len(old_vehicle)] == old_vehicle
    assert io.AIRCRAFT_KEYS[:4] == ("position", "heading_deg", "heading", "goal")
    assert io.FORMATION_KEYS == {
        "circle": ("kind", "count", "radius", "altitude", "heading_offset_deg", "heading_noise_deg", "center"),
        "random": ("kind", "count", "size", "altitude_span", "min_spacing"),
    }
    assert set(FormationConfig.FIELDS_BY_KIND["circle"]) | set(FormationConfig.FIELDS_BY_KIND["random"]) == {
        spec.name for spec in dataclasses.fields(FormationConfig)
    }


@pytest.mark.parametrize("name", ["head-on", "circle-20", "random-100"])
def test_to_dict_writes_exactly_the_file_keys(name):
    scenario = load_scenario(name)
    if scenario.formation is None:
        scenario = load_scenario(name, ["aircraft[1].speed=16.5"])
    data = scenario_to_dict(scenario)
    for section, keys in io.SECTION_KEYS.items():
        if section == "wind":  # a calm scenario's file has no [wind] (it reads as before the section)
            assert section not in data and scenario.wind.calm
            continue
        assert set(data[section]) <= set(keys)
        # one key per field: the twin of a degrees key is written only in its place; the
        # sensor's later keys (quantisation, intent, tracks) only when not their default
        defaults = getattr(SECTIONS[section], "QUIET_DEFAULTS", {})
        quiet = [name for name, value in defaults.items() if getattr(getattr(scenario, section), name) == value]
        assert len(data[section]) == len(dataclasses.fields(SECTIONS[section])) - len(quiet), section
    for craft, config in zip(data["aircraft"], scenario.aircraft, strict=True):
        # one key per field here too (heading_deg or heading, never both); an aircraft without
        # its own speed has no speed key
        assert set(craft) <= set(io.AIRCRAFT_KEYS)
        assert len(craft) == len(dataclasses.fields(AircraftConfig)) - (config.speed is None)
    if scenario.formation is None:
        assert data["aircraft"][1]["speed"] == 16.5 and "speed" not in data["aircraft"][0]


@pytest.mark.parametrize("name", ["head-on", "circle-20", "random-100"])
def test_every_section_is_validated_exactly_once(monkeypatch, name):
    calls: dict[str, int] = {}
    for cls in (*SECTIONS.values(), AircraftConfig, FormationConfig):
        original = cls.__post_init__

        def counting(self, original=original, label=cls.__name__):
            calls[label] = calls.get(label, 0) + 1
            original(self)

        monkeypatch.setattr(cls, "__post_init__", counting)
    scenario = load_scenario(name)
    for cls in SECTIONS.values():
        assert calls[cls.__name__] == 1, cls.__name__
    assert calls["AircraftConfig"] == scenario.count
    assert calls.get("FormationConfig", 0) == (0 if name == "head-on" else 1)


def test_io_does_not_import_the_value_validators():
    source = io.__file__
    text = open(source, encoding="utf-8").read()
    for call in ("schema.positive(", "schema.real(", "schema.point(", "schema.nonnegative(", "schema.choice("):
        assert call not in text


def test_degrees_value_is_shown_as_written_and_radian_twin_as_is():
    with pytest.raises(ScenarioError) as info:
        load_scenario("head-on", ["aircraft[0].heading_deg=nan"])
    assert str(info.value) == "aircraft[0].heading_deg: expected a finite number, got nan"
    with pytest.raises(ScenarioError) as info:
        load_scenario("head-on", ["aircraft[0].heading=inf"])
    assert str(info.value) == "aircraft[0].heading: expected a finite number, got inf"


def test_range_words_and_auto_are_file_spellings_only():
    scenario = load_scenario("head-on", ['sensing.range=" Infinity "', 'nominal.speed="auto"'])
    assert scenario.sensing.range == math.inf and scenario.nominal.speed is None
    data = scenario_to_dict(scenario)
    assert data["sensing"]["range"] == "inf" and data["nominal"]["speed"] == "auto"
    with pytest.raises(ScenarioError, match=r"^sensing\.range: .*got 'forever'$"):
        load_scenario("head-on", ['sensing.range="forever"'])


def test_round_trip_is_bit_exact_for_random_radian_values(tmp_path):
    rng = np.random.default_rng(3)
    base = load_scenario("head-on")
    for trial in range(20):
        omega = float(rng.uniform(0.01, 3.0))
        aircraft = tuple(
            AircraftConfig(
                tuple(rng.uniform(-1e6, 1e6, 3)), float(rng.uniform(-10, 10)), tuple(rng.uniform(-1e6, 1e6, 3))
            )
            for _ in range(3)
        )
        scenario = dataclasses.replace(
            base, vehicle=FixedWingLimits(15.0, 25.0, omega, 3.9), aircraft=aircraft, sensing=SensingConfig()
        )
        path = tmp_path / f"trial{trial}.toml"
        path.write_text(to_toml(scenario), encoding="utf-8")
        again = load_scenario(path)
        assert again == scenario
        assert again.vehicle.omega_max == omega
