"""Our tasks speak Brax's env API: Brax's own ppo.train trains hand_block through our wrappers."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex import tasks, wrappers


def our_wrappers(env, episode_length, action_repeat, randomization_fn):
    """Brax's ``wrap_env_fn`` hook, answered with mjx_dex's training stack."""
    assert action_repeat == 1 and randomization_fn is None
    return wrappers.wrap_for_training(env, episode_length)


def replicate_on_devices(tree, devices):
    """Drop-in for ``jax.device_put_replicated`` (removed in jax 0.10), after JAX's pmap migration guide."""
    mesh = jax.sharding.Mesh(np.array(devices), ("devices",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))
    return jax.tree.map(lambda x: jax.device_put(jnp.stack([x] * len(devices)), sharding), tree)


def test_brax_ppo_train_runs_on_hand_block_through_our_wrappers(monkeypatch):
    # brax 0.14.2 (the newest) still calls jax.device_put_replicated; give it back the replacement.
    monkeypatch.setattr(jax, "device_put_replicated", replicate_on_devices, raising=False)
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as brax_ppo

    task = tasks.make("hand_block", episode_length=8)
    network_factory = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=(16,),
        value_hidden_layer_sizes=(16,),
        policy_obs_key="state",
        value_obs_key="privileged_state",
    )
    progress = []
    make_policy, params, metrics = brax_ppo.train(
        environment=task,
        num_timesteps=2 * 8 * 4,
        episode_length=task.config.episode_length,
        wrap_env_fn=our_wrappers,
        num_envs=8,
        num_eval_envs=4,
        batch_size=8,
        num_minibatches=1,
        unroll_length=4,
        num_updates_per_batch=1,
        num_evals=2,
        normalize_observations=True,
        network_factory=network_factory,
        progress_fn=lambda step, m: progress.append((step, m)),
        seed=0,
    )
    assert progress and progress[-1][0] > 0
    assert np.isfinite(float(metrics["eval/episode_reward"]))
    leaves = jax.tree.leaves(params)
    assert leaves and all(np.all(np.isfinite(np.asarray(leaf))) for leaf in leaves)
