"""One resumable command for every paper's experiment, on whatever GPU time there is.

    python -m experiments.reproduce --stop_after_s 540            # the most important work first
    python -m experiments.reproduce --stop_after_s 540            # next time: continues (same --out)
    python -m experiments.reproduce --only grasp_algos,needle     # some of them, in the order below
    python -m experiments.reproduce --pack results.tgz            # what must travel: no checkpoints
    python -m experiments.reproduce --merge results.tgz           # a packed result into --out

Experiments run in ``PRIORITY`` order, each at its own configuration (its GPU budget),
each into ``OUT/NAME`` (``--out``, default ``runs/reproduce``). The experiments are the
ones ``python -m experiments.run NAME`` trains; reproduce only chooses the order, the
directories and the deadline. With ``--stop_after_s S`` every experiment gets the time
left before S (its runs checkpoint and stop at an iteration boundary; a multi-run
experiment starts no run after it) and no experiment starts after S. Running the same
command again skips finished experiments (``OUT/reproduce.json``) and resumes the rest
from their checkpoints: experiments are idempotent on resume, so an experiment found
finished by its second call costs only its report.

Moving between machines: checkpoints do not travel (a replay agent's holds its buffer:
gigabytes), so ``--pack`` keeps configs, CSVs, reports, plots, policies and timing (at
most ``PACK_LIMIT_BYTES``) and ``--merge`` brings them into ``OUT``. A packed run that
finished (its final evaluation beside its config) replaces the local copy of that run; an
unfinished packed run is merged only where there is no local copy (it is trained again
from its start there, as the experiments do for runs copied back without checkpoints).
The report of each multi-run experiment that gained runs is then written again from all of
its runs in ``OUT`` (the same report a GPU machine writes, pooling every machine's runs).

At the start and the end it prints the progress table (done, partial or left, device
seconds spent per experiment, and ``ESTIMATED_GPU_S``, rough figures for one H100 that say
what to expect, not measurements) and writes ``OUT/REPORT.md``: the device, jax and MuJoCo
versions, the command, and per experiment its state, wall time and report.
"""

import argparse
import dataclasses
import json
import os
import shutil
import sys
import tarfile
import tempfile

import jax

from mjx_dex.config import ConfigError
from mjx_dex.experiments import configs, runner

PRIORITY = ("hand_block_fast", "grasp_algos", "pirl", "needle", "marl_vs_single", "kinesthetic")
"""The order of the work: the 10-minute hand first (it sizes marl_vs_single), then the papers
with no GPU result yet, then those with one."""
ESTIMATED_GPU_S = {
    "hand_block_fast": 600, "grasp_algos": 5400, "pirl": 3600, "needle": 2400, "marl_vs_single": 7200,
    "kinesthetic": 3000, "quickstart": 120,
}  # fmt: skip
"""Rough device seconds of each experiment at its default config on one H100 (not measured)."""
PACK_LIMIT_BYTES = 16 * 2**20
LEFT_OUT = ("checkpoints", "tensorboard")
"""Directory names --pack leaves out."""
STATE_FILE = "reproduce.json"
SUMMARY_RESERVE_S = 2.0
"""Seconds the deadline keeps for the summary (``REPORT.md``) and the last progress table."""


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    out: str = "runs/reproduce"
    """Directory of every experiment (OUT/NAME) and of the progress file."""
    only: tuple[str, ...] = ()
    """Experiments to run (any of ``python -m experiments.run --list``), in PRIORITY order; empty: PRIORITY."""
    stop_after_s: float = 0.0
    """Start nothing after this many seconds and give each experiment the time left; 0: no limit."""
    smoke: bool = False
    """Every experiment at its smoke size (tests, CI)."""
    priority: tuple[str, ...] = PRIORITY
    """The order of the work."""

    def __post_init__(self):
        known = sorted(configs.EXPERIMENTS)
        for name in self.only + self.priority:
            if name not in known:
                raise ConfigError(f"--only: unknown experiment {name!r}; known: {', '.join(known)}")
        if self.stop_after_s < 0:
            raise ConfigError(f"--stop_after_s must be >= 0, got {self.stop_after_s}")

    @property
    def plan(self) -> tuple[str, ...]:
        """The experiments to run, in order: PRIORITY's first, then the others named in ``only``."""
        if not self.only:
            return self.priority
        return tuple(n for n in self.priority if n in self.only) + tuple(n for n in self.only if n not in self.priority)


def read_state(out: str) -> dict:
    path = os.path.join(out, STATE_FILE)
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def write_state(out: str, state: dict) -> None:
    """Writes the progress file atomically (a reader never sees half of it)."""
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, STATE_FILE)
    with open(path + ".tmp", "w") as f:
        json.dump(state, f, indent=2, sort_keys=True)
    os.replace(path + ".tmp", path)


def experiment_config(name: str, smoke: bool, out: str, stop_after_s: float):
    """``name``'s config (smoke-sized if asked) writing under ``out`` with ``stop_after_s``."""
    from mjx_dex.experiments.run import resolve_config

    config = resolve_config(name, {}, smoke=smoke)
    run = dataclasses.replace(config.run, output_dir=out, stop_after_s=stop_after_s, progress=config.run.progress and not smoke)
    return dataclasses.replace(config, run=run)


def run_one(name: str, config, experiment_dir: str) -> bool:
    """Trains (or resumes) experiment ``name`` in ``experiment_dir``; True if it finished."""
    from mjx_dex.experiments.run import RUNNERS

    if isinstance(config, configs.Experiment):
        if runner.holds_final_evaluation(experiment_dir, config):
            return True  # finished here or merged from another machine (no checkpoints)
        runner.train_unless_complete(config, experiment_dir, config.run.stop_after_s)
        return runner.holds_final_evaluation(experiment_dir, config)
    os.makedirs(experiment_dir, exist_ok=True)
    RUNNERS[type(config)](config, resume=experiment_dir)
    # a multi-run experiment tells whether its runs finished (they stop before their deadline, so
    # returning early says nothing); collect_demos has no deadline and runs to its end
    finished = getattr(config, "finished", None)
    return finished(experiment_dir) if finished is not None else True


def progress_table(config: ReproduceConfig, state: dict) -> str:
    lines = ["| experiment | state | device s spent | estimated s (one H100) |", "| --- | --- | ---: | ---: |"]
    for name in config.plan:
        entry = state.get(name, {})
        estimate = ESTIMATED_GPU_S.get(name)
        lines.append(f"| {name} | {entry.get('state', 'left')} | {entry.get('seconds', 0.0):.0f} | "
                     f"{'-' if estimate is None or config.smoke else estimate} |")  # fmt: skip
    return "\n".join(lines)


def write_summary(config: ReproduceConfig, state: dict, command: str) -> str:
    import mujoco

    device = jax.devices()[0]
    lines = [
        "# reproduce", "",
        f"Device {device.device_kind} ({device.platform}); jax {jax.__version__}, mujoco {mujoco.__version__}"
        f"{', smoke size' if config.smoke else ''}.", "",
        f"Command: `{command}`", "",
        progress_table(config, state), "",
    ]  # fmt: skip
    for name in config.plan:
        report = os.path.join(name, "report.md")
        if os.path.exists(os.path.join(config.out, report)):
            lines.append(f"- {name}: [{report}]({report}), {state.get(name, {}).get('seconds', 0.0):.0f} s of training calls")
    path = os.path.join(config.out, "REPORT.md")
    os.makedirs(config.out, exist_ok=True)  # a deadline spent before the first experiment leaves no other file
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def reproduce(config: ReproduceConfig, command: str = "python -m experiments.reproduce") -> dict:
    """Runs what is left of ``config.plan`` within the deadline; returns the progress state.

    The deadline ``stop_after_s`` counts from the start of this process (``runner.process_age_s``:
    imports and JAX's start included), and each experiment gets what is left of it less
    ``SUMMARY_RESERVE_S``; every run inside keeps its own reserve for what follows its last
    iteration (``runner.time_for_another_iteration``). The progress file is written, atomically,
    after every run and every experiment."""
    start = runner.clock() - runner.process_age_s()
    state = read_state(config.out)
    print(progress_table(config, state), flush=True)
    for name in config.plan:
        if state.get(name, {}).get("state") == "done":
            continue
        remaining = config.stop_after_s - (runner.clock() - start) - SUMMARY_RESERVE_S
        if config.stop_after_s > 0 and remaining <= 0:
            break
        experiment = experiment_config(name, config.smoke, config.out, remaining if config.stop_after_s > 0 else 0.0)
        began = runner.clock()
        entry = state.get(name, {"seconds": 0.0})

        def record_run(_run_dir, name=name, began=began, seconds=entry["seconds"]):
            state[name] = {"state": "partial", "seconds": seconds + runner.clock() - began}
            write_state(config.out, state)

        runner.RUN_END_HOOKS.append(record_run)
        try:
            finished = run_one(name, experiment, os.path.join(config.out, name))
        finally:
            runner.RUN_END_HOOKS.remove(record_run)
        state[name] = {"state": "done" if finished else "partial", "seconds": entry["seconds"] + runner.clock() - began}
        write_state(config.out, state)
        if config.stop_after_s > 0 and not finished:
            break  # its deadline stopped it: what is left is less than another experiment's start
    write_summary(config, state, command)
    print(progress_table(config, state), flush=True)
    return state


def pack(out: str, path: str, limit_bytes: int = PACK_LIMIT_BYTES) -> int:
    """Writes ``out`` without checkpoints or tensorboard logs to the .tgz ``path``; returns its size.
    A pack over ``limit_bytes`` is refused (and removed), naming its largest files."""
    kept = []

    def keep(info: tarfile.TarInfo):
        if set(info.name.split("/")) & set(LEFT_OUT):
            return None
        kept.append((info.size, info.name))
        return info

    with tarfile.open(path, "w:gz") as tar:
        tar.add(out, arcname=".", filter=keep)
    size = os.path.getsize(path)
    if size > limit_bytes:
        os.remove(path)
        largest = ", ".join(f"{name} ({n / 2**20:.1f} MiB)" for n, name in sorted(kept, reverse=True)[:5])
        raise ValueError(f"the pack of {out} would be {size / 2**20:.1f} MiB, over {limit_bytes / 2**20:.0f} MiB; largest: {largest}")
    return size


def merge(path: str, out: str, smoke: bool = False) -> dict[str, int]:
    """Brings the pack ``path`` into ``out`` (module docstring); returns counts of what it did.

    Files outside runs (reports, figures) are added where ``out`` has none; the report of a
    multi-run experiment that gained or replaced runs is then written again from all of its
    runs in ``out`` (at ``smoke`` size or not, as they were trained), so it pools the runs of
    every machine instead of showing the pack's or the old local view."""
    counts = {"runs_replaced": 0, "runs_added": 0, "runs_kept": 0, "files_added": 0, "reports_written": 0}
    changed = set()
    with tempfile.TemporaryDirectory() as staging:
        with tarfile.open(path) as tar:
            tar.extractall(staging, filter="data")
        run_dirs = {os.path.relpath(d, staging) for d, _, files in os.walk(staging)
                    if "config.json" in files and "eval.csv" in files}  # fmt: skip
        for rel in sorted(run_dirs):
            source, target = os.path.join(staging, rel), os.path.join(out, rel)
            if finished_run(source):
                counts["runs_replaced" if os.path.exists(target) else "runs_added"] += 1
                shutil.rmtree(target, ignore_errors=True)
            elif os.path.exists(target):
                counts["runs_kept"] += 1
                continue
            else:
                counts["runs_added"] += 1
            shutil.copytree(source, target)
            changed.add(rel.split(os.sep, 1)[0])
        for directory, _, files in os.walk(staging):
            rel_dir = os.path.relpath(directory, staging)
            if any(rel_dir == r or rel_dir.startswith(r + os.sep) for r in run_dirs):
                continue
            for name in files:
                target = os.path.join(out, rel_dir, name)
                if name == STATE_FILE and rel_dir == ".":
                    continue
                if not os.path.exists(target):
                    os.makedirs(os.path.dirname(target), exist_ok=True)
                    shutil.copy2(os.path.join(directory, name), target)
                    counts["files_added"] += 1
        packed = read_state(staging)
    state = read_state(out)
    for name, entry in packed.items():
        mine = state.get(name, {"state": "left", "seconds": 0.0})
        state[name] = {"state": "done" if "done" in (mine["state"], entry["state"]) else entry["state"],
                       "seconds": mine["seconds"] + entry["seconds"]}  # fmt: skip
    write_state(out, state)
    counts["reports_written"] = rewrite_reports(out, sorted(changed), smoke)
    return counts


def rewrite_reports(out: str, names: list[str], smoke: bool) -> int:
    """Writes again the report of each multi-run experiment of ``names`` in ``out``; returns how many."""
    from mjx_dex.experiments.run import REPORTS

    written = 0
    for name in names:
        if name not in configs.EXPERIMENTS:
            continue
        config = experiment_config(name, smoke, out, 0.0)
        if type(config) in REPORTS:
            REPORTS[type(config)](os.path.join(out, name), config)
            written += 1
    return written


def finished_run(run_dir: str) -> bool:
    """Whether ``run_dir`` holds a single run's final evaluation beside its config."""
    try:
        return runner.holds_final_evaluation(run_dir, runner.saved_experiment(run_dir))
    except (KeyError, TypeError, ValueError, ConfigError):
        return False  # the config.json of a multi-run experiment, not of one run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.reproduce", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=ReproduceConfig.out)
    parser.add_argument("--only", default="", help="comma-separated experiment names")
    parser.add_argument("--stop_after_s", type=float, default=0.0)
    parser.add_argument("--smoke", action="store_true")
    parser.add_argument("--resume", action="store_true", help="accepted for clarity: the same --out always continues")
    parser.add_argument("--pack", default="", metavar="FILE.tgz", help="write OUT without checkpoints to FILE.tgz and exit")
    parser.add_argument("--merge", default="", metavar="FILE.tgz", help="bring a packed result into OUT and exit")
    args = parser.parse_args(argv)
    try:
        if args.pack:
            size = pack(args.out, args.pack)
            print(f"packed {args.out} into {args.pack}: {size / 2**20:.2f} MiB")
            return 0
        if args.merge:
            if not os.path.isfile(args.merge) or not tarfile.is_tarfile(args.merge):
                raise ValueError(f"--merge: {args.merge} is not a pack (a tar.gz written by --pack)")
            print(f"merged {args.merge} into {args.out}: {merge(args.merge, args.out, args.smoke)}")
            return 0
        config = ReproduceConfig(out=args.out, only=tuple(n for n in args.only.split(",") if n),
                                 stop_after_s=args.stop_after_s, smoke=args.smoke)  # fmt: skip
    except (ConfigError, ValueError, FileNotFoundError, tarfile.TarError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    from mjx_dex.experiments.run import enable_compilation_cache

    enable_compilation_cache()
    reproduce(config, "python -m experiments.reproduce " + " ".join(argv if argv is not None else sys.argv[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
