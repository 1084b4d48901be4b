"""The before/after table of docs/robustness.md ("Measured with the barrier's own bound").

Reads each folder's ``campaign.sqlite`` (finished, filtered jobs with a draw below DRAWS; a
campaign still running or stopped gives what it has flown) and prints, per grid point: runs,
losses of separation (min separation below 5 m), the min-separation minimum and median, the
runs with an infeasible step (``infeasible_steps`` or ``recovery_steps`` > 0: the recovery QP
flown), the recovery aircraft-steps per run, arrivals, delay, the mean track buffer and the
tracks lost close (summed, with the runs that had one):

    PYTHONPATH=src python campaigns/tracks_table.py LABEL:FOLDER:DRAWS [LABEL:FOLDER:DRAWS ...]
"""

from __future__ import annotations

import json
import sqlite3
import sys

import numpy as np

COLUMNS = [
    "bound",
    "grid point",
    "runs",
    "LoS",
    "min sep. q0 / q50 (m)",
    "runs with recovery steps",
    "recovery steps per run",
    "arrived",
    "delay mean (s)",
    "buffer (m)",
    "lost close (runs)",
]


def rows(label: str, folder: str, draws: int) -> list[str]:
    db = sqlite3.connect(f"{folder}/campaign.sqlite")
    jobs = db.execute(
        "select point, point_label, min_separation_m, infeasible_steps, metrics from jobs "
        "where status = 'done' and filtered = 1 and draw < ? order by point, draw",
        (draws,),
    ).fetchall()
    out = []
    for point in sorted({j[0] for j in jobs}):
        group = [j for j in jobs if j[0] == point]
        metrics = [json.loads(j[4]) for j in group]
        separation = np.array([j[2] for j in group])
        recovery = np.array([m.get("recovery_steps", 0) for m in metrics])
        infeasible = np.array([j[3] for j in group])
        buffer = [m["tracks_mean_buffer_m"] for m in metrics if "tracks_mean_buffer_m" in m]
        lost = [m["tracks_lost_close"] for m in metrics if "tracks_lost_close" in m]
        cells = [
            label,
            group[0][1],
            str(len(group)),
            str(int((separation < 5.0).sum())),
            f"{separation.min():.2f} / {np.median(separation):.1f}",
            str(int(((recovery + infeasible) > 0).sum())),
            f"{recovery.mean():.0f}",
            f"{np.mean([m['arrived_fraction'] for m in metrics]):.3f}",
            f"{np.mean([m['delay_mean_s'] for m in metrics]):.2f}",
            f"{np.mean(buffer):.1f}" if buffer else "-",
            f"{sum(lost)} ({sum(v > 0 for v in lost)})" if lost else "-",
        ]
        out.append("| " + " | ".join(cells) + " |")
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: tracks_table.py LABEL:FOLDER:DRAWS ...", file=sys.stderr)
        return 2
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for arg in argv:
        try:
            label, folder, draws = arg.split(":")
            count = int(draws)
        except ValueError:
            print(f"argument: expected LABEL:FOLDER:DRAWS, got {arg!r}", file=sys.stderr)
            return 2
        for line in rows(label, folder, count):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
