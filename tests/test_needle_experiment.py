"""needle (surgical2024handover): dense vs sparse vs dense-then-sparse PPO on needle_lift and PPO on
needle_handover, at smoke size (whose lift arms are dense and dense_then_sparse, ``NeedleExperiment.smoke``)."""

import csv
import dataclasses

import jax
import numpy as np
import optax
import pytest

from mjx_dex.checkpoint import Checkpointer
from mjx_dex.experiments import configs, needle, report, runner
from mjx_dex.experiments.needle import TERMINATIONS, training_rows, trend, with_timeouts, write_report
from mjx_dex.experiments.run import main
from mjx_dex.experiments.runner import final_rows
from mjx_dex.tasks import needle as nd


@pytest.fixture(scope="module")
def experiment_dir(smoke_experiment):
    return smoke_experiment("needle")


def test_trend_counts_the_evaluations_against_the_change():
    assert trend(np.array([0.0, 0.1, 0.05, 0.3])) == "rose from 0.000 to 0.300 (fell at 1 of 3 evaluation steps)"
    assert trend(np.array([1.0, 0.8, 0.9, 0.5])) == "fell from 1.000 to 0.500 (rose at 1 of 3 evaluation steps)"
    assert trend(np.array([0.0, 0.0])) == "stayed flat from 0.000 to 0.000 (moved at 0 of 1 evaluation steps)"


def test_report_from_recorded_evaluations(tmp_path):
    """Dense lifts more often and times out less than sparse; the handover has not run yet."""
    config = configs.needle()
    for run_name, experiment in config.runs()[:2]:
        last = experiment.agent.num_iterations
        success = {"lift_dense": (0.0, 0.4), "lift_sparse": (0.0, 0.1)}[run_name]
        rows = [{"iteration": i, "env_steps": i * 10, "seed": seed, "eval/approach": 0.5, "eval/grasp": 0.5, "eval/lift": s,
                 "eval/success": s, "eval/failure": 0.1} for i, s in zip((0, last), success) for seed in (0, 1)]  # fmt: skip
        (tmp_path / run_name).mkdir()
        with open(tmp_path / run_name / "eval.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    report = open(write_report(str(tmp_path), config)).read()
    assert "| lift_dense | 1220 | 0.500 ± 0.000 | 0.500 ± 0.000 | 0.400 ± 0.000 | 0.400 ± 0.000 | 0.100 ± 0.000 | 0.500 ± 0.000 |" in report
    assert "| handover |" not in report and not (tmp_path / "handover.png").exists()
    assert "- lift_dense: grasp stayed flat" in report and "timeout fell from 0.900 to 0.500" in report
    assert "- lift_dense has the highest final success (0.400; lift_sparse 0.100)." in report


def test_training_rows_are_each_terms_part_of_the_return_and_the_terminations():
    """Known values: each term's logged part of the return as it is (``EpisodeWrapper`` already
    scaled it; issue 43 found it scaled twice); 1 - success - failure; nan where no episode ended."""
    task = configs.needle().lift_task
    parts = {k: float(i + 1) for i, k in enumerate(nd.DENSE_TERMS)}  # the wrapper's scale x episode sum, per term
    logged = {"iteration": 1.0, "env_steps": 32.0, "seed": 0.0, "episode_end/success": 0.25, "episode_end/failure": 0.5,
              **{f"episode_end/episode/return/{k}": v for k, v in parts.items()}}  # fmt: skip
    ended, none_ended = training_rows([{**logged, "train/episodes": 8.0}, {**logged, "train/episodes": 0.0}], task)
    assert {k: ended[f"return/{k}"] for k in nd.DENSE_TERMS} == parts
    assert task.reward_weights["hold"] != 1.0 and task.reward_weights["drop"] != 1.0  # a second scaling would show
    assert (ended["success"], ended["failure"], ended["timeout"]) == (0.25, 0.5, 0.25)
    assert set(ended) == {"iteration", "env_steps", "seed", *TERMINATIONS, *(f"return/{k}" for k in nd.DENSE_TERMS)}
    assert all(np.isnan(none_ended[k]) for k in ended if k not in ("iteration", "env_steps", "seed"))


def test_the_report_covers_the_smoke_arms_their_reward_terms_and_terminations(experiment_dir):
    text = (experiment_dir / "report.md").read_text()
    for line in ("| lift_dense |", "| lift_dense_then_sparse |", "| handover |", "[surgical2024handover]", "## Against the paper",
                 "`sparse_from_step` = 5 of its 8 steps (32 env steps per seed", "## Reward terms and terminations over training",
                 "![lift reward terms](lift_rewards.png)", "![handover reward terms](handover_rewards.png)",
                 "![training terminations](training_terminations.png)"):  # fmt: skip
        assert line in text, line
    for image in ("subtasks.png", "terminations.png", "handover.png", "lift_rewards.png", "handover_rewards.png", "training_terminations.png"):
        assert (experiment_dir / image).exists(), image


SAME_TRAINING_RTOL = 1e-3
"""How close two runs of the same training are when their programs differ (the reward set is part
of the compiled task): XLA rounds them differently, and the resting needle's contacts carry the
difference on. At the suite's optimisation level 0 (tests/xla_options.py, AVX2) the needle's angular
speed of lift_dense and lift_dense_then_sparse is 9-36% apart after iteration 1's 4 steps (at 1e-3
rad/s, rounding noise), their reward terms up to 1.3e-4 relatively (angular_stability). Both arms
are bit for bit the same when compiled at level 3, or when lift_dense is a dense-then-sparse run
whose switch never comes (the same program): the difference is rounding, not training."""


def adam_reach(learning_rate: float, updates: int) -> float:
    """How far apart one weight of two runs from the same parameters can be after one iteration:
    Adam moves a weight by at most lr in its first step and about 1.7 lr in its second (bias
    corrected, beta 0.9 / 0.999), so two runs whose gradients disagree in sign (the first-layer
    weights of inputs at rounding noise, such as a resting needle's velocities) end up to about
    2 x 2 lr x updates apart; a different initialisation is 10-100x further."""
    return 4.0 * learning_rate * updates


def test_the_switch_run_changes_reward_set_at_its_step(experiment_dir):
    """lift_dense_then_sparse (smoke: sparse from env step 5, 4-step episodes, 4 steps per iteration):
    iteration 1's training episodes paid only dense terms, those of lift_dense (the same agent and
    seeds, so far the same training; equal to float rounding, ``SAME_TRAINING_RTOL``), iteration 2's only
    sparse ones."""
    def returns(run_name, terms):
        rows = report.read_csv(str(experiment_dir / run_name / "train.csv"))
        assert all(r["train/episodes"] == 8 for r in rows)  # one episode per environment and iteration
        return {(r["iteration"], r["seed"]): {k: r[f"episode_end/episode/return/{k}"] for k in terms} for r in rows}

    switch, dense = returns("lift_dense_then_sparse", nd.DENSE_THEN_SPARSE_TERMS), returns("lift_dense", nd.DENSE_TERMS)
    assert sorted(switch) == [(1, 0), (1, 1), (2, 0), (2, 1)]
    for seed in (0, 1):
        before, after = switch[1, seed], switch[2, seed]
        assert {k: before[k] for k in nd.DENSE_TERMS} == pytest.approx(dense[1, seed], rel=SAME_TRAINING_RTOL)
        assert before["approach"] > 0
        assert all(before[k] == 0.0 for k in set(nd.SPARSE_TERMS) - {"action_rate"})
        assert all(after[k] == 0.0 for k in set(nd.DENSE_TERMS) - {"action_rate"}) and after["pass_target"] < 0


def test_the_switch_run_continues_with_the_same_parameters_and_optimiser(experiment_dir):
    """One checkpoint lineage: at iteration 1 (dense) the switch run's parameters are lift_dense's (the
    same initialisation and training; weights of inputs at rounding noise within ``adam_reach``);
    iteration 2 (sparse) continued from them: Adam's step count holds the updates of both
    iterations, the environments' clock ran on, and the parameters are now further from
    lift_dense's than rounding took them (measured 4x on a 2-core AVX2 CPU)."""
    experiments = dict(configs.smoke(configs.needle()).runs())

    def checkpoints(run_name):
        directory = experiment_dir / run_name / "checkpoints"
        assert sorted(p.name for p in directory.iterdir()) == ["1", "2"]
        experiment = experiments[run_name]
        like = runner.trainer_for(experiment).abstract_state(runner.seed_keys(experiment))  # the smoke run's kept trainer
        return [Checkpointer(str(directory)).restore_state(like, step) for step in (1, 2)]

    (first, second), (dense_first, dense_second) = checkpoints("lift_dense_then_sparse"), checkpoints("lift_dense")
    agent = experiments["lift_dense_then_sparse"].agent
    updates = agent.num_minibatches * agent.num_epochs
    reach = adam_reach(agent.learning_rate, updates)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=0, atol=reach), first.params, dense_first.params)
    np.testing.assert_array_equal(optax.tree_utils.tree_get(first.opt_state, "count"), [updates, updates])
    np.testing.assert_array_equal(optax.tree_utils.tree_get(second.opt_state, "count"), [2 * updates, 2 * updates])
    np.testing.assert_array_equal(first.env_state.metrics["env_steps"], agent.unroll_length)
    np.testing.assert_array_equal(second.env_state.metrics["env_steps"], 2 * agent.unroll_length)
    distance = lambda a, b: float(optax.tree_utils.tree_norm(optax.tree_utils.tree_sub(a, b)))
    assert distance(second.params, dense_second.params) > 2 * distance(first.params, dense_first.params)  # the sparse set's update


def test_every_run_finishes_and_its_terminations_sum_to_one(experiment_dir):
    config = configs.smoke(configs.needle())
    for run_name, experiment in config.runs():
        rows = final_rows(str(experiment_dir / run_name), experiment)
        assert rows is not None and len(rows) == config.run.num_seeds, run_name
        for row in with_timeouts(rows):
            shares = [row[f"eval/{t}"] for t in TERMINATIONS]
            assert all(0.0 <= s <= 1.0 + 1e-6 for s in shares) and sum(shares) == pytest.approx(1.0), (run_name, shares)
            assert all(0.0 <= row[f"eval/{s}"] <= 1.0 for s in ("approach", "grasp", "lift"))


def test_resume_of_the_finished_experiment_trains_nothing(experiment_dir):
    config = configs.smoke(configs.needle())
    paths = [experiment_dir / name / file for name, _ in config.runs() for file in ("eval.csv", "timing.json")]
    before = [p.stat().st_mtime_ns for p in paths]
    assert main(["needle", "--smoke", "--resume", str(experiment_dir), "--run.progress", "false"]) == 0
    assert [p.stat().st_mtime_ns for p in paths] == before


def test_a_rate_switch_is_read_per_seed_from_the_training_rows():
    config = configs.needle()
    lift = dataclasses.replace(config.lift_task, reward_set="dense_then_sparse")
    assert lift.sparse_switch == "rate" and lift.wrappers.switch_metric == "lift" and lift.wrappers.switch_rate == 0.5
    column = needle.SWITCHED_COLUMN
    rows = [{"seed": 0, "env_steps": 1000.0, column: 0.0}, {"seed": 1, "env_steps": 1000.0, column: 0.0},
            {"seed": 0, "env_steps": 2000.0, column: 1.0}, {"seed": 1, "env_steps": 2000.0, column: 0.0},
            {"seed": 0, "env_steps": 3000.0, column: 0.0}, {"seed": 1, "env_steps": 3000.0}]  # fmt: skip
    # seed 0 switched within its second iteration (a later iteration without ended episodes logs 0), seed 1 never
    switches = needle.switch_env_steps(config, lift, rows)
    assert switches == {"seed 0": 2000.0, "seed 1": None}
    text = needle.switch_lines(config, lift, 1952, switches)[0]
    assert "pass the `lift` test at a running rate of at least 0.5" in text and "seed 0 by 2000 env steps; seed 1 never" in text
    clock = dataclasses.replace(lift, sparse_switch="step", sparse_from_step=11)
    assert needle.switch_env_steps(config, clock, rows) == {"all seeds": 10.0 * config.ppo.num_envs}
    assert "`sparse_from_step` = 11 of its 1952 steps (40960 env steps per seed" in needle.switch_lines(
        config, clock, 1952, needle.switch_env_steps(config, clock, rows))[0]


def test_bad_values_are_refused_by_name(capsys):
    assert main(["needle", "--smoke", "--reward_sets", "dense,medium"]) == 2
    assert "reward_sets" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--lift_env_steps", "0"]) == 2
    assert "lift_env_steps" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--handover_task.task", "lift"]) == 2
    assert "handover_task.task" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--lift_task.sparse_from_step", "9"]) == 2  # the smoke's runs take 8 steps per env
    assert "'lift_task.sparse_from_step': 9 is beyond the run's 8 steps per environment" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--lift_task.sparse_from_step", "0"]) == 2
    assert "'lift_task.sparse_from_step': must be an integer >= 1" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--handover_task.reward_set", "dense_then_sparse", "--handover_task.sparse_from_step", "100"]) == 2
    assert "handover_task.sparse_from_step" in capsys.readouterr().err
