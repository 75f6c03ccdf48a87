"""prosthetic_grasp (odeyemi2024prosthetic): objects, discrete actions, depth, the scripted grasp, rewards, refusals.

One compiled 90-step rollout of 12 environments, behind the EpisodeWrapper, serves most
checks: environments 0-4 run the scripted grasp (``expert_action``) of each object, 5
plays the 11 discrete primitives in turn, 6 takes random actions, 7-11 hover: the
scripted grasp with the hand never closed, over one object of each kind, which must
rest where it was put (the cylinder at a yaw where MJX's plane-cylinder contact fails).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from mjx_dex import tasks, wrappers
from mjx_dex.agents import acting
from mjx_dex.config import ConfigError
from mjx_dex.tasks.prosthetic_grasp import (
    DISCRETE_ACTION_NAMES, DISCRETE_ACTIONS, OBJECT_NAMES, PRIVILEGED_SIZE, PROPRIO_SIZE, REWARD_TERMS, STATE_SIZE,
    STATE_SLICES,
)  # fmt: skip

NUM_STEPS, NUM_ENVS = 90, 12
SCRIPTED_ENVS = tuple(range(len(OBJECT_NAMES)))  # env i grasps and lifts OBJECT_NAMES[i]
DISCRETE_ENV, RANDOM_ENV = 5, 6
HOVER_ENVS = tuple(range(7, 12))  # env 7 + i: the open hand hovers over OBJECT_NAMES[i]
OBJECT_IDS = np.array([0, 1, 2, 3, 4, 0, 1, 0, 1, 2, 3, 4], np.int32)
# object yaw set after the reset (NaN: keep the reset's); at 0.6 rad MJX's plane_cylinder
# reports 15 mm of penetration for an upright cylinder (assets header: hence its proxies)
YAW_OVERRIDE = np.array([np.nan] * 7 + [0.3, 0.6, 1.0, 0.8, 2.0], np.float32)
BLOCK = 8  # control steps each discrete primitive is held
HOVER_STEPS = 20  # the hover envs' last steps: at rest over the object
STAGE_MARGIN = 0.3  # per step: every stage of the scripted grasp after the approach beats hovering by this


def _set_yaw(task, state, yaw):
    """The reset ``state`` with its object turned to ``yaw`` (if not NaN), kinematics redone."""
    adr = task._object_qpos_adr[state.info["object_id"]]
    quat = jnp.stack([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)])
    qpos = jnp.where(jnp.isnan(yaw), state.pipeline_state.qpos, jax.lax.dynamic_update_slice(state.pipeline_state.qpos, quat, (adr + 3,)))
    return state.replace(pipeline_state=mjx.kinematics(task.mjx_model, state.pipeline_state.replace(qpos=qpos)))


def rollout(task, keys, object_ids, actions, scripted, hover, yaws):
    episode = wrappers.EpisodeWrapper(task, episode_length=NUM_STEPS)
    reset = jax.vmap(lambda key, object_id: episode.start(task.reset_with_object(key, object_id)))(keys, object_ids)
    first = jax.vmap(lambda state, yaw: _set_yaw(task, state, yaw))(reset, yaws)

    def body(state, t):
        expert = jax.vmap(task.expert_action)(state)
        action = jnp.where(scripted[:, None], expert, actions[t])
        action = jnp.where(hover[:, None], expert.at[:, 4].set(0.0), action)
        state = jax.vmap(episode.step)(state, action)
        record = {
            "obs": state.obs, "reward": state.reward, "done": state.done, "metrics": state.metrics,
            "rewards": state.info["rewards"], "target": state.info["target"], "qpos": state.pipeline_state.qpos,
        }  # fmt: skip
        return state, record

    last, records = jax.lax.scan(body, first, jnp.arange(NUM_STEPS))
    return reset, first, last, records


def _actions(task):
    actions = np.zeros((NUM_STEPS, NUM_ENVS, task.action_size), np.float32)
    for t in range(len(DISCRETE_ACTIONS) * BLOCK):
        actions[t, DISCRETE_ENV] = DISCRETE_ACTIONS[t // BLOCK]
    actions[:, RANDOM_ENV] = np.random.default_rng(0).uniform(-1, 1, size=(NUM_STEPS, task.action_size))
    return actions


@pytest.fixture(scope="module")
def task():
    return tasks.make("prosthetic_grasp", observation="state_depth")


@pytest.fixture(scope="module")
def run(task):
    compiled = jax.jit(lambda *args: rollout(task, *args))
    actions = _actions(task)
    scripted, hover = np.isin(np.arange(NUM_ENVS), SCRIPTED_ENVS), np.isin(np.arange(NUM_ENVS), HOVER_ENVS)
    keys = jax.random.split(jax.random.PRNGKey(0), NUM_ENVS)
    inputs = (keys, jnp.asarray(OBJECT_IDS), jnp.asarray(actions), jnp.asarray(scripted), jnp.asarray(hover), jnp.asarray(YAW_OVERRIDE))
    reset, first, last, records = compiled(*inputs)
    return {"compiled": compiled, "inputs": inputs, "actions": actions, "reset": reset, "first": first, "last": last,
            "records": jax.device_get(records)}  # fmt: skip


# -- rollouts ---------------------------------------------------------------------


def test_rollout_shapes_dtypes_and_finite(task, run):
    records = run["records"]
    assert task.observation_size == {"proprio": (PROPRIO_SIZE,), "state": (STATE_SIZE,), "privileged_state": (PRIVILEGED_SIZE,), "depth": (16, 16)}
    assert (PROPRIO_SIZE, STATE_SIZE, PRIVILEGED_SIZE) == (33, 54, 73)
    assert set(records["obs"]) == set(task.observation_size)
    for key, size in task.observation_size.items():
        assert records["obs"][key].shape == (NUM_STEPS, NUM_ENVS, *size) and records["obs"][key].dtype == np.float32
        assert np.all(np.isfinite(records["obs"][key]))
    assert np.all((records["obs"]["depth"] >= 0) & (records["obs"]["depth"] <= 1))
    assert records["reward"].shape == records["done"].shape == (NUM_STEPS, NUM_ENVS)
    assert records["reward"].dtype == records["done"].dtype == np.float32 and np.all(np.isfinite(records["reward"]))
    assert set(records["rewards"]) == set(REWARD_TERMS)
    for name in ("success", "lift_height_m", "object_id", "palm_object_distance_m", "digits_touching", "held_steps", "dropped"):
        assert records["metrics"][name].shape == (NUM_STEPS, NUM_ENVS) and records["metrics"][name].dtype == np.float32
    np.testing.assert_array_equal(records["metrics"]["object_id"], np.broadcast_to(OBJECT_IDS, (NUM_STEPS, NUM_ENVS)))
    # per-object indicators: object/NAME marks the drawn object, success/NAME its successes
    for i, name in enumerate(OBJECT_NAMES):
        np.testing.assert_array_equal(records["metrics"][f"object/{name}"], np.broadcast_to(OBJECT_IDS == i, (NUM_STEPS, NUM_ENVS)))
        np.testing.assert_array_equal(records["metrics"][f"success/{name}"], records["metrics"]["success"] * (OBJECT_IDS == i))
    assert np.all(np.isfinite(records["qpos"]))


def test_reset_and_step_states_have_identical_structure_and_avals(run):
    """One compilation serves both (SPEC section 2); checked on the rollout's own arrays
    (state_depth, behind the EpisodeWrapper) and on the training stack of the default (state) task."""
    reset, last = run["reset"], run["last"]
    assert jax.tree.structure(reset) == jax.tree.structure(last)
    for before, after in zip(jax.tree.leaves(reset), jax.tree.leaves(last)):
        assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)
    env = wrappers.wrap_for_training(tasks.make("prosthetic_grasp"), episode_length=5)
    reset_state = jax.eval_shape(env.reset, jax.random.split(jax.random.PRNGKey(0), 2))
    stepped_state = jax.eval_shape(env.step, reset_state, jnp.zeros((2, 5)))
    assert jax.tree.structure(reset_state) == jax.tree.structure(stepped_state)
    for before, after in zip(jax.tree.leaves(reset_state), jax.tree.leaves(stepped_state)):
        assert (before.shape, before.dtype, before.weak_type) == (after.shape, after.dtype, after.weak_type)
    assert "depth" not in reset_state.obs and reset_state.obs["state"].shape == (2, STATE_SIZE)
    assert set(reset_state.obs) == {"proprio", "state", "privileged_state"}


def test_same_key_same_rollout(run):
    *_, again = run["compiled"](*run["inputs"])
    jax.tree.map(np.testing.assert_array_equal, run["records"], jax.device_get(again))


def test_reward_is_the_weighted_sum_of_the_documented_terms(task, run):
    records, cfg = run["records"], task.config
    weights, rewards, metrics = task.reward_weights, records["rewards"], records["metrics"]
    assert weights == cfg.reward_weights and list(weights) == list(REWARD_TERMS)
    expected = sum(weights[k] * rewards[k] for k in REWARD_TERMS)
    np.testing.assert_allclose(records["reward"], expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(rewards["approach"], metrics["palm_object_distance_m"], atol=1e-6)
    np.testing.assert_array_equal(rewards["grasp"], metrics["digits_touching"] / 5)
    # height: the lift (capped at lift_height_m) while the thumb and a finger hold the object, else 0
    held = rewards["height"] > 0
    lift = np.clip(metrics["lift_height_m"], 0.0, cfg.lift_height_m)
    np.testing.assert_allclose(rewards["height"][held], lift[held], atol=1e-6)
    assert np.all(metrics["digits_touching"][held] >= 2) and held[:, list(SCRIPTED_ENVS)].sum() > 100
    assert np.all(rewards["height"][:, list(HOVER_ENVS)] == 0.0) and np.all(rewards["grasp"][:, list(HOVER_ENVS)] == 0.0)


def test_exploration_is_a_count_bonus_larger_in_unvisited_cells(task, run):
    visits = jnp.zeros(1600, jnp.int32)
    first, visits = task.count_bonus(visits, 7)
    second, visits = task.count_bonus(visits, 7)
    elsewhere, visits = task.count_bonus(visits, 8)
    np.testing.assert_allclose([first, second, elsewhere], [1.0, 2**-0.5, 1.0], rtol=1e-6)
    assert int(visits.sum()) == 3 and int(visits[7]) == 2
    # in the rollout: a hand at rest over its object counts one more visit of one cell per
    # step (1 / term^2 rises by exactly 1), while the scripted grasp's first steps keep entering new cells
    term = run["records"]["rewards"]["exploration"]
    assert np.all((term > 0) & (term <= 1))
    np.testing.assert_allclose(np.diff(term[-HOVER_STEPS:, list(HOVER_ENVS)] ** -2.0, axis=0), 1.0, atol=1e-3)
    assert term[-1, list(HOVER_ENVS)].max() < 0.15 and np.sum(term[:, list(SCRIPTED_ENVS)] == 1.0) >= 2 * len(SCRIPTED_ENVS)
    # the table is the episode's: 10 x 10 x 8 cubes of 0.05 m over the wrist's range, times 2 closure bins
    assert run["last"].info["visits"].shape == (NUM_ENVS, 1600)
    np.testing.assert_array_equal(run["last"].info["visits"].sum(axis=1), NUM_STEPS + 1)  # the reset counts once


def test_episode_return_components_are_contributions_that_add_up_to_the_return(task, run):
    metrics, rewards, weights = run["records"]["metrics"], run["records"]["rewards"], task.reward_weights
    parts = sum(metrics[f"episode/return/{k}"] for k in REWARD_TERMS)
    np.testing.assert_allclose(parts, metrics["episode/return"], rtol=1e-5, atol=1e-4)
    # before any episode end, each part is the running sum of scale x term: the approach costs
    for env in (RANDOM_ENV, *HOVER_ENVS):
        for k in REWARD_TERMS:
            np.testing.assert_allclose(metrics[f"episode/return/{k}"][:, env], np.cumsum(weights[k] * rewards[k][:, env]), rtol=1e-4, atol=1e-5)
    assert np.all(metrics["episode/return/approach"] < 0)
    # the training stack forwards the weights from the task
    assert wrappers.wrap_for_training(task, episode_length=5).reward_weights == weights


# -- objects ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def resets():
    task = tasks.make("prosthetic_grasp")  # no depth: a quicker compilation
    return task, jax.device_get(jax.jit(jax.vmap(task.reset))(jax.random.split(jax.random.PRNGKey(1), 500)))


def test_every_object_is_chosen_placed_at_random_and_the_others_parked(resets):
    task, states = resets
    ids = states.info["object_id"]
    counts = np.bincount(ids, minlength=len(OBJECT_NAMES))
    assert np.all((counts > 60) & (counts < 140)), counts  # 100 expected each
    qpos, park = states.pipeline_state.qpos, np.asarray(task._park_qpos)
    adr = np.asarray(task._object_qpos_adr)
    rest = np.asarray(task._object_rest_height)
    limit = task.config.position_range_m
    for i in range(len(OBJECT_NAMES)):
        active, others = ids == i, ids != i
        pose = qpos[:, adr[i] : adr[i] + 7]
        np.testing.assert_array_equal(pose[others], np.broadcast_to(park[adr[i] : adr[i] + 7], pose[others].shape))
        assert np.all(park[adr[i] + 2] >= 1.0) and np.all(np.abs(park[adr[i] : adr[i] + 2]) >= 1.0)
        xy, z, quat = pose[active, :2], pose[active, 2], pose[active, 3:]
        np.testing.assert_allclose(z, rest[i], atol=1e-6)
        assert np.all(np.abs(xy) <= limit + 1e-6) and np.all(xy.std(axis=0) > limit / 3)
        np.testing.assert_allclose(quat[:, 1:3], 0.0, atol=1e-6)  # upright, turned about z only
        yaw = 2 * np.arctan2(quat[:, 3], quat[:, 0])
        assert yaw.std() > 1.0 and np.ptp(yaw) > 5.0  # uniform on (-pi, pi): std 1.81
    one_hot = states.obs["state"][:, STATE_SLICES["object_one_hot"]]
    np.testing.assert_array_equal(one_hot.argmax(axis=1), ids)
    np.testing.assert_array_equal(one_hot.sum(axis=1), 1.0)


def test_a_subset_of_objects_is_all_that_is_drawn():
    task = tasks.make("prosthetic_grasp", objects=("sphere", "large_box"))
    ids = jax.jit(jax.vmap(lambda key: task.reset(key).info["object_id"]))(jax.random.split(jax.random.PRNGKey(2), 64))
    assert set(np.asarray(ids).tolist()) == {OBJECT_NAMES.index("sphere"), OBJECT_NAMES.index("large_box")}


def test_parked_objects_stay_parked_and_objects_under_a_hovering_hand_rest(task, run):
    qpos, park = run["records"]["qpos"], np.asarray(task._park_qpos)
    adr = np.asarray(task._object_qpos_adr)
    for env in range(NUM_ENVS):
        for i in set(range(len(OBJECT_NAMES))) - {OBJECT_IDS[env]}:
            np.testing.assert_allclose(qpos[:, env, adr[i] : adr[i] + 7], np.broadcast_to(park[adr[i] : adr[i] + 7], (NUM_STEPS, 7)), atol=1e-5)
    # every object under the open hovering hand (never touched) stays where the reset put it
    # (settling < 1 mm, no tilt)
    np.testing.assert_array_equal(run["records"]["metrics"]["digits_touching"][:, list(HOVER_ENVS)], 0.0)
    for env in HOVER_ENVS:
        start = np.asarray(run["first"].pipeline_state.qpos[env])
        i = OBJECT_IDS[env]
        drift = np.abs(qpos[:, env, adr[i] : adr[i] + 3] - start[adr[i] : adr[i] + 3]).max()
        assert drift < 1e-3, (OBJECT_NAMES[i], drift)
        np.testing.assert_allclose(np.abs(qpos[-1, env, adr[i] + 3 : adr[i] + 7] @ start[adr[i] + 3 : adr[i] + 7]), 1.0, atol=1e-5)


# -- actions ----------------------------------------------------------------------


def test_discrete_actions_are_the_documented_primitives(task):
    table = acting.discrete_action_table(task)
    assert table.shape == (len(DISCRETE_ACTION_NAMES), task.action_size) == (11, 5)
    np.testing.assert_array_equal(table, DISCRETE_ACTIONS)
    assert np.all(np.abs(table) <= 1.0)
    moves = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1), "up": (2, 1), "down": (2, -1),
             "rotate+": (3, 1), "rotate-": (3, -1), "close": (4, 1), "open": (4, -1)}  # fmt: skip
    for name, row in zip(DISCRETE_ACTION_NAMES, np.asarray(table)):
        expected = np.zeros(5)
        if name != "stay":
            control, sign = moves[name]
            expected[control] = sign
        np.testing.assert_array_equal(row, expected, err_msg=name)
    # the training stack passes the table on
    np.testing.assert_array_equal(acting.discrete_action_table(wrappers.wrap_for_training(task, episode_length=5)), table)


def test_each_primitive_moves_its_control(task, run):
    records, actions = run["records"], run["actions"]
    # targets follow target_{t+1} = clip(target_t + step * a_t) from the reset's targets
    target = np.asarray(run["first"].info["target"][DISCRETE_ENV])
    step = np.asarray(task._target_step)
    low, high = np.asarray(task._target_low), np.asarray(task._target_high)
    for t in range(NUM_STEPS):
        target = np.clip(target + step * actions[t, DISCRETE_ENV], low, high)
        np.testing.assert_allclose(records["target"][t, DISCRETE_ENV], target, atol=1e-6)
    # and the joints follow: over each block the primitive's own control moved by the most
    # part of its target change, and every other control sits on its (unchanged) target
    qpos = records["qpos"][:, DISCRETE_ENV]
    start_qpos = np.asarray(run["first"].pipeline_state.qpos[DISCRETE_ENV])
    for b, name in enumerate(DISCRETE_ACTION_NAMES):
        before = start_qpos if b == 0 else qpos[b * BLOCK - 1]
        after = qpos[(b + 1) * BLOCK - 1]
        # controls: wrist x, y, z, yaw (qpos 0-3) and the closure (mean mcp angle / 1.6)
        measure = lambda q: np.array([*q[:4], q[4:14:2].mean() / 1.6])
        moved = measure(after) - measure(before)
        target_before = np.asarray(run["first"].info["target"][DISCRETE_ENV]) if b == 0 else records["target"][b * BLOCK - 1, DISCRETE_ENV]
        commanded = records["target"][(b + 1) * BLOCK - 1, DISCRETE_ENV] - target_before
        control = int(np.argmax(np.abs(DISCRETE_ACTIONS[b]))) if name != "stay" else None
        for c in range(5):
            if c == control:
                assert abs(commanded[c]) > 0.1 and moved[c] * commanded[c] > 0 and abs(moved[c]) > 0.5 * abs(commanded[c]), (name, moved, commanded)
            else:
                settled = measure(after)[c] - records["target"][(b + 1) * BLOCK - 1, DISCRETE_ENV, c]
                assert commanded[c] == 0.0 and abs(settled) < 0.01, (name, c, measure(after), commanded)


def test_wrong_action_shape_names_expected_and_given_shapes(task):
    state = jax.eval_shape(task.reset, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match=r"shape \(5,\).*got shape \(4,\)"):
        jax.eval_shape(task.step, state, jnp.zeros(4))
    with pytest.raises(ValueError, match=r"got shape \(2, 5\)"):
        jax.eval_shape(task.step, state, jnp.zeros((2, 5)))


# -- depth --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def view(task):
    """depth_image with the wrist moved to (x, y, z) and the closure set, from a reset state."""

    def look(state, wrist_xyz, closure):
        qpos = state.pipeline_state.qpos.at[:3].set(wrist_xyz).at[3].set(0.0)
        qpos = qpos.at[task._finger_qpos_adr].set(jnp.tile(jnp.array([1.6, 1.76]), 5) * closure)
        return task.depth_image(mjx.kinematics(task.mjx_model, state.pipeline_state.replace(qpos=qpos)))

    return jax.jit(look)


def test_depth_sees_the_object_below_the_wrist_and_not_the_hand(task, run, view):
    state = jax.tree.map(lambda x: x[SCRIPTED_ENVS[0]], run["first"])  # the 50 mm box at reset
    box = np.asarray(task.object_pose(state.pipeline_state, 0)[0])
    depth_range, camera_z = task.config.depth_range_m, 0.012  # palm_center is 12 mm under the palm origin
    away = np.array([-0.25 * np.sign(box[0]), -0.25 * np.sign(box[1]), 0.25])  # >= 0.25 m from the box
    empty = np.asarray(view(state, away, 0.0))
    assert empty.shape == (16, 16)
    # a level camera over a bare table: the same planar depth in every pixel
    np.testing.assert_allclose(empty, (0.25 - camera_z) / depth_range, atol=1e-4)
    # the closed fingers hang in front of the camera, but the hand is not seen
    np.testing.assert_allclose(np.asarray(view(state, away, 1.0)), empty, atol=1e-6)
    above = np.asarray(view(state, np.array([box[0], box[1], 0.25]), 0.0))
    top = (0.25 - camera_z - 0.05) / depth_range  # the box's top face is 50 mm above the table
    np.testing.assert_allclose(above[7:9, 7:9], top, atol=1e-4)  # the centre sees the top face
    # the box covers the middle of the view (50 mm of the 275 mm the view spans at its
    # top), the table the rest
    covered = np.isclose(above, top, atol=1e-4)
    assert 4 <= covered.sum() < 0.25 * above.size and np.all(covered | (above >= top)) and np.isclose(above, empty[0, 0], atol=1e-4).sum() > 100


def test_depth_resolution_follows_the_config():
    task = tasks.make("prosthetic_grasp", observation="state_depth", depth_resolution=(6, 10), depth_fov_deg=40.0)
    assert task.observation_size["depth"] == (6, 10)
    depth = jax.jit(lambda key: task.reset(key).obs["depth"])(jax.random.PRNGKey(0))
    assert depth.shape == (6, 10) and depth.dtype == jnp.float32
    assert "depth" not in tasks.make("prosthetic_grasp").observation_size


# -- observations --------------------------------------------------------------------


def test_proprio_is_what_the_hand_knows_of_itself(resets):
    """Moving or turning the object, or drawing another one, changes "state" but not "proprio"."""
    task, states = resets
    state = jax.tree.map(lambda x: x[0], states)  # the hand 0.25 m up, touching nothing
    object_id = int(state.info["object_id"])
    adr = int(task._object_qpos_adr[object_id])
    qpos = np.asarray(state.pipeline_state.qpos)
    moved = qpos.copy()
    moved[adr : adr + 2] += 0.03
    moved[adr + 3 : adr + 7] = [np.cos(0.3), 0.0, 0.0, np.sin(0.3)]

    @jax.jit
    def observe(qpos, object_id):
        data = mjx.kinematics(task.mjx_model, state.pipeline_state.replace(qpos=qpos))
        return task._observations(data, task._measures(data, object_id), {**state.info, "object_id": object_id})

    other_object = (object_id + 1) % len(OBJECT_NAMES)
    variants = [observe(qpos, object_id), observe(moved, object_id), observe(qpos, other_object)]
    for obs in variants[1:]:
        np.testing.assert_array_equal(obs["proprio"], variants[0]["proprio"])
        assert not np.allclose(obs["state"], variants[0]["state"])
    proprio, full = np.asarray(variants[0]["proprio"]), np.asarray(variants[0]["state"])
    np.testing.assert_array_equal(proprio, full[:PROPRIO_SIZE])  # "state" starts with it
    np.testing.assert_array_equal(proprio[STATE_SLICES["target"]], state.info["target"])
    np.testing.assert_allclose(proprio[STATE_SLICES["wrist_qpos"]], [*task.config.wrist_start_m, 0.0])


# -- the scripted grasp -------------------------------------------------------------


def test_the_scripted_grasp_succeeds_for_every_object(task, run):
    records, cfg = run["records"], task.config
    metrics, rewards = records["metrics"], records["rewards"]
    outcome = {}
    for env in SCRIPTED_ENVS:
        success = metrics["success"][:, env]
        outcome[OBJECT_NAMES[OBJECT_IDS[env]]] = (int(np.argmax(success > 0)) if success.any() else None, float(metrics["lift_height_m"][:, env].max()))
        if not success.any():
            continue
        first = int(np.argmax(success > 0))
        # success: lifted by the desired height, near the grasp centre, for hold_steps steps
        window = slice(first - cfg.hold_steps + 1, first + 1)
        assert np.all(metrics["lift_height_m"][window, env] >= cfg.lift_height_m)
        assert np.all(metrics["palm_object_distance_m"][window, env] <= cfg.held_distance_m)
        np.testing.assert_array_equal(rewards["lift"][window, env], 1.0)  # the lift bonus
        assert metrics["held_steps"][first, env] == cfg.hold_steps and rewards["success"][first, env] == 1.0
        assert records["done"][first, env] == 1.0 and np.all(records["done"][:first, env] == 0.0)
        # held in the hand, not balanced on it: the thumb opposes fingers (the height term pays)
        assert np.all(metrics["digits_touching"][window, env] >= 3) and np.all(rewards["height"][window, env] > 0)
    print("scripted grasp (first success step, max lift m):", outcome)
    assert all(first is not None for first, _ in outcome.values()), outcome
    # nothing else was lifted: the random, discrete and hovering environments never succeed
    assert np.all(metrics["success"][:, len(SCRIPTED_ENVS) :] == 0.0)
    # lift bonus <=> lifted by the desired height while near the grasp centre
    lifted = (metrics["lift_height_m"] >= cfg.lift_height_m) & (metrics["palm_object_distance_m"] <= cfg.held_distance_m)
    np.testing.assert_array_equal(rewards["lift"], lifted.astype(np.float32))


def grasp_stages(records, env):
    """Step masks of the scripted grasp's stages in env ``env``, up to its first success:
    approach (closure target 0), close with contact (closing, a digit on the object, the
    wrist's z target where closing began; the few closing steps before the first contact are
    in no stage), lift (the z target raised, not yet lifted), hold (lifted, the success step
    excluded)."""
    closure, z = records["target"][:, env, 4], records["target"][:, env, 2]
    end = int(np.argmax(records["metrics"]["success"][:, env] > 0))
    before_end = np.arange(NUM_STEPS) < end
    closing = closure > 0
    touching = records["metrics"]["digits_touching"][:, env] > 0
    raised = closing & (z > z[np.argmax(closing)] + 1e-6)
    lifted = records["rewards"]["lift"][:, env] > 0
    return {
        "approach": ~closing & before_end,
        "close": closing & touching & ~raised & before_end,
        "lift": raised & ~lifted & before_end,
        "hold": lifted & before_end,
    }


def test_the_scripted_grasp_pays_more_at_every_stage_and_more_than_hovering(task, run):
    """Per-step reward along the scripted grasp (issue 21): each stage's mean beats the previous
    stage's, and close, lift and hold each beat hovering over the same object (the open hand at
    the grasp height, at rest: the local optimum PPO and DQN found) by STAGE_MARGIN per step.
    The approach is the way to the hover point, so its mean is below the hover's; its reward rises."""
    records = run["records"]
    table = {}
    for env, hover_env in zip(SCRIPTED_ENVS, HOVER_ENVS):
        name = OBJECT_NAMES[OBJECT_IDS[env]]
        assert OBJECT_IDS[hover_env] == OBJECT_IDS[env]
        stages = grasp_stages(records, env)
        assert all(mask.sum() >= 3 for mask in stages.values()), {k: int(m.sum()) for k, m in stages.items()}
        means = {stage: float(records["reward"][mask, env].mean()) for stage, mask in stages.items()}
        hover = float(records["reward"][-HOVER_STEPS:, hover_env].mean())
        table[name] = {**{k: round(v, 3) for k, v in means.items()}, "hover": round(hover, 3)}
        values = list(means.values())
        assert all(later > earlier for earlier, later in zip(values, values[1:])), (name, means)
        assert min(means["close"], means["lift"], means["hold"]) > hover + STAGE_MARGIN, (name, means, hover)
        approach = records["reward"][stages["approach"], env]
        assert approach[-1] > approach[0] + 0.05, (name, approach)
    print("mean reward per step by stage:", table)


# -- refusals -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("objects", ("box", "mug")), ("objects", ()), ("objects", ("box", "box")), ("observation", "rgbd"),
        ("hold_steps", 0), ("lift_height_m", 0.0), ("sim_dt_s", 0.003), ("depth_resolution", (0, 16)),
        ("depth_fov_deg", 180.0), ("reward_scales", {"lift": 1.0}), ("position_range_m", 0.5), ("wrist_start_m", (0.0, 0.0, 0.05)),
        ("exploration_cell_m", 0.0),
    ],
)  # fmt: skip
def test_config_refuses_bad_values_naming_the_field(field, value):
    expected_field = "ctrl_dt_s" if field == "sim_dt_s" else field  # a sim_dt_s that does not divide ctrl_dt_s
    with pytest.raises(ConfigError, match=f"'{expected_field}'"):
        tasks.default_config("prosthetic_grasp", **{field: value})


def test_reward_scales_refuse_bad_values_naming_the_field():
    from mjx_dex.config import apply_overrides
    from mjx_dex.tasks.prosthetic_grasp import RewardScales

    with pytest.raises(ConfigError, match="'reward_scales.approach'"):
        RewardScales(approach=1.0)
    with pytest.raises(ConfigError, match="'reward_scales.grasp'"):
        RewardScales(grasp=-1.0)
    # finishing must pay more than the dense terms can in an episode, novelty at most a tenth of it
    with pytest.raises(ConfigError, match="'reward_scales.success'.*episode_length"):
        tasks.default_config("prosthetic_grasp", reward_scales=RewardScales(success=199.0))
    with pytest.raises(ConfigError, match="'reward_scales.exploration'"):
        tasks.default_config("prosthetic_grasp", reward_scales=RewardScales(exploration=0.3))
    config = apply_overrides(tasks.default_config("prosthetic_grasp"), {"reward_scales.lift": "0.5"})
    assert config.reward_weights == {"approach": -1.0, "grasp": 0.5, "height": 5.0, "lift": 0.5, "success": 200.0, "exploration": 0.05}


def test_registry_builds_the_task_with_overrides():
    assert "prosthetic_grasp" in tasks.list_tasks()
    task = tasks.make("prosthetic_grasp", objects=("box",), lift_height_m=0.05)
    assert task.config.objects == ("box",) and task.config.lift_height_m == 0.05 and task.action_size == 5
    with pytest.raises(ConfigError, match="no config field.*'colour'"):
        tasks.make("prosthetic_grasp", colour="red")
