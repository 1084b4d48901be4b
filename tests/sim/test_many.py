"""simulate_many: packed worlds give exactly what each scenario gives alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import safewing as sw
from safewing.results import SimResult
from safewing.scenarios import load_scenario
from safewing.sim import simulate_many


def scenarios(count=50):
    rng = np.random.default_rng(7)
    out = []
    for n in range(count):
        kind = n % 5
        if kind == 0:
            s = load_scenario("head-on", [f"sim.duration={rng.uniform(2.0, 6.0):.3f}", "sensing.range=350"])
        elif kind == 1:
            s = load_scenario(
                "circle-20", [f"formation.count={rng.integers(2, 7)}", "formation.radius=200", "sim.duration=4"]
            )
        elif kind == 2:
            s = load_scenario(
                "random-100", ["formation.count=5", "formation.size=1200", f"sim.duration={rng.uniform(1, 4):.2f}"]
            )
        elif kind == 3:  # product defaults on a circle, another seed
            s = load_scenario("random-100", ["formation.count=4", "formation.size=900", "sim.duration=3"])
        else:  # a different filter setting: its own group
            s = load_scenario("head-on", ["sim.duration=3", "sensing.range=360", "filter.weights=range"])
        out.append(dataclasses.replace(s, name=f"s{n}"))
    return out


def assert_same(a: SimResult, b: SimResult) -> None:
    for name in SimResult.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert set(a.stats) == set(b.stats)
    for key, value in a.stats.items():
        np.testing.assert_array_equal(np.asarray(value), np.asarray(b.stats[key]), err_msg=key)
    assert a.scenario == b.scenario and a.seed == b.seed


def test_fifty_scenarios_packed_equal_fifty_separate_runs():
    batch = scenarios()
    seeds = [None if n % 3 else 100 + n for n in range(len(batch))]
    packed = simulate_many(batch, seeds, record_every=7)
    assert len(packed) == len(batch)
    assert sum(r.stats["engine"] == "compiled" for r in packed) == len(batch)
    for scenario, seed, result in zip(batch, seeds, packed, strict=True):
        assert_same(result, sw.simulate(scenario, seed, record_every=7))


def test_scenarios_that_cannot_be_packed_run_alone_with_the_same_result():
    lagged = load_scenario("head-on", ["sim.duration=2", "vehicle.autopilot_lag_s=0.3"])
    noisy = load_scenario("head-on", ["sim.duration=2", "sensing.position_noise_m=0.5"])
    plain = load_scenario("head-on", ["sim.duration=2"])
    results = simulate_many([lagged, noisy, plain, plain])
    # Autopilot lag flies on the compiled engine (alone here: its vehicle is its own group).
    assert [r.stats["engine"] for r in results] == ["compiled", "reference", "compiled", "compiled"]
    for scenario, result in zip([lagged, noisy, plain], results, strict=False):  # the fourth result is plain again
        assert_same(result, sw.simulate(scenario))


def test_lagged_and_instant_scenarios_packed_equal_each_alone():
    # Three lag time constants (three groups of several worlds each, packed on the compiled
    # engine with one lag state for all their aircraft) mixed with the same draws without lag.
    base = scenarios(15)
    batch = []
    for n, scenario in enumerate(base):
        tau = (0.0, 0.05, 0.2, 0.6)[n % 4]
        vehicle = dataclasses.replace(scenario.vehicle, autopilot_lag_s=tau)
        batch.append(dataclasses.replace(scenario, vehicle=vehicle, name=f"{scenario.name} lag {tau}"))
    taus = [s.vehicle.autopilot_lag_s for s in batch]
    assert all(taus.count(tau) >= 3 for tau in taus)
    packed = simulate_many(batch, record_every=3)
    assert all(r.stats["engine"] == "compiled" for r in packed)
    for scenario, result in zip(batch, packed, strict=True):
        assert_same(result, sw.simulate(scenario, record_every=3))
    # The lag is flown: where the commands change, the same draw with and without it differ.
    plain = simulate_many(base, record_every=3)
    lagged = [n for n in range(len(base)) if taus[n] > 0]
    moved = [float(np.max(np.abs(packed[n].states - plain[n].states))) for n in lagged]
    assert sum(m > 0.1 for m in moved) >= 4  # those whose commands changed (the others fly straight)
    assert all(np.array_equal(packed[n].states, plain[n].states) for n in range(len(base)) if taus[n] == 0)


def test_bad_arguments_are_refused():
    with pytest.raises(sw.ParameterError, match="seeds"):
        simulate_many([load_scenario("head-on")], [1, 2])
    with pytest.raises(sw.ParameterError, match=r"scenarios\[0\]"):
        simulate_many([None])  # a built-in name is loaded (issue #32), None is refused
