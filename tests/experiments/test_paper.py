"""The paper's numbers, reproduced through the simulator."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from safewing import experiments
from safewing.campaign import grid, run_job
from safewing.executors import run_jobs
from safewing.scenarios.build import PAPER_SETTINGS

SHARED_SWEEP = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "paper_sensing_sweep.csv"


def test_embedded_paper_curve_matches_the_reference_data():
    if not SHARED_SWEEP.exists():
        pytest.skip("../shared/reference is not present in this checkout")
    with open(SHARED_SWEEP) as handle:
        rows = list(csv.DictReader(handle))
    np.testing.assert_allclose([float(r["sensing_range_m"]) for r in rows], experiments.PAPER_SWEEP_RANGES, atol=1e-4)
    np.testing.assert_allclose(
        [float(r["min_separation_m"]) for r in rows], experiments.PAPER_SWEEP_SEPARATION, atol=1e-9
    )


@pytest.mark.parametrize("index", [0, 4, 24])
def test_sweep_points_within_a_decimetre_of_the_paper(index):
    sensing_range = experiments.PAPER_SWEEP_RANGES[index]
    (summary,) = run_jobs(run_job, grid("head-on", [("sensing.range", [sensing_range])]))
    assert summary["min_separation_m"] >= 5.0
    assert abs(summary["min_separation_m"] - experiments.PAPER_SWEEP_SEPARATION[index]) < 0.1


@pytest.mark.slow
def test_full_sensing_sweep(tmp_path):
    rows = experiments.sensing_sweep(tmp_path)
    assert len(rows) == 25
    for row in rows:
        assert row["min_separation_m"] >= 5.0
        assert abs(row["difference_m"]) < 0.1
    header = (tmp_path / "sensing_sweep.csv").read_text().splitlines()[0]
    assert header.startswith("sensing_range_m,min_separation_m,min_barrier,max_command_step_v,max_command_step_omega")
    assert (tmp_path / "sensing_sweep.png").exists()


@pytest.mark.slow
def test_twenty_aircraft_with_limited_sensing(tmp_path):
    numbers = experiments.twenty(tmp_path)
    assert numbers["limited"]["min_separation_m"] >= 5.0
    assert numbers["limited"]["infeasible_steps"] == 0
    assert numbers["unlimited"]["min_separation_m"] >= 5.0
    assert (tmp_path / "twenty.png").exists() and (tmp_path / "twenty" / "summary.json").exists()


@pytest.mark.slow
def test_motivating_examples(tmp_path):
    numbers = experiments.examples(tmp_path)
    one, two = numbers["example1"], numbers["example2"]
    # Example 1: safe by h_straight at the start, negative at first detection, collision unfiltered.
    assert one["h_at_start"] >= 0.0
    assert one["h_at_first_detection"] < 0.0
    assert one["min_separation_unfiltered_m"] < one["d_safe_m"]
    # Example 2: plain h_turn jumps at detection; h~ does not.
    assert two["plain_omega_jump_at_detection"] > 0.1
    assert two["compatible_command_jump_at_detection"] < 1e-6
    assert json.loads((tmp_path / "examples.json").read_text()) == numbers
    assert (tmp_path / "example1.png").exists() and (tmp_path / "example2.png").exists()


def test_report_lists_the_traps(tmp_path):
    path = experiments.write_report(tmp_path)
    text = path.read_text()
    for trap in ("318.4088", "1250 feet", "degrees-to-radians"):
        assert trap in text


@pytest.mark.slow
def test_quick_stress_suite_is_safe_with_the_defaults(tmp_path):
    rows = experiments.stress(tmp_path, quick=True)
    for row in rows:
        assert row["pairs_below_d_safe"] == 0, row
        assert row["infeasible_steps"] == 0, row
        assert row["longest_filter_flip_streak_omega"] <= 3, row  # the filter does not chatter
        if "heading-nominal" in row["case"] or row["case"].startswith("circle"):
            assert row["bound_flips_omega"] == 0, row  # nor does anything else there
    assert (tmp_path / "stress.csv").exists() and (tmp_path / "stress.md").exists()


def test_eps_rule_and_its_cap():
    import math

    import safewing as sw
    from conftest import PAPER_LIMITS
    from safewing.barriers.turn import recommended_eps

    turn = sw.TurnBarrier(PAPER_LIMITS)
    expected = 50 * 4 * turn.radius * turn.d_safe * PAPER_LIMITS.omega_max * 0.005
    assert recommended_eps(turn, 0.005) == pytest.approx(expected) and 85 < expected < 95
    assert recommended_eps(turn, 0.001) == pytest.approx(expected / 5)
    # Near R_min the cap keeps xi > 0: the minimum range is the paper's whatever dt is.
    capped = recommended_eps(turn, 0.005, sensing_range=319.0)
    assert capped < expected
    smooth = sw.TurnBarrier(PAPER_LIMITS, eps=capped)
    assert smooth.xi_for_range(319.0) > 0 and math.isfinite(smooth.min_sensing_range())


def test_diagnose_traces_the_pair_before_the_violation(tmp_path):
    overrides = ["barrier.kind=straight", "sensing.range=30", "sim.duration=12"]
    summary = experiments.diagnose("head-on", overrides, tmp_path, window_s=1.0)
    assert summary["violated"] and summary["pair"] == [0, 1]
    assert summary["separation_m"] < 5.0
    rows = (tmp_path / "diagnosis.csv").read_text().strip().splitlines()
    assert rows[0].split(",") == list(experiments.DIAGNOSIS_COLUMNS)
    assert len(rows) == 1 + 201  # one second at dt = 0.005, both ends included
    assert (tmp_path / "diagnosis.png").exists()
    assert json.loads((tmp_path / "diagnosis.json").read_text()) == summary


@pytest.mark.slow
def test_the_papers_settings_lose_separation_where_the_defaults_do_not():
    # The stress suite can fail: the paper's continuous-time settings, run at dt = 0.005 s,
    # lose separation in the converging circle that the defaults keep safe.
    base = ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=90", "sim.seed=1"]
    paper = list(PAPER_SETTINGS)
    (summary,) = run_jobs(run_job, grid("circle-50", [], base + paper))
    assert summary["pairs_below_d_safe"] > 0 and summary["min_separation_m"] < 5.0
