"""Throughput of the batched dual active-set QP solver against clarabel called per aircraft.

Each aircraft solves ``min 1/2 |u - u_hat|^2`` over the experiment's box (v in [15, 25] m/s,
|omega| <= 13 deg/s, |zeta| <= 3.9 m/s) with 0..max_rows barrier-shaped rows: random
directions with magnitudes a_v ~ 1, a_omega ~ 100, a_zeta ~ 1 (as L_g h of h_turn), and
right-hand sides that keep the evading input gamma = [16, 0.9 omega_max, 0] feasible, with
some rows tight at gamma. ``max|du|`` is the largest difference of the two solutions and the
KKT columns the largest KKT residual of each (see ``check_kkt``); on these problems the
difference is clarabel's own error (its residual equals it). Numba's first-call cost
(compilation, or loading the on-disk cache) is measured apart and excluded from the
throughput numbers.

Run from the repository root::

    python benchmarks/bench_qp.py                      # N = 20, 100, 1000
    python benchmarks/bench_qp.py --sizes 1000 10000 --repeats 20
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from _timing import best_time
from safewing.filters import qp, qp_reference

LO = np.array([15.0, -np.deg2rad(13.0), -3.9])
HI = np.array([25.0, np.deg2rad(13.0), 3.9])
GAMMA = np.array([LO[0] + 0.1 * (HI[0] - LO[0]), 0.9 * HI[1], 0.0])


def make_batch(rng: np.random.Generator, n_aircraft: int, max_rows: int):
    """Barrier-shaped QPs for ``n_aircraft`` aircraft (see the module docstring)."""
    counts = rng.integers(0, max_rows + 1, n_aircraft)
    row_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    n_rows = int(row_start[-1])
    A = rng.normal(size=(n_rows, 3)) * np.array([1.0, 100.0, 1.0])
    margin = np.abs(rng.normal(size=n_rows)) * rng.choice([0.0, 0.5, 2.0, 10.0], size=n_rows)
    b = A @ GAMMA - margin
    u_hat = np.column_stack(
        [
            rng.uniform(12.0, 28.0, n_aircraft),
            rng.normal(0.0, 0.3, n_aircraft),
            rng.normal(0.0, 3.0, n_aircraft),
        ]
    )
    return u_hat, A, b, row_start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 1000], help="fleet sizes N")
    parser.add_argument("--max-rows", type=int, default=8, help="rows per aircraft drawn from 0..max")
    parser.add_argument("--repeats", type=int, default=50, help="timed calls of solve_batch (best kept)")
    parser.add_argument("--reference-repeats", type=int, default=3, help="timed calls of solve_reference")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    warm = make_batch(rng, 4, args.max_rows)
    start = time.perf_counter()
    qp.solve_batch(warm[0], LO, HI, warm[1], warm[2], warm[3])
    first_call = time.perf_counter() - start
    stats = qp._solve_batch_kernel.stats
    # A fresh, uncached dispatcher of the kernel gives the compile time even on a cache hit.
    fresh = numba.njit(cache=False)(qp._solve_batch_kernel.py_func)
    n = warm[0].shape[0]
    outputs = (np.empty((n, 3)), np.empty(n, np.int8), np.zeros(len(warm[2]), np.bool_),
               np.zeros(len(warm[2])), np.zeros((n, 3), np.int8), np.zeros(n, np.int32))  # fmt: skip
    start = time.perf_counter()
    fresh(warm[0], LO, HI, warm[1], warm[2], warm[3], 1e-9, -1, *outputs)
    compile_time = time.perf_counter() - start

    print(f"numba {numba.__version__}, numpy {np.__version__}; rows per aircraft 0..{args.max_rows}")
    print(f"first call of solve_batch: {first_call * 1e3:.1f} ms "
          f"(cache hits {sum(stats.cache_hits.values())}, misses {sum(stats.cache_misses.values())}); "
          f"kernel compile without cache: {compile_time:.2f} s")  # fmt: skip
    header = (f"{'N':>6} {'rows':>6} {'batch ms':>9} {'batch QP/s':>11} {'us/QP':>6} "
              f"{'clarabel ms':>11} {'clar QP/s':>9} {'speedup':>8} {'max|du|':>8} {'KKT batch':>9} "
              f"{'KKT clar':>8}  statuses (batch)")  # fmt: skip
    print(header)
    print("-" * len(header))
    for n_aircraft in args.sizes:
        u_hat, A, b, row_start = make_batch(rng, n_aircraft, args.max_rows)
        sol = qp.solve_batch(u_hat, LO, HI, A, b, row_start)
        t_batch = best_time(lambda: qp.solve_batch(u_hat, LO, HI, A, b, row_start), args.repeats)
        ref = qp_reference.solve_reference(u_hat, LO, HI, A, b, row_start)
        t_ref = best_time(lambda: qp_reference.solve_reference(u_hat, LO, HI, A, b, row_start), args.reference_repeats)
        solved = sol.status <= qp.OPTIMAL
        du = np.abs(sol.u[solved] - ref.u[solved]).max(initial=0.0)
        kkt_batch = np.max(qp_reference.check_kkt(u_hat, LO, HI, A, b, row_start, sol)[solved], initial=0.0)
        kkt_ref = np.max(qp_reference.check_kkt(u_hat, LO, HI, A, b, row_start, ref)[solved], initial=0.0)
        counts = " ".join(f"{name[:5]}={count}" for name, count in sol.status_counts().items() if count)
        print(f"{n_aircraft:>6} {len(b):>6} {t_batch * 1e3:>9.3f} {n_aircraft / t_batch:>11.0f} "
              f"{t_batch / n_aircraft * 1e6:>6.2f} {t_ref * 1e3:>11.1f} {n_aircraft / t_ref:>9.0f} "
              f"{t_ref / t_batch:>8.0f} {du:>8.1e} {kkt_batch:>9.1e} {kkt_ref:>8.1e}  {counts}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
