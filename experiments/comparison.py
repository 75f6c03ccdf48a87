"""Agent comparisons of [tams2018inhand]: the same PPO budget for several PPO variants on several tasks.

A ``ComparisonExperiment`` expands into one ``Experiment`` per (task, variant), each
training ``run.num_seeds`` seeds in one process (vmap over the key) and written to
``COMPARISON_DIR/TASK/AGENT``. ``--resume COMPARISON_DIR`` continues every unfinished
run and skips finished ones, so a long comparison runs in chunks (``run.stop_after_s``).
The report draws, per task, the evaluation curves of each agent (mean and 95%
confidence interval over seeds) and a final table.
"""

import dataclasses
import os
import time
from typing import ClassVar

from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.config import check
from mjx_dex.experiments import configs, report, runner
from mjx_dex.experiments.configs import Experiment, RunConfig
from mjx_dex.tasks import default_config, list_tasks

AGENT_VARIANTS = ("ppo", "single_composite", "multi_critic")


def agent_variant(config: PPOConfig, variant: str, coefficients: tuple[float, float, float]) -> PPOConfig:
    """The [tams2018inhand] comparison's agents, identical but for their rewards and critics.

    ``ppo``: one critic on the task reward. ``single_composite``: one critic on
    b1 r_ext + b2 r_hand + b3 r_unc. ``multi_critic``: heads V_ext, V_hand, V_unc on
    their own rewards, each on its own network, advantages standardised per head and
    combined with (b1, b2, b3) (eq. 5). Both curious arms divide r_ext and r_hand by the
    running std of their own returns (``agents.reward_scale``; r_unc is so normalised
    by the curiosity), so beta sets each stream's weight in both, and both treat unc as
    episodic (the single critic's composite return has to be), so they differ only in
    the critic.
    """
    check(variant in AGENT_VARIANTS, "agents", f"{variant!r} is not one of {list(AGENT_VARIANTS)}")
    if variant == "ppo":
        return dataclasses.replace(config, reward_components=("reward",), reward_coefficients=(1.0,), multi_critic=False,
                                   component_discounts=(), component_episodic=())  # fmt: skip
    return dataclasses.replace(
        config,
        reward_components=("ext", "hand", "unc"),
        reward_coefficients=tuple(coefficients),
        multi_critic=variant == "multi_critic",
        component_episodic=(True, True, True),
        normalize_reward_components=True,
    )


@dataclasses.dataclass(frozen=True)
class ComparisonExperiment:
    """Agents of ``agent_variant`` compared on ``tasks`` with one PPO budget."""

    SET_BY_EXPERIMENT: ClassVar[dict[str, str]] = {
        **{f"agent.{name}": "each arm sets its own rewards and critics (comparison.agent_variant); beta is --coefficients"
           for name in ("reward_components", "reward_coefficients", "multi_critic", "component_discounts",
                        "component_episodic", "normalize_reward_components")},
    }  # fmt: skip
    """Fields ``agent_variant`` overwrites (``experiments.run`` refuses them on the command line)."""

    name: str
    tasks: tuple[str, ...]
    agents: tuple[str, ...]
    """Names of ``AGENT_VARIANTS``."""
    agent: PPOConfig
    """The PPO config every variant starts from."""
    run: RunConfig
    coefficients: tuple[float, float, float] = (1.0, 0.05, 0.1)
    """(b1, b2, b3) of tams2018inhand eq. (5) for r_ext, r_hand, r_unc."""
    task_variant: str = "rotate_z"
    episode_length: int = 100
    metrics: tuple[str, ...] = ("eval/episode/return/ext", "eval/episode/return/hand", "eval/success")
    """Evaluation metrics drawn and tabulated."""
    runs_only: tuple[str, ...] = ()
    """``TASK/AGENT`` names of the runs to train, in ``runs()`` order; empty: every task x agent."""

    def __post_init__(self):
        for task in self.tasks:
            check(task in list_tasks(), "tasks", f"unknown task {task!r}; known: {list_tasks()}")
        check(len(self.tasks) >= 1 and len(self.agents) >= 1, "agents", "needs at least one task and one agent")
        for agent in self.agents:
            check(agent in AGENT_VARIANTS, "agents", f"{agent!r} is not one of {list(AGENT_VARIANTS)}")
        every = [f"{task}/{agent}" for task in self.tasks for agent in self.agents]
        for name in self.runs_only:
            check(name in every, "runs_only", f"{name!r} is not one of {every}")

    def smoke(self) -> "ComparisonExperiment":
        """The smoke size (``configs.smoke_sections``) training the fewest runs that exercise
        every path: each agent on the first task, the first agent (the one with the most
        heads by default, multi_critic) on the others."""
        runs_only = (*(f"{self.tasks[0]}/{a}" for a in self.agents), *(f"{t}/{self.agents[0]}" for t in self.tasks[1:]))
        return dataclasses.replace(configs.smoke_sections(self), runs_only=runs_only)

    def runs(self) -> list[Experiment]:
        """One Experiment per (task, agent) (those of ``runs_only`` where it is set); ppo's task
        reward weights hand by b2 as well."""
        experiments = []
        for task_name in self.tasks:
            task = default_config(
                task_name, variant=self.task_variant, hand_weight=self.coefficients[1], episode_length=self.episode_length
            )
            for agent in self.agents:
                if self.runs_only and f"{task_name}/{agent}" not in self.runs_only:
                    continue
                experiments.append(
                    Experiment(
                        name=f"{self.name}/{task_name}/{agent}",
                        task_name=task_name,
                        task=task,
                        agent_name="ppo",
                        agent=agent_variant(self.agent, agent, self.coefficients),
                        run=self.run,
                    )
                )
        return experiments


def run(config: ComparisonExperiment, resume: str | None = None) -> str:
    """Trains every (task, agent) run, resuming unfinished ones; returns the comparison directory."""
    comparison_dir = runner.open_experiment_dir(config, resume)
    start = time.perf_counter()
    for experiment in config.runs():
        run_dir = os.path.join(comparison_dir, experiment.task_name, experiment.name.rsplit("/", 1)[-1])
        remaining = config.run.stop_after_s - (time.perf_counter() - start)
        if config.run.stop_after_s > 0 and remaining <= 0:
            break
        runner.train_unless_complete(experiment, run_dir, remaining if config.run.stop_after_s > 0 else 0.0)
    write_report(comparison_dir, config)
    return comparison_dir


def write_report(comparison_dir: str, config: ComparisonExperiment) -> str:
    lines = [
        f"# {config.name}",
        "",
        f"Agents {', '.join(config.agents)} on {', '.join(config.tasks)} ({config.task_variant}); "
        f"beta = {config.coefficients} for (r_ext, r_hand, r_unc); {config.run.num_seeds} seeds each "
        f"(base seed {config.run.seed}), {config.agent.num_envs} envs x {config.agent.unroll_length} steps x "
        f"{config.agent.num_iterations} iterations per seed.",
        "Values: deterministic-policy evaluation, mean over seeds ± 95% confidence interval (Student t).",
        "Reading of eq. (5) (docs/agents/ppo.md): single_composite and multi_critic learn from the same rewards, r_ext and "
        "r_hand divided by the running std of their own returns and r_unc by the curiosity's, all three episodic; they "
        "differ only in the critic (one value of sum_h beta_h r_h, or one separately trained value network per stream "
        "with each head's advantage standardised before the beta combination); `train/advantage_share/HEAD` in train.csv "
        "is each head's share of the combined advantage's variance.",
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
        lines += report.filmstrip_lines(comparison_dir, {f"{task_name} {a}": os.path.join(comparison_dir, task_name, a) for a in curves})
    path = os.path.join(comparison_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path
