r"""Aircraft generators: a converging circle and random traffic in a box.

Both are pure functions of a :class:`~safewing.scenarios.schema.FormationConfig` and a seed, and
return a tuple of :class:`~safewing.scenarios.schema.AircraftConfig`.

Circle (the authors' mission ``barrier_certs_sensing.xml``): aircraft ``k`` of ``N`` sits at
angle ``phi_k = pi + 2 pi k / N`` on the circle of radius ``R`` about ``center``, so aircraft 0
is at ``center + (-R, 0)``; its heading points at the centre, ``theta_k = 2 pi k / N``, plus
``heading_offset`` plus a Gaussian perturbation of std-dev ``heading_noise`` drawn from
``numpy.random.default_rng(seed)`` (nothing is drawn when the noise is 0); its goal is the
antipode ``2 center - p_k`` at the same altitude.

Random traffic: start positions uniform in the square of side ``size`` centred on the origin,
drawn one at a time and rejected until every pair is at least ``min_spacing`` apart in the
plane (at most ``MAX_DRAWS_PER_AIRCRAFT`` draws per aircraft); then altitudes uniform in
``[-span/2, span/2]`` (all 0 when the span is 0), headings uniform in ``[-pi, pi)`` and goals
uniform in the box (same altitude law), all from one ``default_rng(seed)`` in that order.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from ..errors import ScenarioError
from .schema import MAX_FLOW_AIRCRAFT, AircraftConfig, FlowConfig, FormationConfig

__all__ = ["MAX_DRAWS_PER_AIRCRAFT", "circle_formation", "expand_flows", "expand_formation", "random_traffic"]

_FLOW_STREAM = 0xF10  # the flows' random stream: SeedSequence([seed, flow index, this])

#: Rejection budget of :func:`random_traffic`, draws per aircraft.
MAX_DRAWS_PER_AIRCRAFT = 2000


def expand_formation(formation: FormationConfig, seed: int) -> tuple[AircraftConfig, ...]:
    """The aircraft of ``formation`` (dispatch on its kind).

    Parameters
    ----------
    formation : FormationConfig
    seed : int
        Seeds the heading noise (circle) or the positions and goals (random).

    Returns
    -------
    tuple of AircraftConfig
    """
    if formation.kind == "circle":
        return circle_formation(formation, seed)
    return random_traffic(formation, seed)


def circle_formation(formation: FormationConfig, seed: int) -> tuple[AircraftConfig, ...]:
    """Aircraft on a circle, each heading for the centre and bound for its antipode.

    Parameters
    ----------
    formation : FormationConfig
        ``kind = "circle"``.
    seed : int
        Seed of the heading noise (unused when ``heading_noise == 0``).

    Returns
    -------
    tuple of AircraftConfig, length ``formation.count``
    """
    if formation.kind != "circle":
        raise ScenarioError(f"formation.kind: expected 'circle', got {formation.kind!r}")
    count, radius = formation.count, cast(float, formation.radius)  # validated for kind 'circle'
    cx, cy = formation.center
    angles = 2.0 * math.pi * np.arange(count) / count  # theta_k; the position angle is pi + theta_k
    noise = np.zeros(count)
    if formation.heading_noise > 0.0:
        noise = np.random.default_rng(seed).normal(0.0, formation.heading_noise, count)
    aircraft = []
    for k in range(count):
        # center + R (cos, sin)(pi + theta) == center - R (cos, sin)(theta), exact for k = 0.
        dx, dy = radius * math.cos(angles[k]), radius * math.sin(angles[k])
        aircraft.append(
            AircraftConfig(
                position=(cx - dx, cy - dy, formation.altitude),
                heading=float(angles[k] + formation.heading_offset + noise[k]),
                goal=(cx + dx, cy + dy, formation.altitude),
            )
        )
    return tuple(aircraft)


def random_traffic(formation: FormationConfig, seed: int) -> tuple[AircraftConfig, ...]:
    """Random traffic in a square box with a minimum initial spacing.

    Parameters
    ----------
    formation : FormationConfig
        ``kind = "random"``.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    tuple of AircraftConfig, length ``formation.count``

    Raises
    ------
    ScenarioError
        ``formation.min_spacing`` when an aircraft cannot be placed within the draw budget.
    """
    if formation.kind != "random":
        raise ScenarioError(f"formation.kind: expected 'random', got {formation.kind!r}")
    rng = np.random.default_rng(seed)
    count = formation.count
    half, spacing = 0.5 * cast(float, formation.size), cast(float, formation.min_spacing)  # validated for 'random'
    placed = np.empty((count, 2))
    for index in range(count):
        for _ in range(MAX_DRAWS_PER_AIRCRAFT):
            candidate = rng.uniform(-half, half, 2)
            if index == 0 or np.min(np.hypot(*(placed[:index] - candidate).T)) >= spacing:
                placed[index] = candidate
                break
        else:
            raise ScenarioError(
                f"formation.min_spacing: expected a spacing that lets {count} aircraft fit in a "
                f"{formation.size!r} m box, got {spacing!r} (placed {index} aircraft, then "
                f"{MAX_DRAWS_PER_AIRCRAFT} draws failed)"
            )
    span = formation.altitude_span

    def altitudes() -> np.ndarray:
        return rng.uniform(-0.5 * span, 0.5 * span, count) if span > 0.0 else np.zeros(count)

    start_altitude = altitudes()
    headings = rng.uniform(-math.pi, math.pi, count)
    goal_xy = rng.uniform(-half, half, (count, 2))
    goal_altitude = altitudes()
    return tuple(
        AircraftConfig(
            position=(float(placed[i, 0]), float(placed[i, 1]), float(start_altitude[i])),
            heading=float(headings[i]),
            goal=(float(goal_xy[i, 0]), float(goal_xy[i, 1]), float(goal_altitude[i])),
        )
        for i in range(count)
    )


def expand_flows(
    flows: tuple[FlowConfig, ...], duration: float, cruise_speed: float, seed: int
) -> tuple[AircraftConfig, ...]:
    """The aircraft of traffic flows, each with the time it wants to enter (``spawn_time``).

    Flow ``f`` enters aircraft at ``start_s``, ``start_s + g``, ... while the time is below
    ``stop_s`` (default ``duration``), with gaps ``g = 3600 / rate_per_hour`` or ``spacing_m /
    cruise_speed`` (exponential with that mean when ``poisson``). A start (goal) on a segment is
    uniform along it. Each aircraft heads for its goal. Draws come from
    ``default_rng(SeedSequence([seed, f, 0xF10]))`` in the order gaps, starts, goals. A flow
    that would enter more than :data:`~safewing.scenarios.schema.MAX_FLOW_AIRCRAFT` aircraft is
    refused (a ``ScenarioError`` naming ``flow[f]``, the count and the limit), never cut.

    Parameters
    ----------
    flows : tuple of FlowConfig
    duration : float
        The run's duration, s.
    cruise_speed : float
        m/s, for ``spacing_m``.
    seed : int
    """
    aircraft: list[AircraftConfig] = []
    for f, flow in enumerate(flows):
        rng = np.random.default_rng(np.random.SeedSequence([seed, f, _FLOW_STREAM]))
        gap = (
            3600.0 / flow.rate_per_hour
            if flow.rate_per_hour is not None
            else cast(float, flow.spacing_m) / cruise_speed
        )
        stop = duration if flow.stop_s is None else min(flow.stop_s, duration)
        if not flow.poisson and stop > flow.start_s and (stop - flow.start_s) > (MAX_FLOW_AIRCRAFT + 1) * gap:
            # A regular stream's count is known before drawing anything (compared as a product:
            # the quotient may overflow for a gap like 1e-300 s).
            wanted = math.ceil((stop - flow.start_s) / gap) if (stop - flow.start_s) / gap < 1e18 else None
            raise ScenarioError(
                f"flow[{f}]: expected at most {MAX_FLOW_AIRCRAFT} aircraft per flow, got "
                f"{'more than 1e18' if wanted is None else wanted} (one every {gap:.6g} s from "
                f"{flow.start_s:g} s to {stop:g} s)"
            )
        times: list[float] = []
        t = flow.start_s
        while t < stop:
            if len(times) == MAX_FLOW_AIRCRAFT:
                raise ScenarioError(
                    f"flow[{f}]: expected at most {MAX_FLOW_AIRCRAFT} aircraft per flow, got more (a Poisson "
                    f"stream with a mean gap of {gap:.6g} s from {flow.start_s:g} s to {stop:g} s)"
                )
            times.append(t)
            t += rng.exponential(gap) if flow.poisson else gap
        starts = _along(flow.origin, rng, len(times))
        goals = _along(flow.destination, rng, len(times))
        for when, start, goal in zip(times, starts, goals, strict=True):
            heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
            aircraft.append(
                AircraftConfig(position=tuple(start), heading=heading, goal=tuple(goal), spawn_time=float(when))
            )
    return tuple(aircraft)


def _along(points, rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` points: the one point, or uniform along the segment."""
    first = np.asarray(points[0], dtype=float)
    if len(points) == 1:
        return np.repeat(first[None, :], count, axis=0)
    second = np.asarray(points[1], dtype=float)
    u = rng.random(count)[:, None]
    return first + u * (second - first)
