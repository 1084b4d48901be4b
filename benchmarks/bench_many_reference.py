"""Packed reference path of simulate_many against the same runs one by one.

Pair encounters (the robustness campaign's pair class) with 1 m position noise at dt = 0.005 s:
``--worlds`` of them packed, and ``--alone`` of them with ``safewing.simulate`` (the per-run
cost, extrapolated to ``--worlds``). Also checks that the packed results equal the alone ones.
``--boxes``: the dense campaign's 20-aircraft boxes (campaigns/robustness-dense.toml) instead.

    PYTHONPATH=src python benchmarks/bench_many_reference.py --worlds 1000 --duration 60 --alone 5
    PYTHONPATH=src python benchmarks/bench_many_reference.py --boxes --worlds 50 --duration 10 --alone 1
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import safewing as sw
from safewing.campaign.encounters import encounter
from safewing.campaign.spec import load_spec
from safewing.sim import simulate_many


def encounters(count: int, duration: float, noise: float, boxes: bool = False) -> list[sw.Scenario]:
    spec = load_spec("campaigns/robustness-dense.toml" if boxes else "campaigns/robustness.toml")
    pair_class = next(c for c in spec.classes if c.name == ("boxes" if boxes else "pairs"))
    point = spec.points()[0]
    frame = spec.frame(point)
    frame = dataclasses.replace(
        frame,
        sim=dataclasses.replace(frame.sim, duration=duration),
        sensing=dataclasses.replace(frame.sensing, position_noise_m=noise),
    )
    return [encounter(spec, pair_class, point, draw, frame)[0] for draw in range(count)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=200)
    parser.add_argument("--alone", type=int, default=5)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--noise", type=float, default=1.0)
    parser.add_argument("--boxes", action="store_true", help="the dense campaign's 20-aircraft boxes")
    args = parser.parse_args()
    batch = encounters(args.worlds, args.duration, args.noise, args.boxes)
    start = time.perf_counter()
    packed = simulate_many(batch, record_every=1000)
    packed_s = time.perf_counter() - start
    start = time.perf_counter()
    alone = [sw.simulate(s, record_every=1000) for s in batch[: args.alone]]
    alone_s = (time.perf_counter() - start) / max(1, args.alone)
    for a, b in zip(alone, packed, strict=False):  # only the first --alone were also flown alone
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.min_separation, b.min_separation)
    steps = batch[0].steps
    kind = f"{batch[0].count}-aircraft boxes" if args.boxes else "pair encounters"
    print(f"{args.worlds} {kind}, {steps} steps each, position noise {args.noise} m")
    print(f"packed: {packed_s:.1f} s ({1e3 * packed_s / steps:.2f} ms per step for all worlds)")
    print(f"alone:  {alone_s:.2f} s per run -> {alone_s * args.worlds:.0f} s for {args.worlds}")
    print(f"speed-up: {alone_s * args.worlds / packed_s:.1f}x (packed results equal the alone ones)")


if __name__ == "__main__":
    main()
