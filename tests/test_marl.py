"""marl_vs_single at smoke size: three agents on hand_block, the multi-critic one on hand_egg, seeds vmapped."""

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


def test_the_smoke_size_trains_each_agent_on_one_task_and_one_agent_on_the_other():
    names = [e.name.split("/", 1)[1] for e in configs.smoke(configs.marl_vs_single()).runs()]
    assert names == ["hand_block/multi_critic", "hand_block/single_composite", "hand_block/ppo", "hand_egg/multi_critic"]
    assert len(configs.marl_vs_single().runs()) == 6  # the experiment itself trains every task x agent


def test_each_agent_logs_its_heads_dynamics_and_curiosity(comparison_dir):
    expected = {
        "multi_critic": ["loss/value_ext", "loss/value_hand", "loss/value_unc", "loss/dynamics_nll", "curiosity/r_unc_mean", "curiosity/r_unc_std"],
        "single_composite": ["loss/value_composite", "loss/dynamics_nll", "curiosity/r_unc_mean", "curiosity/r_unc_std"],
        "ppo": ["loss/value_composite"],
    }  # fmt: skip
    for experiment in configs.smoke(configs.marl_vs_single()).runs():
        task, agent = experiment.name.split("/")[1:]
        row = last_train_row(comparison_dir / task / agent)
        assert int(row["iteration"]) == 2
        for name in expected[agent]:
            assert np.isfinite(float(row[name])), (task, agent, name)
    assert "loss/dynamics_nll" not in last_train_row(comparison_dir / "hand_block" / "ppo")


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
