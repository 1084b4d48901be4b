"""The tables of docs/robustness.md from a campaign folder's ``results.csv``.

Per grid point (variant): runs, losses of separation with the 95% Wilson interval, min-separation
quantiles, runs with an infeasible step, the margin flown, the mean time an aircraft spent
constrained, arrivals and delay (where the class has goals within reach).

    safewing campaign run campaigns/robustness.toml --out runs/robustness
    safewing campaign report runs/robustness
    PYTHONPATH=src python campaigns/robustness_tables.py runs/robustness

Several folders (parts of one campaign flown as separate specs with the same seed, classes and
variant names) make one table, in the order of ``--spec``'s grid points when given:

    PYTHONPATH=src python campaigns/robustness_tables.py runs/part-1 runs/part-2 --spec campaigns/robustness-dense.toml

``--tracks`` adds what the track layer did (campaigns/robustness-tracks.toml): the mean buffer
over every track-step (m; "-" for raw reports) and the tracks lost close (summed over the runs,
with the number of runs that had one).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from safewing.campaign.stats import wilson_interval


def number(text: str) -> float:
    return float(text) if text not in ("", "None") else float("nan")


def table(*folders: Path, order: list[str] | None = None, tracks: bool = False) -> str:
    points: dict[str, list[dict]] = {}
    for folder in folders:
        with open(folder / "results.csv", newline="") as handle:
            rows = [r for r in csv.DictReader(handle) if r["status"] == "done" and r["filtered"] == "True"]
        for row in sorted(rows, key=lambda r: int(r["point"])):
            points.setdefault(f"{row['class']}: {row['point_label']}", []).append(row)
    if order is not None:
        rank = {label: n for n, label in enumerate(order)}
        points = dict(sorted(points.items(), key=lambda item: rank.get(item[0].split(": ", 1)[1], len(rank))))
    lines = [
        "| grid point | runs | LoS (95% interval) | min sep. q0 / q01 / q05 / q50 (m) | runs infeasible | margin (m)"
        " | constrained (s per aircraft) | arrived | delay mean (s) |"
        + (" buffer (m) | lost close (runs) |" if tracks else ""),
        "|---|---|---|---|---|---|---|---|---|" + ("---|---|" if tracks else ""),
    ]
    for label, group in points.items():
        separation = np.array([number(r["min_separation_m"]) for r in group])
        d_safe = np.array([number(r["d_safe_m"]) for r in group])
        los = int(np.sum(separation < d_safe))
        low, high = wilson_interval(los, len(group))
        q = np.quantile(separation, [0.0, 0.01, 0.05, 0.5])
        infeasible = sum(number(r["infeasible_steps"]) > 0 for r in group)
        margin = np.nanmean([number(r["margin_m"]) for r in group])
        constrained = np.nanmean([number(r["constrained_time_mean_s"]) for r in group])
        arrived = np.nanmean([number(r["arrived_fraction"]) for r in group])
        delays = [number(r["delay_mean_s"]) for r in group]
        delay = f"{np.nanmean(delays):.2f}" if np.any(np.isfinite(delays)) else "n/a"
        line = (
            f"| {label} | {len(group)} | {los} = {los / len(group):.4f} [{low:.4f}, {high:.4f}] "
            f"| {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} / {q[3]:.1f} | {infeasible} | {margin:.1f} | {constrained:.2f} "
            f"| {arrived:.3f} | {delay} |"
        )
        if tracks:
            buffers = [number(r.get("tracks_mean_buffer_m", "")) for r in group]
            lost = [number(r.get("tracks_lost_close", "")) for r in group]
            if np.any(np.isfinite(buffers)):
                line += f" {np.nanmean(buffers):.1f} | {int(np.nansum(lost))} ({sum(n > 0 for n in lost)}) |"
            else:
                line += " - | - |"
        lines.append(line)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+", metavar="folder")
    parser.add_argument("--spec", type=Path, help="order the grid points as this campaign spec does")
    parser.add_argument("--tracks", action="store_true", help="add the mean buffer and the tracks lost close")
    args = parser.parse_args()
    order = None
    if args.spec is not None:
        from safewing.campaign.spec import load_spec

        order = list(load_spec(args.spec).labels())
    print(table(*args.folders, order=order, tracks=args.tracks))


if __name__ == "__main__":
    main()
