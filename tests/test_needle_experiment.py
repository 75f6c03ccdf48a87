"""needle (surgical2024handover): dense vs sparse PPO on needle_lift and PPO on needle_handover, at smoke size."""

import csv

import numpy as np
import pytest

from mjx_dex.experiments import configs
from mjx_dex.experiments.needle import TERMINATIONS, trend, with_timeouts, write_report
from mjx_dex.experiments.run import main
from mjx_dex.experiments.runner import final_rows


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


def test_the_report_covers_both_reward_sets_and_the_handover(experiment_dir):
    report = (experiment_dir / "report.md").read_text()
    for text in ("| lift_dense |", "| lift_sparse |", "| handover |", "[surgical2024handover]", "## Against the paper"):
        assert text in report, text
    for image in ("subtasks.png", "terminations.png", "handover.png"):
        assert (experiment_dir / image).exists(), image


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


def test_bad_values_are_refused_by_name(capsys):
    assert main(["needle", "--smoke", "--reward_sets", "dense,medium"]) == 2
    assert "reward_sets" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--lift_env_steps", "0"]) == 2
    assert "lift_env_steps" in capsys.readouterr().err
    assert main(["needle", "--smoke", "--handover_task.task", "lift"]) == 2
    assert "handover_task.task" in capsys.readouterr().err
