"""GAE against a plain numpy reference, with truncation and termination kept apart."""

import numpy as np
import pytest

from mjx_dex.agents.gae import compute_gae


def reference_gae(rewards, values, bootstrap, terminated, ended, gamma, lam):
    """Textbook loop over time for one environment."""
    advantages = np.zeros_like(rewards)
    next_advantage = 0.0
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * (1 - terminated[t]) * bootstrap[t] - values[t]
        next_advantage = delta + gamma * lam * (1 - ended[t]) * next_advantage
        advantages[t] = next_advantage
    return advantages


@pytest.fixture
def rollout():
    rng = np.random.default_rng(0)
    steps, envs = 12, 5
    rewards = rng.normal(size=(steps, envs)).astype(np.float32)
    values = rng.normal(size=(steps, envs)).astype(np.float32)
    bootstrap = np.concatenate([values[1:], rng.normal(size=(1, envs))]).astype(np.float32)
    terminated = np.zeros((steps, envs), np.float32)
    truncated = np.zeros((steps, envs), np.float32)
    terminated[3, 0] = terminated[7, 2] = 1.0
    truncated[5, 1] = truncated[9, 0] = 1.0
    # after an episode end the next state differs from the bootstrap state
    bootstrap[5, 1] = 10.0
    return rewards, values, bootstrap, terminated, truncated


def test_gae_matches_numpy_reference(rollout):
    rewards, values, bootstrap, terminated, truncated = rollout
    ended = np.maximum(terminated, truncated)
    advantages, targets = compute_gae(rewards, values, bootstrap, terminated, ended, 0.97, 0.9)
    for env in range(rewards.shape[1]):
        expected = reference_gae(
            rewards[:, env], values[:, env], bootstrap[:, env], terminated[:, env], ended[:, env], 0.97, 0.9
        )
        np.testing.assert_allclose(advantages[:, env], expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(targets, advantages + values, rtol=1e-6)


def test_truncation_bootstraps_and_termination_does_not(rollout):
    rewards, values, bootstrap, terminated, truncated = rollout
    ended = np.maximum(terminated, truncated)
    advantages, _ = compute_gae(rewards, values, bootstrap, terminated, ended, 0.97, 0.9)
    # truncated at (5, 1): one-step TD error with the bootstrap value
    assert advantages[5, 1] == pytest.approx(rewards[5, 1] + 0.97 * 10.0 - values[5, 1], rel=1e-5)
    # terminated at (3, 0): no bootstrap at all
    assert advantages[3, 0] == pytest.approx(rewards[3, 0] - values[3, 0], rel=1e-5)


def test_per_head_discounts_broadcast_over_a_head_axis(rollout):
    rewards, values, bootstrap, terminated, truncated = rollout
    ended = np.maximum(terminated, truncated)
    gammas = np.array([0.99, 0.5], np.float32)
    stacked = lambda x: np.stack([x, 2 * x], axis=-1)
    advantages, _ = compute_gae(
        stacked(rewards), stacked(values), stacked(bootstrap), terminated[..., None], ended[..., None], gammas, 0.9
    )
    for head, scale in enumerate((1, 2)):
        expected, _ = compute_gae(
            scale * rewards, scale * values, scale * bootstrap, terminated, ended, gammas[head], 0.9
        )
        np.testing.assert_allclose(advantages[..., head], expected, rtol=1e-5, atol=1e-5)


def test_a_step_of_zero_weight_has_no_advantage_and_its_predecessor_is_scored_as_truncated():
    # one env, 4 steps; step 2 diverged: weight 0, its episode ended (done), not a termination
    rewards = np.array([1.0, 2.0, 0.0, 4.0], np.float32)[:, None]
    values = np.array([0.5, 1.0, 7.0, 2.0], np.float32)[:, None]
    bootstrap = np.array([1.0, 7.0, 0.0, 3.0], np.float32)[:, None]  # V(s'_t); a diverged step's s' is zeroed
    terminated = np.zeros((4, 1), np.float32)
    ended = np.array([0.0, 0.0, 1.0, 0.0], np.float32)[:, None]
    weights = np.array([1.0, 1.0, 0.0, 1.0], np.float32)[:, None]
    advantages, _ = compute_gae(rewards, values, bootstrap, terminated, ended, 0.5, 1.0, weights)
    a3 = 4.0 + 0.5 * 3.0 - 2.0
    a1 = 2.0 + 0.5 * 7.0 - 1.0  # bootstraps V(s_2) = 7 as at a truncation; A_2 = 0 adds nothing
    a0 = 1.0 + 0.5 * 1.0 - 0.5 + 0.5 * a1
    np.testing.assert_allclose(np.asarray(advantages)[:, 0], [a0, a1, 0.0, a3], rtol=1e-6)
    ones, _ = compute_gae(rewards, values, bootstrap, terminated, ended, 0.5, 1.0, np.ones_like(weights))
    np.testing.assert_array_equal(np.asarray(ones), np.asarray(compute_gae(rewards, values, bootstrap, terminated, ended, 0.5, 1.0)[0]))
