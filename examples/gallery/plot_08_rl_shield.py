"""
A safety shield for learning
============================

Reinforcement learning explores by trying commands at random. With the safety filter as a
shield between the policy and the aircraft, exploration stays safe. Here random actions fly
eight aircraft on a small circle, once through the shield and once without it.
"""

import matplotlib.pyplot as plt
import numpy as np

from safewing.envs import SafewingParallelEnv


def closest_approach(shield: bool) -> list[float]:
    env = SafewingParallelEnv(
        "circle-20",
        overrides=["formation.count=8", "formation.radius=150", "sim.duration=8", "sensing.range=350"],
        shield=shield,
    )
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    closest = []
    while env.agents:
        actions = {}
        for agent in env.agents:
            space = env.action_space(agent)
            actions[agent] = rng.uniform(space.low, space.high).astype(space.dtype)
        _, _, _, _, infos = env.step(actions)
        if infos:
            closest.append(min(info["min_separation"] for info in infos.values()))
    return closest


# %%
# The closest approach in the fleet at every decision (0.1 s), with and without the shield.
shielded, bare = closest_approach(True), closest_approach(False)
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.plot(np.arange(len(shielded)) * 0.1, shielded, label="random actions through the shield")
ax.plot(np.arange(len(bare)) * 0.1, bare, label="random actions, no shield")
ax.axhline(5.0, color="red", ls="--", lw=0.8, label="D_s")
ax.set_yscale("log")
ax.set_xlabel("t [s]")
ax.set_ylabel("closest approach [m]")
ax.legend()
print(f"closest approach: {min(shielded):.2f} m with the shield, {min(bare):.2f} m without")
