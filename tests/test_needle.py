"""needle_lift / needle_handover ([surgical2024handover]): the instrument-arm model, the
subtask tests, terminations, reward terms, curriculum and the task protocol.

One jitted, vmapped step of ``needle_lift`` (the test config ``LIFT``: the dense reward set
switched to the sparse one at env step ``SWITCH_AT``, so that one compiled step shows both
sets and the switch) serves every rollout, NUM_ENVS environments stepped NUM_STEPS times
from Python:

- ``EXPERT_ENVS``: the scripted expert (approach, descend, close, lift and hold);
- ``DROP_ENV``: the expert, then from ``DROP_AT`` the grip opened while the needle is up;
- ``STILL_ENV``: the arm held still, the gripper open: the needle stays on the table;
- ``SWEEP_ENV``: full-scale motions and turns of the arm (the RCM check).

The handover task gets one jitted reset and step of its own (structure and sizes).
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_dex import domain, tasks, wrappers
from mjx_dex.config import ConfigError
from mjx_dex.tasks import needle as nd
from kinematics_checks import assert_jacobian_is_mujocos

NUM_STEPS = 150
EXPERT_ENVS = (0, 1, 2)
DROP_ENV, STILL_ENV, SWEEP_ENV = 3, 4, 5
NUM_ENVS = 6
DROP_AT = 110
SWITCH_AT = 130
"""The first sparse env step: after the drop (DROP_AT..DROP_AT+10), so its test sees the dense set."""
LIFT = dict(success_hold_steps=60, action_rate_start_step=30, reward_set="dense_then_sparse", sparse_from_step=SWITCH_AT)


@pytest.fixture(scope="module")
def task():
    return tasks.make("needle_lift", **LIFT)


@pytest.fixture(scope="module")
def compiled(task):
    return jax.jit(jax.vmap(task.reset)), jax.jit(jax.vmap(task.step))


@pytest.fixture(scope="module")
def run(task, compiled):
    reset, step = compiled
    expert = jax.jit(jax.vmap(task.expert_action))
    keys = jax.random.split(jax.random.PRNGKey(0), NUM_ENVS)
    first = reset(keys)
    rng = np.random.default_rng(0)
    sweep = np.clip(rng.normal(size=(NUM_STEPS, 7)) * 1.5, -1, 1).astype(np.float32)
    sweep[:, :3] = np.sign(np.sin(np.arange(NUM_STEPS)[:, None] / 12.0 + np.arange(3)))  # back and forth
    state, records = first, []
    for t in range(NUM_STEPS):
        action = np.array(expert(state, keys))
        if t >= DROP_AT:
            action[DROP_ENV, 6] = -1.0
        action[STILL_ENV] = [0, 0, 0, 0, 0, 0, -1]
        action[SWEEP_ENV] = sweep[t]
        state = step(state, jnp.asarray(action))
        data = state.pipeline_state
        records.append(jax.device_get({
            "action": action, "obs": state.obs, "reward": state.reward, "done": state.done, "metrics": state.metrics,
            "rewards": state.info["rewards"], "qpos": data.qpos, "site_xpos": data.site_xpos, "xpos": data.xpos,
            "xmat": data.xmat,
        }))  # fmt: skip
    records = jax.tree.map(lambda *xs: np.stack(xs), *records)
    return {"keys": keys, "first": first, "last": state, "records": records}


# -- the model ----------------------------------------------------------------------


def test_the_model_has_the_documented_numbers(task):
    model = task.mj_model
    assert (model.nq, model.nv, model.nu, model.npair, model.neq) == (15, 14, 7, 30, 1)
    assert model.opt.timestep == task.config.sim_dt_s == 0.004 and task.config.n_substeps == 5
    assert np.isclose(task.config.ctrl_dt_s, 0.02)
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and model.opt.iterations == 10
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)  # explicit pairs only
    assert getattr(mjx.make_data(task.mjx_model), "_impl").contact.dist.shape == (48,)
    np.testing.assert_allclose(model.body_mass[model.body("needle").id], 0.003)
    np.testing.assert_allclose(model.jnt_range[:3], [[-1.588, 1.588], [-0.925, 0.925], [0.0, 0.24]])
    handover = tasks.make("needle_handover").mj_model
    assert (handover.nq, handover.nu, handover.npair) == (23, 14, 63)


def test_the_rcm_is_fixed_by_construction(task):
    """For random joint values the shaft axis passes through the RCM point (MuJoCo C, float64)."""
    model, data = task.mj_model, mujoco.MjData(task.mj_model)
    rcm = model.site("psm1_rcm").id
    low, high = model.jnt_range[:6].T
    for q in np.random.default_rng(0).uniform(low, high, size=(20, 6)):
        data.qpos[:6] = q
        mujoco.mj_forward(model, data)
        shaft = model.body("psm1_roll_link").id
        point, axis = data.xpos[shaft], data.xmat[shaft].reshape(3, 3)[:, 2]
        offset = data.site_xpos[rcm] - point
        assert np.linalg.norm(offset - (offset @ axis) * axis) < 1e-9
        np.testing.assert_allclose(np.linalg.norm(offset), q[2], atol=1e-9)  # the insertion is the distance to the RCM


def test_the_rcm_stays_fixed_while_the_arm_moves(task, run):
    """In the rollouts (the sweeping arm included) the shaft line stays within 1 mm of the RCM."""
    records, model = run["records"], task.mj_model
    rcm = run["first"].pipeline_state.site_xpos[:, model.site("psm1_rcm").id]
    shaft = model.body("psm1_roll_link").id
    point, axis = records["xpos"][:, :, shaft], records["xmat"][:, :, shaft, :, 2]
    offset = rcm[None] - point
    distance = np.linalg.norm(offset - np.sum(offset * axis, -1, keepdims=True) * axis, axis=-1)
    assert distance.max() < 1e-3
    moved = np.linalg.norm(records["site_xpos"][:, SWEEP_ENV, model.site("psm1_ee").id] - records["site_xpos"][0, SWEEP_ENV, model.site("psm1_ee").id], axis=-1)
    assert moved.max() > 0.03  # the arm did move


def test_the_jacobian_is_mujocos(task):
    assert_jacobian_is_mujocos(task, lambda data: task.ee_jacobian(data, 0), "psm1_ee", 6, seed=1)


# -- grasp, lift, success, drop, failure --------------------------------------------


def test_the_scripted_grasp_touches_with_both_jaws_then_passes_grasp_and_lift(task, run):
    records, cfg = run["records"], task.config
    privileged = records["obs"]["privileged_state"]
    jaws = privileged[..., nd.privileged_slices(1)["arm1_jaw_contacts"]]
    for env in EXPERT_ENVS + (DROP_ENV,):
        metrics = {k: v[:, env] for k, v in records["metrics"].items()}
        approach_t = np.argmax(metrics["now/approach"] > 0)
        grasp_t = np.argmax(metrics["now/grasp"] > 0)
        assert metrics["now/approach"].any() and metrics["now/grasp"].any()
        assert approach_t <= grasp_t
        np.testing.assert_array_equal(jaws[grasp_t, env], 1.0)  # contact on both jaws
        assert metrics["position_error_m"][grasp_t] < cfg.grasp_distance_m and metrics["orientation_error_rad"][grasp_t] < cfg.grasp_angle_rad
        lift_t = np.argmax(metrics["lift"] > 0)
        assert metrics["lift"][-1] == 1.0 and lift_t > grasp_t
        # the lift test: held at least lift_hold_steps at >= 6 cm before it passes
        assert np.all(metrics["needle_height_m"][lift_t - cfg.lift_hold_steps + 1: lift_t + 1] >= cfg.lift_height_m)
        assert np.all(metrics["now/holding"][lift_t - cfg.lift_hold_steps + 1: lift_t + 1] == 1.0)
        np.testing.assert_array_equal(metrics["approach"][approach_t:], 1.0)  # "ever reached" flags stay
        np.testing.assert_array_equal(metrics["grasp"][grasp_t:], 1.0)


def test_holding_above_the_success_height_ends_the_episode_with_success(task, run):
    records, cfg = run["records"], task.config
    for env in EXPERT_ENVS:
        metrics = {k: v[:, env] for k, v in records["metrics"].items()}
        done_t = np.argmax(records["done"][:, env] > 0)
        assert records["done"][:, env].any() and metrics["success"][done_t] == 1.0 and metrics["failure"][done_t] == 0.0
        window = slice(done_t - cfg.success_hold_steps + 1, done_t + 1)
        assert np.all(metrics["needle_height_m"][window] > cfg.success_height_m)
        assert not records["done"][:done_t, env].any()
    assert not records["done"][:, [STILL_ENV, SWEEP_ENV]].any()


def test_opening_the_jaws_drops_the_needle_back_to_the_table(task, run):
    records = run["records"]
    metrics = {k: v[:, DROP_ENV] for k, v in records["metrics"].items()}
    assert metrics["needle_height_m"][DROP_AT - 1] > 0.08 and metrics["now/holding"][DROP_AT - 1] == 1.0
    assert metrics["needle_height_m"][-1] < 0.005 and metrics["now/holding"][-1] == 0.0
    dropped = np.flatnonzero(metrics["dropped"])
    assert len(dropped) == 1 and DROP_AT <= dropped[0] < DROP_AT + 10
    np.testing.assert_array_equal(records["rewards"]["drop"][:, DROP_ENV], metrics["dropped"])
    assert records["reward"][dropped[0], DROP_ENV] < records["reward"][dropped[0] - 1, DROP_ENV] - 5.0
    assert not metrics["success"].any()


def test_a_needle_below_the_table_ends_the_episode_with_failure(task, compiled, run):
    """A constructed state: the needle 6 cm below the table top (it fell off)."""
    _, step = compiled
    state = jax.tree.map(lambda x: x, run["first"])
    qpos = np.array(state.pipeline_state.qpos)
    qpos[:, 10] = -0.06
    state = state.replace(pipeline_state=state.pipeline_state.replace(qpos=jnp.asarray(qpos)))
    stepped = jax.device_get(step(state, jnp.zeros((NUM_ENVS, 7))))
    np.testing.assert_array_equal(stepped.done, 1.0)
    np.testing.assert_array_equal(stepped.metrics["failure"], 1.0)
    np.testing.assert_array_equal(stepped.metrics["success"], 0.0)
    assert np.all(stepped.metrics["needle_height_m"] < task.config.failure_height_m)


def test_the_untouched_needle_rests_on_the_table(run):
    """It stays put (within 0.2 mm, 0.01 rad). The resting contact settles without overshoot, so
    the needle never lifts off and falls back (the dips that once depended on the CPU's
    instruction set; the scene's header says why)."""
    records = run["records"]
    np.testing.assert_allclose(records["metrics"]["needle_height_m"][:, STILL_ENV], 0.0008, atol=2e-4)
    needle = records["qpos"][:, STILL_ENV, 8:]
    start = np.asarray(run["first"].pipeline_state.qpos[STILL_ENV, 8:])
    assert np.abs(needle[:, :3] - start[:3]).max() < 2e-4
    assert np.abs(np.abs(needle[:, 3:] @ start[3:]) - 1.0).max() < 1e-4  # |q . q0| ~ 1: turned < 0.01 rad


# -- rewards: pure functions against hand-computed values -----------------------------


def _measures(**changes):
    m = {
        "ee_to_grasp_m": jnp.float32(0.01), "height_m": jnp.float32(0.07), "holding": jnp.float32(1.0),
        "dropped": jnp.float32(0.0), "ee_x_axis": jnp.array([0.0, 0.6, 0.8]), "needle_z_axis": jnp.array([0.0, 0.0, 1.0]),
        "needle_angular_velocity": jnp.array([0.3, 0.0, 0.4]), "arm_qvel": jnp.array([1.0, 2.0, 0.0, 0.0, 0.0, 2.0]),
        "grasp": jnp.float32(1.0), "both_jaws": jnp.float32(1.0), "tip_distance_m": jnp.float32(0.02),
        "tail_distance_m": jnp.float32(0.01), "action": jnp.array([0.5, 0, 0, 0, 0, 0, 1.0]),
        "last_action": jnp.array([0.0, 0, 0, 0, 0, 0, -1.0]), "env_steps": jnp.float32(100.0),
        "grip_command": jnp.float32(1.0), "last_grip_command": jnp.float32(0.0), "lifted": jnp.float32(1.0),
        "grasp_steps": jnp.float32(10.0), "receiver_distance_m": jnp.float32(0.05),
        "orientation_error_rad": jnp.float32(0.3),
    }  # fmt: skip
    return {**m, **changes}


def test_dense_terms_match_hand_computed_values():
    cfg = nd.NeedleConfig(action_rate_start_step=50)
    terms = jax.device_get(nd.dense_reward_terms(_measures(), cfg))
    expected = {
        "approach": 1 - np.tanh(0.01 / 0.02), "lift": 1 / (1 + np.exp(-100 * 0.01)), "hold": 1.0, "drop": 0.0,
        "align": 0.8, "angular_stability": np.exp(-0.5), "joint_velocity": -9.0, "grasp_success": 1.0, "tip_grip": 1.0,
        "action_rate": -(0.25 + 4.0), "gripper_toggle": -1.0,
    }  # fmt: skip
    assert tuple(nd.dense_reward_terms(_measures(), cfg)) == nd.DENSE_TERMS
    for name, value in expected.items():
        np.testing.assert_allclose(terms[name], value, rtol=1e-5, err_msg=name)
        assert terms[name].dtype == np.float32
    # the tip-based bonus: gripping nearer the tip than the tail pays nothing
    assert nd.dense_reward_terms(_measures(tip_distance_m=jnp.float32(0.005)), cfg)["tip_grip"] == 0.0
    # the composite is the weighted sum
    weights = cfg.reward_weights
    assert set(weights) == set(nd.DENSE_TERMS) and weights["drop"] == cfg.reward_scales.drop


def test_the_optional_readings_of_align_and_lift_by_hand():
    """Issue 43: phi_5 as the cosine of the orientation error the grasp test checks, phi_2 as
    the authors' code's ramp clip((h - 0.02) / 0.05, 0, 1)."""
    cfg = nd.NeedleConfig(align_reading="grasp_frame", lift_shape="ramp")
    terms = nd.dense_reward_terms(_measures(), cfg)
    np.testing.assert_allclose(terms["align"], np.cos(0.3), rtol=1e-6)  # not the axis cosine 0.8
    np.testing.assert_allclose(terms["lift"], (0.07 - 0.02) / 0.05, rtol=1e-5)  # 1.0 at 7 cm
    for height, expected in ((0.0008, 0.0), (0.03, 0.2), (0.2, 1.0)):
        np.testing.assert_allclose(nd.dense_reward_terms(_measures(height_m=jnp.float32(height)), cfg)["lift"], expected, atol=1e-6)
    with pytest.raises(ConfigError, match="align_reading"):
        nd.NeedleConfig(align_reading="roll")
    with pytest.raises(ConfigError, match="lift_shape"):
        nd.NeedleConfig(lift_shape="step")


def test_the_grasp_frame_observation_holds_the_orientation_error_the_grasp_test_checks():
    task = tasks.make("needle_lift", grasp_frame_observation=True)
    assert task.observation_size == {"state": (17,), "privileged_state": (17 + 3 + 4 + 8 + 8 + 2 + 1 + 2,)}
    state = jax.jit(jax.vmap(task.reset))(jax.random.split(jax.random.PRNGKey(5), 4))
    rotation = np.asarray(state.obs["state"][:, 14:17])
    errors = np.asarray(jax.vmap(lambda d: task.orientation_error(d, 0))(state.pipeline_state))
    # orientation_error is arccos((trace - 1) / 2) in float32: 2e-5 rad off near 0.02 rad, where the vector's atan2 is not
    np.testing.assert_allclose(np.linalg.norm(rotation, axis=-1), errors, rtol=1e-4, atol=5e-5)
    assert np.all(errors > 0.0) and len(set(np.round(errors, 4))) == 4  # the reset's yaw noise turns the grasp frame
    np.testing.assert_array_equal(state.obs["privileged_state"][:, :17], state.obs["state"])


def test_sparse_terms_match_hand_computed_values():
    cfg = nd.NeedleConfig(reward_set="sparse", action_rate_start_step=50, grasp_time_steps=40)
    terms = jax.device_get(nd.sparse_reward_terms(_measures(), cfg))
    assert tuple(nd.sparse_reward_terms(_measures(), cfg)) == nd.SPARSE_TERMS and cfg.reward_terms == nd.SPARSE_TERMS
    np.testing.assert_allclose(terms["lift_hold"], 1.0)
    np.testing.assert_allclose(terms["grasp_time"], 10 / 40)
    np.testing.assert_allclose(terms["stability"], np.exp(-0.5), rtol=1e-6)
    np.testing.assert_allclose(terms["pass_target"], -0.05)
    np.testing.assert_allclose(terms["action_rate"], -4.25)
    capped = nd.sparse_reward_terms(_measures(grasp_steps=jnp.float32(90.0), holding=jnp.float32(0.0)), cfg)
    assert capped["grasp_time"] == 1.0 and capped["stability"] == 0.0  # min(t/T, 1); stability only while held


def test_the_action_rate_penalty_starts_at_the_curriculum_step():
    cfg = nd.NeedleConfig(action_rate_start_step=1000)
    before = nd.dense_reward_terms(_measures(env_steps=jnp.float32(999.0)), cfg)["action_rate"]
    after = nd.dense_reward_terms(_measures(env_steps=jnp.float32(1000.0)), cfg)["action_rate"]
    assert before == 0.0 and after == pytest.approx(-4.25)


def test_the_curriculum_clock_counts_env_steps_and_switches_the_penalty_on(task, run):
    """In the rollout (action_rate_start_step 30): zero before step 30, the penalty after."""
    records = run["records"]
    np.testing.assert_array_equal(records["metrics"]["env_steps"][:, SWEEP_ENV], np.arange(1, NUM_STEPS + 1))
    penalty = records["rewards"]["action_rate"][:, SWEEP_ENV]
    np.testing.assert_array_equal(penalty[:29], 0.0)
    previous = np.concatenate([np.zeros((1, 7)), records["action"][:-1, SWEEP_ENV]])
    expected = -np.sum((np.clip(records["action"][:, SWEEP_ENV], -1, 1) - np.clip(previous, -1, 1)) ** 2, -1)
    np.testing.assert_allclose(penalty[29:], expected[29:], rtol=1e-5)
    assert penalty[29:].min() < -1.0


def test_the_curriculum_clock_survives_auto_resets(task):
    """AutoReset keeps the step's metrics, so the clock runs on through episode ends (eval_shape
    for the structure; the counting is the task's, checked on a state whose clock was set)."""
    env = wrappers.wrap_for_training(task, episode_length=3)
    shapes = jax.eval_shape(env.reset, jax.random.split(jax.random.PRNGKey(0), 2))
    assert "env_steps" in shapes.metrics
    state = task.reset(jax.random.PRNGKey(0))
    assert float(task.with_env_steps(state, 12345).metrics["env_steps"]) == 12345.0


def test_rewards_are_logged_per_term(task, run):
    records = run["records"]
    assert set(records["rewards"]) == set(nd.DENSE_THEN_SPARSE_TERMS)
    for name in nd.DENSE_THEN_SPARSE_TERMS:
        np.testing.assert_array_equal(records["metrics"][f"reward/{name}"], records["rewards"][name])


def test_the_switch_run_pays_the_dense_set_below_its_step_and_the_sparse_set_from_it(task, run):
    """On the compiled step (LIFT: sparse_from_step = SWITCH_AT): every step below SWITCH_AT pays
    the dense set's terms and reward, every step from it the sparse set's, each term of the
    inactive set exactly 0; the sparse terms are their formulas of the rollout's state."""
    records, cfg, weights = run["records"], task.config, task.config.reward_weights
    rewards, metrics = records["rewards"], records["metrics"]
    sparse_on = metrics["env_steps"] >= SWITCH_AT
    np.testing.assert_array_equal(np.argmax(sparse_on, axis=0), SWITCH_AT - 1)  # env step t + 1 at index t
    for names, off in ((nd.DENSE_TERMS, sparse_on), (nd.SPARSE_TERMS, ~sparse_on)):
        for name in set(names) - {"action_rate"}:  # in both sets
            np.testing.assert_array_equal(rewards[name][off], 0.0, err_msg=name)
    assert np.all(rewards["pass_target"][sparse_on] < 0)
    for names, on in ((nd.DENSE_TERMS, ~sparse_on), (nd.SPARSE_TERMS, sparse_on)):
        composite = sum(weights[k] * rewards[k] for k in names)
        np.testing.assert_allclose(records["reward"][on], composite[on], rtol=1e-6, atol=1e-6)
    needle = records["xpos"][:, :, task.mj_model.body("needle").id]
    receiver_distance_m = np.linalg.norm(needle - cfg.receiver_point_m, axis=-1)
    np.testing.assert_allclose(rewards["pass_target"][sparse_on], -receiver_distance_m[sparse_on], rtol=1e-5)
    np.testing.assert_array_equal(rewards["lift_hold"][sparse_on], (metrics["lift_steps"] >= cfg.lift_hold_steps)[sparse_on])
    assert rewards["lift_hold"][sparse_on].any()  # the expert holds the needle up across the switch
    approach = 1 - np.tanh(metrics["position_error_m"] / cfg.approach_sigma_m)
    np.testing.assert_allclose(rewards["approach"][~sparse_on], approach[~sparse_on], rtol=1e-5, atol=1e-6)


def test_the_switch_selects_each_set_exactly_by_the_clock():
    """The holder's terms and reward at env step k - 1 are the dense set's, at k and after the sparse set's, bit for bit."""
    switch = nd.NeedleConfig(reward_set="dense_then_sparse", sparse_from_step=100, action_rate_start_step=50)
    dense, sparse = nd.NeedleConfig(action_rate_start_step=50), nd.NeedleConfig(reward_set="sparse", action_rate_start_step=50)
    assert switch.reward_terms == nd.DENSE_THEN_SPARSE_TERMS and len(set(nd.DENSE_THEN_SPARSE_TERMS)) == 15
    for env_steps, alone in ((99.0, dense), (100.0, sparse), (101.0, sparse)):
        m = _measures(env_steps=jnp.float32(env_steps))
        terms, reward = nd.holder_rewards(m, switch)
        alone_terms, alone_reward = nd.holder_rewards(m, alone)
        assert tuple(terms) == nd.DENSE_THEN_SPARSE_TERMS and float(reward) == float(alone_reward), env_steps
        for name in nd.DENSE_THEN_SPARSE_TERMS:
            assert float(terms[name]) == float(alone_terms.get(name, 0.0)), (env_steps, name)
    m = _measures(env_steps=jnp.float32(99.0))
    assert float(nd.holder_rewards(m, dense)[1]) != float(nd.holder_rewards(m, sparse)[1])  # so the selection shows


def test_the_rate_switch_selects_each_set_by_the_curriculum_flag_alone():
    """sparse_switch="rate": the dense set's terms and reward while metrics["curriculum/switched"]
    is 0, the sparse set's once it is 1, whatever the clock says."""
    rate = domain.WrapperConfig(switch_metric="lift")
    switch = nd.NeedleConfig(reward_set="dense_then_sparse", sparse_switch="rate", sparse_from_step=100, wrappers=rate)
    dense, sparse = nd.NeedleConfig(), nd.NeedleConfig(reward_set="sparse")
    for env_steps, switched, alone in ((5000.0, 0.0, dense), (1.0, 1.0, sparse), (5000.0, 1.0, sparse)):
        m = _measures(env_steps=jnp.float32(env_steps), curriculum_switched=jnp.float32(switched))
        terms, reward = nd.holder_rewards(m, switch)
        alone_terms, alone_reward = nd.holder_rewards(m, alone)
        assert float(reward) == float(alone_reward), (env_steps, switched)
        for name in nd.DENSE_THEN_SPARSE_TERMS:
            assert float(terms[name]) == float(alone_terms.get(name, 0.0)), (env_steps, switched, name)
    with pytest.raises(ConfigError, match="sparse_switch"):
        nd.NeedleConfig(reward_set="dense_then_sparse", sparse_switch="rate")
    with pytest.raises(ConfigError, match="sparse_switch"):
        nd.NeedleConfig(sparse_switch="lift")


# -- the protocol -----------------------------------------------------------------------


def test_observations_have_the_documented_sizes(task, run):
    records = run["records"]
    assert task.observation_size == {"state": (14,), "privileged_state": (42,)} and task.action_size == 7
    assert records["obs"]["state"].shape == (NUM_STEPS, NUM_ENVS, 14) and records["obs"]["state"].dtype == np.float32
    assert np.all(np.isfinite(records["obs"]["privileged_state"]))
    state = records["obs"]["state"]
    np.testing.assert_allclose(state[..., nd.STATE_SLICES["needle_height"]][..., 0], records["metrics"]["needle_height_m"], atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(state[..., nd.STATE_SLICES["grasp_minus_ee"]], axis=-1), records["metrics"]["position_error_m"], rtol=1e-4, atol=1e-7)
    np.testing.assert_array_equal(records["obs"]["privileged_state"][..., :14], state)
    cosine = state[..., nd.STATE_SLICES["alignment_cosine"]]
    assert np.all(np.abs(cosine) <= 1.0 + 1e-6)
    # at the grasp the gripper's x axis is the needle's z axis
    grasp_t = np.argmax(records["metrics"]["now/grasp"][:, 0] > 0)
    assert cosine[grasp_t, 0, 0] > np.cos(task.config.grasp_angle_rad)


def test_reset_and_step_states_have_identical_structure_and_avals(compiled, run):
    reset, _ = compiled
    first, last = reset(run["keys"]), run["last"]
    assert jax.tree.structure(first) == jax.tree.structure(last)
    for before, after in zip(jax.tree.leaves(first), jax.tree.leaves(last)):
        assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)


def test_same_key_same_reset_and_steps(compiled, run):
    reset, step = compiled
    again = reset(run["keys"])
    jax.tree.map(np.testing.assert_array_equal, jax.device_get(again.obs), jax.device_get(run["first"].obs))
    state = again
    for t in range(3):
        state = step(state, jnp.asarray(run["records"]["action"][t]))
        np.testing.assert_array_equal(jax.device_get(state.obs["privileged_state"]), run["records"]["obs"]["privileged_state"][t])
        np.testing.assert_array_equal(jax.device_get(state.reward), run["records"]["reward"][t])


def test_resets_perturb_the_needle_within_the_documented_noise(task, run):
    cfg = task.config
    qpos = np.asarray(run["first"].pipeline_state.qpos)
    nominal = task.mj_model.qpos0[8:11]
    assert np.all(np.abs(qpos[:, 8:10] - nominal[:2]) <= cfg.needle_position_noise_m + 1e-6)
    np.testing.assert_allclose(qpos[:, 10], nominal[2])
    yaw = 2 * np.arctan2(qpos[:, 14], qpos[:, 11])
    assert np.all(np.abs(yaw) <= cfg.needle_yaw_noise_rad + 1e-5) and np.ptp(yaw) > 0.1
    np.testing.assert_allclose(qpos[:, :6], np.broadcast_to(nd.HOME_QPOS_RAD[0], (NUM_ENVS, 6)), atol=1e-6)


def test_a_wrong_action_shape_is_refused(task):
    state = task.reset(jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match=r"action of shape \(7,\)"):
        jax.eval_shape(task.step, state, jnp.zeros(6))
    with pytest.raises(ValueError, match=r"action of shape \(14,\)"):
        handover = tasks.make("needle_handover")
        jax.eval_shape(handover.step, jax.eval_shape(handover.reset, jax.random.PRNGKey(0)), jnp.zeros(7))


def test_the_config_refuses_bad_values():
    with pytest.raises(ConfigError, match="failure_height_m"):
        tasks.make("needle_lift", failure_height_m=0.01)
    with pytest.raises(ConfigError, match="reward_scales.drop"):
        nd.RewardScales(drop=1.0)
    with pytest.raises(ConfigError, match="reward_scales.hold"):
        nd.RewardScales(hold=-1.0)
    with pytest.raises(ConfigError, match="success_hold_steps"):
        tasks.make("needle_lift", success_hold_steps=0)
    with pytest.raises(ConfigError, match="ctrl_dt_s"):
        tasks.make("needle_lift", ctrl_dt_s=0.021)
    for bad in (0, -5, 2.5):
        with pytest.raises(ConfigError, match="sparse_from_step"):
            tasks.make("needle_lift", reward_set="dense_then_sparse", sparse_from_step=bad)
    with pytest.raises(ConfigError, match="reward_set"):
        nd.NeedleConfig(reward_set="sparse_then_dense")
    with pytest.raises(ConfigError, match="fixes"):
        tasks.make("needle_lift", task="handover")
    assert tasks.default_config("needle_handover").task == "handover"


# -- the handover -----------------------------------------------------------------------


def test_handover_phases_and_staged_terms():
    def phase(arm1_holding, arm1_touching, arm2_holding, height_m=0.07):
        return int(nd.handover_phase(jnp.bool_(arm1_holding), jnp.bool_(arm1_touching), jnp.bool_(arm2_holding), jnp.float32(height_m), 0.06))

    assert phase(False, False, False) == 0
    assert phase(True, True, False) == 1
    assert phase(True, True, True) == 2
    assert phase(False, False, True) == 3
    assert phase(True, True, False, height_m=0.01) == 0  # held, not yet presented
    cfg = nd.NeedleConfig(task="handover")
    h = {"phase": jnp.int32(3), "receiver_ee_to_grasp_m": jnp.float32(0.002), "receiver_grasp": jnp.float32(1.0),
         "target_distance_m": jnp.float32(0.01), "success": jnp.float32(0.0)}  # fmt: skip
    terms = jax.device_get(nd.handover_reward_terms(h, cfg))
    np.testing.assert_allclose(terms["receive_approach"], 1 - np.tanh(0.1), rtol=1e-6)
    np.testing.assert_allclose(terms["target"], 1 - np.tanh(0.5), rtol=1e-6)
    assert terms["release"] == 1.0 and terms["receive_grasp"] == 1.0
    early = jax.device_get(nd.handover_reward_terms({**h, "phase": jnp.int32(0)}, cfg))
    assert all(early[k] == 0.0 for k in ("receive_approach", "receive_grasp", "release", "target"))
    assert cfg.reward_terms == nd.DENSE_TERMS + nd.HANDOVER_TERMS


def test_the_handover_task_steps_with_two_arms():
    task = tasks.make("needle_handover")
    assert task.observation_size == {"state": (29,), "privileged_state": (77,)} and task.action_size == 14
    keys = jax.random.split(jax.random.PRNGKey(3), 2)
    reset, step = jax.jit(jax.vmap(task.reset)), jax.jit(jax.vmap(task.step))
    first = reset(keys)
    state = first
    for _ in range(3):
        state = step(state, jnp.zeros((2, 14)).at[:, 6].set(-1.0).at[:, 13].set(-1.0))
    assert jax.tree.structure(first) == jax.tree.structure(state)
    for before, after in zip(jax.tree.leaves(first), jax.tree.leaves(state)):
        assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)
    state = jax.device_get(state)
    assert np.all(np.isfinite(state.obs["privileged_state"])) and state.obs["state"].shape == (2, 29)
    np.testing.assert_array_equal(state.metrics["phase"], 0.0)
    np.testing.assert_array_equal(state.obs["state"][:, 28], 0.0)
    assert set(state.info["rewards"]) == set(nd.DENSE_TERMS + nd.HANDOVER_TERMS)
    assert np.all(np.abs(state.metrics["needle_height_m"] - 0.0008) < 3e-4)  # untouched, on the table
