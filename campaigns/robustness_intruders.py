"""Pair encounters with one non-cooperative intruder, inside and outside the filter's assumption.

Reads a campaign file with a ``pair`` class (``campaigns/robustness-intruders.toml``), expands
it (the same draws as ``safewing campaign run`` would fly) and makes aircraft 0 of every draw
non-cooperative in two ways:

* ``straight``: it flies its nominal to its goal, a straight line at cruise speed: inside the
  assumption of ``SafetyFilter.intruder_inputs`` (straight flight at a speed in [v_min, v_max]);
* ``turning``: a waypoint at its closest point of approach, then a goal 90 deg to the left: it
  turns at the encounter, outside the assumption.

Every job flies with its unfiltered twin when the file asks for a baseline. The jobs are packed
(``run_job_batch``: one numpy call per step for a task's encounters) on a process pool. Writes
``summary.json`` (one row per job) and prints a Markdown table: losses of separation with the
95% Wilson interval, min-separation quantiles, infeasible runs, arrivals and delay.

    PYTHONPATH=src python campaigns/robustness_intruders.py campaigns/robustness-intruders.toml \\
        --out runs/intruders --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from safewing.campaign.driver import expand
from safewing.campaign.jobs import Job, run_job_batch
from safewing.campaign.spec import load_spec
from safewing.campaign.stats import wilson_interval
from safewing.executors import local_executor, run_jobs
from safewing.metrics import flat_summary


def intruder(scenario, case: str):
    """The scenario with aircraft 0 non-cooperative, flying straight or turning at its CPA."""
    first, *others = scenario.aircraft
    if case == "turning":
        # The pair generator puts aircraft 0's closest point of approach at the origin.
        reach = math.dist(first.position, first.goal)
        left = first.heading + math.pi / 2.0
        cpa = (0.0, 0.0, first.position[2])
        goal = (reach * math.cos(left), reach * math.sin(left), first.position[2])
        first = dataclasses.replace(first, waypoints=(cpa,), goal=goal)
    first = dataclasses.replace(first, cooperative=False)
    return dataclasses.replace(scenario, aircraft=(first, *others), formation=None)


def table(rows: list[dict]) -> str:
    lines = [
        "| intruder | filter | runs | LoS (95% interval) | min sep. q01 / q05 / q50 (m) | runs with infeasible steps"
        " | arrivals | mean delay (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for case in ("straight", "turning"):
        for filtered in (True, False):
            group = [r for r in rows if r["case"] == case and r["filtered"] == filtered]
            if not group:
                continue
            separation = np.array([r["min_separation_m"] for r in group])
            los = int(np.sum(separation < group[0]["d_safe_m"]))
            low, high = wilson_interval(los, len(group))
            q = np.quantile(separation, [0.01, 0.05, 0.5])
            infeasible = sum((r["infeasible_steps"] or 0) > 0 for r in group)
            arrivals = np.mean([r.get("arrived_fraction", float("nan")) for r in group])
            delays = [r.get("delay_mean_s") for r in group if isinstance(r.get("delay_mean_s"), (int, float))]
            delay = f"{np.mean(delays):.2f}" if delays else "n/a"
            lines.append(
                f"| {case} | {'on' if filtered else 'off'} | {len(group)} | {los} = {los / len(group):.4f} "
                f"[{low:.4f}, {high:.4f}] | {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} | {infeasible} "
                f"| {arrivals:.3f} | {delay} |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec")
    parser.add_argument("--out", required=True)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    spec = load_spec(args.spec)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    items = []
    for case in ("straight", "turning"):
        for item in expand(spec):
            job = item.job
            items.append((case, item, Job(intruder(job.scenario, case), filtered=job.filtered, label=job.label)))
    tasks = [items[i : i + spec.batch] for i in range(0, len(items), int(spec.batch))]
    executor = local_executor(args.workers, len(tasks))
    start = time.perf_counter()
    try:
        summaries = run_jobs(run_job_batch, [[job for _, _, job in task] for task in tasks], executor)
    finally:
        if executor is not None:
            executor.shutdown()
    rows = []
    for task, results in zip(tasks, summaries, strict=True):
        for (case, item, job), summary in zip(task, results, strict=True):
            flat = flat_summary(summary)
            flat.update(case=case, filtered=job.filtered, draw=item.draw, d_safe_m=job.scenario.barrier.d_safe)
            rows.append(flat)
    (out / "summary.json").write_text(json.dumps(rows, indent=1, default=float))
    print(f"{len(rows)} runs in {time.perf_counter() - start:.0f} s")
    print(table(rows))


if __name__ == "__main__":
    main()
