"""Image observations: the conv encoder in front of PPO's, SAC's and DQN's networks (agents.vision) on
prosthetic_grasp's wrist depth camera, at smoke size."""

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
IMAGE = {"image_obs_key": "depth"}
SIZES = {"ppo": {}, "sac": {}, "dqn": {}}


def encoders(params) -> list:
    """The parameter subtrees of every image encoder in a network's parameters."""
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


@pytest.mark.parametrize("name", ["ppo", "sac", "dqn"])
def test_each_agent_trains_its_encoders_on_the_depth_image(name):
    config = dataclasses.replace(agents.config_class(name)().smoke(), **IMAGE)
    agent = agents.make(name, config, TASK, TASK.config.episode_length)
    state = jax.jit(agent.init)(jax.random.PRNGKey(0))
    params = {"ppo": lambda s: s.params, "sac": lambda s: (s.policy_params, s.q_params), "dqn": lambda s: s.q_params}[name]
    before = encoders(params(state))
    assert len(before) == {"ppo": 2, "sac": 2, "dqn": 1}[name]  # one per network: policy and value, actor and critics, Q
    iterate = jax.jit(agent.iteration)
    for _ in range(3):
        state, metrics = iterate(state)
    after = encoders(params(state))
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(after))
    assert all(not np.allclose(jax.tree.leaves(b)[0], jax.tree.leaves(a)[0]) for b, a in zip(before, after))
    evaluation = jax.jit(agent.evaluate)(state, jax.random.PRNGKey(1))
    assert np.isfinite(float(evaluation["eval/episode/return"]))


def test_an_image_key_that_is_no_image_is_refused():
    config = dataclasses.replace(agents.config_class("ppo")().smoke(), image_obs_key="state")
    with pytest.raises(ConfigError, match="image_obs_key"):
        agents.make("ppo", config, TASK, 10)
    with pytest.raises(ConfigError, match="image_encoder.embedding_size"):
        ImageEncoderConfig(embedding_size=0)
