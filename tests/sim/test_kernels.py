"""The recorders' compiled bookkeeping: its fast paths give the bits of its general loops."""

from __future__ import annotations

import numpy as np
import pytest

from safewing.sim import kernels


def _command_state(count: int, worlds: int) -> dict[str, np.ndarray]:
    per_world = {"max_step": np.zeros((worlds, 3))} | {
        key: np.zeros((worlds, 3), dtype=np.int64) for key in ("flips", "filter_flips", "longest", "filter_longest")
    }
    own = {key: np.zeros((count, 3)) for key in ("nominal", "previous", "previous_nominal")}
    own |= {key: np.zeros((count, 3), dtype=np.int64) for key in ("streak", "filter_streak")}
    return per_world | own | {"violations": np.zeros(worlds, dtype=np.int64)}


def _command_step(u, u_hat, state, worlds: int, has_previous: bool) -> None:
    lower, upper = np.array([15.0, -0.2, -3.0]), np.array([25.0, 0.2, 3.0])
    kernels.command_step(
        u, u_hat, lower, upper, state["nominal"], state["previous"], state["previous_nominal"],
        kernels_threshold(lower, upper), lower - 1e-9, upper + 1e-9, np.zeros(len(u), dtype=np.int64),
        np.ones(worlds, dtype=bool), has_previous, state["max_step"], state["flips"], state["filter_flips"],
        state["streak"], state["longest"], state["filter_streak"], state["filter_longest"], state["violations"],
    )  # fmt: skip


def kernels_threshold(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    return 0.01 * (upper - lower)


@pytest.mark.parametrize("nan", [False, True])
def test_one_running_world_counts_commands_as_the_general_loop(nan):
    # One world takes the fast path (running totals in locals); the same aircraft as world 0 of
    # two (the second empty) take the general loop. Every array must be the same bits, with
    # bound-to-bound flips, streaks, commands outside the box and (with nan) NaN commands.
    rng = np.random.default_rng(3)
    count = 300
    fast, general = _command_state(count, 1), _command_state(count, 2)
    lower, upper = np.array([15.0, -0.2, -3.0]), np.array([25.0, 0.2, 3.0])
    for k in range(30):
        u = rng.uniform(lower - 0.1, upper + 0.1, (count, 3))
        u[rng.random(count) < 0.5] = np.where(rng.random(3) < 0.5, lower, upper)  # at a bound: flips, streaks
        u_hat = rng.uniform(lower - 1.0, upper + 1.0, (count, 3))
        if nan and k % 4 == 1:
            u[rng.integers(0, count, 4), rng.integers(0, 3, 4)] = np.nan
            u_hat[rng.integers(0, count, 4), rng.integers(0, 3, 4)] = np.nan
        _command_step(u, u_hat, fast, 1, k > 0)
        _command_step(u, u_hat, general, 2, k > 0)
        for key, value in fast.items():
            other = general[key][:1] if len(general[key]) == 2 and key in _PER_WORLD else general[key]
            assert value.tobytes() == other.tobytes(), (k, key)
    assert fast["flips"].sum() > 0 and fast["longest"].max() > 1 and fast["violations"][0] > 0
    assert np.isnan(fast["max_step"]).any() == nan


_PER_WORLD = ("max_step", "flips", "filter_flips", "longest", "filter_longest", "violations")
