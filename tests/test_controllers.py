"""Nominal controllers: the altitude-layer wrapper (issue 18), go-around, the arc approach (issue 31)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import safewing as sw
from safewing.controllers import (
    AltitudeLayers,
    Arrive,
    CruiseSpeeds,
    GoAround,
    HeadingController,
    PointController,
)
from safewing.errors import ParameterError
from safewing.scenarios import load_scenario
from safewing.sim import simulate

CIRCLING_PAIR = Path(__file__).parent / "data" / "circling-pair.toml"
HEADING_ORBIT = Path(__file__).parent / "data" / "heading-orbit.toml"


def test_layer_goals_follow_the_bearing_sectors():
    layers = AltitudeLayers(PointController(), spacing=15.0, sectors=4, handover=400.0)
    states = np.zeros((5, 4))
    # Bearings 0 (east), pi/2 (north), pi (west), -pi/2 (south), and a goal inside the handover.
    goals = np.array(
        [[1000.0, 0.0, 7.0], [0.0, 1000.0, 7.0], [-1000.0, 0.0, 7.0], [0.0, -1000.0, 7.0], [300.0, 0.0, 7.0]]
    )
    # sector = floor((b + pi) / (2 pi) * 4) mod 4: east 2, north 3, west 4 mod 4 = 0, south 1.
    expected = 7.0 + np.array([15.0 * 3, 15.0 * 4, 15.0 * 1, 15.0 * 2, 0.0])
    shifted = layers.layer_goals(states, goals)
    np.testing.assert_array_equal(shifted[:, 2], expected)
    np.testing.assert_array_equal(shifted[:, :2], goals[:, :2])
    np.testing.assert_array_equal(goals[:, 2], 7.0)  # the caller's goals are not modified


def test_layers_change_only_the_climb_command_of_the_point_controller():
    rng = np.random.default_rng(3)
    states = np.column_stack(
        [rng.uniform(-2e3, 2e3, (20, 2)), rng.uniform(-math.pi, math.pi, 20), rng.uniform(-50, 50, 20)]
    )
    goals = np.column_stack([rng.uniform(-2e3, 2e3, (20, 2)), np.zeros(20)])
    inner = PointController()
    layers = AltitudeLayers(inner, spacing=20.0, sectors=8)
    plain, layered = inner(0.0, states, goals), layers(0.0, states, goals)
    np.testing.assert_array_equal(layered[:, :2], plain[:, :2])
    target = layers.layer_goals(states, goals)[:, 2]
    np.testing.assert_allclose(layered[:, 2], inner.gain * (target - states[:, 3]))


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"spacing": 0.0}, "spacing"),
        ({"sectors": 0}, "sectors"),
        ({"sectors": 2.0}, "sectors"),
        ({"handover": -1.0}, "handover"),
    ],
)
def test_layers_refuse_bad_parameters(kwargs, key):
    with pytest.raises(ParameterError, match=key):
        AltitudeLayers(PointController(), **kwargs)


def test_layers_refuse_a_non_controller():
    with pytest.raises(ParameterError, match="inner"):
        AltitudeLayers(3.0)


def _closest_approach(result, scenario) -> np.ndarray:
    distance = np.linalg.norm(result.states[:, :, [0, 1, 3]] - scenario.goals()[None], axis=2)
    return distance.min(axis=0)


@pytest.mark.slow  # long; CI's slow step runs it
def test_circling_pair_locks_in_level_flight_and_arrives_on_layers():
    # Two aircraft from a 60-aircraft random box (product defaults, R = 350 m): in level flight
    # (the paper's nominal) they lock into mutual circling 1.2-1.6 km from their goals for the
    # whole 300 s; on the default altitude layers both arrive, and no pair comes below D_s.
    level = load_scenario(CIRCLING_PAIR, ["nominal.layer_spacing=0"])
    today = simulate(level, record_every=20)
    assert np.all(_closest_approach(today, level) > 1000.0)
    summary = sw.summarize(today)
    assert summary["arrivals"] == 0 and summary["stuck_aircraft"] == 2
    layered_scenario = load_scenario(CIRCLING_PAIR)
    assert layered_scenario.nominal.layer_spacing == 15.0
    layered = simulate(layered_scenario, record_every=20)
    assert np.all(_closest_approach(layered, layered_scenario) < 50.0)
    summary = sw.summarize(layered)
    assert summary["arrivals"] == 2 and summary["stuck_aircraft"] == 0
    assert layered.stats["pairs_below_d_safe"] == 0 and summary["min_separation_m"] >= 5.0


def test_cruise_speeds_cap_the_point_controller_and_set_the_heading_controllers():
    states = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 100.0, 0.0, 0.0], [0.0, 200.0, 0.0, 0.0]])
    goals = np.array([[5000.0, 0.0, 0.0], [5000.0, 100.0, 0.0], [10.0, 200.0, 0.0]])
    speeds = np.array([18.0, 22.0, 19.0])
    point = PointController()
    capped = CruiseSpeeds(point, speeds)(0.0, states, goals)
    bare = point(0.0, states, goals)
    # Far goals: capped at the aircraft's speed; the near goal's smaller command is kept.
    np.testing.assert_array_equal(capped[:, 0], [18.0, 22.0, bare[2, 0]])
    np.testing.assert_array_equal(capped[:, 1:], bare[:, 1:])
    heading = CruiseSpeeds(HeadingController(speed=20.0), speeds, cap=False)(0.0, states, goals)
    np.testing.assert_array_equal(heading[:, 0], speeds)
    with pytest.raises(ParameterError, match="states: expected 3 aircraft"):
        CruiseSpeeds(point, speeds)(0.0, states[:2], goals[:2])
    with pytest.raises(ParameterError, match="speeds: expected a 1-D array of finite speeds > 0"):
        CruiseSpeeds(point, [20.0, -1.0])


def test_an_aircraft_speed_key_is_flown_checked_and_written_back(tmp_path):
    scenario = load_scenario("head-on", ["aircraft[0].speed=16.0"])
    assert [craft.speed for craft in scenario.aircraft] == [16.0, None]
    result = simulate(scenario, record_every=100)
    # The point controller far from its goal: aircraft 0 at its own 16 m/s, aircraft 1 at v_max.
    assert result.u_nominal[0, 0, 0] == 16.0 and result.u_nominal[0, 1, 0] > 16.0
    path = tmp_path / "s.toml"
    path.write_text(sw.scenarios.to_toml(scenario), encoding="utf-8")
    assert "speed = 16.0" in path.read_text() and load_scenario(str(path)) == scenario
    with pytest.raises(sw.ScenarioError, match=r"aircraft\[1\].speed: expected a speed in \[vehicle.v_min"):
        load_scenario("head-on", ["aircraft[1].speed=30.0"])


# --------------------------------------------------------------------------- go-around


LIMITS = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)


@given(
    st.floats(-200.0, 200.0), st.floats(-200.0, 200.0), st.floats(-math.pi, math.pi),
    st.floats(0.0, 40.0), st.floats(-1.0, 1.0),
)  # fmt: skip
def test_go_around_zeroes_the_turn_exactly_when_the_goal_is_inside_the_turning_circle(gx, gy, theta, speed, omega):
    states = np.array([[0.0, 0.0, theta, 0.0]])
    goals = np.array([[gx, gy, 5.0]])
    nominal = np.array([[speed, omega, 0.7]])
    wrapped = GoAround(lambda t, x, g: nominal.copy(), LIMITS)
    u = wrapped(0.0, states, goals)
    # The circle of the tightest turn toward the goal's side, built in the world frame.
    radius = min(max(speed, LIMITS.v_min), LIMITS.v_max) / LIMITS.omega_max
    left_normal = np.array([-math.sin(theta), math.cos(theta)])
    side = 1.0 if left_normal @ np.array([gx, gy]) >= 0.0 else -1.0
    centre = side * radius * left_normal
    distance = math.hypot(gx - centre[0], gy - centre[1])
    if abs(distance - radius) > 1e-6 * radius:  # away from the circle itself (rounding decides there)
        assert u[0, 1] == (0.0 if distance < radius else omega)
    assert u[0, 0] == speed and u[0, 2] == 0.7


@pytest.mark.slow  # long; CI's slow step runs it
def test_go_around_ends_the_goal_orbit_and_leaves_reachable_goals_alone():
    orbit = load_scenario("tests/data/goal-orbit.toml")
    before = simulate(orbit)
    after = simulate(load_scenario("tests/data/goal-orbit.toml", ["nominal.go_around=true"]))
    # Aircraft 0's goal is 60 m to its left, inside its 66 m turning circle: it orbits for ever...
    assert np.isnan(before.stats["arrived_at_s"][0]) and before.stats["stuck_s"][0] > 0
    # ... flies straight out of the circle, turns in and arrives with the go-around.
    assert after.stats["arrived_at_s"][0] < 40.0 and after.stats["stuck_s"][0] == 0.0
    # Aircraft 1's goal is never inside its circle: its flight is the same bits.
    np.testing.assert_array_equal(after.states[:, 1], before.states[:, 1])
    assert after.stats["arrived_at_s"][1] == before.stats["arrived_at_s"][1]


def test_go_around_is_validated():
    with pytest.raises(sw.ScenarioError, match=r"^nominal.go_around: expected true or false, got 'yes'$"):
        load_scenario("tests/data/goal-orbit.toml", ["nominal.go_around='yes'"])
    with pytest.raises(ParameterError, match="^inner: expected a controller"):
        GoAround(3, LIMITS)
    with pytest.raises(ParameterError, match="^limits: expected FixedWingLimits"):
        GoAround(PointController(), None)


# --------------------------------------------------------------------------- the arc approach


def test_the_heading_nominal_arrives_where_its_own_turn_orbits_the_goal():
    # Issue 31: the heading nominal's goal 283 m away, 45 degrees to the left, product defaults
    # (layers on). Today's main (no arc approach) orbits it at 127 m and never arrives.
    arrived = simulate(load_scenario(str(HEADING_ORBIT)))
    assert arrived.scenario.nominal.approach == "arc"
    assert arrived.stats["arrived_at_s"][0] < 20.0  # 14.1 s direct at 20 m/s
    orbit = simulate(load_scenario(str(HEADING_ORBIT), ["nominal.approach=direct"]))
    assert np.isnan(orbit.stats["arrived_at_s"][0])
    distance = np.hypot(*(orbit.states[-60:, 0, :2] - [200.0, 200.0]).T)
    limit_cycle = 2.0 * 20.0 / (math.pi * 0.1)  # d = 2 v / (pi k): omega = k pi / 2 = v / d
    assert np.all(np.abs(distance - limit_cycle) < 12.0)


def _unicycle_arrivals(controller, states, goals, limits, duration, dt=0.02):
    """Fly ``states`` with ``controller`` clipped to the box (no filter); arrival times (nan: never)."""
    states = states.copy()
    arrived = np.full(len(states), np.nan)
    for k in range(int(duration / dt)):
        u = controller(0.0, states, goals)
        v = np.clip(u[:, 0], limits.v_min, limits.v_max)
        omega = np.clip(u[:, 1], -limits.omega_max, limits.omega_max)
        states[:, 0] += v * np.cos(states[:, 2]) * dt
        states[:, 1] += v * np.sin(states[:, 2]) * dt
        states[:, 2] += omega * dt
        near = np.isnan(arrived) & (np.hypot(*(goals[:, :2] - states[:, :2]).T) <= 50.0)
        arrived[near] = (k + 1) * dt
    return arrived


def test_every_built_in_nominal_reaches_every_goal_with_the_arc_approach():
    # 400 aircraft alone, random headings, goals uniform in a 1.2 km square around them (many
    # inside or near the turning circle, many behind): with their own turn the heading nominal
    # misses about a quarter (its 127 m orbit), with the arc approach every one arrives.
    rng = np.random.default_rng(31)
    count = 400
    states = np.column_stack([np.zeros((count, 2)), rng.uniform(-math.pi, math.pi, count), np.zeros(count)])
    goals = np.column_stack([rng.uniform(-600.0, 600.0, (count, 2)), np.zeros(count)])
    heading = HeadingController(gain=0.1, speed=20.0)
    own = _unicycle_arrivals(heading, states, goals, LIMITS, 150.0)
    assert np.count_nonzero(np.isnan(own)) > count // 10
    for nominal in (heading, PointController(), HeadingController(gain=0.1, speed=25.0)):
        arrivals = _unicycle_arrivals(Arrive(nominal, LIMITS), states, goals, LIMITS, 150.0)
        assert not np.any(np.isnan(arrivals)), nominal


@given(
    st.floats(-300.0, 300.0), st.floats(-300.0, 300.0), st.floats(-math.pi, math.pi),
    st.floats(0.0, 40.0), st.floats(-1.0, 1.0),
)  # fmt: skip
def test_arrive_raises_the_turn_to_the_arc_and_keeps_faster_turns(gx, gy, theta, speed, omega):
    states = np.array([[0.0, 0.0, theta, 0.0]])
    goals = np.array([[gx, gy, 5.0]])
    nominal = np.array([[speed, omega, 0.7]])
    u = Arrive(lambda t, x, g: nominal.copy(), LIMITS)(0.0, states, goals)
    ahead = math.cos(theta) * gx + math.sin(theta) * gy
    left = -math.sin(theta) * gx + math.cos(theta) * gy
    v = min(max(speed, LIMITS.v_min), LIMITS.v_max)
    square = ahead * ahead + left * left
    assert u[0, 0] == speed and u[0, 2] == 0.7  # speed and climb are the wrapped controller's
    if square == 0.0:
        assert u[0, 1] == omega
        return
    arc = 2.0 * v * abs(left) / square  # the rate of the circular arc through the goal
    if arc > LIMITS.omega_max * (1.0 + 1e-9):  # inside the turning circle: straight
        assert u[0, 1] == 0.0
    elif arc < LIMITS.omega_max * (1.0 - 1e-9):
        side = -1.0 if left < 0.0 else 1.0
        need = arc if ahead > 0.0 else LIMITS.omega_max
        assert u[0, 1] == (omega if side * omega >= need else pytest.approx(side * need, rel=1e-12))


def test_arrive_leaves_the_point_controller_alone_far_from_its_goal():
    # The point controller turns toward a far goal at far more than the arc's rate: same bits.
    rng = np.random.default_rng(5)
    states = np.column_stack([rng.uniform(-2e3, 2e3, (50, 2)), rng.uniform(-1.0, 1.0, 50), np.zeros(50)])
    goals = np.column_stack([states[:, :2] + [3000.0, 0.0], np.zeros(50)])
    point = PointController()
    np.testing.assert_array_equal(Arrive(point, LIMITS)(0.0, states, goals), point(0.0, states, goals))


def test_the_approach_is_validated():
    with pytest.raises(sw.ScenarioError, match=r"^nominal.approach: expected one of .*'arc'.*, got 'dubins'$"):
        load_scenario(str(HEADING_ORBIT), ["nominal.approach='dubins'"])
    with pytest.raises(ParameterError, match="^inner: expected a controller"):
        Arrive(3, LIMITS)
    with pytest.raises(ParameterError, match="^limits: expected FixedWingLimits"):
        Arrive(PointController(), None)
