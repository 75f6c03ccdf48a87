"""Soft Actor-Critic with twin critics and a learned temperature, one jitted iteration.

An iteration (``SAC.iteration``, pure and jittable) is:

1. a rollout of ``unroll_length`` steps of the ``num_envs`` auto-reset training
   environments (``acting.rollout``) with actions sampled from the tanh-Gaussian
   actor, or uniformly in [-1, 1] while the buffer holds fewer than
   ``min_replay_size`` transitions (learning starts);
2. the rollout's transitions go into the on-device ring buffer (``replay``) and its
   observations into the running observation statistics;
3. once the buffer holds ``min_replay_size`` transitions, ``lax.scan`` over
   ``gradient_steps_per_iteration`` gradient steps, each on a batch sampled
   uniformly from the buffer: the critics (``critic_loss``), then the actor
   (``actor_loss``, against the updated critics), then the temperature
   (``alpha_loss``, on the actor step's log-probabilities), then the target critics
   by Polyak averaging, theta_bar <- tau theta + (1 - tau) theta_bar.

Definitions and choices:

- ``replay_ratio`` counts sampled transitions per collected transition: gradient
  steps x batch_size / (num_envs x unroll_length). The config refuses a ratio that
  does not give a whole number of gradient steps. The update-to-data ratio (gradient
  steps per environment step) is ``replay_ratio / batch_size``
  (``SACConfig.update_to_data_ratio``); massively parallel off-policy methods run at
  replay ratios of 16-256 (docs/agents/sac.md).
- Bootstrapping uses ``Transition.termination``: a time-out (truncation) still
  bootstraps from the state it reached (``next_obs`` is the pre-reset observation).
- Observations are stored raw and normalised when used, with the current running
  statistics (as Brax's SAC does); the statistics include the newest rollout before
  that iteration's gradient steps. The actor reads ``obs[policy_obs_key]``, the
  critics ``obs[value_obs_key]``.
- Rewards are stored raw and multiplied by ``reward_scaling`` in the critic target.
- Evaluation and ``act`` use the deterministic action tanh(mean).

References (equation numbers as printed in the cited version):

- [haarnoja2018sac] T. Haarnoja, A. Zhou, P. Abbeel, S. Levine. Soft Actor-Critic:
  Off-Policy Maximum Entropy Deep Reinforcement Learning with a Stochastic Actor.
  ICML 2018, arXiv:1801.01290v2.
- [haarnoja2018sacapps] T. Haarnoja, A. Zhou, K. Hartikainen, G. Tucker, S. Ha,
  J. Tan, V. Kumar, H. Zhu, A. Gupta, P. Abbeel, S. Levine. Soft Actor-Critic
  Algorithms and Applications. arXiv:1812.05905v2.
"""

import dataclasses
from typing import Any, ClassVar, Literal

import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State
from flax import struct

from mjx_dex import normalization
from mjx_dex.agents import acting, replay, vision
from mjx_dex.agents.updates import guarded_update
from mjx_dex.agents.vision import ImageEncoderConfig
from mjx_dex.config import check
from mjx_dex.models.networks import QEnsemble, TanhGaussianPolicy


@dataclasses.dataclass(frozen=True)
class SACConfig:
    """SAC hyper-parameters. An iteration collects num_envs * unroll_length transitions."""

    RESUMABLE_FIELDS: ClassVar[tuple[str, ...]] = ("num_iterations",)

    # environment
    num_envs: int = 128
    """Parallel training environments."""
    unroll_length: int = 8
    """Steps per environment per iteration."""
    num_iterations: int = 1000
    """Training iterations of a run."""
    num_eval_envs: int = 64
    """Environments (one episode each) of an evaluation."""
    # replay
    batch_size: int = 512
    """Transitions per gradient step, sampled uniformly (with replacement) from the buffer."""
    replay_capacity: int = 1_000_000
    """Transitions the ring buffer holds (per seed; the oldest are overwritten). Must hold
    one batch and one iteration's transitions."""
    min_replay_size: int = 8192
    """Learning starts: until the buffer holds this many transitions, actions are uniform
    in [-1, 1] and no gradient step is taken."""
    replay_ratio: float = 16.0
    """Sampled transitions per collected one: gradient steps x batch_size / transitions
    collected per iteration; the gradient steps per iteration, replay_ratio * num_envs *
    unroll_length / batch_size, must be a positive integer. Not the update-to-data ratio
    (gradient steps per env step: ``update_to_data_ratio``)."""
    # optimisation
    actor_learning_rate: float = 3e-4
    """Adam step size of the actor."""
    critic_learning_rate: float = 3e-4
    """Adam step size of the twin critics."""
    alpha_learning_rate: float = 3e-4
    """Adam step size of log(alpha), the temperature."""
    discount: float = 0.99
    """gamma of the soft Bellman target."""
    tau: float = 0.005
    """Polyak step of the target critics after every gradient step (1: copy)."""
    init_alpha: float = 1.0
    """Initial temperature alpha (exp of the learned log alpha)."""
    target_entropy: float | None = None
    """Entropy target H-bar of the temperature loss; None: -action_size."""
    reward_scaling: float = 1.0
    """Multiplies the reward in the critic target."""
    normalize_observations: bool = True
    """Normalise network inputs with running mean and std of the collected observations."""
    # networks
    policy_hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layers of the actor."""
    q_hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layers of each of the two critics."""
    activation: Literal["swish", "tanh", "relu", "elu"] = "relu"
    """Activation of every hidden layer."""
    policy_obs_key: str = "state"
    """Observation the actor reads."""
    value_obs_key: str = "privileged_state"
    """Observation the critics read."""
    image_obs_key: str = ""
    """An (H, W) image observation the actor and the critics also read, each through its own
    conv encoder (``mjx_dex.agents.vision``; the twin critics share theirs); empty: none."""
    image_encoder: ImageEncoderConfig = ImageEncoderConfig()

    def __post_init__(self):
        for name in ("num_envs", "unroll_length", "num_eval_envs"):
            check(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)}")
        check(self.num_iterations >= 0, "num_iterations", f"must be >= 0, got {self.num_iterations}")
        self.gradient_steps_per_iteration  # validates the replay sizes (replay.check_sizes)
        for name in ("actor_learning_rate", "critic_learning_rate", "alpha_learning_rate", "init_alpha", "reward_scaling"):
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        check(0.0 <= self.discount <= 1.0, "discount", f"must be in [0, 1], got {self.discount}")
        check(0.0 < self.tau <= 1.0, "tau", f"must be in (0, 1], got {self.tau}")
        for name in ("policy_hidden_sizes", "q_hidden_sizes"):
            check(all(s >= 1 for s in getattr(self, name)), name, "sizes must be >= 1")
        check(self.activation in ("swish", "tanh", "relu", "elu"), "activation", f"unknown activation {self.activation!r}")

    @property
    def env_steps_per_iteration(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def gradient_steps_per_iteration(self) -> int:
        """replay_ratio * num_envs * unroll_length / batch_size, validated by ``replay.check_sizes``."""
        return replay.check_sizes(
            self.env_steps_per_iteration, self.batch_size, self.replay_capacity, self.min_replay_size, self.replay_ratio
        )

    @property
    def update_to_data_ratio(self) -> float:
        """Gradient steps per environment step (the literature's UTD ratio)."""
        return replay.update_to_data_ratio(self.gradient_steps_per_iteration, self.env_steps_per_iteration)

    def smoke(self) -> "SACConfig":
        """This config at a size that runs in seconds on a CPU (tests, CI)."""
        return dataclasses.replace(
            self, num_envs=4, unroll_length=4, num_iterations=2, num_eval_envs=4, batch_size=16, replay_capacity=64,
            min_replay_size=16, replay_ratio=2.0, policy_hidden_sizes=(16,), q_hidden_sizes=(16,),
            image_encoder=ImageEncoderConfig((4,), 8),
        )  # fmt: skip


@struct.dataclass
class SACState:
    """Everything a SAC run carries from one iteration to the next (checkpointed whole)."""

    policy_params: Any
    q_params: Any
    target_q_params: Any
    log_alpha: jax.Array
    policy_opt_state: Any
    q_opt_state: Any
    alpha_opt_state: Any
    obs_stats: normalization.RunningStatistics
    buffer: replay.ReplayBuffer
    env_state: State
    rng: jax.Array
    iteration: jax.Array


# -- the losses, pure functions of arrays ---------------------------------------------


def tanh_gaussian_log_prob(raw_action: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log pi(tanh(u)) of a = tanh(u), u ~ N(mean, exp(log_std)^2), summed over the last axis.

    log pi(a|s) = log mu(u|s) - sum_i log(1 - tanh(u_i)^2)  [haarnoja2018sac] app. C eq. (21),
    with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) for numerical stability.
    """
    gaussian = -0.5 * jnp.square((raw_action - mean) / jnp.exp(log_std)) - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    log_det_jacobian = 2.0 * (jnp.log(2.0) - raw_action - jax.nn.softplus(-2.0 * raw_action))
    return jnp.sum(gaussian - log_det_jacobian, axis=-1)


def sample_tanh_gaussian(key: jax.Array, mean: jax.Array, log_std: jax.Array) -> tuple[jax.Array, jax.Array]:
    """A reparameterised sample a = tanh(mean + std * eps), eps ~ N(0, I) ([haarnoja2018sacapps] sec. 4.2,
    the a = f(eps; s) of eq. (9)), and its log pi(a)."""
    raw_action = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return jnp.tanh(raw_action), tanh_gaussian_log_prob(raw_action, mean, log_std)


def critic_loss(q, next_target_q, next_log_prob, reward, termination, alpha, discount):
    """Soft Bellman residual of each critic, summed over critics, mean over the batch.

    ``q`` (B, K): the K online critics at (s, a); ``next_target_q`` (B, K): the target
    critics at (s', a'), a' ~ pi(.|s'), whose log-probability is ``next_log_prob`` (B,).
    The soft value of s' is min_k Q_bar_k(s', a') - alpha log pi(a'|s')
    ([haarnoja2018sacapps] eq. (3), one action sample, the minimum of the twin target
    critics, sec. 6) and each critic minimises
    J_Q = 1/2 (Q(s, a) - (r + gamma (1 - termination) V_bar(s')))^2  [haarnoja2018sacapps] eq. (5).
    Returns (loss, target).
    """
    next_value = jnp.min(next_target_q, axis=-1) - alpha * next_log_prob
    target = jax.lax.stop_gradient(reward + discount * (1.0 - termination) * next_value)
    loss = jnp.mean(jnp.sum(0.5 * jnp.square(q - target[..., None]), axis=-1))
    return loss, target


def actor_loss(alpha, log_prob, q):
    """J_pi = mean(alpha log pi(a|s) - min_k Q_k(s, a)), a the reparameterised sample whose
    log-probability is ``log_prob`` (B,), ``q`` (B, K) the critics at (s, a)
    [haarnoja2018sacapps] eq. (9), with the minimum of the twin critics (sec. 6)."""
    return jnp.mean(alpha * log_prob - jnp.min(q, axis=-1))


def alpha_loss(log_alpha, log_prob, target_entropy):
    """J(alpha) = mean(-alpha log pi(a|s) - alpha H_bar), alpha = exp(log_alpha)
    [haarnoja2018sacapps] eq. (18); ``log_prob`` is held constant."""
    return -jnp.exp(log_alpha) * jnp.mean(jax.lax.stop_gradient(log_prob) + target_entropy)


# -- the agent ------------------------------------------------------------------------


class SAC:
    """SAC for one config on one single-environment task; all methods are pure."""

    Config = SACConfig

    def __init__(self, config: SACConfig, task: Env, episode_length: int):
        self.config = config
        self.episode_length = episode_length
        self.train_env, self.eval_env = acting.make_envs(task, episode_length)
        sizes = self.train_env.observation_size
        for field in ("policy_obs_key", "value_obs_key"):
            key = getattr(config, field)
            check(key in sizes, field, f"the task has no observation {key!r}; it has {sorted(sizes)}")
        self.action_size = self.train_env.action_size
        self.target_entropy = float(-self.action_size if config.target_entropy is None else config.target_entropy)
        self.gradient_steps = config.gradient_steps_per_iteration
        vision.check_image_key(config.image_obs_key, sizes)
        self.obs_keys = tuple(sorted({config.policy_obs_key, config.value_obs_key, config.image_obs_key} - {""}))
        policy_net = TanhGaussianPolicy(config.policy_hidden_sizes, self.action_size, config.activation)
        self.policy_net = vision.wrap(policy_net, config.image_obs_key, config.image_encoder)
        self.q_net = vision.wrap(QEnsemble(config.q_hidden_sizes, 2, config.activation), config.image_obs_key, config.image_encoder)
        # learning rates live in the optimiser states (inject_hyperparams), not in the compiled
        # iteration, so runs that differ only in them (a learning-rate sweep) share one program
        adam = optax.inject_hyperparams(optax.adam)
        self.policy_optimizer = adam(learning_rate=config.actor_learning_rate)
        self.q_optimizer = adam(learning_rate=config.critic_learning_rate)
        self.alpha_optimizer = adam(learning_rate=config.alpha_learning_rate)

    # -- networks -----------------------------------------------------------------

    def _normalize(self, obs_stats, obs):
        obs = {k: obs[k] for k in self.obs_keys}
        return normalization.normalize(obs_stats, obs) if self.config.normalize_observations else obs

    def _distribution(self, policy_params, features):
        return self.policy_net.apply(policy_params, vision.network_input(features, self.config.policy_obs_key, self.config.image_obs_key))

    def _q(self, q_params, features, action):
        return self.q_net.apply(q_params, vision.network_input(features, self.config.value_obs_key, self.config.image_obs_key), action)

    def policy(self, state: SACState) -> dict:
        """What ``act`` needs: the actor's parameters and the observation statistics."""
        return {"policy": state.policy_params, "obs_stats": state.obs_stats}

    def act(self, policy_params: dict, obs: dict) -> jax.Array:
        """The deterministic action tanh(mean) for a batch of raw observations."""
        mean, _ = self._distribution(policy_params["policy"], self._normalize(policy_params["obs_stats"], obs))
        return jnp.tanh(mean)

    def sample_action(self, policy_params: dict, obs: dict, key: jax.Array) -> jax.Array:
        """A draw of the tanh-Gaussian actor (as the rollout acts after its warm-up)."""
        features = self._normalize(policy_params["obs_stats"], obs)
        return sample_tanh_gaussian(key, *self._distribution(policy_params["policy"], features))[0]

    def per_env(self, state: SACState):
        """True on the leaves of ``env_state`` (leading axis: environments), False elsewhere
        (parameters, optimiser states, statistics, the replay buffer, RNG, iteration)."""
        flags = jax.tree.map(lambda _: False, state)
        return flags.replace(env_state=jax.tree.map(lambda _: True, state.env_state))

    # -- training -----------------------------------------------------------------

    def init(self, key: jax.Array) -> SACState:
        policy_key, q_key, env_key, rng = jax.random.split(key, 4)
        env_state = self.train_env.reset(jax.random.split(env_key, self.config.num_envs))
        example_obs = {k: env_state.obs[k][0] for k in self.obs_keys}
        zero_action = jnp.zeros(self.action_size, jnp.float32)
        image_key = self.config.image_obs_key
        policy_params = self.policy_net.init(policy_key, vision.network_input(example_obs, self.config.policy_obs_key, image_key))
        q_params = self.q_net.init(q_key, vision.network_input(example_obs, self.config.value_obs_key, image_key), zero_action)
        log_alpha = jnp.log(jnp.asarray(self.config.init_alpha, jnp.float32))
        zero = jnp.zeros((), jnp.float32)
        example_item = {
            "obs": example_obs, "next_obs": example_obs, "action": zero_action, "reward": zero, "termination": zero,
        }  # fmt: skip
        return SACState(
            policy_params=policy_params,
            q_params=q_params,
            target_q_params=jax.tree.map(jnp.copy, q_params),
            log_alpha=log_alpha,
            policy_opt_state=self.policy_optimizer.init(policy_params),
            q_opt_state=self.q_optimizer.init(q_params),
            alpha_opt_state=self.alpha_optimizer.init(log_alpha),
            obs_stats=normalization.init_statistics(example_obs),
            buffer=replay.init(example_item, self.config.replay_capacity),
            env_state=env_state,
            rng=rng,
            iteration=jnp.zeros((), jnp.int32),
        )

    def _gradient_step(self, obs_stats, buffer, carry, key):
        """One update of the critics, the actor, the temperature and the target critics."""
        cfg = self.config
        (policy_params, q_params, target_q_params, log_alpha, policy_opt_state, q_opt_state, alpha_opt_state) = carry
        sample_key, next_action_key, action_key = jax.random.split(key, 3)
        batch = replay.sample(buffer, sample_key, cfg.batch_size)
        features = self._normalize(obs_stats, batch["obs"])
        next_features = self._normalize(obs_stats, batch["next_obs"])
        alpha = jnp.exp(log_alpha)

        next_action, next_log_prob = sample_tanh_gaussian(next_action_key, *self._distribution(policy_params, next_features))
        next_target_q = self._q(target_q_params, next_features, next_action)

        def q_loss_fn(params):
            q = self._q(params, features, batch["action"])
            reward = cfg.reward_scaling * batch["reward"]
            loss, target = critic_loss(q, next_target_q, next_log_prob, reward, batch["termination"], alpha, cfg.discount)
            return loss, (q, target)

        (q_loss, (q, target)), grads = jax.value_and_grad(q_loss_fn, has_aux=True)(q_params)
        q_params, q_opt_state, skipped_q = guarded_update(self.q_optimizer, grads, q_opt_state, q_params)

        def policy_loss_fn(params):
            action, log_prob = sample_tanh_gaussian(action_key, *self._distribution(params, features))
            return actor_loss(alpha, log_prob, self._q(q_params, features, action)), log_prob

        (policy_loss, log_prob), grads = jax.value_and_grad(policy_loss_fn, has_aux=True)(policy_params)
        policy_params, policy_opt_state, skipped_policy = guarded_update(self.policy_optimizer, grads, policy_opt_state, policy_params)

        temperature_loss, grad = jax.value_and_grad(alpha_loss)(log_alpha, log_prob, self.target_entropy)
        log_alpha, alpha_opt_state, skipped_alpha = guarded_update(self.alpha_optimizer, grad, alpha_opt_state, log_alpha)

        target_q_params = optax.incremental_update(q_params, target_q_params, cfg.tau)
        metrics = {
            "loss/critic": q_loss,
            "loss/actor": policy_loss,
            "loss/alpha": temperature_loss,
            "alpha": alpha,
            "q/mean": jnp.mean(q),
            "q/target": jnp.mean(target),
            "policy/entropy": -jnp.mean(log_prob),
            "train/skipped_updates": jnp.maximum(jnp.maximum(skipped_q, skipped_policy), skipped_alpha),
        }
        carry = (policy_params, q_params, target_q_params, log_alpha, policy_opt_state, q_opt_state, alpha_opt_state)
        return carry, metrics

    def iteration(self, state: SACState) -> tuple[SACState, dict]:
        """One training iteration (module docstring); jit this."""
        cfg = self.config
        rng, rollout_rng, update_rng = jax.random.split(state.rng, 3)
        warmup = state.buffer.size < cfg.min_replay_size

        def policy_step(obs, key):
            random_key, sample_key = jax.random.split(key)
            features = self._normalize(state.obs_stats, obs)
            action, _ = sample_tanh_gaussian(sample_key, *self._distribution(state.policy_params, features))
            random_action = jax.random.uniform(random_key, action.shape, minval=-1.0, maxval=1.0)
            return jnp.where(warmup, random_action, action), {}

        env_state, rollout = acting.rollout(
            self.train_env, policy_step, state.env_state, rollout_rng, cfg.unroll_length, self.obs_keys
        )
        items = {
            "obs": rollout.obs,
            "next_obs": rollout.next_obs,
            "action": rollout.action,
            "reward": rollout.reward,
            "termination": rollout.termination,
        }
        buffer = replay.insert_rollout(state.buffer, items, acting.transition_weights(rollout))  # no diverged step
        obs_stats = state.obs_stats
        if cfg.normalize_observations:
            obs_stats = normalization.update_statistics(obs_stats, rollout.obs, batch_ndim=2)

        carry = (
            state.policy_params, state.q_params, state.target_q_params, state.log_alpha,
            state.policy_opt_state, state.q_opt_state, state.alpha_opt_state,
        )  # fmt: skip
        keys = jax.random.split(update_rng, self.gradient_steps)

        learning = buffer.size >= cfg.min_replay_size
        carry, metrics = replay.scan_updates_when(
            learning, lambda c, k: self._gradient_step(obs_stats, buffer, c, k), carry, keys
        )
        (policy_params, q_params, target_q_params, log_alpha, policy_opt_state, q_opt_state, alpha_opt_state) = carry
        metrics["train/skipped_updates"] = jnp.round(metrics["train/skipped_updates"] * self.gradient_steps)  # a count

        metrics.update(acting.rollout_metrics(rollout))
        metrics["train/reward"] = jnp.mean(rollout.reward)
        metrics["train/learning"] = learning.astype(jnp.float32)
        metrics["replay/size"] = buffer.size.astype(jnp.float32)
        new_state = SACState(
            policy_params=policy_params,
            q_params=q_params,
            target_q_params=target_q_params,
            log_alpha=log_alpha,
            policy_opt_state=policy_opt_state,
            q_opt_state=q_opt_state,
            alpha_opt_state=alpha_opt_state,
            obs_stats=obs_stats,
            buffer=buffer,
            env_state=env_state,
            rng=rng,
            iteration=state.iteration + 1,
        )
        return new_state, metrics

    def evaluate(self, state: SACState, key: jax.Array) -> dict:
        """Deterministic-policy episodes on ``num_eval_envs`` fresh environments (``acting.evaluate_policy``)."""
        params = self.policy(state)
        return acting.evaluate_policy(
            self.eval_env, lambda obs: self.act(params, obs), self.config.num_eval_envs, key, self.episode_length
        )
