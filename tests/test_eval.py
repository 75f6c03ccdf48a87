"""experiments.eval on a smoke run trained with domain randomisation: the drawn parameters,
the final evaluation repeated, another task config, both modes, npz export, refusals."""

import csv
import dataclasses
import json
import os
import shutil

import jax
import numpy as np
import pytest
import quickstart_on_hand

from mjx_dex import domain, tasks
from mjx_dex.experiments import eval as evaluation, runner
from mjx_dex.experiments.run import resolve_config


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def dr_run(tmp_path_factory):
    """A 2-iteration quickstart smoke run with domain randomisation on, and its config."""
    tmp_path = tmp_path_factory.mktemp("dr_run")
    overrides = {**quickstart_on_hand.OVERRIDES, "run.progress": "false", "run.output_dir": str(tmp_path), "task.wrappers.domain_randomization": "true",
                 "run.filmstrip": "true"}  # fmt: skip
    config = resolve_config("quickstart", overrides, smoke=True)
    return runner.run(config), config


def test_domain_randomization_draws_each_environment_its_own_physical_parameters(dr_run):
    _, config = dr_run
    trainer = runner.trainer_for(config)
    drawn = trainer.init(runner.seed_keys(config)).env_state.info["domain"]
    mj_model = tasks.make(config.task_name, config.task).mj_model
    parts = domain.ModelParts.of(mj_model)
    mass = np.asarray(drawn["body_mass"]).reshape(-1, mj_model.nbody)
    assert mass.shape[0] == config.run.num_seeds * config.agent.num_envs >= 2
    object_factor = mass[:, parts.object_bodies] / mj_model.body_mass[parts.object_bodies]
    assert len(np.unique(np.round(object_factor, 6))) == mass.shape[0]  # every env its own object mass
    low, high = config.task.wrappers.object_mass_scale
    assert np.all((object_factor >= low) & (object_factor <= high))
    np.testing.assert_array_equal(mass[:, 0], mj_model.body_mass[0])  # the world body is left alone
    gains = np.asarray(drawn["actuator_gainprm"]).reshape(mass.shape[0], mj_model.nu, -1)[:, :, 0]
    assert np.all(np.std(gains, axis=0) > 0)
    bias = np.asarray(drawn["actuator_biasprm"]).reshape(mass.shape[0], mj_model.nu, -1)[:, :, 1]
    np.testing.assert_allclose(bias / mj_model.actuator_biasprm[:, 1], gains / mj_model.actuator_gainprm[:, 0], rtol=1e-5)


def test_evaluation_with_the_run_settings_repeats_its_final_evaluation(dr_run, tmp_path):
    run_dir, config = dr_run
    assert evaluation.main([run_dir, "--output_dir", str(tmp_path)]) == 0
    final = [r for r in read_rows(os.path.join(run_dir, "eval.csv")) if int(r["iteration"]) == config.agent.num_iterations]
    rows = read_rows(os.path.join(tmp_path, "metrics.csv"))
    assert [int(r["seed"]) for r in rows] == [int(r["seed"]) for r in final] and {r["mode"] for r in rows} == {"deterministic"}
    for row, trained in zip(rows, final):
        for name in ("eval/episode/return", "eval/success", "eval/orientation_error_rad"):
            np.testing.assert_allclose(float(row[name]), float(trained[name]), rtol=1e-4, atol=1e-5)
    assert "the run's saved policy" in open(os.path.join(tmp_path, "report.md")).read()
    assert os.path.getsize(os.path.join(run_dir, "filmstrip.png")) > 0  # the run's report shows its best seed
    assert "![best policy](filmstrip.png)" in open(os.path.join(run_dir, "report.md")).read()


def test_evaluation_on_another_task_config_in_both_modes_writes_report_and_npz(dr_run, tmp_path):
    run_dir, config = dr_run
    npz = str(tmp_path / "policy.npz")
    args = [run_dir, "--output_dir", str(tmp_path / "eval"), "--episodes", "3", "--mode", "both", "--eval_seed", "7",
            "--task.variant", "xyz", "--task.wrappers.domain_randomization", "false", "--export_npz", npz,
            "--video", "true"]  # fmt: skip
    assert evaluation.main(args) == 0
    for label in ("best", "median"):
        strip = tmp_path / "eval" / f"episode_{label}_filmstrip.png"
        assert strip.stat().st_size > 0 and f"episode_{label}_filmstrip.png" in open(tmp_path / "eval" / "report.md").read()
        assert any(os.path.getsize(tmp_path / "eval" / f"episode_{label}{ext}") > 0
                   for ext in (".mp4", ".gif") if os.path.exists(tmp_path / "eval" / f"episode_{label}{ext}"))  # fmt: skip
    rows = read_rows(tmp_path / "eval" / "metrics.csv")
    assert [r["mode"] for r in rows] == ["deterministic", "stochastic"] * config.run.num_seeds
    settings = json.load(open(tmp_path / "eval" / "config.json"))
    assert settings["task"]["variant"] == "xyz" and settings["task"]["wrappers"]["domain_randomization"] is False
    report = open(tmp_path / "eval" / "report.md").read()
    assert "| eval/success |" in report and "stochastic" in report
    arrays = np.load(npz)
    header = json.loads(str(arrays["__header__"]))
    assert header["agent_name"] == "ppo" and header["seeds"] == list(range(config.run.num_seeds))
    saved = runner.build_agent(config)
    params = jax.tree.leaves(jax.eval_shape(lambda k: saved.policy(saved.init(k)), jax.random.PRNGKey(0)))
    stored = [arrays[k] for k in arrays.files if k != "__header__"]
    assert sorted(a.shape for a in stored) == sorted((config.run.num_seeds, *p.shape) for p in params)


def test_evaluation_on_a_task_of_other_observation_sizes_is_refused_naming_both(dr_run, capsys):
    run_dir, _ = dr_run
    assert evaluation.main([run_dir, "--task.wrappers.observation_history", "2"]) == 2
    error = capsys.readouterr().err
    assert "observation sizes" in error and "differ from the policy's" in error
    assert evaluation.main([run_dir, "--episodes", "-1"]) == 2
    assert "episodes" in capsys.readouterr().err


def test_a_run_without_a_saved_policy_is_evaluated_from_its_last_checkpoint(dr_run, tmp_path, capsys):
    run_dir, config = dr_run
    copy = str(tmp_path / "run")
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("policy", "eval"))
    assert evaluation.main([copy, "--output_dir", str(tmp_path / "eval")]) == 0
    report = open(tmp_path / "eval" / "report.md").read()
    assert f"recovered from the checkpoint at iteration {config.agent.num_iterations}" in report
    ours = read_rows(tmp_path / "eval" / "metrics.csv")
    final = [r for r in read_rows(os.path.join(run_dir, "eval.csv")) if int(r["iteration"]) == config.agent.num_iterations]
    np.testing.assert_allclose(float(ours[0]["eval/episode/return"]), float(final[0]["eval/episode/return"]), rtol=1e-4)
    shutil.rmtree(os.path.join(copy, "checkpoints"))
    assert evaluation.main([copy]) == 2
    assert "no checkpoint to recover one from" in capsys.readouterr().err


def test_wrapper_config_refuses_bad_values_naming_the_field():
    for field, value in (("friction_scale", (1.2, 0.8)), ("action_ema_eta", 0.0), ("observation_history", 0)):
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(domain.WrapperConfig(), **{field: value})


def test_resume_takes_the_run_config_and_refuses_changes_to_what_was_learned(dr_run, tmp_path, capsys):
    from mjx_dex.experiments.run import main

    run_dir, config = dr_run
    copy = str(tmp_path / "run")
    shutil.copytree(run_dir, copy)
    # trained with --task.wrappers.domain_randomization true and --smoke: neither is repeated here
    assert main(["quickstart", "--resume", copy, "--agent.num_iterations", str(config.agent.num_iterations + 1)]) == 0
    rows = read_rows(os.path.join(copy, "train.csv"))
    assert max(int(r["iteration"]) for r in rows) == config.agent.num_iterations + 1
    assert main(["quickstart", "--resume", copy, "--task.episode_length", "7"]) == 2
    assert "task.episode_length: checkpoint" in capsys.readouterr().err
    assert main(["marl_vs_single", "--resume", copy]) == 2
    assert "is a run of experiment 'quickstart'" in capsys.readouterr().err


def test_experiment_reports_embed_the_filmstrips_that_exist(tmp_path):
    from mjx_dex.experiments import report

    (tmp_path / "sac" / "lr_x1").mkdir(parents=True)
    (tmp_path / "sac" / "lr_x1" / "filmstrip.png").write_bytes(b"png")
    (tmp_path / "ppo").mkdir()
    lines = report.filmstrip_lines(str(tmp_path), {"sac": str(tmp_path / "sac" / "lr_x1"), "ppo": str(tmp_path / "ppo")})
    assert "![sac](sac/lr_x1/filmstrip.png)" in lines and not any("ppo" in line for line in lines)
    assert report.filmstrip_lines(str(tmp_path), {"ppo": str(tmp_path / "ppo")}) == []
