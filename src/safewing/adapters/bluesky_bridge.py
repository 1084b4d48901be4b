r"""Between safewing and BlueSky: units, frames, a headless session and the traffic as states.

Frames and units (safewing is SI with headings from +x toward +y; BlueSky is geodetic):

* Positions: safewing's plane is a local tangent plane at :data:`REFERENCE` (lat 0, lon 0: on
  the equator the east-west scale ``cos(lat)`` is 1 to 2e-6 over +-15 km). ``lat = lat0 +
  deg(y / R)``, ``lon = lon0 + deg(x / (R cos lat))`` with BlueSky's own earth radius
  ``R = 6371000 m`` (``bluesky.tools.aero.Rearth``), which is also how BlueSky integrates
  positions, so flying a straight leg in either frame gives the same metres.
* Altitude: ``alt = pz + ALTITUDE_OFFSET`` (300 m) so that BlueSky's aircraft are airborne.
  Stack commands take feet (``CRE``) and hundreds of feet for ``FL``: 1 ft = 0.3048 m.
* Heading: BlueSky's ``hdg`` is degrees clockwise from north, ``hdg = (90 - deg(theta)) mod 360``.
* Speed: stack commands take calibrated airspeed in knots (1 kt = 1852/3600 m/s); the TAS of
  safewing is converted to CAS at the aircraft's altitude with ``bluesky.tools.aero.vtas2cas``
  (1.5 % apart at 300 m).
* Climb rate: m/s (BlueSky's ``vs``; stack ``VS`` takes ft/min).

:func:`start_bluesky` initialises BlueSky once per process, headless (``mode="sim"``,
``detached=True``: no network, no GUI), in a work folder of its own, with safewing's plugin
folder on BlueSky's plugin search path. BlueSky is a set of process-wide singletons: one
session per process, :func:`reset` between runs.

The plugin's discrete-time settings (pure functions, no BlueSky needed): :func:`plan` builds the
filter for a setting (limits, D_s, range, base step) or the one-line refusal, with
:func:`longest_step` (the longest base step that keeps the guarantee) and :func:`largest_zone`
(the largest D_s the range certifies).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import Cubic, FixedWingLimits, SafetyFilter, SensorCompatible, TurnBarrier, recommended_eps
from ..barriers.turn import EPS_RULE_FACTOR
from ..errors import ParameterError, SafewingError

__all__ = [
    "ALTITUDE_OFFSET",
    "EARTH_RADIUS",
    "FOOT",
    "KNOT",
    "NAUTICAL_MILE",
    "REFERENCE",
    "Plan",
    "bank_for_turn_rate",
    "bluesky_available",
    "command",
    "heading_to_theta",
    "largest_zone",
    "latlon_to_xy",
    "longest_step",
    "plan",
    "reset",
    "start_bluesky",
    "theta_to_heading",
    "traffic_states",
    "xy_to_latlon",
]

#: BlueSky's earth radius (``bluesky.tools.aero.Rearth``), m.
EARTH_RADIUS = 6371000.0
#: The origin of safewing's plane, (lat, lon) in degrees.
REFERENCE = (0.0, 0.0)
#: BlueSky altitude of safewing's ``pz = 0``, m.
ALTITUDE_OFFSET = 300.0
FOOT = 0.3048
KNOT = 1852.0 / 3600.0
NAUTICAL_MILE = 1852.0


def xy_to_latlon(x, y, reference: tuple[float, float] = REFERENCE) -> tuple[np.ndarray, np.ndarray]:
    """Plane (m) -> latitude, longitude (degrees)."""
    lat = reference[0] + np.degrees(np.asarray(y, dtype=float) / EARTH_RADIUS)
    lon = reference[1] + np.degrees(np.asarray(x, dtype=float) / (EARTH_RADIUS * np.cos(np.radians(lat))))
    return lat, lon


def latlon_to_xy(lat, lon, reference: tuple[float, float] = REFERENCE) -> tuple[np.ndarray, np.ndarray]:
    """Latitude, longitude (degrees) -> plane (m); the inverse of :func:`xy_to_latlon`."""
    lat = np.asarray(lat, dtype=float)
    y = EARTH_RADIUS * np.radians(lat - reference[0])
    x = EARTH_RADIUS * np.cos(np.radians(lat)) * np.radians(np.asarray(lon, dtype=float) - reference[1])
    return x, y


def theta_to_heading(theta) -> np.ndarray:
    """safewing heading (rad, from +x toward +y) -> BlueSky heading (deg clockwise from north)."""
    return np.mod(90.0 - np.degrees(theta), 360.0)


def heading_to_theta(heading) -> np.ndarray:
    """BlueSky heading (deg) -> safewing heading (rad, wrapped to (-pi, pi])."""
    theta = np.radians(90.0 - np.asarray(heading, dtype=float))
    return np.arctan2(np.sin(theta), np.cos(theta))


def bluesky_available() -> str | None:
    """None when BlueSky imports, else the reason."""
    try:
        import bluesky  # noqa: F401
    except ImportError as exc:
        return f"bluesky-simulator is not installed ({exc}); pip install 'safewing[compare]'"
    return None


_SESSION: dict = {}


def start_bluesky(workdir: str | Path | None = None, quiet: bool = True):
    """The headless BlueSky of this process (initialised on the first call); returns ``bluesky``.

    Parameters
    ----------
    workdir : path, optional
        BlueSky's work folder (scenario, plugins, output, cache, settings.cfg). Default: the
        environment variable ``SAFEWING_BLUESKY_WORKDIR``, else ``safewing-bluesky`` in the
        temporary folder. The first start builds BlueSky's navigation cache there (a few s).
    quiet : bool
        Swallow what BlueSky prints while it starts.
    """
    import bluesky as bs

    if _SESSION or bs.traf is not None:  # started here before, or by BlueSky itself
        return bs
    folder = Path(
        workdir or os.environ.get("SAFEWING_BLUESKY_WORKDIR") or Path(tempfile.gettempdir()) / "safewing-bluesky"
    )
    folder.mkdir(parents=True, exist_ok=True)
    import bluesky.plugins

    locations = bluesky.plugins.__spec__.submodule_search_locations
    here = str(Path(__file__).parent)
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink) if quiet else contextlib.nullcontext():
        bs.init(mode="sim", detached=True, workdir=str(folder))
        # BlueSky puts its work folder's plugins first while it starts; safewing's folder goes
        # after, and the plugins are found again so that PLUGINS LOAD SAFEWING works.
        if here not in locations:
            locations.append(here)
        from bluesky.core.plugin import Plugin

        Plugin.find_plugins("sim")
    _SESSION["workdir"] = folder
    return bs


def command(line: str) -> str:
    """Run one BlueSky stack command now; its echo text. Raises ParameterError when it fails."""
    from bluesky.stack import argparser
    from bluesky.stack.cmdparser import Command

    name, arguments = argparser.getnextarg(line)
    handler = Command.cmddict.get(name.upper())
    if handler is None:
        raise ParameterError(f"BlueSky command {line!r}: expected a known command, got {name!r}")
    outcome = handler(arguments)
    success, text = outcome if isinstance(outcome, tuple) else (bool(outcome), "")
    if not success:
        raise ParameterError(f"BlueSky command {line!r}: expected success, got {text!r}")
    return text or ""


def reset() -> None:
    """Reset the BlueSky session (no traffic, default settings, t = 0)."""
    import bluesky as bs

    with contextlib.redirect_stdout(io.StringIO()):
        bs.sim.reset()


def traffic_states(traffic=None, reference: tuple[float, float] = REFERENCE) -> np.ndarray:
    """BlueSky's traffic as safewing states ``[px, py, theta, pz]`` (N, 4), m and rad.

    ``theta`` is the ground track (BlueSky's ``trk``; equal to the heading without wind).
    """
    if traffic is None:
        import bluesky as bs

        traffic = bs.traf
    x, y = latlon_to_xy(traffic.lat, traffic.lon, reference)
    return np.column_stack([x, y, heading_to_theta(traffic.trk), np.asarray(traffic.alt) - ALTITUDE_OFFSET])


def bank_for_turn_rate(turn_rate: float, speed: float, gravity: float = 9.80665) -> float:
    """BlueSky's bank angle (deg) that turns at ``turn_rate`` (rad/s) at ``speed`` (m/s).

    BlueSky turns at ``g tan(bank) / V``, so a fixed bank turns faster at lower speeds.
    """
    return math.degrees(math.atan(turn_rate * speed / gravity))


# ------------------------------------------------- the plugin's discrete-time settings


#: The class-K function of the plugin's filter, ``alpha(h) = 0.1 h^3``.
ALPHA_GAIN = 0.1


def longest_step(barrier: TurnBarrier, sensing_range: float, alpha_gain: float = ALPHA_GAIN) -> float:
    """The longest filter step (s) the plugin accepts for a barrier and a sensing range.

    The smaller of two steps:

    * where ``eps`` stops fitting the range: the rule ``eps = 50 * 4 |r| D_s omega_max dt``
      (:func:`safewing.recommended_eps`) grows with the step, the range admits at most
      ``((R - 4r)^2 - 4 delta - D_s^2) / 2``; beyond it the rule would be capped;
    * where one step closes a pair by more than the barrier level at which the condition starts
      to act: with ``alpha(h) = k h^3`` the condition binds the fastest closure (``2 v_max``)
      from ``h* = (2 v_max / k)^(1/3)`` on, and a pair must not cross that in one step,
      ``2 v_max dt <= h*``. Measured in BlueSky (head-on, 12-18 m/s, 13 deg/s, D_s 5 m, R 350 m):
      0.2 s keeps min barrier 2.24 m, 0.35 s falls to -5 m in one step.
    """
    reach = sensing_range - 2.0 * (barrier.sigma + 1.0) * abs(barrier.radius)
    bound = max(reach**2 - 4.0 * barrier.delta - barrier.d_safe**2, 0.0) / 2.0 if reach > 0 else 0.0
    per_second = EPS_RULE_FACTOR * 4.0 * abs(barrier.radius) * barrier.d_safe * barrier.limits.omega_max
    closing = 2.0 * barrier.limits.v_max
    binding_level = (closing / alpha_gain) ** (1.0 / 3.0)
    return min(bound / per_second, binding_level / closing)


def largest_zone(barrier: TurnBarrier, sensing_range: float) -> float:
    """The largest D_s (m, strict) for which the sensing range is above R_min with capped eps."""
    reach = sensing_range - 2.0 * (barrier.sigma + 1.0) * abs(barrier.radius)
    return math.sqrt(max(reach**2 - 4.0 * barrier.delta, 0.0)) if reach > 0 else 0.0


@dataclass(frozen=True)
class Plan:
    """What the method does at one setting: a filter, or why not (the console line)."""

    limits: FixedWingLimits
    d_safe: float
    sensing_range: float
    step: float
    eps: float = math.nan
    safety_filter: SafetyFilter | None = None
    refusal: str = ""


def plan(limits: FixedWingLimits, d_safe: float, sensing_range: float, step: float) -> Plan:
    """The filter for a setting (limits, D_s in m, range in m, filter step in s), or a refusal."""
    try:
        plain = TurnBarrier(limits, d_safe=d_safe)
    except SafewingError as exc:
        return Plan(limits, d_safe, sensing_range, step, refusal=f"SAFEWING: resolution off: {exc}")
    zone = largest_zone(plain, sensing_range)
    if d_safe >= zone:
        minimum = TurnBarrier(limits, d_safe=d_safe, eps=0.0).min_sensing_range()
        return Plan(limits, d_safe, sensing_range, step, refusal=(
            f"SAFEWING: resolution off: protected zone {d_safe:.1f} m (ZONER {d_safe / NAUTICAL_MILE:.4g} NM) needs a "
            f"sensing range above R_min {minimum:.1f} m, range is {sensing_range:g} m: set ZONER below "
            f"{zone / NAUTICAL_MILE:.4g} NM (after ASAS ON) or SAFEWINGRANGE above {minimum:.1f}"
        ))  # fmt: skip
    longest = longest_step(plain, sensing_range)
    if step > longest:
        return Plan(limits, d_safe, sensing_range, step, refusal=(
            f"SAFEWING: resolution off: base step {step:g} s is longer than {longest:.3g} s, the longest that "
            f"keeps the guarantee at range {sensing_range:g} m, D_s {d_safe:.4g} m, v_max {limits.v_max:g} m/s: "
            f"set DT {_shorter(longest):g}"
        ))  # fmt: skip
    eps = recommended_eps(plain, step, sensing_range)
    barrier = SensorCompatible(TurnBarrier(limits, d_safe=d_safe, eps=eps), sensing_range)
    safety_filter = SafetyFilter(barrier, alpha=Cubic(ALPHA_GAIN), limits=limits, weights="range", clip_nominal=True)
    return Plan(limits, d_safe, sensing_range, step, eps=eps, safety_filter=safety_filter)


def _shorter(longest: float) -> float:
    """A round step at most ``longest``: 0.05, 0.02, 0.01, 0.005, ... s."""
    for candidate in (0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001):
        if candidate <= longest:
            return candidate
    return longest
