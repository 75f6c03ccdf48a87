"""Command line: ``python -m experiments.run NAME [--smoke] [--resume RUN_DIR] [--section.field value ...]``.

``python -m experiments.run --list`` lists the experiments. Every config field can be
overridden (``--agent.learning_rate 1e-3``, ``--task.variant xyz``, ``--run.num_seeds 4``);
``--task_name hand_egg`` switches the task and ``--agent_name NAME`` the agent
(``mjx_dex.agents.list_agents()``), each starting from its defaults.
"""

import argparse
import dataclasses
import fnmatch
import json
import os
import sys

import jax

from mjx_dex import agents
from mjx_dex.checkpoint import CheckpointMismatch
from mjx_dex.demos import DemoFormatError
from mjx_dex.config import ConfigError, apply_overrides, describe_fields, field_names, parse_cli_overrides
from mjx_dex.experiments import collect_demos, comparison, configs, grasp_algos, kinesthetic, needle, pirl, runner
from mjx_dex.tasks import default_config


RUNNERS = {
    comparison.ComparisonExperiment: comparison.run, kinesthetic.KinestheticExperiment: kinesthetic.run,
    grasp_algos.GraspAlgosExperiment: grasp_algos.run, collect_demos.CollectDemosConfig: collect_demos.run,
    pirl.PirlExperiment: pirl.run, needle.NeedleExperiment: needle.run,
}  # fmt: skip
"""The training function of each multi-run experiment's config type (an ``Experiment`` is ``runner.run``)."""
REPORTS = {
    comparison.ComparisonExperiment: comparison.write_report, kinesthetic.KinestheticExperiment: kinesthetic.write_report,
    grasp_algos.GraspAlgosExperiment: grasp_algos.write_report, pirl.PirlExperiment: pirl.write_report,
    needle.NeedleExperiment: needle.write_report,
}  # fmt: skip
"""The report of each multi-run experiment's config type, written from its directory's runs alone."""


def enable_compilation_cache() -> None:
    """JAX's persistent compilation cache outside the repository (reused across runs)."""
    cache_dir = os.environ.get("MJX_DEX_COMPILATION_CACHE", os.path.expanduser("~/.cache/mjx_dex/jax"))
    jax.config.update("jax_compilation_cache_dir", cache_dir)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def refuse_fields_the_experiment_sets(config, overrides: dict[str, str]) -> None:
    """An override of a field the experiment overwrites (its class's ``SET_BY_EXPERIMENT``:
    field pattern -> why) would be silently ignored: refused, naming the field and why."""
    for key in overrides:
        for pattern, reason in getattr(type(config), "SET_BY_EXPERIMENT", {}).items():
            if fnmatch.fnmatchcase(key, pattern):
                raise ConfigError(f"invalid config value for {key!r}: the {config.name} experiment sets it itself ({reason})")


def resolve_config(name: str, overrides: dict[str, str], smoke: bool = False):
    """The experiment's config with the command-line overrides applied (and validated)."""
    config = configs.get_experiment(name)
    overrides = dict(overrides)
    refuse_fields_the_experiment_sets(config, overrides)
    renamed = sorted(k for k in overrides if k.startswith("ppo."))
    if renamed and not hasattr(config, "ppo"):
        raise ConfigError(f"the ppo section is now called agent: use --agent.{renamed[0][4:]} (not --{renamed[0]})")
    if "task_name" in overrides and isinstance(config, configs.Experiment):
        task_name = overrides.pop("task_name")
        if task_name != config.task_name:  # the experiment's report lead and note were about its own task
            config = dataclasses.replace(config, run=dataclasses.replace(config.run, primary_metric="", report_note=""))
        config = dataclasses.replace(config, task_name=task_name, task=default_config(task_name))
    if "agent_name" in overrides and isinstance(config, configs.Experiment):
        agent_name = overrides.pop("agent_name")
        config = dataclasses.replace(config, agent_name=agent_name, agent=agents.config_class(agent_name)())
    if smoke:
        config = configs.smoke(config)
    return apply_overrides(config, overrides)


def resume_config(config, run_dir: str, overrides: dict[str, str]):
    """The config to resume ``run_dir`` with. A single run (``Experiment``) continues with the
    config it was trained with (its ``config.json``) and the command line's overrides; the
    runner then refuses any that may not change on resume. A directory of another
    experiment is refused by name."""
    with open(os.path.join(run_dir, "config.json")) as f:
        saved_name = json.load(f).get("name")
    if saved_name != config.name:
        raise ConfigError(f"{run_dir} is a run of experiment {saved_name!r}, not {config.name!r}")
    if not isinstance(config, configs.Experiment):
        return config
    return apply_overrides(runner.saved_experiment(run_dir), overrides)


def deadline_after(config, spent_s: float):
    """``config`` with ``run.stop_after_s`` (a deadline; 0: none) less the ``spent_s`` seconds its
    command had already run (imports, JAX's start), so the command ends inside the time it was
    given; at least 1 ms (the run then stops after its first iteration). Configs without a
    deadline, or without ``run``, are returned as they are."""
    run = getattr(config, "run", None)
    if run is None or not getattr(run, "stop_after_s", 0) > 0 or spent_s <= 0:
        return config
    return dataclasses.replace(config, run=dataclasses.replace(run, stop_after_s=max(run.stop_after_s - spent_s, 1e-3)))


def main(argv: list[str] | None = None, spent_s: float = 0.0) -> int:
    """The command (``argv``: its arguments); ``spent_s``: the seconds the process had run before
    it (``runner.process_age_s()`` when run as ``python -m``), which ``run.stop_after_s`` counts in."""
    parser = argparse.ArgumentParser(prog="python -m experiments.run", description=__doc__.splitlines()[0], add_help=False)
    parser.add_argument("-h", "--help", action="store_true", help="show this help; with NAME, also every config field")
    parser.add_argument("name", nargs="?", help="experiment name (see --list)")
    parser.add_argument("--list", action="store_true", help="list the experiments and exit")
    parser.add_argument("--smoke", action="store_true", help="tiny budget (seconds), for tests")
    parser.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint")
    parser.add_argument("--show-config", action="store_true", help="print the resolved config's fields and exit")
    parser.add_argument("--devices", type=int, metavar="N", help="split the environments over N devices (default: all)")
    args, rest = parser.parse_known_args(argv)
    if args.devices is not None:
        rest = [*rest, "--run.num_devices", str(args.devices)]
    if args.list:
        for name in sorted(configs.EXPERIMENTS):
            print(f"{name}: {configs.EXPERIMENTS[name].__doc__.strip().splitlines()[0]}")
        return 0
    if args.help:
        parser.print_help()
        if args.name:
            print(f"\nconfig fields of {args.name} (--FIELD VALUE; the values shown are this experiment's):")
            for name, type_name, value, doc in describe_fields(resolve_config(args.name, {}, smoke=args.smoke)):
                print(f"  --{name} ({type_name}, {value})" + (f"\n      {doc}" if doc else ""))
        return 0
    if not args.name:
        parser.error("an experiment name is required; use --list to see them")
    try:
        overrides = parse_cli_overrides(rest)
        resuming = bool(args.resume) and os.path.exists(os.path.join(args.resume, "config.json"))
        default = configs.get_experiment(args.name)
        if resuming and isinstance(default, configs.Experiment):
            # the overrides apply to the run's own config, whatever task the experiment now defaults to
            config = resume_config(default, args.resume, overrides)
        else:
            config = resolve_config(args.name, overrides, smoke=args.smoke)
            if resuming:
                config = resume_config(config, args.resume, overrides)
    except (ConfigError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.show_config:
        print("\n".join(field_names(config)))
        return 0
    enable_compilation_cache()
    config = deadline_after(config, spent_s)
    run_experiment = RUNNERS.get(type(config), runner.run)
    try:
        run_dir = run_experiment(config, resume=args.resume)
    except (CheckpointMismatch, FileNotFoundError, FileExistsError, ConfigError, DemoFormatError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"run directory: {run_dir}\nreport: {os.path.join(run_dir, 'report.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(spent_s=runner.process_age_s()))
