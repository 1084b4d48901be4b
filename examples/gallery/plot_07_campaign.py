"""
A small Monte Carlo campaign and its report
===========================================

A safety claim is a rate over an encounter set, with a confidence interval, compared with
flying without avoidance. A campaign file names encounter classes (here random pair
encounters: crossing angle, miss distance and time to the closest point drawn per encounter),
the number of draws and an unfiltered twin for every draw. The ledger (SQLite) keeps every
finished job, so an interrupted campaign resumes where it stopped; the report gives the rate
of losses of separation with its 95 % Wilson interval and the risk ratio against the twins.
"""

import tempfile
import tomllib
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from safewing.campaign.driver import run_campaign
from safewing.campaign.ledger import LEDGER_NAME, read_rows
from safewing.campaign.report import write_report
from safewing.campaign.spec import spec_from_dict

# %%
# Twelve short pair encounters (20 s, 80 m apart at most when they meet), each flown with the
# filter and without it. ``executor="serial"`` runs them here; a process pool or a Dask cluster
# runs the same jobs (``safewing campaign run SPEC --executor dask``).
spec = spec_from_dict(
    tomllib.loads(
        """
name = "gallery-pairs"
seed = 7
draws = 12
baseline = true

[base]
sim = { duration = 20.0 }
sensing.range = 350.0

[[classes]]
name = "pairs"
generator = "pair"
crossing_angle_deg = { uniform = [30.0, 180.0] }
miss_distance = { uniform = [-20.0, 20.0] }
time_to_cpa = 12.0
out_of_range = false
"""
    )
)
folder = Path(tempfile.mkdtemp()) / "campaign"
outcome = run_campaign(spec, folder, executor="serial")
print(f"{outcome.ran} jobs run, {outcome.failed} failed")

# %%
# Every row of the ledger: the filtered encounters keep D_s; many of their twins do not.
_, rows = read_rows(folder / LEDGER_NAME)
filtered = np.array([r["min_separation_m"] for r in rows if r["filtered"]])
twins = np.array([r["min_separation_m"] for r in rows if not r["filtered"]])
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.plot(np.sort(filtered), np.linspace(0, 1, len(filtered)), label="with the filter")
ax.plot(np.sort(twins), np.linspace(0, 1, len(twins)), label="unfiltered twins")
ax.axvline(5.0, color="red", ls="--", lw=0.8, label="D_s")
ax.set_xscale("log")
ax.set_xlabel("minimum separation [m]")
ax.set_ylabel("fraction of encounters")
ax.legend()
print(f"filtered: min {filtered.min():.2f} m; twins below D_s: {(twins < 5.0).sum()} of {len(twins)}")

# %%
# The report (``safewing campaign report DIR``) writes the rates, intervals and worst draws.
report = write_report(folder)
print("\n".join(report.read_text().splitlines()[:12]))
