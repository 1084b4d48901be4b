"""A Gymnasium ``Env``: one learning aircraft (the ego) among scripted, filtered traffic.

The ego's action is its nominal command ``[v, omega, zeta]`` (a ``Box`` equal to its actuator
box), held for one control period; every other aircraft flies the scenario's nominal
controller, recomputed at every physics step, through the scenario's safety filter, as in
:func:`safewing.simulate`. ``shield`` applies to the ego only: with ``shield=False`` its command
is just clipped to the box (the traffic's filters still see it and avoid it as best they can,
but the decentralised guarantee assumes every aircraft is filtered, so losses are possible).
Observation, reward and info are the ego's (:mod:`safewing.envs.core`,
:mod:`safewing.envs.parallel`); the episode terminates when the ego arrives and is truncated at
the scenario's duration. Traffic that arrives leaves the fleet.

Example
-------
>>> from safewing.envs import SafewingEgoEnv
>>> env = SafewingEgoEnv("circle-20", overrides=["sim.duration=1"])
>>> observation, info = env.reset(seed=0)
>>> observation.shape
(45,)
>>> observation, reward, terminated, truncated, info = env.step(env.action_space.high)
>>> info["status"]
'unconstrained'
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np
from gymnasium import spaces

from ..errors import ParameterError
from ..scenarios import Scenario
from .core import Fleet, Rewards, StepOutcome
from .render import FrameRenderer, HumanWindow
from .shell import FleetShell, as_action, shown_action

__all__ = ["SafewingEgoEnv"]


class SafewingEgoEnv(gymnasium.Env):
    """One learning aircraft among scripted traffic.

    Parameters
    ----------
    scenario : Scenario or str or Path
        A scenario object, a TOML file or a built-in name.
    overrides : sequence of str
        ``"dotted.key=value"`` applied to a file or built-in.
    ego : int
        Index of the learning aircraft in the scenario.
    shield : bool
        Filter the ego's command (True) or only clip it to the box (False).
    neighbours, decision_dt, arrival_radius, rewards, render_mode
        As in :class:`~safewing.envs.parallel.SafewingParallelEnv`.
    """

    # gymnasium.Env declares metadata as an instance attribute, so no ClassVar here
    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        scenario: Scenario | str | Path,
        *,
        overrides=(),
        ego: int = 0,
        shield: bool = True,
        neighbours: int = 6,
        decision_dt: float = 0.1,
        arrival_radius: float = 50.0,
        rewards: Rewards | None = None,
        render_mode: str | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ParameterError(f"render_mode: expected None, 'rgb_array' or 'human', got {render_mode!r}")
        self._shell = FleetShell(
            scenario,
            overrides=overrides,
            shield=shield,
            neighbours=neighbours,
            decision_dt=decision_dt,
            arrival_radius=arrival_radius,
            rewards=rewards,
            ego=ego,
        )
        self.ego = cast(int, self._shell.ego)  # the shell was given an ego (an int), so it is set
        self.render_mode = render_mode
        limits = self._shell.base.vehicle
        self.action_space = spaces.Box(
            limits.lower.astype(np.float32), limits.upper.astype(np.float32), dtype=np.float32
        )
        low, high = self._shell.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._renderer: FrameRenderer | None = None
        self._window: HumanWindow | None = None

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        return self._shell.scenario

    @property
    def decision_dt(self) -> float:
        """Control period, s."""
        return self._shell.decision_dt

    @property
    def states(self) -> np.ndarray:
        """States (N, 4) of every aircraft; a copy."""
        fleet = self._shell.fleet
        if fleet is None:
            raise ParameterError("states: expected reset() before, got a read on an unreset environment")
        return fleet.states.copy()

    @property
    def last_outcome(self) -> StepOutcome | None:
        """Fleet-level record of the last step."""
        return self._shell.last_outcome

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` re-expands the scenario's formation."""
        if seed is None and self._np_random is None:
            seed = self._shell.base.sim.seed
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else self._shell.next_seed(self.np_random)
        obs = self._shell.reset(episode_seed)
        if self._renderer is not None:
            self._renderer.start(cast(Fleet, self._shell.fleet))  # set by reset() above
        if self.render_mode == "human":
            self.render()
        return obs[self.ego], {"scenario": self._shell.scenario.name, "seed": episode_seed}

    def step(self, action):
        """Hold the ego's action for one control period."""
        self._shell.check_can_step()  # refuses a step before reset() and after the episode ended
        command = as_action(action)
        if command is None:
            raise ParameterError(f"action: expected 3 finite numbers [v, omega, zeta], got {shown_action(action)}")
        commands = np.zeros((self._shell.count, 3))
        commands[self.ego] = command
        obs, outcome, reward, _ = self._shell.step(commands)
        terminated = bool(outcome.arrived[self.ego])
        truncated = self._shell.truncated and not terminated
        self._shell.ended = self._shell.ended or terminated or truncated
        if self.render_mode == "human":
            self.render()
        return obs[self.ego], float(reward[self.ego]), terminated, truncated, self._shell.info(outcome, self.ego)

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 frame with ``render_mode="rgb_array"``; the window with ``"human"``; else None."""
        if self.render_mode is None or self._shell.fleet is None:
            return None
        if self._renderer is None:
            self._renderer = FrameRenderer()
            self._renderer.start(self._shell.fleet)
        fleet = self._shell.fleet
        frame = self._renderer.frame(
            fleet, fleet.step * self._shell.rules.dt, f"{self._shell.scenario.name} ego {self.ego}"
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow(self.metadata["render_fps"])
        self._window.show(frame)
        return None

    def close(self) -> None:
        """Release the figure (and close the window of ``render_mode="human"``)."""
        self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None
