"""Registries: the one place a kind named in a scenario file becomes an object.

Three registries map the ``kind`` keys of scenario files to builders:

* :data:`BARRIERS` (``[barrier] kind``): ``builder(scenario) -> PairBarrier``, the plain barrier;
  :func:`safewing.scenarios.build.build_barrier` wraps it into ``h~`` when the scenario asks;
* :data:`ALPHAS` (``[alpha] kind``): ``builder(gain) -> class-K function``;
* :data:`CONTROLLERS` (``[nominal] kind``): ``builder(scenario) -> controller``, a callable
  ``(t, states, goals) -> u_hat`` (:class:`safewing.controllers.Controller`).

A new kind is one class plus one call, from inside safewing or from a user's code::

    from safewing.scenarios.registry import BARRIERS
    BARRIERS.register("toy", lambda scenario: ToyBarrier(scenario.barrier.d_safe))

after which ``barrier.kind = "toy"`` validates and runs. Schema validation reads the registry's
names, so a file naming an unregistered kind is refused with the list of registered ones.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

from ..alpha import Cubic, Linear
from ..barriers import StraightBarrier, TurnBarrier, evading_speed
from ..controllers import HeadingController, PointController
from ..errors import ParameterError

__all__ = ["ALPHAS", "BARRIERS", "CONTROLLERS", "Registry"]

T = TypeVar("T")


class Registry(Generic[T]):
    """Names -> builders, with one-line errors that list what is registered.

    Parameters
    ----------
    key : str
        The dotted file key the names are values of (``"barrier.kind"``), used in messages.
    """

    def __init__(self, key: str):
        self.key = key
        self._builders: dict[str, Callable[..., T]] = {}

    def register(self, name: str, builder: Callable[..., T], *, replace: bool = False) -> Callable[..., T]:
        """Register ``builder`` under ``name``; refuses to replace an entry unless ``replace``."""
        if not isinstance(name, str) or not name.isidentifier():
            raise ParameterError(f"{self.key}: expected a name made of letters, digits and _, got {name!r}")
        if not callable(builder):
            raise ParameterError(f"{self.key} {name!r}: expected a callable builder, got {builder!r}")
        if name in self._builders and not replace:
            raise ParameterError(f"{self.key}: {name!r} is registered already (pass replace=True to replace it)")
        self._builders[name] = builder
        return builder

    def unregister(self, name: str) -> None:
        """Remove an entry (tests and plugins that clean up after themselves)."""
        self._builders.pop(name, None)

    def names(self) -> tuple[str, ...]:
        """Registered names, in registration order."""
        return tuple(self._builders)

    def __contains__(self, name: object) -> bool:
        return name in self._builders

    def build(self, name: str, *args: Any) -> T:
        """Call the builder registered as ``name``."""
        try:
            builder = self._builders[name]
        except KeyError:
            options = ", ".join(repr(n) for n in self._builders)
            raise ParameterError(f"{self.key}: expected one of {options}, got {name!r}") from None
        return builder(*args)


def _turn(scenario) -> TurnBarrier:
    config = scenario.barrier
    eps = config.eps
    if isinstance(eps, str):  # "auto" must be resolved first (safewing.scenarios.build.resolve)
        raise ParameterError(f"barrier.eps: expected a number (resolve the scenario first), got {eps!r}")
    return TurnBarrier(
        scenario.vehicle, d_safe=config.d_safe, delta=config.delta, margin=config.margin, sigma=config.sigma, eps=eps
    )


def _straight(scenario) -> StraightBarrier:
    config = scenario.barrier
    speed = evading_speed(scenario.vehicle, config.margin)
    speeds = StraightBarrier.speed_schedule(speed, len(scenario.aircraft), config.straight_speed_offset)
    return StraightBarrier(config.d_safe, fleet_speeds=speeds)


def _point(scenario) -> PointController:
    return PointController(gain=scenario.nominal.gain, offset=scenario.nominal.offset)


def _heading(scenario) -> HeadingController:
    nominal, limits = scenario.nominal, scenario.vehicle
    speed = nominal.speed if nominal.speed is not None else 0.5 * (limits.v_min + limits.v_max)
    return HeadingController(gain=nominal.gain, speed=speed)


#: ``[barrier] kind`` -> ``builder(scenario) -> PairBarrier`` (turn, straight).
BARRIERS: Registry = Registry("barrier.kind")
BARRIERS.register("turn", _turn)
BARRIERS.register("straight", _straight)

#: ``[alpha] kind`` -> ``builder(gain) -> class-K function`` (linear, cubic).
ALPHAS: Registry = Registry("alpha.kind")
ALPHAS.register("linear", Linear)
ALPHAS.register("cubic", Cubic)

#: ``[nominal] kind`` -> ``builder(scenario) -> controller`` (point, heading).
CONTROLLERS: Registry = Registry("nominal.kind")
CONTROLLERS.register("point", _point)
CONTROLLERS.register("heading", _heading)
