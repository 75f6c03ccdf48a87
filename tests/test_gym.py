"""The Gymnasium adapters (``mjx_dex.gym``): Gymnasium's own ``check_env`` on every task,
and the vector adapter's next-step autoreset, time-outs, spaces and determinism.

Compiled programs: each task's unbatched reset and step, and hand_block's batched pair."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from mjx_dex import gym, tasks

# The tasks' observations are unbounded, which check_env warns of; any other warning fails.
UNBOUNDED_WARNING = r".*A Box observation space (minimum|maximum) value is -?infinity"
HAND_VELOCITIES = slice(24, 48)  # of hand_block's obs["state"]; zero after a reset


@pytest.mark.parametrize("name", tasks.list_tasks())
def test_check_env(name):
    env = gym.make(name)
    assert isinstance(env, gymnasium.Env)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", module="gymnasium")
        warnings.filterwarnings("ignore", UNBOUNDED_WARNING)
        check_env(env, skip_render_check=True)

    first, _ = env.reset(seed=7)
    assert all(np.array_equal(first[key], value) for key, value in env.reset(seed=7)[0].items())
    assert not np.array_equal(first["state"], env.reset(seed=8)[0]["state"])
    with pytest.raises(ValueError, match=r"shape \(\d+,\), got shape \(3, \d+\)"):
        env.step(np.zeros((3, *env.action_space.shape)))
    assert env._reset._cache_size() == 1 and env._step._cache_size() == 1


def test_make_refuses_bad_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        gym.make("space_grasp", num_envs=0)
    with pytest.raises(ValueError, match="need a task name"):
        gym.make(tasks.make("space_grasp"), episode_length=5)
    env = gym.make("space_grasp", num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.action_space.sample())
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"reset_mask": np.ones(2, bool)})


def test_vector_next_step_autoreset():
    episode_length, num_envs, num_steps = 10, 4, 100
    env = gym.make("hand_block", num_envs=num_envs, episode_length=episode_length)
    assert isinstance(env, gymnasium.vector.VectorEnv)
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert env.single_action_space == spaces.Box(-1.0, 1.0, (20,), np.float32)
    assert env.single_observation_space["state"].shape == (72,)

    first, info = env.reset(seed=0)
    assert first in env.observation_space
    metrics = {key for key in info if not key.startswith("_")}
    assert {f"_{key}" for key in metrics} == set(info) - metrics
    env.action_space.seed(0)
    steps = np.zeros(num_envs, int)  # a model of each environment's step counter
    ended = np.zeros(num_envs, bool)
    terminations = np.zeros(num_envs, int)
    truncations = np.zeros(num_envs, int)
    for _ in range(num_steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert reward.shape == terminated.shape == truncated.shape == (num_envs,)
        assert (reward.dtype, terminated.dtype, truncated.dtype) == (np.float64, np.bool_, np.bool_)
        assert set(info) == {*metrics, *(f"_{key}" for key in metrics)}
        assert all(info[key].shape == (num_envs,) and info[key].dtype == np.float32 for key in metrics)

        # The environments that ended at the previous step were reset, their actions ignored.
        steps = np.where(ended, 0, steps + 1)
        np.testing.assert_array_equal(env.elapsed_steps, steps)
        assert np.all(reward[ended] == 0.0) and not terminated[ended].any() and not truncated[ended].any()
        assert np.all(obs["state"][ended, HAND_VELOCITIES] == 0.0)
        assert np.all(np.any(obs["state"][~ended, HAND_VELOCITIES] != 0.0, axis=-1))
        np.testing.assert_array_equal(truncated, steps == episode_length)
        ended = terminated | truncated
        terminations += terminated
        truncations += truncated

    # Without terminations, an episode takes episode_length steps plus the resetting one.
    never_terminated = terminations == 0
    assert never_terminated.any()
    assert np.all(truncations[never_terminated] == num_steps // (episode_length + 1))

    again, _ = env.reset(seed=0)
    assert all(np.array_equal(first[key], again[key]) for key in first)
    assert not np.array_equal(first["state"][0], first["state"][1])  # each environment has its own key
    with pytest.raises(ValueError, match=r"shape \(4, 20\), got shape \(20,\)"):
        env.step(np.zeros(20))
    assert env._reset._cache_size() == 1 and env._step._cache_size() == 1
