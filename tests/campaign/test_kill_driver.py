"""``kill -9`` of the driver at random moments, and SIGTERM: every job exactly once, results as uninterrupted."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from safewing.campaign.ledger import LEDGER_NAME, read_rows

from .campaign_helpers import SMALL_SPEC, cli, comparable_rows, subprocess_env


def _count(directory):
    path = directory / LEDGER_NAME
    if not path.exists():
        return 0
    _, rows = read_rows(path)
    assert len(rows) == len({r["key"] for r in rows})
    return len(rows)


def test_kill_9_then_resume(tmp_path, serial_rows):
    # One job to a task (the small campaign's results do not depend on its batch: packed runs
    # equal runs alone), so that commits come one job at a time: packed four to a task, the
    # whole rest of the campaign could finish inside the random delay before a kill.
    spec_file = tmp_path / "one-per-task.toml"
    spec_file.write_text(SMALL_SPEC.replace("batch = 4", "batch = 1"), encoding="utf-8")
    out = tmp_path / "c"
    command = [sys.executable, "-m", "safewing", "campaign", "run", str(spec_file), "--out", str(out),
               "--executor", "serial", "--quiet"]  # fmt: skip
    rng = random.Random(20261215)
    counts = []
    # First at any moment from the launch (start-up, creating the folder, or running), then three
    # times at random moments once jobs are being committed.
    process = subprocess.Popen(command, env=subprocess_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(rng.uniform(0.0, 2.0))
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    for _ in range(3):
        process = subprocess.Popen(command, env=subprocess_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # A random moment once jobs are being committed (start-up takes a few seconds).
        deadline = time.monotonic() + 60.0
        start = _count(out)
        while _count(out) == start and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        # (short: with the compiled engine a job of this campaign takes a few milliseconds)
        time.sleep(rng.uniform(0.0, 0.02))
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        counts.append(_count(out))
    assert all(0 < count < 200 for count in counts), counts
    assert counts == sorted(counts)
    finished = cli("campaign", "run", str(spec_file), "--out", str(out), "--executor", "serial", "--quiet")
    assert finished.returncode in (0, 1), finished.stderr
    assert f"{counts[-1]} already done, {200 - counts[-1]} run" in finished.stdout
    assert _count(out) == 200
    assert comparable_rows(out) == serial_rows


def _children(pid: int) -> set[int]:
    """The child processes of ``pid`` (Linux /proc)."""
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found.update(int(child) for child in text)
    return found


def _alive(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status")
    try:
        state = next(line for line in status.read_text().splitlines() if line.startswith("State:"))
    except (FileNotFoundError, ProcessLookupError):
        return False
    return "Z" not in state.split()[1]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_sigterm_stops_the_campaign_and_its_workers_then_it_resumes(tmp_path, serial_rows):
    spec_file = tmp_path / "one-per-task.toml"
    spec_file.write_text(SMALL_SPEC.replace("batch = 4", "batch = 1"), encoding="utf-8")
    out = tmp_path / "c"
    command = [sys.executable, "-m", "safewing", "campaign", "run", str(spec_file), "--out", str(out),
               "--executor", "process", "--workers", "2", "--quiet"]  # fmt: skip
    process = subprocess.Popen(command, env=subprocess_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)  # fmt: skip
    deadline = time.monotonic() + 120.0
    while _count(out) == 0 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    workers = _children(process.pid)
    assert process.poll() is None and workers, "the campaign should be running on its pool"
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("safewing: terminated;")
    survivors = []
    for pid in workers:  # no worker is left behind (they would idle for ever as orphans)
        stop = time.monotonic() + 10.0
        while _alive(pid) and time.monotonic() < stop:
            time.sleep(0.05)
        if _alive(pid):
            survivors.append(pid)
            os.kill(pid, signal.SIGKILL)  # not left on the machine by a failing test
    assert not survivors, f"workers {survivors} survived the SIGTERM"
    done = _count(out)
    assert 0 < done < 200
    finished = cli("campaign", "run", str(spec_file), "--out", str(out), "--executor", "serial", "--quiet")
    assert finished.returncode in (0, 1), finished.stderr
    assert f"{done} already done, {200 - done} run" in finished.stdout
    assert comparable_rows(out) == serial_rows
