"""``[vehicle] model`` and ``[vehicle.jsbsim]``: read, written, overridden, validated (no jsbsim needed)."""

from __future__ import annotations

import tomllib

import pytest

from safewing.errors import ScenarioError
from safewing.plants import JSBSimConfig
from safewing.scenarios import load_scenario, scenario_from_dict, to_toml
from safewing.scenarios.build import plan
from safewing.scenarios.schema import PlantConfig

JSBSIM = ['vehicle.model="jsbsim"', 'vehicle.jsbsim.aircraft="J3Cub"', "vehicle.jsbsim.rate_hz=240"]


def test_the_default_is_the_kinematic_model_and_writes_nothing_new():
    scenario = load_scenario("head-on")
    assert scenario.plant == PlantConfig()
    text = to_toml(scenario)
    assert "model" not in text and "jsbsim" not in text
    assert plan(scenario).plant is None


def test_overrides_from_the_command_line_reach_the_plan():
    scenario = load_scenario("head-on", JSBSIM)
    assert scenario.plant == PlantConfig("jsbsim", JSBSimConfig(rate_hz=240.0, aircraft="J3Cub"))
    planned = plan(scenario)
    assert planned.plant == scenario.plant.jsbsim
    assert planned.packing_key is None  # a JSBSim run flies alone


def test_the_resolved_file_reads_back_equal():
    scenario = load_scenario("head-on", JSBSIM)
    text = to_toml(scenario)
    assert "[vehicle.jsbsim]" in text
    assert scenario_from_dict(tomllib.loads(text)) == scenario


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ('vehicle.model="six-dof"', "vehicle.model: expected one of kinematic, jsbsim"),
        ("vehicle.jsbsim.rate_hz=-1", "vehicle.jsbsim.rate_hz: expected a number > 0"),
        ("vehicle.jsbsim.bank_max_deg=85", "vehicle.jsbsim.bank_max_deg: expected a number <= 80"),
        ("vehicle.jsbsim.load_factor_max=1", "vehicle.jsbsim.load_factor_max: expected a number > 1"),
        ("vehicle.jsbsim.wingspan=3", "override vehicle.jsbsim.wingspan: unknown key"),
    ],
)
def test_bad_values_name_the_key(override, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario("head-on", [override])


def test_an_unknown_key_in_the_file_table_is_refused():
    data = tomllib.loads(to_toml(load_scenario("head-on", JSBSIM)))
    data["vehicle"]["jsbsim"]["span"] = 3.0
    with pytest.raises(ScenarioError, match="vehicle.jsbsim.span: unknown key"):
        scenario_from_dict(data)
