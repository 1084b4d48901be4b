"""Missions: waypoints, arrival, removal, patrols and held spawns (safewing.missions)."""

from __future__ import annotations

import numpy as np
import pytest

from safewing.errors import ParameterError
from safewing.missions import Missions


def test_waypoints_are_passed_in_order_and_the_goal_is_the_last():
    missions = Missions([np.array([[100.0, 0.0, 0.0], [200.0, 0.0, 0.0]])], arrival_radius=10.0)
    missions.update(0.0, np.array([[0.0, 0.0, 0.0]]))
    assert missions.active.tolist() == [True] and missions.goals.tolist() == [[100.0, 0.0, 0.0]]
    missions.update(1.0, np.array([[95.0, 0.0, 0.0]]))
    assert missions.goals.tolist() == [[200.0, 0.0, 0.0]] and np.isnan(missions.arrived_at[0])
    missions.update(2.0, np.array([[195.0, 0.0, 0.0]]))
    assert missions.arrived_at[0] == 2.0 and missions.active[0]  # loiter: stays


@pytest.mark.parametrize(
    ("rule", "active", "goal"), [("remove", False, [50.0, 0.0, 0.0]), ("next", True, [0.0, 0.0, 0.0])]
)
def test_arrival_rules(rule, active, goal):
    route = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]])
    missions = Missions([route], arrival_radius=5.0, on_arrival=rule)
    missions.update(0.0, np.array([[1.0, 0.0, 0.0]]))  # at the first waypoint
    missions.update(1.0, np.array([[49.0, 0.0, 0.0]]))  # at the goal
    assert missions.arrived_at[0] == 1.0
    assert bool(missions.active[0]) is active and missions.goals[0].tolist() == goal
    assert bool(missions.removed[0]) is (rule == "remove")


def test_a_later_spawn_is_held_until_it_is_safe():
    missions = Missions([np.zeros((1, 3))] * 2, arrival_radius=1.0, spawn_times=np.array([0.0, 1.0]))
    positions = np.array([[100.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    missions.update(0.0, positions, lambda i, active: False)
    assert missions.active.tolist() == [True, False]  # the initial fleet is there whatever the check says
    missions.update(1.0, positions, lambda i, active: False)
    assert missions.active.tolist() == [True, False] and np.isnan(missions.spawned_at[1])
    missions.update(2.0, positions, lambda i, active: True)
    assert missions.active.tolist() == [True, True] and missions.spawned_at[1] == 2.0


def test_route_length_through_the_waypoints():
    missions = Missions([np.array([[3.0, 4.0, 0.0], [3.0, 4.0, 12.0]]), np.array([[0.0, 0.0, 5.0]])], 1.0)
    np.testing.assert_allclose(missions.path_length(np.zeros((2, 3))), [5.0 + 12.0, 5.0])


def test_bad_missions_are_refused():
    with pytest.raises(ParameterError, match="waypoints"):
        Missions([np.empty((0, 3))], 1.0)
    with pytest.raises(ParameterError, match="on_arrival"):
        Missions([np.zeros((1, 3))], 1.0, on_arrival="land")
    with pytest.raises(ParameterError, match="spawn_times"):
        Missions([np.zeros((1, 3))], 1.0, spawn_times=np.array([-1.0]))


@pytest.mark.parametrize("rule", ["loiter", "remove", "next"])
def test_update_from_states_is_update_from_positions(rule):
    # The loop's form (states [x, y, theta, z]) passes the same waypoints at the same steps as the
    # positions' form, and everyone_active is active.all() after every update (spawns, removals).
    rng = np.random.default_rng(4)
    routes = [rng.uniform(-60.0, 60.0, (int(rng.integers(1, 4)), 3)) for _ in range(12)]
    spawns = np.where(np.arange(12) % 3 == 0, 0.0, rng.uniform(0.0, 5.0, 12))
    one = Missions(routes, 25.0, rule, spawns)
    two = Missions(routes, 25.0, rule, spawns)
    seen = set()
    for k in range(60):
        states = rng.uniform(-60.0, 60.0, (12, 4))
        one.update(0.1 * k, states[:, [0, 1, 3]])
        two.update_states(0.1 * k, states)
        for name in ("goals", "index", "active", "removed", "arrived_at", "spawned_at"):
            np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)
        assert two.everyone_active == bool(two.active.all())
        seen.add(two.everyone_active)
    assert seen == ({False} if rule == "remove" else {False, True})
