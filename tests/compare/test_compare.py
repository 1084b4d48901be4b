"""The comparison harness: `safewing compare` on a small circle, and its parts against closed forms."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import safewing as sw
from safewing.adapters.bluesky_bridge import bluesky_available
from safewing.cli import main
from safewing.compare import COLUMNS, GROUPS, compare, load_specs
from safewing.compare.base import ARRIVAL_RADIUS, ArrivalRecorder, cruise_speed, plain_result
from safewing.compare.methods import METHODS, OrcaMethod, with_settings
from safewing.compare.orca import orca_available, project
from safewing.sim import RunInfo, StepData

# BlueSky's state-based conflict detection builds numpy matrices (its code, not safewing's).
pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")

SMALL_CIRCLE = """\
name = "small-circle"
[sensing]
range = 350.0
[nominal]
kind = "heading"
speed = 20.0
[sim]
dt = 0.02
duration = 24.0
[formation]
kind = "circle"
count = 8
radius = 200.0
"""

ALL = ["safewing", "safewing-paper", "orca", "orca-native", "mvp", "unfiltered"]


@pytest.fixture(scope="module")
def small_circle(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "small-circle.toml"
    path.write_text(SMALL_CIRCLE)
    return path


@pytest.fixture(scope="module")
def compared(small_circle, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "out"
    code = main(["compare", str(small_circle), "--methods", ",".join(ALL), "--out", str(out), "--quiet"])
    with open(out / "comparison.csv", newline="") as handle:
        reader = csv.DictReader(handle)
        rows = {row["method"]: row for row in reader}
        header = reader.fieldnames
    return code, out, header, rows


def _available(name):
    return METHODS[name]().available() is None


def test_compare_writes_one_row_per_available_method_with_the_table_columns(compared):
    code, out, header, rows = compared
    assert code == 0  # no safewing method below D_s
    assert header == [*COLUMNS, "notes"]
    expected = [m for m in ALL if _available(m)]
    assert list(rows) == expected
    assert {row["scenario"] for row in rows.values()} == {"small-circle"}
    text = (out / "comparison.md").read_text()
    assert "| scenario | method |" in text and "safewing compare" in text
    assert (out / "separation-small-circle.png").stat().st_size > 0
    for method in ALL:
        if not _available(method):
            assert f"skipped `{method}`" in text


@pytest.mark.parametrize(
    "method, eps, weights, clip", [("safewing", "auto", "range", True), ("safewing-paper", 0.0, "identity", False)]
)
def test_each_safewing_method_matches_a_direct_simulate_run(compared, small_circle, method, eps, weights, clip):
    _, _, _, rows = compared
    scenario = with_settings(sw.load_scenario(str(small_circle)), eps, weights, clip)
    direct = sw.simulate(scenario)
    assert float(rows[method]["min_separation_m"]) == pytest.approx(float(direct.min_separation.min()), rel=1e-12)
    assert int(rows[method]["pairs_below_d_safe"]) == direct.stats["pairs_below_d_safe"] == 0


def test_unfiltered_circle_collides_and_arrives_on_time(compared):
    # Nominal flight points straight at the antipode at the cruise speed: delay ~ 0 (one step).
    _, _, _, rows = compared
    row = rows["unfiltered"]
    assert float(row["min_separation_m"]) < 1e-6 and int(row["pairs_below_d_safe"]) == 28
    assert float(row["arrival_fraction"]) == 1.0
    assert abs(float(row["max_delay_s"])) <= 0.021


@pytest.mark.skipif(orca_available() is not None, reason="pyrvo not installed")
def test_orca_rows_say_what_the_methods_are(compared):
    _, _, _, rows = compared
    assert int(rows["orca"]["actuator_violations"]) == 0  # projected onto the box
    assert int(rows["orca-native"]["actuator_violations"]) > 0  # holonomic
    assert float(rows["orca-native"]["arrival_fraction"]) == 0.0  # symmetric deadlock


def test_a_method_without_its_package_is_skipped_with_a_line(small_circle, monkeypatch):
    monkeypatch.setattr(OrcaMethod, "available", lambda self: "pyrvo is not installed (test)")
    scenario = sw.load_scenario(str(small_circle), ["sim.duration=1.0"])
    comparison = compare([scenario], ["unfiltered", "orca"])
    assert comparison.skipped == {"orca": "pyrvo is not installed (test)"}
    assert [row["method"] for row in comparison.rows] == ["unfiltered"]


def test_specs_groups_files_and_errors(small_circle):
    table = load_specs("table")
    assert [s.name for s in table] == list(GROUPS["table"])
    assert [s.count for s in table] == [20, 50, 100, 200, 100, 100, 100]
    assert {s.nominal.kind for s in table} == {"heading"} and {s.nominal.speed for s in table} == {20.0}
    assert [s.name for s in load_specs(f"circle-20, {small_circle}")] == ["circle-20", "small-circle"]
    with pytest.raises(sw.ScenarioError):
        load_specs(" , ")
    with pytest.raises(sw.ScenarioError):
        load_specs("circle-20,circle-20")


def test_cli_refuses_an_unknown_method(small_circle, tmp_path, capsys):
    assert main(["compare", str(small_circle), "--methods", "safewing,magic", "--out", str(tmp_path / "x")]) == 2
    assert "magic" in capsys.readouterr().err


def test_arrival_time_of_a_straight_flight_is_the_closed_form():
    # One aircraft 1000 m from its goal, facing it, flying the heading controller at 20 m/s:
    # it arrives at (1000 - 50) / 20 = 47.5 s, so the delay is 0 to within a step.
    scenario = sw.load_scenario(
        "head-on", ["nominal.kind='heading'", "nominal.speed=20.0", "sim.duration=60.0", "sim.dt=0.01"]
    )
    scenario = sw.Scenario(**{**scenario.__dict__, "aircraft": scenario.aircraft[:1], "formation": None})
    start = scenario.initial_states()[0]
    goal = scenario.goals()[0]
    distance = float(np.linalg.norm(goal - start[[0, 1, 3]]))
    assert cruise_speed(scenario) == 20.0
    recorder = ArrivalRecorder()
    result = sw.simulate(scenario, safety_filter=sw.Unfiltered(scenario.vehicle), recorders=[recorder])
    arrival = float(result.extras["arrival.time_s"][0])
    assert arrival == pytest.approx((distance - ARRIVAL_RADIUS) / 20.0, abs=0.011)
    assert abs(result.stats["arrival.mean_delay_s"]) <= 0.011


def test_arrival_recorder_counts_only_aircraft_that_reach_the_radius():
    scenario = sw.load_scenario("head-on")
    recorder = ArrivalRecorder(radius=50.0)
    info = RunInfo(scenario, 2, 1, 0.1, 1, scenario.vehicle)
    recorder.start(info)
    states = scenario.initial_states()
    near = states.copy()
    near[0, [0, 1, 3]] = scenario.goals()[0] + np.array([30.0, 40.0, 0.0])  # exactly 50 m away
    recorder.record(StepData(0, 0.0, near, np.zeros((2, 3)), plain_result(np.zeros((2, 3)))))
    out = recorder.finish(states)
    assert out.stats["fraction"] == 0.5
    assert np.isnan(out.arrays["time_s"][1]) and out.arrays["time_s"][0] == 0.0


def test_projection_onto_fixed_wing_limits_is_the_closed_form():
    limits = sw.FixedWingLimits()
    dt = 0.01
    states = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 3.0, 0.0]])
    velocity = np.array([[30.0, 0.0], [10.0 * math.cos(0.501), 10.0 * math.sin(0.501)], [0.0, 20.0], [0.0, 0.0]])
    u = project(states, velocity, np.array([0.0, 1.0, -9.0, 0.0]), limits, dt)
    assert u[:, 0] == pytest.approx([25.0, 15.0, 20.0, 15.0])  # clipped into [15, 25]
    assert u[1, 1] == pytest.approx(0.001 / dt)  # a small change is flown exactly
    assert u[2, 1] == pytest.approx(limits.omega_max)  # pi/2 - 1 rad is more than one step's turn
    assert u[3, 1] == 0.0  # ORCA asks to stop: keep the heading
    assert u[:, 2] == pytest.approx([0.0, 1.0, -limits.zeta_max, 0.0])


@pytest.mark.skipif(bluesky_available() is not None, reason="bluesky-simulator not installed")
def test_mvp_row_has_the_same_summary_keys(compared):
    _, _, header, rows = compared
    row = rows["mvp"]
    assert all(row[key] != "" for key in ("min_separation_m", "pairs_below_d_safe", "throughput"))
    assert "zone 5 m" in row["notes"]


@given(
    theta=st.floats(-10.0, 10.0),
    vx=st.floats(-40.0, 40.0),
    vy=st.floats(-40.0, 40.0),
    zeta=st.floats(-10.0, 10.0),
    dt=st.floats(1e-3, 0.5),
)
def test_projection_is_always_flyable(theta, vx, vy, zeta, dt):
    limits = sw.FixedWingLimits()
    states = np.array([[0.0, 0.0, theta, 0.0]])
    u = project(states, np.array([[vx, vy]]), np.array([zeta]), limits, dt)
    assert limits.contains(u).all()


def test_bluesky_plugin_path_command_prints_the_plugin_file(capsys):
    assert main(["bluesky-plugin-path"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed.endswith("bluesky_plugin.py") and "def init_plugin" in open(printed).read()
