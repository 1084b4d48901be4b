"""The JSBSim plant as a stepper: the safety filter at ``sim.dt``, a 6-DOF aircraft per vehicle.

:class:`JSBSimStepper` wraps the kinematic stepper that :func:`safewing.sim.stepper_for` would
pick for the plans (the reference pipeline or the compiled engine: same filter, sensing and
metrics of the barrier) and replaces its integration by JSBSim:

1. the filter runs on the states read from JSBSim (``[px, py, theta, pz]`` in the local
   east-north-up frame of :class:`safewing.plants.frames.LocalFrame`) at the filter rate;
2. the safe commands ``[v, omega, zeta]`` are held for ``round(rate_hz * dt)`` plant steps of
   ``dt / substeps`` (120 Hz by default), in which the autopilot
   (:class:`safewing.plants.autopilot.Autopilot`) drives each aircraft's controls and JSBSim
   integrates it (:class:`safewing.plants.jsbsim.Fleet`, one ``FGFDMExec`` per aircraft);
3. the separation (each world's smallest distance, the pairs closer than D_s) is measured at
   the plant rate: the minimum over the step's start and its substeps.

Why here and not in ``safewing.plants``: a stepper belongs to the simulator's seam
(``sim/step.py`` picks it), while the plant (aircraft, autopilot, frames) is physics that
imports nothing of the simulator, so the two packages do not import each other. Aircraft
outside the airspace (later spawns, removals) are not flown: JSBSim holds them where they are.
``vehicle.autopilot_lag_s`` does not act here (the autopilot and the airframe are the lag);
it only enters ``robustness.margin = "auto"``. Nothing is guaranteed on this plant: the
barrier's proof is for the kinematic model (docs/real-aircraft.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..sensing import Worlds, nearest_distance

if TYPE_CHECKING:  # the plan's and the stepper's types only
    from ..scenarios.build import Plan
    from .step import StepOutcome, Stepper

__all__ = ["JSBSimStepper"]


class JSBSimStepper:
    """The filter of ``inner`` on JSBSim aircraft (see the module docstring).

    Parameters
    ----------
    plans : sequence of Plan
        One per world (equal packing keys), with ``plant`` the :class:`~safewing.plants.JSBSimConfig`.
    inner : Stepper
        The kinematic stepper of the same plans, whose filter and metrics are used.
    """

    name = "jsbsim"

    def __init__(self, plans: Sequence[Plan], inner: Stepper):
        from ..plants.jsbsim import Fleet  # jsbsim: imported when a JSBSim run starts

        first = plans[0]
        config = first.plant
        if config is None:
            raise ValueError("plans: expected plans with a JSBSim plant, got a kinematic one")
        self.inner = inner
        self.substeps = config.substeps(first.dt)
        self.worlds = Worlds([p.count for p in plans])
        self.d_safe = first.d_safe
        limits = first.limits
        states = np.concatenate([p.initial_states for p in plans])
        speeds = np.clip(np.concatenate([p.cruise_speeds for p in plans]), limits.v_min, limits.v_max)
        plant = dataclasses.replace(config, rate_hz=self.substeps / first.dt)
        self.fleet = Fleet(plant, states, speeds, (limits.v_min, limits.v_max))

    def _separation(self, states: np.ndarray, ids: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if len(self.worlds) > 1:
            return self.worlds.nearest(states, self.d_safe)
        if ids is None:
            distance, close = nearest_distance(states, self.d_safe)
            return np.array([distance]), close
        distance, close = nearest_distance(states[ids], self.d_safe)
        return np.array([distance]), ids[close]

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        outcome = self.inner.step(k, t, states, u_hat, active)
        ids = np.arange(len(states)) if active is None else np.flatnonzero(active)
        chosen = None if active is None else ids
        command = outcome.u[ids]
        separation = np.array(outcome.world_min_separation, dtype=float)
        close = [outcome.close_pairs]
        flown = states.copy()
        for _ in range(self.substeps):
            self.fleet.run(command, ids)
            flown[ids[:, None], [0, 1, 3]] = self.fleet.positions(ids)
            distance, pairs = self._separation(flown, chosen)
            separation = np.minimum(separation, distance)
            close.append(pairs)
        flown[ids] = self.fleet.states(ids)
        pairs = np.unique(np.concatenate(close).astype(np.int64).reshape(-1, 2), axis=0)
        return dataclasses.replace(outcome, next_states=flown, world_min_separation=separation, close_pairs=pairs)

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        return self.inner.final(states, active)
