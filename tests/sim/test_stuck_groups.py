"""The stuck groups of ``safewing diagnose`` counted in every run's summary (issue 31).

The liveness recorder couples the pairs at its once-a-second samples and groups them with
:func:`safewing.sim.stuck_components`, the function ``safewing diagnose``
(:func:`safewing.experiments.stuck_groups`) groups with on every recorded step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import safewing as sw
from safewing import experiments
from safewing.scenarios.build import plan
from safewing.sim import STUCK_COUPLING_MIN_S, LivenessRecorder, stuck_components

CIRCLING_PAIR = str(Path(__file__).parents[1] / "data" / "circling-pair.toml")
GOAL_ORBIT = str(Path(__file__).parents[1] / "data" / "goal-orbit.toml")
LEVEL = ["nominal.layer_spacing=0", "nominal.approach=direct"]


def _shared(report: dict) -> tuple[int, int]:
    """Groups of two or more in a diagnose report, and their aircraft."""
    groups = [g for g in report["groups"] if len(g["members"]) > 1]
    return len(groups), sum(len(g["members"]) for g in groups)


def test_the_summary_counts_the_groups_diagnose_finds():
    # The circling pair in level flight: aircraft 0 is stuck from 61 s on and circles with 1, which
    # the recorder never counts stuck (it keeps closing on its goal): one group of two.
    scenario = sw.load_scenario(CIRCLING_PAIR, [*LEVEL, "sim.duration=100"])
    result = sw.simulate(scenario, recorders=[LivenessRecorder(trace=True)])
    summary = sw.summarize(result)
    report = experiments.stuck_groups(result)
    assert summary["stuck_aircraft"] >= 1
    assert (summary["stuck_groups"], summary["stuck_group_aircraft"]) == _shared(report) == (1, 2)
    # An aircraft orbiting its goal alone is a group of one: stuck, but not stuck with others.
    alone = sw.simulate(sw.load_scenario(GOAL_ORBIT), recorders=[LivenessRecorder(trace=True)])
    lone = sw.summarize(alone)
    assert lone["stuck_aircraft"] == 1 and (lone["stuck_groups"], lone["stuck_group_aircraft"]) == (0, 0)
    assert [g["members"] for g in experiments.stuck_groups(alone)["groups"]] == [[0]]


def test_packed_worlds_count_their_own_groups():
    # The same pair stuck (100 s) and not yet stuck (50 s) as two worlds of one fleet.
    scenarios = [sw.load_scenario(CIRCLING_PAIR, [*LEVEL, f"sim.duration={d}"]) for d in (100, 50)]
    keys = {plan(scenario, None).packing_key for scenario in scenarios}
    assert len(keys) == 1 and None not in keys  # they fly packed
    packed = sw.simulate_many(scenarios, record_every=1000)
    for scenario, many in zip(scenarios, packed, strict=True):
        alone = sw.simulate(scenario, record_every=1000)
        for key in ("stuck_groups", "stuck_group_aircraft", "stuck_s"):
            np.testing.assert_array_equal(many.stats[key], alone.stats[key], err_msg=key)
    assert (packed[0].stats["stuck_groups"], packed[1].stats["stuck_groups"]) == (1, 0)


def test_pairs_join_after_the_coupling_time_during_a_stuck_time():
    # Aircraft 0 stuck; (0, 1) coupled by distance for 10 s of 0's stuck time (joins), (0, 2) for
    # 9 s (does not), (2, 3) coupled 30 s but neither stuck at those samples (never sampled here).
    assert STUCK_COUPLING_MIN_S == 10.0
    first = np.array([0] * 10 + [0] * 9)
    second = np.array([1] * 10 + [2] * 9)
    yes, no = np.ones(19, dtype=bool), np.zeros(19, dtype=bool)
    near = np.full(19, 80.0)
    stuck_s = np.array([19.0, 0.0, 0.0, 0.0])
    edges, groups = stuck_components(4, stuck_s, first, second, yes, no, no, near, 100.0, 1.0)
    assert list(edges) == [(0, 1)] and edges[(0, 1)]["coupled_s"] == 10.0 and groups == [{0, 1}]
    # Farther than the coupling distance and not constrained together: not coupled.
    edges, groups = stuck_components(4, stuck_s, first, second, yes, no, no, near, 50.0, 1.0)
    assert edges == {} and groups == [{0}]
    # Constrained together couples at any distance; the period scales the time.
    edges, groups = stuck_components(4, stuck_s, first, second, yes, no, yes, near, 50.0, 2.0)
    assert sorted(edges) == [(0, 1), (0, 2)] and groups == [{0, 1, 2}]
    assert edges[(0, 2)]["constrained_together_s"] == 18.0
