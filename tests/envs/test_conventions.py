"""The environments keep Gymnasium's and PettingZoo's conventions: registration, reset info, render modes, spaces."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import safewing.envs as envs  # noqa: E402

SHORT = ["sim.duration=1"]


def test_the_ego_env_is_registered_and_passes_the_checker():
    env = gymnasium.make(envs.EGO_ID, scenario="circle-20", overrides=SHORT)
    assert isinstance(env.unwrapped, envs.SafewingEgoEnv)
    check_env(env.unwrapped, skip_render_check=True)
    observation, info = env.reset(seed=3)
    assert info == {"scenario": "circle-20", "seed": 3}
    assert env.observation_space.contains(observation)
    env.close()


def test_the_module_form_registers_without_an_import():
    env = gymnasium.make("safewing.envs:safewing/Ego-v0", overrides=SHORT)
    assert env.unwrapped.scenario.name == "circle-20"  # the registered default scenario
    env.close()


def test_the_parallel_constructor_and_its_reset_info():
    from pettingzoo.test import parallel_api_test

    env = envs.parallel_env("head-on", overrides=["sim.duration=1"])
    assert isinstance(env, envs.SafewingParallelEnv)
    _, infos = env.reset(seed=5)
    assert set(infos) == set(env.agents)
    assert all(info == {"scenario": "head-on", "seed": 5} for info in infos.values())
    parallel_api_test(envs.parallel_env("head-on", overrides=["sim.duration=1"]), num_cycles=5)


MAKERS = {"ego": envs.SafewingEgoEnv, "parallel": envs.parallel_env}


@pytest.mark.parametrize("kind", sorted(MAKERS))
def test_human_render_draws_the_same_frames_into_a_window(kind):
    human = MAKERS[kind]("head-on", overrides=SHORT, render_mode="human")
    frames = MAKERS[kind]("head-on", overrides=SHORT, render_mode="rgb_array")
    human.reset(seed=1)
    frames.reset(seed=1)
    window = human._window
    assert window is not None  # reset() rendered, as Gymnasium's human mode does
    assert np.array_equal(np.asarray(window.image.get_array()), frames.render())
    assert human.render() is None
    human.close()
    assert human._window is None


def test_a_bad_render_mode_is_refused_in_one_line():
    with pytest.raises(ValueError, match="render_mode: expected None, 'rgb_array' or 'human', got 'ansi'"):
        envs.SafewingEgoEnv("head-on", overrides=SHORT, render_mode="ansi")


def test_normalized_spaces_map_onto_the_actuator_box_and_unit_observations():
    base = envs.SafewingEgoEnv("circle-20", overrides=SHORT)
    env = envs.normalize(base)
    assert np.array_equal(env.action_space.low, -np.ones(3)) and np.array_equal(env.action_space.high, np.ones(3))
    assert env.observation_space.low.min() >= -1.0 and env.observation_space.high.max() <= 1.0
    check_env(env, skip_render_check=True)
    observation, _ = env.reset(seed=2)
    raw, _ = envs.SafewingEgoEnv("circle-20", overrides=SHORT).reset(seed=2)
    scale = np.maximum(np.abs(base.observation_space.low), np.abs(base.observation_space.high))
    assert np.allclose(observation * scale, raw, rtol=1e-6)
    twin = envs.SafewingEgoEnv("circle-20", overrides=SHORT)
    twin.reset(seed=2)
    _, reward, *_ = env.step(np.array([1.0, -1.0, 0.0], dtype=np.float32))  # v_max, -omega_max, level
    _, expected, *_ = twin.step(np.array([twin.action_space.high[0], twin.action_space.low[1], 0.0], dtype=np.float32))
    assert reward == pytest.approx(expected)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["wind.speed_mps=8", "wind.turbulence='moderate'"], "wind: expected still air"),
        (['vehicle.model="jsbsim"'], 'vehicle.model: expected "kinematic"'),
    ],
)
def test_what_the_environments_do_not_fly_is_refused_not_ignored(overrides, message):
    for make in (envs.SafewingEgoEnv, envs.parallel_env):
        with pytest.raises(ValueError, match=message) as info:
            make("head-on", overrides=[*SHORT, *overrides])
        assert "\n" not in str(info.value)
