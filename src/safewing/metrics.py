"""Pure metrics of a run: the numbers written to ``summary.json``."""

from __future__ import annotations

import math

import numpy as np

from .sim import SimResult

COMPONENTS = ("v", "omega", "zeta")


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def summarize(result: SimResult) -> dict:
    """The summary of a run (JSON-ready).

    Keys: ``min_separation_m``, ``min_barrier``, ``separation_violations`` (states with a pair
    closer than d_safe), ``pairs_below_d_safe`` (distinct pairs that ever were), ``actuator_violations``
    (aircraft-steps outside the box), ``fallback_steps`` / ``infeasible_steps`` / ``constrained_steps``
    (aircraft-steps with that filter status), ``max_command_step`` (largest per-step change of
    each command), ``bound_flips`` and ``longest_flip_streak`` (bound-to-bound command flips on
    consecutive steps), ``filter_bound_flips`` and ``longest_filter_flip_streak`` (those at steps where the clipped
    nominal command did not flip: the filter's own), ``steps``, ``aircraft``, ``dt``, ``seed``, ``wall_time_s``.
    """
    scenario = result.scenario
    stats = result.stats
    d_safe = scenario.barrier.d_safe
    finite_barrier = result.min_barrier[np.isfinite(result.min_barrier)]

    def per_component(values):
        return {name: float(v) for name, v in zip(COMPONENTS, np.asarray(values, dtype=float))}

    return {
        "scenario": scenario.name,
        "seed": result.seed,
        "aircraft": len(scenario.aircraft),
        "steps": int(result.status.shape[0]),
        "dt": scenario.sim.dt,
        "d_safe_m": d_safe,
        "sensing_range_m": scenario.sensing.range if math.isfinite(scenario.sensing.range) else "inf",
        # None when there is no pair (a single aircraft): JSON has no infinity.
        "min_separation_m": _finite_or_none(result.min_separation.min()),
        "min_barrier": float(finite_barrier.min()) if finite_barrier.size else None,
        "separation_violations": int(np.count_nonzero(result.min_separation < d_safe)),
        "pairs_below_d_safe": int(stats["pairs_below_d_safe"]),
        "actuator_violations": int(stats["actuator_violations"]),
        "fallback_steps": int(stats["fallback_steps"]),
        "infeasible_steps": int(stats["infeasible_steps"]),
        "constrained_steps": int(stats["constrained_steps"]),
        "max_command_step": per_component(stats["max_command_step"]),
        "bound_flips": {k: int(v) for k, v in per_component(stats["bound_flips"]).items()},
        "filter_bound_flips": {k: int(v) for k, v in per_component(stats["filter_bound_flips"]).items()},
        "longest_filter_flip_streak": {
            k: int(v) for k, v in per_component(stats["longest_filter_flip_streak"]).items()
        },
        "longest_flip_streak": {k: int(v) for k, v in per_component(stats["longest_flip_streak"]).items()},
        "wall_time_s": round(float(result.wall_time_s), 3),
    }
