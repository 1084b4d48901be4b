"""A PettingZoo ``ParallelEnv`` over any scenario: every aircraft is an agent, the filter is the shield.

Agents are ``"aircraft_0"``, ``"aircraft_1"``, ... in the scenario's order. An action is the
aircraft's nominal command ``[v, omega, zeta]`` (m/s, rad/s, m/s), a ``Box`` equal to its actuator
box; with ``shield=True`` (the default) the scenario's safety filter turns the nominal commands
into safe ones at every physics step, with ``shield=False`` they are only clipped to the box.
Observations, rewards and the step rules are those of :mod:`safewing.envs.core`.

An agent terminates when it arrives (within ``arrival_radius`` of its goal); it then leaves the
fleet (nobody senses it, the filter no longer sees it). Every remaining agent is truncated when
the scenario's duration ``sim.duration`` is reached.

Infos (per agent, after a step): ``shield_changed`` (bool), ``shield_change`` and
``shield_change_max`` (mean and largest norm of the change over the step's physics steps, in
units of the actuator range of each input), ``min_barrier`` (smallest ``h~`` over its sensed
pairs during the step, m; ``inf`` when it sensed nobody or without shield), ``status`` (worst
filter status during the step: ``"unconstrained"``, ``"optimal"``, ``"fallback"``,
``"infeasible"`` or ``"recovery"``), ``min_separation`` (m), ``lost_separation`` and ``arrived`` (bools).
The fleet-level record of the last step (the commands flown at every physics step, the smallest
separation after each) is :attr:`SafewingParallelEnv.last_outcome`.

Example
-------
>>> from safewing.envs import SafewingParallelEnv
>>> env = SafewingParallelEnv("head-on", overrides=["sensing.range=350", "sim.duration=1"])
>>> observations, infos = env.reset(seed=0)
>>> env.agents
['aircraft_0', 'aircraft_1']
>>> actions = {agent: env.action_space(agent).high for agent in env.agents}
>>> observations, rewards, terminations, truncations, infos = env.step(actions)
>>> observations["aircraft_0"].shape
(45,)
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, cast

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from ..errors import ParameterError
from ..scenarios import Scenario
from .core import Fleet, Rewards, StepOutcome
from .render import FrameRenderer, HumanWindow
from .shell import FleetShell, as_action, shown_action

__all__ = ["SafewingParallelEnv"]


class SafewingParallelEnv(ParallelEnv):
    """Multi-agent fixed-wing traffic with the safety filter as a shield.

    Parameters
    ----------
    scenario : Scenario or str or Path
        A scenario object, a TOML file or a built-in name (``"circle-20"``).
    overrides : sequence of str
        ``"dotted.key=value"`` applied to a file or built-in (as ``--set`` on the command line).
    shield : bool
        True: the scenario's safety filter corrects the actions at every physics step;
        False (ablations): the actions are only clipped to the actuator box.
    neighbours : int
        K, the nearest sensed neighbours in an observation (padded and masked), >= 0.
    decision_dt : float
        Control period, s, a whole multiple of ``sim.dt``; an action is held for
        ``decision_dt / dt`` physics steps (default 0.1 s = 20 steps of 0.005 s).
    arrival_radius : float
        Distance to the goal at which an aircraft arrives and leaves, m.
    rewards : Rewards, optional
        Reward weights (default :class:`~safewing.envs.core.Rewards`).
    render_mode : {None, "rgb_array", "human"}
        ``"rgb_array"``: :meth:`render` returns frames; ``"human"``: a matplotlib window shows them
        at every reset and step.
    """

    metadata: ClassVar[dict] = {
        "name": "safewing_parallel_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 10,
    }

    def __init__(
        self,
        scenario: Scenario | str | Path,
        *,
        overrides=(),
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
        )
        self.render_mode = render_mode
        self.possible_agents = [f"aircraft_{i}" for i in range(self._shell.count)]
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        limits = self._shell.base.vehicle
        low, high = self._shell.observation_bounds()
        self._action_spaces = {
            agent: spaces.Box(limits.lower.astype(np.float32), limits.upper.astype(np.float32), dtype=np.float32)
            for agent in self.possible_agents
        }
        self._observation_spaces = {agent: spaces.Box(low, high, dtype=np.float32) for agent in self.possible_agents}
        self._generator: np.random.Generator | None = None
        self._renderer: FrameRenderer | None = None
        self._window: HumanWindow | None = None

    # ------------------------------------------------------------------ spaces and properties

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same object at every call)."""
        return self._observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The action space of ``agent``: its actuator box (the same object at every call)."""
        return self._action_spaces[self._check_agent(agent)]

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode (its formation expanded with the episode seed)."""
        return self._shell.scenario

    @property
    def decision_dt(self) -> float:
        """Control period, s."""
        return self._shell.decision_dt

    @property
    def max_decisions(self) -> int:
        """Decisions of a full episode: ``ceil(sim.steps / (decision_dt / dt))`` (the horizon is the duration)."""
        return self._shell.max_decisions

    @property
    def safety_filter(self):
        """The shield (or ``Unfiltered`` when ``shield=False``)."""
        return self._shell.rules.safety_filter

    @property
    def states(self) -> np.ndarray:
        """States (N, 4) of every aircraft (departed ones at their last state); a copy."""
        fleet = self._shell.fleet
        if fleet is None:
            raise ParameterError("states: expected reset() before, got a read on an unreset environment")
        return fleet.states.copy()

    @property
    def last_outcome(self) -> StepOutcome | None:
        """Fleet-level record of the last step (see :class:`~safewing.envs.core.StepOutcome`)."""
        return self._shell.last_outcome

    @property
    def episode_seed(self) -> int | None:
        """The seed the current episode's formation was expanded with."""
        return self._shell.episode_seed

    # ------------------------------------------------------------------ the API

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` re-expands the scenario's formation (identical seeds, identical runs)."""
        if seed is not None:
            self._generator, _ = seeding.np_random(seed)
            episode_seed = int(seed)
        elif self._generator is None:
            episode_seed = self._shell.base.sim.seed
            self._generator, _ = seeding.np_random(episode_seed)
        else:
            episode_seed = self._shell.next_seed(self._generator)
        obs = self._shell.reset(episode_seed)
        self.agents = self.possible_agents[:]
        if self._renderer is not None:
            self._renderer.start(cast(Fleet, self._shell.fleet))  # set by reset() above
        observations = {agent: obs[i] for i, agent in enumerate(self.possible_agents)}
        if self.render_mode == "human":
            self.render()
        info = {"scenario": self._shell.scenario.name, "seed": episode_seed}
        return observations, {agent: dict(info) for agent in self.agents}

    def step(self, actions: dict):
        """Hold every agent's action for one control period; returns the five PettingZoo dicts."""
        self._shell.check_can_step()  # refuses a step before reset() and after the episode ended
        if not isinstance(actions, dict):
            raise ParameterError(f"actions: expected a dict of agent -> action, got {type(actions).__name__}")
        live = set(self.agents)
        unknown = [agent for agent in actions if agent not in live]
        if unknown:
            raise ParameterError(f"actions: expected actions only for live agents, got one for {unknown[0]!r}")
        missing = [agent for agent in self.agents if agent not in actions] if len(actions) != len(live) else []
        if missing:
            raise ParameterError(f"actions: expected an action for every live agent, got none for {missing[0]!r}")
        agents = self.agents
        rows = [self._index[agent] for agent in agents]
        commands = np.zeros((self._shell.count, 3))
        commands[rows] = _commands(agents, actions)
        obs, outcome, reward, _ = self._shell.step(commands)
        arrived = outcome.arrived[rows].tolist()
        truncated = self._shell.truncated
        observations = dict(zip(agents, obs[rows], strict=True))
        rewards = dict(zip(agents, reward[rows].tolist(), strict=True))
        terminations = dict(zip(agents, arrived, strict=True))
        truncations = dict(zip(agents, [truncated and not done for done in arrived], strict=True))
        infos = dict(zip(agents, self._shell.infos(outcome, rows), strict=True))
        self.agents = [agent for agent, done in zip(agents, arrived, strict=True) if not (done or truncated)]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 frame with ``render_mode="rgb_array"``; the window with ``"human"``; else None."""
        if self.render_mode is None or self._shell.fleet is None:
            return None
        if self._renderer is None:
            self._renderer = FrameRenderer()
            self._renderer.start(self._shell.fleet)
        fleet = self._shell.fleet
        frame = self._renderer.frame(fleet, fleet.step * self._shell.rules.dt, self._shell.scenario.name)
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

    def state(self) -> np.ndarray:
        """Global state: every aircraft's ``[px, py, theta, pz, flying]``, float32, shape (N, 5)."""
        fleet = self._shell.fleet
        if fleet is None:
            raise ParameterError("state: expected reset() before, got a call on an unreset environment")
        return np.column_stack([fleet.states, fleet.active]).astype(np.float32)

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ParameterError(f"agent: expected one of 'aircraft_0'..'{self.possible_agents[-1]}', got {agent!r}")
        return agent


def _commands(agents: list[str], actions: dict) -> np.ndarray:
    """The actions of ``agents`` stacked into (n, 3) floats; a malformed one is named.

    Strings, bools and complex values are not read as numbers (``np.array`` would turn a
    ``[True, False, True]`` beside float arrays into ``[1.0, 0.0, 1.0]``).
    """
    values = [actions[agent] for agent in agents]
    if all(isinstance(value, np.ndarray) and value.dtype.kind in "iuf" and value.shape == (3,) for value in values):
        stacked = np.array(values, dtype=float)
        if np.all(np.isfinite(stacked)):
            return stacked
    commands = [as_action(value) for value in values]
    for agent, command in zip(agents, commands, strict=True):
        if command is None:
            raise ParameterError(
                f"actions[{agent!r}]: expected 3 finite numbers [v, omega, zeta], got {shown_action(actions[agent])}"
            )
    return np.array(commands, dtype=float)
