"""What the command groups share: the exit codes, the parser class, the common options, the
progress displays, the compile notice and the replay and executor hooks.

A private module: its names carry no underscore because they only travel inside ``safewing.cli``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, NoReturn

from ..executors import open_local_executor

EXIT_OK, EXIT_UNSAFE, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
#: Exit code after SIGTERM (128 + 15, the shell's convention).
EXIT_TERMINATED = 143


class UsageError(Exception):
    """A command-line usage error (printed as one line, exit code 2)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str) -> NoReturn:  # argparse API
        raise UsageError(f"{self.prog}: {message}")


#: What ``register(subparsers)`` of a command group receives.
Subparsers = argparse._SubParsersAction


def warn(text: str) -> None:
    """One warning line on stderr."""
    print(f"safewing: warning: {text}", file=sys.stderr)


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    """SCENARIO, ``--set`` and ``--authors-delta``: a scenario source and its overrides."""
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


def add_output_args(p: argparse.ArgumentParser, required: bool = True) -> None:
    """``--out``, ``--force`` and ``--quiet``: an output folder that is never replaced silently."""
    p.add_argument("--out", required=required, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty output")
    p.add_argument("--quiet", action="store_true", help="no progress display")


class Progress:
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


class FrameProgress(Progress):
    """The progress display of ``safewing animate`` (frames, not steps)."""

    def __call__(self, done: int, total: int) -> None:
        if self.tty or self.quiet:
            return super().__call__(done, total)
        if time.monotonic() - self.last >= self.every_s or done == total:
            self.last = time.monotonic()
            print(f"{self.label}: {done}/{total} frames ({100 * done // total}%)", file=sys.stderr, flush=True)


def duration(seconds: float) -> str:
    """``1h02m03s`` or ``2m03s``; ``?`` when not finite."""
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m{rest % 60:02d}s" if hours else f"{rest // 60}m{rest % 60:02d}s"


class CampaignProgress:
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
        text = f"campaign: {done}/{total} jobs ({100 * done // max(1, total)}%), {failed} failed, ETA {duration(eta)}"
        if self.tty:
            sys.stderr.write("\r" + text + ("\n" if done == total else ""))
            sys.stderr.flush()
        elif now - self.last >= self.every_s or done == total or ran == 0:
            self.last = now
            print(text, file=sys.stderr, flush=True)


def compile_notice(quiet: bool) -> None:
    """Say once that numba compiles the solver when its cache is cold (a silent pause otherwise)."""
    from ..filters import qp_kernel

    cache = Path(qp_kernel.__file__).parent / "__pycache__"
    if not quiet and not any(cache.glob("qp_kernel._solve_batch_kernel*.nbi")):
        print("safewing: compiling the solver once (about 10 s; cached afterwards)", file=sys.stderr, flush=True)


def executor_for(args: argparse.Namespace, jobs: int) -> AbstractContextManager[Executor | None]:
    """The local pool for ``jobs`` jobs on ``--workers`` processes (None: run in this process), as a
    context manager that shuts it down (pending jobs cancelled) on exit."""
    return open_local_executor(getattr(args, "workers", None), jobs)


def replay_hooks(wanted: bool) -> tuple[Sequence[Any], Callable[[Any, Path], None] | None]:
    """``--replay``: the replay recorder and the writer of ``replay.html`` (or nothing)."""
    if not wanted:
        return (), None
    from ..replay import ReplayRecorder, write_replay

    def write(result: Any, folder: Path) -> None:
        write_replay(result, Path(folder) / "replay.html")

    return [ReplayRecorder()], write
