r"""Nominal controllers: what each aircraft would fly if nothing else were around.

A controller is any callable ``controller(t, states, goals) -> u_hat`` with ``states`` (N, 4),
``goals`` (N, 3) and ``u_hat`` (N, 3). The output need not respect the actuator box: the safety
filter's QP clips it (as in the authors' code).

* :class:`PointController` — SCRIMMAGE's point controller used by the authors:
  ``d = k (goal - p)``, ``v = cos(theta) d_x + sin(theta) d_y``,
  ``omega = (-sin(theta) d_x + cos(theta) d_y) / l``, ``zeta = k (z_goal - z)``, unclipped.
* :class:`HeadingController` — fly at a cruise speed, turn toward the goal in proportion to
  the heading error (wrapped with atan2), climb toward the goal altitude.
* :class:`AltitudeLayers` — wraps any controller: cruise on an altitude layer chosen by the
  bearing to the goal (a semicircular-rule generalisation), the goal altitude near the goal.
  Aircraft bound in different sectors fly ``spacing`` apart vertically, so the shared turning
  manoeuvre no longer locks crossing pairs into mutual circling. Only the nominal
  changes: every barrier row of the safety filter, hence the guarantee, is untouched.
* :class:`CruiseSpeeds` — wraps any controller: each aircraft's own cruise speed (a faster
  aircraft overtaking a slower one), set or used as a cap on the speed command.
* :class:`GoAround` — wraps any controller: fly straight while the goal lies inside the turning
  circle on its side, which a turn toward it can never reach (the aircraft would orbit it at the
  circle's radius); once the goal is outside, the wrapped controller turns in and reaches it.
* :class:`Arrive` — wraps any controller: an approach that cannot orbit the goal (the product
  default, ``nominal.approach = "arc"``): at least the turn rate of the circular arc through the
  goal when the goal is ahead, full rate toward it when it is behind, straight while it is
  inside the turning circle.

The stack :func:`safewing.scenarios.build.build_controller` builds from these (the point or
heading controller, then ``CruiseSpeeds``, ``GoAround``, ``Arrive``, ``AltitudeLayers``, each when
asked for) is called as one compiled loop (:mod:`safewing.engine.nominal`) that gives the same
bits as the numpy code, which each controller keeps as ``reference`` (the tests' oracle); a stack
in another order, a subclass, or input other than float64 arrays runs the numpy code.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from . import _validate
from .dynamics import FixedWingLimits
from .errors import ParameterError


@runtime_checkable
class Controller(Protocol):
    """A nominal controller: ``controller(t, states, goals) -> u_hat``.

    ``t`` in s, ``states`` (N, 4) ``[px, py, theta, pz]``, ``goals`` (N, 3) m; returns ``u_hat``
    (N, 3) ``[v, omega, zeta]`` (m/s, rad/s, m/s), not necessarily inside the actuator box.
    """

    def __call__(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray: ...


#: How deep in build_controller's stack each of this module's controllers sits (the base 0,
#: then CruiseSpeeds, GoAround, Arrive, AltitudeLayers): a wrapper joins its inner's compiled
#: chain only above it.
_BASE, _CRUISE, _GO_AROUND, _ARRIVE, _LAYERS = range(5)
_POINT, _HEADING = 0, 1  # safewing.engine.nominal's POINT and HEADING


@dataclass(frozen=True, eq=False)
class _Fused:
    """The compiled form of a stack of this module's controllers in build_controller's order
    (:func:`safewing.engine.nominal.nominal_commands`): the bits of their numpy ``reference``."""

    level: int
    kind: int
    gain: float
    offset: float = 1.0
    speed: float = 0.0
    speeds: np.ndarray | None = None
    cap: bool = True
    go_limits: np.ndarray | None = None
    arrive_limits: np.ndarray | None = None
    layers: tuple[float, int, float] | None = None

    def above(self, level: int, **changes) -> _Fused | None:
        """This chain with a wrapper at ``level`` on top (None when it would not sit above)."""
        return dataclasses.replace(self, level=level, **changes) if level > self.level else None

    def __call__(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray | None:
        """The commands (N, 3), or None for input the compiled chain does not take (the numpy
        reference does: other dtypes, broadcast goals, a wrong number of cruise speeds)."""
        if not (
            isinstance(states, np.ndarray)
            and isinstance(goals, np.ndarray)
            and states.dtype == np.float64
            and goals.dtype == np.float64
            and states.ndim == 2
            and goals.ndim == 2
            and states.shape[1] >= 4
            and goals.shape[1] >= 3
            and len(goals) == len(states)
            and (self.speeds is None or len(self.speeds) == len(states))
        ):
            return None
        states, goals = np.ascontiguousarray(states), np.ascontiguousarray(goals)
        bearing = error = _EMPTY
        if self.layers is not None or self.kind == _HEADING:  # numpy's arctan2: numba's atan2 differs by an ulp
            bearing = np.arctan2(goals[:, 1] - states[:, 1], goals[:, 0] - states[:, 0])
        if self.kind == _HEADING:
            error = np.arctan2(np.sin(bearing - states[:, 2]), np.cos(bearing - states[:, 2]))
        spacing, sectors, handover = self.layers if self.layers is not None else (0.0, 1, 0.0)
        out = np.empty((len(states), 3))
        _nominal_kernel()(
            states, goals, bearing, error, self.kind, self.gain, self.offset, self.speed, self.speeds is not None,
            _EMPTY if self.speeds is None else self.speeds, self.cap, self.go_limits is not None,
            _EMPTY if self.go_limits is None else self.go_limits, self.arrive_limits is not None,
            _EMPTY if self.arrive_limits is None else self.arrive_limits, self.layers is not None, spacing, sectors,
            handover, out,
        )  # fmt: skip
        return out


_EMPTY = np.empty(0)


@functools.cache
def _nominal_kernel():
    """:func:`safewing.engine.nominal.nominal_commands` (numba imported at the first call)."""
    from .engine.nominal import nominal_commands

    return nominal_commands


def _limits_of(limits: FixedWingLimits) -> np.ndarray:
    return np.array([limits.v_min, limits.v_max, limits.omega_max], dtype=float)


class _Compiled:
    """What this module's controllers share: ``__call__`` runs the stack's compiled chain when
    there is one (:class:`_Fused`, set by ``__post_init__``), else :meth:`reference`, the numpy
    code (the oracle of the tests: the same bits)."""

    _fused: ClassVar[_Fused | None] = None  # an instance's own, set in __post_init__

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        raise NotImplementedError

    def __call__(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        fused = self._fused
        commands = fused(states, goals) if fused is not None else None
        return self.reference(t, states, goals) if commands is None else commands


def _reference(controller: Callable[[float, np.ndarray, np.ndarray], np.ndarray]):
    """The numpy implementation of one of this module's controllers; any other controller as it is."""
    return controller.reference if isinstance(controller, _Compiled) else controller


def _fused_of(controller: object) -> _Fused | None:
    """The compiled chain of a controller of this module's own classes (a subclass may change
    the maths: it is never fused)."""
    return getattr(controller, "_fused", None) if type(controller) in _FUSABLE else None


def _fuse(controller: object, fused: _Fused | None) -> None:
    object.__setattr__(controller, "_fused", fused)


_NO_LIMITS = object()


def _check_wrapper(inner, limits=_NO_LIMITS) -> None:
    """What every wrapping controller checks: a callable to wrap (and, where it needs them, limits)."""
    if not callable(inner):
        raise ParameterError(f"inner: expected a controller (t, states, goals) -> u_hat, got {inner!r}")
    if limits is not _NO_LIMITS and not isinstance(limits, FixedWingLimits):
        raise ParameterError(f"limits: expected FixedWingLimits, got {limits!r}")


@dataclass(frozen=True)
class PointController(_Compiled):
    """The authors' point controller (gain ``k``, 1/s; offset ``l``, m).

    Parameters
    ----------
    gain : float
        ``k``, 1/s (default 0.1, the authors').
    offset : float
        ``l``, the look-ahead point's distance ahead of the aircraft, m (default 1).
    """

    gain: float = 0.1
    offset: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _validate.positive("nominal.gain", self.gain))
        object.__setattr__(self, "offset", _validate.positive("nominal.offset", self.offset))
        _fuse(self, _Fused(_BASE, _POINT, self.gain, self.offset))

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        dx = self.gain * (goals[:, 0] - states[:, 0])
        dy = self.gain * (goals[:, 1] - states[:, 1])
        c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
        return np.column_stack(
            [c * dx + s * dy, (-s * dx + c * dy) / self.offset, self.gain * (goals[:, 2] - states[:, 3])]
        )


@dataclass(frozen=True)
class HeadingController(_Compiled):
    """Cruise at ``speed`` (m/s); ``omega = gain * heading error``; ``zeta = gain * (z_goal - z)``.

    Parameters
    ----------
    gain : float
        Heading and altitude gain, 1/s (default 0.1).
    speed : float
        Cruise speed, m/s (default 20).
    """

    gain: float = 0.1
    speed: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _validate.positive("nominal.gain", self.gain))
        object.__setattr__(self, "speed", _validate.positive("nominal.speed", self.speed))
        _fuse(self, _Fused(_BASE, _HEADING, self.gain, speed=self.speed))

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        bearing = np.arctan2(goals[:, 1] - states[:, 1], goals[:, 0] - states[:, 0])
        error = np.arctan2(np.sin(bearing - states[:, 2]), np.cos(bearing - states[:, 2]))
        return np.column_stack(
            [np.full(len(states), self.speed), self.gain * error, self.gain * (goals[:, 2] - states[:, 3])]
        )


@dataclass(frozen=True)
class AltitudeLayers(_Compiled):
    r"""Cruise on an altitude layer picked by the bearing to the goal, descend near the goal.

    With the bearing ``b = atan2(y_g - y, x_g - x)`` in ``[-pi, pi]`` and the sector
    ``s = floor((b + pi) / (2 pi) * sectors) mod sectors``, the wrapped controller is handed the
    goal ``[x_g, y_g, z_g + spacing (s + 1)]`` while the horizontal distance to the goal exceeds
    ``handover``, and the true goal inside it.

    Parameters
    ----------
    inner : callable (t, states, goals) -> u_hat
        The nominal controller to wrap (e.g. :class:`PointController`).
    spacing : float
        Vertical distance between layers, m (> 0).
    sectors : int
        Number of bearing sectors (>= 1), each ``2 pi / sectors`` wide.
    handover : float
        Horizontal distance to the goal inside which the aircraft flies to the goal altitude, m (>= 0).
    """

    inner: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    spacing: float = 15.0
    sectors: int = 4
    handover: float = 400.0

    def __post_init__(self) -> None:
        _check_wrapper(self.inner)
        object.__setattr__(self, "spacing", _validate.positive("spacing", self.spacing))
        if isinstance(self.sectors, bool) or not isinstance(self.sectors, int) or self.sectors < 1:
            raise ParameterError(f"sectors: expected an integer >= 1, got {self.sectors!r}")
        object.__setattr__(self, "handover", _validate.nonnegative("handover", self.handover))
        inner = _fused_of(self.inner)
        _fuse(self, inner and inner.above(_LAYERS, layers=(self.spacing, self.sectors, self.handover)))

    def layer_goals(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The goals handed to the wrapped controller, shape (N, 3), m."""
        dx = goals[:, 0] - states[:, 0]
        dy = goals[:, 1] - states[:, 1]
        sector = np.floor((np.arctan2(dy, dx) + math.pi) / (2.0 * math.pi) * self.sectors) % self.sectors
        far = np.hypot(dx, dy) > self.handover
        shifted = np.array(goals, dtype=float, copy=True)
        shifted[:, 2] += np.where(far, self.spacing * (sector + 1.0), 0.0)
        return shifted

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        return _reference(self.inner)(t, states, self.layer_goals(states, goals))


@dataclass(frozen=True, eq=False)
class CruiseSpeeds(_Compiled):
    """Each aircraft at its own cruise speed: the speed command set to it, or capped at it.

    Parameters
    ----------
    inner : callable (t, states, goals) -> u_hat
        The nominal controller to wrap.
    speeds : array_like (N,)
        Cruise speed of each aircraft, m/s (> 0).
    cap : bool
        True: ``v = min(v_inner, speed)`` (for :class:`PointController`, whose speed command
        grows with the distance to the goal); False: ``v = speed`` (for
        :class:`HeadingController`, which cruises at one speed).
    """

    inner: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    speeds: np.ndarray
    cap: bool = True

    def __post_init__(self) -> None:
        _check_wrapper(self.inner)
        speeds = np.asarray(self.speeds, dtype=float)
        if speeds.ndim != 1 or not np.all(np.isfinite(speeds)) or not np.all(speeds > 0.0):
            raise ParameterError(f"speeds: expected a 1-D array of finite speeds > 0 m/s, got {self.speeds!r}")
        object.__setattr__(self, "speeds", speeds)
        object.__setattr__(self, "cap", bool(self.cap))
        inner = _fused_of(self.inner)
        _fuse(self, inner and inner.above(_CRUISE, speeds=np.ascontiguousarray(speeds), cap=self.cap))

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        if len(states) != len(self.speeds):
            raise ParameterError(f"states: expected {len(self.speeds)} aircraft (one per speed), got {len(states)}")
        u_hat = np.array(_reference(self.inner)(t, states, goals), dtype=float, copy=True)
        u_hat[:, 0] = np.minimum(u_hat[:, 0], self.speeds) if self.cap else self.speeds
        return u_hat


@dataclass(frozen=True)
class GoAround(_Compiled):
    r"""Fly straight while the goal is inside the turning circle, instead of orbiting it.

    With the goal at ``(a, l)`` in the aircraft's frame (``a`` ahead, ``l`` to the left) and the
    commanded speed ``v = clip(v_hat, v_min, v_max)``, the tightest turn toward the goal's side
    is the circle of radius ``r = v / omega_max`` centred at ``(0, sign(l) r)``. A goal strictly
    inside it (``a^2 + (|l| - r)^2 < r^2``) cannot be reached by turning toward it: a controller
    that turns toward the goal at full rate circles it for ever at about ``r`` (the point
    controller near its goal flies ``v_min``: ``r = 66 m`` with the default limits, more than
    the 50 m arrival sphere). There the turn command is 0: the aircraft flies straight until the
    goal is outside the circle, then the wrapped controller's full-rate turn passes within
    ``|goal - centre| - r`` of it. The speed and climb commands are the wrapped controller's.
    Only the nominal changes: every barrier row of the safety filter, hence the guarantee, is
    untouched.

    Parameters
    ----------
    inner : callable (t, states, goals) -> u_hat
        The nominal controller to wrap.
    limits : FixedWingLimits
        For ``v_min``, ``v_max`` and ``omega_max``.
    """

    inner: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    limits: FixedWingLimits

    def __post_init__(self) -> None:
        _check_wrapper(self.inner, self.limits)
        inner = _fused_of(self.inner)
        _fuse(self, inner and inner.above(_GO_AROUND, go_limits=_limits_of(self.limits)))

    def inside(self, states: np.ndarray, goals: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Whether each goal lies strictly inside the turning circle on its side, (N,) bool."""
        dx = goals[:, 0] - states[:, 0]
        dy = goals[:, 1] - states[:, 1]
        c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
        ahead, left = c * dx + s * dy, -s * dx + c * dy
        radius = np.clip(speed, self.limits.v_min, self.limits.v_max) / self.limits.omega_max
        return ahead * ahead + (np.abs(left) - radius) ** 2 < radius * radius

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        u_hat = np.array(_reference(self.inner)(t, states, goals), dtype=float)
        u_hat[self.inside(states, goals, u_hat[:, 0]), 1] = 0.0
        return u_hat


@dataclass(frozen=True, eq=False)
class WindCorrection(_Compiled):
    r"""Steer the ground track through a uniform wind: the wrapped controller's heading plus the crab.

    States hold the *air* heading ``theta`` (the direction of the velocity relative to the air);
    the goal is on the ground. To make good the course ``chi`` (the bearing to the goal) through
    a wind ``W`` at airspeed ``V``, an aircraft flies the air heading ``chi + c`` with the crab
    angle ``c = asin(-W_left / V)``, ``W_left = -W_e sin chi + W_n cos chi`` the wind's
    component to the left of the course: then its air velocity cancels ``W_left`` and its
    ground velocity points along ``chi`` at ``V cos c + W_along > 0`` whenever ``|W| < V``
    (the scenario refuses ``|W| >= v_min``). The wrapped controller is handed the states with
    ``theta - c``: whatever drives its heading to the bearing drives the air heading to
    ``chi + c``. ``V`` is the speed the aircraft will fly: the wrapped controller's speed
    command (asked once with the crab at the cruise speed) clipped into ``[v_min, speeds]``.
    Speed and climb commands are the wrapped controller's. Only the nominal changes: every
    barrier row of the safety filter is untouched.

    Parameters
    ----------
    inner : callable (t, states, goals) -> u_hat
        The nominal controller to wrap.
    wind : array_like (2,) or (3,)
        The air mass's velocity ``[east, north(, up)]``, m/s (up is not used).
    speeds : float or array_like (N,)
        Each aircraft's cruise speed, m/s (> 0): the most ``V`` may be.
    v_min : float
        The least ``V`` may be, m/s (the vehicle's ``v_min``; default 0).
    """

    inner: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    wind: np.ndarray
    speeds: np.ndarray | float
    v_min: float = 0.0

    def __post_init__(self) -> None:
        _check_wrapper(self.inner)
        wind = np.asarray(self.wind, dtype=float).ravel()
        if wind.shape not in ((2,), (3,)) or not np.all(np.isfinite(wind)):
            raise ParameterError(f"wind: expected [east, north] or [east, north, up] in m/s, got {self.wind!r}")
        object.__setattr__(self, "wind", wind[:2].copy())
        speeds = np.asarray(self.speeds, dtype=float)
        if speeds.ndim > 1 or not np.all(np.isfinite(speeds)) or not np.all(speeds > 0.0):
            raise ParameterError(f"speeds: expected finite speeds > 0 m/s, got {self.speeds!r}")
        object.__setattr__(self, "speeds", speeds)
        object.__setattr__(self, "v_min", _validate.nonnegative("v_min", self.v_min))

    def crab(self, states: np.ndarray, goals: np.ndarray, speed: np.ndarray | float | None = None) -> np.ndarray:
        """The crab angle ``c`` of each aircraft toward its goal at airspeed ``speed`` (default
        the cruise speeds), rad, (N,)."""
        speed = self.speeds if speed is None else speed
        chi = np.arctan2(goals[:, 1] - states[:, 1], goals[:, 0] - states[:, 0])
        left = -self.wind[0] * np.sin(chi) + self.wind[1] * np.cos(chi)
        return np.arcsin(np.clip(-left / speed, -1.0, 1.0))

    def __call__(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        # numpy (arcsin: numpy's differs from the C library's that numba would call), around the
        # wrapped controller's compiled chain.
        return self._steer(self.inner, t, states, goals)

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        return self._steer(_reference(self.inner), t, states, goals)

    def _steer(self, inner, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        shown = np.array(states, dtype=float, copy=True)
        shown[:, 2] -= self.crab(states, goals)
        first = np.asarray(inner(t, shown, goals), dtype=float)
        speed = np.maximum(np.minimum(first[:, 0], self.speeds), max(self.v_min, 1e-9))
        shown[:, 2] = states[:, 2] - self.crab(states, goals, speed)
        return inner(t, shown, goals)


@dataclass(frozen=True)
class Arrive(_Compiled):
    r"""An approach that reaches every goal: the turn raised to what arrival needs, never orbiting.

    With the goal at ``(a, l)`` in the aircraft's frame (``a`` ahead, ``l`` to the left),
    ``d^2 = a^2 + l^2``, the commanded speed ``v = clip(v_hat, v_min, v_max)`` and the tightest
    turn ``r = v / omega_max``:

    * goal strictly inside the turning circle on its side (``d^2 < 2 r |l|``, as
      :class:`GoAround`): the turn command is 0 (fly straight out of it);
    * goal ahead (``a > 0``): the turn toward the goal is at least ``omega_arc = 2 v |l| / d^2``,
      the constant rate of the circular arc from the aircraft, tangent to its heading, through the
      goal (curvature ``2 sin(e) / d``, ``e`` the bearing error); outside the circle
      ``omega_arc <= omega_max``;
    * goal behind (``a <= 0``): the turn toward the goal is at least ``omega_max`` (to the left
      when the goal is dead behind).

    A wrapped command that already turns toward the goal at least that fast is left as it is (the
    point controller far from its goal: the same bits). Why it cannot orbit (docs/liveness.md):
    the arc's curvature ``kappa = 2 l / d^2`` obeys ``d kappa / dt = 2 cos(e) (omega_arc -
    omega) / d``, so with the goal ahead and ``omega >= omega_arc`` toward it ``|kappa|`` never
    grows, the goal stays outside the circle, ``|e|`` decreases and ``d`` decreases at
    ``v cos(e) > 0`` until the aircraft is at the goal's horizontal position; with the goal behind
    and outside, the full-rate circle is fixed in the plane, so the goal stays outside and ``|e|``
    falls at ``omega_max / 2`` or more until the goal is ahead. A proportional heading law (the
    heading nominal, ``omega = k e``) has a stable limit cycle at ``d = 2 v / (pi k)`` (127 m at
    20 m/s and ``k = 0.1``); this law has none. Only the nominal changes: every barrier row of the
    safety filter, hence the guarantee, is untouched.

    Parameters
    ----------
    inner : callable (t, states, goals) -> u_hat
        The nominal controller to wrap.
    limits : FixedWingLimits
        For ``v_min``, ``v_max`` and ``omega_max``.
    """

    inner: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    limits: FixedWingLimits

    def __post_init__(self) -> None:
        _check_wrapper(self.inner, self.limits)
        inner = _fused_of(self.inner)
        _fuse(self, inner and inner.above(_ARRIVE, arrive_limits=_limits_of(self.limits)))

    def reference(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The numpy implementation: ``u_hat`` (N, 3) of ``states`` (N, 4) and ``goals`` (N, 3)."""
        u_hat = np.array(_reference(self.inner)(t, states, goals), dtype=float)
        dx = goals[:, 0] - states[:, 0]
        dy = goals[:, 1] - states[:, 1]
        c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
        ahead, left = c * dx + s * dy, -s * dx + c * dy
        square = ahead * ahead + left * left
        omega_max = self.limits.omega_max
        speed = np.clip(u_hat[:, 0], self.limits.v_min, self.limits.v_max)
        away = square > 0.0  # at the goal itself (d = 0) the wrapped command is left alone
        inside = away & (square < 2.0 * (speed / omega_max) * np.abs(left))
        side = np.where(left < 0.0, -1.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            need = np.where(ahead > 0.0, 2.0 * speed * np.abs(left) / square, omega_max)
        raise_turn = away & ~inside & (side * u_hat[:, 1] < need)
        u_hat[raise_turn, 1] = side[raise_turn] * need[raise_turn]
        u_hat[inside, 1] = 0.0
        return u_hat


#: The classes whose stacks compile (exact types: a subclass may change the maths).
_FUSABLE = (PointController, HeadingController, CruiseSpeeds, GoAround, Arrive, AltitudeLayers)
