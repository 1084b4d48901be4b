"""Throughput of the decentralised SafetyFilter, against clarabel on the same rows.

Fleets of N aircraft with the paper's settings (v in [15, 25] m/s, omega_max = 13 deg/s,
zeta_max = 3.9 m/s, h~ of h_turn with R = 350 m, beta = 0.5, alpha = 0.1 h^3) spread uniformly
over a square of side ``sqrt(N pi R^2 / density)`` (``--density 4``: about 4 neighbours in range
away from the edges, fewer near them), random headings, altitudes within +-20 m, and nominal
commands like the point controller's: ``v = 25`` m/s, ``omega`` uniform in +-0.3 rad/s (outside
the box beyond 0.227), ``zeta = 0``.

Columns:

* ``filter``: ``SafetyFilter.__call__`` (decentralised), best of ``--repeats`` calls after a
  warm-up call (numba's first call, compilation or cache load, is excluded);
* the split of one call into its stages, timed separately on the same inputs: ``sensing``
  (``sensed_pairs``, KD-tree), ``terms`` (``pair_terms``: barrier values, gradients, Lie
  derivatives, alpha), ``rows`` (``split_rows``), ``QP`` (``solve_batch``) and ``other``
  (validation, the shared-manoeuvre check, statuses: the call minus the four stages);
* ``clarabel``: the same packed rows through ``solve_reference`` (a general solver called once
  per aircraft), best of ``--reference-repeats``;
* throughput in aircraft-QPs per second (N / time) for the whole filter, for its QP stage alone
  and for clarabel, the largest difference of the two QP answers and the largest KKT residual
  (``check_kkt``) of each (clarabel's residual equals the difference: it is clarabel's error,
  largest when ``u_hat`` sits exactly on the box face ``v = v_max``).

Run from the repository root::

    python benchmarks/bench_filter.py                       # N = 20, 100, 1000
    python benchmarks/bench_filter.py --sizes 100 1000 10000 --repeats 50
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import safewing as sw
from _timing import best_time
from safewing.filters import qp, qp_reference
from safewing.filters.rows import pair_terms, split_rows
from safewing.sensing import sensed_pairs

LIMITS = sw.FixedWingLimits(v_min=15.0, v_max=25.0, omega_max=math.radians(13.0), zeta_max=3.9)
RANGE = 350.0


def make_fleet(rng: np.random.Generator, n_aircraft: int, density: float):
    """States (N, 4) and point-controller-like nominal commands (N, 3)."""
    side = math.sqrt(n_aircraft * math.pi * RANGE**2 / density)
    states = np.column_stack([
        rng.uniform(0.0, side, (n_aircraft, 2)),
        rng.uniform(-math.pi, math.pi, n_aircraft),
        rng.uniform(-20.0, 20.0, n_aircraft),
    ])  # fmt: skip
    u_hat = np.column_stack([
        np.full(n_aircraft, 25.0), rng.uniform(-0.3, 0.3, n_aircraft), np.zeros(n_aircraft)
    ])  # fmt: skip
    return states, u_hat, side


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 1000], help="fleet sizes N")
    parser.add_argument("--density", type=float, default=4.0,
                        help="mean neighbours within R away from the edges (sets the box side)")  # fmt: skip
    parser.add_argument("--repeats", type=int, default=30, help="timed filter calls (best kept)")
    parser.add_argument("--reference-repeats", type=int, default=3, help="timed solve_reference calls")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if min(args.sizes) < 2 or args.density <= 0 or min(args.repeats, args.reference_repeats) < 1:
        parser.error("expected sizes >= 2, density > 0 and repeats >= 1")

    barrier = sw.SensorCompatible(sw.TurnBarrier(LIMITS), sensing_range=RANGE, beta=0.5)
    alpha = sw.Cubic(0.1)
    filt = sw.SafetyFilter(barrier, alpha=alpha, limits=LIMITS, mode="decentralized")
    lo, hi = LIMITS.lower, LIMITS.upper
    rng = np.random.default_rng(args.seed)

    warm_states, warm_u_hat, _ = make_fleet(rng, 8, args.density)
    start = time.perf_counter()
    filt(warm_states, warm_u_hat)
    first_call = time.perf_counter() - start
    print(f"numpy {np.__version__}; R = {RANGE:g} m, density {args.density:g}, seed {args.seed}; "
          f"first (warm-up) filter call {first_call * 1e3:.1f} ms, excluded")  # fmt: skip

    header = (
        f"{'N':>5} {'side km':>7} {'nbrs':>5} {'rows':>5} | {'filter ms':>9} {'filter QP/s':>11} | "
        f"{'sense':>6} {'terms':>6} {'rows':>6} {'QP':>6} {'other':>6} ms | {'QP-only QP/s':>12} | "
        f"{'clarabel ms':>11} {'clar QP/s':>9} {'vs call':>7} {'vs QP':>6} | "
        f"{'max|du|':>7} {'KKT QP':>7} {'KKT clar':>8}  statuses"
    )
    print(header)
    print("-" * len(header))
    for n_aircraft in args.sizes:
        states, u_hat, side = make_fleet(rng, n_aircraft, args.density)
        out = filt(states, u_hat)  # warm-up for this size
        t_filter = best_time(lambda: filt(states, u_hat), args.repeats)

        pairs = sensed_pairs(states, RANGE)
        terms = pair_terms(barrier, alpha, states, pairs)
        rows = split_rows(terms, n_aircraft)
        t_sense = best_time(lambda: sensed_pairs(states, RANGE), args.repeats)
        t_terms = best_time(lambda: pair_terms(barrier, alpha, states, pairs), args.repeats)
        t_rows = best_time(lambda: split_rows(terms, n_aircraft), args.repeats)
        solve = lambda: qp.solve_batch(u_hat, lo, hi, rows.A, rows.b, rows.row_start)  # noqa: E731
        sol = solve()
        t_qp = best_time(solve, args.repeats)
        t_other = max(t_filter - (t_sense + t_terms + t_rows + t_qp), 0.0)

        reference = lambda: qp_reference.solve_reference(u_hat, lo, hi, rows.A, rows.b, rows.row_start)  # noqa: E731
        ref = reference()
        t_ref = best_time(reference, args.reference_repeats)
        solved = (sol.status <= qp.OPTIMAL) & (ref.status <= qp.OPTIMAL)
        du = float(np.max(np.abs(sol.u[solved] - ref.u[solved]), initial=0.0))
        kkt = qp_reference.check_kkt(u_hat, lo, hi, rows.A, rows.b, rows.row_start, sol)
        ref_kkt = qp_reference.check_kkt(u_hat, lo, hi, rows.A, rows.b, rows.row_start, ref)
        kkt, ref_kkt = (float(np.max(k[solved], initial=0.0)) for k in (kkt, ref_kkt))

        neighbours = 2.0 * len(pairs) / n_aircraft
        counts = " ".join(f"{name[:5]}={count}" for name, count in out.counts().items() if count)
        ms = 1e3
        print(
            f"{n_aircraft:>5} {side / 1e3:>7.2f} {neighbours:>5.2f} {len(rows.b):>5} | "
            f"{t_filter * ms:>9.3f} {n_aircraft / t_filter:>11.0f} | "
            f"{t_sense * ms:>6.3f} {t_terms * ms:>6.3f} {t_rows * ms:>6.3f} {t_qp * ms:>6.3f} "
            f"{t_other * ms:>6.3f} ms | {n_aircraft / t_qp:>12.0f} | "
            f"{t_ref * ms:>11.1f} {n_aircraft / t_ref:>9.0f} {t_ref / t_filter:>7.0f} {t_ref / t_qp:>6.0f} | "
            f"{du:>7.1e} {kkt:>7.1e} {ref_kkt:>8.1e}  {counts}"
        )
    print("vs call / vs QP = clarabel time / whole filter call / its QP stage (solve_batch, same rows);")
    print("KKT = largest KKT residual (check_kkt) of each answer: max|du| is clarabel's own error.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
