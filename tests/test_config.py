"""Config validation and command-line overrides: bad input names the field."""

import json

import pytest
import quickstart_on_hand

from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.config import ConfigError, apply_overrides, from_dict, parse_cli_overrides, to_dict
from mjx_dex.experiments.configs import get_experiment
from mjx_dex.tasks import HandManipulateConfig


@pytest.mark.parametrize(
    "field, value",
    [("num_envs", 0), ("num_envs", -4), ("learning_rate", 0.0), ("learning_rate", -1e-3), ("unroll_length", 0), ("discount", 1.5)],
)
def test_ppo_config_refuses_invalid_values_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        PPOConfig(**{field: value})


def test_ppo_config_refuses_minibatches_that_do_not_divide_the_batch():
    with pytest.raises(ConfigError, match="num_minibatches.*does not divide.*= 30"):
        PPOConfig(num_envs=10, unroll_length=3, num_minibatches=4)


def test_ppo_config_needs_one_coefficient_per_component():
    with pytest.raises(ConfigError, match="reward_coefficients"):
        PPOConfig(reward_components=("ext", "hand"), reward_coefficients=(1.0,))


@pytest.mark.parametrize("field", ["rotation_threshold_rad", "position_threshold_m", "sim_dt_s", "drop_height_m"])
def test_task_config_refuses_non_positive_thresholds(field):
    with pytest.raises(ConfigError, match=field):
        HandManipulateConfig(**{field: 0.0})


def test_task_config_refuses_unknown_variant_and_bad_posture():
    with pytest.raises(ConfigError, match="variant"):
        HandManipulateConfig(variant="spin")
    with pytest.raises(ConfigError, match="precision_grasp_posture"):
        HandManipulateConfig(precision_grasp_posture=(0.0,) * 3)
    with pytest.raises(ConfigError, match="ctrl_dt_s"):
        HandManipulateConfig(ctrl_dt_s=0.04, sim_dt_s=0.03)


def test_from_dict_inverts_to_dict_for_nested_configs():
    config = get_experiment("quickstart")
    restored = from_dict(type(config.task), json.loads(json.dumps(to_dict(config.task))))
    assert restored == config.task
    with pytest.raises(ConfigError, match="has no field"):
        from_dict(type(config.task), {"no_such_field": 1})


def hand_quickstart():
    from mjx_dex.experiments.run import resolve_config

    return resolve_config("quickstart", dict(quickstart_on_hand.OVERRIDES))


def test_the_quickstart_leads_with_the_reach_and_a_task_override_drops_that_lead():
    from mjx_dex.experiments.run import resolve_config

    config = get_experiment("quickstart")  # the CPU sizes: the tests run off a GPU
    assert config.task_name == "space_grasp" and config.run.primary_metric == "position_error_m"
    assert config.agent.num_envs * config.agent.unroll_length * config.agent.num_iterations == 25_600
    assert "CPU size" in config.run.report_note and "on a GPU the same command" in config.run.report_note
    hand = resolve_config("quickstart", {"task_name": "hand_egg"})
    assert hand.task_name == "hand_egg" and hand.run.primary_metric == "" and hand.run.report_note == ""
    same = resolve_config("quickstart", {"task_name": "space_grasp", "run.primary_metric": "eval/success"})
    assert same.run.primary_metric == "eval/success" and same.run.report_note == config.run.report_note


def test_overrides_convert_types_and_nest():
    config = hand_quickstart()
    overrides = parse_cli_overrides(
        ["--agent.learning_rate", "1e-3", "--agent.policy-hidden-sizes=64,64", "--task.variant", "xyz", "--run.progress", "false"]
    )
    assert "agent.policy_hidden_sizes" in overrides  # hyphens read as underscores
    updated = apply_overrides(config, overrides)
    assert updated.agent.learning_rate == 1e-3
    assert updated.agent.policy_hidden_sizes == (64, 64)
    assert updated.task.variant == "xyz"
    assert updated.run.progress is False
    assert updated.agent.num_envs == config.agent.num_envs


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"agent.num_envs": "0"}, "num_envs"),
        ({"agent.num_envs": "many"}, r"agent.num_envs.*expected int"),
        ({"agent.not_a_field": "1"}, "unknown config field 'agent.not_a_field'"),
        ({"nonsense": "1"}, "unknown config field 'nonsense'"),
        ({"task.variant": "spin"}, "variant"),
        ({"agent": "1"}, "is a section"),
        ({"task.rotation_threshold_rad": "-0.1"}, "rotation_threshold_rad"),
    ],
)
def test_bad_overrides_are_refused_with_the_field_name(overrides, message):
    with pytest.raises(ConfigError, match=message):
        apply_overrides(hand_quickstart(), overrides)


def test_cli_parser_refuses_dangling_flags():
    with pytest.raises(ConfigError, match="missing value"):
        parse_cli_overrides(["--agent.num_envs"])
    with pytest.raises(ConfigError, match="expected --section.field"):
        parse_cli_overrides(["agent.num_envs", "3"])


def test_an_old_ppo_override_names_the_agent_section_and_an_unknown_agent_lists_the_known_ones():
    from mjx_dex.experiments.run import resolve_config

    with pytest.raises(ConfigError, match=r"--agent.learning_rate"):
        resolve_config("quickstart", {"ppo.learning_rate": "1e-3"})
    with pytest.raises(ConfigError, match=r"unknown agent 'trpo'; known agents: .*ppo"):
        resolve_config("quickstart", {"agent_name": "trpo"})


def test_an_unknown_field_is_refused_with_the_closest_known_name():
    import pytest

    from mjx_dex.config import ConfigError, apply_overrides
    from mjx_dex.experiments.run import resolve_config

    config = resolve_config("quickstart", {})
    with pytest.raises(ConfigError, match=r"did you mean 'task\.wrappers\.domain_randomization'\?"):
        apply_overrides(config, {"task.wrappers.domain_randomisation": "true"})
    with pytest.raises(ConfigError, match=r"did you mean 'agent\.learning_rate'\?"):
        apply_overrides(config, {"agent.learning_rat": "1e-3"})


@pytest.mark.parametrize(
    "name, key",
    [
        ("grasp_algos", "sac.num_iterations"),
        ("marl_vs_single", "agent.reward_coefficients"),
        ("kinesthetic", "agent.pca_input_size"),
        ("pirl", "bc.demos_path"),
        ("pirl", "residual_ppo.base_policy_dir"),
        ("pirl", "residual_ppo.base_policy_seed"),
        ("pirl", "ppo_quickstart.num_iterations"),
        ("needle", "ppo.num_iterations"),
    ],
)
def test_a_field_the_experiment_sets_itself_is_refused_naming_it_and_why(name, key, capsys):
    from mjx_dex.experiments.run import main

    assert main([name, "--smoke", f"--{key}", "1"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith(f"error: invalid config value for {key!r}: the {name} experiment sets it itself (")
    assert len(error.splitlines()) == 1


def test_fields_an_experiment_only_scales_are_honoured():
    from mjx_dex.experiments.run import resolve_config

    config = resolve_config("grasp_algos", {"sac.actor_learning_rate": "1e-3", "env_steps": "64"}, smoke=True)
    assert config.agent_config("sac", 3.0).actor_learning_rate == pytest.approx(3e-3)


def test_a_commands_deadline_counts_the_seconds_its_process_ran_before_the_run():
    """``python -m experiments.run`` passes its process's age: a deadline of 140 s after 17 s of
    imports leaves the run 123 s (a hand_block_fast call on an H200 ended 4.4 s late without it)."""
    from mjx_dex.experiments.run import deadline_after, resolve_config

    config = resolve_config("hand_block_fast", {"run.stop_after_s": "140"})
    assert deadline_after(config, 17.0).run.stop_after_s == 123.0
    assert deadline_after(config, 200.0).run.stop_after_s == 1e-3  # no time left: one iteration, then stop
    assert deadline_after(config, 0.0) is config
    no_deadline = resolve_config("hand_block_fast", {"run.stop_after_s": "0"})
    assert deadline_after(no_deadline, 17.0) is no_deadline
    several_runs = resolve_config("needle", {"run.stop_after_s": "500"}, smoke=True)
    assert deadline_after(several_runs, 20.0).run.stop_after_s == 480.0


def test_hand_block_fast_resolves_and_stops_inside_ten_minutes():
    from mjx_dex.experiments.run import resolve_config

    config = resolve_config("hand_block_fast", {"agent.desired_kl": "0.01"})
    assert config.task_name == "hand_block" and config.task.variant == "rotate_z"
    assert config.agent.learning_rate_schedule == "kl_adaptive" and config.agent.desired_kl == 0.01
    assert 0 < config.run.stop_after_s < 600
