"""Image observations: the conv encoder in front of PPO's, SAC's and DQN's networks (agents.vision) on
prosthetic_grasp's wrist depth camera. That each agent trains its encoders is tested on the
grasp_algos smoke experiment's trainers (test_grasp_algos), whose programs it shares."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from mjx_dex import agents, tasks
from mjx_dex.agents.vision import ImageEncoderConfig
from mjx_dex.config import ConfigError
from mjx_dex.models.networks import ImageEncoder

TASK = tasks.make("prosthetic_grasp", observation="state_depth", episode_length=10)


def test_the_encoder_sees_an_object_enter_the_wrist_cameras_view():
    state = jax.jit(lambda key: TASK.reset_with_object(key, 0))(jax.random.PRNGKey(0))
    data = state.pipeline_state
    box = int(TASK._object_qpos_adr[0])

    @jax.jit
    def depth_with_box_at(xy):
        moved = data.replace(qpos=data.qpos.at[box : box + 2].set(xy))
        return TASK.depth_image(mjx.kinematics(TASK.mjx_model, moved))

    wrist = data.qpos[TASK._wrist_qpos_adr]  # the camera looks down from above the wrist's x, y
    in_view, out_of_view = depth_with_box_at(wrist[:2]), depth_with_box_at(wrist[:2] + 0.3)
    assert float(jnp.min(in_view)) < float(jnp.min(out_of_view))  # the box is nearer than the table
    encoder = ImageEncoder()
    params = encoder.init(jax.random.PRNGKey(1), in_view)
    assert not np.allclose(encoder.apply(params, in_view), encoder.apply(params, out_of_view))


def test_an_image_key_that_is_no_image_is_refused():
    config = dataclasses.replace(agents.config_class("ppo")().smoke(), image_obs_key="state")
    with pytest.raises(ConfigError, match="image_obs_key"):
        agents.make("ppo", config, TASK, 10)
    with pytest.raises(ConfigError, match="image_encoder.embedding_size"):
        ImageEncoderConfig(embedding_size=0)
