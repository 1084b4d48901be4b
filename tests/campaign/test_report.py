"""report.md with the statistics of the ledger, rerun of a worst draw, campaign check."""

from __future__ import annotations

import json

from safewing.campaign.ledger import LEDGER_NAME, read_rows
from safewing.campaign.report import cell_statistics, liveness_statistics
from safewing.campaign.stats import risk_ratio, wilson_interval

from .campaign_helpers import main_in_process


def test_report_numbers_match_the_ledger(serial_campaign, capsys):
    code, _, err = main_in_process(capsys, "campaign", "report", str(serial_campaign))
    assert code == 0, err
    text = (serial_campaign / "report.md").read_text()
    _, rows = read_rows(serial_campaign / LEDGER_NAME)
    filtered = [r for r in rows if r["filtered"]]
    twins = [r for r in rows if not r["filtered"]]
    los = sum(r["min_separation_m"] < r["d_safe_m"] for r in filtered)
    los_twins = sum(r["min_separation_m"] < r["d_safe_m"] for r in twins)
    assert 0 < los_twins  # the short converging draws do lose separation without the filter
    low, high = wilson_interval(los, len(filtered))
    assert f"{los}/{len(filtered)} = {los / len(filtered):.4f} [{low:.4f}, {high:.4f}]" in text
    stats = cell_statistics(rows)
    assert stats["risk_ratio"] == risk_ratio(los, 100, los_twins, 100)
    assert stats["filtered"]["runs"] == stats["unfiltered"]["runs"] == 100
    assert (serial_campaign / "cdf_pairs.png").stat().st_size > 1000
    assert (serial_campaign / "results.csv").read_text().count("\n") == 201
    worst = min(filtered, key=lambda r: r["min_separation_m"])
    assert f"campaign rerun {serial_campaign} {worst['key'][:12]} --out" in text
    assert (serial_campaign / "worst" / f"{worst['key'][:12]}.toml").is_file()


def test_rerun_reproduces_a_ledger_row(serial_campaign, tmp_path, capsys):
    _, rows = read_rows(serial_campaign / LEDGER_NAME)
    for row in (min(rows, key=lambda r: r["min_separation_m"]), next(r for r in rows if not r["filtered"])):
        out = tmp_path / row["key"][:8]
        code, out_text, err = main_in_process(
            capsys, "campaign", "rerun", str(serial_campaign), row["key"][:12], "--out", str(out), "--no-plots"
        )
        assert code == (1 if row["min_separation_m"] < row["d_safe_m"] else 0), err
        summary = json.loads((out / "summary.json").read_text())
        assert summary["min_separation_m"] == row["min_separation_m"]
        assert summary["fallback_steps"] == row["fallback_steps"]
        assert ("unfiltered" in out_text) == (not row["filtered"])
    # Unknown key: one line, exit 2.
    code, _, err = main_in_process(capsys, "campaign", "rerun", str(serial_campaign), "ffffffffffff", "--out", "x")
    assert code == 2 and err.count("\n") == 1 and "0 jobs match" in err


def test_the_worst_draw_reruns_with_its_replay(serial_campaign, tmp_path, capsys):
    _, rows = read_rows(serial_campaign / LEDGER_NAME)
    worst = min(rows, key=lambda r: r["min_separation_m"])
    out = tmp_path / "worst"
    code, _, err = main_in_process(
        capsys,
        "campaign",
        "rerun",
        str(serial_campaign),
        worst["key"][:12],
        "--out",
        str(out),
        "--no-plots",
        "--replay",
    )
    assert code in (0, 1), err
    page = (out / "replay.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and "Content-Security-Policy" in page
    # The report lists, for each worst draw, the command that re-flies it with its replay.
    from safewing.campaign.report import write_report

    listed = [line for line in write_report(serial_campaign).read_text().splitlines() if "campaign rerun" in line]
    assert listed and all(line.rstrip(" |").endswith("--replay`") for line in listed)


def test_check_counts_and_estimates(small_spec_file, capsys):
    code, out, err = main_in_process(capsys, "campaign", "check", str(small_spec_file), "--workers", "2")
    assert code == 0, err
    assert "1 classes x 1 grid points x 100 draws x 2 (unfiltered twins) = 200 jobs, 4 per task" in out
    line = next(line for line in out.splitlines() if line.startswith("estimate:"))
    assert "serial" in line and "on 2 workers" in line


def test_run_prints_plain_progress_and_refuses_bad_executor_options(tmp_path, capsys):
    from .campaign_helpers import SMALL_SPEC

    spec = tmp_path / "tiny.toml"
    spec.write_text(SMALL_SPEC.replace("draws = 100", "draws = 5"), encoding="utf-8")
    out = str(tmp_path / "c")
    argv = ("campaign", "run", str(spec), "--out", out, "--executor", "serial")
    code, stdout, err = main_in_process(capsys, "-v", *argv)
    assert code in (0, 1), err
    lines = [line for line in err.splitlines() if line.startswith("safewing: campaign: ")]
    assert lines[0].startswith("safewing: campaign: 0/10 jobs (0%), 0 failed")
    assert lines[-1].startswith("safewing: campaign: 10/10 jobs (100%), 0 failed")
    assert "jobs/s, ETA 0m00s" in lines[-1]
    code, _, err = main_in_process(capsys, *argv)  # off a terminal, unasked: no progress lines
    assert code in (0, 1) and "campaign: " not in err
    assert stdout.startswith("10 jobs: 0 already done, 10 run on serial")
    for argv, message in (
        (["--executor", "serial", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler: expected --executor dask"),
        (["--workers", "0"], "--workers: expected an integer >= 1, got 0"),
        (["--scheduler", "127.0.0.1:1"], "--scheduler: expected an address like tcp://HOST:PORT"),
    ):
        code, _, err = main_in_process(capsys, "campaign", "run", str(spec), "--out", out, *argv)
        assert code == 2 and err.count("\n") == 1 and message in err, err


def _live_row(filtered=True, status="done", **metrics):
    base = {"due_aircraft": 0, "arrivals": 0, "on_time_fraction": None, "delay_mean_s": None, "delay_p95_s": None,
            "delay_max_s": None, "departure_delay_max_s": None, "stuck_aircraft": 0}  # fmt: skip
    separation = metrics.pop("separation", 9.0)
    return {"status": status, "filtered": filtered, "aircraft": 10, "min_separation_m": separation, "d_safe_m": 5.0,
            "metrics": {**base, **metrics}}  # fmt: skip


def test_liveness_statistics_sum_the_runs():
    rows = [
        _live_row(due_aircraft=10, arrivals=10, on_time_fraction=1.0, delay_mean_s=2.0, delay_p95_s=4.0,
                  delay_max_s=5.0, departure_delay_max_s=0.5),
        _live_row(due_aircraft=8, arrivals=9, on_time_fraction=0.75, delay_mean_s=12.0, delay_p95_s=30.0,
                  delay_max_s=80.0, stuck_aircraft=2, separation=4.5),
        _live_row(filtered=False, due_aircraft=10, arrivals=1, on_time_fraction=0.1),  # a twin: not counted
        _live_row(status="failed"),
    ]  # fmt: skip
    live = liveness_statistics(rows)
    assert live is not None
    assert (live["runs"], live["aircraft"], live["due"], live["on_time"], live["arrivals"]) == (2, 20, 18, 16, 19)
    assert live["runs_all_on_time"] == 1 and live["wilson"] == wilson_interval(1, 2)
    assert live["runs_with_los"] == 1 and live["min_separation"] == 4.5
    assert live["delay_mean"] == (2.0 * 10 + 12.0 * 9) / 19
    assert (live["delay_p95"], live["delay_max"], live["held_entry_max"], live["stuck"]) == (30.0, 80.0, 0.5, 2)
    # Goals beyond the run (pair encounters): no liveness table.
    assert liveness_statistics([_live_row(), _live_row()]) is None
    # Rows of runs recorded before blocking was measured: n/a, not 0.
    assert live["blocking_per_aircraft_hour"] is None and live["ended_near_goal"] is None


def test_liveness_statistics_give_the_blocking_rate_per_aircraft_hour():
    rows = [
        _live_row(due_aircraft=10, arrivals=10, on_time_fraction=1.0, aircraft_hours=0.5, blocking_episodes=1,
                  ended_near_goal=0),
        _live_row(due_aircraft=10, arrivals=9, on_time_fraction=0.9, aircraft_hours=1.5, blocking_episodes=3,
                  ended_near_goal=1),
    ]  # fmt: skip
    live = liveness_statistics(rows)
    assert live is not None
    assert (live["aircraft_hours"], live["blocking_episodes"], live["blocking_per_aircraft_hour"]) == (2.0, 4, 2.0)
    assert live["ended_near_goal"] == 1


def test_liveness_statistics_count_the_stuck_groups():
    from safewing.campaign.report import _liveness_table

    rows = [
        _live_row(due_aircraft=10, arrivals=10, on_time_fraction=1.0, stuck_groups=0, stuck_group_aircraft=0),
        _live_row(due_aircraft=10, arrivals=7, on_time_fraction=0.7, stuck_aircraft=4, stuck_groups=2,
                  stuck_group_aircraft=5),
    ]  # fmt: skip
    live = liveness_statistics(rows)
    assert live is not None
    assert (live["stuck"], live["stuck_groups"], live["stuck_group_aircraft"]) == (4, 2, 5)
    table = "\n".join(_liveness_table([("base", live)]))
    assert "stuck groups (aircraft)" in table and "| 2 (5) |" in table
    # A row recorded before the groups were counted: n/a, not 0.
    old = liveness_statistics([*rows, _live_row(due_aircraft=10, arrivals=10, on_time_fraction=1.0)])
    assert old is not None and old["stuck_groups"] is None
    assert "| 4 | n/a |" in "\n".join(_liveness_table([("base", old)]))  # stuck aircraft, then groups


def test_the_latest_draws_are_listed_with_their_diagnose_command(small_spec, tmp_path):
    from safewing.campaign.driver import expand
    from safewing.campaign.report import _late_draws
    from safewing.scenarios import load_scenario, to_toml

    items = [item for item in expand(small_spec) if item.job.filtered][:4]

    def row(item, due, on_time, stuck):
        metrics = {"due_aircraft": due, "on_time_fraction": on_time, "stuck_aircraft": stuck, "arrivals": due}
        return {**item.row(), "status": "done", "aircraft": 2, "metrics": metrics}

    rows = [row(items[0], 2, 1.0, 0), row(items[1], 2, 0.5, 0), row(items[2], 2, 1.0, 1), row(items[3], 0, None, 0)]
    jobs = {item.key: item for item in expand(small_spec)}
    lines = _late_draws(tmp_path, rows, small_spec.labels(), 10, lambda: jobs)
    table = [
        line for line in lines if line.startswith(f"| {items[1].key[:12]}") or line.startswith(f"| {items[2].key[:12]}")
    ]
    # Late first (1 of 2 on time), then stuck; on time and unstuck runs are not listed.
    assert [line[2:14] for line in table] == [items[1].key[:12], items[2].key[:12]]
    assert "| 1/2 | 0 |" in table[0] and "| 2/2 | 1 |" in table[1]
    assert not any(items[0].key[:12] in line or items[3].key[:12] in line for line in lines)
    path = tmp_path / "late" / f"{items[1].key[:12]}.toml"
    assert f"`safewing diagnose {path} --out runs/{items[1].key[:12]}`" in table[0]
    assert to_toml(load_scenario(str(path))) == to_toml(items[1].job.scenario)
    assert _late_draws(tmp_path, [rows[0], rows[3]], small_spec.labels(), 10, lambda: jobs) == []


def test_cell_statistics_count_the_recovery_steps_of_the_metrics():
    # recovery_steps has no ledger column: it comes from each filtered run's metrics (runs recorded
    # before the recovery existed have none: 0).
    def row(filtered=True, **metrics):
        columns = {"fallback_steps": 0, "infeasible_steps": 3, "max_command_step_omega": None,
                   "filter_bound_flips_omega": 0, "steps": 100}  # fmt: skip
        return {**_live_row(filtered=filtered, **metrics), **columns}

    rows = [row(recovery_steps=4), row(recovery_steps=0), row(), row(filtered=False, recovery_steps=50)]
    stats = cell_statistics(rows)
    assert stats["any_recovery"] == 1 and stats["recovery_per_step"] == 4 / (3 * 10 * 100)
