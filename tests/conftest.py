"""Shared test setup: JAX's persistent compilation cache outside the repository, and
session-scoped compiled objects so that each expensive function compiles once."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
CACHE_DIR = os.environ.setdefault("MJX_DEX_COMPILATION_CACHE", os.path.expanduser("~/.cache/mjx_dex/jax"))

import jax  # noqa: E402
import pytest  # noqa: E402

import mjx_dex  # noqa: E402, F401  (sets its XLA:CPU flags before a backend starts)

jax.config.update("jax_compilation_cache_dir", CACHE_DIR)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


# Files whose module fixtures compile whole experiments, longest first. Collected
# first so that pytest-xdist (--dist loadfile, no reordering by test count) starts
# them on different workers and fills in with the short files.
SLOW_FILES_FIRST = (
    "test_needle_experiment.py", "test_kinesthetic_experiment.py", "test_marl.py", "test_grasp_algos.py", "test_pirl.py",
    "test_benchmark_suite.py", "test_runs.py",
    "test_eval.py", "test_prosthetic_grasp.py", "test_space_grasp.py", "test_gym.py", "test_needle.py", "test_brax_compat.py",
    "test_notebooks.py",
)  # fmt: skip


def pytest_collection_modifyitems(items):
    def rank(item):
        name = item.path.name
        return SLOW_FILES_FIRST.index(name) if name in SLOW_FILES_FIRST else len(SLOW_FILES_FIRST)

    items.sort(key=rank)


@pytest.fixture(scope="session")
def hand_block():
    from mjx_dex import tasks

    return tasks.make("hand_block")


@pytest.fixture(scope="session")
def hand_egg():
    from mjx_dex import tasks

    return tasks.make("hand_egg")


@pytest.fixture(scope="session")
def smoke_experiment(tmp_path_factory):
    """``smoke_experiment(NAME)`` runs ``python -m experiments.run NAME --smoke`` into a fresh
    directory and returns the experiment's run directory."""
    from mjx_dex.experiments.run import main

    def run(name: str):
        output = tmp_path_factory.mktemp(name)
        assert main([name, "--smoke", "--run.output_dir", str(output), "--run.progress", "false"]) == 0
        (stamp,) = os.listdir(output / name)
        return output / name / stamp

    return run
