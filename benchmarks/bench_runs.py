"""Whole-run throughput: aircraft-steps per second of `simulate` for 2, 20, 200 and 1000 aircraft.

A script, not a test: ``python benchmarks/bench_runs.py [--duration S]``. Each case runs the
decentralised filter with h~ (R = 350 m) at dt = 0.005 s; the first call (numba cache load) is
excluded by a short warm-up run.
"""

from __future__ import annotations

import argparse

from safewing.scenarios import load_scenario
from safewing.sim import simulate

CASES = [
    ("2 aircraft, head-on", "head-on", []),
    ("20 aircraft, circle", "circle-20", []),
    ("200 aircraft, circle r=1500 m", "circle-200", ["formation.radius=1500"]),
    (
        "1000 aircraft, random 15 km box",
        "random-100",
        ["formation.count=1000", "formation.size=15000", "formation.min_spacing=330"],
    ),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds per case")
    args = parser.parse_args()
    simulate(load_scenario("head-on", ["sim.duration=0.05"]))  # warm-up (numba)
    print(f"{'case':34s} {'steps':>7s} {'wall s':>8s} {'aircraft-steps/s':>17s} {'mean neighbours':>16s}")
    for label, source, overrides in CASES:
        scenario = load_scenario(source, overrides + [f"sim.duration={args.duration}"])
        result = simulate(scenario, record_every=100)
        steps, count = result.status.shape
        rate = steps * count / result.wall_time_s
        print(f"{label:34s} {steps:7d} {result.wall_time_s:8.2f} {rate:17.0f} {result.neighbours.mean():16.2f}")


if __name__ == "__main__":
    main()
