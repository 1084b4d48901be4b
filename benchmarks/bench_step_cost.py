"""Wall time of one simulation step against fleet size: the constants of the run-size estimate.

Circles of 20, 100 and 400 aircraft (the circle-20 built-in with ``formation.count`` changed,
radius 1500 m, so the aircraft are spread out and few pairs are sensed), 2 s of flight (400
steps), ``record_every = 50``, after a short warm-up run (numba's compile or cache load is
excluded). Prints us per step and per aircraft-step; ``safewing.scenarios.checks``'s
``SECONDS_PER_STEP`` and ``SECONDS_PER_AIRCRAFT_STEP`` were set from it.

Run: ``PYTHONPATH=src python benchmarks/bench_step_cost.py``.
"""

import time

from safewing.scenarios import load_scenario
from safewing.sim import simulate


def main() -> None:
    simulate(load_scenario("circle-20", ["sim.duration=0.05"]))  # warm-up: compile or load the cache
    for count in (20, 100, 400):
        scenario = load_scenario("circle-20", [f"formation.count={count}", "sim.duration=2"])
        start = time.perf_counter()
        simulate(scenario, record_every=50)
        elapsed = time.perf_counter() - start
        per_step = elapsed / scenario.steps
        print(
            f"N = {count:4d}: {scenario.steps} steps in {elapsed:.2f} s, {per_step * 1e6:.1f} us/step, "
            f"{per_step / count * 1e6:.2f} us/aircraft-step"
        )


if __name__ == "__main__":
    main()
