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
    assert names == ["hand_block/multi_critic/seeds_0-1", "hand_block/single_composite/seeds_0-1", "hand_egg/multi_critic/seeds_0-1",
                     "hand_block/ppo/seeds_0-1"]  # fmt: skip
    full = configs.marl_vs_single()  # every task x agent: 6 seeds of each compared arm and 3 of ppo in runs of 2
    assert len(full.runs()) == 2 * (3 + 3 + 2)
    assert [(e.run.seed, e.run.num_seeds) for e in full.runs() if e.name.startswith("marl_vs_single/hand_egg/ppo/")] == [(0, 2), (2, 1)]


def test_each_agent_logs_its_heads_dynamics_and_curiosity(comparison_dir):
    expected = {
        "multi_critic": ["loss/value_ext", "loss/value_hand", "loss/value_unc", "loss/dynamics_nll", "curiosity/r_unc_mean", "curiosity/r_unc_std"],
        "single_composite": ["loss/value_composite", "loss/dynamics_nll", "curiosity/r_unc_mean", "curiosity/r_unc_std"],
        "ppo": ["loss/value_composite"],
    }  # fmt: skip
    for experiment in configs.smoke(configs.marl_vs_single()).runs():
        task, agent, batch = experiment.name.split("/")[1:]
        row = last_train_row(comparison_dir / task / agent / batch)
        assert int(row["iteration"]) == 2
        for name in expected[agent]:
            assert np.isfinite(float(row[name])), (task, agent, name)
    assert "loss/dynamics_nll" not in last_train_row(comparison_dir / "hand_block" / "ppo" / "seeds_0-1")


def test_trained_parameters_are_finite(comparison_dir):
    for experiment in configs.smoke(configs.marl_vs_single()).runs():
        run_dir = comparison_dir / experiment.name.split("/", 1)[1]
        like = runner.trainer_for(experiment).abstract_state(runner.seed_keys(experiment))
        state = Checkpointer(str(run_dir / "checkpoints")).restore_state(like)
        leaves = jax.tree.leaves((state.params, state.curiosity))
        assert leaves and all(np.all(np.isfinite(leaf)) for leaf in leaves)


def test_report_has_curves_and_a_table_per_task(comparison_dir):
    report = (comparison_dir / "report.md").read_text()
    for task in ("hand_block", "hand_egg"):
        assert f"## {task}" in report and (comparison_dir / f"{task}.png").exists()
    assert report.count("| multi_critic | 0, 1 |") == 2 and "episode/return/ext" in report
    assert "Paired by seed, multi_critic - single_composite" in report  # hand_block has both arms


# -- seeds pooled across runs trained apart (issue 42) ------------------------------------


def test_the_seed_column_and_the_evaluation_keys_belong_to_the_seed_not_the_batch_index():
    import dataclasses

    quickstart = configs.get_experiment("quickstart")
    with_run = lambda seed, count: dataclasses.replace(quickstart, run=dataclasses.replace(quickstart.run, seed=seed, num_seeds=count))
    np.testing.assert_array_equal(runner.eval_keys(with_run(2, 2), 40)[0], runner.eval_keys(with_run(0, 4), 40)[2])
    np.testing.assert_array_equal(runner.seed_keys(with_run(2, 2))[1], runner.seed_keys(with_run(0, 4))[3])
    rows = runner._per_seed_rows(3, 30, {"eval/success": np.array([0.5, 0.25])}, first_seed=4)
    assert [(r["seed"], r["eval/success"]) for r in rows] == [(4, 0.5), (5, 0.25)]


def write_batch(directory, config, name, curve, experiment_config=None):
    """A batch directory ``TASK/AGENT/seeds_A-B`` of ``config`` with its ``config.json`` (the
    experiment's, or ``experiment_config``) and an ``eval.csv`` of iterations 0, 1, 2 (env steps
    0, 10, 20); ``curve(seed, iteration)`` -> (ext, hand, success)."""
    import json

    from mjx_dex.config import to_dict

    (experiment,) = [e for e in config.runs(every=True) if e.name == f"{config.name}/{name}"]
    path = directory / name
    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps(to_dict(experiment_config or experiment)))
    with open(path / "eval.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["iteration", "env_steps", "seed", "eval/episode/return/ext", "eval/episode/return/hand", "eval/success"])
        for iteration in range(3):
            for seed in range(experiment.run.seed, experiment.run.seed + experiment.run.num_seeds):
                writer.writerow([iteration, 10 * iteration, seed, *curve(seed, iteration)])
    return experiment


@pytest.fixture
def hand_made_comparison(tmp_path):
    import dataclasses

    base = configs.marl_vs_single()
    config = dataclasses.replace(base, tasks=("hand_block",), seeds=3, ppo_seeds=1,
                                 agent=dataclasses.replace(base.agent, num_iterations=2))  # fmt: skip
    # multi_critic's ext curve is single_composite's + (seed + 1): paired differences 1, 2, 3
    single = lambda seed, it: (-100.0 + 10 * it * seed, -5.0, 0.1 * it)
    multi = lambda seed, it: (single(seed, it)[0] + seed + 1, -5.0 - 0.5 * it, 0.1 * it + 0.1 * seed)
    for agent, curve in (("multi_critic", multi), ("single_composite", single)):
        for batch in ("seeds_0-1", "seeds_2-2"):
            write_batch(tmp_path, config, f"hand_block/{agent}/{batch}", curve)
    return tmp_path, config


def test_the_report_pools_batches_and_pairs_them_seed_by_seed(hand_made_comparison):
    from mjx_dex.experiments import comparison, report

    directory, config = hand_made_comparison
    rows, left_out = comparison.pooled_rows(str(directory), config, "hand_block", "multi_critic")
    assert sorted({int(r["seed"]) for r in rows}) == [0, 1, 2] and left_out == []
    # area / budget of seed 1's ext curve (-98, -88, -78 at 0, 10, 20): its mean height -88
    single_rows, _ = comparison.pooled_rows(str(directory), config, "hand_block", "single_composite")
    single_areas = comparison.curve_area_per_seed(single_rows, "eval/episode/return/ext")
    assert single_areas == pytest.approx({0: -100.0, 1: -90.0, 2: -80.0})
    areas = comparison.curve_area_per_seed(rows, "eval/episode/return/ext")
    paired = report.paired_difference(areas, single_areas)
    assert paired["seeds"] == [0, 1, 2] and paired["differences"] == pytest.approx([1.0, 2.0, 3.0])
    # mean 2, sd 1, t(0.975, 2) = 4.3027: half-width 4.3027 / sqrt(3) = 2.4841
    assert paired["mean"] == pytest.approx(2.0) and paired["ci"] == pytest.approx(2.4841, abs=1e-4)
    last = comparison.last_evaluations_per_seed(rows, "eval/success")
    assert last == pytest.approx({0: 0.1, 1: 0.2, 2: 0.3})  # mean of 0.1 * (0, 1, 2) + 0.1 * seed
    text = open(comparison.write_report(str(directory), config)).read()
    assert "| multi_critic | 0, 1, 2 |" in text and "| single_composite | 0, 1, 2 |" in text
    assert "| area under the return curve w.r.t. r_ext / budget | 3 | 0: +1.000, 1: +2.000, 2: +3.000 | +2.000 [-0.484, +4.484] |" in text
    assert "no difference resolved with 3 pairs" in text
    # hand: multi_critic's curve falls by 0.5 an iteration on every seed: -0.5 a seed, interval of width 0
    assert "| area under the return curve w.r.t. r_hand / budget | 3 | 0: -0.500, 1: -0.500, 2: -0.500 | -0.500 [-0.500, -0.500] | single_composite higher |" in text


def test_a_batch_of_another_configuration_is_left_out_and_an_unfinished_seed_too(hand_made_comparison):
    import dataclasses
    import shutil

    from mjx_dex.experiments import comparison

    directory, config = hand_made_comparison
    rows, _ = comparison.pooled_rows(str(directory), config, "hand_block", "single_composite")
    short = [r for r in rows if not (r["seed"] == 2 and r["iteration"] == 2)]  # seed 2 cut before the last evaluation
    assert sorted({int(r["seed"]) for r in comparison.finished_seeds(short, 2)}) == [0, 1]
    # seeds 2-2 trained with another learning rate: not this comparison's batch
    batch = directory / "hand_block" / "single_composite" / "seeds_2-2"
    shutil.rmtree(batch)
    experiment = [e for e in config.runs(every=True) if e.name.endswith("single_composite/seeds_2-2")][0]
    other = dataclasses.replace(experiment, agent=dataclasses.replace(experiment.agent, learning_rate=1e-3))
    write_batch(directory, config, "hand_block/single_composite/seeds_2-2", lambda s, i: (0.0, 0.0, 0.0), other)
    rows, left_out = comparison.pooled_rows(str(directory), config, "hand_block", "single_composite")
    assert sorted({int(r["seed"]) for r in rows}) == [0, 1] and left_out == ["hand_block/single_composite/seeds_2-2"]
    text = open(comparison.write_report(str(directory), config)).read()
    assert "Left out (another configuration or batching than this comparison's): hand_block/single_composite/seeds_2-2" in text
    assert "| area under the return curve w.r.t. r_ext / budget | 2 |" in text  # the pairs both arms finished


def test_merging_a_pack_rewrites_the_report_from_every_run_here(hand_made_comparison, tmp_path_factory, monkeypatch):
    import shutil
    import tarfile

    from mjx_dex.experiments import comparison, reproduce

    directory, config = hand_made_comparison
    out = tmp_path_factory.mktemp("merged")
    shutil.copytree(directory, out / "marl_vs_single", ignore=shutil.ignore_patterns("seeds_2-2"))
    comparison.write_report(str(out / "marl_vs_single"), config)
    assert "| multi_critic | 0, 1 |" in (out / "marl_vs_single" / "report.md").read_text()
    pack = tmp_path_factory.mktemp("pack") / "result.tgz"
    with tarfile.open(pack, "w:gz") as tar:  # another machine's seeds 2-2 of both arms and its older report
        for agent in ("multi_critic", "single_composite"):
            tar.add(directory / "hand_block" / agent / "seeds_2-2", f"marl_vs_single/hand_block/{agent}/seeds_2-2")
        tar.add(out / "marl_vs_single" / "report.md", "marl_vs_single/report.md")
    monkeypatch.setattr(reproduce, "experiment_config", lambda name, smoke, out, stop_after_s: config)
    counts = reproduce.merge(str(pack), str(out))
    assert counts["runs_added"] == 2 and counts["reports_written"] == 1
    text = (out / "marl_vs_single" / "report.md").read_text()
    assert "| multi_critic | 0, 1, 2 |" in text and "| single_composite | 0, 1, 2 |" in text
