"""What the command groups share: the exit codes, the parser class, the common options, the
progress display, the command line's logging, the compile notice and the replay and executor hooks.

A private module: its names carry no underscore because they only travel inside ``safewing.cli``.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import threading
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


#: The command line's messages (warnings, notices, progress lines off a terminal); a library
#: user routes or silences them as any other logger's (``logging.getLogger("safewing")``).
LOG = logging.getLogger("safewing.cli")


def warn(text: str) -> None:
    """One warning line on stderr (``safewing: warning: ...``), through :data:`LOG`."""
    LOG.warning(text)


class _Format(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        level = "" if record.levelno < logging.WARNING else f"{record.levelname.lower()}: "
        return f"safewing: {level}{record.getMessage()}"


def configure_logging(verbosity: int) -> None:
    """Send the ``safewing`` logger to stderr: ``-1`` warnings only (``-q``), ``0`` notices too, ``1`` debug (``-v``).

    The handler writes to the ``sys.stderr`` of the moment (a test's capture included); it
    replaces the one an earlier call added, so calling again (every ``main``) never doubles a line.
    """
    root = logging.getLogger("safewing")
    for handler in [h for h in root.handlers if getattr(h, "safewing_cli", False)]:
        root.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Format())
    handler.safewing_cli = True  # type: ignore[attr-defined]
    root.addHandler(handler)
    root.setLevel({-1: logging.WARNING, 0: logging.INFO}.get(verbosity, logging.DEBUG))
    root.propagate = False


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
    """The one progress display of every long command.

    On a terminal: a live line with a bar, the count, the rate and the ETA, and a spinner while
    nothing has finished yet (the one-time compile, the first job). Off a terminal: a plain
    line every few seconds only when asked (``-v``), as a ``safewing`` log record; nothing with
    ``--quiet``. Called as ``progress(done, total)`` (steps, frames) or ``progress(done, total,
    failed)`` (a campaign's jobs).

    Parameters
    ----------
    label : str
        What is progressing (the scenario's name, ``"campaign"``).
    quiet : bool
        No display at all.
    unit : str
        What ``done`` counts (``"steps"``, ``"jobs"``, ``"runs"``, ``"frames"``).
    every_s : float
        Seconds between two plain lines off a terminal.
    """

    SPIN = "|/-\\"

    def __init__(self, label: str, quiet: bool, unit: str = "steps", every_s: float = 5.0):
        self.label, self.unit, self.every_s = label, unit, every_s
        self.quiet = quiet or not LOG.isEnabledFor(logging.INFO)
        self.tty = sys.stderr.isatty()
        self.start = self.last = time.monotonic()
        self.first: int | None = None
        self.waiting: threading.Event | None = None
        self.spinner: threading.Thread | None = None

    def spin(self, text: str) -> None:
        """Turn a spinner after ``text`` on a terminal until the first call (a pause would be silent)."""
        if self.quiet or not self.tty or self.spinner is not None:
            return
        self.waiting = waiting = threading.Event()

        def turn() -> None:
            index = 0
            while not waiting.wait(0.1):
                sys.stderr.write(f"\r{self.label}: {text} {self.SPIN[index % 4]}")
                sys.stderr.flush()
                index += 1

        self.spinner = threading.Thread(target=turn, name="safewing-spinner", daemon=True)
        self.spinner.start()

    def _stop_spinner(self) -> None:
        if self.waiting is not None and self.spinner is not None:
            self.waiting.set()
            self.spinner.join()
            sys.stderr.write("\r\033[K")
            self.waiting = self.spinner = None

    def __call__(self, done: int, total: int, failed: int | None = None) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        if self.first is None:
            self.first = done
            if done == 0 and total > 0:
                self.spin("starting (a cold start compiles the solver once)")
        elif done > self.first:
            self._stop_spinner()
        ran, elapsed = done - self.first, now - self.start
        rate = ran / elapsed if ran and elapsed > 0 else math.nan
        eta = (total - done) / rate if ran and rate > 0 else math.inf
        share = 100 * done // max(1, total)
        failures = "" if failed is None else f", {failed} failed"
        pace = f", {rate:.3g} {self.unit}/s" if math.isfinite(rate) else ""
        tail = f"{done}/{total} {self.unit} ({share}%){failures}{pace}, ETA {duration(eta)}"
        if self.tty:
            if self.spinner is not None:
                return  # the spinner turns until something has finished
            width = 30
            filled = width * done // max(1, total)
            line = f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {tail}\033[K"
            sys.stderr.write(line + ("\n" if done == total else ""))
            sys.stderr.flush()
        elif now - self.last >= self.every_s or done == total or ran == 0:
            self.last = now
            LOG.debug("%s: %s", self.label, tail)


def duration(seconds: float) -> str:
    """``1h02m03s`` or ``2m03s``; ``?`` when not finite."""
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m{rest % 60:02d}s" if hours else f"{rest // 60}m{rest % 60:02d}s"


def compile_notice(quiet: bool) -> None:
    """Say once that numba compiles the solver when its cache is cold (a silent pause otherwise)."""
    from ..filters import qp_kernel

    cache = Path(qp_kernel.__file__).parent / "__pycache__"
    if not quiet and not any(cache.glob("qp_kernel._solve_batch_kernel*.nbi")):
        LOG.info("compiling the solver once (about 10 s; cached afterwards)")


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
