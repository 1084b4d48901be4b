"""Commands on one scenario and its run folder: run, check, sweep, plot, list, convert."""

from __future__ import annotations

import argparse
import itertools
import json
import math
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import check_replaceable, replace_file, staged_folder
from ..campaign import grid, run_job
from ..errors import RunFolderError, ScenarioError
from ..executors import open_local_executor, run_jobs
from ..metrics import flat_summary
from ..plots import new_figure, plot_sweep, save_figure, write_run_figures
from ..runs import check_writable, is_unsafe, load_any, load_run, summary_line, write_run
from ..scenarios import (
    Scenario,
    auto_record_every,
    builtin_descriptions,
    check_run_size,
    scenario_to_dict,
    to_scn,
    to_toml,
    unsafe_start_pairs,
)
from ..scenarios.bluesky_scn import with_origin
from ..scenarios.build import build_barrier, resolve
from ..sim import simulate
from ..tables import write_csv
from ._common import (
    EXIT_OK,
    EXIT_UNSAFE,
    Progress,
    Subparsers,
    add_output_args,
    add_scenario_args,
    compile_notice,
    replay_hooks,
    warn,
)

#: The files a sweep folder holds: ``sweep --force`` replaces a folder holding nothing else.
SWEEP_FILES = ("sweep.csv", "sweep.png")
#: Columns of ``sweep.csv`` after the grid keys (keys of :func:`safewing.metrics.flat_summary`).
SWEEP_COLUMNS = (
    "min_separation_m",
    "min_barrier",
    "pairs_below_d_safe",
    "fallback_steps",
    "infeasible_steps",
    "actuator_violations",
    "wall_time_s",
    "max_command_step_v",
    "max_command_step_omega",
    "max_command_step_zeta",
)


def register(subparsers: Subparsers) -> None:
    """Add run, check, sweep, plot, list and convert."""
    p = subparsers.add_parser("run", help="run a scenario and write its run folder")
    add_scenario_args(p)
    add_output_args(p, required=False)
    p.add_argument(
        "--record-every",
        default="auto",
        help="record states every N steps (metrics see every step); default auto: every step while the "
        "recorded arrays fit in 256 MiB, else the smallest N that fits",
    )
    p.add_argument("--no-plots", action="store_true")
    p.add_argument(
        "--allow-unsafe-start",
        action="store_true",
        help="run even when aircraft start closer than d_safe or with h < 0 (outside the guarantee)",
    )
    p.add_argument("--replay", action="store_true", help="also record what a replay needs and write replay.html")
    p.set_defaults(func=cmd_run)

    p = subparsers.add_parser("check", help="validate a scenario and print it resolved, with R_min and xi")
    add_scenario_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_check)

    p = subparsers.add_parser("sweep", help="run a grid of one or more keys in parallel")
    p.add_argument("scenario")
    p.add_argument("--set", dest="grid", action="append", default=[], metavar="KEY=START:STOP:COUNT", required=True)
    p.add_argument("--fix", dest="set", action="append", default=[], metavar="KEY=VALUE", help="a fixed override")
    add_output_args(p)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--authors-delta", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser("plot", help="redraw the figures of a run folder from trajectory.npz")
    p.add_argument("run_dir")
    p.set_defaults(func=cmd_plot)

    p = subparsers.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=cmd_list)

    p = subparsers.add_parser(
        "convert",
        help="convert a SCRIMMAGE mission (.xml) or a BlueSky scenario (.scn) to TOML, or a scenario to .scn",
    )
    p.add_argument("source", help="a .xml mission, a .scn BlueSky scenario, a .toml scenario or a built-in")
    p.add_argument("--out", required=True, help="FILE.toml, or FILE.scn for BlueSky")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.add_argument("--authors-delta", action="store_true")
    p.add_argument(
        "--origin",
        metavar="LAT,LON[,ALT]",
        help="the geodetic origin of the plane (degrees, degrees, m above the ellipsoid, default 0): for a .scn "
        "output (default the scenario's [vehicle.jsbsim] origin) or a .scn source (default its aircraft's centre)",
    )
    p.set_defaults(func=cmd_convert)


def _safe_name(name: str) -> str:
    """A scenario name as one folder name: letters, digits, '-' and '_' only, never empty."""
    cleaned = re.sub(r"_+", "_", "".join(c if c.isalnum() or c in "-_" else "_" for c in name)).strip("_")
    return cleaned or "scenario"


def _load(args: argparse.Namespace) -> Scenario:
    return load_any(args.scenario, args.set, args.authors_delta, warn=warn)


def _record_every(text: str, scenario: Scenario) -> int:
    """``--record-every``: an integer >= 1, or "auto" (:func:`safewing.scenarios.auto_record_every`)."""
    if text == "auto":
        return auto_record_every(scenario)
    try:
        every = int(text)
    except ValueError:
        every = 0
    if every < 1:
        raise ScenarioError(f"--record-every: expected 'auto' or an integer >= 1, got {text!r}")
    return every


def cmd_run(args: argparse.Namespace) -> int:
    """``safewing run``: fly a scenario and write its run folder."""
    scenario = resolve(_load(args))
    args.record_every = _record_every(args.record_every, scenario)
    check_run_size(scenario, args.record_every)
    _check_start(scenario, args.allow_unsafe_start)
    out = Path(args.out) if args.out is not None else Path("runs") / _safe_name(scenario.name)
    check_writable(out, args.force)
    compile_notice(args.quiet)
    recorders, replay = replay_hooks(args.replay)
    progress = Progress(scenario.name, args.quiet)
    progress(0, scenario.steps)
    result = simulate(scenario, record_every=args.record_every, recorders=recorders, progress=progress)
    summary = write_run(result, out, figures=not args.no_plots, force=args.force, replay=replay)
    print(summary_line(summary))
    print(f"wrote {out}")
    return EXIT_UNSAFE if is_unsafe(summary) else EXIT_OK


def _check_start(scenario: Scenario, allowed: bool) -> None:
    """Refuse (or, when allowed, warn about) aircraft that start unsafe: the guarantee assumes h >= 0."""
    pairs = unsafe_start_pairs(scenario, build_barrier(scenario))
    if not pairs:
        return
    first = pairs[0]
    what = (
        f"{first.distance:.3f} m apart (d_safe = {scenario.barrier.d_safe:g} m)"
        if first.too_close
        else f"with h = {first.h:.4g} m < 0"
    )
    text = (
        f"aircraft[{first.first}], aircraft[{first.second}]: expected a safe start (the guarantee assumes "
        f"h >= 0 and distance >= d_safe), got {len(pairs)} unsafe pair(s), the first {what}"
    )
    if not allowed:
        raise ScenarioError(f"{text}; pass --allow-unsafe-start to run it anyway")
    warn(text)


def cmd_plot(args: argparse.Namespace) -> int:
    """``safewing plot``: redraw the figures of a run folder from its arrays."""
    directory = Path(args.run_dir)
    written = write_run_figures(load_run(directory), directory)
    print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    """``safewing check``: print a scenario resolved, with the barrier's derived numbers."""
    scenario = resolve(_load(args))
    # d_safe_m is D_s, what the metrics measure, and buffer_m the robustness margin the barrier
    # certifies on top of it: summary.json's d_safe_m and margin_m.
    derived = build_barrier(scenario).derived()
    if args.json:
        data = scenario_to_dict(scenario)
        print(json.dumps({"scenario": data, "derived": derived}, indent=2, default=_json_default))
    else:
        print(to_toml(scenario), end="")
        for key, value in derived.items():
            print(f"# {key} = {value:.4f}")
    return EXIT_OK


def _json_default(value: object) -> object:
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
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ScenarioError(f"--set {key}: expected finite start and stop, got {rest!r}")
    values = np.linspace(start, stop, count)
    is_int = all("." not in p and "e" not in p.lower() for p in parts[:2]) and np.allclose(values, np.round(values))
    return key.strip(), [int(round(v)) for v in values] if is_int else [float(v) for v in values]


def cmd_sweep(args: argparse.Namespace) -> int:
    """``safewing sweep``: fly a grid of one or more keys; write sweep.csv and sweep.png."""
    axes = [parse_grid(spec) for spec in args.grid]
    out = Path(args.out)
    check_writable(out, args.force)
    check_replaceable(out, SWEEP_FILES, "safewing sweep")
    jobs = grid(args.scenario, axes, args.set, authors_delta=args.authors_delta)
    compile_notice(args.quiet)
    with open_local_executor(args.workers, len(jobs)) as executor:
        summaries = run_jobs(run_job, jobs, executor, progress=Progress("sweep", args.quiet, unit="runs"))
    keys = [key for key, _ in axes]
    points = list(_points(axes))
    rows = [
        {**dict(zip(keys, point, strict=True)), **flat_summary(s)} for point, s in zip(points, summaries, strict=True)
    ]
    # Built beside --out and swapped in when complete: an interrupt leaves the previous folder.
    with staged_folder(out, SWEEP_FILES, "safewing sweep") as staging:
        write_csv(staging / "sweep.csv", rows, [*keys, *SWEEP_COLUMNS])
        fig = new_figure(figsize=(6, 4), layout="constrained")
        plot_sweep(fig.subplots(), keys, points, [s["min_separation_m"] for s in summaries], summaries[0]["d_safe_m"])
        save_figure(fig, staging / "sweep.png")
    unsafe = sum(is_unsafe(s) for s in summaries)
    print(f"{len(points)} runs, {unsafe} below d_safe; wrote {out / 'sweep.csv'}")
    return EXIT_UNSAFE if unsafe else EXIT_OK


def _points(axes: Sequence[tuple[str, Sequence[Any]]]) -> Iterator[tuple[Any, ...]]:
    """The grid's points in the order of :func:`safewing.campaign.grid` (the last key varies fastest)."""
    return itertools.product(*(values for _, values in axes))


def cmd_list(args: argparse.Namespace) -> int:
    """``safewing list``: name and describe the built-in scenarios."""
    for name, text in builtin_descriptions().items():
        print(f"{name:22s} {text}")
    return EXIT_OK


def cmd_convert(args: argparse.Namespace) -> int:
    """``safewing convert``: a mission or BlueSky scenario as TOML, or a scenario as BlueSky ``.scn``."""
    source, target = Path(args.source), Path(args.out)
    if target.exists() and source.exists() and target.resolve() == source.resolve():
        raise RunFolderError(f"--out: {target} is the mission itself (the source); choose another file")
    to_bluesky = target.suffix.lower() == ".scn"
    if target.suffix.lower() not in (".toml", ".scn"):
        raise ScenarioError(f"--out: expected a .toml or .scn file, got {args.out!r}")
    if not to_bluesky and source.suffix.lower() not in (".xml", ".scn"):
        raise ScenarioError(
            f"SOURCE: expected a SCRIMMAGE mission .xml or a BlueSky .scn file for a .toml output, got {args.source!r}"
        )
    from_bluesky = source.suffix.lower() == ".scn"
    if args.origin is not None and not (to_bluesky or from_bluesky):
        raise ScenarioError(f"--origin: expected a .scn source or output, got {args.source!r} and {args.out!r}")
    origin = _origin(args.origin) if args.origin is not None else None
    if target.exists() and not args.force:
        raise RunFolderError(f"--out: {target} exists (pass --force to replace it)")
    scenario = load_any(args.source, (), args.authors_delta, warn=warn, origin=origin if from_bluesky else None)
    if to_bluesky:
        if origin is not None:
            scenario = with_origin(scenario, *origin)
        text = to_scn(scenario)
    else:
        text = to_toml(scenario)
    replace_file(target, lambda path: path.write_text(text, encoding="utf-8"))
    print(f"wrote {target}")
    return EXIT_OK


def _origin(text: str) -> tuple[float, float, float]:
    """``--origin LAT,LON[,ALT]``: degrees, degrees, metres."""
    parts = text.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise ScenarioError(f"--origin: expected LAT,LON[,ALT] (degrees, degrees, metres), got {text!r}")
    if not (-89.0 <= values[0] <= 89.0 and -180.0 <= values[1] <= 180.0):
        raise ScenarioError(f"--origin: expected a latitude in [-89, 89] and a longitude in [-180, 180], got {text!r}")
    return values[0], values[1], values[2] if len(values) == 3 else 0.0
