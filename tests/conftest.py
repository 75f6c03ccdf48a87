"""Shared test setup: JAX's persistent compilation cache outside the repository, the suite's
XLA:CPU options (tests/xla_options.py), and
session-scoped compiled objects so that each expensive function compiles once."""

import collections
import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
CACHE_DIR = os.environ.setdefault("MJX_DEX_COMPILATION_CACHE", os.path.expanduser("~/.cache/mjx_dex/jax"))
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    from xla_options import TEST_XLA_FLAGS

    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {TEST_XLA_FLAGS}".strip()

import jax  # noqa: E402
import pytest  # noqa: E402

import mjx_dex  # noqa: E402, F401  (sets its XLA:CPU flags before a backend starts)

jax.config.update("jax_compilation_cache_dir", CACHE_DIR)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


COLD_FILE_SECONDS = {
    "test_benchmark_suite.py": 371, "test_needle_experiment.py": 367, "test_pirl.py": 362, "test_marl.py": 298,
    "test_kinesthetic_experiment.py": 256, "test_brax_compat.py": 212, "test_runs.py": 206,
    "test_grasp_algos.py": 201, "test_eval.py": 163, "test_gym.py": 152, "test_needle.py": 133,
    "test_notebooks.py": 112, "test_hand_tasks.py": 106, "test_prosthetic_grasp.py": 81, "test_space_grasp.py": 77,
    "test_wrappers.py": 55, "test_properties.py": 51, "test_packaging.py": 50, "test_ppo.py": 41,
    "test_kinesthetic_task.py": 31, "test_render.py": 29, "test_multi_critic.py": 29, "test_reproduce.py": 25,
    "test_ppo_reference.py": 23, "test_multi_device.py": 22, "test_sac.py": 20, "test_dqn.py": 12, "test_pca.py": 10,
    "test_kinesthetic_model.py": 10, "test_acting.py": 7, "test_bc.py": 6, "test_replay.py": 5, "test_vision.py": 4,
    "test_normalization.py": 4, "test_ppo_losses.py": 3, "test_math.py": 2, "test_hand_model.py": 1,
    "test_reward_scale.py": 1, "test_demos.py": 1, "test_contacts.py": 1, "test_gae.py": 1, "test_updates.py": 1,
    "test_registry.py": 1, "test_config.py": 1, "test_suite_split.py": 1,
}  # fmt: skip
"""Seconds of one worker per test file with an empty compilation cache, on a 2-core CI machine
(compile profile of main a18c701, docs/performance.md): the weights of the split between
workers. A file not listed weighs 1 s per test."""


def worker_of_file(weights: dict[str, float], workers: int) -> dict[str, int]:
    """Longest file first onto the least loaded worker (LPT): each file's worker."""
    loads, assignment = [0.0] * workers, {}
    for name in sorted(weights, key=lambda n: (-weights[n], n)):
        assignment[name] = loads.index(min(loads))
        loads[assignment[name]] += weights[name]
    return assignment


def pytest_collection_modifyitems(config, items):
    """Under ``--dist loadgroup`` (pyproject.toml) the files are split between the xdist
    workers once, by ``COLD_FILE_SECONDS``, each worker's share one group: each file runs
    whole on one worker (its module fixtures are built once), and the shares are balanced
    by measurement rather than by the order in which workers ask for the next file (which
    left one worker idle for 19 of the 70 minutes of the cold suite at 4ee29ee)."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if workers < 2 or not getattr(config.option, "loadgroup", False):  # xdist sets it on its workers
        return
    counts = collections.Counter(item.path.name for item in items)
    weights = {name: COLD_FILE_SECONDS.get(name, float(count)) for name, count in counts.items()}
    assignment = worker_of_file(weights, workers)
    for item in items:
        item.add_marker(pytest.mark.xdist_group(f"worker{assignment[item.path.name]}"))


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
