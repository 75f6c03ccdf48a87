"""grasp_algos (odeyemi2024prosthetic): SAC vs PPO vs DQN on prosthetic_grasp, at smoke size, and its statistics."""

import csv
import dataclasses
import shutil

import jax
import numpy as np
import pytest

from mjx_dex import agents, tasks
from mjx_dex.experiments import configs
from mjx_dex.config import ConfigError
from mjx_dex.experiments.grasp_algos import anova_and_tukey, replay_figures, run_name, write_report
from mjx_dex.experiments import runner
from mjx_dex.experiments.runner import final_rows
from mjx_dex.experiments.run import main


@pytest.fixture(scope="module")
def experiment_dir(smoke_experiment):
    return smoke_experiment("grasp_algos")


def test_equal_budgets_and_scaled_learning_rates():
    config = configs.grasp_algos()
    for agent, factor, experiment in config.runs():
        base = getattr(config, agent)
        steps = experiment.agent.num_iterations * experiment.agent.env_steps_per_iteration
        assert config.env_steps - base.env_steps_per_iteration < steps <= config.env_steps
        rates = [f.name for f in dataclasses.fields(base) if f.name.endswith("learning_rate")]
        assert rates and all(getattr(experiment.agent, n) == pytest.approx(getattr(base, n) * factor) for n in rates)
    assert len(config.runs()) == len(config.agents) * len(config.learning_rate_factors)
    order = [(agent, factor) for agent, factor, _ in config.runs()]
    assert order[: len(config.agents)] == [(agent, 1.0) for agent in config.agents]  # the comparison trains first


def test_the_replay_ratio_sweep_scales_only_the_replay_agents_and_reports_their_updates():
    config = configs.grasp_algos()
    sweep = {(agent, factor): experiment.agent for agent, factor, experiment in config.replay_runs()}
    assert set(sweep) == {("sac", 4.0), ("dqn", 4.0)}
    for (agent, factor), agent_config in sweep.items():
        base = config.agent_config(agent, 1.0)
        assert agent_config.replay_ratio == base.replay_ratio * factor
        assert agent_config.gradient_steps_per_iteration == 4 * base.gradient_steps_per_iteration
        assert agent_config.num_iterations == base.num_iterations
        assert all(getattr(agent_config, f.name) == getattr(base, f.name) for f in dataclasses.fields(base) if f.name.endswith("learning_rate"))
    sac = config.agent_config("sac", 1.0)  # 16 x 32768 / 4096 = 128 gradient steps per iteration
    assert sac.gradient_steps_per_iteration == 128 and sac.update_to_data_ratio == pytest.approx(128 / 32768)
    line = replay_figures(sac, 20_000.0)
    assert "replay ratio 16" in line and "128 gradient steps per iteration" in line and f"{128 * sac.num_iterations:,} in all" in line
    assert "78 per second" in line  # 20,000 env steps/s x 1/256
    assert replay_figures(config.agent_config("ppo", 1.0)) == "-"
    with pytest.raises(ConfigError, match="replay_ratio_factors"):
        dataclasses.replace(config, replay_ratio_factors=(4.0,))


def test_every_network_reads_the_depth_image_and_proprioception_only():
    """The comparison's agents see what a prosthesis can know (issue 30): the wrist depth image
    and "proprio", which holds nothing of the object (test_prosthetic_grasp checks that), and
    the three critics read one and the same input."""
    config = configs.grasp_algos()
    assert config.task.observation == "state_depth"
    for agent in config.agents:
        assert set(config.network_inputs(agent).values()) == {("proprio", "depth")}, agent
        built = agents.make(agent, getattr(config, agent).smoke(), tasks.make("prosthetic_grasp", config.task), 10)
        assert tuple(getattr(built, "obs_keys", getattr(built, "_obs_keys", None))) == ("depth", "proprio"), agent
    assert {config.critic_input(agent) for agent in config.agents} == {("proprio", "depth")}
    assert config.network_inputs("sac") == {"policy": ("proprio", "depth"), "q": ("proprio", "depth")}
    privileged = dataclasses.replace(config, sac=dataclasses.replace(config.sac, value_obs_key="privileged_state"))
    assert privileged.critic_input("sac") == ("privileged_state", "depth") != privileged.critic_input("dqn")


def test_anova_and_tukey_on_known_groups():
    groups = {"a": np.array([0.90, 0.95, 1.00]), "b": np.array([0.10, 0.20, 0.15]), "c": np.array([0.90, 1.00, 0.95])}
    line, rows = anova_and_tukey(groups)
    assert line.startswith("One-way ANOVA over agents: F(2, 6) =")
    assert float(line.rsplit("p = ", 1)[1]) < 1e-4
    by_pair = {r.split(" | ")[0].strip("| "): r for r in rows}
    assert set(by_pair) == {"a - b", "a - c", "b - c"}
    assert "+0.800" in by_pair["a - b"] and "+0.000" in by_pair["a - c"]
    assert float(by_pair["a - b"].split(" | ")[-1].strip(" |")) < 0.01 < float(by_pair["a - c"].split(" | ")[-1].strip(" |"))
    assert "n/a" in anova_and_tukey({"a": np.zeros(3), "b": np.zeros(3)})[0]
    assert "n/a" in anova_and_tukey({"a": np.ones(1), "b": np.zeros(3)})[0]


def _write_final_evaluation(run_dir, iteration, successes, per_object):
    """An eval.csv whose final rows (one per seed) hold the given success and per-object metrics."""
    run_dir.mkdir(parents=True)
    rows = []
    for seed, success in enumerate(successes):
        row = {"iteration": iteration, "env_steps": 0, "seed": seed, "eval/success": success}
        for name, (drawn, succeeded) in per_object.items():
            row[f"eval/object/{name}"], row[f"eval/success/{name}"] = drawn, succeeded
        rows.append(row)
    with open(run_dir / "eval.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_report_tables_from_recorded_final_evaluations(tmp_path):
    config = configs.grasp_algos()
    objects = config.task.objects
    success = {("sac", 1.0): 0.9, ("sac", 3.0): 0.8, ("sac", 1.0 / 3.0): 0.9, ("ppo", 1.0): 0.6, ("ppo", 3.0): 0.2,
               ("ppo", 1.0 / 3.0): 0.4, ("dqn", 1.0): 0.5}  # dqn's sweep has not run yet
    for (agent, factor), value in success.items():
        experiment = next(e for a, f, e in config.runs() if (a, f) == (agent, factor))
        # the first object: drawn by 40% of the episodes, all of them successful; the others never drawn
        per_object = {name: (0.4, 0.4) if name == objects[0] else (0.0, 0.0) for name in objects}
        _write_final_evaluation(tmp_path / agent / run_name(factor), experiment.agent.num_iterations,
                                [value - 0.05, value + 0.05], per_object)  # fmt: skip
    dqn_x3 = next(e for a, f, e in config.runs() if (a, f) == ("dqn", 3.0))
    assert final_rows(tmp_path / "dqn" / run_name(3.0), dqn_x3) is None
    report = open(write_report(str(tmp_path), config)).read()
    assert "| sac | 0.900 ± " in report and "| 0.990 |" in report
    assert f" | {' | '.join(objects)} |" in report
    assert "| 1.000 | - |" in report  # the first object always succeeded, the second was never drawn
    assert "One-way ANOVA over agents: F(2, 3)" in report and "| sac - ppo | +0.300 |" in report
    # sensitivity: mean |success(x) - success(1)| over the other factors
    assert "| sac | 0.900 | 0.800 | 0.900 | 0.050 |" in report
    assert "| ppo | 0.600 | 0.200 | 0.400 | 0.300 |" in report
    assert "| dqn | 0.500 | - | - | - |" in report
    # what each agent acts on: the 5 increments, or DQN's 11 primitives and why they matter
    assert "- sac: the 5 continuous increments" in report and "- ppo: the 5 continuous increments" in report
    assert "- dqn: 11 discrete primitives of the same 5 controls (+x, -x, +y, -y, up, down, rotate+, rotate-, close, open, stay)" in report
    assert "does not say how DQN" in report and "so none is run" in report


def test_every_agent_trains_and_is_reported(experiment_dir):
    config = configs.smoke(configs.grasp_algos())
    for agent, factor, experiment in config.runs():
        rows = final_rows(experiment_dir / agent / run_name(factor), experiment)
        assert rows is not None and len(rows) == config.run.num_seeds
        assert all(0.0 <= r["eval/success"] <= 1.0 for r in rows)
        assert sum(r[f"eval/object/{name}"] for r in rows for name in config.task.objects) == pytest.approx(len(rows))
    report = (experiment_dir / "report.md").read_text()
    for agent in config.agents:
        assert report.count(f"| {agent} |") == 1
    assert "- dqn: q `proprio` + `depth`" in report and "read different inputs" not in report
    assert (experiment_dir / "success.png").exists() and (experiment_dir / "training.png").exists()


def test_resume_of_the_finished_experiment_trains_nothing(experiment_dir):
    config = configs.smoke(configs.grasp_algos())
    paths = [experiment_dir / a / run_name(f) / "eval.csv" for a, f, _ in config.runs()]
    before = [p.stat().st_mtime_ns for p in paths]
    assert main(["grasp_algos", "--smoke", "--resume", str(experiment_dir), "--run.progress", "false"]) == 0
    assert [p.stat().st_mtime_ns for p in paths] == before


def test_an_unfinished_run_copied_back_without_checkpoints_trains_again(experiment_dir, tmp_path):
    config = configs.smoke(configs.grasp_algos())
    copy = tmp_path / "experiment"
    shutil.copytree(experiment_dir, copy)
    agent, factor, experiment = config.runs()[-1]
    unfinished = copy / agent / run_name(factor)
    shutil.rmtree(unfinished / "checkpoints")
    with open(unfinished / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    last = max(int(r["iteration"]) for r in rows)
    with open(unfinished / "eval.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(r for r in rows if int(r["iteration"]) < last)
    assert final_rows(unfinished, experiment) is None
    assert main(["grasp_algos", "--smoke", "--resume", str(copy), "--run.progress", "false"]) == 0
    retrained = final_rows(unfinished, experiment)
    assert retrained == final_rows(experiment_dir / agent / run_name(factor), experiment)


def encoders(params) -> list:
    """The parameter subtrees named ``encoder`` (agents.vision's conv encoders) in a network's parameters."""
    found = []

    def visit(tree):
        if isinstance(tree, (tuple, list)):
            for sub in tree:
                visit(sub)
        elif isinstance(tree, dict):
            for name, sub in tree.items():
                (found.append(sub) if name == "encoder" else visit(sub))

    visit(params)
    return found


@pytest.mark.parametrize("agent", ["ppo", "sac", "dqn"])
def test_each_agent_trains_its_encoders_on_the_depth_image(experiment_dir, agent):
    """Every network of the comparison has its own conv encoder on the wrist depth image, and
    training moves each of them. The smoke experiment's kept trainers (``runner.trainer_for``)
    run it, so the fixture's compiled programs serve this test too."""
    config = configs.smoke(configs.grasp_algos())
    experiment = next(e for a, f, e in config.runs() if (a, f) == (agent, 1.0))
    trainer = runner.trainer_for(experiment)
    state = trainer.start(runner.seed_keys(experiment), runner.eval_keys(experiment, 0))
    params = {"ppo": lambda s: s.params, "sac": lambda s: (s.policy_params, s.q_params), "dqn": lambda s: s.q_params}[agent]
    before = encoders(jax.device_get(params(state)))
    assert len(before) == {"ppo": 2, "sac": 2, "dqn": 1}[agent]  # one per network: policy and value, actor and critics, Q
    for _ in range(3):
        state, _ = trainer.iteration(state)
    after = encoders(jax.device_get(params(state)))
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(after))
    assert all(not np.allclose(jax.tree.leaves(b)[0], jax.tree.leaves(a)[0]) for b, a in zip(before, after))
    evaluation = trainer.evaluate(state, runner.eval_keys(experiment, 3))
    assert np.all(np.isfinite(np.asarray(evaluation["eval/episode/return"])))
