"""Issue #32 on the campaign surfaces: bad input is one line (exit 2) and changes nothing on disk;
nothing is lost, left running or counted twice."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from safewing.campaign.driver import expand, run_campaign
from safewing.campaign.ledger import LEDGER_NAME, Ledger, read_rows
from safewing.campaign.spec import spec_from_dict
from safewing.errors import ParameterError, RunFolderError, ScenarioError
from safewing.executors import check_scheduler_address, run_jobs

from .campaign_helpers import cli, default_sigint, subprocess_env

TINY = """\
name = "tiny"
seed = 3
draws = 4
batch = 2
[base]
sim = { duration = 0.5, dt = 0.05 }
sensing.range = 350.0
[[classes]]
name = "pairs"
generator = "pair"
miss_distance = { uniform = [-20.0, 20.0] }
time_to_cpa = 0.3
out_of_range = false
"""


def _tree(directory: Path) -> dict[str, bytes]:
    """Every file and its bytes (SQLite's own -wal and -shm files, which a reader may create, aside)."""
    return {
        str(p.relative_to(directory)): p.read_bytes()
        for p in sorted(directory.rglob("*"))
        if p.is_file() and not p.name.endswith(("-wal", "-shm"))
    }


def _refused(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("safewing: error: "), result.stderr
    for word in words:
        assert word in lines[0], lines[0]


def _spec_file(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / "in" / name
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


PAIR = 'generator = "pair"\nmiss_distance = { uniform = [-20.0, 20.0] }\ntime_to_cpa = 0.3\nout_of_range = false'
LONG = TINY.replace("duration = 0.5", "duration = 400.0")
WITH = TINY.replace("sensing.range = 350.0", "sensing.range = 350.0\nnominal.layer_spacing = nan")
NOISY = '[[variants]]\nname = "o"\nmethod = "orca"\nsensing.position_noise_m = 2.0\n'
BAD_SPECS = {
    "nan in base": (WITH, "base.nominal.layer_spacing"),
    "inf in a grid": (TINY + '[grid]\n"nominal.layer_spacing" = [0.0, inf]\n', "grid.nominal.layer_spacing"),
    "nan in a variant": (TINY + '[[variants]]\nname = "v"\nnominal.layer_spacing = nan\n', "variants.v"),
    "miss distance 1e200": (TINY.replace("{ uniform = [-20.0, 20.0] }", "1e200"), "miss_distance"),
    "1e8 draws": (TINY.replace("draws = 4", "draws = 100000000"), "at most"),
    "circle of 50000": (TINY.replace(PAIR, 'generator = "circle"\ncount = 50000'), "count"),
    "flows spacing 1e-300": (LONG.replace(PAIR, 'generator = "flows"\nspacing_m = 1e-300'), "spacing_m"),
    "newline in the name": (TINY.replace('name = "tiny"', 'name = "ti\\nny"'), "name"),
    "identical draws": (TINY.replace("{ uniform = [-20.0, 20.0] }", "5.0\ncrossing_angle_deg = 90.0"), "identical"),
    "peer method with a sensor model": (TINY + NOISY, "orca"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_bad_specs_are_one_line_at_check_and_run(tmp_path, case):
    text, word = BAD_SPECS[case]
    spec = _spec_file(tmp_path, text)
    _refused(cli("campaign", "check", str(spec), "--no-calibrate", timeout=120), word)
    _refused(cli("campaign", "run", str(spec), "--out", str(tmp_path / "out"), "--executor", "serial"), word)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("workers", ["-3", "0"])
def test_check_refuses_the_workers_run_refuses(tmp_path, workers):
    spec = _spec_file(tmp_path, TINY)
    _refused(cli("campaign", "check", str(spec), "--no-calibrate", "--workers", workers), "--workers")


def test_a_peer_method_refuses_what_it_cannot_fly():
    from safewing.methods import get_method
    from safewing.scenarios import load_scenario

    scenario = load_scenario("head-on")
    noisy = scenario.__class__(**{**scenario.__dict__, "sensing": type(scenario.sensing)(range=350.0, dropout=0.2)})
    for name in ("orca", "orca-native", "mvp"):
        assert get_method(name).refuses(scenario) is None
        assert "sensing.dropout" in get_method(name).refuses(noisy)
    assert get_method("scenario").refuses(noisy) is None


@pytest.mark.parametrize(
    "address", ["http://127.0.0.1:8786", "tcp://", "tcp://:8786", "inproc://x", "tcp://host", "tls://127.0.0.1:1"]
)
def test_scheduler_addresses_are_checked(address):
    with pytest.raises(ParameterError, match="--scheduler"):
        check_scheduler_address(address)


def test_a_cluster_without_workers_is_reported_in_bounded_time():
    from concurrent.futures import Executor, Future

    class Lost(Executor):
        def submit(self, fn, /, *args, **kwargs):
            return Future()  # never runs: its worker is gone

        def health(self):
            return "--executor dask: no worker left"

    started = time.monotonic()
    with pytest.raises(ParameterError, match="no worker left"):
        run_jobs(abs, [1, 2], Lost())
    assert time.monotonic() - started < 10


def test_the_users_spec_file_is_not_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "spec.toml").write_text("# mine\n", encoding="utf-8")
    spec = _spec_file(tmp_path, TINY)
    _refused(cli("campaign", "run", str(spec), "--out", str(out), "--executor", "serial"), "spec.toml")
    assert _tree(out) == {"spec.toml": b"# mine\n"}


@pytest.fixture(scope="module")
def tiny_campaign(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("tiny") / "c"
    run_campaign(spec_from_dict(tomllib.loads(TINY)), directory, executor="serial")
    return directory


def test_rerun_force_does_not_replace_a_campaign_folder(tiny_campaign, tmp_path):
    other = tmp_path / "other"
    run_campaign(spec_from_dict(tomllib.loads(TINY.replace("seed = 3", "seed = 4"))), other, executor="serial")
    before = _tree(other)
    key = read_rows(tiny_campaign / LEDGER_NAME)[1][0]["key"][:12]
    _refused(cli("campaign", "rerun", str(tiny_campaign), key, "--out", str(other), "--force"), "campaign folder")
    assert _tree(other) == before


def _copy(source: Path, target: Path) -> Path:
    target.mkdir()
    for name, data in _tree(source).items():
        (target / name).parent.mkdir(parents=True, exist_ok=True)
        (target / name).write_bytes(data)
    return target


def _damage(directory: Path, sql: str) -> None:
    connection = sqlite3.connect(directory / LEDGER_NAME)
    connection.execute(sql)
    connection.commit()
    connection.close()


@pytest.mark.parametrize(
    ("sql", "word"),
    [
        ("UPDATE jobs SET min_separation_m = 'far' WHERE draw = 0", "wrong type"),
        ("UPDATE jobs SET point = -1 WHERE draw = 0", "negative"),
        ("UPDATE meta SET value = 'many' WHERE name = 'jobs'", "meta jobs"),
    ],
)
def test_damaged_ledgers_are_one_line(tiny_campaign, tmp_path, sql, word):
    directory = _copy(tiny_campaign, tmp_path / "c")
    _damage(directory, sql)
    before = _tree(directory)
    _refused(cli("campaign", "report", str(directory)), word)
    assert _tree(directory) == before


def test_rows_of_another_version_are_left_out_and_said(tiny_campaign, tmp_path):
    directory = _copy(tiny_campaign, tmp_path / "c")
    connection = sqlite3.connect(directory / LEDGER_NAME)
    columns = [row[1] for row in connection.execute("PRAGMA table_info(jobs)")]
    rows = connection.execute("SELECT * FROM jobs").fetchall()
    old = [
        tuple(("0" * 63 + str(i)) if c == "key" else v for c, v in zip(columns, row, strict=True))
        for i, row in enumerate(rows)
    ]
    connection.executemany(f"INSERT INTO jobs VALUES ({', '.join('?' for _ in columns)})", old)
    connection.commit()
    connection.close()
    result = cli("campaign", "report", str(directory))
    assert result.returncode == 0, result.stderr
    report = (directory / "report.md").read_text(encoding="utf-8")
    assert "8 of 8 jobs done" in report
    assert "8 rows of the ledger are no job of this spec" in report
    assert "/4 = " in report and "/8 = " not in report  # 4 filtered runs, not 8


def test_a_ledger_fifo_is_refused_without_opening_it(tmp_path):
    out = tmp_path / "c"
    out.mkdir()
    os.mkfifo(out / LEDGER_NAME)
    spec = _spec_file(tmp_path, TINY)
    for args in (("run", str(spec), "--out", str(out), "--executor", "serial"), ("report", str(out))):
        _refused(cli("campaign", *args, timeout=60), "regular file")


def test_a_locked_ledger_waits_then_says_so(tiny_campaign, tmp_path, monkeypatch):
    import safewing.campaign.ledger as ledger_module

    monkeypatch.setattr(ledger_module, "BUSY_TIMEOUT_S", 0.5)
    directory = _copy(tiny_campaign, tmp_path / "c")
    holder = sqlite3.connect(directory / LEDGER_NAME, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        with pytest.raises(RunFolderError, match="locked by another writer"):
            Ledger(directory / LEDGER_NAME)
    finally:
        holder.close()


def test_a_read_only_ledger_is_one_line(tiny_campaign, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes read-only files")
    directory = _copy(tiny_campaign, tmp_path / "c")
    spec = _spec_file(tmp_path, TINY.replace("draws = 4", "draws = 5"))
    (directory / "spec.toml").write_text((directory / "spec.toml").read_text())  # same spec: resume
    (directory / LEDGER_NAME).chmod(0o444)
    try:
        result = cli("campaign", "run", str(_spec_file(tmp_path, TINY, "same.toml")), "--out", str(directory),
                     "--executor", "serial")  # fmt: skip
        _refused(result, "read-only")
    finally:
        (directory / LEDGER_NAME).chmod(0o644)
    assert spec.exists()


def test_two_runs_at_once_on_a_new_folder(tmp_path):
    spec = _spec_file(tmp_path, TINY.replace("draws = 4", "draws = 40").replace("batch = 2", "batch = 1"))
    out = tmp_path / "new"
    command = [sys.executable, "-m", "safewing", "campaign", "run", str(spec), "--out", str(out),
               "--executor", "serial", "--quiet"]  # fmt: skip
    runs = [subprocess.Popen(command, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]  # fmt: skip
    outcomes = [(run.wait(timeout=300), run.stderr.read()) for run in runs]
    codes = sorted(code for code, _ in outcomes)
    assert codes[0] in (0, 1) and codes[1] in (0, 1, 2), outcomes
    for code, err in outcomes:
        if code == 2:
            assert err.count("\n") == 1 and f"another safewing campaign is running in {out}" in err, err
    assert ".partial" not in "".join(err for _, err in outcomes)
    assert not [p for p in out.iterdir() if p.name.endswith(".partial")]
    assert len(read_rows(out / LEDGER_NAME)[1]) == 80


@pytest.mark.slow  # long; CI's slow step runs it
def test_an_interrupted_report_leaves_the_previous_one_whole(tiny_campaign, tmp_path):
    directory = _copy(tiny_campaign, tmp_path / "c")
    assert cli("campaign", "report", str(directory)).returncode == 0
    before = _tree(directory)
    command = [sys.executable, "-m", "safewing", "campaign", "report", str(directory)]
    for delay in (1.0, 2.0, 3.0, 4.0):
        process = subprocess.Popen(
            command, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=default_sigint
        )
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=120)
        after = _tree(directory)
        assert not [name for name in after if "partial" in name], sorted(after)
        if process.returncode == 0:  # finished before the signal: a whole new report
            assert sorted(after) == sorted(before)
        else:  # 130, or -2 when Ctrl-C comes while Python starts: the previous report whole
            assert after == before, process.returncode


def _pool_children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found.update(int(child) for child in (task / "children").read_text().split())
    return found


def _alive(pid: int) -> bool:
    try:
        state = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines() if line.startswith("State:"))
    except (FileNotFoundError, ProcessLookupError):
        return False
    return "Z" not in state


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="Linux /proc")
@pytest.mark.parametrize("how", ["kill", "interrupt"])
def test_a_process_pool_driver_leaves_nothing_running(tmp_path, how):
    spec = _spec_file(tmp_path, TINY.replace("draws = 4", "draws = 400").replace("batch = 2", "batch = 1")
                      .replace("duration = 0.5", "duration = 5.0"))  # fmt: skip
    out = tmp_path / "c"
    command = [sys.executable, "-m", "safewing", "campaign", "run", str(spec), "--out", str(out),
               "--executor", "process", "--workers", "2", "--quiet"]  # fmt: skip
    process = subprocess.Popen(command, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=default_sigint)  # fmt: skip
    deadline = time.monotonic() + 120
    children: set[int] = set()
    while time.monotonic() < deadline and process.poll() is None:
        children = _pool_children(process.pid)
        if len(children) >= 2 and (out / LEDGER_NAME).exists() and read_rows(out / LEDGER_NAME)[1]:
            break
        time.sleep(0.05)
    assert process.poll() is None and children
    process.send_signal(signal.SIGKILL if how == "kill" else signal.SIGINT)
    process.wait(timeout=60)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(pid) for pid in children):
        time.sleep(0.1)
    assert not [pid for pid in children if _alive(pid)]
    if how == "interrupt":
        assert process.returncode == 130
        assert len(process.stderr.read().strip().splitlines()) == 1
    import fcntl

    with open(out / ".campaign.lock", "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)  # free


def test_jobs_expand_once_per_key(tiny_campaign):
    spec = spec_from_dict(tomllib.loads(TINY))
    assert len({item.key for item in expand(spec)}) == spec.job_count
    with pytest.raises(ScenarioError):
        spec_from_dict(tomllib.loads(TINY.replace('name = "tiny"', 'name = "a\\u0007b"')))
