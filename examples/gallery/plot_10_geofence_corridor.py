"""
Flying a corridor between two keep-out zones
============================================

The built-in ``corridor`` (``safewing run corridor``) has two keep-out circles with a 400 m
gap inside a keep-in area (``[[geofence]]`` tables, docs/geofences.md), and four aircraft
entering from each end. An aircraft's barrier for a static region keeps its *evading circle*
(the left turn of radius 78.4 m that the pair barrier shares) clear of the region. An aircraft
whose circle lies towards the nearer zone cannot fly straight through the gap, so the filter,
which takes the pair rows and every region's rows in one QP, moves it.

The run below uses a 20 ms step instead of the product's 5 ms to keep the docs build short;
``safewing run corridor`` flies the built-in as it is.
"""

import matplotlib.pyplot as plt
import numpy as np

import safewing as sw
from safewing.metrics import summarize
from safewing.plots import plot_paths

scenario = sw.load_scenario("corridor", ["sim.dt=0.02"])
result = sw.simulate(scenario)
summary = summarize(result)

# %%
# The paths with the regions (keep-in outlined, keep-out filled, each named at its top), and
# the smallest clearance to a region over time: it stays >= 0 (``geofence_violations`` counts
# the aircraft-steps inside a zone or outside the area).
fig, (ax_paths, ax_clear) = plt.subplots(1, 2, figsize=(11, 4.8))
plot_paths(ax_paths, result)
regions = [item.region for item in scenario.geofences]
states = result.states
clearance = np.min([region.clearance(states[..., [0, 1, 3]]) for region in regions], axis=(0, 2))
ax_clear.plot(result.times, clearance)
ax_clear.axhline(0.0, color="tab:red", ls=":", label="boundary")
ax_clear.set_xlabel("t [s]")
ax_clear.set_ylabel("smallest clearance to a region [m]")
ax_clear.legend()
fig.tight_layout()

print(
    f"geofence violations: {summary['geofence_violations']}, closest to a region: "
    f"{summary['min_geofence_distance_m']:.2f} m, closest pair: {summary['min_separation_m']:.1f} m, "
    f"on time: {summary['on_time_fraction']}"
)
