"""Monte Carlo campaigns: ``safewing campaign run | check | report | rerun``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..runs import is_unsafe, summary_line
from ._common import (
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_UNSAFE,
    Parser,
    Progress,
    Subparsers,
    compile_notice,
    duration,
    replay_hooks,
)


def register(subparsers: Subparsers) -> None:
    """Add ``campaign`` and its four subcommands."""
    p = subparsers.add_parser(
        "campaign",
        help="Monte Carlo campaigns: campaign run SPEC --out DIR | check SPEC | report DIR | rerun DIR KEY --out RUN",
    )
    campaign = p.add_subparsers(dest="campaign_command", required=True, parser_class=Parser)
    q = campaign.add_parser("run", help="run or resume a campaign into a folder (ledger DIR/campaign.sqlite)")
    q.add_argument("spec", help="a campaign .toml file (see campaigns/pairs.toml)")
    q.add_argument("--out", required=True, help="campaign folder; re-running the same command resumes")
    q.add_argument("--executor", choices=("serial", "process", "dask"), default=None,
                   help="default: process (all cores); dask starts a LocalCluster on 127.0.0.1")  # fmt: skip
    q.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="a running Dask scheduler tcp://HOST:PORT (trusted only; tls:// + Dask security)")  # fmt: skip
    q.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    q.add_argument("--quiet", action="store_true", help="no progress display")
    _small(q)
    q.set_defaults(func=cmd_campaign_run)
    q = campaign.add_parser("check", help="validate a campaign file; job count and a run-time estimate")
    q.add_argument("spec")
    _small(q)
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


def _small(parser: Parser) -> None:
    """``--draws``, ``--set``, ``--class``, ``--variant``: fly a campaign file smaller, changed or
    in part, without editing it."""
    parser.add_argument(
        "--draws", type=int, default=None, metavar="N", help="draws per class and grid point instead of the file's"
    )
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario key for every job (into [base]; repeatable): sim.duration=30")  # fmt: skip
    parser.add_argument("--class", dest="classes", action="append", default=[], metavar="NAME",
                        help="fly only this encounter class (repeatable); its draws stay the file's")  # fmt: skip
    parser.add_argument("--variant", dest="variants", action="append", default=[], metavar="NAME",
                        help="fly only this variant (repeatable)")  # fmt: skip


def _spec(args: argparse.Namespace):
    from ..campaign import load_spec, override_spec

    spec = load_spec(args.spec)
    if args.draws is None and not (args.overrides or args.classes or args.variants):
        return spec
    return override_spec(spec, draws=args.draws, overrides=args.overrides, classes=args.classes, variants=args.variants)


def cmd_campaign_run(args: argparse.Namespace) -> int:
    """``safewing campaign run``: run or resume a campaign into its folder's ledger."""
    from ..campaign import LEDGER_NAME, expand, read_rows, run_campaign

    spec = _spec(args)
    jobs = expand(spec)
    executor = "dask" if args.scheduler is not None and args.executor is None else (args.executor or "process")
    compile_notice(args.quiet)
    outcome = run_campaign(
        spec,
        args.out,
        executor=executor,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=Progress("campaign", args.quiet, unit="jobs"),
        jobs=jobs,
    )
    _, rows = read_rows(Path(args.out) / LEDGER_NAME)
    keys = {item.key for item in jobs}  # the rows of this spec's jobs only (not another version's)
    los = sum(1 for r in rows if r["key"] in keys and r["filtered"] and r["status"] == "done" and is_unsafe(r))
    print(
        f"{outcome.total} jobs: {outcome.skipped} already done, {outcome.ran} run on {outcome.executor} "
        f"({outcome.batch} per task) in {outcome.wall_time_s:.1f} s ({outcome.jobs_per_second:.2f} jobs/s), "
        f"{outcome.failed} failed; {los} filtered runs below d_safe; wrote {Path(args.out) / LEDGER_NAME}"
    )
    if outcome.failed:
        print(f"safewing: error: {outcome.failed} jobs failed (their errors are in the ledger)", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_UNSAFE if los else EXIT_OK


def cmd_campaign_check(args: argparse.Namespace) -> int:
    """``safewing campaign check``: validate a campaign file, count its jobs and estimate its run time."""
    from ..campaign import batch_size, check_methods, estimate, expand
    from ..executors import check_executor_options

    check_executor_options("process", args.workers)  # what run refuses, check refuses
    spec = _spec(args)
    jobs = expand(spec)
    check_methods(spec)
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
    compile_notice(False)
    numbers = estimate(spec, jobs, workers, calibration_steps=200 if args.quick else None)
    for name, per_step in numbers["per_step_s"].items():
        print(
            f"  {name}: {1e3 * per_step['filtered']:.4f} ms per job-step filtered, "
            f"{1e3 * per_step['unfiltered']:.4f} unfiltered ({numbers['calibrated_on'][name]} jobs flown packed)"
        )
    print(
        f"estimate: {duration(numbers['serial_s'])} serial, {duration(numbers['wall_s'])} on {workers} workers "
        f"(calibrated on {'the first 200 steps of ' if args.quick else ''}the first task of each class; "
        "ideal scaling, start-up not included)"
    )
    return EXIT_OK


def cmd_campaign_report(args: argparse.Namespace) -> int:
    """``safewing campaign report``: write report.md and figures from a campaign's ledger."""
    from ..campaign import write_report

    print(f"wrote {write_report(args.campaign_dir)}")
    return EXIT_OK


def cmd_campaign_rerun(args: argparse.Namespace) -> int:
    """``safewing campaign rerun``: fly one job of a campaign again as an ordinary run folder."""
    from ..campaign import rerun

    recorders, replay = replay_hooks(args.replay)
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
