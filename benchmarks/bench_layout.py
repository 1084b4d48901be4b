"""What the aircraft's id order costs the compiled engine: ids in random order against ids in cell order.

The engine's API is in id order: the kernel sorts the aircraft by cell inside every step (its
layout), reads the inputs by id and writes the outputs by id. The same fleet is stepped with
its ids spread at random over the airspace (as in ``bench_engine.py``'s fleets and in most
scenarios) and with the ids in cell order (the same states, the rows permuted), engine only,
fixed commands, one thread, in one process; the physics is the same (the pair orientation
follows the ids, so the bits differ).

Measured (docs in the engine issue's note): ids in cell order are 1.3-1.45x faster at 1e5 and
about 1.1x at 1e3. Reading the inputs in the previous step's cell order inside the kernel (the
reads and writes by id made sequential, the ids kept for every order-dependent choice: same
bits) recovered only 4-6% at 1e5 and lost 7% at 1e4, so it is not in the engine: what random
ids cost is elsewhere (the cache behaviour of the whole step), and a simulation that keeps its
own arrays in cell order would be the next thing to measure.

    python benchmarks/bench_layout.py
    python benchmarks/bench_layout.py --sizes 1000 100000 --seconds 2
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_engine import DT, RANGE, make_filter, make_fleet
from safewing.engine import CompiledEngine


def rate(engine: CompiledEngine, states: np.ndarray, seconds: float) -> float:
    """Aircraft-steps per second of ``engine.step`` on fixed states and commands."""
    u_hat = np.tile([20.0, 0.0, 0.0], (len(states), 1))
    engine.step(states, u_hat, DT)  # compile / warm
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        engine.step(states, u_hat, DT)
        steps += 1
    return len(states) * steps / (time.perf_counter() - start)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--seconds", type=float, default=2.0, help="per measurement")
    args = parser.parse_args(argv)
    engine = CompiledEngine.from_filter(make_filter(), threads=1)
    rng = np.random.default_rng(1)
    print(f"load average {os.getloadavg()[0]:.2f}; M aircraft-steps/s, engine only, one thread")
    print(f"{'N':>7} | {'random ids':>10} | {'cell-ordered ids':>16} | ratio")
    for count in args.sizes:
        states, _ = make_fleet(rng, count)
        cell = np.floor(states[:, :2] / (RANGE * 1.25)).astype(np.int64)
        ordered = states[np.lexsort((cell[:, 1], cell[:, 0]))]
        plain, sorted_rate = rate(engine, states, args.seconds), rate(engine, ordered, args.seconds)
        print(f"{count:7d} | {plain / 1e6:10.3f} | {sorted_rate / 1e6:16.3f} | {sorted_rate / plain:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
