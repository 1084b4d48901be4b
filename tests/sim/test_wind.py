"""Wind on the kinematic plant: frames, the ground track, gusts, the margin, the engines, refusals.

Uniform wind moves every aircraft alike, so relative motion, headings (air headings) and
barrier values are those of calm air (the barrier is exact in the air-mass frame), while goals
and arrivals are on the ground (docs/real-aircraft.md, docs/robustness.md).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safewing as sw
from safewing.errors import ScenarioError
from safewing.plants.wind import gust_bound, wind_velocity
from safewing.results import SimResult
from safewing.scenarios import load_scenario, scenario_from_dict
from safewing.scenarios.build import build_filter, gust_margin, plan, resolve, robust_margin
from safewing.scenarios.io import to_toml
from safewing.sim import WindStepper, simulate_many, stepper_for


def assert_same(a: SimResult, b: SimResult) -> None:
    for name in SimResult.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for key, value in a.stats.items():
        if key != "engine":
            np.testing.assert_array_equal(np.asarray(value), np.asarray(b.stats[key]), err_msg=key)


def fleet(count, rng):
    """``count`` aircraft at least 60 m apart in a 600 m box, random headings and goals."""
    aircraft = []
    while len(aircraft) < count:
        p = rng.uniform(-300.0, 300.0, 2)
        if all(math.dist(p, a["position"][:2]) > 60.0 for a in aircraft):
            goal = rng.uniform(-1500.0, 1500.0, 2)
            aircraft.append(
                {
                    "position": [float(p[0]), float(p[1]), 0.0],
                    "heading": float(rng.uniform(-math.pi, math.pi)),
                    "goal": [float(goal[0]), float(goal[1]), 0.0],
                }
            )
    return aircraft


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    count=st.integers(2, 5),
    speed=st.floats(0.5, 14.5),
    from_deg=st.floats(0.0, 360.0),
)
def test_wind_frames_a_uniform_wind_leaves_relative_motion_and_the_barrier_unchanged(seed, count, speed, from_deg):
    # The same nominal commands flown in calm air and in the wind for 40 steps: every barrier
    # value, relative position and heading agrees (to rounding), and each aircraft is W t away.
    rng = np.random.default_rng(seed)
    data = {"sensing": {"range": 350.0}, "sim": {"dt": 0.05, "duration": 2.0}, "aircraft": fleet(count, rng)}
    windy = scenario_from_dict({**data, "wind": {"speed_mps": speed, "from_deg": from_deg}})
    calm_plan = plan(scenario_from_dict(data))
    wind_plan = plan(windy)
    stepper = stepper_for([wind_plan])
    assert isinstance(stepper, WindStepper)
    calm = stepper_for([calm_plan])
    x_wind, x_calm = wind_plan.initial_states.copy(), calm_plan.initial_states.copy()
    u_hat = np.column_stack([rng.uniform(15.0, 25.0, count), rng.uniform(-0.3, 0.3, count), np.zeros(count)])
    velocity = wind_velocity(speed, math.radians(from_deg))
    for k in range(40):
        a = stepper.step(k, k * 0.05, x_wind, u_hat, None)
        b = calm.step(k, k * 0.05, x_calm, u_hat, None)
        np.testing.assert_array_equal(a.pairs, b.pairs)
        np.testing.assert_allclose(a.h, b.h, rtol=0.0, atol=1e-7)
        np.testing.assert_allclose(a.u, b.u, rtol=0.0, atol=1e-7)
        x_wind, x_calm = a.next_states, b.next_states
        shift = x_wind[:, [0, 1, 3]] - x_calm[:, [0, 1, 3]]
        np.testing.assert_allclose(shift, np.broadcast_to(velocity * (k + 1) * 0.05, shift.shape), atol=1e-7)
        np.testing.assert_allclose(x_wind[:, 2], x_calm[:, 2], atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31), shift=st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)))
def test_wind_frames_the_barrier_depends_on_relative_positions_only(seed, shift):
    rng = np.random.default_rng(seed)
    barrier = build_filter(load_scenario("head-on", ["sensing.range=350"])).barrier
    x1 = np.column_stack([rng.uniform(-400, 400, (20, 2)), rng.uniform(-4, 4, 20), rng.uniform(-5, 5, 20)])
    x2 = np.column_stack([rng.uniform(-400, 400, (20, 2)), rng.uniform(-4, 4, 20), rng.uniform(-5, 5, 20)])
    moved = np.array([shift[0], shift[1], 0.0, 0.0])
    np.testing.assert_allclose(barrier.value(x1 + moved, x2 + moved), barrier.value(x1, x2), atol=1e-6)


def crosswind(kind, speed=12.0):
    return scenario_from_dict(
        {
            "nominal": {"kind": kind, "layer_spacing": 0.0},
            "sim": {"dt": 0.05, "duration": 200.0},
            "wind": {"speed_mps": speed, "from_deg": 180.0},  # blowing north, across the course
            "aircraft": [{"position": [0.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [2000.0, 0.0, 0.0]}],
        }
    )


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["point", "heading"])
def test_the_ground_track_arrives_through_a_crosswind(kind):
    # 12 m/s across a 2 km course at 15-25 m/s: the crab holds the ground track on the goal (over
    # the last 30 s before arrival the ground velocity points at the goal within 0.5 degrees
    # in the median, within 10 while the point controller slows down near the goal); the
    # uncorrected nominal is blown off by hundreds of metres and arrives 20 s later or more.
    scenario = crosswind(kind)
    result = sw.simulate(scenario)
    arrived = result.stats["arrived_at_s"][0]
    assert np.isfinite(arrived)
    k = int(round(arrived / 0.05))
    xy = result.states[: k + 1, 0, :2]
    ground = np.diff(xy, axis=0)[-600:]
    bearing = np.arctan2(-xy[:-1, 1], 2000.0 - xy[:-1, 0])[-600:]
    error = np.angle(np.exp(1j * (np.arctan2(ground[:, 1], ground[:, 0]) - bearing)))
    assert np.median(np.abs(error)) < math.radians(0.5) and np.abs(error).max() < math.radians(10.0)
    uncorrected = sw.simulate(scenario, controller=plan(scenario).controller.inner)
    late = uncorrected.stats["arrived_at_s"][0]
    drift = np.abs(uncorrected.states[: int(round(late / 0.05)), 0, 1]).max()
    assert drift > 3.0 * np.abs(xy[:, 1]).max() and late > arrived + 20.0


@pytest.mark.parametrize("turbulence", ["none", "moderate"])
def test_compiled_and_reference_give_the_same_bits_in_the_wind(turbulence):
    overrides = ["sim.duration=3", "sensing.range=350", "wind.speed_mps=8", "wind.from_deg=250"]
    overrides.append(f'wind.turbulence="{turbulence}"')
    compiled = sw.simulate(load_scenario("circle-20", [*overrides, "formation.count=5", "formation.radius=120"]))
    reference = sw.simulate(
        load_scenario("circle-20", [*overrides, "formation.count=5", "formation.radius=120", 'sim.engine="reference"'])
    )
    assert compiled.stats["engine"] == "compiled" and reference.stats["engine"] == "reference"
    assert_same(compiled, reference)


def test_gusts_are_the_seeds_and_packed_worlds_fly_as_alone():
    base = ["sim.duration=2", "sensing.range=350", "wind.speed_mps=6", 'wind.turbulence="severe"']
    scenarios = [
        dataclasses.replace(load_scenario("head-on", [*base, f"sim.seed={seed}"]), name=f"s{seed}")
        for seed in (1, 2, 3)
    ]
    alone = [sw.simulate(s) for s in scenarios]
    assert_same(alone[0], sw.simulate(scenarios[0]))
    assert not np.array_equal(alone[0].states, alone[1].states)
    for result, single in zip(simulate_many(scenarios), alone, strict=True):
        assert_same(result, single)


def test_a_calm_wind_section_changes_nothing():
    plain = load_scenario("head-on", ["sim.duration=3", "sensing.range=350"])
    calm = load_scenario("head-on", ["sim.duration=3", "sensing.range=350", "wind.speed_mps=0", "wind.from_deg=90"])
    assert plan(calm).wind is None
    assert_same(sw.simulate(plain), sw.simulate(calm))
    assert "[wind]" not in to_toml(plain)
    windy = load_scenario("head-on", ["wind.speed_mps=5", "wind.from_deg=90"])
    assert "[wind]" in to_toml(windy)
    assert sw.load_scenario("head-on").__class__.__name__ == "Scenario"


@settings(max_examples=200, deadline=None)
@given(direction=st.floats(-10.0, 10.0), speed=st.floats(0.0, 14.9))
def test_a_wind_reads_back_from_its_file_exactly(direction, speed):
    windy = scenario_from_dict(
        {
            "wind": {"speed_mps": speed, "from_rad": direction, "turbulence": "light"},
            "aircraft": [{"position": [0.0, 0.0, 0.0], "heading": 0.0, "goal": [1.0, 0.0, 0.0]}],
        }
    )
    assert scenario_from_dict(tomllib.loads(to_toml(windy))) == windy


def test_the_gust_margin_inverts_the_class_k_function():
    for kind, gain in (("cubic", 0.1), ("linear", 0.5)):
        scenario = load_scenario(
            "head-on", ['wind.turbulence="moderate"', f'alpha.kind="{kind}"', f"alpha.gain={gain}"]
        )
        rate = 2.0 * gust_bound("moderate", 100.0, 3.0)
        expected = (rate / gain) ** (1.0 / 3.0) if kind == "cubic" else rate / gain
        assert gust_margin(scenario) == pytest.approx(expected, rel=1e-9)
    calm = load_scenario("head-on", ["wind.speed_mps=8"])
    assert gust_margin(calm) == 0.0
    gusty = load_scenario("head-on", ["wind.speed_mps=8", 'wind.turbulence="moderate"'])
    assert robust_margin(gusty) == pytest.approx(robust_margin(calm) + gust_margin(gusty))


@pytest.mark.slow
@pytest.mark.parametrize("offset", [0.0, 5.0, -20.0])
def test_head_on_in_moderate_turbulence_keeps_separation_with_the_auto_margin(offset):
    overrides = [
        "sim.duration=70", "sim.dt=0.01", "sensing.range=350", "wind.speed_mps=8", "wind.from_deg=300",
        'wind.turbulence="moderate"', 'robustness.margin="auto"',
    ]  # fmt: skip
    scenario = load_scenario("head-on", overrides)
    aircraft = (
        dataclasses.replace(scenario.aircraft[0], position=(-400.0, offset, 0.0), goal=(400.0, offset, 0.0)),
        dataclasses.replace(scenario.aircraft[1], position=(400.0, 0.0, 0.0), goal=(-400.0, 0.0, 0.0)),
    )
    scenario = dataclasses.replace(scenario, aircraft=aircraft)
    assert resolve(scenario).robustness.margin > gust_margin(scenario) > 5.0
    result = sw.simulate(scenario)
    assert result.stats["pairs_below_d_safe"] == 0
    assert np.isfinite(result.stats["arrived_at_s"]).all()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["wind.speed_mps=15"], "wind.speed_mps: expected a wind below vehicle.v_min = 15.0 m/s"),
        (["wind.speed_mps=-1"], "wind.speed_mps: expected a number >= 0"),
        (['wind.from_deg="west"'], "wind.from_deg: expected a finite number"),
        (['wind.turbulence="strong"'], "wind.turbulence: expected one of 'none', 'light', 'moderate', 'severe'"),
        (["wind.height_m=500"], "wind.height_m: expected a number in [3.048, 304.8]"),
        (["wind.gust=1"], "wind.gust: unknown key"),
    ],
)
def test_bad_wind_is_refused_in_one_line(overrides, message):
    with pytest.raises(ScenarioError) as caught:
        load_scenario("head-on", overrides)
    assert message in str(caught.value) and "\n" not in str(caught.value)
