"""Cost of the JSBSim plant: aircraft x real-time factor on one core (plant 120 Hz, filter 20 Hz).

    PYTHONPATH=src python benchmarks/bench_jsbsim.py --aircraft 10 50 100 --seconds 10

A converging circle of N aircraft (radius grows with N), product defaults, flown once on the
kinematic model and once on JSBSim; the real-time factor is simulated seconds per wall second.
"""

from __future__ import annotations

import argparse
import time

import safewing
from safewing.scenarios import scenario_from_dict


def circle(count: int, seconds: float, model: str):
    return scenario_from_dict(
        {
            "vehicle": {"model": model},
            "sensing": {"range": 350.0},
            "sim": {"dt": 0.05, "duration": seconds},
            "formation": {"kind": "circle", "count": count, "radius": max(400.0, 12.0 * count), "altitude": 0.0},
        },
        f"circle-{count}",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--aircraft", type=int, nargs="+", default=[10, 100])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    print(f"{'N':>5} {'plant':>10} {'wall s':>8} {'x real time':>12}")
    for count in args.aircraft:
        for model in ("kinematic", "jsbsim"):
            scenario = circle(count, args.seconds, model)
            start = time.perf_counter()
            result = safewing.simulate(scenario)
            wall = time.perf_counter() - start
            print(f"{count:>5} {result.stats['engine']:>10} {wall:>8.2f} {args.seconds / wall:>12.2f}")


if __name__ == "__main__":
    main()
