r"""Encounter generators of campaigns: ``pair``, ``circle``, ``box``, ``fenced_box`` and ``flows``.

A generator turns one draw of its parameters (and, for its own jitter, the same random
generator) into the aircraft of a scenario whose other sections come from the campaign's base
keys and grid point (the *frame*). Every draw is a deterministic function of the campaign seed,
the class name and the draw index (:func:`draw_rng`, a :class:`numpy.random.SeedSequence` with
spawn key ``(crc32(class name), draw)``), so any draw can be re-created alone, and the same
draw index gives the same encounter at every grid point (common random numbers: grid points are
compared on the same encounters; a box draw redrawn because its starts are unsafe for one grid
point's barrier, e.g. with a larger margin, is the exception).

``pair``
    Two aircraft whose nominal paths meet. Aircraft 0 flies heading ``heading_deg`` through the
    origin; aircraft 1 flies heading ``heading_deg + crossing_angle_deg`` (180: head-on, 90:
    crossing, small angles: converging from behind, or overtaking with ``speed_ratio != 1``).
    ``speed_ratio`` is aircraft 1's speed over aircraft 0's; the faster one flies the frame's
    cruise speed ``v`` (the point controller with a far goal saturates at ``v_max``; the heading
    controller flies ``nominal.speed``) and the slower one ``v / ratio`` (its ``speed`` key;
    a speed below ``v_min`` is refused). With ``u_i`` the unit velocities and ``v_i`` the
    speeds, the relative velocity is
    ``v_r = v_1 u_1 - v_0 u_0``; at the closest point of approach, ``time_to_cpa`` seconds after
    the start, aircraft 1 is at ``miss_distance`` (signed, m) along the left normal of
    ``v_r`` and ``vertical_offset`` m above. Straight-line nominal paths then have the relative
    position ``r(tau)`` with ``|r|^2 = miss^2 + dz^2 + |v_r|^2 tau^2`` at ``tau`` seconds before
    the CPA. With ``out_of_range = true`` (default) the start is moved back, if needed, to
    ``tau >= sqrt(R'^2 - miss^2 - dz^2) / |v_r|`` so that the aircraft start farther apart than
    ``R' = 1.01 R + 1 m`` (``R`` the sensing range, or ``R_min`` of the exact turn barrier when
    sensing is unlimited, beyond which ``h >= 0``); impossible when ``v_r = 0`` (same heading),
    where the start stays as drawn. The time flown is recorded as ``time_to_cpa_flown``.
    Goals lie far beyond the CPA on each path (the controller keeps its cruise speed).
``circle``
    ``count`` aircraft equally spaced on a circle of ``radius`` about the origin, each heading
    for the centre and bound for the antipode of its (jittered) start; jitter uniform in
    ``+-position_jitter`` (m, each horizontal coordinate), ``+-altitude_jitter`` (m) and
    ``+-heading_jitter_deg``.
``box``
    ``count`` aircraft in a square of side ``1000 sqrt(count / density)`` m (``density`` in
    aircraft per km^2), starts at least ``min_spacing`` apart, random headings and goals
    (:func:`safewing.scenarios.generators.random_traffic` seeded from the draw). The starts are
    safe for the barrier the run flies (no pair with ``h < 0`` or closer than D_s, D_s inflated
    by a robustness margin included): an unsafe draw is drawn again, up to 20 times
    (``start_attempts`` records how many), then the class is refused naming ``min_spacing``.
``fenced_box``
    A box as ``box`` (``count``, ``density``, ``min_spacing``, ``altitude_span``) with
    ``zones`` random keep-out zones inside it and a keep-in operating area around it
    (``[[geofence]]`` tables, docs/geofences.md): the keep-in area is the square of side
    ``size + 2 area_margin`` about the box; each zone is a circle, or with probability
    ``polygon_share`` a convex polygon (3 to 7 vertices on a circle), of radius uniform in
    ``[zone_radius_min, zone_radius_max]``, its centre uniform where the zone lies inside the
    box, at least ``zone_gap`` m from every other zone (radii counted: a gap that a turning
    circle can fly through). Then each aircraft: a start uniform in the box, ``min_spacing``
    from the others, with a uniform heading at which its evading circle is clear of every region
    (every geofence barrier ``h >= 0``, the load check of the scenario), and a goal uniform in
    the box at least ``goal_clearance`` m outside every zone. The pair starts are checked as the
    box's are (an unsafe draw is drawn again, up to 20 times, then the class is refused naming
    ``min_spacing``); a zone or an aircraft that cannot be placed within its budget of draws
    refuses the class naming ``zones`` or ``count``.
``flows``
    Streams of aircraft entering over time (the scenario's ``[[flow]]`` tables, built as
    :class:`~safewing.scenarios.schema.FlowConfig` and expanded by
    :func:`safewing.scenarios.generators.expand_flows`, like the built-ins
    ``crossing-streams`` and ``opposing-streams``). ``layout = "crossing"``: four streams of
    ``length`` m through the origin, in the directions ``psi``, ``psi + pi``, ``psi + chi``,
    ``psi + chi + pi`` (``psi = heading_deg``, ``chi = crossing_angle_deg``); ``"opposing"``:
    the first two only (head-on on one line). Each stream ``k`` is turned about the origin by
    its own uniform ``+-angle_jitter_deg``; the reverse stream of each line (odd ``k``) is moved
    ``lateral_offset`` m to the left of its partner's line (seen along the partner's direction:
    each aircraft meets the reverse stream on its left). A stream enters at ``-length/2`` along
    its direction and flies to ``+length/2`` (or uniform points of segments ``width`` m wide
    across it). Entries every ``3600 / rate_per_hour`` s or ``spacing_m / v`` s (``v`` the
    cruise speed that direct flight is timed at), exponential gaps with that mean when
    ``poisson``; exactly one of ``rate_per_hour`` and ``spacing_m`` is above 0. No aircraft
    enters after ``stop_s``; ``"due"`` (default) is the latest entry whose on-time deadline
    (1.5 x direct flight time + 60 s, the longest route) falls within the run, so that every
    aircraft of the draw counts in ``on_time_fraction``. Draws: the jitter, then the seed of
    :func:`~safewing.scenarios.generators.expand_flows`, from the draw's generator. The
    expanded aircraft (with their spawn times) are the scenario, as for the other generators.
"""

from __future__ import annotations

import functools
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar, cast

import numpy as np

from ..barriers import TurnBarrier
from ..barriers.geofence import GeofenceBarrier
from ..errors import ParameterError, ScenarioError
from ..metrics import ON_TIME_FACTOR, ON_TIME_SLACK_S
from ..scenarios import AircraftConfig, FormationConfig, Scenario, random_traffic, schema
from ..scenarios.build import build_barrier, cruise_speed, resolve
from ..scenarios.checks import unsafe_start_pairs
from ..scenarios.generators import expand_flows
from ..scenarios.schema import FlowConfig, GeofenceConfig

__all__ = ["GENERATORS", "Parameter", "draw_rng", "draw_seed", "encounter", "parameter_table"]


@dataclass(frozen=True)
class Parameter:
    """A generator parameter: its default (file spelling), a check of one value, a description."""

    default: Any
    check: Callable[[str, Any], Any]
    doc: str


def _real(key, value):
    return schema.real(key, value)


def _positive(key, value):
    return schema.positive(key, value)


def _distance(key, value):
    value = schema.real(key, value)
    if abs(value) > schema.LENGTH_MAX:
        raise ScenarioError(
            f"{key}: expected a number in [-{schema.LENGTH_MAX:g}, {schema.LENGTH_MAX:g}] m, got {value!r}"
        )
    return value


def _length(key, value):
    value = schema.positive(key, value)
    return schema.at_most(key, value, schema.LENGTH_MAX, "m")


def _spread(key, value):
    value = schema.nonnegative(key, value)
    return schema.at_most(key, value, schema.LENGTH_MAX, "m")


def _seconds(key, value):
    value = schema.positive(key, value)
    return schema.at_most(key, value, 1e9, "s")


def _nonnegative(key, value):
    return schema.nonnegative(key, value)


def _flag(key, value):
    return schema.flag(key, value)


#: Most aircraft one job of a campaign may fly (a circle or box ``count``, a draw of flows).
MAX_JOB_AIRCRAFT = 10_000


def _count(minimum):
    def check(key, value):
        return schema.integer(key, value, minimum, MAX_JOB_AIRCRAFT)

    return check


def _angle(key, value):
    value = schema.real(key, value)
    if not -360.0 <= value <= 360.0:
        raise ScenarioError(f"{key}: expected an angle in [-360, 360] degrees, got {value!r}")
    return value


# --------------------------------------------------------------------------- seeds


def _class_word(name: str) -> int:
    return zlib.crc32(name.encode("utf-8"))


def draw_rng(seed: int, class_name: str, draw: int) -> np.random.Generator:
    """The random generator of one draw: ``SeedSequence(seed, spawn_key=(crc32(class), draw))``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_class_word(class_name), draw)))


def draw_seed(seed: int, class_name: str, draw: int) -> int:
    """The ``sim.seed`` of one draw (a 31-bit integer from its own branch of the seed sequence)."""
    sequence = np.random.SeedSequence(seed, spawn_key=(_class_word(class_name), draw, 1))
    return int(sequence.generate_state(1, dtype=np.uint32)[0] >> 1)


# --------------------------------------------------------------------------- generators


def _cruise_speed(frame: Scenario) -> float:
    limits, nominal = frame.vehicle, frame.nominal
    if nominal.kind == "heading":
        return nominal.speed if nominal.speed is not None else 0.5 * (limits.v_min + limits.v_max)
    if nominal.kind == "point":
        return limits.v_max
    raise ScenarioError(f"nominal.kind: expected 'point' or 'heading' for the pair generator, got {nominal.kind!r}")


def _clear_distance(frame: Scenario) -> float:
    """Start separation that is out of sensing range (or beyond R_min when sensing is unlimited)."""
    if math.isfinite(frame.sensing.range):
        return frame.sensing.range
    barrier = frame.barrier
    if barrier.kind != "turn":
        return 0.0
    try:
        turn = TurnBarrier(
            frame.vehicle,
            d_safe=barrier.d_safe,
            delta=barrier.delta,
            margin=barrier.margin,
            sigma=barrier.sigma,
            eps=0.0 if barrier.eps == "auto" else cast(float, barrier.eps),  # BarrierConfig: a number unless "auto"
        )
    except ParameterError as exc:
        raise ScenarioError(f"barrier: {exc}") from None
    return turn.min_sensing_range()


class PairGenerator:
    """Two aircraft whose nominal paths meet (see the module docstring)."""

    parameters: ClassVar[dict[str, Parameter]] = {
        "crossing_angle_deg": Parameter({"uniform": [0.0, 180.0]}, _angle, "angle between the two headings, deg"),
        "miss_distance": Parameter(0.0, _distance, "signed horizontal miss distance at the CPA, m"),
        "vertical_offset": Parameter(0.0, _distance, "altitude of aircraft 1 above aircraft 0, m"),
        "time_to_cpa": Parameter(30.0, _seconds, "time from the start to the closest point, s"),
        "heading_deg": Parameter(0.0, _angle, "heading of aircraft 0, deg"),
        "speed_ratio": Parameter(1.0, _positive, "speed of aircraft 1 over aircraft 0 (the faster flies the cruise)"),
        "altitude": Parameter(0.0, _distance, "altitude of aircraft 0, m"),
        "out_of_range": Parameter(True, _flag, "start out of sensing range (move the start back)"),
    }

    def check_class(self, encounter) -> None:
        return None

    def generate(self, p: dict[str, Any], frame: Scenario, rng: np.random.Generator):
        speed = _cruise_speed(frame)
        ratio = p["speed_ratio"]
        v0, v1 = (speed / ratio, speed) if ratio > 1.0 else (speed, speed * ratio)
        psi, chi = math.radians(p["heading_deg"]), math.radians(p["crossing_angle_deg"])
        u0 = np.array([math.cos(psi), math.sin(psi)])
        u1 = np.array([math.cos(psi + chi), math.sin(psi + chi)])
        relative = v1 * u1 - v0 * u0
        closing = float(np.hypot(*relative))
        normal = (
            np.array([-relative[1], relative[0]]) / closing if closing > 1e-9 * speed else np.array([-u0[1], u0[0]])
        )
        miss, dz = p["miss_distance"], p["vertical_offset"]
        tau = p["time_to_cpa"]
        if p["out_of_range"] and closing > 1e-9 * speed:
            need = 1.01 * _clear_distance(frame) + 1.0
            tau = max(tau, math.sqrt(max(0.0, need**2 - miss**2 - dz**2)) / closing)
        cpa0 = np.zeros(2)
        cpa1 = miss * normal
        start0, start1 = cpa0 - v0 * tau * u0, cpa1 - v1 * tau * u1
        reach = speed * (tau + frame.sim.duration) + frame.vehicle.v_max / frame.nominal.gain + 100.0
        goal0, goal1 = start0 + reach * u0, start1 + reach * u1
        z0, z1 = p["altitude"], p["altitude"] + dz
        # Only the slower aircraft gets its own speed key (ratio 1: none, the scenario as before).
        own0 = v0 if v0 < speed else None
        own1 = v1 if v1 < speed else None
        aircraft = (
            AircraftConfig(
                (float(start0[0]), float(start0[1]), z0), psi, (float(goal0[0]), float(goal0[1]), z0), speed=own0
            ),
            AircraftConfig(
                (float(start1[0]), float(start1[1]), z1), psi + chi, (float(goal1[0]), float(goal1[1]), z1), speed=own1
            ),
        )
        separation = math.sqrt(float(np.sum((start1 - start0) ** 2)) + dz**2)
        derived = {"speed": speed, "speed_0": v0, "speed_1": v1, "time_to_cpa_flown": tau}
        return aircraft, {**derived, "start_separation": separation}


class CircleGenerator:
    """``count`` aircraft on a circle flying to the antipode, with jitter."""

    parameters: ClassVar[dict[str, Parameter]] = {
        "count": Parameter(8, _count(2), "aircraft"),
        "radius": Parameter(600.0, _length, "radius of the circle, m"),
        "altitude": Parameter(0.0, _distance, "altitude, m"),
        "position_jitter": Parameter(0.0, _spread, "uniform jitter of each horizontal coordinate, +- m"),
        "altitude_jitter": Parameter(0.0, _spread, "uniform jitter of the altitude, +- m"),
        "heading_jitter_deg": Parameter(0.0, _nonnegative, "uniform jitter of the heading, +- deg"),
    }

    def check_class(self, encounter) -> None:
        return None

    def generate(self, p: dict[str, Any], frame: Scenario, rng: np.random.Generator):
        count, radius = p["count"], p["radius"]
        angles = 2.0 * math.pi * np.arange(count) / count
        jitter_xy = rng.uniform(-1.0, 1.0, (count, 2)) * p["position_jitter"]
        jitter_z = rng.uniform(-1.0, 1.0, count) * p["altitude_jitter"]
        jitter_heading = rng.uniform(-1.0, 1.0, count) * math.radians(p["heading_jitter_deg"])
        starts = -radius * np.column_stack([np.cos(angles), np.sin(angles)]) + jitter_xy
        z = p["altitude"] + jitter_z
        aircraft = tuple(
            AircraftConfig(
                (float(starts[k, 0]), float(starts[k, 1]), float(z[k])),
                float(angles[k] + jitter_heading[k]),
                (float(-starts[k, 0]), float(-starts[k, 1]), float(z[k])),
            )
            for k in range(count)
        )
        positions = np.column_stack([starts, z])
        closest = _closest_gap(positions)
        if closest <= frame.barrier.d_safe:
            raise ScenarioError(
                f"radius: expected a circle on which {count} jittered aircraft start farther apart than "
                f"barrier.d_safe = {frame.barrier.d_safe!r} m, got {radius!r} (closest start {closest:.3g} m)"
            )
        return aircraft, {"closest_start": closest}


def _closest_gap(positions: np.ndarray, rows: int = 256) -> float:
    """The smallest distance between two of ``positions`` (M, 3), ``rows`` rows at a time (memory
    ``rows x M x 3``, not ``M^2 x 3``); the distances are those of the full matrix, bit for bit."""
    count = len(positions)
    closest = math.inf
    for first in range(0, count - 1, rows):
        block = positions[first : first + rows]
        gaps = np.linalg.norm(block[:, None, :] - positions[None, :, :], axis=-1)
        upper = np.arange(count)[None, :] > np.arange(first, first + len(block))[:, None]
        if upper.any():
            closest = min(closest, float(np.min(gaps[upper])))
    return closest


#: Draws of a box's starts before a class is refused for unsafe starts.
BOX_ATTEMPTS = 20


class BoxGenerator:
    """``count`` aircraft at a given density, starts a spacing apart and safe, random goals."""

    parameters: ClassVar[dict[str, Parameter]] = {
        "count": Parameter(20, _count(1), "aircraft"),
        "density": Parameter(10.0, _positive, "aircraft per km^2"),
        "min_spacing": Parameter(100.0, _length, "smallest horizontal distance between two starts, m"),
        "altitude_span": Parameter(0.0, _spread, "altitudes uniform in +- span/2, m"),
    }

    def check_class(self, encounter) -> None:
        return None

    def reuse_key(self, frame: Scenario) -> tuple:
        """What :meth:`generate` reads of the frame: grid points that agree on it get the same
        aircraft for the same draw (and random state), so :func:`encounter` may reuse them."""
        return (flown_barrier(frame), frame.barrier.d_safe, frame.sensing.range, frame.geofences)

    def generate(self, p: dict[str, Any], frame: Scenario, rng: np.random.Generator):
        size = 1000.0 * math.sqrt(p["count"] / p["density"])
        _check_spacing(p, frame)
        formation = FormationConfig(
            kind="random",
            count=p["count"],
            size=size,
            altitude_span=p["altitude_span"],
            min_spacing=p["min_spacing"],
        )
        aircraft, attempt = _safe_starts(p, frame, lambda: random_traffic(formation, int(rng.integers(2**31))))
        return aircraft, {"size": size, "start_attempts": attempt}


def _check_spacing(p: dict[str, Any], frame: Scenario) -> None:
    if p["min_spacing"] <= frame.barrier.d_safe:
        raise ScenarioError(
            f"min_spacing: expected a spacing above barrier.d_safe = {frame.barrier.d_safe!r} m, "
            f"got {p['min_spacing']!r}"
        )


def _safe_starts(p: dict[str, Any], frame: Scenario, draw) -> tuple[tuple[AircraftConfig, ...], int]:
    """``draw()`` until its starts are safe for the barrier the run flies (D_s inflated by a
    robustness margin raises the spacing that is safe), at most :data:`BOX_ATTEMPTS` times; the
    aircraft and the attempts it took."""
    barrier = flown_barrier(frame)
    for attempt in range(1, BOX_ATTEMPTS + 1):
        aircraft = draw()
        if not unsafe_start_pairs(replace(frame, aircraft=aircraft), barrier):
            return aircraft, attempt
    raise ScenarioError(
        f"min_spacing: expected a spacing at which random starts are safe for the barrier flown (h >= 0 "
        f"with D_s = {barrier.d_safe:g} m, margin included), got {p['min_spacing']!r} (each of "
        f"{BOX_ATTEMPTS} draws had an unsafe pair)"
    )


#: Most keep-out zones of a ``fenced_box`` draw.
MAX_ZONES = 64
#: Draws per zone, and per aircraft, of a ``fenced_box`` before the class is refused.
FENCED_DRAWS = 1024
# Candidates drawn at once for a start or a goal of a ``fenced_box``.
_BATCH = 32


def _share(key, value):
    value = schema.real(key, value)
    if not 0.0 <= value <= 1.0:
        raise ScenarioError(f"{key}: expected a probability in [0, 1], got {value!r}")
    return value


def _zones(key, value):
    return schema.integer(key, value, 0, MAX_ZONES)


def _square(half: float) -> tuple[tuple[float, float], ...]:
    return ((-half, -half), (half, -half), (half, half), (-half, half))


class FencedBoxGenerator:
    """A box with random keep-out zones inside a keep-in operating area (module docstring)."""

    parameters: ClassVar[dict[str, Parameter]] = {
        **BoxGenerator.parameters,  # the box's own, at a lower default density
        "density": Parameter(4.0, _positive, "aircraft per km^2 (the box's side: 1000 sqrt(count / density) m)"),
        "zones": Parameter(3, _zones, "keep-out zones inside the box"),
        "zone_radius_min": Parameter(100.0, _length, "smallest radius of a zone, m"),
        "zone_radius_max": Parameter(250.0, _length, "largest radius of a zone, m"),
        "polygon_share": Parameter(0.5, _share, "probability that a zone is a convex polygon (else a circle)"),
        "zone_gap": Parameter(300.0, _spread, "smallest gap between two zones, m"),
        "area_margin": Parameter(400.0, _spread, "the keep-in square reaches this far beyond the box, m"),
        "goal_clearance": Parameter(200.0, _spread, "smallest distance of a goal outside a zone, m"),
    }

    def check_class(self, encounter) -> None:
        low, high = encounter.law("zone_radius_min"), encounter.law("zone_radius_max")
        if max(low.support()) > min(high.support()):
            raise ScenarioError(
                f"classes.{encounter.name}.zone_radius_max: expected a radius >= zone_radius_min over their "
                f"whole ranges, got {_law_text(high)} and {_law_text(low)}"
            )

    def regions(self, p: dict[str, Any], size: float, rng: np.random.Generator) -> tuple[GeofenceConfig, ...]:
        """The keep-in square and the keep-out zones of one draw (draws the zones from ``rng``)."""
        half = 0.5 * size
        for _ in range(BOX_ATTEMPTS):  # a set of zones that does not fit is drawn again whole
            placed = self._zone_circles(p, half, rng)
            if placed is not None:
                break
        else:
            raise ScenarioError(
                f"zones: expected zones that fit in the {size:.6g} m box {p['zone_gap']!r} m apart, got "
                f"{p['zones']!r} ({BOX_ATTEMPTS} sets of {FENCED_DRAWS} draws a zone failed)"
            )
        fences = [GeofenceConfig("keep_in", polygon=_square(half + p["area_margin"]), name="operating area")]
        for index, (centre, radius) in enumerate(placed):
            name = f"zone {index}"
            if rng.uniform() < p["polygon_share"]:
                vertices = self._polygon(centre, radius, rng)
                fences.append(GeofenceConfig("keep_out", polygon=vertices, name=name))
            else:
                circle = {"center": [float(centre[0]), float(centre[1])], "radius": radius}
                fences.append(GeofenceConfig("keep_out", circle=circle, name=name))
        return tuple(fences)

    @staticmethod
    def _zone_circles(p: dict[str, Any], half: float, rng: np.random.Generator) -> list | None:
        """Centres and radii of the zones, each inside the box and ``zone_gap`` from the others (None:
        a zone found no place in its draws)."""
        placed: list[tuple[np.ndarray, float]] = []
        for _ in range(p["zones"]):
            for _ in range(FENCED_DRAWS):
                radius = float(rng.uniform(p["zone_radius_min"], p["zone_radius_max"]))
                if radius >= half:
                    continue
                centre = rng.uniform(-half + radius, half - radius, 2)
                if all(math.dist(centre, other) >= radius + r + p["zone_gap"] for other, r in placed):
                    placed.append((centre, radius))
                    break
            else:
                return None
        return placed

    @staticmethod
    def _polygon(centre: np.ndarray, radius: float, rng: np.random.Generator) -> tuple[tuple[float, float], ...]:
        """A convex polygon: 3 to 7 vertices on the zone's circle, no gap between two of them
        below 0.3 rad nor above pi (the centre inside)."""
        while True:
            count = int(rng.integers(3, 7, endpoint=True))
            angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, count))
            gaps = np.diff(np.append(angles, angles[0] + 2.0 * math.pi))
            if gaps.min() >= 0.3 and gaps.max() < math.pi:
                return tuple(
                    (float(centre[0] + radius * math.cos(a)), float(centre[1] + radius * math.sin(a))) for a in angles
                )

    def generate(self, p: dict[str, Any], frame: Scenario, rng: np.random.Generator):
        size = 1000.0 * math.sqrt(p["count"] / p["density"])
        _check_spacing(p, frame)
        if frame.barrier.kind != "turn":
            raise ScenarioError(
                f"barrier.kind: expected 'turn' for the fenced_box generator (geofences), got {frame.barrier.kind!r}"
            )
        fences = self.regions(p, size, rng)
        regions = [item.region for item in fences]
        barriers = [GeofenceBarrier(region, frame.vehicle, margin=frame.barrier.margin) for region in regions]
        zones = [region for region in regions if region.kind == "keep_out"]
        aircraft, attempt = _safe_starts(p, frame, lambda: self._aircraft(p, size, barriers, zones, rng))
        derived = {
            "size": size,
            "area_side": size + 2.0 * p["area_margin"],
            "polygons": sum(region.shape == "polygon" for region in zones),
            "start_attempts": attempt,
        }
        return aircraft, derived, fences

    @staticmethod
    def _aircraft(p, size, barriers, zones, rng: np.random.Generator) -> tuple[AircraftConfig, ...]:
        """Starts and goals, one aircraft after the other, each from batches of candidates (the
        first candidate of a batch that passes is taken)."""
        half, count, span = 0.5 * size, p["count"], p["altitude_span"]
        starts = np.empty((count, 4))
        goals = np.empty((count, 3))

        def altitudes() -> np.ndarray:
            return rng.uniform(-0.5 * span, 0.5 * span, _BATCH) if span > 0.0 else np.zeros(_BATCH)

        def first(ok: np.ndarray) -> int | None:
            hits = np.flatnonzero(ok)
            return int(hits[0]) if hits.size else None

        for index in range(count):
            for _ in range(FENCED_DRAWS // _BATCH):
                xy = rng.uniform(-half, half, (_BATCH, 2))
                candidates = np.column_stack([xy, rng.uniform(-math.pi, math.pi, _BATCH), altitudes()])
                ok = np.ones(_BATCH, dtype=bool)
                if index:
                    gaps = np.hypot(xy[:, None, 0] - starts[None, :index, 0], xy[:, None, 1] - starts[None, :index, 1])
                    ok &= gaps.min(axis=1) >= p["min_spacing"]
                for fence in barriers:
                    ok &= fence.value(candidates) >= 0.0
                chosen = first(ok)
                if chosen is not None:
                    starts[index] = candidates[chosen]
                    break
            else:
                raise ScenarioError(
                    f"count: expected aircraft that fit in the {size:.6g} m box outside the zones, got {count!r} "
                    f"(placed {index}, then {FENCED_DRAWS} draws failed)"
                )
            for _ in range(FENCED_DRAWS // _BATCH):
                candidates = np.column_stack([rng.uniform(-half, half, (_BATCH, 2)), altitudes()])
                ok = np.ones(_BATCH, dtype=bool)
                for zone in zones:
                    ok &= zone.clearance(candidates) >= p["goal_clearance"]
                chosen = first(ok)
                if chosen is not None:
                    goals[index] = candidates[chosen]
                    break
            else:
                raise ScenarioError(
                    f"goal_clearance: expected a clearance that leaves room for goals in the box, got "
                    f"{p['goal_clearance']!r} (aircraft {index}: {FENCED_DRAWS} draws failed)"
                )
        return tuple(
            AircraftConfig(
                (float(s[0]), float(s[1]), float(s[3])), float(s[2]), (float(g[0]), float(g[1]), float(g[2]))
            )
            for s, g in zip(starts, goals, strict=True)
        )


@functools.lru_cache(maxsize=32)
def flown_barrier(frame: Scenario):
    """The barrier a grid point's runs fly (its frame resolved), built once per frame: every
    draw of a grid point shares the frame's sections, and the box generator checks each draw's
    starts against it."""
    return build_barrier(resolve(frame))


LAYOUTS = ("crossing", "opposing")
STOP_DUE = "due"


def _layout(key, value):
    if value not in LAYOUTS:
        raise ScenarioError(f"{key}: expected one of {', '.join(map(repr, LAYOUTS))}, got {value!r}")
    return value


def _stop(key, value):
    if value == STOP_DUE:
        return value
    if isinstance(value, str):
        raise ScenarioError(f'{key}: expected a time > 0 (s) or "{STOP_DUE}", got {value!r}')
    return schema.positive(key, value)


class FlowsGenerator:
    """Streams of aircraft entering over time: four crossing or two opposing (module docstring)."""

    parameters: ClassVar[dict[str, Parameter]] = {
        "layout": Parameter("crossing", _layout, "'crossing' (four streams) or 'opposing' (two on one line)"),
        "length": Parameter(4000.0, _length, "length of every stream, origin to destination, m"),
        "rate_per_hour": Parameter(0.0, _nonnegative, "entries per hour and stream (0: use spacing_m)"),
        "spacing_m": Parameter(600.0, _spread, "mean distance between entries at cruise speed, m (0: use the rate)"),
        "poisson": Parameter(False, _flag, "exponential gaps (a Poisson stream) instead of regular ones"),
        "stop_s": Parameter(STOP_DUE, _stop, "time after which no aircraft enters, s, or 'due'"),
        "heading_deg": Parameter(0.0, _angle, "direction of stream 0, deg"),
        "crossing_angle_deg": Parameter(90.0, _angle, "angle between the two lines of 'crossing', deg"),
        "angle_jitter_deg": Parameter(0.0, _nonnegative, "each stream turned about the centre by uniform +- deg"),
        "lateral_offset": Parameter(0.0, _distance, "reverse stream's line moved to the left of its partner's, m"),
        "width": Parameter(0.0, _spread, "origins and destinations uniform on segments this wide, m"),
        "altitude": Parameter(0.0, _distance, "altitude of every stream, m"),
    }

    def check_class(self, encounter) -> None:
        rate, spacing = encounter.law("rate_per_hour"), encounter.law("spacing_m")
        rate_on = [value > 0.0 for value in rate.support()]
        spacing_on = [value > 0.0 for value in spacing.support()]
        if not ((all(rate_on) and not any(spacing_on)) or (all(spacing_on) and not any(rate_on))):
            raise ScenarioError(
                f"classes.{encounter.name}.rate_per_hour: expected exactly one of rate_per_hour and spacing_m "
                f"above 0 (the other 0, over their whole ranges), got {_law_text(rate)} and {_law_text(spacing)}"
            )

    def flows(self, p: dict[str, Any], frame: Scenario, rng: np.random.Generator) -> tuple[FlowConfig, ...]:
        """The streams of one draw (draws the angle jitter from ``rng``, one value per stream)."""
        psi = math.radians(p["heading_deg"])
        if p["layout"] == "crossing":
            chi = math.radians(p["crossing_angle_deg"])
            directions = [psi, psi + math.pi, psi + chi, psi + chi + math.pi]
        else:
            directions = [psi, psi + math.pi]
        jitter = rng.uniform(-1.0, 1.0, len(directions)) * math.radians(p["angle_jitter_deg"])
        half, z = 0.5 * p["length"], p["altitude"]
        stop = self.stop_time(p, frame)
        rate = {"rate_per_hour": p["rate_per_hour"]} if p["rate_per_hour"] > 0.0 else {"spacing_m": p["spacing_m"]}
        streams = []
        for k, nominal in enumerate(directions):
            angle = nominal + float(jitter[k])
            along = np.array([math.cos(angle), math.sin(angle)])
            left = np.array([-along[1], along[0]])
            # the reverse stream (odd k) sits to the left of its partner (even k), whose left is its right
            partner = nominal - math.pi if k % 2 else nominal
            shift = p["lateral_offset"] * np.array([-math.sin(partner), math.cos(partner)]) if k % 2 else np.zeros(2)
            # FlowConfig takes one point [x, y, z] or a segment of two (its stored form, a tuple of one
            # point, is not accepted back), so the list holds either spelling.
            ends: list[Any] = []
            for centre in (shift - half * along, shift + half * along):
                if p["width"] > 0.0:
                    ends.append(tuple(_point3(centre + sign * 0.5 * p["width"] * left, z) for sign in (-1.0, 1.0)))
                else:
                    ends.append(_point3(centre, z))
            streams.append(FlowConfig(origin=ends[0], destination=ends[1], poisson=p["poisson"], stop_s=stop, **rate))
        return tuple(streams)

    @staticmethod
    def stop_time(p: dict[str, Any], frame: Scenario) -> float:
        """``stop_s``, or for ``"due"`` the last entry whose deadline falls within the run."""
        duration = frame.sim.duration
        if p["stop_s"] != STOP_DUE:
            return min(float(p["stop_s"]), duration)
        longest = math.hypot(p["length"], p["width"])  # origin and destination at opposite ends of their segments
        direct = max(0.0, longest - frame.mission.arrival_radius) / cruise_speed(frame)
        stop = duration - (ON_TIME_FACTOR * direct + ON_TIME_SLACK_S)
        if stop <= 0.0:
            raise ScenarioError(
                f'stop_s: expected a run long enough for an entry to be due with stop_s = "{STOP_DUE}" '
                f"(sim.duration > {ON_TIME_FACTOR} x {direct:.4g} s direct flight + {ON_TIME_SLACK_S:g} s), "
                f"got sim.duration = {duration!r}"
            )
        return stop

    def generate(self, p: dict[str, Any], frame: Scenario, rng: np.random.Generator):
        speed = cruise_speed(frame)
        gap = 3600.0 / p["rate_per_hour"] if p["rate_per_hour"] > 0.0 else p["spacing_m"] / speed
        streams_count = 4 if p["layout"] == "crossing" else 2
        expected = streams_count * (self.stop_time(p, frame) / gap + 1.0) if gap > 0.0 else math.inf
        if not expected <= MAX_JOB_AIRCRAFT:  # before anything is expanded (or a Poisson stream drawn)
            key = "rate_per_hour" if p["rate_per_hour"] > 0.0 else "spacing_m"
            raise ScenarioError(
                f"{key}: expected at most {MAX_JOB_AIRCRAFT} entries in a draw, got about {expected:.3g} "
                f"({streams_count} streams, a mean gap of {gap:.3g} s)"
            )
        streams = self.flows(p, frame, rng)
        aircraft = expand_flows(streams, frame.sim.duration, speed, int(rng.integers(2**31)))
        if not aircraft:
            raise ScenarioError(f"stop_s: expected a time after which aircraft still enter, got {p['stop_s']!r}")
        derived = {
            "streams": len(streams),
            "entries": len(aircraft),
            "mean_gap_s": gap,
            "rate_per_hour_per_stream": 3600.0 / gap,
            "stop_time_s": streams[0].stop_s,
        }
        return aircraft, derived


def _point3(xy: np.ndarray, z: float) -> tuple[float, float, float]:
    return (float(xy[0]), float(xy[1]), float(z))


def _law_text(law) -> str:
    return repr(law.to_data())


#: The campaign generators by name (a new one is a class with ``parameters``, ``check_class``,
#: ``generate`` and an entry here).
GENERATORS: dict[str, PairGenerator | CircleGenerator | BoxGenerator | FencedBoxGenerator | FlowsGenerator] = {
    "pair": PairGenerator(),
    "circle": CircleGenerator(),
    "box": BoxGenerator(),
    "fenced_box": FencedBoxGenerator(),
    "flows": FlowsGenerator(),
}


def _generate(generator, name: str, parameters: dict[str, Any], frame: Scenario, rng, memo: dict | None):
    """``generator.generate``, or its earlier result for the same draw, random state and reuse key
    (the random generator is left where generating would leave it)."""
    reuse = getattr(generator, "reuse_key", None)
    if memo is None or reuse is None:
        return generator.generate(parameters, frame, rng)
    key = (name, repr(sorted(parameters.items())), repr(rng.bit_generator.state), reuse(frame))
    if key not in memo:
        result = generator.generate(parameters, frame, rng)
        memo[key] = (result, rng.bit_generator.state)
        return result
    result, state = memo[key]
    rng.bit_generator.state = state
    return (result[0], dict(result[1]), *result[2:])


def parameter_table(name: Any, key: str = "generator") -> dict[str, Parameter]:
    """The parameters of a generator, in its order.

    Raises
    ------
    ScenarioError
        Unknown generator.
    """
    if not isinstance(name, str) or name not in GENERATORS:
        raise ScenarioError(f"{key}: expected one of {', '.join(map(repr, GENERATORS))}, got {name!r}")
    return GENERATORS[name].parameters


def encounter(
    spec, encounter_class, point, draw: int, frame: Scenario | None = None, memo: dict | None = None
) -> tuple[Scenario, dict[str, Any]]:
    """The scenario of one draw of a class at a grid point, and the parameters drawn.

    Parameters
    ----------
    spec : safewing.campaign.spec.CampaignSpec
    encounter_class : safewing.campaign.spec.EncounterClass
    point : tuple of (str, value)
        A grid point of ``spec``.
    draw : int
        >= 0.
    frame : Scenario, optional
        ``spec.frame(point)`` when already built (it does not depend on the draw).
    memo : dict, optional
        Generated aircraft kept between calls (one dict per campaign expansion): a generator
        with a ``reuse_key`` (the box: thousands of safe-start checks) draws a given draw once
        for the grid points that agree on what it reads of the frame. The aircraft are the
        same objects, equal to what drawing again gives.

    Returns
    -------
    scenario : Scenario
        Named ``"{campaign}.{class}.{draw}"``, seeded with :func:`draw_seed`.
    parameters : dict
        The drawn parameters and what the generator derived from them (JSON-ready).

    Raises
    ------
    ScenarioError
        The draw cannot be built (``classes.NAME draw K: ...``).
    """
    frame = spec.frame(point) if frame is None else frame
    rng = draw_rng(spec.seed, encounter_class.name, draw)
    parameters = encounter_class.draw_parameters(rng)
    generator = GENERATORS[encounter_class.generator]
    try:
        built = _generate(generator, encounter_class.generator, parameters, frame, rng, memo)
        aircraft, derived = built[0], built[1]
        # a generator that places regions gives them third (fenced_box); the others leave the frame's
        fences = {"geofences": built[2]} if len(built) > 2 else {}
        sim = replace(frame.sim, seed=draw_seed(spec.seed, encounter_class.name, draw))
        scenario = replace(
            frame, name=f"{spec.name}.{encounter_class.name}.{draw}", aircraft=aircraft, sim=sim, **fences
        )
    except ScenarioError as exc:
        raise ScenarioError(f"classes.{encounter_class.name} draw {draw}: {exc}") from None
    return scenario, {**parameters, **derived}
