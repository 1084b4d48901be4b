"""Run folders: atomic writes, refusal to overwrite, readers that check what they read."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from safewing.cli import main
from safewing.errors import RunFolderError
from safewing.runs import load_run, write_run
from safewing.scenarios import load_scenario
from safewing.sim import simulate

SHORT = ["--set", "sim.duration=2", "--no-plots", "--quiet"]


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def short_result():
    return simulate(load_scenario("head-on", ["sim.duration=2"]))


def test_existing_folder_is_refused_without_force(tmp_path, short_result):
    out = tmp_path / "run"
    write_run(short_result, out, figures=False)
    before = digest(out)
    with pytest.raises(RunFolderError, match="exists and is not empty"):
        write_run(short_result, out, figures=False)
    assert digest(out) == before
    write_run(short_result, out, figures=False, force=True)
    assert set(digest(out)) == {"scenario.toml", "trajectory.npz", "summary.json"}


def test_force_replaces_the_folder_whole(tmp_path, short_result):
    out = tmp_path / "run"
    write_run(short_result, out, figures=True)
    assert (out / "paths.png").exists()
    write_run(short_result, out, figures=False, force=True)
    assert not (out / "paths.png").exists()  # no stale figures beside new data


def test_a_failure_while_writing_leaves_the_previous_folder(tmp_path, short_result):
    out = tmp_path / "run"
    write_run(short_result, out, figures=False)
    before = digest(out)

    def broken(result, folder):
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_run(short_result, out, figures=False, force=True, replay=broken)
    assert digest(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging folder left behind


@pytest.mark.slow  # long; CI's slow step runs it
def test_sigint_while_writing_leaves_the_previous_folder_byte_identical(tmp_path):
    out = tmp_path / "run"
    base = ["run", "circle-20", "--out", str(out), "--quiet", "--set", "sim.duration=30"]
    assert main([*base, "--no-plots"]) == 0
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    for _ in range(8):  # the write lasts about a second; retry if one attempt missed it
        before = digest(out)
        # A Ctrl-C at a terminal: SIGINT at its default disposition in the child (a test run
        # started in the background of a non-interactive shell inherits SIGINT ignored, and the
        # child would then never see the signal).
        process = subprocess.Popen(
            [sys.executable, "-m", "safewing", *base, "--force"],
            env=env,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        sent = False
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and process.poll() is None:
            if any(p.name.endswith(".partial") for p in tmp_path.iterdir()):
                process.send_signal(signal.SIGINT)  # the run folder is being written right now
                sent = True
                break
            time.sleep(0.001)
        _, stderr = process.communicate(timeout=120)
        if sent and process.returncode == 130:
            break
        # Missed the write, or the signal landed after the atomic rename (a loaded machine can
        # deliver it late): the run then completed, and the folder is a whole new run.
        assert process.returncode == 0, stderr
        assert [p.name for p in tmp_path.iterdir()] == ["run"]
        load_run(out)
        sent = False
    assert sent, "the run folder was never interrupted while being written"
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert digest(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_damaged_or_mismatched_run_folders_are_refused(tmp_path, short_result, capsys):
    out = tmp_path / "run"
    write_run(short_result, out, figures=False)
    assert load_run(out).states.shape == short_result.states.shape
    toml = (out / "scenario.toml").read_text()
    (out / "scenario.toml").write_text(toml.replace("duration = 2.0", "duration = 3.0"))
    with pytest.raises(RunFolderError, match="does not match the arrays"):
        load_run(out)
    (out / "scenario.toml").write_text(toml)
    data = (out / "trajectory.npz").read_bytes()
    (out / "trajectory.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFolderError, match="damaged"):
        load_run(out)
    assert main(["plot", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "damaged" in err


def test_object_arrays_in_a_trajectory_are_refused(tmp_path, short_result):
    out = tmp_path / "run"
    write_run(short_result, out, figures=False)
    with np.load(out / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["states"] = np.array([object()] * 3, dtype=object)
    np.savez(out / "trajectory.npz", **arrays)
    with pytest.raises(RunFolderError, match="damaged"):
        load_run(out)


def test_default_output_name_cannot_escape_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "head-on", "--set", 'name="../../escaped"', *SHORT]) == 0
    assert (tmp_path / "runs" / "escaped").is_dir()
    assert not (tmp_path.parent / "escaped").exists()
    assert main(["run", "head-on", "--out", "", *SHORT]) == 2
