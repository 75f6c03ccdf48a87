"""Evaluates a saved policy: ``python -m experiments.eval RUN_DIR [--episodes N] [--mode both] [--task.FIELD v ...]``.

Loads every seed's policy from ``RUN_DIR/policy`` (``mjx_dex.policy``; a run without
one, interrupted or older, has its policy recovered from its last checkpoint), builds
the task from the run's saved config with the command line's ``--task.FIELD`` changes
(``--task_name`` switches to another task's defaults), and runs ``episodes`` fresh
episodes per seed behind the same wrappers as training (``mjx_dex.agents.acting``):
``deterministic`` (``agent.act``), ``stochastic`` (``agent.sample_action``, where the
agent has one) or ``both``. A task whose observation or action sizes differ from the
policy's is refused, naming both.

By default the episodes are those of the run's own final evaluation (its
``num_eval_envs`` and evaluation keys, ``runner.eval_keys``), so on the training task
the deterministic metrics repeat the final rows of ``eval.csv``; ``--eval_seed S`` draws
other episodes. Writes ``RUN_DIR/eval/TIMESTAMP/``: ``metrics.csv`` (one row per seed and
mode, the ``eval/NAME`` metrics of training), ``report.md`` (mean and 95% CI over seeds),
``config.json`` (these settings and the task config used); with ``--video``, an MP4 (GIF
without ffmpeg) and a filmstrip PNG of the best and the median episode of the first
seed (``mjx_dex.render``); with ``--export_npz PATH``, the policy as plain arrays
(``mjx_dex.policy.export_npz``).
"""

import argparse
import dataclasses
import datetime
import json
import os
import sys
from typing import Literal

import jax
import numpy as np

from mjx_dex import policy as saved_policy, tasks
from mjx_dex.agents import acting
from mjx_dex.checkpoint import Checkpointer
from mjx_dex.config import ConfigError, apply_overrides, check, parse_cli_overrides, to_dict
from mjx_dex.experiments import report, runner
from mjx_dex.experiments.configs import Experiment
from mjx_dex.task import refuse_warp, sized_for

MODES = ("deterministic", "stochastic")


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """How a saved policy is evaluated (module docstring)."""

    episodes: int = 0
    """Episodes per seed; 0: the run's own ``num_eval_envs``."""
    seeds: tuple[int, ...] = ()
    """Which of the run's seeds; (): all."""
    mode: Literal["deterministic", "stochastic", "both"] = "deterministic"
    eval_seed: int = -1
    """-1: the episodes of the run's final evaluation; else episodes drawn from PRNGKey(eval_seed)."""
    video: bool = False
    """Record the best and the median episode of the first seed (``mjx_dex.render``)."""
    export_npz: str = ""
    """If set, also write the policy as plain arrays to this path."""
    output_dir: str = ""
    """Where to write; default ``RUN_DIR/eval/TIMESTAMP``."""

    def __post_init__(self):
        check(self.episodes >= 0, "episodes", f"must be >= 0 (0: the run's num_eval_envs), got {self.episodes}")
        check(all(s >= 0 for s in self.seeds), "seeds", f"must be >= 0, got {self.seeds}")
        check(self.mode in ("deterministic", "stochastic", "both"), "mode", f"{self.mode!r} is not one of deterministic, stochastic, both")


def recover_from_checkpoint(run_dir: str, experiment: Experiment) -> tuple[list[saved_policy.Policy], int]:
    """Every seed's policy from the last checkpoint of a run without a saved policy, and its iteration."""
    checkpoints = os.path.join(run_dir, "checkpoints")
    step = Checkpointer(checkpoints).latest_step() if os.path.isdir(checkpoints) else None
    if step is None:
        raise saved_policy.PolicyFileError(f"{run_dir}: no saved policy (policy/) and no checkpoint to recover one from")
    agent = runner.build_agent(experiment)
    like = jax.eval_shape(jax.vmap(agent.init), runner.seed_keys(experiment))
    checkpointer = Checkpointer(checkpoints)
    state = checkpointer.restore_state(like)
    step = checkpointer.restored_step
    params = jax.device_get(jax.vmap(agent.policy)(state))  # host arrays, as a saved policy's: the same program serves both
    policies = [
        saved_policy.Policy(experiment.agent_name, agent, jax.tree.map(lambda x, s=s: x[s], params), experiment.task_name,
                            experiment.task, s)  # fmt: skip
        for s in range(experiment.run.num_seeds)
    ]
    return policies, step


def load_policies(run_dir: str, experiment: Experiment) -> tuple[list[saved_policy.Policy], str]:
    """Every seed's saved policy, or those recovered from the last checkpoint; and where they came from."""
    try:
        first = saved_policy.load(run_dir, 0)
    except saved_policy.PolicyFileError as error:
        if os.path.exists(os.path.join(run_dir, "policy", "policy.json")):
            raise
        policies, step = recover_from_checkpoint(run_dir, experiment)
        return policies, f"recovered from the checkpoint at iteration {step} of {experiment.agent.num_iterations} ({error})"
    count = saved_policy.read_header(run_dir)["num_seeds"]
    return [first] + [saved_policy.load(run_dir, s) for s in range(1, count)], "the run's saved policy (policy/)"


def check_fits(policy_env, task_env) -> None:
    """Refuses an evaluation task whose observation or action sizes differ from the policy's."""
    trained, now = dict(policy_env.observation_size), dict(task_env.observation_size)
    if trained != now:
        raise ConfigError(f"the evaluation task's observation sizes {now} differ from the policy's {trained}")
    if policy_env.action_size != task_env.action_size:
        raise ConfigError(f"the evaluation task's action size {task_env.action_size} differs from the policy's {policy_env.action_size}")


def episode_metrics(eval_env, act, num_envs: int, key: jax.Array, episode_length: int, stochastic_key=None) -> dict:
    """Each metric of ``num_envs`` fresh episodes at the step its episode ended (one value per episode)."""
    state = eval_env.reset(jax.random.split(key, num_envs))
    return acting.final_episode_metrics(eval_env, act, state, episode_length, stochastic_key)


_programs: dict[tuple, tuple] = {}


def programs(agent_name: str, agent_config, task_name: str, task_config, num_envs: int, agent, eval_env) -> tuple:
    """The jitted deterministic and stochastic evaluations ``(params, key) -> per-episode metrics``,
    one pair per (agent config, task config, episodes) in a process (evaluations of several
    runs or seeds of the same settings compile once)."""
    key = (agent_name, agent_config, task_name, task_config, num_envs)
    if key not in _programs:
        episode_length = task_config.episode_length

        @jax.jit
        def deterministic(params, key):
            return episode_metrics(eval_env, lambda obs: agent.act(params, obs), num_envs, key, episode_length)

        @jax.jit
        def stochastic(params, key):
            reset_key, action_key = jax.random.split(key)
            act = lambda obs, k: agent.sample_action(params, obs, k)  # noqa: E731
            return episode_metrics(eval_env, act, num_envs, reset_key, episode_length, action_key)

        _programs[key] = (deterministic, stochastic)
    return _programs[key]


def evaluate(run_dir: str, config: EvalConfig, task_overrides: dict[str, str]) -> str:
    """Evaluates the run in ``run_dir`` (module docstring); returns the output directory."""
    run_dir = os.path.abspath(run_dir.rstrip("/"))
    experiment = runner.saved_experiment(run_dir)
    policies, source = load_policies(run_dir, experiment)
    overrides = dict(task_overrides)
    task_name = overrides.pop("task_name", experiment.task_name)
    base = experiment.task if task_name == experiment.task_name else tasks.default_config(task_name)
    task_config = apply_overrides(base, {k.removeprefix("task."): v for k, v in overrides.items()})
    if config.video:
        refuse_warp(task_config, "--video (episode videos)")
    seeds = config.seeds or tuple(range(len(policies)))
    check(all(s < len(policies) for s in seeds), "seeds", f"the run trained {len(policies)} seed(s), asked for {seeds}")
    agent = policies[0].agent
    modes = MODES if config.mode == "both" else (config.mode,)
    if "stochastic" in modes and not hasattr(agent, "sample_action"):
        raise ConfigError(f"agent {experiment.agent_name!r} has no stochastic policy; use --mode deterministic")
    num_envs = config.episodes or experiment.agent.num_eval_envs
    task = tasks.make(task_name, sized_for(task_config, num_envs))
    _, eval_env = acting.make_envs(task, task_config.episode_length)
    check_fits(agent.eval_env, eval_env)
    deterministic, stochastic = programs(experiment.agent_name, experiment.agent, task_name, task_config, num_envs, agent, eval_env)

    final_keys = runner.eval_keys(experiment, experiment.agent.num_iterations)
    keys = {s: final_keys[s] if config.eval_seed < 0 else jax.random.fold_in(jax.random.PRNGKey(config.eval_seed), s) for s in seeds}
    rows, per_episode = [], {}
    for seed in seeds:
        key = keys[seed]
        for mode in modes:
            metrics = jax.device_get((deterministic if mode == "deterministic" else stochastic)(policies[seed].params, key))
            per_episode[(seed, mode)] = metrics
            rows.append({"seed": seed, "mode": mode, **{f"eval/{k}": float(np.mean(v)) for k, v in sorted(metrics.items())}})

    out = config.output_dir or os.path.join(run_dir, "eval", datetime.datetime.now().strftime("%Y%m%d-%H%M%S-%f"))
    os.makedirs(out, exist_ok=True)
    runner._append_csv(os.path.join(out, "metrics.csv"), rows)
    settings = {"run_dir": run_dir, "policy": source, "eval": to_dict(config), "task_name": task_name,
                "task": to_dict(task_config), "episodes_per_seed": num_envs}  # fmt: skip
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(settings, f, indent=2, sort_keys=True)
    videos = []
    if config.video:
        videos = record_episodes(out, task, eval_env, agent, policies[seeds[0]], per_episode[(seeds[0], modes[0])],
                                 keys[seeds[0]], num_envs)  # fmt: skip
    if config.export_npz:
        saved_policy.export_npz(config.export_npz, [policies[s] for s in seeds])
    write_report(out, settings, rows, modes, videos)
    return out


def record_episodes(out: str, task, eval_env, agent, policy, metrics: dict, key: jax.Array, num_envs: int) -> list[str]:
    """Replays the best and the median episode (by return) deterministically and writes their videos."""
    from mjx_dex import render

    returns = np.asarray(metrics["episode/return"])
    order = np.argsort(returns)
    chosen = {"best": int(order[-1]), "median": int(order[len(order) // 2])}
    reset_keys = jax.random.split(key, num_envs)
    recorded = render.episodes(eval_env, lambda obs: agent.act(policy.params, obs), reset_keys[np.array(list(chosen.values()))],
                               task.config.episode_length)  # fmt: skip
    written = []
    for label, states in zip(chosen, recorded):
        frames = render.frames(task, states)
        stem = os.path.join(out, f"episode_{label}")
        written.append(render.write_video(stem + ".mp4", frames, fps=render.control_fps(task)))
        written.append(render.filmstrip(stem + "_filmstrip.png", frames))
    return written


def write_report(out: str, settings: dict, rows: list[dict], modes, videos: list[str]) -> None:
    metrics = [k for k in rows[0] if k.startswith("eval/")]
    lines = [f"# Evaluation of {settings['run_dir']}", "",
             f"Policy: {settings['policy']}. Task `{settings['task_name']}`, {settings['episodes_per_seed']} episodes per seed, "
             f"seeds {sorted({r['seed'] for r in rows})}. Settings and task config: `config.json`; per seed: `metrics.csv`.", "",
             "| metric | " + " | ".join(modes) + " |", "| --- |" + " ---: |" * len(modes)]  # fmt: skip
    for metric in metrics:
        cells = [report.format_mean_ci(*report.mean_and_ci95([r[metric] for r in rows if r["mode"] == m])) for m in modes]
        lines.append(f"| {metric} | " + " | ".join(cells) + " |")
    for path in videos:
        name = os.path.basename(path)
        lines += ["", f"![{name}]({name})" if name.endswith(".png") else f"[{name}]({name})"]
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.eval", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a run directory of experiments.run")
    args, rest = parser.parse_known_args(argv)
    try:
        overrides = parse_cli_overrides(rest)
        task_overrides = {k: v for k, v in overrides.items() if k.startswith("task.") or k == "task_name"}
        eval_overrides = {k: v for k, v in overrides.items() if k not in task_overrides}
        config = apply_overrides(EvalConfig(), eval_overrides)
        out = evaluate(args.run_dir, config, task_overrides)
    except (ConfigError, saved_policy.PolicyFileError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"evaluation: {out}\nreport: {os.path.join(out, 'report.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
