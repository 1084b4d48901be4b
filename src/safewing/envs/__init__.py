"""Reinforcement-learning environments with the safety filter as a shield (extra ``safewing[rl]``).

* :class:`SafewingParallelEnv` — PettingZoo ``ParallelEnv``: every aircraft of a scenario is an
  agent whose action is its nominal command; the scenario's filter makes it safe.
* :class:`SafewingEgoEnv` — Gymnasium ``Env``: one learning aircraft among scripted traffic.
* :class:`SafewingEgoVectorEnv` — Gymnasium ``VectorEnv``: ``num_envs`` ego worlds packed into
  one engine call per physics step (``gymnasium.make_vec(EGO_ID, num_envs=...)``).
* :mod:`safewing.envs.core` — the pure functions under both (fleet state, one decision step,
  observations, rewards); they need numpy and scipy only.

Both are built on :func:`safewing.sim.advance`, seeded through ``reset(seed=...)`` (the info
of a reset names the scenario and the episode's seed) and render ``rgb_array`` frames or a
``human`` window.

Importing this package registers the ego environment with Gymnasium as :data:`EGO_ID`
(``gymnasium.make("safewing/Ego-v0", scenario="head-on")``, or without the import
``gymnasium.make("safewing.envs:safewing/Ego-v0")``); :func:`parallel_env` is the PettingZoo-style
constructor, and :func:`normalize` rescales the ego environment's spaces to ``[-1, 1]``.
"""

try:
    import gymnasium
    import pettingzoo  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised in a subprocess by the tests
    raise ImportError(
        f"safewing.envs needs the optional extra safewing[rl] (gymnasium, pettingzoo): "
        f"pip install 'safewing[rl]' ({exc})"
    ) from exc

from .core import Rewards, StepOutcome
from .parallel import SafewingParallelEnv
from .single import SafewingEgoEnv
from .vector import SafewingEgoVectorEnv
from .wrappers import normalize

__all__ = [
    "EGO_ID",
    "Rewards",
    "SafewingEgoEnv",
    "SafewingEgoVectorEnv",
    "SafewingParallelEnv",
    "StepOutcome",
    "normalize",
    "parallel_env",
]

#: The Gymnasium id of :class:`SafewingEgoEnv` (its default scenario: the built-in ``circle-20``).
EGO_ID = "safewing/Ego-v0"
if EGO_ID not in gymnasium.registry:
    gymnasium.register(
        id=EGO_ID,
        entry_point="safewing.envs.single:SafewingEgoEnv",
        vector_entry_point="safewing.envs.vector:SafewingEgoVectorEnv",
        kwargs={"scenario": "circle-20"},
    )


def parallel_env(scenario="circle-20", **options) -> SafewingParallelEnv:
    """PettingZoo's constructor convention: ``safewing.envs.parallel_env(scenario, **options)``.

    Parameters
    ----------
    scenario : Scenario or str or Path
        A scenario object, a TOML file or a built-in name (default ``circle-20``).
    **options
        The keywords of :class:`SafewingParallelEnv`.
    """
    return SafewingParallelEnv(scenario, **options)
