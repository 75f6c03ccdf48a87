"""Data parallelism: 4 simulated CPU devices train exactly what 1 device trains (same total batch).

XLA's device count is fixed when JAX starts, so the comparison runs in a fresh
interpreter with ``--xla_force_host_platform_device_count=4``.
"""

import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from mjx_dex.agents.ppo import PPO, PPOConfig
from mjx_dex.config import ConfigError
from mjx_dex.sharding import DataParallel, make_mesh
from toy_tasks import PointReach

SCRIPT = textwrap.dedent(
    """
    import json, sys
    import jax, numpy as np
    sys.path.insert(0, {tests_dir!r})
    from mjx_dex.agents.ppo import PPO, PPOConfig
    from mjx_dex.sharding import DataParallel, make_mesh
    from toy_tasks import PointReach

    config = PPOConfig(num_envs=16, unroll_length=8, num_minibatches=4, num_epochs=2, policy_hidden_sizes=(16,),
                       value_hidden_sizes=(16,), value_obs_key="state", reward_components=("reward", "unc"),
                       reward_coefficients=(1.0, 0.1), multi_critic=True, dynamics_hidden_sizes=(16,))
    agent = PPO(config, PointReach(), 10)
    keys = jax.numpy.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])
    results = {{}}
    for devices in (1, 4):
        parallel = DataParallel(agent, make_mesh(devices))
        state = parallel.init(keys)
        for _ in range(3):
            state, metrics = parallel.iteration(state)
        env_leaf = jax.tree.leaves(state.env_state)[0]
        results[devices] = {{
            "params": [np.asarray(x).tolist() for x in jax.tree.leaves(state.params)],
            "obs_mean": [np.asarray(x).tolist() for x in jax.tree.leaves(state.obs_stats.mean)],
            "loss": float(np.mean(metrics["loss/value"])),
            "env_devices": len(env_leaf.sharding.device_set),
            "env_shard_shape": list(env_leaf.addressable_shards[0].data.shape),
            "param_devices": len(jax.tree.leaves(state.params)[0].sharding.device_set),
            "param_replicated": bool(jax.tree.leaves(state.params)[0].sharding.is_fully_replicated),
        }}
    print(json.dumps(results))
    """
)


@pytest.fixture(scope="module")
def results():
    tests_dir = os.path.dirname(__file__)
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    completed = subprocess.run([sys.executable, "-c", SCRIPT.format(tests_dir=tests_dir)], env=env,
                               capture_output=True, text=True, timeout=900)  # fmt: skip
    assert completed.returncode == 0, completed.stderr[-3000:]
    return {int(k): v for k, v in json.loads(completed.stdout.strip().splitlines()[-1]).items()}


def test_four_devices_train_the_same_parameters_as_one(results):
    import numpy as np

    one, four = results[1], results[4]
    assert len(one["params"]) == len(four["params"])
    for a, b in zip(one["params"], four["params"]):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-4, atol=1e-5)
    for a, b in zip(one["obs_mean"], four["obs_mean"]):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-5, atol=1e-6)
    assert four["loss"] == pytest.approx(one["loss"], rel=1e-4)


def test_environments_are_split_and_parameters_replicated(results):
    assert results[1]["env_devices"] == 1 and results[4]["env_devices"] == 4
    assert results[4]["env_shard_shape"][:2] == [2, 4]  # (seeds, 16 envs / 4 devices)
    assert results[4]["param_devices"] == 4 and results[4]["param_replicated"]


def test_a_device_count_that_does_not_exist_or_divide_is_refused():
    with pytest.raises(ConfigError, match="num_devices"):
        make_mesh(len(jax.devices()) + 1)


def test_the_seeds_are_initialised_without_a_batched_lapack_call():
    """A batched QR (the orthogonal initialisation vmapped over seeds) never returned on
    jaxlib 0.10.2's CPU for the quickstart's policy at 3 seeds; ``DataParallel.init`` maps
    over the seeds, so the initialisation's LAPACK calls carry no batch dimension."""
    agent = PPO(PPOConfig(num_envs=4, unroll_length=2, policy_hidden_sizes=(8,), value_hidden_sizes=(8,)), PointReach(), 10)
    module = DataParallel(agent, make_mesh(1)).init.lower(jax.random.split(jax.random.PRNGKey(0), 3)).as_text()
    lapack_calls = [line for line in module.splitlines() if "custom_call @lapack" in line]
    assert lapack_calls, "the orthogonal initialisation no longer calls LAPACK: revisit this test"
    assert not [line for line in lapack_calls if 'num_batch_dims = "1"' in line]


def test_vmapping_the_seeds_initialisation_gives_the_mapped_values():
    """``vmap_init`` (tasks on MJX's Warp implementation) changes how the seeds are batched, not the state."""
    agent = PPO(PPOConfig(num_envs=4, unroll_length=2, policy_hidden_sizes=(8,), value_hidden_sizes=(8,)), PointReach(), 10)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    mapped, vmapped = (DataParallel(agent, make_mesh(1), vmap_init=v).init(keys) for v in (False, True))
    for a, b in zip(jax.tree.leaves(mapped), jax.tree.leaves(vmapped)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-6)
