"""Runs an ``Experiment`` of any registered agent: jitted iterations, evaluation, logs,
checkpoints, report.

The runner knows agents only through their protocol (``mjx_dex.agents.base``). Seeds
are trained together: the agent state carries a leading seed axis and the iteration
is ``jit(vmap(agent.iteration))``, so 1..N seeds share one compilation. The
environments are split over ``run.num_devices`` devices (``mjx_dex.sharding``).
Everything the next iteration needs is in the agent state, and evaluation keys are
derived from (seed, iteration), so a run resumed from a checkpoint continues exactly
as the uninterrupted run would. A finished run also saves its policy
(``RUN_DIR/policy``, ``mjx_dex.policy``). Run directories written before agents were named
(a ``ppo`` config section, no ``agent_name``) are read as PPO runs (``upgrade_config``).

Compiled programs are reused: ``trainer_for(config)`` keeps the trainers of the last
``TRAINERS_KEPT`` configs and returns one again while the programs a config defines stay
the same (runs that differ only in length, seed or recording, a resume, the evaluation
after training, an experiment that comes back to an earlier run). A kept trainer holds
its compiled executables, which outlive the cache clearing below. A new trainer starts
from cleared JAX caches (``jax.clear_caches``): how JAX
lowers a program depends on what its in-memory trace caches already hold (equal
nested jaxprs are shared or duplicated as separate functions), so without the clear
the same program lowers to differently named modules in different processes and
misses the persistent compilation cache. From cleared caches it lowers to the same
module in any process (tests, notebooks, a resumed run), and the cache serves it.
"""

import collections
import concurrent.futures
import csv
import dataclasses
import datetime
import json
import os
import shutil
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from mjx_dex import agents, policy, tasks
from mjx_dex.agents import acting
from mjx_dex.checkpoint import Checkpointer, check_compatible
from mjx_dex.config import from_dict, to_dict
from mjx_dex.sharding import DataParallel, make_mesh
from mjx_dex.task import on_warp, sized_for
from mjx_dex.experiments import report
from mjx_dex.experiments.configs import Experiment, RunConfig

# Run fields that may change when resuming (how the run is recorded); the agent's
# config names its own (``RESUMABLE_FIELDS``, e.g. ``num_iterations``).
RESUMABLE_RUN_FIELDS = ("eval_every", "checkpoint_every", "output_dir", "progress", "stop_after_s", "num_devices", "filmstrip",
                        "primary_metric", "report_note")
COMPARED_SECTIONS = ["name", "task_name", "task", "agent_name", "agent", "run"]


def build_agent(config):
    task = tasks.make(config.task_name, sized_for(config.task, config.worlds))
    return agents.make(config.agent_name, config.agent, task, config.task.episode_length)


def upgrade_config(config_dict: dict) -> dict:
    """A saved config in today's layout: one written before agents were named holds its
    PPO config under ``ppo`` and no ``agent_name``; it is read as ``agent_name="ppo"``.
    Fields added since the run was saved take their defaults (the task and agent sections
    are read back through their dataclasses), so such a run still compares equal to the
    same training today."""
    if "ppo" in config_dict and "agent" not in config_dict:
        upgraded = {k: v for k, v in config_dict.items() if k != "ppo"}
        config_dict = {**upgraded, "agent_name": "ppo", "agent": config_dict["ppo"]}
    sections = {"task": lambda: type(tasks.default_config(config_dict["task_name"])),
                "agent": lambda: agents.config_class(config_dict["agent_name"])}  # fmt: skip
    for section, config_type in sections.items():
        try:
            config_dict = {**config_dict, section: to_dict(from_dict(config_type(), config_dict[section]))}
        except (KeyError, TypeError, ValueError):
            pass  # not an agent run's config, or a field since removed: compared as saved
    agent = config_dict.get("agent")
    if isinstance(agent, dict) and agent.get("multi_critic") is False and agent.get("normalize_head_advantages"):
        # saved when the default was True (before issue 42); without multi_critic it is never read
        config_dict = {**config_dict, "agent": {**agent, "normalize_head_advantages": False}}
    return config_dict


def saved_experiment(run_dir: str) -> Experiment:
    """The run's ``config.json`` as the typed ``Experiment`` it was trained from."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.exists(path):
        raise FileNotFoundError(f"{run_dir}: no config.json; not a run directory of experiments.run")
    with open(path) as f:
        saved = upgrade_config(json.load(f))
    task = from_dict(type(tasks.default_config(saved["task_name"])), saved["task"])
    agent = from_dict(agents.config_class(saved["agent_name"]), saved["agent"])
    return Experiment(saved["name"], saved["task_name"], task, saved["agent_name"], agent, from_dict(RunConfig, saved["run"]))


clock = time.monotonic
"""The clock (seconds) every deadline of the runner and of ``experiments.reproduce`` reads; tests replace it."""
REPORT_RESERVE_S = 5.0
"""Seconds a run's deadline keeps for what follows its last checkpoint: the policy, timing and
report files (about 1 s for a run's report on a 2-core CPU; the rest is margin)."""
CHECKPOINT_BYTES_PER_S = 1e8
"""Until a run has timed a checkpoint save of its own, a save is expected to write its state at this
rate (an assumption: a replay agent's state is gigabytes; every save then times itself)."""


RUN_END_HOOKS: list = []
"""Callables ``hook(run_dir)`` called after each run has written its files (``experiments.reproduce``
records its progress file there, so a process killed later loses no finished run's seconds)."""


def process_age_s() -> float:
    """Seconds since this process started (Linux ``/proc``; 0 where it cannot be read), so that a
    deadline given to a command counts from the command's start, imports and JAX start included."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])  # field 22, starttime, in clock ticks
        with open("/proc/uptime") as f:
            uptime_s = float(f.read().split()[0])
        return max(0.0, uptime_s - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


def time_for_another_iteration(elapsed_s: float, limit_s: float, iteration_s: float, evaluation_s: float,
                               checkpoint_s: float, saves_now: bool, evaluates_next: bool) -> bool:
    """Whether a run at ``elapsed_s`` of its ``limit_s`` can train one more iteration and still stop
    inside it: this iteration's own checkpoint (if ``saves_now``), the next iteration, its
    evaluation (if ``evaluates_next``), the checkpoint it stops with and ``REPORT_RESERVE_S``,
    each at the last measured duration."""
    needed = (checkpoint_s if saves_now else 0.0) + iteration_s + (evaluation_s if evaluates_next else 0.0)
    return elapsed_s + needed + checkpoint_s + REPORT_RESERVE_S <= limit_s


def seed_keys(config) -> jax.Array:
    return jnp.stack([jax.random.PRNGKey(config.run.seed + i) for i in range(config.run.num_seeds)])


def _comparable(config_dict: dict, agent_resumable: tuple[str, ...]) -> dict:
    comparable = json.loads(json.dumps(upgrade_config(config_dict)))
    for section, names in (("agent", agent_resumable), ("run", RESUMABLE_RUN_FIELDS)):
        for name in names:
            comparable.get(section, {}).pop(name, None)
    return comparable


def check_resumable(saved_config: dict, config) -> None:
    """Raises ``CheckpointMismatch``, naming the fields, unless a run saved with
    ``saved_config`` may be resumed as ``config`` (differences only in resumable fields;
    a run of another agent is refused by its ``agent_name``)."""
    resumable = type(config.agent).RESUMABLE_FIELDS
    check_compatible(_comparable(saved_config, resumable), _comparable(to_dict(config), resumable), COMPARED_SECTIONS)


def same_training(saved_config: dict, config) -> bool:
    """Whether ``saved_config`` (a run's config.json) describes the training ``config``
    describes: equal up to how the run is recorded, and the same number of iterations."""
    current, saved = to_dict(config), upgrade_config(saved_config)
    resumable = type(config.agent).RESUMABLE_FIELDS
    return _comparable(saved, resumable) == _comparable(current, resumable) and (
        saved.get("agent", {}).get("num_iterations") == current["agent"]["num_iterations"]
    )


def eval_keys(config, iteration: int) -> jax.Array:
    """Evaluation keys of each seed at ``iteration``: a function of the seed itself (``run.seed + i``)
    and the iteration, so resumes repeat them and seed s meets the same episodes in every run
    that trains it, whichever batch it is in (the pairing of a comparison across calls)."""
    base = jax.random.PRNGKey(1_000_003)
    return jax.vmap(lambda k: jax.random.fold_in(k, iteration))(
        jnp.stack([jax.random.fold_in(base, config.run.seed + i) for i in range(config.run.num_seeds)])
    )


class Trainer:
    """Holds the jitted functions of one experiment; their agent state has a seed axis.

    Build it with ``trainer_for``, which reuses the compiled programs (module docstring)."""

    def __init__(self, config):
        self.agent = build_agent(config)
        parallel = DataParallel(self.agent, make_mesh(config.run.num_devices), vmap_init=on_warp(config.task))
        self.init, self.iteration, self.evaluate = parallel.init, parallel.iteration, parallel.evaluate
        self._parallel = parallel
        self._jitted = (parallel.iteration, parallel.evaluate)
        self._compiled_types = None
        self._kept = {}

    def abstract_state(self, keys):
        """Shapes, dtypes and shardings of ``init(keys)`` (traced once per shape of ``keys``)."""
        return self.keep(("abstract_state", *_types(keys)), lambda: self._parallel.abstract_state(keys))

    def keep(self, name, build):
        """``build()``, once per ``name``, kept as long as this trainer is: what is costly to
        build again, such as a program an experiment compiles around the trainer's agent."""
        if name not in self._kept:
            self._kept[name] = build()
        return self._kept[name]

    def start(self, keys, evaluation_keys, restore=None):
        """The state a run starts from, ``init(keys)`` or ``restore(init(keys))`` (a checkpoint),
        with ``iteration`` and ``evaluate`` compiled for it.

        The first call traces and lowers the programs one after another, in one order (init,
        evaluate, iteration), so their modules and persistent-cache keys are those of any
        other process, and XLA compiles them at once (it releases the GIL; the quickstart's
        first iteration comes about 14% sooner on the 2-core CPU: benchmarks/runner_start.py).
        A fresh run lowers the iteration and the evaluation for the abstract state ``init``
        will return, so all three overlap; a resumed one compiles them for the restored state. The compiled
        executables then replace the jitted functions while states keep the types they were
        compiled for; a state of other types (weak types, say: a checkpoint does not store
        them) goes back to the jitted functions, which compile for it."""
        if self._compiled_types is None:
            state = self._compile(keys, evaluation_keys, restore)
        else:
            state = self.init(keys)
            state = restore(state) if restore else state
        if _types(state) != self._compiled_types:
            self.iteration, self.evaluate = self._jitted
        return state

    def _compile(self, keys, evaluation_keys, restore):
        with concurrent.futures.ThreadPoolExecutor(3) as pool:
            if restore:
                state = restore(self.init(keys))
                like, init = state, None
            else:
                init = pool.submit(self.init.lower(keys).compile)
                like = self.abstract_state(keys)
            evaluate = pool.submit(self.evaluate.lower(like, evaluation_keys).compile)
            iteration = pool.submit(self.iteration.lower(like).compile)
            if init is not None:
                self.init = init.result()
                state = self.init(keys)
            compiled_evaluate, compiled_iteration = evaluate.result(), iteration.result()
        self._compiled_types = _types(like)
        if _types(compiled_iteration.out_info[0]) == self._compiled_types:
            self.evaluate, self.iteration = compiled_evaluate, compiled_iteration
        return state


def _types(tree) -> list[tuple]:
    return [(leaf.shape, leaf.dtype, getattr(leaf, "weak_type", False)) for leaf in jax.tree.leaves(tree)]


def program_key(config) -> tuple:
    """What a config's compiled programs depend on: task, agent and its config up to the run
    length, number of seeds (the vmapped axis) and devices."""
    return (config.task_name, config.task, config.agent_name, dataclasses.replace(config.agent, num_iterations=0),
            config.run.num_seeds, config.run.num_devices)  # fmt: skip


TRAINERS_KEPT = 8
"""How many trainers ``trainer_for`` keeps, the least recently used dropped first."""

_trainers: collections.OrderedDict[tuple, Trainer] = collections.OrderedDict()


def trainer_for(config) -> Trainer:
    """The trainer of ``config``: a kept one if its programs are the same, else a new one
    built from cleared JAX caches (module docstring)."""
    key = program_key(config)
    if key in _trainers:
        _trainers.move_to_end(key)
        return _trainers[key]
    while len(_trainers) >= TRAINERS_KEPT:
        _trainers.popitem(last=False)
    jax.clear_caches()
    _trainers[key] = Trainer(config)
    return _trainers[key]


def _append_csv(path: str, rows: list[dict]) -> None:
    if not rows:
        return
    exists = os.path.exists(path)
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        if not exists:
            writer.writeheader()
        writer.writerows(rows)


def _truncate_csv(path: str, last_iteration: int) -> None:
    """Drops rows logged after the checkpoint a run resumes from."""
    if not os.path.exists(path):
        return
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= last_iteration]
    os.remove(path)
    _append_csv(path, rows)


def _per_seed_rows(iteration: int, env_steps: int, metrics: dict, first_seed: int) -> list[dict]:
    """One CSV row per seed of the batch; its ``seed`` is the seed itself, ``first_seed`` + index."""
    host = jax.device_get(metrics)
    num_seeds = len(next(iter(host.values())))
    return [
        {"iteration": iteration, "env_steps": env_steps, "seed": first_seed + s, **{k: float(v[s]) for k, v in sorted(host.items())}}
        for s in range(num_seeds)
    ]


def new_run_dir(output_dir: str, name: str) -> str:
    """A fresh, timestamped ``output_dir/name/TIMESTAMP`` directory."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    run_dir = os.path.abspath(os.path.join(output_dir, name, stamp))
    os.makedirs(run_dir)
    return run_dir


def open_experiment_dir(config, resume: str | None) -> str:
    """The directory of a multi-run experiment (``resume``'s, or a new one) with its config.json written."""
    experiment_dir = os.path.abspath(resume.rstrip("/")) if resume else new_run_dir(config.run.output_dir, config.name)
    with open(os.path.join(experiment_dir, "config.json"), "w") as f:
        json.dump(to_dict(config), f, indent=2, sort_keys=True)
    return experiment_dir


def train_unless_complete(config, run_dir: str, stop_after_s: float) -> None:
    """Trains ``config`` in ``run_dir``, resuming its checkpoint if it has one; a finished run is
    left as it is, and an unfinished one without checkpoints (copied back from another machine
    without them) is trained again from the start. ``stop_after_s`` > 0 overrides the run's own
    time limit."""
    if os.path.isdir(run_dir) and is_complete(run_dir, config):
        return
    if stop_after_s > 0:
        config = dataclasses.replace(config, run=dataclasses.replace(config.run, stop_after_s=stop_after_s))
    if os.path.isdir(os.path.join(run_dir, "checkpoints")):
        run(config, resume=run_dir)
        return
    if os.path.isdir(run_dir):
        print(f"warning: {run_dir} holds neither a checkpoint nor its final evaluation (copied back unfinished); "
              "training it again from the start", file=sys.stderr)  # fmt: skip
        shutil.rmtree(run_dir)
    run(config, run_dir=run_dir)


def train_runs(runs, stop_after_s: float, start: float, each_needs_the_last: bool = False, fit_runs: bool = False) -> None:
    """Trains the ``(run_dir, experiment)`` pairs of a multi-run experiment in order: finished
    ones (``holds_final_evaluation``) are skipped, unfinished ones resumed, all within
    ``stop_after_s`` seconds since ``start`` (on ``clock``; 0: no limit); no run starts after one
    its deadline stopped (which leaves at most an iteration's worth of time). With
    ``each_needs_the_last``, it stops at the first run that did not finish (a later run
    needs its result); with ``fit_runs``, before a run that the time left cannot fit as it
    fitted the longest run this call trained (runs of one size, whose cut run is lost where
    checkpoints do not travel)."""
    longest_s = 0.0
    for run_dir, experiment in runs:
        if holds_final_evaluation(run_dir, experiment):
            continue
        remaining = stop_after_s - (clock() - start)
        if stop_after_s > 0 and remaining <= 0:
            break
        if stop_after_s > 0 and fit_runs and remaining < longest_s:
            print(f"{remaining:.0f} s left, the longest run took {longest_s:.0f} s: stopping before {run_dir}", flush=True)
            break
        began = clock()
        train_unless_complete(experiment, run_dir, remaining if stop_after_s > 0 else 0.0)
        longest_s = max(longest_s, clock() - began)
        cut = stop_after_s > 0 and not holds_final_evaluation(run_dir, experiment)
        if cut or (each_needs_the_last and not is_complete(run_dir, experiment)):
            break  # a run its deadline stopped leaves too little time to start another


def all_finished(runs) -> bool:
    """Whether every ``(run_dir, experiment)`` pair holds its final evaluation (a multi-run experiment's ``finished``)."""
    return all(holds_final_evaluation(run_dir, experiment) for run_dir, experiment in runs)


def is_complete(run_dir: str, config) -> bool:
    """Whether ``run_dir`` holds a checkpoint at the config's final iteration."""
    checkpoints = os.path.join(run_dir, "checkpoints")
    return os.path.isdir(checkpoints) and Checkpointer(checkpoints).latest_step() == config.agent.num_iterations


def run(config, resume: str | None = None, run_dir: str | None = None) -> str:
    """Trains (or resumes) ``config``; returns the run directory.

    ``run_dir`` names the directory of a new run (default: output_dir/name/TIMESTAMP).
    With ``run.stop_after_s`` the run checkpoints and returns early; ``is_complete``
    tells whether it reached its last iteration.
    """
    config_dict = to_dict(config)
    if resume:
        run_dir = os.path.abspath(resume.rstrip("/"))
        if os.path.basename(run_dir) == "checkpoints":
            run_dir = os.path.dirname(run_dir)
        checkpointer = Checkpointer(os.path.join(run_dir, "checkpoints"))
        check_resumable(checkpointer.restore_config(), config)
    else:
        if run_dir:
            run_dir = os.path.abspath(run_dir)
            os.makedirs(run_dir)
        else:
            run_dir = new_run_dir(config.run.output_dir, config.name)
        checkpointer = Checkpointer(os.path.join(run_dir, "checkpoints"))
    with open(os.path.join(run_dir, "config.json"), "w") as f:
        json.dump(config_dict, f, indent=2, sort_keys=True)

    start = clock()
    trainer = trainer_for(config)
    train_state = trainer.start(seed_keys(config), eval_keys(config, 0), checkpointer.restore_state if resume else None)
    if resume:
        for path in checkpointer.set_aside_unreadable():
            print(f"warning: resuming from iteration {checkpointer.restored_step}; the unreadable checkpoint is now {path}",
                  file=sys.stderr)  # fmt: skip
    first_iteration = int(train_state.iteration[0])
    for name in ("train.csv", "eval.csv"):
        _truncate_csv(os.path.join(run_dir, name), first_iteration)

    from tensorboardX import SummaryWriter

    writer = SummaryWriter(os.path.join(run_dir, "tensorboard"))
    steps_per_iteration = config.agent.env_steps_per_iteration * config.run.num_seeds

    def log(csv_name: str, iteration: int, metrics: dict) -> dict:
        rows = _per_seed_rows(iteration, iteration * config.agent.env_steps_per_iteration, metrics, config.run.seed)
        _append_csv(os.path.join(run_dir, csv_name), rows)
        means = {k: float(np.mean([r[k] for r in rows])) for k in metrics}
        for k, v in means.items():
            writer.add_scalar(k, v, iteration * config.agent.env_steps_per_iteration)
        return means

    total = config.agent.num_iterations
    final_evaluation = {}
    state_bytes = sum(leaf.nbytes for leaf in jax.tree.leaves(train_state) if hasattr(leaf, "nbytes"))
    # the last measured duration of each part of an iteration (time_for_another_iteration); a
    # resumed chunk starts from its previous chunk's, since it evaluates nothing before iterating
    durations = {"iteration_s": 0.0, "evaluation_s": 0.0, "checkpoint_s": state_bytes / CHECKPOINT_BYTES_PER_S}
    if resume and os.path.exists(os.path.join(run_dir, "timing.json")):
        with open(os.path.join(run_dir, "timing.json")) as f:
            previous = json.load(f)
        durations.update({name: previous[f"last_{name}"] for name in durations if f"last_{name}" in previous})

    def evaluate(iteration: int) -> dict:
        began = clock()
        metrics = dict(trainer.evaluate(train_state, eval_keys(config, iteration)))
        if iteration == total:
            final_evaluation.update(metrics)
        metrics.pop(acting.EPISODE_KEY, None)
        means = log("eval.csv", iteration, metrics)
        durations["evaluation_s"] = clock() - began
        return means

    def save(iteration: int) -> None:
        began = clock()
        checkpointer.save(iteration, train_state, config_dict)
        durations["checkpoint_s"] = clock() - began

    if first_iteration == 0:
        evaluate(0)
    bar = tqdm(total=total, initial=first_iteration, disable=not config.run.progress, unit="it", dynamic_ncols=True)
    # Training rate: the iterations after this chunk's first (which holds the compilation),
    # each timed from its call to its logged metrics, so evaluations and checkpoints are out.
    timing, postfix, faults = {}, {}, {}
    timed_iterations, timed_s = 0, 0.0
    out_of_time = False
    for iteration in range(first_iteration + 1, total + 1):
        iteration_start = clock()
        train_state, metrics = trainer.iteration(train_state)
        means = log("train.csv", iteration, metrics)
        now = clock()
        durations["iteration_s"] = now - iteration_start
        if iteration == first_iteration + 1:
            timing["seconds_to_first_iteration"] = now - start
        else:
            timed_iterations, timed_s = timed_iterations + 1, timed_s + (now - iteration_start)
            timing["env_steps_per_second"] = steps_per_iteration * timed_iterations / timed_s
            postfix["steps/s"] = f"{steps_per_iteration / (now - iteration_start):.0f}"
        for name, label in (("train/diverged", "diverged"), ("train/skipped_updates", "skipped")):
            faults[label] = faults.get(label, 0.0) + means.get(name, 0.0) * config.run.num_seeds
            if faults[label] > 0:
                postfix[label] = f"{faults[label]:.0f}"
        for name, value in means.items():  # each value head's share of the combined advantage (multi-critic)
            if name.startswith("train/advantage_share/") and len(getattr(config.agent, "value_heads", ())) > 1:
                postfix[f"share_{name.rsplit('/', 1)[1]}"] = f"{value:.2f}"
        if means["train/episodes"] > 0:  # keep the last finished episodes' values otherwise
            postfix["return"] = f"{means['episode_end/episode/return']:.2f}"
            if "episode_end/success" in means:
                postfix["success"] = f"{means['episode_end/success']:.2f}"
        bar.set_postfix(postfix)
        bar.update(1)
        if iteration % config.run.eval_every == 0 or iteration == total:
            evaluate(iteration)
        saves_now = iteration % config.run.checkpoint_every == 0 or iteration == total
        if config.run.stop_after_s > 0 and iteration < total:
            evaluates_next = (iteration + 1) % config.run.eval_every == 0 or iteration + 1 == total
            out_of_time = not time_for_another_iteration(clock() - start, config.run.stop_after_s, saves_now=saves_now,
                                                         evaluates_next=evaluates_next, **durations)  # fmt: skip
        if saves_now or out_of_time:
            save(iteration)
        if out_of_time:
            break
    bar.close()
    writer.close()
    checkpointer.close()
    if int(train_state.iteration[0]) == total:
        seed_policies = jax.vmap(trainer.agent.policy)(train_state)
        policy.save(run_dir, config_dict, seed_policies)
        if config.run.filmstrip:
            if not final_evaluation:  # resumed after its last iteration: the same final evaluation again, unlogged
                final_evaluation.update(trainer.evaluate(train_state, eval_keys(config, total)))
            film_best_seed(run_dir, config, jax.device_get(final_evaluation))
    timing_path = os.path.join(run_dir, "timing.json")
    earlier = {}
    if resume and os.path.exists(timing_path):
        with open(timing_path) as f:
            earlier = json.load(f)
    # wall-clock seconds of every chunk of this run, compilation included
    timing["wall_clock_s"] = earlier.get("wall_clock_s", 0.0) + (clock() - start)
    timing.update({f"last_{name}": value for name, value in durations.items()})  # what the deadline reserved for
    with open(timing_path, "w") as f:
        json.dump({**earlier, **timing}, f, indent=2)
    report.write_report(run_dir, config_dict)
    for hook in RUN_END_HOOKS:
        hook(run_dir)
    return run_dir


def film_best_seed(run_dir: str, config, final_evaluation: dict) -> str | None:
    """``filmstrip.png``: the first episode of the final evaluation (``acting.evaluate_policy``'s
    ``EPISODE_KEY``, up to the step it ended) of the seed with the highest final return;
    None (with a warning) where the agent records no episode or nothing renders."""
    from mjx_dex import render

    if acting.EPISODE_KEY not in final_evaluation:
        print("warning: no filmstrip (the agent's evaluation records no episode)", file=sys.stderr)
        return None
    returns = np.asarray(final_evaluation["eval/episode/return"])
    best = int(np.nanargmax(returns)) if not np.all(np.isnan(returns)) else 0
    episode = {name: np.asarray(values[best]) for name, values in final_evaluation[acting.EPISODE_KEY].items()}
    done = episode.pop("done")
    length = int(np.argmax(done > 0)) + 1 if np.any(done > 0) else len(done)
    try:
        frames = render.frames(tasks.make(config.task_name, sized_for(config.task, 1)), {k: v[:length] for k, v in episode.items()})
    except render.RenderError as error:
        print(f"warning: no filmstrip ({error})", file=sys.stderr)
        return None
    return render.filmstrip(os.path.join(run_dir, "filmstrip.png"), frames)


def final_rows(run_dir: str, experiment) -> list[dict] | None:
    """The final evaluation's rows of ``eval.csv`` (one per seed), if the run finished."""
    path = os.path.join(run_dir, "eval.csv")
    if not os.path.exists(path):
        return None
    rows = [r for r in report.read_csv(path) if int(r["iteration"]) == experiment.agent.num_iterations]
    return rows or None


def holds_final_evaluation(run_dir: str, experiment) -> bool:
    """Whether ``run_dir`` holds the finished run of ``experiment``: its final evaluation in
    ``eval.csv`` beside a ``config.json`` of the same training. Checkpoints are not needed:
    replay buffers make them large, so runs trained on other machines are copied back
    without them and merge by resuming the experiment directory."""
    config_path = os.path.join(run_dir, "config.json")
    if final_rows(run_dir, experiment) is None or not os.path.exists(config_path):
        return False
    with open(config_path) as f:
        return same_training(json.load(f), experiment)


def env_steps_per_second(run_dir: str) -> float | None:
    """The training env steps/s a run recorded in ``timing.json`` (None before its second iteration)."""
    path = os.path.join(run_dir, "timing.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f).get("env_steps_per_second")


def wall_clock_s(run_dir: str) -> float:
    path = os.path.join(run_dir, "timing.json")
    if not os.path.exists(path):
        return float("nan")
    with open(path) as f:
        return float(json.load(f).get("wall_clock_s", float("nan")))
