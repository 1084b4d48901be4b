"""The shield keeps random exploration safe: 1000 random steps of 20 converging aircraft."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import envs_scenarios

from safewing.envs import SafewingParallelEnv

STEPS = 1000


def _random_flight(shield: bool, seed: int):
    # 20 aircraft on an 80 m circle, bound for their antipodes, every pair sensed (R = 350 m),
    # h~ > 0 at the start; random commands drawn uniformly from the actuator box every physics step.
    scenario = envs_scenarios.converging_circle(count=20, radius=80.0, duration=STEPS * 0.005)
    env = SafewingParallelEnv(scenario, shield=shield, decision_dt=scenario.sim.dt, arrival_radius=1.0)
    env.reset(seed=seed)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    limits = env.safety_filter.limits
    closest, outside, steps, statuses = np.inf, 0, 0, set()
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        _, _, _, _, infos = env.step(actions)
        outcome = env.last_outcome
        flown = outcome.applied[~np.isnan(outcome.applied[..., 0])]
        outside += int(np.count_nonzero(~limits.contains(flown, tol=0.0)))
        closest = min(closest, float(outcome.fleet_min_separation.min()))
        statuses |= {info["status"] for info in infos.values()}
        steps += 1
    return steps, closest, outside, statuses, scenario.barrier.d_safe


def test_random_actions_with_the_shield_never_lose_separation():
    for seed in (0,):
        steps, closest, outside, statuses, d_safe = _random_flight(shield=True, seed=seed)
        assert steps == STEPS
        assert closest >= d_safe, f"seed {seed}: closest approach {closest:.3f} m < D_s = {d_safe} m"
        assert outside == 0
        assert "optimal" in statuses and "infeasible" not in statuses


def test_random_actions_without_the_shield_lose_separation():
    steps, closest, outside, statuses, d_safe = _random_flight(shield=False, seed=0)
    assert steps == STEPS and outside == 0 and statuses == {"unconstrained"}
    assert closest < d_safe


def test_missing_extra_names_it():
    code = "import sys; sys.modules['pettingzoo'] = None; import safewing.envs"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode != 0
    assert "ImportError: safewing.envs needs the optional extra safewing[rl]" in result.stderr
