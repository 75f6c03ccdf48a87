"""Acting code every agent shares: the environment stacks, rollouts, episode metrics.

- ``make_envs``: the training stack (auto-reset, ``wrappers.wrap_for_training``) and
  the evaluation stack (no auto-reset) around one single-environment task, behind the
  wrappers its config names (``mjx_dex.domain.WrapperConfig``).
- ``rollout``: ``length`` steps of a batched training env under ``lax.scan``, acting
  with ``policy_step(obs, key) -> (action, extras)``; a ``Transition`` per step.
- ``evaluate_policy`` / ``final_episode_metrics``: deterministic-policy episodes and
  each metric at the step its episode ended (the evaluation also records its first
  environment's episode, ``EPISODE_KEY``).
- ``episode_end_means``: a rollout's metrics averaged over its episode ends;
  ``rollout_metrics``: those plus the episode and divergence counts every agent logs.
- ``discrete_action_table``: the continuous controls of a task's discrete actions.
"""

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from mjx_dex.wrappers import EpisodeWrapper, VmapWrapper, wrap_for_training, wrap_task

PolicyStep = Callable[[dict, jax.Array], tuple[jax.Array, dict]]
"""``policy_step(obs, key) -> (action, extras)`` for a batch of observations."""


class Transition(NamedTuple):
    """One environment step of a rollout, time-major after ``lax.scan``.

    ``next_obs`` is the observation the step reached (before any automatic reset);
    ``termination`` is 1 where the episode ended other than by time-out or divergence,
    so a learner bootstraps through truncations; ``episode_end`` is 1 at every episode
    end; a step whose simulation diverged (``metrics["diverged"]``) ends its episode as
    a truncation that carries no transition (``transition_weights``);
    ``task_rewards`` is the task's ``info["rewards"]`` (its reward components);
    ``extras`` is what the policy returned beside the action (log-probabilities, a
    discrete action index, ...).
    """

    obs: dict
    next_obs: dict
    action: jax.Array
    reward: jax.Array
    task_rewards: dict
    termination: jax.Array
    episode_end: jax.Array
    metrics: dict
    extras: dict


def wrapper_kwargs(task: Env) -> dict:
    """``wrappers.wrap_for_training``'s arguments (``wrap_task``'s, ``staggered_starts``, ``rate_switch``) from the
    task config's ``wrappers`` section (``mjx_dex.domain.WrapperConfig``); none for a task without one."""
    config = getattr(getattr(task, "config", None), "wrappers", None)
    return {} if config is None else config.wrap_kwargs(task.mj_model)


def make_envs(task: Env, episode_length: int, around_actions: Callable[[Env], Env] | None = None) -> tuple[Env, Env]:
    """Training env (auto-reset stack of ``wrap_for_training``) and evaluation env (no
    auto-reset), both behind the wrappers the task config names (``wrapper_kwargs``);
    ``around_actions`` (``wrappers.wrap_task``) goes into the training env only."""
    kwargs = wrapper_kwargs(task)
    train_env = wrap_for_training(task, episode_length, around_actions=around_actions, **kwargs)
    kwargs.pop("staggered_starts", None)  # evaluation episodes start at step 0
    kwargs.pop("rate_switch", None)  # and never switch a curriculum
    eval_env = VmapWrapper(EpisodeWrapper(wrap_task(task, **kwargs), episode_length))
    return train_env, eval_env


def rollout(env: Env, policy_step: PolicyStep, env_state: State, rng: jax.Array, length: int, obs_keys) -> tuple[State, Transition]:
    """``length`` steps of the batched auto-reset ``env`` from ``env_state``.

    Each step splits ``rng`` into the next carry and the step's action key. Records
    the observations named in ``obs_keys``. Returns the last state and the
    time-major transitions.
    """

    def step(carry, _):
        state, rng = carry
        rng, action_rng = jax.random.split(rng)
        action, extras = policy_step(state.obs, action_rng)
        next_state = env.step(state, action)
        truncation = next_state.info["truncation"]
        diverged = next_state.metrics["diverged"]
        transition = Transition(
            obs={k: state.obs[k] for k in obs_keys},
            next_obs={k: next_state.info["final_obs"][k] for k in obs_keys},
            action=action,
            reward=next_state.reward,
            task_rewards=dict(next_state.info.get("rewards", {})),
            termination=next_state.done * (1.0 - truncation) * (1.0 - diverged),
            episode_end=next_state.done,
            metrics=next_state.metrics,
            extras=extras,
        )
        return (next_state, rng), transition

    (env_state, _), transitions = jax.lax.scan(step, (env_state, rng), None, length=length)
    return env_state, transitions


EPISODE_KEY = "episode"
"""The entry of ``evaluate_policy``'s result holding its first environment's episode."""

EPISODE_FIELDS = ("qpos", "qvel", "mocap_pos", "mocap_quat")
"""The pipeline-state (``mjx.Data``) fields recorded of that episode: what ``mjx_dex.render.frames`` draws."""


def _first_env(state: State) -> dict:
    fields = {name: getattr(state.pipeline_state, name)[0] for name in EPISODE_FIELDS if hasattr(state.pipeline_state, name)}
    return {**fields, "done": state.done[0]}


def _run_episodes(env: Env, policy, state: State, episode_length: int, key: jax.Array | None, record: bool):
    """``final_episode_metrics``, and with ``record`` the first environment's ``_first_env`` after each step."""

    def step(carry, step_key):
        state, ended, final_metrics = carry
        state = env.step(state, policy(state.obs) if key is None else policy(state.obs, step_key))
        newly_ended = (state.done > 0) & ~ended
        final_metrics = jax.tree.map(lambda new, old: jnp.where(newly_ended, new, old), state.metrics, final_metrics)
        return (state, ended | newly_ended, final_metrics), (_first_env(state) if record else None)

    initial = (state, jnp.zeros(state.done.shape, bool), state.metrics)
    step_keys = None if key is None else jax.random.split(key, episode_length)
    (_, _, final_metrics), steps = jax.lax.scan(step, initial, step_keys, length=episode_length)
    return final_metrics, steps


def final_episode_metrics(env: Env, policy, state: State, episode_length: int, key: jax.Array | None = None) -> dict:
    """Runs ``policy(obs) -> action`` from ``state`` for ``episode_length`` steps of a
    non-resetting ``env``; returns each metric at the step its episode ended. With
    ``key``, the policy is stochastic, ``policy(obs, step_key)``, with a key per step."""
    return _run_episodes(env, policy, state, episode_length, key, record=False)[0]


def evaluate_policy(eval_env: Env, policy, num_envs: int, key: jax.Array, episode_length: int) -> dict:
    """Deterministic ``policy(obs) -> action`` for one episode on ``num_envs`` fresh
    environments of ``eval_env``; the mean over environments of each metric at the step
    its episode ended, as ``eval/NAME`` (``eval/episode/return`` is the undiscounted return),
    and under ``EPISODE_KEY`` the first environment's episode: its ``EPISODE_FIELDS`` and
    ``done`` from the reset on, ``episode_length + 1`` entries (the runner films it)."""
    state = eval_env.reset(jax.random.split(key, num_envs))
    final_metrics, steps = _run_episodes(eval_env, policy, state, episode_length, None, record=True)
    episode = jax.tree.map(lambda first, rest: jnp.concatenate([first[None], rest]), _first_env(state), steps)
    return {**{f"eval/{k}": jnp.mean(v) for k, v in final_metrics.items()}, EPISODE_KEY: episode}


def transition_weights(rollout: Transition) -> jax.Array:
    """1 for a step that is a transition of the task, 0 where the simulation diverged.

    A diverged step (``wrappers.DivergenceGuard``) has zeroed rewards and observations
    and its own physics is meaningless: a learner gives it no weight in any loss or
    target, stores it in no replay buffer and fits no model to it, and the step before
    it bootstraps as at a truncation. Ending an episode by blowing up the physics then
    neither pays nor costs anything.
    """
    return 1.0 - rollout.metrics["diverged"]


def episode_end_means(metrics: dict, episode_end: jax.Array) -> dict:
    """Mean of each metric over the steps where an episode ended (0 when none did)."""
    count = jnp.maximum(jnp.sum(episode_end), 1.0)
    return {f"episode_end/{k}": jnp.sum(v * episode_end) / count for k, v in metrics.items()}


def rollout_metrics(rollout: Transition) -> dict:
    """What every agent logs of its rollout: ``episode_end_means``, ``train/episodes`` (episodes
    that ended) and ``train/diverged`` (steps the divergence guard caught)."""
    return {
        **episode_end_means(rollout.metrics, rollout.episode_end),
        "train/episodes": jnp.sum(rollout.episode_end),
        "train/diverged": jnp.sum(rollout.metrics["diverged"]),
    }


def discrete_action_table(task: Env) -> jax.Array | None:
    """(num_actions, action_size) controls of a task's discrete actions, or None.

    A task offers discrete actions through a ``discrete_actions`` attribute (an array,
    row i the continuous action that discrete action i stands for); wrappers pass it on.
    """
    table = getattr(task, "discrete_actions", None)
    return None if table is None else jnp.asarray(table, jnp.float32)
