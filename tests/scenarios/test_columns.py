"""Large plain ``[[aircraft]]`` lists read as columns give the ordinary reading's scenario or error."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from safewing.errors import ScenarioError
from safewing.missions import Missions
from safewing.scenarios import load_scenario, scenario_from_dict
from safewing.scenarios._columns import FIELDS, MIN_TABLES, aircraft_columns
from safewing.scenarios.build import build_barrier
from safewing.scenarios.checks import unsafe_start_pairs
from safewing.scenarios.io import _fast_load
from safewing.scenarios.schema import _COLUMN_CHECK_MIN, AircraftConfig, _checked_aircraft
from safewing.scenarios.schema import aircraft_columns as columns_of

COUNT = MIN_TABLES + 44


def fleet(rng: np.random.Generator, keys=("position", "heading_deg", "goal"), newline="\n", count=COUNT) -> list[str]:
    tables = []
    for i in range(count):
        lines = ["[[aircraft]]"]
        for key in keys:
            if key in ("position", "goal"):
                x, y, z = rng.uniform(-5e4, 5e4, 3).tolist()
                point = [f"{x!r}", f"{y!r}", f"{z:.3f}"] if i % 3 else [str(int(x)), str(int(y)), "0"]
                lines.append(f"{key} = [{', '.join(point)}]")
            elif key in ("heading_deg", "heading"):
                lines.append(
                    f"{key} = {float(rng.uniform(-400, 400))!r}" if i % 5 else f"{key} = {int(rng.uniform(-400, 400))}"
                )
            elif key == "spawn_time":
                lines.append(f"{key} = {0 if i % 2 else 1.5e0}")
            elif key == "speed":
                lines.append(f"{key} = {float(rng.uniform(15.0, 25.0))!r}")
        tables.append(newline.join(lines) + newline)
    return tables


def text_of(tables: list[str], head: str = "[sim]\ndt = 0.01\nduration = 3.0\n\n") -> str:
    return head + "\n".join(tables)


def ordinary(text: str, name: str) -> object:
    return scenario_from_dict(tomllib.loads(text), name=name)


def load(tmp_path, text: str, overrides=()):
    path = tmp_path / "fleet.toml"
    path.write_text(text, encoding="utf-8", newline="")
    return load_scenario(path, overrides)


@pytest.mark.parametrize(
    "keys",
    [
        ("position", "heading_deg", "goal"),
        ("goal", "heading", "position", "speed"),
        ("position", "goal", "heading_deg", "spawn_time", "speed"),
    ],
)
@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_columns_give_the_ordinary_scenario(tmp_path, keys, newline):
    text = text_of(fleet(np.random.default_rng(len(keys)), keys, newline))
    assert aircraft_columns(text) is not None  # the fast path is taken
    fast = load(tmp_path, text)
    slow = ordinary(text, "fleet")
    assert fast == slow
    for a, b in zip(fast.aircraft, slow.aircraft, strict=True):
        assert list(a.__dict__.items()) == list(b.__dict__.items())
        assert all(type(x) is type(y) for x, y in zip(a.__dict__.values(), b.__dict__.values(), strict=True))
    built, read = columns_of(slow.aircraft), columns_of(fast.aircraft)  # from the objects / the file's arrays
    for field in dataclasses.fields(built):
        assert getattr(read, field.name).tobytes() == getattr(built, field.name).tobytes(), field.name
        assert getattr(read, field.name).dtype == getattr(built, field.name).dtype, field.name
    assert (
        fast.initial_states().tobytes()
        == np.array([[a.position[0], a.position[1], a.heading, a.position[2]] for a in slow.aircraft]).tobytes()
    )


def test_overrides_and_small_files_take_the_ordinary_path(tmp_path):
    tables = fleet(np.random.default_rng(0))
    text = text_of(tables)
    assert load(tmp_path, text, ["aircraft[3].heading_deg=10"]).aircraft[3].heading == pytest.approx(np.radians(10))
    assert load(tmp_path, text, ["sim.duration=2"]) == ordinary(text.replace("duration = 3.0", "duration = 2"), "fleet")
    assert aircraft_columns(text_of(tables[: MIN_TABLES - 1])) is None


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (lambda t: t.replace("[[aircraft]]\n", "[[aircraft]]  # one\n", 1), "a comment"),
        (lambda t: t + "[[aircraft]]\nposition = [1, 2, 3]\n", "a table unlike the others"),
        (lambda t: t + "[nominal]\nkind = 'point'\n", "a section after the tables"),
        (lambda t: t.replace("goal = [", "goal = [-0, ", 1).replace(", 0]", "]", 1), "an integer -0"),
    ],
)
def test_other_shapes_fall_back(tmp_path, edit, why):
    text = edit(text_of(fleet(np.random.default_rng(1))))
    assert _fast_load(text, (), "fleet") is None, why
    try:
        expected = ordinary(text, "fleet")
    except (ScenarioError, tomllib.TOMLDecodeError) as exc:
        with pytest.raises((ScenarioError, tomllib.TOMLDecodeError)) as caught:
            load(tmp_path, text)
        assert type(exc).__name__ in ("ScenarioError", "TOMLDecodeError") and caught.value is not None
    else:
        assert load(tmp_path, text) == expected


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("position = [", "position = [2e7, "),  # out of +-1e7 m
        ("heading_deg = ", "heading_deg = 1e9"),  # beyond 1e6 degrees
        ("goal = [", "goal = [1e999, "),  # inf
        ("position = [", "position = [01, "),  # not TOML
    ],
)
def test_a_bad_aircraft_deep_in_the_list_is_named_as_before(tmp_path, old, new):
    tables = fleet(np.random.default_rng(2))
    i = COUNT - 7
    line = next(line for line in tables[i].splitlines() if line.startswith(old))
    value = line[len(old) :]
    # A point keeps three coordinates: the first replaced; a number is replaced whole.
    bad = new + value.split(", ", 1)[1] if new.endswith(", ") else new
    tables[i] = tables[i].replace(line, bad)
    text = text_of(tables)
    assert _fast_load(text, (), "fleet") is None
    try:
        ordinary(text, "fleet")
    except tomllib.TOMLDecodeError as exc:
        with pytest.raises(ScenarioError, match="invalid TOML") as caught:
            load(tmp_path, text)
        assert str(exc) in str(caught.value)
    except ScenarioError as exc:
        assert str(exc).startswith(f"aircraft[{i}].")
        with pytest.raises(ScenarioError) as caught:
            load(tmp_path, text)
        assert str(caught.value) == str(exc)
    else:
        pytest.fail("the edited aircraft was accepted")


def test_path_lengths_of_mixed_routes_are_the_leg_by_leg_sums():
    rng = np.random.default_rng(3)
    routes = [rng.normal(0.0, 10 ** rng.uniform(0, 6), (rng.integers(1, 20), 3)) for _ in range(200)]
    start = rng.normal(0.0, 1e4, (200, 3))
    got = Missions(routes, 5.0).path_length(start)
    for i, route in enumerate(routes):
        points = np.vstack([start[i][None, :], route])
        assert got[i].tobytes() == np.linalg.norm(np.diff(points, axis=0), axis=1).sum().tobytes()


def test_unsafe_start_pairs_of_a_large_fleet(tmp_path):
    text = text_of(fleet(np.random.default_rng(4)))
    scenario = load(tmp_path, text, ["sensing.range=30000"])
    crafts = list(scenario.aircraft)
    # Two pairs too close, one of them among late entries (not checked at the start).
    crafts[10] = dataclasses.replace(crafts[10], position=(crafts[3].position[0] + 2.0, *crafts[3].position[1:]))
    crafts[20] = dataclasses.replace(crafts[20], position=(crafts[30].position[0] + 1.0, *crafts[30].position[1:]))
    crafts[30] = dataclasses.replace(crafts[30], spawn_time=1.0)
    scenario = dataclasses.replace(scenario, aircraft=tuple(crafts))
    pairs = unsafe_start_pairs(scenario, build_barrier(scenario))
    assert (pairs[0].first, pairs[0].second, pairs[0].distance, pairs[0].too_close) == (3, 10, 2.0, True)
    assert all(p.first != 20 and p.second != 30 for p in pairs)
    assert all(p.h < 0.0 or p.too_close for p in pairs)
    assert [(p.first, p.second) for p in pairs] == sorted((p.first, p.second) for p in pairs)
    assert columns_of(scenario.aircraft).positions[10, 0] == crafts[10].position[0]


@pytest.mark.parametrize("spawn_apart", [False, True])
def test_a_large_list_is_checked_on_columns_as_table_by_table(spawn_apart):
    # From _COLUMN_CHECK_MIN aircraft the list is checked on its columns: one x shared by many
    # aircraft (a line of them, -0.0 beside 0.0), the same answer as the loop over the tables:
    # two at one point and time refused naming the later, at one point at two times accepted.
    count = _COLUMN_CHECK_MIN + 10
    crafts = [AircraftConfig((0.0 if i % 2 else -0.0, 10.0 * i, 0.0), 0.0, (1e4, 0.0, 0.0)) for i in range(count)]
    crafts.append(AircraftConfig((0.0, 20.0, 0.0), 0.0, (1e4, 0.0, 0.0), spawn_time=2.0 if spawn_apart else 0.0))
    crafts.append(AircraftConfig((5.0, 0.0, 0.0), 0.0, (1e4, 0.0, 0.0), spawn_time=3.0, speed=19.0))
    for size in (len(crafts), 5):  # the columns, then the loop (below the threshold)
        scenario = load_scenario("head-on", ["sim.duration=4"])
        own = tuple(crafts[:3] + crafts[-2:]) if size == 5 else tuple(crafts)
        if spawn_apart:
            built = dataclasses.replace(scenario, aircraft=own)
            assert _checked_aircraft(built.aircraft) == (0.0, 19.0, 19.0)
        else:
            with pytest.raises(ScenarioError) as caught:
                dataclasses.replace(scenario, aircraft=own)
            assert str(caught.value) == (
                f"aircraft[{len(own) - 2}].position: expected a position distinct from aircraft[2].position, "
                "got [0.0, 20.0, 0.0]"
            )


def test_the_column_reader_stores_every_field_of_an_aircraft():
    # The reader writes AircraftConfig's fields one by one: a new field must be added there too.
    assert FIELDS == tuple(spec.name for spec in dataclasses.fields(AircraftConfig))
