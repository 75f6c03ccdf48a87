"""Proximal Policy Optimisation, Brax-style: one jitted function per training iteration.

An iteration is: a rollout of ``unroll_length`` steps of ``num_envs`` environments
(``lax.scan``), an update of the observation statistics, GAE per value head, and
``num_epochs`` passes of ``num_minibatches`` clipped-surrogate updates (``lax.scan``).

- Policy: diagonal Gaussian over pre-tanh actions u, action = tanh(u). Log
  probabilities are taken in u-space; the tanh Jacobian cancels in the PPO ratio.
  The entropy bonus uses the Gaussian's entropy.
- Asymmetric actor-critic: the policy reads ``obs[policy_obs_key]``, the critic
  ``obs[value_obs_key]``.
- Value heads: the critic has one output per name in ``value_heads``; head
  "reward" learns the task's composite ``reward``, any other name learns
  ``info["rewards"][name]``. Each head has its own GAE; the policy's advantage is
  sum_h coefficient_h A_h, normalised per minibatch (seed 000 eq. 5 for heads
  ext/hand/unc). With the default single head this is plain PPO.

``train(config, task, rng)`` runs the whole training as one pure function, so
``jax.vmap(lambda k: train(config, task, k))(keys)`` trains several seeds at once.
"""

import dataclasses
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State
from flax import struct

from mjx_dex import normalization
from mjx_dex.agents.gae import compute_gae
from mjx_dex.config import check
from mjx_dex.models.networks import GaussianPolicy, ValueHeads
from mjx_dex.wrappers import DivergenceGuard, EpisodeWrapper, VmapWrapper, wrap_for_training


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters. Batch = num_envs * unroll_length transitions per iteration."""

    # environment
    num_envs: int = 1024
    """Parallel training environments."""
    unroll_length: int = 16
    """Steps per environment per iteration."""
    num_iterations: int = 100
    """Training iterations of ``train``."""
    # PPO
    learning_rate: float = 3e-4
    num_epochs: int = 4
    num_minibatches: int = 8
    discount: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_cost: float = 1e-3
    value_loss_coef: float = 0.5
    max_grad_norm: float = 1.0
    reward_scaling: float = 1.0
    """Multiplies every head's reward before GAE."""
    normalize_observations: bool = True
    normalize_advantages: bool = True
    # networks
    policy_hidden_sizes: tuple[int, ...] = (256, 256)
    value_hidden_sizes: tuple[int, ...] = (256, 256)
    activation: Literal["swish", "tanh", "relu", "elu"] = "swish"
    init_action_std: float = 0.5
    policy_obs_key: str = "state"
    value_obs_key: str = "privileged_state"
    value_heads: tuple[str, ...] = ("reward",)
    """Named value heads; "reward" is the composite task reward, others info["rewards"][name]."""
    head_coefficients: tuple[float, ...] = (1.0,)
    """beta_h of seed 000 eq. (5), one per head."""
    # evaluation
    num_eval_envs: int = 64

    def __post_init__(self):
        for name in ("num_envs", "unroll_length", "num_epochs", "num_minibatches", "num_eval_envs"):
            check(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)}")
        check(self.num_iterations >= 0, "num_iterations", f"must be >= 0, got {self.num_iterations}")
        for name in ("learning_rate", "clip_epsilon", "max_grad_norm", "init_action_std", "reward_scaling"):
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        for name in ("discount", "gae_lambda"):
            check(0.0 <= getattr(self, name) <= 1.0, name, f"must be in [0, 1], got {getattr(self, name)}")
        for name in ("entropy_cost", "value_loss_coef"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        batch = self.num_envs * self.unroll_length
        check(
            batch % self.num_minibatches == 0,
            "num_minibatches",
            f"{self.num_minibatches} does not divide the batch num_envs * unroll_length = {batch}",
        )
        check(len(self.value_heads) >= 1, "value_heads", "needs at least one head")
        check(len(set(self.value_heads)) == len(self.value_heads), "value_heads", f"duplicate names in {self.value_heads}")
        check(
            len(self.head_coefficients) == len(self.value_heads),
            "head_coefficients",
            f"needs one coefficient per head {self.value_heads}, got {self.head_coefficients}",
        )
        check(all(s >= 1 for s in self.policy_hidden_sizes), "policy_hidden_sizes", "sizes must be >= 1")
        check(all(s >= 1 for s in self.value_hidden_sizes), "value_hidden_sizes", "sizes must be >= 1")

    @property
    def env_steps_per_iteration(self) -> int:
        return self.num_envs * self.unroll_length


@struct.dataclass
class TrainState:
    """Everything a training run carries from one iteration to the next (checkpointed whole)."""

    params: dict
    opt_state: Any
    obs_stats: normalization.RunningStatistics
    env_state: State
    rng: jax.Array
    iteration: jax.Array


class Transition(NamedTuple):
    """One environment step of a rollout, time-major after ``lax.scan``."""

    obs: dict
    next_obs: dict
    raw_action: jax.Array
    log_prob: jax.Array
    rewards: jax.Array
    termination: jax.Array
    episode_end: jax.Array
    metrics: dict


def _gaussian_log_prob(x, mean, log_std):
    return jnp.sum(-0.5 * jnp.square((x - mean) / jnp.exp(log_std)) - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def _gaussian_entropy(log_std):
    return jnp.sum(log_std + 0.5 * (1.0 + jnp.log(2 * jnp.pi)), axis=-1)


def make_envs(task: Env, config: PPOConfig, episode_length: int, **wrap_kwargs) -> tuple[Env, Env]:
    """Training env (auto-reset stack of ``wrap_for_training``) and evaluation env (no auto-reset)."""
    train_env = wrap_for_training(task, episode_length, **wrap_kwargs)
    eval_env = VmapWrapper(EpisodeWrapper(DivergenceGuard(task), episode_length))
    return train_env, eval_env


class PPO:
    """PPO for one config and one pair of batched environments; all methods are pure."""

    def __init__(self, config: PPOConfig, train_env: Env, eval_env: Env, episode_length: int):
        self.config = config
        self.train_env, self.eval_env = train_env, eval_env
        self.episode_length = episode_length
        sizes = train_env.observation_size
        for field, key in (("policy_obs_key", config.policy_obs_key), ("value_obs_key", config.value_obs_key)):
            check(key in sizes, field, f"the task has no observation {key!r}; it has {sorted(sizes)}")
        self.policy_net = GaussianPolicy(
            config.policy_hidden_sizes, train_env.action_size, config.activation, config.init_action_std
        )
        self.value_net = ValueHeads(config.value_hidden_sizes, config.value_heads, config.activation)
        self.optimizer = optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(config.learning_rate))
        self._obs_keys = tuple(sorted({config.policy_obs_key, config.value_obs_key}))
        self._head_coefficients = jnp.array(config.head_coefficients, jnp.float32)
        self._head_discounts = jnp.full(len(config.value_heads), config.discount, jnp.float32)

    # -- networks -----------------------------------------------------------------

    def _normalize(self, obs_stats, obs):
        obs = {k: obs[k] for k in self._obs_keys}
        return normalization.normalize(obs_stats, obs) if self.config.normalize_observations else obs

    def policy_distribution(self, params, obs_stats, obs):
        """(mean, log_std) of the pre-tanh action for raw observations ``obs``."""
        return self.policy_net.apply(params["policy"], self._normalize(obs_stats, obs)[self.config.policy_obs_key])

    def values(self, params, obs_stats, obs):
        """Value of every head, shape (..., num_heads)."""
        return self.value_net.apply(params["value"], self._normalize(obs_stats, obs)[self.config.value_obs_key])

    def act(self, params, obs_stats, obs, rng=None):
        """Action in [-1, 1]: tanh of the mean when ``rng`` is None, else of a sample."""
        mean, log_std = self.policy_distribution(params, obs_stats, obs)
        if rng is None:
            return jnp.tanh(mean)
        return jnp.tanh(mean + jnp.exp(log_std) * jax.random.normal(rng, mean.shape))

    # -- training -----------------------------------------------------------------

    def init(self, rng: jax.Array) -> TrainState:
        policy_rng, value_rng, env_rng, rng = jax.random.split(rng, 4)
        env_state = self.train_env.reset(jax.random.split(env_rng, self.config.num_envs))
        example = {k: env_state.obs[k][0] for k in self._obs_keys}
        obs_stats = normalization.init_statistics(example)
        params = {
            "policy": self.policy_net.init(policy_rng, example[self.config.policy_obs_key]),
            "value": self.value_net.init(value_rng, example[self.config.value_obs_key]),
        }
        return TrainState(params, self.optimizer.init(params), obs_stats, env_state, rng, jnp.zeros((), jnp.int32))

    def _head_rewards(self, state: State) -> jax.Array:
        rewards = [
            state.reward if name == "reward" else state.info["rewards"][name] for name in self.config.value_heads
        ]
        return jnp.stack(rewards, axis=-1) * self.config.reward_scaling

    def _rollout(self, params, obs_stats, env_state, rng):
        def env_step(carry, _):
            state, rng = carry
            rng, action_rng = jax.random.split(rng)
            mean, log_std = self.policy_distribution(params, obs_stats, state.obs)
            raw_action = mean + jnp.exp(log_std) * jax.random.normal(action_rng, mean.shape)
            next_state = self.train_env.step(state, jnp.tanh(raw_action))
            truncation = next_state.info["truncation"]
            transition = Transition(
                obs={k: state.obs[k] for k in self._obs_keys},
                next_obs={k: next_state.info["final_obs"][k] for k in self._obs_keys},
                raw_action=raw_action,
                log_prob=_gaussian_log_prob(raw_action, mean, log_std),
                rewards=self._head_rewards(next_state),
                termination=next_state.done * (1.0 - truncation),
                episode_end=next_state.done,
                metrics=next_state.metrics,
            )
            return (next_state, rng), transition

        (env_state, _), rollout = jax.lax.scan(env_step, (env_state, rng), None, length=self.config.unroll_length)
        return env_state, rollout

    def _loss(self, params, obs_stats, batch):
        cfg = self.config
        mean, log_std = self.policy_distribution(params, obs_stats, batch["obs"])
        log_prob = _gaussian_log_prob(batch["raw_action"], mean, log_std)
        ratio = jnp.exp(log_prob - batch["log_prob"])
        advantage = batch["advantage"]
        if cfg.normalize_advantages:
            advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
        surrogate = jnp.minimum(ratio * advantage, jnp.clip(ratio, 1 - cfg.clip_epsilon, 1 + cfg.clip_epsilon) * advantage)
        policy_loss = -jnp.mean(surrogate)
        values = self.values(params, obs_stats, batch["obs"])
        head_value_losses = 0.5 * jnp.mean(jnp.square(values - batch["value_target"]), axis=0)
        value_loss = jnp.sum(head_value_losses)
        entropy = jnp.mean(_gaussian_entropy(log_std))
        total = policy_loss + cfg.value_loss_coef * value_loss - cfg.entropy_cost * entropy
        metrics = {
            "loss/policy": policy_loss,
            "loss/value": value_loss,
            "loss/entropy": entropy,
            "loss/approx_kl": jnp.mean(batch["log_prob"] - log_prob),
            "loss/clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > cfg.clip_epsilon).astype(jnp.float32)),
            **{f"loss/value_{name}": head_value_losses[i] for i, name in enumerate(cfg.value_heads)},
        }
        return total, metrics

    def iteration(self, ts: TrainState) -> tuple[TrainState, dict]:
        """One training iteration (jit this); returns the new state and its metrics."""
        cfg = self.config
        rng, rollout_rng, shuffle_rng = jax.random.split(ts.rng, 3)
        env_state, rollout = self._rollout(ts.params, ts.obs_stats, ts.env_state, rollout_rng)
        obs_stats = ts.obs_stats
        if cfg.normalize_observations:
            obs_stats = normalization.update_statistics(obs_stats, rollout.obs, batch_ndim=2)

        values = self.values(ts.params, obs_stats, rollout.obs)
        bootstrap = self.values(ts.params, obs_stats, rollout.next_obs)
        advantages, value_targets = compute_gae(
            rollout.rewards,
            values,
            bootstrap,
            rollout.termination[..., None],
            rollout.episode_end[..., None],
            self._head_discounts,
            cfg.gae_lambda,
        )
        data = {
            "obs": rollout.obs,
            "raw_action": rollout.raw_action,
            "log_prob": rollout.log_prob,
            "advantage": jnp.sum(advantages * self._head_coefficients, axis=-1),
            "value_target": value_targets,
        }
        batch_size = cfg.env_steps_per_iteration
        data = jax.tree.map(lambda x: x.reshape((batch_size, *x.shape[2:])), data)

        def minibatch_step(carry, minibatch):
            params, opt_state = carry
            grads, loss_metrics = jax.grad(self._loss, has_aux=True)(params, obs_stats, minibatch)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), loss_metrics

        def epoch_step(carry, epoch_rng):
            order = jax.random.permutation(epoch_rng, batch_size)
            minibatches = jax.tree.map(
                lambda x: x[order].reshape((cfg.num_minibatches, -1, *x.shape[1:])), data
            )
            return jax.lax.scan(minibatch_step, carry, minibatches)

        (params, opt_state), loss_metrics = jax.lax.scan(
            epoch_step, (ts.params, ts.opt_state), jax.random.split(shuffle_rng, cfg.num_epochs)
        )
        metrics = {k: jnp.mean(v) for k, v in loss_metrics.items()}
        metrics.update(_episode_end_means(rollout.metrics, rollout.episode_end))
        metrics["train/reward"] = jnp.mean(rollout.rewards[..., 0])
        metrics["train/episodes"] = jnp.sum(rollout.episode_end)
        metrics["train/diverged"] = jnp.sum(rollout.metrics["diverged"])
        new_state = TrainState(params, opt_state, obs_stats, env_state, rng, ts.iteration + 1)
        return new_state, metrics

    def evaluate(self, ts: TrainState, rng: jax.Array) -> dict:
        """Deterministic-policy episodes on ``num_eval_envs`` fresh environments.

        Returns the mean over environments of each metric at the step its episode
        ended (``episode/return`` is the undiscounted return).
        """
        state = self.eval_env.reset(jax.random.split(rng, self.config.num_eval_envs))

        def step(carry, _):
            state, ended, final_metrics = carry
            action = self.act(ts.params, ts.obs_stats, state.obs)
            state = self.eval_env.step(state, action)
            newly_ended = (state.done > 0) & ~ended
            final_metrics = jax.tree.map(
                lambda new, old: jnp.where(newly_ended, new, old), state.metrics, final_metrics
            )
            return (state, ended | newly_ended, final_metrics), None

        initial = (state, jnp.zeros(self.config.num_eval_envs, bool), state.metrics)
        (_, _, final_metrics), _ = jax.lax.scan(step, initial, None, length=self.episode_length)
        return {f"eval/{k}": jnp.mean(v) for k, v in final_metrics.items()}


def _episode_end_means(metrics: dict, episode_end: jax.Array) -> dict:
    """Mean of each metric over the steps where an episode ended (0 when none did)."""
    count = jnp.maximum(jnp.sum(episode_end), 1.0)
    return {f"episode_end/{k}": jnp.sum(v * episode_end) / count for k, v in metrics.items()}


def train(config: PPOConfig, task: Env, rng: jax.Array, episode_length: int) -> tuple[TrainState, dict]:
    """Trains ``config.num_iterations`` iterations as one pure, jittable, vmappable function.

    Returns the final TrainState and the per-iteration metrics stacked along axis 0.
    """
    train_env, eval_env = make_envs(task, config, episode_length)
    agent = PPO(config, train_env, eval_env, episode_length)
    return jax.lax.scan(lambda ts, _: agent.iteration(ts), agent.init(rng), None, length=config.num_iterations)
