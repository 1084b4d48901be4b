"""Every key a scenario file can hold, read off the schema: its table, type, default and meaning.

The reference is not written by hand: the tables and keys are those :mod:`safewing.scenarios.io`
reads (the fields of each section's dataclass plus the file-only spellings of
``safewing.scenarios.io.SPELLINGS``), the defaults are the dataclasses' own (in the file's
unit: a key in degrees shows degrees), and the meaning is the entry of the field in its class's
numpydoc ``Parameters`` or ``Attributes`` section. The documentation's scenario-key page is built
from :func:`scenario_keys`, and ``tests/test_docs.py`` fails when a key has no description.

Example
-------
>>> from safewing.scenarios.keys import scenario_keys
>>> key = next(k for k in scenario_keys() if k.table == "barrier" and k.key == "d_safe")
>>> key.type, key.default
('float', '5.0')
"""

from __future__ import annotations

import inspect
import math
import re
from dataclasses import MISSING, dataclass, fields
from typing import Any

from ..plants.config import JSBSimConfig
from .io import SECTION_CLASSES, SPELLINGS, toml_value
from .schema import LAG_KEYS, AircraftConfig, FlowConfig, FormationConfig, GeofenceConfig, PlantConfig

__all__ = ["KeyDoc", "field_descriptions", "scenario_keys"]

_SECTION_TITLES = ("Parameters", "Attributes")
_ENTRY = re.compile(r"^(?P<names>[A-Za-z_][\w, ]*?)\s*:\s*(?P<type>.*)$")


@dataclass(frozen=True)
class KeyDoc:
    """One scenario-file key.

    Attributes
    ----------
    table : str
        Where the key is written: ``"vehicle"``, ``"vehicle.jsbsim"``, ``"aircraft"`` (each
        ``[[aircraft]]`` table), ``"flow"``, ``"formation"``, ``"geofence"`` or ``""`` for the top level.
    key : str
        The key as a file spells it (``turn_rate_max_deg``, not the field ``omega_max``).
    type : str
        The type line of the field's docstring entry (``"float"``, ``'{"turn", "straight"}'``).
    default : str
        The default as a file would write it (degrees for a key in degrees); ``"required"``
        when the key has none.
    description : str
        The field's docstring entry, one paragraph (unit and bounds included); ``""`` when the
        field is not documented (a test fails then).
    """

    table: str
    key: str
    type: str
    default: str
    description: str


def field_descriptions(cls: type) -> dict[str, tuple[str, str]]:
    """``field name -> (type, description)`` from the ``Parameters``/``Attributes`` sections of ``cls``.

    An entry may name several fields at once (``v_min, v_max : float``); each gets the entry.
    """
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    found: dict[str, tuple[str, str]] = {}
    index = 0
    while index < len(lines):
        title = lines[index].strip()
        underline = lines[index + 1].strip() if index + 1 < len(lines) else ""
        if title not in _SECTION_TITLES or not underline or set(underline) != {"-"}:
            index += 1
            continue
        index += 2
        names: list[str] = []
        kind, body = "", list[str]()
        while index < len(lines):
            line = lines[index]
            if line.strip() and not line.startswith(" "):
                if index + 1 < len(lines) and set(lines[index + 1].strip()) == {"-"}:
                    break  # the next section
                match = _ENTRY.match(line.strip())
                if match is None:
                    break
                _store(found, names, kind, body)
                names = [name.strip() for name in match["names"].split(",") if name.strip()]
                kind, body = match["type"].strip(), []
            elif line.strip():
                body.append(line.strip())
            index += 1
        _store(found, names, kind, body)
    return found


def _store(found: dict[str, tuple[str, str]], names: list[str], kind: str, body: list[str]) -> None:
    for name in names:
        found.setdefault(name, (kind, " ".join(body)))


def _default(spec: Any, degrees: bool) -> str:
    if spec.default is not MISSING:
        value = spec.default
    elif spec.default_factory is not MISSING:
        value = spec.default_factory()
    else:
        return "required"
    if value is None:
        return "none (not set)"
    if degrees and isinstance(value, (int, float)):
        value = round(math.degrees(value), 9)
    try:
        return toml_value(value)
    except TypeError:
        return "(a table)"


def _table_keys(table: str, section: str, cls: type, only: tuple[str, ...] | None = None) -> list[KeyDoc]:
    described = field_descriptions(cls)
    rows = []
    for spec in fields(cls):
        if only is not None and spec.name not in only:
            continue
        kind, description = described.get(spec.name, ("", ""))
        spelling = SPELLINGS.get((section, spec.name))
        if spelling is None:
            rows.append(KeyDoc(table, spec.name, kind, _default(spec, False), description))
            continue
        words = ", ".join(f'"{word}"' for word, _ in spelling.words[:1])
        shown_kind = f"{kind} or {words}" if words else kind
        unit_note = " Written in degrees in files." if spelling.degrees else ""
        rows.append(KeyDoc(table, spelling.key, shown_kind, _default(spec, spelling.degrees), description + unit_note))
        if spelling.radians_key is not None:
            twin = f"The same as ``{spelling.key}``, in radians (give one of the two)."
            rows.append(KeyDoc(table, spelling.radians_key, kind, _default(spec, False), twin))
    return rows


def scenario_keys() -> tuple[KeyDoc, ...]:
    """Every key of a scenario file, in the order of the file's tables (see the module docstring)."""
    rows = [KeyDoc("", "name", "str", '""', "A label for the scenario (shown in summaries and reports).")]
    plant = field_descriptions(PlantConfig)
    for section, cls in SECTION_CLASSES.items():
        rows += _table_keys(section, section, cls)
        if section == "vehicle":
            kind, description = plant["model"]
            rows.append(KeyDoc("vehicle", "model", kind, toml_value(PlantConfig().model), description))
            rows += _table_keys("vehicle", "vehicle", PlantConfig, LAG_KEYS)
            rows += _table_keys("vehicle.jsbsim", "vehicle.jsbsim", JSBSimConfig)
    kinds = FormationConfig.FIELDS_BY_KIND
    used = tuple(dict.fromkeys(name for names in kinds.values() for name in names))
    for row in _table_keys("formation", "formation", FormationConfig, used):
        which = [kind for kind, names in kinds.items() if _field_of(row.key) in names]
        note = "" if len(which) == len(kinds) else f" (``kind = {', '.join(repr(k) for k in which)}``)"
        rows.append(KeyDoc(row.table, row.key, row.type, row.default, row.description + note))
    rows += _table_keys("aircraft", "aircraft", AircraftConfig)
    rows += _table_keys("flow", "flow", FlowConfig)
    rows += _table_keys("geofence", "geofence", GeofenceConfig)
    return tuple(rows)


def _field_of(key: str) -> str:
    for (section, name), spelling in SPELLINGS.items():
        if section == "formation" and key in (spelling.key, spelling.radians_key):
            return name
    return key
