"""
The twenty-aircraft circle
==========================

The paper's second experiment: twenty aircraft on a 1500 m circle, each flying to its
antipode, so all of them reach the centre at about the same time. Every aircraft senses the
others only within 350 m (at the start nobody senses anybody) and solves its own small QP
from the pairs it senses (the decentralised composition). The full run is 120 s
(``safewing run circle-20 --out DIR``); this one stops at 85 s, after the crossing.
"""

import matplotlib.pyplot as plt

import safewing as sw
from safewing.plots import plot_paths, plot_separation

scenario = sw.resolve(sw.load_scenario("circle-20", ["sim.duration=85"]))
result = sw.simulate(scenario, record_every=20)
summary = sw.summarize(result)
print(f"closest approach {summary['min_separation_m']:.3f} m (D_s = {summary['d_safe_m']} m)")
print(f"steps with a barrier row active: {summary['constrained_steps']}, fallbacks: {summary['fallback_steps']}")

# %%
# Paths (left) and the fleet's closest distance over time (right, D_s dashed): the crossing is
# the dip at about 70 s.
fig, (ax_paths, ax_sep) = plt.subplots(1, 2, figsize=(11, 4.8))
plot_paths(ax_paths, result)
plot_separation(ax_sep, result, label="closest pair")
fig.tight_layout()
