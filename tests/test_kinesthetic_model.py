"""Specification tests of the kinesthetic in-hand rotation scene (ahn2025kinesthetic):
the 16-joint four-finger hand (four_finger_hand.xml) palm-down above a table, holding
an upright cylinder with an eccentric centre of mass (kinesthetic_rotate.xml).

Physics through the MuJoCo C API (fast); one small MJX check (compiles one mjx.step,
about 10 s on CPU). Joint facts from docs/ROBOTS.md, "Four-finger hands (16 joints)",
LEAP column.
"""

from importlib import resources

import mujoco
import numpy as np
import pytest

SCENE = resources.files("mjx_dex.tasks") / "assets" / "kinesthetic_rotate.xml"

CONTROL_DT_S = 1.0 / 30.0  # the task's 30 Hz control step
N_SUBSTEPS = 4

JOINTS = (
    "if_mcp", "if_rot", "if_pip", "if_dip",
    "mf_mcp", "mf_rot", "mf_pip", "mf_dip",
    "rf_mcp", "rf_rot", "rf_pip", "rf_dip",
    "th_cmc", "th_axl", "th_mcp", "th_ipl",
)
FINGERS = ("if", "mf", "rf", "th")

# ROBOTS.md, LEAP Hand (rad).
_FINGER_RANGES = {"mcp": (-0.314, 2.23), "rot": (-1.047, 1.047), "pip": (-0.506, 1.885), "dip": (-0.366, 2.042)}
LEAP_RANGES = {
    **{f"{f}_{j}": r for f in ("if", "mf", "rf") for j, r in _FINGER_RANGES.items()},
    "th_cmc": (-0.349, 2.094),
    "th_axl": (-0.349, 2.094),
    "th_mcp": (-0.47, 2.443),
    "th_ipl": (-1.34, 1.88),
}

# The body that carries each F/T site (first link after the base joints) and those joints.
FT_BODY = {"if": "if_proximal", "mf": "mf_proximal", "rf": "rf_proximal", "th": "th_proximal"}
BASE_JOINTS = {
    "if": ("if_mcp", "if_rot"),
    "mf": ("mf_mcp", "mf_rot"),
    "rf": ("rf_mcp", "rf_rot"),
    "th": ("th_cmc", "th_axl"),
}

CYLINDER_RADIUS_M = 0.025
CYLINDER_HALF_HEIGHT_M = 0.04
CYLINDER_MASS_KG = 0.1
GRAVITY = 9.81

# Grasp-holding requirement (2 s, ctrl held).
HOLD_S = 2.0
MAX_DISPLACEMENT_M = 0.010
MAX_TILT_RAD = 0.2

# F/T requirements.
FREE_AIR_FRACTION = 0.2  # free-air reading < 1/5 of the pressing reading
PRESS_GAIN = 4.0  # pressing: the finger's targets 4x as far beyond its grasp angles
# CoM offset of +15 mm along x changes the cylinder's gravity moment about the grasp by
# m g dx = 0.1 * 9.81 * 0.015 = 14.7 mN m; 5 mN m is a third of that (the measured change
# is 13 mN m) and 5x the drift of the readings in a steady hold (about 1 mN m over 0.5 s,
# from the slow creep of the pinched cylinder); the change must also exceed 5x the drift.
COM_OFFSET_M = 0.015
COM_TORQUE_CHANGE_NM = 0.005

MJX_CONTACT_RANGE = (10, 40)


def load() -> mujoco.MjModel:
    """A fresh model (tests that change model fields get their own copy)."""
    with resources.as_file(SCENE) as path:
        return mujoco.MjModel.from_xml_path(str(path))


@pytest.fixture(scope="module")
def model():
    return load()


def keyframe_data(model, key):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
    mujoco.mj_forward(model, data)
    return data


def simulate(model, data, seconds):
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


def geom_name(model, geom_id):
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id)


def contact_pairs(model, data):
    return [{geom_name(model, c.geom1), geom_name(model, c.geom2)} for c in data.contact[: data.ncon]]


def touches(model, data, geom, others):
    return any(geom in pair and pair & set(others) for pair in contact_pairs(model, data))


def hand_geoms(model):
    hand_root = model.body("palm").id
    return [geom_name(model, g) for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == hand_root]


def tilt(data):
    """Angle between the cylinder's axis and the world z axis."""
    axis = data.site("cylinder_center").xmat.reshape(3, 3)[:, 2]
    return float(np.arccos(np.clip(axis[2], -1.0, 1.0)))


def ft(data, finger):
    return data.sensor(f"{finger}_force").data.copy(), data.sensor(f"{finger}_torque").data.copy()


def subtree_weight(model, finger):
    return model.body_subtreemass[model.body(FT_BODY[finger]).id] * GRAVITY


# --- structure -------------------------------------------------------------------------


def test_scene_loads_from_the_package(model):
    assert SCENE.is_file()
    assert (model.nq, model.nv, model.nu) == (23, 22, 16)
    assert model.nkey == 2


def test_hinge_joints_are_named_and_ordered_hand_first(model):
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert [model.joint(j).name for j in hinges] == list(JOINTS)
    assert [int(model.jnt_qposadr[j]) for j in hinges] == list(range(16))


def test_cylinder_free_joint_follows_the_hand(model):
    joint = model.joint("cylinder_root")
    assert joint.type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert joint.qposadr[0] == 16 and joint.dofadr[0] == 16
    assert model.jnt_bodyid[joint.id] == model.body("cylinder").id


@pytest.mark.parametrize("joint", JOINTS)
def test_joint_range_is_leap(model, joint):
    assert model.jnt_limited[model.joint(joint).id]
    np.testing.assert_allclose(model.joint(joint).range, LEAP_RANGES[joint], atol=1e-9)


def test_joint_damping_and_armature(model):
    for joint in JOINTS:
        dof = model.joint(joint).dofadr[0]
        assert model.dof_damping[dof] == pytest.approx(0.1)
        assert 0.0 < model.dof_armature[dof] <= 0.01


def test_actuators_are_position_servos_in_joint_order(model):
    assert [model.actuator(a).name for a in range(model.nu)] == [f"a_{j}" for j in JOINTS]
    for joint in JOINTS:
        act = model.actuator(f"a_{joint}")
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        assert act.trnid[0] == model.joint(joint).id
        kp = act.gainprm[0]
        assert 1.0 <= kp <= 3.0
        assert act.gaintype[0] == mujoco.mjtGain.mjGAIN_FIXED
        assert act.biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE
        np.testing.assert_allclose(act.biasprm[:3], [0.0, -kp, 0.0])
        assert model.actuator_ctrllimited[act.id]
        np.testing.assert_allclose(act.ctrlrange, LEAP_RANGES[joint], atol=1e-9)
        assert model.actuator_forcelimited[act.id]
        np.testing.assert_allclose(act.forcerange, [-0.95, 0.95])


def test_hand_masses_are_realistic(model):
    hand = [b for b in range(1, model.nbody) if model.body_rootid[b] == model.body("palm").id]
    assert 0.6 <= sum(model.body_mass[b] for b in hand) <= 0.9  # LEAP about 0.75 kg
    for b in hand:
        if b != model.body("palm").id:
            assert 0.005 <= model.body_mass[b] <= 0.06, model.body(b).name


def test_palm_and_palm_center_site(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    site = model.site("palm_center")
    assert site.bodyid[0] == model.body("palm").id
    z_axis = data.site("palm_center").xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(z_axis, [0.0, 0.0, -1.0], atol=1e-9)
    # on the underside of the palm plate
    palm = model.geom("palm_visual")
    underside = data.geom("palm_visual").xpos[2] - palm.size[2]
    assert data.site("palm_center").xpos[2] == pytest.approx(underside, abs=1e-6)
    assert data.site("palm_center").xpos[:2] == pytest.approx(data.geom("palm_visual").xpos[:2], abs=0.01)


def test_palm_faces_down_and_fingers_oppose_the_thumb(model):
    """qpos0: straight fingers along +x, index on +y, thumb along -x; all above palm_center."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    palm = data.site("palm_center").xpos
    for finger in ("if", "mf", "rf"):
        assert data.site(f"{finger}_tip").xpos[0] > palm[0] + 0.1
    assert data.site("th_tip").xpos[0] < palm[0] - 0.1
    assert data.site("if_tip").xpos[1] > data.site("mf_tip").xpos[1] > data.site("rf_tip").xpos[1]
    # flexing a finger moves its tip down (towards the palm's side, -z)
    data.qpos[model.joint("mf_mcp").qposadr[0]] = 0.5
    mujoco.mj_kinematics(model, data)
    assert data.site("mf_tip").xpos[2] < palm[2] - 0.05


def test_fingertip_sites_are_on_the_distal_pads(model):
    for finger in FINGERS:
        site = model.site(f"{finger}_tip")
        pad = model.geom(f"{finger}_pad")
        assert site.bodyid[0] == pad.bodyid[0] == model.body(f"{finger}_distal").id
        np.testing.assert_allclose(site.pos, pad.pos)


@pytest.mark.parametrize("finger", FINGERS)
def test_ft_site_is_in_the_link_after_the_base_joints(model, finger):
    body = model.body(FT_BODY[finger])
    assert model.site(f"{finger}_ft").bodyid[0] == body.id
    outer, inner = BASE_JOINTS[finger]
    assert model.jnt_bodyid[model.joint(inner).id] == body.id
    assert model.jnt_bodyid[model.joint(outer).id] == body.parentid[0]


@pytest.mark.parametrize("key", ["qpos0", "grasp", "rest"])
def test_ft_site_z_axis_points_along_the_link(model, key):
    """z from the joint toward the fingertip: at qpos0 (straight) the tip lies on the axis;
    bent, the next joint (pip / th_mcp) does."""
    data = mujoco.MjData(model) if key == "qpos0" else keyframe_data(model, key)
    mujoco.mj_forward(model, data)
    for finger in FINGERS:
        site = data.site(f"{finger}_ft")
        z_axis = site.xmat.reshape(3, 3)[:, 2]
        next_joint = model.joint("th_mcp" if finger == "th" else f"{finger}_pip")
        direction = data.xanchor[next_joint.id] - site.xpos
        assert np.dot(z_axis, direction / np.linalg.norm(direction)) > 0.999
        if key == "qpos0":
            to_tip = data.site(f"{finger}_tip").xpos - site.xpos
            assert np.dot(z_axis, to_tip / np.linalg.norm(to_tip)) > 0.999


def test_ft_site_lies_on_the_inner_base_joint_axis(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for finger in FINGERS:
        joint = model.joint(BASE_JOINTS[finger][1]).id
        np.testing.assert_allclose(data.site(f"{finger}_ft").xpos, data.xanchor[joint], atol=1e-9)


def test_sensors_have_the_stated_names_types_and_dims(model):
    expected = {}
    for finger in FINGERS:
        expected[f"{finger}_force"] = (mujoco.mjtSensor.mjSENS_FORCE, 3, f"{finger}_ft")
        expected[f"{finger}_torque"] = (mujoco.mjtSensor.mjSENS_TORQUE, 3, f"{finger}_ft")
        expected[f"{finger}_tip_pos"] = (mujoco.mjtSensor.mjSENS_FRAMEPOS, 3, f"{finger}_tip")
        expected[f"{finger}_tip_quat"] = (mujoco.mjtSensor.mjSENS_FRAMEQUAT, 4, f"{finger}_tip")
    expected["cylinder_pos"] = (mujoco.mjtSensor.mjSENS_FRAMEPOS, 3, "cylinder_center")
    expected["cylinder_quat"] = (mujoco.mjtSensor.mjSENS_FRAMEQUAT, 4, "cylinder_center")
    assert model.nsensor == len(expected)
    for name, (sensor_type, dim, site) in expected.items():
        sensor = model.sensor(name)
        assert sensor.type[0] == sensor_type, name
        assert sensor.dim[0] == dim, name
        assert sensor.objtype[0] == mujoco.mjtObj.mjOBJ_SITE, name
        assert sensor.objid[0] == model.site(site).id, name


def test_cylinder_object(model):
    body = model.body("cylinder")
    geom = model.geom("cylinder")
    assert body.geomnum[0] == 1 and geom.bodyid[0] == body.id
    assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(geom.size[:2], [CYLINDER_RADIUS_M, CYLINDER_HALF_HEIGHT_M])
    assert body.mass[0] == pytest.approx(CYLINDER_MASS_KG)
    np.testing.assert_allclose(body.ipos, 0.0, atol=1e-12)
    m, r, h = CYLINDER_MASS_KG, CYLINDER_RADIUS_M, 2 * CYLINDER_HALF_HEIGHT_M
    ixx = m * (3 * r**2 + h**2) / 12
    np.testing.assert_allclose(body.inertia, [ixx, ixx, m * r**2 / 2], rtol=1e-3)
    site = model.site("cylinder_center")
    assert site.bodyid[0] == body.id
    np.testing.assert_allclose(site.pos, 0.0)


def test_runtime_com_offset_takes_effect_in_mujoco_c():
    """The task edits body_ipos per episode: MuJoCo C must not treat the body as 'sameframe'."""
    model = load()
    cylinder = model.body("cylinder").id
    assert model.body_sameframe[cylinder] == 0
    assert model.body_simple[cylinder] == 0
    data = mujoco.MjData(model)
    model.body_ipos[cylinder] = [0.015, 0.0, 0.03]
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.xipos[cylinder] - data.xpos[cylinder], [0.015, 0.0, 0.03], atol=1e-12)


def test_table_is_a_plane_at_z0(model):
    table = model.geom("table")
    assert table.type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    assert table.bodyid[0] == 0
    np.testing.assert_allclose(table.pos, 0.0)


# --- contacts ------------------------------------------------------------------------------


def test_no_geom_collides_by_contype(model):
    assert np.all(model.geom_contype == 0)
    assert np.all(model.geom_conaffinity == 0)


def test_contact_pairs_are_the_listed_ones(model):
    pairs = {frozenset((geom_name(model, model.pair_geom1[p]), geom_name(model, model.pair_geom2[p]))) for p in range(model.npair)}
    expected = {frozenset(("cylinder", f"{f}_{part}")) for f in FINGERS for part in ("middle", "distal", "pad")}
    expected |= {frozenset(("cylinder", "palm_pad")), frozenset(("cylinder", "table"))}
    expected |= {frozenset(("table", f"{f}_pad")) for f in FINGERS}
    assert model.npair == len(pairs) == len(expected)
    assert pairs == expected
    assert int(model.geom("palm_pad").type[0]) in (int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE))


def test_every_pair_has_an_mjx_collision_function(model):
    from mujoco.mjx._src import collision_driver
    from mujoco.mjx._src.types import GeomType

    for p in range(model.npair):
        types = sorted((int(model.geom_type[model.pair_geom1[p]]), int(model.geom_type[model.pair_geom2[p]])))
        assert collision_driver.has_collision_fn(GeomType(types[0]), GeomType(types[1])), types


def test_object_pairs_have_friction_about_one(model):
    cylinder = model.geom("cylinder").id
    for p in range(model.npair):
        if cylinder in (model.pair_geom1[p], model.pair_geom2[p]) and model.geom("table").id not in (
            model.pair_geom1[p],
            model.pair_geom2[p],
        ):
            assert model.pair_friction[p][0] == pytest.approx(1.0, abs=0.2)
            assert model.pair_dim[p] == 3


# --- simulation options (deadlock guard) --------------------------------------------------------


def test_timestep_is_one_120th_and_four_substeps_per_control_step(model):
    assert model.opt.timestep == pytest.approx(1.0 / 120.0, rel=1e-9)
    assert CONTROL_DT_S / model.opt.timestep == pytest.approx(N_SUBSTEPS)


def test_integrator_and_jacobian_are_the_deadlock_safe_ones(model):
    """jaxlib 0.10.2 on CPU deadlocks with two batched LAPACK Cholesky calls in flight
    (implicitfast, or a dense Euler damping factorisation); Euler + sparse makes one."""
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert model.opt.iterations <= 6
    assert model.opt.ls_iterations <= 10


# --- MJX -------------------------------------------------------------------------------------


def test_mjx_steps_from_grasp_with_a_small_contact_budget(model):
    import jax
    from mujoco import mjx

    mjx_model = mjx.put_model(model)
    fresh = mjx.make_data(model)
    impl = getattr(fresh, "_impl", fresh)
    ncon = int(impl.ncon)
    print(f"MJX contacts: {ncon}")
    assert MJX_CONTACT_RANGE[0] <= ncon <= MJX_CONTACT_RANGE[1]
    assert impl.contact.dist.shape[0] == ncon

    data = keyframe_data(model, "grasp")
    mjx_data = mjx.put_data(model, data)
    step = jax.jit(lambda d: mjx.step(mjx_model, d))
    for _ in range(N_SUBSTEPS):
        mjx_data = step(mjx_data)
    qpos = np.asarray(mjx_data.qpos)
    assert np.all(np.isfinite(qpos)) and np.all(np.isfinite(np.asarray(mjx_data.sensordata)))
    # the cylinder stays in the hand over one control step
    assert np.linalg.norm(qpos[16:19] - data.qpos[16:19]) < 0.002


# --- keyframes ---------------------------------------------------------------------------------------


def test_grasp_keyframe_geometry(model):
    data = keyframe_data(model, "grasp")
    key = model.key("grasp")
    assert np.all(key.ctrl >= model.actuator_ctrlrange[:, 0]) and np.all(key.ctrl <= model.actuator_ctrlrange[:, 1])
    for i, joint in enumerate(JOINTS):
        lo, hi = LEAP_RANGES[joint]
        assert lo <= key.qpos[i] <= hi
    assert np.linalg.norm(key.qpos[19:23]) == pytest.approx(1.0, abs=1e-4)
    centre = data.site("cylinder_center").xpos
    palm = data.site("palm_center").xpos
    bottom = centre[2] - CYLINDER_HALF_HEIGHT_M
    top = centre[2] + CYLINDER_HALF_HEIGHT_M
    assert 0.007 <= bottom <= 0.013  # about 10 mm above the table
    assert 0.010 <= palm[2] - top <= 0.015  # top 10-15 mm below the palm
    assert np.linalg.norm(centre[:2] - palm[:2]) < 0.002  # under palm_center
    assert tilt(data) < 0.05  # upright
    # held by the four pads, touching nothing else
    for finger in FINGERS:
        assert touches(model, data, "cylinder", [f"{finger}_pad"])
    assert not touches(model, data, "table", hand_geoms(model) + ["cylinder"])


def test_grasp_ctrl_targets_lie_inside_the_object(model):
    """ctrl squeezes: with the hand at its targets every pad would be inside the cylinder."""
    data = keyframe_data(model, "grasp")
    centre = data.site("cylinder_center").xpos.copy()
    rot = data.site("cylinder_center").xmat.reshape(3, 3).copy()
    data.qpos[:16] = model.key("grasp").ctrl
    mujoco.mj_kinematics(model, data)
    for finger in FINGERS:
        local = rot.T @ (data.site(f"{finger}_tip").xpos - centre)
        depth = CYLINDER_RADIUS_M + model.geom(f"{finger}_pad").size[0] - np.hypot(local[0], local[1])
        assert 0.001 < depth < 0.010, (finger, depth)


def test_rest_keyframe_stands_the_cylinder_on_the_table_untouched(model):
    data = keyframe_data(model, "rest")
    simulate(model, data, 1.0)
    centre = data.site("cylinder_center").xpos
    palm = data.site("palm_center").xpos
    assert centre[2] == pytest.approx(CYLINDER_HALF_HEIGHT_M, abs=0.001)
    assert np.linalg.norm(centre[:2] - palm[:2]) < 0.002
    assert tilt(data) < 0.01
    assert touches(model, data, "cylinder", ["table"])
    hand = hand_geoms(model)
    assert not touches(model, data, "cylinder", hand)
    assert not touches(model, data, "table", hand)
    assert np.abs(data.qvel).max() < 1e-3


# --- behaviour: the grasp holds -----------------------------------------------------------------------


@pytest.mark.parametrize("mass_kg", [0.05, 0.10, 0.15])
def test_grasp_holds_the_cylinder(mass_kg):
    model = load()
    model.body_mass[model.body("cylinder").id] = mass_kg
    data = keyframe_data(model, "grasp")
    start = data.site("cylinder_center").xpos.copy()
    touched_table = False
    for _ in range(round(HOLD_S / model.opt.timestep)):
        mujoco.mj_step(model, data)
        touched_table |= touches(model, data, "cylinder", ["table"])
    displacement = np.linalg.norm(data.site("cylinder_center").xpos - start)
    print(f"{mass_kg} kg: moved {1000 * displacement:.2f} mm, tilt {tilt(data):.3f} rad")
    assert np.all(np.isfinite(data.qpos))
    assert not touched_table
    assert displacement < MAX_DISPLACEMENT_M
    assert tilt(data) < MAX_TILT_RAD
    assert sum(touches(model, data, "cylinder", [f"{f}_pad"]) for f in FINGERS) >= 3


# --- behaviour: F/T sensors ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def free_air_readings():
    """rest keyframe, settled 1 s, nothing touching the hand: (force, torque) per finger."""
    model = load()
    data = keyframe_data(model, "rest")
    simulate(model, data, 1.0)
    assert not touches(model, data, "cylinder", hand_geoms(model))
    return {f: ft(data, f) for f in FINGERS}, model


def press(finger):
    """From grasp, drive one finger's targets PRESS_GAIN times as far into the object; 1 s."""
    model = load()
    data = keyframe_data(model, "grasp")
    idx = slice(4 * FINGERS.index(finger), 4 * FINGERS.index(finger) + 4)
    key = model.key("grasp")
    data.ctrl[idx] = key.qpos[idx] + PRESS_GAIN * (key.ctrl[idx] - key.qpos[idx])
    simulate(model, data, 1.0)
    assert touches(model, data, "cylinder", [f"{finger}_pad"])
    return ft(data, finger)


def test_free_air_readings_are_the_weight_of_the_links(free_air_readings):
    readings, model = free_air_readings
    for finger, (force, torque) in readings.items():
        weight = subtree_weight(model, finger)
        assert np.linalg.norm(force) == pytest.approx(weight, rel=0.05), finger
        # the link weight acts within ~0.1 m of the sensor
        assert np.linalg.norm(torque) < 0.1 * weight, finger


@pytest.mark.parametrize("finger", FINGERS)
def test_pressing_finger_reads_clearly_above_free_air(finger, free_air_readings):
    readings, _ = free_air_readings
    grasp_model = load()
    grasp_force, grasp_torque = ft(keyframe_data(grasp_model, "grasp"), finger)
    force, torque = press(finger)
    free_force, free_torque = readings[finger]
    print(
        f"{finger}: |F| press {np.linalg.norm(force):.2f} N, grasp {np.linalg.norm(grasp_force):.2f} N, "
        f"free {np.linalg.norm(free_force):.2f} N; |T| press {np.linalg.norm(torque):.4f}, "
        f"grasp {np.linalg.norm(grasp_torque):.4f}, free {np.linalg.norm(free_torque):.4f} N m"
    )
    assert np.all(np.isfinite(force)) and np.all(np.isfinite(torque))
    assert np.linalg.norm(force) > 2.5
    assert np.linalg.norm(force) > np.linalg.norm(grasp_force)  # pressing harder reads more
    assert np.linalg.norm(free_force) < FREE_AIR_FRACTION * np.linalg.norm(force)
    assert np.linalg.norm(free_torque) < FREE_AIR_FRACTION * np.linalg.norm(torque)


def test_grasp_readings_exceed_free_air(free_air_readings):
    readings, _ = free_air_readings
    model = load()
    data = keyframe_data(model, "grasp")
    for finger in FINGERS:
        force, _ = ft(data, finger)
        assert np.linalg.norm(force) > 2.5 * np.linalg.norm(readings[finger][0]), finger


def held_torques(com_offset, seconds=1.0):
    """Torque readings (4 x 3) after holding the grasp `seconds`, and their drift (max
    change over the last 0.5 s), with the cylinder's CoM moved by `com_offset`."""
    model = load()
    model.body_ipos[model.body("cylinder").id] = com_offset
    data = keyframe_data(model, "grasp")
    steps = round(seconds / model.opt.timestep)
    history = []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        history.append(np.array([ft(data, f)[1] for f in FINGERS]))
    history = np.array(history)
    assert tilt(data) < MAX_TILT_RAD and not touches(model, data, "cylinder", ["table"])
    drift = np.ptp(history[-round(0.5 / model.opt.timestep) :], axis=0).max()
    return history[-1], drift


def test_com_offset_changes_the_measured_torques():
    centred, drift = held_torques([0.0, 0.0, 0.0])
    offset, _ = held_torques([COM_OFFSET_M, 0.0, 0.0])
    change = offset[:, :2] - centred[:, :2]  # (Tx, Ty) per finger, as the task reads them
    largest = np.abs(change).max()
    print(f"CoM +{1000 * COM_OFFSET_M:.0f} mm x: max |d(Tx, Ty)| {largest:.4f} N m, drift {drift:.5f} N m")
    assert largest > COM_TORQUE_CHANGE_NM
    assert largest > 5 * drift
    # the middle finger (on +x, where the CoM went) takes more load, the thumb (on -x) less
    mf, th = FINGERS.index("mf"), FINGERS.index("th")
    assert np.sign(change[mf, 1]) != np.sign(change[th, 1])
