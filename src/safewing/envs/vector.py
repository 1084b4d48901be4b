"""A native Gymnasium ``VectorEnv``: ``num_envs`` ego worlds packed into one fleet per physics step.

Each world is one episode of :class:`~safewing.envs.single.SafewingEgoEnv` (the same scenario,
ego, shield, observation, reward and infos); world ``w`` with seed ``s`` flies exactly what a
single environment reset with ``s`` flies (tested, every observation, reward and flag). When
the compiled engine flies the shield (:func:`safewing.envs.shell.compiled_engine`) every
physics step of all the worlds is one engine call (:func:`safewing.envs.core.transition_worlds`),
with a world id per aircraft so that aircraft of different worlds never sense each other; else
each world steps alone (the same results, without the speed).

Gymnasium 1.x vector semantics: batched spaces (actions ``(num_envs, 3)``, observations
``(num_envs, 9 + 6 K)``), rewards, terminations and truncations as arrays, infos as a dict of
arrays with a ``"_key"`` mask each (as :class:`gymnasium.vector.SyncVectorEnv` builds them),
and autoreset: ``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP``
(the default: the step after a world's episode ended resets it, with reward 0 and its reset
info) or ``AutoresetMode.SAME_STEP`` (``autoreset_mode="same_step"``:
the ending step returns the new episode's observation, the last one in ``info["final_obs"]``).
``reset(seed=s)`` seeds world ``w`` with ``s + w`` (a list gives each world's); a later reset
without a seed draws each world's next seed from its own generator, as the single environment
does. The first ``reset()`` without a seed seeds world ``w`` with ``sim.seed + w``.

Example
-------
>>> import gymnasium, safewing.envs
>>> envs = gymnasium.make_vec("safewing/Ego-v0", num_envs=3, vectorization_mode="vector_entry_point",
...                           scenario="circle-20", overrides=["sim.duration=1"])
>>> observations, infos = envs.reset(seed=0)
>>> observations.shape, infos["seed"].tolist()
((3, 45), [0, 1, 2])
>>> observations, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
>>> rewards.shape, infos["status"].tolist()
((3,), ['unconstrained', 'unconstrained', 'unconstrained'])
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, cast

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..controllers import AltitudeLayers, Arrive, GoAround, HeadingController, PointController
from ..errors import ParameterError
from ..scenarios import Scenario
from .core import Fleet, Rewards, observe_egos, reward, transition_worlds
from .shell import FleetShell

__all__ = ["SafewingEgoVectorEnv"]

_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


class SafewingEgoVectorEnv(VectorEnv):
    """``num_envs`` worlds of the ego environment, stepped together.

    Parameters
    ----------
    scenario : Scenario or str or Path
        A scenario object, a TOML file or a built-in name (default ``circle-20``).
    num_envs : int
        Worlds, >= 1.
    overrides, ego, shield, neighbours, decision_dt, arrival_radius, rewards
        As in :class:`~safewing.envs.single.SafewingEgoEnv`.
    autoreset_mode : str or gymnasium.vector.AutoresetMode
        ``"next_step"`` (default) or ``"same_step"``.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path = "circle-20",
        num_envs: int = 1,
        *,
        overrides=(),
        ego: int = 0,
        shield: bool = True,
        neighbours: int = 6,
        decision_dt: float = 0.1,
        arrival_radius: float = 50.0,
        rewards: Rewards | None = None,
        autoreset_mode: str | AutoresetMode = "next_step",
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ParameterError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        mode = autoreset_mode if isinstance(autoreset_mode, AutoresetMode) else _MODES.get(str(autoreset_mode))
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ParameterError(f"autoreset_mode: expected 'next_step' or 'same_step', got {autoreset_mode!r}")
        template = FleetShell(
            scenario,
            overrides=overrides,
            shield=shield,
            neighbours=neighbours,
            decision_dt=decision_dt,
            arrival_radius=arrival_radius,
            rewards=rewards,
            ego=ego,
        )
        self.num_envs = int(num_envs)
        self.ego = cast(int, template.ego)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        # One shell per world: the scenario, rules and engine are shared (immutable, or scratch only).
        self._shells = [copy.copy(template) for _ in range(self.num_envs)]
        # Packed: one engine call per physics step; the worlds' clocks differ, so the traffic's
        # controller must not read the time.
        self.packed = template.engine is not None and (self.num_envs == 1 or _rowwise(template.rules.controller))
        limits = template.base.vehicle
        self.single_action_space = spaces.Box(
            limits.lower.astype(np.float32), limits.upper.astype(np.float32), dtype=np.float32
        )
        low, high = template.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._generators: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._observations = np.zeros((self.num_envs, *self.single_observation_space.shape), dtype=np.float32)

    @property
    def scenario(self) -> Scenario:
        """The scenario (world 0's current episode)."""
        return self._shells[0].scenario

    @property
    def decision_dt(self) -> float:
        """Control period, s."""
        return self._shells[0].decision_dt

    def world_states(self, w: int) -> np.ndarray:
        """States (N, 4) of every aircraft of world ``w``; a copy."""
        fleet = self._shells[w].fleet
        if fleet is None:
            raise ParameterError("states: expected reset() before, got a read on an unreset environment")
        return fleet.states.copy()

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every world (or those of ``options["reset_mask"]``); ``seed`` as the module docstring says."""
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + w for w in range(self.num_envs)]
        elif isinstance(seed, (list, tuple)) and len(seed) == self.num_envs:
            seeds = list(seed)
        else:
            raise ParameterError(f"seed: expected None, an integer or a list of {self.num_envs} seeds, got {seed!r}")
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ParameterError(
                    f"options.reset_mask: expected a bool array of shape ({self.num_envs},) with a True, "
                    f"got {options['reset_mask']!r}"
                )
        infos: dict[str, Any] = {}
        for w in np.flatnonzero(mask).tolist():
            self._observations[w], info = self._reset_world(w, seeds[w])
            infos = self._add_info(infos, info, w)
            self._autoreset[w] = False
        return self._observations.copy(), infos

    def _reset_world(self, w: int, seed: int | None) -> tuple[np.ndarray, dict]:
        shell = self._shells[w]
        if seed is None and self._generators[w] is None:
            seed = shell.base.sim.seed + w
        if seed is not None:
            self._generators[w] = seeding.np_random(int(seed))[0]
            episode_seed = int(seed)
        else:
            episode_seed = shell.next_seed(cast(np.random.Generator, self._generators[w]))
        obs = shell.reset(episode_seed)
        return obs[self.ego], {"scenario": shell.scenario.name, "seed": episode_seed}

    def step(self, actions):
        """Hold each world's ego action for one control period (autoreset as ``metadata`` says)."""
        for w, shell in enumerate(self._shells):
            if shell.fleet is None:
                raise ParameterError(
                    f"step: expected reset() before the first step, got a step on an unreset world {w}"
                )
        array = np.asarray(actions) if not isinstance(actions, (str, bytes)) else None
        if array is None or array.shape != (self.num_envs, 3) or array.dtype.kind not in "iuf":
            shape = None if array is None else array.shape
            raise ParameterError(f"actions: expected an array ({self.num_envs}, 3) of numbers, got shape {shape}")
        array = array.astype(float)
        bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
        if bad.size:
            w = int(bad[0])
            raise ParameterError(f"actions[{w}]: expected 3 finite numbers [v, omega, zeta], got {array[w].tolist()}")
        same_step = self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        rewards = np.zeros(self.num_envs)
        terminations = np.zeros(self.num_envs, dtype=bool)
        truncations = np.zeros(self.num_envs, dtype=bool)
        resetting = self._autoreset.copy() if not same_step else np.zeros(self.num_envs, dtype=bool)
        stepping = np.flatnonzero(~resetting).tolist()
        infos: dict[str, Any] = {}
        results = self._advance(stepping, array)
        step_infos: dict[int, dict] = {}
        for w, (obs, value, terminated, truncated, info) in zip(stepping, results, strict=True):
            self._observations[w] = obs
            rewards[w], terminations[w], truncations[w] = value, terminated, truncated
            step_infos[w] = info
        if len(stepping) == self.num_envs and not (same_step and (terminations | truncations).any()):
            # Every world stepped and none resets: the columns at once (what _add_info builds).
            listed = [step_infos[w] for w in range(self.num_envs)]
            for key, value in listed[0].items():
                dtype = object if isinstance(value, str) else type(value)
                infos[key] = np.array([info[key] for info in listed], dtype=dtype)
                infos[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
            self._autoreset = terminations | truncations
            return self._observations.copy(), rewards, terminations, truncations, infos
        for w in range(self.num_envs):
            if resetting[w]:
                self._observations[w], info = self._reset_world(w, None)
            else:
                info = step_infos[w]
                if same_step and (terminations[w] or truncations[w]):
                    infos = self._add_info(infos, {"final_obs": self._observations[w].copy(), "final_info": info}, w)
                    self._observations[w], info = self._reset_world(w, None)
            infos = self._add_info(infos, info, w)
        self._autoreset = terminations | truncations
        return self._observations.copy(), rewards, terminations, truncations, infos

    def _advance(self, worlds: list[int], actions: np.ndarray) -> list[tuple]:
        """One decision of ``worlds``: (observation, reward, terminated, truncated, info) of each."""
        if not worlds:
            return []
        shells = [self._shells[w] for w in worlds]
        fleets = [cast(Fleet, shell.fleet) for shell in shells]
        count = shells[0].count
        commands = []
        for w in worlds:
            command = np.zeros((count, 3))
            command[self.ego] = actions[w]
            commands.append(command)
        if self.packed:
            stepped = transition_worlds(fleets, commands, shells[0].rules, shells[0].engine)
            # Every stepping world's ego observation in one call (the ego flew: it is an observer).
            seen = observe_egos(
                np.concatenate([next_fleet.states for next_fleet, _ in stepped]),
                np.concatenate([next_fleet.goals for next_fleet, _ in stepped]),
                np.full(len(worlds), self.ego),
                np.concatenate([next_fleet.active for next_fleet, _ in stepped]),
                shells[0].sensing_range,
                shells[0].neighbours,
            )
        else:
            stepped, rows = [], []
            for shell, command in zip(shells, commands, strict=True):
                observations, outcome, _, _ = shell.step(command)
                stepped.append((cast(Fleet, shell.fleet), outcome))
                rows.append(observations[self.ego])
            seen = np.array(rows)
        out = []
        for k, (shell, (next_fleet, outcome)) in enumerate(zip(shells, stepped, strict=True)):
            shell.fleet, shell.last_outcome = next_fleet, outcome
            terminated = bool(outcome.arrived[self.ego])
            truncated = shell.truncated and not terminated
            shell.ended = shell.truncated or not next_fleet.active.any() or terminated or truncated
            value = float(reward(outcome, shell.rewards)[self.ego])
            out.append((seen[k], value, terminated, truncated, shell.info(outcome, self.ego)))
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no render, no subprocess)."""


def _rowwise(controller) -> bool:
    """Whether ``controller`` reads no time and gives each aircraft's command from its own row only
    (so the worlds, at different times, can share one call): the point and heading controllers,
    on altitude layers, with go-around and the arc approach."""
    while type(controller) in (AltitudeLayers, GoAround, Arrive):
        controller = controller.inner
    return type(controller) in (PointController, HeadingController)
