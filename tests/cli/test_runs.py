"""The commands on one scenario and its run folder (``safewing.cli.runs``)."""

import json

import numpy as np
import pytest

from safewing.cli import main
from safewing.cli.runs import parse_grid


def test_run_builtin_circle_writes_a_sane_run_folder(tmp_path, capsys):
    out = tmp_path / "circle"
    assert main(["run", "circle-20", "--out", str(out), "--set", "sim.duration=40"]) == 0
    for name in (
        "scenario.toml",
        "trajectory.npz",
        "summary.json",
        "paths.png",
        "separation.png",
        "barrier.png",
        "commands.png",
    ):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "min_separation_m",
        "min_barrier",
        "separation_violations",
        "actuator_violations",
        "fallback_steps",
        "infeasible_steps",
        "max_command_step",
        "steps",
        "aircraft",
        "wall_time_s",
    ):
        assert key in summary
    assert summary["min_separation_m"] >= 5.0 and summary["aircraft"] == 20 and summary["steps"] == 8000
    assert set(summary["max_command_step"]) == {"v", "omega", "zeta"}
    with np.load(out / "trajectory.npz") as data:
        assert data["states"].shape == (8001, 20, 4)
    # Re-plot from the arrays without re-running.
    (out / "paths.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "paths.png").exists()


def test_check_prints_r_min_and_xi(capsys):
    assert main(["check", "head-on"]) == 0
    text = capsys.readouterr().out
    assert "min_sensing_range_m = 318.4168" in text and "xi_m" in text
    assert main(["check", "head-on", "--json", "--set", "sensing.range=350"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["derived"]["xi_m"] == pytest.approx(31.5866, abs=1e-3)


def test_list_names_the_builtins(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "circle-20" in out and "head-on" in out


def test_sweep_writes_csv_and_plot(tmp_path, capsys):
    out = tmp_path / "sweep"
    code = main(["sweep", "head-on", "--set", "sensing.range=320:330:2", "--fix", "sim.duration=12", "--out", str(out)])
    assert code == 0
    rows = (out / "sweep.csv").read_text().strip().splitlines()
    assert rows[0].startswith("sensing.range,min_separation_m") and len(rows) == 3
    assert (out / "sweep.png").exists()


def test_a_two_key_sweep_writes_every_point_in_grid_order(tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["sweep", "head-on", "--set", "sensing.range=320:330:2", "--set", "sim.duration=2:4:2", "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    rows = [row.split(",")[:2] for row in (out / "sweep.csv").read_text().strip().splitlines()]
    assert rows == [["sensing.range", "sim.duration"], ["320", "2"], ["320", "4"], ["330", "2"], ["330", "4"]]
    assert (out / "sweep.png").exists()
    assert capsys.readouterr().out.startswith("4 runs, 0 below d_safe")


def test_parse_grid():
    assert parse_grid("formation.count=10:30:3") == ("formation.count", [10, 20, 30])
    assert parse_grid("sensing.range=320:321:3")[1] == [320.0, 320.5, 321.0]


def test_unsafe_run_exits_1(tmp_path):
    # h_straight with a 30 m sensor (paper Section III): the head-on pair collides.
    argv = [
        "run",
        "head-on",
        "--out",
        str(tmp_path / "unsafe"),
        "--no-plots",
        "--set",
        "barrier.kind=straight",
        "--set",
        "sensing.range=30",
        "--set",
        "sim.duration=12",
    ]
    assert main(argv) == 1


def test_single_aircraft_run_writes_valid_json(tmp_path):
    scenario = tmp_path / "one.toml"
    scenario.write_text(
        "[sim]\nduration = 1.0\n[[aircraft]]\nposition = [0.0, 0.0, 0.0]\nheading_deg = 0.0\ngoal = [100.0, 0.0, 0.0]\n"
    )
    out = tmp_path / "one"
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 0
    text = (out / "summary.json").read_text()
    assert "Infinity" not in text and json.loads(text)["min_separation_m"] is None


def test_check_and_the_summary_agree_on_d_safe_and_the_buffer(tmp_path, capsys):
    # With a robustness margin the barrier certifies D_s + margin; D_s stays what the run measures.
    overrides = ["--set", "sensing.range=500", "--set", "robustness.margin=2.5", "--set", "sim.duration=0.2"]
    assert main(["check", "head-on", "--json", *overrides]) == 0
    derived = json.loads(capsys.readouterr().out)["derived"]
    assert main(["run", "head-on", "--out", str(tmp_path / "run"), *overrides]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert derived["d_safe_m"] == summary["d_safe_m"] == 5.0
    assert derived["buffer_m"] == summary["margin_m"] == 2.5
