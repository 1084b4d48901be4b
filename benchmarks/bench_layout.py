"""What the aircraft's id order costs the compiled engine: ids in random order against ids in cell order.

The engine's API is in id order: the kernel sorts the aircraft by cell inside every step (its
layout), reads the inputs by id and writes the outputs by id. When the ids are spread at random
over the airspace (as in ``bench_engine.py``'s fleets and in most scenarios), each of those
reads and writes is a cache miss once the fleet's arrays leave the L2 cache; when the ids
already follow the cells, they are sequential. The same fleet is stepped both ways (the same
states, the rows permuted), engine only, fixed commands, one thread, in one process; the
results are the same physics (the pair orientation follows the ids, so the bits differ).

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
