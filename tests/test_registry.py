"""Task registry: names, overrides, refusals."""

import dataclasses
import importlib.metadata

import pytest

from mjx_dex import tasks
from mjx_dex.config import ConfigError


def test_list_tasks_names_the_hand_tasks():
    assert {"hand_block", "hand_egg"} <= set(tasks.list_tasks())


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown task 'hand_cube'.*hand_block.*hand_egg"):
        tasks.make("hand_cube")


def test_make_applies_overrides(hand_block):
    task = tasks.make("hand_egg", variant="xyz", rotation_threshold_rad=0.2)
    assert task.config.object == "egg" and task.config.variant == "xyz"
    assert task.config.rotation_threshold_rad == 0.2
    assert hand_block.config.object == "block" and hand_block.action_size == 20


def test_make_refuses_unknown_fields_and_contradictions():
    with pytest.raises(ConfigError, match="no config field.*'colour'"):
        tasks.make("hand_block", colour="red")
    with pytest.raises(ConfigError, match="fixes.*object"):
        tasks.make("hand_block", object="egg")


def test_every_task_runs_on_mjx_jax_by_default_and_refuses_an_unknown_impl():
    for name in tasks.list_tasks():
        assert tasks.default_config(name).impl == "jax"
        with pytest.raises(ConfigError, match=r"^invalid config value for 'impl': 'cuda' is not one of \['jax', 'warp'\]$"):
            tasks.default_config(name, impl="cuda")
    with pytest.raises(ConfigError, match="'warp_max_worlds': must be >= 0"):
        tasks.default_config("hand_block", warp_max_worlds=-1)


def test_warp_is_refused_in_one_line_where_it_cannot_run(monkeypatch):
    """Where warp-lang is missing or JAX runs on neither a GPU nor the CPU."""
    from mujoco.mjx import warp as mjx_warp

    from mjx_dex import task as task_module

    monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", False)
    with pytest.raises(ConfigError) as refused:
        tasks.make("kinesthetic_rotate", impl="warp", warp_max_worlds=8)
    assert str(refused.value) == ("invalid config value for 'impl': kinesthetic_rotate cannot run on 'warp' here: "
                                  """warp-lang is not installed (pip install "mujoco-mjx[warp]"); use impl='jax'""")  # fmt: skip
    monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", True)
    monkeypatch.setattr(task_module.jax, "default_backend", lambda: "tpu")
    with pytest.raises(ConfigError, match="JAX runs on tpu here; MuJoCo Warp needs a CUDA GPU"):
        task_module.put_model(tasks.make("hand_block").mj_model, "warp", "hand_block")


def test_a_model_whose_warp_call_would_overflow_int32_is_refused_in_one_line(monkeypatch):
    """mujoco-mjx 4.2.0 passes MuJoCo Warp's sensor-type bitmask as a 32-bit integer, and a
    contact sensor sets its bit 42 (mjSENS_CONTACT): the four tasks that read touches from
    contact sensors are refused on warp there, naming the field (the real warp model's check,
    CPU with warp-lang 1.20: space_grasp's sensor_maybe_plain_types = 4398046511104)."""
    import types

    from mjx_dex import task as task_module
    from mjx_dex.task import int32_overflows

    @dataclasses.dataclass
    class WarpModel:
        nsensor: int = 2
        has_sensor_history: bool = True
        sensor_plain_types: int = 1 << 42
        lowest: int = -(2**31)
        highest: int = 2**31 - 1

    assert int32_overflows(WarpModel()) == [("sensor_plain_types", 1 << 42)]
    assert int32_overflows(WarpModel(sensor_plain_types=1 << 30)) == []
    monkeypatch.setattr(task_module, "warp_unavailable", lambda: "")
    monkeypatch.setattr(task_module.mjx, "put_model", lambda mj_model, impl: types.SimpleNamespace(_impl=WarpModel()))
    with pytest.raises(ConfigError) as refused:
        tasks.make("space_grasp", impl="warp", warp_max_worlds=8)
    version = importlib.metadata.version("mujoco-mjx")
    assert str(refused.value) == (f"invalid config value for 'impl': space_grasp cannot run on 'warp' with mujoco-mjx {version}: MJX passes "
                                  "MuJoCo Warp the model's sensor_plain_types = 4398046511104 as a 32-bit integer; use impl='jax'")  # fmt: skip


def test_what_does_not_run_on_warp_yet_is_refused_in_one_line():
    """The gym vector environment (and eval's --video, through the same check) on a warp task config."""
    import types

    from mjx_dex import gym as mjx_gym
    from mjx_dex.task import NOT_ON_WARP

    config = tasks.default_config("needle_lift", impl="warp", warp_max_worlds=4)
    with pytest.raises(ConfigError) as refused:
        mjx_gym.MjxVectorEnv(types.SimpleNamespace(config=config), 4)
    assert str(refused.value) == ("invalid config value for 'impl': mjx_dex.gym's vector environment does not run on 'warp' yet: "
                                  f"{NOT_ON_WARP}; use impl='jax'")  # fmt: skip


def test_a_warp_run_sizes_its_contact_buffer_and_refuses_a_smaller_one_naming_the_field():
    from mjx_dex.experiments import configs
    from mjx_dex.task import sized_for

    experiment = configs.get_experiment("hand_block_fast")
    two_seeds = dataclasses.replace(experiment.run, num_seeds=2)
    warp = dataclasses.replace(experiment, task=dataclasses.replace(experiment.task, impl="warp"), run=two_seeds)
    assert warp.worlds == 2 * 16384 and sized_for(warp.task, warp.worlds).warp_max_worlds == 32768
    assert sized_for(experiment.task, 8) == experiment.task  # jax: nothing to size
    task = dataclasses.replace(warp.task, warp_max_worlds=16384)
    dataclasses.replace(warp, task=task, run=experiment.run)  # one seed fits
    with pytest.raises(ConfigError, match=r"'task.warp_max_worlds': 16384 is below the 32768 environments"):
        dataclasses.replace(warp, task=task)


def test_the_command_line_refuses_warp_in_one_line(monkeypatch, capsys, tmp_path):
    from mujoco.mjx import warp as mjx_warp

    from mjx_dex.experiments.run import main

    monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", False)
    assert main(["hand_block_fast", "--smoke", "--task.impl", "warp", "--run.output_dir", str(tmp_path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: invalid config value for 'impl': hand_block cannot run on 'warp' here: warp-lang is not installed")


def test_hand_block_trains_on_warp_with_the_batch_shared_buffer_unbatched(tmp_path):
    """Where warp-lang is installed (not in CI: MJX's Warp runs on the CPU too), the smoke
    run trains and evaluates two seeds on warp, its contact buffer sized to the run."""
    pytest.importorskip("warp")
    import jax
    from mujoco.mjx.warp import types as warp_types

    from mjx_dex.experiments import runner
    from mjx_dex.experiments.run import main

    with pytest.raises(ConfigError, match="'warp_max_worlds': impl='warp' needs the number of environments"):
        tasks.make("hand_egg", impl="warp")  # 0 is for runs to size
    assert main(["hand_block_fast", "--smoke", "--task.impl", "warp", "--run.num_seeds", "2", "--run.output_dir", str(tmp_path)]) == 0
    experiment = runner.saved_experiment(str(next((tmp_path / "hand_block_fast").iterdir())))
    assert experiment.task.impl == "warp" and experiment.run.num_seeds == 2
    trainer = runner.trainer_for(experiment)
    state = trainer.abstract_state(runner.seed_keys(experiment))
    shared = [(path, leaf.shape) for path, leaf in jax.tree_util.tree_leaves_with_path(state)
              if jax.tree_util.keystr(path).rsplit(".", 1)[-1] in warp_types.DATA_NON_VMAP]  # fmt: skip
    contacts = tasks.make("hand_block").make_data()._impl.contact.dist.shape[0]
    assert shared and all(shape[:1] != (2,) for _, shape in shared)  # no seed axis
    assert any(shape[:1] == (contacts * experiment.worlds,) for _, shape in shared)
