"""Each reward stream divided by the running std of its own discounted return (agents.reward_scale), by hand."""

import jax.numpy as jnp
import numpy as np

from mjx_dex import normalization
from mjx_dex.agents import reward_scale


def test_each_stream_is_divided_by_the_std_of_its_own_return():
    # two streams, one env, two steps; an episode ends after step 0; discount 1
    rewards = jnp.array([[[3.0, 3.0]], [[1.0, 1.0]]])  # (time, envs, streams)
    ends, weights = jnp.array([[1.0], [0.0]]), jnp.ones((2, 1))
    scaled, state = reward_scale.scale_rewards(reward_scale.init(1, 2), rewards, ends, weights,
                                               jnp.array([1.0, 1.0]), jnp.array([1.0, 0.0]))  # fmt: skip
    # episodic stream: returns 3, 1 (restarted) -> std 1; non-episodic: 3, 4 -> std 0.5
    np.testing.assert_allclose(np.asarray(scaled)[:, 0], [[3.0, 6.0], [1.0, 2.0]], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(state.running_return), [[1.0, 4.0]])


def test_returns_of_zero_weight_stay_out_of_the_statistics():
    rewards = jnp.array([1.0, 2.0, 3.0]).reshape(3, 1, 1)
    weights = jnp.array([[1.0], [1.0], [0.0]])  # returns 1, 3 kept (std 1), 6 left out
    scaled, state = reward_scale.scale_rewards(reward_scale.init(1, 1), rewards, jnp.zeros((3, 1)), weights,
                                               jnp.array([1.0]), jnp.array([1.0]))  # fmt: skip
    assert float(state.return_stats.count) == 2.0
    np.testing.assert_allclose(np.asarray(scaled).ravel(), [1.0, 2.0, 3.0], rtol=1e-6)


def test_decay_lets_the_statistics_forget_earlier_returns_by_hand():
    # statistics of two earlier returns, 1 and 3 (count 2, mean 2, squared deviations 2), then a batch
    # of returns 4, 4 (one env, discount 1, no episode end, rewards 4 then 0)
    earlier = reward_scale.RewardScaleState(
        jnp.zeros((1, 1)),
        normalization.RunningStatistics(jnp.array(2.0), jnp.array([2.0]), jnp.array([2.0])),
    )
    rewards, ends, weights = jnp.array([4.0, 0.0]).reshape(2, 1, 1), jnp.zeros((2, 1)), jnp.ones((2, 1))
    one, episodic = jnp.array([1.0]), jnp.array([1.0])
    scaled_never, never = reward_scale.scale_rewards(earlier, rewards, ends, weights, one, episodic)
    scaled_half, half = reward_scale.scale_rewards(earlier, rewards, ends, weights, one, episodic, decay=0.5)
    # never forget: 4 samples, mean 3, squared deviations 2 + 0 + 2^2 * 2 * 2 / 4 = 6, variance 1.5
    np.testing.assert_allclose([float(never.return_stats.count), float(never.return_stats.mean[0])], [4.0, 3.0])
    np.testing.assert_allclose(float(scaled_never[0, 0, 0]), 4.0 / np.sqrt(1.5), rtol=1e-6)
    # decay 0.5: the earlier two weigh one sample (mean 2, squared deviations 1); with the batch
    # count 3, mean 2 + 2 * 2 / 3, squared deviations 1 + 2^2 * 1 * 2 / 3 = 11/3, variance 11/9
    np.testing.assert_allclose([float(half.return_stats.count), float(half.return_stats.mean[0])], [3.0, 10.0 / 3.0], rtol=1e-6)
    np.testing.assert_allclose(float(scaled_half[0, 0, 0]), 4.0 / np.sqrt(11.0 / 9.0), rtol=1e-6)


def test_decay_one_leaves_the_statistics_as_they_are():
    stats = normalization.RunningStatistics(jnp.array(2.0), jnp.array([2.0]), jnp.array([2.0]))
    assert normalization.decay_statistics(stats, 1.0) is stats
