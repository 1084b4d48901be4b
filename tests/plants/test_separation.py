"""The JSBSim stepper's separation at the plant rate: the same bits as the per-step metrics."""

from __future__ import annotations

import numpy as np
import pytest

from safewing.sensing import Worlds, nearest_distance
from safewing.sim.jsbsim import plant_rate_separation


def as_states(positions):
    return np.column_stack([positions[:, 0], positions[:, 1], np.zeros(len(positions)), positions[:, 2]])


def flown(rng, count, spread, steps=6):
    """Positions (steps, count, 3) at 20 m/s for 1/120 s per step, some aircraft at one place."""
    start = rng.uniform(-spread, spread, size=(count, 3)) * [1.0, 1.0, 0.05]
    if count > 3:
        start[1] = start[0]
    velocity = rng.normal(size=(count, 3)) * 20.0
    return np.stack([start + velocity * (s + 1) / 120.0 for s in range(steps)])


@pytest.mark.parametrize("brute_force_pairs", [0, 10**9])  # the candidates of a sweep, every pair
def test_one_world_is_nearest_distance_at_every_plant_step(brute_force_pairs):
    rng = np.random.default_rng(7)
    for trial in range(150):
        count = int(rng.integers(2, 70))
        positions = flown(rng, count, spread=float(rng.choice([20.0, 300.0])))
        closer_than = float(rng.choice([5.0, 30.0, 100.0]))
        nearest, close = np.inf, set()
        for step in positions:
            distance, pairs = nearest_distance(as_states(step), closer_than)
            nearest = min(nearest, distance)
            close |= set(map(tuple, pairs.tolist()))
        distance, pairs = plant_rate_separation(positions, closer_than, brute_force_pairs=brute_force_pairs)
        assert distance.tolist() == [nearest], trial
        assert set(map(tuple, pairs.tolist())) == close, trial


def test_worlds_are_worlds_nearest_at_every_plant_step():
    rng = np.random.default_rng(8)
    for trial in range(100):
        worlds = Worlds([int(c) for c in rng.integers(1, 7, size=int(rng.integers(2, 6)))])
        positions = flown(rng, worlds.total, spread=50.0)
        nearest, close = np.full(len(worlds), np.inf), set()
        for step in positions:
            distance, pairs = worlds.nearest(as_states(step), 10.0)
            nearest = np.minimum(nearest, distance)
            close |= set(map(tuple, pairs.tolist()))
        distance, pairs = plant_rate_separation(positions, 10.0, worlds)
        np.testing.assert_array_equal(distance, nearest, err_msg=str(trial))
        assert set(map(tuple, pairs.tolist())) == close, trial


def test_one_aircraft_has_no_separation():
    distance, pairs = plant_rate_separation(np.zeros((6, 1, 3)), 5.0)
    assert distance.tolist() == [np.inf] and pairs.shape == (0, 2)
