"""Blocking (issue 31): pairs coupled for a long time, measured by the liveness recorder."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import safewing as sw
from safewing.metrics import summarize
from safewing.sensing import Worlds
from safewing.sim.recorders import BLOCKING_BARRIER_M, BLOCKING_TIME_S, LivenessRecorder, RunInfo, StepData


def _fly(recorder: LivenessRecorder, barrier: np.ndarray, pairs: np.ndarray, running=None) -> list:
    """Hand the recorder one step a second (dt = 1 s: every step a sample) of these barrier values."""
    count = int(pairs.max()) + 1
    for k, h in enumerate(barrier):
        result = SimpleNamespace(u=np.zeros((count, 3)), status=np.zeros(count, dtype=np.int8), pairs=pairs, h=h)
        live = None if running is None else running[k]
        recorder.record(StepData(k, float(k), np.zeros((count, 4)), np.zeros((count, 3)), result, running=live))
    return recorder.finish_worlds([np.zeros((count, 4))] * (1 if running is None else running.shape[1]))


def _info(count: int, steps: int, worlds=None) -> RunInfo:
    scenario = sw.load_scenario("head-on")
    return RunInfo(scenario, count, steps, 1.0, 1, scenario.vehicle, worlds=worlds, start_states=np.zeros((count, 4)))


def test_a_pair_coupled_for_the_blocking_time_is_one_episode():
    assert (BLOCKING_BARRIER_M, BLOCKING_TIME_S) == (10.0, 30.0)
    low, high = BLOCKING_BARRIER_M - 1.0, BLOCKING_BARRIER_M
    # 35 s coupled (an episode), 5 s free, 29 s coupled (too short), 1 s free, 31 s to the end (an
    # episode closed by the end of the run).
    h = np.array([low] * 35 + [high] * 5 + [low] * 29 + [high] + [low] * 31)[:, None]
    recorder = LivenessRecorder()
    recorder.start(_info(2, len(h)))
    (out,) = _fly(recorder, h, np.array([[0, 1]]))
    assert out.stats == {"blocking_episodes": 2, "blocking_s": 66.0, "longest_blocking_s": 35.0}


def test_blocking_is_counted_per_world_and_only_while_a_world_runs():
    # Two worlds of two aircraft, packed: both pairs coupled for 40 s, but world 1's run ends after
    # 20 s (its samples after that are not its own).
    h = np.full((40, 2), 1.0)
    running = np.ones((40, 2), dtype=bool)
    running[20:, 1] = False
    recorder = LivenessRecorder()
    recorder.start(_info(4, 40, Worlds([2, 2])))
    first, second = _fly(recorder, h, np.array([[0, 1], [3, 2]]), running)
    assert first.stats["blocking_episodes"] == 1 and first.stats["longest_blocking_s"] == 40.0
    assert second.stats["blocking_episodes"] == 0 and second.stats["blocking_s"] == 0.0


@pytest.mark.slow  # long; CI's slow step runs it
def test_the_circling_pair_blocks_in_level_flight_and_not_on_layers():
    level = ["nominal.layer_spacing=0", "nominal.approach=direct", "sim.duration=200"]
    locked = summarize(sw.simulate(sw.load_scenario("tests/data/circling-pair.toml", level), record_every=1000))
    assert locked["blocking_episodes"] >= 2 and locked["longest_blocking_s"] >= 60.0
    assert locked["aircraft_hours"] == pytest.approx(2 * 200.0 / 3600.0)
    assert locked["blocking_per_aircraft_hour"] == locked["blocking_episodes"] / locked["aircraft_hours"]
    free = summarize(
        sw.simulate(sw.load_scenario("tests/data/circling-pair.toml", ["sim.duration=200"]), record_every=1000)
    )
    assert free["arrivals"] == 2 and free["blocking_episodes"] == 0 and free["ended_near_goal"] == 0
