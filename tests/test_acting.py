"""acting.evaluate_policy: the evaluation's metrics and the first environment's recorded episode."""

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex.agents import acting
from toy_tasks import FallingBall, PointReach

EPISODE_LENGTH = 5


def test_the_evaluation_records_its_first_environments_episode_from_the_reset_to_the_end():
    _, eval_env = acting.make_envs(FallingBall(), EPISODE_LENGTH)
    key = jax.random.PRNGKey(3)

    def policy(obs):
        return jnp.zeros(obs["state"].shape[:-1] + (1,))

    def reference(key):  # the same batch stepped by hand, every state kept
        state = eval_env.reset(jax.random.split(key, 4))

        def step(state, _):
            state = eval_env.step(state, policy(state.obs))
            return state, state

        _, states = jax.lax.scan(step, state, None, length=EPISODE_LENGTH)
        return state, states, acting.final_episode_metrics(eval_env, policy, state, EPISODE_LENGTH)

    result = jax.jit(lambda key: acting.evaluate_policy(eval_env, policy, 4, key, EPISODE_LENGTH))(key)
    first, states, final_metrics = jax.jit(reference)(key)
    episode = result[acting.EPISODE_KEY]
    assert set(episode) == {*acting.EPISODE_FIELDS, "done"}
    qpos = np.concatenate([np.asarray(first.pipeline_state.qpos)[None, 0], np.asarray(states.pipeline_state.qpos)[:, 0]])
    np.testing.assert_allclose(np.asarray(episode["qpos"]), qpos, rtol=1e-6, atol=1e-7)
    assert episode["qvel"].shape == (EPISODE_LENGTH + 1, 6) and episode["mocap_pos"].shape == (EPISODE_LENGTH + 1, 0, 3)
    np.testing.assert_array_equal(np.asarray(episode["done"]), [0, 0, 0, 0, 0, 1])  # the time limit ends it
    assert np.asarray(episode["qpos"])[0, 2] > np.asarray(episode["qpos"])[-1, 2]  # the ball fell
    for name, values in final_metrics.items():
        np.testing.assert_allclose(np.asarray(result[f"eval/{name}"]), np.mean(np.asarray(values)), rtol=1e-6)


def test_a_task_without_mujoco_state_records_only_when_its_episode_ended():
    _, eval_env = acting.make_envs(PointReach(), EPISODE_LENGTH)
    result = acting.evaluate_policy(eval_env, lambda obs: jnp.zeros(obs["state"].shape[:-1] + (1,)), 2, jax.random.PRNGKey(0),
                                    EPISODE_LENGTH)  # fmt: skip
    assert set(result[acting.EPISODE_KEY]) == {"done"} and result[acting.EPISODE_KEY]["done"].shape == (EPISODE_LENGTH + 1,)
