"""The one progress display, under a real pseudo-terminal, and the command line's logging."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

import safewing
from safewing.cli import main

pty = pytest.importorskip("pty")  # POSIX only
SRC = str(Path(safewing.__file__).resolve().parents[1])


def run_on_a_terminal(*args: str, timeout: float = 180.0) -> tuple[int, str]:
    """``python -m safewing ARGS`` with stderr on a pseudo-terminal: exit code and what it showed."""
    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, *filter(None, [os.environ.get("PYTHONPATH")])]))
    process = subprocess.Popen(
        [sys.executable, "-m", "safewing", *args], stdout=subprocess.DEVNULL, stderr=slave, env=env
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed its side (EIO on Linux)
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return process.wait(timeout=timeout), b"".join(chunks).decode("utf-8", "replace")


def test_a_run_shows_a_bar_with_rate_and_eta_on_a_terminal(tmp_path):
    code, shown = run_on_a_terminal(
        "run", "head-on", "--set", "sim.duration=2", "--no-plots", "--out", str(tmp_path / "r")
    )
    assert code == 0, shown
    last = shown.replace("\r\n", "\n").split("\r")[-1]
    assert "head-on [" in shown and "steps/s" in shown and "ETA" in shown
    assert "400/400 steps (100%)" in last and "ETA 0m00s" in last


def test_a_sweep_counts_runs_on_a_terminal_and_nothing_with_quiet(tmp_path):
    argv = ["sweep", "head-on", "--set", "sensing.range=320:330:2", "--fix", "sim.duration=2", "--workers", "1"]
    code, shown = run_on_a_terminal(*argv, "--out", str(tmp_path / "s"))
    assert code == 0, shown
    assert "sweep [" in shown and "2/2 runs (100%)" in shown and "ETA" in shown
    code, shown = run_on_a_terminal("-q", *argv, "--out", str(tmp_path / "q"))
    assert code == 0 and "sweep [" not in shown and "compiling" not in shown


def test_off_a_terminal_progress_lines_come_only_when_asked(tmp_path, capsys):
    argv = ["run", "head-on", "--set", "sim.duration=2", "--no-plots", "--out"]
    assert main([*argv, str(tmp_path / "a")]) == 0
    assert "steps" not in capsys.readouterr().err
    assert main(["-v", *argv, str(tmp_path / "b")]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[-1].startswith("safewing: head-on: 400/400 steps (100%)")


def test_warnings_go_through_the_safewing_logger(tmp_path, capsys):
    argv = ["run", "head-on", "--set", "sim.duration=0.1", "--set", "aircraft[0].position=[0, 0, 0]"]
    argv += ["--set", "aircraft[1].position=[3, 0, 0]", "--allow-unsafe-start", "--no-plots", "--out"]
    records: list[logging.LogRecord] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            records.append(record)

    keep = Keep()
    logging.getLogger("safewing").addHandler(keep)  # a user's own handler: the command line keeps it
    try:
        main([*argv, str(tmp_path / "a")])
        main([*argv, str(tmp_path / "b")])
    finally:
        logging.getLogger("safewing").removeHandler(keep)
    err = capsys.readouterr().err
    assert err.startswith("safewing: warning: aircraft[0], aircraft[1]: expected a safe start")
    assert err.count("safewing: warning:") == 2  # one line per run: one handler, however often main runs
    warnings = [r for r in records if r.levelno == logging.WARNING]
    assert len(warnings) == 2 and warnings[0].name == "safewing.cli"


def test_quiet_and_verbose_exclude_each_other(capsys):
    assert main(["-q", "-v", "list"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
