"""Benchmark suite: every registered task and agent; bare physics, task step and training.

    python benchmarks/suite.py --out suite.json --markdown suite.md --plots plots/     # GPU, everything
    python benchmarks/suite.py --tasks hand_block --agents ppo,sac --num-envs 1024,8192 --out hb.json
    python benchmarks/suite.py --tasks space_grasp --num-envs 2 --smoke --out tiny.json   # CPU, tiny

``--impls jax,warp`` measures every row of a task under each MJX physics implementation
(the task's ``impl``; a task that cannot run on one gives ``not_applicable`` rows with its
one-line reason), one table and plot per task and implementation.

Rows, each measured in its own child process (so that peak memory and a cold start
belong to that row alone), each rate the median of ``--repeats`` timed blocks after
warm-up:

- ``bare``: ``vmap(mjx.step)`` of the task's model, ``n_substeps`` physics steps per
  control step, in a ``lax.scan`` of ``--scan-steps`` control steps: the ceiling;
- ``task``: the training stack (``wrap_for_training``) with uniform random actions,
  the same scan;
- ``train``: the agent's jitted iteration at its default config with ``num_envs``
  set (``--smoke``: its ``smoke()`` config): env steps/s and gradient steps/s
  (``benchmarks/agent_throughput.py``), and ``first_iteration_s``, from building the
  agent to the end of its first iteration, with an empty compilation cache; at the
  ``--first-iteration-envs`` counts, for the agents of ``--first-iteration-agents``, a
  second child repeats that start with the cache the first one filled
  (``first_iteration_cached_s``);
- ``brax_ppo`` (tasks of ``--brax-tasks``): our PPO and Brax's ``ppo.train`` in one
  process with the same hyper-parameters (envs, unroll, minibatches, epochs, network
  sizes and activation, observation normalisation), env steps/s after compilation for
  both, and their ratio. Brax's figure is its ``training/sps`` of the last of
  ``--brax-epochs`` epochs of ``--iterations`` training steps, evaluations off: on jax
  0.10 and 0.11 Brax compiles its epoch twice (the second epoch's inputs arrive
  sharded unlike the first's), so the first two epochs include compilation. Starts:
  ``first_iteration_s`` is ours (building the agent to the end of its first iteration),
  ``brax_first_epoch_s`` runs from the call of ``ppo.train`` to the end of its first epoch
  (``--iterations`` training steps), and ``brax_first_iteration_s`` is that less the
  epoch's other training steps at the last epoch's rate: Brax's start to the end of its
  first training step. Ours runs first in the process, so Brax finds MuJoCo loaded but none
  of its programs compiled (a fresh persistent cache per row).

Every row records its date and ``--source`` (default: ``git describe`` of the checkout), and
the markdown lists, for a task whose rows mix measurements, which rows each gave.
Every row records its peak memory: the device's ``peak_bytes_in_use`` where the
backend reports it (GPU), else the process's maximum resident set size (CPU). A row
that runs out of device memory is recorded and the larger env counts of the same
measure skipped; an agent that cannot run a task is recorded with the reason once
(DQN needs a ``discrete_actions`` table). ``bc`` is not in the suite: it learns from
a dataset and steps no environment. ``residual_ppo`` acts around a freshly initialised
PPO policy of the default size (its forward pass is what costs, not its quality).

Each row's children get a fresh, empty persistent compilation cache, so that a start is
cold. ``--cache-dir DIR`` makes every child use DIR instead (rows record
``compilation_cache``: ``fresh`` or ``shared``): programs two rows share compile once
and a rerun finds them all, which is what a test of the suite's plumbing wants, but
``first_iteration_s`` then times a start with whatever DIR holds, not a cold one.

The ``--out`` JSON is read back at start: rows measured before on the same device are
kept and not measured again, so ``--time-budget-s`` runs the suite in chunks.
"""

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

AGENTS = ("ppo", "sac", "dqn", "residual_ppo")
KINDS = ("bare", "task", "train", "brax_ppo")
OUT_OF_MEMORY_MARKERS = ("RESOURCE_EXHAUSTED", "Out of memory", "out of memory")
ROW_FIELDS = {
    "bare": ("env_steps_per_second",),
    "task": ("env_steps_per_second",),
    "train": ("env_steps_per_second", "gradient_steps_per_second", "env_steps_per_iteration", "gradient_steps_per_iteration",
              "first_iteration_s"),
    "brax_ppo": ("env_steps_per_second", "brax_env_steps_per_second", "ours_over_brax", "first_iteration_s",
                 "brax_first_epoch_s", "brax_first_iteration_s"),
}  # fmt: skip
"""The figures an ``ok`` row of each kind holds, beside ``peak_memory_bytes`` and ``memory_source``."""


# -- the child: one measurement -----------------------------------------------------


def peak_memory() -> tuple[int, str]:
    import jax

    stats = jax.devices()[0].memory_stats() or {}
    if "peak_bytes_in_use" in stats:
        return int(stats["peak_bytes_in_use"]), "device"
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024, "host_rss"


def agent_config(spec: dict):
    from mjx_dex import agents

    config = agents.config_class(spec["agent"])()
    if spec["smoke"]:
        config = config.smoke()
    return dataclasses.replace(config, num_envs=spec["num_envs"])


def residual_base_dir(task, task_name: str, smoke: bool) -> str:
    """A run directory holding a freshly initialised PPO policy on ``task`` (residual PPO's base)."""
    import jax

    from mjx_dex import agents, policy
    from mjx_dex.config import to_dict

    config = agents.config_class("ppo")()
    config = config.smoke() if smoke else config
    base = agents.make("ppo", config, task, task.config.episode_length)
    seed_policies = jax.jit(jax.vmap(lambda key: base.policy(base.init(key))))(jax.random.split(jax.random.PRNGKey(0), 1))
    run_dir = tempfile.mkdtemp(prefix="suite_base_")
    config_dict = {"agent_name": "ppo", "agent": to_dict(config), "task_name": task_name, "task": to_dict(task.config)}
    policy.save(run_dir, config_dict, seed_policies)
    return run_dir


def measure_train(spec: dict, task) -> dict:
    import agent_throughput

    config = agent_config(spec)
    if spec["agent"] == "residual_ppo":
        config = dataclasses.replace(config, base_policy_dir=residual_base_dir(task, spec["task"], spec["smoke"]))
    if spec.get("first_iteration_only"):
        return {"first_iteration_s": agent_throughput.first_iteration(spec["agent"], task, task.config.episode_length, config)[2]}
    row = agent_throughput.measure(spec["agent"], task, task.config.episode_length, config, spec["iterations"],
                                   spec["repeats"], spec["warmup"])  # fmt: skip
    return {
        "env_steps_per_second": row["env_steps_per_second"], "gradient_steps_per_second": row["gradient_steps_per_second"],
        "env_steps_per_iteration": row["env_steps_per_iteration"], "gradient_steps_per_iteration": row["gradient_steps_per_iteration"],
        "first_iteration_s": row["first_iteration_s"],
    }  # fmt: skip


def measure_brax_ppo(spec: dict, task) -> dict:
    """Our PPO's iteration and Brax's ``ppo.train`` epoch, same hyper-parameters, one process."""
    import functools

    import agent_throughput
    from brax.training.agents.ppo import networks as brax_networks
    from brax.training.agents.ppo import train as brax_train
    from flax import linen

    from mjx_dex import brax_compat

    config = agent_config({**spec, "agent": "ppo"})
    ours = agent_throughput.measure("ppo", task, task.config.episode_length, config, spec["iterations"], spec["repeats"], 1)
    brax_compat.patch_jax()
    env_steps_per_training_step = config.num_envs * config.unroll_length
    epochs = spec["brax_epochs"]  # num_evals = epochs + 1: progress_fn after each epoch
    sps, epoch_ends_s = [], []

    def progress(step, metrics):
        if "training/sps" in metrics:
            sps.append(float(metrics["training/sps"]))
            epoch_ends_s.append(time.perf_counter() - start)

    start = time.perf_counter()
    brax_train.train(
        environment=task, wrap_env_fn=brax_compat.wrap_env_fn, episode_length=task.config.episode_length,
        num_timesteps=epochs * spec["iterations"] * env_steps_per_training_step, num_envs=config.num_envs,
        batch_size=config.num_envs // config.num_minibatches, num_minibatches=config.num_minibatches,
        unroll_length=config.unroll_length, num_updates_per_batch=config.num_epochs, num_evals=epochs + 1,
        num_eval_envs=config.num_eval_envs, normalize_observations=config.normalize_observations,
        discounting=config.discount, gae_lambda=config.gae_lambda, clipping_epsilon=config.clip_epsilon,
        learning_rate=config.learning_rate, entropy_cost=config.entropy_cost, vf_loss_coefficient=config.value_loss_coef,
        max_grad_norm=config.max_grad_norm, reward_scaling=config.reward_scaling, seed=0, run_evals=False,
        network_factory=functools.partial(
            brax_networks.make_ppo_networks, policy_obs_key=config.policy_obs_key, value_obs_key=config.value_obs_key,
            policy_hidden_layer_sizes=config.policy_hidden_sizes, value_hidden_layer_sizes=config.value_hidden_sizes,
            activation=getattr(linen, config.activation),
        ),
        progress_fn=progress,
    )  # fmt: skip
    steady_training_step_s = env_steps_per_training_step / sps[-1]
    return {"env_steps_per_second": ours["env_steps_per_second"], "brax_env_steps_per_second": sps[-1],
            "ours_over_brax": ours["env_steps_per_second"] / sps[-1], "brax_env_steps_per_second_per_epoch": sps,
            "first_iteration_s": ours["first_iteration_s"], "brax_first_epoch_s": epoch_ends_s[0],
            "brax_epoch_ends_s": epoch_ends_s,
            "brax_first_iteration_s": epoch_ends_s[0] - (spec["iterations"] - 1) * steady_training_step_s}  # fmt: skip


def run_child(spec: dict) -> dict:
    import jax

    import hand_throughput
    from mjx_dex import tasks

    jax.config.update("jax_compilation_cache_dir", spec["cache_dir"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    kind = spec["kind"]
    worlds = max(spec["num_envs"], agent_config(spec).num_eval_envs) if kind in ("train", "brax_ppo") else spec["num_envs"]
    impl = spec.get("impl", "jax")
    task = tasks.make(spec["task"], impl=impl, **({"warp_max_worlds": worlds} if impl == "warp" else {}))
    if kind == "bare":
        figures = {"env_steps_per_second": hand_throughput.bare_physics_rate(task, spec["num_envs"], spec["scan_steps"], spec["repeats"])}
    elif kind == "task":
        figures = {"env_steps_per_second": hand_throughput.wrapped_task_rate(task, spec["num_envs"], spec["scan_steps"], spec["repeats"])}
    elif kind == "train":
        figures = measure_train(spec, task)
    else:
        figures = measure_brax_ppo(spec, task)
    memory, source = peak_memory()
    return {**figures, "peak_memory_bytes": memory, "memory_source": source}


def probe() -> dict:
    import importlib.metadata

    import jax

    versions = {name: importlib.metadata.version(name) for name in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax")}
    return {"device": jax.devices()[0].device_kind, "platform": jax.devices()[0].platform, "versions": versions}


# -- the parent: which rows, in which child, what is kept ---------------------------


def call_child(payload: dict, timeout_s: float) -> tuple[str, dict | str]:
    """Runs this file on ``payload`` in a fresh process: ("ok", result) or (status, last error line)."""
    with tempfile.TemporaryDirectory() as scratch:
        result_path = os.path.join(scratch, "result.json")
        command = [sys.executable, os.path.abspath(__file__), "--child", json.dumps(payload), "--child-out", result_path]
        env = {**os.environ, "XLA_PYTHON_CLIENT_MEM_FRACTION": os.environ.get("XLA_PYTHON_CLIENT_MEM_FRACTION", "0.95")}
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, env=env)
        except subprocess.TimeoutExpired:
            return "timeout", f"no result within {timeout_s:.0f} s"
        if done.returncode == 0 and os.path.exists(result_path):
            with open(result_path) as f:
                return "ok", json.load(f)
        error = done.stderr.strip()
        if any(marker in error for marker in OUT_OF_MEMORY_MARKERS):
            return "out_of_memory", last_line(error)
        if "ConfigError" in error:
            return "not_applicable", last_line(error)
        return "error", last_line(error)


def last_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1][:400] if lines else ""


def planned_rows(args) -> list[dict]:
    """Every (kind, task, agent, num_envs) of the command line, in measuring order, under each
    physics implementation of ``--impls`` in turn for a task (Brax's row under ``jax`` only)."""
    rows = []
    for task in args.tasks:
        for impl in args.impls:
            for kind in ("bare", "task"):
                rows += [{"kind": kind, "task": task, "impl": impl, "agent": None, "num_envs": n} for n in args.num_envs]
            for agent in args.agents:
                rows += [{"kind": "train", "task": task, "impl": impl, "agent": agent, "num_envs": n} for n in args.num_envs]
        if task in args.brax_tasks and "jax" in args.impls:
            rows += [{"kind": "brax_ppo", "task": task, "impl": "jax", "agent": "ppo", "num_envs": n} for n in args.brax_envs]
    return rows


def impl_of(row: dict) -> str:
    return row.get("impl", "jax")  # rows saved before --impls were all MJX's JAX implementation


def row_key(row: dict) -> tuple:
    return row["device"], row["kind"], row["task"], impl_of(row), row["agent"], row["num_envs"]


def series_key(row: dict) -> tuple:
    return row["device"], row["kind"], row["task"], impl_of(row), row["agent"]


def task_groups(rows: list[dict]) -> list[tuple[str, str, str]]:
    """(task, impl, heading) of each table or plot, in the rows' order; ``jax`` rows keep the task's name alone."""
    pairs = dict.fromkeys((r["task"], impl_of(r)) for r in rows)
    return [(task, impl, task if impl == "jax" else f"{task} (impl {impl})") for task, impl in pairs]


def load_rows(path: str) -> list[dict]:
    if not path or not os.path.exists(path):
        return []
    with open(path) as f:
        return json.load(f)["rows"]


def save(path: str, environment: dict, rows: list[dict]) -> None:
    if path:
        with open(path + ".tmp", "w") as f:
            json.dump({"environment": environment, "rows": rows}, f, indent=2)
        os.replace(path + ".tmp", path)


def measure_row(plan: dict, args, environment: dict) -> dict:
    settings = {"scan_steps": args.scan_steps, "repeats": args.repeats, "iterations": args.iterations, "warmup": args.warmup,
                "smoke": args.smoke, "brax_epochs": args.brax_epochs}  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="suite_cache_") as fresh_cache_dir:
        spec = {**plan, **settings, "cache_dir": args.cache_dir or fresh_cache_dir}
        status, result = call_child(spec, args.row_timeout_s)
        row = {**plan, "device": environment["device"], "status": status, **settings,
               "compilation_cache": "shared" if args.cache_dir else "fresh",
               "date": environment["date"], "source": args.source}  # fmt: skip
        if status != "ok":
            return {**row, "reason": result}
        row.update(result)
        timed_start = plan["num_envs"] in args.first_iteration_envs and plan["agent"] in args.first_iteration_agents
        if plan["kind"] == "train" and timed_start:
            status, cached = call_child({**spec, "first_iteration_only": True}, args.row_timeout_s)
            row["first_iteration_cached_s"] = cached["first_iteration_s"] if status == "ok" else None
    return row


def run_suite(args) -> list[dict]:
    start = time.perf_counter()
    status, environment = call_child({"probe": True}, args.row_timeout_s)
    if status != "ok":
        raise SystemExit(f"the probe child failed: {environment}")
    environment["date"] = time.strftime("%Y-%m-%d")
    rows = load_rows(args.out)
    done = {row_key(r) for r in rows}
    stopped_series = {series_key(r) for r in rows if r["status"] in ("out_of_memory", "not_applicable")}
    plan = planned_rows(args)
    for index, planned in enumerate(plan):
        planned_row = {**planned, "device": environment["device"]}
        if row_key(planned_row) in done or series_key(planned_row) in stopped_series:
            continue
        if args.time_budget_s and time.perf_counter() - start > args.time_budget_s:
            left = sum(row_key({**p, "device": environment["device"]}) not in done for p in plan[index:])
            print(f"time budget of {args.time_budget_s:.0f} s spent: {left} planned rows left; rerun with the same --out", flush=True)
            break
        row = measure_row(planned, args, environment)
        rows.append(row)
        if row["status"] in ("out_of_memory", "not_applicable"):
            stopped_series.add(series_key(row))
        print(json.dumps(row), flush=True)
        save(args.out, environment, rows)
    save(args.out, environment, rows)
    rows = [r for r in rows if r["device"] == environment["device"]]
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(markdown(environment, rows))
    if args.plots:
        plot_scaling(rows, args.plots)
    return rows


# -- reports ------------------------------------------------------------------------


def rate(rows: list[dict], kind: str, task: str, agent: str | None, num_envs: int) -> str:
    for r in rows:
        if (r["kind"], r["task"], r["agent"], r["num_envs"]) == (kind, task, agent, num_envs):
            return f"{r['env_steps_per_second']:,.0f}" if r["status"] == "ok" else r["status"].replace("_", " ")
    return "-"


def provenance(row: dict) -> str:
    return f"{row.get('date', 'undated')}, {row.get('source', 'unknown source')}"


def provenance_lines(task_rows: list[dict]) -> list[str]:
    """Where a task's rows come from more than one measurement (date, source), which rows each one gave."""
    groups: dict[str, list[str]] = {}
    for r in task_rows:
        groups.setdefault(provenance(r), []).append(f"{r['kind']}{'' if r['agent'] is None else ' ' + r['agent']} {r['num_envs']}")
    if len(groups) < 2:
        return []
    return ["", "Rows from different measurements (compare rates within one):", ""] + [
        f"- {where}: {', '.join(names)}" for where, names in groups.items()
    ]


def markdown(environment: dict, rows: list[dict]) -> str:
    """One table per task: env steps/s per env count for each measure, then the training rows' details."""
    versions = ", ".join(f"{k} {v}" for k, v in environment["versions"].items())
    lines = [f"Device: {environment['device']} ({environment['platform']}); {versions}; {environment['date']}.", ""]
    if any(r.get("compilation_cache") == "shared" for r in rows):
        lines += ["The rows shared one compilation cache (`--cache-dir`): first-iteration times are not cold starts.", ""]
    for task, impl, heading in task_groups(rows):
        task_rows = [r for r in rows if (r["task"], impl_of(r)) == (task, impl)]
        agents = list(dict.fromkeys(r["agent"] for r in task_rows if r["kind"] == "train"))
        counts = sorted({r["num_envs"] for r in task_rows if r["kind"] != "brax_ppo"})
        lines += [f"### {heading}", "", "env steps/s:", "",
                  "| envs | bare mjx.step | task step | task / bare | " + " | ".join(agents) + " |",
                  "| ---: | ---: | ---: | ---: |" + " ---: |" * len(agents)]  # fmt: skip
        for n in counts:
            bare = next((r for r in task_rows if (r["kind"], r["num_envs"], r["status"]) == ("bare", n, "ok")), None)
            wrapped = next((r for r in task_rows if (r["kind"], r["num_envs"], r["status"]) == ("task", n, "ok")), None)
            ratio = f"{wrapped['env_steps_per_second'] / bare['env_steps_per_second']:.3f}" if bare and wrapped else "-"
            cells = [rate(task_rows, "bare", task, None, n), rate(task_rows, "task", task, None, n), ratio]
            cells += [rate(task_rows, "train", task, a, n) for a in agents]
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
        train = [r for r in task_rows if r["kind"] == "train"]
        if train:
            lines += ["", "| agent | envs | status | gradient steps/s | first iteration cold s | with cache s | peak memory GiB |",
                      "| --- | ---: | --- | ---: | ---: | ---: | ---: |"]  # fmt: skip
            for r in train:
                if r["status"] != "ok":
                    lines.append(f"| {r['agent']} | {r['num_envs']} | {r['status']}: {r.get('reason', '')} | - | - | - | - |")
                    continue
                cached = r.get("first_iteration_cached_s")
                lines.append(f"| {r['agent']} | {r['num_envs']} | ok | {r['gradient_steps_per_second']:,.1f} | "
                             f"{r['first_iteration_s']:.1f} | {'-' if cached is None else f'{cached:.1f}'} | "
                             f"{r['peak_memory_bytes'] / 2**30:.2f} ({r['memory_source']}) |")  # fmt: skip
        lines += provenance_lines(task_rows)
        brax = [r for r in task_rows if r["kind"] == "brax_ppo"]
        if brax:
            lines += ["", "| PPO vs Brax ppo.train (one process) | envs | ours env steps/s | Brax env steps/s | ours / Brax "
                      "| ours first iteration s | Brax first iteration s (first epoch s) |",
                      "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
            for r in brax:
                if r["status"] != "ok":
                    lines.append(f"| {r['status']}: {r.get('reason', '')} | {r['num_envs']} | - | - | - | - | - |")
                    continue
                ours_start = f"{r['first_iteration_s']:.1f}" if "first_iteration_s" in r else "-"
                brax_start = f"{r['brax_first_iteration_s']:.1f} ({r['brax_first_epoch_s']:.1f})" if "brax_first_epoch_s" in r else "-"
                lines.append(f"| same hyper-parameters | {r['num_envs']} | {r['env_steps_per_second']:,.0f} | "
                             f"{r['brax_env_steps_per_second']:,.0f} | {r['ours_over_brax']:.3f} | {ours_start} | {brax_start} |")  # fmt: skip
        lines.append("")
    return "\n".join(lines)


def plot_scaling(rows: list[dict], directory: str) -> list[str]:
    """``DIRECTORY/scaling_TASK.png``: env steps/s against envs (log-log), one line per measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(directory, exist_ok=True)
    paths = []
    for task, impl, heading in task_groups(rows):
        figure, axis = plt.subplots(figsize=(5.6, 3.8))
        group = [r for r in rows if (r["task"], impl_of(r)) == (task, impl)]
        series = dict.fromkeys((r["kind"], r["agent"]) for r in group if r["kind"] != "brax_ppo")
        for kind, agent in series:
            points = sorted((r["num_envs"], r["env_steps_per_second"]) for r in group
                            if (r["kind"], r["agent"], r["status"]) == (kind, agent, "ok"))  # fmt: skip
            if points:
                axis.plot(*zip(*points), marker="o", label={"bare": "bare mjx.step", "task": "task step"}.get(kind, f"{agent} training"))
        axis.set_xscale("log", base=2)
        axis.set_yscale("log")
        axis.set_xlabel("environments")
        axis.set_ylabel("env steps/s")
        axis.set_title(heading)
        axis.grid(alpha=0.3, which="both")
        axis.legend(fontsize=8)
        figure.tight_layout()
        path = os.path.join(directory, f"scaling_{task}.png" if impl == "jax" else f"scaling_{task}_{impl}.png")
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths


def source_revision() -> str:
    """``git describe --always --dirty`` of the checkout holding this file, or "unknown" (no git, no repository)."""
    try:
        described = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=os.path.dirname(os.path.abspath(__file__)),
                                   capture_output=True, text=True, timeout=10)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return described.stdout.strip() if described.returncode == 0 and described.stdout.strip() else "unknown"


def parse_args(argv=None):
    from mjx_dex import tasks

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="all", help="comma-separated task names, or all")
    parser.add_argument("--agents", default=",".join(AGENTS), help=f"comma-separated among {', '.join(AGENTS)}")
    parser.add_argument("--num-envs", default="1024,4096,8192,16384,32768")
    parser.add_argument("--impls", default="jax", help="comma-separated MJX physics implementations among jax, warp (each task's impl)")
    parser.add_argument("--first-iteration-envs", default="8192", help="env counts whose start is also timed with the cache")
    parser.add_argument("--first-iteration-agents", default=",".join(AGENTS), help="agents whose start is also timed with the cache")
    parser.add_argument("--cache-dir", default="", help="one compilation cache for every child (default: a fresh one per row)")
    parser.add_argument("--brax-tasks", default="hand_block,kinesthetic_rotate", help="tasks with the Brax ppo.train row; empty: none")
    parser.add_argument("--brax-envs", default="8192")
    parser.add_argument("--brax-epochs", type=int, default=3, help="Brax training epochs of --iterations steps; the last is timed")
    parser.add_argument("--scan-steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=5, help="training iterations per timed block")
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--smoke", action="store_true", help="agents at their smoke() configs (CPU test size)")
    parser.add_argument("--row-timeout-s", type=float, default=600.0)
    parser.add_argument("--time-budget-s", type=float, default=0.0, help="start no row after this many seconds (0: no limit)")
    parser.add_argument("--out", default="suite.json")
    parser.add_argument("--markdown", default="")
    parser.add_argument("--plots", default="", help="directory for the scaling plots")
    parser.add_argument("--source", default=None,
                        help="what was measured, kept in every new row (default: `git describe` of this checkout, else 'unknown')")
    args = parser.parse_args(argv)
    if args.source is None:
        args.source = source_revision()
    args.tasks = tasks.list_tasks() if args.tasks == "all" else args.tasks.split(",")
    for name in args.tasks:
        if name not in tasks.list_tasks():
            parser.error(f"--tasks: unknown task {name!r}; known: {', '.join(tasks.list_tasks())}")
    args.impls = [i for i in args.impls.split(",") if i]
    for impl in args.impls:
        if impl not in ("jax", "warp"):
            parser.error(f"--impls: {impl!r} is not among jax, warp")
    args.agents = [a for a in args.agents.split(",") if a]
    args.first_iteration_agents = [a for a in args.first_iteration_agents.split(",") if a]
    for flag, names in (("--agents", args.agents), ("--first-iteration-agents", args.first_iteration_agents)):
        for name in names:
            if name not in AGENTS:
                parser.error(f"{flag}: {name!r} is not among {', '.join(AGENTS)}")
    numbers = {}
    for flag in ("num_envs", "first_iteration_envs", "brax_envs"):
        try:
            numbers[flag] = [int(n) for n in getattr(args, flag).split(",") if n]
        except ValueError:
            parser.error(f"--{flag.replace('_', '-')}: comma-separated integers, got {getattr(args, flag)!r}")
        if any(n < 1 for n in numbers[flag]):
            parser.error(f"--{flag.replace('_', '-')}: env counts must be >= 1")
    args.num_envs, args.first_iteration_envs, args.brax_envs = numbers["num_envs"], numbers["first_iteration_envs"], numbers["brax_envs"]
    args.brax_tasks = [t for t in args.brax_tasks.split(",") if t]
    return args


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        payload = json.loads(argv[1])
        result = probe() if payload.get("probe") else run_child(payload)
        with open(argv[3], "w") as f:
            json.dump(result, f)
        return
    run_suite(parse_args(argv))


if __name__ == "__main__":
    main()
