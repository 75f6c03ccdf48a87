"""Demonstrations from a task's scripted expert, written in the ``mjx_dex.demos`` format.

``python -m experiments.run collect_demos --num-episodes 512`` runs the expert of
``task_name`` (the task's ``expert_action(state, key)``, with its own action noise)
for ``num_episodes`` episodes of at most ``task.episode_length`` steps, ``num_envs``
at a time (one compiled program: ``jit`` of a ``lax.scan`` over a batch of episodes),
records every step's ``obs[observation_key]`` and action up to its episode's end
(success, failure or time-out), and writes ``EXPERIMENT_DIR/demos.npz`` (or
``output_path``) and a ``report.md`` with the expert's success rate and episode
lengths. With ``only_successful`` (the default) failed episodes are left out of the
file (the report counts them), as a teleoperator keeps the takes that worked.

The expert stands in for li2025pirl's human teleoperator, whose demonstrations were
noisy and late (Table 5); two noise models, on by default with the paper's numbers,
make it so:

- latency (``latency_steps`` k): the action applied at step t is the one the expert
  chose from the scene of step t - k (the simulator state of step t - k; for t < k, of
  the reset) and its own command of step t (``info``: the controller target and the
  closure, which an operator knows as the pose of their own hand): a teleoperator's
  hand pose reaches the robot k steps late, so each move aims at where the tool was.
  Kept as a history of the last k simulator states inside the scan;
- pose error (``pose_noise_m``, ``pose_noise_rad``): at every step the expert perceives
  the handle's position with N(0, pose_noise_m^2) error per world axis and its
  orientation turned by a rotation vector with N(0, pose_noise_rad^2) per axis (the
  task's ``expert_action(..., pose_error)``; the physics is untouched).

The recorded observation is the current one (what the learner reads), the recorded
action the one applied. Both models at 0 give exactly the plain expert's program. With
a task whose ``action_repeat`` is above 1 the expert decides once per decision (one
task step), and ``latency_steps`` counts decisions.
"""

import dataclasses
import functools
import inspect
import json
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex import demos, tasks
from mjx_dex.agents import acting
from mjx_dex.config import check, to_dict
from mjx_dex.experiments import runner


@dataclasses.dataclass(frozen=True)
class CollectDemosConfig:
    """Scripted-expert demonstrations of one task."""

    name: str
    task_name: str
    task: Any
    num_episodes: int = 512
    """Episodes the expert runs (before any are left out)."""
    num_envs: int = 256
    """Episodes simulated together (the last batch is cut to what is left)."""
    observation_key: str = "state"
    """The observation recorded (what the learner will read)."""
    only_successful: bool = True
    """Leave failed episodes out of the file."""
    seed: int = 0
    output_dir: str = "runs"
    output_path: str = ""
    """Where the .npz goes; empty: EXPERIMENT_DIR/demos.npz."""
    latency_steps: int = 1
    """Task steps between the scene the expert sees and the step its action is applied at (module
    docstring); li2025pirl Table 5: total teleoperation latency ~50 ms (image 33 + inference 15 +
    communication 5 ms) = 1 control step of 0.05 s. 0: none."""
    pose_noise_m: float = 0.00234375
    """Std of the expert's error on the handle position, m per world axis; li2025pirl Table 5: keypoint
    detection error 5 px over an image 640 px wide spanning an effective field of view of 0.3 m,
    5 x 0.3 / 640 = 2.3 mm. 0: none."""
    pose_noise_rad: float = 0.05
    """Std of the expert's error on the handle orientation, rad per axis of a rotation vector;
    li2025pirl Table 5's inverse-kinematics joint-angle residual 0.05 rad (the table gives no
    orientation error of its own). 0: none."""

    def __post_init__(self):
        check(self.num_episodes >= 1, "num_episodes", f"must be >= 1, got {self.num_episodes}")
        check(self.num_envs >= 1, "num_envs", f"must be >= 1, got {self.num_envs}")
        episode_length = self.task.episode_length
        check(0 <= self.latency_steps < episode_length, "latency_steps",
              f"must be in [0, task.episode_length = {episode_length}), got {self.latency_steps}")  # fmt: skip
        for name in ("pose_noise_m", "pose_noise_rad"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")

    def smoke(self) -> "CollectDemosConfig":
        return dataclasses.replace(self, num_episodes=8, num_envs=8)


def expert_rollout(task, episode_length: int, num_envs: int, observation_key: str, latency_steps: int = 0,
                   pose_noise_m: float = 0.0, pose_noise_rad: float = 0.0):  # fmt: skip
    """A jitted ``collect(key) -> (observations (T, B, D), actions (T, B, A), valid (T, B),
    returns (B,), success (B,))``: one episode per environment, ``valid`` true up to and
    including the step its episode ended; the expert late by ``latency_steps`` and with
    the pose error (module docstring)."""
    check(hasattr(task, "expert_action"), "task_name", f"task {getattr(task, 'name', task)!r} has no scripted expert (expert_action)")
    perceives_poses = pose_noise_m > 0 or pose_noise_rad > 0
    check(not perceives_poses or "pose_error" in inspect.signature(task.expert_action).parameters, "pose_noise_m",
          f"the expert of {task.name!r} takes no pose_error: set pose_noise_m and pose_noise_rad to 0")  # fmt: skip
    _, env = acting.make_envs(task, episode_length)
    expert = jax.vmap(task.expert_action)

    def act(state, step_key):
        keys = jax.random.split(step_key, num_envs)
        if not perceives_poses:
            return expert(state, keys)
        offset_key, rotation_key = jax.random.split(jax.random.fold_in(step_key, 1))
        pose_error = (pose_noise_m * jax.random.normal(offset_key, (num_envs, 3)),
                      pose_noise_rad * jax.random.normal(rotation_key, (num_envs, 3)))  # fmt: skip
        return expert(state, keys, pose_error)

    @jax.jit
    def collect(key):
        reset_key, act_key = jax.random.split(key)
        state = env.reset(jax.random.split(reset_key, num_envs))

        def step(carry, step_key):
            state, seen, running, episode_return, success = carry
            state_seen, seen = delayed(state, seen) if latency_steps else (state, seen)
            action = act(state_seen, step_key)
            next_state = env.step(state, action)
            episode_return = episode_return + jnp.where(running, next_state.reward, 0.0)
            success = jnp.where(running, next_state.metrics["success"], success)
            record = (state.obs[observation_key], action, running)
            return (next_state, seen, running & (next_state.done == 0), episode_return, success), record

        zeros = jnp.zeros(num_envs, jnp.float32)
        seen = jax.tree.map(lambda x: jnp.repeat(x[None], latency_steps, axis=0), state.pipeline_state) if latency_steps else ()
        initial = (state, seen, jnp.ones(num_envs, bool), zeros, zeros)
        (_, _, _, episode_return, success), (observations, actions, valid) = jax.lax.scan(
            step, initial, jax.random.split(act_key, episode_length)
        )
        return observations, actions, valid, episode_return, success

    return collect


def delayed(state, seen):
    """The state the expert acts on under latency: ``state`` with the simulator state of
    ``k`` steps ago, where ``seen`` holds the last k simulator states stacked, oldest
    first; and ``seen`` one step on (the oldest dropped, ``state``'s appended)."""
    state_seen = state.replace(pipeline_state=jax.tree.map(lambda history: history[0], seen))
    return state_seen, jax.tree.map(lambda history, now: jnp.concatenate([history[1:], now[None]]), seen, state.pipeline_state)


@functools.lru_cache(maxsize=4)
def compiled_expert_rollout(task_name: str, task_config, num_envs: int, observation_key: str, latency_steps: int = 0,
                            pose_noise_m: float = 0.0, pose_noise_rad: float = 0.0):  # fmt: skip
    """``expert_rollout`` of ``tasks.make(task_name, task_config)``, compiled once per process
    and settings (an experiment's collection and a later one of the same settings share it)."""
    task = tasks.make(task_name, task_config)
    rollout = expert_rollout(task, task_config.episode_length, num_envs, observation_key, latency_steps, pose_noise_m, pose_noise_rad)
    return rollout.lower(jax.random.PRNGKey(0)).compile()


def collect(config: CollectDemosConfig) -> tuple[demos.Demonstrations, dict]:
    """The dataset and a summary (episodes run, kept, expert success rate, mean length)."""
    rollout = compiled_expert_rollout(config.task_name, config.task, config.num_envs, config.observation_key,
                                      config.latency_steps, config.pose_noise_m, config.pose_noise_rad)  # fmt: skip
    parts, key, done = [], jax.random.PRNGKey(config.seed), 0
    while done < config.num_episodes:
        key, batch_key = jax.random.split(key)
        take = min(config.num_envs, config.num_episodes - done)
        parts.append([np.asarray(x)[..., :take] if x.ndim == 1 else np.asarray(x)[:, :take] for x in jax.device_get(rollout(batch_key))])
        done += take
    observations, actions, valid = (np.concatenate([p[i] for p in parts], axis=1) for i in range(3))
    returns, success = (np.concatenate([p[i] for p in parts]) for i in (3, 4))
    keep = success > 0 if config.only_successful else np.ones_like(success, bool)
    check(keep.any(), "only_successful", f"the expert succeeded in none of {config.num_episodes} episodes: nothing to keep")
    data = demos.from_rollout(
        observations[:, keep], actions[:, keep], valid[:, keep], returns[keep], success[keep], config.task_name,
        config.task, config.observation_key, source=f"scripted expert of {config.task_name}, seed {config.seed}; {noise_models(config)}",
    )  # fmt: skip
    summary = {
        "episodes": config.num_episodes, "kept": int(keep.sum()), "expert_success": float(success.mean()),
        "mean_length": float(valid.sum(0).mean()), "mean_return": float(returns.mean()),
    }  # fmt: skip
    return data, summary


def noise_models(config: CollectDemosConfig) -> str:
    """The expert's noise models in words (for reports)."""
    return (f"expert latency {config.latency_steps} task steps, pose error std {config.pose_noise_m * 1000:.2f} mm "
            f"and {config.pose_noise_rad} rad (li2025pirl Table 5), action noise std {config.task.expert_noise}")  # fmt: skip


def run(config: CollectDemosConfig, resume: str | None = None) -> str:
    """Collects and writes the dataset; returns the experiment directory."""
    check(resume is None, "resume", "collect_demos has nothing to resume: run it again")
    experiment_dir = runner.new_run_dir(config.output_dir, config.name)
    with open(os.path.join(experiment_dir, "config.json"), "w") as f:
        json.dump(to_dict(config), f, indent=2, sort_keys=True)
    data, summary = collect(config)
    path = demos.save(config.output_path or os.path.join(experiment_dir, "demos.npz"), data)
    lines = [
        f"# {config.name}: scripted-expert demonstrations of `{config.task_name}`", "",
        f"- file: `{path}` ({data.num_episodes} episodes, {data.num_steps} steps, observation `{config.observation_key}`)",
        f"- expert success: {summary['expert_success']:.3f} of {summary['episodes']} episodes "
        f"({'failed ones left out' if config.only_successful else 'all kept'})",
        f"- mean episode length: {summary['mean_length']:.1f} steps; mean return {summary['mean_return']:.2f}",
        f"- {noise_models(config)}",
        f"- task config: `{to_dict(config.task)}`", "",
    ]  # fmt: skip
    with open(os.path.join(experiment_dir, "report.md"), "w") as f:
        f.write("\n".join(lines))
    return experiment_dir
