"""The JSBSim plant as a stepper: the safety filter at ``sim.dt``, a 6-DOF aircraft per vehicle.

:class:`JSBSimStepper` wraps the kinematic stepper that :func:`safewing.sim.stepper_for` would
pick for the plans (the reference pipeline or the compiled engine: same filter, sensing and
metrics of the barrier) and replaces its integration by JSBSim:

1. the filter runs on the states read from JSBSim (``[px, py, theta, pz]`` in the local
   east-north-up frame of :class:`safewing.plants.frames.LocalFrame`) at the filter rate;
2. the safe commands ``[v, omega, zeta]`` are held for ``round(rate_hz * dt)`` plant steps of
   ``dt / substeps`` (120 Hz by default), in which the autopilot
   (:mod:`safewing.plants.autopilot`, in JSBSim's flight controls or in Python) drives each
   aircraft's controls and JSBSim integrates it (:meth:`safewing.plants.jsbsim.Fleet.fly`, one
   ``FGFDMExec`` per aircraft, each aircraft's plant steps in a row);
3. the separation (each world's smallest distance, the pairs closer than D_s) is measured at
   the plant rate: the minimum over the step's start and its substeps
   (:func:`plant_rate_separation`, one vectorised pass over the substeps' positions).

Why here and not in ``safewing.plants``: a stepper belongs to the simulator's seam
(``sim/step.py`` picks it), while the plant (aircraft, autopilot, frames) is physics that
imports nothing of the simulator, so the two packages do not import each other. Aircraft
outside the airspace (later spawns, removals) are not flown: JSBSim holds them where they are.
``vehicle.autopilot_lag_s`` does not act here (the autopilot and the airframe are the lag);
it only enters ``robustness.margin = "auto"``. With ``barrier.lag = "states"`` the filter reads
each aircraft's actual speed, heading rate and climb rate from JSBSim
(:meth:`safewing.plants.jsbsim.Fleet.inputs`) and builds ``h_lag`` with the declared lags. A
``[wind]`` blows in JSBSim's atmosphere (its own turbulence model; ``theta`` read as the air
heading), not through the kinematic drift.
Nothing is guaranteed on this plant: the
barrier's proof is for the kinematic model (docs/real-aircraft.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..sensing import Worlds

if TYPE_CHECKING:  # the plan's and the stepper's types only
    from ..scenarios.build import Plan
    from .step import StepOutcome, Stepper

__all__ = ["BRUTE_FORCE_PAIRS", "JSBSimStepper", "plant_rate_separation"]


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
        self.fleet = Fleet(plant, states, speeds, (limits.v_min, limits.v_max), wind=first.wind, seed=first.seed)
        if getattr(first.safety_filter, "lags", None) is not None:  # h_lag: the airframe's actual inputs
            everyone = np.arange(len(states))
            inner.measured = lambda: self.fleet.inputs(everyone)  # type: ignore[attr-defined]

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        outcome = self.inner.step(k, t, states, u_hat, active)
        ids = np.arange(len(states)) if active is None else np.flatnonzero(active)
        flown = self.fleet.fly(outcome.u[ids], ids, self.substeps)
        if len(self.worlds) > 1:  # every aircraft of a world counts, those outside held where they are
            at = np.broadcast_to(states[:, [0, 1, 3]], (self.substeps, len(states), 3)).copy()
            at[:, ids] = flown
            distance, pairs = plant_rate_separation(at, self.d_safe, self.worlds)
        else:
            distance, local = plant_rate_separation(flown, self.d_safe)
            pairs = ids[local]
        separation = np.minimum(np.array(outcome.world_min_separation, dtype=float), distance)
        pairs = np.unique(np.concatenate([outcome.close_pairs, pairs]).astype(np.int64).reshape(-1, 2), axis=0)
        next_states = states.copy()  # the last plant step's positions, the heading read after it
        next_states[ids[:, None], [0, 1, 3]] = flown[-1]
        next_states[ids, 2] = self.fleet.headings(ids)
        return dataclasses.replace(outcome, next_states=next_states, world_min_separation=separation, close_pairs=pairs)

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        return self.inner.final(states, active)


#: :func:`plant_rate_separation` tests every pair of a single world up to this many pairs (32
#: aircraft); beyond, only the pairs that can come that close within the step (a sweep along x).
BRUTE_FORCE_PAIRS = 500


def plant_rate_separation(
    flown: np.ndarray, closer_than: float, worlds: Worlds | None = None, brute_force_pairs: int = BRUTE_FORCE_PAIRS
) -> tuple[np.ndarray, np.ndarray]:
    """Each world's smallest distance over the plant steps of one filter step, and the pairs
    closer than ``closer_than`` in any of them: the same bits as
    :func:`safewing.sensing.nearest_distance` (one world) or :meth:`safewing.sensing.Worlds.nearest`
    at every plant step, the minimum and the union taken over the steps.

    Parameters
    ----------
    flown : ndarray (S, N, 3)
        Positions ``[px, py, pz]`` after each of S plant steps, m.
    closer_than : float
        D_s, m.
    worlds : Worlds, optional
        The worlds the N aircraft form (default one).
    brute_force_pairs : int
        One world with more pairs than this: only the pairs whose distance at the first plant
        step minus both aircraft's largest displacement from there is within
        ``max(closer_than, u)``, ``u`` the largest distance over the steps of the pair nearest
        at the first: no other pair can be the nearest or closer than ``closer_than``.

    Returns
    -------
    (ndarray (W,), ndarray (C, 2) int64)
        ``inf`` for a world of one aircraft; pairs ``i < j``, in no particular order.
    """
    steps, count = flown.shape[:2]
    limit = closer_than * (1.0 - 1e-12)
    if worlds is not None and len(worlds) > 1:
        pairs = worlds.all_pairs
        squared = _squared(flown, pairs)
        owner = worlds.world[pairs[:, 0]]
        paired = np.flatnonzero(worlds.counts >= 2)
        sizes = worlds.counts[paired] * (worlds.counts[paired] - 1) // 2
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        least = np.full((steps, len(worlds)), np.inf)
        if pairs.size:
            least[:, paired] = np.minimum.reduceat(squared, starts, axis=1)
        distance = np.sqrt(least)  # (S, W)
        two = (worlds.counts == 2)[owner]
        close = np.where(
            two, np.sqrt(squared) < closer_than, (squared <= limit * limit) & (distance[:, owner] < closer_than)
        )
        return distance.min(axis=0), pairs[close.any(axis=0)]
    if count < 2:
        return np.array([np.inf]), np.empty((0, 2), dtype=np.int64)
    if count == 2:
        pairs = np.array([[0, 1]], dtype=np.int64)
        distance = np.sqrt(_squared(flown, pairs)[:, 0])
        return np.array([distance.min()]), pairs[: int(bool(np.any(distance < closer_than)))]
    if count * (count - 1) // 2 <= brute_force_pairs:
        first, second = np.triu_indices(count, k=1)
        pairs = np.column_stack([first, second]).astype(np.int64)
    else:
        pairs = _candidates(flown, closer_than)
    squared = _squared(flown, pairs)
    least = np.sqrt(squared.min(axis=1))  # (S,)
    close = (squared <= limit * limit) & (least[:, None] < closer_than)
    return np.array([least.min()]), pairs[close.any(axis=0)]


def _squared(flown: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Squared distances (S, P), summed over x, y, z in that order (as the KD-tree does)."""
    d = flown[:, pairs[:, 0]] - flown[:, pairs[:, 1]]
    return d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2]


def _candidates(flown: np.ndarray, closer_than: float) -> np.ndarray:
    """The pairs of one world that can be its nearest or closer than ``closer_than`` at some
    plant step (see :func:`plant_rate_separation`), (C, 2) int64: a sweep along x at the first
    plant step, then the bound on the distance."""
    first = flown[0]
    count = len(first)
    moved = np.sqrt(np.max(np.sum((flown - first) ** 2, axis=2), axis=0))  # (N,) largest displacement
    order = np.argsort(first[:, 0], kind="stable")
    # the anchor: the nearest at the first plant step of the pairs up to four apart along x
    near = np.sort(np.concatenate([np.column_stack([order[:-k], order[k:]]) for k in range(1, min(5, count))]), axis=1)
    anchor = near[np.argmin(_squared(flown[:1], near)[0])][None]
    reach = max(closer_than, float(np.sqrt(_squared(flown, anchor).max())))
    # every pair within reach + 2 max(moved) along x (the anchor among them), kept by the bound
    x = first[order, 0]
    radius = (reach + 2.0 * float(moved.max())) * (1.0 + 1e-9) + 1e-6
    after = np.searchsorted(x, x + radius, side="right") - np.arange(count) - 1
    low = np.repeat(np.arange(count), after)
    high = low + 1 + np.arange(len(low)) - np.repeat(np.cumsum(after) - after, after)
    pairs = np.sort(np.column_stack([order[low], order[high]]), axis=1).astype(np.int64)
    start = np.sqrt(_squared(flown[:1], pairs)[0])
    return pairs[start - moved[pairs[:, 0]] - moved[pairs[:, 1]] <= reach * (1.0 + 1e-9) + 1e-6]
