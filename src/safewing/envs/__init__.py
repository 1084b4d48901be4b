"""Reinforcement-learning environments with the safety filter as a shield (extra ``safewing[rl]``).

* :class:`SafewingParallelEnv` — PettingZoo ``ParallelEnv``: every aircraft of a scenario is an
  agent whose action is its nominal command; the scenario's filter makes it safe.
* :class:`SafewingEgoEnv` — Gymnasium ``Env``: one learning aircraft among scripted traffic.
* :mod:`safewing.envs.core` — the pure functions under both (fleet state, one decision step,
  observations, rewards); they need numpy and scipy only.

Both are built on :func:`safewing.sim.advance`, seeded through ``reset(seed=...)`` and render
``rgb_array`` frames.
"""

try:
    import gymnasium  # noqa: F401
    import pettingzoo  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised in a subprocess by the tests
    raise ImportError(
        f"safewing.envs needs the optional extra safewing[rl] (gymnasium, pettingzoo): "
        f"pip install 'safewing[rl]' ({exc})"
    ) from exc

from .core import Rewards, StepOutcome
from .parallel import SafewingParallelEnv
from .single import SafewingEgoEnv

__all__ = ["Rewards", "SafewingEgoEnv", "SafewingParallelEnv", "StepOutcome"]
