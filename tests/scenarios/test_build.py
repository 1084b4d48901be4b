"""Scenario -> objects: resolve() and the registries (a new kind from outside the package)."""

from __future__ import annotations

import functools
import json
import math
import operator
from dataclasses import dataclass, replace

import numpy as np
import pytest

import safewing as sw
from safewing.barriers import PairBarrier
from safewing.cli import main
from safewing.errors import ParameterError, ScenarioError
from safewing.scenarios import load_scenario
from safewing.scenarios.build import build_barrier, build_filter, resolve
from safewing.scenarios.registry import BARRIERS, Registry


def test_resolve_turns_auto_into_the_rule_and_is_idempotent():
    scenario = load_scenario("random-100", ["sim.duration=1"])
    assert scenario.barrier.eps == "auto"
    resolved = resolve(scenario)
    turn = sw.TurnBarrier(scenario.vehicle)
    assert resolved.barrier.eps == pytest.approx(sw.recommended_eps(turn, 0.005, scenario.sensing.range))
    assert resolved.barrier.eps == pytest.approx(88.9, abs=0.1)
    assert resolve(resolved) is resolved
    straight = resolve(load_scenario("head-on", ["barrier.kind=straight", "barrier.eps='auto'"]))
    assert straight.barrier.eps == 0.0


def test_the_eps_cap_leaves_room_for_the_margin_so_a_range_above_the_inflated_r_min_flies():
    # R = 340 m is above R_min = 333.4 m of the turn barrier certifying D_s + 15 m. At dt = 0.05 s
    # the eps rule (888 m^2) is capped; a cap computed with D_s alone (341 m^2) lifted R_min to
    # 340.6 m and refused the file; the cap with D_s + margin keeps xi > 0.
    overrides = ["sensing.range=340", "robustness.margin=15", "sim.dt=0.05", "barrier.eps='auto'"]
    resolved = resolve(load_scenario("circle-20", overrides))
    barrier = build_barrier(resolved)
    assert 0.0 < resolved.barrier.eps == pytest.approx(153.4193, abs=1e-4)
    assert barrier.level > 0.0 and barrier.barrier.min_sensing_range() < 340.0


def test_run_folder_records_the_eps_flown_and_reruns_identically(tmp_path):
    out = tmp_path / "run"
    base = ["formation.count=6", "formation.size=1500", "sim.duration=3"]
    assert (
        main(
            [
                "run",
                "random-100",
                "--out",
                str(out),
                "--no-plots",
                "--quiet",
                *functools.reduce(operator.iadd, (["--set", s] for s in base), []),
            ]
        )
        == 0
    )
    text = (out / "scenario.toml").read_text()
    eps_line = next(line for line in text.splitlines() if line.startswith("eps"))
    eps = float(eps_line.split("=")[1])
    summary = json.loads((out / "summary.json").read_text())
    assert math.isfinite(eps) and eps > 0 and summary["eps_m2"] == eps
    again = tmp_path / "again"
    assert main(["run", str(out / "scenario.toml"), "--out", str(again), "--no-plots", "--quiet"]) == 0
    with np.load(out / "trajectory.npz") as first, np.load(again / "trajectory.npz") as second:
        np.testing.assert_array_equal(first["states"], second["states"])
        np.testing.assert_array_equal(first["u_safe"], second["u_safe"])


@dataclass(frozen=True)
class ToyBarrier(PairBarrier):
    """Planar distance minus D_s: a barrier of no manoeuvre (both aircraft keep their gamma)."""

    d_safe: float = 5.0
    speed: float = 20.0

    def _value_and_grad(self, x1, x2):
        d = x1[..., [0, 1]] - x2[..., [0, 1]]
        r = np.linalg.norm(d, axis=-1)
        grad = np.zeros(np.broadcast_shapes(x1.shape, x2.shape)[:-1] + (8,))
        grad[..., 0:2] = d / r[..., None]
        grad[..., 4:6] = -d / r[..., None]
        return r - self.d_safe, grad

    def evading_inputs(self, x1, x2):
        shape = np.broadcast_shapes(np.shape(x1), np.shape(x2))[:-1] + (3,)
        gamma = np.broadcast_to(np.array([self.speed, 0.0, 0.0]), shape)
        return gamma, gamma


@pytest.fixture
def toy_kind():
    BARRIERS.register("toy", lambda scenario: ToyBarrier(scenario.barrier.d_safe))
    yield "toy"
    BARRIERS.unregister("toy")


def test_a_barrier_kind_registered_from_outside_runs_through_simulate(toy_kind):
    scenario = load_scenario("head-on", [f"barrier.kind={toy_kind}", "sim.duration=2"])
    assert isinstance(build_barrier(scenario), ToyBarrier)
    assert isinstance(build_filter(scenario).barrier, ToyBarrier)
    result = sw.simulate(scenario)
    assert result.states.shape[1] == 2 and np.isfinite(result.min_barrier).any()
    # The toy barrier's h is the planar distance minus D_s: the filter saw exactly that.
    k = int(np.flatnonzero(np.isfinite(result.min_barrier))[0])
    x = result.states[k]
    assert result.min_barrier[k] == pytest.approx(np.hypot(*(x[0, :2] - x[1, :2])) - 5.0)


def test_an_unregistered_kind_is_refused_with_the_registered_names():
    with pytest.raises(ScenarioError, match="barrier.kind: expected one of 'turn', 'straight'"):
        load_scenario("head-on", ["barrier.kind=toy"])


def test_registry_refuses_bad_entries():
    registry = Registry("thing.kind")
    registry.register("a", lambda: 1)
    with pytest.raises(ParameterError, match="registered already"):
        registry.register("a", lambda: 2)
    with pytest.raises(ParameterError, match="expected a callable"):
        registry.register("b", 3)
    with pytest.raises(ParameterError, match="thing.kind: expected one of 'a', got 'c'"):
        registry.build("c")
    registry.register("a", lambda: 2, replace=True)
    assert registry.build("a") == 2 and registry.names() == ("a",)


def test_derived_numbers_of_the_papers_barrier():
    scenario = load_scenario("head-on")
    derived = build_barrier(scenario).derived()
    assert derived["min_sensing_range_m"] == pytest.approx(318.41681, abs=1e-5)
    assert derived["eps_m2"] == 0.0 and derived["sensing_range_m"] == scenario.sensing.range
    assert derived["xi_m"] > 0 and build_barrier(scenario).unwrapped.derived()["turn_radius_m"] > 0
    assert replace(scenario, name="x").name == "x"
