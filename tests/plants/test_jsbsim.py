"""The JSBSim plant: the package's UAV trims, its autopilot's step responses (in JSBSim's flight
controls and in Python, which agree), frames, determinism, other aircraft, and a head-on
encounter in the loop (docs/real-aircraft.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

jsbsim = pytest.importorskip("jsbsim", reason="the JSBSim plant needs the extra safewing[jsbsim]")

import safewing  # noqa: E402
from safewing.plants import JSBSimConfig  # noqa: E402
from safewing.plants.jsbsim import Fleet, aircraft_location, trim_table  # noqa: E402
from safewing.results import SimResult  # noqa: E402
from safewing.scenarios import scenario_from_dict  # noqa: E402

RATE = 120.0
ONE = np.arange(1)
# the one autopilot, run in JSBSim's flight controls (the package's UAV attaches it) or in Python
AUTOPILOTS = ["jsbsim", "python"]


def fleet(speed=20.0, config=None, envelope=(15.0, 25.0), heading=0.0, autopilot="auto"):
    config = config if config is not None else JSBSimConfig()
    return Fleet(config, np.array([[0.0, 0.0, heading, 0.0]]), np.array([speed]), envelope, autopilot=autopilot)


def fly(plant, command, seconds):
    """Hold a command; the (t, state, airspeed m/s, climb rate m/s, bank rad) of every plant step."""
    out = []
    steps = round(seconds * RATE)
    for k in range(steps):
        plant.run(np.array([command], dtype=float), ONE)
        raw = plant._measure(ONE)[0]
        out.append(((k + 1) / RATE, plant.states(ONE)[0], raw[5] * 0.3048, raw[12] * 0.3048, raw[6]))
    return out


def first_time(times, values, level):
    above = np.flatnonzero(values >= level)
    return times[above[0]] if len(above) else math.inf


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
@pytest.mark.parametrize("speed", [15.0, 20.0, 25.0])
def test_the_uav_trims_and_holds_level_flight(speed, autopilot):
    trim = trim_table("safewing_uav", (speed,), 1000.0)
    assert 0.0 < trim.throttle[0] < 0.8 and abs(trim.elevator[0]) < 0.3
    assert -0.05 < trim.alpha[0] < 0.1  # below the stall (about 0.24 rad)
    trace = fly(fleet(speed, autopilot=autopilot), [speed, 0.0, 0.0], 3.0)
    assert abs(trace[-1][2] - speed) < 0.1 and abs(trace[-1][3]) < 0.05


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_a_sustained_13_deg_per_s_turn_at_20_m_per_s_within_45_deg_of_bank(autopilot):
    trace = fly(fleet(20.0, autopilot=autopilot), [20.0, math.radians(13.0), 0.0], 12.0)
    times = np.array([t for t, *_ in trace])
    theta = np.array([s[2] for _, s, *_ in trace])
    rate = np.gradient(theta, times)
    bank = np.array([b for *_, b in trace])
    late = times > 6.0
    assert np.all(np.abs(np.degrees(rate[late]) - 13.0) < 1.0)
    assert np.max(np.abs(np.degrees(bank))) < 45.0
    assert abs(trace[-1][2] - 20.0) < 0.5 and abs(trace[-1][3]) < 0.3
    # a left turn (omega > 0, counter-clockwise) banks left
    assert np.all(bank[late] < 0.0)
    # the step reaches 63 % within 1.0 s and overshoots by less than 25 %
    assert first_time(times, np.degrees(rate), 0.63 * 13.0) < 1.0
    assert np.degrees(rate).max() < 1.25 * 13.0


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_an_airspeed_step_and_a_climb_rate_step(autopilot):
    trace = fly(fleet(20.0, autopilot=autopilot), [23.0, 0.0, 0.0], 10.0)
    times = np.array([t for t, *_ in trace])
    speed = np.array([v for _, _, v, _, _ in trace])
    assert first_time(times, speed - 20.0, 0.63 * 3.0) < 3.0
    assert abs(speed[-1] - 23.0) < 0.2 and speed.max() < 23.6
    trace = fly(fleet(20.0, autopilot=autopilot), [20.0, 0.0, 2.0], 6.0)
    climb = np.array([c for _, _, _, c, _ in trace])
    assert first_time(times[: len(climb)], climb, 0.63 * 2.0) < 1.5
    assert abs(climb[-1] - 2.0) < 0.15 and climb.max() < 2.8


def test_the_autopilot_in_jsbsim_and_in_python_fly_the_same_responses():
    # JSBSim runs its flight controls after its integration step, Python between two steps:
    # the same loops one plant step apart in what they read (a turn, then a descending
    # slow-down in the other direction)
    for command, seconds in (([20.0, math.radians(13.0), 0.0], 12.0), ([17.0, -math.radians(13.0), -1.5], 10.0)):
        xml, python = (
            np.array([state for _, state, *_ in fly(fleet(20.0, autopilot=a), command, seconds)]) for a in AUTOPILOTS
        )
        assert np.max(np.hypot(*(xml[:, :2] - python[:, :2]).T)) < 1.0
        assert np.max(np.abs(xml[:, 3] - python[:, 3])) < 0.1
        assert np.max(np.abs(xml[:, 2] - python[:, 2])) < math.radians(1.0)


def test_the_autopilot_runs_in_jsbsim_where_the_aircraft_attaches_it():
    assert fleet(20.0).in_jsbsim and fleet(20.0).autopilot is None
    assert not fleet(20.0, autopilot="python").in_jsbsim
    cub = JSBSimConfig(aircraft="J3Cub", bank_max_deg=30.0)
    assert not fleet(30.0, cub, envelope=(25.0, 35.0)).in_jsbsim  # no safewing_autopilot.xml: Python
    with pytest.raises(safewing.errors.ParameterError, match="autopilot: expected an aircraft that attaches"):
        fleet(30.0, cub, envelope=(25.0, 35.0), autopilot="jsbsim")
    with pytest.raises(safewing.errors.ParameterError, match="autopilot: expected one of"):
        fleet(20.0, autopilot="numpy")


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_flying_a_filter_step_is_its_plant_steps_one_by_one(autopilot):
    # Fleet.fly runs each aircraft's plant steps in a row (JSBSim) or the fleet step by step
    # (Python): the same bits as run() then positions() at every plant step, a subset flown
    start = np.array([[0.0, 0.0, 0.0, 0.0], [300.0, 50.0, 2.0, 10.0], [-200.0, 400.0, -1.0, -5.0]])
    speeds = np.array([18.0, 20.0, 23.0])
    one, other = (Fleet(JSBSimConfig(), start, speeds, (15.0, 25.0), autopilot=autopilot) for _ in range(2))
    ids = np.array([0, 2])
    for k in range(4):
        command = np.array([[20.0, 0.1 * (-1) ** k, 0.5], [19.0, -0.2, -1.0]])
        flown = one.fly(command, ids, 6)
        for s in range(6):
            other.run(command, ids)
            np.testing.assert_array_equal(flown[s], other.positions(ids))
        np.testing.assert_array_equal(one.states(np.arange(3)), other.states(np.arange(3)))
    np.testing.assert_allclose(one.states(ONE + 1), start[1:2], atol=1e-6)  # not flown: held where it started


def test_the_plant_starts_where_the_plan_says_and_moves_along_its_heading():
    heading = math.radians(30.0)
    plant = Fleet(JSBSimConfig(), np.array([[1500.0, -800.0, heading, 40.0]]), np.array([20.0]), (15.0, 25.0))
    start = plant.states(ONE)[0]
    np.testing.assert_allclose(start, [1500.0, -800.0, heading, 40.0], atol=1e-6)
    fly(plant, [20.0, 0.0, 0.0], 5.0)
    moved = plant.states(ONE)[0] - start
    # 5 s at 20 m/s along theta = 30 deg from east, in the local east-north frame
    assert math.hypot(moved[0], moved[1]) == pytest.approx(100.0, abs=1.0)
    assert math.degrees(math.atan2(moved[1], moved[0])) == pytest.approx(30.0, abs=0.5)
    assert abs(moved[3]) < 0.3


def test_other_aircraft_by_name_and_by_folder():
    assert aircraft_location("J3Cub")[1] == "J3Cub"
    cub = JSBSimConfig(aircraft="J3Cub", bank_max_deg=30.0)
    trace = fly(fleet(30.0, cub, envelope=(25.0, 35.0)), [30.0, 0.0, 0.0], 3.0)
    assert abs(trace[-1][2] - 30.0) < 1.0 and abs(trace[-1][3]) < 1.0
    folder = Path(aircraft_location("safewing_uav")[0]) / "safewing_uav"
    own = fly(fleet(20.0, JSBSimConfig(aircraft=str(folder))), [20.0, 0.0, 0.0], 1.0)
    assert abs(own[-1][2] - 20.0) < 0.1
    with pytest.raises(safewing.errors.ParameterError, match="aircraft: expected"):
        aircraft_location("no-such-aircraft")


def head_on(offset=0.0, duration=45.0):
    """Two aircraft head-on at 800 m, R = 350 m, a 20 Hz filter, product defaults otherwise."""
    return scenario_from_dict(
        {
            "vehicle": {"model": "jsbsim"},
            "sensing": {"range": 350.0},
            "sim": {"dt": 0.05, "duration": duration},
            "aircraft": [
                {"position": [-400.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [400.0, offset, 0.0]},
                {"position": [400.0, offset, 0.0], "heading_deg": 180.0, "goal": [-400.0, 0.0, 0.0]},
            ],
        },
        "head-on-jsbsim",
    )


def test_a_head_on_encounter_flies_on_jsbsim_deterministically():
    scenario = head_on()
    first, second = safewing.simulate(scenario), safewing.simulate(scenario)
    assert first.stats["engine"] == "jsbsim"
    for name in SimResult.ARRAYS:  # same scenario, same bits
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name), err_msg=name)
    assert first.stats.keys() == second.stats.keys()
    for key, value in first.stats.items():
        np.testing.assert_array_equal(value, second.stats[key], err_msg=key)
    # Measured, not guaranteed (docs/real-aircraft.md): 7.12 m with the product defaults (the
    # class-K function of the plant's lag, 0.5 h / 0.7 s, and the autopilot in JSBSim's flight
    # controls; 4.86 m with the paper's 0.1 h^3, 7.91 m when the autopilot ran in Python, the
    # kinematic model 23.5 m); the barrier's proof is for the kinematic model.
    assert first.scenario.alpha.kind == "linear"
    assert first.min_separation.min() == pytest.approx(7.12, abs=0.05)
    # separation at the plant rate is never above the filter-rate distance of the recorded states
    recorded = np.linalg.norm(first.states[:, 0, [0, 1, 3]] - first.states[:, 1, [0, 1, 3]], axis=1)
    assert first.min_separation.min() <= recorded.min() + 1e-9


def test_worlds_flown_together_on_jsbsim_are_each_flown_alone():
    # simulate_many packs the runs as worlds of one fleet: the separation at the plant rate per world
    scenarios = [head_on(0.0, 12.0), head_on(20.0, 12.0)]
    for scenario, packed in zip(scenarios, safewing.simulate_many(scenarios), strict=True):
        alone = safewing.simulate(scenario)
        for name in SimResult.ARRAYS:
            np.testing.assert_array_equal(getattr(packed, name), getattr(alone, name), err_msg=name)


def test_a_circle_of_40_flies_on_jsbsim_deterministically():
    # more than 32 aircraft: the plant-rate separation searches the pairs that can close in
    scenario = scenario_from_dict(
        {
            "vehicle": {"model": "jsbsim"},
            "sim": {"dt": 0.05, "duration": 3.0},
            "formation": {"kind": "circle", "count": 40, "radius": 300.0, "altitude": 0.0},
        },
        "circle-40-jsbsim",
    )
    first, second = safewing.simulate(scenario), safewing.simulate(scenario)
    for name in SimResult.ARRAYS:
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name), err_msg=name)
    positions = first.states[:, :, [0, 1, 3]]
    gaps = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=3)
    gaps[:, np.arange(40), np.arange(40)] = np.inf
    assert first.min_separation.min() <= gaps.min() + 1e-9


def test_the_plant_reports_the_inputs_it_flies():
    # Fleet.inputs (what barrier.lag = "states" reads): trimmed level flight at the start, then
    # the commanded turn rate and climb rate reached behind the airframe's lag (a finite
    # difference of the heading and the altitude over the last second agrees).
    plant = fleet(speed=20.0)
    v, omega, zeta = plant.inputs(ONE)[0]
    assert v == pytest.approx(20.0, abs=0.2) and abs(omega) < 1e-3 and abs(zeta) < 0.1
    fly(plant, [20.0, 0.15, 1.0], 9.0)
    before = plant.states(ONE)[0]
    fly(plant, [20.0, 0.15, 1.0], 1.0)
    after = plant.states(ONE)[0]
    v, omega, zeta = plant.inputs(ONE)[0]
    assert omega == pytest.approx(0.15, abs=0.01) and omega == pytest.approx(after[2] - before[2], abs=0.01)
    assert zeta == pytest.approx(1.0, abs=0.1) and zeta == pytest.approx(after[3] - before[3], abs=0.1)
    assert v == pytest.approx(20.0, abs=0.5)
