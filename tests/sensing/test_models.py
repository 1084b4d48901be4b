"""Sensor models against their declared parameters, and the filter's observed path."""

from __future__ import annotations

import math

import numpy as np
import pytest

import safewing as sw
from safewing.dynamics import FirstOrderLag
from safewing.errors import ParameterError
from safewing.scenarios import load_scenario
from safewing.sensing import Sensor, SensorModel

LIMITS = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)


def line_of_aircraft(count=8, spacing=100.0):
    states = np.zeros((count, 4))
    states[:, 0] = spacing * np.arange(count)
    return states


def run_sensor(model, steps, states=None, sensing_range=150.0, seed=3):
    states = line_of_aircraft() if states is None else states
    sensor = Sensor(model, sensing_range, len(states), np.random.default_rng(seed))
    return [sensor.observe(k, states) for k in range(steps)]


def test_ideal_model_reports_nothing_and_changes_nothing():
    assert SensorModel().ideal and run_sensor(SensorModel(), 3) == [None] * 3
    scenario = load_scenario("head-on", ["sim.duration=6"])
    plain, ideal = sw.simulate(scenario), sw.simulate(scenario, sensor=SensorModel())
    np.testing.assert_array_equal(plain.states, ideal.states)
    np.testing.assert_array_equal(plain.u_safe, ideal.u_safe)


def test_position_and_heading_noise_have_the_declared_spread():
    model = SensorModel(position_noise_m=2.0, heading_noise=0.05)
    states = line_of_aircraft()
    reports = run_sensor(model, 2000, states)
    errors = np.concatenate([obs.states - states[obs.target] for obs in reports])
    assert errors[:, [0, 1, 3]].std() == pytest.approx(2.0, rel=0.03)
    assert errors[:, 2].std() == pytest.approx(0.05, rel=0.03)
    assert abs(errors.mean()) < 0.05


def test_independent_dropouts_happen_at_the_declared_rate():
    reports = run_sensor(SensorModel(dropout=0.3), 4000)
    full = 14  # 7 neighbouring pairs in range (100 m apart, R = 150 m), both directions
    rate = 1.0 - np.mean([len(obs.target) for obs in reports]) / full
    assert rate == pytest.approx(0.3, abs=0.01)


def test_burst_dropouts_have_the_declared_rate_and_mean_burst_length():
    reports = run_sensor(SensorModel(dropout=0.2, burst_steps=8.0), 20000)
    seen = np.array([np.isin(1, obs.target[obs.observer == 0]) for obs in reports])
    missed = ~seen
    assert missed.mean() == pytest.approx(0.2, abs=0.02)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], missed.astype(int), [0]])))
    bursts = edges[1::2] - edges[::2]
    assert bursts.mean() == pytest.approx(8.0, rel=0.1)


def test_latency_delays_reports_by_the_declared_steps():
    model = SensorModel(latency_steps=5, position_noise_m=1e-12)
    states = line_of_aircraft(2)
    sensor = Sensor(model, 150.0, 2, np.random.default_rng(0))
    reported = []
    for k in range(20):
        moved = states.copy()
        moved[:, 1] = float(k)  # both aircraft at y = k at step k
        reported.append(sensor.observe(k, moved).states[0, 1])
    np.testing.assert_allclose(reported[5:], np.arange(15), atol=1e-9)


def test_update_rate_holds_the_last_report():
    model = SensorModel(update_steps=4, position_noise_m=1e-12)
    states = line_of_aircraft(2)
    sensor = Sensor(model, 150.0, 2, np.random.default_rng(0))
    reported = []
    for k in range(12):
        moved = states.copy()
        moved[:, 1] = float(k)
        reported.append(sensor.observe(k, moved).states[0, 1])
    np.testing.assert_allclose(reported, np.repeat([0.0, 4.0, 8.0], 4), atol=1e-9)


def test_detection_falls_off_near_the_range_limit():
    states = line_of_aircraft(2, spacing=145.0)  # in the band [140, 150]: 1/2 of the way to R
    model = SensorModel(falloff_m=10.0, edge_probability=0.2)
    reports = run_sensor(model, 4000, states)
    rate = np.mean([len(obs.target) for obs in reports]) / 2
    assert rate == pytest.approx(0.2 + 0.8 * 0.5, abs=0.02)


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"position_noise_m": -1.0}, "position_noise_m"),
        ({"dropout": 1.0}, "dropout"),
        ({"burst_steps": 0.5}, "burst_steps"),
        ({"edge_probability": 2.0}, "edge_probability"),
        ({"latency_steps": 1.5}, "latency_steps"),
        ({"update_steps": 0}, "update_steps"),
    ],
)
def test_bad_sensor_parameters_are_refused(kwargs, key):
    with pytest.raises(ParameterError, match=key):
        SensorModel(**kwargs)


def fleet(seed=0, count=12):
    rng = np.random.default_rng(seed)
    states = np.column_stack(
        [
            rng.uniform(-300, 300, count),
            rng.uniform(-300, 300, count),
            rng.uniform(-np.pi, np.pi, count),
            np.zeros(count),
        ]
    )
    u_hat = np.column_stack([rng.uniform(10, 30, count), rng.uniform(-0.4, 0.4, count), np.zeros(count)])
    return states, u_hat


@pytest.mark.parametrize("weights", ["identity", "range"])
def test_exact_observations_give_the_papers_commands(weights):
    barrier = sw.SensorCompatible(sw.TurnBarrier(LIMITS), sensing_range=350.0)
    filt = sw.SafetyFilter(barrier, alpha=sw.Cubic(0.1), limits=LIMITS, weights=weights)
    for seed in range(5):
        states, u_hat = fleet(seed)
        paper = filt(states, u_hat)
        observed = filt(states, u_hat, cooperative=np.ones(len(states), dtype=bool))
        np.testing.assert_allclose(observed.u, paper.u, atol=1e-12)
        np.testing.assert_array_equal(observed.status, paper.status)
        np.testing.assert_array_equal(observed.neighbour_counts(len(states)), paper.neighbour_counts(len(states)))


def test_a_non_cooperative_aircraft_flies_its_nominal_and_others_take_the_whole_pair():
    barrier = sw.TurnBarrier(LIMITS)
    filt = sw.SafetyFilter(barrier, alpha=sw.Cubic(0.1), limits=LIMITS)
    states = np.array([[-60.0, 0.0, 0.0, 0.0], [60.0, 0.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    out = filt(states, u_hat, cooperative=np.array([True, False]))
    np.testing.assert_array_equal(out.u[1], u_hat[1])
    rows = out.rows
    assert rows.owner.tolist() == [0]
    # Full responsibility against the worst straight intruder: a_0.u >= -alpha(h) - min_v a_1.[v, 0, 0].
    a0, a1 = out.terms.a_first[0], out.terms.a_second[0]
    worst = min(a1[0] * LIMITS.v_min, a1[0] * LIMITS.v_max)
    assert rows.b[0] == pytest.approx(-out.terms.alpha[0] - worst)
    assert a0 @ out.u[0] >= rows.b[0] - 1e-9


def test_first_order_lag_reaches_the_command_with_its_time_constant():
    lag = FirstOrderLag(0.5, np.zeros((1, 3)))
    command = np.array([[1.0, 0.0, 0.0]])
    flown = [lag(command, 0.005)[0, 0] for _ in range(100)]  # 0.5 s = one time constant
    assert flown[-1] == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)
    with pytest.raises(ParameterError, match="autopilot_lag_s"):
        FirstOrderLag(0.0, np.zeros((1, 3)))
