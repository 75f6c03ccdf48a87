"""Agent comparisons: the same PPO budget for several agents on several tasks.

A ``ComparisonExperiment`` expands into one ``PPOExperiment`` per (task, agent), each
training ``run.num_seeds`` seeds in one process (vmap over the key) and written to
``COMPARISON_DIR/TASK/AGENT``. ``--resume COMPARISON_DIR`` continues every unfinished
run and skips finished ones, so a long comparison runs in chunks (``run.stop_after_s``).
The report draws, per task, the evaluation curves of each agent (mean and 95%
confidence interval over seeds) and a final table.
"""

import dataclasses
import os
import time

from mjx_dex.agents.ppo import PPOConfig, agent_variant
from mjx_dex.config import check
from mjx_dex.experiments import ppo_runner, report
from mjx_dex.experiments.configs import PPOExperiment, RunConfig
from mjx_dex.tasks import default_config, list_tasks


@dataclasses.dataclass(frozen=True)
class ComparisonExperiment:
    """Agents of ``agent_variant`` compared on ``tasks`` with one PPO budget."""

    name: str
    tasks: tuple[str, ...]
    agents: tuple[str, ...]
    ppo: PPOConfig
    run: RunConfig
    coefficients: tuple[float, float, float] = (1.0, 0.05, 0.1)
    """(b1, b2, b3) of seed 000 eq. (5) for r_ext, r_hand, r_unc."""
    task_variant: str = "rotate_z"
    episode_length: int = 100
    metrics: tuple[str, ...] = ("eval/episode/return/ext", "eval/episode/return/hand", "eval/success")
    """Evaluation metrics drawn and tabulated."""

    def __post_init__(self):
        for task in self.tasks:
            check(task in list_tasks(), "tasks", f"unknown task {task!r}; known: {list_tasks()}")
        check(len(self.tasks) >= 1 and len(self.agents) >= 1, "agents", "needs at least one task and one agent")

    def runs(self) -> list[PPOExperiment]:
        """One PPOExperiment per (task, agent); ppo's task reward weights hand by b2 as well."""
        experiments = []
        for task_name in self.tasks:
            task = default_config(
                task_name, variant=self.task_variant, hand_weight=self.coefficients[1], episode_length=self.episode_length
            )
            for agent in self.agents:
                experiments.append(
                    PPOExperiment(
                        name=f"{self.name}/{task_name}/{agent}",
                        task_name=task_name,
                        task=task,
                        ppo=agent_variant(self.ppo, agent, self.coefficients),
                        run=self.run,
                    )
                )
        return experiments


def run(config: ComparisonExperiment, resume: str | None = None) -> str:
    """Trains every (task, agent) run, resuming unfinished ones; returns the comparison directory."""
    comparison_dir = ppo_runner.open_experiment_dir(config, resume)
    start = time.perf_counter()
    for experiment in config.runs():
        run_dir = os.path.join(comparison_dir, experiment.task_name, experiment.name.rsplit("/", 1)[-1])
        remaining = config.run.stop_after_s - (time.perf_counter() - start)
        if config.run.stop_after_s > 0 and remaining <= 0:
            break
        ppo_runner.train_unless_complete(experiment, run_dir, remaining if config.run.stop_after_s > 0 else 0.0)
    write_report(comparison_dir, config)
    return comparison_dir


def write_report(comparison_dir: str, config: ComparisonExperiment) -> str:
    lines = [
        f"# {config.name}",
        "",
        f"Agents {', '.join(config.agents)} on {', '.join(config.tasks)} ({config.task_variant}); "
        f"beta = {config.coefficients} for (r_ext, r_hand, r_unc); {config.run.num_seeds} seeds each "
        f"(base seed {config.run.seed}), {config.ppo.num_envs} envs x {config.ppo.unroll_length} steps x "
        f"{config.ppo.num_iterations} iterations per seed.",
        "Values: deterministic-policy evaluation, mean over seeds ± 95% confidence interval (Student t).",
        "",
    ]
    for task_name in config.tasks:
        curves = {}
        for agent in config.agents:
            path = os.path.join(comparison_dir, task_name, agent, "eval.csv")
            if os.path.exists(path):
                curves[agent] = report.read_csv(path)
        if not curves:
            continue
        plot_path = os.path.join(comparison_dir, f"{task_name}.png")
        report.plot_comparison(curves, list(config.metrics), plot_path, f"{config.name}: {task_name}")
        lines += [f"## {task_name}", "", f"![{task_name}]({task_name}.png)", ""]
        lines.append("| agent | env steps per seed | " + " | ".join(m.removeprefix("eval/") for m in config.metrics) + " |")
        lines.append("| --- | --- |" + " --- |" * len(config.metrics))
        for agent, rows in curves.items():
            cells = []
            for metric in config.metrics:
                steps, mean, ci = report.by_iteration(rows, metric)
                cells.append(report.format_mean_ci(mean[-1], ci[-1]))
            lines.append(f"| {agent} | {int(steps[-1])} | " + " | ".join(cells) + " |")
        lines.append("")
    path = os.path.join(comparison_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path
