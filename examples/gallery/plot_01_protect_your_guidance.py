"""
Protect your own guidance law in ten lines
==========================================

You have a guidance law: a function from the fleet's states to commands. Put
:class:`safewing.SafetyFilter` between it and the autopilot, and every command it sends is
changed only as much as the barrier condition needs. Here the guidance flies four aircraft
straight at their antipodes on a 600 m circle, so they all meet in the middle.
"""

import math

import matplotlib.pyplot as plt
import numpy as np

import safewing as sw


# %%
# The guidance law: fly at 20 m/s towards a goal, turning proportionally to the heading error.
# States are ``(N, 4)`` = ``[px, py, theta, pz]`` (m, m, rad, m); commands ``(N, 3)`` =
# ``[v, omega, zeta]`` (m/s, rad/s, m/s).
def my_guidance(states, goals):
    bearing = np.arctan2(goals[:, 1] - states[:, 1], goals[:, 0] - states[:, 0])
    error = np.angle(np.exp(1j * (bearing - states[:, 2])))
    return np.column_stack([np.full(len(states), 20.0), 0.5 * error, np.zeros(len(states))])


# %%
# The ten lines: the aircraft's limits, the paper's barrier ``h_turn`` made sensor compatible
# for a 350 m sensor, the filter, and the loop (a held command, integrated exactly, every 5 ms).
limits = sw.FixedWingLimits(v_min=15.0, v_max=25.0, omega_max=math.radians(13.0), zeta_max=3.9)
safe = sw.SensorCompatible(sw.TurnBarrier(limits, d_safe=5.0), sensing_range=350.0)
filt = sw.SafetyFilter(safe, alpha=sw.Cubic(0.1), limits=limits, weights="range", clip_nominal=True)
angles = np.linspace(0.0, 2 * np.pi, 4, endpoint=False)
states = np.column_stack([300 * np.cos(angles), 300 * np.sin(angles), angles + np.pi, np.zeros(4)])
goals = -states[:, [0, 1, 3]]
path, separation = [states], []
for _ in range(int(25.0 / 0.005)):
    states = sw.step(states, filt(states, my_guidance(states, goals)).u, 0.005)
    path.append(states)

# %%
# What happened: the unfiltered guidance would put all four aircraft on the centre at the same
# time; filtered, they circle around each other and the smallest distance stays above
# ``D_s = 5`` m.
path = np.array(path)
gaps = np.linalg.norm(path[:, :, None, [0, 1, 3]] - path[:, None, :, [0, 1, 3]], axis=-1)
closest = np.where(np.eye(4, dtype=bool), np.inf, gaps).min(axis=(1, 2))
print(f"closest approach: {closest.min():.2f} m (D_s = 5 m)")

fig, (ax_paths, ax_gap) = plt.subplots(1, 2, figsize=(10, 4.5))
for i in range(4):
    ax_paths.plot(path[:, i, 0], path[:, i, 1], lw=1)
ax_paths.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="paths")
ax_gap.plot(np.arange(len(closest)) * 0.005, closest)
ax_gap.axhline(5.0, color="k", ls="--", lw=0.8, label="D_s")
ax_gap.set(xlabel="t [s]", ylabel="closest distance [m]", yscale="log", title="separation")
ax_gap.legend()
fig.tight_layout()
