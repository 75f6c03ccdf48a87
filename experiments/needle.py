"""[surgical2024handover]: dense vs sparse vs dense-then-sparse reward for PPO on ``needle_lift``, then PPO on ``needle_handover``.

A ``NeedleExperiment`` runs, in ``EXPERIMENT_DIR``:

1. ``lift_dense/``, ``lift_sparse/``, ``lift_dense_then_sparse/``: PPO on ``lift_task`` with
   each reward set of ``reward_sets`` (the task's ``reward_set`` replaced), ``lift_env_steps``
   per seed, each run from scratch. ``dense_then_sparse`` is the paper's protocol (Section
   IV: dense rewards "during early learning", then, "once stable behaviors emerged", the
   sparse set): one run whose task pays the dense set until the switch and the sparse set
   from then on (``tasks/needle.py``). With ``lift_task.sparse_switch="rate"`` (the default
   config's) the switch comes once the behaviour has emerged: when a seed's training
   episodes pass the lift test at a running rate of ``lift_task.wrappers.switch_rate``
   (``mjx_dex.wrappers.RateSwitch``); with "step", when each environment's curriculum clock
   ``metrics["env_steps"]`` reaches ``lift_task.sparse_from_step``, which must lie within the
   run (1 .. its iterations x ``ppo.unroll_length``). Either way the action-rate penalty
   starts on its own clock (``action_rate_start_step``), apart from the switch. The switch
   lives in the task, so the same agent, parameters and optimiser state train across it,
   in one compiled program and one checkpoint lineage.
2. ``handover/``: PPO on ``handover_task`` from scratch, ``handover_env_steps`` per seed
   (the lift policy cannot warm-start it: its observation has 29 values, the lift's 14).

Every run trains ``run.num_seeds`` seeds vmapped and is evaluated every ``run.eval_every``
iterations (``eval.csv``: ``ppo.num_eval_envs`` fresh episodes per seed, deterministic
policy, each metric at its episode's end), so the curves need no other compiled
program: per-subtask success ``eval/approach``, ``eval/grasp``, ``eval/lift`` (the test
was passed at some step of the episode) and ``eval/success``, and the termination
breakdown: ``eval/success``, ``eval/failure`` (the needle fell off the table) and the
time-outs, 1 - success - failure (every evaluation episode ends within
``episode_length`` steps, and success and failure exclude each other). The paper's
figures (per-term episode rewards, terminations over training) come from the training
episodes (``train.csv``: each iteration's episodes that ended, ``training_rows``), which
follow the training clock across the switch; an evaluation episode starts the clock at 0,
so the switch arm's evaluation returns are the dense set's. ``report.md``: the final table
(mean over seeds ± 95% CI), the curves, budget and wall-clock per run, and what the
numbers show about the paper's claims. ``--resume EXPERIMENT_DIR`` continues in chunks
(``run.stop_after_s``) and skips finished runs (``runner.holds_final_evaluation``).
"""

import dataclasses
import os
from typing import ClassVar

import numpy as np

from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.config import check
from mjx_dex.experiments import report, runner
from mjx_dex.experiments.configs import Experiment, RunConfig
from mjx_dex.tasks.needle import NeedleConfig

SUBTASKS = ("approach", "grasp", "lift", "success")
TERMINATIONS = ("success", "failure", "timeout")
REWARD_SETS = ("dense", "sparse", "dense_then_sparse")


@dataclasses.dataclass(frozen=True)
class NeedleExperiment:
    """PPO on ``needle_lift`` per reward set and on ``needle_handover`` (module docstring)."""

    SET_BY_EXPERIMENT: ClassVar[dict[str, str]] = {
        "ppo.num_iterations": "each run's iterations come from its budget: set --lift_env_steps and --handover_env_steps",
        "lift_task.reward_set": "each lift run sets its own reward set: choose them with --reward_sets",
    }
    """Fields ``runs`` overwrites (``experiments.run`` refuses them on the command line)."""

    name: str
    lift_task: NeedleConfig
    """``needle_lift``'s config; each lift run replaces its ``reward_set``; ``lift_dense_then_sparse``
    switches by its ``sparse_switch`` (module docstring)."""
    handover_task: NeedleConfig
    ppo: PPOConfig
    run: RunConfig
    reward_sets: tuple[str, ...] = REWARD_SETS
    """One lift run per reward set (``REWARD_SETS``)."""
    lift_env_steps: int = 8_000_000
    """Environment steps per seed of each lift run."""
    handover_env_steps: int = 6_000_000
    """Environment steps per seed of the handover run."""
    handover: bool = True
    """Train the handover after the lift runs; off, the lift runs alone (a search trial)."""

    def __post_init__(self):
        check(self.lift_task.task == "lift", "lift_task.task", f"must be 'lift', got {self.lift_task.task!r}")
        check(self.handover_task.task == "handover", "handover_task.task", f"must be 'handover', got {self.handover_task.task!r}")
        check(len(self.reward_sets) >= 1, "reward_sets", "needs at least one reward set")
        for reward_set in self.reward_sets:
            check(reward_set in REWARD_SETS, "reward_sets", f"{reward_set!r} is not one of {', '.join(REWARD_SETS)}")
        for name in ("lift_env_steps", "handover_env_steps"):
            check(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)}")
        for name, task, env_steps, switches in (
            ("lift_task", self.lift_task, self.lift_env_steps, "dense_then_sparse" in self.reward_sets),
            ("handover_task", self.handover_task, self.handover_env_steps, self.handover_task.reward_set == "dense_then_sparse"),
        ):  # fmt: skip
            steps = self.iterations(env_steps) * self.ppo.unroll_length
            check(not switches or task.sparse_switch == "rate" or task.sparse_from_step <= steps, f"{name}.sparse_from_step",
                  f"{task.sparse_from_step} is beyond the run's {steps} steps per environment "
                  f"({self.iterations(env_steps)} iterations x ppo.unroll_length {self.ppo.unroll_length}): it would never switch")  # fmt: skip

    def iterations(self, env_steps: int) -> int:
        """PPO iterations of a run of ``env_steps`` environment steps per seed."""
        return max(1, env_steps // self.ppo.env_steps_per_iteration)

    def smoke(self) -> "NeedleExperiment":
        """Seconds to minutes on a CPU: the tiny agent, 2 iterations per run, episodes of one
        iteration's unroll (4 steps: every iteration ends one episode per environment, so
        ``train.csv`` has finished episodes), and the lift arms dense and dense_then_sparse, the
        switch by the clock at the second iteration's first step (no smoke policy lifts, so a
        rate switch would never come): one compiled lift program fewer than the three arms, the
        sparse set still trained (after the switch)."""
        ppo = self.ppo.smoke()
        lift = dataclasses.replace(self.lift_task, episode_length=ppo.unroll_length, sparse_switch="step", sparse_from_step=ppo.unroll_length + 1)
        return dataclasses.replace(
            self, lift_task=lift,
            handover_task=dataclasses.replace(self.handover_task, episode_length=ppo.unroll_length), ppo=ppo,
            reward_sets=("dense", "dense_then_sparse"), lift_env_steps=64, handover_env_steps=64,
            run=dataclasses.replace(self.run, eval_every=1, checkpoint_every=1, num_seeds=2, filmstrip=False),
        )  # fmt: skip

    def finished(self, experiment_dir: str) -> bool:
        """Whether every run holds its final evaluation in ``experiment_dir`` (``experiments.reproduce`` asks)."""
        return runner.all_finished([(os.path.join(experiment_dir, name), e) for name, e in self.runs()])

    def runs(self) -> list[tuple[str, Experiment]]:
        """(run name, Experiment) in training order: one lift run per reward set, then the handover."""
        def experiment(run_name, task_name, task, env_steps):
            agent = dataclasses.replace(self.ppo, num_iterations=self.iterations(env_steps))
            return run_name, Experiment(name=f"{self.name}/{run_name}", task_name=task_name, task=task, agent=agent, run=self.run)

        lift = [experiment(f"lift_{r}", "needle_lift", dataclasses.replace(self.lift_task, reward_set=r), self.lift_env_steps)
                for r in self.reward_sets]  # fmt: skip
        return lift + ([experiment("handover", "needle_handover", self.handover_task, self.handover_env_steps)] if self.handover else [])


def run(config: NeedleExperiment, resume: str | None = None) -> str:
    """Trains every run (resuming unfinished ones, skipping finished ones), writes the report."""
    experiment_dir = runner.open_experiment_dir(config, resume)
    start = runner.clock()
    runs = [(os.path.join(experiment_dir, name), experiment) for name, experiment in config.runs()]
    runner.train_runs(runs, config.run.stop_after_s, start)
    write_report(experiment_dir, config)
    return experiment_dir


def training_rows(rows: list[dict], task: NeedleConfig) -> list[dict]:
    """``train.csv`` rows as the paper's training curves, per seed and iteration: ``return/NAME``,
    each reward term's part of the return of the training episodes that ended in the iteration
    (``episode_end/episode/return/NAME``, which ``EpisodeWrapper`` already sums with the term's
    scale, so the parts add up to the return),
    and their terminations ``success``, ``failure``, ``timeout`` (1 - success - failure, as
    ``with_timeouts``); nan where no episode ended."""
    def row(r):
        success, failure = r["episode_end/success"], r["episode_end/failure"]
        values = {**{f"return/{k}": r[f"episode_end/episode/return/{k}"] for k in task.reward_weights},
                  "success": success, "failure": failure, "timeout": 1.0 - success - failure}  # fmt: skip
        ended = r["train/episodes"] > 0
        return {"iteration": r["iteration"], "env_steps": r["env_steps"], "seed": r["seed"],
                **{k: v if ended else float("nan") for k, v in values.items()}}  # fmt: skip

    return [row(r) for r in rows]


def with_timeouts(rows: list[dict]) -> list[dict]:
    """``eval.csv`` rows with ``eval/timeout`` = 1 - success - failure (module docstring)."""
    return [{**r, "eval/timeout": 1.0 - r["eval/success"] - r["eval/failure"]} for r in rows]


def mean_ci(rows: list[dict], key: str) -> str:
    """``key``'s mean over the rows (seeds) ± 95% CI."""
    return report.format_mean_ci(*report.mean_and_ci95([r[key] for r in rows]))


def trend(means: np.ndarray) -> str:
    """How a curve of per-evaluation means moved: first -> last and the evaluations where it went the other way."""
    change = means[-1] - means[0]
    direction = "rose" if change > 0 else "fell" if change < 0 else "stayed flat"
    steps = np.diff(means)
    against = int(np.sum(steps < 0)) if change > 0 else int(np.sum(steps > 0)) if change < 0 else int(np.sum(steps != 0))
    moves = "moved" if change == 0 else "fell" if change > 0 else "rose"
    return f"{direction} from {means[0]:.3f} to {means[-1]:.3f} ({moves} at {against} of {len(steps)} evaluation steps)"


SWITCHED_COLUMN = "episode_end/curriculum/switched"
"""``train.csv``'s mean of ``RateSwitch``'s flag over the iteration's ended training episodes."""


def switch_env_steps(config: NeedleExperiment, task: NeedleConfig, train_rows: list[dict]) -> dict[str, float | None]:
    """Env steps per seed (the curves' x axis) at a dense_then_sparse run's switch, as
    {label: x}: "all seeds" at the clock's step before the first sparse one (sparse_switch
    "step"), or per seed ("seed N") the first iteration whose ended training episodes had
    switched (``SWITCHED_COLUMN``; the switch came within that iteration), None for a seed
    that never switched."""
    if task.sparse_switch == "step":
        return {"all seeds": float((task.sparse_from_step - 1) * config.ppo.num_envs)}
    switches = {}
    for row in train_rows:
        label = f"seed {int(row['seed'])}"
        switches.setdefault(label, None)
        if switches[label] is None and row.get(SWITCHED_COLUMN, 0.0) > 0:
            switches[label] = float(row["env_steps"])
    return switches


def write_report(experiment_dir: str, config: NeedleExperiment) -> str:
    curves, trained, finals, switches = {}, {}, {}, {}
    for run_name, experiment in config.runs():
        run_dir = os.path.join(experiment_dir, run_name)
        if os.path.exists(os.path.join(run_dir, "eval.csv")):
            curves[run_name] = with_timeouts(report.read_csv(os.path.join(run_dir, "eval.csv")))
        if os.path.exists(os.path.join(run_dir, "train.csv")):
            raw = report.read_csv(os.path.join(run_dir, "train.csv"))
            trained[run_name] = training_rows(raw, experiment.task)
            if experiment.task.reward_set == "dense_then_sparse":
                switches[run_name] = switch_env_steps(config, experiment.task, raw)
        rows = runner.final_rows(run_dir, experiment)
        if rows is not None:
            finals[run_name] = with_timeouts(rows)
    ppo, lift = config.ppo, config.lift_task
    lift_steps = config.iterations(config.lift_env_steps) * ppo.unroll_length
    lines = [
        f"# {config.name}", "",
        f"PPO on needle_lift with each of the reward sets {', '.join(config.reward_sets)} of [surgical2024handover] "
        f"({config.lift_env_steps} env steps per seed each, {lift_steps} per environment), then on needle_handover from scratch "
        f"({config.handover_env_steps} env steps per seed, {config.handover_task.reward_set} reward); "
        f"{config.run.num_seeds} seeds per run (base seed {config.run.seed}), {ppo.num_envs} envs x {ppo.unroll_length} "
        f"steps per iteration. Evaluation every {config.run.eval_every} iterations: {ppo.num_eval_envs} episodes per seed "
        "with the deterministic policy. Subtask rates: the share of episodes that passed the test at some step; "
        "terminations: success, failure (needle fell off the table), timeout (neither, within `episode_length`: "
        f"{lift.episode_length} steps for the lift, {config.handover_task.episode_length} for the handover). "
        "Mean over seeds ± 95% CI (Student t).", "",
    ]  # fmt: skip
    if "dense_then_sparse" in config.reward_sets:
        lines += switch_lines(config, lift, lift_steps, switches.get("lift_dense_then_sparse", {}))
    if not finals:
        lines += ["No run has finished yet: no final evaluation.", ""]
    else:
        columns = SUBTASKS + TERMINATIONS[1:]
        lines += ["## Final evaluation", "", "| run | env steps per seed | " + " | ".join(columns) + " | wall-clock s |",
                  "| --- | --- |" + " --- |" * (len(columns) + 1)]  # fmt: skip
        for run_name, rows in finals.items():
            cells = [mean_ci(rows, f"eval/{c}") for c in columns]
            lines.append(f"| {run_name} | {int(rows[0]['env_steps'])} | " + " | ".join(cells)
                         + f" | {runner.wall_clock_s(os.path.join(experiment_dir, run_name)):.0f} |")  # fmt: skip
        if "handover" in finals:
            rows = finals["handover"]
            lines += ["", f"Handover: success is the handover's (arm 2 holds the needle at the target); mean final phase "
                      f"{mean_ci(rows, 'eval/phase')} (0 lift, 1 present, 2 exchange, 3 received), arm 2's grasp test "
                      f"at the end {mean_ci(rows, 'eval/receiver/grasp')}."]  # fmt: skip
        lines.append("")
    lift_curves = {name: rows for name, rows in curves.items() if name != "handover"}
    if lift_curves:
        report.plot_comparison(lift_curves, [f"eval/{s}" for s in SUBTASKS], os.path.join(experiment_dir, "subtasks.png"),
                               f"{config.name}: needle_lift subtask success")  # fmt: skip
        report.plot_comparison(lift_curves, [f"eval/{t}" for t in TERMINATIONS], os.path.join(experiment_dir, "terminations.png"),
                               f"{config.name}: needle_lift terminations")  # fmt: skip
        lines += ["## Training curves", "", "![subtask success](subtasks.png)", "", "![terminations](terminations.png)", ""]
    if "handover" in curves:
        report.plot_comparison({"handover": curves["handover"]}, ["eval/success", "eval/phase", "eval/failure", "eval/timeout"],
                               os.path.join(experiment_dir, "handover.png"), f"{config.name}: needle_handover")  # fmt: skip
        lines += ["![handover](handover.png)", ""]
    if trained:
        lines += training_lines(experiment_dir, config, trained, switches)
    if lift_curves:
        lines += comparison_lines(lift_curves, finals)
    lines += report.filmstrip_lines(experiment_dir, {name: os.path.join(experiment_dir, name) for name, _ in config.runs()})
    path = os.path.join(experiment_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def switch_lines(config: NeedleExperiment, lift: NeedleConfig, lift_steps: int, switches: dict[str, float | None]) -> list[str]:
    """The report's paragraph on lift_dense_then_sparse's protocol and where it switched."""
    common = ("Protocol of lift_dense_then_sparse (the paper's: dense rewards first, the sparse set once behaviour is "
              "stable): one run, one agent, its parameters and optimiser state carried across the switch; the task pays "
              "the dense set until the switch, the sparse set from then on; the action-rate penalty starts on its own "
              f"clock (step {lift.action_rate_start_step} of each environment).")  # fmt: skip
    if lift.sparse_switch == "step":
        return [f"{common} Switch: each environment's step clock reaching `sparse_from_step` = {lift.sparse_from_step} of "
                f"its {lift_steps} steps ({switch_env_steps(config, lift, [])['all seeds']:.0f} "
                "env steps per seed, the dashed line). Its evaluation episodes start the clock afresh, so their returns are "
                f"the dense set's (until step {lift.sparse_from_step} of an episode); its training curves below follow the "
                "switch.", ""]  # fmt: skip
    w = lift.wrappers
    where = "; ".join(f"{label} {'never' if x is None else f'by {x:.0f} env steps'}" for label, x in switches.items()) or "no training rows yet"
    return [f"{common} Switch: once a seed's training episodes pass the `{w.switch_metric}` test at a running rate of at "
            f"least {w.switch_rate} (each ended episode weighted {w.switch_decay} per batch step since, at least "
            f"{w.switch_min_episodes:.0f} such episodes; `mjx_dex.wrappers.RateSwitch`): {where} (dashed lines). Its "
            "evaluation episodes never switch, so their returns are the dense set's; its training curves below follow "
            "the switch.", ""]  # fmt: skip


def training_lines(experiment_dir: str, config: NeedleExperiment, trained: dict[str, list[dict]],
                   switches: dict[str, dict[str, float | None]]) -> list[str]:  # fmt: skip
    """The paper's figures from the training episodes: per-term rewards of the lift arms and of the
    handover, terminations of every run (``training_rows``), the switches marked
    (``switch_env_steps``); the report's lines embedding them."""
    tasks = {name: experiment.task for name, experiment in config.runs()}
    marks = lambda names: {f"{name} switches ({label})": x for name, points in switches.items() if name in names
                           for label, x in points.items() if x is not None}  # fmt: skip
    lines = ["## Reward terms and terminations over training", "",
             "As the paper's figures: per reward term, its part of the return (scale x the term's sum over the "
             "episode) of the training episodes that ended in each iteration, and how those episodes ended; a "
             "term outside a run's reward set has no line, and lift_dense_then_sparse's inactive set pays 0. "
             "Gaps: iterations in which no episode ended.", ""]  # fmt: skip
    for group in ("lift", "handover"):
        runs = {name: rows for name, rows in trained.items() if (name == "handover") == (group == "handover")}
        if runs:
            terms = list(dict.fromkeys(term for name in runs for term in tasks[name].reward_terms))
            report.plot_grid(runs, [f"return/{t}" for t in terms], os.path.join(experiment_dir, f"{group}_rewards.png"),
                             f"{config.name}: needle_{group} reward terms (training episodes)", marks(runs))  # fmt: skip
            lines += [f"![{group} reward terms]({group}_rewards.png)", ""]
    report.plot_grid(trained, list(TERMINATIONS), os.path.join(experiment_dir, "training_terminations.png"),
                     f"{config.name}: terminations of the training episodes", marks(trained))  # fmt: skip
    return lines + ["![training terminations](training_terminations.png)", ""]


def comparison_lines(lift_curves: dict[str, list[dict]], finals: dict[str, list[dict]]) -> list[str]:
    """The paper's claims beside what this experiment's lift curves show (means over seeds per evaluation)."""
    lines = ["## Against the paper", "",
             "[surgical2024handover] reports grasp and lift rewards that rise steadily, timeouts that steadily "
             "decrease, drops that spike and then level off, and sparse rewards reaching performance comparable to "
             "dense ones. Its curves are training reward terms (here the figures above); below, the evaluations' "
             "subtask rates stand for them. These runs show:", ""]  # fmt: skip
    for name, rows in lift_curves.items():
        moved = {m: trend(report.by_iteration(rows, f"eval/{m}")[1]) for m in ("grasp", "lift", "failure", "timeout")}
        lines.append(f"- {name}: " + "; ".join(f"{m} {text}" for m, text in moved.items()) + ".")
    finished = {name: np.mean([r["eval/success"] for r in rows]) for name, rows in finals.items() if name in lift_curves}
    if len(finished) >= 2:
        best = max(finished.values())
        leaders = [name for name, value in finished.items() if value == best]
        if len(leaders) > 1:
            lines.append(f"- Final success is equal ({best:.3f}) for {', '.join(leaders)}: no reward set is better at this budget.")
        else:
            lines.append(f"- {leaders[0]} has the highest final success ({best:.3f}; "
                         + ", ".join(f"{n} {v:.3f}" for n, v in finished.items() if n != leaders[0]) + ").")  # fmt: skip
    return lines + ["", "Few evaluations, seeds or env steps make these trends noise; read them with the CIs above.", ""]
