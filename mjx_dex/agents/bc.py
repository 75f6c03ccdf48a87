"""Behaviour cloning from a demonstration dataset ([li2025pirl] Table 1).

An MLP maps the task's observation to the demonstrated action and is fitted by mean
squared error, ``bc_loss``: L(theta) = mean over a batch and the action dimensions of
(pi_theta(s) - a)^2.

Definitions and choices:

- The dataset is an ``mjx_dex.demos`` file (``demos_path``), checked against the task
  (name, config fields, observation and action sizes). Whole episodes are held out for
  validation (``validation_fraction``, drawn with ``split_seed``, the same for every
  seed of a run), so the validation loss measures generalisation to unseen episodes,
  not to unseen steps of seen ones.
- [li2025pirl]'s network is 15 -> 128 -> 64 -> 8 and outputs the desired end-effector
  pose (7) and hand state (1). Our tasks take relative actions (``space_grasp``: delta
  position 3, delta Euler angles 3, grasp command 1), so the output layer has the task's
  action size and the network predicts the action itself; the hidden layers are the
  paper's (``hidden_sizes``; ELU as its PPO networks). The observations are normalised
  with the training split's mean and standard deviation, fixed before training; the
  deterministic action is the output clipped to [-1, 1].
- One iteration is one epoch: the training split reshuffled (per seed) and cut into
  ``batch_size`` batches (the last partial batch dropped), one Adam step each. BC
  steps no environment (``env_steps_per_iteration`` is 0); ``evaluate`` runs the policy
  on ``num_eval_envs`` fresh episodes and adds the validation loss.
- The dataset travels in the state (replicated, not per environment), so a checkpoint
  resumes exactly without the file and the compiled programs hold no large constants.
"""

import dataclasses
import os
from typing import ClassVar, Literal

import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.envs.base import Env
from flax import struct

from mjx_dex import demos as demo_store
from mjx_dex import normalization
from mjx_dex.agents import acting
from mjx_dex.config import check
from mjx_dex.models.networks import MLP


@dataclasses.dataclass(frozen=True)
class BCConfig:
    """Behaviour-cloning hyper-parameters."""

    RESUMABLE_FIELDS: ClassVar[tuple[str, ...]] = ("num_iterations", "demos_path")
    """``demos_path`` may change on resume: a run directory moved with its dataset (the
    dataset itself is in the checkpoint)."""

    demos_path: str = "demos/space_grasp.npz"
    """The demonstration file (``mjx_dex.demos`` format; ``experiments.run collect_demos`` writes one)."""
    num_iterations: int = 100
    """Epochs over the training split."""
    batch_size: int = 256
    """Transitions per gradient step; the training split must hold at least one batch."""
    learning_rate: float = 1e-3
    """Adam step size."""
    validation_fraction: float = 0.1
    """Fraction of the episodes held out (at least one episode whenever there are two)."""
    split_seed: int = 0
    """Seed of the episode split (independent of the run's seeds)."""
    hidden_sizes: tuple[int, ...] = (128, 64)
    """Hidden layers ([li2025pirl] Table 1)."""
    activation: Literal["swish", "tanh", "relu", "elu"] = "elu"
    num_eval_envs: int = 64
    """Environments (one episode each) of an evaluation."""
    policy_obs_key: str = "state"
    """The task observation the network reads; the dataset's ``observation_key`` must match."""
    num_envs: int = 0
    """Training environments: none, BC learns from the dataset alone."""

    def __post_init__(self):
        check(bool(self.demos_path), "demos_path", "needs the path of a demonstration file")
        check(self.num_iterations >= 0, "num_iterations", f"must be >= 0, got {self.num_iterations}")
        for name in ("batch_size", "num_eval_envs"):
            check(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)}")
        check(self.num_envs == 0, "num_envs", f"behaviour cloning steps no training environment, got {self.num_envs}")
        check(self.learning_rate > 0, "learning_rate", f"must be > 0, got {self.learning_rate}")
        check(0.0 <= self.validation_fraction < 1.0, "validation_fraction", f"must be in [0, 1), got {self.validation_fraction}")
        check(all(s >= 1 for s in self.hidden_sizes), "hidden_sizes", "sizes must be >= 1")

    @property
    def env_steps_per_iteration(self) -> int:
        return 0

    def smoke(self) -> "BCConfig":
        return dataclasses.replace(self, num_iterations=2, batch_size=32, hidden_sizes=(16,), num_eval_envs=4)


@struct.dataclass
class BCState:
    params: dict
    opt_state: optax.OptState
    obs_stats: normalization.RunningStatistics
    data: dict
    """``train_obs``, ``train_actions``, ``validation_obs``, ``validation_actions``."""
    rng: jax.Array
    iteration: jax.Array


def bc_loss(predicted: jax.Array, target: jax.Array) -> jax.Array:
    """Mean squared error over the batch and the action dimensions."""
    return jnp.mean(jnp.square(predicted - target))


def split_episodes(num_episodes: int, validation_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(training, validation) episode ids, a seeded permutation cut at the fraction."""
    order = np.random.default_rng(seed).permutation(num_episodes)
    held_out = int(round(validation_fraction * num_episodes))
    if validation_fraction > 0 and num_episodes >= 2:
        held_out = min(max(held_out, 1), num_episodes - 1)
    return np.sort(order[held_out:]), np.sort(order[:held_out])


def _file_stamp(path: str) -> tuple[int, int] | None:
    """(modification time in ns, size in bytes) of ``path``, or None if it can't be read."""
    try:
        status = os.stat(path)
    except OSError:
        return None
    return status.st_mtime_ns, status.st_size


class BC:
    """Behaviour cloning for one config on one task (the agent protocol); all methods are pure."""

    Config = BCConfig

    def __init__(self, config: BCConfig, task: Env, episode_length: int):
        self.config = config
        self.episode_length = episode_length
        _, self.eval_env = acting.make_envs(task, episode_length)
        sizes = self.eval_env.observation_size
        check(config.policy_obs_key in sizes, "policy_obs_key", f"the task has no observation {config.policy_obs_key!r}; it has {sorted(sizes)}")
        self.action_size = self.eval_env.action_size
        self.observation_size = sizes[config.policy_obs_key][-1]
        self.task_name, self.task_config = getattr(task, "name", None), getattr(task, "config", None)
        self.net = MLP(config.hidden_sizes, self.action_size, config.activation)
        self.optimizer = optax.inject_hyperparams(optax.adam)(learning_rate=config.learning_rate)
        self._dataset, self._dataset_stamp = None, None

    def dataset(self) -> dict[str, np.ndarray]:
        """The demonstrations split into training and validation arrays, checked against the
        task; loaded once, and again when the file has changed (an agent outlives a run:
        ``experiments.runner`` keeps trainers)."""
        stamp = _file_stamp(self.config.demos_path)
        if self._dataset is None or stamp != self._dataset_stamp:
            cfg = self.config
            demos = demo_store.load(cfg.demos_path, self.task_name, self.task_config, self.observation_size, self.action_size)
            check(demos.observation_key == cfg.policy_obs_key, "policy_obs_key",
                  f"{cfg.policy_obs_key!r}, but {cfg.demos_path} holds observations {demos.observation_key!r}")  # fmt: skip
            train_ids, validation_ids = split_episodes(demos.num_episodes, cfg.validation_fraction, cfg.split_seed)
            train, validation = demos.episodes(train_ids), demos.episodes(validation_ids)
            check(train.num_steps >= cfg.batch_size, "batch_size",
                  f"{cfg.batch_size} exceeds the {train.num_steps} training transitions of {cfg.demos_path}")  # fmt: skip
            self._dataset = {
                "train_obs": train.observations, "train_actions": train.actions,
                "validation_obs": validation.observations, "validation_actions": validation.actions,
            }  # fmt: skip
            self._dataset_stamp = stamp
        return self._dataset

    @property
    def num_batches(self) -> int:
        return self.dataset()["train_obs"].shape[0] // self.config.batch_size

    def _predict(self, params, obs_stats, observations):
        return self.net.apply(params, normalization.normalize(obs_stats, observations))

    def policy(self, state: BCState) -> dict:
        return {"params": state.params, "obs_stats": state.obs_stats}

    def act(self, policy_params: dict, obs: dict) -> jax.Array:
        """The network's action, clipped to [-1, 1]."""
        action = self._predict(policy_params["params"], policy_params["obs_stats"], obs[self.config.policy_obs_key])
        return jnp.clip(action, -1.0, 1.0)

    def policy_template(self) -> dict:
        """Shapes of ``policy(state)`` without the dataset (``mjx_dex.policy.load``)."""
        obs = jax.ShapeDtypeStruct((self.observation_size,), jnp.float32)
        params = jax.eval_shape(self.net.init, jax.random.PRNGKey(0), obs)
        return {"params": params, "obs_stats": jax.eval_shape(normalization.init_statistics, obs)}

    def per_env(self, state: BCState):
        return jax.tree.map(lambda _: False, state)

    def init(self, key: jax.Array) -> BCState:
        init_key, rng = jax.random.split(key)
        data = {k: jnp.asarray(v) for k, v in self.dataset().items()}
        stats = normalization.update_statistics(normalization.init_statistics(data["train_obs"][0]), data["train_obs"], 1)
        params = self.net.init(init_key, data["train_obs"][0])
        return BCState(
            params=params, opt_state=self.optimizer.init(params), obs_stats=stats, data=data, rng=rng,
            iteration=jnp.zeros((), jnp.int32),
        )  # fmt: skip

    def iteration(self, state: BCState) -> tuple[BCState, dict]:
        """One epoch over the reshuffled training split."""
        cfg = self.config
        rng, shuffle_key = jax.random.split(state.rng)
        num_batches = self.num_batches
        order = jax.random.permutation(shuffle_key, state.data["train_obs"].shape[0])[: num_batches * cfg.batch_size]
        batches = order.reshape(num_batches, cfg.batch_size)

        def step(carry, batch):
            params, opt_state = carry

            def loss_fn(p):
                return bc_loss(self._predict(p, state.obs_stats, state.data["train_obs"][batch]), state.data["train_actions"][batch])

            loss, grads = jax.value_and_grad(loss_fn)(params)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), loss

        (params, opt_state), losses = jax.lax.scan(step, (state.params, state.opt_state), batches)
        state = state.replace(params=params, opt_state=opt_state, rng=rng, iteration=state.iteration + 1)
        return state, {"loss/train": jnp.mean(losses), "train/episodes": jnp.zeros((), jnp.float32)}

    def validation_loss(self, state: BCState) -> jax.Array:
        """``bc_loss`` on the held-out episodes (NaN when none are held out)."""
        obs, actions = state.data["validation_obs"], state.data["validation_actions"]
        if obs.shape[0] == 0:
            return jnp.full((), jnp.nan, jnp.float32)
        return bc_loss(self._predict(state.params, state.obs_stats, obs), actions)

    def evaluate(self, state: BCState, key: jax.Array) -> dict:
        policy_params = self.policy(state)
        metrics = acting.evaluate_policy(
            self.eval_env, lambda obs: self.act(policy_params, obs), self.config.num_eval_envs, key, self.episode_length
        )
        return {**metrics, "eval/loss/validation": self.validation_loss(state)}
