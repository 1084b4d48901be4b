"""The ledger: resume, one row per key, refusals (other campaign, other schema, pickles)."""

from __future__ import annotations

import hashlib
import pickle
import sqlite3
import tomllib

import pytest

from safewing.campaign.driver import expand, run_campaign
from safewing.campaign.ledger import LEDGER_NAME, Ledger, export, read_rows
from safewing.campaign.spec import spec_from_dict
from safewing.errors import RunFolderError

from .campaign_helpers import SMALL_SPEC, comparable_rows, main_in_process


def _snapshot(directory):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir()) if p.is_file()}


def _tiny(draws=3, seed=11):
    text = SMALL_SPEC.replace("draws = 100", f"draws = {draws}").replace("seed = 11", f"seed = {seed}")
    return spec_from_dict(tomllib.loads(text))


def test_resume_skips_finished_jobs(tmp_path):
    spec = _tiny(draws=5)
    first = run_campaign(spec, tmp_path / "c", executor="serial")
    assert (first.ran, first.skipped) == (10, 0)
    rows = comparable_rows(tmp_path / "c")
    second = run_campaign(spec, tmp_path / "c", executor="serial")
    assert (second.ran, second.skipped) == (0, 10)
    assert comparable_rows(tmp_path / "c") == rows
    _, raw = read_rows(tmp_path / "c" / LEDGER_NAME)
    assert len({r["key"] for r in raw}) == len(raw) == 10
    assert (tmp_path / "c" / "results.csv").read_text().count("\n") == 11


def test_done_rows_are_never_replaced_failed_ones_are(tmp_path):
    spec = _tiny(draws=1)
    run_campaign(spec, tmp_path / "c", executor="serial")
    item = expand(spec)[0]
    with Ledger(tmp_path / "c" / LEDGER_NAME, spec.digest) as ledger:
        before = ledger.connection.execute("SELECT * FROM jobs WHERE key = ?", (item.key,)).fetchall()
        ledger.record([{**item.row(), "status": "failed", "error": "X: y", "metrics": None}])
        assert ledger.connection.execute("SELECT * FROM jobs WHERE key = ?", (item.key,)).fetchall() == before
        ledger.connection.execute("UPDATE jobs SET status = 'failed' WHERE key = ?", (item.key,))
        assert item.key not in ledger.done_keys()
    again = run_campaign(spec, tmp_path / "c", executor="serial")
    assert again.ran == 1
    _, rows = read_rows(tmp_path / "c" / LEDGER_NAME)
    assert [r["status"] for r in rows] == ["done", "done"]


def test_mismatched_out_refused_ledger_untouched(tmp_path, small_spec_file, capsys):
    other = tmp_path / "other.toml"
    other.write_text(SMALL_SPEC.replace("draws = 100", "draws = 2"), encoding="utf-8")
    out = str(tmp_path / "c")
    code, _, err = main_in_process(
        capsys, "campaign", "run", str(other), "--out", out, "--executor", "serial", "--quiet"
    )
    assert code == 0, err
    before = _snapshot(tmp_path / "c")
    code, stdout, err = main_in_process(capsys, "campaign", "run", str(small_spec_file), "--out", out)
    assert code == 2
    assert err.count("\n") == 1 and "holds the ledger of campaign 'small'" in err
    assert stdout == ""
    assert _snapshot(tmp_path / "c") == before


def test_folder_with_other_files_refused(tmp_path, small_spec_file, capsys):
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "notes.txt").write_text("mine")
    code, _, err = main_in_process(capsys, "campaign", "run", str(small_spec_file), "--out", str(tmp_path / "c"))
    assert code == 2 and "holds no campaign ledger" in err
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["notes.txt"]


def test_readers_refuse_what_is_not_a_ledger(tmp_path, capsys):
    folder = tmp_path / "c"
    folder.mkdir()
    path = folder / LEDGER_NAME
    path.write_bytes(pickle.dumps({"key": "value"}))
    with pytest.raises(RunFolderError, match="another kind of file"):
        read_rows(path)
    path.unlink()
    connection = sqlite3.connect(path)
    connection.execute("CREATE TABLE jobs (key TEXT, payload BLOB)")
    connection.commit()
    connection.close()
    with pytest.raises(RunFolderError, match="another layout"):
        read_rows(path)
    code, _, err = main_in_process(capsys, "campaign", "report", str(folder))
    assert code == 2 and err.count("\n") == 1


def test_binary_values_refused(tmp_path):
    spec = _tiny(draws=1)
    run_campaign(spec, tmp_path / "c", executor="serial")
    path = tmp_path / "c" / LEDGER_NAME
    connection = sqlite3.connect(path)
    connection.execute("UPDATE jobs SET metrics = ? WHERE rowid = 1", (pickle.dumps([1, 2]),))
    connection.commit()
    connection.close()
    with pytest.raises(RunFolderError, match="binary data"):
        read_rows(path)
    with pytest.raises(RunFolderError):
        export(tmp_path / "c")


def test_parquet_export_matches_the_csv(serial_campaign):
    pq = pytest.importorskip("pyarrow.parquet")
    import csv

    files = export(serial_campaign)
    assert [p.name for p in files] == ["results.csv", "results.parquet"]
    table = pq.read_table(serial_campaign / "results.parquet").to_pylist()
    with open(serial_campaign / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(table) == len(rows) == 200
    assert [r["key"] for r in table] == [r["key"] for r in rows]
    assert [r["min_separation_m"] for r in table] == [float(r["min_separation_m"]) for r in rows]
    assert {"param_crossing_angle_deg", "eps_m2", "filtered"} <= set(table[0])


def test_second_driver_on_the_same_folder_refused(tmp_path):
    fcntl = pytest.importorskip("fcntl")
    spec = _tiny(draws=1)
    run_campaign(spec, tmp_path / "c", executor="serial")
    with open(tmp_path / "c" / ".campaign.lock", "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a driver that is running
        with pytest.raises(RunFolderError, match="another safewing campaign is running"):
            run_campaign(spec, tmp_path / "c", executor="serial")
    assert run_campaign(spec, tmp_path / "c", executor="serial").skipped == 2


def test_metrics_with_numpy_scalars_and_nan_are_stored_as_json(tmp_path):
    import numpy as np

    spec = _tiny(draws=1)
    run_campaign(spec, tmp_path / "c", executor="serial")
    item = expand(spec)[0]
    with Ledger(tmp_path / "c" / LEDGER_NAME, spec.digest) as ledger:
        ledger.connection.execute("DELETE FROM jobs WHERE key = ?", (item.key,))
        metrics = {"min_separation_m": np.float64("nan"), "steps": np.int64(10), "delay_mean_s": float("inf")}
        ledger.record([{**item.row(), "status": "done", "metrics": metrics}])
    _, rows = read_rows(tmp_path / "c" / LEDGER_NAME)
    row = next(r for r in rows if r["key"] == item.key)
    assert row["metrics"] == {"min_separation_m": None, "steps": 10, "delay_mean_s": None}
    assert row["min_separation_m"] is None and row["steps"] == 10
