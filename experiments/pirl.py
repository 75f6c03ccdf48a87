"""[li2025pirl]: behaviour cloning vs BC + residual PPO (PIRL) vs PPO from scratch on ``space_grasp``.

A ``PirlExperiment`` runs, in ``EXPERIMENT_DIR``:

1. ``demos/``: ``demos.num_episodes`` episodes of the task's scripted expert
   (``experiments.collect_demos``) on the demonstration task ``demos.task``, the
   successful ones kept: the stand-in for the paper's teleoperated demonstrations;
2. ``bc/``: behaviour cloning on them (``mjx_dex.agents.bc``, the paper's 15-128-64
   MLP), ``run.num_seeds`` seeds;
3. ``residual_ppo/``: PPO-GS, PPO learning a residual added to the frozen BC policy of
   ``bc`` seed ``residual_ppo.base_policy_seed`` (``mjx_dex.agents.residual_ppo``),
   with the task's staged reward, ``env_steps`` per seed;
4. ``ppo/``: PPO from scratch with the same budget and networks.

Every method is trained and evaluated on ``task``, whose reset draws a perturbation
level per episode from ``task.perturbation_levels`` (multiples of the tool's position
and orientation noise), so each final evaluation (the agent's ``num_eval_envs``
episodes per seed, deterministic policy, ``eval.csv``) gives the success rate per
level (``eval/success/level_K`` over ``eval/perturbation/level_K``) without another
compiled program. ``report.md``: success per method overall and per level (mean over
seeds ± 95% CI) beside the paper's (PIRL 89.5%, BC 75.0%), the success-vs-perturbation
plot and the training curves. ``--resume EXPERIMENT_DIR`` continues in chunks
(``run.stop_after_s``); a finished run directory counts without its checkpoints
(``runner.holds_final_evaluation``), so runs trained elsewhere merge by copying.

Reading of the paper: its demonstrations are teleoperated under nominal conditions
and its tests perturb the target pose at random; here the demonstrations come from
the perturbation levels of ``demos.task`` (default: the smallest) and the learners
train and are tested on all levels of ``task``. All residual-PPO seeds share one BC
base policy (one seed of ``bc``), since the frozen base is part of the compiled
program; the report gives that seed's own success beside the BC mean.

Its demonstrations are noisy and late (Table 5): the expert here acts 1 control step
(50 ms) late and perceives the handle with 2.3 mm and 0.05 rad of error
(``collect_demos`` module docstring). Its learners decide every 1.25 s (Table 6: one
action = 25 physics steps of 0.05 s, 7-18 actions per test episode, 30 per training
episode), but its BC network outputs an absolute end-effector pose (Table 1), which may
be held for any period, cloned from teleoperation at the control rate (the 50 ms
latency is 1/25 of a decision). Ours output per-control-step increments of the target
(Table 2's PPO action), and a policy cloned from increments must act at the period they
were recorded at: so demonstrations and learners here share ``action_repeat`` 1 (one
decision per 0.05 s control step; the config refuses periods that differ). The paper's
timing would be ``--task.action_repeat 25 --task.episode_length 30 --demos.task.action_repeat 25
--demos.task.episode_length 30 --demos.latency_steps 0`` (its 50 ms latency, under a
decision, unmodelled); there the expert grasped 24 of 32 tools with the pose error, in
3 to 30 decisions (CPU, 2026-12-21).
"""

import dataclasses
import json
import os
from typing import Any, ClassVar

import numpy as np

from mjx_dex import demos as demo_store
from mjx_dex.agents.bc import BCConfig
from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.agents.residual_ppo import ResidualPPOConfig
from mjx_dex.config import check
from mjx_dex.experiments import collect_demos, report, runner
from mjx_dex.experiments.configs import Experiment, RunConfig

METHODS = ("bc", "residual_ppo", "ppo")
PAPER_SUCCESS = {"bc": 0.750, "residual_ppo": 0.895}
"""Grasp success under random target-pose perturbation in [li2025pirl] (PIRL = BC + residual PPO)."""


@dataclasses.dataclass(frozen=True)
class PirlExperiment:
    """BC, BC + residual PPO and PPO from scratch on ``space_grasp`` (module docstring)."""

    SET_BY_EXPERIMENT: ClassVar[dict[str, str]] = {
        "bc.demos_path": "BC learns from this experiment's own demonstrations, EXPERIMENT_DIR/demos/demos.npz; "
                         "to train BC on a file of yours: quickstart --task_name space_grasp --agent_name bc --agent.demos_path FILE",
        "demos.output_path": "the demonstrations are written to EXPERIMENT_DIR/demos/demos.npz",
        "residual_ppo.base_policy_dir": "residual PPO acts around this experiment's BC policy, EXPERIMENT_DIR/bc",
        **{f"{name}.num_iterations": "the iterations come from the budget: set --env_steps" for name in ("ppo", "residual_ppo")},
    }  # fmt: skip
    """Fields ``runs`` overwrites (``experiments.run`` refuses them on the command line)."""

    name: str
    task: Any
    demos: collect_demos.CollectDemosConfig
    bc: BCConfig
    residual_ppo: ResidualPPOConfig
    ppo: PPOConfig
    run: RunConfig
    env_steps: int = 20_000_000
    """Environment steps per seed of residual PPO and of PPO from scratch."""

    def __post_init__(self):
        check(self.env_steps >= 1, "env_steps", f"must be >= 1, got {self.env_steps}")
        check(self.demos.task_name == "space_grasp", "demos.task_name", f"must be 'space_grasp', got {self.demos.task_name!r}")
        check(self.demos.task.action_repeat == self.task.action_repeat, "demos.task.action_repeat",
              f"BC clones actions at the demonstrations' decision period: must equal task.action_repeat = "
              f"{self.task.action_repeat}, got {self.demos.task.action_repeat}")  # fmt: skip

    def smoke(self) -> "PirlExperiment":
        """Seconds on a CPU: short episodes for the learners, a few expert episodes, tiny agents."""
        task = dataclasses.replace(self.task, episode_length=10)
        return dataclasses.replace(
            self, task=task, demos=self.demos.smoke(), bc=self.bc.smoke(), residual_ppo=self.residual_ppo.smoke(),
            ppo=self.ppo.smoke(), env_steps=64, run=dataclasses.replace(self.run, eval_every=1, checkpoint_every=1, num_seeds=2, filmstrip=False),
        )  # fmt: skip

    def finished(self, experiment_dir: str) -> bool:
        """Whether every method's run holds its final evaluation in ``experiment_dir`` (``experiments.reproduce`` asks)."""
        return runner.all_finished([(os.path.join(experiment_dir, m), e) for m, e in self.runs(experiment_dir)])

    def runs(self, experiment_dir: str) -> list[tuple[str, Experiment]]:
        """(method, Experiment) in training order; the paths inside depend on ``experiment_dir``."""
        def budget(agent):
            return dataclasses.replace(agent, num_iterations=max(1, self.env_steps // agent.env_steps_per_iteration))

        bc = dataclasses.replace(self.bc, demos_path=os.path.join(experiment_dir, "demos", "demos.npz"))
        residual = budget(dataclasses.replace(self.residual_ppo, base_policy_dir=os.path.join(experiment_dir, "bc")))
        agents = {"bc": bc, "residual_ppo": residual, "ppo": budget(self.ppo)}
        return [
            (method, Experiment(name=f"{self.name}/{method}", task_name="space_grasp", task=self.task, agent_name=method,
                                agent=agents[method], run=self.run))  # fmt: skip
            for method in METHODS
        ]


def run(config: PirlExperiment, resume: str | None = None) -> str:
    """Collects the demonstrations, trains the methods in order (resuming unfinished ones), writes the report."""
    experiment_dir = runner.open_experiment_dir(config, resume)
    start = runner.clock()
    demos_path = os.path.join(experiment_dir, "demos", "demos.npz")
    if not os.path.exists(demos_path):
        data, summary = collect_demos.collect(config.demos)
        demo_store.save(demos_path, data)
        with open(os.path.join(experiment_dir, "demos", "summary.json"), "w") as f:
            json.dump(summary, f, indent=2)
    runs = [(os.path.join(experiment_dir, method), experiment) for method, experiment in config.runs(experiment_dir)]
    # residual PPO needs BC's finished policy: later methods wait for the next chunk
    runner.train_runs(runs, config.run.stop_after_s, start, each_needs_the_last=True)
    write_report(experiment_dir, config)
    return experiment_dir


def per_level_success(rows: list[dict], num_levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-seed success overall (seeds,) and per perturbation level (levels, seeds; nan where
    no episode drew the level) of a final evaluation."""
    overall = np.array([r["eval/success"] for r in sorted(rows, key=lambda r: r["seed"])])
    levels = [report.per_seed_rate(rows, f"eval/success/level_{k}", f"eval/perturbation/level_{k}") for k in range(num_levels)]
    return overall, np.array(levels)


def nan_mean(values: np.ndarray) -> float:
    """Mean of the finite values (seeds whose evaluation drew the level); nan if none."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else float("nan")


def write_report(experiment_dir: str, config: PirlExperiment) -> str:
    levels = config.task.perturbation_levels
    results, curves = {}, {}
    for method, experiment in config.runs(experiment_dir):
        run_dir = os.path.join(experiment_dir, method)
        rows = runner.final_rows(run_dir, experiment)
        if rows is not None:
            results[method] = per_level_success(rows, len(levels))
        if method != "bc" and os.path.exists(os.path.join(run_dir, "eval.csv")):
            curves[method] = report.read_csv(os.path.join(run_dir, "eval.csv"))
    task = config.task
    lines = [
        f"# {config.name}", "",
        f"space_grasp; tool position noise +-{task.position_noise_m} m per axis and orientation noise +-"
        f"{task.orientation_noise_rad} rad, scaled per episode by a level drawn from {list(levels)}; "
        f"{config.run.num_seeds} seeds per method (base seed {config.run.seed}); residual PPO and PPO "
        f"{config.env_steps} env steps per seed; BC {config.bc.num_iterations} epochs on the demonstrations. "
        "Final evaluation: each method's `num_eval_envs` episodes per seed with its deterministic policy. "
        "Success: mean over seeds ± 95% confidence interval (Student t).", "",
        f"Decisions: action_repeat {task.action_repeat} control steps of {task.ctrl_dt_s} s per action, for the learners "
        f"and the demonstrations (paper: 25, 1.25 s). Demonstrations: {collect_demos.noise_models(config.demos)}.", "",
    ]  # fmt: skip
    summary_path = os.path.join(experiment_dir, "demos", "summary.json")
    if os.path.exists(summary_path):
        with open(summary_path) as f:
            summary = json.load(f)
        lines += [f"Demonstrations: {summary['kept']} of {summary['episodes']} expert episodes kept (expert success "
                  f"{summary['expert_success']:.3f}, mean length {summary['mean_length']:.1f} steps).", ""]  # fmt: skip
    if not results:
        lines.append("No method has finished yet: no evaluation.")
    else:
        lines += ["| method | success | paper | " + " | ".join(f"level x{v:g}" for v in levels) + " |",
                  "| --- | --- | --- |" + " --- |" * len(levels)]  # fmt: skip
        for method, (overall, per_level) in results.items():
            cells = [report.format_mean_ci(*report.mean_and_ci95(overall)),
                     f"{PAPER_SUCCESS[method]:.3f}" if method in PAPER_SUCCESS else "-"]  # fmt: skip
            cells += ["-" if np.all(np.isnan(row)) else f"{nan_mean(row):.3f}" for row in per_level]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        if "bc" in results:
            seed = config.residual_ppo.base_policy_seed
            lines += ["", f"The residual runs' base is BC seed {seed}: success {results['bc'][0][seed]:.3f}."]
        if "bc" in results and "residual_ppo" in results:
            gain = results["residual_ppo"][0].mean() - results["bc"][0].mean()
            lines += [f"Residual PPO minus BC: {gain:+.3f} (paper: +0.145)."]
        lines.append("")
        report.plot_lines(
            {m: (list(levels), [nan_mean(r) for r in per_level]) for m, (_, per_level) in results.items()},
            os.path.join(experiment_dir, "success_vs_perturbation.png"), config.name, "perturbation level", "success",
        )  # fmt: skip
        lines += ["![success vs perturbation](success_vs_perturbation.png)", ""]
    if curves:
        metrics = [m for m in ("eval/success", "eval/episode/return", "eval/phase") if m in next(iter(curves.values()))[0]]
        report.plot_comparison(curves, metrics, os.path.join(experiment_dir, "training.png"), f"{config.name}: training")
        lines += ["![training curves](training.png)", ""]
    lines += report.filmstrip_lines(experiment_dir, {m: os.path.join(experiment_dir, m) for m, _ in config.runs(experiment_dir)})
    path = os.path.join(experiment_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path
