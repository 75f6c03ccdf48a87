"""marl_vs_single at smoke size: three agents on both hand tasks, seeds vmapped."""

import csv
import os

import jax
import numpy as np
import pytest

from mjx_dex.checkpoint import Checkpointer
from mjx_dex.experiments import configs, runner


@pytest.fixture(scope="module")
def comparison_dir(smoke_experiment):
    return smoke_experiment("marl_vs_single")


def last_train_row(run_dir):
    with open(os.path.join(run_dir, "train.csv")) as f:
        return list(csv.DictReader(f))[-1]


@pytest.mark.parametrize("task", ["hand_block", "hand_egg"])
def test_each_agent_logs_its_heads_dynamics_and_curiosity(comparison_dir, task):
    expected = {
        "multi_critic": ["loss/value_ext", "loss/value_hand", "loss/value_unc", "loss/dynamics_nll", "curiosity/r_unc_mean", "curiosity/r_unc_std"],
        "single_composite": ["loss/value_composite", "loss/dynamics_nll", "curiosity/r_unc_mean", "curiosity/r_unc_std"],
        "ppo": ["loss/value_composite"],
    }  # fmt: skip
    for agent, names in expected.items():
        row = last_train_row(comparison_dir / task / agent)
        assert int(row["iteration"]) == 2
        for name in names:
            assert np.isfinite(float(row[name])), (agent, name)
    assert "loss/dynamics_nll" not in last_train_row(comparison_dir / task / "ppo")


def test_trained_parameters_are_finite(comparison_dir):
    for experiment in configs.smoke(configs.marl_vs_single()).runs():
        run_dir = comparison_dir / experiment.task_name / experiment.name.rsplit("/", 1)[-1]
        like = runner.trainer_for(experiment).abstract_state(runner.seed_keys(experiment))
        state = Checkpointer(str(run_dir / "checkpoints")).restore_state(like)
        leaves = jax.tree.leaves((state.params, state.curiosity))
        assert leaves and all(np.all(np.isfinite(leaf)) for leaf in leaves)


def test_report_has_curves_and_a_table_per_task(comparison_dir):
    report = (comparison_dir / "report.md").read_text()
    for task in ("hand_block", "hand_egg"):
        assert f"## {task}" in report and (comparison_dir / f"{task}.png").exists()
    assert report.count("| multi_critic |") == 2 and "episode/return/ext" in report
