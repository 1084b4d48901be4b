"""Library calls with wrong types get a named ``ParameterError`` (a ``ValueError``), not an error deep inside.

Issue #32: ``simulate(None)``, ``safety_filter="none"`` or ``sensor="noisy"`` were AttributeErrors
from the middle of a run, ``cooperative=["no", "no"]`` was read as True, and a run larger than the
machine's memory was attempted (a 23.8 GiB allocation). A built-in name or a TOML path is loaded,
as the environments do.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import safewing as sw
from safewing.errors import ParameterError, ScenarioError


@pytest.fixture(scope="module")
def scenario():
    return sw.load_scenario("head-on", ["sim.duration=0.1"])


#: (keyword arguments of simulate, what the message names)
BAD = [
    ({"safety_filter": "none"}, "safety_filter: expected a SafetyFilter, Unfiltered(limits) or None"),
    ({"safety_filter": 3.0}, "safety_filter: expected"),
    ({"sensor": "noisy"}, "sensor: expected a safewing.sensing.SensorModel or None, got str 'noisy'"),
    ({"controller": "x"}, "controller: expected a callable or None"),
    ({"progress": 5}, "progress: expected a callable or None"),
    ({"cooperative": ["no", "no"]}, "cooperative: expected 2 booleans (true or false), got ['no', 'no']"),
    ({"cooperative": [1.5, 2.0]}, "cooperative: expected 2 booleans"),
    ({"autopilot_lag_s": "1"}, "autopilot_lag_s: expected a finite number, got '1'"),
    ({"autopilot_lag_s": math.nan}, "autopilot_lag_s: expected a finite number"),
    ({"autopilot_lag_s": -1.0}, "autopilot_lag_s: expected a number >= 0"),
    ({"record_every": 0}, "record_every: expected an integer >= 1, got 0"),
    ({"record_every": 2.0}, "record_every: expected an integer >= 1, got 2.0"),
    ({"recorders": "x"}, "recorders: expected a sequence of Recorder, got str"),
]


@pytest.mark.parametrize(("keywords", "message"), BAD, ids=[next(iter(k)) + f"-{i}" for i, (k, _) in enumerate(BAD)])
def test_a_wrong_argument_is_named(scenario, keywords, message):
    with pytest.raises(ParameterError) as caught:
        sw.simulate(scenario, **keywords)
    assert message in str(caught.value)
    assert isinstance(caught.value, ValueError)


@pytest.mark.parametrize("value", [None, 5, 2.5, ["head-on"]])
def test_a_scenario_that_is_not_one_is_named(value):
    with pytest.raises(ParameterError, match="scenario: expected a Scenario, a built-in name or a TOML path"):
        sw.simulate(value)


def test_a_built_in_name_or_a_toml_path_is_loaded(tmp_path):
    by_name = sw.simulate("head-on", record_every=400)
    expected = sw.simulate(sw.load_scenario("head-on"), record_every=400)
    np.testing.assert_array_equal(by_name.states, expected.states)
    path = tmp_path / "s.toml"
    path.write_text(sw.scenarios.to_toml(sw.load_scenario("head-on", ["sim.duration=0.2"])))
    assert sw.simulate(path).steps == 40


def test_a_run_beyond_this_machines_memory_is_refused_before_allocating(monkeypatch):
    import safewing.sim.api

    monkeypatch.setattr(safewing.sim.api, "memory_ceiling", lambda: 30 * 2**30)
    big = sw.load_scenario("circle-20", ["formation.count=2000", "sim.duration=2000"])  # about 64 GB of arrays
    with pytest.raises(ScenarioError, match=r"sim.duration: expected a run of at most 32.2 GB of arrays, got an"):
        sw.simulate(big)
    with pytest.raises(ScenarioError, match="sim.duration: expected a run of at most"):
        sw.simulate_many([big])


def test_the_memory_ceiling_is_this_machines_memory():
    from safewing.sim.api import memory_ceiling

    assert memory_ceiling() > 2**28


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda s: sw.simulate_many(None), "scenarios: expected a sequence of Scenario, got NoneType"),
        (lambda s: sw.simulate_many(s), "scenarios: expected a sequence of Scenario, got Scenario"),
        (lambda s: sw.simulate_many([s], seeds=5), "seeds: expected a sequence of int or None, got int"),
        (lambda s: sw.simulate_many([None]), "scenarios[0]: expected a Scenario"),
        (lambda s: sw.simulate_many([s], record_every=True), "record_every: expected an integer >= 1"),
    ],
)
def test_simulate_many_names_its_wrong_arguments(scenario, call, message):
    with pytest.raises(ParameterError) as caught:
        call(scenario)
    assert message in str(caught.value)


def test_simulate_many_loads_names_as_simulate_does(scenario):
    (result,) = sw.simulate_many(["head-on"], record_every=400)
    np.testing.assert_array_equal(result.states, sw.simulate("head-on", record_every=400).states)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_controller_that_returns_a_non_finite_command_is_named(bad):
    # The compiled stepper skips the engine's checks for the loop's own arrays; a command that is
    # not finite still goes through them, and the message names it (not NaN states downstream).
    def controller(t, states, goals):
        u = np.tile([18.0, 0.0, 0.0], (len(states), 1))
        if t > 0.02:
            u[1, 1] = bad
        return u

    scenario = sw.load_scenario("head-on", ["sim.duration=0.1"])
    with pytest.raises(ParameterError, match=r"u_hat: expected finite values, got (nan|inf) at index \(1, 1\)"):
        sw.simulate(scenario, controller=controller)
