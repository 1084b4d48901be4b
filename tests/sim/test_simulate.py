import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import safewing as sw
from conftest import ISSUE_TOML
from safewing.metrics import summarize
from safewing.results import SimResult
from safewing.scenarios import AircraftConfig, load_scenario
from safewing.scenarios.build import build_barrier
from safewing.sim import simulate


def test_the_issue_toml_runs_safely(tmp_path):
    path = tmp_path / "issue.toml"
    path.write_text(ISSUE_TOML)
    result = simulate(load_scenario(path))
    summary = summarize(result)
    assert summary["steps"] == 4000 and summary["aircraft"] == 2
    assert 5.0 <= summary["min_separation_m"] < 10.0  # an encounter that the filter resolves
    assert summary["infeasible_steps"] == 0 and summary["actuator_violations"] == 0
    assert summary["constrained_steps"] > 0
    assert result.states.shape == (4001, 2, 4) and result.u_safe.shape == (4000, 2, 3)


def test_same_scenario_and_seed_give_identical_arrays():
    scenario = load_scenario("circle-20", ["sim.duration=3", "formation.heading_noise_deg=2.0"])
    first, second = simulate(scenario), simulate(scenario)
    for name in SimResult.ARRAYS:
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    other = simulate(scenario, seed=2)
    assert other.seed == 2 and not np.array_equal(other.states[0], first.states[0])


def test_record_every_keeps_every_step_metrics():
    scenario = load_scenario("head-on", ["sim.duration=8"])
    full, sparse = simulate(scenario), simulate(scenario, record_every=10)
    assert sparse.states.shape[0] == 161
    np.testing.assert_array_equal(full.min_separation, sparse.min_separation)
    np.testing.assert_array_equal(full.states[::10], sparse.states)  # 1600 steps: the final state too


def test_user_controller_is_a_plain_callable():
    scenario = load_scenario("head-on", ["sim.duration=2"])
    result = simulate(scenario, controller=lambda t, states, goals: np.tile([20.0, 0.05, 0.0], (len(states), 1)))
    np.testing.assert_allclose(result.u_nominal[:, :, 1], 0.05)
    with pytest.raises(ValueError, match="controller.*shape"):
        simulate(scenario, controller=lambda t, s, g: np.zeros((3, 3)))


def _random_fleet(seed: int, count: int, sensing_range: float):
    rng = np.random.default_rng(seed)
    scenario = load_scenario("head-on", [f"sensing.range={sensing_range}"])
    barrier = build_barrier(scenario)
    for _ in range(1000):
        positions = np.column_stack([rng.uniform(-600, 600, (count, 2)), rng.uniform(-10, 10, count)])
        headings = rng.uniform(-math.pi, math.pi, count)
        states = np.column_stack([positions[:, :2], headings, positions[:, 2]])
        first, second = np.triu_indices(count, 1)
        if np.all(barrier.value(states[first], states[second]) >= 0.0):
            goals = -positions + rng.normal(0, 50, positions.shape)
            crafts = tuple(
                AircraftConfig(position=tuple(p), heading=float(h), goal=tuple(g))
                for p, h, g in zip(positions, headings, goals, strict=True)
            )
            return replace(scenario, aircraft=crafts, formation=None)
    raise AssertionError("no safe start found")


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(2, 10), st.floats(320.0, 420.0))
def test_random_encounters_stay_safe_and_inside_the_box(seed, count, sensing_range):
    scenario = _random_fleet(seed, count, sensing_range)
    scenario = replace(scenario, sim=replace(scenario.sim, duration=30.0))
    result = simulate(scenario, record_every=50)
    summary = summarize(result)
    assert summary["min_separation_m"] >= scenario.barrier.d_safe, (seed, count, sensing_range)
    assert summary["actuator_violations"] == 0
    assert summary["infeasible_steps"] == 0


def test_straight_barrier_fleet_runs():
    result = simulate(load_scenario("circle-20", ["barrier.kind=straight", "sim.duration=2", 'sensing.range="inf"']))
    assert summarize(result)["aircraft"] == 20


def test_unfiltered_baseline_clips_only():
    scenario = load_scenario("head-on", ["sim.duration=1"])
    result = simulate(scenario, safety_filter=sw.filters.Unfiltered(scenario.vehicle))
    np.testing.assert_allclose(result.u_safe, scenario.vehicle.clip(result.u_nominal))


def test_auto_record_every_keeps_small_runs_whole_and_fits_large_ones():
    from safewing.scenarios import auto_record_every, estimate_run_size

    assert auto_record_every(load_scenario("circle-20")) == 1
    big = load_scenario("circle-20", ["formation.count=2000", "formation.radius=130000", "sim.duration=600"])
    every = auto_record_every(big, max_bytes=64 * 2**20)
    # The smallest that fits: one less does not.
    assert estimate_run_size(big, every).bytes <= 64 * 2**20 < estimate_run_size(big, every - 1).bytes
    # A budget below the every-step series alone gets the fewest recorded states.
    assert auto_record_every(big, max_bytes=1.0) == big.steps
