"""The PCA encoder (ahn2025kinesthetic): maths against numpy, and its place in PPO."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import pca
from mjx_dex.agents.ppo import PPO, PPOConfig
from mjx_dex.config import ConfigError
from toy_tasks import PointReach


def _low_rank_samples(rng, num, features=36, rank=12, noise=0.01):
    """Samples near a rank-12 subspace of R^36 (F/T-like: few independent causes)."""
    basis = np.random.default_rng(0).normal(size=(rank, features))
    latent = rng.normal(size=(num, rank)) * np.linspace(3.0, 0.5, rank)
    return (latent @ basis + 0.2 + noise * rng.normal(size=(num, features))).astype(np.float32)


def test_fit_matches_numpy_svd():
    samples = _low_rank_samples(np.random.default_rng(1), 2000)
    encoder = pca.fit(jnp.asarray(samples), 18)
    centred = samples - samples.mean(axis=0)
    _, singular_values, vt = np.linalg.svd(centred, full_matrices=False)
    np.testing.assert_allclose(encoder["mean"], samples.mean(axis=0), rtol=1e-4, atol=1e-4)
    # the leading 12 components are well separated: equal to numpy's up to sign
    overlap = np.abs(np.sum(np.asarray(encoder["components"])[:, :12] * vt[:12].T, axis=0))
    np.testing.assert_allclose(overlap, 1.0, atol=1e-3)
    expected_ratio = singular_values**2 / np.sum(singular_values**2)
    np.testing.assert_allclose(encoder["explained_variance_ratio"], expected_ratio[:18], rtol=1e-3, atol=1e-6)
    components = np.asarray(encoder["components"])
    np.testing.assert_allclose(components.T @ components, np.eye(18), atol=1e-4)


def test_round_trip_error_is_small_on_held_out_data_and_the_code_has_18_dims():
    rng = np.random.default_rng(2)
    encoder = pca.fit(jnp.asarray(_low_rank_samples(rng, 4000)), 18)
    held_out = jnp.asarray(_low_rank_samples(rng, 500))
    code = pca.encode(encoder, held_out)
    assert code.shape == (500, 18) and code.dtype == jnp.float32
    relative_error = jnp.linalg.norm(pca.decode(encoder, code) - held_out) / jnp.linalg.norm(held_out - encoder["mean"])
    assert float(relative_error) < 0.01
    # too few components lose the structure: the test can fail
    small = pca.fit(jnp.asarray(_low_rank_samples(rng, 4000)), 4)
    small_error = jnp.linalg.norm(pca.decode(small, pca.encode(small, held_out)) - held_out)
    assert float(small_error / jnp.linalg.norm(held_out - small["mean"])) > 0.1


def test_fit_refuses_bad_arguments():
    with pytest.raises(ValueError, match="num_components"):
        pca.fit(jnp.zeros((10, 4)), 5)
    with pytest.raises(ValueError, match="samples"):
        pca.fit(jnp.zeros((1, 4)), 2)


def _pca_agent(**overrides):
    config = PPOConfig(**{
        "num_envs": 8, "unroll_length": 5, "num_minibatches": 2, "num_epochs": 2, "policy_hidden_sizes": (8,),
        "value_hidden_sizes": (8,), "value_obs_key": "state", "pca_input_size": 2, "pca_components": 1,
        "pca_num_steps": 4, "num_eval_envs": 4, **overrides,
    })  # fmt: skip
    return PPO(config, PointReach(), 10)


def test_ppo_fits_the_encoder_at_init_feeds_its_code_to_the_networks_and_keeps_it_frozen():
    agent = _pca_agent()
    state = jax.jit(agent.init)(jax.random.PRNGKey(0))
    encoder = state.params["obs_encoder"]
    assert encoder["components"].shape == (2, 1)
    # the networks read the 1-d code, not the 2-d observation
    assert state.params["policy"]["params"]["MLP_0"]["Dense_0"]["kernel"].shape[0] == 1
    assert jax.tree.map(jnp.shape, state.obs_stats.mean) == {"state": (1,)}
    iteration = jax.jit(agent.iteration)
    for _ in range(2):
        state, metrics = iteration(state)
    jax.tree.map(np.testing.assert_array_equal, state.params["obs_encoder"], encoder)
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(state.params))
    # the same observations with the encoder's input moved along its component change the policy input
    obs = {"state": jnp.array([[0.5, -0.5]]), "privileged_state": jnp.array([[0.5, -0.5]])}
    moved = {k: v + encoder["components"][:, 0] for k, v in obs.items()}
    assert not np.allclose(agent.policy_distribution(state.params, state.obs_stats, obs)[0],
                           agent.policy_distribution(state.params, state.obs_stats, moved)[0])  # fmt: skip


def test_ppo_refuses_an_encoder_larger_than_its_observation():
    with pytest.raises(ConfigError, match="pca_input_size"):
        _pca_agent(pca_input_size=3, pca_components=1)
    with pytest.raises(ConfigError, match="pca_components"):
        PPOConfig(pca_input_size=4, pca_components=5)
