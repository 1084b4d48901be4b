"""
Why discrete time needs the product defaults
============================================

The paper's guarantee is for continuous time; safewing, like the authors' SCRIMMAGE code, holds
each command for ``dt = 5`` ms. In dense traffic two nearly parallel aircraft make the amplitude
``|X + iY|`` of ``h_turn`` pass through a kink, ``dh/dtheta`` jumps from step to step, and the
turn command flips between its bounds; each flip costs a little barrier that the
continuous-time condition never sees (``docs/discrete-time.md`` has the diagnosis). Scenario files
therefore default to a smoothed amplitude (``barrier.eps = "auto"``), a QP metric in units of
each actuator's range (``filter.weights = "range"``) and a clipped nominal
(``filter.clip_nominal = true``).

Here a small dense case (fifty aircraft on an 800 m circle, 1 degree of heading noise, 40 s: they
cross the centre at about 32 s) is flown twice: with the paper's settings and with the defaults. The full
stress suite is ``safewing stress --out DIR``.
"""

import matplotlib.pyplot as plt

import safewing as sw
from safewing.plots import closest_approach, plot_separation
from safewing.scenarios.build import PAPER_SETTINGS

dense = ["formation.radius=800", "formation.heading_noise_deg=1.0", "sim.duration=40"]
paper = list(PAPER_SETTINGS)  # the eps, metric, nominal clip and level-flight keys
defaults = ['barrier.eps="auto"', 'filter.weights="range"', "filter.clip_nominal=true"]
runs = {}
for label, settings in (("paper's settings", paper), ("product defaults", defaults)):
    scenario = sw.resolve(sw.load_scenario("circle-50", dense + settings))
    runs[label] = sw.simulate(scenario, record_every=10)
    summary = sw.summarize(runs[label])
    print(
        f"{label}: closest {summary['min_separation_m']:.3f} m, pairs below D_s "
        f"{summary['pairs_below_d_safe']}, filter-caused turn-rate flips "
        f"{summary['filter_bound_flips']['omega']} (eps = {scenario.barrier.eps:.1f} m^2)"
    )

# %%
# The closest distance in the fleet over time for both runs, and the turn command of the
# aircraft in the paper run's closest pair: with the paper's settings it swings between its
# bounds (+-0.227 rad/s) through the crossing.
_, first, _ = closest_approach(runs["paper's settings"])
fig, (ax_sep, ax_cmd) = plt.subplots(1, 2, figsize=(11, 4.5))
for label, result in runs.items():
    plot_separation(ax_sep, result, label=label)
    ax_cmd.plot(result.times[:-1], result.u_safe[:, first, 1], lw=0.8, label=label)
ax_cmd.set(xlabel="t [s]", ylabel=f"turn rate of aircraft {first} [rad/s]", title="commands (every 50 ms)")
ax_cmd.set_xlim(25.0, 40.0)
ax_cmd.legend()
fig.tight_layout()
