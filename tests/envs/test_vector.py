"""The vector environment: Gymnasium's vector conventions, and each world is the single environment."""

from __future__ import annotations

import dataclasses
import doctest
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import envs_scenarios
import gymnasium
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import safewing.envs as envs
import safewing.envs.vector
from safewing.errors import ParameterError

# Six aircraft converging on 100 m, 1.5 s episodes (15 decisions): the ego arrives within 172 m
# of its goal in some episodes (terminated) and not in others (truncated), so autoreset is seen.
OPTIONS = {"ego": 1, "decision_dt": 0.1, "arrival_radius": 172.0}


def scenario(nominal=None, **sim):
    sections = {} if nominal is None else {"nominal": nominal}
    base = envs_scenarios.converging_circle(count=6, radius=100.0, duration=1.5, **sections)
    return dataclasses.replace(base, sim=dataclasses.replace(base.sim, **sim)) if sim else base


def run_both(vector, sync, steps, seed):
    """Step both with the same random actions; every output must be the same bits."""
    assert vector.single_action_space == sync.single_action_space
    assert vector.single_observation_space == sync.single_observation_space
    assert vector.action_space == sync.action_space and vector.observation_space == sync.observation_space
    a, info_a = vector.reset(seed=seed)
    b, info_b = sync.reset(seed=seed)
    assert data_equivalence(a, b, exact=True) and data_equivalence(info_a, info_b, exact=True)
    vector.action_space.seed(seed)
    ended = {"terminated": 0, "truncated": 0}
    for _ in range(steps):
        actions = vector.action_space.sample()
        one, two = vector.step(actions), sync.step(actions)
        for x, y in zip(one, two, strict=True):
            assert data_equivalence(x, y, exact=True), (x, y)
        assert vector.observation_space.contains(one[0])
        ended["terminated"] += int(one[2].sum())
        ended["truncated"] += int(one[3].sum())
    return ended


# The product's controller (one engine call per physics step) and the bare point controller (one
# compiled call per decision of every world).
POINT = {"layer_spacing": 0.0, "approach": "direct"}


@pytest.mark.parametrize("nominal", [None, POINT], ids=["product", "point"])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_each_world_is_the_single_env_with_its_seed(mode, nominal):
    # The worlds fly the same circle at the same place: any sensing across worlds would change them.
    count = 4
    vector = envs.SafewingEgoVectorEnv(scenario(nominal), count, autoreset_mode=mode, **OPTIONS)
    assert vector.packed and vector.metadata["autoreset_mode"] == mode
    sync = SyncVectorEnv(
        [lambda: envs.SafewingEgoEnv(scenario(nominal), **OPTIONS) for _ in range(count)], autoreset_mode=mode
    )
    ended = run_both(vector, sync, steps=40, seed=7)
    assert ended["terminated"] > 0 and ended["truncated"] > 0


def test_the_unpacked_path_is_the_single_env_too():
    # sim.engine = "reference": no compiled engine, each world steps alone.
    vector = envs.SafewingEgoVectorEnv(scenario(engine="reference"), 3, **OPTIONS)
    assert not vector.packed
    sync = SyncVectorEnv([lambda: envs.SafewingEgoEnv(scenario(engine="reference"), **OPTIONS) for _ in range(3)])
    run_both(vector, sync, steps=20, seed=3)


def test_make_vec_builds_it_and_gymnasium_accepts_its_metadata():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # make_vec warns on missing or mistyped autoreset metadata
        vector = gymnasium.make_vec(
            envs.EGO_ID, num_envs=5, vectorization_mode="vector_entry_point", overrides=["sim.duration=1"]
        )
    assert isinstance(vector, envs.SafewingEgoVectorEnv) and vector.num_envs == 5
    assert vector.scenario.name == "circle-20" and vector.spec.id == envs.EGO_ID
    # Gymnasium's vector wrappers take it (the observation wrappers need NEXT_STEP autoreset).
    wrapped = gymnasium.wrappers.vector.NormalizeObservation(gymnasium.wrappers.vector.RecordEpisodeStatistics(vector))
    observations, infos = wrapped.reset(seed=0)
    assert observations.shape == (5, 45) and infos["seed"].tolist() == [0, 1, 2, 3, 4]
    observations, rewards, *_ = wrapped.step(wrapped.action_space.sample())
    assert rewards.dtype == np.float64 and rewards.shape == (5,)
    vector.close()


def test_resets_are_seeded_per_world():
    vector = envs.SafewingEgoVectorEnv(scenario(), 3, **OPTIONS)
    first, infos = vector.reset()
    assert infos["seed"].tolist() == [1, 2, 3]  # sim.seed + w before any explicit seed
    again, _ = vector.reset(seed=[1, 2, 3])
    np.testing.assert_array_equal(first, again)
    _, infos = vector.reset(options={"reset_mask": np.array([False, True, False])})
    assert infos["_seed"].tolist() == [False, True, False]
    single = envs.SafewingEgoEnv(scenario(), **OPTIONS)
    single.reset(seed=2)
    _, info = single.reset()
    assert infos["seed"][1] == info["seed"]  # the next seed from the world's own generator


def test_bad_input_is_refused_in_one_line():
    with pytest.raises(ParameterError, match="num_envs: expected an integer >= 1, got 0"):
        envs.SafewingEgoVectorEnv(scenario(), 0)
    with pytest.raises(ParameterError, match="autoreset_mode: expected 'next_step' or 'same_step'"):
        envs.SafewingEgoVectorEnv(scenario(), 2, autoreset_mode="disabled")
    vector = envs.SafewingEgoVectorEnv(scenario(), 2)
    with pytest.raises(ParameterError, match="step: expected reset"):
        vector.step(np.zeros((2, 3)))
    vector.reset(seed=0)
    with pytest.raises(ParameterError, match=r"actions: expected an array \(2, 3\) of numbers, got shape \(3,\)"):
        vector.step(np.zeros(3))
    with pytest.raises(ParameterError, match=r"actions\[1\]: expected 3 finite numbers"):
        vector.step(np.array([[20.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))


def test_docstring_example():
    result = doctest.testmod(safewing.envs.vector, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
