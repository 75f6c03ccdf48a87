"""Run reports: learning-curve PNG and ``report.md`` from a run's CSV logs.

Across seeds each value is reported as mean and 95% confidence interval (Student t);
with one seed the interval is not defined and shown as "n/a".
"""

import csv
import json
import os
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from mjx_dex.config import ConfigError  # noqa: E402

# Metrics shown in the report, when the task logs them.
REPORTED_METRICS = (
    "eval/episode/return",
    "eval/episode/return/ext",
    "eval/episode/return/hand",
    "eval/success",
    "eval/consecutive_successes",
    "eval/orientation_error_rad",
    "eval/dropped",
    "eval/successes",
    "eval/fell",
    "eval/reward/ext",
    "eval/reward/hand",
)


def read_csv(path: str) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def mean_and_ci95(values) -> tuple[float, float]:
    """Mean and half-width of the 95% Student-t interval (nan for fewer than 2 values)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return float(values.mean()), float("nan")
    half_width = stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / np.sqrt(len(values))
    return float(values.mean()), float(half_width)


def paired_difference(a: dict[int, float], b: dict[int, float]) -> dict:
    """Seed by seed ``a[s] - b[s]`` over the seeds both hold: ``seeds``, ``differences``, their
    ``mean`` and the half-width ``ci`` of its 95% paired-t interval (nan for fewer than 2)."""
    seeds = sorted(set(a) & set(b))
    differences = [a[s] - b[s] for s in seeds]
    mean, ci = mean_and_ci95(differences) if seeds else (float("nan"), float("nan"))
    return {"seeds": seeds, "differences": differences, "mean": mean, "ci": ci}


def per_seed_rate(rows: list[dict], succeeded_key: str, drawn_key: str) -> np.ndarray:
    """Per seed (rows sorted by seed), ``rows[succeeded_key] / rows[drawn_key]``: the success
    rate of the episodes that drew a category (nan for a seed where none did)."""
    rows = sorted(rows, key=lambda r: r["seed"])
    drawn = np.array([r.get(drawn_key, 0.0) for r in rows])
    succeeded = np.array([r.get(succeeded_key, 0.0) for r in rows])
    return np.where(drawn > 0, succeeded / np.maximum(drawn, 1e-12), np.nan)


def by_iteration(rows: list[dict], metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(env_steps, mean, ci95) of ``metric`` over seeds, per logged iteration."""
    grouped = defaultdict(list)
    steps = {}
    for row in rows:
        grouped[row["iteration"]].append(row[metric])
        steps[row["iteration"]] = row["env_steps"]
    iterations = sorted(grouped)
    summary = [mean_and_ci95(grouped[i]) for i in iterations]
    return (
        np.array([steps[i] for i in iterations]),
        np.array([m for m, _ in summary]),
        np.array([c for _, c in summary]),
    )


def format_mean_ci(mean: float, ci: float) -> str:
    return f"{mean:.3f} ± {ci:.3f}" if np.isfinite(ci) else f"{mean:.3f} (n/a)"


def plot_curves(eval_rows: list[dict], metrics: list[str], path: str, title: str) -> None:
    figure, axes = plt.subplots(1, len(metrics), figsize=(4.5 * len(metrics), 3.4), squeeze=False)
    for axis, metric in zip(axes[0], metrics):
        steps, mean, ci = by_iteration(eval_rows, metric)
        axis.plot(steps, mean, marker="o")
        if np.all(np.isfinite(ci)):
            axis.fill_between(steps, mean - ci, mean + ci, alpha=0.25)
        axis.set_xlabel("environment steps")
        axis.set_title(metric.removeprefix("eval/"))
        axis.grid(alpha=0.3)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_comparison(curves: dict[str, list[dict]], metrics: list[str], path: str, title: str) -> None:
    """One panel per metric, one line (mean, 95% CI band) per agent."""
    figure, axes = plt.subplots(1, len(metrics), figsize=(4.8 * len(metrics), 3.6), squeeze=False)
    for axis, metric in zip(axes[0], metrics):
        for agent, rows in curves.items():
            steps, mean, ci = by_iteration(rows, metric)
            axis.plot(steps, mean, label=agent)
            if np.all(np.isfinite(ci)):
                axis.fill_between(steps, mean - ci, mean + ci, alpha=0.2)
        axis.set_xlabel("environment steps per seed")
        axis.set_title(metric.removeprefix("eval/"))
        axis.grid(alpha=0.3)
    axes[0][0].legend()
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_grid(curves: dict[str, list[dict]], metrics: list[str], path: str, title: str, marks: dict[str, float] | None = None,
              columns: int = 4) -> None:
    """``plot_comparison`` on a grid of ``columns`` panels a row, for many metrics: one line (mean,
    95% CI band where defined) per name whose rows have the metric, nan values left as gaps;
    ``marks``: label -> environment steps, a dashed vertical line on every panel."""
    rows_of_panels = -(-len(metrics) // columns)
    width = min(columns, len(metrics))
    figure, axes = plt.subplots(rows_of_panels, width, figsize=(4.2 * width, 3.2 * rows_of_panels), squeeze=False)
    for axis, metric in zip(axes.flat, metrics):
        for name, rows in curves.items():
            if rows and metric in rows[0]:
                steps, mean, ci = by_iteration(rows, metric)
                axis.plot(steps, mean, marker=".", label=name)
                axis.fill_between(steps, mean - ci, mean + ci, where=np.isfinite(ci), alpha=0.2)
        for label, steps in (marks or {}).items():
            axis.axvline(steps, color="gray", linestyle="--", label=label)
        axis.set_xlabel("environment steps per seed")
        axis.set_title(metric)
        axis.grid(alpha=0.3)
    for axis in axes.flat[len(metrics):]:
        axis.set_visible(False)
    axes.flat[0].legend(fontsize="small")
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_bars(values: dict[str, dict[str, np.ndarray]], path: str, title: str, ylabel: str) -> None:
    """Grouped bars, ``values[group][category]`` -> samples: mean with std error bars."""
    categories = list(next(iter(values.values())))
    figure, axis = plt.subplots(figsize=(1.8 + 2.2 * len(categories), 3.6))
    width = 0.8 / len(values)
    for i, (group, by_category) in enumerate(values.items()):
        offsets = np.arange(len(categories)) + (i - (len(values) - 1) / 2) * width
        means = [np.mean(by_category[c]) for c in categories]
        stds = [np.std(by_category[c]) for c in categories]
        axis.bar(offsets, means, width, yerr=stds, capsize=3, label=group)
    axis.set_xticks(np.arange(len(categories)), categories)
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=len(values), frameon=False)
    axis.grid(alpha=0.3, axis="y")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_lines(lines: dict[str, tuple[list, list]], path: str, title: str, xlabel: str, ylabel: str) -> None:
    """One marked line per name, ``lines[name] = (x values, y values)``."""
    figure, axis = plt.subplots(figsize=(5.2, 3.6))
    for name, (x, y) in lines.items():
        axis.plot(x, y, marker="o", label=name)
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.grid(alpha=0.3)
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def filmstrip_lines(experiment_dir: str, run_dirs: dict[str, str]) -> list[str]:
    """Markdown embedding each run's ``filmstrip.png`` (its best seed's policy, ``runner.film_best_seed``)
    that exists, labelled by the keys of ``run_dirs``; nothing if none does."""
    lines = []
    for label, run_dir in run_dirs.items():
        path = os.path.join(run_dir, "filmstrip.png")
        if os.path.exists(path):
            lines += [f"{label}:", "", f"![{label}]({os.path.relpath(path, experiment_dir)})", ""]
    return ["## Policies", "", "One evaluation episode of each run's best seed.", ""] + lines if lines else []


LOWER_IS_BETTER_WORDS = ("error", "distance", "dropped", "fell", "knocked", "lost", "diverged")
"""A metric whose name holds one of these is better when it falls (the primary metric's reading)."""


def eval_column(name: str) -> str:
    """``eval.csv``'s column of metric ``name`` (given with or without its ``eval/`` prefix)."""
    return name if name.startswith("eval/") else f"eval/{name}"


def primary_metric_lines(eval_rows: list[dict], name: str) -> list[str]:
    """The report's lead: ``name`` at the first and last evaluation (mean ± 95% CI over seeds) and each
    seed's change; raises ``ConfigError`` naming ``run.primary_metric`` if the run did not evaluate it."""
    metric = eval_column(name)
    if metric not in eval_rows[0]:
        known = ", ".join(k.removeprefix("eval/") for k in eval_rows[0] if k.startswith("eval/"))
        raise ConfigError(f"invalid config value for 'run.primary_metric': {name!r} is not an evaluation metric of this run; "
                          f"its metrics: {known}")  # fmt: skip
    iterations = sorted({row["iteration"] for row in eval_rows})
    first, last = iterations[0], iterations[-1]
    per_seed = {int(row["seed"]): {} for row in eval_rows}
    for row in eval_rows:
        if row["iteration"] in (first, last):
            per_seed[int(row["seed"])][row["iteration"]] = row[metric]
    _, mean, ci = by_iteration(eval_rows, metric)
    lower_is_better = any(word in metric for word in LOWER_IS_BETTER_WORDS)
    changes = [values[last] - values[first] for _, values in sorted(per_seed.items())]
    better = sum((c < 0) if lower_is_better else (c > 0) for c in changes)
    short = metric.removeprefix("eval/")
    return [
        f"**{short}** ({'lower' if lower_is_better else 'higher'} is better): {format_mean_ci(mean[0], ci[0])} at the first "
        f"evaluation, {format_mean_ci(mean[-1], ci[-1])} at the last (iteration {int(last)}); change per seed: "
        + ", ".join(f"{c:+.3f}" for c in changes) + f"; {better} of {len(changes)} seeds better.",
        "",
    ]  # fmt: skip


def write_report(run_dir: str, config: dict) -> str:
    """Writes ``learning_curve.png`` and ``report.md`` into ``run_dir``; returns the report path."""
    eval_rows = read_csv(os.path.join(run_dir, "eval.csv"))
    metrics = [m for m in REPORTED_METRICS if m in eval_rows[0]]
    primary = config["run"].get("primary_metric", "")
    primary_lines = primary_metric_lines(eval_rows, primary) if primary else []
    if primary:
        metrics = [eval_column(primary)] + [m for m in metrics if m != eval_column(primary)]
    plot_curves(eval_rows, metrics[:3], os.path.join(run_dir, "learning_curve.png"), config["name"])
    iterations = sorted({row["iteration"] for row in eval_rows})
    first, last = iterations[0], iterations[-1]
    seeds = sorted({int(row["seed"]) for row in eval_rows})

    lines = [
        f"# {config['name']}: {config['task_name']}",
        "",
        f"Seeds: {len(seeds)} (base seed {config['run']['seed']}); agent {config['agent_name']} with "
        f"{config['agent']['num_envs']} envs, {config['agent']['num_iterations']} iterations, "
        f"{int(eval_rows[-1]['env_steps'])} env steps per seed.",
        "Values: mean over seeds ± 95% confidence interval (Student t; n/a with one seed) of the "
        "deterministic-policy evaluation.",
        "",
    ]
    note = config["run"].get("report_note", "")
    if note:
        lines[2:2] = [note, ""]
    lines += primary_lines
    lines += [
        f"| metric | first evaluation (iteration {int(first)}) | last evaluation (iteration {int(last)}) |",
        "| --- | --- | --- |",
    ]
    for metric in metrics:
        _, mean, ci = by_iteration(eval_rows, metric)
        lines.append(f"| {metric.removeprefix('eval/')} | {format_mean_ci(mean[0], ci[0])} | {format_mean_ci(mean[-1], ci[-1])} |")
    lines += ["", "## Evaluations", "", "| iteration | env steps | " + " | ".join(m.removeprefix("eval/") for m in metrics) + " |"]
    lines.append("| --- | --- |" + " --- |" * len(metrics))
    columns = {m: by_iteration(eval_rows, m) for m in metrics}
    for index, iteration in enumerate(iterations):
        steps = columns[metrics[0]][0][index]
        cells = [format_mean_ci(columns[m][1][index], columns[m][2][index]) for m in metrics]
        lines.append(f"| {int(iteration)} | {int(steps)} | " + " | ".join(cells) + " |")
    train_path = os.path.join(run_dir, "train.csv")
    if os.path.exists(train_path):
        train_rows = read_csv(train_path)
        counts = {name: sum(float(r[name]) for r in train_rows if r.get(name) not in (None, ""))
                  for name in ("train/diverged", "train/skipped_updates") if name in train_rows[0]}  # fmt: skip
        if counts:
            lines += ["", "## Faults caught", "", "Summed over seeds and iterations: environment steps whose physics diverged "
                      "(that environment reset; `train/diverged`) and optimiser steps skipped for a non-finite gradient "
                      "(`train/skipped_updates`).", ""] + [f"- {name}: {value:.0f}" for name, value in counts.items()]  # fmt: skip
    timing_path = os.path.join(run_dir, "timing.json")
    if os.path.exists(timing_path):
        with open(timing_path) as f:
            timing = json.load(f)
        lines += ["", "## Timing", ""] + [f"- {k}: {v:.1f}" for k, v in sorted(timing.items())]
    lines += ["", "![learning curve](learning_curve.png)", ""]
    if os.path.exists(os.path.join(run_dir, "filmstrip.png")):
        lines += ["## Best seed's policy", "", "One evaluation episode of the seed with the highest final return.", "",
                  "![best policy](filmstrip.png)", ""]  # fmt: skip
    path = os.path.join(run_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path
