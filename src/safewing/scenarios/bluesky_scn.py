r"""BlueSky scenario files (``.scn``): read them as safewing scenarios, write scenarios as them.

A BlueSky scenario is a list of timed stack commands, one a line, ``HH:MM:SS.hh>CMD args``
(arguments separated by commas or spaces; ``#`` starts a comment; a line ending in ``\``
continues on the next). What is read:

* ``CRE acid,type,lat,lon,hdg,alt,spd``: an aircraft (latitude and longitude in decimal degrees,
  heading in degrees clockwise from north, altitude in feet or ``FL``\ nnn, speed in knots
  (BlueSky's :data:`KNOT`) calibrated airspeed, converted to true airspeed (rounded to 1e-9
  m/s) in BlueSky's ISA atmosphere at that altitude). Created at a time ``t > 0``, the
  aircraft enters then (``spawn_time``).
* ``ADDWPT acid,lat,lon[,alt[,spd]]``: a waypoint (the altitude defaults to the aircraft's);
  ``DEST acid,lat,lon``: the destination (at the aircraft's altitude). The last point of the
  route is the goal; an aircraft without route flies its heading: its goal is
  :data:`STRAIGHT_GOAL_M` ahead.
* ``ZONER nm`` (``d_safe``; without it BlueSky's default 5 NM), ``DT s`` (``sim.dt``), and the
  plugin's ``SAFEWINGRANGE m`` (``sensing.range``) and ``SAFEWINGLIMITS v_min v_max
  turn_rate_deg climb_rate`` (``[vehicle]``).
* ``ASAS ON``, ``RESO SAFEWING``, ``PLUGINS LOAD SAFEWING``: what safewing does anyway.

Everything else (``PAN``, ``ZOOM``, ``OP``, ``FF``, ``HOLD``, ``TRAIL``, ``ZONEDH``: safewing's
barrier is horizontal, ``RESO`` of another method, ``ASAS OFF``, commands to one aircraft such as
``SPD``/``HDG``/``ALT``, ``DEL``, unknown commands) is ignored and listed. Arguments are never
evaluated: numbers are parsed with ``float``, nothing else is accepted.

Frames. Geodetic positions map to safewing's plane with :class:`safewing.plants.LocalFrame`
(WGS84 east-north-up about an origin; BlueSky's altitude is taken as the height above the
ellipsoid, the geoid separation ignored). The origin is the scenario's ``[vehicle.jsbsim]``
``latitude_deg``, ``longitude_deg``, ``altitude_m`` (the frame the JSBSim plant flies in): a
read file gets the centre of its aircraft at ``t = 0`` (rounded to 1e-6 degrees) at height 0; a
written file places the scenario there. Horizontally, ``(px, py)`` are east and north in the
tangent plane; vertically ``pz`` is the altitude above the origin's height (``alt = altitude_m +
pz``, not the height of the tangent plane, which rises 8 cm at 1 km and 785 m at 100 km). Headings are taken against the
local frame's north (the meridian convergence, below 0.01 degree within 1 km at 46 degrees, is
not corrected), ``hdg = 90 - deg(theta)``.

Example
-------
>>> from safewing.scenarios.bluesky_scn import read_scn_text
>>> data, ignored = read_scn_text("00:00:00.00>ZONER 0.0027\n00:00:00.00>PAN 52 4\n"
...     "00:00:00.00>CRE A1 M600 52.0 4.0 90 1000 30\n", "demo.scn")
>>> data["barrier"]["d_safe"], ignored
(5.0004, ['line 2: PAN'])
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..plants.frames import LocalFrame
from .schema import Scenario, cruise_speed

__all__ = [
    "FOOT",
    "KNOT",
    "NAUTICAL_MILE",
    "STRAIGHT_GOAL_M",
    "cas_to_tas",
    "read_scn_text",
    "tas_to_cas",
    "to_scn",
    "with_origin",
]

FOOT = 0.3048
#: BlueSky's knot (``bluesky.tools.aero.kts``), m/s: 0.514444, not 1852/3600 (8.6e-7 apart), so
#: that a file's speed reads as the TAS BlueSky flies.
KNOT = 0.514444
NAUTICAL_MILE = 1852.0
#: How far ahead of an aircraft without route its goal lies, m.
STRAIGHT_GOAL_M = 100_000.0
#: BlueSky's default protected-zone radius (``asas_pzr``), NM.
DEFAULT_ZONE_NM = 5.0
#: The plugin's default sensing range, m.
DEFAULT_RANGE_M = 350.0
#: Commands that say what safewing does anyway (``ASAS ON``, ``RESO SAFEWING``, ``PLUGINS LOAD SAFEWING``).
_AGREED = {("ASAS", "ON"), ("CDMETHOD", "ON"), ("RESO", "SAFEWING"), ("PLUGINS", "LOAD"), ("PLUGIN", "LOAD")}

# BlueSky's ISA (bluesky.tools.aero): troposphere and isothermal stratosphere.
_R_AIR, _P0, _RHO0, _T0 = 287.05287, 101325.0, 1.225, 288.15


def _atmosphere(h: float) -> tuple[float, float]:
    temperature = max(_T0 - 0.0065 * h, 216.65)
    rho = 1.225 * (temperature / _T0) ** 4.256848030018761 * math.exp(-max(0.0, h - 11000.0) / 6341.552161)
    return rho * _R_AIR * temperature, rho


def cas_to_tas(cas: float, altitude: float) -> float:
    """Calibrated to true airspeed (m/s) at an altitude (m), BlueSky's ``vcas2tas``."""
    p, rho = _atmosphere(altitude)
    qdyn = _P0 * ((1.0 + _RHO0 * cas * cas / (7.0 * _P0)) ** 3.5 - 1.0)
    return math.sqrt(7.0 * p / rho * ((1.0 + qdyn / p) ** (2.0 / 7.0) - 1.0))


def tas_to_cas(tas: float, altitude: float) -> float:
    """True to calibrated airspeed (m/s) at an altitude (m), BlueSky's ``vtas2cas``."""
    p, rho = _atmosphere(altitude)
    qdyn = p * ((1.0 + rho * tas * tas / (7.0 * p)) ** 3.5 - 1.0)
    return math.sqrt(7.0 * _P0 / _RHO0 * ((qdyn / _P0 + 1.0) ** (2.0 / 7.0) - 1.0))


_TIME = re.compile(r"^\s*(\d+):(\d+):(\d+(?:\.\d*)?)\s*>\s*(.*)$")


def _lines(text: str, label: str):
    """(line number, time s, command, arguments) of every command line."""
    pending, first = "", 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line and not pending:
            continue
        if not pending:
            first = number
        line = pending + line
        if line.endswith("\\"):
            pending = line[:-1].strip() + " "
            continue
        pending = ""
        match = _TIME.match(line)
        if match is None:
            raise ScenarioError(f"{label}: line {first}: expected 'HH:MM:SS.hh>COMMAND args', got {line[:60]!r}")
        hours, minutes, seconds, rest = match.groups()
        words = [w for w in re.split(r"[,\s]+", rest.strip()) if w]
        if not words:
            raise ScenarioError(f"{label}: line {first}: expected a command after '>', got nothing")
        yield first, int(hours) * 3600.0 + int(minutes) * 60.0 + float(seconds), words[0].upper(), words[1:]
    if pending:
        raise ScenarioError(f"{label}: line {first}: expected a continuation after '\\', got the end of the file")


def _number(label: str, number: int, command: str, what: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ScenarioError(f"{label}: line {number}: {command}: expected {what}, got {text!r}")
    return value


def _altitude(label: str, number: int, command: str, text: str) -> float:
    """BlueSky altitude: feet, or ``FLnnn`` (hundreds of feet), to metres."""
    if text.upper().startswith("FL"):
        digits = text[2:]
        if not digits.isdigit():
            raise ScenarioError(f"{label}: line {number}: {command}: expected an altitude in ft or FLnnn, got {text!r}")
        return 100.0 * int(digits) * FOOT
    return _number(label, number, command, "an altitude in ft or FLnnn", text) * FOOT


def _arguments(label: str, number: int, command: str, args: list[str], names: str, least: int) -> None:
    if len(args) < least:
        raise ScenarioError(f"{label}: line {number}: {command}: expected {names}, got {' '.join(args) or 'nothing'!r}")


def read_scn_text(
    text: str, label: str = "scenario.scn", origin: tuple[float, float, float] | None = None
) -> tuple[dict[str, Any], list[str]]:
    """A BlueSky scenario's text as a scenario dict (the TOML's form) and the ignored commands.

    Parameters
    ----------
    text : str
        The file's text.
    label : str
        The file's name, for messages.
    origin : (float, float, float), optional
        The plane's origin (latitude, longitude in degrees, height in m); default the centre
        of the aircraft created at ``t = 0`` (rounded to 1e-6 degrees) at height 0.

    Returns
    -------
    data : dict
        For :func:`safewing.scenarios.scenario_from_dict` (``[[aircraft]]``, ``[barrier]``, ...).
    ignored : list of str
        ``"line N: CMD"`` of every command that was not used.

    Raises
    ------
    ScenarioError
        One line naming the file, the line number, the command and what was expected.
    """
    aircraft: dict[str, dict[str, Any]] = {}
    ignored: list[str] = []
    zone_nm, dt, sensing, limits = DEFAULT_ZONE_NM, None, DEFAULT_RANGE_M, None
    for number, time, command, args in _lines(text, label):
        if command == "CRE":
            names = "acid,type,lat,lon,hdg,alt,spd"
            _arguments(label, number, command, args, names, 7)
            acid = args[0].upper()
            if acid in aircraft:
                raise ScenarioError(f"{label}: line {number}: CRE: expected a new aircraft id, got {acid!r} again")
            lat = _number(label, number, command, "a latitude in decimal degrees", args[2])
            lon = _number(label, number, command, "a longitude in decimal degrees", args[3])
            if not (-89.0 <= lat <= 89.0 and -180.0 <= lon <= 180.0):
                raise ScenarioError(
                    f"{label}: line {number}: CRE: expected latitude in [-89, 89] and longitude in [-180, 180] "
                    f"degrees, got {args[2]} {args[3]}"
                )
            hdg = _number(label, number, command, "a heading in degrees", args[4])
            alt = _altitude(label, number, command, args[5])
            spd = args[6].upper()
            kts = _number(label, number, command, "a speed in knots CAS (Mach is not read)", spd)
            if kts <= 1.0 or "M" in spd:
                raise ScenarioError(f"{label}: line {number}: CRE: expected a speed in knots CAS > 1, got {args[6]!r}")
            aircraft[acid] = {"line": number, "time": time, "lat": lat, "lon": lon, "hdg": hdg, "alt": alt,
                              "tas": round(cas_to_tas(kts * KNOT, alt), 9), "route": []}  # fmt: skip
            if len(args) > 7:
                ignored.append(f"line {number}: CRE arguments after spd")
        elif command in ("ADDWPT", "DEST"):
            names = "acid,lat,lon[,alt]" if command == "ADDWPT" else "acid,lat,lon"
            _arguments(label, number, command, args, names, 3)
            acid = args[0].upper()
            if acid not in aircraft:
                raise ScenarioError(
                    f"{label}: line {number}: {command}: expected an aircraft created before, got {acid!r}"
                )
            lat = _number(
                label, number, command, "a latitude in decimal degrees (named waypoints are not read)", args[1]
            )
            lon = _number(label, number, command, "a longitude in decimal degrees", args[2])
            alt = aircraft[acid]["alt"]
            if command == "ADDWPT" and len(args) > 3 and args[3] not in ("", "-"):
                alt = _altitude(label, number, command, args[3])
            aircraft[acid]["route"].append((lat, lon, alt))
            if command == "ADDWPT" and len(args) > 4:
                ignored.append(f"line {number}: ADDWPT speed")
        elif command in ("ZONER", "PZR", "RPZ", "PZRADIUS"):
            _arguments(label, number, command, args, "a radius in NM", 1)
            if len(args) > 1:
                raise ScenarioError(
                    f"{label}: line {number}: {command}: expected one radius for every aircraft, got {' '.join(args)!r}"
                )
            zone_nm = _number(label, number, command, "a radius in NM", args[0])
        elif command == "DT":
            if len(args) == 1:
                dt = _number(label, number, command, "a time step in s", args[0])
            else:
                ignored.append(f"line {number}: DT {' '.join(args[:1])}")
        elif command == "SAFEWINGRANGE":
            _arguments(label, number, command, args, "a range in m", 1)
            sensing = _number(label, number, command, "a range in m", args[0])
        elif command == "SAFEWINGLIMITS":
            _arguments(label, number, command, args, "v_min v_max turn_rate_deg climb_rate", 4)
            limits = [_number(label, number, command, "v_min v_max turn_rate_deg climb_rate", a) for a in args[:4]]
        elif (command, (args[0].upper() if args else "")) in _AGREED:
            continue
        else:
            ignored.append(
                f"line {number}: {command}" + (f" {args[0].upper()}" if command in ("ASAS", "RESO") and args else "")
            )
    if not aircraft:
        raise ScenarioError(f"{label}: expected at least one CRE line, got none")
    starting = [a for a in aircraft.values() if a["time"] == 0.0] or list(aircraft.values())
    if origin is None:
        centre = (float(np.mean([a["lat"] for a in starting])), float(np.mean([a["lon"] for a in starting])))
        origin = (round(centre[0], 6), round(centre[1], 6), 0.0)
    frame = LocalFrame(*origin)
    data: dict[str, Any] = {
        "name": Path(label).stem or "scenario",
        "barrier": {"d_safe": zone_nm * NAUTICAL_MILE},
        "sensing": {"range": sensing},
        "vehicle": {"jsbsim": {"latitude_deg": frame.latitude_deg, "longitude_deg": frame.longitude_deg,
                               "altitude_m": frame.altitude_m}},
    }  # fmt: skip
    if limits is not None:
        data["vehicle"].update(
            dict(zip(("v_min", "v_max", "turn_rate_max_deg", "climb_rate_max"), limits, strict=True))
        )
    if dt is not None:
        data["sim"] = {"dt": dt}
    data["aircraft"] = [_aircraft_entry(entry, frame) for entry in aircraft.values()]
    return data, ignored


def _local(origin: LocalFrame, lat: float, lon: float, alt: float) -> list[float]:
    east, north, _ = origin.to_local(np.radians([lat]), np.radians([lon]), [alt])
    return [float(east[0]), float(north[0]), alt - origin.altitude_m]


def _aircraft_entry(entry: dict[str, Any], origin: LocalFrame) -> dict[str, Any]:
    position = _local(origin, entry["lat"], entry["lon"], entry["alt"])
    theta = math.radians(90.0 - entry["hdg"])
    theta = math.atan2(math.sin(theta), math.cos(theta))
    route = [_local(origin, *point) for point in entry["route"]]
    if not route:
        route = [[position[0] + STRAIGHT_GOAL_M * math.cos(theta), position[1] + STRAIGHT_GOAL_M * math.sin(theta),
                  position[2]]]  # fmt: skip
    out: dict[str, Any] = {"position": position, "heading": theta, "goal": route[-1], "speed": entry["tas"]}
    if len(route) > 1:
        out["waypoints"] = route[:-1]
    if entry["time"] > 0.0:
        out["spawn_time"] = entry["time"]
    return out


def _clock(seconds: float) -> str:
    hours, rest = divmod(seconds, 3600.0)
    minutes, rest = divmod(rest, 60.0)
    text = f"{rest:05.2f}"
    if float(text) != rest:
        text = repr(rest) if rest >= 10.0 else "0" + repr(rest)
    return f"{int(hours):02d}:{int(minutes):02d}:{text}"


def to_scn(scenario: Scenario, aircraft_type: str = "M600") -> str:
    """A scenario as a BlueSky scenario file's text, with safewing's plugin resolving.

    Parameters
    ----------
    scenario : Scenario
        What to write. The origin of the plane is its ``[vehicle.jsbsim]`` origin; its
        aircraft (a formation's, expanded) are written, each a ``CRE`` (id ``SW0001``...;
        speed: its own or the cruise speed, as CAS) and its route as ``ADDWPT`` lines with
        altitudes.
    aircraft_type : str
        BlueSky's aircraft type of every ``CRE`` (default ``M600``, a small UAV).

    Returns
    -------
    str
        The file's text (:func:`read_scn_text` reads it back to the same aircraft).
    """
    origin = scenario.plant.jsbsim
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    limits = scenario.vehicle
    lines = [
        f"# {scenario.name}: written by safewing (origin {origin.latitude_deg!r}, {origin.longitude_deg!r}, "
        f"{origin.altitude_m!r} m)",
        f"00:00:00.00>DT {scenario.sim.dt!r}",
        f"00:00:00.00>ZONER {scenario.barrier.d_safe / NAUTICAL_MILE!r}",
        "00:00:00.00>PLUGINS LOAD SAFEWING",
        "00:00:00.00>RESO SAFEWING",
    ]
    if math.isfinite(scenario.sensing.range):
        lines.append(f"00:00:00.00>SAFEWINGRANGE {scenario.sensing.range!r}")
    lines.append(
        f"00:00:00.00>SAFEWINGLIMITS {limits.v_min!r} {limits.v_max!r} {math.degrees(limits.omega_max)!r} "
        f"{limits.zeta_max!r}"
    )
    cruise = cruise_speed(scenario.nominal, limits)
    for k, aircraft in enumerate(scenario.aircraft):
        acid = f"SW{k + 1:04d}"
        clock = _clock(aircraft.spawn_time)
        lat, lon, _ = (float(a[0]) for a in frame.to_geodetic(*([c] for c in aircraft.position)))
        height = origin.altitude_m + aircraft.position[2]
        hdg = (90.0 - math.degrees(aircraft.heading)) % 360.0
        speed = aircraft.speed if aircraft.speed is not None else cruise
        kts = tas_to_cas(speed, height) / KNOT
        lines.append(
            f"{clock}>CRE {acid} {aircraft_type} {math.degrees(lat)!r} {math.degrees(lon)!r} {hdg!r} "
            f"{height / FOOT!r} {kts!r}"
        )
        for point in aircraft.route:
            plat, plon, _ = (float(a[0]) for a in frame.to_geodetic(*([c] for c in point)))
            pheight = origin.altitude_m + point[2]
            lines.append(f"{clock}>ADDWPT {acid} {math.degrees(plat)!r} {math.degrees(plon)!r} {pheight / FOOT!r}")
    return "\n".join(lines) + "\n"


def with_origin(scenario: Scenario, latitude_deg: float, longitude_deg: float, altitude_m: float) -> Scenario:
    """The scenario with its plane's origin (``[vehicle.jsbsim]``) moved.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its positions stay what they are, in metres about the new origin).
    latitude_deg, longitude_deg, altitude_m : float
        The new origin: degrees, degrees, metres above the WGS84 ellipsoid.
    """
    jsbsim = replace(
        scenario.plant.jsbsim, latitude_deg=latitude_deg, longitude_deg=longitude_deg, altitude_m=altitude_m
    )
    return replace(scenario, plant=replace(scenario.plant, jsbsim=jsbsim))
