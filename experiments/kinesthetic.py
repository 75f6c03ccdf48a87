"""ahn2025kinesthetic: proprioception vs + kinesthesia vs + kinesthesia with PCA on ``kinesthetic_rotate``.

A ``KinestheticExperiment`` trains one PPO run per observation mode with the same
budget on the training object set (``run.num_seeds`` seeds vmapped per run), written
to ``EXPERIMENT_DIR/MODE``; ``--resume EXPERIMENT_DIR`` continues unfinished runs and
skips finished ones. A mode directory holding its evaluation counts as finished
without its checkpoints, so modes trained on different machines merge by copying
their directories side by side and resuming (``holds_evaluation``). Every finished
run is then evaluated on each object set of ``eval_sets``: ``eval_rollouts``
deterministic-policy rollouts of one episode (5 s) per seed and set, the objects of
the set assigned in turn (rollout i gets object i mod n, so each object gets the same
share). ``generalisation.csv`` in each run
directory holds every rollout; ``report.md`` holds the Table II analogue (mean ± std
over all rollouts of all seeds of the number of successful goal orientations per
rollout, as the seed reports), the per-seed means with 95% confidence intervals, the
ratio of each mode to ``proprio`` beside the seed's, falls, and the plots.

Modes: ``proprio`` (75 observations), ``proprio_kin`` (111: + the 36 stacked F/T
differences), ``proprio_kin_pca`` (93: the agent's PCA encoder reduces the 36 values
to ``agent.pca_components`` = 18; ``mjx_dex.agents.ppo`` documents its fitting).
"""

import csv
import dataclasses
import json
import os
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex import tasks
from mjx_dex.agents.acting import final_episode_metrics
from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.checkpoint import Checkpointer
from mjx_dex.config import check
from mjx_dex.task import sized_for
from mjx_dex.experiments import configs, report, runner
from mjx_dex.experiments.configs import Experiment, RunConfig
from mjx_dex.tasks.kinesthetic_rotate import KINESTHETIC_SIZE, OBJECT_SETS, KinestheticRotateConfig
from mjx_dex.wrappers import DivergenceGuard, EpisodeWrapper

MODES = {"proprio": ("proprio", 0), "proprio_kin": ("proprio_kin", 0), "proprio_kin_pca": ("proprio_kin", KINESTHETIC_SIZE)}
"""Mode -> (the task's observation, the agent's pca_input_size)."""

SEED_004_TABLE_II = {
    "proprio": {"train": 4.47, "unseen_mass": 3.29, "unseen_com": 2.90},
    "proprio_kin": {"train": 5.01, "unseen_mass": 3.73, "unseen_com": 3.35},
    "proprio_kin_pca": {"train": 6.78, "unseen_mass": 6.87, "unseen_com": 6.95},
}
"""Successful manipulations per 5 s rollout (means) in ahn2025kinesthetic's Table II."""


@dataclasses.dataclass(frozen=True)
class KinestheticExperiment:
    """Observation modes of ahn2025kinesthetic trained with one PPO budget and evaluated on object sets."""

    name: str
    task: KinestheticRotateConfig
    SET_BY_EXPERIMENT: ClassVar[dict[str, str]] = {
        "task.observation": "each mode sets its own observation: choose them with --modes",
        "agent.pca_input_size": "each mode sets its own encoder: choose them with --modes",
    }
    """Fields ``runs`` overwrites (``experiments.run`` refuses them on the command line)."""

    agent: PPOConfig
    run: RunConfig
    modes: tuple[str, ...] = tuple(MODES)
    eval_sets: tuple[str, ...] = ("train", "unseen_mass", "unseen_com")
    eval_rollouts: int = 500
    """Evaluation rollouts per seed and object set (ahn2025kinesthetic: 500)."""

    def __post_init__(self):
        check(len(self.modes) >= 1, "modes", "needs at least one mode")
        for mode in self.modes:
            check(mode in MODES, "modes", f"{mode!r} is not one of {list(MODES)}")
        for name in self.eval_sets:
            check(name in OBJECT_SETS, "eval_sets", f"{name!r} is not one of {list(OBJECT_SETS)}")
        check(self.eval_rollouts >= 1, "eval_rollouts", f"must be >= 1, got {self.eval_rollouts}")

    def smoke(self) -> "KinestheticExperiment":
        """The smoke size (``configs.smoke_sections``) with the two modes that exercise every
        path: ``proprio`` (the ratios' reference) and ``proprio_kin_pca`` (the kinesthetic
        observation and the fitted PCA encoder); ``proprio_kin`` differs from ``proprio``
        only in its observation's size."""
        return dataclasses.replace(configs.smoke_sections(self), modes=("proprio", "proprio_kin_pca"))

    def finished(self, experiment_dir: str) -> bool:
        """Whether every mode's run is finished and evaluated in ``experiment_dir`` (``experiments.reproduce`` asks)."""
        return all(holds_evaluation(os.path.join(experiment_dir, m), e) for m, e in zip(self.modes, self.runs()))

    def runs(self) -> list[Experiment]:
        experiments = []
        for mode in self.modes:
            observation, pca_input_size = MODES[mode]
            experiments.append(
                Experiment(
                    name=f"{self.name}/{mode}",
                    task_name="kinesthetic_rotate",
                    task=dataclasses.replace(self.task, observation=observation),
                    agent_name="ppo",
                    agent=dataclasses.replace(self.agent, pca_input_size=pca_input_size),
                    run=self.run,
                )
            )
        return experiments


def run(config: KinestheticExperiment, resume: str | None = None) -> str:
    """Trains every mode (resuming unfinished ones), evaluates finished ones; returns the directory."""
    experiment_dir = runner.open_experiment_dir(config, resume)
    start = runner.clock()
    for mode, experiment in zip(config.modes, config.runs()):
        run_dir = os.path.join(experiment_dir, mode)
        if holds_evaluation(run_dir, experiment):
            continue
        _prepare_to_train(mode, run_dir, experiment)
        remaining = config.run.stop_after_s - (runner.clock() - start)
        if config.run.stop_after_s > 0 and remaining <= 0:
            break
        runner.train_unless_complete(experiment, run_dir, remaining if config.run.stop_after_s > 0 else 0.0)
        if runner.is_complete(run_dir, experiment):
            evaluate_run(experiment, run_dir, config.eval_sets, config.eval_rollouts)
        elif config.run.stop_after_s > 0:
            break  # its deadline stopped it
    write_report(experiment_dir, config)
    return experiment_dir


def holds_evaluation(run_dir: str, experiment: Experiment) -> bool:
    """Whether ``run_dir`` holds the finished, evaluated run of ``experiment``: a
    ``generalisation.csv`` beside a ``config.json`` of the same training. Checkpoints are
    not needed, so mode directories copied from other machines without them (one device
    call per mode) resume as finished; change ``eval_sets`` or ``eval_rollouts`` and the
    evaluation is redone only once ``generalisation.csv`` is deleted."""
    results_path, config_path = os.path.join(run_dir, "generalisation.csv"), os.path.join(run_dir, "config.json")
    if not (os.path.exists(results_path) and os.path.exists(config_path)):
        return False
    with open(config_path) as f:
        return runner.same_training(json.load(f), experiment)


def _prepare_to_train(mode: str, run_dir: str, experiment: Experiment) -> None:
    """Readies an existing ``run_dir`` for ``experiment`` to train on: a directory that can't
    be resumed (no checkpoints, or another training) is refused by name rather than
    overwritten; the evaluation of a shorter run of the same training is dropped."""
    if not os.path.isdir(run_dir):
        return
    if not os.path.isdir(os.path.join(run_dir, "checkpoints")):
        raise FileExistsError(
            f"{run_dir} holds no checkpoints and no evaluation of this config's {mode} run, so it can't be "
            f"resumed; move it away to train {mode} afresh"
        )
    with open(os.path.join(run_dir, "config.json")) as f:
        runner.check_resumable(json.load(f), experiment)
    results_path = os.path.join(run_dir, "generalisation.csv")
    if os.path.exists(results_path):
        os.remove(results_path)


def evaluate_run(experiment: Experiment, run_dir: str, eval_sets, rollouts: int) -> str:
    """Evaluates a finished run's final policies on each object set; writes ``generalisation.csv``.
    The evaluation program is compiled once per trainer and number of rollouts."""
    trainer = runner.trainer_for(experiment)
    keys = runner.seed_keys(experiment)
    checkpointer = Checkpointer(os.path.join(run_dir, "checkpoints"))
    state = checkpointer.restore_state(trainer.abstract_state(keys))
    checkpointer.close()
    agent, episode_length = trainer.agent, experiment.task.episode_length
    policy_params = agent.policy(state)
    inputs = []
    for set_index, set_name in enumerate(eval_sets):
        objects = OBJECT_SETS[set_name]
        object_index = np.arange(rollouts) % len(objects)
        mass_kg = jnp.array([objects[i][0] for i in object_index], jnp.float32)
        com_m = jnp.array([objects[i][1] for i in object_index], jnp.float32)
        set_key = jax.random.fold_in(jax.random.PRNGKey(experiment.run.seed + 2_000_003), set_index)
        rollout_keys = jnp.stack([jax.random.split(jax.random.fold_in(set_key, s), rollouts) for s in range(len(keys))])
        inputs.append((set_name, object_index, rollout_keys, mass_kg, com_m))

    def compile_evaluation():
        jax.clear_caches()  # lower the evaluation program from cleared caches (runner's docstring)
        base_task = tasks.make("kinesthetic_rotate", sized_for(experiment.task, len(keys) * rollouts))

        def one_rollout(policy_params, key, mass_kg, com_m):
            env = EpisodeWrapper(DivergenceGuard(base_task.with_objects(mass_kg[None], com_m[None])), episode_length)
            return final_episode_metrics(env, lambda obs: agent.act(policy_params, obs), env.reset(key), episode_length)

        evaluate = jax.jit(jax.vmap(jax.vmap(one_rollout, in_axes=(None, 0, 0, 0)), in_axes=(0, 0, None, None)))
        return evaluate.lower(policy_params, *inputs[0][2:]).compile()

    evaluate = trainer.keep(("generalisation", rollouts), compile_evaluation)
    rows = []
    for set_name, object_index, rollout_keys, mass_kg, com_m in inputs:
        metrics = jax.device_get(evaluate(policy_params, rollout_keys, mass_kg, com_m))
        for seed in range(len(keys)):
            for rollout in range(rollouts):
                rows.append({
                    "set": set_name, "seed": seed, "rollout": rollout, "object": int(object_index[rollout]),
                    "mass_kg": float(mass_kg[rollout]), **{f"com_{a}_m": float(com_m[rollout, i]) for i, a in enumerate("xyz")},
                    "successes": float(metrics["successes"][seed, rollout]), "fell": float(metrics["fell"][seed, rollout]),
                    "return": float(metrics["episode/return"][seed, rollout]),
                })  # fmt: skip
    path = os.path.join(run_dir, "generalisation.csv")
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _read_generalisation(path: str) -> dict[str, dict[str, np.ndarray]]:
    """set -> {"successes": (seeds, rollouts), "fell": (seeds, rollouts)}."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    result = {}
    for set_name in sorted({r["set"] for r in rows}):
        chosen = [r for r in rows if r["set"] == set_name]
        seeds = sorted({int(r["seed"]) for r in chosen})
        result[set_name] = {
            key: np.array([[float(r[key]) for r in chosen if int(r["seed"]) == s] for s in seeds]) for key in ("successes", "fell")
        }
    return result


def write_report(experiment_dir: str, config: KinestheticExperiment) -> str:
    results, curves = {}, {}
    for mode in config.modes:
        path = os.path.join(experiment_dir, mode, "generalisation.csv")
        if os.path.exists(path):
            results[mode] = _read_generalisation(path)
        eval_path = os.path.join(experiment_dir, mode, "eval.csv")
        if os.path.exists(eval_path):
            curves[mode] = report.read_csv(eval_path)
    agent = config.agent
    lines = [
        f"# {config.name}",
        "",
        f"Modes {', '.join(config.modes)} on kinesthetic_rotate (trained on the `{config.task.object_set}` set); "
        f"{config.run.num_seeds} seeds each (base seed {config.run.seed}), {agent.num_envs} envs x {agent.unroll_length} "
        f"steps x {agent.num_iterations} iterations = {agent.num_envs * agent.unroll_length * agent.num_iterations} env steps "
        f"per seed; {config.eval_rollouts} evaluation rollouts per seed and set.",
        "",
    ]
    if curves:
        report.plot_comparison(curves, ["eval/successes", "eval/episode/return", "eval/fell"],
                               os.path.join(experiment_dir, "training.png"), f"{config.name}: training set")  # fmt: skip
        lines += ["![training curves](training.png)", ""]
    if not results:
        lines.append("No run has finished yet: no evaluation.")
    else:
        sets = [s for s in config.eval_sets if all(s in r for r in results.values())]
        lines += [
            "## Successful goal orientations per 5 s rollout (Table II analogue)",
            "",
            "Mean ± std over all rollouts of all seeds; in brackets, ahn2025kinesthetic's mean.",
            "",
            "| mode | " + " | ".join(sets) + " |",
            "| --- |" + " --- |" * len(sets),
        ]
        for mode, by_set in results.items():
            cells = [f"{by_set[s]['successes'].mean():.2f} ± {by_set[s]['successes'].std():.2f} "
                     f"({SEED_004_TABLE_II[mode][s]:.2f})" for s in sets]  # fmt: skip
            lines.append(f"| {mode} | " + " | ".join(cells) + " |")
        lines += ["", "Per-seed means, mean over seeds ± 95% confidence interval (Student t):", "",
                  "| mode | " + " | ".join(sets) + " |", "| --- |" + " --- |" * len(sets)]  # fmt: skip
        for mode, by_set in results.items():
            cells = []
            for s in sets:
                mean, ci = report.mean_and_ci95(by_set[s]["successes"].mean(axis=1))
                cells.append(report.format_mean_ci(mean, ci))
            lines.append(f"| {mode} | " + " | ".join(cells) + " |")
        if "proprio" in results:
            lines += ["", "Ratio of mean successes to `proprio` (ahn2025kinesthetic's ratio in brackets):", "",
                      "| mode | " + " | ".join(sets) + " |", "| --- |" + " --- |" * len(sets)]  # fmt: skip
            for mode, by_set in results.items():
                cells = []
                for s in sets:
                    base = results["proprio"][s]["successes"].mean()
                    ours = f"x{by_set[s]['successes'].mean() / base:.2f}" if base > 0 else "n/a (proprio 0)"
                    cells.append(f"{ours} (x{SEED_004_TABLE_II[mode][s] / SEED_004_TABLE_II['proprio'][s]:.2f})")
                lines.append(f"| {mode} | " + " | ".join(cells) + " |")
        lines += ["", "Fraction of rollouts in which the object fell:", "",
                  "| mode | " + " | ".join(sets) + " |", "| --- |" + " --- |" * len(sets)]  # fmt: skip
        for mode, by_set in results.items():
            lines.append(f"| {mode} | " + " | ".join(f"{by_set[s]['fell'].mean():.3f}" for s in sets) + " |")
        bars = {mode: {s: by_set[s]["successes"] for s in sets} for mode, by_set in results.items()}
        report.plot_bars(bars, os.path.join(experiment_dir, "successes.png"), config.name,
                         "successful rotations per 5 s rollout")  # fmt: skip
        lines += ["", "![successes per rollout](successes.png)", ""]
    lines += report.filmstrip_lines(experiment_dir, {mode: os.path.join(experiment_dir, mode) for mode in config.modes})
    path = os.path.join(experiment_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path
