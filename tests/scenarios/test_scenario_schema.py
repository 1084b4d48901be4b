"""Validation of scenario data: one case per rule, each naming the dotted key and the value."""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest

from safewing.dynamics import FixedWingLimits
from safewing.errors import SafewingError, ScenarioError
from safewing.scenarios import (
    AircraftConfig,
    AlphaConfig,
    BarrierConfig,
    FilterConfig,
    FormationConfig,
    NominalConfig,
    SensingConfig,
    SimConfig,
    check_sensing_range,
    scenario_from_dict,
)
from safewing.scenarios.build import resolve


def head_on() -> dict:
    """The head-on scenario as tomllib returns it."""
    return {
        "vehicle": {"v_min": 15.0, "v_max": 25.0, "turn_rate_max_deg": 13.0, "climb_rate_max": 3.9},
        "barrier": {
            "kind": "turn",
            "d_safe": 5.0,
            "delta": 0.01,
            "margin": 0.1,
            "sensor_compatible": True,
            "beta": 0.5,
        },
        "alpha": {"kind": "cubic", "gain": 0.1},
        "sensing": {"range": 319.0},
        "filter": {"mode": "decentralized"},
        "nominal": {"kind": "point", "gain": 0.1, "offset": 1.0},
        "sim": {"dt": 0.005, "duration": 20.0, "seed": 1},
        "aircraft": [
            {"position": [-200.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [200.0, 0.0, 0.0]},
            {"position": [200.0, 0.0, 0.0], "heading_deg": 180.0, "goal": [-200.0, 0.0, 0.0]},
        ],
    }


def circle() -> dict:
    data = head_on()
    del data["aircraft"]
    data["sensing"]["range"] = 350.0
    data["formation"] = {"kind": "circle", "count": 20, "radius": 1500.0}
    return data


def random_box() -> dict:
    data = circle()
    data["formation"] = {"kind": "random", "count": 10, "size": 3000.0, "min_spacing": 400.0}
    return data


def setter(section, key, value, base=head_on):
    def build():
        data = base()
        data.setdefault(section, {})[key] = value
        return data

    return build


def aircraft_setter(index, key, value):
    def build():
        data = head_on()
        data["aircraft"][index][key] = value
        return data

    return build


def changed(function):
    def build():
        data = head_on()
        function(data)
        return data

    return build


# (id, data builder, dotted key that the message must name, text of the bad value in the message)
BAD_INPUTS = [
    ("unknown-section", setter("bogus", "x", 1), "bogus", "bogus"),
    ("unknown-key", setter("barrier", "radius", 1.0), "barrier.radius", "radius"),
    ("unknown-top-level-value", changed(lambda d: d.update(version=2)), "version", "version"),
    ("section-not-a-table", changed(lambda d: d.update(sim=3)), "sim", "3"),
    ("bool-is-not-a-number", setter("barrier", "d_safe", True), "barrier.d_safe", "True"),
    ("string-is-not-a-number", setter("alpha", "gain", "fast"), "alpha.gain", "'fast'"),
    ("nan-is-not-finite", setter("barrier", "margin", math.nan), "barrier.margin", "nan"),
    ("d_safe-zero", setter("barrier", "d_safe", 0), "barrier.d_safe", "0"),
    ("d_safe-negative", setter("barrier", "d_safe", -5.0), "barrier.d_safe", "-5.0"),
    ("delta-zero", setter("barrier", "delta", 0.0), "barrier.delta", "0.0"),
    ("delta-negative", setter("barrier", "delta", -0.01), "barrier.delta", "-0.01"),
    ("margin-one", setter("barrier", "margin", 1.0), "barrier.margin", "1.0"),
    ("margin-negative", setter("barrier", "margin", -0.1), "barrier.margin", "-0.1"),
    ("sigma-zero", setter("barrier", "sigma", 0.0), "barrier.sigma", "0.0"),
    ("sigma-above-one", setter("barrier", "sigma", 1.5), "barrier.sigma", "1.5"),
    ("beta-zero", setter("barrier", "beta", 0.0), "barrier.beta", "0.0"),
    ("beta-one", setter("barrier", "beta", 1.0), "barrier.beta", "1.0"),
    ("eps-negative", setter("barrier", "eps", -1.0), "barrier.eps", "-1.0"),
    ("sensor-compatible-not-bool", setter("barrier", "sensor_compatible", 1), "barrier.sensor_compatible", "1"),
    (
        "straight-offset-negative",
        setter("barrier", "straight_speed_offset", -0.01),
        "barrier.straight_speed_offset",
        "-0.01",
    ),
    (
        "straight-offset-zero-gives-equal-speeds",
        changed(lambda d: d["barrier"].update(kind="straight", straight_speed_offset=0.0)),
        "barrier.straight_speed_offset",
        "0.0",
    ),
    (
        "straight-offset-beyond-v_max",
        changed(lambda d: d["barrier"].update(kind="straight", straight_speed_offset=0.7)),
        "barrier.straight_speed_offset",
        "0.7",
    ),
    ("alpha-gain-zero", setter("alpha", "gain", 0.0), "alpha.gain", "0.0"),
    ("nominal-gain-negative", setter("nominal", "gain", -0.1), "nominal.gain", "-0.1"),
    ("nominal-offset-zero", setter("nominal", "offset", 0), "nominal.offset", "0"),
    ("nominal-speed-above-v_max", setter("nominal", "speed", 40.0), "nominal.speed", "40.0"),
    ("nominal-speed-word", setter("nominal", "speed", "fast"), "nominal.speed", "'fast'"),
    ("dt-zero", setter("sim", "dt", 0.0), "sim.dt", "0.0"),
    ("dt-negative", setter("sim", "dt", -0.005), "sim.dt", "-0.005"),
    ("duration-zero", setter("sim", "duration", 0), "sim.duration", "0"),
    ("dt-above-duration", setter("sim", "dt", 30.0), "sim.dt", "30.0"),
    ("seed-not-integer", setter("sim", "seed", 1.5), "sim.seed", "1.5"),
    ("seed-bool", setter("sim", "seed", True), "sim.seed", "True"),
    ("seed-negative", setter("sim", "seed", -1), "sim.seed", "-1"),
    ("range-zero", setter("sensing", "range", 0.0), "sensing.range", "0.0"),
    ("range-negative", setter("sensing", "range", -10.0), "sensing.range", "-10.0"),
    ("range-word", setter("sensing", "range", "far"), "sensing.range", "'far'"),
    ("barrier-kind", setter("barrier", "kind", "curved"), "barrier.kind", "'curved'"),
    ("alpha-kind", setter("alpha", "kind", "quadratic"), "alpha.kind", "'quadratic'"),
    ("filter-mode", setter("filter", "mode", "distributed"), "filter.mode", "'distributed'"),
    ("nominal-kind", setter("nominal", "kind", "lqr"), "nominal.kind", "'lqr'"),
    ("vehicle-v_min-not-below-v_max", setter("vehicle", "v_min", 30.0), "vehicle.v_min", "30.0"),
    ("vehicle-v_min-zero", setter("vehicle", "v_min", 0.0), "vehicle.v_min", "0.0"),
    ("vehicle-turn-rate-zero", setter("vehicle", "turn_rate_max_deg", 0), "vehicle.turn_rate_max_deg", "0"),
    ("vehicle-turn-rate-twins", setter("vehicle", "turn_rate_max", 0.2), "vehicle.turn_rate_max", "0.2"),
    ("vehicle-climb-rate-negative", setter("vehicle", "climb_rate_max", -1.0), "vehicle.climb_rate_max", "-1.0"),
    ("position-two-numbers", aircraft_setter(1, "position", [1.0, 2.0]), "aircraft[1].position", "[1.0, 2.0]"),
    (
        "position-not-numbers",
        aircraft_setter(1, "position", ["a", 0.0, 0.0]),
        "aircraft[1].position",
        "['a', 0.0, 0.0]",
    ),
    ("position-infinite", aircraft_setter(0, "position", [math.inf, 0.0, 0.0]), "aircraft[0].position", "inf"),
    ("position-missing", changed(lambda d: d["aircraft"][0].pop("position")), "aircraft[0].position", "missing"),
    ("goal-scalar", aircraft_setter(0, "goal", 3.0), "aircraft[0].goal", "3.0"),
    ("heading-word", aircraft_setter(1, "heading_deg", "north"), "aircraft[1].heading_deg", "'north'"),
    ("heading-missing", changed(lambda d: d["aircraft"][1].pop("heading_deg")), "aircraft[1].heading_deg", "missing"),
    ("heading-twins", aircraft_setter(0, "heading", 0.0), "aircraft[0].heading", "0.0"),
    ("aircraft-unknown-key", aircraft_setter(0, "velocity", 20.0), "aircraft[0].velocity", "velocity"),
    ("aircraft-speed-above-v_max", aircraft_setter(0, "speed", 40.0), "aircraft[0].speed", "40.0"),
    ("aircraft-speed-word", aircraft_setter(1, "speed", "fast"), "aircraft[1].speed", "'fast'"),
    ("aircraft-none", changed(lambda d: d.update(aircraft=[])), "aircraft", "[]"),
    (
        "aircraft-same-position",
        aircraft_setter(1, "position", [-200.0, 0.0, 0.0]),
        "aircraft[1].position",
        "[-200.0, 0.0, 0.0]",
    ),
    (
        "aircraft-and-formation",
        changed(lambda d: d.update(formation={"kind": "circle", "count": 2, "radius": 100.0})),
        "aircraft",
        "both",
    ),
    ("neither-aircraft-nor-formation", changed(lambda d: d.pop("aircraft")), "aircraft", "neither"),
    ("name-not-string", changed(lambda d: d.update(name=5)), "name", "5"),
    ("formation-kind", setter("formation", "kind", "grid", base=circle), "formation.kind", "'grid'"),
    ("formation-count-one", setter("formation", "count", 1, base=circle), "formation.count", "1"),
    ("formation-count-float", setter("formation", "count", 20.0, base=circle), "formation.count", "20.0"),
    ("formation-radius-negative", setter("formation", "radius", -1.0, base=circle), "formation.radius", "-1.0"),
    (
        "formation-radius-missing",
        lambda: {**circle(), "formation": {"kind": "circle", "count": 3}},
        "formation.radius",
        "missing",
    ),
    (
        "formation-center-three",
        setter("formation", "center", [0.0, 0.0, 0.0], base=circle),
        "formation.center",
        "[0.0, 0.0, 0.0]",
    ),
    (
        "formation-noise-negative",
        setter("formation", "heading_noise_deg", -1.0, base=circle),
        "formation.heading_noise_deg",
        "-1.0",
    ),
    (
        "formation-key-of-other-kind",
        setter("formation", "min_spacing", 100.0, base=circle),
        "formation.min_spacing",
        "min_spacing",
    ),
    (
        "formation-min-spacing-zero",
        setter("formation", "min_spacing", 0.0, base=random_box),
        "formation.min_spacing",
        "0.0",
    ),
    ("formation-size-word", setter("formation", "size", "big", base=random_box), "formation.size", "'big'"),
    (
        "formation-span-negative",
        setter("formation", "altitude_span", -10.0, base=random_box),
        "formation.altitude_span",
        "-10.0",
    ),
    (
        "formation-min-spacing-unsatisfiable",
        lambda: {**random_box(), "formation": {"kind": "random", "count": 100, "size": 1000.0, "min_spacing": 400.0}},
        "formation.min_spacing",
        "400.0",
    ),
]


@pytest.mark.parametrize("build, key, shown", [case[1:] for case in BAD_INPUTS], ids=[case[0] for case in BAD_INPUTS])
def test_bad_input_raises_one_line_naming_key_and_value(build, key, shown):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(build())
    message = str(info.value)
    assert key in message
    assert shown in message
    assert "\n" not in message


def test_bad_input_cases_are_distinct():
    ids = [case[0] for case in BAD_INPUTS]
    assert len(ids) == len(set(ids))


def test_message_starts_with_the_dotted_key():
    with pytest.raises(ScenarioError, match=r"^barrier\.delta: expected a number > 0, got -0\.01$"):
        scenario_from_dict(setter("barrier", "delta", -0.01)())
    with pytest.raises(ScenarioError, match=r"^barrier\.kind: expected one of 'turn', 'straight', got 'curved'$"):
        scenario_from_dict(setter("barrier", "kind", "curved")())


def test_unknown_key_message_lists_allowed_keys():
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(setter("sim", "steps", 10)())
    for allowed in ("dt", "duration", "seed"):
        assert allowed in str(info.value)


def test_scenario_error_is_a_value_error_and_a_safewing_error():
    with pytest.raises(ValueError):
        scenario_from_dict(setter("sim", "dt", -1.0)())
    assert issubclass(ScenarioError, SafewingError)


def test_defaults_are_the_paper_values_but_eps():
    data = {"aircraft": head_on()["aircraft"]}
    scenario = scenario_from_dict(data)
    assert scenario.vehicle == FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    # eps: safewing's discrete-time default ("auto"); the paper's exact barrier is eps = 0.
    assert scenario.barrier == BarrierConfig("turn", 5.0, 0.01, 0.1, 1.0, True, 0.5, "auto", 0.01)
    # alpha: "auto", the paper's 0.1 h^3 without a lag (docs/real-aircraft.md)
    assert scenario.alpha == AlphaConfig("auto", "auto")
    assert resolve(scenario).alpha == AlphaConfig("cubic", 0.1)
    assert scenario.sensing.range == math.inf and scenario.sensing.unlimited
    assert scenario.filter == FilterConfig("decentralized")
    assert scenario.nominal == NominalConfig("point", 0.1, 1.0, None)
    assert scenario.sim == SimConfig(0.005, 20.0, 1)
    assert scenario.name == "scenario"


def test_dataclasses_validate_when_built_directly():
    with pytest.raises(ScenarioError, match="barrier.delta"):
        BarrierConfig(delta=-1.0)
    with pytest.raises(ScenarioError, match="sim.seed"):
        SimConfig(seed=2.0)
    with pytest.raises(ScenarioError, match="aircraft.position"):
        AircraftConfig(position=(0.0, 0.0), heading=0.0, goal=(1.0, 0.0, 0.0))
    with pytest.raises(ScenarioError, match="formation.radius"):
        FormationConfig(kind="circle", count=4)
    with pytest.raises(ScenarioError, match="formation.radius"):
        FormationConfig(kind="random", count=4, size=100.0, min_spacing=1.0, radius=5.0)
    with pytest.raises(ScenarioError, match="sensing.range"):
        SensingConfig(range=math.nan)


def test_ints_become_floats_and_lists_become_tuples():
    barrier = BarrierConfig(d_safe=5, delta=1)
    assert type(barrier.d_safe) is float and type(barrier.delta) is float
    craft = AircraftConfig(position=[1, 2, 3], heading=0, goal=np.array([4, 5, 6]))
    assert craft.position == (1.0, 2.0, 3.0) and craft.goal == (4.0, 5.0, 6.0)
    assert type(craft.heading) is float
    assert BarrierConfig(d_safe=5) == BarrierConfig(d_safe=5.0)


def test_scenario_helpers_and_frozen():
    scenario = scenario_from_dict(head_on())
    states = scenario.initial_states()
    assert states.shape == (2, 4)
    np.testing.assert_array_equal(states, [[-200.0, 0.0, 0.0, 0.0], [200.0, 0.0, math.pi, 0.0]])
    np.testing.assert_array_equal(scenario.goals(), [[200.0, 0.0, 0.0], [-200.0, 0.0, 0.0]])
    assert scenario.steps == 4000 and scenario.count == 2
    with pytest.raises(AttributeError):
        scenario.name = "other"  # type: ignore[misc]
    assert isinstance(hash(scenario), int)


def test_formation_takes_no_part_in_equality():
    from_formation = scenario_from_dict(circle())
    assert from_formation.formation is not None
    import dataclasses

    assert dataclasses.replace(from_formation, formation=None) == from_formation


def test_scenario_built_directly_checks_cross_rules():
    scenario = scenario_from_dict(head_on())
    import dataclasses

    with pytest.raises(ScenarioError, match=r"aircraft: expected at least 1 aircraft"):
        dataclasses.replace(scenario, aircraft=())
    with pytest.raises(ScenarioError, match=r"aircraft\[1\]: expected an AircraftConfig"):
        dataclasses.replace(scenario, aircraft=(scenario.aircraft[0], "plane"))
    with pytest.raises(ScenarioError, match="nominal.speed"):
        dataclasses.replace(scenario, nominal=NominalConfig(speed=10.0))
    assert dataclasses.replace(scenario, nominal=NominalConfig(speed=15)).nominal.speed == 15.0


def test_sensing_range_check_against_r_min():
    pytest.importorskip("safewing.barriers")
    scenario = scenario_from_dict(head_on())
    assert check_sensing_range(scenario) == pytest.approx(318.4168, abs=1e-4)
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(setter("sensing", "range", 300.0)())
    assert str(info.value) == (
        "sensing.range: expected a range above the minimum sensing range R_min = 318.4168 m for this barrier, got 300.0"
    )
    with pytest.raises(ScenarioError, match="R_min"):
        scenario_from_dict(setter("sensing", "range", 318.4168)())  # R_min = 318.41683..., strict
    # eps enlarges R_min: sqrt(25 + 0.04 + 100) = 11.18 instead of 5.004
    with pytest.raises(ScenarioError, match="R_min = 324.5"):
        scenario_from_dict(changed(lambda d: d["barrier"].update(eps=100.0))())


def test_sensing_range_check_does_not_apply():
    pytest.importorskip("safewing.barriers")
    unlimited = scenario_from_dict(setter("sensing", "range", "inf")())
    assert check_sensing_range(unlimited) is None
    straight = scenario_from_dict(changed(lambda d: d.update(barrier={"kind": "straight"}, sensing={"range": 100.0}))())
    assert check_sensing_range(straight) is None
    plain = scenario_from_dict(
        changed(lambda d: d.update(barrier={"sensor_compatible": False}, sensing={"range": 100.0}))()
    )
    assert check_sensing_range(plain) is None


def test_sensing_range_check_always_runs():
    # The schema used to skip R_min while safewing.barriers was not yet written; it now always
    # checks (scenarios sit above barriers), so a range below R_min never loads.
    with pytest.raises(ScenarioError, match="sensing.range: expected a range above the minimum sensing range"):
        scenario_from_dict(setter("sensing", "range", 300.0)())
    assert check_sensing_range(scenario_from_dict(setter("sensing", "range", 350.0)())) == pytest.approx(318.41681)


def test_bad_input_leaves_the_data_untouched():
    data = head_on()
    original = copy.deepcopy(data)
    scenario_from_dict(data)
    assert data == original


def test_a_flow_with_a_point_origin_survives_dataclasses_replace():
    # The stored form of one point, ((x, y, z),), is accepted again (it used to be refused as
    # "a segment of 2 points", so replace() of any single-point flow failed).
    import dataclasses

    from safewing.scenarios.schema import FlowConfig

    flow = FlowConfig(
        origin=[0.0, 0.0, 0.0], destination=[[4000.0, -100.0, 0.0], [4000.0, 100.0, 0.0]], spacing_m=600.0
    )
    moved = dataclasses.replace(flow, spacing_m=800.0)
    assert moved.origin == ((0.0, 0.0, 0.0),) and len(moved.destination) == 2 and moved.spacing_m == 800.0
    with pytest.raises(ScenarioError, match="flow.origin: expected a point"):
        FlowConfig(origin=[[0.0, 0.0, 0.0]] * 3, destination=[1.0, 0.0, 0.0], spacing_m=600.0)


def test_a_margin_that_pushes_r_min_above_the_range_names_the_file_key():
    # The margin inflates D_s, so R_min grows by it: the refusal names sensing.range and the margin,
    # not the barrier's own argument name.
    from safewing.scenarios.build import build_barrier

    scenario = scenario_from_dict(changed(lambda d: d.update(sensing={"range": 330.0}, robustness={"margin": 20.0}))())
    with pytest.raises(ScenarioError) as info:
        build_barrier(scenario)
    assert re.fullmatch(
        r"sensing\.range: expected a range above R_min = 3\d\d\.\d{4} m \(the turn barrier's with "
        r"robustness\.margin = 20\.0 m added to D_s\), got 330\.0",
        str(info.value),
    )
