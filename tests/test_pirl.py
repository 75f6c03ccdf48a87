"""pirl (li2025pirl): expert demonstrations, BC, BC + residual PPO and PPO on space_grasp at smoke size.

The smoke experiment collects its demonstrations with the noise models on; their wiring
(latency, pose error, both off) is checked exactly on ``Clock``, a task without physics,
which compiles in a second (test_space_grasp checks what the pose error means to the
space_grasp expert)."""

import csv
import dataclasses
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

from mjx_dex import agents, demos, policy, tasks
from mjx_dex.agents import acting
from mjx_dex.config import ConfigError
from mjx_dex.experiments import configs
from mjx_dex.experiments.collect_demos import expert_rollout
from mjx_dex.experiments.pirl import METHODS, method_rows, per_level_success, success_by_seed, write_report
from mjx_dex.experiments.run import main
from mjx_dex.experiments.runner import final_rows


class Clock(Env):
    """A task whose simulator state is the step count t; its expert's action reads back
    (t of the simulator state it acts on, t of its info, the pose error it was given)."""

    name, observation_size, action_size, backend = "clock", 1, 8, "none"

    def reset(self, rng):
        zero = jnp.zeros(())
        return State({"t": zero}, {"state": zero[None]}, zero, zero, {"success": zero}, {"t": zero})

    def step(self, state, action):
        t = state.pipeline_state["t"] + 1.0
        return state.replace(pipeline_state={"t": t}, obs={"state": t[None]}, info={**state.info, "t": t})

    def expert_action(self, state, key, pose_error=None):
        offset, rotation = (jnp.zeros(3), jnp.zeros(3)) if pose_error is None else pose_error
        return jnp.concatenate([state.pipeline_state["t"][None], state.info["t"][None], offset, rotation])


def plain_expert_rollout(task, episode_length: int, num_envs: int, observation_key: str):
    """The collection before the noise models existed: the expert acts on the current state."""
    _, env = acting.make_envs(task, episode_length)
    expert = jax.vmap(task.expert_action)

    @jax.jit
    def collect(key):
        reset_key, act_key = jax.random.split(key)
        state = env.reset(jax.random.split(reset_key, num_envs))

        def step(carry, step_key):
            state, running, episode_return, success = carry
            action = expert(state, jax.random.split(step_key, num_envs))
            next_state = env.step(state, action)
            episode_return = episode_return + jnp.where(running, next_state.reward, 0.0)
            success = jnp.where(running, next_state.metrics["success"], success)
            return (next_state, running & (next_state.done == 0), episode_return, success), (state.obs[observation_key], action, running)

        zeros = jnp.zeros(num_envs, jnp.float32)
        (_, _, episode_return, success), (observations, actions, valid) = jax.lax.scan(
            step, (state, jnp.ones(num_envs, bool), zeros, zeros), jax.random.split(act_key, episode_length)
        )
        return observations, actions, valid, episode_return, success

    return collect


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
    for run_name, experiment in config.runs(str(experiment_dir)):
        rows = final_rows(str(experiment_dir / run_name), experiment)
        assert rows is not None and len(rows) == experiment.run.num_seeds, run_name
    finals = method_rows(str(experiment_dir), config)
    assert sorted(finals) == sorted(METHODS)
    for method, rows in finals.items():
        overall, per_level = per_level_success(rows, len(config.task.perturbation_levels))
        assert overall.shape == (1,) and per_level.shape == (len(config.task.perturbation_levels), 1), method
    # the residual run's seed is its base's: BC seed K and residual_ppo/base_K pair
    assert sorted(success_by_seed(finals["residual_ppo"])) == sorted(success_by_seed(finals["bc"])) == [0]
    report = (experiment_dir / "report.md").read_text()
    for text in ("| bc |", "| residual_ppo |", "| ppo |", "| ppo_quickstart |", "paired by seed (seed 0: ", "(one pair: no interval)", "paper: +0.145",
                 "0.895", "level x"):  # fmt: skip
        assert text in report, text
    assert (experiment_dir / "success_vs_perturbation.png").exists() and (experiment_dir / "training.png").exists()


def test_the_report_pairs_each_residual_seed_with_its_own_base(tmp_path):
    """Hand-made final evaluations: BC seeds 0.9 / 0.6 / 0.7, the residual run around each base
    +0.05 / +0.30 / +0.10 above it: paired mean +0.150, t(0.975, 2) x sd / sqrt(3) = 0.329."""
    config = configs.pirl()
    runs = dict(config.runs(str(tmp_path)))
    assert [name for name in runs] == ["bc", "residual_ppo/base_0", "residual_ppo/base_1", "residual_ppo/base_2", "ppo", "ppo_quickstart"]
    for k in range(3):
        residual = runs[f"residual_ppo/base_{k}"]
        assert (residual.agent.base_policy_seed, residual.run.seed, residual.run.num_seeds) == (k, k, 1)
    bc, gain = {0: 0.9, 1: 0.6, 2: 0.7}, {0: 0.05, 1: 0.30, 2: 0.10}

    def write(run_name, successes):
        last = runs[run_name].agent.num_iterations
        rows = [{"iteration": last, "env_steps": 1, "seed": seed, "eval/success": value,
                 **{f"eval/{kind}/level_{i}": 0.0 for kind in ("success", "perturbation") for i in range(4)}}
                for seed, value in successes.items()]  # fmt: skip
        os.makedirs(tmp_path / run_name)
        with open(tmp_path / run_name / "eval.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)

    write("bc", bc)
    for k in range(3):
        write(f"residual_ppo/base_{k}", {k: bc[k] + gain[k]})
    report = open(write_report(str(tmp_path), config)).read()
    assert "paired by seed (seed 0: +0.050, seed 1: +0.300, seed 2: +0.100): +0.150 [-0.179, +0.479]" in report
    assert "| residual_ppo | 0.883 ± " in report and "| ppo |" not in report  # ppo has not run: no row


def test_residual_ppo_saves_the_superimposed_policy(experiment_dir):
    residual = policy.load(str(experiment_dir / "residual_ppo" / "base_0"), seed=0)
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


def test_pirls_demonstrations_carry_the_papers_latency_and_pose_error(experiment_dir):
    config = configs.smoke(configs.pirl())
    assert (config.demos.latency_steps, config.demos.pose_noise_m, config.demos.pose_noise_rad) == (1, 0.00234375, 0.05)
    assert config.task.action_repeat == config.demos.task.action_repeat == 1
    header = (experiment_dir / "report.md").read_text().split("|")[0]
    for text in ("action_repeat 1 control steps", "latency 1 task steps", "pose error std 2.34 mm and 0.05 rad"):
        assert text in header, text


def test_the_expert_acts_on_the_scene_of_latency_steps_ago_with_its_current_command():
    """Action at step t: the expert on the state of step t with the simulator state of step t - k (of the reset for t < k)."""
    task, length = Clock(), 6
    for latency in (0, 2):
        observations, actions, valid, _, _ = jax.device_get(expert_rollout(task, length, 3, "state", latency)(jax.random.PRNGKey(0)))
        t = np.arange(length, dtype=np.float32)[:, None]
        np.testing.assert_array_equal(observations[..., 0], np.broadcast_to(t, (length, 3)))  # recorded: the current observation
        np.testing.assert_array_equal(actions[..., 0], np.broadcast_to(np.maximum(t - latency, 0), (length, 3)))
        np.testing.assert_array_equal(actions[..., 1], np.broadcast_to(t, (length, 3)))
        np.testing.assert_array_equal(actions[..., 2:], 0.0)  # no pose error unless asked for
        assert valid.all()


def test_the_experts_pose_error_is_gaussian_with_the_configured_spreads_and_leaves_the_observations():
    observations, actions, _, _, _ = jax.device_get(expert_rollout(Clock(), 4, 512, "state", 0, 0.002, 0.05)(jax.random.PRNGKey(1)))
    np.testing.assert_array_equal(observations[..., 0], np.broadcast_to(np.arange(4.0)[:, None], (4, 512)))
    offset, rotation = actions[..., 2:5].reshape(-1, 3), actions[..., 5:8].reshape(-1, 3)
    for error, std in ((offset, 0.002), (rotation, 0.05)):
        np.testing.assert_allclose(error.std(axis=0), std, rtol=0.06)
        np.testing.assert_allclose(error.mean(axis=0), 0.0, atol=0.1 * std)
    assert abs(np.corrcoef(offset[:, 0], rotation[:, 0])[0, 1]) < 0.1  # drawn independently


def test_with_both_noise_models_at_zero_the_collection_is_the_plain_experts_program():
    """The same program, so the same bits, for any task (the rollout's code does not depend on it)."""
    task, key = Clock(), jax.random.PRNGKey(0)
    assert expert_rollout(task, 6, 3, "state", 0, 0.0, 0.0).lower(key).as_text() == plain_expert_rollout(task, 6, 3, "state").lower(key).as_text()


def test_bad_input_is_refused(tmp_path):
    config = configs.pirl()
    with pytest.raises(ConfigError, match="env_steps"):
        dataclasses.replace(config, env_steps=0)
    demos_config = config.demos
    for field, value in (("latency_steps", -1), ("latency_steps", demos_config.task.episode_length), ("pose_noise_m", -0.001),
                         ("pose_noise_rad", -0.01)):  # fmt: skip
        with pytest.raises(ConfigError, match=f"'{field}'"):
            dataclasses.replace(demos_config, **{field: value})
    with pytest.raises(ConfigError, match="'action_repeat'"):
        dataclasses.replace(config.task, action_repeat=0)
    with pytest.raises(ConfigError, match="'demos.task.action_repeat'"):
        dataclasses.replace(config, task=dataclasses.replace(config.task, action_repeat=25))
    with pytest.raises(ConfigError, match="'pose_noise_m'.*takes no pose_error"):
        expert_rollout(tasks.make("needle_lift"), 10, 2, "state", 0, 0.002, 0.0)
    task = tasks.make("space_grasp")
    bad = config.residual_ppo.smoke()
    with pytest.raises(ConfigError, match="base_policy_dir"):
        agents.make("residual_ppo", bad, task, 10)
    missing = dataclasses.replace(bad, base_policy_dir=str(tmp_path))
    with pytest.raises(ConfigError, match="no saved policy"):
        agents.make("residual_ppo", missing, task, 10)
