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
"""

import dataclasses
import functools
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

    def __post_init__(self):
        check(self.num_episodes >= 1, "num_episodes", f"must be >= 1, got {self.num_episodes}")
        check(self.num_envs >= 1, "num_envs", f"must be >= 1, got {self.num_envs}")

    def smoke(self) -> "CollectDemosConfig":
        return dataclasses.replace(self, num_episodes=8, num_envs=8)


def expert_rollout(task, episode_length: int, num_envs: int, observation_key: str):
    """A jitted ``collect(key) -> (observations (T, B, D), actions (T, B, A), valid (T, B),
    returns (B,), success (B,))``: one episode per environment, ``valid`` true up to and
    including the step its episode ended."""
    check(hasattr(task, "expert_action"), "task_name", f"task {getattr(task, 'name', task)!r} has no scripted expert (expert_action)")
    _, env = acting.make_envs(task, episode_length)
    expert = jax.vmap(task.expert_action)

    @jax.jit
    def collect(key):
        reset_key, act_key = jax.random.split(key)
        state = env.reset(jax.random.split(reset_key, num_envs))

        def step(carry, step_key):
            state, running, episode_return, success = carry
            action = expert(state, jax.random.split(step_key, num_envs))
            next_state = env.step(state, action)
            episode_return = episode_return + jnp.where(running, next_state.reward, 0.0)
            success = jnp.where(running, next_state.metrics["success"], success)
            record = (state.obs[observation_key], action, running)
            return (next_state, running & (next_state.done == 0), episode_return, success), record

        zeros = jnp.zeros(num_envs, jnp.float32)
        initial = (state, jnp.ones(num_envs, bool), zeros, zeros)
        (_, _, episode_return, success), (observations, actions, valid) = jax.lax.scan(
            step, initial, jax.random.split(act_key, episode_length)
        )
        return observations, actions, valid, episode_return, success

    return collect


@functools.lru_cache(maxsize=4)
def compiled_expert_rollout(task_name: str, task_config, num_envs: int, observation_key: str):
    """``expert_rollout`` of ``tasks.make(task_name, task_config)``, compiled once per process
    and settings (an experiment's collection and a later one of the same settings share it)."""
    task = tasks.make(task_name, task_config)
    rollout = expert_rollout(task, task_config.episode_length, num_envs, observation_key)
    return rollout.lower(jax.random.PRNGKey(0)).compile()


def collect(config: CollectDemosConfig) -> tuple[demos.Demonstrations, dict]:
    """The dataset and a summary (episodes run, kept, expert success rate, mean length)."""
    rollout = compiled_expert_rollout(config.task_name, config.task, config.num_envs, config.observation_key)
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
        config.task, config.observation_key, source=f"scripted expert of {config.task_name}, seed {config.seed}",
    )  # fmt: skip
    summary = {
        "episodes": config.num_episodes, "kept": int(keep.sum()), "expert_success": float(success.mean()),
        "mean_length": float(valid.sum(0).mean()), "mean_return": float(returns.mean()),
    }  # fmt: skip
    return data, summary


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
        f"- task config: `{to_dict(config.task)}`", "",
    ]  # fmt: skip
    with open(os.path.join(experiment_dir, "report.md"), "w") as f:
        f.write("\n".join(lines))
    return experiment_dir
