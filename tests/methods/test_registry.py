"""The one registry of who avoids (:mod:`safewing.methods.registry`): what its names mean and who takes them.

Oracles: campaigns and the comparison accept exactly the registry's names; ``scenario`` flies
exactly what a campaign job flies (the same numbers, bit for bit); ``safewing`` forces the
product defaults over whatever the scenario file says.
"""

from __future__ import annotations

import pytest

import safewing as sw
from safewing.campaign import Job, run_job
from safewing.campaign.spec import spec_from_dict
from safewing.cli import main
from safewing.compare import compare
from safewing.errors import ParameterError, ScenarioError
from safewing.methods import METHODS, SCENARIO_METHOD, Method, get_method

SPEC = {
    "name": "methods",
    "draws": 1,
    "baseline": False,
    "base": {"sim": {"duration": 2.0}},
    "classes": [{"name": "pairs", "generator": "pair", "time_to_cpa": 15.0}],
}

NAMES = ["scenario", "safewing", "safewing-paper", "unfiltered", "orca", "orca-native", "mvp"]


def test_the_registry_holds_each_method_once():
    assert list(METHODS) == NAMES
    assert SCENARIO_METHOD == "scenario"
    for name in METHODS:
        method = get_method(name)
        assert isinstance(method, Method)
        assert method.name == name and method.description


def test_the_registry_names_are_what_campaign_specs_and_compare_accept():
    for name in METHODS:
        spec = spec_from_dict({**SPEC, "variants": [{"name": "v", "method": name}]})
        assert {dict(point).get("method", SCENARIO_METHOD) for point in spec.points()} == {name}
        assert Job(sw.load_scenario("head-on"), method=name).method == name
        assert compare([], [name]).runs == []  # no scenario: the names are checked, nothing flies
    for bad in ("magic", "safewing-defaults"):
        with pytest.raises(ScenarioError, match=rf"^variants\.v\.method: expected one of 'scenario', .*got '{bad}'$"):
            spec_from_dict({**SPEC, "variants": [{"name": "v", "method": bad}]})
        with pytest.raises(ParameterError, match="^--methods: expected names from scenario, safewing, "):
            compare([], [bad])
        with pytest.raises(ParameterError, match=rf"^method: expected one of 'scenario', .*got '{bad}'$"):
            get_method(bad)


def test_the_compare_help_lists_the_registry(capsys):
    assert main(["compare", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"comma separated: {', '.join(METHODS)}" in help_text


def test_scenario_flies_what_a_campaign_job_flies():
    scenario = sw.load_scenario("head-on", ["filter.weights='identity'", "sim.duration=20.0"])
    job = Job(scenario)
    assert job.method == SCENARIO_METHOD
    run = get_method(SCENARIO_METHOD).run(job.scenario)
    summary = run_job(job)
    assert {**run.summary, "wall_time_s": 0.0} == {**summary, "wall_time_s": 0.0}
    assert "weights=identity" in run.notes


def test_safewing_forces_the_product_defaults_over_the_scenario():
    scenario = sw.load_scenario(
        "head-on", ["filter.weights='identity'", "filter.clip_nominal=false", "barrier.eps=0.0"]
    )
    flown = get_method("safewing").scenario_for(scenario)
    assert flown.filter.weights == "range" and flown.filter.clip_nominal is True
    assert flown.barrier.eps > 0.0  # "auto", resolved
    paper = get_method("safewing-paper").scenario_for(scenario)
    assert paper.filter.weights == "identity" and paper.barrier.eps == 0.0 and paper.nominal.layer_spacing == 0.0
