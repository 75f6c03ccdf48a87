"""kinesthetic_rotate (ahn2025kinesthetic): object sets, the action filter, per-env objects under vmap.

One compiled 100-step rollout of 8 environments serves every behavioural check.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import math as qmath
from mjx_dex import tasks
from mjx_dex.config import ConfigError
from mjx_dex.tasks.kinesthetic_rotate import COM_AXIAL_M, COM_RADIAL_M, KINESTHETIC_SIZE, OBJECT_SETS, PROPRIO_SIZE

NUM_ENVS, NUM_STEPS = 8, 100
# env 5 and env 6: the same 100 g object, key and actions; only the CoM differs (15 mm along x)
MASSES_KG = np.array([0.05, 0.08, 0.10, 0.15, 0.30, 0.10, 0.10, 0.10], np.float32)
COMS_M = np.array(
    [[0, 0, 0], [0.0075, 0, -0.0125], [0, -0.0075, 0.0125], [0.015, 0, 0.025],
     [-0.015, 0, -0.025], [0, 0, 0], [0.015, 0, 0], [0, 0.015, 0.025]], np.float32,
)  # fmt: skip
SAME_KEY_ENVS = (5, 6)


def test_object_sets_have_the_seed_sizes_and_masses():
    assert len(OBJECT_SETS["train"]) == 9 and len(OBJECT_SETS["unseen_mass"]) == 6 and len(OBJECT_SETS["unseen_com"]) == 12
    assert sorted({m for m, _ in OBJECT_SETS["train"]}) == [0.05, 0.10, 0.15]
    assert sorted({m for m, _ in OBJECT_SETS["unseen_mass"]}) == [0.08, 0.30]
    assert {m for m, _ in OBJECT_SETS["unseen_com"]} == {0.10}
    unseen_coms = np.array([c for _, c in OBJECT_SETS["unseen_com"]])
    for axis in (0, 1):  # from [-r, 0, -d] to [r, 0, d] and from [0, -r, -d] to [0, r, d]
        line = unseen_coms[np.abs(unseen_coms[:, axis]) > 0]
        assert len(line) == 6 and np.all(line[:, 1 - axis] == 0)
        np.testing.assert_allclose(line[[0, -1]], [[-COM_RADIAL_M if i == axis else 0 for i in range(2)] + [-COM_AXIAL_M],
                                                    [COM_RADIAL_M if i == axis else 0 for i in range(2)] + [COM_AXIAL_M]])  # fmt: skip
    train_coms = {c for _, c in OBJECT_SETS["train"]}
    assert train_coms == {c for _, c in OBJECT_SETS["unseen_mass"]} and not train_coms & {c for _, c in OBJECT_SETS["unseen_com"]}


def test_config_refuses_bad_values():
    with pytest.raises(ConfigError, match="object_set"):
        tasks.default_config("kinesthetic_rotate", object_set="heavy")
    with pytest.raises(ConfigError, match="observation"):
        tasks.default_config("kinesthetic_rotate", observation="proprio_kin_pca")
    with pytest.raises(ConfigError, match="ema_eta"):
        tasks.default_config("kinesthetic_rotate", ema_eta=0.0)


def test_observation_sizes_follow_table_i():
    assert tasks.make("kinesthetic_rotate", observation="proprio").observation_size["state"] == (PROPRIO_SIZE,)
    assert PROPRIO_SIZE == 75 and KINESTHETIC_SIZE == 36
    assert tasks.make("kinesthetic_rotate").observation_size == {"state": (111,), "privileged_state": (137,)}


def test_exponential_moving_average_matches_numpy():
    rng = np.random.default_rng(0)
    actions, eta = rng.uniform(-1, 1, size=(50, 16)).astype(np.float32), 0.035
    expected, filtered = [], np.zeros(16)
    for a in actions:
        filtered = eta * a + (1 - eta) * filtered
        expected.append(filtered)
    _, ours = jax.lax.scan(lambda f, a: (qmath.exponential_moving_average(f, a, eta),) * 2, jnp.zeros(16), actions)
    np.testing.assert_allclose(ours, expected, rtol=1e-5, atol=1e-6)


@pytest.fixture(scope="module")
def task():
    return tasks.make("kinesthetic_rotate")


@pytest.fixture(scope="module")
def rollout(task):
    def one_env(key, mass_kg, com_m, actions):
        env = task.with_objects(mass_kg[None], com_m[None])

        def step(state, action):
            state = env.step(state, action)
            record = {k: state.info[k] for k in ("filtered_action", "target", "kinesthetic")}
            return state, {**record, "obs": state.obs, "reward": state.reward, "rewards": state.info["rewards"],
                           "mass_kg": state.info["object"]["mass_kg"]}  # fmt: skip

        first = env.reset(key)
        _, records = jax.lax.scan(step, first, actions)
        return first.info["target"], records

    keys = jax.random.split(jax.random.PRNGKey(7), NUM_ENVS)
    keys = keys.at[SAME_KEY_ENVS[1]].set(keys[SAME_KEY_ENVS[0]])
    actions = np.random.default_rng(1).uniform(-1, 1, size=(NUM_ENVS, NUM_STEPS, 16)).astype(np.float32)
    actions[SAME_KEY_ENVS[1]] = actions[SAME_KEY_ENVS[0]]
    run = jax.jit(jax.vmap(one_env))
    first = jax.device_get(run(keys, jnp.asarray(MASSES_KG), jnp.asarray(COMS_M), jnp.asarray(actions)))
    second = jax.device_get(run(keys, jnp.asarray(MASSES_KG), jnp.asarray(COMS_M), jnp.asarray(actions)))
    return first, second, actions


def test_vmapped_rollout_with_per_env_objects_is_finite_and_deterministic(rollout):
    (initial_target, records), second, _ = rollout
    assert records["obs"]["state"].shape == (NUM_ENVS, NUM_STEPS, 111)
    for leaf in jax.tree.leaves(records):
        assert np.all(np.isfinite(leaf))
    jax.tree.map(np.testing.assert_array_equal, (initial_target, records), second)
    np.testing.assert_allclose(records["mass_kg"][:, 0], MASSES_KG)


def test_action_filter_and_relative_targets_match_a_numpy_reference(rollout, task):
    (initial_target, records), _, actions = rollout
    eta, scale = task.config.ema_eta, task.config.action_scale_rad
    low, high = np.asarray(task._joint_low), np.asarray(task._joint_high)
    filtered, target = np.zeros((NUM_ENVS, 16)), initial_target
    for t in range(NUM_STEPS):
        filtered = eta * actions[:, t] + (1 - eta) * filtered
        target = np.clip(target + scale * filtered, low, high)
        np.testing.assert_allclose(records["filtered_action"][:, t], filtered, rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(records["target"][:, t], target, rtol=1e-4, atol=1e-5)
    # the observation's previous-target block is the target just applied
    np.testing.assert_allclose(records["obs"]["state"][:, :, PROPRIO_SIZE - 16 : PROPRIO_SIZE], records["target"], atol=1e-6)


def test_reward_is_the_weighted_sum_of_its_six_terms(rollout, task):
    (_, records), _, _ = rollout
    cfg = task.config
    weights = {"rotation": cfg.rotation_weight, "fall": cfg.fall_weight, "table_contact": cfg.table_contact_weight,
               "velocity": cfg.velocity_weight, "distance": cfg.distance_weight, "goal": cfg.goal_weight}  # fmt: skip
    assert set(records["rewards"]) == set(weights)
    expected = sum(w * records["rewards"][k] for k, w in weights.items())
    np.testing.assert_allclose(records["reward"], expected, rtol=1e-5, atol=1e-5)
    assert np.all(records["rewards"]["rotation"] > 0) and np.all((0 <= records["rewards"]["distance"]) & (records["rewards"]["distance"] <= 1))


def test_the_com_offset_changes_the_force_torque_readings(rollout):
    (_, records), _, _ = rollout
    centred, offset = (records["kinesthetic"][i] for i in SAME_KEY_ENVS)
    # the same start, actions and mass: only the CoM differs, and the base sensors feel it
    assert np.max(np.abs(centred - offset)) > 0.05
    # the stacked differences of the observation are o_t - o_{t-1}, clipped to +-1.5
    kinesthetic_obs = records["obs"]["state"][..., PROPRIO_SIZE:]
    np.testing.assert_allclose(kinesthetic_obs[:, 1:, :12], np.clip(np.diff(records["kinesthetic"], axis=1), -1.5, 1.5), atol=1e-5)
    np.testing.assert_allclose(kinesthetic_obs[:, 1:, 12:24], kinesthetic_obs[:, :-1, :12], atol=1e-6)
    # the reset computes no forces, so the first difference is zero rather than a spike
    np.testing.assert_array_equal(kinesthetic_obs[:, 0], 0.0)


def test_a_flung_object_costs_at_most_the_velocity_cap(task):
    """A contact impulse can fling the object at hundreds of rad/s; the velocity term saturates."""
    reset, step = jax.jit(task.reset), jax.jit(task.step)
    state = reset(jax.random.PRNGKey(3))
    spin = task._object_qvel_adr + 5  # angular velocity about the object's z axis
    cap = task.config.velocity_penalty_cap_rad2_s2
    for omega_z_rad_s, saturated in ((1000.0, True), (0.5, False)):
        spun = state.replace(pipeline_state=state.pipeline_state.replace(qvel=state.pipeline_state.qvel.at[spin].set(omega_z_rad_s)))
        after = step(spun, jnp.zeros(task.action_size))
        omega_squared = float(jnp.sum(jnp.square(after.pipeline_state.qvel[task._object_qvel_adr + 3 : task._object_qvel_adr + 6])))
        assert (omega_squared > cap) == saturated
        np.testing.assert_allclose(after.info["rewards"]["velocity"], min(omega_squared, cap), rtol=1e-5)
