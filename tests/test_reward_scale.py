"""Each reward stream divided by the running std of its own discounted return (agents.reward_scale), by hand."""

import jax.numpy as jnp
import numpy as np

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
