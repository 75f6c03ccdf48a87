"""The kinesthetic experiment (ahn2025kinesthetic) at smoke size: the proprio and PCA modes, three object sets."""

import csv
import json
import shutil

import jax
import numpy as np
import pytest

from mjx_dex.checkpoint import Checkpointer
from mjx_dex.experiments import configs, runner
from mjx_dex.experiments.run import main
from mjx_dex.tasks.kinesthetic_rotate import OBJECT_SETS

SMOKE_MODES = ("proprio", "proprio_kin_pca")
"""The smoke size's modes (KinestheticExperiment.smoke says why these two)."""


def test_the_smoke_size_trains_the_reference_and_the_pca_mode_the_experiment_all_three():
    assert configs.smoke(configs.kinesthetic()).modes == SMOKE_MODES
    assert configs.kinesthetic().modes == ("proprio", "proprio_kin", "proprio_kin_pca")


@pytest.fixture(scope="module")
def experiment_dir(smoke_experiment):
    return smoke_experiment("kinesthetic")


def test_every_mode_is_evaluated_on_every_set_with_objects_in_turn(experiment_dir):
    config = configs.smoke(configs.kinesthetic())
    for mode in config.modes:
        with open(experiment_dir / mode / "generalisation.csv") as f:
            rows = list(csv.DictReader(f))
        for set_name in config.eval_sets:
            chosen = [r for r in rows if r["set"] == set_name]
            assert len(chosen) == config.eval_rollouts * config.run.num_seeds
            objects = OBJECT_SETS[set_name]
            for r in chosen:
                mass_kg, com_m = objects[int(r["object"]) % len(objects)]
                assert int(r["object"]) == int(r["rollout"]) % len(objects)
                assert float(r["mass_kg"]) == pytest.approx(mass_kg)
                assert [float(r[f"com_{a}_m"]) for a in "xyz"] == pytest.approx(list(com_m), abs=1e-7)
                assert 0 <= float(r["successes"]) and float(r["fell"]) in (0.0, 1.0)


def test_only_the_pca_mode_carries_a_fitted_encoder_and_parameters_are_finite(experiment_dir):
    for experiment in configs.smoke(configs.kinesthetic()).runs():
        mode = experiment.name.rsplit("/", 1)[-1]
        like = runner.trainer_for(experiment).abstract_state(runner.seed_keys(experiment))
        state = Checkpointer(str(experiment_dir / mode / "checkpoints")).restore_state(like)
        assert ("obs_encoder" in state.params) == (mode == "proprio_kin_pca")
        if mode == "proprio_kin_pca":
            components = np.asarray(state.params["obs_encoder"]["components"])[0]
            assert components.shape == (36, 18)
            np.testing.assert_allclose(components.T @ components, np.eye(18), atol=1e-4)
            # the networks read the 75 proprioceptive values and the 18-value code
            assert state.params["policy"]["params"]["MLP_0"]["Dense_0"]["kernel"].shape[1] == 75 + 18
        assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(state.params))


def test_report_has_the_table_ii_analogue_ratios_and_plots(experiment_dir):
    report = (experiment_dir / "report.md").read_text()
    assert "Table II analogue" in report and "Ratio of mean successes to `proprio`" in report
    for mode in SMOKE_MODES:
        assert report.count(f"| {mode} |") == 4
    assert "(x2.40)" in report  # the seed's unseen-CoM ratio for PCA, beside ours
    assert (experiment_dir / "successes.png").exists() and (experiment_dir / "training.png").exists()


def test_resume_of_a_finished_experiment_trains_nothing_and_keeps_the_evaluation(experiment_dir):
    before = {m: (experiment_dir / m / "generalisation.csv").stat().st_mtime_ns for m in SMOKE_MODES}
    assert main(["kinesthetic", "--smoke", "--resume", str(experiment_dir), "--run.progress", "false"]) == 0
    assert {m: (experiment_dir / m / "generalisation.csv").stat().st_mtime_ns for m in SMOKE_MODES} == before


def _copy_without_checkpoints(experiment_dir, destination):
    shutil.copytree(experiment_dir, destination, ignore=shutil.ignore_patterns("checkpoints", "tensorboard"))
    return destination


def test_modes_copied_without_checkpoints_resume_as_finished_and_only_the_missing_mode_trains(experiment_dir, tmp_path):
    merged = _copy_without_checkpoints(experiment_dir, tmp_path / "merged")
    shutil.rmtree(merged / "proprio_kin_pca")
    kept = {"proprio": (merged / "proprio" / "generalisation.csv").read_bytes()}
    assert main(["kinesthetic", "--smoke", "--resume", str(merged), "--run.progress", "false"]) == 0
    assert {m: (merged / m / "generalisation.csv").read_bytes() for m in kept} == kept
    assert not (merged / "proprio" / "checkpoints").exists()
    # the retrained mode repeats the original run exactly, and the report has both modes again
    retrained = (merged / "proprio_kin_pca" / "generalisation.csv").read_bytes()
    assert retrained == (experiment_dir / "proprio_kin_pca" / "generalisation.csv").read_bytes()
    assert all((merged / "report.md").read_text().count(f"| {mode} |") == 4 for mode in SMOKE_MODES)


def test_a_copied_mode_of_another_training_without_checkpoints_is_refused_by_name(experiment_dir, tmp_path, capsys):
    merged = _copy_without_checkpoints(experiment_dir, tmp_path / "merged")
    config_path = merged / "proprio" / "config.json"
    saved = json.loads(config_path.read_text())
    saved["agent"]["learning_rate"] *= 2
    config_path.write_text(json.dumps(saved))
    assert main(["kinesthetic", "--smoke", "--resume", str(merged), "--run.progress", "false"]) == 2
    error = capsys.readouterr().err
    assert "proprio" in error and "holds no checkpoints" in error
    assert (merged / "proprio" / "generalisation.csv").exists()


def test_resuming_an_evaluated_mode_with_another_training_is_refused_and_keeps_its_evaluation(experiment_dir, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(experiment_dir, copy)
    evaluation = (copy / "proprio" / "generalisation.csv").read_bytes()
    argv = ["kinesthetic", "--smoke", "--resume", str(copy), "--run.progress", "false", "--agent.learning_rate", "0.001"]
    assert main(argv) == 2
    assert "agent.learning_rate" in capsys.readouterr().err
    assert (copy / "proprio" / "generalisation.csv").read_bytes() == evaluation
