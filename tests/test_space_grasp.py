"""space_grasp (li2025pirl): zero gravity, the Cartesian controller, the scripted expert, refusals.

One jitted, vmapped step, called NUM_STEPS times from Python on NUM_ENVS environments,
serves every rollout check:

- ``EXPERT_ENVS``: the scripted expert on unperturbed tools (the task's noise and drift 0);
- ``PERTURBED_ENVS``: the expert on resets of the default config (the step does not read
  the perturbation settings, so the unperturbed task steps them);
- ``STILL_ENV``: zero motion, gripper open, no drift: the tool must not move;
- ``DRIFT_ENV``: the same with a tool velocity and spin set after the reset;
- ``REACH_ENV``: actions steering the end-effector target to a reachable pose;
- ``FAR_ENV``: full-scale actions out of the workspace;
- ``LOST_ENV``: a tool thrown sideways (velocity set after the reset): knocked, then lost.

"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from scipy.spatial.transform import Rotation

from mjx_dex import tasks, wrappers
from mjx_dex.config import ConfigError, apply_overrides
from mjx_dex.math import solve_positive_definite
from mjx_dex.tasks.space_grasp import (
    HOME_QPOS_RAD, PHASES, PRIVILEGED_SIZE, PRIVILEGED_SLICES, REWARD_TERMS, STATE_SIZE, STATE_SLICES, WORKSPACE_CENTRE_M,
    RewardScales,
)  # fmt: skip

NUM_STEPS = 70
EXPERT_ENVS = tuple(range(16))
from kinematics_checks import assert_jacobian_is_mujocos
PERTURBED_ENVS = tuple(range(16, 32))
STILL_ENV, DRIFT_ENV, REACH_ENV, FAR_ENV, LOST_ENV = 32, 33, 34, 35, 36
NUM_ENVS = 37
DRIFT_VELOCITY_M_S = np.array([0.008, -0.005, -0.004], np.float32)
DRIFT_SPIN_LOCAL_RAD_S = np.array([0.0, 0.03, 0.04], np.float32)
THROW_VELOCITY_M_S = np.array([0.0, -0.3, 0.0], np.float32)
REACH_OFFSET_M = np.array([0.04, -0.12, -0.06])  # from the home pose, away from the tool
REACH_TURN = Rotation.from_rotvec([0.3, -0.2, 0.25])  # applied in the world frame
UNPERTURBED = dict(position_noise_m=0.0, orientation_noise_rad=0.0, drift_speed_m_s=0.0, drift_spin_rad_s=0.0)


def _quat_wxyz(rotation: Rotation) -> np.ndarray:
    x, y, z, w = rotation.as_quat()
    return np.array([w, x, y, z]) * (1 if w >= 0 else -1)


def _rotation(quat_wxyz: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.asarray(quat_wxyz)[..., [1, 2, 3, 0]])


def documented_target_update(task, position, quat, action):
    """The module docstring's target update, in numpy/scipy: move, clip to the workspace, turn."""
    cfg = task.config
    action = np.clip(action, -1, 1)
    position = position + cfg.position_step_m * action[:3]
    position[2] = np.clip(position[2], *cfg.workspace_z_m)
    offset = position - np.array(WORKSPACE_CENTRE_M)
    position = np.array(WORKSPACE_CENTRE_M) + offset * min(1.0, cfg.workspace_radius_m / np.linalg.norm(offset))
    turn = Rotation.from_euler("xyz", cfg.rotation_step_rad * action[3:6])  # extrinsic: Rz Ry Rx
    return position, _quat_wxyz(turn * _rotation(quat))


def reach_actions(task, position, quat, goal_position, goal_rotation):
    """Open-loop actions that steer the target to the goal pose (integrated with the documented update)."""
    cfg, actions = task.config, []
    for _ in range(NUM_STEPS):
        move = (goal_position - position) / cfg.position_step_m
        turn = (goal_rotation * _rotation(quat).inv()).as_rotvec() / cfg.rotation_step_rad
        action = np.concatenate([move / max(1, np.abs(move).max()), turn / max(1, np.abs(turn).max()), [-1.0]])
        actions.append(action)
        position, quat = documented_target_update(task, position, quat, action)
    return np.array(actions, np.float32)


@pytest.fixture(scope="module")
def task():
    return tasks.make("space_grasp", **UNPERTURBED)


@pytest.fixture(scope="module")
def perturbed_resets():
    """Resets of the default config (256 keys) and the task that drew them."""
    perturbed = tasks.make("space_grasp")
    return perturbed, jax.device_get(jax.jit(jax.vmap(perturbed.reset))(jax.random.split(jax.random.PRNGKey(1), 256)))


@pytest.fixture(scope="module")
def run(task, perturbed_resets):
    _, perturbed = perturbed_resets
    reset = jax.jit(jax.vmap(task.reset))
    step = jax.jit(jax.vmap(task.step))
    expert_mask = np.isin(np.arange(NUM_ENVS), EXPERT_ENVS + PERTURBED_ENVS)

    @jax.jit
    def act(state, t, scripted):
        keys = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(7), t), NUM_ENVS)
        return jnp.where(expert_mask[:, None], jax.vmap(task.expert_action)(state, keys), scripted)

    keys = jax.random.split(jax.random.PRNGKey(0), NUM_ENVS)
    first = jax.device_get(reset(keys))
    # the perturbed envs start from the default config's resets; the drift and lost envs get a velocity
    first = jax.tree.map(lambda a, b: np.concatenate([a[: PERTURBED_ENVS[0]], b[: len(PERTURBED_ENVS)], a[PERTURBED_ENVS[-1] + 1 :]]), first, perturbed)
    qvel = first.pipeline_state.qvel.copy()
    qvel[DRIFT_ENV, 9:] = np.concatenate([DRIFT_VELOCITY_M_S, DRIFT_SPIN_LOCAL_RAD_S])
    qvel[LOST_ENV, 9:12] = THROW_VELOCITY_M_S
    first = first.replace(pipeline_state=first.pipeline_state.replace(qvel=qvel))

    scripted = np.zeros((NUM_STEPS, NUM_ENVS, 7), np.float32)
    scripted[:, :, 6] = -1.0  # gripper open
    home_position = first.obs["state"][REACH_ENV, STATE_SLICES["ee_position"]].astype(np.float64)
    home_quat = first.obs["state"][REACH_ENV, STATE_SLICES["ee_quat"]].astype(np.float64)
    reach_goal = (home_position + REACH_OFFSET_M, REACH_TURN * _rotation(home_quat))
    scripted[:, REACH_ENV] = reach_actions(task, home_position, home_quat, *reach_goal)
    scripted[:15, FAR_ENV, :3] = [1.0, 0.0, 1.0]  # up and out, then back and down
    scripted[15:, FAR_ENV, :3] = [-1.0, 0.0, -1.0]

    state, records = first, []
    for t in range(NUM_STEPS):
        action = act(state, t, scripted[t])
        state = step(state, action)
        records.append(jax.device_get({
            "action": action, "obs": state.obs, "reward": state.reward, "done": state.done, "metrics": state.metrics,
            "rewards": state.info["rewards"], "closure": state.info["closure"], "qpos": state.pipeline_state.qpos,
            "target_position": state.info["ee_target_position"], "target_quat": state.info["ee_target_quat"],
        }))  # fmt: skip
    records = jax.tree.map(lambda *xs: np.stack(xs), *records)
    return {"reset": reset, "step": step, "keys": keys, "first": first, "last": state, "records": records, "reach_goal": reach_goal}


# -- the model --------------------------------------------------------------------


def test_the_model_has_the_documented_numbers(task):
    model = task.mj_model
    assert (model.nq, model.nv, model.nu, model.npair, model.neq) == (16, 15, 8, 20, 1)
    np.testing.assert_array_equal(model.opt.gravity, 0.0)
    assert model.opt.timestep == task.config.sim_dt_s == 0.01 and task.config.n_substeps == 5
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and model.opt.iterations == 5
    tool = model.body("tool").id
    np.testing.assert_allclose(model.body_mass[tool], 0.8)
    np.testing.assert_allclose(model.body_ipos[tool], 0.0, atol=1e-9)  # the centre of mass is the body origin
    assert getattr(mjx.make_data(task.mjx_model), "_impl").contact.dist.shape == (36,)
    np.testing.assert_allclose(model.jnt_range[:7], [[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                                                      [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]])  # fmt: skip


def test_the_jacobian_is_mujocos(task):
    """The controller's analytic site Jacobian equals mj_jacSite at random arm postures."""
    assert_jacobian_is_mujocos(task, task.ee_jacobian, "grasp_site", 7, seed=0)


def test_the_unrolled_solve_matches_numpy():
    rng = np.random.default_rng(0)
    for _ in range(3):
        a = rng.normal(size=(6, 7))
        matrix, vector = a @ a.T + 0.05**2 * np.eye(6), rng.normal(size=6)
        np.testing.assert_allclose(solve_positive_definite(jnp.asarray(matrix), jnp.asarray(vector)), np.linalg.solve(matrix, vector), rtol=1e-4, atol=1e-4)


# -- resets -------------------------------------------------------------------------


def test_reset_puts_the_arm_home_and_draws_the_documented_perturbations(task, perturbed_resets, run):
    perturbed, states = perturbed_resets
    cfg = perturbed.config
    qpos, qvel = states.pipeline_state.qpos, states.pipeline_state.qvel
    np.testing.assert_allclose(qpos[:, :7], np.broadcast_to(HOME_QPOS_RAD, (256, 7)), atol=1e-6)
    np.testing.assert_allclose(qpos[:, 7:9], 0.04)  # gripper open
    np.testing.assert_array_equal(qvel[:, :9], 0.0)
    # the controller's target starts at the end effector
    state_obs = states.obs["state"]
    np.testing.assert_allclose(states.info["ee_target_position"], state_obs[:, STATE_SLICES["ee_position"]])
    np.testing.assert_allclose(states.info["ee_target_quat"], state_obs[:, STATE_SLICES["ee_quat"]])
    # handle position: uniform within +-position_noise_m of the nominal one in each coordinate
    offset = state_obs[:, STATE_SLICES["handle_position"]] - np.array(cfg.tool_position_m)
    assert np.all(np.abs(offset) <= cfg.position_noise_m + 1e-6) and np.all(offset.std(axis=0) > cfg.position_noise_m / 2.5)
    # orientation: within orientation_noise_rad of the nominal (the unperturbed reset's)
    nominal = run["first"].obs["state"][STILL_ENV, STATE_SLICES["handle_quat"]]
    angle = (_rotation(state_obs[:, STATE_SLICES["handle_quat"]]) * _rotation(nominal).inv()).magnitude()
    assert angle.max() <= cfg.orientation_noise_rad + 1e-5 and angle.max() > 0.8 * cfg.orientation_noise_rad
    # drift: speeds uniform up to the maxima, in every direction
    speed, spin = np.linalg.norm(qvel[:, 9:12], axis=1), np.linalg.norm(qvel[:, 12:15], axis=1)
    assert speed.max() <= cfg.drift_speed_m_s + 1e-7 and speed.max() > 0.9 * cfg.drift_speed_m_s and np.median(speed) > 0.3 * cfg.drift_speed_m_s
    assert spin.max() <= cfg.drift_spin_rad_s + 1e-7 and spin.max() > 0.9 * cfg.drift_spin_rad_s
    assert np.all(np.abs(np.mean(qvel[:, 9:12] / speed[:, None], axis=0)) < 0.2)
    # the unperturbed task starts every tool at the nominal pose, at rest
    unperturbed = run["first"].pipeline_state
    np.testing.assert_allclose(run["first"].obs["state"][STILL_ENV, STATE_SLICES["handle_position"]], task.config.tool_position_m, atol=1e-6)
    np.testing.assert_array_equal(unperturbed.qvel[list(EXPERT_ENVS) + [STILL_ENV], 9:], 0.0)


def test_perturbation_levels_scale_the_noise_and_are_reported():
    task = tasks.make("space_grasp", perturbation_levels=(0.0, 2.0))
    states = jax.device_get(jax.jit(jax.vmap(task.reset))(jax.random.split(jax.random.PRNGKey(2), 128)))
    level, noise_m = states.info["perturbation_level"], task.config.position_noise_m
    assert 30 < (level == 1).sum() < 98 and set(level.tolist()) == {0, 1}
    offset = np.abs(states.obs["state"][:, STATE_SLICES["handle_position"]] - np.array(task.config.tool_position_m))
    np.testing.assert_allclose(offset[level == 0], 0.0, atol=1e-6)
    assert offset[level == 1].max() <= 2 * noise_m + 1e-6 and offset[level == 1].max() > 1.5 * noise_m
    np.testing.assert_array_equal(states.metrics["perturbation/level_0"], (level == 0).astype(np.float32))
    np.testing.assert_array_equal(states.metrics["perturbation/level_1"], (level == 1).astype(np.float32))
    np.testing.assert_array_equal(states.metrics["success/level_1"], 0.0)


def test_same_key_same_reset_and_steps(run):
    again = run["reset"](run["keys"])
    jax.tree.map(np.testing.assert_array_equal, jax.device_get(again.obs), jax.device_get(run["reset"](run["keys"]).obs))
    state = run["first"]
    for t in range(3):
        state = run["step"](state, run["records"]["action"][t])
        np.testing.assert_array_equal(jax.device_get(state.obs["privileged_state"]), run["records"]["obs"]["privileged_state"][t])
        np.testing.assert_array_equal(jax.device_get(state.reward), run["records"]["reward"][t])


def test_observations_have_the_documented_shapes_and_dtypes(task, run):
    records = run["records"]
    assert task.observation_size == {"state": (STATE_SIZE,), "privileged_state": (PRIVILEGED_SIZE,)}
    assert STATE_SIZE == 15 and PRIVILEGED_SIZE == 53 and task.action_size == 7
    for key, size in task.observation_size.items():
        assert records["obs"][key].shape == (NUM_STEPS, NUM_ENVS, *size) and records["obs"][key].dtype == np.float32
        assert np.all(np.isfinite(records["obs"][key]))
    np.testing.assert_array_equal(records["obs"]["privileged_state"][..., :STATE_SIZE], records["obs"]["state"])
    np.testing.assert_allclose(records["obs"]["state"][..., STATE_SLICES["phase_code"]][..., 0], records["metrics"]["phase"] / 3.0)
    for name in ("handle_quat", "ee_quat"):
        quat = records["obs"]["state"][..., STATE_SLICES[name]]
        np.testing.assert_allclose(np.linalg.norm(quat, axis=-1), 1.0, atol=1e-5)
        assert np.all(quat[..., 0] >= 0.0)
    assert records["reward"].shape == records["done"].shape == (NUM_STEPS, NUM_ENVS) and records["reward"].dtype == np.float32
    for name in ("success", "phase", "position_error_m", "orientation_error_rad", "tool_speed_m_s", "knocked", "lost", "held_steps"):
        assert records["metrics"][name].shape == (NUM_STEPS, NUM_ENVS) and records["metrics"][name].dtype == np.float32, name
    assert set(records["rewards"]) == set(REWARD_TERMS)
    # one perturbation level (the default): every episode drew level 0
    np.testing.assert_array_equal(records["metrics"]["perturbation/level_0"], 1.0)
    np.testing.assert_array_equal(records["metrics"]["success/level_0"], records["metrics"]["success"])


def test_reset_and_step_states_have_identical_structure_and_avals(run):
    """One compilation serves both (SPEC section 2), here and in the training stack."""
    reset, last = run["reset"](run["keys"]), run["last"]
    assert jax.tree.structure(reset) == jax.tree.structure(last)
    for before, after in zip(jax.tree.leaves(reset), jax.tree.leaves(last)):
        assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)
    env = wrappers.wrap_for_training(tasks.make("space_grasp"), episode_length=5)
    reset_state = jax.eval_shape(env.reset, jax.random.split(jax.random.PRNGKey(0), 2))
    stepped_state = jax.eval_shape(env.step, reset_state, jnp.zeros((2, 7)))
    assert jax.tree.structure(reset_state) == jax.tree.structure(stepped_state)
    for before, after in zip(jax.tree.leaves(reset_state), jax.tree.leaves(stepped_state)):
        assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)


# -- zero gravity ---------------------------------------------------------------------


def test_an_untouched_tool_without_drift_stays_exactly_still(run):
    start = run["first"].pipeline_state.qpos[STILL_ENV, 9:]
    tool = run["records"]["qpos"][:, STILL_ENV, 9:]
    np.testing.assert_allclose(tool, np.broadcast_to(start, tool.shape), atol=1e-6)
    privileged = run["records"]["obs"]["privileged_state"][:, STILL_ENV]
    np.testing.assert_array_equal(privileged[:, PRIVILEGED_SLICES["pad_contacts"]], 0.0)
    np.testing.assert_array_equal(run["records"]["metrics"]["tool_speed_m_s"][:, STILL_ENV], 0.0)


def test_a_drifting_tool_moves_at_its_drift_velocity(task, run):
    """Zero gravity, nothing touching: the centre of mass (the body origin) moves in a straight line."""
    start = run["first"].pipeline_state.qpos[DRIFT_ENV, 9:12]
    elapsed_s = task.config.ctrl_dt_s * np.arange(1, NUM_STEPS + 1)[:, None]
    np.testing.assert_allclose(run["records"]["qpos"][:, DRIFT_ENV, 9:12], start + DRIFT_VELOCITY_M_S * elapsed_s, atol=1e-5)
    np.testing.assert_allclose(run["records"]["metrics"]["tool_speed_m_s"][:, DRIFT_ENV], np.linalg.norm(DRIFT_VELOCITY_M_S), rtol=1e-4)
    # it turns, too: the handle's orientation changes
    quats = run["records"]["obs"]["state"][:, DRIFT_ENV, STATE_SLICES["handle_quat"]]
    assert (_rotation(quats[-1]) * _rotation(quats[0]).inv()).magnitude() > 0.1


def test_a_tool_knocked_out_of_the_workspace_is_lost(task, run):
    """Faster than knock_speed_m_s and not held: knocked on every step; out of the workspace: done."""
    cfg, records = task.config, run["records"]
    handle = records["obs"]["state"][:, LOST_ENV, STATE_SLICES["handle_position"]]
    outside = (np.linalg.norm(handle - np.array(WORKSPACE_CENTRE_M), axis=1) > cfg.workspace_radius_m) | (handle[:, 2] > cfg.workspace_z_m[1])
    assert outside.any() and not outside[0]
    np.testing.assert_array_equal(records["metrics"]["lost"][:, LOST_ENV], outside.astype(np.float32))
    np.testing.assert_array_equal(records["done"][:, LOST_ENV], outside.astype(np.float32))
    np.testing.assert_array_equal(records["metrics"]["knocked"][:, LOST_ENV], 1.0)
    np.testing.assert_array_equal(records["rewards"]["knocked"][:, LOST_ENV], 1.0)
    # everywhere else the tool stays inside (the expert's, the still and the drifting ones)
    assert not records["metrics"]["lost"][:, list(EXPERT_ENVS + PERTURBED_ENVS) + [STILL_ENV, DRIFT_ENV]].any()


# -- the Cartesian controller -----------------------------------------------------------


def test_actions_move_the_target_as_documented(task, run):
    records = run["records"]
    for env in (REACH_ENV, FAR_ENV, EXPERT_ENVS[0]):
        position = run["first"].info["ee_target_position"][env].astype(np.float64)
        quat = run["first"].info["ee_target_quat"][env].astype(np.float64)
        for t in range(NUM_STEPS):
            position, quat = documented_target_update(task, position, quat, records["action"][t, env])
            np.testing.assert_allclose(records["target_position"][t, env], position, atol=2e-5)
            assert (_rotation(records["target_quat"][t, env]) * _rotation(quat).inv()).magnitude() < 1e-4
            np.testing.assert_allclose(records["closure"][t, env], (np.clip(records["action"][t, env, 6], -1, 1) + 1) / 2, atol=1e-6)


def test_the_controller_brings_the_end_effector_to_a_commanded_pose(run):
    goal_position, goal_rotation = run["reach_goal"]
    obs = run["records"]["obs"]["state"][:, REACH_ENV]
    position_error = np.linalg.norm(obs[:, STATE_SLICES["ee_position"]] - goal_position, axis=1)
    rotation_error = (goal_rotation * _rotation(obs[:, STATE_SLICES["ee_quat"]]).inv()).magnitude()
    start_position_error = np.linalg.norm(REACH_OFFSET_M)
    print(f"reach: position error {position_error[::10]} m, orientation error {rotation_error[::10]} rad")
    assert np.all(np.diff(position_error[:20]) < 0) and np.all(np.diff(rotation_error[:8]) < 0)  # shrinking from the start
    assert position_error[-1] < 0.003 and rotation_error[-1] < 0.01 and position_error[-1] < 0.03 * start_position_error


def test_the_workspace_clips_the_target(task, run):
    cfg = task.config
    target = run["records"]["target_position"][:, FAR_ENV]
    radius = np.linalg.norm(target - np.array(WORKSPACE_CENTRE_M), axis=1)
    assert np.all(radius <= cfg.workspace_radius_m + 1e-5)
    assert np.all((target[:, 2] >= cfg.workspace_z_m[0] - 1e-6) & (target[:, 2] <= cfg.workspace_z_m[1] + 1e-6))
    # the commands pushed it onto the sphere (where it met the top) and onto the bottom
    assert radius.max() > cfg.workspace_radius_m - 1e-5 and target[:, 2].max() > cfg.workspace_z_m[1] - 0.005
    np.testing.assert_allclose(target[:, 2].min(), cfg.workspace_z_m[0], atol=1e-6)
    assert np.all(np.isfinite(run["records"]["qpos"][:, FAR_ENV]))


# -- phases, rewards, the expert -----------------------------------------------------------


def documented_phase(task, privileged, closure):
    """The module docstring's phase, recomputed in numpy from the privileged observation."""
    cfg = task.config
    take = lambda name: privileged[..., PRIVILEGED_SLICES[name]]
    handle, ee = take("handle_position"), take("ee_position")
    axis = _rotation(take("handle_quat").reshape(-1, 4)).as_matrix()[:, :, 2].reshape(handle.shape)
    pregrasp = handle - cfg.pregrasp_offset_m * axis
    along = np.clip(np.sum((ee - pregrasp) * axis, axis=-1, keepdims=True), 0.0, cfg.pregrasp_offset_m)
    segment = np.linalg.norm(ee - pregrasp - along * axis, axis=-1)
    angle = (_rotation(take("handle_quat").reshape(-1, 4)) * _rotation(take("ee_quat").reshape(-1, 4)).inv()).magnitude().reshape(segment.shape)
    held = (take("pad_contacts").sum(-1) == 2) & (closure > 0.5)
    at_handle = (np.linalg.norm(handle - ee, axis=-1) < cfg.grasp_distance_m) & (angle < cfg.align_angle_rad)
    return np.where(held, 3, np.where(at_handle, 2, np.where(segment < cfg.align_distance_m, 1, 0))), segment, held


def test_phase_and_reward_terms_are_the_documented_functions_of_the_state(task, run):
    records, cfg = run["records"], task.config
    privileged, metrics, rewards = records["obs"]["privileged_state"], records["metrics"], records["rewards"]
    phase, segment, held = documented_phase(task, privileged, records["closure"])
    mismatch = phase != metrics["phase"]
    assert mismatch.mean() < 0.002, np.argwhere(mismatch)[:5]  # float32 vs float64 at the thresholds
    np.testing.assert_allclose(rewards["approach"], segment + metrics["position_error_m"], atol=2e-4)
    np.testing.assert_allclose(rewards["align"], metrics["orientation_error_rad"])
    np.testing.assert_array_equal(rewards["hold"], held.astype(np.float32))
    pads = privileged[..., PRIVILEGED_SLICES["pad_contacts"]].sum(-1)
    np.testing.assert_allclose(rewards["grasp"], np.where(metrics["phase"] >= 2, (records["closure"] + pads) / 3, 0.0), atol=1e-6)
    knocked = ~held & (metrics["tool_speed_m_s"] > cfg.knock_speed_m_s)
    np.testing.assert_array_equal(rewards["knocked"], knocked.astype(np.float32))
    weights = cfg.reward_weights
    np.testing.assert_allclose(records["reward"], sum(weights[k] * rewards[k] for k in REWARD_TERMS), rtol=1e-5, atol=1e-5)


def _first_success(records, env):
    success = records["metrics"]["success"][:, env]
    return int(np.argmax(success > 0)) if success.any() else None


def test_the_scripted_expert_grasps_unperturbed_tools_through_the_phases_in_order(task, run):
    records, cfg = run["records"], task.config
    firsts = [_first_success(records, env) for env in EXPERT_ENVS]
    rate = np.mean([f is not None for f in firsts])
    print(f"expert, unperturbed: success {rate:.2f}, steps to success {firsts}")
    assert rate >= 0.9
    for env, first in zip(EXPERT_ENVS, firsts):
        if first is None:
            continue
        phase = records["metrics"]["phase"][: first + 1, env]
        first_visits = [int(np.argmax(phase == p)) if np.any(phase == p) else None for p in range(len(PHASES))]
        assert None not in first_visits and first_visits == sorted(first_visits), (env, first_visits)
        # success: held (both pads on the handle, closed) for hold_steps consecutive steps, then done
        window = slice(first - cfg.hold_steps + 1, first + 1)
        np.testing.assert_array_equal(records["obs"]["privileged_state"][window, env, PRIVILEGED_SLICES["pad_contacts"]], 1.0)
        assert np.all(records["closure"][window, env] > 0.5) and np.all(phase[window] == 3)
        assert records["metrics"]["held_steps"][first, env] == cfg.hold_steps and records["rewards"]["success"][first, env] == 1.0
        assert records["done"][first, env] == 1.0 and np.all(records["done"][:first, env] == 0.0)
        assert not records["metrics"]["knocked"][: first + 1, env].any()
    # nothing else succeeds
    assert not records["metrics"]["success"][:, [STILL_ENV, DRIFT_ENV, REACH_ENV, FAR_ENV, LOST_ENV]].any()


def test_the_scripted_expert_copes_with_the_default_perturbations(run):
    records = run["records"]
    firsts = [_first_success(records, env) for env in PERTURBED_ENVS]
    rate = np.mean([f is not None for f in firsts])
    print(f"expert, default perturbations: success {rate:.2f}, steps to success {firsts}")
    assert rate >= 0.85
    assert not records["metrics"]["lost"][:, PERTURBED_ENVS].any()


def test_the_experts_pose_error_is_a_moved_handle_it_perceives(task, run):
    """expert_action(state, key, (offset, rotation)) acts as on the state with the handle site moved and turned."""
    first, handle = run["first"], task.mj_model.site("handle_site").id
    rng = np.random.default_rng(4)
    offset, rotation = rng.normal(0.0, 0.02, (NUM_ENVS, 3)).astype(np.float32), rng.normal(0.0, 0.1, (NUM_ENVS, 3)).astype(np.float32)
    data = first.pipeline_state
    site_xpos, site_xmat = data.site_xpos.copy(), data.site_xmat.copy()
    site_xpos[:, handle] += offset
    site_xmat[:, handle] = Rotation.from_rotvec(rotation).as_matrix() @ site_xmat[:, handle]
    moved = first.replace(pipeline_state=data.replace(site_xpos=site_xpos, site_xmat=site_xmat))
    expert = jax.jit(jax.vmap(task.expert_action))
    perceived = expert(first, run["keys"], (offset, rotation))
    np.testing.assert_allclose(perceived, expert(moved, run["keys"]), atol=2e-5)
    assert np.all(np.abs(perceived - expert(first, run["keys"])).max(axis=-1) > 1e-3)  # the error changes every action
    zero = np.zeros((NUM_ENVS, 3), np.float32)
    np.testing.assert_array_equal(expert(first, run["keys"], (zero, zero)), expert(first, run["keys"]))  # no error: exactly


def test_action_repeat_holds_the_action_and_stops_at_a_termination(run):
    """action_repeat 2: one step = two control steps of the same action, the rewards summed; an
    environment whose episode ends at the first control step returns that step, done. (To float
    rounding: XLA fuses the control step inside the scan otherwise.)"""
    assert tasks.default_config("space_grasp").action_repeat == 1  # every other test here: one control step per action
    # the thrown tool (0.3 m/s along -y) starts 5 mm inside the workspace: lost in the first control step
    qpos = run["first"].pipeline_state.qpos.copy()
    qpos[LOST_ENV, 10] -= 0.255
    state = run["first"].replace(pipeline_state=run["first"].pipeline_state.replace(qpos=qpos))
    action = run["records"]["action"][0]
    once = jax.device_get(run["step"](state, action))
    twice = jax.device_get(run["step"](once, action))
    repeated = jax.device_get(jax.jit(jax.vmap(tasks.make("space_grasp", **UNPERTURBED, action_repeat=2).step))(state, action))
    ended = once.done > 0.0
    assert ended[LOST_ENV] and not ended.all()
    expected = jax.tree.map(lambda a, b: np.where(ended.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), once, twice)
    close = lambda actual, desired, name: np.testing.assert_allclose(actual, desired, rtol=1e-4, atol=1e-5, err_msg=name)
    for name in ("qpos", "qvel", "ctrl"):  # the physics of the two control steps (or of the one before the end)
        close(getattr(repeated.pipeline_state, name), getattr(expected.pipeline_state, name), name)
    for name in ("state", "privileged_state"):
        close(repeated.obs[name], expected.obs[name], name)
    close(repeated.info["ee_target_position"], expected.info["ee_target_position"], "ee_target_position")
    np.testing.assert_array_equal(repeated.done, expected.done)
    close(repeated.reward, np.where(ended, once.reward, once.reward + twice.reward), "reward")
    for name in REWARD_TERMS:
        summed = np.where(ended, once.info["rewards"][name], once.info["rewards"][name] + twice.info["rewards"][name])
        close(repeated.info["rewards"][name], summed, name)
        np.testing.assert_array_equal(repeated.metrics[f"reward/{name}"], repeated.info["rewards"][name])
    assert repeated.metrics["lost"][LOST_ENV] == 1.0 and repeated.reward[LOST_ENV] == pytest.approx(once.reward[LOST_ENV], abs=1e-5)


# -- refusals -------------------------------------------------------------------------


def test_wrong_action_shape_names_expected_and_given_shapes(task):
    state = jax.eval_shape(task.reset, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match=r"shape \(7,\).*got shape \(6,\)"):
        jax.eval_shape(task.step, state, jnp.zeros(6))
    with pytest.raises(ValueError, match=r"got shape \(2, 7\)"):
        jax.eval_shape(task.step, state, jnp.zeros((2, 7)))


@pytest.mark.parametrize(
    "field, value, named",
    [
        ("sim_dt_s", 0.03, "ctrl_dt_s"), ("hold_steps", 0, "hold_steps"), ("hold_steps", 200, "hold_steps"),
        ("action_repeat", 0, "action_repeat"), ("action_repeat", -2, "action_repeat"),
        ("position_noise_m", -0.01, "position_noise_m"), ("position_noise_m", 0.2, "tool_position_m"),
        ("orientation_noise_rad", 4.0, "orientation_noise_rad"), ("drift_speed_m_s", -1.0, "drift_speed_m_s"),
        ("workspace_z_m", (0.6, 0.1), "workspace_z_m"), ("tool_position_m", (0.6, 0.0, 0.25), "tool_position_m"),
        ("ik_damping", 0.0, "ik_damping"), ("knock_speed_m_s", 0.0, "knock_speed_m_s"), ("expert_noise", -0.1, "expert_noise"),
        ("perturbation_levels", (), "perturbation_levels"), ("perturbation_levels", (1.0, -0.5), "perturbation_levels"),
        ("perturbation_levels", (1.0, 12.0), "orientation_noise_rad"), ("reward_scales", {"hold": 1.0}, "reward_scales"),
    ],
)  # fmt: skip
def test_config_refuses_bad_values_naming_the_field(field, value, named):
    with pytest.raises(ConfigError, match=f"'{named}'"):
        tasks.default_config("space_grasp", **{field: value})


def test_reward_scales_refuse_bad_signs_and_take_overrides():
    with pytest.raises(ConfigError, match="'reward_scales.approach'"):
        RewardScales(approach=1.0)
    with pytest.raises(ConfigError, match="'reward_scales.success'"):
        RewardScales(success=-1.0)
    config = apply_overrides(tasks.default_config("space_grasp"), {"reward_scales.hold": "2"})
    assert config.reward_weights == {"approach": -1.0, "align": -0.2, "grasp": 0.1, "hold": 2.0, "success": 100.0, "knocked": -1.0}
    # finishing pays more than any dawdling: success >= episode_length x (grasp + hold)
    default = RewardScales()
    assert default.success >= tasks.default_config("space_grasp").episode_length * (default.grasp + default.hold)


def test_registry_builds_the_task_with_overrides():
    assert "space_grasp" in tasks.list_tasks()
    task = tasks.make("space_grasp", hold_steps=5, position_noise_m=0.02)
    assert task.config.hold_steps == 5 and task.config.position_noise_m == 0.02 and task.action_size == 7
    # twice the default noise still fits the workspace
    assert tasks.default_config("space_grasp", perturbation_levels=(0.5, 1.0, 1.5, 2.0)).perturbation_levels[-1] == 2.0
    with pytest.raises(ConfigError, match="no config field.*'colour'"):
        tasks.make("space_grasp", colour="red")
