"""Helpers of the campaign tests: the small campaign, a CLI runner, ledger rows to compare."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import safewing
from safewing.campaign.ledger import LEDGER_NAME, TIMING_COLUMNS, read_rows

#: 100 short pair encounters (10 steps of 0.05 s) with their unfiltered twins: 200 jobs, 4 per task.
SMALL_SPEC = """\
name = "small"
seed = 11
draws = 100
baseline = true
batch = 4

[base]
sim = { duration = 0.5, dt = 0.05 }
sensing.range = 350.0

[[classes]]
name = "pairs"
generator = "pair"
crossing_angle_deg = { uniform = [0.0, 180.0] }
miss_distance = { uniform = [-20.0, 20.0] }
vertical_offset = { choice = [0.0, 2.0] }
time_to_cpa = 0.3
heading_deg = { uniform = [-180.0, 180.0] }
out_of_range = false
"""

SRC = str(Path(safewing.__file__).resolve().parents[1])


def subprocess_env() -> dict[str, str]:
    """The environment for child processes: this checkout's safewing first on the path."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([SRC, *filter(None, [env.get("PYTHONPATH")])])
    return env


def default_sigint() -> None:
    """``preexec_fn`` of a child that a test interrupts: SIGINT at its default disposition, as at a
    terminal (a test run started in the background of a non-interactive shell inherits SIGINT
    ignored, and the child would never see the Ctrl-C)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cli(*args: str, cwd: Path | None = None, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run ``python -m safewing ARGS`` in a child process."""
    return subprocess.run(
        [sys.executable, "-m", "safewing", *args],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        cwd=cwd,
        timeout=timeout,
    )


def comparable_rows(directory: Path) -> list[tuple]:
    """A ledger's rows without the columns that depend on when and where a job ran, sorted by key."""
    _, rows = read_rows(Path(directory) / LEDGER_NAME)
    out = []
    for row in rows:
        out.append(tuple((k, repr(v)) for k, v in sorted(row.items()) if k not in TIMING_COLUMNS))
    return sorted(out)


def main_in_process(capsys, *args: str) -> tuple[int, str, str]:
    """``safewing.cli.main(ARGS)`` here (no start-up cost): exit code, stdout, stderr."""
    from safewing.cli import main

    capsys.readouterr()
    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err
