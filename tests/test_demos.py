"""The demonstration format: a dataset round-trips, and malformed or mismatched files are refused by name."""

import dataclasses
import json

import numpy as np
import pytest

from mjx_dex import demos
from mjx_dex.tasks.prosthetic_grasp import ProstheticGraspConfig


def example(num_episodes=3, length=4, observation_size=5, action_size=2) -> demos.Demonstrations:
    rng = np.random.default_rng(0)
    steps = num_episodes * length
    return demos.Demonstrations(
        observations=rng.normal(size=(steps, observation_size)).astype(np.float32),
        actions=rng.uniform(-1, 1, size=(steps, action_size)).astype(np.float32),
        episode_index=np.repeat(np.arange(num_episodes, dtype=np.int32), length),
        episode_return=rng.normal(size=num_episodes).astype(np.float32),
        episode_success=np.array([1, 0, 1][:num_episodes], np.float32),
        task_name="prosthetic_grasp",
        task_config=dataclasses.asdict(ProstheticGraspConfig()),
        source="test",
    )


def rewrite(path, tmp_path, **changes):
    """A copy of the .npz at ``path`` with arrays replaced (None: removed); returns its path."""
    with np.load(path) as data:
        contents = {k: data[k] for k in data.files}
    for name, value in changes.items():
        if value is None:
            contents.pop(name)
        else:
            contents[name] = value
    out = tmp_path / "changed.npz"
    np.savez(out, **contents)
    return str(out)


def test_round_trip(tmp_path):
    original = example()
    path = demos.save(str(tmp_path / "d"), original)
    assert path.endswith(".npz")
    loaded = demos.load(path, "prosthetic_grasp", ProstheticGraspConfig(), observation_size=5, action_size=2)
    for name in demos.ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(original, name))
        assert getattr(loaded, name).dtype == getattr(original, name).dtype
    assert loaded.task_config == json.loads(json.dumps(original.task_config))
    assert (loaded.num_episodes, loaded.num_steps, loaded.source) == (3, 12, "test")


def test_from_rollout_keeps_each_first_episode_in_time_order():
    time, envs = 5, 3
    observations = np.arange(time * envs * 2, dtype=np.float32).reshape(time, envs, 2)
    actions = observations[..., :1] * 10
    valid = np.array([[1, 1, 1], [1, 1, 1], [1, 0, 1], [0, 0, 1], [0, 0, 0]], bool)
    data = demos.from_rollout(observations, actions, valid, np.zeros(3), np.array([1, 0, 1]), "prosthetic_grasp", ProstheticGraspConfig())
    np.testing.assert_array_equal(data.episode_index, [0, 0, 0, 1, 1, 2, 2, 2, 2])
    np.testing.assert_array_equal(data.observations[:3], observations[:3, 0])
    np.testing.assert_array_equal(data.observations[3:5], observations[:2, 1])
    np.testing.assert_array_equal(data.actions[5:], actions[:4, 2])
    demos.validate(data)


def test_episodes_selects_and_renumbers():
    data = example()
    picked = data.episodes(np.array([2, 0]))
    np.testing.assert_array_equal(picked.episode_index, [0] * 4 + [1] * 4)
    np.testing.assert_array_equal(picked.observations[:4], data.observations[8:12])
    np.testing.assert_array_equal(picked.episode_success, [1, 1])


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"actions": None}, "missing field 'actions'"),
        ({"observations": np.zeros((12, 5), np.float64)}, "field 'observations' has dtype float64, expected float32"),
        ({"actions": np.zeros((11, 2), np.float32)}, "field 'actions' has 11 rows"),
        ({"episode_index": np.zeros((12, 1), np.int32)}, "field 'episode_index' has shape (12, 1)"),
        ({"episode_index": np.array([0, 0, 2, 2, 1, 1, 1, 1, 2, 2, 2, 2], np.int32)}, "'episode_index' must run 0, 0"),
        ({"metadata": None}, "missing field 'metadata'"),
    ],
)
def test_malformed_files_are_refused_naming_the_field(tmp_path, changes, message):
    path = rewrite(demos.save(str(tmp_path / "d.npz"), example()), tmp_path, **changes)
    with pytest.raises(demos.DemoFormatError, match=message.replace("(", r"\(").replace(")", r"\)")):
        demos.load(path)


def test_another_tasks_data_or_sizes_are_refused(tmp_path):
    path = demos.save(str(tmp_path / "d.npz"), example())
    with pytest.raises(demos.DemoFormatError, match="demonstrations of task 'prosthetic_grasp', not of 'space_grasp'"):
        demos.load(path, task_name="space_grasp")
    with pytest.raises(demos.DemoFormatError, match="is not a config of this task"):
        demos.load(path, task_config={"episode_length": 100, "tool_mass_kg": 0.8})
    with pytest.raises(demos.DemoFormatError, match="observations of size 5"):
        demos.load(path, observation_size=15)
    with pytest.raises(demos.DemoFormatError, match="actions of size 2, the task takes 7"):
        demos.load(path, action_size=7)


def test_version_metadata_and_missing_file_are_refused(tmp_path):
    path = demos.save(str(tmp_path / "d.npz"), example())
    with np.load(path) as data:
        metadata = json.loads(str(data["metadata"]))
    future = rewrite(path, tmp_path, metadata=np.array(json.dumps({**metadata, "version": 99})))
    with pytest.raises(demos.DemoFormatError, match="version 99"):
        demos.load(future)
    lying = rewrite(path, tmp_path, metadata=np.array(json.dumps({**metadata, "num_steps": 7})))
    with pytest.raises(demos.DemoFormatError, match="num_steps=7 but the arrays give 12"):
        demos.load(lying)
    with pytest.raises(FileNotFoundError, match="no demonstration file"):
        demos.load(str(tmp_path / "absent.npz"))
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(demos.DemoFormatError, match="not a demonstration file"):
        demos.load(str(tmp_path / "text.npz"))


@pytest.mark.parametrize("kind, reason", [
    ("missing", "missing field 'actions'"),
    ("dtype", "field 'observations' has dtype float64, expected float32"),
    ("not_a_zip", "not a demonstration file (not an .npz archive"),
])  # fmt: skip
def test_a_bad_demonstration_file_ends_the_command_in_one_error_line(tmp_path, capsys, kind, reason):
    from mjx_dex.experiments.run import main

    good = demos.save(str(tmp_path / "d.npz"), example())
    path = {"missing": lambda: rewrite(good, tmp_path, actions=None),
            "dtype": lambda: rewrite(good, tmp_path, observations=np.zeros((12, 5), np.float64)),
            "not_a_zip": lambda: (tmp_path / "text.npz").write_text("not a zip") and str(tmp_path / "text.npz")}[kind]()  # fmt: skip
    code = main(["quickstart", "--task_name", "space_grasp", "--agent_name", "bc", "--agent.demos_path", path,
                 "--run.output_dir", str(tmp_path / "runs"), "--run.progress", "false"])  # fmt: skip
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"error: {path}: ") and reason in lines[0] and "pickled" not in lines[0]
