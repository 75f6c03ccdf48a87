"""Runs of experiments.run: exact resume, refusals, interrupted checkpoints, reports, CLI."""

import collections
import dataclasses
import os
import shutil
import subprocess
import sys

import jax
import numpy as np
import pytest
import quickstart_on_hand
from fake_clock import FakeClock, TimedTrainer

from mjx_dex.checkpoint import Checkpointer, CheckpointMismatch
from mjx_dex.experiments import runner
from mjx_dex.experiments.run import main, resolve_config

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def smoke_config(tmp_path, num_iterations):
    config = resolve_config("quickstart", {**quickstart_on_hand.OVERRIDES, "run.progress": "false", "run.output_dir": str(tmp_path)},
                            smoke=True)  # fmt: skip
    return dataclasses.replace(config, agent=dataclasses.replace(config.agent, num_iterations=num_iterations))


def final_state(run_dir, config):
    trainer = runner.trainer_for(config)
    like = trainer.init(runner.seed_keys(config))
    return Checkpointer(os.path.join(run_dir, "checkpoints")).restore_state(like)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One uninterrupted 2-iteration run, and a 1-iteration run resumed to 2."""
    tmp_path = tmp_path_factory.mktemp("runs")
    full = runner.run(smoke_config(tmp_path, 2))
    half = runner.run(smoke_config(tmp_path, 1))
    shutil.copytree(half, half + "-before-resume")
    resumed = runner.run(smoke_config(tmp_path, 2), resume=half)
    return tmp_path, full, half + "-before-resume", resumed


def test_resumed_run_equals_the_uninterrupted_run(runs):
    tmp_path, full, _, resumed = runs
    assert resumed != full
    config = smoke_config(tmp_path, 2)
    a, b = final_state(full, config), final_state(resumed, config)
    assert int(a.iteration[0]) == int(b.iteration[0]) == 2
    for x, y in zip(jax.tree.leaves((a.params, a.opt_state, a.obs_stats, a.rng)), jax.tree.leaves((b.params, b.opt_state, b.obs_stats, b.rng))):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.env_state.obs["state"], b.env_state.obs["state"])
    with open(os.path.join(full, "eval.csv")) as f, open(os.path.join(resumed, "eval.csv")) as g:
        assert f.read() == g.read()


def test_run_directory_holds_config_metrics_plots_report(runs):
    _, full, _, _ = runs
    for name in ("config.json", "train.csv", "eval.csv", "learning_curve.png", "report.md", "timing.json"):
        assert os.path.exists(os.path.join(full, name)), name
    assert any(name.startswith("events") for name in os.listdir(os.path.join(full, "tensorboard")))
    report = open(os.path.join(full, "report.md")).read()
    assert "first evaluation (iteration 0)" in report and "last evaluation (iteration 2)" in report
    assert Checkpointer(os.path.join(full, "checkpoints")).latest_step() == 2


def test_resume_refuses_a_checkpoint_of_another_task_or_network(runs):
    tmp_path, _, half, _ = runs
    config = smoke_config(tmp_path, 2)
    other_task = dataclasses.replace(config, task=dataclasses.replace(config.task, variant="xyz"))
    with pytest.raises(CheckpointMismatch, match="task.variant: checkpoint 'rotate_z' vs now 'xyz'"):
        runner.run(other_task, resume=half)
    other_network = dataclasses.replace(config, agent=dataclasses.replace(config.agent, policy_hidden_sizes=(64,)))
    with pytest.raises(CheckpointMismatch, match="agent.policy_hidden_sizes"):
        runner.run(other_network, resume=half)


def test_an_interrupted_save_leaves_the_last_complete_checkpoint_readable(runs):
    tmp_path, _, half, _ = runs
    checkpoints = os.path.join(half, "checkpoints")
    # what an interrupted orbax save leaves behind: a temporary directory never committed
    os.makedirs(os.path.join(checkpoints, "2.orbax-checkpoint-tmp-1234", "state"))
    checkpointer = Checkpointer(checkpoints)
    assert checkpointer.latest_step() == 1
    state = final_state(half, smoke_config(tmp_path, 1))
    assert int(state.iteration[0]) == 1


def test_a_finished_run_saves_its_policy_and_a_fresh_process_acts_as_the_trainer(runs, tmp_path):
    tmp_path_runs, full, _, _ = runs
    config = smoke_config(tmp_path_runs, 2)
    state = final_state(full, config)
    agent = runner.trainer_for(config).agent
    obs = jax.tree.map(lambda x: np.asarray(x[0, :4]), state.env_state.obs)
    expected = np.asarray(agent.act(jax.tree.map(lambda x: x[0], agent.policy(state)), obs))
    np.savez(tmp_path / "obs.npz", **obs)
    script = (
        "import sys, numpy as np; from mjx_dex import policy; "
        "p = policy.load(sys.argv[1], seed=0); obs = dict(np.load(sys.argv[2])); "
        "np.save(sys.argv[3], np.asarray(p(obs))); print(p.agent_name, p.task_name)"
    )
    result = subprocess.run(
        [sys.executable, "-c", script, full, str(tmp_path / "obs.npz"), str(tmp_path / "actions.npy")],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.split()[-2:] == ["ppo", config.task_name]
    np.testing.assert_array_equal(np.load(tmp_path / "actions.npy"), expected)


def test_loading_a_policy_from_a_directory_without_one_or_a_missing_seed_is_refused(runs, tmp_path):
    from mjx_dex import policy

    _, full, _, _ = runs
    with pytest.raises(policy.PolicyFileError, match="no saved policy"):
        policy.load(str(tmp_path))
    with pytest.raises(policy.PolicyFileError, match="seed 3 out of range, the run trained 1 seed"):
        policy.load(full, seed=3)


def test_cli_lists_experiments_and_refuses_unknown_names(capsys):
    assert main(["--list"]) == 0
    assert "quickstart" in capsys.readouterr().out
    assert main(["no_such_experiment"]) == 2
    assert "unknown experiment 'no_such_experiment'; known experiments: collect_demos, grasp_algos, hand_block_fast, kinesthetic, marl_vs_single, needle, pirl, quickstart" in capsys.readouterr().err
    assert main(["quickstart", "--agent.num_envs", "0"]) == 2
    assert "num_envs" in capsys.readouterr().err
    assert main(["quickstart", "--task_name", "hand_cube"]) == 2
    assert "known tasks: hand_block, hand_egg" in capsys.readouterr().err


def test_cli_resume_of_a_missing_run_is_refused(tmp_path, capsys):
    assert main(["quickstart", "--smoke", "--resume", str(tmp_path / "nowhere")]) == 2
    assert "no complete checkpoint" in capsys.readouterr().err


def test_module_entry_point_runs_quickstart_smoke_bit_identical_to_the_same_run_in_this_process(runs, tmp_path):
    tmp_path_runs, full, _, _ = runs
    result = subprocess.run(
        [sys.executable, "-m", "experiments.run", "quickstart", "--smoke", *quickstart_on_hand.ARGS, "--run.progress", "false",
         "--run.output_dir", str(tmp_path)],
        cwd=REPO, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    run_dirs = os.listdir(tmp_path / "quickstart")
    assert len(run_dirs) == 1 and os.path.exists(tmp_path / "quickstart" / run_dirs[0] / "report.md")
    other = str(tmp_path / "quickstart" / run_dirs[0])
    for name in ("train.csv", "eval.csv"):  # the same config and seed in another process: the same numbers, bit for bit
        with open(os.path.join(full, name)) as f, open(os.path.join(other, name)) as g:
            assert f.read() == g.read()
    config = smoke_config(tmp_path_runs, 2)
    for a, b in zip(jax.tree.leaves(final_state(other, config)), jax.tree.leaves(final_state(full, config))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_the_trainer_is_reused_while_its_programs_stay_the_same(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_trainers", collections.OrderedDict())  # the other tests' trainers stay kept
    config = smoke_config(tmp_path, 2)
    trainer = runner.trainer_for(config)
    longer = smoke_config(tmp_path, 7)
    other_seed = dataclasses.replace(config, run=dataclasses.replace(config.run, seed=5, eval_every=3))
    assert runner.trainer_for(longer) is trainer and runner.trainer_for(other_seed) is trainer
    other_network = dataclasses.replace(config, agent=dataclasses.replace(config.agent, policy_hidden_sizes=(64,)))
    other_seed_count = dataclasses.replace(config, run=dataclasses.replace(config.run, num_seeds=2))
    for other in (other_network, other_seed_count):
        assert runner.trainer_for(other) is not trainer
    assert runner.trainer_for(config) is trainer  # kept, and now the most recently used
    others = [dataclasses.replace(config, agent=dataclasses.replace(config.agent, policy_hidden_sizes=(width,)))
              for width in range(1, runner.TRAINERS_KEPT + 1)]  # fmt: skip
    assert len({id(runner.trainer_for(other)) for other in others}) == runner.TRAINERS_KEPT
    assert runner.trainer_for(others[-1]) is runner.trainer_for(others[-1])
    assert runner.trainer_for(config) is not trainer  # the least recently used was dropped


def test_a_run_directory_from_before_agents_were_named_resumes_as_ppo(tmp_path):
    from mjx_dex.config import to_dict

    config = smoke_config(tmp_path, 2)
    current = to_dict(config)
    old_layout = {k: v for k, v in current.items() if k not in ("agent_name", "agent")} | {"ppo": current["agent"]}
    assert runner.upgrade_config(old_layout) == current
    runner.check_resumable(old_layout, smoke_config(tmp_path, 5))  # longer: allowed
    assert runner.same_training(old_layout, config)


def test_resuming_a_run_of_another_agent_is_refused_naming_both(tmp_path):
    from mjx_dex.config import to_dict

    config = smoke_config(tmp_path, 2)
    saved = to_dict(config) | {"agent_name": "sac"}
    with pytest.raises(CheckpointMismatch, match="different agent_name.*'sac' vs now 'ppo'"):
        runner.check_resumable(saved, config)


def test_a_corrupted_latest_checkpoint_is_reported_and_the_older_one_resumes_exactly(runs, tmp_path, capsys):
    tmp_path_runs, full, _, _ = runs
    copy = str(tmp_path / "run")
    shutil.copytree(full, copy)
    for folder, _, files in os.walk(os.path.join(copy, "checkpoints", "2")):
        for name in files:  # every file of the newest checkpoint truncated to half, as a crash mid-write on disk could
            path = os.path.join(folder, name)
            with open(path, "r+b") as f:
                f.truncate(os.path.getsize(path) // 2)
    runner.run(smoke_config(tmp_path_runs, 2), resume=copy)
    warning = capsys.readouterr().err
    assert os.path.join(copy, "checkpoints", "2") in warning and "trying the next older one" in warning
    for name in ("train.csv", "eval.csv"):
        with open(os.path.join(full, name)) as f, open(os.path.join(copy, name)) as g:
            assert f.read() == g.read()  # rows after step 1 rewritten once, identical to the uninterrupted run
    resumed, uninterrupted = final_state(copy, smoke_config(tmp_path_runs, 2)), final_state(full, smoke_config(tmp_path_runs, 2))
    for a, b in zip(jax.tree.leaves(resumed), jax.tree.leaves(uninterrupted)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


KILL_SCRIPT = """
import os, signal, sys
import orbax.checkpoint as ocp
from mjx_dex.experiments import report, runner
from mjx_dex.experiments.run import main

point, nth, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
calls = [0]

def killing(function):
    def wrapper(*args, **kwargs):
        calls[0] += 1
        if calls[0] == nth:
            os.kill(os.getpid(), signal.SIGKILL)
        return function(*args, **kwargs)
    return wrapper

if point == "checkpoint":  # orbax has started writing the step (temporary directory), not yet committed it
    ocp.CheckpointManager.wait_until_finished = killing(ocp.CheckpointManager.wait_until_finished)
elif point == "evaluation":  # eval_keys' first call gives the shapes the evaluation compiles for
    runner.eval_keys = killing(runner.eval_keys)
elif point == "report":
    report.write_report = killing(report.write_report)
sys.exit(main(["quickstart", "--smoke", *HAND_ARGS, "--run.progress", "false", "--run.output_dir", out,
               "--agent.num_iterations", "3"]))
""".replace("HAND_ARGS", repr(quickstart_on_hand.ARGS))


@pytest.fixture(scope="module")
def three_iterations(runs):
    tmp_path_runs = runs[0]
    return runner.run(smoke_config(tmp_path_runs, 3))


@pytest.mark.parametrize("point, nth", [("checkpoint", 2), ("evaluation", 4), ("report", 1)])
def test_a_run_killed_at_any_point_resumes_to_the_uninterrupted_result(runs, three_iterations, tmp_path, point, nth):
    tmp_path_runs = runs[0]
    killed = subprocess.run([sys.executable, "-c", KILL_SCRIPT, point, str(nth), str(tmp_path)], cwd=REPO,
                            capture_output=True, text=True, timeout=900)  # fmt: skip
    assert killed.returncode == -9, killed.stderr[-2000:]
    (run_dir,) = [str(p) for p in (tmp_path / "quickstart").iterdir()]
    runner.run(smoke_config(tmp_path_runs, 3), resume=run_dir)
    for name in ("train.csv", "eval.csv"):
        with open(os.path.join(three_iterations, name)) as f, open(os.path.join(run_dir, name)) as g:
            assert f.read() == g.read(), name  # every iteration once, the same values
    assert os.path.exists(os.path.join(run_dir, "report.md")) and os.path.exists(os.path.join(run_dir, "policy", "policy.json"))
    config = smoke_config(tmp_path_runs, 3)
    for a, b in zip(jax.tree.leaves(final_state(run_dir, config)), jax.tree.leaves(final_state(three_iterations, config))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


README = os.path.join(REPO, "README.md")
README_RUN_DIR = "runs/quickstart/20261216-101500-000000"
"""The README's example run directory ("your run's directory"): the test puts a finished run there."""


def test_every_python_block_of_the_readme_runs_as_written(runs, tmp_path, monkeypatch):
    """Each ```python block of README.md, in order, in a fresh namespace, from a directory
    where the saved-policy example's run directory holds a finished quickstart run (the
    Brax recipe, the one block that trains with Brax, has its own test in test_brax_compat)."""
    import re

    _, full, _, _ = runs
    blocks = re.findall(r"```python\n(.*?)```", open(README).read(), re.S)
    assert len(blocks) >= 4 and any(README_RUN_DIR in block for block in blocks)
    os.makedirs(tmp_path / os.path.dirname(README_RUN_DIR))
    shutil.copytree(full, tmp_path / README_RUN_DIR)
    monkeypatch.chdir(tmp_path)
    ran = 0
    for index, block in enumerate(blocks):
        if "brax_ppo.train" in block:
            continue
        exec(compile(block, f"README.md python block {index + 1}", "exec"), {"__name__": f"readme_block_{index + 1}"})
        ran += 1
    assert ran == len(blocks) - 1


def test_the_report_leads_with_the_primary_metric_per_seed_and_refuses_one_the_run_lacks():
    from mjx_dex.config import ConfigError
    from mjx_dex.experiments import report

    rows = [{"iteration": it, "env_steps": 100.0 * it, "seed": seed, "eval/position_error_m": error, "eval/success": 0.0}
            for it, seed, error in [(0, 0, 0.30), (0, 1, 0.20), (10, 0, 0.10), (10, 1, 0.25)]]  # fmt: skip
    (lead, blank) = report.primary_metric_lines(rows, "position_error_m")
    # mean 0.25 -> 0.175; per seed -0.20 (better: an error falls) and +0.05
    assert lead.startswith("**position_error_m** (lower is better): 0.250 ± ") and blank == ""
    assert "0.175 ± " in lead and "change per seed: -0.200, +0.050; 1 of 2 seeds better." in lead
    assert "(higher is better)" in report.primary_metric_lines(rows, "eval/success")[0]
    with pytest.raises(ConfigError, match=r"'run.primary_metric': 'orientation_error_rad' is not an evaluation metric.*position_error_m"):
        report.primary_metric_lines(rows, "orientation_error_rad")


def test_a_run_saved_before_the_head_advantage_default_changed_is_the_same_training(tmp_path):
    """Configs saved before issue 42 hold normalize_head_advantages=True, the old default; a
    single-critic run never read it, so it still matches today's config (merged runs are kept)."""
    import json

    config = smoke_config(tmp_path, 2)
    saved = json.loads(json.dumps(runner.to_dict(config)))
    saved["agent"]["normalize_head_advantages"] = True
    assert not config.agent.multi_critic and runner.same_training(saved, config)
    multi = dataclasses.replace(config, agent=dataclasses.replace(config.agent, multi_critic=True))
    saved_multi = json.loads(json.dumps(runner.to_dict(multi)))
    saved_multi["agent"]["normalize_head_advantages"] = True
    assert not runner.same_training(saved_multi, multi)  # a multi-critic run did read it


# -- deadlines on a clock the test controls (issue 44) ------------------------------------


def test_time_for_another_iteration_by_hand():
    reserve = runner.REPORT_RESERVE_S
    # at 100 s of 200: this iteration saves (20 s), the next takes 10 s and is evaluated (3 s), then a 20 s save
    assert runner.time_for_another_iteration(100.0, 200.0, 10.0, 3.0, 20.0, saves_now=True, evaluates_next=True)
    limit = 100.0 + 20.0 + 10.0 + 3.0 + 20.0 + reserve
    assert runner.time_for_another_iteration(100.0, limit, 10.0, 3.0, 20.0, saves_now=True, evaluates_next=True)
    assert not runner.time_for_another_iteration(100.0, limit - 0.1, 10.0, 3.0, 20.0, saves_now=True, evaluates_next=True)
    assert runner.time_for_another_iteration(100.0, limit - 23.0, 10.0, 3.0, 20.0, saves_now=False, evaluates_next=False)


def test_the_process_age_counts_from_the_process_start():
    child = subprocess.run([sys.executable, "-c", "import time; time.sleep(1.5); from mjx_dex.experiments import runner; "
                            "print(runner.process_age_s())"], capture_output=True, text=True, timeout=300, cwd=REPO)  # fmt: skip
    assert child.returncode == 0, child.stderr[-2000:]
    assert 1.5 <= float(child.stdout.strip().splitlines()[-1]) < 300


def test_a_run_stops_where_its_last_iteration_checkpoint_and_report_fit_the_deadline(tmp_path, monkeypatch):
    """Every iteration takes 10 s of the test's clock, every evaluation 3 s, every checkpoint
    20 s (the smoke size evaluates and checkpoints each iteration), nothing else takes time.
    After iteration i (the evaluation at 0 included) the clock reads 33 i - 17 s before that
    iteration's save; another iteration needs 20 + 10 + 3 + 20 s and the report's reserve 5 s:
    at 200 s that fits after iteration 4 (115 + 58 = 173) and not after 5 (148 + 58 = 206), so
    the run stops at 5 and ends at 168 s, where the old rule (stop once past the limit) ran on
    to iteration 7 and 234 s."""
    clock = FakeClock()
    monkeypatch.setattr(runner, "clock", clock)
    make_trainer = runner.trainer_for

    class TimedCheckpointer(runner.Checkpointer):
        def save(self, *args, **kwargs):
            clock.now_s += 20.0
            return super().save(*args, **kwargs)

    monkeypatch.setattr(runner, "trainer_for", lambda config: TimedTrainer(make_trainer(config), clock, 10.0, 3.0))
    monkeypatch.setattr(runner, "Checkpointer", TimedCheckpointer)
    config = smoke_config(tmp_path, 20)
    config = dataclasses.replace(config, run=dataclasses.replace(config.run, stop_after_s=200.0))
    begin = clock()
    run_dir = runner.run(config)
    assert clock() - begin == pytest.approx(168.0)
    assert Checkpointer(os.path.join(run_dir, "checkpoints")).latest_step() == 5
