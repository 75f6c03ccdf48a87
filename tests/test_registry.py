"""Task registry: names, overrides, refusals."""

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
