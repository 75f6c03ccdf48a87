"""PPO learns, trains several seeds under vmap, and is deterministic."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex.agents.ppo import PPO, PPOConfig, train
from toy_tasks import PointReach
from xla_options import AS_USERS_COMPILE

EPISODE_LENGTH = 20
CONFIG = PPOConfig(
    num_envs=32,
    unroll_length=20,
    num_iterations=25,
    num_minibatches=4,
    num_epochs=4,
    learning_rate=3e-3,
    entropy_cost=0.0,
    policy_hidden_sizes=(32, 32),
    value_hidden_sizes=(32, 32),
    num_eval_envs=64,
)


@pytest.fixture(scope="module")
def trained():
    keys = jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])
    final_states, metrics = jax.jit(jax.vmap(lambda key: train(CONFIG, PointReach(), key, EPISODE_LENGTH)))(keys)
    return keys, final_states, metrics


def test_learning_improves_the_evaluation_return(trained):
    keys, final_states, _ = trained
    agent = PPO(CONFIG, PointReach(), EPISODE_LENGTH)
    evaluate = jax.jit(jax.vmap(agent.evaluate))
    before = evaluate(jax.vmap(agent.init)(keys), keys)["eval/episode/return"]
    after = evaluate(final_states, keys)["eval/episode/return"]
    # a point 0-2 away from its goal: the untrained policy barely moves, a good one gets close
    assert np.all(np.asarray(after) > np.asarray(before) + 3.0), (before, after)
    assert np.all(np.asarray(after) > -6.0)


def test_seeds_trained_under_vmap_differ_and_metrics_are_finite(trained):
    _, final_states, metrics = trained
    assert final_states.iteration.tolist() == [CONFIG.num_iterations] * 2
    kernel = jax.tree.leaves(final_states.params["policy"])[0]
    assert not np.allclose(kernel[0], kernel[1])
    for name in ("loss/policy", "loss/value", "loss/value_composite", "loss/entropy", "episode_end/episode/return"):
        assert metrics[name].shape == (2, CONFIG.num_iterations)
        assert np.all(np.isfinite(metrics[name]))
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(final_states.params))


def test_training_is_deterministic_given_the_key():
    config = PPOConfig(
        num_envs=8, unroll_length=8, num_iterations=3, num_minibatches=2, num_epochs=2,
        policy_hidden_sizes=(16,), value_hidden_sizes=(16,),
    )  # fmt: skip
    run = jax.jit(lambda key: train(config, PointReach(), key, EPISODE_LENGTH)[0].params)
    first, second, other = run(jax.random.PRNGKey(3)), run(jax.random.PRNGKey(3)), run(jax.random.PRNGKey(4))
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(second)):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(jax.tree.leaves(first)[0], jax.tree.leaves(other)[0])


def test_multiple_named_heads_learn_their_own_rewards():
    config = PPOConfig(
        num_envs=8, unroll_length=8, num_iterations=2, num_minibatches=2, num_epochs=1,
        policy_hidden_sizes=(8,), value_hidden_sizes=(8,),
        reward_components=("reward", "distance"), reward_coefficients=(1.0, 0.5), multi_critic=True,
    )  # fmt: skip
    final_state, metrics = jax.jit(lambda key: train(config, PointReach(), key, EPISODE_LENGTH))(jax.random.PRNGKey(0))
    assert set(final_state.params["value"]["params"]) == {"head_reward", "head_distance"}  # one network per head
    assert all(jax.tree.leaves(head)[-1].shape[-1] == 1 for head in final_state.params["value"]["params"].values())
    assert np.all(np.isfinite(metrics["loss/value_distance"])) and np.all(np.isfinite(metrics["loss/value_reward"]))


def test_ppo_refuses_observation_keys_the_task_lacks():
    from mjx_dex.config import ConfigError

    config = PPOConfig(num_envs=4, unroll_length=2, num_minibatches=2, value_obs_key="camera")
    with pytest.raises(ConfigError, match="value_obs_key.*'camera'"):
        PPO(config, PointReach(), EPISODE_LENGTH)


def test_each_update_starts_at_ratio_one_while_the_observation_statistics_change():
    """The losses score a rollout with the statistics its behaviour policy used (ppo docstring).

    With one epoch of one minibatch, the losses are taken at the behaviour parameters,
    so the KL and the clip fraction must be exactly zero in every iteration."""
    config = PPOConfig(
        num_envs=8, unroll_length=8, num_iterations=3, num_minibatches=1, num_epochs=1,
        policy_hidden_sizes=(16,), value_hidden_sizes=(16,),
    )  # fmt: skip
    program = jax.jit(lambda key: train(config, PointReach(), key, EPISODE_LENGTH), compiler_options=AS_USERS_COMPILE)
    final_state, metrics = program(jax.random.PRNGKey(5))
    assert float(final_state.obs_stats.count) == config.num_iterations * config.env_steps_per_iteration
    np.testing.assert_array_equal(metrics["loss/approx_kl"], 0.0)
    np.testing.assert_array_equal(metrics["loss/clip_fraction"], 0.0)


def test_kl_adaptive_learning_rate_on_hand_computed_values():
    from mjx_dex.agents.schedules import kl_adaptive_learning_rate as adapt

    # desired KL 0.01: above 0.02 divide by 1.5, below 0.005 multiply by 1.5, between keep
    np.testing.assert_allclose(
        [adapt(3e-4, 0.05, 0.01), adapt(3e-4, 0.001, 0.01), adapt(3e-4, 0.01, 0.01), adapt(3e-4, 0.02, 0.01), adapt(3e-4, 0.005, 0.01)],
        [2e-4, 4.5e-4, 3e-4, 3e-4, 3e-4], rtol=1e-6,
    )  # fmt: skip
    assert float(adapt(1e-6, 1.0, 0.01)) == pytest.approx(1e-6) and float(adapt(1e-2, 0.0, 0.01)) == pytest.approx(1e-2)  # bounds


def test_the_kl_adaptive_schedule_moves_the_step_size_the_kl_asks_for_and_constant_keeps_it():
    """Steps whose KL is far above the desired KL shrink the rate, steps far below it grow it;
    the rate travels in the optimiser state, so a checkpoint resumes it."""
    def rates(learning_rate, schedule, desired_kl=0.01):
        config = PPOConfig(
            num_envs=8, unroll_length=8, num_iterations=3, num_minibatches=2, num_epochs=2, learning_rate=learning_rate,
            learning_rate_schedule=schedule, desired_kl=desired_kl, policy_hidden_sizes=(16,), value_hidden_sizes=(16,),
        )  # fmt: skip
        final_state, metrics = jax.jit(lambda key: train(config, PointReach(), key, EPISODE_LENGTH))(jax.random.PRNGKey(0))
        return final_state, metrics

    large, large_metrics = rates(1e-2, "kl_adaptive", desired_kl=1e-6)  # any real step exceeds 2e-6
    small, small_metrics = rates(1e-6, "kl_adaptive")  # steps of 1e-6 move the policy by far less than KL 0.005
    from mjx_dex.agents.schedules import learning_rate_of

    assert float(learning_rate_of(large.opt_state)) < 1e-2 and float(learning_rate_of(small.opt_state)) > 1e-6
    np.testing.assert_allclose(large_metrics["train/learning_rate"][0], 1e-2, rtol=1e-6)  # the first iteration starts at it
    assert large_metrics["train/learning_rate"][1] < 1e-2
    assert np.all(np.diff(np.asarray(small_metrics["train/learning_rate"])) > 0)
    _, constant_metrics = rates(1e-2, "constant")
    assert "train/learning_rate" not in constant_metrics
    from mjx_dex.config import ConfigError

    with pytest.raises(ConfigError, match="learning_rate_schedule"):
        PPOConfig(learning_rate_schedule="cosine")
