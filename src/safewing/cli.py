"""The ``safewing`` command line: parse, call the library, write the run folder, exit code.

Exit codes: 0 ok; 1 a run ended with a separation below d_safe; 2 bad input (one line on
stderr, never a traceback).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .errors import SafewingError, ScenarioError

EXIT_OK, EXIT_UNSAFE, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    """A command-line usage error (printed as one line, exit code 2)."""


def load_any(source: str, overrides=(), authors_delta: bool = False):
    """A scenario from a TOML file, a built-in name or a SCRIMMAGE mission (.xml)."""
    from .scenarios import load_mission, load_scenario, scenario_from_dict, scenario_to_dict

    if source.lower().endswith(".xml"):
        scenario, ignored = load_mission(source, authors_delta=authors_delta)
        if ignored:
            print(f"safewing: warning: ignored mission tags: {', '.join(ignored)}", file=sys.stderr)
        if overrides:
            from .scenarios.io import apply_overrides

            data = apply_overrides(scenario_to_dict(scenario), overrides)
            scenario = scenario_from_dict(data, name=scenario.name)
        return scenario
    return load_scenario(source, overrides)


def write_run(result, directory: Path, figures: bool = True) -> dict:
    """Write scenario.toml, trajectory.npz, summary.json and the figures of a run."""
    from .metrics import summarize
    from .plots import write_run_figures
    from .scenarios import to_toml

    directory.mkdir(parents=True, exist_ok=True)
    (directory / "scenario.toml").write_text(to_toml(result.scenario))
    result.save(directory / "trajectory.npz")
    summary = summarize(result)
    (directory / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figures:
        write_run_figures(result, directory)
    return summary


def load_run(directory: Path):
    """A run folder's result, without re-running."""
    from .scenarios import load_scenario
    from .sim import SimResult

    for name in ("scenario.toml", "trajectory.npz"):
        if not (directory / name).is_file():
            raise ScenarioError(f"run folder: expected {directory / name} to exist, it does not")
    return SimResult.load(directory / "trajectory.npz", load_scenario(directory / "scenario.toml"))


def _progress_bar(label: str):
    if not sys.stderr.isatty():
        return None

    def show(done: int, total: int) -> None:
        width = 40
        filled = int(width * done / total)
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {100 * done // total:3d}%")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def is_unsafe(summary: dict) -> bool:
    """Whether a run's summary shows a separation below d_safe."""
    return summary["min_separation_m"] is not None and summary["min_separation_m"] < summary["d_safe_m"]


def _summary_line(summary: dict) -> str:
    separation = summary["min_separation_m"]
    shown = "n/a (one aircraft)" if separation is None else f"{separation:.3f} m"
    return (
        f"{summary['scenario']}: {summary['aircraft']} aircraft, {summary['steps']} steps, "
        f"min separation {shown} (d_safe {summary['d_safe_m']}), "
        f"fallback {summary['fallback_steps']}, infeasible {summary['infeasible_steps']}, "
        f"{summary['wall_time_s']:.1f} s"
    )


def cmd_run(args) -> int:
    from .sim import simulate

    scenario = load_any(args.scenario, args.set, args.authors_delta)
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    result = simulate(scenario, record_every=args.record_every, progress=_progress_bar(scenario.name))
    summary = write_run(result, out, figures=not args.no_plots)
    print(_summary_line(summary))
    print(f"wrote {out}")
    return EXIT_UNSAFE if is_unsafe(summary) else EXIT_OK


def cmd_plot(args) -> int:
    from .plots import write_run_figures

    directory = Path(args.run_dir)
    written = write_run_figures(load_run(directory), directory)
    print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK


def cmd_check(args) -> int:
    from .scenarios import scenario_to_dict, to_toml
    from .sim import build_barrier

    scenario = load_any(args.scenario, args.set, args.authors_delta)
    barrier = build_barrier(scenario)
    derived = {}
    if scenario.barrier.kind == "turn":
        inner = getattr(barrier, "barrier", barrier)
        derived["min_sensing_range_m"] = inner.min_sensing_range()
        derived["turn_radius_m"] = abs(inner.radius)
        derived["xi_m"] = getattr(barrier, "xi", None)
        derived["eps_m2"] = inner.eps
    if args.json:
        data = scenario_to_dict(scenario)
        print(json.dumps({"scenario": data, "derived": derived}, indent=2, default=_json_default))
    else:
        print(to_toml(scenario), end="")
        for key, value in derived.items():
            print(f"# {key} = {'none (unlimited sensing or plain barrier)' if value is None else f'{value:.4f}'}")
    return EXIT_OK


def _json_default(value):
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


def parse_grid(spec: str) -> tuple[str, list]:
    """``key=start:stop:count`` -> (key, values); integers stay integers."""
    key, sep, rest = spec.partition("=")
    parts = rest.split(":")
    if not sep or not key or len(parts) != 3:
        raise ScenarioError(f"--set: expected key=start:stop:count, got {spec!r}")
    try:
        count = int(parts[2])
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise ScenarioError(f"--set {key}: expected numbers start:stop:count, got {rest!r}") from None
    if count < 1:
        raise ScenarioError(f"--set {key}: expected a count >= 1, got {count}")
    values = np.linspace(start, stop, count)
    is_int = all("." not in p and "e" not in p.lower() for p in parts[:2]) and np.allclose(values, np.round(values))
    return key.strip(), [int(round(v)) for v in values] if is_int else [float(v) for v in values]


def _sweep_point(job):
    source, overrides, authors_delta = job
    from .metrics import summarize
    from .sim import simulate

    return summarize(simulate(load_any(source, overrides, authors_delta), record_every=1000))


def run_grid(source: str, base: list[str], grids: list[tuple[str, list]], authors_delta=False, workers=None):
    """Run every point of the grid in parallel; rows of (values..., summary)."""
    points = list(itertools.product(*(values for _, values in grids)))
    jobs = [
        (source, list(base) + [f"{key}={value!r}" for (key, _), value in zip(grids, point)], authors_delta)
        for point in points
    ]
    load_any(*jobs[0])  # validate once in this process: bad input fails fast with exit 2
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(jobs) == 1:
        summaries = [_sweep_point(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
            summaries = list(pool.map(_sweep_point, jobs))
    return points, summaries


SWEEP_COLUMNS = (
    "min_separation_m",
    "min_barrier",
    "pairs_below_d_safe",
    "fallback_steps",
    "infeasible_steps",
    "actuator_violations",
    "wall_time_s",
)


def cmd_sweep(args) -> int:
    from matplotlib.figure import Figure

    grids = [parse_grid(spec) for spec in args.grid]
    fixed = [spec for spec in args.set]
    out = Path(args.out)
    points, summaries = run_grid(args.scenario, fixed, grids, args.authors_delta, args.workers)
    out.mkdir(parents=True, exist_ok=True)
    keys = [key for key, _ in grids]
    with open(out / "sweep.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            keys + list(SWEEP_COLUMNS) + ["max_command_step_v", "max_command_step_omega", "max_command_step_zeta"]
        )
        for point, summary in zip(points, summaries):
            steps = summary["max_command_step"]
            writer.writerow(
                list(point) + [summary[c] for c in SWEEP_COLUMNS] + [steps["v"], steps["omega"], steps["zeta"]]
            )
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    x = [point[0] for point in points]
    ax.plot(x, [s["min_separation_m"] for s in summaries], "o-", ms=3)
    ax.axhline(summaries[0]["d_safe_m"], color="red", ls="--", lw=0.8, label="D_s")
    ax.set_xlabel(keys[0])
    ax.set_ylabel("minimum separation [m]")
    ax.legend()
    fig.savefig(out / "sweep.png", dpi=110)
    unsafe = sum(is_unsafe(s) for s in summaries)
    print(f"{len(points)} runs, {unsafe} below d_safe; wrote {out / 'sweep.csv'}")
    return EXIT_UNSAFE if unsafe else EXIT_OK


def cmd_list(args) -> int:
    from .scenarios import builtin_descriptions

    for name, text in builtin_descriptions().items():
        print(f"{name:22s} {text}")
    return EXIT_OK


def cmd_convert(args) -> int:
    from .scenarios import to_toml

    if not args.mission.lower().endswith(".xml"):
        raise ScenarioError(f"MISSION: expected a SCRIMMAGE mission .xml file, got {args.mission!r}")
    scenario = load_any(args.mission, (), args.authors_delta)
    Path(args.out).write_text(to_toml(scenario))
    print(f"wrote {args.out}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="safewing",
        description="Collision avoidance for fixed-wing UAV fleets with limited range sensing "
        "(control barrier functions, Squires et al. ICRA 2021).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scenario_args(p):
        p.add_argument(
            "scenario", help="a scenario .toml file, a built-in name (safewing list) or a SCRIMMAGE mission .xml"
        )
        p.add_argument(
            "--set", action="append", default=[], metavar="KEY=VALUE", help="override a key, e.g. sensing.range=350"
        )
        p.add_argument(
            "--authors-delta",
            action="store_true",
            help="missions: pass delta through the authors' degrees-to-radians conversion",
        )

    p = sub.add_parser("run", help="run a scenario and write its run folder")
    scenario_args(p)
    p.add_argument("--out", help="run folder (default runs/NAME)")
    p.add_argument("--record-every", type=int, default=1, help="record states every N steps (metrics see every step)")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("check", help="validate a scenario and print it resolved, with R_min and xi")
    scenario_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("sweep", help="run a grid of one or more keys in parallel")
    p.add_argument("scenario")
    p.add_argument("--set", dest="grid", action="append", default=[], metavar="KEY=START:STOP:COUNT", required=True)
    p.add_argument("--fix", dest="set", action="append", default=[], metavar="KEY=VALUE", help="a fixed override")
    p.add_argument("--out", required=True)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--authors-delta", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("plot", help="redraw the figures of a run folder from trajectory.npz")
    p.add_argument("run_dir")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("convert", help="convert a SCRIMMAGE mission to a scenario TOML")
    p.add_argument("mission")
    p.add_argument("--out", required=True)
    p.add_argument("--authors-delta", action="store_true")
    p.set_defaults(func=cmd_convert)

    from . import experiments

    experiments.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SafewingError, OSError) as exc:
        print(f"safewing: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
