"""Seconds from building a run's trainer to its first iteration's result, cold.

Each mode runs in its own process with an empty persistent compilation cache and times
what ``experiments.run`` does before its first logged iteration: build the trainer,
``init``, the evaluation at iteration 0 and iteration 1.

- ``overlapped``: ``runner.Trainer.start`` (the runner's path: the three programs are
  lowered in turn and XLA compiles them at once);
- ``sequential``: the jitted ``init``, ``evaluate`` and ``iteration`` called one after
  another, each compiling on its first call (the runner before 2026-12-17).

    python benchmarks/runner_start.py quickstart [--modes overlapped,sequential] [--repeats 2] \\
        [--smoke] [--out start.json] [--task.FIELD VALUE ...]

Every ``--section.FIELD VALUE`` of ``experiments.run`` applies. Prints one line per
measurement and the median of each mode.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

MODES = ("overlapped", "sequential")


def time_to_first_iteration(name: str, overrides: list[str], smoke: bool, mode: str) -> float:
    """In this process: seconds from building the trainer to the end of iteration 1."""
    import jax

    from mjx_dex.config import parse_cli_overrides
    from mjx_dex.experiments import runner
    from mjx_dex.experiments.run import enable_compilation_cache, resolve_config

    enable_compilation_cache()
    config = resolve_config(name, parse_cli_overrides(overrides), smoke=smoke)
    start = time.perf_counter()
    trainer = runner.Trainer(config)
    keys, evaluation_keys = runner.seed_keys(config), runner.eval_keys(config, 0)
    if mode == "overlapped":
        state = trainer.start(keys, evaluation_keys)
    else:
        state = trainer.init(keys)
    jax.block_until_ready(trainer.evaluate(state, evaluation_keys))
    jax.block_until_ready(trainer.iteration(state))
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name", help="an experiment of experiments.run with one run (quickstart, ...)")
    parser.add_argument("--modes", default=",".join(MODES))
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--smoke", action="store_true")
    parser.add_argument("--out", default="")
    parser.add_argument("--child", default="", help=argparse.SUPPRESS)
    args, overrides = parser.parse_known_args(argv)
    if args.child:
        print(json.dumps({"seconds": time_to_first_iteration(args.name, overrides, args.smoke, args.child)}))
        return 0
    modes = args.modes.split(",")
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        parser.error(f"--modes: {unknown[0]!r} is not one of {list(MODES)}")
    if args.repeats < 1:
        parser.error(f"--repeats: must be >= 1, got {args.repeats}")
    results = {mode: [] for mode in modes}
    for _ in range(args.repeats):
        for mode in modes:  # alternated, so a slow spell of the machine hits both modes
            with tempfile.TemporaryDirectory() as cache:
                command = [sys.executable, __file__, args.name, "--child", mode, *(["--smoke"] if args.smoke else []), *overrides]
                out = subprocess.run(command, check=True, capture_output=True, text=True,
                                     env={**os.environ, "MJX_DEX_COMPILATION_CACHE": cache})  # fmt: skip
            seconds = json.loads(out.stdout.strip().splitlines()[-1])["seconds"]
            results[mode].append(seconds)
            print(f"{mode}: {seconds:.1f} s", flush=True)
    for mode, values in results.items():
        print(f"{mode}: median {statistics.median(values):.1f} s over {len(values)}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"experiment": args.name, "overrides": overrides, "smoke": args.smoke, "seconds": results}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
