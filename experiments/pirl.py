"""[li2025pirl]: behaviour cloning vs BC + residual PPO (PIRL) vs PPO from scratch on ``space_grasp``.

A ``PirlExperiment`` runs, in ``EXPERIMENT_DIR``:

1. ``demos/``: ``demos.num_episodes`` episodes of the task's scripted expert
   (``experiments.collect_demos``) on the demonstration task ``demos.task``, the
   successful ones kept: the stand-in for the paper's teleoperated demonstrations;
2. ``bc/``: behaviour cloning on them (``mjx_dex.agents.bc``, the paper's 15-128-64
   MLP), ``run.num_seeds`` seeds;
3. ``residual_ppo/base_K/`` for each BC seed index K: PPO-GS, PPO learning a residual
   added to the frozen BC policy of ``bc`` seed K (``mjx_dex.agents.residual_ppo``), with
   the task's staged reward, ``env_steps``, seed ``run.seed + K`` (BC's K-th seed), so
   that each residual seed is paired with the base it corrects. The frozen base is a
   constant of the compiled program, hence one run (one compilation) per base;
4. ``ppo/``: PPO from scratch with the same budget and the paper's networks;
5. ``ppo_quickstart/``: PPO from scratch with the same budget at the best settings the
   project knows for ``space_grasp`` (the quickstart's), so that the table says what PPO
   can do on this task and not only what the paper's settings do.

Every method is trained and evaluated on ``task``, whose reset draws a perturbation
level per episode from ``task.perturbation_levels`` (multiples of the tool's position
and orientation noise), so each final evaluation (the agent's ``num_eval_envs``
episodes per seed, deterministic policy, ``eval.csv``) gives the success rate per
level (``eval/success/level_K`` over ``eval/perturbation/level_K``) without another
compiled program. ``report.md``: success per method overall and per level (mean over
seeds ± 95% CI) beside the paper's (PIRL 89.5%, BC 75.0%), the paired difference residual
PPO - BC per seed with its 95% paired-t CI beside the paper's +0.145, the
success-vs-perturbation plot and the training curves. ``--resume EXPERIMENT_DIR`` continues in chunks
(``run.stop_after_s``); a finished run directory counts without its checkpoints
(``runner.holds_final_evaluation``), so runs trained elsewhere merge by copying.

Reading of the paper: its demonstrations are teleoperated under nominal conditions
and its tests perturb the target pose at random; here the demonstrations come from
the perturbation levels of ``demos.task`` (default: the smallest) and the learners
train and are tested on all levels of ``task``.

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

METHODS = ("bc", "residual_ppo", "ppo", "ppo_quickstart")
"""In training order; residual_ppo is one run per BC seed (``PirlExperiment.runs``)."""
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
        "residual_ppo.base_policy_seed": "residual run base_K acts around BC seed K, one run per BC seed",
        **{f"{name}.num_iterations": "the iterations come from the budget: set --env_steps"
           for name in ("ppo", "residual_ppo", "ppo_quickstart")},
    }  # fmt: skip
    """Fields ``runs`` overwrites (``experiments.run`` refuses them on the command line)."""

    name: str
    task: Any
    demos: collect_demos.CollectDemosConfig
    bc: BCConfig
    residual_ppo: ResidualPPOConfig
    ppo: PPOConfig
    """PPO from scratch with the paper's networks (Table 2)."""
    ppo_quickstart: PPOConfig
    """PPO from scratch at the quickstart's settings (module docstring)."""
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
        """Seconds on a CPU: short episodes for the learners, a few expert episodes, tiny agents,
        one seed (so one residual run; each further BC seed would compile another residual
        program), and ``ppo_quickstart`` at ``ppo``'s smoke size (the same compiled trainer)."""
        task = dataclasses.replace(self.task, episode_length=10)
        return dataclasses.replace(
            self, task=task, demos=self.demos.smoke(), bc=self.bc.smoke(), residual_ppo=self.residual_ppo.smoke(),
            ppo=self.ppo.smoke(), ppo_quickstart=self.ppo.smoke(), env_steps=64, run=dataclasses.replace(self.run, eval_every=1, checkpoint_every=1, num_seeds=1, filmstrip=False),
        )  # fmt: skip

    def finished(self, experiment_dir: str) -> bool:
        """Whether every method's run holds its final evaluation in ``experiment_dir`` (``experiments.reproduce`` asks)."""
        return runner.all_finished([(os.path.join(experiment_dir, m), e) for m, e in self.runs(experiment_dir)])

    def runs(self, experiment_dir: str) -> list[tuple[str, Experiment]]:
        """(run name, Experiment) in training order (``METHODS``; ``residual_ppo/base_K`` for each
        BC seed index K, seed ``run.seed + K``, one seed); the paths inside depend on ``experiment_dir``."""
        def budget(agent):
            return dataclasses.replace(agent, num_iterations=max(1, self.env_steps // agent.env_steps_per_iteration))

        def experiment(run_name, agent_name, agent, run):
            return run_name, Experiment(name=f"{self.name}/{run_name}", task_name="space_grasp", task=self.task,
                                        agent_name=agent_name, agent=agent, run=run)  # fmt: skip

        bc = dataclasses.replace(self.bc, demos_path=os.path.join(experiment_dir, "demos", "demos.npz"))
        residual = budget(dataclasses.replace(self.residual_ppo, base_policy_dir=os.path.join(experiment_dir, "bc")))
        residual_runs = [
            experiment(f"residual_ppo/base_{k}", "residual_ppo", dataclasses.replace(residual, base_policy_seed=k),
                       dataclasses.replace(self.run, seed=self.run.seed + k, num_seeds=1))  # fmt: skip
            for k in range(self.run.num_seeds)
        ]
        return [experiment("bc", "bc", bc, self.run), *residual_runs, experiment("ppo", "ppo", budget(self.ppo), self.run),
                experiment("ppo_quickstart", "ppo", budget(self.ppo_quickstart), self.run)]  # fmt: skip


def method_of(run_name: str) -> str:
    """The method (``METHODS``) a run of ``PirlExperiment.runs`` belongs to."""
    return run_name.split("/")[0]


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


def method_rows(experiment_dir: str, config: PirlExperiment) -> dict[str, list[dict]]:
    """Each method's final evaluation rows, its runs pooled (residual_ppo's one run per base),
    for the methods whose every run has finished."""
    pooled, unfinished = {}, set()
    for run_name, experiment in config.runs(experiment_dir):
        rows = runner.final_rows(os.path.join(experiment_dir, run_name), experiment)
        if rows is None:
            unfinished.add(method_of(run_name))
        else:
            pooled.setdefault(method_of(run_name), []).extend(rows)
    return {method: rows for method, rows in pooled.items() if method not in unfinished}


def success_by_seed(rows: list[dict]) -> dict[int, float]:
    """``eval/success`` of final evaluation rows by their seed (BC seed K and the residual run
    around it share seed run.seed + K, so these pair)."""
    return {int(r["seed"]): r["eval/success"] for r in rows}


def networks(agent: PPOConfig) -> str:
    """A PPO config's settings as the report names them: policy sizes, activation, learning rate, batch shape."""
    return (f"{'x'.join(map(str, agent.policy_hidden_sizes))} {agent.activation}, lr {agent.learning_rate:g}, "
            f"{agent.num_envs} envs x {agent.unroll_length}")  # fmt: skip


def write_report(experiment_dir: str, config: PirlExperiment) -> str:
    levels = config.task.perturbation_levels
    finals = method_rows(experiment_dir, config)
    results = {method: per_level_success(rows, len(levels)) for method, rows in finals.items()}
    curves = {}
    for run_name, _ in config.runs(experiment_dir):
        path = os.path.join(experiment_dir, run_name, "eval.csv")
        if method_of(run_name) != "bc" and os.path.exists(path):
            curves.setdefault(method_of(run_name), []).extend(report.read_csv(path))
    task, ppo, quick = config.task, config.ppo, config.ppo_quickstart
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
        "residual_ppo: one run per BC seed, each acting around its own base (seed K's residual corrects BC seed K). "
        f"ppo: the paper's networks ({networks(ppo)}); ppo_quickstart: the quickstart's settings, the best the project "
        f"knows for this task ({networks(quick)}); both from scratch with the same budget.", "",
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
        if "bc" in finals and "residual_ppo" in finals:
            paired = report.paired_difference(success_by_seed(finals["residual_ppo"]), success_by_seed(finals["bc"]))
            per_seed = ", ".join(f"seed {s}: {d:+.3f}" for s, d in zip(paired["seeds"], paired["differences"]))
            interval = (f"{paired['mean']:+.3f} [{paired['mean'] - paired['ci']:+.3f}, {paired['mean'] + paired['ci']:+.3f}]"
                        if np.isfinite(paired["ci"]) else f"{paired['mean']:+.3f} (one pair: no interval)")  # fmt: skip
            lines += ["", f"Residual PPO minus its own BC base, paired by seed ({per_seed}): {interval} "
                      f"(mean [95% paired-t interval]; paper: +0.145, BC 0.750 to PIRL 0.895)."]  # fmt: skip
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
    lines += report.filmstrip_lines(experiment_dir, {name: os.path.join(experiment_dir, name) for name, _ in config.runs(experiment_dir)})
    path = os.path.join(experiment_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path
