"""The stateful shell shared by both environments: scenario -> rules, seeding, the current fleet.

Everything that changes lives in one :class:`~safewing.envs.core.Fleet` replaced at every step;
the maths are the pure functions of :mod:`safewing.envs.core`. Seeding follows Gymnasium: a
``reset(seed=s)`` expands the scenario's formation with ``s`` (aircraft, headings, goals); a
``reset()`` without a seed draws the next episode's seed from a generator seeded by the last
explicit seed (or by ``scenario.sim.seed`` before any), so a sequence of resets is a function
of the first seed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import cast

import numpy as np

from .. import _validate
from ..errors import ParameterError
from ..filters import STATUS_NAMES, SafetyFilter, SafetyFilterLike, Unfiltered
from ..scenarios import Scenario, load_scenario
from ..scenarios.build import Plan, build_controller, build_filter, plan, reseed, resolve
from ..sim import ReferenceStepper
from .core import (
    CHANGE_TOLERANCE,
    Fleet,
    PartialShield,
    Rewards,
    StepOutcome,
    StepRules,
    length_bound,
    observation_bounds,
    observation_size,
    observe,
    observe_egos,
    reward,
    transition,
    transition_worlds,
)

__all__ = [
    "INFO_KEYS",
    "MAX_NEIGHBOURS",
    "FleetShell",
    "as_action",
    "as_scenario",
    "compiled_engine",
    "shown_action",
    "substeps_for",
    "unsupported",
]

#: Most neighbour slots of an observation (an observation of 9 + 6 x 4096 = 24 585 floats).
MAX_NEIGHBOURS = 4096

#: Keys of an agent's info dict after a step (see :mod:`safewing.envs.parallel`).
INFO_KEYS = (
    "shield_changed",
    "shield_change",
    "shield_change_max",
    "min_barrier",
    "status",
    "min_separation",
    "lost_separation",
    "arrived",
)

#: Relative tolerance on ``decision_dt / dt`` being an integer.
_RATIO_TOL = 1e-9


def as_scenario(scenario: Scenario | str | Path, overrides=()) -> Scenario:
    """A resolved scenario from a :class:`Scenario`, a TOML path or a built-in name."""
    if isinstance(scenario, Scenario):
        if overrides:
            raise ParameterError(f"overrides: expected none with a Scenario object, got {list(overrides)!r}")
        return resolve(scenario)
    if isinstance(scenario, (str, Path)):
        return resolve(load_scenario(scenario, overrides))
    raise ParameterError(f"scenario: expected a Scenario, a TOML path or a built-in name, got {scenario!r}")


def unsupported(run: Plan) -> str | None:
    """What of a scenario the environments cannot fly yet, as one line naming the key (None: nothing).

    They start every aircraft at t = 0 and fly it straight to its goal on the kinematic model in
    still air: spawn times (including the entries of a ``[[flow]]``), waypoints, a ``[wind]`` and
    the JSBSim plant are refused rather than ignored.
    """
    if run.plant is not None:
        return (
            'vehicle.model: expected "kinematic" (the environments fly the kinematic model; the '
            'JSBSim plant flies through safewing.simulate), got "jsbsim"'
        )
    if run.wind is not None:
        return (
            "wind: expected still air (the environments do not fly a [wind] yet; it flies through "
            f"safewing.simulate), got {float(np.linalg.norm(run.wind.velocity)):g} m/s with "
            f"turbulence {run.wind.turbulence!r}"
        )
    late = np.flatnonzero(run.spawn_times > 0)
    if late.size:
        i = int(late[0])
        return (
            f"aircraft[{i}].spawn_time: expected 0 (the environments start every aircraft at t = 0; "
            f"spawn times and [[flow]] entries are not flown), got {float(run.spawn_times[i]):g} s "
            f"({late.size} aircraft spawn later)"
        )
    for i, route in enumerate(run.routes):
        if len(route) > 1:
            return (
                f"aircraft[{i}].waypoints: expected none (the environments fly each aircraft straight "
                f"to its goal; waypoints are not flown), got {len(route) - 1}"
            )
    return None


def compiled_engine(rules: StepRules, choice: str = "auto"):
    """The compiled engine that flies ``rules``' shield exactly (:func:`transition_worlds`), or None.

    None when the scenario asks for the reference pipeline (``sim.engine = "reference"``), when
    some aircraft fly unshielded, when the separation measure cannot reuse the shield's pairs, when
    the shield has geofences, or when the engine does not support the filter (then
    :func:`transition` flies it).
    """
    if choice == "reference" or rules.unshielded is not None or not rules.reuse_pairs:
        return None
    if not isinstance(rules.safety_filter, SafetyFilter):
        return None
    if rules.safety_filter.geofences:  # the fused call (safewing.envs.fused) has no static rows
        return None
    from ..engine import CompiledEngine  # numba: imported when an environment flies compiled

    try:
        return CompiledEngine.from_filter(rules.safety_filter, close_distance=rules.d_safe)
    except ParameterError:
        return None


def substeps_for(decision_dt: float | None, dt: float) -> int:
    """Physics steps per decision: ``decision_dt / dt``, which must be a whole number >= 1."""
    if decision_dt is None:
        return 1
    decision_dt = _validate.positive("decision_dt", decision_dt)
    ratio = decision_dt / dt
    substeps = int(round(ratio))
    if substeps < 1 or abs(ratio - substeps) > _RATIO_TOL * max(1.0, ratio):
        raise ParameterError(f"decision_dt: expected a whole multiple of sim.dt = {dt!r} s, got {decision_dt!r}")
    return substeps


class FleetShell:
    """Scenario, rules and the current fleet of one environment.

    Parameters
    ----------
    scenario : Scenario or str or Path
    overrides : sequence of str
        ``"dotted.key=value"`` for a file or built-in.
    shield : bool
        Fly the scenario's safety filter (True) or only clip the commands to the box (False).
    neighbours : int
        K, neighbour slots per observation, >= 0.
    decision_dt : float
        Control period, s, a whole multiple of ``sim.dt``.
    arrival_radius : float
        m, > 0.
    rewards : Rewards
    ego : int, optional
        Single-agent mode: the learning aircraft; the others are scripted and always shielded
        (``shield`` then applies to the ego only).
    """

    def __init__(
        self,
        scenario,
        *,
        overrides=(),
        shield: bool = True,
        neighbours: int = 6,
        decision_dt: float = 0.1,
        arrival_radius: float = 50.0,
        rewards: Rewards | None = None,
        ego: int | None = None,
    ):
        self.base = as_scenario(scenario, overrides)
        if not isinstance(shield, bool):
            raise ParameterError(f"shield: expected True or False, got {shield!r}")
        if (
            isinstance(neighbours, bool)
            or not isinstance(neighbours, (int, np.integer))
            or not 0 <= neighbours <= MAX_NEIGHBOURS
        ):
            raise ParameterError(
                f"neighbours: expected an integer >= 0 and <= {MAX_NEIGHBOURS}, got {_validate.show(neighbours)}"
            )
        rewards = Rewards() if rewards is None else rewards
        if not isinstance(rewards, Rewards):
            raise ParameterError(f"rewards: expected a Rewards, got {rewards!r}")
        # The plan says everything the scenario asks for: what cannot be flown is refused here,
        # and a sensor model, non-cooperative aircraft or autopilot lag fly through the stepper.
        base_plan = plan(self.base)
        problem = unsupported(base_plan)
        if problem is not None:
            raise ParameterError(problem)
        self.needs_stepper = bool(
            (base_plan.sensing_range > 0.0 and not base_plan.sensor_model.ideal)
            or not base_plan.cooperative.all()
            or base_plan.autopilot_lag_s is not None
        )
        count = self.base.count
        if ego is not None and (
            isinstance(ego, bool) or not isinstance(ego, (int, np.integer)) or not 0 <= ego < count
        ):
            raise ParameterError(f"ego: expected an aircraft index in [0, {count - 1}], got {ego!r}")
        self.shield = shield
        self.neighbours = int(neighbours)
        self.rewards = rewards
        self.ego = None if ego is None else int(ego)
        sim = self.base.sim
        substeps = substeps_for(decision_dt, sim.dt)
        self.decision_dt = substeps * sim.dt
        limits = self.base.vehicle
        controller = scripted = unshielded = None
        if self.ego is None:
            safety_filter = build_filter(self.base) if shield else Unfiltered(limits)
        else:
            safety_filter = build_filter(self.base)
            controller = build_controller(self.base)
            scripted = np.ones(count, dtype=bool)
            scripted[self.ego] = False
            if not shield:
                unshielded = ~scripted
        self.rules = StepRules(
            safety_filter=safety_filter,
            dt=sim.dt,
            substeps=substeps,
            horizon=sim.steps,
            arrival_radius=_validate.positive("arrival_radius", arrival_radius),
            d_safe=self.base.barrier.d_safe,
            limits=limits,
            sensing_range=self.base.sensing.range,
            controller=controller,
            scripted=scripted,
            unshielded=unshielded,
        )
        self.sensing_range = self.base.sensing.range
        self.engine = None if self.needs_stepper else compiled_engine(self.rules, sim.engine)
        self.scenario = self.base
        self.fleet: Fleet | None = None
        self.last_outcome: StepOutcome | None = None
        self.episode_seed: int | None = None
        self.stepper: ReferenceStepper | None = None
        self.ended = False

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (float32) that hold every observation of any episode of this scenario."""
        extent = _extent(self.base)
        return observation_bounds(self.neighbours, length_bound(extent, self.base.vehicle, self.base.sim.duration))

    @property
    def count(self) -> int:
        """N, aircraft in the scenario."""
        return self.base.count

    @property
    def max_decisions(self) -> int:
        """Decision steps of a full episode, ``ceil(sim.steps / substeps)``."""
        return math.ceil(self.rules.horizon / self.rules.substeps)

    def reset(self, seed: int) -> np.ndarray:
        """Start an episode from the scenario re-expanded with ``seed``; the observations (N, D)."""
        self.episode_seed = int(seed)
        scenario = self.base
        if self.episode_seed != scenario.sim.seed:
            scenario = reseed(scenario, self.episode_seed)
        self.scenario = scenario
        states = scenario.initial_states()
        self.fleet = Fleet(states, scenario.goals(), np.ones(len(states), dtype=bool), 0)
        self.last_outcome = None
        self.ended = False
        if self.needs_stepper:
            # A fresh stepper per episode: its sensor (latency, held reports) and lag start anew,
            # seeded by the episode's seed, as simulate's are by the run's.
            shield: SafetyFilterLike = self.rules.safety_filter
            if self.rules.unshielded is not None:
                shield = cast(SafetyFilterLike, PartialShield(shield, self.rules.unshielded))
            self.stepper = ReferenceStepper([plan(scenario, safety_filter=shield)])
        return self.observations(self.fleet.active)

    def step(self, commands: np.ndarray) -> tuple[np.ndarray, StepOutcome, np.ndarray, np.ndarray]:
        """Advance one decision; returns observations of the aircraft that flew, outcome, rewards, flown mask."""
        fleet = self.check_can_step()
        flown = fleet.active.copy()
        if self.engine is not None:
            [(self.fleet, outcome)] = transition_worlds(
                [fleet], [np.asarray(commands, dtype=float)], self.rules, self.engine
            )
        else:
            self.fleet, outcome = transition(fleet, commands, self.rules, self.stepper)
        self.ended = self.truncated or not self.fleet.active.any()
        self.last_outcome = outcome
        return self.observations(flown), outcome, reward(outcome, self.rewards), flown

    def check_can_step(self) -> Fleet:
        """The current fleet, or a refusal: a step before ``reset()`` or after the episode ended."""
        if self.fleet is None:
            raise ParameterError("step: expected reset() before the first step, got a step on an unreset environment")
        if self.ended:
            raise ParameterError("step: expected reset() after the episode ended, got another step")
        return self.fleet

    @property
    def truncated(self) -> bool:
        """Whether the episode reached the scenario's duration."""
        return self.fleet is not None and self.fleet.step >= self.rules.horizon

    def observations(self, observers: np.ndarray) -> np.ndarray:
        """Observations (N, D) float32 of ``observers``; only flying aircraft are sensed.

        In single-agent mode only the ego's row is filled (it is the only one read), by
        :func:`~safewing.envs.core.observe_egos` (the same bits as :func:`observe`'s row).
        """
        fleet = self.fleet
        if fleet is None:
            raise ParameterError("observations: expected reset() before, got a call on an unreset environment")
        if self.ego is not None and observers[self.ego]:
            out = np.zeros((len(fleet.states), observation_size(self.neighbours)), dtype=np.float32)
            out[self.ego] = observe_egos(
                fleet.states, fleet.goals, np.array([self.ego]), fleet.active, self.sensing_range, self.neighbours
            )[0]
            return out
        return observe(fleet.states, fleet.goals, observers, fleet.active, self.sensing_range, self.neighbours)

    def info(self, outcome: StepOutcome, index: int) -> dict:
        """The info dict of aircraft ``index`` for one step (plain Python values)."""
        return {
            "shield_changed": bool(outcome.change_max[index] > CHANGE_TOLERANCE),
            "shield_change": float(outcome.change_mean[index]),
            "shield_change_max": float(outcome.change_max[index]),
            "min_barrier": float(outcome.min_barrier[index]),
            "status": STATUS_NAMES[int(outcome.status[index])],
            "min_separation": float(outcome.min_separation[index]),
            "lost_separation": bool(outcome.lost[index]),
            "arrived": bool(outcome.arrived[index]),
        }

    def infos(self, outcome: StepOutcome, rows: list[int]) -> list[dict]:
        """The info dicts of aircraft ``rows`` for one step, in that order (built column-wise)."""
        columns = zip(
            (outcome.change_max[rows] > CHANGE_TOLERANCE).tolist(),
            outcome.change_mean[rows].tolist(),
            outcome.change_max[rows].tolist(),
            outcome.min_barrier[rows].tolist(),
            [STATUS_NAMES[code] for code in outcome.status[rows].tolist()],
            outcome.min_separation[rows].tolist(),
            outcome.lost[rows].tolist(),
            outcome.arrived[rows].tolist(),
            strict=True,
        )
        return [dict(zip(INFO_KEYS, values, strict=True)) for values in columns]

    def next_seed(self, generator: np.random.Generator) -> int:
        """An episode seed drawn from ``generator`` (for a reset without a seed)."""
        return int(generator.integers(0, 2**31 - 1))


def _extent(scenario: Scenario) -> float:
    """Largest absolute coordinate of a start or goal, m, for any seed of the formation."""
    explicit = np.abs(np.concatenate([scenario.initial_states()[:, [0, 1, 3]], scenario.goals()])).max()
    formation = scenario.formation
    if formation is None:
        return float(explicit)
    if formation.kind == "circle":
        return float(max(explicit, np.abs(formation.center).max() + formation.radius, abs(formation.altitude)))
    size = cast(float, formation.size)  # FormationConfig: a random formation has a size
    return float(max(explicit, 0.5 * size, 0.5 * formation.altitude_span))


def as_action(value) -> np.ndarray | None:
    """``value`` as 3 finite floats, or None (strings, bools, complex values and other shapes are not actions)."""
    if isinstance(value, (str, bytes)):
        return None
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        return None
    if array.dtype.kind not in "iuf" or array.shape != (3,):
        return None
    array = array.astype(float)
    return array if np.all(np.isfinite(array)) else None


def shown_action(value) -> str:
    """A short repr of a refused action."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 80 else text[:77] + "..."
