r"""Geofences: static regions (keep-out zones, the keep-in area, altitude bounds) and their barriers.

A :class:`Region` is a keep-out zone or the keep-in operating area: a circle or a convex polygon
in the horizontal plane (or no shape: altitude bounds only, keep-in), with an optional floor and
ceiling, metres. :meth:`Region.clearance` is its signed distance (positive where an aircraft
may be), the quantity the metrics measure.

:class:`GeofenceBarrier` is the barrier of one region for the fixed-wing model
``x = [px, py, theta, pz]``, ``u = [v, omega, zeta]``, built from THE SAME evading manoeuvre as
the pair barrier :class:`~safewing.barriers.turn.TurnBarrier`: speed ``v_e``, turn rate
``omega_e`` (signed radius ``r = v_e / omega_e``), level flight. Under it the aircraft flies the
fixed circle of radius ``rho = |r|`` about

.. math::  c(x) = (p_x - r \sin\theta,\; p_y + r \cos\theta),

so every piece below is constant along the manoeuvre (docs/math.md, "Geofences"):

- keep-in convex polygon ``K`` with inward edge normals ``n_k`` through vertices ``a_k``: the
  circle stays in ``K`` iff ``n_k . (c - a_k) >= rho`` for every edge: one row per edge,
  ``h_k = n_k . (c - a_k) - rho - b``; a keep-in circle (centre ``o``, radius ``R``):
  ``h = R - |c - o| - rho - b``;
- keep-out circle: the flown circle misses the disc iff the disc lies outside or inside it:
  ``h = | |c - o| - rho | - R - b``; keep-out convex polygon ``O``:
  ``h = dist(c, O) - rho - b`` (the "circle encloses O" branch is left out for polygons: a
  conservative barrier, ``h`` lower than the exact one only where the circle encloses ``O``);
- altitude (``zeta = 0`` under the manoeuvre): keep-in ``pz - floor - b`` and
  ``ceiling - pz - b`` (one row each); a keep-out volume with a floor and a top is the max of
  its planar piece, ``pz - top - b`` and ``floor - pz - b`` (one row; the active piece's
  gradient, nonsmooth barrier theory: a max of barriers is a barrier).

``b`` is the robustness buffer ``buffer_m``. The numerical oracle :func:`geofence_reference`
flies the manoeuvre over a full circle and takes the smallest clearance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _validate
from ..dynamics import FixedWingLimits, step
from ..errors import ParameterError
from .base import evading_speed

__all__ = ["REGION_KINDS", "GeofenceBarrier", "Region", "geofence_reference"]

#: The kinds of region.
REGION_KINDS = ("keep_out", "keep_in")
# Largest coordinate, m (as the scenario schema's).
_LENGTH_MAX = _validate.LENGTH_MAX
# Floor under a distance in a gradient, m.
_TINY = 1e-12


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _segments_cross(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> bool:
    """Whether two closed segments share a point (collinear overlaps included)."""
    d1, d2 = _cross(q1, q2, p1), _cross(q1, q2, p2)
    d3, d4 = _cross(p1, p2, q1), _cross(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0)) and d1 != 0 and d2 != 0 and ((d3 > 0) != (d4 > 0)) and d3 != 0 and d4 != 0:
        return True

    def on(a: np.ndarray, b: np.ndarray, point: np.ndarray, d: float) -> bool:
        return (
            d == 0 and min(a[0], b[0]) <= point[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= point[1] <= max(a[1], b[1])
        )

    return on(q1, q2, p1, d1) or on(q1, q2, p2, d2) or on(p1, p2, q1, d3) or on(p1, p2, q2, d4)


def _polygon(name: str, value) -> np.ndarray:
    """A validated simple convex polygon, counter-clockwise, shape (V, 2)."""
    try:
        vertices = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a list of [x, y] vertices, got {value!r}") from None
    if vertices.ndim != 2 or vertices.shape[1] != 2 or vertices.shape[0] < 3:
        raise ParameterError(f"{name}: expected at least 3 vertices [x, y], got {value!r}")
    if not np.all(np.isfinite(vertices)) or np.any(np.abs(vertices) > _LENGTH_MAX):
        raise ParameterError(f"{name}: expected finite vertices within +-{_LENGTH_MAX:g} m, got {vertices.tolist()!r}")
    count = len(vertices)
    twice_area = sum(_cross(np.zeros(2), vertices[k], vertices[(k + 1) % count]) for k in range(count))
    if twice_area == 0.0:
        raise ParameterError(f"{name}: expected a polygon with a positive area, got {vertices.tolist()!r}")
    if twice_area < 0.0:
        vertices = vertices[::-1].copy()  # normalise to counter-clockwise
    for k in range(count):
        for m in range(k + 1, count):
            if m == k + 1 or (k == 0 and m == count - 1):
                continue  # neighbouring edges share a vertex
            if _segments_cross(vertices[k], vertices[(k + 1) % count], vertices[m], vertices[(m + 1) % count]):
                raise ParameterError(
                    f"{name}: expected a simple polygon (edges {k} and {m} cross), got {vertices.tolist()!r}"
                )
    for k in range(count):
        turn = _cross(vertices[k - 1], vertices[k], vertices[(k + 1) % count])
        if turn <= 0.0:
            raise ParameterError(
                f"{name}: expected a convex polygon without repeated or collinear vertices (vertex {k} is "
                f"not a left turn; split a non-convex keep-out zone into convex ones), got {vertices.tolist()!r}"
            )
    return vertices


@dataclass(frozen=True)
class Region:
    """A static region: a keep-out zone or the keep-in operating area, metres.

    Parameters
    ----------
    kind : {"keep_out", "keep_in"}
        Aircraft must stay out of a keep-out zone, inside the keep-in area.
    center : tuple of float or None
        Centre ``(x, y)`` of a circle, m (with ``radius``).
    radius : float or None
        Radius of a circle, m (> 0).
    polygon : tuple of tuple of float or None
        Vertices of a simple convex polygon, m (at least 3; stored counter-clockwise).
    floor, ceiling : float or None
        Altitude bounds, m: a keep-in area's lowest and highest allowed altitude; a keep-out
        volume's bottom and top (not set: unbounded).
    name : str
        A label for reports.

    A region has at most one shape; a keep-out zone needs one, a keep-in area without one is
    altitude bounds only (it then needs a floor or a ceiling).
    """

    kind: str
    center: tuple[float, float] | None = None
    radius: float | None = None
    polygon: tuple[tuple[float, float], ...] | None = None
    floor: float | None = None
    ceiling: float | None = None
    name: str = ""
    vertices: np.ndarray = field(init=False, repr=False, compare=False)
    _edge_arrays: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in REGION_KINDS:
            raise ParameterError(f"kind: expected one of 'keep_out', 'keep_in', got {self.kind!r}")
        if not isinstance(self.name, str):
            raise ParameterError(f"name: expected a string, got {self.name!r}")
        circle = self.center is not None or self.radius is not None
        if circle and self.polygon is not None:
            raise ParameterError(f"polygon: expected either a circle or a polygon, got both ({self.polygon!r})")
        if circle:
            if self.center is None or self.radius is None:
                raise ParameterError(
                    f"center: expected a circle with both a center and a radius, got {self.center!r}, {self.radius!r}"
                )
            center = np.asarray(self.center, dtype=float) if _is_pair(self.center) else None
            if center is None or not np.all(np.isfinite(center)) or np.any(np.abs(center) > _LENGTH_MAX):
                raise ParameterError(f"center: expected [x, y] within +-{_LENGTH_MAX:g} m, got {self.center!r}")
            object.__setattr__(self, "center", (float(center[0]), float(center[1])))
            radius = _validate.at_most("radius", _validate.positive("radius", self.radius), _LENGTH_MAX, "m")
            object.__setattr__(self, "radius", radius)
            object.__setattr__(self, "vertices", np.empty((0, 2)))
        elif self.polygon is not None:
            vertices = _polygon("polygon", self.polygon)
            vertices.setflags(write=False)
            object.__setattr__(self, "vertices", vertices)
            object.__setattr__(self, "polygon", tuple((float(x), float(y)) for x, y in vertices))
        else:
            object.__setattr__(self, "vertices", np.empty((0, 2)))
        start = self.vertices
        end = np.roll(start, -1, axis=0)
        direction = end - start
        lengths = np.hypot(direction[:, 0], direction[:, 1])
        normals = np.stack([-direction[:, 1], direction[:, 0]], axis=1) / np.maximum(lengths, _TINY)[:, None]
        offsets = np.einsum("vk,vk->v", start, normals)
        squared = np.sum(direction**2, axis=1)
        for array in (end, direction, normals, offsets, squared):
            array.setflags(write=False)
        object.__setattr__(self, "_edge_arrays", (start, end, normals, offsets, direction, squared))
        for key in ("floor", "ceiling"):
            value = getattr(self, key)
            if value is not None:
                number = _validate.finite(key, value)
                if abs(number) > _LENGTH_MAX:
                    raise ParameterError(f"{key}: expected an altitude within +-{_LENGTH_MAX:g} m, got {value!r}")
                object.__setattr__(self, key, number)
        if self.floor is not None and self.ceiling is not None and not self.floor < self.ceiling:
            raise ParameterError(f"ceiling: expected an altitude above floor = {self.floor!r} m, got {self.ceiling!r}")
        if self.shape is None:
            if self.kind == "keep_out":
                raise ParameterError("circle: expected a circle or a polygon for a keep_out region, got neither")
            if self.floor is None and self.ceiling is None:
                raise ParameterError(
                    "floor: expected a shape (circle or polygon) or altitude bounds for a keep_in region, got neither"
                )

    @property
    def shape(self) -> str | None:
        """``"circle"``, ``"polygon"`` or None (altitude bounds only)."""
        if self.radius is not None:
            return "circle"
        return "polygon" if self.polygon is not None else None

    @property
    def label(self) -> str:
        """The name, or a description when it has none."""
        return self.name or f"{self.kind} {self.shape or 'altitude bounds'}"

    # ------------------------------------------------------------------ planar geometry

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A polygon's edges: start and end vertices (V, 2) and unit inward normals (V, 2)."""
        start, end, normals = self._edge_arrays[:3]
        return start, end, normals

    def inward_distances(self, points: np.ndarray) -> np.ndarray:
        """A polygon's ``n_k . (p - a_k)`` for every edge ``k`` (positive on the inner side), (..., V), m."""
        normals, offsets = self._edge_arrays[2], self._edge_arrays[3]
        # Two products and a sum per edge, not a matrix product (BLAS may fuse them): the
        # compiled engine (safewing.engine.fence_kernel) computes exactly these operations.
        return (points[..., 0:1] * normals[:, 0] + points[..., 1:2] * normals[:, 1]) - offsets

    def planar_signed_distance(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance to the shape's boundary (positive inside) and its gradient, m.

        Parameters
        ----------
        points : array_like (..., 2)

        Returns
        -------
        sd : ndarray (...)
            ``+inf`` for a region without a shape.
        grad : ndarray (..., 2)
            Gradient of ``sd`` (the active piece's where two meet).
        """
        points = np.asarray(points, dtype=float)
        shape = self.shape
        if shape is None:
            return np.full(points.shape[:-1], np.inf), np.zeros(points.shape)
        if shape == "circle":
            offset = points - np.asarray(self.center)
            distance = np.hypot(offset[..., 0], offset[..., 1])
            radius = self.radius
            assert radius is not None
            grad = -offset / np.maximum(distance, _TINY)[..., None]
            return radius - distance, grad
        start, _, normals, _, direction, squared = self._edge_arrays
        rel = points[..., None, :] - start  # (..., V, 2)
        inward = self.inward_distances(points)
        which = np.argmin(inward, axis=-1)
        inner = np.take_along_axis(inward, which[..., None], axis=-1)[..., 0]
        t = np.clip((rel[..., 0] * direction[:, 0] + rel[..., 1] * direction[:, 1]) / squared, 0.0, 1.0)
        nearest = start + t[..., None] * direction  # (..., V, 2)
        gap = points[..., None, :] - nearest
        distances = np.hypot(gap[..., 0], gap[..., 1])
        closest = np.argmin(distances, axis=-1)
        outer = np.take_along_axis(distances, closest[..., None], axis=-1)[..., 0]
        outer_gap = np.take_along_axis(gap, closest[..., None, None], axis=-2)[..., 0, :]
        inside = inner >= 0.0
        sd = np.where(inside, inner, -outer)
        grad = np.where(inside[..., None], normals[which], -outer_gap / np.maximum(outer, _TINY)[..., None])
        return sd, grad

    def clearance(self, points) -> np.ndarray:
        """Signed clearance of points ``(x, y, z)``, m: positive where an aircraft may be.

        Keep-out: ``max(-sd(p), z - ceiling, floor - z)`` (the distance to the nearer face the
        point is outside of; the penetration depth, negated, inside). Keep-in:
        ``min(sd(p), z - floor, ceiling - z)``. Zero on the boundary; a violation is < 0.

        Parameters
        ----------
        points : array_like (..., 3)
        """
        points = np.asarray(points, dtype=float)
        sd, _ = self.planar_signed_distance(points[..., :2])
        z = points[..., 2]
        low = z - self.floor if self.floor is not None else np.full(z.shape, np.inf)
        high = self.ceiling - z if self.ceiling is not None else np.full(z.shape, np.inf)
        if self.kind == "keep_in":
            return np.minimum(sd, np.minimum(low, high))
        return np.maximum(-sd, np.maximum(-low, -high))

    def contains(self, points) -> np.ndarray:
        """Whether points ``(x, y, z)`` (..., 3) lie strictly inside the region's volume."""
        points = np.asarray(points, dtype=float)
        clearance = self.clearance(points)
        return clearance > 0.0 if self.kind == "keep_in" else clearance < 0.0

    def violates(self, points) -> np.ndarray:
        """Whether points ``(x, y, z)`` (..., 3) break the region (inside a keep-out, outside the keep-in)."""
        return self.clearance(points) < 0.0

    def largest_inscribed_radius(self) -> float:
        """The radius of the largest circle inside the shape, m (``inf`` without a shape).

        A circle's own radius; for a convex polygon the linear programme
        ``max t: n_k . (c - a_k) >= t`` solved exactly over the candidate centres (the
        optimum of a 3-variable LP sits where three edge constraints are tight).
        """
        shape = self.shape
        if shape is None:
            return math.inf
        if shape == "circle":
            assert self.radius is not None
            return float(self.radius)
        start, _, normals = self.edges()
        offsets = np.einsum("vk,vk->v", start, normals)  # n . c - t >= n . a
        best = 0.0
        count = len(start)
        for i in range(count):
            for j in range(i + 1, count):
                for k in range(j + 1, count):
                    rows = np.array([[*normals[m], -1.0] for m in (i, j, k)])
                    if abs(np.linalg.det(rows)) < 1e-12:
                        continue
                    solution = np.linalg.solve(rows, offsets[[i, j, k]])
                    centre, t = solution[:2], solution[2]
                    if t > best and np.all(normals @ centre - offsets >= t - 1e-9 * max(1.0, abs(t))):
                        best = float(t)
        return best


def _is_pair(value) -> bool:
    try:
        return len(value) == 2 and all(_validate.is_finite_number(item) for item in value)
    except TypeError:
        return False


@dataclass(frozen=True)
class GeofenceBarrier:
    """The barrier of one static :class:`Region` for the evading turn of the pair barrier.

    Parameters
    ----------
    region : Region
    limits : FixedWingLimits
        Actuator limits; the evading manoeuvre is built from them as TurnBarrier's.
    margin : float
        ``m`` in ``v_e = v_min + m (v_max - v_min)``, ``omega_e = (1 - m) omega_max``; in [0, 1).
    direction : int
        +1: the evading turn is to the left (the pair barrier's default), -1: to the right.
        Must match the pair barrier's so that one manoeuvre serves every row.
    buffer_m : float
        Robustness buffer, m (>= 0), subtracted from every piece.

    ``value_and_grad`` returns one column per row of the region (:attr:`row_count`): a
    keep-in polygon one per edge, a keep-in circle one, plus one per altitude bound; a keep-out
    zone one. The region's barrier is the smallest column.
    """

    region: Region
    limits: FixedWingLimits
    margin: float = 0.1
    direction: int = 1
    buffer_m: float = 0.0
    speed: float = field(init=False)
    turn_rate: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ParameterError(f"region: expected a Region, got {type(self.region).__name__}")
        if not isinstance(self.limits, FixedWingLimits):
            raise ParameterError(f"limits: expected FixedWingLimits, got {type(self.limits).__name__}")
        margin = _validate.finite("margin", self.margin)
        if not 0.0 <= margin < 1.0:
            raise ParameterError(f"margin: expected a number in [0, 1), got {margin!r}")
        object.__setattr__(self, "margin", margin)
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise ParameterError(f"direction: expected +1 (left turn) or -1 (right turn), got {self.direction!r}")
        object.__setattr__(self, "buffer_m", _validate.nonnegative("buffer_m", self.buffer_m))
        speed = evading_speed(self.limits, margin)
        if speed <= 0.0:
            raise ParameterError(
                f"margin: expected an evading speed > 0 (v_min + margin (v_max - v_min)), got {speed!r}"
            )
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "turn_rate", self.direction * (1.0 - margin) * self.limits.omega_max)

    @property
    def radius(self) -> float:
        """Signed radius ``r = v_e / omega_e`` of the evading circle, m (negative: right turn)."""
        return self.speed / self.turn_rate

    @property
    def row_count(self) -> int:
        """How many rows (columns of :meth:`value_and_grad`) the region gives each aircraft."""
        region = self.region
        if region.kind == "keep_out":
            return 1
        planar = {"circle": 1, "polygon": len(region.vertices), None: 0}[region.shape]
        return planar + (region.floor is not None) + (region.ceiling is not None)

    def evading_inputs(self, states) -> np.ndarray:
        """``[v_e, omega_e, 0]`` for each state, shape (..., 3)."""
        shape = np.shape(states)[:-1]
        return np.broadcast_to(np.array([self.speed, self.turn_rate, 0.0]), shape + (3,))

    def circle_centres(self, states) -> np.ndarray:
        """Centres ``c(x)`` of the evading circles, shape (..., 2), m."""
        states = np.asarray(states, dtype=float)
        r = self.radius
        theta = states[..., 2]
        return np.stack([states[..., 0] - r * np.sin(theta), states[..., 1] + r * np.cos(theta)], axis=-1)

    def value(self, states) -> np.ndarray:
        """The region's barrier ``min`` over its rows, shape (...), m."""
        return np.min(self.value_and_grad(states)[0], axis=-1)

    def value_and_grad(self, states) -> tuple[np.ndarray, np.ndarray]:
        """Row values and gradients.

        Parameters
        ----------
        states : array_like (..., 4)
            ``[px, py, theta, pz]``.

        Returns
        -------
        h : ndarray (..., K)
            Metres, ``K =`` :attr:`row_count`.
        grad : ndarray (..., K, 4)
            ``dh/dx`` (the active piece's for a max composition).
        """
        states = _validate.state_array("states", states, 4)
        return self.value_and_grad_unchecked(states)

    def value_and_grad_unchecked(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`value_and_grad` without validation (a float array (..., 4))."""
        h, grad, _ = self.evaluate(states)
        return h, grad

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(h, grad, centres)``: :meth:`value_and_grad_unchecked` and the circle centres (..., 2)."""
        region, r, rho, b = self.region, self.radius, abs(self.radius), self.buffer_m
        theta = states[..., 2]
        cos, sin = np.cos(theta), np.sin(theta)
        centres = np.stack([states[..., 0] - r * sin, states[..., 1] + r * cos], axis=-1)
        z = states[..., 3]
        batch = states.shape[:-1]
        values: list[np.ndarray] = []
        grads: list[np.ndarray] = []  # each (..., k, 4)

        def planar(value: np.ndarray, grad_x: np.ndarray, grad_y: np.ndarray) -> None:
            # value, grad_x, grad_y: (..., k); dc/dtheta = -r (cos, sin)
            grad = np.zeros(value.shape + (4,))
            grad[..., 0] = grad_x
            grad[..., 1] = grad_y
            grad[..., 2] = -r * (grad_x * cos[..., None] + grad_y * sin[..., None])
            values.append(value)
            grads.append(grad)

        def altitude(value: np.ndarray, sign: float) -> None:
            grad = np.zeros(batch + (1, 4))
            grad[..., 0, 3] = sign
            values.append(value[..., None])
            grads.append(grad)

        if region.kind == "keep_in":
            if region.shape == "polygon":
                normals = region.edges()[2]
                inward = region.inward_distances(centres)
                shape = inward.shape
                planar(inward - rho - b, np.broadcast_to(normals[:, 0], shape), np.broadcast_to(normals[:, 1], shape))
            elif region.shape == "circle":
                sd, grad_c = region.planar_signed_distance(centres)
                planar((sd - rho - b)[..., None], grad_c[..., 0:1], grad_c[..., 1:2])
            if region.floor is not None:
                altitude(z - region.floor - b, 1.0)
            if region.ceiling is not None:
                altitude(region.ceiling - z - b, -1.0)
            return np.concatenate(values, axis=-1), np.concatenate(grads, axis=-2), centres
        sd, grad_sd = region.planar_signed_distance(centres)
        if region.shape == "circle":
            assert region.radius is not None
            outside = region.radius - sd - rho  # |c - o| - rho: >= 0 when the circle passes outside o
            value = np.abs(outside) - region.radius - b
            grad_c = np.where((outside >= 0.0)[..., None], -grad_sd, grad_sd)
        else:
            value = -sd - rho - b
            grad_c = -grad_sd
        grad = np.zeros(batch + (4,))
        grad[..., 0] = grad_c[..., 0]
        grad[..., 1] = grad_c[..., 1]
        grad[..., 2] = -r * (grad_c[..., 0] * cos + grad_c[..., 1] * sin)
        for bound, sign in ((region.ceiling, 1.0), (region.floor, -1.0)):
            if bound is None:
                continue
            piece = sign * (z - bound) - b
            above = piece > value
            if above.any():
                value = np.where(above, piece, value)
                vertical = np.zeros(4)
                vertical[3] = sign
                grad = np.where(above[..., None], vertical, grad)
        return value[..., None], grad[..., None, :], centres

    def zoh_coefficients(
        self, states: np.ndarray, dt: float, speed_spread: float, centres: np.ndarray | None = None
    ) -> np.ndarray:
        r"""Per-row ``tau`` of the one-step zero-order-hold error bound ``tau dt |s|``, shape (..., K).

        Under a held command the circle centre moves as ``c' = s (cos theta, sin theta)``,
        ``s = v - r omega`` (0 under the manoeuvre), so a row ``h = phi(c)`` changes over one
        step by ``dt grad(phi) . c' + e`` with
        ``|e| <= dt^2 |s| (omega_max + kappa s_max) / 2``, ``kappa`` the curvature bound of the
        piece (0 for an edge, a convex distance or an altitude row; ``1 / |c - o|`` for the
        concave pieces: a keep-in circle's ``R - |c - o|`` and the branch of a keep-out circle
        that the flown circle encloses) and ``s_max`` the largest ``|s|`` in the actuator box
        (``speed_spread``). The filter adds ``+-tau s`` to the rows (two rows, the ZOH bound in
        linear form); at ``u = gamma`` both vanish, so the shared manoeuvre still meets every
        row (docs/math.md).
        """
        if centres is None:
            centres = self.circle_centres(states)
        tau = np.full(centres.shape[:-1] + (self.row_count,), 0.5 * dt * self.limits.omega_max)
        region = self.region
        if region.shape == "circle":
            assert region.center is not None
            distance = np.hypot(centres[..., 0] - region.center[0], centres[..., 1] - region.center[1])
            concave = distance < abs(self.radius) if region.kind == "keep_out" else np.ones(distance.shape, bool)
            kappa = np.where(concave, 1.0 / np.maximum(distance, _TINY), 0.0)
            tau[..., 0] += 0.5 * dt * kappa * speed_spread
        return tau

    def min_room(self) -> float:
        """The largest ``sd`` a keep-in shape offers minus ``rho + buffer_m``, m (>= 0: a circle fits)."""
        return self.region.largest_inscribed_radius() - abs(self.radius) - self.buffer_m


def geofence_reference(barrier: GeofenceBarrier, states, samples: int = 2048) -> np.ndarray:
    """The numerical oracle: fly the evading manoeuvre a full circle, take the smallest clearance.

    ``min over tau in [0, 2 pi / |omega_e|] of region.clearance(x(tau)) - buffer_m``, the state
    flown with the exact zero-order-hold step of :func:`safewing.dynamics.step`, ``samples``
    points over the circle. Equals :meth:`GeofenceBarrier.value` wherever that is >= 0 (for a
    keep-out polygon enclosed by the circle the closed form is lower: conservative).

    Parameters
    ----------
    barrier : GeofenceBarrier
    states : array_like (..., 4)
    samples : int

    Returns
    -------
    ndarray (...)
    """
    states = _validate.state_array("states", states, 4)
    period = 2.0 * math.pi / abs(barrier.turn_rate)
    dt = period / samples
    flat = states.reshape(-1, 4)
    inputs = np.broadcast_to(np.array([barrier.speed, barrier.turn_rate, 0.0]), flat.shape[:-1] + (3,))
    best = np.full(len(flat), np.inf)
    current = flat.copy()
    for _ in range(samples + 1):
        best = np.minimum(best, barrier.region.clearance(current[:, [0, 1, 3]]))
        current = step(current, inputs, dt)
    return (best - barrier.buffer_m).reshape(states.shape[:-1])
