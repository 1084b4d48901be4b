"""Campaign throughput: jobs per second of each executor on short pair encounters, extrapolated.

A script, not a test: ``python benchmarks/bench_campaign.py [--draws 100] [--duration 2.0]
[--workers N] [--executors serial,process,dask]``. It runs ``campaigns/pairs.toml``'s pair class
(product defaults, R = 350 m, dt = 0.005 s) with ``--draws`` draws and their unfiltered twins,
each flying ``--duration`` seconds, into a temporary folder with each executor (start-up of the
pool or cluster included), and prints jobs/s and simulated steps/s. The last column is an
EXTRAPOLATION, not a measurement: the wall time of 1e4 one-minute pair encounters with their
twins (2e4 jobs of 12 000 steps) at the measured steps per second.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import tomllib
from pathlib import Path

from safewing.campaign.driver import expand, run_campaign
from safewing.campaign.spec import spec_from_dict

ROOT = Path(__file__).resolve().parents[1]


def spec(draws: int, duration: float):
    data = tomllib.loads((ROOT / "campaigns" / "pairs.toml").read_text())
    data["draws"] = draws
    data["base"]["sim"]["duration"] = duration
    data["classes"][0]["time_to_cpa"] = 0.5 * duration
    data["classes"][0]["out_of_range"] = False  # short flights: start near the CPA so they interact
    data.pop("variants")
    return spec_from_dict(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--draws", type=int, default=100)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per job")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--executors", default="serial,process,dask")
    args = parser.parse_args()
    campaign = spec(args.draws, args.duration)
    jobs = expand(campaign)
    steps = sum(item.job.scenario.steps for item in jobs)
    target_steps = 2 * 10_000 * int(round(60.0 / 0.005))
    print(f"{len(jobs)} jobs ({args.draws} pair draws + twins), {steps} steps in all; {os.cpu_count()} cores")
    print("executor | workers | wall s | jobs/s | steps/s | 1e4 one-minute pairs + twins (EXTRAPOLATED)")
    # Warm the numba cache in this process (and the file cache for the workers).
    run_campaign(spec(1, 0.05), tempfile.mkdtemp(prefix="bench-warm-"), executor="serial")
    for executor in args.executors.split(","):
        with tempfile.TemporaryDirectory(prefix=f"bench-{executor}-") as folder:
            outcome = run_campaign(campaign, Path(folder) / "c", executor=executor, workers=args.workers, jobs=jobs)
        rate = steps / outcome.wall_time_s
        hours = target_steps / rate / 3600.0
        workers = 1 if executor == "serial" else args.workers
        print(
            f"{executor} | {workers} | {outcome.wall_time_s:.1f} | {outcome.jobs_per_second:.2f} | {rate:.0f} | "
            f"{hours:.1f} h"
        )


if __name__ == "__main__":
    main()
