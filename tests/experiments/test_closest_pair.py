"""``safewing diagnose``'s separation diagnosis (:mod:`safewing.experiments.closest_pair`), left as it was."""

from __future__ import annotations

import csv
import json

import numpy as np

import safewing as sw
from safewing.cli import main

DIAGNOSIS_FILES = {"diagnosis.csv", "diagnosis.json", "diagnosis.png"}
# The keys diagnosis.json had before the stuck groups: they must stay exactly these.
DIAGNOSIS_KEYS = {
    "scenario",
    "violated",
    "step",
    "t_s",
    "pair",
    "separation_m",
    "h_at_window_start",
    "h_at_end",
    "a_omega_sign_flips",
    "omega_bound_flips_i",
    "omega_bound_flips_j",
    "min_amplitude_m2",
    "eps_m2",
}


def test_the_separation_diagnosis_is_unchanged_and_no_stuck_file_is_written(tmp_path, capsys):
    out = tmp_path / "d"
    code = main(
        ["diagnose", "head-on", "--set", "barrier.kind=straight", "--set", "sensing.range=30"]
        + ["--set", "sim.duration=12", "--window", "1", "--out", str(out)]
    )
    assert code == 1  # the violation
    assert {p.name for p in out.iterdir()} == DIAGNOSIS_FILES
    summary = json.loads((out / "diagnosis.json").read_text())
    assert set(summary) == DIAGNOSIS_KEYS and summary["violated"] and summary["pair"] == [0, 1]
    # The traced distance column is the plain run's (the diagnosis flies the run it always flew).
    scenario = sw.load_scenario("head-on", ["barrier.kind=straight", "sensing.range=30", "sim.duration=12"])
    plain = sw.simulate(scenario)
    with open(out / "diagnosis.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    steps = np.array([int(float(row["step"])) for row in rows])
    assert steps[-1] == summary["step"]
    expected = np.linalg.norm(plain.states[steps, 0][:, [0, 1, 3]] - plain.states[steps, 1][:, [0, 1, 3]], axis=1)
    assert [float(row["distance_m"]) for row in rows] == expected.tolist()
    printed = capsys.readouterr().out
    text, last = printed.rsplit("}\n", 1)
    assert json.loads(text + "}") == summary
    assert last.strip().startswith("no stuck aircraft") and last.count("\n") == 1
