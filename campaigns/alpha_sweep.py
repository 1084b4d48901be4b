"""The class-K sweep of docs/real-aircraft.md: alpha (the cubic and linear gains f / tau) x the
lag tau, on the kinematic model behind vehicle.autopilot_lag_s and on the JSBSim plant.

Head-on pairs at 800 m (lateral offsets 0 and 5 m) and converging circles of 8 and 10 aircraft
on 500 m, R = 350 m, a 20 Hz filter, product defaults otherwise. One line per run: plant, tau,
alpha, encounter, minimum separation (m), infeasible and recovery aircraft-steps, arrived.

Run: nice python campaigns/alpha_sweep.py kinematic   (about 10 minutes on one core)
     nice python campaigns/alpha_sweep.py jsbsim      (about 25 minutes; needs safewing[jsbsim])
"""

from __future__ import annotations

import sys

import safewing
from safewing.metrics import summarize
from safewing.scenarios import scenario_from_dict


def scenario(model: str, extra: dict, geometry: str) -> safewing.Scenario:
    data: dict = {"vehicle": {"model": model}, "sensing": {"range": 350.0}, "sim": {"dt": 0.05}}
    if geometry.startswith("head-on"):
        offset = 5.0 if geometry.endswith("5") else 0.0
        data["sim"]["duration"] = 60.0
        data["aircraft"] = [
            {"position": [-400.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [400.0, offset, 0.0]},
            {"position": [400.0, offset, 0.0], "heading_deg": 180.0, "goal": [-400.0, 0.0, 0.0]},
        ]
    else:
        data["sim"]["duration"] = 80.0
        data["formation"] = {"kind": "circle", "count": int(geometry.split("-")[1]), "radius": 500.0}
    for section, values in extra.items():
        data.setdefault(section, {}).update(values)
    return scenario_from_dict(data, geometry)


def alphas(tau: float, factors):
    yield "cubic 0.1", {"kind": "cubic", "gain": 0.1}
    for factor in factors:
        yield f"linear {factor}/tau", {"kind": "linear", "gain": factor / tau}


def main(plant: str) -> None:
    if plant == "kinematic":
        runs = [
            (tau, label, alpha, geometry, {"vehicle": {"autopilot_lag_s": tau}, "alpha": alpha})
            for tau in (0.3, 0.7, 1.0)
            for label, alpha in alphas(tau, (0.25, 0.5, 1.0, 2.0))
            for geometry in ("head-on-0", "head-on-5", "circle-8", "circle-10")
        ]
    else:  # the class-K rule assumes 0.7 s on the JSBSim plant
        runs = [
            (0.7, label, alpha, geometry, {"alpha": alpha})
            for label, alpha in alphas(0.7, (0.25, 0.5, 1.0))
            for geometry in ("head-on-0", "circle-8", "circle-10")
        ]
    for tau, label, _, geometry, extra in runs:
        summary = summarize(safewing.simulate(scenario(plant, extra, geometry)))
        print(
            f"{plant} | tau {tau} | {label} | {geometry} | {summary['min_separation_m']:.2f} | "
            f"{summary['infeasible_steps']} | {summary['recovery_steps']} | {summary['arrived_fraction']:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "kinematic")
