"""
What sensing range do I need?
=============================

The paper's guarantee holds only when every pair whose barrier is below ``xi`` is sensed
(Theorem 3). For ``h_turn`` that is a bound on the range (paper eq. 14):
``R > R_min = 2 r_1 + 2 r_2 + sqrt(D_s^2 + 4 delta)``, where ``r = v / omega`` is the radius of
the evading turn. The turn is flown at ``v = v_min + m (v_max - v_min)`` and
``omega = (1 - m) omega_max`` (margin ``m = 0.1``), so a slower, tighter-turning aircraft needs
less range. This example is pure barrier mathematics (no simulation): it asks
:meth:`safewing.TurnBarrier.min_sensing_range` across designs and marks the paper's aircraft
(15-25 m/s, 13 deg/s, ``D_s = 5`` m: 318.4168 m).
"""

import math

import matplotlib.pyplot as plt
import numpy as np

import safewing as sw


def r_min(v_min, v_max, turn_rate_deg, d_safe=5.0):
    """Minimum sensing range (m) of the sensor-compatible h_turn for one design."""
    limits = sw.FixedWingLimits(v_min=v_min, v_max=v_max, omega_max=math.radians(turn_rate_deg), zeta_max=3.9)
    return sw.TurnBarrier(limits, d_safe=d_safe).min_sensing_range()


paper = r_min(15.0, 25.0, 13.0)
print(f"the paper's aircraft: R_min = {paper:.4f} m")

# %%
# Range against the maximum turn rate, for a few speed bands; the right panel varies the safe
# distance ``D_s`` at the paper's speed band and turn rate (it enters only under the root).
rates = np.linspace(6.0, 30.0, 97)
bands = [(10.0, 18.0), (15.0, 25.0), (20.0, 35.0), (30.0, 50.0)]
fig, (ax_rate, ax_ds) = plt.subplots(1, 2, figsize=(10, 4.5))
for v_lo, v_hi in bands:
    ax_rate.plot(rates, [r_min(v_lo, v_hi, w) for w in rates], label=f"{v_lo:.0f}-{v_hi:.0f} m/s")
ax_rate.plot(13.0, paper, "k*", ms=12, label=f"paper: {paper:.1f} m")
ax_rate.set(xlabel="maximum turn rate [deg/s]", ylabel="R_min [m]", yscale="log", title="R_min vs turn rate")
ax_rate.legend()

d_safe = np.linspace(1.0, 100.0, 100)
ax_ds.plot(d_safe, [r_min(15.0, 25.0, 13.0, d) for d in d_safe], label="15-25 m/s, 13 deg/s")
ax_ds.plot(5.0, paper, "k*", ms=12, label="paper")
ax_ds.set(xlabel="safe distance D_s [m]", ylabel="R_min [m]", title="R_min vs D_s")
ax_ds.legend()
fig.tight_layout()

# %%
# Reading the figure: the four turning-circle radii dominate. Halving the speed band or doubling
# the turn rate roughly halves the range a fleet needs; ``D_s`` adds only itself. A sensor
# shorter than ``R_min`` is refused (:class:`safewing.SensingRangeError`):
try:
    sw.SensorCompatible(sw.TurnBarrier(sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)), sensing_range=300.0)
except sw.SensingRangeError as error:
    print(error)
