r"""Scenario files: TOML in, validated :class:`~safewing.scenarios.schema.Scenario` out, and back.

A file has the sections ``[vehicle]``, ``[barrier]``, ``[alpha]``, ``[sensing]``, ``[filter]``,
``[nominal]``, ``[sim]`` (each optional, every key has the paper's default) and exactly one of
an ``[[aircraft]]`` list or a ``[formation]`` generator table; an optional top-level
``name = "..."`` labels it. Units are SI; keys in degrees say so (``turn_rate_max_deg``,
``heading_deg``, ``heading_offset_deg``, ``heading_noise_deg``); the first two have radian
twins (``turn_rate_max``, ``heading``; give one of each pair), which :func:`to_toml` writes when
degrees would not read back to the very same float. ``sensing.range`` takes a number or
``"inf"``; ``nominal.speed`` a number or ``"auto"``.

The keys are not listed by hand: a section's keys are the fields of its dataclass
(``SECTION_CLASSES``, read off :class:`Scenario`) plus the file-only spellings of
``SPELLINGS`` (degree twins, words). Reading a file only translates spellings and units
and reports unknown or missing keys; every value is checked once, by the dataclass's
``__post_init__``, whose message is re-keyed to the file's dotted key (``vehicle.v_min``,
``aircraft[1].heading_deg``) and, for a key in degrees, shows the value as written.

Example
-------
>>> import tomllib
>>> from safewing.scenarios import load_scenario, scenario_from_dict, to_toml
>>> scenario = load_scenario("head-on", overrides=["sensing.range=350", "sim.duration=5"])
>>> scenario.sensing.range, scenario.steps
(350.0, 1000)
>>> scenario_from_dict(tomllib.loads(to_toml(scenario))) == scenario
True
"""

from __future__ import annotations

import dataclasses
import logging
import math
import tomllib
import typing
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from .._validate import is_finite_number
from ..errors import ParameterError, ScenarioError
from ..plants.config import JSBSimConfig
from . import bluesky_scn
from ._columns import aircraft_columns, gc_paused
from .generators import expand_flows, expand_formation
from .schema import (
    LAG_KEYS,
    AircraftConfig,
    BarrierConfig,
    FilterConfig,
    FlowConfig,
    FormationConfig,
    GeofenceConfig,
    PlantConfig,
    Scenario,
    SensingConfig,
    WindConfig,
    cruise_speed,
)

__all__ = [
    "builtin_descriptions",
    "builtin_names",
    "load_bluesky_scenario",
    "load_scenario",
    "override_value",
    "scenario_from_dict",
    "scenario_to_dict",
    "to_toml",
    "toml_value",
]


@dataclass(frozen=True)
class Spelling:
    """How a file writes one dataclass field that it does not write as ``name = value`` in SI units.

    Attributes
    ----------
    key : str
        The file key.
    degrees : bool
        The field is in radians, ``key`` in degrees (its name says so, ``..._deg``).
    radians_key : str or None
        A second key that takes the field in radians (give one of the two).
    words : tuple of (str, value)
        Words the file may write instead of a number (compared without case and spaces); the
        first word of a value is the one :func:`scenario_to_dict` writes.
    """

    key: str
    degrees: bool = False
    radians_key: str | None = None
    words: tuple[tuple[str, Any], ...] = ()


#: Sections of a file and the dataclass each one is read into (from :class:`Scenario`'s fields).
SECTION_CLASSES: dict[str, Any] = {
    spec.name: hint
    for spec in fields(Scenario)
    if dataclasses.is_dataclass(hint := typing.get_type_hints(Scenario)[spec.name]) and spec.name != "plant"
}
#: The file-only spellings, ``(section, field) -> Spelling``; every other field of a section's
#: dataclass is a file key of the same name. Together with the dataclasses this is the one
#: source of the file keys.
SPELLINGS: dict[tuple[str, str], Spelling] = {
    ("vehicle", "omega_max"): Spelling("turn_rate_max_deg", degrees=True, radians_key="turn_rate_max"),
    ("vehicle", "zeta_max"): Spelling("climb_rate_max"),
    ("sensing", "range"): Spelling("range", words=(("inf", math.inf), ("+inf", math.inf), ("infinity", math.inf))),
    ("nominal", "speed"): Spelling("speed", words=(("auto", None),)),
    ("aircraft", "heading"): Spelling("heading_deg", degrees=True, radians_key="heading"),
    ("formation", "heading_offset"): Spelling("heading_offset_deg", degrees=True),
    ("formation", "heading_noise"): Spelling("heading_noise_deg", degrees=True),
    ("sensing", "heading_noise"): Spelling("heading_noise_deg", degrees=True),
    ("sensing", "heading_quantum"): Spelling("heading_quantum_deg", degrees=True),
    ("sensing", "update_rate_hz"): Spelling("update_rate_hz", words=(("inf", math.inf), ("+inf", math.inf))),
    ("wind", "direction_from"): Spelling("from_deg", degrees=True, radians_key="from_rad"),
}


def _field_keys(section: str, name: str) -> tuple[str, ...]:
    """The file keys of one field: its spelling (and radian twin), else its own name."""
    spelling = SPELLINGS.get((section, name))
    if spelling is None:
        return (name,)
    return (spelling.key,) if spelling.radians_key is None else (spelling.key, spelling.radians_key)


def _keys(section: str, cls: type, names: Sequence[str] | None = None) -> tuple[str, ...]:
    names = [spec.name for spec in fields(cls)] if names is None else names
    return tuple(key for name in names for key in _field_keys(section, name))


#: Keys of each plain section, as spelled in files.
SECTION_KEYS: dict[str, tuple[str, ...]] = {section: _keys(section, cls) for section, cls in SECTION_CLASSES.items()}
#: Keys of a ``[formation]`` table by kind.
FORMATION_KEYS: dict[str, tuple[str, ...]] = {
    kind: _keys("formation", FormationConfig, names) for kind, names in FormationConfig.FIELDS_BY_KIND.items()
}
#: Keys of an ``[[aircraft]]`` table.
AIRCRAFT_KEYS = _keys("aircraft", AircraftConfig)
#: Keys of a ``[[flow]]`` table.
FLOW_KEYS = _keys("flow", FlowConfig)
#: Keys of a ``[[geofence]]`` table.
GEOFENCE_KEYS = _keys("geofence", GeofenceConfig)
TOP_LEVEL_KEYS = ("name", *SECTION_KEYS, "formation", "aircraft", "flow", "geofence")
# Pairs of keys that say the same thing in two units: setting one (by override) drops the other.
_TWINS = {
    key: other
    for spelling in SPELLINGS.values()
    if spelling.radians_key is not None
    for key, other in ((spelling.key, spelling.radians_key), (spelling.radians_key, spelling.key))
}

_BUILTIN_PACKAGE = "safewing.scenarios"
_BUILTIN_FOLDER = "builtin"


# --------------------------------------------------------------------------- built-ins


def _builtin_dir():
    return resources.files(_BUILTIN_PACKAGE).joinpath(_BUILTIN_FOLDER)


def builtin_names() -> list[str]:
    """Names of the built-in scenarios, sorted (``load_scenario(name)`` loads one)."""
    return sorted(entry.name[: -len(".toml")] for entry in _builtin_dir().iterdir() if entry.name.endswith(".toml"))


def builtin_descriptions() -> dict[str, str]:
    """One line per built-in scenario: the first comment line of its file, without ``#``."""
    descriptions = {}
    for name in builtin_names():
        text = _builtin_dir().joinpath(f"{name}.toml").read_text(encoding="utf-8")
        first = next((line for line in text.splitlines() if line.lstrip().startswith("#")), "#")
        descriptions[name] = first.lstrip().lstrip("#").strip()
    return descriptions


# --------------------------------------------------------------------------- plant: the 6-DOF JSBSim model
# ``[vehicle] model`` and the ``[vehicle.jsbsim]`` table are read into Scenario.plant (a
# PlantConfig), not into the [vehicle] dataclass; a kinematic default writes neither, so every
# file reads and writes as before.

#: The plant keys of ``[vehicle]`` (besides its dataclass's fields): the model, its table and
#: the per-channel lags (written only when set).
PLANT_KEYS = ("model", "jsbsim", *LAG_KEYS)
#: Keys of the ``[vehicle.jsbsim]`` table.
JSBSIM_KEYS = tuple(spec.name for spec in fields(JSBSimConfig))


def _plant_override(data: dict, leaf: str, value: Any) -> bool:
    """Apply ``vehicle.model=...`` or ``vehicle.jsbsim.KEY=...``; False for any other key."""
    vehicle = data.setdefault("vehicle", {})
    if not isinstance(vehicle, dict):
        raise ScenarioError(f"vehicle: expected a table, got {vehicle!r}")
    if leaf == "model" or leaf in LAG_KEYS:
        vehicle[leaf] = value
        return True
    head, dot, key = leaf.partition(".")
    if head != "jsbsim" or not dot:
        return False
    if key not in JSBSIM_KEYS:
        raise ScenarioError(f"override vehicle.{leaf}: unknown key; expected one of {', '.join(JSBSIM_KEYS)}")
    table = vehicle.setdefault("jsbsim", {})
    if not isinstance(table, dict):
        raise ScenarioError(f"vehicle.jsbsim: expected a table, got {table!r}")
    table[key] = value
    return True


def _read_plant(data: Mapping) -> tuple[Mapping, PlantConfig]:
    """The data without the plant keys of ``[vehicle]``, and the PlantConfig they give."""
    vehicle = data.get("vehicle")
    if not isinstance(vehicle, Mapping) or not any(key in vehicle for key in PLANT_KEYS):
        return data, PlantConfig()
    rest = {key: value for key, value in vehicle.items() if key not in PLANT_KEYS}
    table = vehicle.get("jsbsim", {})
    if not isinstance(table, Mapping):
        raise ScenarioError(f"vehicle.jsbsim: expected a table of keys, got {table!r}")
    _known(table, "vehicle.jsbsim", JSBSIM_KEYS)
    jsbsim = _build(JSBSimConfig, table, "vehicle.jsbsim", "vehicle.jsbsim")
    lags = {key: vehicle[key] for key in LAG_KEYS if key in vehicle}
    return {**data, "vehicle": rest}, PlantConfig(model=vehicle.get("model", "kinematic"), jsbsim=jsbsim, **lags)


def _write_plant(plant: PlantConfig, vehicle: dict) -> None:
    """Add the plant keys to a written ``[vehicle]`` table (nothing for the kinematic default)."""
    if plant == PlantConfig():
        return
    for key in LAG_KEYS:
        if getattr(plant, key) is not None:
            vehicle[key] = getattr(plant, key)
    if plant.model == "kinematic" and plant.jsbsim == JSBSimConfig():
        return
    vehicle["model"] = plant.model
    vehicle["jsbsim"] = _write(plant.jsbsim, "vehicle.jsbsim")


# --------------------------------------------------------------------------- loading


def load_scenario(source: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load a scenario from a TOML file or a built-in name, with optional overrides.

    Parameters
    ----------
    source : str or Path
        A path to a ``.toml`` file, a BlueSky scenario ``.scn`` file
        (:mod:`safewing.scenarios.bluesky_scn`; the commands it ignores are logged as one
        warning), or the name of a built-in (see :func:`builtin_names`).
        A ``str`` that names a built-in is the built-in.
    overrides : sequence of str
        ``"dotted.key=value"`` strings applied to the file's data before validation, in order.
        ``value`` is read as a TOML value (``350``, ``"inf"``, ``[0, 1, 2]``, ``true``),
        falling back to a bare string (``barrier.kind=straight``). Keys: ``section.key``,
        ``formation.key``, ``aircraft[i].key`` (an existing aircraft) or ``name``.

    Returns
    -------
    Scenario
        Named after the file's ``name`` key, else the file stem or built-in name.

    Raises
    ------
    ScenarioError
        Unknown built-in or missing file (the message lists the built-ins), a TOML syntax error
        (file and line), a bad override, or any invalid value.
    """
    if str(source).lower().endswith(".scn") and not (isinstance(source, str) and source in builtin_names()):
        scenario, ignored = load_bluesky_scenario(source, overrides)
        if ignored:
            logging.getLogger(__name__).warning("%s: ignored BlueSky commands: %s", source, ", ".join(ignored))
        return scenario
    if isinstance(source, str) and source in builtin_names():
        label, default_name = f"built-in scenario {source!r}", source
        text = _builtin_dir().joinpath(f"{source}.toml").read_text(encoding="utf-8")
    else:
        path = Path(source)
        label, default_name = str(path), path.stem or "scenario"
        if not path.is_file():
            raise ScenarioError(
                f"scenario: expected a .toml file or one of the built-ins {', '.join(builtin_names())}, "
                f"got {str(source)!r} (no such file)"
            )
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{label}: cannot read the scenario file: {exc}") from exc
    if all(isinstance(o, str) and not o.partition("=")[0].strip().startswith("aircraft") for o in overrides):
        fast = _fast_load(text, overrides, default_name)
        if fast is not None:
            return fast
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: invalid TOML: {exc}") from exc
    apply_overrides(data, overrides)
    return scenario_from_dict(data, name=default_name)


def load_bluesky_scenario(
    path: str | Path, overrides: Sequence[str] = (), origin: tuple[float, float, float] | None = None
) -> tuple[Scenario, list[str]]:
    """A BlueSky ``.scn`` file as a validated scenario, and the ignored commands.

    Parameters
    ----------
    path : str or Path
        The ``.scn`` file (syntax: :mod:`safewing.scenarios.bluesky_scn`).
    overrides : sequence of str
        ``"dotted.key=value"`` strings (as ``--set``) applied to the data before validation.
    origin : (float, float, float), optional
        The plane's origin (degrees, degrees, m); default the centre of the aircraft at t = 0
        (see :func:`safewing.scenarios.bluesky_scn.read_scn_text`).

    Returns
    -------
    scenario : Scenario
        Named after the file's stem.
    ignored : list of str
        ``"line N: CMD"`` of every command that was not used.

    Raises
    ------
    ScenarioError
        One line naming the file, the line number, the command and what was expected.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the BlueSky scenario file: {exc}") from exc
    data, ignored = bluesky_scn.read_scn_text(text, str(path), origin)
    apply_overrides(data, overrides)
    return scenario_from_dict(data, name=str(data.pop("name"))), ignored


def _fast_load(text: str, overrides: Sequence[str], name: str) -> Scenario | None:
    """A file of many plain ``[[aircraft]]`` tables read as columns (:mod:`._columns`), or None
    (then the ordinary path reads it: the same scenario, or the same error)."""
    with gc_paused():  # 10^5 small objects: the collector would walk them again and again
        columns = aircraft_columns(text)
    if columns is None:
        return None
    header, aircraft = columns
    try:
        data = tomllib.loads(header)
    except tomllib.TOMLDecodeError:
        return None
    if "aircraft" in data:
        return None
    apply_overrides(data, overrides)
    return _from_dict(data, name, aircraft)


def apply_overrides(data: dict, overrides: Sequence[str]) -> dict:
    """Apply ``"dotted.key=value"`` overrides to a raw scenario dict (in place; returned)."""
    for override in overrides:
        _apply_override(data, override)
    return data


def override_value(text: str) -> Any:
    """The value of a ``key=value`` override: ``text`` read as a TOML value, else the string itself."""
    try:
        parsed = tomllib.loads(f"value = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["value"] if set(parsed) == {"value"} else text


def _apply_override(data: dict, override: str) -> None:
    if not isinstance(override, str) or "=" not in override:
        raise ScenarioError(f"override: expected 'dotted.key=value', got {override!r}")
    key, _, text = override.partition("=")
    key, value = key.strip(), override_value(text.strip())
    if key == "name":
        data["name"] = value
        return
    head, dot, leaf = key.partition(".")
    if head == "vehicle" and _plant_override(data, leaf, value):
        return
    if not dot or not leaf or "." in leaf:
        raise ScenarioError(
            f"override {key}: unknown key; expected 'name', 'section.key' with a section among "
            f"{', '.join(k for k in TOP_LEVEL_KEYS if k != 'name')}, or 'aircraft[i].key'"
        )
    listed = next((name for name in ("aircraft", "geofence") if head.startswith(f"{name}[")), None)
    if listed is not None and head.endswith("]"):
        index_text = head[len(listed) + 1 : -1]
        items = data.get(listed)
        if not index_text.isdigit() or not isinstance(items, list) or int(index_text) >= len(items):
            count = len(items) if isinstance(items, list) else 0
            raise ScenarioError(
                f"override {key}: unknown key; the scenario lists {count} [[{listed}]] (indices from 0)"
            )
        allowed = AIRCRAFT_KEYS if listed == "aircraft" else GEOFENCE_KEYS
        table = items[int(index_text)]
    elif head in SECTION_KEYS or head == "formation":
        allowed = SECTION_KEYS[head] if head in SECTION_KEYS else tuple(dict.fromkeys(sum(FORMATION_KEYS.values(), ())))
        table = data.setdefault(head, {})
    else:
        raise ScenarioError(
            f"override {key}: unknown section {head!r}; expected one of "
            f"{', '.join(k for k in TOP_LEVEL_KEYS if k != 'name')}, aircraft[i] or geofence[i]"
        )
    if leaf not in allowed:
        raise ScenarioError(f"override {key}: unknown key; expected one of {', '.join(allowed)}")
    if not isinstance(table, dict):
        raise ScenarioError(f"{head}: expected a table, got {table!r}")
    table.pop(_TWINS.get(leaf, ""), None)
    table[leaf] = value


# --------------------------------------------------------------------------- dict -> Scenario


def _table(data: Mapping, key: str) -> dict:
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{key}: expected a table of keys, got {table!r}")
    return dict(table)


def _known(table: Mapping, prefix: str, allowed: Sequence[str], context: str = "") -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{prefix}.{key}: unknown key{context}; expected one of {', '.join(allowed)}")


def _build(cls: type, table: Mapping, section: str, prefix: str, names: Sequence[str] | None = None) -> Any:
    """Translate a file table into ``cls(**fields)`` (spellings and units only), then build it.

    The dataclass validates every value; its error is re-raised with the file's key (``prefix``
    plus the key the file used) and, for a key in degrees, the value as the file wrote it.
    """
    used: dict[str, tuple[str, Any, Any]] = {}  # field -> (file key, file value, field value)
    arguments: dict[str, Any] = {}
    for spec in fields(cls):
        if names is not None and spec.name not in names:
            continue
        keys = _field_keys(section, spec.name)
        present = [key for key in keys if key in table]
        if len(present) == 2:
            raise ScenarioError(
                f"{prefix}.{keys[1]}: expected only one of {prefix}.{keys[0]} (degrees) and "
                f"{prefix}.{keys[1]} (radians), got both ({table[keys[0]]!r} and {table[keys[1]]!r})"
            )
        if not present:
            if spec.default is MISSING and spec.default_factory is MISSING:
                raise ScenarioError(f"{prefix}.{keys[0]}: expected a value, got nothing (the key is missing)")
            continue
        key = present[0]
        value = converted = table[key]
        spelling = SPELLINGS.get((section, spec.name))
        if spelling is not None:
            if spelling.degrees and key == spelling.key and is_finite_number(value):
                converted = math.radians(float(value))
            elif isinstance(value, str):
                converted = next((meaning for word, meaning in spelling.words if value.strip().lower() == word), value)
        arguments[spec.name] = converted
        used[spec.name] = (key, value, converted)
    try:
        return cls(**arguments)
    except (ScenarioError, ParameterError) as exc:
        raise ScenarioError(_file_message(str(exc), cls, section, prefix, used)) from exc


def _file_message(message: str, cls: type, section: str, prefix: str, used: Mapping) -> str:
    """A dataclass's message ``"key: ..."`` with the file's key and, for degrees, the file's value."""
    head, colon, rest = message.partition(": ")
    name = head.rpartition(".")[2]
    if not colon or name not in {spec.name for spec in fields(cls)} or head not in (name, f"{section}.{name}"):
        return message
    key, value, converted = used.get(name, (_field_keys(section, name)[0], None, None))
    spelling = SPELLINGS.get((section, name))
    tail = f"got {converted!r}"
    if (
        spelling is not None
        and spelling.degrees
        and key == spelling.key
        and rest.endswith(tail)
        and is_finite_number(converted)  # nan and inf read the same in both units
    ):
        rest = f"{rest[: -len(tail)]}got {value!r} (degrees; {converted!r} rad)"
    return f"{prefix}.{key}: {rest}"


def _formation(data: Mapping) -> FormationConfig:
    table = _table(data, "formation")
    kind = table.get("kind")
    if isinstance(kind, str) and kind in FORMATION_KEYS:
        _known(table, "formation", FORMATION_KEYS[kind], f" for kind {kind!r}")
        return _build(FormationConfig, table, "formation", "formation", FormationConfig.FIELDS_BY_KIND[kind])
    _known(table, "formation", tuple(dict.fromkeys(sum(FORMATION_KEYS.values(), ()))))
    return _build(FormationConfig, table, "formation", "formation")


def _tables(data: Mapping, section: str, keys: Sequence[str]) -> list[tuple[str, Mapping]]:
    """The ``[[section]]`` tables of a file, each checked to be a table of known keys, with its
    dotted prefix (``aircraft[3]``)."""
    tables = data[section]
    if not isinstance(tables, list) or not tables:
        raise ScenarioError(f"{section}: expected at least 1 [[{section}]] table, got {tables!r}")
    checked = []
    for index, table in enumerate(tables):
        prefix = f"{section}[{index}]"
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{prefix}: expected a table with {', '.join(keys)}, got {table!r}")
        _known(table, prefix, keys)
        checked.append((prefix, table))
    return checked


def _aircraft(data: Mapping) -> tuple[AircraftConfig, ...]:
    result = []
    for prefix, craft in _tables(data, "aircraft", AIRCRAFT_KEYS):
        goal = craft.get("goal")
        if isinstance(goal, list) and goal and all(isinstance(item, list) for item in goal):
            # goal = [[x, y, z], ...]: a route; its last point is the goal, the others waypoints.
            if "waypoints" in craft:
                raise ScenarioError(f"{prefix}.goal: expected a single point when waypoints are given, got a route")
            craft = {**craft, "goal": goal[-1], "waypoints": goal[:-1]}
        result.append(_build(AircraftConfig, craft, "aircraft", prefix))
    return tuple(result)


def scenario_from_dict(data: Mapping[str, Any], name: str = "scenario") -> Scenario:
    """Validate the data of a scenario file (as :mod:`tomllib` returns it) into a Scenario.

    Parameters
    ----------
    data : mapping
        Sections as nested mappings; see the module docstring.
    name : str
        The scenario's name unless ``data`` has a ``name`` key.

    Raises
    ------
    ScenarioError
        One line naming the dotted key, the value and what was expected.
    """
    return _from_dict(data, name, None)


def _from_dict(data: Mapping[str, Any], name: str, listed: tuple[AircraftConfig, ...] | None) -> Scenario:
    """:func:`scenario_from_dict`, with the ``[[aircraft]]`` list already read (``listed``) or not."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario: expected a table of sections, got {data!r}")
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise ScenarioError(f"{key}: unknown section; expected one of {', '.join(TOP_LEVEL_KEYS)}")
    data, plant = _read_plant(data)
    sections = {}
    for section, cls in SECTION_CLASSES.items():
        table = _table(data, section)
        _known(table, section, SECTION_KEYS[section])
        sections[section] = _build(cls, table, section, section)
    has_list, has_formation, has_flows = "aircraft" in data or listed is not None, "formation" in data, "flow" in data
    if has_list == has_formation and not (has_flows and not has_list):
        raise ScenarioError(
            "aircraft: expected exactly one of an [[aircraft]] list or a [formation] table, got "
            + ("both" if has_list else "neither")
            + ("" if has_list else " (or [[flow]] tables alone)")
        )
    formation = _formation(data) if has_formation else None
    seed = sections["sim"].seed
    if formation is not None:
        aircraft = expand_formation(formation, seed)
    else:
        aircraft = listed if listed is not None else _aircraft(data) if has_list else ()
    flows = _flows(data) if has_flows else ()
    if flows:
        speed = cruise_speed(sections["nominal"], sections["vehicle"])
        aircraft = (*aircraft, *expand_flows(flows, sections["sim"].duration, speed, seed))
    geofences = _geofences(data) if "geofence" in data else ()
    return Scenario(
        name=data.get("name", name),
        **sections,
        aircraft=aircraft,
        formation=formation,
        flows=flows,
        plant=plant,
        geofences=geofences,
    )


def _geofences(data: Mapping) -> tuple[GeofenceConfig, ...]:
    return tuple(
        _build(GeofenceConfig, table, "geofence", prefix) for prefix, table in _tables(data, "geofence", GEOFENCE_KEYS)
    )


def _geofence_to_dict(item: GeofenceConfig) -> dict[str, Any]:
    """A ``[[geofence]]`` table: only the keys that are set (a circle as its inline table)."""
    table: dict[str, Any] = {"kind": item.kind}
    if isinstance(item.circle, tuple):
        table["circle"] = {"center": list(item.circle[0]), "radius": item.circle[1]}
    if item.polygon is not None:
        table["polygon"] = [list(vertex) for vertex in item.polygon]
    for key in ("floor", "ceiling"):
        if getattr(item, key) is not None:
            table[key] = getattr(item, key)
    if item.name:
        table["name"] = item.name
    return table


def _flows(data: Mapping) -> tuple[FlowConfig, ...]:
    return tuple(_build(FlowConfig, table, "flow", prefix) for prefix, table in _tables(data, "flow", FLOW_KEYS))


# --------------------------------------------------------------------------- Scenario -> dict / TOML


def _write(obj: Any, section: str, names: Sequence[str] | None = None) -> dict[str, Any]:
    """The file table of a section's dataclass: every field under its file key, in field order.

    A degrees key is written when the degrees read back to the very same float, else its radian
    twin (exact round trip); words (``"inf"``, ``"auto"``) stand for their values.
    """
    table: dict[str, Any] = {}
    for spec in fields(obj):
        if names is not None and spec.name not in names:
            continue
        value = getattr(obj, spec.name)
        spelling = SPELLINGS.get((section, spec.name))
        word = (
            next((w for w, meaning in spelling.words if value is meaning or value == meaning), None)
            if spelling
            else None
        )
        if spelling is not None and spelling.degrees:
            in_degrees = math.degrees(value)
            if spelling.radians_key is None or math.radians(in_degrees) == value:
                table[spelling.key] = in_degrees
            else:
                table[spelling.radians_key] = value
        elif word is not None and spelling is not None:
            table[spelling.key] = word
        else:
            table[spelling.key if spelling else spec.name] = list(value) if isinstance(value, tuple) else value
    return table


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The resolved file data of ``scenario``: every key explicit, aircraft expanded.

    ``scenario_from_dict(scenario_to_dict(s)) == s``. The formation (provenance only) is not
    part of the result; :func:`to_toml` writes it as a comment.

    Parameters
    ----------
    scenario : Scenario
    """
    data: dict[str, Any] = {"name": scenario.name}
    for section in SECTION_CLASSES:
        if section == "wind" and scenario.wind == WindConfig():
            continue  # a calm scenario's file reads as before the section existed
        data[section] = _write(getattr(scenario, section), section)
    # The sensor's later keys (quantisation, intent, tracks) are written only when set: every
    # file without them reads and writes as before (and campaign keys stay what they were).
    # So is the barrier's lag key (only when "states"), and the filter's geofence_rows (only when false).
    for section, cls in (("sensing", SensingConfig), ("barrier", BarrierConfig), ("filter", FilterConfig)):
        quiet = {_field_keys(section, name)[0]: value for name, value in cls.QUIET_DEFAULTS.items()}
        data[section] = {
            key: value for key, value in data[section].items() if not (key in quiet and value == quiet[key])
        }
    _write_plant(scenario.plant, data["vehicle"])
    # An aircraft without its own cruise speed (speed None) has no speed key: the file of every
    # scenario without per-aircraft speeds reads as before.
    data["aircraft"] = [
        {key: value for key, value in _write(craft, "aircraft").items() if not (key == "speed" and value is None)}
        for craft in scenario.aircraft
    ]
    if scenario.geofences:  # a scenario without geofences writes as before
        data["geofence"] = [_geofence_to_dict(item) for item in scenario.geofences]
    return data


def _formation_to_dict(formation: FormationConfig) -> dict[str, Any]:
    return _write(formation, "formation", FormationConfig.FIELDS_BY_KIND[formation.kind])


def to_toml(scenario: Scenario) -> str:
    """The resolved scenario as TOML text that :func:`load_scenario` reads back to an equal one.

    Every key is written; floats with ``repr`` (exact round trip), an unlimited range as
    ``"inf"``, the aircraft expanded as ``[[aircraft]]`` so the file is self-contained. A
    formation the aircraft came from is recorded in comments.

    Parameters
    ----------
    scenario : Scenario
        Resolved (numbers, no ``"auto"``) for an exact record of what was flown.
    """
    data = scenario_to_dict(scenario)
    lines = [f"# {scenario.name}: resolved scenario (every key explicit), written by safewing"]
    for index, flow in enumerate(scenario.flows):
        lines.append(f"# aircraft with spawn times came from [[flow]] {index} with sim.seed = {scenario.sim.seed}:")
        lines.extend(
            f"#   {key} = {toml_value(value)}" for key, value in _write(flow, "flow").items() if value is not None
        )
    if scenario.formation is not None:
        lines.append(f"# generated from this [formation] with sim.seed = {scenario.sim.seed}:")
        lines.extend(
            f"#   {key} = {toml_value(value)}" for key, value in _formation_to_dict(scenario.formation).items()
        )
    lines.append(f"name = {toml_value(data.pop('name'))}")
    for section, table in data.items():
        if isinstance(table, list):
            for item in table:
                lines.append("")
                lines.append(f"[[{section}]]")
                lines.extend(f"{key} = {toml_value(value)}" for key, value in item.items())
        else:
            lines.append("")
            lines.append(f"[{section}]")
            lines.extend(f"{key} = {toml_value(value)}" for key, value in table.items() if not isinstance(value, dict))
            for key, value in table.items():  # a sub-table: [vehicle.jsbsim]
                if isinstance(value, dict):
                    lines.extend(["", f"[{section}.{key}]"])
                    lines.extend(f"{name} = {toml_value(item)}" for name, item in value.items())
    return "\n".join(lines) + "\n"


_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def toml_value(value: Any) -> str:
    """One TOML value: bool, int, float (repr; inf/nan spelled), string or list of values."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        out = []
        for char in value:
            if char in _ESCAPES:
                out.append(_ESCAPES[char])
            elif ord(char) < 0x20 or ord(char) == 0x7F:
                out.append(f"\\u{ord(char):04X}")
            else:
                out.append(char)
        return '"' + "".join(out) + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if isinstance(value, Mapping):  # an inline table: circle = { center = [x, y], radius = r }
        return "{ " + ", ".join(f"{key} = {toml_value(item)}" for key, item in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a TOML value")
