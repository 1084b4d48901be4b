"""Peak memory of a large run against its duration: N = 1e5 aircraft, ``record_every = 200``.

The ``random-100`` built-in (random traffic) with N aircraft in a square at one aircraft per
0.36 km^2 (side ``600 sqrt(N)`` m, starts at least 400 m apart, so h >= 0 for any heading, as the
built-in), each flying to a random goal,
the scenario files' default filter (R = 350 m) on the compiled engine. Each run is its own
process; the script prints the resident set before the run (the interpreter, numpy, numba and
the scenario), its peak during the run (``ru_maxrss``), the result arrays' size and the
estimate of :func:`safewing.scenarios.estimate_run_size`. Memory independent of duration means
the peak does not grow with the number of steps beyond the recorded states (one every
``record_every`` steps) and the every-step series (minimum separation and barrier, 16 B a step).

Run from the repository root::

    python benchmarks/bench_memory.py
    python benchmarks/bench_memory.py --count 100000 --steps 200 800 --record-every 200
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

CHILD = r"""
import json, math, resource, sys, time
from safewing.scenarios import estimate_run_size, load_scenario
from safewing.sim import simulate
count, steps, every = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
side = 600.0 * math.sqrt(count)
simulate(load_scenario("circle-20", ["sim.duration=0.01"]))  # numba's cache load
scenario = load_scenario("random-100", [
    f"formation.count={count}", f"formation.size={side}",
    "formation.min_spacing=400.0", f"sim.duration={steps * 0.005}", "sim.dt=0.005",
])
def rss():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) * 1024
before = rss()
start = time.perf_counter()
result = simulate(scenario, record_every=every)
wall = time.perf_counter() - start
arrays = sum(getattr(result, name).nbytes for name in (
    "times", "states", "u_nominal", "u_safe", "status", "min_separation", "min_barrier", "neighbours",
    "sensed_pairs"))
print(json.dumps({"before": before, "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "arrays": arrays, "estimate": estimate_run_size(scenario, every).bytes, "wall": wall,
                  "engine": result.stats["engine"], "min_separation": float(result.min_separation.min())}))
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--steps", type=int, nargs="+", default=[200, 800])
    parser.add_argument("--record-every", type=int, default=200)
    args = parser.parse_args(argv)
    gib = 2.0**30
    print(f"N = {args.count}, record_every = {args.record_every}, dt = 0.005 s")
    print(
        f"{'steps':>6s} {'before GiB':>11s} {'peak GiB':>9s} {'arrays GiB':>11s} {'estimate GiB':>13s} {'wall s':>7s}"
    )
    for steps in args.steps:
        run = subprocess.run(
            [sys.executable, "-c", CHILD, str(args.count), str(steps), str(args.record_every)],
            capture_output=True, text=True,
        )  # fmt: skip
        if run.returncode:
            print(run.stderr, file=sys.stderr)
            return 1
        row = json.loads(run.stdout.strip().splitlines()[-1])
        print(
            f"{steps:6d} {row['before'] / gib:11.3f} {row['peak'] / gib:9.3f} {row['arrays'] / gib:11.3f} "
            f"{row['estimate'] / gib:13.3f} {row['wall']:7.1f}   ({row['engine']}, min separation "
            f"{row['min_separation']:.2f} m)",
            flush=True,
        )
    return 0 if math.isfinite(gib) else 1


if __name__ == "__main__":
    sys.exit(main())
