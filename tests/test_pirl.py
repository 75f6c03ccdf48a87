"""pirl (li2025pirl): expert demonstrations, BC, BC + residual PPO and PPO on space_grasp at smoke size."""

import dataclasses
import json

import numpy as np
import pytest

from mjx_dex import demos, policy
from mjx_dex.config import ConfigError
from mjx_dex.experiments import configs
from mjx_dex.experiments.pirl import per_level_success
from mjx_dex.experiments.run import main
from mjx_dex.experiments.runner import final_rows


@pytest.fixture(scope="module")
def experiment_dir(smoke_experiment):
    return smoke_experiment("pirl")


def test_the_smoke_run_collects_demonstrations_fitting_the_task(experiment_dir):
    config = configs.smoke(configs.pirl())
    data = demos.load(str(experiment_dir / "demos" / "demos.npz"), "space_grasp", config.task, observation_size=15, action_size=7)
    summary = json.loads((experiment_dir / "demos" / "summary.json").read_text())
    assert summary["episodes"] == config.demos.num_episodes and data.num_episodes == summary["kept"] >= 1
    assert np.all(data.episode_success == 1.0)  # failed expert episodes are left out
    assert np.all(np.abs(data.actions) <= 1.0)


def test_every_method_finishes_and_the_report_compares_them(experiment_dir):
    config = configs.smoke(configs.pirl())
    for method, experiment in config.runs(str(experiment_dir)):
        rows = final_rows(str(experiment_dir / method), experiment)
        assert rows is not None and len(rows) == config.run.num_seeds, method
        overall, per_level = per_level_success(rows, len(config.task.perturbation_levels))
        assert overall.shape == (2,) and per_level.shape == (len(config.task.perturbation_levels), 2)
    report = (experiment_dir / "report.md").read_text()
    for text in ("| bc |", "| residual_ppo |", "| ppo |", "paper: +0.145", "0.895", "level x"):
        assert text in report, text
    assert (experiment_dir / "success_vs_perturbation.png").exists() and (experiment_dir / "training.png").exists()


def test_residual_ppo_saves_the_superimposed_policy(experiment_dir):
    residual = policy.load(str(experiment_dir / "residual_ppo"), seed=1)
    base = policy.load(str(experiment_dir / "bc"), seed=0)
    assert residual.agent_name == "residual_ppo" and base.agent_name == "bc"
    obs = {"state": np.zeros((3, 15), np.float32), "privileged_state": np.zeros((3, 53), np.float32)}
    residual_action, base_action = np.asarray(residual(obs)), np.asarray(base(obs))
    assert residual_action.shape == base_action.shape == (3, 7)
    scale = residual.agent.config.residual_scale
    assert np.all(np.abs(residual_action - base_action) <= scale + 1e-6)


def test_collect_demos_cli_writes_a_dataset(tmp_path):
    path = tmp_path / "demos.npz"
    assert main(["collect_demos", "--smoke", "--num-episodes", "5", "--output_dir", str(tmp_path), "--output_path", str(path)]) == 0
    data = demos.load(str(path), "space_grasp")
    assert data.num_episodes <= 5 and data.observations.shape[1] == 15


def test_bad_input_is_refused(tmp_path):
    config = configs.pirl()
    with pytest.raises(ConfigError, match="env_steps"):
        dataclasses.replace(config, env_steps=0)
    from mjx_dex import agents, tasks

    task = tasks.make("space_grasp")
    bad = config.residual_ppo.smoke()
    with pytest.raises(ConfigError, match="base_policy_dir"):
        agents.make("residual_ppo", bad, task, 10)
    missing = dataclasses.replace(bad, base_policy_dir=str(tmp_path))
    with pytest.raises(ConfigError, match="no saved policy"):
        agents.make("residual_ppo", missing, task, 10)
