"""
Identifying an aircraft: dead time, lag and the settings they call for
======================================================================

safewing's barrier is proved for a model in which a command acts at once; a real aircraft turns
through bank and slows down through drag, behind an autopilot. ``safewing identify SCENARIO
--out DIR`` flies one aircraft of the scenario on its own plant, unfiltered, through turn-rate,
speed and climb-rate steps and reversals, and measures each response: the dead time and the
equivalent first-order lag (a first-order-plus-dead-time fit through the 10 % and 63 %
crossings), the overshoot and the limits reached. It writes ``identify.json``, a ready
``[vehicle]`` and ``[alpha]`` block (``vehicle.toml``: ``autopilot_lag_s`` and a linear class-K
function of gain ``0.5 / lag``) and one figure per channel.

Here: the package's UAV on JSBSim (``[vehicle] model = "jsbsim"``, the extra
``safewing[jsbsim]``; without it, the kinematic model with a 0.7 s lag stands in), and then the
kinematic model with the lag it recommends, side by side.
"""

import importlib.util

import matplotlib.pyplot as plt
import numpy as np

from safewing.experiments import identify
from safewing.scenarios import load_scenario

# %%
# The package's UAV behind its autopilot, at the plant rate (120 Hz). About 30 s of JSBSim.
if importlib.util.find_spec("jsbsim") is not None:
    aircraft = identify(load_scenario("head-on", ['vehicle.model="jsbsim"']))
else:
    aircraft = identify(load_scenario("head-on", ["vehicle.autopilot_lag_s=0.7", "sim.dt=0.01"]))
for r in aircraft.responses:
    print(f"{r.channel:10s} {r.kind:8s} dead time {r.dead_time_s:.3f} s, lag {r.lag_s:.3f} s, "
          f"overshoot {100 * r.overshoot:4.1f} %")  # fmt: skip
print(aircraft.vehicle_toml())

# %%
# The kinematic model with the recommended ``vehicle.autopilot_lag_s`` (a first-order lag on
# every channel, :class:`safewing.dynamics.FirstOrderLag`) matches the turn, which the barrier's
# evading manoeuvre is made of; it is faster than the drag-limited slow-down (the comment line
# of ``vehicle.toml`` names each channel's lag for per-channel settings).
lag = aircraft.autopilot_lag_s
model = identify(load_scenario("head-on", [f"vehicle.autopilot_lag_s={lag}", "sim.dt=0.01"]))
fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
for ax, (channel, kind, scale, unit) in zip(
    axes,
    [("turn_rate", "step", np.degrees(1.0), "deg/s"), ("speed", "up", 1.0, "m/s"), ("speed", "down", 1.0, "m/s")],
    strict=True,
):
    for found, label in ((aircraft, aircraft.plant["model"]), (model, f"kinematic, lag {lag:g} s")):
        r = found.response(channel, kind)
        ax.plot(r.times, r.values * scale, label=f"{label}: lag {r.lag_s:.2f} s")
    command = np.where(r.times < 0.0, r.command_from, r.command_to) * scale
    ax.plot(r.times, command, color="0.5", ls="--", lw=0.8, label="command")
    ax.set_xlabel("time from the step [s]")
    ax.set_ylabel(f"{channel.replace('_', ' ')} [{unit}]")
    ax.set_title(f"{channel.replace('_', ' ')} {kind}", fontsize=9)
    ax.legend(fontsize=7)
