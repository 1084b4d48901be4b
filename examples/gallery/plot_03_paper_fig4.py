"""
The paper's Fig. 4: closest approach against sensing range
==========================================================

Two aircraft fly head-on, 400 m apart, each towards the other's start, with the
sensor-compatible ``h_turn`` and a sensor of range ``R``. The paper (Fig. 4) swept 25 ranges
just above ``R_min``: the closer ``R`` is to ``R_min`` the later the aircraft see each other and
the closer they pass, but never below ``D_s = 5`` m. Here four of those ranges are flown with
the ``head-on`` built-in (the paper's settings) and set against the paper's numbers
(``safewing reproduce sensing-sweep`` flies all 25).
"""

import matplotlib.pyplot as plt

import safewing as sw
from safewing.experiments.paper import PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION

picked = [0, 3, 8, 24]  # indices into the paper's 25 ranges
ranges, ours, theirs = [], [], []
for k in picked:
    scenario = sw.load_scenario("head-on", [f"sensing.range={PAPER_SWEEP_RANGES[k]!r}", "sim.duration=14"])
    result = sw.simulate(sw.resolve(scenario), record_every=100)
    ranges.append(PAPER_SWEEP_RANGES[k])
    ours.append(float(result.min_separation.min()))
    theirs.append(PAPER_SWEEP_SEPARATION[k])
    print(f"R = {ranges[-1]:8.4f} m: closest {ours[-1]:.4f} m (paper {theirs[-1]:.4f} m)")

# %%
# The figure: ours as dots on the paper's curve, with ``R_min`` (paper eq. 14) and ``D_s``.
r_min = sw.TurnBarrier(sw.load_scenario("head-on").vehicle, d_safe=5.0).min_sensing_range()
fig, ax = plt.subplots(figsize=(6.5, 4.5))
ax.plot(PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION, "-", color="0.6", label="paper (Fig. 4)")
ax.plot(ranges, ours, "o", label="safewing")
ax.axvline(r_min, color="g", ls="--", lw=1, label=f"R_min = {r_min:.2f} m")
ax.axhline(5.0, color="k", ls=":", lw=1, label="D_s")
ax.set(xlabel="sensing range R [m]", ylabel="minimum distance [m]", title="head-on encounter")
ax.legend()
fig.tight_layout()
