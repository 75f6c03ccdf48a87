"""Proximal Policy Optimisation [schulman2017ppo], Brax-style, with [tams2018inhand]'s multi-critic and curiosity.

One jitted function per training iteration: a rollout of ``unroll_length`` steps of
``num_envs`` environments (``acting.rollout``, ``lax.scan``), the curiosity reward,
GAE per value head, ``num_epochs`` passes of ``num_minibatches`` clipped-surrogate
updates (``lax.scan``, ``ppo_losses.ppo_loss``) that also train the dynamics model,
and last an update of the observation statistics.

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
  "unc", the curiosity reward of [tams2018inhand] eqs. (3-4) (``mjx_dex.agents.curiosity``
  documents its normalisation).
- Critics: with ``multi_critic`` one value head per component, each with its own
  discount and its own GAE (non-episodic heads ignore episode ends and bootstrap
  from the next state of the stream); the advantage is sum_h beta_h A_h
  ([tams2018inhand] eq. 5: V_comp = sum_h beta_h V_h). Without it, one value learns
  the composite reward sum_h beta_h r_h (the seed's single-agent baseline).

- Observation encoder ([ahn2025kinesthetic]): with ``pca_input_size`` N > 0, the last
  N entries of ``obs[pca_obs_key]`` are replaced by their ``pca_components``
  principal coordinates before normalisation, in every network's input. The PCA is
  fitted in ``init`` on ``pca_num_steps`` steps of all ``num_envs`` training
  environments driven by uniformly random actions in [-1, 1] (the paper does not say
  which policy collected its F/T data; random actions are the policy-free reading),
  and kept, frozen, in ``params["obs_encoder"]``, so it is checkpointed with the run.

``train(config, task, rng, episode_length)`` runs the whole training as one pure
function, so ``jax.vmap`` over keys trains several seeds at once.
"""

import dataclasses
from typing import Any, ClassVar, Literal

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from flax import struct

from mjx_dex import normalization, pca
from mjx_dex.agents import acting, schedules, vision
from mjx_dex.agents import reward_scale as scaling
from mjx_dex.agents.updates import guarded_update
from mjx_dex.agents.vision import ImageEncoderConfig
from mjx_dex.agents.curiosity import Curiosity, CuriosityState
from mjx_dex.agents.gae import compute_gae
from mjx_dex.agents.ppo_losses import gaussian_entropy, gaussian_log_prob, ppo_loss, weighted_mean
from mjx_dex.config import check
from mjx_dex.models.networks import GaussianPolicy, SeparateValueHeads, ValueHeads


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters. Batch = num_envs * unroll_length transitions per iteration."""

    RESUMABLE_FIELDS: ClassVar[tuple[str, ...]] = ("num_iterations",)
    """Fields a resumed run may change."""

    # environment
    num_envs: int = 1024
    """Parallel training environments."""
    unroll_length: int = 16
    """Steps per environment per iteration."""
    num_iterations: int = 100
    """Training iterations of ``train``."""
    # PPO
    learning_rate: float = 3e-4
    """Adam's step size; with ``learning_rate_schedule="kl_adaptive"`` its initial value."""
    learning_rate_schedule: Literal["constant", "kl_adaptive"] = "constant"
    """``kl_adaptive``: after each epoch the step size is divided by 1.5 if the epoch's mean
    approximate KL exceeded 2 x ``desired_kl``, multiplied by 1.5 if it was below half of it,
    within [1e-6, 1e-2] (``mjx_dex.agents.schedules``); train/learning_rate logs the step
    size each iteration starts with, and the optimiser state (checkpointed) holds it."""
    desired_kl: float = 0.016
    """Target approximate KL per epoch of the ``kl_adaptive`` schedule (Isaac Gym's Shadow Hand PPO: 0.016)."""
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
    image_obs_key: str = ""
    """An (H, W) image observation every network also reads through its own conv encoder
    (``mjx_dex.agents.vision``); empty: none."""
    image_encoder: ImageEncoderConfig = ImageEncoderConfig()
    shared_value_torso: bool = False
    """With several value heads (``multi_critic``): one shared torso (True) or a separate
    MLP per head (False, [tams2018inhand]'s separately trained value functions). A
    single head is one MLP either way."""
    # rewards and critics ([tams2018inhand])
    reward_components: tuple[str, ...] = ("reward",)
    """"reward" (task composite), a task component of info["rewards"] ("ext", "hand"), or "unc" (curiosity)."""
    reward_coefficients: tuple[float, ...] = (1.0,)
    """beta of [tams2018inhand] eq. (5), one per component."""
    multi_critic: bool = False
    """One value head per component (the MARL of [tams2018inhand]) instead of one value on the beta-weighted sum."""
    component_discounts: tuple[float, ...] = ()
    """Discount of each component's head with multi_critic; empty: all use `discount`."""
    component_episodic: tuple[bool, ...] = ()
    """Whether each component's return stops at episode ends; empty: "unc" non-episodic, others episodic."""
    normalize_reward_components: bool = False
    """Divide each reward component other than "unc" (already normalised by the curiosity)
    by the running std of its own discounted return before beta weighs it
    (``mjx_dex.agents.reward_scale``), so that beta sets the streams' weights."""
    reward_statistics_decay: float = 1.0
    """Weight factor per iteration of the returns already in the statistics that normalise
    the reward components (``normalize_reward_components``) and r_unc (the curiosity): 1
    never forgets, d < 1 remembers about 1 / (1 - d) iterations (``agents.reward_scale``)."""
    normalize_head_advantages: bool = False
    """With ``multi_critic``: standardise each head's advantage over the iteration's batch
    before the beta combination, A = sum_h beta_h (A_h - mean A_h) / std A_h (docs/agents/ppo.md).
    Off (the default), A = sum_h beta_h A_h, the linear combination of [tams2018inhand] eq. (5),
    which is the single composite critic's advantage whenever sum_h beta_h V_h is its value."""
    # curiosity (used when "unc" is a reward component)
    curiosity_obs_key: str = "state"
    """Observation whose change the dynamics model predicts."""
    dynamics_hidden_sizes: tuple[int, ...] = (256, 256)
    dynamics_learning_rate: float = 1e-3
    curiosity_discount: float = 0.99
    """Discount of the (centred) intrinsic return whose running std normalises r_unc."""
    # observation encoder ([ahn2025kinesthetic] PCA; module docstring)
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
        check(self.learning_rate_schedule in ("constant", "kl_adaptive"), "learning_rate_schedule",
              f"{self.learning_rate_schedule!r} is not one of ['constant', 'kl_adaptive']")  # fmt: skip
        for name in ("learning_rate", "clip_epsilon", "max_grad_norm", "init_action_std", "reward_scaling", "desired_kl"):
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
        check(0.0 < self.reward_statistics_decay <= 1.0, "reward_statistics_decay",
              f"must be in (0, 1], got {self.reward_statistics_decay}")  # fmt: skip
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


    def smoke(self) -> "PPOConfig":
        """The same agent at a size that trains in seconds on a CPU (tests, CI)."""
        return dataclasses.replace(
            self, num_envs=8, unroll_length=4, num_iterations=2, num_minibatches=2, num_epochs=1,
            policy_hidden_sizes=(32,), value_hidden_sizes=(32,), dynamics_hidden_sizes=(32,), num_eval_envs=4,
            pca_num_steps=10, image_encoder=ImageEncoderConfig((4,), 8),
        )  # fmt: skip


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
    reward_scale: scaling.RewardScaleState | None = None


class PPO:
    """PPO for one config on one task (the agent protocol of ``mjx_dex.agents.base``); all methods are pure."""

    Config = PPOConfig

    def __init__(self, config: PPOConfig, task: Env, episode_length: int):
        self.config = config
        self.train_env, self.eval_env = acting.make_envs(task, episode_length, self.around_actions)
        self.episode_length = episode_length
        sizes = self.train_env.observation_size
        keys = [("policy_obs_key", config.policy_obs_key), ("value_obs_key", config.value_obs_key)]
        if config.curiosity:
            keys.append(("curiosity_obs_key", config.curiosity_obs_key))
        if config.pca_input_size:
            keys.append(("pca_obs_key", config.pca_obs_key))
        vision.check_image_key(config.image_obs_key, sizes)
        if config.image_obs_key:
            keys.append(("image_obs_key", config.image_obs_key))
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
        policy_net = GaussianPolicy(config.policy_hidden_sizes, self.train_env.action_size, config.activation, config.init_action_std)
        self.policy_net = vision.wrap(policy_net, config.image_obs_key, config.image_encoder)
        value_type = ValueHeads if config.shared_value_torso or len(config.value_heads) == 1 else SeparateValueHeads
        value_net = value_type(config.value_hidden_sizes, config.value_heads, config.activation)
        self.value_net = vision.wrap(value_net, config.image_obs_key, config.image_encoder)
        self.adaptive_learning_rate = config.learning_rate_schedule == "kl_adaptive"
        self.optimizer = schedules.adam_with_clipping(config.learning_rate, config.max_grad_norm, self.adaptive_learning_rate)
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
        # the streams reward_scale normalises (every component but "unc"), their discounts and episodic flags
        self._scaled_streams = [i for i, c in enumerate(components) if c != "unc"]
        episodic = config.component_episodic or [c != "unc" for c in components]
        discounts = config.component_discounts if config.multi_critic and config.component_discounts else (config.discount,) * len(components)
        self._stream_discounts = jnp.array([discounts[i] for i in self._scaled_streams], jnp.float32)
        self._stream_episodic = jnp.array([float(episodic[i]) for i in self._scaled_streams], jnp.float32)
        self.curiosity = None
        if config.curiosity:
            self.curiosity = Curiosity(
                config.dynamics_hidden_sizes, sizes[config.curiosity_obs_key][-1], config.activation,
                config.dynamics_learning_rate, config.max_grad_norm, config.curiosity_discount, config.reward_statistics_decay,
            )  # fmt: skip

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
        return self.policy_net.apply(params["policy"], vision.network_input(features, self.config.policy_obs_key, self.config.image_obs_key))

    def values(self, params, obs_stats, obs):
        """Value of every head, shape (..., num_heads)."""
        features = self._normalize(obs_stats, obs, params.get("obs_encoder"))
        return self.value_net.apply(params["value"], vision.network_input(features, self.config.value_obs_key, self.config.image_obs_key))

    around_actions = None
    """A wrapper between the task and the agent's actions in the training env (``acting.make_envs``)."""

    def policy(self, state: TrainState) -> dict:
        """What ``act`` needs: the policy network, the encoder (if any) and the observation statistics."""
        params = {k: v for k, v in state.params.items() if k != "value"}
        return {"params": params, "obs_stats": state.obs_stats}

    def act(self, policy_params: dict, obs: dict) -> jax.Array:
        """Deterministic action in [-1, 1]: tanh of the Gaussian's mean."""
        mean, _ = self.policy_distribution(policy_params["params"], policy_params["obs_stats"], obs)
        return jnp.tanh(mean)

    def sample_action(self, policy_params: dict, obs: dict, key: jax.Array) -> jax.Array:
        """Stochastic action in [-1, 1]: tanh of a draw from the Gaussian (as the rollout acts)."""
        mean, log_std = self.policy_distribution(policy_params["params"], policy_params["obs_stats"], obs)
        return jnp.tanh(mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape))

    def dynamics_nll(self, dynamics_params, obs_stats, obs, action, next_obs, encoder=None):
        """-log f(s'|s, a) ([tams2018inhand] eq. 4) of normalised states, summed over state dimensions."""
        key = self.config.curiosity_obs_key
        state = self._normalize(obs_stats, obs, encoder)[key]
        next_state = self._normalize(obs_stats, next_obs, encoder)[key]
        return self.curiosity.nll(dynamics_params, state, action, next_state)

    def dynamics_loss(self, dynamics_params, obs_stats, minibatch: dict, encoder=None):
        """[tams2018inhand] eq. (3): the mean NLL of a minibatch, weighted by ``minibatch["weight"]``
        (a diverged step's ``next_obs`` is no state the model should predict)."""
        nll = self.dynamics_nll(dynamics_params, obs_stats, minibatch["obs"], minibatch["action"], minibatch["next_obs"], encoder)
        return weighted_mean(nll, minibatch["weight"])

    def per_env(self, state: TrainState):
        """The environment state and the curiosity's per-env running return carry the env axis."""
        flags = jax.tree.map(lambda _: False, state)
        flags = flags.replace(env_state=jax.tree.map(lambda _: True, state.env_state))
        if state.curiosity is not None:
            flags = flags.replace(curiosity=flags.curiosity.replace(running_return=True))
        if state.reward_scale is not None:
            flags = flags.replace(reward_scale=flags.reward_scale.replace(running_return=True))
        return flags

    # -- training -----------------------------------------------------------------

    def fit_obs_encoder(self, rng: jax.Array) -> dict:
        """The PCA of [ahn2025kinesthetic], fitted on random-action rollouts (module docstring)."""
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
        image_key = self.config.image_obs_key
        params.update({
            "policy": self.policy_net.init(policy_rng, vision.network_input(example, self.config.policy_obs_key, image_key)),
            "value": self.value_net.init(value_rng, vision.network_input(example, self.config.value_obs_key, image_key)),
        })  # fmt: skip
        curiosity = None
        if self.curiosity is not None:
            curiosity = self.curiosity.init(
                dynamics_rng, example[self.config.curiosity_obs_key], self.train_env.action_size, self.config.num_envs
            )
        opt_state = self.optimizer.init(params)
        scale = scaling.init(self.config.num_envs, len(self._scaled_streams)) if self.config.normalize_reward_components else None
        return TrainState(params, opt_state, obs_stats, env_state, rng, jnp.zeros((), jnp.int32), curiosity, scale)

    def component_rewards(self, rollout: acting.Transition) -> jax.Array:
        """Reward components of each transition, (..., num_components); "unc" is filled in later."""
        rewards = []
        for name in self.config.reward_components:
            if name == "reward":
                rewards.append(rollout.reward)
            elif name == "unc":
                rewards.append(jnp.zeros_like(rollout.reward))
            else:
                if name not in rollout.task_rewards:
                    raise KeyError(f"reward component {name!r} is not a task reward; the task has {sorted(rollout.task_rewards)}")
                rewards.append(rollout.task_rewards[name])
        return jnp.stack(rewards, axis=-1) * self.config.reward_scaling

    def rollout(self, params, obs_stats, env_state, rng) -> tuple[State, acting.Transition]:
        """``unroll_length`` steps of the stochastic policy; extras hold the pre-tanh action and its log-probability."""

        def policy_step(obs, key):
            mean, log_std = self.policy_distribution(params, obs_stats, obs)
            raw_action = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
            return jnp.tanh(raw_action), {"raw_action": raw_action, "log_prob": gaussian_log_prob(raw_action, mean, log_std)}

        return acting.rollout(self.train_env, policy_step, env_state, rng, self.config.unroll_length, self._obs_keys)

    def _curiosity_rewards(self, curiosity: CuriosityState, obs_stats, rollout: acting.Transition, weights, encoder=None):
        """Normalised r_unc of every transition, the raw NLL, and the updated statistics; a step
        of weight 0 (diverged: its next_obs is no state) counts as a non-finite NLL (r_unc = 0)."""
        raw = self.dynamics_nll(curiosity.params, obs_stats, rollout.obs, rollout.action, rollout.next_obs, encoder)
        normalised, curiosity = self.curiosity.rewards(curiosity, jnp.where(weights > 0, raw, jnp.nan))
        return normalised, raw, curiosity

    def advantages(self, params, obs_stats, rollout: acting.Transition, last_obs, head_rewards, weights=None):
        """Per-head GAE; episodic heads bootstrap from the state each step reached, others
        from the next state of the stream and ignore episode ends. A step of weight 0 (a
        diverged one) has advantage 0 and cuts every head's trace (``compute_gae``)."""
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
            jnp.maximum(rollout.episode_end[..., None] * episodic, 1.0 - weights[..., None]) if weights is not None
            else rollout.episode_end[..., None] * episodic,
            self._head_discounts,
            self.config.gae_lambda,
            None if weights is None else weights[..., None],
        )

    def _loss(self, params, obs_stats, batch):
        cfg = self.config
        mean, log_std = self.policy_distribution(params, obs_stats, batch["obs"])
        log_prob = gaussian_log_prob(batch["raw_action"], mean, log_std)
        values = self.values(params, obs_stats, batch["obs"])
        entropy = jnp.mean(gaussian_entropy(log_std))
        return ppo_loss(
            log_prob, batch["log_prob"], batch["advantage"], values, batch["value_target"], entropy,
            clip_epsilon=cfg.clip_epsilon, value_loss_coef=cfg.value_loss_coef, entropy_cost=cfg.entropy_cost,
            normalize_advantages=cfg.normalize_advantages, value_heads=cfg.value_heads, weights=batch["weight"],
        )  # fmt: skip

    def iteration(self, ts: TrainState) -> tuple[TrainState, dict]:
        """One training iteration (jit this); returns the new state and its metrics."""
        cfg = self.config
        rng, rollout_rng, shuffle_rng = jax.random.split(ts.rng, 3)
        env_state, rollout = self.rollout(ts.params, ts.obs_stats, ts.env_state, rollout_rng)
        obs_stats = ts.obs_stats  # the behaviour policy's: every loss of this iteration uses them (docstring)
        encoder = ts.params.get("obs_encoder")

        metrics = {}
        weights = acting.transition_weights(rollout)
        component_rewards = self.component_rewards(rollout)
        curiosity = ts.curiosity
        if cfg.curiosity:
            unc, raw_unc, curiosity = self._curiosity_rewards(curiosity, obs_stats, rollout, weights, encoder)
            index = cfg.reward_components.index("unc")
            component_rewards = component_rewards.at[..., index].set(unc * cfg.reward_scaling)
            metrics.update({
                "curiosity/r_unc_mean": jnp.mean(unc), "curiosity/r_unc_std": jnp.std(unc),
                "curiosity/nll_mean": jnp.mean(jnp.where(jnp.isfinite(raw_unc), raw_unc, 0.0)),
                "train/nonfinite_curiosity": jnp.sum(~jnp.isfinite(raw_unc)).astype(jnp.float32),
            })  # fmt: skip
        head_rewards, component_rewards, scale = self.head_rewards(ts.reward_scale, component_rewards, rollout.episode_end, weights)
        advantages, value_targets = self.advantages(ts.params, obs_stats, rollout, env_state.obs, head_rewards, weights)
        advantage, advantage_metrics = self.combine_advantages(advantages, weights)
        metrics.update(advantage_metrics)
        data = {
            "obs": rollout.obs,
            "raw_action": rollout.extras["raw_action"],
            "log_prob": rollout.extras["log_prob"],
            "advantage": advantage,
            "value_target": value_targets,
            "weight": weights,
        }
        if cfg.curiosity:
            data.update({"action": rollout.action, "next_obs": rollout.next_obs})
        batch_size = cfg.env_steps_per_iteration
        data = jax.tree.map(lambda x: x.reshape((batch_size, *x.shape[2:])), data)

        def minibatch_step(carry, minibatch):
            params, opt_state, curiosity = carry
            grads, loss_metrics = jax.grad(self._loss, has_aux=True)(params, obs_stats, minibatch)
            params, opt_state, skipped = guarded_update(self.optimizer, grads, opt_state, params)
            loss_metrics = {**loss_metrics, "train/skipped_updates": skipped}
            if cfg.curiosity:
                dynamics_loss = lambda p: self.dynamics_loss(p, obs_stats, minibatch, params.get("obs_encoder"))
                curiosity, loss = self.curiosity.update(curiosity, dynamics_loss)
                loss_metrics = {**loss_metrics, "loss/dynamics_nll": loss}
            return (params, opt_state, curiosity), loss_metrics

        def epoch_step(carry, epoch_rng):
            order = jax.random.permutation(epoch_rng, batch_size)
            minibatches = jax.tree.map(
                lambda x: x[order].reshape((cfg.num_minibatches, -1, *x.shape[1:])), data
            )
            (params, opt_state, curiosity), epoch_metrics = jax.lax.scan(minibatch_step, carry, minibatches)
            if self.adaptive_learning_rate:
                rate = schedules.kl_adaptive_learning_rate(
                    schedules.learning_rate_of(opt_state), jnp.mean(epoch_metrics["loss/approx_kl"]), cfg.desired_kl
                )
                opt_state = schedules.with_learning_rate(opt_state, rate)
            return (params, opt_state, curiosity), epoch_metrics

        (params, opt_state, curiosity), loss_metrics = jax.lax.scan(
            epoch_step, (ts.params, ts.opt_state, curiosity), jax.random.split(shuffle_rng, cfg.num_epochs)
        )
        if self.adaptive_learning_rate:
            metrics["train/learning_rate"] = schedules.learning_rate_of(ts.opt_state)  # this iteration's first epoch's
        skipped = jnp.sum(loss_metrics.pop("train/skipped_updates"))
        metrics.update({k: jnp.mean(v) for k, v in loss_metrics.items()})
        metrics["train/skipped_updates"] = skipped
        metrics.update(acting.rollout_metrics(rollout))
        metrics["train/reward"] = jnp.mean(jnp.sum(component_rewards * self._component_coefficients, axis=-1))
        next_obs_stats = obs_stats
        if cfg.normalize_observations:
            encoded = self._encode(encoder, rollout.obs)
            next_obs_stats = normalization.update_statistics(obs_stats, encoded, batch_ndim=2)
        new_state = TrainState(params, opt_state, next_obs_stats, env_state, rng, ts.iteration + 1, curiosity, scale)
        return new_state, metrics

    def head_rewards(self, scale, component_rewards, episode_ends, weights):
        """What each value head learns from: the components (time, envs, components), those
        but "unc" divided by their returns' running std with ``normalize_reward_components``,
        one column each with ``multi_critic``, else the one column sum_c beta_c r_c. Returns
        (head rewards, normalised components, updated scale state)."""
        cfg = self.config
        if cfg.normalize_reward_components:
            streams = self._scaled_streams
            scaled, scale = scaling.scale_rewards(scale, component_rewards[..., streams], episode_ends, weights,
                                                  self._stream_discounts, self._stream_episodic, cfg.reward_statistics_decay)  # fmt: skip
            component_rewards = component_rewards.at[..., streams].set(scaled)
        if cfg.multi_critic:
            return component_rewards, component_rewards, scale
        return jnp.sum(component_rewards * self._component_coefficients, axis=-1, keepdims=True), component_rewards, scale

    def combine_advantages(self, advantages: jax.Array, weights: jax.Array) -> tuple[jax.Array, dict]:
        """The policy's advantage A = sum_h beta_h A~_h of the per-head advantages (time, envs,
        heads), A~_h = A_h standardised over the batch with ``multi_critic`` and
        ``normalize_head_advantages`` (else A_h), and per head: ``train/advantage_std/HEAD``,
        the std of A_h, and ``train/advantage_share/HEAD`` = Cov(beta_h A~_h, A) / Var(A), the
        head's share of the combined advantage's variance (the shares sum to 1)."""
        cfg = self.config
        mean = weighted_mean(advantages, weights, axis=(0, 1))
        std = jnp.sqrt(weighted_mean(jnp.square(advantages - mean), weights, axis=(0, 1)))
        heads = advantages
        if cfg.multi_critic and cfg.normalize_head_advantages:
            heads = (advantages - mean) / (std + 1e-8)
        parts = heads * self._head_coefficients
        combined = jnp.sum(parts, axis=-1)
        centred_parts = parts - weighted_mean(parts, weights, axis=(0, 1))
        centred = combined - weighted_mean(combined, weights)
        covariance = weighted_mean(centred_parts * centred[..., None], weights, axis=(0, 1))
        share = covariance / jnp.maximum(weighted_mean(jnp.square(centred), weights), 1e-12)
        metrics = {}
        for i, head in enumerate(cfg.value_heads):
            metrics[f"train/advantage_std/{head}"] = std[i]
            metrics[f"train/advantage_share/{head}"] = share[i]
        return combined, metrics

    def evaluate(self, ts: TrainState, rng: jax.Array) -> dict:
        """Deterministic-policy episodes on ``num_eval_envs`` fresh environments (``acting.evaluate_policy``)."""
        policy_params = self.policy(ts)
        return acting.evaluate_policy(
            self.eval_env, lambda obs: self.act(policy_params, obs), self.config.num_eval_envs, rng, self.episode_length
        )


def train(config: PPOConfig, task: Env, rng: jax.Array, episode_length: int) -> tuple[TrainState, dict]:
    """Trains ``config.num_iterations`` iterations as one pure, jittable, vmappable function.

    Returns the final TrainState and the per-iteration metrics stacked along axis 0.
    """
    agent = PPO(config, task, episode_length)
    return jax.lax.scan(lambda ts, _: agent.iteration(ts), agent.init(rng), None, length=config.num_iterations)
