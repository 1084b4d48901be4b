"""The compiled nominal controllers (safewing.engine.nominal) against their numpy reference.

Oracle: each controller's ``reference``, the numpy code it had before it was compiled; the
compiled chain must give the same bits for every input it takes (hypothesis over random states
and goals with the edge cases drawn often: the goal at the aircraft, behind it, inside the
turning circle, on a sector boundary, at the handover distance), and whole runs of built-in
scenarios flown with either must give the same arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safewing as sw
from safewing.controllers import (
    AltitudeLayers,
    Arrive,
    CruiseSpeeds,
    GoAround,
    HeadingController,
    PointController,
    WindCorrection,
)
from safewing.scenarios import load_scenario
from safewing.scenarios.build import build_controller, plan, resolve
from safewing.sim import simulate


def bits(array: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=np.float64).view(np.int64)


@numba.njit
def _libm(x, y):
    out = np.empty((5, x.shape[0]))
    for i in range(x.shape[0]):
        out[0, i] = math.sin(x[i])
        out[1, i] = math.cos(x[i])
        out[2, i] = math.sqrt(abs(x[i]))
        out[3, i] = math.hypot(x[i], y[i])
        out[4, i] = np.floor(x[i])
    return out


def test_the_functions_the_compiled_chain_calls_give_numpys_bits():
    # The compiled chain calls sin, cos, sqrt, hypot and floor in numba and must match numpy bit
    # for bit (arctan2 is left to numpy: numba's atan2 differs from numpy's by an ulp here).
    rng = np.random.default_rng(7)
    x = np.concatenate(
        [
            rng.uniform(-4.0, 4.0, 200_000),
            rng.uniform(-1e4, 1e4, 200_000),
            rng.normal(0.0, 1e-8, 20_000),
            [0.0, -0.0, math.pi, -math.pi, 0.5 * math.pi, 1e-300, 5e-324, 1e300],
        ]
    )
    y = rng.permutation(x)
    got = _libm(x, y)
    expected = [np.sin(x), np.cos(x), np.sqrt(np.abs(x)), np.hypot(x, y), np.floor(x)]
    for name, mine, theirs in zip(("sin", "cos", "sqrt", "hypot", "floor"), got, expected, strict=True):
        np.testing.assert_array_equal(bits(mine), bits(theirs), err_msg=name)
    # Strided columns (the states' headings) give the same bits as contiguous arrays.
    np.testing.assert_array_equal(bits(np.sin(np.column_stack([x, y])[:, 0])), bits(got[0]))


LIMITS = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)

finite = st.floats(-3000.0, 3000.0, allow_nan=False)
heading = st.one_of(
    st.floats(-20.0, 20.0), st.sampled_from([0.0, -0.0, math.pi, -math.pi, 0.5 * math.pi, -0.5 * math.pi])
)


@st.composite
def aircraft(draw, handover: float):
    """One aircraft ``[x, y, theta, z]`` and its goal, the goal often placed where the maths turns."""
    x, y, z = draw(finite), draw(finite), draw(st.floats(-100.0, 100.0))
    theta = draw(heading)
    c, s = math.cos(theta), math.sin(theta)
    kind = draw(st.sampled_from(["random", "at", "behind", "inside", "boundary", "handover", "near"]))
    if kind == "random":
        dx, dy = draw(finite), draw(finite)
    elif kind == "at":  # the goal at the aircraft: d = 0
        dx = dy = 0.0
    elif kind == "behind":  # dead behind or behind and to a side
        back, side = draw(st.floats(1.0, 2000.0)), draw(st.sampled_from([0.0, 1.0, -1.0, 30.0]))
        dx, dy = -back * c - side * s, -back * s + side * c
    elif kind == "inside":  # inside (or on) the turning circle of about 66 m
        ahead, left = draw(st.floats(-70.0, 70.0)), draw(st.floats(-140.0, 140.0))
        dx, dy = ahead * c - left * s, ahead * s + left * c
    elif kind == "boundary":  # a sector boundary: the bearings k pi / 4, with signed zeros
        d = draw(st.floats(1.0, 3000.0))
        dx, dy = draw(
            st.sampled_from([(d, 0.0), (d, -0.0), (-d, 0.0), (-d, -0.0), (0.0, d), (0.0, -d), (d, d), (-d, d), (d, -d)])
        )
    elif kind == "handover":  # at the handover distance, or within an ulp or so of it
        scale = draw(st.sampled_from([1.0, 1.0 + 2e-16, 1.0 - 2e-16, 1.0 + 1e-9, 1.0 - 1e-9, 1.0 + 1e-12]))
        angle = draw(st.sampled_from([0.0, 0.5 * math.pi, math.pi, 0.3]))
        dx, dy = handover * scale * math.cos(angle), handover * scale * math.sin(angle)
    else:  # tiny offsets
        dx, dy = draw(st.floats(-1e-3, 1e-3)), draw(st.floats(-1e-3, 1e-3))
    goal_z = draw(st.one_of(st.floats(-100.0, 100.0), st.just(-0.0)))
    return [x, y, theta, z], [x + dx, y + dy, goal_z]


@st.composite
def chains(draw):
    """A stack of the controllers in build_controller's order, each wrapper present or not."""
    v_min = draw(st.sampled_from([0.0, 10.0, 15.0]))
    limits = sw.FixedWingLimits(v_min, v_min + draw(st.floats(1.0, 20.0)), draw(st.floats(0.05, 0.6)), 3.0)
    gain = draw(st.floats(0.01, 2.0))
    if draw(st.booleans()):
        controller = PointController(gain=gain, offset=draw(st.floats(0.1, 50.0)))
        cap = True
    else:
        controller = HeadingController(gain=gain, speed=draw(st.floats(1.0, 40.0)))
        cap = False
    count = draw(st.integers(1, 12))
    if draw(st.booleans()):
        speeds = draw(st.lists(st.floats(0.5, 40.0), min_size=count, max_size=count))
        controller = CruiseSpeeds(controller, np.array(speeds), cap=cap if draw(st.booleans()) else not cap)
    if draw(st.booleans()):
        controller = GoAround(controller, limits)
    if draw(st.booleans()):
        controller = Arrive(controller, limits)
    handover = draw(st.sampled_from([0.0, 400.0, 123.456]))
    if draw(st.booleans()):
        controller = AltitudeLayers(controller, draw(st.floats(1.0, 50.0)), draw(st.integers(1, 12)), handover)
    return controller, count, handover


@settings(max_examples=400, deadline=None)
@given(st.data())
def test_the_compiled_chain_gives_the_bits_of_the_numpy_reference(data):
    controller, count, handover = data.draw(chains())
    fleet = [data.draw(aircraft(handover)) for _ in range(count)]
    states = np.array([state for state, _ in fleet])
    goals = np.array([goal for _, goal in fleet])
    assert controller._fused is not None  # the stack compiles
    np.testing.assert_array_equal(bits(controller(0.0, states, goals)), bits(controller.reference(0.0, states, goals)))


#: Goals (from the origin) whose layer sector differs between numpy's arctan2 and the C library's
#: atan2 on this project's machine (found by a search near the sector boundaries): ``(sectors,
#: dx, dy)``. The compiled chain must take numpy's.
ULP_SECTORS = [
    (8, 1381.6170744943201, -1381.6170744943208),
    (8, 460.41934233057066, -460.4193423305709),
    (8, 1107.0056754810932, 1107.0056754810926),
    (12, 369.9802373566538, -213.60818963270597),
    (12, 1294.4191354817112, -747.3332363145696),
    (12, 2216.9812175818347, -1279.9747027592182),
]


@pytest.mark.parametrize(("sectors", "dx", "dy"), ULP_SECTORS)
def test_the_layer_sector_is_numpys_where_its_arctan2_differs_from_the_c_librarys(sectors, dx, dy):
    layers = AltitudeLayers(PointController(), spacing=15.0, sectors=sectors, handover=400.0)
    states, goals = np.zeros((1, 4)), np.array([[dx, dy, 0.0]])
    expected = 15.0 * (np.floor((np.arctan2(dy, dx) + math.pi) / (2.0 * math.pi) * sectors) % sectors + 1.0)
    assert layers.layer_goals(states, goals)[0, 2] == expected
    np.testing.assert_array_equal(bits(layers(0.0, states, goals)), bits(layers.reference(0.0, states, goals)))


def test_the_default_chains_compile_and_others_fall_back_to_numpy():
    rng = np.random.default_rng(3)
    states = np.column_stack([rng.uniform(-500.0, 500.0, (30, 2)), rng.uniform(-3.0, 3.0, 30), np.zeros(30)])
    goals = np.column_stack([rng.uniform(-500.0, 500.0, (30, 2)), np.full(30, 10.0)])
    default = build_controller(resolve(load_scenario("head-on", ["nominal.layer_spacing=15", "nominal.approach=arc"])))
    assert isinstance(default, AltitudeLayers) and default._fused is not None

    class Mine(PointController):  # a subclass may change the maths: never fused
        def reference(self, t, states, goals):
            return 2.0 * super().reference(t, states, goals)

    out_of_order = CruiseSpeeds(Arrive(PointController(), LIMITS), np.full(30, 18.0))
    wind = WindCorrection(AltitudeLayers(Arrive(PointController(), LIMITS)), [3.0, -2.0], 20.0, 15.0)
    for controller, fused in [
        (AltitudeLayers(Arrive(Mine(), LIMITS)), False),
        (out_of_order, False),
        (Arrive(AltitudeLayers(PointController()), LIMITS), False),
        (wind, False),
        (wind.inner, True),
    ]:
        assert (controller._fused is not None) == fused
        np.testing.assert_array_equal(
            bits(controller(0.0, states, goals)), bits(controller.reference(0.0, states, goals))
        )
    mine = AltitudeLayers(Arrive(Mine(), LIMITS))
    assert not np.array_equal(
        mine(0.0, states, goals), AltitudeLayers(Arrive(PointController(), LIMITS))(0.0, states, goals)
    )
    # Input the compiled chain does not take goes to numpy: float32 states, broadcast goals.
    np.testing.assert_array_equal(
        default(0.0, states.astype(np.float32), goals), default.reference(0.0, states.astype(np.float32), goals)
    )
    point = PointController()
    np.testing.assert_array_equal(point(0.0, states, goals[:1]), point.reference(0.0, states, goals[:1]))
    speeds = CruiseSpeeds(PointController(), np.full(5, 18.0))
    with pytest.raises(sw.ParameterError, match="states: expected 5 aircraft"):
        speeds(0.0, states, goals)


def _runs():
    long = ["sim.duration=40"]  # the pair meets, passes and reaches its goals (the arc's branches)
    defaults = ["nominal.layer_spacing=15", "nominal.approach=arc"]
    return {
        "head-on, product nominal": ("head-on", [*long, *defaults]),
        "head-on, heading, go-around": (
            "head-on",
            [*long, *defaults, "nominal.kind=heading", "nominal.go_around=true"],
        ),
        "head-on, own speeds": ("head-on", [*long, *defaults, "aircraft[0].speed=16", "aircraft[1].speed=22"]),
        "circle-20, product nominal": ("circle-20", ["sim.duration=20", *defaults]),
        "random-100, product defaults": ("random-100", ["formation.count=30", "formation.size=3000", "sim.duration=6"]),
        "crossing-streams, removals": ("crossing-streams", ["sim.duration=40"]),
        "head-on, wind and gusts": (
            "head-on",
            [*long, *defaults, "wind.speed_mps=4", "wind.from_deg=60", "wind.turbulence=light"],
        ),
    }


@pytest.mark.slow  # several runs; CI's slow step runs it
@pytest.mark.parametrize("name", list(_runs()))
def test_whole_runs_with_the_compiled_nominal_equal_runs_with_the_numpy_one(name):
    builtin, overrides = _runs()[name]
    scenario = load_scenario(builtin, overrides)
    controller = plan(scenario).controller
    compiled = simulate(scenario)
    numpy = simulate(scenario, controller=controller.reference)
    assert compiled.stats["engine"] == numpy.stats["engine"]
    for key in compiled.ARRAYS:
        np.testing.assert_array_equal(getattr(compiled, key), getattr(numpy, key), err_msg=key)
    assert set(compiled.extras) == set(numpy.extras)
    for key, value in compiled.extras.items():
        np.testing.assert_array_equal(value, numpy.extras[key], err_msg=key)
    for key, value in compiled.stats.items():
        if key != "wall_time_s":
            np.testing.assert_array_equal(np.asarray(value), np.asarray(numpy.stats[key]), err_msg=key)
