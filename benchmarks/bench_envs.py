"""Throughput of the PettingZoo environment, against the bare ``advance`` loop on the same physics.

Scenario: random traffic of N aircraft in a square box of side ``5000 sqrt(N / 100)`` m (the
density of the built-in ``random-100``: about 1.5 neighbours within R = 350 m on average), starts
400 m apart, product defaults for the shield (``eps = "auto"``, ``weights = "range"``,
``clip_nominal``), dt = 0.005 s. Actions: commands drawn uniformly from the actuator box, one per
aircraft and decision, drawn before timing (the same array drives both paths). The arrival
radius is 1 mm so nobody leaves (both paths fly the same fleet).

Columns:

* ``env``: ``reset`` then ``SafewingParallelEnv.step`` for ``--decisions`` decisions (observations,
  rewards, infos, separation and arrival checks included), best of ``--repeats``, in env steps
  per second and physics steps per second;
* ``advance``: the same physics as a plain loop, ``x, _ = advance(x, u, shield, dt)`` with each
  decision's commands held for ``decision_dt / dt`` steps (what ``simulate`` does per step minus
  the controller and recorders);
* ``simulate``: :func:`safewing.simulate` of the same physics (a controller replaying the same
  commands, the same filter; its recorders and summary included);
* ``vs advance``, ``vs simulate``: env time / that path's time - 1, and ``max |dx|`` the largest
  difference of the final states of the env and the two other paths (0: the env flies exactly
  the same physics).

``--ego WORLDS``: instead, the Gymnasium ego environment on the built-in ``circle-20`` (20
aircraft, decision_dt 0.1 s = 20 physics steps per env step), random actions from the action
space, autoreset on episode end, side by side in this process: ``SafewingEgoEnv`` alone,
:class:`safewing.envs.SafewingEgoVectorEnv` of WORLDS packed worlds, and Gymnasium's
``SyncVectorEnv`` of WORLDS single environments (and the single environment on the numpy
reference pipeline, ``sim.engine = "reference"``: the environments before the fast path), each
timed over ``--decisions`` vector steps after one warm-up step (numba's kernels load then),
best of ``--repeats``; env steps/s counts
one step of one world. ``--episode-fraction F`` starts the timing F of the way into the episode
(0: at the reset, where the 20 aircraft converge and the shield works the hardest).
``--product-nominal``: the traffic flies the product's nominal (``nominal.layer_spacing = 15``,
``nominal.approach = "arc"``: altitude layers around the arc approach around the point
controller) instead of circle-20's bare point controller.

Run from the repository root::

    python benchmarks/bench_envs.py                                   # N = 20, 200
    python benchmarks/bench_envs.py --sizes 20 200 --decision-dt 0.1 0.005 --decisions 100
    taskset -c 0 nice python benchmarks/bench_envs.py --ego 64 --decisions 100
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

from _timing import best_time
from safewing.envs import SafewingParallelEnv
from safewing.scenarios import scenario_from_dict
from safewing.sim import advance, simulate


def traffic(count: int, duration: float, seed: int):
    """Random traffic at the density of random-100, product defaults."""
    return scenario_from_dict(
        {
            "name": f"random-{count}",
            "sensing": {"range": 350.0},
            "sim": {"duration": duration, "seed": seed},
            "formation": {
                "kind": "random",
                "count": count,
                "size": 5000.0 * math.sqrt(count / 100.0),
                "min_spacing": 400.0,
            },
        }
    )


def run(count: int, decision_dt: float, decisions: int, seed: int, repeats: int) -> dict:
    """Time both paths on one fleet; returns the numbers of one table row."""
    scenario = traffic(count, duration=decision_dt * decisions + 1.0, seed=seed)
    env = SafewingParallelEnv(scenario, decision_dt=decision_dt, arrival_radius=1e-3)
    substeps = round(decision_dt / scenario.sim.dt)
    limits = scenario.vehicle
    rng = np.random.default_rng(seed)
    commands = rng.uniform(limits.lower, limits.upper, (decisions, count, 3)).astype(np.float32)
    actions = [{agent: commands[k, i] for i, agent in enumerate(env.possible_agents)} for k in range(decisions)]

    env.reset(seed=seed)
    env.step(actions[0])  # warm-up (numba's compiled kernels load on the first call)

    def env_path():
        env.reset(seed=seed)
        for k in range(decisions):
            env.step(actions[k])

    shield = env.safety_filter
    dt = scenario.sim.dt
    final = {}

    def advance_path():
        x = env.scenario.initial_states()
        for k in range(decisions):
            u = commands[k].astype(float)
            for _ in range(substeps):
                x, _ = advance(x, u, shield, dt)
        final["x"] = x

    horizon = replace(env.scenario, sim=replace(env.scenario.sim, duration=decisions * decision_dt))

    def replay(t, states, goals):
        # The pre-drawn commands, held per decision (t is a multiple of dt; 1e-9 guards rounding).
        return commands[min(int(t / decision_dt + 1e-9), decisions - 1)].astype(float)

    def simulate_path():
        final["simulate"] = simulate(horizon, controller=replay, safety_filter=shield).states[-1]

    env_time = best_time(env_path, repeats)
    advance_time = best_time(advance_path, repeats)
    simulate_time = best_time(simulate_path, repeats)
    env_final = env.states
    x = final["x"]
    physics = decisions * substeps
    return {
        "N": count,
        "decision_dt": decision_dt,
        "substeps": substeps,
        "env_steps_per_s": decisions / env_time,
        "env_physics_per_s": physics / env_time,
        "advance_physics_per_s": physics / advance_time,
        "simulate_physics_per_s": physics / simulate_time,
        "overhead": env_time / advance_time - 1.0,
        "overhead_simulate": env_time / simulate_time - 1.0,
        "max_state_difference": float(max(np.abs(env_final - x).max(), np.abs(env_final - final["simulate"]).max())),
    }


def ego_rows(
    worlds: int, decisions: int, seed: int, repeats: int, fraction: float, overrides: tuple[str, ...] = ()
) -> list[tuple[str, float]]:
    """Env steps/s of the single ego env, the vector env and SyncVectorEnv on circle-20 (with
    ``overrides``)."""
    from gymnasium.vector import SyncVectorEnv

    from safewing.envs import SafewingEgoEnv, SafewingEgoVectorEnv

    overrides = list(overrides)
    single = SafewingEgoEnv("circle-20", overrides=overrides)
    skip = int(fraction * math.ceil(single.scenario.sim.duration / single.decision_dt - 1e-9))
    rng = np.random.default_rng(seed)
    low, high = single.action_space.low, single.action_space.high
    actions = rng.uniform(low, high, (skip + decisions + 1, worlds, 3)).astype(np.float32)

    def timed(reset, step, batch):
        reset()
        step(actions[0] if batch else actions[0, 0])  # warm-up

        def path():
            reset()
            for k in range(skip):
                step(actions[k] if batch else actions[k, 0])
            start = time.perf_counter()
            for k in range(skip, skip + decisions):
                step(actions[k] if batch else actions[k, 0])
            times.append(time.perf_counter() - start)

        times: list[float] = []
        for _ in range(repeats):
            path()
        return min(times)

    def single_step(action):
        _, _, terminated, truncated, _ = single.step(action)
        if terminated or truncated:
            single.reset()

    reference = SafewingEgoEnv("circle-20", overrides=[*overrides, "sim.engine=reference"])

    def reference_step(action):
        _, _, terminated, truncated, _ = reference.step(action)
        if terminated or truncated:
            reference.reset()

    vector = SafewingEgoVectorEnv("circle-20", worlds, overrides=overrides)
    sync = SyncVectorEnv([lambda: SafewingEgoEnv("circle-20", overrides=overrides) for _ in range(worlds)])
    rows = [("SafewingEgoEnv (1 world)", decisions / timed(lambda: single.reset(seed=seed), single_step, False))]
    rows.append(
        (
            f"SafewingEgoVectorEnv ({worlds} worlds)",
            worlds * decisions / timed(lambda: vector.reset(seed=seed), vector.step, True),
        )
    )
    rows.append(
        (
            f"SyncVectorEnv of SafewingEgoEnv ({worlds})",
            worlds * decisions / timed(lambda: sync.reset(seed=seed), sync.step, True),
        )
    )
    rows.append(
        (
            "SafewingEgoEnv, sim.engine = reference",
            decisions / timed(lambda: reference.reset(seed=seed), reference_step, False),
        )
    )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 200], help="fleet sizes N")
    parser.add_argument("--decision-dt", type=float, nargs="+", default=[0.1, 0.005], help="control periods, s")
    parser.add_argument("--decisions", type=int, default=100, help="timed env steps per row")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each path (best kept)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ego", type=int, metavar="WORLDS", help="time the ego envs on circle-20 instead")
    parser.add_argument("--episode-fraction", type=float, default=0.0, help="with --ego: start timing this far in")
    parser.add_argument(
        "--product-nominal",
        action="store_true",
        help="with --ego: the traffic on the product nominal (altitude layers, arc approach), not the bare point",
    )
    args = parser.parse_args(argv)
    if args.ego is not None:
        if args.ego < 1 or args.decisions < 2 or args.repeats < 1 or not 0.0 <= args.episode_fraction < 1.0:
            parser.error("expected --ego >= 1, decisions >= 2, repeats >= 1 and 0 <= episode-fraction < 1")
        overrides = ("nominal.layer_spacing=15", "nominal.approach=arc") if args.product_nominal else ()
        print(
            f"circle-20{' ' + ' '.join(overrides) if overrides else ''}, decision_dt 0.1 s, {args.decisions} vector "
            f"steps from {args.episode_fraction:g} of the episode"
        )
        for name, rate in ego_rows(args.ego, args.decisions, args.seed, args.repeats, args.episode_fraction, overrides):
            print(f"{name:<40} {rate:>10.0f} env steps/s")
        return 0
    if min(args.sizes) < 2 or args.decisions < 2 or min(args.decision_dt) <= 0 or args.repeats < 1:
        parser.error("expected sizes >= 2, decisions >= 2, decision_dt > 0 and repeats >= 1")
    header = (
        f"{'N':>5} {'decision_dt':>11} {'substeps':>8} {'env steps/s':>12} {'env phys/s':>11} "
        f"{'advance phys/s':>15} {'simulate phys/s':>16} {'vs advance':>10} {'vs simulate':>11} {'max |dx|':>9}"
    )
    print(header)
    for count in args.sizes:
        for decision_dt in args.decision_dt:
            row = run(count, decision_dt, args.decisions, args.seed, args.repeats)
            print(
                f"{row['N']:>5} {row['decision_dt']:>11g} {row['substeps']:>8} {row['env_steps_per_s']:>12.1f} "
                f"{row['env_physics_per_s']:>11.0f} {row['advance_physics_per_s']:>15.0f} "
                f"{row['simulate_physics_per_s']:>16.0f} {100 * row['overhead']:>9.1f}% "
                f"{100 * row['overhead_simulate']:>10.1f}% {row['max_state_difference']:>9.2g}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
