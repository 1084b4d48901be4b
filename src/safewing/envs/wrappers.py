"""Normalised spaces for the ego environment: actions and observations in ``[-1, 1]``.

Learning code usually wants both spaces of order one. :func:`normalize` composes Gymnasium's own
wrappers: :class:`gymnasium.wrappers.RescaleAction` maps ``[-1, 1]^3`` affinely onto the actuator
box ``[v_min, v_max] x [-omega_max, omega_max] x [-zeta_max, zeta_max]``, and
:class:`gymnasium.wrappers.TransformObservation` divides every observation entry by the larger
magnitude of its bounds (the episode's length bound for lengths, 1 for cosines, sines and the
presence flags), so the observation space becomes ``[-1, 1]`` (``[0, 1]`` for the flags). The
wrapped environment is the same environment: ``unwrapped`` reaches it and its shield is unchanged.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import RescaleAction, TransformObservation

from ..errors import ParameterError

__all__ = ["normalize"]


def normalize(env: gymnasium.Env) -> gymnasium.Env:
    """The environment with actions and observations rescaled to ``[-1, 1]`` (module docstring).

    Parameters
    ----------
    env : gymnasium.Env
        A :class:`~safewing.envs.SafewingEgoEnv` (or any wrapper of one) with ``Box`` spaces.

    Returns
    -------
    gymnasium.Env
        ``TransformObservation(RescaleAction(env, -1, 1), ...)``.
    """
    if not isinstance(env.action_space, spaces.Box) or not isinstance(env.observation_space, spaces.Box):
        raise ParameterError(f"env: expected Box action and observation spaces, got {env.action_space!r}")
    low, high = env.observation_space.low, env.observation_space.high
    scale = np.maximum(np.abs(low), np.abs(high)).astype(np.float32)
    if not np.all(np.isfinite(scale)) or not np.all(scale > 0):
        raise ParameterError("env: expected finite, non-zero observation bounds to normalise by")
    rescaled = RescaleAction(env, min_action=np.float32(-1.0), max_action=np.float32(1.0))
    space = spaces.Box((low / scale).astype(np.float32), (high / scale).astype(np.float32), dtype=np.float32)
    return TransformObservation(rescaled, lambda obs: (obs / scale).astype(np.float32), space)
