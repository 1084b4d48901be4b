r"""The pure core of the environments: fleet state, one decision step, observations and rewards.

Nothing here imports gymnasium or pettingzoo; the environment classes
(:mod:`safewing.envs.parallel`, :mod:`safewing.envs.single`) are thin stateful shells over
these functions, in the spirit of Gymnasium's ``FuncEnv``.

One decision step (:func:`transition`) holds each aircraft's command for ``substeps`` physics
steps of ``dt`` and calls :func:`safewing.sim.advance` at every one of them, so the shield (the
safety filter) sees every physics step, exactly as in :func:`safewing.simulate`. An aircraft
within ``arrival_radius`` of its goal (3-D distance, checked after every physics step) leaves
the fleet: the filter, the sensor and the separation check stop seeing it from the next physics
step on. Scripted aircraft (the traffic of the single-agent environment) recompute their
nominal command at every physics step from the scenario's controller, as in a simulation.

Observation of aircraft ``i`` (a float32 vector of :func:`observation_size` entries):

* own state, speed-free: ``p_i - g_i`` (m, world frame, 3), ``cos theta_i``, ``sin theta_i``,
  altitude ``z_i`` (m);
* its goal ``g_i`` (m, 3);
* the ``K`` nearest neighbours it senses (3-D distance ``<= R``, the filter's sensing set),
  nearest first, each ``[present, x_b, y_b, z_b, cos(theta_j - theta_i), sin(theta_j -
  theta_i)]`` with ``(x_b, y_b)`` the neighbour's relative position rotated into ``i``'s body
  frame (``x_b`` ahead, ``y_b`` to the left) and ``z_b`` the altitude difference, m; absent
  slots are zeros (``present = 0``).

Reward of aircraft ``i`` for one decision step (weights of :class:`Rewards`, all ``>= 0``)::

    progress * (distance to goal before - after, m)
    + arrival * [arrived in this step]
    - intervention * (mean over the physics steps of |(u - clip(u_hat)) / (u_max - u_min)|)
    - separation_loss * [closer than D_s to another aircraft at some physics step]

The shield's change is measured against the command clipped to the actuator box, in units of
the actuator range of each input, so the box itself is never counted as an intervention.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import cast

import numpy as np
from scipy.spatial import cKDTree

from .. import _validate
from ..controllers import _POINT, Controller, PointController, _fused_of
from ..dynamics import FixedWingLimits
from ..errors import ParameterError
from ..filters import FilterResult, FilterStatus, SafetyFilterLike
from ..sensing import positions, sensed_pairs
from ..sim import Stepper, advance

__all__ = [
    "NEIGHBOUR_FEATURES",
    "OWN_FEATURES",
    "Fleet",
    "PartialShield",
    "Rewards",
    "StepOutcome",
    "StepRules",
    "length_bound",
    "observation_bounds",
    "observation_size",
    "observe",
    "observe_egos",
    "reward",
    "transition",
    "transition_worlds",
]

#: Entries of the own-state and goal block of an observation.
OWN_FEATURES = 9
#: Entries per neighbour slot: present, x_b, y_b, z_b, cos, sin.
NEIGHBOUR_FEATURES = 6
#: Shield changes below this (range units) do not count as a change.
CHANGE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Rewards:
    """Weights of the reward terms (all ``>= 0``; set one to 0 to drop its term).

    Parameters
    ----------
    progress : float
        Per metre of distance to the goal gained in a step (3-D distance), 1/m.
    arrival : float
        Once, in the step an aircraft comes within the arrival radius of its goal.
    intervention : float
        Per unit of the shield's mean change of the command (actuator-range units, see the module
        docstring); a step in which the shield replaces a full-range turn command costs about this.
    separation_loss : float
        Per step in which the aircraft comes closer than ``D_s`` to another aircraft.
    """

    progress: float = 0.01
    arrival: float = 10.0
    intervention: float = 1.0
    separation_loss: float = 100.0

    def __post_init__(self) -> None:
        for name in ("progress", "arrival", "intervention", "separation_loss"):
            object.__setattr__(self, name, _validate.nonnegative(f"rewards.{name}", getattr(self, name)))


@dataclass(frozen=True)
class Fleet:
    """The world between two decisions (arrays are never modified in place).

    Attributes
    ----------
    states : ndarray (N, 4)
        ``[px, py, theta, pz]`` of every aircraft (a departed one keeps its last state).
    goals : ndarray (N, 3)
        Goal positions, m.
    active : ndarray (N,) bool
        Aircraft still flying (not arrived).
    step : int
        Physics steps done since the reset.
    """

    states: np.ndarray
    goals: np.ndarray
    active: np.ndarray
    step: int = 0


@dataclass(frozen=True)
class StepRules:
    """What does not change during an episode: the shield, the clock and the arrival rule.

    Parameters
    ----------
    safety_filter : SafetyFilterLike
        The shield (a :class:`~safewing.filters.SafetyFilter`) or ``Unfiltered(limits)``.
    dt : float
        Physics step, s.
    substeps : int
        Physics steps per decision (``decision_dt / dt``), >= 1.
    horizon : int
        Physics steps of an episode (the scenario's duration); the last decision is cut short.
    arrival_radius : float
        m, > 0.
    d_safe : float
        Safe distance D_s, m.
    limits : FixedWingLimits
        Actuator box.
    sensing_range : float
        The scenario's R, m: the reach of the separation measure (a pair farther apart is not
        measured; every pair closer than D_s always is).
    controller : callable (t, states, goals) -> u_hat, optional
        Nominal controller of the scripted aircraft.
    scripted : ndarray (N,) bool, optional
        Aircraft that fly ``controller`` instead of the command handed to :func:`transition`.
    unshielded : ndarray (N,) bool, optional
        Aircraft whose command bypasses the filter (only clipped to the box).
    """

    safety_filter: SafetyFilterLike
    dt: float
    substeps: int
    horizon: int
    arrival_radius: float
    d_safe: float
    limits: FixedWingLimits
    sensing_range: float = math.inf
    controller: Controller | None = None
    scripted: np.ndarray | None = None
    unshielded: np.ndarray | None = None
    scale: np.ndarray = field(init=False, repr=False)
    separation_range: float = field(init=False, repr=False)
    reuse_pairs: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", self.limits.upper - self.limits.lower)
        # A pair closer than D_s after a step was closer than D_s + 2 v_max dt before it.
        reach = max(self.sensing_range, self.d_safe + 2.0 * self.limits.v_max * self.dt)
        object.__setattr__(self, "separation_range", reach)
        object.__setattr__(self, "reuse_pairs", self.safety_filter.sensing_range >= reach)
        if (self.scripted is None) != (self.controller is None):
            raise ParameterError("scripted: expected a mask together with a controller, got only one of them")


@dataclass(frozen=True)
class StepOutcome:
    """What happened during one decision step (N aircraft, S physics steps).

    Attributes
    ----------
    physics_steps : int
        S, the physics steps taken (fewer than ``substeps`` at the horizon or when all left).
    applied : ndarray (S, N, 3)
        The commands flown at every physics step (NaN for aircraft not flying).
    fleet_min_separation : ndarray (S,)
        Smallest 3-D distance between two flying aircraft after each physics step, m (inf when
        no pair is within the sensing range; any pair closer than D_s is always measured).
    change_mean, change_max : ndarray (N,)
        Mean and largest shield change over the physics steps, actuator-range units.
    min_barrier : ndarray (N,)
        Smallest barrier value over the aircraft's sensed pairs and the physics steps, m (inf
        when it sensed nobody or flew unshielded by :class:`~safewing.filters.Unfiltered`).
    status : ndarray (N,) int8
        Worst filter status over the physics steps (:class:`~safewing.filters.FilterStatus`).
    min_separation : ndarray (N,)
        Distance to its nearest flying neighbour within the sensing range, minimum over the
        physics steps, m (inf when none; a neighbour closer than D_s is always measured).
    lost : ndarray (N,) bool
        Closer than D_s to another aircraft at some physics step.
    arrived : ndarray (N,) bool
        Came within the arrival radius in this step.
    progress : ndarray (N,)
        Distance to goal before minus after, m (0 for aircraft that were not flying).
    """

    physics_steps: int
    applied: np.ndarray
    fleet_min_separation: np.ndarray
    change_mean: np.ndarray
    change_max: np.ndarray
    min_barrier: np.ndarray
    status: np.ndarray
    min_separation: np.ndarray
    lost: np.ndarray
    arrived: np.ndarray
    progress: np.ndarray


class PartialShield:
    """A filter that shields only some aircraft; the others fly their command clipped to the box.

    Parameters
    ----------
    safety_filter : SafetyFilterLike
        The shield; it still sees (and constrains the others against) the unshielded aircraft.
    unshielded : ndarray (N,) bool
        For the fleet of the next call.
    """

    def __init__(self, safety_filter: SafetyFilterLike, unshielded: np.ndarray):
        self.safety_filter = safety_filter
        self.unshielded = np.asarray(unshielded, dtype=bool)
        self.limits = safety_filter.limits
        self.sensing_range = safety_filter.sensing_range

    def __call__(self, states: np.ndarray, u_hat: np.ndarray, **sensing) -> FilterResult:
        result = self.safety_filter(states, u_hat, **sensing)
        if len(self.unshielded) != len(states):
            raise ParameterError(
                f"unshielded: expected a mask of {len(states)} aircraft, got {len(self.unshielded)} entries"
            )
        u = result.u.copy()
        u[self.unshielded] = self.limits.clip(np.asarray(u_hat, dtype=float)[self.unshielded])
        status = result.status.copy()
        status[self.unshielded] = FilterStatus.UNCONSTRAINED
        return replace(result, u=u, status=status)


def transition(
    fleet: Fleet, commands: np.ndarray, rules: StepRules, stepper: Stepper | None = None
) -> tuple[Fleet, StepOutcome]:
    """One decision step: hold ``commands`` for up to ``rules.substeps`` physics steps.

    Parameters
    ----------
    fleet : Fleet
    commands : ndarray (N, 3)
        Nominal commands ``[v, omega, zeta]`` (rows of departed or scripted aircraft are ignored).
    rules : StepRules
    stepper : Stepper, optional
        Advances the whole fleet at every physics step (departed aircraft held and unseen through
        its ``active`` mask): a :class:`safewing.sim.ReferenceStepper` of the episode's plan flies
        its sensor model, non-cooperative aircraft and autopilot lag exactly as
        :func:`safewing.simulate` does. Default: :func:`safewing.sim.advance` of the flying
        aircraft with ``rules.safety_filter`` (the paper's ideal, cooperative fleet).

    Returns
    -------
    next_fleet : Fleet
    outcome : StepOutcome
    """
    commands = np.asarray(commands, dtype=float)
    count = len(fleet.states)
    if commands.shape != (count, 3):
        raise ParameterError(f"commands: expected shape ({count}, 3), got {commands.shape}")
    states = fleet.states.copy()
    active = fleet.active.copy()
    goals = fleet.goals
    substeps = max(0, min(rules.substeps, rules.horizon - fleet.step))
    before = _goal_distance(states, goals)
    was_active = active.copy()

    applied = np.full((substeps, count, 3), np.nan)
    fleet_min = np.full(substeps, math.inf)
    change_sum = np.zeros(count)
    change_max = np.zeros(count)
    flown = np.zeros(count, dtype=np.int64)
    min_barrier = np.full(count, math.inf)
    status = np.zeros(count, dtype=np.int8)
    min_separation = np.full(count, math.inf)
    lost = np.zeros(count, dtype=bool)
    arrived = np.zeros(count, dtype=bool)
    taken = 0
    index: slice | np.ndarray
    for sub in range(substeps):
        if active.all():
            index = slice(None)  # the common case: plain views instead of gathers
            flying = np.arange(count)
        else:
            flying = np.flatnonzero(active)
            if flying.size == 0:
                break
            index = flying
        x = states[index]
        u_hat = commands[index]
        if rules.controller is not None:
            scripted = cast(np.ndarray, rules.scripted)[index]  # StepRules checks: a controller comes with a mask
            if scripted.any():
                t = (fleet.step + sub) * rules.dt
                nominal = np.asarray(rules.controller(t, x, goals[index]), dtype=float)
                u_hat = np.where(scripted[:, None], nominal, u_hat)
        if stepper is not None:
            # The whole fleet, departed aircraft held and unseen (the stepper's sensor and lag keep
            # their state across steps, indexed by fleet aircraft).
            full = commands.copy()
            full[index] = u_hat
            t = (fleet.step + sub) * rules.dt
            stepped = stepper.step(fleet.step + sub, t, states, full, None if active.all() else active)
            x_next, u, step_status = stepped.next_states[index], stepped.u[index], stepped.status[index]
            pairs, h = _local_pairs(np.asarray(stepped.pairs), stepped.h, index, count, active)
        else:
            shield = rules.safety_filter
            if rules.unshielded is not None and rules.unshielded[index].any():
                # advance() passes no observations/cooperative/active: it calls shield(x, u_hat) only
                shield = cast(SafetyFilterLike, PartialShield(shield, rules.unshielded[index]))
            x_next, result = advance(x, u_hat, shield, rules.dt)
            u, step_status, pairs, h = result.u, result.status, result.terms.pairs, result.terms.h
        taken += 1

        change = np.linalg.norm((u - rules.limits.clip(u_hat)) / rules.scale, axis=1)
        change_sum[index] += change
        change_max[index] = np.maximum(change_max[index], change)
        flown[index] += 1
        if len(pairs):
            min_barrier[index] = np.minimum(min_barrier[index], _per_aircraft_min(pairs, h, len(x)))
        status[index] = np.maximum(status[index], step_status)
        applied[sub, index] = u

        states[index] = x_next
        # The sensed pairs stand for the true ones only with the ideal sensor (the default path).
        reuse = rules.reuse_pairs and stepper is None
        nearest = _nearest_distance(x_next, pairs if reuse else None, rules.separation_range)
        min_separation[index] = np.minimum(min_separation[index], nearest)
        lost[index] |= nearest < rules.d_safe
        fleet_min[sub] = nearest.min() if nearest.size else math.inf
        reached = _goal_distance(x_next, goals[index]) <= rules.arrival_radius
        if reached.any():
            arrived[flying[reached]] = True
            active[flying[reached]] = False

    after = _goal_distance(states, goals)
    progress = np.where(was_active, before - after, 0.0)
    outcome = StepOutcome(
        physics_steps=taken,
        applied=applied[:taken],
        fleet_min_separation=fleet_min[:taken],
        change_mean=change_sum / np.maximum(flown, 1),
        change_max=change_max,
        min_barrier=min_barrier,
        status=status,
        min_separation=min_separation,
        lost=lost,
        arrived=arrived,
        progress=progress,
    )
    return Fleet(states, goals, active, fleet.step + substeps), outcome


def _local_pairs(pairs: np.ndarray, h: np.ndarray, index, count: int, active: np.ndarray):
    """A fleet-wide step's sensed pairs among the flying aircraft, in their indices (and their h)."""
    if isinstance(index, slice):
        return pairs, h
    local = np.full(count, -1, dtype=np.int64)
    local[index] = np.arange(len(index))
    keep = active[pairs].all(axis=1) if len(pairs) else np.zeros(0, dtype=bool)
    return local[pairs[keep]].reshape(-1, 2), np.asarray(h)[keep]


def reward(outcome: StepOutcome, weights: Rewards) -> np.ndarray:
    """Reward of every aircraft for one decision step, shape (N,) (see the module docstring)."""
    return (
        weights.progress * outcome.progress
        + weights.arrival * outcome.arrived
        - weights.intervention * outcome.change_mean
        - weights.separation_loss * outcome.lost
    )


def observation_size(neighbours: int) -> int:
    """Length of an observation with ``neighbours`` slots: ``9 + 6 K``."""
    return OWN_FEATURES + NEIGHBOUR_FEATURES * neighbours


def _neighbour_features(c: np.ndarray, s: np.ndarray, offset: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """The slot entries of sensed neighbours, (P, 6): ``[present, x_b, y_b, z_b, cos, sin]`` from the
    observer's ``cos``/``sin`` of heading, the world-frame offsets (P, 3) and the heading differences."""
    return np.column_stack(
        [
            np.ones(len(turn)),
            c * offset[:, 0] + s * offset[:, 1],
            -s * offset[:, 0] + c * offset[:, 1],
            offset[:, 2],
            np.cos(turn),
            np.sin(turn),
        ]
    )


def observation_bounds(neighbours: int, length_bound: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of an observation (float32, shape (9 + 6 K,) each).

    ``length_bound`` (m) bounds every length entry (positions, goal offsets, relative
    positions); :func:`length_bound` gives one that holds for a whole episode.
    """
    size = observation_size(neighbours)
    low = np.full(size, -length_bound, dtype=np.float32)
    high = np.full(size, length_bound, dtype=np.float32)
    low[3:5], high[3:5] = -1.0, 1.0
    for slot in range(neighbours):
        start = OWN_FEATURES + NEIGHBOUR_FEATURES * slot
        low[start], high[start] = 0.0, 1.0
        low[start + 4 : start + 6], high[start + 4 : start + 6] = -1.0, 1.0
    return low, high


def length_bound(extent: float, limits: FixedWingLimits, duration: float) -> float:
    """A bound on every length entry of an observation over an episode, m.

    Parameters
    ----------
    extent : float
        Largest absolute coordinate of any start or goal, m (over every seed).
    limits : FixedWingLimits
    duration : float
        Episode length, s.

    Returns
    -------
    float
        ``4 (extent + (v_max + zeta_max) duration)``: a coordinate moves by at most
        ``(v_max + zeta_max) duration`` from its start, a difference of two coordinates is at most
        twice that, and a rotation into a body frame multiplies a component by at most sqrt(2).
    """
    return 4.0 * (extent + (limits.v_max + limits.zeta_max) * duration)


def observe(
    states: np.ndarray,
    goals: np.ndarray,
    observers: np.ndarray,
    visible: np.ndarray,
    sensing_range: float,
    neighbours: int,
) -> np.ndarray:
    """Observations of the ``observers`` (see the module docstring for the layout).

    Parameters
    ----------
    states : ndarray (N, 4)
    goals : ndarray (N, 3)
    observers : ndarray (N,) bool
        Aircraft whose rows are filled (the others are zeros).
    visible : ndarray (N,) bool
        Aircraft that can appear as neighbours (a subset of ``observers``).
    sensing_range : float
        m (``math.inf``: everyone in ``visible`` is sensed).
    neighbours : int
        K, slots per observation.

    Returns
    -------
    ndarray (N, 9 + 6 K) float32
    """
    count = len(states)
    obs = np.zeros((count, observation_size(neighbours)))
    index = np.flatnonzero(observers)
    x, g = states[index], goals[index]
    cos, sin = np.cos(x[:, 2]), np.sin(x[:, 2])
    own = np.column_stack([x[:, 0] - g[:, 0], x[:, 1] - g[:, 1], x[:, 3] - g[:, 2], cos, sin, x[:, 3], g])
    local = np.zeros((index.size, obs.shape[1]))
    local[:, :OWN_FEATURES] = own
    if neighbours and index.size > 1:
        pairs = sensed_pairs(x, sensing_range)
        first = np.concatenate([pairs[:, 0], pairs[:, 1]])
        second = np.concatenate([pairs[:, 1], pairs[:, 0]])
        seen = visible[index][second]
        first, second = first[seen], second[seen]
        p = positions(x)
        offset = p[second] - p[first]
        distance = np.linalg.norm(offset, axis=1)
        order = np.lexsort((second, distance, first))
        first, second, offset = first[order], second[order], offset[order]
        rank = np.arange(len(first)) - np.searchsorted(first, first, side="left")
        keep = rank < neighbours
        first, second, offset, rank = first[keep], second[keep], offset[keep], rank[keep]
        c, s = cos[first], sin[first]
        turn = x[second, 2] - x[first, 2]
        features = _neighbour_features(c, s, offset, turn)
        columns = OWN_FEATURES + NEIGHBOUR_FEATURES * rank[:, None] + np.arange(NEIGHBOUR_FEATURES)
        local[first[:, None], columns] = features
    obs[index] = local
    return obs.astype(np.float32)


def _goal_distance(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
    return np.linalg.norm(positions(states) - goals, axis=1)


def _per_aircraft_min(pairs: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    """Smallest value over the pairs of each aircraft, shape (count,) (inf without pairs)."""
    out = np.full(count, math.inf)
    np.minimum.at(out, pairs[:, 0], values)
    np.minimum.at(out, pairs[:, 1], values)
    return out


def _nearest_distance(states: np.ndarray, pairs: np.ndarray | None, within: float) -> np.ndarray:
    """Distance of every aircraft to its nearest other one within ``within`` m, shape (N,) (inf: none).

    With ``pairs`` (the pairs the shield sensed at the start of the step, which hold every pair
    now closer than ``within - 2 v_max dt``) no second KD-tree is built.
    """
    count = len(states)
    p = positions(states)
    if pairs is not None:
        if not len(pairs):
            return np.full(count, math.inf)
        distance = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
        return _per_aircraft_min(pairs, distance, count)
    if count < 2:
        return np.full(count, math.inf)
    return cKDTree(p).query(p, k=2, distance_upper_bound=within)[0][:, 1]


def transition_worlds(
    fleets: list[Fleet], commands: list[np.ndarray], rules: StepRules, engine
) -> list[tuple[Fleet, StepOutcome]]:
    """:func:`transition` of several independent fleets at once, each physics step one engine call.

    The fast path of the environments: the fleets (worlds) are packed into one call of the
    compiled engine (:class:`safewing.engine.CompiledEngine`) per physics step, with world ids so
    that aircraft of different worlds never sense each other, and every measure of
    :func:`transition` is taken row by row with the same arithmetic; each world's result is that
    of :func:`transition` of its fleet alone, bit for bit (tested).

    Parameters
    ----------
    fleets : list of Fleet
        One per world, all with the same number of aircraft.
    commands : list of ndarray (N, 3)
        Nominal commands of each world.
    rules : StepRules
        Shared by every world; the shield must be the one ``engine`` reproduces, ``unshielded``
        None, ``reuse_pairs`` True, and with several worlds the controller one that reads no time
        (:class:`~safewing.controllers.PointController` or
        :class:`~safewing.controllers.HeadingController`), since the worlds' clocks differ.
    engine : safewing.engine.compiled.CompiledEngine

    Returns
    -------
    list of (Fleet, StepOutcome)
    """
    worlds = len(fleets)
    count = len(fleets[0].states)
    for w, command in enumerate(commands):
        if np.shape(command) != (count, 3):
            raise ParameterError(f"commands[{w}]: expected shape ({count}, 3), got {np.shape(command)}")
    commands_all = np.concatenate([np.asarray(c, dtype=float) for c in commands])
    states = np.concatenate([f.states for f in fleets])
    goals = np.concatenate([f.goals for f in fleets])
    active = np.concatenate([f.active for f in fleets])
    world_of = np.repeat(np.arange(worlds), count)
    steps = np.array([f.step for f in fleets], dtype=np.int64)
    own_substeps = np.clip(np.minimum(rules.substeps, rules.horizon - steps), 0, None)
    total = len(states)
    before = _goal_distance(states, goals)
    was_active = active.copy()
    longest = int(own_substeps.max()) if worlds else 0
    applied = np.full((longest, total, 3), np.nan)
    fleet_min = np.full((longest, worlds), math.inf)
    change_sum = np.zeros(total)
    change_max = np.zeros(total)
    flown = np.zeros(total, dtype=np.int64)
    min_barrier = np.full(total, math.inf)
    status = np.zeros(total, dtype=np.int8)
    min_separation = np.full(total, math.inf)
    lost = np.zeros(total, dtype=bool)
    arrived = np.zeros(total, dtype=bool)
    taken = np.zeros(worlds, dtype=np.int64)
    scripted_all = None if rules.scripted is None else np.tile(rules.scripted, worlds)
    chain = _chain(rules.controller)
    if chain is not None:
        _fused(states, goals, active, commands_all, scripted_all, world_of, own_substeps, longest, chain, rules,
               engine)(applied, fleet_min, change_sum, change_max, flown, min_barrier, status, min_separation, lost,
                       arrived, taken)  # fmt: skip
        longest = 0  # done: the loop below is the same decision one physics step per iteration
    for sub in range(longest):
        stepping = own_substeps > sub
        flying_mask = active & stepping[world_of]
        alive = np.zeros(worlds, dtype=bool)
        alive[world_of[flying_mask]] = True
        # A world whose aircraft have all left stops (transition's break); its clock still ends.
        taken += alive
        index = np.flatnonzero(flying_mask)
        if index.size == 0:
            continue
        x = states[index]
        u_hat = commands_all[index]
        if rules.controller is not None:
            scripted = cast(np.ndarray, scripted_all)[index]
            if scripted.any():
                # Row by row: one world's rows are what the controller gives that world alone.
                t = (int(steps[0]) + sub) * rules.dt
                nominal = np.asarray(rules.controller(t, x, goals[index]), dtype=float)
                u_hat = np.where(scripted[:, None], nominal, u_hat)
        owner = world_of[index]
        if worlds == 1:
            out = engine.step(x, u_hat, rules.dt)
        else:
            present, local_world = np.unique(owner, return_inverse=True)
            out = engine.step(x, u_hat, rules.dt, world=local_world, n_worlds=len(present))
        x_next, u, pairs, h = out.next_states, out.u, out.pairs, out.h

        change = np.linalg.norm((u - rules.limits.clip(u_hat)) / rules.scale, axis=1)
        change_sum[index] += change
        change_max[index] = np.maximum(change_max[index], change)
        flown[index] += 1
        if len(pairs):
            min_barrier[index] = np.minimum(min_barrier[index], _per_aircraft_min(pairs, h, len(x)))
        status[index] = np.maximum(status[index], out.status)
        applied[sub, index] = u
        states[index] = x_next
        nearest = _nearest_distance(x_next, pairs, rules.separation_range)
        min_separation[index] = np.minimum(min_separation[index], nearest)
        lost[index] |= nearest < rules.d_safe
        np.minimum.at(fleet_min[sub], owner, nearest)
        reached = _goal_distance(x_next, goals[index]) <= rules.arrival_radius
        if reached.any():
            arrived[index[reached]] = True
            active[index[reached]] = False

    after = _goal_distance(states, goals)
    progress = np.where(was_active, before - after, 0.0)
    change_mean = change_sum / np.maximum(flown, 1)
    results = []
    for w, fleet in enumerate(fleets):
        rows = slice(w * count, (w + 1) * count)
        done = int(taken[w])
        outcome = StepOutcome(
            physics_steps=done,
            applied=applied[:done, rows],
            fleet_min_separation=fleet_min[:done, w],
            change_mean=change_mean[rows],
            change_max=change_max[rows],
            min_barrier=min_barrier[rows],
            status=status[rows],
            min_separation=min_separation[rows],
            lost=lost[rows],
            arrived=arrived[rows],
            progress=progress[rows],
        )
        next_fleet = Fleet(states[rows].copy(), fleet.goals, active[rows].copy(), fleet.step + int(own_substeps[w]))
        results.append((next_fleet, outcome))
    return results


_NO_LIMITS = np.zeros(3)


def _chain(controller) -> tuple | None:
    """The scripted traffic's controller as :func:`safewing.envs.fused.decide`'s ``chain``: the point
    controller, bare or in the product's wrappers (layers, arc, go-around; no cruise speeds), with
    its compiled form; None for any other (flown one physics step at a time)."""
    if controller is None:
        return (1.0, 1.0, False, _NO_LIMITS, False, _NO_LIMITS, False, 0.0, 1, 0.0)
    if type(controller) is PointController:
        return (float(controller.gain), float(controller.offset), False, _NO_LIMITS, False, _NO_LIMITS, False, 0.0, 1,
                0.0)  # fmt: skip
    fused = _fused_of(controller)
    if fused is None or fused.kind != _POINT or fused.speeds is not None:
        return None
    spacing, sectors, handover = fused.layers if fused.layers is not None else (0.0, 1, 0.0)
    return (
        float(fused.gain), float(fused.offset), fused.go_limits is not None,
        _NO_LIMITS if fused.go_limits is None else fused.go_limits, fused.arrive_limits is not None,
        _NO_LIMITS if fused.arrive_limits is None else fused.arrive_limits, fused.layers is not None, float(spacing),
        int(sectors), float(handover),
    )  # fmt: skip


def _fused(states, goals, active, commands, scripted, world_of, own_substeps, longest, chain, rules, engine):
    """The decision of :func:`transition_worlds` in one compiled call (:func:`safewing.envs.fused.decide`),
    as a function of the measures' arrays (updated in place)."""
    from .fused import decide  # numba: imported when an environment flies compiled

    settings, flags = engine.kernel_settings
    mask = scripted if scripted is not None else np.zeros(len(states), dtype=bool)

    def run(*measures) -> None:
        code, aircraft = decide(
            states, goals, active, commands, mask, world_of, own_substeps, int(longest), chain,
            float(rules.dt), rules.limits.lower.astype(float), rules.limits.upper.astype(float),
            np.asarray(rules.scale, dtype=float), float(rules.d_safe), float(rules.arrival_radius), settings, flags,
            *measures,
        )  # fmt: skip
        if code != 0:
            raise ParameterError(
                f"barrier: the evading manoeuvre of aircraft {aircraft} differs between its pairs; the "
                f"fleet filters need one shared manoeuvre per aircraft (turn barrier: sigma = 1; "
                f"straight barrier: fleet_speeds)"
            )

    return run


def observe_egos(
    states: np.ndarray,
    goals: np.ndarray,
    egos: np.ndarray,
    visible: np.ndarray,
    sensing_range: float,
    neighbours: int,
) -> np.ndarray:
    """The observations of one aircraft per world, as :func:`observe` gives their rows.

    The fast form for the ego environments: W worlds of N aircraft packed in order (world ``w``
    owns rows ``w N .. w N + N - 1``), one observer per world; each row is bit for bit the row
    :func:`observe` of that world alone returns for its observer (the same sensing test, the
    squared 3-D distance summed over x, y, z against ``R * R``, and the same arithmetic; tested).

    Parameters
    ----------
    states : ndarray (W N, 4)
    goals : ndarray (W N, 3)
    egos : ndarray (W,) int
        The observer of each world, an index in ``0 .. N - 1``.
    visible : ndarray (W N,) bool
        Aircraft that can appear as neighbours.
    sensing_range : float
        m (``math.inf``: everyone visible in the world is sensed).
    neighbours : int
        K.

    Returns
    -------
    ndarray (W, 9 + 6 K) float32
    """
    egos = np.asarray(egos, dtype=np.int64)
    worlds = len(egos)
    count = len(states) // worlds
    rows = np.arange(worlds) * count + egos
    x, g = states[rows], goals[rows]
    cos, sin = np.cos(x[:, 2]), np.sin(x[:, 2])
    own = np.column_stack([x[:, 0] - g[:, 0], x[:, 1] - g[:, 1], x[:, 3] - g[:, 2], cos, sin, x[:, 3], g])
    obs = np.zeros((worlds, observation_size(neighbours)))
    obs[:, :OWN_FEATURES] = own
    if neighbours and count > 1:
        p = positions(states).reshape(worlds, count, 3)
        offset = p - p[np.arange(worlds), egos][:, None, :]
        squared = offset[..., 0] * offset[..., 0] + offset[..., 1] * offset[..., 1] + offset[..., 2] * offset[..., 2]
        seen = visible.reshape(worlds, count).copy()
        seen[np.arange(worlds), egos] = False
        if not math.isinf(sensing_range):
            seen &= squared <= sensing_range * sensing_range
        distance = np.where(seen, np.linalg.norm(offset, axis=-1), math.inf)
        order = np.lexsort((np.broadcast_to(np.arange(count), distance.shape), distance), axis=-1)
        order = order[:, :neighbours]
        taken = np.take_along_axis(seen, order, axis=1)
        world, slot = np.nonzero(taken)
        second = order[world, slot]
        off = offset[world, second]
        c, s = cos[world], sin[world]
        turn = states[world * count + second, 2] - x[world, 2]
        features = _neighbour_features(c, s, off, turn)
        columns = OWN_FEATURES + NEIGHBOUR_FEATURES * slot[:, None] + np.arange(NEIGHBOUR_FEATURES)
        obs[world[:, None], columns] = features
    return obs.astype(np.float32)
