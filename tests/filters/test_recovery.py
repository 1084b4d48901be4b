"""The way out of h < 0 (safewing.filters.recovery): the recovery raises h where the paper's
fallback holds it, both pipelines fly it with the same bits, and the deadlock of the lag margin
(aircraft circling for ever behind a 116.6 m margin) is gone (docs/real-aircraft.md)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import safewing as sw
from safewing.engine import CompiledEngine
from safewing.errors import ParameterError, ScenarioError
from safewing.filters import FilterStatus
from safewing.metrics import summarize
from safewing.scenarios import scenario_from_dict
from safewing.scenarios.build import resolve

LIMITS = sw.FixedWingLimits()


def inflated_filter(fallback: str, weights: str = "identity", alpha=None) -> sw.SafetyFilter:
    """The turn barrier for D_s + 60 m, as robustness.margin inflates it."""
    turn = sw.TurnBarrier(LIMITS).with_buffer(60.0)
    return sw.SafetyFilter(
        sw.SensorCompatible(turn, sensing_range=500.0),
        alpha if alpha is not None else sw.Cubic(0.1),
        LIMITS,
        weights=weights,
        fallback=fallback,
    )


def pair_rate(result, a, b) -> np.ndarray:
    """dh/dt of each sensed pair under the commands flown (the Lie derivatives times u)."""
    pairs = result.pairs
    return np.einsum("pk,pk->p", result.terms.a_first, result.u[pairs[:, 0]]) + np.einsum(
        "pk,pk->p", result.terms.a_second, result.u[pairs[:, 1]]
    )


# Two aircraft 40 m apart, crossing at 90 deg: inside the inflated barrier (h < 0), no command in
# the box meets both rows.
CROSSING = np.array([[0.0, 0.0, 0.0, 0.0], [30.0, -25.0, math.pi / 2, 0.0]])
NOMINAL = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])


@pytest.mark.parametrize("weights", ["identity", "range"])
def test_the_recovery_raises_h_where_the_paper_fallback_holds_it(weights):
    hold = inflated_filter("hold", weights)(CROSSING, NOMINAL)
    recover = inflated_filter("recover", weights)(CROSSING, NOMINAL)
    assert hold.h[0] < 0.0
    assert set(hold.status.tolist()) <= {FilterStatus.FALLBACK, FilterStatus.INFEASIBLE}
    # the paper's fallback flies gamma: h stays where it is (to round-off)
    assert abs(pair_rate(hold, 0, 1)[0]) < 1e-9
    assert recover.status.tolist() == [FilterStatus.RECOVERY, FilterStatus.RECOVERY]
    assert bool(np.all(LIMITS.contains(recover.u)))
    # the recovery raises h, by at least lambda |alpha(h)| for the lambdas it found (> 0 here)
    rate = pair_rate(recover, 0, 1)[0]
    assert rate > 0.05
    assert recover.counts()["recovery"] == 2


def test_the_recovery_command_meets_each_row_relaxed_to_its_lambda():
    from safewing.filters.recovery import recover_one

    filt = inflated_filter("recover")
    out = filt(CROSSING, NOMINAL)
    rows = out.rows
    for i in range(2):
        a = rows.A[rows.row_start[i] : rows.row_start[i + 1]]
        b = rows.b[rows.row_start[i] : rows.row_start[i + 1]]
        gamma = out.gamma[i]
        u = np.empty(3)
        lam = recover_one(NOMINAL[i], LIMITS.lower, LIMITS.upper, np.ones(3), False, a, b, gamma, u)
        assert 0.0 < lam < 1.0
        np.testing.assert_array_equal(u, out.u[i])
        demand = b - a @ gamma
        assert np.all(demand > 0.0)  # the rows ask for more than gamma gives
        assert np.all(a @ u >= a @ gamma + lam * demand - 1e-7)
        # and lambda is the largest: a little more is infeasible in the box
        worse = np.empty(3)
        assert recover_one(NOMINAL[i], LIMITS.lower, LIMITS.upper, np.ones(3), False, a,
                           a @ gamma + min(1.0, lam + 1e-3) * demand, gamma, worse) < 1.0  # fmt: skip


@pytest.mark.parametrize("weights", ["identity", "range"])
@pytest.mark.parametrize("clip", [False, True])
def test_the_compiled_engine_flies_the_same_recovery_bits(weights, clip):
    turn = sw.TurnBarrier(LIMITS).with_buffer(60.0)
    filt = sw.SafetyFilter(
        sw.SensorCompatible(turn, sensing_range=500.0),
        sw.Linear(0.7),
        LIMITS,
        weights=weights,
        clip_nominal=clip,
        fallback="recover",
    )
    rng = np.random.default_rng(7)
    engine = CompiledEngine.from_filter(filt)
    recovered = 0
    for _ in range(20):
        states = np.column_stack(
            [rng.uniform(0, 300, (12, 2)), rng.uniform(-np.pi, np.pi, 12), rng.uniform(-5.0, 5.0, 12)]
        )
        u_hat = np.column_stack([rng.uniform(10, 30, 12), rng.normal(0, 0.3, 12), rng.normal(0, 2, 12)])
        ref = filt(states, u_hat)
        out = engine.step(states, u_hat, 0.05)
        np.testing.assert_array_equal(out.status, ref.status)
        np.testing.assert_array_equal(out.u, ref.u)
        recovered += int(np.count_nonzero(ref.status == FilterStatus.RECOVERY))
    assert recovered > 20


def test_fallback_is_validated():
    turn = sw.TurnBarrier(LIMITS)
    with pytest.raises(ParameterError, match="fallback: expected one of hold, recover"):
        sw.SafetyFilter(turn, sw.Cubic(0.1), LIMITS, fallback="climb")
    with pytest.raises(ParameterError, match="fallback: expected 'hold' in mode 'centralized'"):
        sw.SafetyFilter(turn, sw.Cubic(0.1), LIMITS, mode="centralized", fallback="recover")
    with pytest.raises(ScenarioError, match="filter.fallback: expected one of"):
        sw.load_scenario("circle-50", ["filter.fallback=climb"])
    with pytest.raises(ScenarioError, match='filter.fallback: expected "hold" with filter.mode'):
        sw.load_scenario("circle-50", ["filter.mode=centralized", "filter.fallback=recover"])
    # the defaults: the product recovers, centralised mode and the paper's built-ins hold
    assert sw.load_scenario("circle-50").filter.fallback == "recover"
    assert sw.load_scenario("circle-50", ["filter.mode=centralized"]).filter.fallback == "hold"
    assert sw.load_scenario("circle-20").filter.fallback == "hold"
    assert sw.load_scenario("head-on").filter.fallback == "hold"


def lagged(geometry: str, engine: str = "auto", fallback: str | None = None, cubic: bool = True) -> sw.Scenario:
    """The kinematic model behind a 0.7 s autopilot lag with robustness.margin = "auto" (116.6 m),
    with the paper's cubic class-K function (today's default; ``cubic=False``: the lag's rule)."""
    data: dict = {
        "alpha": {"kind": "cubic", "gain": 0.1} if cubic else {},
        "vehicle": {"autopilot_lag_s": 0.7},
        "robustness": {"margin": "auto"},
        "sensing": {"range": 500.0},
        "sim": {"dt": 0.05, "duration": 90.0, "engine": engine},
    }
    if fallback is not None:
        data["filter"] = {"fallback": fallback}
    if geometry == "head-on":
        data["aircraft"] = [
            {"position": [-600.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [600.0, 0.0, 0.0]},
            {"position": [600.0, 0.0, 0.0], "heading_deg": 180.0, "goal": [-600.0, 0.0, 0.0]},
        ]
    else:
        data["formation"] = {"kind": "circle", "count": 8, "radius": 700.0}
        data["sim"]["duration"] = 120.0
    return scenario_from_dict(data, f"lagged-{geometry}")


@pytest.mark.slow
@pytest.mark.parametrize("geometry", ["head-on", "circle-8"])
def test_the_lag_margin_no_longer_deadlocks(geometry):
    # On today's main the fallback held h below the inflated barrier: no aircraft arrived
    # (head-on: 2814 infeasible aircraft-steps; circle of 8: 16091), closest 101.7 / 113.4 m.
    scenario = lagged(geometry)
    assert resolve(scenario).robustness.margin == pytest.approx(116.583, abs=1e-3)
    result = sw.simulate(scenario)
    summary = summarize(result)
    assert summary["arrived_fraction"] == 1.0
    assert summary["min_separation_m"] >= 5.0
    assert summary["recovery_steps"] > 0 and summary["infeasible_steps"] == 0
    # the paper's fallback, asked for, still deadlocks
    held = summarize(sw.simulate(lagged(geometry, fallback="hold")))
    assert held["arrived_fraction"] == 0.0 and held["infeasible_steps"] > 1000 and held["recovery_steps"] == 0


@pytest.mark.parametrize("geometry", ["head-on", "circle-8"])
def test_the_lag_rule_for_alpha_keeps_the_margin_feasible(geometry):
    # The class-K function the declared lag selects (alpha = 0.5 h / tau) keeps the lagged aircraft
    # almost always inside the inflated barrier: at most a few recovery steps, no infeasible one.
    scenario = lagged(geometry, cubic=False)
    assert resolve(scenario).alpha == sw.scenarios.schema.AlphaConfig("linear", 0.5 / 0.7)
    summary = summarize(sw.simulate(scenario))
    assert summary["arrived_fraction"] == 1.0 and summary["min_separation_m"] >= 5.0
    assert summary["infeasible_steps"] == summary["fallback_steps"] == 0
    assert summary["recovery_steps"] <= 0.001 * summary["aircraft"] * summary["steps"]


@pytest.mark.slow
@pytest.mark.parametrize("geometry", ["head-on", "circle-8"])
def test_the_recovery_flies_the_same_bits_on_both_pipelines(geometry):
    compiled = sw.simulate(lagged(geometry, "compiled"))
    reference = sw.simulate(lagged(geometry, "reference"))
    np.testing.assert_array_equal(compiled.status, reference.status)
    np.testing.assert_array_equal(compiled.u_safe, reference.u_safe)
    np.testing.assert_array_equal(compiled.states, reference.states)
    assert compiled.stats["recovery_steps"] == reference.stats["recovery_steps"] > 0


def test_runs_that_never_hit_infeasibility_keep_their_bits():
    scenario = sw.load_scenario("circle-50", ["sim.duration=20"])
    recover = sw.simulate(scenario)
    hold = sw.simulate(dataclasses.replace(scenario, filter=dataclasses.replace(scenario.filter, fallback="hold")))
    assert recover.stats["infeasible_steps"] == recover.stats["fallback_steps"] == 0
    assert recover.stats["recovery_steps"] == 0
    np.testing.assert_array_equal(recover.states, hold.states)
