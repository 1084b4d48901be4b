"""The paper's experiments (``safewing reproduce``) and the discrete-time stress suite (``safewing stress``).

Everything runs through the ordinary simulator and built-in scenarios (overrides only); the
paper's own numbers are kept here as data to compare with.
"""

from __future__ import annotations

import csv
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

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
SWEEP_COLUMNS = (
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


def sensing_sweep(out: Path, ranges=PAPER_SWEEP_RANGES, workers: int | None = None) -> list[dict]:
    """Fig. 4: the head-on encounter at each sensing range, h~ and plain h_turn; plus unlimited."""
    from .cli import run_grid

    grid = [("sensing.range", [float(r) for r in ranges])]
    _, compatible = run_grid("head-on", [], grid, workers=workers)
    _, plain = run_grid("head-on", ["barrier.sensor_compatible=false"], grid, workers=workers)
    _, (unlimited,) = run_grid("head-on", ['sensing.range="inf"'], [], workers=1)
    paper = dict(zip(PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION))
    rows = []
    for r, ours, bare in zip(ranges, compatible, plain):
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
    with open(out / "sensing_sweep.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=SWEEP_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    from .scenarios import load_scenario
    from .sim import build_barrier

    r_min = build_barrier(load_scenario("head-on")).min_sensing_range()
    fig = Figure(figsize=(6.5, 4.2), layout="constrained")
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


def _run_saved(job):
    source, overrides, directory, figures = job
    from .cli import load_any, write_run
    from .sim import simulate

    result = simulate(load_any(source, overrides))
    return write_run(result, Path(directory), figures=figures)


def twenty(out: Path, workers: int | None = None, overrides=()) -> dict:
    """Twenty aircraft on the 1500 m circle, R = 350 m and unlimited, 120 s."""
    from .cli import load_run

    jobs = [
        ("circle-20", list(overrides), str(out / "twenty"), True),
        ("circle-20-unlimited", list(overrides), str(out / "twenty-unlimited"), False),
    ]
    with ProcessPoolExecutor(max_workers=min(2, workers or 2)) as pool:
        limited, unlimited = pool.map(_run_saved, jobs)
    runs = {"limited": load_run(out / "twenty"), "unlimited": load_run(out / "twenty-unlimited")}
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    left, right = fig.subplots(1, 2)
    for label, result in runs.items():
        t = np.arange(len(result.min_separation)) * result.scenario.sim.dt
        left.plot(t, result.min_separation, lw=1.0, label=f"{label} sensing")
    left.axhline(5.0, color="red", ls="--", lw=0.8, label="D_s")
    left.set_yscale("log")
    left.set_xlabel("t [s]")
    left.set_ylabel("minimum separation [m]")
    left.legend()
    states = runs["limited"].states
    for n in range(states.shape[1]):
        right.plot(states[:, n, 0], states[:, n, 1], lw=0.7)
    right.set_aspect("equal")
    right.set_title("paths, R = 350 m")
    fig.savefig(out / "twenty.png", dpi=120)
    return {"limited": limited, "unlimited": unlimited}


def examples(out: Path) -> dict:
    """The paper's two motivating examples (Section III), through the simulator."""
    out.mkdir(parents=True, exist_ok=True)
    numbers = {"example1": _example1(out), "example2": _example2(out)}
    (out / "examples.json").write_text(json.dumps(numbers, indent=2) + "\n")
    return numbers


def _scenario(base: str, aircraft, overrides=()):
    from .scenarios import AircraftConfig, load_scenario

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
    from .barriers import StraightBarrier
    from .filters import SafetyFilter, Unfiltered
    from .sim import build_alpha, simulate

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
    from .barriers import SensorCompatible, TurnBarrier
    from .filters import SafetyFilter
    from .sim import build_alpha, simulate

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
        from .controllers import HeadingController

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
    fig = Figure(figsize=(11, 4), layout="constrained")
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
    axes[0].legend(fontsize=7)
    axes[0].set_title(title)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("omega [rad/s]" if commands else "separation [m]")
    if not commands:
        axes[1].axhline(5.0, color="red", ls="--", lw=0.8)
        axes[1].set_yscale("log")
    axes[1].legend(fontsize=7)
    fig.savefig(path, dpi=120)


def write_report(out: Path, sweep=None, twenty_numbers=None, example_numbers=None, elapsed=None) -> Path:
    """DIR/report.md: every number next to the paper's, and the differences explained."""
    lines = ["# safewing reproduction of Squires et al., ICRA 2021", ""]
    if elapsed is not None:
        lines += [f"Wall time of this reproduction: {elapsed:.0f} s.", ""]
    if sweep:
        diffs = [abs(r["difference_m"]) for r in sweep if r["difference_m"] != ""]
        lines += [
            "## Fig. 4: minimum separation against sensing range (head-on pair, h~, alpha = 0.1 h^3)",
            "",
            f"Largest |safewing - paper| over the {len(diffs)} ranges: {max(diffs):.4f} m. "
            f"Every minimum separation >= 5 m: {all(r['min_separation_m'] >= 5.0 for r in sweep)}.",
            "",
            "| R [m] | paper [m] | safewing h~ [m] | difference [m] | plain h_turn [m] | max omega step h~ [rad/s] |",
            "|---|---|---|---|---|---|",
        ]
        for r in sweep:
            paper = f"{r['paper_min_separation_m']:.4f}" if r["paper_min_separation_m"] != "" else "-"
            diff = f"{r['difference_m']:+.4f}" if r["difference_m"] != "" else "-"
            lines.append(
                f"| {r['sensing_range_m']:.4f} | {paper} | {r['min_separation_m']:.4f} | {diff} | "
                f"{r['plain_turn_min_separation_m']:.4f} | {r['max_command_step_omega']:.4f} |"
            )
        lines.append("")
    if twenty_numbers:
        lines += [
            "## Twenty aircraft, 1500 m circle, 120 s",
            "",
            "| sensing | min separation [m] | min barrier | infeasible | fallback |",
            "|---|---|---|---|---|",
        ]
        for label, s in twenty_numbers.items():
            lines.append(
                f"| {label} | {s['min_separation_m']:.3f} | {s['min_barrier']:.4f} | {s['infeasible_steps']} | {s['fallback_steps']} |"
            )
        lines += ["", "The paper reports that all vehicles keep safe distances (no number is given).", ""]
    if example_numbers:
        e1, e2 = example_numbers["example1"], example_numbers["example2"]
        lines += [
            "## Motivating examples (paper Section III)",
            "",
            "| quantity | paper | safewing |",
            "|---|---|---|",
            f"| Ex. 1: h_straight at start | >= 0 | {e1['h_at_start']:.3f} |",
            f"| Ex. 1: h_straight at first detection | -D_s = -5 (at the head-on state) | {e1['h_at_first_detection']:.3f} |",
            f"| Ex. 1: min separation, no filter | collision | {e1['min_separation_unfiltered_m']:.3f} m |",
            f"| Ex. 1: min separation, h_straight filter with R = 350 m | not guaranteed | {e1['min_separation_filtered_m']:.3f} m |",
            f"| Ex. 2: command jump at detection, plain h_turn (R = {e2['plain_range_m']:.2f} m) | jump | {e2['plain_command_jump_at_detection']:.4f} |",
            f"| Ex. 2: command jump at detection, h~ (R = {e2['compatible_range_m']:.2f} m) | none | {e2['compatible_command_jump_at_detection']:.2e} |",
            "",
        ]
    lines += [
        "## Differences from the paper and traps, with evidence",
        "",
        "- **R_min**: the paper prints R > 318.4; the exact value of eq. R_min_sensing is "
        "4 r + sqrt(D_s^2 + 4 delta) = 318.4168 m. The authors' scripts compute 318.4088 m with "
        "sqrt(D_s^2 - 4 delta) (a sign slip) and use it as the base of the sweep ranges, so the "
        "sweep's first range, 318.6588 m, is 0.242 m above the true minimum rather than 0.25 m.",
        "- **delta units**: the authors' C++ passes delta through a degrees-to-radians conversion "
        "(0.01 becomes 1.745e-4 m^2). safewing uses delta as the paper states (m^2) and offers the "
        "authors' value as an option for mission files (`--authors-delta`); the effect is below 1e-3 m here.",
        "- **1250 feet vs 1500 m**: the paper's text places the twenty aircraft 1250 feet (381 m) from "
        "the origin, which contradicts its own statement that they start out of sensing range (adjacent "
        "aircraft would be 120 m apart); the authors' mission file uses a 1500 m radius, as safewing does.",
        "- **Initial altitudes**: the committed two-aircraft mission has z = -1 and +1; the sweep was "
        "generated with z = 0 for both (the authors' run script rewrites the mission), as safewing's head-on scenario.",
        "- **Integration**: SCRIMMAGE integrates with RK4; safewing integrates the model exactly under a "
        "zero-order hold (the two differ by O(dt^5) per step).",
        "- **Sensing boundary**: the authors count a neighbour when its distance is < R; the paper's sensing "
        "set is d <= R, which safewing follows (no measurable effect).",
        "- **Stale neighbours**: the authors' code keeps a neighbour's row once it has been sensed; safewing "
        "builds rows only from pairs currently in range (with h~ a pair out of range contributes nothing).",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def cmd_reproduce(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    which = args.experiment
    sweep = sensing_sweep(out, workers=args.workers) if which in ("sensing-sweep", "all") else None
    twenty_numbers = twenty(out, workers=args.workers) if which in ("twenty", "all") else None
    example_numbers = examples(out) if which in ("examples", "all") else None
    path = write_report(out, sweep, twenty_numbers, example_numbers, time.perf_counter() - start)
    print(f"wrote {path}")
    unsafe = False
    if sweep:
        unsafe |= any(r["min_separation_m"] < 5.0 for r in sweep)
    if twenty_numbers:
        unsafe |= twenty_numbers["limited"]["min_separation_m"] < 5.0
    return 1 if unsafe else 0


def add_commands(sub) -> None:
    """Register ``reproduce`` and ``stress`` on the CLI's sub-parsers."""
    p = sub.add_parser("reproduce", help="reproduce the paper's experiments")
    p.add_argument("experiment", choices=("sensing-sweep", "twenty", "examples", "all"))
    p.add_argument("--out", required=True)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("stress", help="the discrete-time stress suite: dense traffic, converging circles, loitering")
    p.add_argument("--out", required=True)
    p.add_argument("--quick", action="store_true", help="the CI subset")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override every case, e.g. barrier.eps=100"
    )
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=cmd_stress)

    p = sub.add_parser("diagnose", help="trace the closest pair before a run's first separation violation")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", required=True)
    p.add_argument("--window", type=float, default=3.0, help="seconds traced before the violation")
    p.set_defaults(func=cmd_diagnose)


#: The stress suite: dense random traffic, converging circles that cross and then loiter at
#: their goals, several seeds. ``quick`` is the CI subset.
STRESS_CASES = {
    "full": [
        *[
            (
                f"random-100 seed {s}",
                "random-100",
                ["formation.size=4000", "formation.min_spacing=330", "sim.duration=120", f"sim.seed={s}"],
            )
            for s in (1, 2, 3)
        ],
        # The same traffic with a nominal that does not chatter by itself (the point controller's
        # heading gain k * distance / l saturates the turn rate at long range in discrete time).
        *[
            (
                f"random-100 heading-nominal seed {s}",
                "random-100",
                [
                    "formation.size=4000",
                    "formation.min_spacing=330",
                    "sim.duration=120",
                    f"sim.seed={s}",
                    "nominal.kind=heading",
                    "nominal.gain=0.5",
                ],
            )
            for s in (1, 2)
        ],
        *[
            (
                f"circle-{n} seed {s}",
                f"circle-{n}",
                ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=150", f"sim.seed={s}"],
            )
            for n in (50, 100)
            for s in (1, 2)
        ],
        (
            "circle-200 seed 1",
            "circle-200",
            ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=150", "sim.seed=1"],
        ),
    ],
    "quick": [
        (
            "random-100 seed 1",
            "random-100",
            ["formation.size=4000", "formation.min_spacing=330", "sim.duration=40", "sim.seed=1"],
        ),
        (
            "random-100 heading-nominal seed 1",
            "random-100",
            [
                "formation.size=4000",
                "formation.min_spacing=330",
                "sim.duration=40",
                "sim.seed=1",
                "nominal.kind=heading",
                "nominal.gain=0.5",
            ],
        ),
        (
            "circle-50 seed 1",
            "circle-50",
            ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=90", "sim.seed=1"],
        ),
    ],
}
STRESS_COLUMNS = (
    "case",
    "aircraft",
    "steps",
    "min_separation_m",
    "pairs_below_d_safe",
    "min_barrier",
    "infeasible_steps",
    "fallback_steps",
    "max_command_step_v",
    "max_command_step_omega",
    "max_command_step_zeta",
    "bound_flips_omega",
    "filter_bound_flips_omega",
    "longest_flip_streak_omega",
    "longest_filter_flip_streak_omega",
    "wall_time_s",
)


def stress(out: Path, quick: bool = False, overrides=(), workers: int | None = None) -> list[dict]:
    """Run the stress suite; write ``stress.csv`` and ``stress.md``; return the rows."""
    from .cli import _sweep_point, load_any

    cases = STRESS_CASES["quick" if quick else "full"]
    jobs = [(source, list(case_overrides) + list(overrides), False) for _, source, case_overrides in cases]
    load_any(*jobs[0][:2])  # bad overrides fail here, with exit code 2
    with ProcessPoolExecutor(max_workers=workers or None) as pool:
        summaries = list(pool.map(_sweep_point, jobs))
    rows = []
    for (label, _, _), s in zip(cases, summaries):
        rows.append(
            {
                "case": label,
                "aircraft": s["aircraft"],
                "steps": s["steps"],
                "min_separation_m": s["min_separation_m"],
                "pairs_below_d_safe": s["pairs_below_d_safe"],
                "min_barrier": s["min_barrier"],
                "infeasible_steps": s["infeasible_steps"],
                "fallback_steps": s["fallback_steps"],
                **{f"max_command_step_{k}": v for k, v in s["max_command_step"].items()},
                "bound_flips_omega": s["bound_flips"]["omega"],
                "filter_bound_flips_omega": s["filter_bound_flips"]["omega"],
                "longest_flip_streak_omega": s["longest_flip_streak"]["omega"],
                "longest_filter_flip_streak_omega": s["longest_filter_flip_streak"]["omega"],
                "wall_time_s": s["wall_time_s"],
            }
        )
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "stress.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=STRESS_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        f"# safewing stress suite ({'quick' if quick else 'full'}), overrides: {' '.join(overrides) or 'none'}",
        "",
        "| " + " | ".join(STRESS_COLUMNS) + " |",
        "|" + "---|" * len(STRESS_COLUMNS),
    ]
    for row in rows:
        lines.append(
            "| "
            + " | ".join(f"{row[c]:.4g}" if isinstance(row[c], float) else str(row[c]) for c in STRESS_COLUMNS)
            + " |"
        )
    (out / "stress.md").write_text("\n".join(lines) + "\n")
    return rows


def cmd_stress(args) -> int:
    rows = stress(Path(args.out), quick=args.quick, overrides=args.set, workers=args.workers)
    print((Path(args.out) / "stress.md").read_text(), end="")
    return 1 if any(row["pairs_below_d_safe"] for row in rows) else 0


DIAGNOSIS_COLUMNS = (
    "step",
    "t_s",
    "distance_m",
    "h",
    "amplitude_m2",
    "heading_difference_deg",
    "a_omega_i",
    "a_omega_j",
    "omega_i",
    "omega_j",
    "v_i",
    "v_j",
    "status_i",
    "status_j",
)


def diagnose(source: str, overrides, out: Path, window_s: float = 3.0) -> dict:
    """Trace the closest pair of a run in the steps before its first separation violation.

    Runs the scenario recording every step, takes the first state closer than d_safe (or the
    closest state of the run when there is none), and writes, for the pair involved and the
    ``window_s`` seconds before it: distance, barrier value, the amplitude ``|X + iY|`` of h_turn,
    heading difference, each aircraft's ``L_g h`` turn component and the commands
    (``diagnosis.csv``, ``diagnosis.png``, ``diagnosis.json``).
    """
    from scipy.spatial import cKDTree

    from .barriers import SensorCompatible, TurnBarrier, lie_derivative
    from .cli import load_any
    from .sensing import positions
    from .sim import build_barrier, simulate

    scenario = load_any(source, overrides)
    result = simulate(scenario)
    d_safe, dt = scenario.barrier.d_safe, scenario.sim.dt
    below = np.flatnonzero(result.min_separation < d_safe)
    violated = bool(below.size)
    k_end = int(below[0]) if violated else int(np.argmin(result.min_separation))
    k_end = min(k_end, result.u_safe.shape[0] - 1)
    p = positions(result.states[k_end])
    distance, index = cKDTree(p).query(p, k=2)
    first = int(np.argmin(distance[:, 1]))
    i, j = sorted((first, int(index[first, 1])))
    barrier = build_barrier(scenario).for_pairs(np.array([i]), np.array([j]))
    turn = barrier.barrier if isinstance(barrier, SensorCompatible) else barrier
    steps = np.arange(max(0, k_end - int(round(window_s / dt))), k_end + 1)
    x1, x2 = result.states[steps, i], result.states[steps, j]
    h, grad = barrier.value_and_grad(x1, x2)
    a1, a2 = lie_derivative(grad, x1, x2)
    if isinstance(turn, TurnBarrier):
        _, big_x, big_y = turn.sinusoid(x1, x2)
        amplitude = np.hypot(big_x, big_y)
    else:
        amplitude = np.full(len(steps), np.nan)
    heading = np.degrees(np.arctan2(np.sin(x1[:, 2] - x2[:, 2]), np.cos(x1[:, 2] - x2[:, 2])))
    u = result.u_safe[steps]
    status = result.status[steps]
    table = np.column_stack(
        [
            steps,
            steps * dt,
            np.linalg.norm(positions(x1) - positions(x2), axis=1),
            h,
            amplitude,
            heading,
            a1[:, 1],
            a2[:, 1],
            u[:, i, 1],
            u[:, j, 1],
            u[:, i, 0],
            u[:, j, 0],
            status[:, i],
            status[:, j],
        ]
    )
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "diagnosis.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(DIAGNOSIS_COLUMNS)
        writer.writerows(table.tolist())
    sign_flips = int(np.count_nonzero(np.diff(np.sign(a1[:, 1])) != 0))
    omega_span = 2.0 * scenario.vehicle.omega_max
    summary = {
        "scenario": scenario.name,
        "violated": violated,
        "step": k_end,
        "t_s": k_end * dt,
        "pair": [i, j],
        "separation_m": float(result.min_separation[k_end]),
        "h_at_window_start": float(h[0]),
        "h_at_end": float(h[-1]),
        "a_omega_sign_flips": sign_flips,
        "omega_bound_flips_i": int(np.count_nonzero(np.abs(np.diff(u[:, i, 1])) >= 0.98 * omega_span)),
        "omega_bound_flips_j": int(np.count_nonzero(np.abs(np.diff(u[:, j, 1])) >= 0.98 * omega_span)),
        "min_amplitude_m2": float(np.nanmin(amplitude)) if np.isfinite(amplitude).any() else None,
        "eps_m2": getattr(turn, "eps", None),
    }
    (out / "diagnosis.json").write_text(json.dumps(summary, indent=2) + "\n")
    fig = Figure(figsize=(8, 9), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    t = steps * dt
    axes[0].plot(t, table[:, 2], label="distance")
    axes[0].plot(t, h, label="h")
    axes[0].axhline(d_safe, color="red", ls="--", lw=0.8, label="D_s")
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[0].legend(fontsize=7)
    axes[0].set_title(
        f"{scenario.name}: aircraft {i} and {j}, {'violation' if violated else 'closest approach'} at t = {k_end * dt:.3f} s"
    )
    axes[1].semilogy(t, np.maximum(amplitude, 1e-6))
    axes[1].set_ylabel("|X + iY| [m^2]")
    axes[2].plot(t, a1[:, 1], lw=0.8, label=f"dh/dtheta, aircraft {i}")
    axes[2].plot(t, a2[:, 1], lw=0.8, label=f"dh/dtheta, aircraft {j}")
    axes[2].legend(fontsize=7)
    axes[3].plot(t, u[:, i, 1], lw=0.8, label=f"omega {i}")
    axes[3].plot(t, u[:, j, 1], lw=0.8, label=f"omega {j}")
    axes[3].set_ylabel("omega [rad/s]")
    axes[3].set_xlabel("t [s]")
    axes[3].legend(fontsize=7)
    fig.savefig(out / "diagnosis.png", dpi=110)
    return summary


def cmd_diagnose(args) -> int:
    summary = diagnose(args.scenario, args.set, Path(args.out), args.window)
    print(json.dumps(summary, indent=2))
    return 1 if summary["violated"] else 0
