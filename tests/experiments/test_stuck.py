"""``safewing diagnose``'s stuck groups (:mod:`safewing.experiments.stuck`) and the liveness trace they read."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import safewing as sw
from safewing import experiments
from safewing.cli import main
from safewing.errors import ParameterError
from safewing.filters import FilterStatus
from safewing.results import SimResult
from safewing.sim import LivenessRecorder, default_recorders

CIRCLING_PAIR = Path(__file__).parents[1] / "data" / "circling-pair.toml"
STUCK_FILES = {"stuck.json", "stuck.csv", "stuck.png"}
DIAGNOSIS_FILES = {"diagnosis.csv", "diagnosis.json", "diagnosis.png"}


# --------------------------------------------------------------------------- definitions on built arrays


def _built_run(tmp_path: Path) -> SimResult:
    """Five aircraft whose stuck flags, statuses, sensed pairs and headings are set by hand (dt = 0.1 s).

    Stuck samples (one a second): 0 at 10-24 s and 30-54 s (40 s, two spells), 1 at 20-49 s (30 s),
    3 at 10-59 s (50 s); 2 and 4 never. Aircraft 0 (0, 0), 1 (300, 0), 2 (300, 100), 3 (5000, 0),
    4 (0, 100). Sensed: (0, 1) always, both constrained at 25-50 s (farther apart than the coupling
    distance: coupled only by being constrained together); (1, 2) at 30-45 s, 100 m apart (close);
    (0, 4) at 40-45 s, 100 m apart (5 s: too short to join). Headings theta = omega t with omega
    0.1, 0.2, -0.05, 0, 0 rad/s, wrapped to (-pi, pi].
    """
    aircraft = "".join(
        f"[[aircraft]]\nposition = [{x}, {y}, 0.0]\nheading_deg = 0.0\ngoal = [{x + 2000.0}, {y}, 0.0]\n"
        for x, y in [(0.0, 0.0), (300.0, 0.0), (300.0, 100.0), (5000.0, 0.0), (0.0, 100.0)]
    )
    path = tmp_path / "built.toml"
    path.write_text(f'name = "built"\n[sim]\ndt = 0.1\nduration = 60.0\n{aircraft}')
    scenario = sw.load_scenario(str(path))
    steps, count, dt = 600, 5, 0.1
    t = np.arange(steps + 1) * dt
    states = np.zeros((steps + 1, count, 4))
    states[:, :, 0] = [0.0, 300.0, 300.0, 5000.0, 0.0]
    states[:, :, 1] = [0.0, 0.0, 100.0, 0.0, 100.0]
    theta = t[:, None] * np.array([0.1, 0.2, -0.05, 0.0, 0.0])
    states[:, :, 2] = np.angle(np.exp(1j * theta))
    status = np.zeros((steps, count), dtype=np.int8)
    status[250:500, [0, 1]] = FilterStatus.OPTIMAL
    pairs = [(k, 0, 1) for k in range(steps)]
    pairs += [(k, 1, 2) for k in range(300, 450)] + [(k, 0, 4) for k in range(400, 450)]
    sample_steps = np.arange(0, steps, 10)
    flags = np.zeros((len(sample_steps), count), dtype=bool)
    flags[10:25, 0] = flags[30:55, 0] = True
    flags[20:50, 1] = True
    flags[10:60, 3] = True
    goal_distance = 1000.0 + 10.0 * np.arange(len(sample_steps))[:, None] + np.arange(count)
    return SimResult(
        scenario=scenario,
        seed=1,
        record_every=1,
        times=t,
        states=states,
        u_nominal=np.zeros((steps, count, 3)),
        u_safe=np.zeros((steps, count, 3)),
        status=status,
        min_separation=np.full(steps + 1, 100.0),
        min_barrier=np.full(steps, 10.0),
        neighbours=np.zeros((steps, count), dtype=np.int16),
        sensed_pairs=np.array(pairs, dtype=np.int32),
        stats={
            "stuck_s": flags.sum(axis=0) * 1.0,
            "constrained_s": np.array([1.0, 2.0, 3.0, 4.0, 5.0]),
            "liveness.sample_period_s": 1.0,
        },
        extras={
            "liveness.sample_steps": sample_steps,
            "liveness.goal_distance_m": goal_distance,
            "liveness.stuck": flags,
        },
    )


def test_groups_follow_the_documented_definitions(tmp_path):
    result = _built_run(tmp_path)
    report = experiments.stuck_groups(result)
    assert report["stuck_aircraft"] == [0, 1, 3]
    assert report["coupling_distance_m"] == pytest.approx(2 * 25.0 / np.radians(13.0))
    # Longest stuck first: 3 alone (no sensed pair), then 0 with 1 (constrained together) and
    # partner 2 (close to 1 while 1 was stuck); 4 met 0 for 5 s only.
    assert [g["members"] for g in report["groups"]] == [[3], [0, 1, 2]]
    alone, group = report["groups"]
    assert alone["closest_approach_m"] is None and alone["shared_turn"] is False and alone["pairs"] == []
    assert group["seed"] == 0 and group["stuck_from_s"] == 10.0 and group["stuck_until_s"] == 55.0
    assert group["stuck_s_total"] == 70.0
    assert group["closest_approach_m"] == pytest.approx(100.0) and group["closest_pair"] == [1, 2]
    assert group["closest_t_s"] == pytest.approx(10.0)
    assert group["shared_turn"] is False  # 2 turns right, 0 and 1 left
    (pair01, pair12) = group["pairs"]
    assert pair01["pair"] == [0, 1] and pair12["pair"] == [1, 2]
    # (0, 1): coupled (constrained together) at 25-50 s, all of it inside the stuck time of 0 or 1 (10-55 s).
    assert pair01["coupled_s"] == pytest.approx(25.0) and pair01["constrained_together_s"] == pytest.approx(25.0)
    assert pair01["closest_m"] == pytest.approx(300.0)
    assert pair12["coupled_s"] == pytest.approx(15.0) and pair12["constrained_together_s"] == 0.0
    rows = {row["aircraft"]: row for row in group["aircraft"]}
    zero, one, two = rows[0], rows[1], rows[2]
    assert (zero["stuck_s"], zero["stuck_from_s"], zero["stuck_until_s"], zero["stuck_spells"]) == (40.0, 10.0, 55.0, 2)
    assert (zero["goal_distance_start_m"], zero["goal_distance_end_m"]) == (1100.0, 1540.0)
    # Constrained at 25-50 s; 0 is stuck at 10-25 and 30-55 s, 1 at 20-50 s.
    assert zero["constrained_while_stuck_s"] == pytest.approx(20.0)
    assert one["constrained_while_stuck_s"] == pytest.approx(25.0)
    assert zero["constrained_s"] == 1.0 and one["stuck_s"] == 30.0 and one["stuck_spells"] == 1
    assert zero["turn_rate_mean_rad_s"] == pytest.approx(0.1) and zero["same_sign_turn_fraction"] == 1.0
    assert one["turn_rate_mean_rad_s"] == pytest.approx(0.2)
    # The partner: never stuck, measured over the group's interval and stuck time.
    assert two["stuck"] is False and two["stuck_s"] == 0.0 and two["stuck_spells"] == 0
    assert (two["stuck_from_s"], two["stuck_until_s"]) == (10.0, 55.0)
    assert (two["goal_distance_start_m"], two["goal_distance_end_m"]) == (1102.0, 1542.0)
    assert two["turn_rate_mean_rad_s"] == pytest.approx(-0.05) and two["constrained_while_stuck_s"] == 0.0
    assert (zero["closest_member_m"], one["closest_member_m"], two["closest_member_m"]) == pytest.approx(
        (300.0, 100.0, 100.0)
    )
    assert json.loads(json.dumps(report, allow_nan=False)) == report


def test_the_coupling_bounds_decide_who_joins(tmp_path):
    result = _built_run(tmp_path)
    # 25 s constrained together and 15 s close: neither reaches 30 s.
    apart = experiments.stuck_groups(result, coupling_min_s=30.0)
    assert [g["members"] for g in apart["groups"]] == [[3], [0], [1]]
    # 100 m is not closer than 50 m: 2 no longer joins; 0 and 1 still do (constrained together).
    near = experiments.stuck_groups(result, coupling_distance_m=50.0)
    assert [g["members"] for g in near["groups"]] == [[3], [0, 1]]
    # 5 s of 4 near 0 joins once the bound is below it.
    loose = experiments.stuck_groups(result, coupling_min_s=5.0)
    assert [g["members"] for g in loose["groups"]] == [[3], [0, 1, 2, 4]]


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"coupling_distance_m": -5.0}, "coupling_distance_m"),
        ({"coupling_distance_m": float("nan")}, "coupling_distance_m"),
        ({"coupling_min_s": -1.0}, "coupling_min_s"),
        ({"coupling_min_s": float("inf")}, "coupling_min_s"),
    ],
)
def test_stuck_groups_refuse_bad_bounds(kwargs, key, tmp_path):
    with pytest.raises(ParameterError, match=rf"^{key}: expected .*, got "):
        experiments.stuck_groups(_built_run(tmp_path), **kwargs)


def test_stuck_groups_need_the_liveness_trace():
    result = sw.simulate(sw.load_scenario("head-on", ["sim.duration=0.5"]))
    with pytest.raises(ParameterError, match=r"result: expected a run with the liveness trace"):
        experiments.stuck_groups(result)


# --------------------------------------------------------------------------- the recorder's trace


def test_the_trace_leaves_the_run_and_the_core_outputs_unchanged():
    scenario = sw.load_scenario("head-on", ["barrier.kind=straight", "sensing.range=30", "sim.duration=12"])
    plain = sw.simulate(scenario)
    traced = sw.simulate(scenario, recorders=[LivenessRecorder(trace=True)])
    for name in SimResult.ARRAYS:
        np.testing.assert_array_equal(getattr(traced, name), getattr(plain, name), err_msg=name)
    core = {key: value for key, value in traced.stats.items() if not key.startswith("liveness.")}
    assert core.keys() == plain.stats.keys()
    for key, value in plain.stats.items():
        np.testing.assert_array_equal(core[key], value, err_msg=key)
    # The core liveness recorder hands over no arrays; the traced one the same statistics and its samples.
    (liveness,) = [r for r in default_recorders() if isinstance(r, LivenessRecorder)]
    assert liveness.trace is False
    np.testing.assert_array_equal(traced.stats["liveness.stuck_s"], plain.stats["stuck_s"])
    assert set(traced.extras) == {"liveness.sample_steps", "liveness.goal_distance_m", "liveness.stuck"}
    np.testing.assert_array_equal(traced.extras["liveness.sample_steps"], np.arange(0, 2400, 200))
    with pytest.raises(ParameterError, match="trace: expected True or False"):
        LivenessRecorder(trace="yes")


# --------------------------------------------------------------------------- the circling pair


def _pair_among_bystanders(tmp_path: Path) -> Path:
    """The circling pair as aircraft 1 and 3, with aircraft 0 and 2 flying alone 7 km or more away."""
    head, *pair = CIRCLING_PAIR.read_text().split("[[aircraft]]")
    bystanders = [
        "\nposition = [-1500.0, 9000.0, 0.0]\nheading_deg = 0.0\ngoal = [0.0, 9000.0, 0.0]\n\n",
        "\nposition = [1500.0, 12000.0, 0.0]\nheading_deg = 180.0\ngoal = [0.0, 12000.0, 0.0]\n\n",
    ]
    path = tmp_path / "pair-among-bystanders.toml"
    path.write_text(head + "".join("[[aircraft]]" + b for b in [bystanders[0], pair[0], bystanders[1], pair[1]]))
    return path


@pytest.mark.slow  # long; CI's slow step runs it
def test_diagnose_shows_the_circling_pair_in_level_flight(tmp_path, capsys):
    scenario_file = _pair_among_bystanders(tmp_path)
    out = tmp_path / "level"
    code = main(["diagnose", str(scenario_file), "--set", "nominal.layer_spacing=0", "--out", str(out)])
    assert code == 0
    assert {p.name for p in out.iterdir()} == DIAGNOSIS_FILES | STUCK_FILES
    report = json.loads((out / "stuck.json").read_text())
    # The oracle: the liveness recorder's own statistics of the same run.
    level = sw.load_scenario(str(scenario_file), ["nominal.layer_spacing=0"])
    result = sw.simulate(level, recorders=[LivenessRecorder(trace=True)])
    stuck_s = result.stats["stuck_s"]
    assert stuck_s[1] > 60.0 and stuck_s[3] > 0.0 and stuck_s[0] == stuck_s[2] == 0.0
    trace = result.extras["liveness.stuck"].sum(axis=0) * result.stats["liveness.sample_period_s"]
    np.testing.assert_allclose(trace, stuck_s, rtol=0, atol=1e-9)
    assert report == experiments.stuck_groups(result)
    (group,) = report["groups"]
    assert group["members"] == [1, 3] and group["seed"] == 1  # 1 stuck longer than 3
    rows = {row["aircraft"]: row for row in group["aircraft"]}
    for a in (1, 3):
        row = rows[a]
        assert row["stuck"] and row["stuck_s"] == stuck_s[a]
        assert row["stuck_until_s"] - row["stuck_from_s"] >= row["stuck_s"]
        # Mutual circling: both fly the barrier's evading (left) turn most of their stuck time.
        assert row["turn_rate_mean_rad_s"] > 0.05
        assert row["same_sign_turn_fraction"] >= experiments.SHARED_TURN_FRACTION
        assert row["goal_distance_start_m"] > 1000.0 and row["goal_distance_end_m"] > 1000.0
        assert 0.0 < row["constrained_while_stuck_s"] <= row["stuck_s"] + 1e-9
        assert row["constrained_s"] == result.stats["constrained_s"][a]
    assert group["shared_turn"] is True
    (pair,) = group["pairs"]
    assert pair["pair"] == [1, 3] and pair["constrained_together_s"] >= 10.0
    assert 5.0 <= group["closest_approach_m"] == pair["closest_m"] < report["coupling_distance_m"]
    with open(out / "stuck.csv", newline="") as handle:
        table = list(csv.reader(handle))
    assert tuple(table[0]) == experiments.STUCK_COLUMNS
    assert [(row[0], row[1]) for row in table[1:]] == [("1", "1"), ("1", "3")]
    assert float(table[1][experiments.STUCK_COLUMNS.index("stuck_s")]) == stuck_s[1]
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[-1].startswith("stuck group 1: aircraft 1, 3; stuck ")
    assert f"{stuck_s[1]:.0f} s, {stuck_s[3]:.0f} s" in printed[-1] and "shared turn" in printed[-1]


@pytest.mark.slow
def test_diagnose_finds_no_stuck_group_on_altitude_layers(tmp_path, capsys):
    # The product defaults fly altitude layers: the same four aircraft all arrive (slow: a 300 s run;
    # tests/test_controllers.py checks in the default run that the recorder counts none stuck).
    out = tmp_path / "layers"
    assert main(["diagnose", str(_pair_among_bystanders(tmp_path)), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == DIAGNOSIS_FILES
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("no stuck aircraft")


def test_an_aircraft_orbiting_its_goal_alone_is_a_group_of_one():
    scenario = sw.load_scenario(str(Path(__file__).parents[1] / "data" / "goal-orbit.toml"))
    result = sw.simulate(scenario, recorders=[LivenessRecorder(trace=True)])
    stuck_s = result.stats["stuck_s"]
    assert stuck_s[0] > 0.0 and stuck_s[1] == 0.0 and np.isfinite(result.stats["arrived_at_s"][1])
    report = experiments.stuck_groups(result)
    (group,) = report["groups"]
    assert group["members"] == [0] and group["pairs"] == [] and group["shared_turn"] is False
    (row,) = group["aircraft"]
    assert row["stuck_s"] == stuck_s[0] and row["constrained_while_stuck_s"] == 0.0
    # The point controller's orbit: full left turn rate at v_min, on the circle of radius
    # r = v_min / omega_max through the start, centred r to the left; the goal, 60 m to the left,
    # is r - 60 from the centre, so every point of the orbit is 60 to 2 r - 60 m from the goal.
    omega_max = scenario.vehicle.omega_max
    assert row["turn_rate_mean_rad_s"] == pytest.approx(omega_max, rel=1e-9)
    assert row["same_sign_turn_fraction"] == 1.0
    radius = scenario.vehicle.v_min / omega_max
    for distance in (row["goal_distance_start_m"], row["goal_distance_end_m"]):
        assert 60.0 - 1e-6 <= distance <= 2 * radius - 60.0 + 1e-6
