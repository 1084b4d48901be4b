"""Scenario files: loading, built-ins, overrides and the exact TOML round trip."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import pytest

from conftest import ISSUE_TOML as EXAMPLE
from safewing.errors import ScenarioError
from safewing.scenarios import (
    AircraftConfig,
    FormationConfig,
    NominalConfig,
    SensingConfig,
    builtin_descriptions,
    builtin_names,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    to_toml,
)
from safewing.scenarios.generators import circle_formation

BUILTINS = [
    "circle-100",
    "circle-12-fenced",
    "circle-20",
    "circle-20-unlimited",
    "circle-200",
    "circle-50",
    "circle-keep-in",
    "corridor",
    "crossing-streams",
    "fenced-box",
    "free-flight",
    "head-on",
    "opposing-streams",
    "random-100",
]


@pytest.fixture
def example_file(tmp_path: Path) -> Path:
    path = tmp_path / "encounter.toml"
    path.write_text(EXAMPLE, encoding="utf-8")
    return path


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_example_file_gives_the_exact_values(example_file):
    scenario = load_scenario(example_file)
    assert scenario.name == "encounter"
    limits = scenario.vehicle
    assert (limits.v_min, limits.v_max, limits.zeta_max) == (15.0, 25.0, 3.9)
    assert limits.omega_max == math.radians(13.0) == 13.0 * math.pi / 180.0
    b = scenario.barrier
    assert (b.kind, b.d_safe, b.delta, b.margin, b.sigma, b.sensor_compatible, b.beta, b.eps) == (
        "turn",
        5.0,
        0.01,
        0.1,
        1.0,
        True,
        0.5,
        "auto",  # eps: safewing's discrete-time default
    )
    assert (scenario.alpha.kind, scenario.alpha.gain) == ("cubic", 0.1)
    assert scenario.sensing == SensingConfig(319.0)
    assert scenario.filter.mode == "decentralized"
    assert scenario.nominal == NominalConfig("point", 0.1, 1.0, None)
    assert (scenario.sim.dt, scenario.sim.duration, scenario.sim.seed, scenario.steps) == (0.005, 20.0, 1, 4000)
    assert scenario.aircraft == (
        AircraftConfig((-200.0, 0.0, 0.0), 0.0, (200.0, 0.0, 0.0)),
        AircraftConfig((200.0, 0.0, 0.0), math.pi, (-200.0, 0.0, 0.0)),
    )
    assert scenario.formation is None


def test_str_path_loads_too(example_file):
    assert load_scenario(str(example_file)) == load_scenario(example_file)


def test_head_on_builtin_is_the_example_file(example_file):
    builtin = load_scenario("head-on")
    assert builtin.name == "head-on"
    # The built-in pins the paper's settings (eps = 0, identity QP weights, unclipped nominal,
    # level flight, the nominal's own turn near the goal); the example file takes safewing's defaults.
    example = load_scenario(example_file)
    assert example.barrier.eps == "auto" and builtin.barrier.eps == 0.0
    assert (example.filter.weights, example.filter.clip_nominal) == ("range", True)
    assert (builtin.filter.weights, builtin.filter.clip_nominal) == ("identity", False)
    paper_example = dataclasses.replace(
        example,
        barrier=dataclasses.replace(example.barrier, eps=0.0),
        filter=dataclasses.replace(example.filter, weights="identity", clip_nominal=False, fallback="hold"),
        nominal=dataclasses.replace(example.nominal, layer_spacing=0.0, approach="direct"),
    )
    assert example.nominal.layer_spacing == 15.0 and builtin.nominal.layer_spacing == 0.0
    assert example.nominal.approach == "arc" and builtin.nominal.approach == "direct"
    assert dataclasses.replace(builtin, name="encounter") == paper_example


def test_builtin_names_and_descriptions():
    assert builtin_names() == BUILTINS
    descriptions = builtin_descriptions()
    assert sorted(descriptions) == BUILTINS
    for name, text in descriptions.items():
        assert text and "\n" not in text and not text.startswith("#"), name


@pytest.mark.parametrize(
    "name, count, sensing_range, duration, kind",
    [
        ("head-on", 2, 319.0, 20.0, None),
        ("circle-20", 20, 350.0, 120.0, "circle"),
        ("circle-20-unlimited", 20, math.inf, 120.0, "circle"),
        ("random-100", 100, 350.0, 60.0, "random"),
        ("circle-50", 50, 350.0, 150.0, "circle"),
        ("circle-100", 100, 350.0, 150.0, "circle"),
        ("circle-200", 200, 350.0, 150.0, "circle"),
    ],
)
def test_each_builtin_loads(name, count, sensing_range, duration, kind):
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario.count == count
    assert scenario.sensing.range == sensing_range
    assert scenario.sim.duration == duration and scenario.sim.dt == 0.005
    assert scenario.filter.mode == "decentralized"
    assert scenario.nominal.kind == "point"
    # The paper's scenarios keep its exact barrier; the stress scenarios use safewing's default.
    paper = name in ("head-on", "circle-20", "circle-20-unlimited")
    expected_eps = 0.0 if paper else "auto"
    assert (scenario.barrier.kind, scenario.barrier.sensor_compatible, scenario.barrier.eps) == (
        "turn",
        True,
        expected_eps,
    )
    assert (scenario.formation.kind if scenario.formation else None) == kind


@pytest.mark.parametrize("name", ["circle-50", "circle-100", "circle-200", "circle-20"])
def test_circle_builtins_radius_rule(name):
    scenario = load_scenario(name)
    count = scenario.formation.count
    assert scenario.formation.radius == pytest.approx(max(1500.0, count * 400.0 / (2.0 * math.pi)), abs=1e-9)
    p0, p1 = scenario.initial_states()[:2, :2]
    assert math.dist(p0, p1) >= 399.0  # neighbours start outside the 350 m sensing range


def test_random_builtin_starts_apart():
    scenario = load_scenario("random-100")
    xy = scenario.initial_states()[:, :2]
    gaps = [math.dist(a, b) for i, a in enumerate(xy) for b in xy[i + 1 :]]
    assert min(gaps) >= scenario.formation.min_spacing == 400.0
    assert load_scenario("random-100") == scenario  # deterministic


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_round_trip_through_toml(tmp_path, name):
    scenario = load_scenario(name)
    path = write(tmp_path, to_toml(scenario), "written.toml")
    again = load_scenario(path)
    assert again == scenario
    assert again.name == name  # the name travels in the file
    assert again.formation is None  # the expanded aircraft are written, the generator as a comment
    assert scenario_from_dict(scenario_to_dict(scenario)) == scenario


def test_round_trip_exact_for_awkward_values(tmp_path):
    scenario = load_scenario(
        "circle-20",
        [
            "formation.heading_noise_deg=3.0",
            "formation.heading_offset_deg=7.3",
            "formation.altitude=-12.5",
            "formation.center=[100.0, -3.0]",
            "vehicle.turn_rate_max=0.123456789",
            "nominal.kind=heading",
            "nominal.speed=18.3",
            "barrier.eps=1e-7",
            "sensing.range=inf",
            "filter.mode=centralized",
            "alpha.kind=linear",
            "sim.seed=12345",
            'name="awkward \\"one\\" \\u00e9"',
        ],
    )
    text = to_toml(scenario)
    again = load_scenario(write(tmp_path, text))
    assert again == scenario
    assert again.name == 'awkward "one" \u00e9'
    assert [a.heading for a in again.aircraft] == [a.heading for a in scenario.aircraft]  # bit for bit
    assert 'range = "inf"' in text
    assert "heading = " in text  # some headings are not exact in degrees: written in radians


def test_to_toml_is_resolved_and_commented():
    text = to_toml(load_scenario("circle-20"))
    data = tomllib.loads(text)
    assert set(data) == {
        "name",
        "vehicle",
        "barrier",
        "alpha",
        "sensing",
        "filter",
        "nominal",
        "sim",
        "mission",
        "robustness",
        "aircraft",
    }
    assert len(data["aircraft"]) == 20
    assert data["nominal"]["speed"] == "auto"
    assert data["barrier"]["straight_speed_offset"] == 0.01
    assert '#   kind = "circle"' in text and "#   count = 20" in text


def test_builtin_file_equals_its_dict_form():
    scenario = load_scenario("head-on")
    data = scenario_to_dict(scenario)
    assert data["vehicle"]["turn_rate_max_deg"] == 13.0
    assert data["aircraft"][1]["heading_deg"] == 180.0
    assert data["sensing"]["range"] == 319.0


# --------------------------------------------------------------------------- errors


def test_missing_file_lists_the_builtins(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "nope.toml")
    assert "nope.toml" in str(info.value)
    for name in BUILTINS:
        assert name in str(info.value)


def test_unknown_builtin_name_lists_the_builtins():
    with pytest.raises(ScenarioError, match="circle-20-unlimited") as info:
        load_scenario("head-off")
    assert "'head-off'" in str(info.value)


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = write(tmp_path, "[sim]\ndt = 0.005\nduration = = 3\n", "broken.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "broken.toml" in message and "line 3" in message
    assert isinstance(info.value.__cause__, tomllib.TOMLDecodeError)


def test_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError):
        load_scenario(tmp_path)


# --------------------------------------------------------------------------- overrides


def test_overrides_apply_before_validation():
    scenario = load_scenario("head-on", ["sensing.range=350", "barrier.kind=straight", "sim.duration=5"])
    assert scenario.sensing.range == 350.0
    assert scenario.barrier.kind == "straight"
    assert scenario.sim.duration == 5.0 and scenario.steps == 1000


def test_override_formation_count():
    scenario = load_scenario("circle-20", ["formation.count=50"])
    assert scenario.count == 50 and scenario.formation.count == 50
    assert scenario.formation.radius == 1500.0


@pytest.mark.parametrize("text", ["sensing.range=inf", 'sensing.range="inf"', "sensing.range = inf"])
def test_override_unlimited_range(text):
    assert load_scenario("head-on", [text]).sensing.range == math.inf


def test_override_an_aircraft_and_the_name():
    scenario = load_scenario(
        "head-on", ["aircraft[1].heading_deg=90", "aircraft[0].position=[-300, 1, 2]", "name=mine"]
    )
    assert scenario.aircraft[1].heading == math.pi / 2
    assert scenario.aircraft[0].position == (-300.0, 1.0, 2.0)
    assert scenario.name == "mine"


def test_override_replaces_the_unit_twin(tmp_path):
    scenario = load_scenario("circle-20", ["formation.heading_noise_deg=1"])
    path = write(tmp_path, to_toml(scenario))
    assert "heading = " in path.read_text()
    index = next(i for i, line in enumerate(tomllib.loads(path.read_text())["aircraft"]) if "heading" in line)
    moved = load_scenario(path, [f"aircraft[{index}].heading_deg=45", "vehicle.turn_rate_max_deg=12"])
    assert moved.aircraft[index].heading == math.radians(45.0)
    assert moved.vehicle.omega_max == math.radians(12.0)


def test_overrides_are_applied_in_order():
    assert load_scenario("head-on", ["sim.seed=3", "sim.seed=4"]).sim.seed == 4


@pytest.mark.parametrize(
    "override, key",
    [
        ("sim.duration", "sim.duration"),  # no '='
        ("barrier.radius=3", "barrier.radius"),
        ("bogus.key=1", "bogus"),
        ("sim=3", "sim"),
        ("sim.dt.x=1", "sim.dt.x"),
        ("aircraft[2].heading_deg=0", "aircraft[2]"),
        ("aircraft[x].heading_deg=0", "aircraft[x]"),
        ("aircraft[0].speed=3", "aircraft[0].speed"),
        ("sim.dt=-1", "sim.dt"),
        ("barrier.kind=bent", "barrier.kind"),
        ("sensing.range=[1, 2", "sensing.range"),
    ],
)
def test_bad_overrides_fail_naming_the_key(override, key):
    with pytest.raises(ScenarioError) as info:
        load_scenario("head-on", [override])
    assert key in str(info.value)
    assert "\n" not in str(info.value)


def test_formation_override_on_an_aircraft_list_fails():
    with pytest.raises(ScenarioError, match="both"):
        load_scenario("head-on", ["formation.count=50"])


def test_formation_from_dict_is_kept():
    scenario = load_scenario("circle-20")
    assert scenario.formation == FormationConfig(kind="circle", count=20, radius=1500.0)
    assert scenario.aircraft == circle_formation(scenario.formation, scenario.sim.seed)
