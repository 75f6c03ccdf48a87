"""Agent comparisons of [tams2018inhand]: the same PPO budget for several PPO variants on several tasks.

A ``ComparisonExperiment`` expands into runs of (task, agent, seed batch): the arms train
``seeds`` seeds each (``ppo_seeds`` for the ``ppo`` reference arm), ``run.num_seeds`` of them
together in one run (vmapped) from seed ``run.seed`` on, each batch in
``COMPARISON_DIR/TASK/AGENT/seeds_FIRST-LAST``. A batch is one finished run that fits one GPU
call, so a comparison too long for one machine is trained in calls that each end with
finished runs (``experiments.reproduce --pack``); ``--resume COMPARISON_DIR`` (or reproduce's
``--merge``) skips the finished ones. Seed s has the same initial key and the same
evaluation episodes in every arm and batch (``runner.seed_keys``, ``runner.eval_keys``), so
seed s of one arm pairs with seed s of another.

The report pools every batch of an arm, draws per task the evaluation curves of each
agent (mean and 95% confidence interval over seeds) with respect to r_ext and r_hand (the
seed's plotted quantities) and success, and gives, over the seeds both arms finished, the
paired difference multi_critic - single_composite (mean, 95% paired-t interval, per-seed
values) of: the area under the evaluation-return curve with respect to r_ext and to r_hand
over the budget (divided by the budget: the curve's mean height), and the mean success of
the last 3 evaluations.
"""

import dataclasses
import glob
import json
import os
from typing import ClassVar

import numpy as np

from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.config import check
from mjx_dex.experiments import configs, report, runner
from mjx_dex.experiments.configs import Experiment, RunConfig
from mjx_dex.tasks import default_config, list_tasks

AGENT_VARIANTS = ("ppo", "single_composite", "multi_critic")


PAIRED = ("multi_critic", "single_composite")
"""The comparison the report tests: the first minus the second, seed by seed."""
LAST_EVALUATIONS = 3
"""Success is compared as the mean of this many last evaluations of each seed."""


def agent_variant(config: PPOConfig, variant: str, coefficients: tuple[float, float, float]) -> PPOConfig:
    """The [tams2018inhand] comparison's agents, identical but for their rewards and critics.

    ``ppo``: one critic on the task reward (r_ext + b2 r_hand, no curiosity; a reference
    arm). ``single_composite``: one critic on b1 r_ext + b2 r_hand + b3 r_unc.
    ``multi_critic``: heads V_ext, V_hand, V_unc on their own rewards, each on its own
    network, the advantage sum_h b_h A_h (eq. 5, linear: no per-head standardisation).
    Both curious arms divide r_ext and r_hand by the running std of their own returns
    (``agents.reward_scale``; r_unc is so normalised by the curiosity), with the same
    forgetting (``reward_statistics_decay`` of ``config``), and treat every stream as
    episodic (the single critic's composite return has to be), so they see the same
    rewards with the same weights b_c / sigma_c: with sum_h b_h V_h equal to the single
    critic's value their advantages are equal, and they differ only in the critic.
    """
    check(variant in AGENT_VARIANTS, "agents", f"{variant!r} is not one of {list(AGENT_VARIANTS)}")
    if variant == "ppo":
        return dataclasses.replace(config, reward_components=("reward",), reward_coefficients=(1.0,), multi_critic=False,
                                   component_discounts=(), component_episodic=(), normalize_head_advantages=False)  # fmt: skip
    return dataclasses.replace(
        config,
        reward_components=("ext", "hand", "unc"),
        reward_coefficients=tuple(coefficients),
        multi_critic=variant == "multi_critic",
        component_discounts=(),
        component_episodic=(True, True, True),
        normalize_reward_components=True,
        normalize_head_advantages=False,
    )


@dataclasses.dataclass(frozen=True)
class ComparisonExperiment:
    """Agents of ``agent_variant`` compared on ``tasks`` with one PPO budget, seeds in batches (module docstring)."""

    SET_BY_EXPERIMENT: ClassVar[dict[str, str]] = {
        **{f"agent.{name}": "each arm sets its own rewards and critics (comparison.agent_variant); beta is --coefficients"
           for name in ("reward_components", "reward_coefficients", "multi_critic", "component_discounts",
                        "component_episodic", "normalize_reward_components", "normalize_head_advantages")},
    }  # fmt: skip
    """Fields ``agent_variant`` overwrites (``experiments.run`` refuses them on the command line)."""

    name: str
    tasks: tuple[str, ...]
    agents: tuple[str, ...]
    """Names of ``AGENT_VARIANTS``."""
    agent: PPOConfig
    """The PPO config every variant starts from."""
    run: RunConfig
    """``run.seed``: the first seed; ``run.num_seeds``: seeds trained together in one run (a batch)."""
    coefficients: tuple[float, float, float] = (1.0, 0.05, 0.1)
    """(b1, b2, b3) of tams2018inhand eq. (5) for r_ext, r_hand, r_unc."""
    seeds: int = 6
    """Seeds of every arm but ``ppo`` (paired across arms: the same seeds)."""
    ppo_seeds: int = 3
    """Seeds of the ``ppo`` reference arm (the first ones of ``seeds``' range)."""
    task_variant: str = "rotate_z"
    episode_length: int = 100
    metrics: tuple[str, ...] = ("eval/episode/return/ext", "eval/episode/return/hand", "eval/success")
    """Evaluation metrics drawn and tabulated."""
    runs_only: tuple[str, ...] = ()
    """``TASK/AGENT`` (every batch) or ``TASK/AGENT/seeds_FIRST-LAST`` names of the runs to
    train, in ``runs()`` order; empty: all."""

    def __post_init__(self):
        for task in self.tasks:
            check(task in list_tasks(), "tasks", f"unknown task {task!r}; known: {list_tasks()}")
        check(len(self.tasks) >= 1 and len(self.agents) >= 1, "agents", "needs at least one task and one agent")
        for agent in self.agents:
            check(agent in AGENT_VARIANTS, "agents", f"{agent!r} is not one of {list(AGENT_VARIANTS)}")
        for name in ("seeds", "ppo_seeds"):
            check(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)}")
        check(self.run.seed >= 0, "run.seed", f"must be >= 0 (batches are named seeds_FIRST-LAST), got {self.run.seed}")
        known = {f"{task}/{agent}" for task in self.tasks for agent in self.agents} | set(self.run_names(every=True))
        for name in self.runs_only:
            check(name in known, "runs_only", f"{name!r} is not one of {sorted(known)}")

    def arm_seeds(self, agent: str) -> int:
        return self.ppo_seeds if agent == "ppo" else self.seeds

    def batches(self, agent: str) -> list[tuple[int, int]]:
        """(first seed, number of seeds) of each run of ``agent``."""
        first, end = self.run.seed, self.run.seed + self.arm_seeds(agent)
        return [(s, min(self.run.num_seeds, end - s)) for s in range(first, end, self.run.num_seeds)]

    def run_names(self, every: bool = False) -> list[str]:
        """``TASK/AGENT/seeds_FIRST-LAST`` of every run (those of ``runs_only`` unless ``every``), in
        training order: the compared arms batch by batch, in each every task, in each every
        agent, so that each call's finished runs add paired seeds to every task; then the
        ``ppo`` reference arm's batches."""
        names = []
        for reference in (False, True):
            agents = [a for a in self.agents if (a == "ppo") == reference]
            for batch in range(max((len(self.batches(a)) for a in agents), default=0)):
                for task in self.tasks:
                    for agent in agents:
                        if batch < len(self.batches(agent)):
                            first, count = self.batches(agent)[batch]
                            name = f"{task}/{agent}/seeds_{first}-{first + count - 1}"
                            if every or not self.runs_only or name in self.runs_only or name.rsplit("/", 1)[0] in self.runs_only:
                                names.append(name)
        return names

    def smoke(self) -> "ComparisonExperiment":
        """The smoke size (``configs.smoke_sections``) training the fewest runs that exercise
        every path: one batch of ``run.num_seeds`` seeds, each agent on the first task, the
        first agent (the one with the most heads by default, multi_critic) on the others."""
        small = configs.smoke_sections(self)
        runs_only = (*(f"{self.tasks[0]}/{a}" for a in self.agents), *(f"{t}/{self.agents[0]}" for t in self.tasks[1:]))
        return dataclasses.replace(small, seeds=small.run.num_seeds, ppo_seeds=small.run.num_seeds, runs_only=runs_only)

    def finished(self, comparison_dir: str) -> bool:
        """Whether every run of ``runs()`` holds its final evaluation in ``comparison_dir``."""
        return runner.all_finished([(run_dir_of(comparison_dir, e), e) for e in self.runs()])

    def runs(self, every: bool = False) -> list[Experiment]:
        """One Experiment per name of ``run_names(every)``; ppo's task reward weights hand by b2 as well."""
        experiments = []
        for name in self.run_names(every):
            task_name, agent, batch = name.split("/")
            first, last = (int(s) for s in batch.removeprefix("seeds_").split("-"))
            task = default_config(
                task_name, variant=self.task_variant, hand_weight=self.coefficients[1], episode_length=self.episode_length
            )
            experiments.append(
                Experiment(
                    name=f"{self.name}/{name}",
                    task_name=task_name,
                    task=task,
                    agent_name="ppo",
                    agent=agent_variant(self.agent, agent, self.coefficients),
                    run=dataclasses.replace(self.run, seed=first, num_seeds=last - first + 1),
                )
            )
        return experiments


def run_dir_of(comparison_dir: str, experiment: Experiment) -> str:
    return os.path.join(comparison_dir, experiment.name.split("/", 1)[1])


def run(config: ComparisonExperiment, resume: str | None = None) -> str:
    """Trains every run in order, skipping finished ones and resuming unfinished ones; returns
    the comparison directory. With ``run.stop_after_s`` no run starts after it, nor one that
    the time left cannot fit as it fitted the longest run this call trained (a run cut by
    the deadline is lost where checkpoints do not travel)."""
    comparison_dir = runner.open_experiment_dir(config, resume)
    runs = [(run_dir_of(comparison_dir, e), e) for e in config.runs()]
    runner.train_runs(runs, config.run.stop_after_s, runner.clock(), fit_runs=True)
    write_report(comparison_dir, config)
    return comparison_dir


def pooled_rows(comparison_dir: str, config: "ComparisonExperiment", task_name: str, agent: str) -> tuple[list[dict], list[str]]:
    """The ``eval.csv`` rows of every batch of one arm that ``config`` trains (each row's ``seed``
    the seed itself), and the arm's other directories with an ``eval.csv``, left out: a batch
    of another configuration (its ``config.json`` is not the same training) or of another
    batching."""
    rows, used = [], set()
    for experiment in config.runs(every=True):
        if not experiment.name.startswith(f"{config.name}/{task_name}/{agent}/"):
            continue
        run_dir = run_dir_of(comparison_dir, experiment)
        config_path, eval_path = os.path.join(run_dir, "config.json"), os.path.join(run_dir, "eval.csv")
        if os.path.exists(config_path) and os.path.exists(eval_path):
            with open(config_path) as f:
                if runner.same_training(json.load(f), experiment):
                    rows += report.read_csv(eval_path)
                    used.add(os.path.abspath(run_dir))
    others = sorted(os.path.relpath(os.path.dirname(p), comparison_dir)
                    for p in glob.glob(os.path.join(comparison_dir, task_name, agent, "**", "eval.csv"), recursive=True)
                    if os.path.abspath(os.path.dirname(p)) not in used)  # fmt: skip
    return rows, others


def finished_seeds(rows: list[dict], last_iteration: int) -> list[dict]:
    """The rows of the seeds whose evaluations reach ``last_iteration`` (a seed cut short by a
    deadline covers a shorter budget and is left out of the comparison)."""
    done = {int(r["seed"]) for r in rows if int(r["iteration"]) == last_iteration}
    return [r for r in rows if int(r["seed"]) in done]


def curve_area_per_seed(rows: list[dict], metric: str) -> dict[int, float]:
    """Per seed, the area under ``metric`` against env steps (trapezoids over its evaluations)
    divided by the env steps it spans: the curve's mean height over the budget."""
    areas = {}
    for seed in sorted({int(r["seed"]) for r in rows}):
        points = sorted((r["env_steps"], r[metric]) for r in rows if int(r["seed"]) == seed)
        steps, values = np.array(points).T
        areas[seed] = float(np.trapezoid(values, steps) / (steps[-1] - steps[0])) if steps[-1] > steps[0] else float(values[0])
    return areas


def last_evaluations_per_seed(rows: list[dict], metric: str, count: int = LAST_EVALUATIONS) -> dict[int, float]:
    """Per seed, the mean of ``metric`` over its last ``count`` evaluations."""
    means = {}
    for seed in sorted({int(r["seed"]) for r in rows}):
        points = sorted((r["iteration"], r[metric]) for r in rows if int(r["seed"]) == seed)
        means[seed] = float(np.mean([v for _, v in points[-count:]]))
    return means


def write_report(comparison_dir: str, config: ComparisonExperiment) -> str:
    agent = config.agent
    lines = [
        f"# {config.name}",
        "",
        f"Agents {', '.join(config.agents)} on {', '.join(config.tasks)} ({config.task_variant}); "
        f"beta = {config.coefficients} for (r_ext, r_hand, r_unc); {config.seeds} seeds per arm "
        f"({config.ppo_seeds} for ppo) from seed {config.run.seed}, {config.run.num_seeds} a run; "
        f"{agent.num_envs} envs x {agent.unroll_length} steps x {agent.num_iterations} iterations = "
        f"{agent.env_steps_per_iteration * agent.num_iterations:,} env steps per seed.",
        "Values: deterministic-policy evaluation, mean over seeds ± 95% confidence interval (Student t).",
        "Reading of eq. (5) (docs/agents/ppo.md): single_composite and multi_critic learn from the same rewards, r_ext and "
        "r_hand divided by the running std of their own returns and r_unc by the curiosity's (statistics decay "
        f"{agent.reward_statistics_decay} per iteration), all three episodic; they differ only in the critic (one value "
        "of sum_h beta_h r_h, or one separately trained value network per stream, the advantage sum_h beta_h A_h); "
        "`train/advantage_share/HEAD` in train.csv is each head's share of the combined advantage's variance.",
        "",
    ]
    for task_name in config.tasks:
        pooled = {a: pooled_rows(comparison_dir, config, task_name, a) for a in config.agents}
        curves = {a: rows for a, (rows, _) in pooled.items() if rows}
        left_out = [d for _, others in pooled.values() for d in others]
        if not curves:
            continue
        plot_path = os.path.join(comparison_dir, f"{task_name}.png")
        report.plot_comparison(curves, list(config.metrics), plot_path, f"{config.name}: {task_name}")
        lines += [f"## {task_name}", "", f"![{task_name}]({task_name}.png)", ""]
        lines.append("| agent | seeds (finished) | env steps per seed | " + " | ".join(m.removeprefix("eval/") for m in config.metrics) + " |")
        lines.append("| --- | --- | --- |" + " --- |" * len(config.metrics))
        finished = {}
        for name, rows in curves.items():
            finished[name] = finished_seeds(rows, agent.num_iterations)
            shown = finished[name] or rows
            seeds = sorted({int(r["seed"]) for r in finished[name]})
            cells = []
            for metric in config.metrics:
                steps, mean, ci = report.by_iteration(shown, metric)
                cells.append(report.format_mean_ci(mean[-1], ci[-1]))
            lines.append(f"| {name} | {', '.join(map(str, seeds)) or 'none'} | {int(steps[-1])} | " + " | ".join(cells) + " |")
        lines.append("")
        if left_out:
            lines += ["Left out (another configuration or batching than this comparison's): " + ", ".join(left_out), ""]
        lines += paired_lines(finished, config)
    path = os.path.join(comparison_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path


def paired_lines(finished: dict[str, list[dict]], config: ComparisonExperiment) -> list[str]:
    """The paired differences of ``PAIRED`` over the seeds both finished, and the verdict."""
    first, second = PAIRED
    if not (finished.get(first) and finished.get(second)):
        return []
    measures = {
        "area under the return curve w.r.t. r_ext / budget": lambda rows: curve_area_per_seed(rows, "eval/episode/return/ext"),
        "area under the return curve w.r.t. r_hand / budget": lambda rows: curve_area_per_seed(rows, "eval/episode/return/hand"),
        f"success, mean of the last {LAST_EVALUATIONS} evaluations": lambda rows: last_evaluations_per_seed(rows, "eval/success"),
    }
    lines = [f"Paired by seed, {first} - {second} (seeds both finished; mean, 95% paired-t interval):", "",
             "| measure | seeds | per-seed differences | mean difference [95% CI] | verdict |", "| --- | --- | --- | --- | --- |"]  # fmt: skip
    for measure, per_seed in measures.items():
        a, b = per_seed(finished[first]), per_seed(finished[second])
        paired = report.paired_difference(a, b)
        if not paired["seeds"]:
            continue
        low, high = paired["mean"] - paired["ci"], paired["mean"] + paired["ci"]
        if not np.isfinite(paired["ci"]):
            verdict = "one pair: no interval"
        elif low > 0:
            verdict = f"{first} higher"
        elif high < 0:
            verdict = f"{second} higher"
        else:
            verdict = f"no difference resolved with {len(paired['seeds'])} pairs (the interval holds 0)"
        interval = f"{paired['mean']:+.3f} [{low:+.3f}, {high:+.3f}]" if np.isfinite(paired["ci"]) else f"{paired['mean']:+.3f}"
        differences = ", ".join(f"{s}: {d:+.3f}" for s, d in zip(paired["seeds"], paired["differences"]))
        lines.append(f"| {measure} | {len(paired['seeds'])} | {differences} | {interval} | {verdict} |")
    return lines + [""]
