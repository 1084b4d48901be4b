"""Commands over :mod:`safewing.experiments`: reproduce, stress, diagnose, identify."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from .. import experiments
from .._atomic import staged_folder
from ..errors import ScenarioError
from ..runs import check_writable, is_unsafe, load_any
from ._common import (
    EXIT_OK,
    EXIT_UNSAFE,
    Progress,
    Subparsers,
    add_output_args,
    add_scenario_args,
    compile_notice,
    executor_for,
    warn,
)


def register(subparsers: Subparsers) -> None:
    """Add reproduce, stress, diagnose and identify."""
    p = subparsers.add_parser("reproduce", help="reproduce the paper's experiments")
    p.add_argument("experiment", choices=("sensing-sweep", "twenty", "examples", "all"))
    add_output_args(p)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=cmd_reproduce)

    p = subparsers.add_parser(
        "stress", help="the discrete-time stress suite: dense traffic, converging circles, loitering"
    )
    add_output_args(p)
    p.add_argument("--quick", action="store_true", help="the CI subset")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override every case, e.g. barrier.eps=100"
    )
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=cmd_stress)

    p = subparsers.add_parser(
        "diagnose",
        help="trace the closest pair before a run's first separation violation (diagnosis.*) and, when aircraft "
        "were counted stuck, the groups stuck together (stuck.json, stuck.csv, stuck.png; one line per group)",
        description="Fly the scenario recording every step. Writes diagnosis.csv/.json/.png (the closest pair "
        "before the first separation violation, or at the closest approach) and prints diagnosis.json. When the "
        "liveness recorder counted aircraft stuck (mission.stuck_window_s, mission.stuck_progress_m), also writes "
        "stuck.json, stuck.csv and stuck.png: the groups of aircraft coupled while stuck (constrained together or "
        "closer than --coupling-distance for --coupling-time), with stuck times, intervals, distances to goal, "
        "constrained time, mean turn rate and closest approach; prints one line per group.",
    )
    p.add_argument("scenario")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    add_output_args(p)
    p.add_argument("--window", type=float, default=3.0, help="seconds traced before the violation")
    p.add_argument("--coupling-distance", type=float, default=None, metavar="M",
                   help="stuck groups: a sensed pair closer than M is coupled (default 2 v_max/omega_max)")  # fmt: skip
    p.add_argument("--coupling-time", type=float, default=10.0, metavar="S",
                   help="stuck groups: coupled time in a stuck time that joins two aircraft (default 10)")  # fmt: skip
    p.set_defaults(func=cmd_diagnose)

    p = subparsers.add_parser(
        "identify",
        help="step and reversal responses of a scenario's plant (dead time, lag, overshoot, limits); writes "
        "identify.json, a ready [vehicle] and [alpha] block (vehicle.toml) and figures",
        description="Fly one aircraft of the scenario unfiltered on its plant (the kinematic model, with its "
        "declared lag, or JSBSim) through turn-rate, speed and climb-rate steps and reversals; measure each "
        "response's dead time, equivalent first-order lag (rise and fall separately for speed), overshoot and the "
        "limits reached. Writes identify.json, vehicle.toml (vehicle.autopilot_lag_s and a linear class-K "
        "function of gain 0.5 / lag) and turn_rate.png, speed.png, climb_rate.png (docs/real-aircraft.md).",
    )
    add_scenario_args(p)
    add_output_args(p)
    p.add_argument("--hold", type=float, default=10.0, metavar="S",
                   help="seconds each turn and climb command is held (speed: twice that); default 10")  # fmt: skip
    p.set_defaults(func=cmd_identify)


#: What each experiment command writes into its ``--out`` (the folder is staged beside it and
#: replaced whole at the end; a folder holding anything else is not replaced, even with --force).
REPRODUCE_FILES = (
    "report.md",
    "sensing_sweep.csv",
    "sensing_sweep.png",
    "sensing_sweep_unlimited.json",
    "twenty",
    "twenty-unlimited",
    "twenty.png",
    "examples.json",
    "example1.png",
    "example2.png",
)
STRESS_FILES = ("stress.md", "stress.csv")
IDENTIFY_FILES = experiments.IDENTIFY_FILES
DIAGNOSE_FILES = ("diagnosis.csv", "diagnosis.json", "diagnosis.png", "stuck.csv", "stuck.json", "stuck.png")


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``safewing reproduce``: rerun the paper's experiments and write report.md."""
    out = Path(args.out)
    check_writable(out, args.force)
    compile_notice(args.quiet)
    start = time.perf_counter()
    which = args.experiment
    with staged_folder(out, REPRODUCE_FILES, "safewing reproduce") as staging:
        with executor_for(args, 64) as executor:
            sweep = twenty = None
            if which in ("sensing-sweep", "all"):
                progress = Progress("sensing sweep", args.quiet, unit="runs")
                sweep = experiments.sensing_sweep(staging, executor=executor, progress=progress)
            if which in ("twenty", "all"):
                twenty = experiments.twenty(
                    staging, executor=executor, progress=Progress("twenty", args.quiet, unit="runs")
                )
        example_numbers = experiments.examples(staging) if which in ("examples", "all") else None
        experiments.write_report(staging, sweep, twenty, example_numbers, time.perf_counter() - start)
        unlimited = json.loads((staging / "sensing_sweep_unlimited.json").read_text()) if sweep else None
    print(f"wrote {out / 'report.md'}")
    unsafe = False
    if sweep and unlimited is not None:
        # The sweep's rows carry no D_s: every range flies one encounter, whose unlimited run's summary has it.
        unsafe |= any(r["min_separation_m"] < unlimited["d_safe_m"] for r in sweep)
    if twenty:
        unsafe |= is_unsafe(twenty["limited"])
    return EXIT_UNSAFE if unsafe else EXIT_OK


def cmd_stress(args: argparse.Namespace) -> int:
    """``safewing stress``: fly the discrete-time stress suite and print its table."""
    out = Path(args.out)
    check_writable(out, args.force)
    compile_notice(args.quiet)
    with staged_folder(out, STRESS_FILES, "safewing stress") as staging:
        with executor_for(args, 16) as executor:
            progress = Progress("stress", args.quiet, unit="runs")
            rows = experiments.stress(
                staging, quick=args.quick, overrides=args.set, executor=executor, progress=progress
            )
        table = (staging / "stress.md").read_text()
    print(table, end="")
    return EXIT_UNSAFE if any(row["pairs_below_d_safe"] for row in rows) else EXIT_OK


def cmd_diagnose(args: argparse.Namespace) -> int:
    """``safewing diagnose``: trace a run's first violation and its stuck groups."""
    if not (math.isfinite(args.window) and args.window > 0):
        raise ScenarioError(f"--window: expected a number of seconds > 0, got {args.window!r}")
    if args.coupling_distance is not None and not (
        math.isfinite(args.coupling_distance) and args.coupling_distance > 0
    ):
        raise ScenarioError(f"--coupling-distance: expected a distance in m > 0, got {args.coupling_distance!r}")
    if not (math.isfinite(args.coupling_time) and args.coupling_time >= 0):
        raise ScenarioError(f"--coupling-time: expected a number of seconds >= 0, got {args.coupling_time!r}")
    out = Path(args.out)
    check_writable(out, args.force)
    with staged_folder(out, DIAGNOSE_FILES, "safewing diagnose") as staging:
        progress = Progress("diagnose", args.quiet)
        found = experiments.diagnose_run(
            args.scenario, args.set, staging, args.window, args.coupling_distance, args.coupling_time, progress
        )
    summary = found.summary
    print(json.dumps(summary, indent=2))
    stuck = found.stuck
    if not stuck["groups"]:
        print(
            f"no stuck aircraft (mission.stuck_window_s = {stuck['stuck_window_s']:g} s, "
            f"mission.stuck_progress_m = {stuck['stuck_progress_m']:g} m): no stuck files written"
        )
    for group in stuck["groups"]:
        members = group["aircraft"]
        ids = ", ".join(str(row["aircraft"]) for row in members)
        times = ", ".join(f"{row['stuck_s']:.0f} s" for row in members)
        goals = ", ".join(
            f"{row['goal_distance_start_m']:.0f} -> {row['goal_distance_end_m']:.0f} m" for row in members
        )
        turn = "shared turn" if group["shared_turn"] else "no shared turn"
        print(
            f"stuck group {group['group']}: aircraft {ids}; stuck {times}; distance to goal {goals}; "
            f"{group['stuck_from_s']:.0f}-{group['stuck_until_s']:.0f} s; {turn}"
        )
    return EXIT_UNSAFE if summary["violated"] else EXIT_OK


def cmd_identify(args: argparse.Namespace) -> int:
    """``safewing identify``: the plant's step responses and the settings they call for."""
    if not (math.isfinite(args.hold) and 2.0 <= args.hold <= 600.0):
        raise ScenarioError(f"--hold: expected a number of seconds in [2, 600], got {args.hold!r}")
    scenario = load_any(args.scenario, args.set, args.authors_delta, warn=warn)
    out = Path(args.out)
    check_writable(out, args.force)
    found = experiments.identify(scenario, hold_s=args.hold)
    with staged_folder(out, IDENTIFY_FILES, "safewing identify") as staging:
        experiments.write_identification(found, staging)
    for r in found.responses:
        print(
            f"{r.channel} {r.kind}: dead time {r.dead_time_s:.3f} s, lag {r.lag_s:.3f} s, "
            f"overshoot {100 * r.overshoot:.1f} %{'' if r.settled else ' (not settled: a longer --hold)'}"
        )
    print(found.vehicle_toml(), end="")
    print(f"wrote {out}")
    return EXIT_OK
