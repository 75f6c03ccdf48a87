"""Our tasks speak Brax's env API: the README's recipe (Brax's own ppo.train on hand_block
through our wrappers) runs exactly as written there."""

import os
import re

import jax
import numpy as np

README = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "README.md")


def readme_brax_snippet() -> str:
    text = open(README).read()
    match = re.search(r"<!-- brax-recipe -->\s*```python\n(.*?)```", text, re.S)
    assert match, "README.md has no brax-recipe code block"
    return match.group(1)


def test_the_readme_brax_recipe_trains_hand_block_with_brax_ppo():
    patched_before = "device_put_replicated" in vars(jax)
    namespace = {}
    try:
        exec(compile(readme_brax_snippet(), "README.md:brax-recipe", "exec"), namespace)
    finally:
        if not patched_before and "device_put_replicated" in vars(jax):
            del jax.device_put_replicated  # patch_jax() set it; other tests see jax as installed
    metrics, params = namespace["metrics"], namespace["params"]
    assert np.isfinite(float(metrics["eval/episode_reward"]))
    leaves = jax.tree.leaves(params)
    assert leaves and all(np.all(np.isfinite(np.asarray(leaf))) for leaf in leaves)


def test_brax_options_our_stack_does_not_take_are_refused_by_name():
    import pytest

    from mjx_dex import brax_compat, tasks

    task = tasks.make("hand_block")
    with pytest.raises(ValueError, match="action_repeat"):
        brax_compat.wrap_env_fn(task, 10, action_repeat=2)
    with pytest.raises(ValueError, match="randomization_fn"):
        brax_compat.wrap_env_fn(task, 10, randomization_fn=lambda sys, rng: sys)


def test_every_task_runs_inside_brax_own_training_wrappers():
    """Brax's default wrapping (``envs.training.wrap``: Vmap, Episode, AutoReset; what
    ``ppo.train`` uses without ``wrap_env_fn``) scans every task's step: the scan carry
    keeps its structure only if the task hands back the wrappers' info and metrics
    entries (traced, not compiled)."""
    from brax.envs.wrappers.training import wrap

    from mjx_dex import tasks

    for name in tasks.list_tasks():
        task = tasks.make(name)
        env = wrap(task, episode_length=3)

        def rollout(keys):
            state = env.reset(keys)
            actions = jax.numpy.zeros((2, keys.shape[0], task.action_size))
            return jax.lax.scan(lambda s, a: (env.step(s, a), s.reward), state, actions)

        final, rewards = jax.eval_shape(rollout, jax.random.split(jax.random.PRNGKey(0), 2))
        assert rewards.shape == (2, 2), name
        assert {"steps", "truncation", "first_obs"} <= set(final.info), name


def test_brax_ppo_trains_with_its_default_wrapping_on_a_hand_and_an_arm_task():
    """A new user's first try: Brax's ``ppo.train`` without ``wrap_env_fn`` (Brax's own
    Vmap, Episode and AutoReset wrappers) runs two training steps on hand_block and on the
    space_grasp arm (evaluation off: the training epoch is the program under test)."""
    import functools

    from brax.training.agents.ppo import networks as ppo_networks, train as brax_ppo

    from mjx_dex import brax_compat, tasks

    patched_before = "device_put_replicated" in vars(jax)
    brax_compat.patch_jax()
    try:
        for name in ("hand_block", "space_grasp"):
            task = tasks.make(name, episode_length=16)
            steps = []
            _, params, metrics = brax_ppo.train(
                environment=task, episode_length=task.config.episode_length, num_timesteps=64, num_envs=8,
                batch_size=8, num_minibatches=1, unroll_length=4, num_updates_per_batch=1, num_evals=1,
                run_evals=False, normalize_observations=True, seed=0,
                progress_fn=lambda step, _: steps.append(step),
                network_factory=functools.partial(ppo_networks.make_ppo_networks, policy_obs_key="state",
                                                  value_obs_key="privileged_state",
                                                  policy_hidden_layer_sizes=(16,), value_hidden_layer_sizes=(16,)),
            )  # fmt: skip
            assert steps == [64], name  # two training steps of 8 envs x unroll 4
            assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree.leaves(params)), name
            assert np.isfinite(float(metrics["training/policy_loss"])), name
    finally:
        if not patched_before and "device_put_replicated" in vars(jax):
            del jax.device_put_replicated
