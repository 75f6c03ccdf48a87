"""PPO's loss with transition weights: a weight-0 sample counts for nothing, on hand-computed numbers."""

import jax.numpy as jnp
import numpy as np

from mjx_dex.agents.ppo_losses import ppo_loss, weighted_mean

KW = dict(clip_epsilon=0.2, value_loss_coef=0.5, entropy_cost=0.01, normalize_advantages=True, value_heads=("a", "b"))


def test_weighted_mean_on_hand_computed_numbers():
    x = jnp.array([[1.0, 10.0], [3.0, 20.0], [100.0, -5.0]])
    w = jnp.array([1.0, 1.0, 0.0])
    np.testing.assert_allclose(weighted_mean(x, w, axis=0), [2.0, 15.0])
    np.testing.assert_allclose(weighted_mean(x[:, 0], w), 2.0)
    assert float(weighted_mean(x[:, 0], jnp.ones(3))) == float(jnp.mean(x[:, 0]))  # bit for bit with all weights 1


def test_a_sample_of_zero_weight_changes_nothing_in_the_loss():
    rng = np.random.default_rng(0)
    n = 6
    log_prob, old, advantage = (jnp.asarray(rng.normal(size=n) * s, jnp.float32) for s in (0.1, 0.1, 1.0))
    values, targets = (jnp.asarray(rng.normal(size=(n, 2)), jnp.float32) for _ in range(2))
    weights = jnp.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0])
    kept = np.asarray(weights) > 0
    total, metrics = ppo_loss(log_prob, old, advantage, values, targets, jnp.float32(1.3), weights=weights, **KW)
    subset_total, subset_metrics = ppo_loss(log_prob[kept], old[kept], advantage[kept], values[kept], targets[kept],
                                            jnp.float32(1.3), **KW)  # fmt: skip
    np.testing.assert_allclose(total, subset_total, rtol=1e-6)
    for key in metrics:
        np.testing.assert_allclose(metrics[key], subset_metrics[key], rtol=1e-5, atol=1e-7, err_msg=key)
    garbage = lambda x: x.at[2].set(1e4)
    moved, _ = ppo_loss(garbage(log_prob), old, garbage(advantage), garbage(values), targets, jnp.float32(1.3), weights=weights, **KW)
    np.testing.assert_allclose(moved, total, rtol=1e-6)
