r"""Scenario files: TOML in, validated :class:`~safewing.scenarios.schema.Scenario` out, and back.

A file has the sections ``[vehicle]``, ``[barrier]``, ``[alpha]``, ``[sensing]``, ``[filter]``,
``[nominal]``, ``[sim]`` (each optional, every key has the paper's default) and exactly one of
an ``[[aircraft]]`` list or a ``[formation]`` generator table; an optional top-level
``name = "..."`` labels it. Units are SI; keys in degrees say so (``turn_rate_max_deg``,
``heading_deg``, ``heading_offset_deg``, ``heading_noise_deg``); the first two have radian
twins (``turn_rate_max``, ``heading``; give one of each pair), which :func:`to_toml` writes when
degrees would not read back to the very same float. ``sensing.range`` takes a number or
``"inf"``; ``nominal.speed`` a number or ``"auto"``.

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

import math
import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from ..dynamics import FixedWingLimits
from ..errors import ParameterError, ScenarioError
from . import schema
from .generators import expand_formation
from .schema import (
    AircraftConfig,
    AlphaConfig,
    BarrierConfig,
    FilterConfig,
    FormationConfig,
    NominalConfig,
    Scenario,
    SensingConfig,
    SimConfig,
)

__all__ = [
    "builtin_descriptions",
    "builtin_names",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "to_toml",
]

#: Keys of each plain section, as spelled in files.
SECTION_KEYS: dict[str, tuple[str, ...]] = {
    "vehicle": ("v_min", "v_max", "turn_rate_max_deg", "turn_rate_max", "climb_rate_max"),
    "barrier": (
        "kind",
        "d_safe",
        "delta",
        "margin",
        "sigma",
        "sensor_compatible",
        "beta",
        "eps",
        "straight_speed_offset",
    ),
    "alpha": ("kind", "gain"),
    "sensing": ("range",),
    "filter": ("mode", "weights", "clip_nominal"),
    "nominal": ("kind", "gain", "offset", "speed"),
    "sim": ("dt", "duration", "seed"),
}
#: Keys of a ``[formation]`` table by kind.
FORMATION_KEYS: dict[str, tuple[str, ...]] = {
    "circle": ("kind", "count", "radius", "altitude", "heading_offset_deg", "heading_noise_deg", "center"),
    "random": ("kind", "count", "size", "altitude_span", "min_spacing"),
}
#: Keys of an ``[[aircraft]]`` table.
AIRCRAFT_KEYS = ("position", "heading_deg", "heading", "goal")
TOP_LEVEL_KEYS = ("name", *SECTION_KEYS, "formation", "aircraft")
# Pairs of keys that say the same thing in two units: setting one (by override) drops the other.
_TWINS = {
    "turn_rate_max_deg": "turn_rate_max",
    "turn_rate_max": "turn_rate_max_deg",
    "heading_deg": "heading",
    "heading": "heading_deg",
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


# --------------------------------------------------------------------------- loading


def load_scenario(source: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load a scenario from a TOML file or a built-in name, with optional overrides.

    Parameters
    ----------
    source : str or Path
        A path to a ``.toml`` file, or the name of a built-in (see :func:`builtin_names`).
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
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: invalid TOML: {exc}") from exc
    apply_overrides(data, overrides)
    return scenario_from_dict(data, name=default_name)


def apply_overrides(data: dict, overrides: Sequence[str]) -> dict:
    """Apply ``"dotted.key=value"`` overrides to a raw scenario dict (in place; returned)."""
    for override in overrides:
        _apply_override(data, override)
    return data


def _parse_value(text: str) -> Any:
    try:
        parsed = tomllib.loads(f"value = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["value"] if set(parsed) == {"value"} else text


def _apply_override(data: dict, override: str) -> None:
    if not isinstance(override, str) or "=" not in override:
        raise ScenarioError(f"override: expected 'dotted.key=value', got {override!r}")
    key, _, text = override.partition("=")
    key, value = key.strip(), _parse_value(text.strip())
    if key == "name":
        data["name"] = value
        return
    head, dot, leaf = key.partition(".")
    if not dot or not leaf or "." in leaf:
        raise ScenarioError(
            f"override {key}: unknown key; expected 'name', 'section.key' with a section among "
            f"{', '.join(k for k in TOP_LEVEL_KEYS if k != 'name')}, or 'aircraft[i].key'"
        )
    if head.startswith("aircraft[") and head.endswith("]"):
        index_text = head[len("aircraft[") : -1]
        crafts = data.get("aircraft")
        if not index_text.isdigit() or not isinstance(crafts, list) or int(index_text) >= len(crafts):
            count = len(crafts) if isinstance(crafts, list) else 0
            raise ScenarioError(
                f"override {key}: unknown key; the scenario lists {count} [[aircraft]] (indices from 0)"
            )
        allowed, table = AIRCRAFT_KEYS, crafts[int(index_text)]
    elif head in SECTION_KEYS or head == "formation":
        allowed = SECTION_KEYS[head] if head in SECTION_KEYS else tuple(dict.fromkeys(sum(FORMATION_KEYS.values(), ())))
        table = data.setdefault(head, {})
    else:
        raise ScenarioError(
            f"override {key}: unknown section {head!r}; expected one of "
            f"{', '.join(k for k in TOP_LEVEL_KEYS if k != 'name')} or aircraft[i]"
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


def _one_of_twins(table: Mapping, prefix: str, degrees_key: str, radians_key: str) -> str | None:
    if degrees_key in table and radians_key in table:
        raise ScenarioError(
            f"{prefix}.{radians_key}: expected only one of {prefix}.{degrees_key} (degrees) and "
            f"{prefix}.{radians_key} (radians), got both ({table[degrees_key]!r} and {table[radians_key]!r})"
        )
    if degrees_key in table:
        return degrees_key
    return radians_key if radians_key in table else None


def _vehicle(data: Mapping) -> FixedWingLimits:
    table = _table(data, "vehicle")
    _known(table, "vehicle", SECTION_KEYS["vehicle"])
    v_min = schema.positive("vehicle.v_min", table.get("v_min", 15.0))
    v_max = schema.positive("vehicle.v_max", table.get("v_max", 25.0))
    if v_min >= v_max:
        raise ScenarioError(
            f"vehicle.v_min: expected a value below vehicle.v_max = {v_max!r}, got {table.get('v_min', 15.0)!r}"
        )
    twin = _one_of_twins(table, "vehicle", "turn_rate_max_deg", "turn_rate_max")
    if twin == "turn_rate_max":
        omega_max = schema.positive("vehicle.turn_rate_max", table[twin])
    else:
        omega_max = math.radians(schema.positive("vehicle.turn_rate_max_deg", table.get("turn_rate_max_deg", 13.0)))
    zeta_max = schema.positive("vehicle.climb_rate_max", table.get("climb_rate_max", 3.9))
    try:
        return FixedWingLimits(v_min=v_min, v_max=v_max, omega_max=omega_max, zeta_max=zeta_max)
    except ParameterError as exc:  # not reached after the checks above; keep the file's key
        raise ScenarioError(f"vehicle.{exc}") from exc


def _section(data: Mapping, name: str, cls: type, convert: Mapping[str, Any] | None = None):
    table = _table(data, name)
    _known(table, name, SECTION_KEYS[name])
    for key, function in (convert or {}).items():
        if key in table:
            table[key] = function(table[key])
    return cls(**table)


def _range(value: Any) -> Any:
    if isinstance(value, str):
        if value.strip().lower() in ("inf", "+inf", "infinity"):
            return math.inf
        raise ScenarioError(f'sensing.range: expected a number > 0 or "inf", got {value!r}')
    return value


def _speed(value: Any) -> Any:
    if isinstance(value, str):
        if value == "auto":
            return None
        raise ScenarioError(f'nominal.speed: expected a speed in m/s or "auto", got {value!r}')
    return value


def _formation(data: Mapping) -> FormationConfig:
    table = _table(data, "formation")
    kind = schema.choice("formation.kind", table.get("kind"), tuple(FORMATION_KEYS))
    _known(table, "formation", FORMATION_KEYS[kind], f" for kind {kind!r}")
    required = ("count", "radius") if kind == "circle" else ("count", "size", "min_spacing")
    for key in required:
        if key not in table:
            raise ScenarioError(
                f"formation.{key}: expected a value for kind {kind!r}, got nothing (the key is missing)"
            )
    arguments = {key: table[key] for key in table if key not in ("heading_offset_deg", "heading_noise_deg")}
    if "heading_offset_deg" in table:
        arguments["heading_offset"] = math.radians(
            schema.real("formation.heading_offset_deg", table["heading_offset_deg"])
        )
    if "heading_noise_deg" in table:
        arguments["heading_noise"] = math.radians(
            schema.nonnegative("formation.heading_noise_deg", table["heading_noise_deg"])
        )
    return FormationConfig(**arguments)


def _aircraft(data: Mapping) -> tuple[AircraftConfig, ...]:
    crafts = data["aircraft"]
    if not isinstance(crafts, list) or not crafts:
        raise ScenarioError(f"aircraft: expected at least 1 [[aircraft]] table, got {crafts!r}")
    result = []
    for index, craft in enumerate(crafts):
        prefix = f"aircraft[{index}]"
        if not isinstance(craft, Mapping):
            raise ScenarioError(f"{prefix}: expected a table with position, heading_deg and goal, got {craft!r}")
        _known(craft, prefix, AIRCRAFT_KEYS)
        for key in ("position", "goal"):
            if key not in craft:
                raise ScenarioError(
                    f"{prefix}.{key}: expected a list of 3 finite numbers, got nothing (the key is missing)"
                )
        position = schema.point(f"{prefix}.position", craft["position"], 3)
        goal = schema.point(f"{prefix}.goal", craft["goal"], 3)
        twin = _one_of_twins(craft, prefix, "heading_deg", "heading")
        if twin is None:
            raise ScenarioError(
                f"{prefix}.heading_deg: expected a heading in degrees, got nothing (the key is missing)"
            )
        heading = schema.real(f"{prefix}.{twin}", craft[twin])
        result.append(AircraftConfig(position, math.radians(heading) if twin == "heading_deg" else heading, goal))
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
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario: expected a table of sections, got {data!r}")
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise ScenarioError(f"{key}: unknown section; expected one of {', '.join(TOP_LEVEL_KEYS)}")
    name = data.get("name", name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: expected a non-empty string, got {name!r}")
    vehicle = _vehicle(data)
    barrier = _section(data, "barrier", BarrierConfig)
    alpha = _section(data, "alpha", AlphaConfig)
    sensing = _section(data, "sensing", SensingConfig, {"range": _range})
    filter_config = _section(data, "filter", FilterConfig)
    nominal = _section(data, "nominal", NominalConfig, {"speed": _speed})
    sim = _section(data, "sim", SimConfig)
    has_list, has_formation = "aircraft" in data, "formation" in data
    if has_list == has_formation:
        raise ScenarioError(
            "aircraft: expected exactly one of an [[aircraft]] list or a [formation] table, got "
            + ("both" if has_list else "neither")
        )
    formation = _formation(data) if has_formation else None
    aircraft = expand_formation(formation, sim.seed) if formation is not None else _aircraft(data)
    return Scenario(
        name=name,
        vehicle=vehicle,
        barrier=barrier,
        alpha=alpha,
        sensing=sensing,
        filter=filter_config,
        nominal=nominal,
        sim=sim,
        aircraft=aircraft,
        formation=formation,
    )


# --------------------------------------------------------------------------- Scenario -> dict / TOML


def _angle(table: dict, degrees_key: str, radians_key: str, value: float) -> None:
    # Degrees when they read back to the very same float, else radians (exact round trip).
    in_degrees = math.degrees(value)
    if math.radians(in_degrees) == value:
        table[degrees_key] = in_degrees
    else:
        table[radians_key] = value


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The resolved file data of ``scenario``: every key explicit, aircraft expanded.

    ``scenario_from_dict(scenario_to_dict(s)) == s``. The formation (provenance only) is not
    part of the result; :func:`to_toml` writes it as a comment.

    Parameters
    ----------
    scenario : Scenario
    """
    limits = scenario.vehicle
    vehicle: dict[str, Any] = {"v_min": limits.v_min, "v_max": limits.v_max}
    _angle(vehicle, "turn_rate_max_deg", "turn_rate_max", limits.omega_max)
    vehicle["climb_rate_max"] = limits.zeta_max
    b = scenario.barrier
    aircraft = []
    for craft in scenario.aircraft:
        table: dict[str, Any] = {"position": list(craft.position)}
        _angle(table, "heading_deg", "heading", craft.heading)
        table["goal"] = list(craft.goal)
        aircraft.append(table)
    return {
        "name": scenario.name,
        "vehicle": vehicle,
        "barrier": {
            "kind": b.kind,
            "d_safe": b.d_safe,
            "delta": b.delta,
            "margin": b.margin,
            "sigma": b.sigma,
            "sensor_compatible": b.sensor_compatible,
            "beta": b.beta,
            "eps": b.eps,
            "straight_speed_offset": b.straight_speed_offset,
        },
        "alpha": {"kind": scenario.alpha.kind, "gain": scenario.alpha.gain},
        "sensing": {"range": "inf" if math.isinf(scenario.sensing.range) else scenario.sensing.range},
        "filter": {
            "mode": scenario.filter.mode,
            "weights": scenario.filter.weights,
            "clip_nominal": scenario.filter.clip_nominal,
        },
        "nominal": {
            "kind": scenario.nominal.kind,
            "gain": scenario.nominal.gain,
            "offset": scenario.nominal.offset,
            "speed": "auto" if scenario.nominal.speed is None else scenario.nominal.speed,
        },
        "sim": {"dt": scenario.sim.dt, "duration": scenario.sim.duration, "seed": scenario.sim.seed},
        "aircraft": aircraft,
    }


def _formation_to_dict(formation: FormationConfig) -> dict[str, Any]:
    table: dict[str, Any] = {"kind": formation.kind, "count": formation.count}
    if formation.kind == "circle":
        table.update(
            radius=formation.radius,
            altitude=formation.altitude,
            heading_offset_deg=math.degrees(formation.heading_offset),
            heading_noise_deg=math.degrees(formation.heading_noise),
            center=list(formation.center),
        )
    else:
        table.update(size=formation.size, altitude_span=formation.altitude_span, min_spacing=formation.min_spacing)
    return table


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
    if scenario.formation is not None:
        lines.append(f"# generated from this [formation] with sim.seed = {scenario.sim.seed}:")
        lines.extend(
            f"#   {key} = {_toml_value(value)}" for key, value in _formation_to_dict(scenario.formation).items()
        )
    lines.append(f"name = {_toml_value(data.pop('name'))}")
    for section, table in data.items():
        if isinstance(table, list):
            for item in table:
                lines.append("")
                lines.append(f"[[{section}]]")
                lines.extend(f"{key} = {_toml_value(value)}" for key, value in item.items())
        else:
            lines.append("")
            lines.append(f"[{section}]")
            lines.extend(f"{key} = {_toml_value(value)}" for key, value in table.items())
    return "\n".join(lines) + "\n"


_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_value(value: Any) -> str:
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
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a TOML value")
