"""Large ``[[aircraft]]`` lists read as columns: one pass over the text, validation on arrays.

A file of thousands of aircraft is mostly ``[[aircraft]]`` tables of numbers. :mod:`tomllib`
(pure Python) and one validated :class:`~safewing.scenarios.schema.AircraftConfig` per table
take seconds per 10^5 aircraft; this reads the common shape of such a file at the speed of the
regular-expression engine instead:

* the ``[[aircraft]]`` tables come last, one after the other, each with the same numeric keys
  in the same order (``position``, ``goal``, ``heading_deg`` or ``heading``, ``spawn_time``,
  ``speed``), values as plain TOML decimals (no ``_``, no ``inf``/``nan``), no comments;
* everything before the first table is read by :mod:`tomllib` as usual.

Every value is then checked on arrays with the very rules of ``AircraftConfig.__post_init__``
and the aircraft built from the checked floats. Whatever is not of that shape, and any value
that fails a check, returns None: the caller reads the file the ordinary way, which gives the
same result for a good file and, for a bad one, the same one-line message naming the first bad
aircraft and key. The floats are those of the ordinary path (``float`` of the same decimal
text; ``math.radians`` of the degrees).
"""

from __future__ import annotations

import contextlib
import gc
import math
import re
from collections.abc import Iterator
from typing import Any

import numpy as np

from .schema import DURATION_MAX, HEADING_MAX, LENGTH_MAX, SPEED_MAX, AircraftColumns, AircraftConfig
from .schema import aircraft_columns as columns_of

__all__ = ["aircraft_columns", "gc_paused"]

# TOML decimals whose float() is the value tomllib gives: ints (not "-0", which tomllib reads
# as int 0 = 0.0, float("-0") being -0.0) and floats with a fraction or an exponent.
_NUMBER = r"[+-]?(?:0|[1-9][0-9]*)(?:\.[0-9]+(?:[eE][+-]?[0-9]+)?|[eE][+-]?[0-9]+)|[+-]?[1-9][0-9]*|\+?0"
_TRIPLE = rf"\[[ \t]*(?:{_NUMBER})[ \t]*,[ \t]*(?:{_NUMBER})[ \t]*,[ \t]*(?:{_NUMBER})[ \t]*,?[ \t]*\]"
_POINTS = ("position", "goal")
_SCALARS = ("heading_deg", "heading", "spawn_time", "speed")
_LINE = (
    r"[ \t]*(?:\[\[aircraft\]\]"
    rf"|(?:{'|'.join(_POINTS)})[ \t]*=[ \t]*{_TRIPLE}"
    rf"|(?:{'|'.join(_SCALARS)})[ \t]*=[ \t]*(?:{_NUMBER}))?[ \t]*"
)
_SECTION = re.compile(rf"(?:{_LINE}\r?\n)*(?:{_LINE})?")
_START = re.compile(r"^[ \t]*\[\[aircraft\]\][ \t]*\r?$", re.MULTILINE)
_KEY_OR_TABLE = re.compile(r"\[\[aircraft\]\]|([a-z_]+)[ \t]*=")
# The same numbers as one pattern without alternatives (faster), "-0" refused after the split.
_SPLIT = re.compile(r"([+-]?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?)")
# Below this many tables the ordinary path is fast enough (and the one every file takes).
MIN_TABLES = 256


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """No cyclic garbage collection inside (the objects built are not cycles); as before after."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def aircraft_columns(text: str) -> tuple[str, tuple[AircraftConfig, ...]] | None:
    """``(text before the first [[aircraft]], the aircraft)`` or None (read the file as usual).

    One split of the tables' text at its numbers: the text between the numbers must repeat with
    the period of one table (every table written alike), and the first two tables and the end
    must be valid lines of the shape above (so every table is: the same text around other valid
    numbers).
    """
    start = _START.search(text)
    if start is None or "#" in text[start.start() :]:
        return None
    pieces = _SPLIT.split(text[start.start() :])
    glue, numbers = pieces[0::2], pieces[1::2]
    keys = tuple(
        _KEY_OR_TABLE.findall(glue[0]) + _KEY_OR_TABLE.findall("".join(glue[1:32]).partition("[[aircraft]]")[0])
    )
    if not keys or keys[0] != "" or "" in keys[1:] or len(set(keys)) != len(keys):
        return None
    keys = keys[1:]
    widths = [3 if key in _POINTS else 1 for key in keys]
    period = sum(widths)
    tables, rest = divmod(len(numbers), period) if period else (0, 1)
    if rest or tables < MIN_TABLES or glue[1:-1] != (glue[1 : period + 1] * tables)[:-1] or "-0" in numbers:
        return None
    sample = pieces[: 4 * period] + [pieces[-1]]
    if _SECTION.fullmatch("".join(sample)) is None or _KEY_OR_TABLE.findall("".join(sample)).count("") != 2:
        return None
    if not {"position", "goal"} <= set(keys) or len({"heading_deg", "heading"} & set(keys)) != 1:
        return None
    try:
        values = list(map(float, numbers))
    except OverflowError:
        return None
    offsets = np.cumsum([0, *widths]).tolist()
    # Each key's values as Python floats (a slice per coordinate) and as an array to check.
    column = {key: [values[slot::period] for slot in range(offsets[k], offsets[k + 1])] for k, key in enumerate(keys)}
    aircraft = _checked(column, tables)
    return None if aircraft is None else (text[: start.start()], aircraft)


def _checked(column: dict[str, list[list[float]]], count: int) -> tuple[AircraftConfig, ...] | None:
    """The aircraft when every value passes ``AircraftConfig``'s checks, else None."""
    points = np.array(column["position"] + column["goal"])
    if not np.isfinite(points).all() or (np.abs(points) > LENGTH_MAX).any():
        return None
    if "heading_deg" in column:
        heading = list(map(math.radians, column["heading_deg"][0]))
    else:
        heading = column["heading"][0]
    headings = np.array(heading)
    if not np.isfinite(headings).all() or (np.abs(headings) > HEADING_MAX).any():
        return None
    spawn: list[Any] = [0.0] * count
    speed: list[Any] = [None] * count
    if "spawn_time" in column:
        spawn = column["spawn_time"][0]
        times = np.array(spawn)
        if not (np.isfinite(times).all() and (times >= 0.0).all() and (times <= DURATION_MAX).all()):
            return None
    if "speed" in column:
        speed = column["speed"][0]
        speeds = np.array(speed)
        if not (np.isfinite(speeds).all() and (speeds > 0.0).all() and (speeds <= SPEED_MAX).all()):
            return None
    aircraft = _built(zip(*column["position"], strict=True), heading, zip(*column["goal"], strict=True), spawn, speed)
    known = AircraftColumns(
        positions=points[:3].T.copy(),
        goals=points[3:].T.copy(),
        headings=headings,
        spawn_times=np.array(spawn, dtype=float),
        speeds=np.array([math.nan if v is None else v for v in speed], dtype=float),
        cooperative=np.ones(count, dtype=bool),
        waypoints=np.zeros(count, dtype=np.int64),
    )
    columns_of(aircraft, known)  # kept for this tuple: initial states, routes and checks read them
    return aircraft


# AircraftConfig's fields in their order, as _built stores them (a test compares them).
FIELDS = ("position", "heading", "goal", "waypoints", "spawn_time", "cooperative", "speed")


def _built(positions, headings, goals, spawns, speeds) -> tuple[AircraftConfig, ...]:
    """The aircraft of checked values: each field (:data:`FIELDS`) as ``__post_init__`` stores
    it, in the frozen dataclass's own dict, one by one (twice as fast as a zip of the names)."""
    new = object.__new__
    result: list[AircraftConfig] = []
    append = result.append
    for position, heading, goal, spawn, speed in zip(positions, headings, goals, spawns, speeds, strict=True):
        craft = new(AircraftConfig)
        own = craft.__dict__
        own["position"] = position
        own["heading"] = heading
        own["goal"] = goal
        own["waypoints"] = ()
        own["spawn_time"] = spawn
        own["cooperative"] = True
        own["speed"] = speed
        append(craft)
    return tuple(result)
