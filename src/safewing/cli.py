"""The ``safewing`` command line: parse, call the library, exit code. Nothing imports this module.

Exit codes: 0 ok; 1 a run ended with a separation below d_safe; 2 bad input (one line on
stderr, never a traceback); 3 an internal error (one line, and where the traceback was written;
``--debug`` prints it); 130 interrupted.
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
from .campaign import grid, local_executor, run_jobs
from .errors import RunFolderError, SafewingError, ScenarioError
from .metrics import flat_summary
from .plots import write_run_figures
from .runs import check_writable, is_unsafe, load_any, load_run, summary_line, write_run
from .scenarios import builtin_descriptions, scenario_to_dict, to_toml
from .scenarios.build import build_barrier, resolve
from .sim import simulate
from .tables import write_csv

EXIT_OK, EXIT_UNSAFE, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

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
    """A scenario name as a folder name: no separators, no '..', not empty."""
    cleaned = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip(".")
    return cleaned or "scenario"


def _load(args) -> object:
    return load_any(args.scenario, args.set, args.authors_delta, warn=_warn)


def cmd_run(args) -> int:
    scenario = _load(args)
    out = Path(args.out) if args.out is not None else Path("runs") / _safe_name(scenario.name)
    check_writable(out, args.force)
    _compile_notice(args.quiet)
    result = simulate(scenario, record_every=args.record_every, progress=_Progress(scenario.name, args.quiet))
    summary = write_run(result, out, figures=not args.no_plots, force=args.force)
    print(summary_line(summary))
    print(f"wrote {out}")
    return EXIT_UNSAFE if is_unsafe(summary) else EXIT_OK


def cmd_plot(args) -> int:
    directory = Path(args.run_dir)
    written = write_run_figures(load_run(directory), directory)
    print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK


def cmd_check(args) -> int:
    scenario = resolve(_load(args))
    derived = build_barrier(scenario).derived()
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
    from matplotlib.figure import Figure

    axes = [parse_grid(spec) for spec in args.grid]
    out = Path(args.out)
    check_writable(out, args.force)
    jobs = grid(args.scenario, axes, args.set, authors_delta=args.authors_delta)
    _compile_notice(args.quiet)
    executor = local_executor(args.workers, len(jobs))
    try:
        summaries = run_jobs(jobs, executor)
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
    keys = [key for key, _ in axes]
    points = [point for point in _points(axes)]
    rows = [{**dict(zip(keys, point)), **flat_summary(s)} for point, s in zip(points, summaries)]
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "sweep.csv", rows, [*keys, *SWEEP_COLUMNS])
    fig = Figure(figsize=(6, 4), layout="constrained")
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
    return local_executor(getattr(args, "workers", None), jobs)


def cmd_reproduce(args) -> int:
    out = Path(args.out)
    check_writable(out, args.force)
    out.mkdir(parents=True, exist_ok=True)
    _compile_notice(args.quiet)
    start = time.perf_counter()
    which = args.experiment
    executor = _executor(args, 64)
    try:
        sweep = experiments.sensing_sweep(out, executor=executor) if which in ("sensing-sweep", "all") else None
        twenty = experiments.twenty(out, executor=executor) if which in ("twenty", "all") else None
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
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
    executor = _executor(args, 16)
    try:
        rows = experiments.stress(out, quick=args.quick, overrides=args.set, executor=executor)
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
    print((out / "stress.md").read_text(), end="")
    return EXIT_UNSAFE if any(row["pairs_below_d_safe"] for row in rows) else EXIT_OK


def cmd_diagnose(args) -> int:
    out = Path(args.out)
    check_writable(out, args.force)
    summary = experiments.diagnose(args.scenario, args.set, out, args.window)
    print(json.dumps(summary, indent=2))
    return EXIT_UNSAFE if summary["violated"] else EXIT_OK


# --- campaign commands (issue #13) ---


# --- replay commands (issue #15) ---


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

    executor = _executor(args, len(scenarios) * len(methods))
    try:
        comparison = compare(scenarios, methods, executor=executor, on_result=report)
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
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

    p = sub.add_parser("diagnose", help="trace the closest pair before a run's first separation violation")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    output_args(p)
    p.add_argument("--window", type=float, default=3.0, help="seconds traced before the violation")
    p.set_defaults(func=cmd_diagnose)

    # --- campaign parsers (issue #13) ---

    # --- replay parsers (issue #15) ---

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
        help="comma separated: safewing, safewing-paper, unfiltered, orca, orca-native, mvp",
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
    """Entry point; returns the exit code."""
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
    except KeyboardInterrupt:
        print("safewing: interrupted; nothing was written over (run folders are replaced only when complete)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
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
