"""The same ledger rows with every executor; a Dask worker killed mid-campaign loses nothing."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from safewing.campaign.driver import run_campaign
from safewing.campaign.ledger import LEDGER_NAME, read_rows

from .campaign_helpers import comparable_rows, subprocess_env


def test_process_pool_gives_the_serial_rows(tmp_path, small_spec, serial_rows):
    outcome = run_campaign(small_spec, tmp_path / "c", executor="process", workers=2)
    assert outcome.ran == 200 and outcome.failed == 0
    assert comparable_rows(tmp_path / "c") == serial_rows


def test_dask_local_cluster_gives_the_serial_rows(tmp_path, small_spec, serial_rows):
    pytest.importorskip("distributed")
    outcome = run_campaign(small_spec, tmp_path / "c", executor="dask", workers=2)
    assert outcome.ran == 200 and outcome.failed == 0
    assert comparable_rows(tmp_path / "c") == serial_rows


def _wait_for(path, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not (path.exists() and path.stat().st_size > 0):
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} did not appear")
        time.sleep(0.1)


def _start(args, log):
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *args], env=subprocess_env(), stdout=log, stderr=subprocess.STDOUT,
        start_new_session=True,
    )  # fmt: skip


def _stop(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


def test_dask_scheduler_and_two_workers_one_killed(tmp_path, small_spec, serial_rows):
    distributed = pytest.importorskip("distributed")
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    processes = [
        _start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                "--scheduler-file", str(scheduler_file)], log)
    ]  # fmt: skip
    try:
        _wait_for(scheduler_file)
        for _ in range(2):
            processes.append(
                _start(["worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1", "--no-nanny",
                        "--no-dashboard", "--host", "127.0.0.1"], log)
            )  # fmt: skip
        with distributed.Client(scheduler_file=str(scheduler_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            address = client.scheduler.address
        assert address.startswith("tcp://127.0.0.1:")
        victim = processes[1]
        killed = {}

        ledger = tmp_path / "c" / LEDGER_NAME

        def progress(done, total, failed):
            # Kill one worker once both have finished tasks (so both are busy): it has a task in flight.
            if killed or done == 0:
                return
            connection = sqlite3.connect(ledger)
            try:
                workers = connection.execute("SELECT count(DISTINCT worker) FROM jobs").fetchone()[0]
            finally:
                connection.close()
            if workers == 2:
                os.killpg(victim.pid, signal.SIGKILL)
                killed["at"] = done

        outcome = run_campaign(small_spec, tmp_path / "c", executor="dask", scheduler=address, progress=progress)
        assert killed and killed["at"] < 150
        assert victim.wait(timeout=30) == -signal.SIGKILL
        assert outcome.ran == 200 and outcome.failed == 0
        _, rows = read_rows(tmp_path / "c" / LEDGER_NAME)
        assert len(rows) == len({r["key"] for r in rows}) == 200
        assert comparable_rows(tmp_path / "c") == serial_rows
        workers = {r["worker"] for r in rows}
        assert len(workers) == 2  # both workers finished tasks before one died
    finally:
        for process in reversed(processes):
            _stop(process)
        log.close()
