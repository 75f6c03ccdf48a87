"""[odeyemi2024prosthetic]: SAC vs PPO vs DQN grasping with a prosthetic hand (``prosthetic_grasp``).

A ``GraspAlgosExperiment`` expands into one ``Experiment`` per (agent, learning-rate
factor): every agent gets the same environment-step budget per seed
(``env_steps``; its ``num_iterations`` is the budget over its own env steps per
iteration, rounded down), ``run.num_seeds`` seeds vmapped per run, and is written to
``EXPERIMENT_DIR/AGENT/lr_xFACTOR``. The factor scales every learning-rate field of
the agent's config (``*learning_rate``); factor 1 is the comparison itself, the
others the sensitivity sweep. The replay agents (SAC, DQN) also train at each factor
of ``replay_ratio_factors`` other than 1 (their ``replay_ratio`` scaled, learning
rates at factor 1), in ``EXPERIMENT_DIR/AGENT/rr_xFACTOR``: the comparison must be
decided neither by under-training them nor by a budget only PPO can use. ``--resume EXPERIMENT_DIR`` continues unfinished runs
and skips finished ones, so the experiment runs in chunks (``run.stop_after_s``); a
run directory holding its evaluation counts as finished without its checkpoints
(``runner.holds_final_evaluation``), so runs trained elsewhere merge by copying.

The numbers come from each run's last evaluation (``eval.csv``: the agent's
``num_eval_envs`` fresh episodes per seed, deterministic policy; the task's
``success/NAME`` and ``object/NAME`` metrics give the success per object), so no
extra evaluation program is compiled. ``report.md`` holds, per agent at factor 1: success (mean over seeds ±
95% CI), success per object, training wall-clock; a one-way ANOVA of the per-seed
success across agents and Tukey's HSD for every pair (mean difference, 95% CI,
p-value; ``scipy.stats``); and the sensitivity table (success at each factor and the
mean absolute change from factor 1), beside the paper's figures.

The paper compares the algorithms by MANOVA over several outcome measures; we test
the one outcome the paper's headline reports (success) with the univariate ANOVA.

Inputs (``network_inputs``). The paper's agents see the scene through an RGB-D camera;
ours see what a prosthesis can know: the wrist depth image (``state_depth``'s
``"depth"``, through each network's own conv encoder) and the hand's proprioception
(``"proprio"``: wrist and finger joints, their velocities and the targets), nothing of
the object's identity or exact pose. The critics read the same input as the policies,
and the three agents' critics read the same input: DQN's Q network is its policy, so a
privileged Q would act on what the hand cannot measure, and giving SAC's and PPO's
critics more than DQN's would decide the comparison by the critic's input. A run with
privileged critics for SAC and PPO (``--sac.value_obs_key privileged_state
--ppo.value_obs_key privileged_state``) or with the object's state for every network
(``--task.observation state`` and every ``*_obs_key`` set to ``state``, the ablation of
a hand told the object's pose) stays possible; the report names each agent's inputs.

Actions (``action_lines``): SAC and PPO act on the task's 5 continuous increments, DQN on
its 11 discrete primitives of the same controls; the paper names one 5-dimensional action
space and no discretisation, and the report says what that can change.
"""

import dataclasses
import os
import warnings
from typing import Any, ClassVar

import numpy as np
from scipy import stats

from mjx_dex.agents.dqn import DQNConfig
from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.agents.sac import SACConfig
from mjx_dex.config import check
from mjx_dex.experiments import report, runner
from mjx_dex.experiments.configs import Experiment, RunConfig
from mjx_dex.tasks.prosthetic_grasp import DISCRETE_ACTION_NAMES

AGENTS = ("sac", "ppo", "dqn")
PAPER_SUCCESS = {"sac": 0.990, "ppo": 0.821, "dqn": 0.602}
"""Mean grasp success of each algorithm in [odeyemi2024prosthetic]."""


@dataclasses.dataclass(frozen=True)
class GraspAlgosExperiment:
    """Agents compared on ``prosthetic_grasp`` at one env-step budget, with a learning-rate sweep."""

    SET_BY_EXPERIMENT: ClassVar[dict[str, str]] = {
        "*.num_iterations": "every run's iterations come from the budget: set --env_steps",
    }
    """Fields ``agent_config`` overwrites (``experiments.run`` refuses them on the command line)."""

    name: str
    task: Any
    ppo: PPOConfig
    sac: SACConfig
    dqn: DQNConfig
    run: RunConfig
    agents: tuple[str, ...] = AGENTS
    """Names among "sac", "ppo", "dqn"; each trains with its section's config."""
    env_steps: int = 10_000_000
    """Environment steps per seed of every run."""
    learning_rate_factors: tuple[float, ...] = (1.0, 3.0, 1.0 / 3.0)
    """Scales of every learning rate; 1.0 is the comparison, the rest the sensitivity sweep."""
    replay_ratio_factors: tuple[float, ...] = (1.0, 4.0)
    """Scales of the replay agents' ``replay_ratio`` (sampled per collected transition); 1.0
    is the comparison, the rest a sweep of SAC and DQN only (PPO has no replay)."""

    def __post_init__(self):
        check(len(self.agents) >= 1, "agents", "needs at least one agent")
        for agent in self.agents:
            check(agent in AGENTS, "agents", f"{agent!r} is not one of {list(AGENTS)}")
        check(1.0 in self.learning_rate_factors, "learning_rate_factors", "must contain 1.0 (the comparison itself)")
        check(all(f > 0 for f in self.learning_rate_factors), "learning_rate_factors", "must be > 0")
        check(self.env_steps >= 1, "env_steps", f"must be >= 1, got {self.env_steps}")
        check(1.0 in self.replay_ratio_factors, "replay_ratio_factors", "must contain 1.0 (the comparison itself)")
        check(all(f > 0 for f in self.replay_ratio_factors), "replay_ratio_factors", "must be > 0")
        for agent in REPLAY_AGENTS:
            for factor in self.replay_ratio_factors:
                self.agent_config(agent, 1.0, factor)  # refuses a ratio that gives no whole number of gradient steps

    def network_inputs(self, agent: str) -> dict[str, tuple[str, str]]:
        """Per network of ``agent``, the (vector key, image key or "") of the observation it reads."""
        config = getattr(self, agent)
        image = config.image_obs_key
        if agent == "dqn":
            return {"q": (config.policy_obs_key, image)}
        critic = "q" if agent == "sac" else "value"
        return {"policy": (config.policy_obs_key, image), critic: (config.value_obs_key, image)}

    def critic_input(self, agent: str) -> tuple[str, str]:
        """What ``agent``'s critic (PPO's value, SAC's twin Q, DQN's Q) reads: (vector key, image key)."""
        return next(v for k, v in self.network_inputs(agent).items() if k in ("value", "q"))

    def agent_config(self, agent: str, factor: float, replay_ratio_factor: float = 1.0):
        """The agent's config with its learning rates scaled by ``factor``, its replay ratio by
        ``replay_ratio_factor`` (SAC and DQN) and the budget's iterations."""
        config = getattr(self, agent)
        changes = {f.name: getattr(config, f.name) * factor for f in dataclasses.fields(config) if f.name.endswith("learning_rate")}
        if replay_ratio_factor != 1.0:
            changes["replay_ratio"] = config.replay_ratio * replay_ratio_factor
        num_iterations = max(1, self.env_steps // config.env_steps_per_iteration)
        return dataclasses.replace(config, num_iterations=num_iterations, **changes)

    def finished(self, experiment_dir: str) -> bool:
        """Whether every run holds its final evaluation in ``experiment_dir`` (``experiments.reproduce`` asks)."""
        return runner.all_finished(run_dirs(self, experiment_dir))

    def runs(self) -> list[tuple[str, float, Experiment]]:
        """(agent, learning-rate factor, Experiment) of the learning-rate runs, in training order:
        every agent at factor 1 (the comparison itself) before any sweep run, so a chunked run
        that stops early has the comparison first; ``replay_runs`` has the others."""
        return [
            (agent, factor, Experiment(
                name=f"{self.name}/{agent}/{run_name(factor)}", task_name="prosthetic_grasp", task=self.task,
                agent_name=agent, agent=self.agent_config(agent, factor), run=self.run,
            ))  # fmt: skip
            for factor in sorted(self.learning_rate_factors, key=lambda f: f != 1.0)
            for agent in self.agents
        ]

    def agent_experiment(self, agent: str, replay_ratio_factor: float) -> Experiment:
        """The replay-ratio run of ``agent`` at ``replay_ratio_factor``."""
        return next(e for a, f, e in self.replay_runs() if (a, f) == (agent, replay_ratio_factor))

    def replay_runs(self) -> list[tuple[str, float, Experiment]]:
        """(agent, replay-ratio factor, Experiment) of the replay-ratio sweep (factors other than 1)."""
        return [
            (agent, factor, Experiment(
                name=f"{self.name}/{agent}/{replay_run_name(factor)}", task_name="prosthetic_grasp", task=self.task,
                agent_name=agent, agent=self.agent_config(agent, 1.0, factor), run=self.run,
            ))  # fmt: skip
            for agent in self.agents if agent in REPLAY_AGENTS
            for factor in self.replay_ratio_factors if factor != 1.0
        ]


REPLAY_AGENTS = ("sac", "dqn")


def run_name(factor: float) -> str:
    return f"lr_x{factor:.3g}"


def replay_run_name(factor: float) -> str:
    return f"rr_x{factor:.3g}"


def replay_figures(config, env_steps_per_second: float | None = None) -> str:
    """Replay ratio, update-to-data ratio, gradient steps per iteration and in all (and per
    second, given the run's env steps/s) of a replay agent's config; '-' for PPO."""
    if not hasattr(config, "replay_ratio"):
        return "-"
    gradient_steps = config.gradient_steps_per_iteration
    text = (f"replay ratio {config.replay_ratio:g}, UTD {config.update_to_data_ratio:.4g}, {gradient_steps} gradient steps "
            f"per iteration, {gradient_steps * config.num_iterations:,} in all")  # fmt: skip
    if env_steps_per_second:
        text += f", {env_steps_per_second * config.update_to_data_ratio:,.0f} per second"
    return text


def run_dirs(config: "GraspAlgosExperiment", experiment_dir: str) -> list[tuple[str, Experiment]]:
    """``(run_dir, experiment)`` of every run, in training order."""
    runs = [(os.path.join(experiment_dir, agent, run_name(factor)), experiment) for agent, factor, experiment in config.runs()]
    return runs + [(os.path.join(experiment_dir, agent, replay_run_name(factor)), experiment)
                   for agent, factor, experiment in config.replay_runs()]  # fmt: skip


def run(config: GraspAlgosExperiment, resume: str | None = None) -> str:
    """Trains every run (resuming unfinished ones), evaluates finished ones; returns the directory."""
    experiment_dir = runner.open_experiment_dir(config, resume)
    start = runner.clock()
    runner.train_runs(run_dirs(config, experiment_dir), config.run.stop_after_s, start)
    write_report(experiment_dir, config)
    return experiment_dir


def per_seed_success(rows: list[dict], objects: tuple[str, ...]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per-seed success of the final evaluation, and per object the per-seed success of the
    episodes that drew it (``eval/success/NAME`` over ``eval/object/NAME``; nan if none did)."""
    overall = np.array([r["eval/success"] for r in sorted(rows, key=lambda r: r["seed"])])
    per_object = {name: report.per_seed_rate(rows, f"eval/success/{name}", f"eval/object/{name}") for name in objects}
    return overall, per_object


def anova_and_tukey(groups: dict[str, np.ndarray]) -> tuple[str, list[str]]:
    """One-way ANOVA line and Tukey HSD table rows over the per-seed values of each group."""
    names = list(groups)
    values = [np.asarray(groups[n], float) for n in names]
    if len(names) < 2 or any(len(v) < 2 for v in values):
        return "ANOVA: n/a (needs two groups of at least two seeds)", []
    if np.ptp(np.concatenate(values)) == 0:
        return "ANOVA: n/a (every seed of every agent has the same success)", []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        anova = stats.f_oneway(*values)
        tukey = stats.tukey_hsd(*values)
    dof_within = sum(len(v) for v in values) - len(values)
    line = f"One-way ANOVA over agents: F({len(values) - 1}, {dof_within}) = {anova.statistic:.3f}, p = {anova.pvalue:.3g}"
    interval = tukey.confidence_interval(0.95)
    rows = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            difference = values[i].mean() - values[j].mean()
            rows.append(f"| {names[i]} - {names[j]} | {difference:+.3f} | [{interval.low[i, j]:+.3f}, "
                        f"{interval.high[i, j]:+.3f}] | {tukey.pvalue[i, j]:.3g} |")  # fmt: skip
    return line, rows


def action_lines(agents: tuple[str, ...]) -> list[str]:
    """What each agent's action is, and why DQN's may explain a success above the paper's."""
    primitives = ", ".join(DISCRETE_ACTION_NAMES)
    lines = [f"- {agent}: the 5 continuous increments (wrist x, y, z, yaw, closure), each in [-1, 1] of its step size"
             for agent in agents if agent != "dqn"]  # fmt: skip
    if "dqn" in agents:
        lines += [
            f"- dqn: {len(DISCRETE_ACTION_NAMES)} discrete primitives of the same 5 controls ({primitives}), each a "
            "full-scale increment of one control (stay: none), from the task's `discrete_actions`.",
            "",
            "The paper gives one 5-dimensional action space for all three algorithms and does not say how DQN, which "
            "needs discrete actions, acted on it. Ours acts on one full step of one control at a time, the axis-aligned "
            "moves a grasp is made of (over the object, down, close, up), and explores by choosing among 11 such moves; "
            "a coarser or joint discretisation, or a DQN that must search more actions, would act and explore worse. "
            "That difference in the action set, not in the learner, is a reason DQN's success here need not match the "
            "paper's 0.602; an arm on a 5-primitive set would need primitives the paper does not name (5 cannot cover the "
            "lateral moves, descent, closure and lift one by one), so none is run.",
        ]  # fmt: skip
    return lines


def write_report(experiment_dir: str, config: GraspAlgosExperiment) -> str:
    results = {}
    for agent, factor, experiment in config.runs():
        rows = runner.final_rows(os.path.join(experiment_dir, agent, run_name(factor)), experiment)
        if rows is not None:
            results[(agent, factor)] = per_seed_success(rows, config.task.objects)
    lines = [
        f"# {config.name}",
        "",
        f"Agents {', '.join(config.agents)} on prosthetic_grasp; {config.env_steps} env steps per seed and run, "
        f"{config.run.num_seeds} seeds each (base seed {config.run.seed}); learning-rate factors "
        f"{', '.join(f'{f:.3g}' for f in config.learning_rate_factors)}; final evaluation: each agent's "
        "`num_eval_envs` episodes per seed with the deterministic policy. Success: mean over seeds ± 95% "
        "confidence interval (Student t); per object: the success rate of the episodes that drew it.",
        "",
    ]
    base = {agent: results[(agent, 1.0)] for agent in config.agents if (agent, 1.0) in results}
    if not base:
        lines.append("No run has finished yet: no evaluation.")
    else:
        objects = config.task.objects
        lines += ["## Success at the default learning rates", "",
                  "| agent | success | paper | training wall-clock s | " + " | ".join(objects) + " |",
                  "| --- | --- | --- | --- |" + " --- |" * len(objects)]  # fmt: skip
        for agent, (overall, per_object) in base.items():
            cells = [report.format_mean_ci(*report.mean_and_ci95(overall)), f"{PAPER_SUCCESS[agent]:.3f}",
                     f"{runner.wall_clock_s(os.path.join(experiment_dir, agent, run_name(1.0))):.0f}"]  # fmt: skip
            cells += ["-" if np.all(np.isnan(per_object[o])) else f"{np.nanmean(per_object[o]):.3f}" for o in objects]
            lines.append(f"| {agent} | " + " | ".join(cells) + " |")
        anova_line, tukey_rows = anova_and_tukey({agent: overall for agent, (overall, _) in base.items()})
        lines += ["", anova_line, ""]
        if tukey_rows:
            lines += ["Tukey HSD (95% family-wise):", "", "| pair | mean difference | 95% CI | p |", "| --- | --- | --- | --- |"]
            lines += tukey_rows + [""]
        report.plot_bars({agent: {"success": overall} for agent, (overall, _) in base.items()},
                         os.path.join(experiment_dir, "success.png"), config.name, "final success rate")  # fmt: skip
        lines += ["![success](success.png)", ""]
    lines += ["## What each agent reads", ""]
    for agent in config.agents:
        inputs = ", ".join(f"{net} `{vector}`" + (f" + `{image}`" if image else "") for net, (vector, image) in config.network_inputs(agent).items())
        lines.append(f"- {agent}: {inputs}")
    if len({config.critic_input(agent) for agent in config.agents}) > 1:
        lines.append("- The critics read different inputs: the comparison is then also one of critic inputs.")
    lines += ["", "## What each agent acts on", ""] + action_lines(config.agents)
    lines += ["", "## Updates of each agent", "",
              "Replay ratio = sampled transitions per collected one; UTD (update-to-data) = gradient steps per env step.", ""]
    updates = [(agent, run_name(1.0), config.agent_config(agent, 1.0)) for agent in config.agents]
    updates += [(agent, replay_run_name(factor), experiment.agent) for agent, factor, experiment in config.replay_runs()]
    for agent, name, agent_config in updates:
        rate = runner.env_steps_per_second(os.path.join(experiment_dir, agent, name))
        lines.append(f"- `{agent}/{name}`: {replay_figures(agent_config, rate)}")
    lines.append("")
    replay_factors = [f for f in config.replay_ratio_factors if f != 1.0]
    if replay_factors and results:
        lines += ["## Sensitivity to the replay ratio", "", "| agent | x1 | " + " | ".join(f"x{f:.3g}" for f in replay_factors) + " |",
                  "| --- | --- |" + " --- |" * len(replay_factors)]  # fmt: skip
        for agent in [a for a in config.agents if a in REPLAY_AGENTS]:
            cells = [f"{results[(agent, 1.0)][0].mean():.3f}" if (agent, 1.0) in results else "-"]
            for factor in replay_factors:
                rows = runner.final_rows(os.path.join(experiment_dir, agent, replay_run_name(factor)), config.agent_experiment(agent, factor))
                cells.append("-" if rows is None else f"{per_seed_success(rows, config.task.objects)[0].mean():.3f}")
            lines.append(f"| {agent} | " + " | ".join(cells) + " |")
        lines.append("")
    factors = config.learning_rate_factors
    if len(factors) > 1 and results:
        lines += ["## Sensitivity to the learning rate", "",
                  "Success at each factor of every learning rate; sensitivity = mean |success(factor) - success(1)| over the other factors.", "",
                  "| agent | " + " | ".join(f"x{f:.3g}" for f in factors) + " | sensitivity |", "| --- |" + " --- |" * (len(factors) + 1)]  # fmt: skip
        for agent in config.agents:
            means = {f: results[(agent, f)][0].mean() for f in factors if (agent, f) in results}
            cells = [f"{means[f]:.3f}" if f in means else "-" for f in factors]
            changes = [abs(means[f] - means[1.0]) for f in factors if f != 1.0 and f in means and 1.0 in means]
            cells.append(f"{np.mean(changes):.3f}" if changes else "-")
            lines.append(f"| {agent} | " + " | ".join(cells) + " |")
        lines += ["", "The paper finds PPO and DQN more sensitive to their hyper-parameters than SAC.", ""]
    curves = {}
    for agent in config.agents:
        path = os.path.join(experiment_dir, agent, run_name(1.0), "eval.csv")
        if os.path.exists(path):
            curves[agent] = report.read_csv(path)
    if curves:
        metrics = [m for m in ("eval/success", "eval/episode/return", "eval/lift_height_m") if m in next(iter(curves.values()))[0]]
        report.plot_comparison(curves, metrics, os.path.join(experiment_dir, "training.png"), f"{config.name}: training")
        lines += ["![training curves](training.png)", ""]
    lines += report.filmstrip_lines(experiment_dir, {a: os.path.join(experiment_dir, a, run_name(1.0)) for a in config.agents})
    path = os.path.join(experiment_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path
