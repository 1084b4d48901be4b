"""The ``safewing`` command line: parse, call the library, exit code. Nothing imports this module.

Exit codes: 0 ok; 1 a run ended with a separation below d_safe; 2 bad input (one line on
stderr, never a traceback); 3 an internal error (one line, and where the traceback was written;
``--debug`` prints it); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM, stopped as cleanly).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from . import experiments
from .campaign import grid, run_job
from .errors import RunFolderError, SafewingError, ScenarioError
from .executors import open_local_executor, run_jobs
from .methods import METHODS
from .metrics import flat_summary
from .plots import new_figure, write_run_figures
from .runs import check_writable, is_unsafe, load_any, load_run, summary_line, write_run
from .scenarios import (
    Scenario,
    auto_record_every,
    builtin_descriptions,
    check_run_size,
    scenario_to_dict,
    to_toml,
    unsafe_start_pairs,
)
from .scenarios.build import build_barrier, resolve
from .sim import simulate
from .tables import write_csv

EXIT_OK, EXIT_UNSAFE, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
#: Exit code after SIGTERM (128 + 15, the shell's convention).
EXIT_TERMINATED = 143


class _Terminated(KeyboardInterrupt):
    """SIGTERM, turned into the interruption that Ctrl-C raises, so that it stops as cleanly."""


def _on_sigterm(signum, frame) -> None:
    raise _Terminated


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


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # argparse API
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    """A command-line usage error (printed as one line, exit code 2)."""


def _warn(text: str) -> None:
    print(f"safewing: warning: {text}", file=sys.stderr)


class _Progress:
    """A bar on a terminal; elsewhere a plain line every few seconds; nothing with --quiet."""

    def __init__(self, label: str, quiet: bool, every_s: float = 5.0):
        self.label, self.quiet, self.every_s = label, quiet, every_s
        self.tty = sys.stderr.isatty()
        self.last = time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        if self.tty:
            width = 40
            filled = int(width * done / total)
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {100 * done // total:3d}%")
            if done == total:
                sys.stderr.write("\n")
            sys.stderr.flush()
        elif time.monotonic() - self.last >= self.every_s or done == total:
            self.last = time.monotonic()
            print(f"{self.label}: {done}/{total} steps ({100 * done // total}%)", file=sys.stderr, flush=True)


def _compile_notice(quiet: bool) -> None:
    """Say once that numba compiles the solver when its cache is cold (a silent pause otherwise)."""
    from .filters import qp_kernel

    cache = Path(qp_kernel.__file__).parent / "__pycache__"
    if not quiet and not any(cache.glob("qp_kernel._solve_batch_kernel*.nbi")):
        print("safewing: compiling the solver once (about 10 s; cached afterwards)", file=sys.stderr, flush=True)


def _safe_name(name: str) -> str:
    """A scenario name as one folder name: letters, digits, '-' and '_' only, never empty."""
    import re

    cleaned = re.sub(r"_+", "_", "".join(c if c.isalnum() or c in "-_" else "_" for c in name)).strip("_")
    return cleaned or "scenario"


def _load(args) -> Scenario:
    return load_any(args.scenario, args.set, args.authors_delta, warn=_warn)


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


def cmd_run(args) -> int:
    scenario = resolve(_load(args))
    args.record_every = _record_every(args.record_every, scenario)
    check_run_size(scenario, args.record_every)
    _check_start(scenario, args.allow_unsafe_start)
    out = Path(args.out) if args.out is not None else Path("runs") / _safe_name(scenario.name)
    check_writable(out, args.force)
    _compile_notice(args.quiet)
    recorders, replay = _replay_hooks(args.replay)
    progress = _Progress(scenario.name, args.quiet)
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
    _warn(text)


def cmd_plot(args) -> int:
    directory = Path(args.run_dir)
    written = write_run_figures(load_run(directory), directory)
    print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK


def cmd_check(args) -> int:
    scenario = resolve(_load(args))
    derived = build_barrier(scenario).derived()
    # The barrier certifies D_s + margin (its d_safe_m); the metrics keep measuring D_s.
    derived["robustness_margin_m"] = float(scenario.robustness.margin)
    if args.json:
        data = scenario_to_dict(scenario)
        print(json.dumps({"scenario": data, "derived": derived}, indent=2, default=_json_default))
    else:
        print(to_toml(scenario), end="")
        for key, value in derived.items():
            print(f"# {key} = {value:.4f}")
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
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ScenarioError(f"--set {key}: expected finite start and stop, got {rest!r}")
    values = np.linspace(start, stop, count)
    is_int = all("." not in p and "e" not in p.lower() for p in parts[:2]) and np.allclose(values, np.round(values))
    return key.strip(), [int(round(v)) for v in values] if is_int else [float(v) for v in values]


def cmd_sweep(args) -> int:
    axes = [parse_grid(spec) for spec in args.grid]
    out = Path(args.out)
    check_writable(out, args.force)
    jobs = grid(args.scenario, axes, args.set, authors_delta=args.authors_delta)
    _compile_notice(args.quiet)
    with open_local_executor(args.workers, len(jobs)) as executor:
        summaries = run_jobs(run_job, jobs, executor)
    keys = [key for key, _ in axes]
    points = [point for point in _points(axes)]
    rows = [{**dict(zip(keys, point)), **flat_summary(s)} for point, s in zip(points, summaries)]
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "sweep.csv", rows, [*keys, *SWEEP_COLUMNS])
    fig = new_figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot([point[0] for point in points], [s["min_separation_m"] for s in summaries], "o-", ms=3, label="safewing")
    ax.axhline(summaries[0]["d_safe_m"], color="red", ls="--", lw=0.8, label="D_s")
    ax.set_xlabel(keys[0])
    ax.set_ylabel("minimum separation [m]")
    ax.legend()
    fig.savefig(out / "sweep.png", dpi=110)
    unsafe = sum(is_unsafe(s) for s in summaries)
    print(f"{len(points)} runs, {unsafe} below d_safe; wrote {out / 'sweep.csv'}")
    return EXIT_UNSAFE if unsafe else EXIT_OK


def _points(axes):
    import itertools

    return itertools.product(*(values for _, values in axes))


def cmd_list(args) -> int:
    for name, text in builtin_descriptions().items():
        print(f"{name:22s} {text}")
    return EXIT_OK


def cmd_convert(args) -> int:
    if not args.mission.lower().endswith(".xml"):
        raise ScenarioError(f"MISSION: expected a SCRIMMAGE mission .xml file, got {args.mission!r}")
    source, target = Path(args.mission), Path(args.out)
    if target.exists() and source.exists() and target.resolve() == source.resolve():
        raise RunFolderError(f"--out: {target} is the mission itself; choose another file")
    if target.exists() and not args.force:
        raise RunFolderError(f"--out: {target} exists (pass --force to replace it)")
    scenario = load_any(args.mission, (), args.authors_delta, warn=_warn)
    text = to_toml(scenario)
    partial = target.with_name(f".{target.name}.partial")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, target)
    print(f"wrote {target}")
    return EXIT_OK


def _executor(args, jobs: int):
    return open_local_executor(getattr(args, "workers", None), jobs)


def cmd_reproduce(args) -> int:
    out = Path(args.out)
    check_writable(out, args.force)
    out.mkdir(parents=True, exist_ok=True)
    _compile_notice(args.quiet)
    start = time.perf_counter()
    which = args.experiment
    with _executor(args, 64) as executor:
        sweep = experiments.sensing_sweep(out, executor=executor) if which in ("sensing-sweep", "all") else None
        twenty = experiments.twenty(out, executor=executor) if which in ("twenty", "all") else None
    example_numbers = experiments.examples(out) if which in ("examples", "all") else None
    path = experiments.write_report(out, sweep, twenty, example_numbers, time.perf_counter() - start)
    print(f"wrote {path}")
    unsafe = False
    if sweep:
        unsafe |= any(r["min_separation_m"] < 5.0 for r in sweep)
    if twenty:
        unsafe |= twenty["limited"]["min_separation_m"] < 5.0
    return EXIT_UNSAFE if unsafe else EXIT_OK


def cmd_stress(args) -> int:
    out = Path(args.out)
    check_writable(out, args.force)
    _compile_notice(args.quiet)
    with _executor(args, 16) as executor:
        rows = experiments.stress(out, quick=args.quick, overrides=args.set, executor=executor)
    print((out / "stress.md").read_text(), end="")
    return EXIT_UNSAFE if any(row["pairs_below_d_safe"] for row in rows) else EXIT_OK


def cmd_diagnose(args) -> int:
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
    found = experiments.diagnose_run(
        args.scenario, args.set, out, args.window, args.coupling_distance, args.coupling_time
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


# --- campaign commands (issue #13) ---


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m{rest % 60:02d}s" if hours else f"{rest // 60}m{rest % 60:02d}s"


class _CampaignProgress:
    """Jobs done/total, failures and ETA: a live line on a terminal, a plain line every few seconds elsewhere."""

    def __init__(self, quiet: bool, every_s: float = 5.0):
        self.quiet, self.every_s = quiet, every_s
        self.tty = sys.stderr.isatty()
        self.start = self.last = time.monotonic()
        self.first: int | None = None

    def __call__(self, done: int, total: int, failed: int) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        if self.first is None:
            self.first = done
        ran, elapsed = done - self.first, now - self.start
        eta = (total - done) * elapsed / ran if ran else math.inf
        text = f"campaign: {done}/{total} jobs ({100 * done // max(1, total)}%), {failed} failed, ETA {_duration(eta)}"
        if self.tty:
            sys.stderr.write("\r" + text + ("\n" if done == total else ""))
            sys.stderr.flush()
        elif now - self.last >= self.every_s or done == total or ran == 0:
            self.last = now
            print(text, file=sys.stderr, flush=True)


def cmd_campaign_run(args) -> int:
    from .campaign.driver import expand, run_campaign
    from .campaign.ledger import LEDGER_NAME, read_rows
    from .campaign.spec import load_spec

    spec = load_spec(args.spec)
    jobs = expand(spec)
    executor = "dask" if args.scheduler is not None and args.executor is None else (args.executor or "process")
    _compile_notice(args.quiet)
    outcome = run_campaign(
        spec,
        args.out,
        executor=executor,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=_CampaignProgress(args.quiet),
        jobs=jobs,
    )
    _, rows = read_rows(Path(args.out) / LEDGER_NAME)
    los = sum(1 for r in rows if r["filtered"] and r["status"] == "done" and is_unsafe(r))
    print(
        f"{outcome.total} jobs: {outcome.skipped} already done, {outcome.ran} run on {outcome.executor} "
        f"({outcome.batch} per task) in {outcome.wall_time_s:.1f} s ({outcome.jobs_per_second:.2f} jobs/s), "
        f"{outcome.failed} failed; {los} filtered runs below d_safe; wrote {Path(args.out) / LEDGER_NAME}"
    )
    if outcome.failed:
        print(f"safewing: error: {outcome.failed} jobs failed (their errors are in the ledger)", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_UNSAFE if los else EXIT_OK


def cmd_campaign_check(args) -> int:
    from .campaign.driver import batch_size, estimate, expand
    from .campaign.spec import load_spec

    spec = load_spec(args.spec)
    jobs = expand(spec)
    workers = args.workers or os.cpu_count() or 1
    points = len(spec.points())
    print(
        f"campaign {spec.name}: {len(spec.classes)} classes x {points} grid points x {spec.draws} draws"
        f"{' x 2 (unfiltered twins)' if spec.baseline else ''} = {len(jobs)} jobs, "
        f"{batch_size(spec, jobs, workers)} per task; digest {spec.digest[:12]}"
    )
    for label in spec.labels():
        print(f"  grid point: {label}")
    if args.no_calibrate:
        return EXIT_OK
    _compile_notice(False)
    numbers = estimate(spec, jobs, workers, calibration_steps=200 if args.quick else None)
    for name, per_step in numbers["per_step_s"].items():
        print(
            f"  {name}: {1e3 * per_step['filtered']:.4f} ms per job-step filtered, "
            f"{1e3 * per_step['unfiltered']:.4f} unfiltered ({numbers['calibrated_on'][name]} jobs flown packed)"
        )
    print(
        f"estimate: {_duration(numbers['serial_s'])} serial, {_duration(numbers['wall_s'])} on {workers} workers "
        f"(calibrated on {'the first 200 steps of ' if args.quick else ''}the first task of each class; "
        "ideal scaling, start-up not included)"
    )
    return EXIT_OK


def cmd_campaign_report(args) -> int:
    from .campaign.report import write_report

    print(f"wrote {write_report(args.campaign_dir)}")
    return EXIT_OK


def cmd_campaign_rerun(args) -> int:
    from .campaign.driver import rerun

    recorders, replay = _replay_hooks(args.replay)
    summary, item = rerun(
        args.campaign_dir,
        args.key,
        args.out,
        force=args.force,
        figures=not args.no_plots,
        recorders=recorders,
        replay=replay,
    )
    flown = "filtered" if item.job.filtered else "unfiltered (nominal commands clipped to the box)"
    print(f"{item.key[:12]} {item.encounter_class} {item.point_label} draw {item.draw}, {flown}")
    print(summary_line(summary))
    print(f"wrote {args.out}")
    return EXIT_UNSAFE if is_unsafe(summary) else EXIT_OK


# --- replay commands (issue #15) ---


def _replay_hooks(wanted: bool):
    """``safewing run --replay``: the replay recorder and the writer of ``replay.html`` (or nothing)."""
    if not wanted:
        return (), None
    from .replay import ReplayRecorder, write_replay

    return [ReplayRecorder()], lambda result, folder: write_replay(result, Path(folder) / "replay.html")


def _refuse_existing(out: Path, force: bool, suffixes: tuple[str, ...]) -> None:
    if out.suffix.lower() not in suffixes:
        raise RunFolderError(f"--out: expected a file ending in {' or '.join(suffixes)}, got {str(out)!r}")
    if out.exists() and not force:
        raise RunFolderError(f"--out: {out} exists (pass --force to replace it)")


def cmd_replay(args) -> int:
    from .replay import write_replay

    directory = Path(args.run_dir)
    out = Path(args.out) if args.out is not None else directory / "replay.html"
    _refuse_existing(out, args.force, (".html", ".htm"))
    result = load_run(directory)
    if "replay.frame_offsets" not in result.extras:
        _warn(
            f"{directory} was run without the replay recorder (safewing run --replay): the page shows "
            "positions, statuses and sensed pairs, but no h~ and no active rows"
        )
    path = write_replay(result, out, stride=args.stride)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return EXIT_OK


class _FrameProgress(_Progress):
    """The progress display of ``safewing animate`` (frames, not steps)."""

    def __call__(self, done: int, total: int) -> None:
        if self.tty or self.quiet:
            return super().__call__(done, total)
        if time.monotonic() - self.last >= self.every_s or done == total:
            self.last = time.monotonic()
            print(f"{self.label}: {done}/{total} frames ({100 * done // total}%)", file=sys.stderr, flush=True)


def cmd_animate(args) -> int:
    from .replay import write_animation

    out = Path(args.out)
    _refuse_existing(out, args.force, (".gif", ".mp4"))
    result = load_run(Path(args.run_dir))
    frames = write_animation(
        result, out, fps=args.fps, stride=args.stride, max_frames=args.max_frames,
        progress=_FrameProgress(f"animate {out.name}", args.quiet),
    )  # fmt: skip
    print(f"wrote {out} ({frames} frames, {out.stat().st_size / 1e6:.2f} MB)")
    return EXIT_OK


# --- comparison commands (issue #17) ---


def cmd_compare(args) -> int:
    from .compare import compare, load_specs, write_comparison

    methods = [name.strip() for name in args.methods.split(",") if name.strip()]
    scenarios = load_specs(args.spec, args.set)
    out = Path(args.out)
    check_writable(out, args.force)
    _compile_notice(args.quiet)

    def report(index, item):
        name, run = item
        if not args.quiet:
            s = run.summary
            print(f"{name} {run.method}: min separation {s['min_separation_m']} m, "
                  f"{s['pairs_below_d_safe']} pairs below D_s, arrived {run.extra['arrival_fraction']}, "
                  f"mean delay {run.extra['mean_delay_s']} s, {run.extra['throughput']:.0f} aircraft-steps/s",
                  file=sys.stderr, flush=True)  # fmt: skip

    with _executor(args, len(scenarios) * len(methods)) as executor:
        comparison = compare(scenarios, methods, executor=executor, on_result=report)
    for name, reason in comparison.skipped.items():
        print(f"safewing: skipped method {name}: {reason}", file=sys.stderr)
    overrides = [f"--set {item}" for item in args.set]
    line = " ".join(["safewing compare", args.spec, "--methods", ",".join(methods), *overrides, "--out", args.out])
    written = write_comparison(comparison, out, command=line)
    print(f"wrote {written[1]} and {len(written) - 1} more files")
    own = [row for row in comparison.rows if row["method"].startswith("safewing")]
    unsafe = any(row["pairs_below_d_safe"] for row in own)
    return EXIT_UNSAFE if unsafe else EXIT_OK


def cmd_bluesky_plugin_path(args) -> int:
    from .adapters import bluesky_plugin_path

    print(bluesky_plugin_path())
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="safewing",
        description="Collision avoidance for fixed-wing UAV fleets with limited range sensing "
        "(control barrier functions, Squires et al. ICRA 2021).",
    )
    parser.add_argument("--debug", action="store_true", help="print the traceback of an internal error")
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

    def output_args(p, required=True):
        p.add_argument("--out", required=required, help="output folder")
        p.add_argument("--force", action="store_true", help="replace an existing non-empty output")
        p.add_argument("--quiet", action="store_true", help="no progress display")

    p = sub.add_parser("run", help="run a scenario and write its run folder")
    scenario_args(p)
    output_args(p, required=False)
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

    p = sub.add_parser("check", help="validate a scenario and print it resolved, with R_min and xi")
    scenario_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("sweep", help="run a grid of one or more keys in parallel")
    p.add_argument("scenario")
    p.add_argument("--set", dest="grid", action="append", default=[], metavar="KEY=START:STOP:COUNT", required=True)
    p.add_argument("--fix", dest="set", action="append", default=[], metavar="KEY=VALUE", help="a fixed override")
    output_args(p)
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
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.add_argument("--authors-delta", action="store_true")
    p.set_defaults(func=cmd_convert)

    p = sub.add_parser("reproduce", help="reproduce the paper's experiments")
    p.add_argument("experiment", choices=("sensing-sweep", "twenty", "examples", "all"))
    output_args(p)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("stress", help="the discrete-time stress suite: dense traffic, converging circles, loitering")
    output_args(p)
    p.add_argument("--quick", action="store_true", help="the CI subset")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override every case, e.g. barrier.eps=100"
    )
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=cmd_stress)

    p = sub.add_parser(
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
    output_args(p)
    p.add_argument("--window", type=float, default=3.0, help="seconds traced before the violation")
    p.add_argument("--coupling-distance", type=float, default=None, metavar="M",
                   help="stuck groups: a sensed pair closer than M is coupled (default 2 v_max/omega_max)")  # fmt: skip
    p.add_argument("--coupling-time", type=float, default=10.0, metavar="S",
                   help="stuck groups: coupled time in a stuck time that joins two aircraft (default 10)")  # fmt: skip
    p.set_defaults(func=cmd_diagnose)

    # --- campaign parsers (issue #13) ---
    p = sub.add_parser(
        "campaign",
        help="Monte Carlo campaigns: campaign run SPEC --out DIR | check SPEC | report DIR | rerun DIR KEY --out RUN",
    )
    campaign = p.add_subparsers(dest="campaign_command", required=True, parser_class=_Parser)
    q = campaign.add_parser("run", help="run or resume a campaign into a folder (ledger DIR/campaign.sqlite)")
    q.add_argument("spec", help="a campaign .toml file (see campaigns/pairs.toml)")
    q.add_argument("--out", required=True, help="campaign folder; re-running the same command resumes")
    q.add_argument("--executor", choices=("serial", "process", "dask"), default=None,
                   help="default: process (all cores); dask starts a LocalCluster on 127.0.0.1")  # fmt: skip
    q.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="a running Dask scheduler tcp://HOST:PORT (trusted only; tls:// + Dask security)")  # fmt: skip
    q.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    q.add_argument("--quiet", action="store_true", help="no progress display")
    q.set_defaults(func=cmd_campaign_run)
    q = campaign.add_parser("check", help="validate a campaign file; job count and a run-time estimate")
    q.add_argument("spec")
    q.add_argument("--workers", type=int, default=None, help="workers the estimate assumes (default: all cores)")
    q.add_argument("--no-calibrate", action="store_true", help="only validate and count (no timing runs)")
    q.add_argument("--quick", action="store_true", help="calibrate on 200 steps instead of all of draw 0")
    q.set_defaults(func=cmd_campaign_check)
    q = campaign.add_parser("report", help="write DIR/report.md and figures from a campaign's ledger")
    q.add_argument("campaign_dir")
    q.set_defaults(func=cmd_campaign_report)
    q = campaign.add_parser("rerun", help="fly one job of a campaign again as an ordinary run folder")
    q.add_argument("campaign_dir")
    q.add_argument("key", help="the job key or a unique prefix (report.md lists the worst draws)")
    q.add_argument("--out", required=True)
    q.add_argument("--force", action="store_true", help="replace an existing non-empty output")
    q.add_argument("--no-plots", action="store_true")
    q.add_argument("--replay", action="store_true", help="also write RUN/replay.html")
    q.set_defaults(func=cmd_campaign_rerun)

    # --- replay parsers (issue #15) ---
    p = sub.add_parser("replay", help="write a self-contained HTML replay of a run folder")
    p.add_argument("run_dir")
    p.add_argument("--out", default=None, help="the .html file (default: RUN_DIR/replay.html)")
    p.add_argument("--stride", type=int, default=None, help="keep every N-th recorded frame (default: all)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("animate", help="render a run folder to a GIF or MP4")
    p.add_argument("run_dir")
    p.add_argument("--out", required=True, help="FILE.gif or FILE.mp4")
    p.add_argument("--fps", type=int, default=20)
    p.add_argument("--stride", type=int, default=None, help="draw every N-th recorded frame")
    p.add_argument("--max-frames", type=int, default=300, help="without --stride: at most this many frames")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_animate)

    # --- comparison parsers (issue #17) ---
    p = sub.add_parser("compare", help="fly safewing, ORCA, BlueSky's MVP and unfiltered flight on the same encounters")
    p.add_argument(
        "spec",
        help="scenario files, built-ins or shipped comparison scenarios or groups (circles, boxes, table), "
        "comma separated",
    )
    p.add_argument(
        "--methods",
        default="safewing,safewing-paper,orca,mvp,unfiltered",
        help=f"comma separated: {', '.join(METHODS)}",
    )
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a key of every scenario")
    output_args(p)
    p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "bluesky-plugin-path", help="print the BlueSky plugin file (copy or link it into BlueSky's plugins)"
    )
    p.set_defaults(func=cmd_bluesky_plugin_path)

    return parser


def _first_line(exc: BaseException) -> str:
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code.

    SIGTERM (a job scheduler's stop, ``kill``) stops the command as Ctrl-C does: whatever was
    complete stays (a campaign's ledger keeps its finished tasks, a run folder is replaced only
    when complete), the workers of a process pool are stopped, exit code 143.
    """
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SafewingError, OSError) as exc:
        print(f"safewing: error: {_first_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        how = "terminated" if isinstance(exc, _Terminated) else "interrupted"
        print(f"safewing: {how}; nothing was written over (run folders are replaced only when complete)",
              file=sys.stderr)  # fmt: skip
        return EXIT_TERMINATED if isinstance(exc, _Terminated) else EXIT_INTERRUPTED
    except Exception as exc:
        if debug:
            traceback.print_exc()
        else:
            handle, path = tempfile.mkstemp(prefix="safewing-traceback-", suffix=".txt")
            with os.fdopen(handle, "w") as log:
                traceback.print_exc(file=log)
            print(
                f"safewing: internal error: {type(exc).__name__}: {_first_line(exc)} (traceback in {path}; "
                f"--debug prints it)",
                file=sys.stderr,
            )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
