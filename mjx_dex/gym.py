"""Gymnasium adapters of the tasks: ``make(task, num_envs=1, **task_overrides)``.

``num_envs=1`` gives a ``gymnasium.Env`` (``MjxGymEnv``); more give a
``gymnasium.vector.VectorEnv`` (``MjxVectorEnv``) that steps every environment in one
jitted ``jax.vmap`` call. Both jit the task's ``reset`` and ``step`` once and return
numpy data (Gymnasium 1.x API, https://gymnasium.farama.org/api/env/):

- observation: the task's whole ``obs`` dict, a ``spaces.Dict`` of unbounded float32
  ``Box``es shaped as ``task.observation_size``. For the policy's flat vector alone,
  wrap with Gymnasium's ``FilterObservation(env, ["state"])`` and ``FlattenObservation``
  (``gymnasium.wrappers.vector`` has both for the vector adapter);
- action: ``Box(-1, 1, (task.action_size,), float32)``, handed to the task as given
  (the tasks clip); any other shape raises ``ValueError``;
- terminated: the task's ``done``; truncated: ``task.config.episode_length`` steps
  since the reset, as Gymnasium's ``TimeLimit`` (both may be true at once);
- info: the task's ``metrics`` as numpy float32 (vector: one value per environment
  and Gymnasium's ``"_NAME"`` masks, all true).

``reset(seed=...)`` seeds ``np_random`` (``super().reset(seed=seed)``), from which
every reset draws its JAX key, so a seed fixes the episode; ``seed`` is an int or
None and ``options`` must be empty. Rendering is not implemented (``render_mode`` is
None). The vector adapter resets in Gymnasium's default ``AutoresetMode.NEXT_STEP``
(https://farama.org/Vector-Autoreset-Mode; ``SyncVectorEnv.step``): the step after an
environment terminated or truncated resets it, ignoring its action, and reports
reward 0, terminated and truncated False and the reset's observation and info.
"""

from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mjx_dex import tasks
from mjx_dex.task import MjxTask, refuse_warp

__all__ = ["make", "MjxGymEnv", "MjxVectorEnv"]


def make(task: str | MjxTask, num_envs: int = 1, **task_overrides: Any) -> "MjxGymEnv | MjxVectorEnv":
    """A Gymnasium ``Env`` (``num_envs=1``) or ``VectorEnv`` of a task, given by name
    (with ``tasks.make``'s config overrides, e.g. ``episode_length=50``) or as an object."""
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    if isinstance(task, str):
        task = tasks.make(task, **task_overrides)
    elif task_overrides:
        raise ValueError(f"config overrides {sorted(task_overrides)} need a task name, got a {type(task).__name__} object")
    return MjxGymEnv(task) if num_envs == 1 else MjxVectorEnv(task, num_envs)


def _observation_space(task: MjxTask) -> spaces.Dict:
    return spaces.Dict(
        {key: spaces.Box(-np.inf, np.inf, tuple(shape), np.float32) for key, shape in task.observation_size.items()}
    )


def _jax_key(np_random: np.random.Generator) -> jax.Array:
    return jax.random.PRNGKey(np_random.integers(2**32, dtype=np.uint32))


def _check_options(options: dict[str, Any] | None) -> None:
    if options:
        raise ValueError(f"reset takes no options, got {sorted(options)}")


def _check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    action = np.asarray(action, dtype=np.float32)
    if action.shape != shape:
        raise ValueError(f"step expects an action of shape {shape}, got shape {action.shape}")
    return action


def _to_numpy(tree):
    """Host copies (fresh, writable arrays) of a tree of device arrays, in one transfer."""
    return jax.tree.map(np.array, jax.device_get(tree))


class MjxGymEnv(gymnasium.Env[dict[str, np.ndarray], np.ndarray]):
    """One environment of ``task`` (see the module doc); ``elapsed_steps`` counts the
    steps since the last reset."""

    metadata = {"render_modes": []}

    def __init__(self, task: MjxTask):
        self.task = task
        self.episode_length = task.config.episode_length
        self.observation_space = _observation_space(task)
        self.action_space = spaces.Box(-1.0, 1.0, (task.action_size,), np.float32)
        self._reset = jax.jit(task.reset)
        self._step = jax.jit(task.step)
        self._state = None
        self.elapsed_steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        _check_options(options)
        self._state = self._reset(_jax_key(self.np_random))
        self.elapsed_steps = 0
        obs, metrics = _to_numpy((self._state.obs, self._state.metrics))
        return obs, {key: value[()] for key, value in metrics.items()}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        self._state = self._step(self._state, _check_action(action, self.action_space.shape))
        self.elapsed_steps += 1
        obs, reward, done, metrics = _to_numpy((self._state.obs, self._state.reward, self._state.done, self._state.metrics))
        info = {key: value[()] for key, value in metrics.items()}
        return obs, float(reward), bool(done > 0), self.elapsed_steps >= self.episode_length, info


class MjxVectorEnv(VectorEnv[dict[str, np.ndarray], np.ndarray, np.ndarray]):
    """``num_envs`` environments of ``task`` in one batched, jitted program, with
    next-step autoreset (see the module doc); ``elapsed_steps`` counts each
    environment's steps since its reset. Rewards are float64, as ``SyncVectorEnv``'s."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, task: MjxTask, num_envs: int):
        refuse_warp(task.config, "mjx_dex.gym's vector environment")
        self.task = task
        self.num_envs = num_envs
        self.episode_length = task.config.episode_length
        self.single_observation_space = _observation_space(task)
        self.single_action_space = spaces.Box(-1.0, 1.0, (task.action_size,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._reset = jax.jit(self._batched_reset)
        self._step = jax.jit(self._autoreset_step)
        self._state = self._key = None
        self._autoreset = np.zeros(num_envs, bool)
        self.elapsed_steps = np.zeros(num_envs, np.int64)

    def _batched_reset(self, key: jax.Array):
        key, reset_key = jax.random.split(key)
        return jax.vmap(self.task.reset)(jax.random.split(reset_key, self.num_envs)), key

    def _autoreset_step(self, state, action: jax.Array, autoreset: jax.Array, key: jax.Array):
        fresh, key = self._batched_reset(key)
        stepped = jax.vmap(self.task.step)(state, action)
        select = lambda a, b: jnp.where(autoreset.reshape(autoreset.shape + (1,) * (a.ndim - 1)), a, b)
        return jax.tree.map(select, fresh, stepped), key

    def _info(self, metrics: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**metrics, **{f"_{key}": np.ones(self.num_envs, bool) for key in metrics}}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        _check_options(options)
        self._state, self._key = self._reset(_jax_key(self.np_random))
        self._autoreset = np.zeros(self.num_envs, bool)
        self.elapsed_steps = np.zeros(self.num_envs, np.int64)
        obs, metrics = _to_numpy((self._state.obs, self._state.metrics))
        return obs, self._info(metrics)

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = _check_action(actions, self.action_space.shape)
        autoreset = self._autoreset
        self._state, self._key = self._step(self._state, actions, autoreset, self._key)
        obs, reward, done, metrics = _to_numpy((self._state.obs, self._state.reward, self._state.done, self._state.metrics))
        self.elapsed_steps = np.where(autoreset, 0, self.elapsed_steps + 1)
        terminated = (done > 0) & ~autoreset
        truncated = self.elapsed_steps >= self.episode_length
        self._autoreset = terminated | truncated
        reward = np.where(autoreset, 0.0, reward.astype(np.float64))
        return obs, reward, terminated, truncated, self._info(metrics)
