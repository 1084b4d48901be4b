"""Cost of the JSBSim plant: aircraft x real-time factor on one core (plant 120 Hz, filter 20 Hz).

    PYTHONPATH=src taskset -c 0 nice python benchmarks/bench_jsbsim.py --aircraft 10 100 --seconds 10

A converging circle of N aircraft (radius grows with N), product defaults, flown once on the
kinematic model and once on JSBSim; the real-time factor is simulated seconds per second of the
whole ``simulate`` and of its steps alone (less the fleet's setup: loading, trimming and
starting N JSBSim instances, timed on its own), in wall time and in the process's CPU time (on a
shared machine the wall time counts the other processes' turns on the core; the CPU time is
what the run costs a core of its own). The floor, measured in the same process so that the
ratio holds on a loaded machine: ``fdm.run()`` alone for the N aircraft (no autopilot), and with
the autopilot in JSBSim's flight controls (no Python between the plant steps), in the order the
plant runs them (one aircraft's plant steps of a filter step in a row) and, for comparison,
plant step by plant step across the fleet, in CPU microseconds per call.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import safewing
from safewing.plants import JSBSimConfig
from safewing.scenarios import scenario_from_dict

RATE_HZ, DT = 120.0, 0.05


def circle(count: int, seconds: float, model: str):
    return scenario_from_dict(
        {
            "vehicle": {"model": model},
            "sensing": {"range": 350.0},
            "sim": {"dt": DT, "duration": seconds},
            "formation": {"kind": "circle", "count": count, "radius": max(400.0, 12.0 * count), "altitude": 0.0},
        },
        f"circle-{count}",
    )


def fleet(count: int, autopilot: str):
    from safewing.plants.jsbsim import Fleet

    angle = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    radius = max(400.0, 12.0 * count)
    states = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), angle + np.pi, np.zeros(count)])
    return Fleet(JSBSimConfig(rate_hz=RATE_HZ), states, np.full(count, 20.0), (15.0, 25.0), autopilot=autopilot)


def floor(plant, seconds: float) -> tuple[float, float]:
    """CPU microseconds per ``fdm.run()``: (each aircraft's plant steps of a filter step in a
    row, plant step by plant step across the fleet)."""
    runs = [fdm.run for fdm in plant.fdms]
    substeps, filter_steps = round(RATE_HZ * DT), max(1, round(seconds / DT))
    start = time.process_time()
    for _ in range(filter_steps):
        for run in runs:
            for _ in range(substeps):
                run()
    in_a_row = time.process_time() - start
    start = time.process_time()
    for _ in range(filter_steps):
        for _ in range(substeps):
            for run in runs:
                run()
    across = time.process_time() - start
    calls = filter_steps * substeps * len(runs)
    return 1e6 * in_a_row / calls, 1e6 * across / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--aircraft", type=int, nargs="+", default=[10, 100])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--floor-seconds", type=float, default=2.0, help="simulated seconds of the floor")
    args = parser.parse_args()
    print("x rt: simulated seconds per second of the whole simulate; steps: of its steps (less the setup)")
    print(
        f"{'N':>5} {'plant':>10}   {'wall s':>7} {'setup':>6} {'x rt':>6} {'steps':>6}   {'CPU s':>7} {'setup':>6}",
        end="",
    )
    print(f" {'x rt':>6} {'steps':>6}")
    floors = []
    for count in args.aircraft:
        for model in ("kinematic", "jsbsim"):
            scenario = circle(count, args.seconds, model)
            setup = setup_cpu = 0.0
            if model == "jsbsim":
                start, start_cpu = time.perf_counter(), time.process_time()
                fleet(count, "auto")
                setup, setup_cpu = time.perf_counter() - start, time.process_time() - start_cpu
            start, start_cpu = time.perf_counter(), time.process_time()
            result = safewing.simulate(scenario)
            wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
            print(
                f"{count:>5} {result.stats['engine']:>10}   {wall:>7.2f} {setup:>6.2f} {args.seconds / wall:>6.2f}"
                f" {args.seconds / max(wall - setup, 1e-9):>6.2f}   {cpu:>7.2f} {setup_cpu:>6.2f}"
                f" {args.seconds / cpu:>6.2f} {args.seconds / max(cpu - setup_cpu, 1e-9):>6.2f}"
            )
        alone = floor(fleet(count, "python"), args.floor_seconds)  # the autopilot's channels off
        engaged = floor(fleet(count, "jsbsim"), args.floor_seconds)
        floors.append((count, alone, engaged))
    print("\nfloor: CPU microseconds per fdm.run() and the x real time it allows at 120 Hz")
    print(f"{'N':>5} {'autopilot':>10} {'in a row':>9} {'x rt':>6} {'across':>9} {'x rt':>6}")
    for count, alone, engaged in floors:
        for name, (row, across) in (("none", alone), ("in JSBSim", engaged)):
            rt_row, rt_across = 1e6 / (RATE_HZ * count * row), 1e6 / (RATE_HZ * count * across)
            print(f"{count:>5} {name:>10} {row:>9.1f} {rt_row:>6.2f} {across:>9.1f} {rt_across:>6.2f}")


if __name__ == "__main__":
    main()
