"""Proximal Policy Optimisation, Brax-style, with seed 000's multi-critic and curiosity.

One jitted function per training iteration: a rollout of ``unroll_length`` steps of
``num_envs`` environments (``lax.scan``), the curiosity reward, GAE per value head,
``num_epochs`` passes of ``num_minibatches`` clipped-surrogate updates (``lax.scan``)
that also train the dynamics model, and last an update of the observation statistics.

- Observation statistics: the update scores the rollout with the statistics its
  behaviour policy used, and the new statistics serve from the next rollout on, so
  the PPO ratio is exactly 1 at the start of each update. (Brax updates them before
  the losses; then the stored log-probabilities and the recomputed ones see
  differently normalised inputs. On ``kinesthetic_rotate``'s first, synchronised
  episode that alone drove the clip fraction to 0.9 and the KL to 5.)

- Policy: diagonal Gaussian over pre-tanh actions u, action = tanh(u). Log
  probabilities are taken in u-space; the tanh Jacobian cancels in the PPO ratio.
  The entropy bonus uses the Gaussian's entropy.
- Asymmetric actor-critic: the policy reads ``obs[policy_obs_key]``, the critic
  ``obs[value_obs_key]``.
- Rewards: ``reward_components`` names what the agent learns from: "reward" (the
  task's composite), a task component (``info["rewards"][name]``: "ext", "hand"), or
  "unc", the curiosity reward of seed 000 eqs. (3-4): r_unc = -log f(s'|s, a) under
  a learned diagonal-Gaussian dynamics model f, centred on the rollout batch's mean
  and divided by a running standard deviation of its discounted return (as RND
  normalises its intrinsic reward). The seed leaves the scale open; centring is our
  reading: a Gaussian NLL has an arbitrary offset (it turns negative as f sharpens),
  and a persistently signed per-step reward would teach an episodic critic to end or
  to prolong episodes for its sign alone, not for novelty.
- Critics: with ``multi_critic`` one value head per component, each with its own
  discount and its own GAE (non-episodic heads ignore episode ends and bootstrap
  from the next state of the stream); the advantage is sum_h beta_h A_h (seed 000
  eq. 5: V_comp = sum_h beta_h V_h). Without it, one value learns the composite
  reward sum_h beta_h r_h (the seed's single-agent baseline).

- Observation encoder (seed 004): with ``pca_input_size`` N > 0, the last N entries
  of ``obs[pca_obs_key]`` are replaced by their ``pca_components`` principal
  coordinates before normalisation, in every network's input. The PCA is fitted in
  ``init`` on ``pca_num_steps`` steps of all ``num_envs`` training environments
  driven by uniformly random actions in [-1, 1] (the seed does not say which policy
  collected its F/T data; random actions are the policy-free reading), and kept,
  frozen, in ``params["obs_encoder"]``, so it is checkpointed with the run.

``train(config, task, rng, episode_length)`` runs the whole training as one pure
function, so ``jax.vmap`` over keys trains several seeds at once.
"""

import dataclasses
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State
from flax import struct

from mjx_dex import normalization, pca
from mjx_dex.agents.gae import compute_gae
from mjx_dex.config import check
from mjx_dex.models.networks import GaussianDynamics, GaussianPolicy, SeparateValueHeads, ValueHeads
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
    shared_value_torso: bool = True
    """Value heads share one torso (True) or each has its own MLP."""
    # rewards and critics (seed 000)
    reward_components: tuple[str, ...] = ("reward",)
    """"reward" (task composite), a task component of info["rewards"] ("ext", "hand"), or "unc" (curiosity)."""
    reward_coefficients: tuple[float, ...] = (1.0,)
    """beta of seed 000 eq. (5), one per component."""
    multi_critic: bool = False
    """One value head per component (MARL of seed 000) instead of one value on the beta-weighted sum."""
    component_discounts: tuple[float, ...] = ()
    """Discount of each component's head with multi_critic; empty: all use `discount`."""
    component_episodic: tuple[bool, ...] = ()
    """Whether each component's return stops at episode ends; empty: "unc" non-episodic, others episodic."""
    # curiosity (used when "unc" is a reward component)
    curiosity_obs_key: str = "state"
    """Observation whose change the dynamics model predicts."""
    dynamics_hidden_sizes: tuple[int, ...] = (256, 256)
    dynamics_learning_rate: float = 1e-3
    curiosity_discount: float = 0.99
    """Discount of the (centred) intrinsic return whose running std normalises r_unc."""
    # observation encoder (seed 004's PCA; module docstring)
    pca_obs_key: str = "state"
    pca_input_size: int = 0
    """0: no encoder; N: the last N entries of obs[pca_obs_key] are PCA-encoded."""
    pca_components: int = 18
    pca_num_steps: int = 150
    """Random-action steps per training environment whose observations fit the PCA."""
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
        components = self.reward_components
        check(len(components) >= 1, "reward_components", "needs at least one component")
        check(len(set(components)) == len(components), "reward_components", f"duplicate names in {components}")
        for name, values in (
            ("reward_coefficients", self.reward_coefficients),
            ("component_discounts", self.component_discounts),
            ("component_episodic", self.component_episodic),
        ):
            check(
                len(values) == len(components) or (name != "reward_coefficients" and not values),
                name,
                f"needs one value per reward component {components}, got {values}",
            )
        check(all(0.0 <= d <= 1.0 for d in self.component_discounts), "component_discounts", "must be in [0, 1]")
        check(0.0 <= self.curiosity_discount <= 1.0, "curiosity_discount", f"must be in [0, 1], got {self.curiosity_discount}")
        check(self.dynamics_learning_rate > 0, "dynamics_learning_rate", f"must be > 0, got {self.dynamics_learning_rate}")
        for name in ("policy_hidden_sizes", "value_hidden_sizes", "dynamics_hidden_sizes"):
            check(all(s >= 1 for s in getattr(self, name)), name, "sizes must be >= 1")
        check(self.pca_input_size >= 0, "pca_input_size", f"must be >= 0, got {self.pca_input_size}")
        if self.pca_input_size:
            check(
                1 <= self.pca_components <= self.pca_input_size,
                "pca_components",
                f"must be in [1, pca_input_size={self.pca_input_size}], got {self.pca_components}",
            )
            check(
                self.pca_num_steps * self.num_envs >= 2 * self.pca_input_size,
                "pca_num_steps",
                f"pca_num_steps * num_envs = {self.pca_num_steps * self.num_envs} samples are too few "
                f"to fit {self.pca_input_size} features (need at least {2 * self.pca_input_size})",
            )

    @property
    def env_steps_per_iteration(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def value_heads(self) -> tuple[str, ...]:
        return self.reward_components if self.multi_critic else ("composite",)

    @property
    def curiosity(self) -> bool:
        return "unc" in self.reward_components


AGENT_VARIANTS = ("ppo", "single_composite", "multi_critic")


def agent_variant(config: PPOConfig, variant: str, coefficients: tuple[float, float, float]) -> PPOConfig:
    """The seed 000 comparison's agents, identical but for their rewards and critics.

    ``ppo``: one critic on the task reward. ``single_composite``: one critic on
    b1 r_ext + b2 r_hand + b3 r_unc. ``multi_critic``: heads V_ext, V_hand, V_unc on
    their own rewards, advantages combined with (b1, b2, b3) (eq. 5).
    """
    check(variant in AGENT_VARIANTS, "agent", f"{variant!r} is not one of {list(AGENT_VARIANTS)}")
    if variant == "ppo":
        return dataclasses.replace(config, reward_components=("reward",), reward_coefficients=(1.0,), multi_critic=False,
                                   component_discounts=(), component_episodic=())  # fmt: skip
    return dataclasses.replace(
        config,
        reward_components=("ext", "hand", "unc"),
        reward_coefficients=tuple(coefficients),
        multi_critic=variant == "multi_critic",
    )


@struct.dataclass
class CuriosityState:
    """The dynamics model and the statistics that normalise r_unc."""

    params: dict
    opt_state: Any
    running_return: jax.Array
    """Per-env discounted intrinsic return, carried across iterations (non-episodic)."""
    return_stats: normalization.RunningStatistics


@struct.dataclass
class TrainState:
    """Everything a training run carries from one iteration to the next (checkpointed whole)."""

    params: dict
    opt_state: Any
    obs_stats: normalization.RunningStatistics
    env_state: State
    rng: jax.Array
    iteration: jax.Array
    curiosity: CuriosityState | None = None


class Transition(NamedTuple):
    """One environment step of a rollout, time-major after ``lax.scan``."""

    obs: dict
    next_obs: dict
    action: jax.Array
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
        keys = [("policy_obs_key", config.policy_obs_key), ("value_obs_key", config.value_obs_key)]
        if config.curiosity:
            keys.append(("curiosity_obs_key", config.curiosity_obs_key))
        if config.pca_input_size:
            keys.append(("pca_obs_key", config.pca_obs_key))
        for field, key in keys:
            check(key in sizes, field, f"the task has no observation {key!r}; it has {sorted(sizes)}")
        if config.pca_input_size:
            size = sizes[config.pca_obs_key][-1]
            check(
                config.pca_input_size <= size,
                "pca_input_size",
                f"{config.pca_input_size} exceeds the size of obs[{config.pca_obs_key!r}] ({size})",
            )
            sizes = {**sizes, config.pca_obs_key: (size - config.pca_input_size + config.pca_components,)}
        self.policy_net = GaussianPolicy(
            config.policy_hidden_sizes, train_env.action_size, config.activation, config.init_action_std
        )
        value_type = ValueHeads if config.shared_value_torso else SeparateValueHeads
        self.value_net = value_type(config.value_hidden_sizes, config.value_heads, config.activation)
        self.optimizer = optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(config.learning_rate))
        self._obs_keys = tuple(sorted({k for _, k in keys}))
        components = config.reward_components
        self._component_coefficients = jnp.array(config.reward_coefficients, jnp.float32)
        if config.multi_critic:
            self._head_coefficients = self._component_coefficients
            self._head_discounts = jnp.array(config.component_discounts or (config.discount,) * len(components), jnp.float32)
            self._head_episodic = jnp.array(config.component_episodic or [c != "unc" for c in components], jnp.float32)
        else:
            self._head_coefficients = jnp.ones(1, jnp.float32)
            self._head_discounts = jnp.array([config.discount], jnp.float32)
            self._head_episodic = jnp.ones(1, jnp.float32)
        if config.curiosity:
            self.dynamics_net = GaussianDynamics(
                config.dynamics_hidden_sizes, sizes[config.curiosity_obs_key][-1], config.activation
            )
            self.dynamics_optimizer = optax.chain(
                optax.clip_by_global_norm(config.max_grad_norm), optax.adam(config.dynamics_learning_rate)
            )

    # -- networks -----------------------------------------------------------------

    def _encode(self, encoder, obs):
        """The observations the networks read: the used keys, with the PCA applied."""
        obs = {k: obs[k] for k in self._obs_keys}
        if self.config.pca_input_size:
            key, size = self.config.pca_obs_key, self.config.pca_input_size
            encoder = jax.lax.stop_gradient(encoder)
            obs[key] = jnp.concatenate([obs[key][..., :-size], pca.encode(encoder, obs[key][..., -size:])], axis=-1)
        return obs

    def _normalize(self, obs_stats, obs, encoder=None):
        obs = self._encode(encoder, obs)
        return normalization.normalize(obs_stats, obs) if self.config.normalize_observations else obs

    def policy_distribution(self, params, obs_stats, obs):
        """(mean, log_std) of the pre-tanh action for raw observations ``obs``."""
        features = self._normalize(obs_stats, obs, params.get("obs_encoder"))
        return self.policy_net.apply(params["policy"], features[self.config.policy_obs_key])

    def values(self, params, obs_stats, obs):
        """Value of every head, shape (..., num_heads)."""
        features = self._normalize(obs_stats, obs, params.get("obs_encoder"))
        return self.value_net.apply(params["value"], features[self.config.value_obs_key])

    def act(self, params, obs_stats, obs, rng=None):
        """Action in [-1, 1]: tanh of the mean when ``rng`` is None, else of a sample."""
        mean, log_std = self.policy_distribution(params, obs_stats, obs)
        if rng is None:
            return jnp.tanh(mean)
        return jnp.tanh(mean + jnp.exp(log_std) * jax.random.normal(rng, mean.shape))

    def dynamics_nll(self, dynamics_params, obs_stats, obs, action, next_obs, encoder=None):
        """-log f(s'|s, a) (seed 000 eq. 4) of normalised states, summed over state dimensions."""
        key = self.config.curiosity_obs_key
        state = self._normalize(obs_stats, obs, encoder)[key]
        change = self._normalize(obs_stats, next_obs, encoder)[key] - state
        mean, log_std = self.dynamics_net.apply(dynamics_params, state, action)
        return -_gaussian_log_prob(change, mean, log_std)

    # -- training -----------------------------------------------------------------

    def fit_obs_encoder(self, rng: jax.Array) -> dict:
        """The PCA of seed 004, fitted on random-action rollouts (module docstring)."""
        cfg = self.config
        reset_rng, action_rng = jax.random.split(rng)
        state = self.train_env.reset(jax.random.split(reset_rng, cfg.num_envs))

        def step(state, step_rng):
            action = jax.random.uniform(step_rng, (cfg.num_envs, self.train_env.action_size), minval=-1.0, maxval=1.0)
            state = self.train_env.step(state, action)
            return state, state.obs[cfg.pca_obs_key][..., -cfg.pca_input_size :]

        _, samples = jax.lax.scan(step, state, jax.random.split(action_rng, cfg.pca_num_steps))
        return pca.fit(samples.reshape(-1, cfg.pca_input_size), cfg.pca_components)

    def init(self, rng: jax.Array) -> TrainState:
        policy_rng, value_rng, dynamics_rng, env_rng, rng = jax.random.split(rng, 5)
        env_state = self.train_env.reset(jax.random.split(env_rng, self.config.num_envs))
        params = {}
        if self.config.pca_input_size:
            encoder_rng, rng = jax.random.split(rng)
            params["obs_encoder"] = self.fit_obs_encoder(encoder_rng)
        example = self._encode(params.get("obs_encoder"), {k: env_state.obs[k][0] for k in self._obs_keys})
        obs_stats = normalization.init_statistics(example)
        params.update({
            "policy": self.policy_net.init(policy_rng, example[self.config.policy_obs_key]),
            "value": self.value_net.init(value_rng, example[self.config.value_obs_key]),
        })  # fmt: skip
        curiosity = None
        if self.config.curiosity:
            dynamics_params = self.dynamics_net.init(
                dynamics_rng, example[self.config.curiosity_obs_key], jnp.zeros(self.train_env.action_size)
            )
            curiosity = CuriosityState(
                dynamics_params,
                self.dynamics_optimizer.init(dynamics_params),
                jnp.zeros(self.config.num_envs, jnp.float32),
                normalization.init_statistics(jnp.zeros((), jnp.float32)),
            )
        opt_state = self.optimizer.init(params)
        return TrainState(params, opt_state, obs_stats, env_state, rng, jnp.zeros((), jnp.int32), curiosity)

    def _component_rewards(self, state: State) -> jax.Array:
        """Task reward components, (..., num_components); "unc" is filled in after the rollout."""
        rewards = []
        for name in self.config.reward_components:
            if name == "reward":
                rewards.append(state.reward)
            elif name == "unc":
                rewards.append(jnp.zeros_like(state.reward))
            else:
                if name not in state.info["rewards"]:
                    raise KeyError(f"reward component {name!r} is not a task reward; the task has {sorted(state.info['rewards'])}")
                rewards.append(state.info["rewards"][name])
        return jnp.stack(rewards, axis=-1) * self.config.reward_scaling

    def _rollout(self, params, obs_stats, env_state, rng):
        def env_step(carry, _):
            state, rng = carry
            rng, action_rng = jax.random.split(rng)
            mean, log_std = self.policy_distribution(params, obs_stats, state.obs)
            raw_action = mean + jnp.exp(log_std) * jax.random.normal(action_rng, mean.shape)
            action = jnp.tanh(raw_action)
            next_state = self.train_env.step(state, action)
            truncation = next_state.info["truncation"]
            transition = Transition(
                obs={k: state.obs[k] for k in self._obs_keys},
                next_obs={k: next_state.info["final_obs"][k] for k in self._obs_keys},
                action=action,
                raw_action=raw_action,
                log_prob=_gaussian_log_prob(raw_action, mean, log_std),
                rewards=self._component_rewards(next_state),
                termination=next_state.done * (1.0 - truncation),
                episode_end=next_state.done,
                metrics=next_state.metrics,
            )
            return (next_state, rng), transition

        (env_state, _), rollout = jax.lax.scan(env_step, (env_state, rng), None, length=self.config.unroll_length)
        return env_state, rollout

    def _curiosity_rewards(self, curiosity: CuriosityState, obs_stats, rollout: Transition, encoder=None):
        """Normalised r_unc for every transition, the raw NLL, and the updated statistics.

        r_unc = (nll - mean_batch(nll)) / std(R), R the running discounted return of the
        centred nll (per env, across episodes and iterations)."""
        raw = self.dynamics_nll(curiosity.params, obs_stats, rollout.obs, rollout.action, rollout.next_obs, encoder)
        centred = raw - jnp.mean(raw)

        def discounted(running, reward):
            running = self.config.curiosity_discount * running + reward
            return running, running

        running_return, returns = jax.lax.scan(discounted, curiosity.running_return, centred)
        return_stats = normalization.update_statistics(curiosity.return_stats, returns, batch_ndim=2)
        variance = return_stats.sum_squared_deviations / jnp.maximum(return_stats.count, 1.0)
        normalised = centred / jnp.sqrt(variance + 1e-8)
        return normalised, raw, curiosity.replace(running_return=running_return, return_stats=return_stats)

    def _advantages(self, params, obs_stats, rollout: Transition, last_obs, head_rewards):
        """Per-head GAE; episodic heads bootstrap from the state each step reached, others
        from the next state of the stream and ignore episode ends."""
        last_obs = {k: last_obs[k] for k in rollout.obs}
        obs_stream = jax.tree.map(lambda seq, last: jnp.concatenate([seq, last[None]]), rollout.obs, last_obs)
        stream_values = self.values(params, obs_stats, obs_stream)
        values, next_stream_values = stream_values[:-1], stream_values[1:]
        final_values = self.values(params, obs_stats, rollout.next_obs)
        episodic = self._head_episodic
        bootstrap = episodic * final_values + (1.0 - episodic) * next_stream_values
        return compute_gae(
            head_rewards,
            values,
            bootstrap,
            rollout.termination[..., None] * episodic,
            rollout.episode_end[..., None] * episodic,
            self._head_discounts,
            self.config.gae_lambda,
        )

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

    def _dynamics_loss(self, dynamics_params, obs_stats, batch, encoder):
        """Seed 000 eq. (3): mean negative log-likelihood of the observed state changes."""
        nll = self.dynamics_nll(dynamics_params, obs_stats, batch["obs"], batch["action"], batch["next_obs"], encoder)
        return jnp.mean(nll)

    def iteration(self, ts: TrainState) -> tuple[TrainState, dict]:
        """One training iteration (jit this); returns the new state and its metrics."""
        cfg = self.config
        rng, rollout_rng, shuffle_rng = jax.random.split(ts.rng, 3)
        env_state, rollout = self._rollout(ts.params, ts.obs_stats, ts.env_state, rollout_rng)
        obs_stats = ts.obs_stats  # the behaviour policy's: every loss of this iteration uses them (docstring)

        metrics = {}
        component_rewards = rollout.rewards
        curiosity = ts.curiosity
        if cfg.curiosity:
            unc, raw_unc, curiosity = self._curiosity_rewards(curiosity, obs_stats, rollout, ts.params.get("obs_encoder"))
            index = cfg.reward_components.index("unc")
            component_rewards = component_rewards.at[..., index].set(unc * cfg.reward_scaling)
            metrics.update({
                "curiosity/r_unc_mean": jnp.mean(unc), "curiosity/r_unc_std": jnp.std(unc),
                "curiosity/nll_mean": jnp.mean(raw_unc),
            })  # fmt: skip
        if cfg.multi_critic:
            head_rewards = component_rewards
        else:
            head_rewards = jnp.sum(component_rewards * self._component_coefficients, axis=-1, keepdims=True)
        advantages, value_targets = self._advantages(ts.params, obs_stats, rollout, env_state.obs, head_rewards)
        data = {
            "obs": rollout.obs,
            "raw_action": rollout.raw_action,
            "log_prob": rollout.log_prob,
            "advantage": jnp.sum(advantages * self._head_coefficients, axis=-1),
            "value_target": value_targets,
        }
        if cfg.curiosity:
            data.update({"action": rollout.action, "next_obs": rollout.next_obs})
        batch_size = cfg.env_steps_per_iteration
        data = jax.tree.map(lambda x: x.reshape((batch_size, *x.shape[2:])), data)

        def minibatch_step(carry, minibatch):
            params, opt_state, curiosity = carry
            grads, loss_metrics = jax.grad(self._loss, has_aux=True)(params, obs_stats, minibatch)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            params = optax.apply_updates(params, updates)
            if cfg.curiosity:
                dynamics_loss, dynamics_grads = jax.value_and_grad(self._dynamics_loss)(
                    curiosity.params, obs_stats, minibatch, params.get("obs_encoder")
                )
                updates, dynamics_opt_state = self.dynamics_optimizer.update(dynamics_grads, curiosity.opt_state, curiosity.params)
                curiosity = curiosity.replace(params=optax.apply_updates(curiosity.params, updates), opt_state=dynamics_opt_state)
                loss_metrics = {**loss_metrics, "loss/dynamics_nll": dynamics_loss}
            return (params, opt_state, curiosity), loss_metrics

        def epoch_step(carry, epoch_rng):
            order = jax.random.permutation(epoch_rng, batch_size)
            minibatches = jax.tree.map(
                lambda x: x[order].reshape((cfg.num_minibatches, -1, *x.shape[1:])), data
            )
            return jax.lax.scan(minibatch_step, carry, minibatches)

        (params, opt_state, curiosity), loss_metrics = jax.lax.scan(
            epoch_step, (ts.params, ts.opt_state, curiosity), jax.random.split(shuffle_rng, cfg.num_epochs)
        )
        metrics.update({k: jnp.mean(v) for k, v in loss_metrics.items()})
        metrics.update(_episode_end_means(rollout.metrics, rollout.episode_end))
        metrics["train/reward"] = jnp.mean(jnp.sum(component_rewards * self._component_coefficients, axis=-1))
        metrics["train/episodes"] = jnp.sum(rollout.episode_end)
        metrics["train/diverged"] = jnp.sum(rollout.metrics["diverged"])
        next_obs_stats = obs_stats
        if cfg.normalize_observations:
            encoded = self._encode(ts.params.get("obs_encoder"), rollout.obs)
            next_obs_stats = normalization.update_statistics(obs_stats, encoded, batch_ndim=2)
        new_state = TrainState(params, opt_state, next_obs_stats, env_state, rng, ts.iteration + 1, curiosity)
        return new_state, metrics

    def evaluate(self, ts: TrainState, rng: jax.Array) -> dict:
        """Deterministic-policy episodes on ``num_eval_envs`` fresh environments.

        Returns the mean over environments of each metric at the step its episode
        ended (``episode/return`` is the undiscounted return).
        """
        state = self.eval_env.reset(jax.random.split(rng, self.config.num_eval_envs))
        final_metrics = final_episode_metrics(
            self.eval_env, lambda obs: self.act(ts.params, ts.obs_stats, obs), state, self.episode_length
        )
        return {f"eval/{k}": jnp.mean(v) for k, v in final_metrics.items()}


def final_episode_metrics(env: Env, policy, state: State, episode_length: int) -> dict:
    """Runs ``policy(obs) -> action`` from ``state`` for ``episode_length`` steps of a
    non-resetting ``env``; returns each metric at the step its episode ended."""

    def step(carry, _):
        state, ended, final_metrics = carry
        state = env.step(state, policy(state.obs))
        newly_ended = (state.done > 0) & ~ended
        final_metrics = jax.tree.map(lambda new, old: jnp.where(newly_ended, new, old), state.metrics, final_metrics)
        return (state, ended | newly_ended, final_metrics), None

    initial = (state, jnp.zeros(state.done.shape, bool), state.metrics)
    (_, _, final_metrics), _ = jax.lax.scan(step, initial, None, length=episode_length)
    return final_metrics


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
