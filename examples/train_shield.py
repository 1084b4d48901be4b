"""A small policy-gradient baseline with and without the safety shield (an example, not a test).

REINFORCE (numpy only) on a linear-Gaussian policy shared by every aircraft of a
:class:`~safewing.envs.SafewingParallelEnv`: the mean action, in units of the actuator box
(-1 .. 1 per input), is ``W phi(observation)``; exploration adds Gaussian noise of std-dev
``--sigma`` (same units); the action handed to the env is the box point it stands for, clipped.
Features ``phi``: a bias, the goal direction in the body frame (ahead, left) and the goal
distance (km), and for the nearest sensed neighbour its presence, body-frame position (in units
of R) and relative heading (cos, sin). The gradient of the summed log-likelihood weighted by the
normalised return-to-go (baseline: the mean over aircraft at each decision) updates ``W`` with
Adam. ``W`` starts at a pursuit guidance law (turn toward the goal, mid-range speed, level), so
the first episodes already fly to the goals and meet in the middle.

Scenario: ``--count`` aircraft on a circle of ``--radius`` m, headings toward the centre with
5 deg of noise (a new seed each episode), goals at the antipodes, R = 350 m, product defaults
for the shield; decisions every ``--decision-dt`` s (the shield acts at every 0.005 s physics
step). The same training runs twice, with ``shield=True`` and ``shield=False``; the table counts
the training episodes in which some pair came closer than D_s = 5 m, then evaluates the trained
mean policy on ``--eval`` new seeds each way.

Run from the repository root (about 7 minutes with the defaults on a loaded 2-core machine)::

    python examples/train_shield.py
    python examples/train_shield.py --episodes 40 --count 10
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from safewing.envs import SafewingParallelEnv
from safewing.scenarios import scenario_from_dict

FEATURES = 10


def make_scenario(count: int, radius: float, duration: float):
    return scenario_from_dict(
        {
            "name": f"circle-{count}-r{radius:g}",
            "sensing": {"range": 350.0},
            "sim": {"duration": duration},
            "formation": {"kind": "circle", "count": count, "radius": radius, "heading_noise_deg": 5.0},
        }
    )


def features(obs: np.ndarray, sensing_range: float) -> np.ndarray:
    """phi (n, FEATURES) of observations (n, D) (layout of safewing.envs.core)."""
    offset = -obs[:, 0:3].astype(float)  # goal - position, world frame
    cos, sin = obs[:, 3].astype(float), obs[:, 4].astype(float)
    ahead = cos * offset[:, 0] + sin * offset[:, 1]
    left = -sin * offset[:, 0] + cos * offset[:, 1]
    distance = np.maximum(np.linalg.norm(offset, axis=1), 1e-9)
    near = obs[:, 9:15].astype(float)
    return np.column_stack(
        [
            np.ones(len(obs)),
            ahead / distance,
            left / distance,
            distance / 1000.0,
            near[:, 0],
            near[:, 1] / sensing_range,
            near[:, 2] / sensing_range,
            near[:, 3] / sensing_range,
            near[:, 4],
            near[:, 5],
        ]
    )


class LinearGaussian:
    """Mean action ``W phi`` in box units (-1 .. 1), isotropic Gaussian exploration."""

    def __init__(self, sigma: float, learning_rate: float, rng: np.random.Generator):
        self.W = np.zeros((3, FEATURES))
        self.W[1, 2] = 2.0  # start from pursuit guidance: turn toward the goal (omega ~ its left component)
        self.sigma = sigma
        self.rng = rng
        self.learning_rate = learning_rate
        self.m = np.zeros_like(self.W)
        self.v = np.zeros_like(self.W)
        self.t = 0

    def act(self, phi: np.ndarray, explore: bool) -> np.ndarray:
        mean = phi @ self.W.T
        return mean + self.sigma * self.rng.standard_normal(mean.shape) if explore else mean

    def update(self, phis: list, actions: list, advantages: list) -> None:
        """One Adam ascent step on sum_t A_t grad log pi(a_t | phi_t)."""
        grad = np.zeros_like(self.W)
        for phi, action, advantage in zip(phis, actions, advantages, strict=True):
            error = (action - phi @ self.W.T) / self.sigma**2  # (n, 3)
            grad += (error * advantage[:, None]).T @ phi
        grad /= max(1, sum(len(a) for a in advantages))
        self.t += 1
        self.m = 0.9 * self.m + 0.1 * grad
        self.v = 0.999 * self.v + 0.001 * grad**2
        m_hat, v_hat = self.m / (1 - 0.9**self.t), self.v / (1 - 0.999**self.t)
        self.W += self.learning_rate * m_hat / (np.sqrt(v_hat) + 1e-8)


def to_command(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Box units (-1 .. 1) -> SI command, clipped into the box."""
    return (0.5 * (low + high) + 0.5 * (high - low) * np.clip(action, -1.0, 1.0)).astype(np.float32)


def episode(env, policy, seed: int, explore: bool):
    """One episode; returns the per-decision records and the episode's numbers."""
    obs, _ = env.reset(seed=seed)
    low, high = env.action_space(env.possible_agents[0]).low, env.action_space(env.possible_agents[0]).high
    sensing_range = env.scenario.sensing.range
    index = {agent: i for i, agent in enumerate(env.possible_agents)}
    records = []  # (agent indices, phi, action, reward)
    lost_steps = changed = agent_steps = arrivals = 0
    total = 0.0
    closest = math.inf
    while env.agents:
        agents = list(env.agents)
        phi = features(np.stack([obs[a] for a in agents]), sensing_range)
        action = policy.act(phi, explore)
        obs, rewards, terminations, _, infos = env.step(
            {a: to_command(action[k], low, high) for k, a in enumerate(agents)}
        )
        reward = np.array([rewards[a] for a in agents])
        records.append((np.array([index[a] for a in agents]), phi, action, reward))
        total += reward.sum()
        lost_steps += sum(infos[a]["lost_separation"] for a in agents)
        changed += sum(infos[a]["shield_changed"] for a in agents)
        arrivals += sum(terminations[a] for a in agents)
        agent_steps += len(agents)
        closest = min(closest, float(env.last_outcome.fleet_min_separation.min()))
    numbers = {
        "return": total / len(env.possible_agents),
        "lost_steps": lost_steps,
        "closest": closest,
        "arrived": arrivals / len(env.possible_agents),
        "changed": changed / max(agent_steps, 1),
    }
    return records, numbers


def returns_to_go(records, count: int):
    """Normalised advantages per decision: return-to-go minus the mean over aircraft."""
    future = np.zeros(count)
    advantages = []
    for agents, _, _, reward in reversed(records):
        future[agents] += reward
        value = future[agents]
        advantages.append(value - value.mean())
        # aircraft that left keep their (final) return; only flying ones are weighted
    advantages.reverse()
    flat = np.concatenate(advantages)
    scale = flat.std() + 1e-8
    return [a / scale for a in advantages]


def train(shield: bool, args) -> dict:
    scenario = make_scenario(args.count, args.radius, args.duration)
    env = SafewingParallelEnv(scenario, shield=shield, decision_dt=args.decision_dt, neighbours=1)
    rng = np.random.default_rng(args.seed)
    policy = LinearGaussian(args.sigma, args.learning_rate, rng)
    log = []
    for k in range(args.episodes):
        records, numbers = episode(env, policy, seed=args.seed * 1000 + k, explore=True)
        policy.update([r[1] for r in records], [r[2] for r in records], returns_to_go(records, scenario.count))
        log.append(numbers)
        if args.verbose:
            print(
                f"  shield={shield!s:5} episode {k:3d} return {numbers['return']:8.2f} lost {numbers['lost_steps']:4d} "
                f"closest {numbers['closest']:7.2f} m arrived {numbers['arrived']:.2f} changed {numbers['changed']:.3f}"
            )
    evaluation = [episode(env, policy, seed=10**6 + k, explore=False)[1] for k in range(args.eval)]
    return {"train": log, "eval": evaluation, "W": policy.W}


def summary(name: str, log: list) -> str:
    lost = sum(n["lost_steps"] > 0 for n in log)
    closest = min(n["closest"] for n in log)
    head = np.mean([n["return"] for n in log[: max(1, len(log) // 4)]])
    tail = np.mean([n["return"] for n in log[-max(1, len(log) // 4) :]])
    arrived = np.mean([n["arrived"] for n in log])
    changed = np.mean([n["changed"] for n in log])
    return (
        f"{name:<22} {len(log):>8} {lost:>13} {closest:>12.2f} {head:>12.2f} {tail:>12.2f} "
        f"{arrived:>8.2f} {changed:>9.3f}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="training episodes per condition")
    parser.add_argument("--eval", type=int, default=5, help="evaluation episodes per condition")
    parser.add_argument("--count", type=int, default=8, help="aircraft")
    parser.add_argument("--radius", type=float, default=250.0, help="circle radius, m")
    parser.add_argument("--duration", type=float, default=35.0, help="episode length, s")
    parser.add_argument("--decision-dt", type=float, default=0.25, help="control period, s")
    parser.add_argument("--sigma", type=float, default=0.3, help="exploration std-dev, box units")
    parser.add_argument("--learning-rate", type=float, default=0.02)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--verbose", action="store_true", help="one line per training episode")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    results = {shield: train(shield, args) for shield in (True, False)}
    print(
        f"{args.count} aircraft, circle r = {args.radius:g} m, {args.duration:g} s episodes, decision_dt = "
        f"{args.decision_dt:g} s, REINFORCE linear-Gaussian (sigma = {args.sigma:g}), seed {args.seed}"
    )
    print(
        f"{'':<22} {'episodes':>8} {'with LoS (<5m)':>13} {'closest (m)':>12} {'return first':>12} "
        f"{'return last':>12} {'arrived':>8} {'shielded':>9}"
    )
    for shield in (True, False):
        label = "shield" if shield else "no shield"
        print(summary(f"train, {label}", results[shield]["train"]))
        print(summary(f"eval (mean), {label}", results[shield]["eval"]))
    print(
        "return first/last: mean per-aircraft return over the first/last quarter of the episodes; "
        "arrived: fraction of aircraft that reached their goal; shielded: fraction of agent-steps "
        f"the shield changed. {time.perf_counter() - start:.0f} s."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
