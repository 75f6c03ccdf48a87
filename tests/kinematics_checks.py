"""Checks shared by the arm tasks' tests."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx


def assert_jacobian_is_mujocos(task, jacobian, site: str, num_joints: int, seed: int) -> None:
    """``jacobian(data)`` (6, num_joints) equals MuJoCo's ``mj_jacSite`` of ``site`` at three random
    postures of the first ``num_joints`` joints inside their ranges."""
    model, data = task.mj_model, mujoco.MjData(task.mj_model)
    low, high = model.jnt_range[:num_joints].T
    compiled = jax.jit(lambda qpos: jacobian(mjx.kinematics(task.mjx_model, mjx.make_data(task.mjx_model).replace(qpos=qpos))))
    for q in np.random.default_rng(seed).uniform(low, high, size=(3, num_joints)):
        data.qpos[:] = model.qpos0
        data.qpos[:num_joints] = q
        mujoco.mj_forward(model, data)
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, jacr, model.site(site).id)
        np.testing.assert_allclose(compiled(jnp.asarray(data.qpos, jnp.float32)), np.vstack([jacp, jacr])[:, :num_joints], atol=2e-5)
