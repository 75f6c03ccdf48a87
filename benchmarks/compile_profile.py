"""Where the test suite's minutes go: wall time and XLA compilation per test file.

Runs pytest in this process on one worker (``-n 0``, so every compilation can be
attributed to the test that caused it) with a listener on JAX's monitoring events:

- trace: ``/jax/core/compile/jaxpr_trace_duration`` (Python tracing to a jaxpr),
- lower: ``/jax/core/compile/jaxpr_to_mlir_module_duration`` (jaxpr to StableHLO),
- compile: ``/jax/core/compile/backend_compile_duration`` (XLA), one event per
  compiled program; a persistent-cache hit records no such event.

Wall time per file is the sum of its tests' setup, call and teardown (module and
session fixtures count where they are first built). Prints a markdown table per file
and the most expensive programs, and writes the raw numbers as JSON.

    python benchmarks/compile_profile.py --out profile.json               # whole suite
    python benchmarks/compile_profile.py --out p.json tests/test_ppo.py   # some files

Point ``MJX_DEX_COMPILATION_CACHE`` at an empty directory to measure a cold cache.
"""

import argparse
import collections
import json
import os
import sys
import time

EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
}


class CompileProfile:
    """pytest plugin: accumulates durations and compile events per test file."""

    def __init__(self):
        self.current_file = "(collection)"
        self.files = collections.defaultdict(lambda: collections.Counter())
        self.programs = collections.defaultdict(lambda: collections.Counter())
        self.cache_hits = collections.Counter()
        import jax.monitoring

        jax.monitoring.register_event_duration_secs_listener(self._on_duration)
        jax.monitoring.register_event_listener(self._on_event)

    def _on_duration(self, event, duration, **kwargs):
        name = EVENTS.get(event)
        if name is None:
            return
        self.files[self.current_file][name] += duration
        if name == "compile_s":
            self.files[self.current_file]["programs"] += 1
            program = self.programs[kwargs.get("fun_name", "?")]
            program["compile_s"] += duration
            program["count"] += 1
            program[f"in {self.current_file}"] += 1

    def _on_event(self, event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            self.files[self.current_file]["cache_hits"] += 1

    def pytest_runtest_logstart(self, nodeid, location):
        self.current_file = nodeid.split("::")[0]

    def pytest_runtest_logreport(self, report):
        self.files[report.nodeid.split("::")[0]]["wall_s"] += report.duration
        if report.when == "call":
            self.files[report.nodeid.split("::")[0]]["tests"] += 1


def table(profile: CompileProfile, total_s: float) -> str:
    rows = sorted(profile.files.items(), key=lambda item: -item[1]["wall_s"])
    lines = [
        "| file | tests | wall s | trace s | lower s | XLA compile s | programs compiled | cache hits |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    totals = collections.Counter()
    for name, c in rows:
        totals.update(c)
        lines.append(
            f"| {name} | {c['tests']} | {c['wall_s']:.1f} | {c['trace_s']:.1f} | {c['lower_s']:.1f} | "
            f"{c['compile_s']:.1f} | {c['programs']} | {c['cache_hits']} |"
        )
    lines.append(
        f"| **all** ({total_s:.0f} s in pytest) | {totals['tests']} | {totals['wall_s']:.1f} | {totals['trace_s']:.1f} | "
        f"{totals['lower_s']:.1f} | {totals['compile_s']:.1f} | {totals['programs']} | {totals['cache_hits']} |"
    )
    top = sorted(profile.programs.items(), key=lambda item: -item[1]["compile_s"])[:15]
    lines += ["", "| program (jitted function) | compilations | XLA compile s |", "| --- | ---: | ---: |"]
    lines += [f"| `{name}` | {c['count']} | {c['compile_s']:.1f} |" for name, c in top]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="compile_profile.json", help="raw numbers (JSON)")
    args, pytest_args = parser.parse_known_args(argv)
    import pytest

    profile = CompileProfile()
    start = time.perf_counter()
    code = pytest.main(["-n", "0", "-q", "-p", "no:cacheprovider", *pytest_args], plugins=[profile])
    total_s = time.perf_counter() - start
    print(table(profile, total_s))
    with open(args.out, "w") as f:
        json.dump(
            {
                "pytest_s": total_s,
                "cache_dir": os.environ.get("MJX_DEX_COMPILATION_CACHE"),
                "files": {k: dict(v) for k, v in profile.files.items()},
                "programs": {k: dict(v) for k, v in profile.programs.items()},
            },
            f,
            indent=2,
        )
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
