"""benchmarks/suite.py at a tiny size on CPU: every kind of row produces every field (no speed is checked).

The tiny suite shares the test session's compilation cache (``--cache-dir``): its rows'
programs compile once (the Brax row's own PPO is the PPO row's program) and a warm
cache serves them all; one agent (PPO) proves the timed start with the cache. The agents
are those with their own path through the suite: PPO (a training row), residual PPO (its
base policy) and DQN (refused by a task without discrete actions); SAC's row is PPO's."""

import importlib.util
import json
import os
import subprocess
import sys

import pytest

SUITE = os.path.join(os.path.dirname(__file__), os.pardir, "benchmarks", "suite.py")
TINY = ["--tasks", "space_grasp", "--agents", "ppo,dqn,residual_ppo", "--num-envs", "2", "--first-iteration-envs", "2",
        "--first-iteration-agents", "ppo", "--brax-tasks", "space_grasp", "--brax-envs", "2", "--smoke", "--scan-steps", "2", "--repeats", "1", "--iterations", "1",
        "--cache-dir", os.environ["MJX_DEX_COMPILATION_CACHE"]]  # fmt: skip
"""``MJX_DEX_COMPILATION_CACHE``: tests/conftest.py sets it (the session's cache)."""


def suite_module():
    spec = importlib.util.spec_from_file_location("benchmark_suite", SUITE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_suite(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SUITE, *arguments], capture_output=True, text=True, timeout=1800)


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    directory = tmp_path_factory.mktemp("suite")
    out = directory / "suite.json"
    done = run_suite(*TINY, "--out", str(out), "--markdown", str(directory / "suite.md"), "--plots", str(directory / "plots"))
    assert done.returncode == 0, done.stderr[-3000:]
    with open(out) as f:
        return directory, json.load(f)


def test_every_row_kind_produces_its_fields(tiny_suite):
    row_fields = suite_module().ROW_FIELDS
    _, result = tiny_suite
    assert set(result["environment"]) >= {"device", "platform", "versions", "date"}
    rows = {(r["kind"], r["agent"]): r for r in result["rows"]}
    assert set(rows) == {("bare", None), ("task", None), ("train", "ppo"), ("train", "dqn"), ("train", "residual_ppo"),
                         ("brax_ppo", "ppo")}  # fmt: skip
    for (kind, agent), row in rows.items():
        if (kind, agent) == ("train", "dqn"):
            continue
        assert row["status"] == "ok", row
        for field in (*row_fields[kind], "peak_memory_bytes", "memory_source"):
            assert field in row, (kind, agent, field)
        assert row["env_steps_per_second"] > 0 and row["peak_memory_bytes"] > 0
        assert row["memory_source"] == "host_rss"  # the CPU backend reports no device memory
        assert row["compilation_cache"] == "shared"
        assert row["date"] == result["environment"]["date"] and row["source"] == suite_module().source_revision()
    for agent in ("ppo", "residual_ppo"):
        train = rows[("train", agent)]
        assert train["gradient_steps_per_second"] > 0 and train["first_iteration_s"] > 0
        assert ("first_iteration_cached_s" in train) == (agent == "ppo")  # --first-iteration-agents
    assert rows[("train", "ppo")]["first_iteration_cached_s"] > 0  # the second start, with the first one's cache
    assert rows[("brax_ppo", "ppo")]["brax_env_steps_per_second"] > 0


def test_an_agent_that_cannot_run_the_task_is_recorded_with_the_reason(tiny_suite):
    _, result = tiny_suite
    (dqn,) = [r for r in result["rows"] if r["agent"] == "dqn"]
    assert dqn["status"] == "not_applicable"
    assert "discrete" in dqn["reason"]


def test_markdown_and_plots(tiny_suite):
    directory, _ = tiny_suite
    text = (directory / "suite.md").read_text()
    assert "### space_grasp" in text and "| envs | bare mjx.step | task step | task / bare |" in text
    assert "ours / Brax" in text and "first iteration cold s" in text
    assert "shared one compilation cache" in text
    assert (directory / "plots" / "scaling_space_grasp.png").stat().st_size > 0


def test_rows_already_measured_are_kept_not_remeasured(tiny_suite, tmp_path):
    directory, result = tiny_suite
    out = tmp_path / "suite.json"
    out.write_text(json.dumps(result))
    done = run_suite(*TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == ""  # every planned row was there: nothing measured, nothing printed
    assert json.loads(out.read_text())["rows"] == result["rows"]


def test_the_markdown_says_which_rows_each_measurement_gave_where_a_task_mixes_them():
    suite = suite_module()
    row = {"kind": "train", "task": "hand_block", "agent": "ppo", "num_envs": 8, "device": "cpu", "status": "ok",
           "env_steps_per_second": 10.0, "gradient_steps_per_second": 1.0, "first_iteration_s": 1.0,
           "peak_memory_bytes": 2**30, "memory_source": "host_rss", "date": "2026-12-22", "source": "abc1234"}  # fmt: skip
    environment = {"device": "cpu", "platform": "cpu", "versions": {"jax": "0"}, "date": "2026-12-24"}
    one_measurement = suite.markdown(environment, [row, {**row, "num_envs": 16}])
    assert "different measurements" not in one_measurement
    mixed = suite.markdown(environment, [row, {**row, "num_envs": 16, "date": "2026-12-24", "source": "def5678"}])
    assert "- 2026-12-22, abc1234: train ppo 8\n- 2026-12-24, def5678: train ppo 16" in mixed


def test_each_implementation_gets_its_rows_and_its_table():
    suite = suite_module()
    args = suite.parse_args(["--tasks", "hand_block", "--agents", "ppo", "--num-envs", "8", "--impls", "jax,warp",
                             "--brax-tasks", "hand_block", "--brax-envs", "8", "--source", "abc1234"])  # fmt: skip
    planned = [(r["kind"], r["impl"]) for r in suite.planned_rows(args)]
    assert planned == [("bare", "jax"), ("task", "jax"), ("train", "jax"), ("bare", "warp"), ("task", "warp"),
                       ("train", "warp"), ("brax_ppo", "jax")]  # fmt: skip
    row = {"kind": "bare", "task": "hand_block", "agent": None, "num_envs": 8, "device": "cpu", "status": "ok",
           "env_steps_per_second": 10.0, "date": "2026-12-25", "source": "abc1234"}  # fmt: skip
    environment = {"device": "cpu", "platform": "cpu", "versions": {"jax": "0"}, "date": "2026-12-25"}
    # a row saved before --impls (no "impl") is MJX's JAX implementation's
    text = suite.markdown(environment, [row, {**row, "impl": "warp", "env_steps_per_second": 20.0}])
    jax_table, warp_table = text.split("### hand_block (impl warp)")
    assert "### hand_block\n" in jax_table and "| 8 | 10 |" in jax_table and "| 8 | 20 |" in warp_table
    assert suite.row_key(row) == suite.row_key({**row, "impl": "jax"}) != suite.row_key({**row, "impl": "warp"})


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--tasks", "hand_blok"], "unknown task 'hand_blok'"),
        (["--impls", "jax,cuda"], "--impls: 'cuda' is not among jax, warp"),
        (["--agents", "ppo,bc"], "'bc' is not among"),
        (["--first-iteration-agents", "sacc"], "--first-iteration-agents: 'sacc' is not among"),
        (["--num-envs", "8k"], "--num-envs: comma-separated integers"),
        (["--num-envs", "0"], "--num-envs: env counts must be >= 1"),
    ],
)
def test_bad_arguments_are_refused_naming_the_flag(arguments, message):
    done = run_suite(*arguments, "--out", "")
    assert done.returncode == 2 and message in done.stderr
