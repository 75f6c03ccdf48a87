"""Wrappers around the task protocol: each is a Brax ``Wrapper`` with pure reset/step.

The training stack, innermost first (``wrap_for_training`` builds it):

    task -> DomainRandomization -> ActionEMA -> [ResidualAction] -> ObservationHistory
         -> DivergenceGuard -> EpisodeWrapper -> AutoReset -> VmapWrapper -> [RateSwitch]

(``ResidualAction`` only when an agent acts as a correction of a frozen policy;
``RateSwitch``, which acts on the whole batch, only for a task whose curriculum reads it.) Which
of the optional wrappers are on comes from the task config's ``wrappers`` section
(``mjx_dex.domain.WrapperConfig``; ``mjx_dex.agents.acting.make_envs``).

Everything inside ``VmapWrapper`` acts on one environment, ``RateSwitch`` on the batch. Episode ends are kept
apart: ``done`` is termination OR truncation, ``info["truncation"]`` marks time-outs
(so a trainer bootstraps through them), and ``info["final_obs"]`` holds the
observation reached before an automatic reset.
"""

from typing import Callable, Mapping

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper
from mujoco import mjx

from mjx_dex.config import check
from mjx_dex.math import exponential_moving_average
from mjx_dex.task import CURRICULUM_SWITCHED, MjxTask, on_warp

DomainSampler = Callable[[jax.Array, mjx.Model], Mapping[str, jax.Array]]


def _select(pred: jax.Array, on_true, on_false):
    """Tree-wise where(pred, on_true, on_false) with a scalar predicate."""
    return jax.tree.map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


def _select_pipeline(pred: jax.Array, on_true, on_false):
    """``_select`` of two pipeline states; MJX data through ``mjx.Data.where``, which leaves
    alone the fields MJX's Warp implementation shares by the whole batch (its contact buffer)."""
    return on_false.where(pred, on_true) if isinstance(on_false, mjx.Data) else _select(pred, on_true, on_false)


def _physics_leaves(pipeline_state) -> list[jax.Array]:
    """qpos and qvel of MJX data; every floating-point leaf of any other pipeline state."""
    if isinstance(pipeline_state, mjx.Data):
        return [pipeline_state.qpos, pipeline_state.qvel]
    return [x for x in jax.tree.leaves(pipeline_state) if jnp.issubdtype(x.dtype, jnp.inexact)]


class DomainRandomization(Wrapper):
    """Per-episode physical parameters over a batched ``mjx.Model``.

    ``sample_fn(rng, mjx_model)`` returns replacements for ``mjx.Model`` fields
    (e.g. ``{"body_mass": ..., "geom_friction": ...}``) with the fields' own shapes.
    They are drawn at every reset, kept in ``info["domain"]`` and applied at every
    step, so under ``vmap`` each environment simulates its own model. Wraps an
    ``MjxTask`` directly.
    """

    def __init__(self, env: Env, sample_fn: DomainSampler):
        if not isinstance(env, MjxTask):
            raise TypeError(f"DomainRandomization must wrap an MjxTask directly, got {type(env).__name__}")
        super().__init__(env)
        self.sample_fn = sample_fn

    def _task_for(self, domain: Mapping[str, jax.Array]) -> MjxTask:
        return self.env.with_model(self.env.mjx_model.replace(**domain))

    def reset(self, rng: jax.Array) -> State:
        domain_rng, reset_rng = jax.random.split(rng)
        domain = dict(self.sample_fn(domain_rng, self.env.mjx_model))
        unknown = sorted(set(domain) - set(self.env.mjx_model.__dataclass_fields__))
        if unknown:
            raise ValueError(f"DomainRandomization: {unknown} are not mjx.Model fields")
        state = self._task_for(domain).reset(reset_rng)
        return state.replace(info={**state.info, "domain": domain})

    def step(self, state: State, action: jax.Array) -> State:
        domain = state.info["domain"]
        next_state = self._task_for(domain).step(state, action)
        return next_state.replace(info={**next_state.info, "domain": domain})


class ActionEMA(Wrapper):
    """Exponential moving average of actions: a~_t = eta a_t + (1 - eta) a~_{t-1} (ahn2025kinesthetic)."""

    def __init__(self, env: Env, eta: float):
        if not 0.0 < eta <= 1.0:
            raise ValueError(f"ActionEMA: eta must be in (0, 1], got {eta}")
        super().__init__(env)
        self.eta = eta

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        return state.replace(info={**state.info, "filtered_action": jnp.zeros(self.env.action_size, jnp.float32)})

    def step(self, state: State, action: jax.Array) -> State:
        filtered = exponential_moving_average(state.info["filtered_action"], action, self.eta)
        next_state = self.env.step(state, filtered)
        return next_state.replace(info={**next_state.info, "filtered_action": filtered})


def residual_action(base_action: jax.Array, residual: jax.Array, scale: float) -> jax.Array:
    """The superimposed action of [li2025pirl]: clip(a_base + scale * a_residual, -1, 1)."""
    return jnp.clip(base_action + scale * residual, -1.0, 1.0)


class ResidualAction(Wrapper):
    """Acts with ``residual_action(base_policy(obs), action, scale)``: the agent's action is a
    correction added to a frozen base policy's (``base_policy(obs_dict) -> action``)."""

    def __init__(self, env: Env, base_policy: Callable[[dict], jax.Array], scale: float):
        if scale <= 0:
            raise ValueError(f"ResidualAction: scale must be > 0, got {scale}")
        super().__init__(env)
        self.base_policy = base_policy
        self.scale = scale

    def step(self, state: State, action: jax.Array) -> State:
        return self.env.step(state, residual_action(self.base_policy(state.obs), action, self.scale))


class ObservationHistory(Wrapper):
    """Replaces ``obs[key]`` by its last ``length`` values, newest first, flattened.

    At reset the history is filled with the first observation.
    """

    def __init__(self, env: Env, key: str, length: int):
        if length < 1:
            raise ValueError(f"ObservationHistory: length must be >= 1, got {length}")
        super().__init__(env)
        self.key, self.length = key, length

    @property
    def observation_size(self):
        sizes = dict(self.env.observation_size)
        if self.key not in sizes:
            raise KeyError(f"ObservationHistory: no observation {self.key!r}; the task has {sorted(sizes)}")
        sizes[self.key] = (self.length * sizes[self.key][-1],)
        return sizes

    def _with_history(self, state: State, history: jax.Array) -> State:
        info = {**state.info, f"history/{self.key}": history}
        return state.replace(obs={**state.obs, self.key: history.reshape(-1)}, info=info)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        history = jnp.tile(state.obs[self.key][None], (self.length, 1))
        return self._with_history(state, history)

    def step(self, state: State, action: jax.Array) -> State:
        next_state = self.env.step(state, action)
        history = state.info[f"history/{self.key}"]
        history = jnp.concatenate([next_state.obs[self.key][None], history[:-1]], axis=0)
        return self._with_history(next_state, history)


MAX_ABS_QVEL = 1e3
"""Joint speed (rad/s for hinges, m/s and rad/s for free joints) beyond which a step counts as
diverged. An order of magnitude above the fastest joint of any task under uniform random
actions (``benchmarks/joint_speeds.py``; docs/tasks/README.md, "Divergence bound"); a blown-up MJX step can stay finite for
a step or two, with velocities of 1e6-1e9, before it turns into NaN."""


class DivergenceGuard(Wrapper):
    """Ends the episode of a diverged simulation: a non-finite qpos, qvel, observation,
    reward or reward component, or (MJX data) any ``|qvel|`` above ``max_abs_qvel``.

    The speed bound catches physics that exploded but stayed finite: one such step of
    ``prosthetic_grasp`` threw the object 1e7-1e8 m in 40 ms and paid an approach
    penalty of that size, which, replayed for 32 iterations, wrecked two of three SAC
    seeds' critics (docs/results/grasp_algos/h200_2026-12-24_sac).
    The diverged environment gets done = 1, zero rewards and finite observations, and
    ``metrics["diverged"] = 1``; ``AutoReset`` then starts it afresh. Other
    environments of the batch and the learner never see the NaN (SPEC section 7).
    The learners take such a step as a truncation that carries no transition
    (``acting.transition_weights``): no termination, no weight, no replay.
    """

    def __init__(self, env: Env, max_abs_qvel: float = MAX_ABS_QVEL):
        super().__init__(env)
        if not max_abs_qvel > 0:
            raise ValueError(f"DivergenceGuard: max_abs_qvel must be > 0, got {max_abs_qvel}")
        self.max_abs_qvel = float(max_abs_qvel)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        return state.replace(metrics={**state.metrics, "diverged": jnp.zeros((), jnp.float32)})

    def step(self, state: State, action: jax.Array) -> State:
        next_state = self.env.step(state, action)
        leaves = [*_physics_leaves(next_state.pipeline_state), *jax.tree.leaves(next_state.obs), next_state.reward,
                  *jax.tree.leaves(next_state.info.get("rewards", {}))]  # fmt: skip
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in leaves]))
        diverged = ~finite
        if isinstance(next_state.pipeline_state, mjx.Data):
            diverged = diverged | jnp.any(jnp.abs(next_state.pipeline_state.qvel) > self.max_abs_qvel)
        zero_if_diverged = lambda x: jnp.where(diverged, jnp.zeros_like(x), x)
        info = dict(next_state.info)
        if "rewards" in info:
            info["rewards"] = jax.tree.map(zero_if_diverged, info["rewards"])
        return next_state.replace(
            obs=jax.tree.map(lambda x: jnp.where(diverged, 0.0, jnp.nan_to_num(x)).astype(x.dtype), next_state.obs),
            reward=zero_if_diverged(next_state.reward),
            done=jnp.where(diverged, 1.0, next_state.done).astype(jnp.float32),
            info=info,
            metrics={**next_state.metrics, "diverged": diverged.astype(jnp.float32)},
        )


class EpisodeWrapper(Wrapper):
    """Ends episodes after ``episode_length`` steps, marking them as truncated.

    Adds ``info["steps"]``, ``info["truncation"]`` (1.0 when the episode ended by
    time-out and not by termination) and running ``metrics["episode/return"]``,
    ``metrics["episode/return/NAME"]`` for each reward component in
    ``info["rewards"]``, and ``metrics["episode/length"]`` (the values of the episode
    so far, this step included).

    ``episode/return/NAME`` is the component's contribution to the return,
    ``reward_weights[NAME] * info["rewards"][NAME]`` summed over the episode, where the
    environment declares ``reward_weights`` (a dict over its components, read through
    the wrappers inside this one): a task whose ``reward`` is exactly
    sum_NAME w_NAME r_NAME declares it, so the logged parts add up to
    ``episode/return``. An environment without ``reward_weights`` (or with None: its
    reward is not such a sum) gets each raw component summed, weight 1.
    ``info["rewards"]`` itself stays raw (learners with their own coefficients read it).
    The same running values also appear as Brax's ``info["episode_metrics"]``
    (``sum_reward``, ``length``) with ``info["episode_done"]``, which Brax's trainers read.
    """

    def __init__(self, env: Env, episode_length: int):
        if episode_length < 1:
            raise ValueError(f"EpisodeWrapper: episode_length must be >= 1, got {episode_length}")
        super().__init__(env)
        self.episode_length = episode_length

    def component_weights(self, names) -> dict[str, float]:
        """The weight ``episode/return/NAME`` sums each of the components ``names`` with (class docstring)."""
        weights = getattr(self.env, "reward_weights", None)
        if weights is None:
            return {name: 1.0 for name in names}
        missing = sorted(set(names) - set(weights))
        if missing:
            raise ValueError(f"EpisodeWrapper: the reward_weights of {type(self.unwrapped).__name__} lack the components {missing}")
        return {name: weights[name] for name in names}

    def reset(self, rng: jax.Array) -> State:
        return self.start(self.env.reset(rng))

    def start(self, state: State) -> State:
        """A fresh episode's bookkeeping on ``state``, a reset state of the wrapped environment."""
        zero = jnp.zeros((), jnp.float32)
        component_returns = {f"episode/return/{k}": zero for k in state.info.get("rewards", {})}
        metrics = {**state.metrics, "episode/return": zero, **component_returns, "episode/length": zero}
        return state.replace(info=self._info(state.info, zero, zero, zero, metrics), metrics=metrics)

    def at_step(self, state: State, step: jax.Array) -> State:
        """``state`` of a fresh episode as if ``step`` of its ``episode_length`` steps had passed
        (its time-out comes ``episode_length - step`` steps later; ``AutoReset``'s staggered starts)."""
        steps = jnp.asarray(step, jnp.float32)
        metrics = {**state.metrics, "episode/length": steps}
        zero = jnp.zeros((), jnp.float32)
        return state.replace(info=self._info(state.info, steps, zero, zero, metrics), metrics=metrics)

    @staticmethod
    def _info(info, steps, truncation, done, metrics):
        episode_metrics = {"sum_reward": metrics["episode/return"], "length": metrics["episode/length"]}
        return {**info, "steps": steps, "truncation": truncation, "episode_done": done, "episode_metrics": episode_metrics}

    def step(self, state: State, action: jax.Array) -> State:
        next_state = self.env.step(state, action)
        # Running values restart after an episode end, whether or not an auto-reset
        # wrapper replaced the state in between (Brax's convention).
        new_episode = state.info["episode_done"]
        steps = state.info["steps"] * (1.0 - new_episode) + 1.0
        truncation = ((steps >= self.episode_length) & (next_state.done == 0.0)).astype(jnp.float32)
        done = jnp.maximum(next_state.done, truncation)
        running = lambda name, value: state.metrics[name] * (1.0 - new_episode) + value
        components = next_state.info.get("rewards", {})
        weights = self.component_weights(components)
        metrics = {
            **next_state.metrics,
            "episode/return": running("episode/return", next_state.reward),
            **{f"episode/return/{k}": running(f"episode/return/{k}", weights[k] * v) for k, v in components.items()},
            "episode/length": steps,
        }
        info = self._info(next_state.info, steps, truncation, done, metrics)
        return next_state.replace(done=done, info=info, metrics=metrics)


class AutoReset(Wrapper):
    """Starts a fresh episode (a new ``reset`` with its own key) where ``done``.

    The returned state carries the step's reward, done, metrics and the info that
    describes the transition (``TRANSITION_INFO``: the per-component rewards,
    truncation, Brax's episode bookkeeping), the reset episode's pipeline state,
    observation and remaining info, and ``info["final_obs"]``, the observation the
    step reached (equal to ``obs`` where not done). A learner that reads
    ``info["rewards"]`` thus sees the terminal step's rewards (a drop penalty, say),
    not the fresh episode's zeros.

    With ``staggered_starts`` (around an ``EpisodeWrapper``) the first episode of each
    environment starts at a uniform step in [0, episode_length) of its time limit, so that
    the time-outs of a batch reset at once spread over the episode and every training batch
    sees every part of it (ORBIT's ``init_at_random_ep_len``); only the first episodes are
    shorter (their returns partial), every later one starts at step 0.
    """

    TRANSITION_INFO = ("rewards", "truncation", "episode_done", "episode_metrics")

    def __init__(self, env: Env, staggered_starts: bool = False):
        super().__init__(env)
        if staggered_starts and not isinstance(env, EpisodeWrapper):
            raise ValueError(f"AutoReset: staggered_starts needs an EpisodeWrapper inside, got {type(env).__name__}")
        self.staggered_starts = staggered_starts

    def reset(self, rng: jax.Array) -> State:
        rng, reset_rng = jax.random.split(rng)
        state = self.env.reset(reset_rng)
        if self.staggered_starts:
            rng, start_rng = jax.random.split(rng)
            state = self.env.at_step(state, jax.random.randint(start_rng, (), 0, self.env.episode_length))
        return state.replace(info={**state.info, "autoreset_rng": rng, "final_obs": state.obs})

    def step(self, state: State, action: jax.Array) -> State:
        info = {k: v for k, v in state.info.items() if k not in ("autoreset_rng", "final_obs")}
        next_state = self.env.step(state.replace(info=info), action)
        rng, reset_rng = jax.random.split(state.info["autoreset_rng"])
        fresh = self.env.reset(reset_rng)
        done = next_state.done > 0.0
        pipeline_state = _select_pipeline(done, fresh.pipeline_state, next_state.pipeline_state)
        obs, info = _select(done, (fresh.obs, fresh.info), (next_state.obs, next_state.info))
        transition_info = {k: next_state.info[k] for k in self.TRANSITION_INFO if k in next_state.info}
        info = {**info, **transition_info, "autoreset_rng": rng, "final_obs": next_state.obs}
        return next_state.replace(pipeline_state=pipeline_state, obs=obs, info=info)


class VmapWrapper(Wrapper):
    """Batches a single-environment task: ``reset(rngs)`` takes one key per environment."""

    def reset(self, rng: jax.Array) -> State:
        if rng.ndim != 2:
            raise ValueError(f"VmapWrapper.reset expects a batch of keys of shape (num_envs, 2), got {rng.shape}")
        physics = getattr(self.unwrapped, "config", None)
        if on_warp(physics):  # one contact buffer for the batch (PhysicsConfig)
            check(rng.shape[0] <= physics.warp_max_worlds, "warp_max_worlds",
                  f"{physics.warp_max_worlds} is below this batch's {rng.shape[0]} environments under impl='warp'")  # fmt: skip
        return jax.vmap(self.env.reset)(rng)

    def step(self, state: State, action: jax.Array) -> State:
        if action.ndim != 2 or action.shape[-1] != self.env.action_size:
            raise ValueError(
                f"VmapWrapper.step expects actions of shape (num_envs, {self.env.action_size}), got {action.shape}"
            )
        return jax.vmap(self.env.step)(state, action)


class RateSwitch(Wrapper):
    """Latches ``metrics["curriculum/switched"]`` (``mjx_dex.task.CURRICULUM_SWITCHED``) to 1 in
    every environment of the batch once the training episodes pass ``metric`` at a rate of at
    least ``rate``: a curriculum step taken on what the policy does, not on a step count (a
    task's curriculum reads the flag; it stays 1 from then on).

    The rate is a running one over the episodes that ended, each weighted by ``decay`` per
    batch step since it ended: rate = H / E with E <- decay E + (episodes ending now) and
    H <- decay H + (sum of ``metric`` over them), ``metric`` read at the episode's last step
    (an episode outcome such as the needle's ``lift``, 1 when the test passed at some step).
    The switch needs E >= ``min_episodes``. E, the rate and the flag are kept in ``metrics``
    (``curriculum/episodes``, ``curriculum/rate``, the flag), equal in every environment, so
    they are logged at episode ends, checkpointed with the environment state and carried by
    every wrapper inside (``mjx_dex.task.carry_over``). Wraps the batched environment
    (outside ``VmapWrapper``); an evaluation environment, built without it, never switches.
    """

    def __init__(self, env: Env, metric: str, rate: float, decay: float = 0.99, min_episodes: float = 100.0):
        super().__init__(env)
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"RateSwitch: rate must be in (0, 1], got {rate}")
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"RateSwitch: decay must be in [0, 1), got {decay}")
        if not min_episodes > 0:
            raise ValueError(f"RateSwitch: min_episodes must be > 0, got {min_episodes}")
        self.metric, self.rate, self.decay, self.min_episodes = metric, float(rate), float(decay), float(min_episodes)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        if self.metric not in state.metrics:
            raise ValueError(f"RateSwitch: the environment has no metric {self.metric!r} (it has {sorted(state.metrics)})")
        zeros = jnp.zeros(rng.shape[:1], jnp.float32)
        names = ("curriculum/episodes", "curriculum/hits", "curriculum/rate", CURRICULUM_SWITCHED)
        return state.replace(metrics={**state.metrics, **{name: zeros for name in names}})

    def step(self, state: State, action: jax.Array) -> State:
        next_state = self.env.step(state, action)
        ended = (next_state.done > 0).astype(jnp.float32)
        past = state.metrics
        episodes = self.decay * past["curriculum/episodes"] + jnp.sum(ended)
        hits = self.decay * past["curriculum/hits"] + jnp.sum(ended * next_state.metrics[self.metric])
        rate = hits / jnp.maximum(episodes, 1e-6)
        passed = (episodes >= self.min_episodes) & (rate >= self.rate)
        switched = jnp.maximum(past[CURRICULUM_SWITCHED], passed.astype(jnp.float32))
        curriculum = {"curriculum/episodes": episodes, "curriculum/hits": hits, "curriculum/rate": rate, CURRICULUM_SWITCHED: switched}
        return next_state.replace(metrics={**next_state.metrics, **curriculum})


def wrap_task(
    task: Env,
    domain_sampler: DomainSampler | None = None,
    action_ema_eta: float | None = None,
    history: Mapping[str, int] | None = None,
    around_actions: Callable[[Env], Env] | None = None,
) -> Env:
    """The single-environment part of the training stack: domain randomisation, action EMA,
    ``around_actions`` (e.g. a ``ResidualAction``, so the EMA smooths the action the task
    receives), observation history, divergence guard."""
    env = task
    if domain_sampler is not None:
        env = DomainRandomization(env, domain_sampler)
    if action_ema_eta is not None:
        env = ActionEMA(env, action_ema_eta)
    if around_actions is not None:
        env = around_actions(env)
    for key, length in (history or {}).items():
        env = ObservationHistory(env, key, length)
    return DivergenceGuard(env)


def wrap_for_training(
    task: Env, episode_length: int, staggered_starts: bool = False, rate_switch: Mapping | None = None, **wrap_task_kwargs
) -> Env:
    """The standard training stack around a single-environment task (module docstring;
    ``staggered_starts`` as ``AutoReset``'s, ``rate_switch`` ``RateSwitch``'s keyword
    arguments or None for none, ``wrap_task_kwargs`` as ``wrap_task``'s)."""
    env = VmapWrapper(AutoReset(EpisodeWrapper(wrap_task(task, **wrap_task_kwargs), episode_length), staggered_starts))
    return env if rate_switch is None else RateSwitch(env, **rate_switch)
