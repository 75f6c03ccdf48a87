"""Double DQN over a task's discrete actions, one jitted iteration.

A task offers discrete actions through ``discrete_actions`` (``acting.discrete_action_table``):
row i of the (num_actions, action_size) table is the continuous control the
environment steps with when the agent picks action i. The Q network maps
``obs[policy_obs_key]`` to one value per action index. A task without the table is
refused (``ConfigError`` naming the agent, the task and its continuous action size).

An iteration (``DQN.iteration``, pure and jittable) is:

1. a rollout of ``unroll_length`` steps of the ``num_envs`` auto-reset training
   environments (``acting.rollout``), epsilon-greedy in the action index; the chosen
   index is recorded in the transition's extras (``"action_index"``); while the
   buffer holds fewer than ``min_replay_size`` transitions every action is uniformly
   random (epsilon = 1, learning starts);
2. the transitions go into the on-device ring buffer (``replay``), the observations
   into the running observation statistics;
3. once the buffer holds ``min_replay_size`` transitions, ``lax.scan`` over
   ``gradient_steps_per_iteration`` gradient steps on uniformly sampled batches,
   minimising the Huber loss to the double-DQN target (``double_q_loss``);
4. the target network update (``target_update``), inside the gradient steps:
   ``"periodic"``: a copy of the online network after every ``target_update_period``-th
   gradient step of the run (the hard update of [mnih2015dqn], counted as there in
   parameter updates: ``DQNState.gradient_steps``, not in iterations, so the period
   means the same at any replay ratio and env count);
   ``"polyak"``: theta_bar <- tau theta + (1 - tau) theta_bar after every gradient step.

Definitions and choices:

- ``replay_ratio`` is gradient steps x batch_size / (num_envs x unroll_length), as in
  SAC; the config refuses a ratio that does not give a whole number of steps. The
  update-to-data ratio (gradient steps per env step) is ``replay_ratio / batch_size``
  (``DQNConfig.update_to_data_ratio``).
- Epsilon decays linearly from ``epsilon_start`` to ``epsilon_end`` over the first
  ``epsilon_decay_steps`` environment steps (all environments' steps, counted from
  the start of the run, random warm-up included); it is held constant within an
  iteration, at its value for the env steps done before that iteration.
- Bootstrapping uses ``Transition.termination`` (time-outs bootstrap).
- Observations are stored raw and normalised when used; rewards are stored raw and
  scaled by ``reward_scaling`` in the target.
- ``act`` and evaluation are greedy: table[argmax_i Q(obs, i)].

References:

- [mnih2015dqn] V. Mnih et al. Human-level control through deep reinforcement
  learning. Nature 518:529-533, 2015.
- [vanhasselt2016double] H. van Hasselt, A. Guez, D. Silver. Deep Reinforcement
  Learning with Double Q-learning. AAAI 2016, arXiv:1509.06461v3.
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
from mjx_dex.config import ConfigError, check
from mjx_dex.models.networks import MLP


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Double-DQN hyper-parameters. An iteration collects num_envs * unroll_length transitions."""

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
    """Learning starts: until the buffer holds this many transitions, actions are uniformly
    random and no gradient step is taken."""
    replay_ratio: float = 4.0
    """Sampled transitions per collected one: gradient steps x batch_size / transitions
    collected per iteration; the gradient steps per iteration, replay_ratio * num_envs *
    unroll_length / batch_size, must be a positive integer. Not the update-to-data ratio
    (gradient steps per env step: ``update_to_data_ratio``)."""
    # optimisation
    learning_rate: float = 3e-4
    """Adam step size of the Q network."""
    discount: float = 0.99
    """gamma of the double-DQN target."""
    huber_delta: float = 1.0
    """The TD error's Huber loss is quadratic within +-huber_delta, linear beyond."""
    target_update: Literal["periodic", "polyak"] = "periodic"
    """"periodic": copy the online network every target_update_period gradient steps;
    "polyak": average it in with step tau after every gradient step."""
    target_update_period: int = 1000
    """Gradient steps between target copies (target_update = "periodic"). [mnih2015dqn]
    copies every 10,000 updates over 12.5M updates; 1000 keeps about the same share of
    a run in the few thousand updates a GPU-sized comparison takes."""
    tau: float = 0.005
    """Polyak step per gradient step (target_update = "polyak")."""
    reward_scaling: float = 1.0
    """Multiplies the reward in the target."""
    normalize_observations: bool = True
    """Normalise network inputs with running mean and std of the collected observations."""
    # exploration
    epsilon_start: float = 1.0
    """Exploration rate at the first environment step."""
    epsilon_end: float = 0.05
    """Exploration rate after epsilon_decay_steps environment steps."""
    epsilon_decay_steps: int = 500_000
    """Environment steps (over all environments) of the linear decay; 0: epsilon_end from the start."""
    # networks
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layers of the Q network."""
    activation: Literal["swish", "tanh", "relu", "elu"] = "relu"
    """Activation of every hidden layer."""
    policy_obs_key: str = "state"
    """Observation the Q network reads (it is the policy)."""
    image_obs_key: str = ""
    """An (H, W) image observation the Q network also reads through a conv encoder
    (``mjx_dex.agents.vision``); empty: none."""
    image_encoder: ImageEncoderConfig = ImageEncoderConfig()

    def __post_init__(self):
        for name in ("num_envs", "unroll_length", "num_eval_envs", "target_update_period"):
            check(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)}")
        check(self.num_iterations >= 0, "num_iterations", f"must be >= 0, got {self.num_iterations}")
        self.gradient_steps_per_iteration  # validates the replay sizes (replay.check_sizes)
        for name in ("learning_rate", "huber_delta", "reward_scaling"):
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        check(0.0 <= self.discount <= 1.0, "discount", f"must be in [0, 1], got {self.discount}")
        check(
            self.target_update in ("periodic", "polyak"),
            "target_update",
            f"{self.target_update!r} is not one of ['periodic', 'polyak']",
        )
        check(0.0 < self.tau <= 1.0, "tau", f"must be in (0, 1], got {self.tau}")
        for name in ("epsilon_start", "epsilon_end"):
            check(0.0 <= getattr(self, name) <= 1.0, name, f"must be in [0, 1], got {getattr(self, name)}")
        check(self.epsilon_decay_steps >= 0, "epsilon_decay_steps", f"must be >= 0, got {self.epsilon_decay_steps}")
        check(all(s >= 1 for s in self.hidden_sizes), "hidden_sizes", "sizes must be >= 1")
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

    def smoke(self) -> "DQNConfig":
        """This config at a size that runs in seconds on a CPU (tests, CI)."""
        return dataclasses.replace(
            self, num_envs=4, unroll_length=4, num_iterations=2, num_eval_envs=4, batch_size=16, replay_capacity=64,
            min_replay_size=16, replay_ratio=2.0, target_update_period=1, epsilon_decay_steps=32, hidden_sizes=(16,),
            image_encoder=ImageEncoderConfig((4,), 8),
        )  # fmt: skip


@struct.dataclass
class DQNState:
    """Everything a DQN run carries from one iteration to the next (checkpointed whole)."""

    q_params: Any
    target_q_params: Any
    opt_state: Any
    obs_stats: normalization.RunningStatistics
    buffer: replay.ReplayBuffer
    env_state: State
    rng: jax.Array
    iteration: jax.Array
    gradient_steps: jax.Array
    """Gradient steps taken so far (the clock of the periodic target copy)."""


def double_q_loss(q, action_index, next_online_q, next_target_q, reward, termination, discount, huber_delta):
    """Huber loss of Q(s, a) to the double-DQN target, mean over the batch.

    ``q``, ``next_online_q``, ``next_target_q``: (B, num_actions) values of the online
    network at s and s' and of the target network at s'; ``action_index`` (B,) the
    actions taken. The online network picks the next action, the target network
    scores it: y = r + gamma (1 - termination) Q_bar(s', argmax_a Q(s', a))
    ([vanhasselt2016double] sec. "Double DQN", the target after eq. (4)).
    Returns (loss, (Q(s, a), y)).
    """
    next_index = jnp.argmax(next_online_q, axis=-1)
    next_value = jnp.take_along_axis(next_target_q, next_index[..., None], axis=-1)[..., 0]
    target = jax.lax.stop_gradient(reward + discount * (1.0 - termination) * next_value)
    chosen = jnp.take_along_axis(q, action_index[..., None].astype(jnp.int32), axis=-1)[..., 0]
    return jnp.mean(optax.huber_loss(chosen, target, delta=huber_delta)), (chosen, target)


def linear_epsilon(env_steps, start: float, end: float, decay_steps: int):
    """start + (end - start) * min(env_steps / decay_steps, 1); ``end`` when decay_steps is 0."""
    if decay_steps == 0:
        return jnp.asarray(end, jnp.float32)
    fraction = jnp.clip(jnp.asarray(env_steps, jnp.float32) / decay_steps, 0.0, 1.0)
    return (start + (end - start) * fraction).astype(jnp.float32)


class DQN:
    """Double DQN for one config on one single-environment task with discrete actions; all methods are pure."""

    Config = DQNConfig

    def __init__(self, config: DQNConfig, task: Env, episode_length: int):
        self.config = config
        self.episode_length = episode_length
        self.train_env, self.eval_env = acting.make_envs(task, episode_length)
        table = acting.discrete_action_table(self.train_env)
        task_name = getattr(task, "name", None) or type(task).__name__
        if table is None:
            raise ConfigError(
                f"invalid config value for 'agent': the DQN agent needs discrete actions, but task {task_name!r} "
                f"({type(task).__name__}) has no `discrete_actions` table, "
                f"only continuous actions of size {task.action_size}"
            )
        if table.ndim != 2 or table.shape[0] < 1 or table.shape[1] != task.action_size:
            raise ConfigError(
                f"invalid config value for 'agent': task {task_name!r} ({type(task).__name__}) has a `discrete_actions` "
                f"table of shape {tuple(table.shape)}; DQN needs (num_actions, action_size = {task.action_size})"
            )
        self.action_table = table
        self.num_actions = int(table.shape[0])
        sizes = self.train_env.observation_size
        key = config.policy_obs_key
        check(key in sizes, "policy_obs_key", f"the task has no observation {key!r}; it has {sorted(sizes)}")
        vision.check_image_key(config.image_obs_key, sizes)
        self.obs_keys = tuple(sorted({key, config.image_obs_key} - {""}))
        self.gradient_steps = config.gradient_steps_per_iteration
        self.q_net = vision.wrap(MLP(config.hidden_sizes, self.num_actions, config.activation), config.image_obs_key, config.image_encoder)
        # the learning rate lives in the optimiser state (inject_hyperparams), not in the compiled
        # iteration, so runs that differ only in it (a learning-rate sweep) share one program
        self.optimizer = optax.inject_hyperparams(optax.adam)(learning_rate=config.learning_rate)

    # -- networks -----------------------------------------------------------------

    def _q(self, q_params, obs_stats, obs):
        obs = {k: obs[k] for k in self.obs_keys}
        if self.config.normalize_observations:
            obs = normalization.normalize(obs_stats, obs)
        return self.q_net.apply(q_params, vision.network_input(obs, self.config.policy_obs_key, self.config.image_obs_key))

    def policy(self, state: DQNState) -> dict:
        """What ``act`` needs: the online Q network's parameters and the observation statistics."""
        return {"q": state.q_params, "obs_stats": state.obs_stats}

    def act(self, policy_params: dict, obs: dict) -> jax.Array:
        """The greedy action's continuous controls, table[argmax_i Q(obs, i)], for a batch of raw observations."""
        index = jnp.argmax(self._q(policy_params["q"], policy_params["obs_stats"], obs), axis=-1)
        return self.action_table[index]

    def epsilon_greedy_index(self, q_params, obs_stats, obs: dict, key: jax.Array, epsilon) -> jax.Array:
        """Per observation: a uniformly random action index with probability ``epsilon``, else the greedy one."""
        explore_key, random_key = jax.random.split(key)
        greedy = jnp.argmax(self._q(q_params, obs_stats, obs), axis=-1)
        random_index = jax.random.randint(random_key, greedy.shape, 0, self.num_actions)
        explore = jax.random.uniform(explore_key, greedy.shape) < epsilon
        return jnp.where(explore, random_index, greedy).astype(jnp.int32)

    def sample_action(self, policy_params: dict, obs: dict, key: jax.Array) -> jax.Array:
        """Epsilon-greedy with the final exploration rate ``epsilon_end``."""
        index = self.epsilon_greedy_index(policy_params["q"], policy_params["obs_stats"], obs, key, self.config.epsilon_end)
        return self.action_table[index]

    def per_env(self, state: DQNState):
        """True on the leaves of ``env_state`` (leading axis: environments), False elsewhere
        (parameters, optimiser state, statistics, the replay buffer, RNG, iteration)."""
        flags = jax.tree.map(lambda _: False, state)
        return flags.replace(env_state=jax.tree.map(lambda _: True, state.env_state))

    # -- training -----------------------------------------------------------------

    def init(self, key: jax.Array) -> DQNState:
        q_key, env_key, rng = jax.random.split(key, 3)
        env_state = self.train_env.reset(jax.random.split(env_key, self.config.num_envs))
        example_obs = {k: env_state.obs[k][0] for k in self.obs_keys}
        q_params = self.q_net.init(q_key, vision.network_input(example_obs, self.config.policy_obs_key, self.config.image_obs_key))
        zero = jnp.zeros((), jnp.float32)
        example_item = {
            "obs": example_obs, "next_obs": example_obs, "action_index": jnp.zeros((), jnp.int32),
            "reward": zero, "termination": zero,
        }  # fmt: skip
        return DQNState(
            q_params=q_params,
            target_q_params=jax.tree.map(jnp.copy, q_params),
            opt_state=self.optimizer.init(q_params),
            obs_stats=normalization.init_statistics(example_obs),
            buffer=replay.init(example_item, self.config.replay_capacity),
            env_state=env_state,
            rng=rng,
            iteration=jnp.zeros((), jnp.int32),
            gradient_steps=jnp.zeros((), jnp.int32),
        )

    def epsilon(self, state: DQNState) -> jax.Array:
        """The exploration rate of the iteration that starts from ``state`` (1 before learning starts)."""
        cfg = self.config
        env_steps = state.iteration.astype(jnp.float32) * cfg.env_steps_per_iteration
        epsilon = linear_epsilon(env_steps, cfg.epsilon_start, cfg.epsilon_end, cfg.epsilon_decay_steps)
        return jnp.where(state.buffer.size < cfg.min_replay_size, 1.0, epsilon)

    def _gradient_step(self, obs_stats, buffer, carry, key):
        cfg = self.config
        q_params, target_q_params, opt_state, gradient_steps = carry
        batch = replay.sample(buffer, key, cfg.batch_size)
        next_online_q = self._q(q_params, obs_stats, batch["next_obs"])
        next_target_q = self._q(target_q_params, obs_stats, batch["next_obs"])

        def loss_fn(params):
            return double_q_loss(
                self._q(params, obs_stats, batch["obs"]), batch["action_index"], next_online_q, next_target_q,
                cfg.reward_scaling * batch["reward"], batch["termination"], cfg.discount, cfg.huber_delta,
            )  # fmt: skip

        (loss, (chosen, target)), grads = jax.value_and_grad(loss_fn, has_aux=True)(q_params)
        q_params, opt_state, skipped = guarded_update(self.optimizer, grads, opt_state, q_params)
        gradient_steps = gradient_steps + 1
        if cfg.target_update == "polyak":
            target_q_params = optax.incremental_update(q_params, target_q_params, cfg.tau)
        else:
            copy = gradient_steps % cfg.target_update_period == 0
            target_q_params = jax.tree.map(lambda q, t: jnp.where(copy, q, t), q_params, target_q_params)
        metrics = {"loss/q": loss, "q/mean": jnp.mean(chosen), "q/target": jnp.mean(target), "train/skipped_updates": skipped}
        return (q_params, target_q_params, opt_state, gradient_steps), metrics

    def iteration(self, state: DQNState) -> tuple[DQNState, dict]:
        """One training iteration (module docstring); jit this."""
        cfg = self.config
        rng, rollout_rng, update_rng = jax.random.split(state.rng, 3)
        epsilon = self.epsilon(state)

        def policy_step(obs, key):
            index = self.epsilon_greedy_index(state.q_params, state.obs_stats, obs, key, epsilon)
            return self.action_table[index], {"action_index": index}

        env_state, rollout = acting.rollout(
            self.train_env, policy_step, state.env_state, rollout_rng, cfg.unroll_length, self.obs_keys
        )
        items = {
            "obs": rollout.obs,
            "next_obs": rollout.next_obs,
            "action_index": rollout.extras["action_index"],
            "reward": rollout.reward,
            "termination": rollout.termination,
        }
        buffer = replay.insert_rollout(state.buffer, items, acting.transition_weights(rollout))  # no diverged step
        obs_stats = state.obs_stats
        if cfg.normalize_observations:
            obs_stats = normalization.update_statistics(obs_stats, rollout.obs, batch_ndim=2)

        keys = jax.random.split(update_rng, self.gradient_steps)

        learning = buffer.size >= cfg.min_replay_size
        carry = (state.q_params, state.target_q_params, state.opt_state, state.gradient_steps)
        (q_params, target_q_params, opt_state, gradient_steps), metrics = replay.scan_updates_when(
            learning, lambda c, k: self._gradient_step(obs_stats, buffer, c, k), carry, keys
        )
        metrics["train/skipped_updates"] = jnp.round(metrics["train/skipped_updates"] * self.gradient_steps)  # a count
        metrics["train/gradient_steps"] = gradient_steps.astype(jnp.float32)

        metrics.update(acting.rollout_metrics(rollout))
        metrics["epsilon"] = epsilon
        metrics["train/reward"] = jnp.mean(rollout.reward)
        metrics["train/learning"] = learning.astype(jnp.float32)
        metrics["replay/size"] = buffer.size.astype(jnp.float32)
        new_state = DQNState(
            q_params=q_params,
            target_q_params=target_q_params,
            opt_state=opt_state,
            obs_stats=obs_stats,
            buffer=buffer,
            env_state=env_state,
            rng=rng,
            iteration=state.iteration + 1,
            gradient_steps=gradient_steps,
        )
        return new_state, metrics

    def evaluate(self, state: DQNState, key: jax.Array) -> dict:
        """Greedy-policy episodes on ``num_eval_envs`` fresh environments (``acting.evaluate_policy``)."""
        params = self.policy(state)
        return acting.evaluate_policy(
            self.eval_env, lambda obs: self.act(params, obs), self.config.num_eval_envs, key, self.episode_length
        )
