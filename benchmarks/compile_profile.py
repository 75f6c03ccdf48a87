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

The same listener also profiles the suite as CI runs it (two xdist workers, each file
on one worker): load this module as a pytest plugin with a directory, and each worker
writes its numbers there; ``--merge`` then prints the table of them all (the wall
column is then worker time, two workers sharing the two cores):

    PYTEST_ADDOPTS="-p benchmarks.compile_profile --compile-profile-dir=prof" bash .ci/run
    python benchmarks/compile_profile.py --merge prof --out profile.json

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

    def __init__(self, listen: bool = True):
        self.current_file = "(collection)"
        self.files = collections.defaultdict(lambda: collections.Counter())
        self.programs = collections.defaultdict(lambda: collections.Counter())
        if listen:
            self.listen()

    def listen(self) -> None:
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

    def raw(self, pytest_s: float) -> dict:
        return {
            "pytest_s": pytest_s,
            "cache_dir": os.environ.get("MJX_DEX_COMPILATION_CACHE"),
            "files": {k: dict(v) for k, v in self.files.items()},
            "programs": {k: dict(v) for k, v in self.programs.items()},
        }

    def pytest_runtest_logstart(self, nodeid, location):
        self.current_file = nodeid.split("::")[0]

    def pytest_runtest_logreport(self, report):
        self.files[report.nodeid.split("::")[0]]["wall_s"] += report.duration
        if report.when == "call":
            self.files[report.nodeid.split("::")[0]]["tests"] += 1


def table(files: dict, programs: dict, total_s: float) -> str:
    rows = sorted(files.items(), key=lambda item: -item[1].get("wall_s", 0.0))
    lines = [
        "| file | tests | wall s | trace s | lower s | XLA compile s | programs compiled | cache hits |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    totals = collections.Counter()
    for name, c in rows:
        c = collections.Counter(c)
        totals.update(c)
        lines.append(
            f"| {name} | {c['tests']} | {c['wall_s']:.1f} | {c['trace_s']:.1f} | {c['lower_s']:.1f} | "
            f"{c['compile_s']:.1f} | {c['programs']} | {c['cache_hits']} |"
        )
    lines.append(
        f"| **all** ({total_s:.0f} s in pytest) | {totals['tests']} | {totals['wall_s']:.1f} | {totals['trace_s']:.1f} | "
        f"{totals['lower_s']:.1f} | {totals['compile_s']:.1f} | {totals['programs']} | {totals['cache_hits']} |"
    )
    top = sorted(programs.items(), key=lambda item: -item[1]["compile_s"])[:15]
    lines += ["", "| program (jitted function) | compilations | XLA compile s |", "| --- | ---: | ---: |"]
    lines += [f"| `{name}` | {c['count']} | {c['compile_s']:.1f} |" for name, c in top]
    return "\n".join(lines)


# -- as a plugin of the suite's own run (``-p benchmarks.compile_profile``) -----------


def pytest_addoption(parser):
    parser.addoption("--compile-profile-dir", default=None, help="write each worker's compile profile (JSON) here")


def pytest_configure(config):
    directory = config.getoption("--compile-profile-dir")
    if directory is not None and config.inipath is None:
        import pytest

        # `--compile-profile-dir DIR` in PYTEST_ADDOPTS: pytest takes DIR for a path to test
        # while it looks for its rootdir, and with DIR outside the repository it finds no
        # pyproject.toml, so the profile would measure a suite without `--dist loadgroup`
        raise pytest.UsageError(f"--compile-profile-dir: pytest found no configuration file (rootdir {config.rootpath}), so the run "
                                "would not be the suite's own; write the option as --compile-profile-dir=DIR")  # fmt: skip
    under_xdist = bool(getattr(config.option, "numprocesses", None))
    if directory is None or (under_xdist and not hasattr(config, "workerinput")):
        return  # the xdist controller runs no test: only its workers listen
    config.pluginmanager.register(_WorkerProfile(directory, config), "compile_profile_worker")


class _WorkerProfile(CompileProfile):
    """Listens from the end of collection, once ``tests/conftest.py`` has set JAX up."""

    def __init__(self, directory: str, config):
        super().__init__(listen=False)
        self.path = os.path.join(directory, f"{getattr(config, 'workerinput', {}).get('workerid', 'main')}.json")
        self.start = time.perf_counter()

    def pytest_collection_finish(self):
        self.listen()

    def pytest_sessionfinish(self):
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        with open(self.path, "w") as f:
            json.dump(self.raw(time.perf_counter() - self.start), f, indent=2)


def merge(directory: str) -> dict:
    """The profiles the workers wrote to ``directory``, as one (files are disjoint
    as each file runs on one worker; ``pytest_s`` is the longest worker's session).
    ``split_files`` names the test files whose tests ran on more than one worker: their
    module fixtures were built on each, so their rows are not the suite's as CI runs it."""
    merged, pytest_s, workers_of = CompileProfile(listen=False), 0.0, collections.defaultdict(list)
    for name in sorted(os.listdir(directory)):
        with open(os.path.join(directory, name)) as f:
            worker = json.load(f)
        pytest_s = max(pytest_s, worker["pytest_s"])
        for key, counts in worker["files"].items():
            merged.files[key].update(counts)
            if counts.get("tests"):
                workers_of[key].append(name)
        for key, counts in worker["programs"].items():
            merged.programs[key].update(counts)
    return {**merged.raw(pytest_s), "split_files": sorted(key for key, names in workers_of.items() if len(names) > 1)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="compile_profile.json", help="raw numbers (JSON)")
    parser.add_argument("--merge", default=None, help="print and save the profiles the suite's workers wrote here")
    args, pytest_args = parser.parse_known_args(argv)
    if args.merge is not None:
        raw, code = merge(args.merge), 0
    else:
        import pytest

        profile = CompileProfile()
        start = time.perf_counter()
        code = pytest.main(["-n", "0", "-q", "-p", "no:cacheprovider", *pytest_args], plugins=[profile])
        raw = profile.raw(time.perf_counter() - start)
    print(table(raw["files"], raw["programs"], raw["pytest_s"]))
    if raw.get("split_files"):
        print(f"\nwarning: these files ran on more than one worker: {', '.join(raw['split_files'])}", file=sys.stderr)
    with open(args.out, "w") as f:
        json.dump(raw, f, indent=2)
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
