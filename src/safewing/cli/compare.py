"""safewing beside its peers: ``safewing compare`` and ``safewing bluesky-plugin-path``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..methods import METHODS
from ..runs import check_writable
from ._common import EXIT_OK, EXIT_UNSAFE, Subparsers, add_output_args, compile_notice, executor_for


def register(subparsers: Subparsers) -> None:
    """Add compare and bluesky-plugin-path."""
    p = subparsers.add_parser(
        "compare", help="fly safewing, ORCA, BlueSky's MVP and unfiltered flight on the same encounters"
    )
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
    add_output_args(p)
    p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    p.set_defaults(func=cmd_compare)

    p = subparsers.add_parser(
        "bluesky-plugin-path", help="print the BlueSky plugin file (copy or link it into BlueSky's plugins)"
    )
    p.set_defaults(func=cmd_bluesky_plugin_path)


def cmd_compare(args: argparse.Namespace) -> int:
    """``safewing compare``: fly safewing and its peers on the same encounters and tabulate them."""
    from ..compare import check_comparison_folder, compare, format_value, load_specs, write_comparison

    methods = [name.strip() for name in args.methods.split(",") if name.strip()]
    scenarios = load_specs(args.spec, args.set)
    out = Path(args.out)
    check_writable(out, args.force)
    check_comparison_folder(out)
    compile_notice(args.quiet)

    def report(index: int, item: Any) -> None:
        name, run = item
        if not args.quiet:
            s, extra = run.summary, run.extra
            print(f"{name} {run.method}: min separation {format_value('min_separation_m', s['min_separation_m'])} m, "
                  f"{s['pairs_below_d_safe']} pairs below D_s, "
                  f"arrived {format_value('arrival_fraction', extra['arrival_fraction'])}, "
                  f"mean delay {format_value('mean_delay_s', extra['mean_delay_s'])} s, "
                  f"{format_value('throughput', extra['throughput'])} aircraft-steps/s",
                  file=sys.stderr, flush=True)  # fmt: skip

    with executor_for(args, len(scenarios) * len(methods)) as executor:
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


def cmd_bluesky_plugin_path(args: argparse.Namespace) -> int:
    """``safewing bluesky-plugin-path``: print where the BlueSky plugin file is."""
    from ..adapters import bluesky_plugin_path

    print(bluesky_plugin_path())
    return EXIT_OK
