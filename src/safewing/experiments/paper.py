"""The paper's experiments (``safewing reproduce``): Fig. 4, the twenty-aircraft run, Section III.

Everything runs through the ordinary simulator and built-in scenarios (overrides only), spread
over processes by :func:`safewing.executors.run_jobs`; the paper's own numbers are kept here as
data to compare with (:mod:`safewing.experiments.report` writes them side by side).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..barriers import SensorCompatible, StraightBarrier, TurnBarrier
from ..campaign import Job, grid, run_job
from ..controllers import HeadingController
from ..executors import run_jobs
from ..filters import SafetyFilter, Unfiltered
from ..metrics import Summary
from ..plots import new_figure, plot_paths
from ..runs import load_run, write_run
from ..scenarios import AircraftConfig, load_scenario
from ..scenarios.build import build_alpha, build_barrier
from ..sim import simulate
from ..tables import write_csv

#: The authors' sweep ranges: linspace(318.4088 + 0.25, 318.4088 + 10.25, 25), with their
#: sign-slipped R_min = 4 r + sqrt(D_s^2 - 4 delta) = 318.40880941 m as the base.
AUTHORS_R_MIN = 318.40880941045106
PAPER_SWEEP_RANGES = tuple(float(r) for r in np.linspace(AUTHORS_R_MIN + 0.25, AUTHORS_R_MIN + 10.25, 25))
#: Minimum separation of the paper's Fig. 4 at those ranges (read off the figure's plot data), m.
PAPER_SWEEP_SEPARATION = (
    5.1809,
    5.5437,
    5.8268,
    6.0469,
    6.2149,
    6.3480,
    6.4567,
    6.5462,
    6.6165,
    6.6690,
    6.7086,
    6.7385,
    6.7606,
    6.7775,
    6.7895,
    6.7987,
    6.8058,
    6.8112,
    6.8154,
    6.8186,
    6.8210,
    6.8228,
    6.8241,
    6.8250,
    6.8255,
)
SENSING_SWEEP_COLUMNS = (
    "sensing_range_m",
    "min_separation_m",
    "min_barrier",
    "max_command_step_v",
    "max_command_step_omega",
    "paper_min_separation_m",
    "difference_m",
    "plain_turn_min_separation_m",
    "plain_turn_max_command_step_omega",
)


def sensing_sweep(
    out: Path,
    ranges=PAPER_SWEEP_RANGES,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Fig. 4: the head-on encounter at each sensing range, h~ and plain h_turn; plus unlimited."""
    axis = [("sensing.range", [float(r) for r in ranges])]
    jobs = [
        *grid("head-on", axis),
        *grid("head-on", axis, ["barrier.sensor_compatible=false"]),
        Job(load_scenario("head-on", ['sensing.range="inf"'])),
    ]
    summaries = run_jobs(run_job, jobs, executor, progress=progress)
    compatible, plain, unlimited = summaries[: len(ranges)], summaries[len(ranges) : -1], summaries[-1]
    paper = dict(zip(PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION, strict=True))
    rows = []
    for r, ours, bare in zip(ranges, compatible, plain, strict=True):
        reference = paper.get(float(r))
        rows.append(
            {
                "sensing_range_m": float(r),
                "min_separation_m": ours["min_separation_m"],
                "min_barrier": ours["min_barrier"],
                "max_command_step_v": ours["max_command_step"]["v"],
                "max_command_step_omega": ours["max_command_step"]["omega"],
                "paper_min_separation_m": reference if reference is not None else "",
                "difference_m": ours["min_separation_m"] - reference if reference is not None else "",
                "plain_turn_min_separation_m": bare["min_separation_m"],
                "plain_turn_max_command_step_omega": bare["max_command_step"]["omega"],
            }
        )
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "sensing_sweep.csv", rows, SENSING_SWEEP_COLUMNS)
    r_min = build_barrier(load_scenario("head-on")).min_sensing_range()
    fig = new_figure(figsize=(6.5, 4.2), layout="constrained")
    ax = fig.subplots()
    x = [row["sensing_range_m"] for row in rows]
    ax.plot(PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION, "s", mfc="none", color="k", ms=6, label="paper (Fig. 4)")
    ax.plot(x, [row["min_separation_m"] for row in rows], "o-", ms=3, label="safewing, h~ (sensor compatible)")
    ax.plot(
        x, [row["plain_turn_min_separation_m"] for row in rows], "^-", ms=3, label="safewing, plain h_turn within range"
    )
    ax.axhline(unlimited["min_separation_m"], color="tab:green", ls=":", label="safewing, unlimited sensing")
    ax.axvline(r_min, color="tab:green", ls="--", lw=0.8, label=f"R_min = {r_min:.4f} m")
    ax.axhline(5.0, color="red", ls="--", lw=0.8, label="D_s")
    ax.set_xlabel("sensing range R [m]")
    ax.set_ylabel("minimum separation [m]")
    ax.legend(fontsize=7)
    fig.savefig(out / "sensing_sweep.png", dpi=120)
    (out / "sensing_sweep_unlimited.json").write_text(json.dumps(unlimited, indent=2) + "\n")
    return rows


def _fly_and_write(task: tuple[Job, str, bool]) -> Summary:
    """Fly a job and write its run folder (a module-level function: it travels to workers)."""
    job, directory, figures = task
    return write_run(simulate(job.scenario, record_every=job.record_every), directory, figures=figures, force=True)


def twenty(
    out: Path, executor: Executor | None = None, overrides=(), progress: Callable[[int, int], None] | None = None
) -> dict:
    """Twenty aircraft on the 1500 m circle, R = 350 m and unlimited, 120 s."""
    tasks = [
        (Job(load_scenario("circle-20", list(overrides)), record_every=1), str(out / "twenty"), True),
        (
            Job(load_scenario("circle-20-unlimited", list(overrides)), record_every=1),
            str(out / "twenty-unlimited"),
            False,
        ),
    ]
    limited, unlimited = run_jobs(_fly_and_write, tasks, executor, progress=progress)
    runs = {"limited": load_run(out / "twenty"), "unlimited": load_run(out / "twenty-unlimited")}
    fig = new_figure(figsize=(11, 4.5), layout="constrained")
    left, right = fig.subplots(1, 2)
    for label, result in runs.items():
        t = np.arange(len(result.min_separation)) * result.scenario.sim.dt
        left.plot(t, result.min_separation, lw=1.0, label=f"{label} sensing")
    left.axhline(5.0, color="red", ls="--", lw=0.8, label="D_s")
    left.set_yscale("log")
    left.set_xlabel("t [s]")
    left.set_ylabel("minimum separation [m]")
    left.legend()
    plot_paths(right, runs["limited"])
    right.set_title(f"paths, R = {runs['limited'].scenario.sensing.range:g} m")
    fig.savefig(out / "twenty.png", dpi=120)
    return {"limited": limited, "unlimited": unlimited}


def examples(out: Path) -> dict:
    """The paper's two motivating examples (Section III), through the simulator."""
    out.mkdir(parents=True, exist_ok=True)
    numbers = {"example1": _example1(out), "example2": _example2(out)}
    (out / "examples.json").write_text(json.dumps(numbers, indent=2) + "\n")
    return numbers


def _scenario(base: str, aircraft, overrides=()):
    scenario = load_scenario(base, list(overrides))
    crafts = tuple(AircraftConfig(position=tuple(p), heading=h, goal=tuple(g)) for p, h, g in aircraft)
    return replace(scenario, aircraft=crafts, formation=None)


class _CircleThenStraight:
    """Example 1's nominal: each aircraft turns at its rate until it reaches its heading, then flies straight."""

    def __init__(self, speeds, rates, final_headings):
        self.speeds, self.rates, self.final = np.asarray(speeds), np.asarray(rates), np.asarray(final_headings)

    def __call__(self, t, states, goals):
        error = np.arctan2(np.sin(self.final - states[:, 2]), np.cos(self.final - states[:, 2]))
        turning = np.abs(error) > 1e-3
        omega = np.where(turning, self.rates, 0.0)
        return np.column_stack([self.speeds, omega, np.zeros(len(states))])


def _detection_step(result) -> int | None:
    sensed = np.flatnonzero(result.neighbours[:, 0] > 0)
    return int(sensed[0]) if sensed.size else None


def _jump_at(result, k: int | None) -> float | None:
    if k is None or k == 0:
        return None
    return float(np.max(np.abs(result.u_safe[k] - result.u_safe[k - 1])))


def _example1(out: Path) -> dict:
    """h_straight, limited sensing: safe at the start, h < 0 at first detection; unfiltered they collide."""

    sensing_range = 350.0
    base = _scenario(
        "head-on",
        [((0, 0, 0), 0.0, (0, 0, 0)), ((1, 0, 0), 0.0, (0, 0, 0))],
        [
            "barrier.kind=straight",
            "barrier.sensor_compatible=false",
            f"sensing.range={sensing_range}",
            "sim.duration=40.0",
        ],
    )
    limits = base.vehicle
    omega = 0.9 * limits.omega_max
    v1, v2 = 16.0, 16.16  # the fleet speeds of h_straight for aircraft 0 and 1
    r1, r2 = v1 / omega, v2 / omega
    scenario = _scenario(
        "head-on",
        [
            ((r1 + sensing_range / 2, r1, 0.0), -math.pi / 2, (-500.0, 0.0, 0.0)),
            ((-r2 - sensing_range / 2, r2, 0.0), -math.pi / 2, (500.0, 0.0, 0.0)),
        ],
        [
            "barrier.kind=straight",
            "barrier.sensor_compatible=false",
            f"sensing.range={sensing_range}",
            "sim.duration=40.0",
        ],
    )
    controller = _CircleThenStraight([v1, v2], [-omega, omega], [math.pi, 0.0])
    barrier = StraightBarrier(scenario.barrier.d_safe, fleet_speeds=np.array([v1, v2]))
    filt = SafetyFilter(barrier, build_alpha(scenario), limits, sensing_range=sensing_range)
    filtered = simulate(scenario, controller=controller, safety_filter=filt)
    unfiltered = simulate(scenario, controller=controller, safety_filter=Unfiltered(limits))
    x0 = scenario.initial_states()
    k = _detection_step(filtered)
    numbers = {
        "sensing_range_m": sensing_range,
        "h_at_start": float(barrier.for_pairs(np.array([0]), np.array([1])).value(x0[:1], x0[1:2])[0]),
        "h_at_first_detection": float(filtered.min_barrier[k]) if k is not None else None,
        "first_detection_time_s": k * scenario.sim.dt if k is not None else None,
        "min_separation_filtered_m": float(filtered.min_separation.min()),
        "min_separation_unfiltered_m": float(unfiltered.min_separation.min()),
        "d_safe_m": scenario.barrier.d_safe,
    }
    _example_figure(out / "example1.png", {"h_straight filter": filtered, "no filter": unfiltered}, "Example 1")
    return numbers


def _example2(out: Path) -> dict:
    """Plain h_turn at the example's range: a command jump at detection; h~ (R > R_min): none."""

    base = _scenario("head-on", [((0, 0, 0), 0.0, (0, 0, 0)), ((1, 0, 0), 0.0, (0, 0, 0))])
    limits, d_safe, delta = base.vehicle, base.barrier.d_safe, base.barrier.delta
    turn = TurnBarrier(limits, d_safe=d_safe, delta=delta, margin=0.0)  # gamma: v_min, omega_max
    r = turn.radius
    eta = math.asin(r / (r + d_safe / 2))
    plain_range = (d_safe + 2 * r) * math.cos(eta) + 4 * delta
    gap = 0.5  # epsilon of the example, m
    half = (d_safe / 2 + r) * math.cos(eta) + 2 * delta + gap
    compatible_range = turn.min_sensing_range() + 10.0
    results, numbers = {}, {"plain_range_m": plain_range, "compatible_range_m": compatible_range}
    for label, barrier, sensing_range, start in (
        ("plain h_turn", turn, plain_range, half),
        (
            "h~",
            SensorCompatible(turn, sensing_range=compatible_range, beta=0.5),
            compatible_range,
            compatible_range / 2 + gap,
        ),
    ):
        scenario = _scenario(
            "head-on",
            [
                ((start, 0.0, 0.0), -math.pi, (-start - 500.0, 0.0, 0.0)),
                ((-start, 0.0, 0.0), 0.0, (start + 500.0, 0.0, 0.0)),
            ],
            [
                f"sensing.range={sensing_range}",
                "sim.duration=15.0",
                "barrier.margin=0.0",
                "barrier.sensor_compatible=false",
            ],
        )
        filt = SafetyFilter(barrier, build_alpha(scenario), limits, sensing_range=sensing_range)
        result = simulate(scenario, controller=HeadingController(gain=0.1, speed=limits.v_max), safety_filter=filt)
        k = _detection_step(result)
        key = "plain" if label == "plain h_turn" else "compatible"
        numbers[f"{key}_first_detection_time_s"] = k * scenario.sim.dt if k is not None else None
        numbers[f"{key}_h_at_first_detection"] = float(result.min_barrier[k]) if k is not None else None
        numbers[f"{key}_command_jump_at_detection"] = _jump_at(result, k)
        numbers[f"{key}_omega_jump_at_detection"] = (
            float(abs(result.u_safe[k, 0, 1] - result.u_safe[k - 1, 0, 1])) if k else None
        )
        numbers[f"{key}_min_separation_m"] = float(result.min_separation.min())
        results[label] = result
    _example_figure(out / "example2.png", results, "Example 2", commands=True)
    return numbers


def _example_figure(path: Path, results: dict, title: str, commands: bool = False) -> None:
    fig = new_figure(figsize=(11, 4), layout="constrained")
    axes = fig.subplots(1, 2)
    for label, result in results.items():
        for n in range(result.states.shape[1]):
            axes[0].plot(result.states[:, n, 0], result.states[:, n, 1], lw=1.0, label=f"{label}, aircraft {n}")
        t = result.times[:-1]
        if commands:
            axes[1].plot(t, result.u_safe[:, 0, 1], lw=1.0, label=f"{label}: omega of aircraft 0")
        else:
            axes[1].plot(
                np.arange(len(result.min_separation)) * result.scenario.sim.dt, result.min_separation, label=label
            )
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(fontsize=7)
    axes[0].set_title(title)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("omega [rad/s]" if commands else "separation [m]")
    if not commands:
        d_safe = next(iter(results.values())).scenario.barrier.d_safe
        axes[1].axhline(d_safe, color="red", ls="--", lw=0.8, label="D_s")
        axes[1].set_yscale("log")
    axes[1].legend(fontsize=7)
    fig.savefig(path, dpi=120)
