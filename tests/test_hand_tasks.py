"""hand_block and hand_egg: batched rollouts, determinism, State structure, refusals."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import math as qmath
from mjx_dex import tasks, wrappers

NUM_ENVS, NUM_STEPS = 8, 100


def batched_random_rollout(task, rng):
    """reset + NUM_STEPS steps of uniformly random actions for NUM_ENVS envs, under one jit."""
    reset_rng, action_rng = jax.random.split(rng)
    state = jax.vmap(task.reset)(jax.random.split(reset_rng, NUM_ENVS))
    actions = jax.random.uniform(action_rng, (NUM_STEPS, NUM_ENVS, task.action_size), minval=-1.0, maxval=1.0)

    def step(state, action):
        state = jax.vmap(task.step)(state, action)
        return state, (state.obs, state.reward, state.done, state.metrics, state.info["rewards"])

    return jax.lax.scan(step, state, actions)


@functools.lru_cache(maxsize=None)
def compiled_rollout(task_name):
    task = tasks.make(task_name)
    return task, jax.jit(functools.partial(batched_random_rollout, task))


@pytest.fixture(scope="module", params=["hand_block", "hand_egg"])
def rollout(request):
    task, run = compiled_rollout(request.param)
    final_state, trajectory = run(jax.random.PRNGKey(0))
    return task, run, final_state, trajectory


def test_rollout_shapes_dtypes_and_finite(rollout):
    task, _, final_state, (obs, reward, done, metrics, rewards) = rollout
    for key, size in task.observation_size.items():
        assert obs[key].shape == (NUM_STEPS, NUM_ENVS, *size)
        assert obs[key].dtype == jnp.float32
        assert np.all(np.isfinite(obs[key]))
    assert reward.shape == done.shape == (NUM_STEPS, NUM_ENVS)
    assert reward.dtype == done.dtype == jnp.float32
    assert np.all(np.isfinite(reward))
    assert set(rewards) == {"ext", "hand"}
    for name in ("success", "consecutive_successes", "orientation_error_rad", "dropped"):
        assert metrics[name].shape == (NUM_STEPS, NUM_ENVS) and metrics[name].dtype == jnp.float32
    assert np.all(np.isfinite(final_state.pipeline_state.qpos))


def test_same_key_same_rollout_other_key_other_rollout(rollout):
    _, run, _, (obs, reward, *_) = rollout
    _, (obs_again, reward_again, *_) = run(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(obs["state"], obs_again["state"])
    np.testing.assert_array_equal(reward, reward_again)
    _, (obs_other, *_) = run(jax.random.PRNGKey(1))
    assert not np.allclose(obs["state"], obs_other["state"])


def test_rewards_follow_seed_equations(rollout):
    task, _, _, (obs, reward, done, metrics, rewards) = rollout
    cfg = task.config
    success, dropped = np.asarray(metrics["success"]), np.asarray(metrics["dropped"])
    angle = np.asarray(metrics["orientation_error_rad"])
    # eq. (1): +2 on success, else -||q (-) q*||^2 = -(2 - 2 cos(angle / 2)); minus the drop penalty
    expected_ext = np.where(success > 0, cfg.success_bonus, -(2 - 2 * np.cos(angle / 2))) - cfg.drop_penalty * dropped
    np.testing.assert_allclose(rewards["ext"], expected_ext, atol=1e-4)
    assert np.all(np.asarray(rewards["hand"]) <= 0.0)  # eq. (2): minus a squared distance
    np.testing.assert_allclose(reward, cfg.ext_weight * rewards["ext"] + cfg.hand_weight * rewards["hand"], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(success, (angle < cfg.rotation_threshold_rad).astype(np.float32))
    # the raw task terminates exactly when the object is dropped
    np.testing.assert_array_equal(done, dropped)


@pytest.mark.parametrize("task_name", ["hand_block", "hand_egg"])
def test_reset_and_step_states_have_identical_structure_and_avals(task_name):
    """One compilation serves both (SPEC section 2): same tree, shapes, dtypes, weak types."""
    task = tasks.make(task_name)
    for env in (task, wrappers.wrap_for_training(task, episode_length=5)):
        keys = jax.random.PRNGKey(0) if env is task else jax.random.split(jax.random.PRNGKey(0), 2)
        action = jnp.zeros(task.action_size) if env is task else jnp.zeros((2, task.action_size))
        reset_state = jax.eval_shape(env.reset, keys)
        stepped_state = jax.eval_shape(env.step, reset_state, action)
        assert jax.tree.structure(reset_state) == jax.tree.structure(stepped_state)
        for before, after in zip(jax.tree.leaves(reset_state), jax.tree.leaves(stepped_state)):
            assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)


def test_wrong_action_shape_names_expected_and_given_shapes(hand_block):
    state = jax.eval_shape(hand_block.reset, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match=r"shape \(20,\).*got shape \(19,\)"):
        jax.eval_shape(hand_block.step, state, jnp.zeros(19))
    with pytest.raises(ValueError, match=r"got shape \(4, 20\)"):
        jax.eval_shape(hand_block.step, state, jnp.zeros((4, 20)))


def _goals(task_name, variant, num=64):
    task = tasks.make(task_name, variant=variant)
    states = jax.jit(jax.vmap(task.reset))(jax.random.split(jax.random.PRNGKey(0), num))
    return task, states


def test_rotate_z_goals_differ_from_the_object_only_about_world_z():
    task, states = _goals("hand_block", "rotate_z")
    object_quat = states.pipeline_state.qpos[:, 27:31]
    goal = states.info["goal_quat"]
    world_delta = qmath.quat_mul(goal, qmath.quat_conjugate(object_quat))
    np.testing.assert_allclose(world_delta[:, 1:3], 0.0, atol=1e-5)
    assert float(jnp.std(qmath.rotation_angle_rad(world_delta))) > 0.3


def test_parallel_goals_are_axis_aligned_up_to_a_yaw():
    """goal = yaw * face * rest, so the world-z row of R_goal R_rest^T is a signed unit axis."""
    task, states = _goals("hand_block", "rotate_parallel")
    goal = np.asarray(qmath.quat_to_matrix(states.info["goal_quat"]))
    rest = np.asarray(qmath.quat_to_matrix(task._rest_quat))
    z_rows = (goal @ rest.T)[:, 2, :]
    np.testing.assert_allclose(np.sort(np.abs(z_rows), axis=-1), np.tile([0.0, 0.0, 1.0], (len(z_rows), 1)), atol=1e-4)
    assert len({tuple(np.round(z, 2)) for z in z_rows}) > 1


def test_full_variant_draws_goal_positions_near_the_resting_position():
    task, states = _goals("hand_egg", "full")
    offset = np.asarray(states.info["goal_position"] - task._rest_position)
    extent = task.config.goal_position_range_m
    assert np.all(np.abs(offset[:, :2]) <= extent + 1e-6) and np.all((offset[:, 2] >= 0) & (offset[:, 2] <= extent + 1e-6))
    assert offset.std(axis=0).min() > extent / 10


def test_a_goal_yaw_range_draws_rotate_z_goals_near_the_start():
    """goal_yaw_range_rad < pi: the goal is the starting orientation turned by at most that
    about z, so the reset's orientation error is within it; pi keeps Gymnasium's uniform goal."""
    from mjx_dex.config import ConfigError

    task = tasks.make("hand_block", variant="rotate_z", goal_yaw_range_rad=0.3)
    states = jax.jit(jax.vmap(task.reset))(jax.random.split(jax.random.PRNGKey(0), 64))
    error = np.asarray(states.metrics["orientation_error_rad"])
    assert error.max() <= 0.3 + 1e-4 and error.mean() > 0.1
    uniform = jax.jit(jax.vmap(tasks.make("hand_block", variant="rotate_z").reset))(jax.random.split(jax.random.PRNGKey(0), 64))
    assert np.asarray(uniform.metrics["orientation_error_rad"]).max() > 1.0
    for bad in (0.0, 4.0):
        with pytest.raises(ConfigError, match="goal_yaw_range_rad"):
            tasks.default_config("hand_block", goal_yaw_range_rad=bad)


def test_relative_actions_move_the_joint_targets_and_the_observation_carries_them():
    task = tasks.make("hand_block", action_mode="relative", relative_action_scale_rad=0.1)
    assert task.observation_size == {"state": (92,), "privileged_state": (107,)}
    center, half_range = task.actuator_ctrl_range()
    low, high = center - half_range, center + half_range
    state = jax.jit(task.reset)(jax.random.PRNGKey(0))
    step = jax.jit(task.step)
    targets = np.asarray(state.pipeline_state.ctrl)
    np.testing.assert_allclose(state.obs["state"][72:], (targets - center) / half_range, atol=1e-6)
    action = np.linspace(-1.0, 1.0, task.action_size, dtype=np.float32) * 3.0  # beyond +-1: clipped
    stepped = step(state, jnp.asarray(action))
    expected = np.clip(targets + 0.1 * np.clip(action, -1.0, 1.0), low, high)
    np.testing.assert_allclose(stepped.pipeline_state.ctrl, expected, atol=1e-6)
    np.testing.assert_allclose(stepped.obs["state"][72:], (expected - center) / half_range, atol=1e-5)
    np.testing.assert_allclose(stepped.obs["privileged_state"][:92], stepped.obs["state"], atol=0)
    held = step(stepped, jnp.zeros(task.action_size))
    np.testing.assert_array_equal(held.pipeline_state.ctrl, stepped.pipeline_state.ctrl)  # no action, no change


def test_an_unknown_action_mode_or_a_non_positive_relative_scale_is_refused():
    from mjx_dex.config import ConfigError

    with pytest.raises(ConfigError, match="action_mode"):
        tasks.make("hand_block", action_mode="delta")
    with pytest.raises(ConfigError, match="relative_action_scale_rad"):
        tasks.make("hand_block", action_mode="relative", relative_action_scale_rad=0.0)
