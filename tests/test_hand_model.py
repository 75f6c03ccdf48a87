"""Specification tests of the five-finger hand MJCF models (hand_block, hand_egg).

Plain MuJoCo C API only (no MJX: its compilation is too slow for unit tests on CPU).
Facts checked against docs/ROBOTS.md, section "Five-finger hand".
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

ASSETS_DIR = Path(__file__).resolve().parents[1] / "tasks" / "assets"
SCENES = ("hand_block", "hand_egg")

CONTROL_DT_S = 0.04  # 25 Hz control

# qpos order of the hand's hinge joints (hand first, object free joint after).
HAND_JOINTS = (
    "WRJ1", "WRJ0",
    "FFJ3", "FFJ2", "FFJ1", "FFJ0",
    "MFJ3", "MFJ2", "MFJ1", "MFJ0",
    "RFJ3", "RFJ2", "RFJ1", "RFJ0",
    "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0",
    "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
)
ACTUATED_JOINTS = (
    "WRJ1", "WRJ0",
    "FFJ3", "FFJ2", "FFJ1",
    "MFJ3", "MFJ2", "MFJ1",
    "RFJ3", "RFJ2", "RFJ1",
    "LFJ4", "LFJ3", "LFJ2", "LFJ1",
    "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
)
FINGERS = ("FF", "MF", "RF", "LF")

# ROBOTS.md joint ranges (rad).
_FINGER_RANGES = {"J3": (-0.349, 0.349), "J2": (0.0, 1.571), "J1": (0.0, 1.571), "J0": (0.0, 1.571)}
JOINT_RANGES_RAD = {
    "WRJ1": (-0.489, 0.14),
    "WRJ0": (-0.698, 0.489),
    **{f + j: r for f in FINGERS for j, r in _FINGER_RANGES.items()},
    "LFJ4": (0.0, 0.785),
    "THJ4": (-1.047, 1.047),
    "THJ3": (0.0, 1.222),
    "THJ2": (-0.209, 0.209),
    "THJ1": (-0.524, 0.524),
    "THJ0": (-1.571, 0.0),
}

# ROBOTS.md force limits (N m); LFJ4's is not given there, the model uses 0.9.
FORCE_LIMITS_NM = {
    "WRJ1": 4.785, "WRJ0": 2.175,
    **{f + j: lim for f in FINGERS for j, lim in (("J3", 0.9), ("J2", 0.9), ("J1", 0.7245))},
    "LFJ4": 0.9,
    "THJ4": 2.372, "THJ3": 1.45, "THJ2": 0.99, "THJ1": 0.99, "THJ0": 0.81,
}

DISTAL_COUPLING_RATIO = 1.14  # J0 ~ 1.14 * J1 (ROBOTS.md tendon 0.00805 / 0.00705)

PHALANX_GEOMS = tuple(
    f"{finger}{segment}"
    for segment in ("distal", "middle", "proximal")
    for finger in ("ff", "mf", "rf", "lf", "th")
)
PALM_COLLISION_GEOMS = (
    "palm_collision_radial",
    "palm_collision_central",
    "palm_collision_ulnar",
    "palm_collision_lfmetacarpal",
    "palm_collision_thumb_base",
)
KNUCKLE_COLLISION_GEOMS = tuple(f"{finger}knuckle_collision" for finger in ("ff", "mf", "rf", "lf"))
# Finger-finger pairs (frictionless), five_finger_hand.xml's <contact>; tests/test_contacts.py
# drives each into contact.
FINGER_PAIRS = (
    ("ffproximal", "mfproximal"), ("ffmiddle", "mfdistal"), ("ffdistal", "mfmiddle"),
    ("mfproximal", "rfproximal"), ("mfmiddle", "rfdistal"), ("mfdistal", "rfmiddle"),
    ("rfproximal", "lfproximal"), ("rfmiddle", "lfdistal"), ("rfdistal", "lfmiddle"),
    ("rfmiddle", "lfproximal"), ("rfdistal", "lfproximal"),
    ("thdistal", "ffproximal"), ("thdistal", "ffmiddle"), ("thdistal", "ffdistal"), ("thmiddle", "ffdistal"),
)  # fmt: skip
FINGERTIP_SITES = ("ffdistal_tip", "mfdistal_tip", "rfdistal_tip", "lfdistal_tip", "thdistal_tip")

OBJECT_MASS_KG = {"hand_block": 0.071, "hand_egg": 0.151}
PHALANX_MASS_KG = {"proximal": 0.014, "middle": 0.012, "distal": 0.010}  # fingers (ROBOTS.md)

# Contacts each MJX (impl="jax") collision function emits per geom pair, for the
# pairs used here (mujoco/mjx/_src/collision_*.py: capsule_convex 2, capsule_ellipsoid 1,
# capsule_capsule 1).
MJX_CONTACTS_PER_PAIR = {
    (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX): 2,
    (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_ELLIPSOID): 1,
    (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CAPSULE): 1,
}
MAX_MJX_CONTACTS = 63  # hand_block: 24 capsule-box object pairs x 2 + 15 finger pairs


def load(scene: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / f"{scene}.xml"))


@pytest.fixture(scope="module", params=SCENES)
def scene(request):
    return request.param


@pytest.fixture(scope="module")
def model(scene):
    return load(scene)


def cup_data(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("cup").id)
    mujoco.mj_forward(model, data)
    return data


def geom_name(model, geom_id):
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id)


def object_contacts(model, data, geom_names):
    """Number of active contacts between the object and any of `geom_names`."""
    obj = model.geom("object").id
    ids = {model.geom(n).id for n in geom_names}
    count = 0
    for c in data.contact[: data.ncon]:
        pair = {c.geom1, c.geom2}
        if obj in pair and pair & ids:
            count += 1
    return count


# --- structure -------------------------------------------------------------------------


def test_model_sizes(model):
    assert (model.nq, model.nv) == (31, 30)
    assert model.nu == 20
    assert model.nmocap == 1


def test_hinge_joints_are_named_and_ordered_hand_first(model):
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert [model.joint(j).name for j in hinges] == list(HAND_JOINTS)
    assert [int(model.jnt_qposadr[j]) for j in hinges] == list(range(24))


def test_object_free_joint_follows_hand_joints(model):
    joint = model.joint("object_root")
    assert joint.type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert joint.qposadr[0] == 24 and joint.dofadr[0] == 24
    assert model.jnt_bodyid[joint.id] == model.body("object").id


def test_object_has_one_geom_and_a_centre_site(model, scene):
    body = model.body("object")
    assert body.geomnum[0] == 1
    assert model.geom("object").bodyid[0] == body.id
    site = model.site("object_center")
    assert site.bodyid[0] == body.id
    np.testing.assert_allclose(site.pos, 0.0)
    expected_type = mujoco.mjtGeom.mjGEOM_BOX if scene == "hand_block" else mujoco.mjtGeom.mjGEOM_ELLIPSOID
    expected_size = [0.025] * 3 if scene == "hand_block" else [0.03, 0.03, 0.04]
    assert model.geom("object").type[0] == expected_type
    np.testing.assert_allclose(model.geom("object").size, expected_size)


def test_object_mass(model, scene):
    assert model.body("object").mass[0] == pytest.approx(OBJECT_MASS_KG[scene], rel=1e-6)


@pytest.mark.parametrize("segment", sorted(PHALANX_MASS_KG))
def test_finger_phalanx_masses(model, segment):
    for finger in ("ff", "mf", "rf", "lf"):
        assert model.body(f"{finger}{segment}").mass[0] == pytest.approx(PHALANX_MASS_KG[segment])


def test_actuators_are_named_and_ordered(model):
    assert [model.actuator(a).name for a in range(model.nu)] == [f"A_{j}" for j in ACTUATED_JOINTS]


def test_each_actuator_drives_its_own_joint(model):
    for joint in ACTUATED_JOINTS:
        act = model.actuator(f"A_{joint}")
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        assert act.trnid[0] == model.joint(joint).id


def test_fingertip_and_palm_sites_exist(model):
    for site in FINGERTIP_SITES + ("palm_center",):
        model.site(site)  # raises KeyError when missing
    for finger in ("ff", "mf", "rf", "lf", "th"):
        assert model.site(f"{finger}distal_tip").bodyid[0] == model.body(f"{finger}distal").id


def test_collision_geoms_are_named(model):
    for name in PHALANX_GEOMS + KNUCKLE_COLLISION_GEOMS:
        assert model.geom(name).type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
    palm = [geom_name(model, g) for g in range(model.ngeom) if (geom_name(model, g) or "").startswith("palm_collision_")]
    assert sorted(palm) == sorted(PALM_COLLISION_GEOMS)


def test_palm_collision_is_made_of_capsules(model):
    # MJX (jax) has no box-ellipsoid collision function.
    for name in PALM_COLLISION_GEOMS:
        assert model.geom(name).type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE


def test_hand_orientation_in_world(model):
    """Palm up (+z), fingers along +y, thumb on +x (right hand), at qpos0."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    palm = data.site("palm_center").xpos
    for finger in ("ff", "mf", "rf", "lf"):
        assert data.site(f"{finger}distal_tip").xpos[1] > palm[1] + 0.08
    assert data.site("thdistal_tip").xpos[0] > data.site("ffdistal_tip").xpos[0]
    assert data.site("ffdistal_tip").xpos[0] > data.site("lfdistal_tip").xpos[0]
    inner_palm_normal = -data.body("palm").xmat.reshape(3, 3)[:, 1]  # hand frame -y
    assert inner_palm_normal[2] > 0.95


def test_target_is_a_visual_only_mocap_body(model, scene):
    body = model.body("target")
    assert body.mocapid[0] == 0
    assert body.jntnum[0] == 0
    assert body.geomnum[0] == 1
    geom = model.geom(body.geomadr[0])
    assert geom.contype[0] == 0 and geom.conaffinity[0] == 0
    assert 0.0 < geom.rgba[3] < 1.0
    assert geom.type[0] == model.geom("object").type[0]
    np.testing.assert_allclose(geom.size, model.geom("object").size)


def test_target_is_clear_of_the_hand(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    target = data.mocap_pos[0]
    hand_bodies = [b for b in range(1, model.nbody) if model.body_rootid[b] == model.body("forearm").id]
    closest = min(np.linalg.norm(data.xpos[b] - target) for b in hand_bodies)
    assert closest > 0.08


# --- joints and actuators ----------------------------------------------------------------


@pytest.mark.parametrize("joint, joint_range", sorted(JOINT_RANGES_RAD.items()))
def test_joint_range_matches_robots_table(model, joint, joint_range):
    assert model.jnt_limited[model.joint(joint).id]
    np.testing.assert_allclose(model.joint(joint).range, joint_range, atol=1e-9)


def test_joint_damping_and_armature(model):
    for joint in HAND_JOINTS:
        dof = model.joint(joint).dofadr[0]
        expected_damping = 0.5 if joint.startswith("WR") else 0.1
        assert model.dof_damping[dof] == pytest.approx(expected_damping)
        assert model.dof_armature[dof] == pytest.approx(0.001)


@pytest.mark.parametrize("joint", ACTUATED_JOINTS)
def test_actuator_is_position_servo_with_documented_gain(model, joint):
    act = model.actuator(f"A_{joint}")
    kp = 5.0 if joint.startswith("WR") else 1.0
    assert act.gaintype[0] == mujoco.mjtGain.mjGAIN_FIXED
    assert act.biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE
    assert act.gainprm[0] == pytest.approx(kp)
    np.testing.assert_allclose(act.biasprm[:3], [0.0, -kp, 0.0])


@pytest.mark.parametrize("joint", ACTUATED_JOINTS)
def test_actuator_ctrlrange_is_joint_range(model, joint):
    act = model.actuator(f"A_{joint}")
    assert model.actuator_ctrllimited[act.id]
    np.testing.assert_allclose(act.ctrlrange, JOINT_RANGES_RAD[joint], atol=1e-9)


@pytest.mark.parametrize("joint", ACTUATED_JOINTS)
def test_actuator_forcerange_is_robots_force_limit(model, joint):
    act = model.actuator(f"A_{joint}")
    assert model.actuator_forcelimited[act.id]
    limit = FORCE_LIMITS_NM[joint]
    np.testing.assert_allclose(act.forcerange, [-limit, limit])


def test_distal_joints_are_coupled_by_joint_equalities(model):
    coupled = {}
    for e in range(model.neq):
        assert model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT
        j0 = model.joint(model.eq_obj1id[e]).name
        j1 = model.joint(model.eq_obj2id[e]).name
        coupled[j0] = j1
        assert model.eq_data[e][1] == pytest.approx(DISTAL_COUPLING_RATIO)
    assert coupled == {f"{f}J0": f"{f}J1" for f in FINGERS}


def test_distal_coupling_stays_inside_distal_range(model):
    """The coupling polynomial maps J1's range into J0's range (no fight with J0's limit)."""
    j1 = np.linspace(0.0, JOINT_RANGES_RAD["FFJ1"][1], 200)
    for e in range(model.neq):
        poly = model.eq_data[e][:5]
        j0 = sum(c * j1**k for k, c in enumerate(poly))
        assert j0.min() >= -1e-9 and j0.max() <= JOINT_RANGES_RAD["FFJ0"][1] + 1e-6
        assert np.all(np.diff(j0) > 0)


def test_commanding_middle_joint_moves_distal_joint(model):
    mj_model = load("hand_block")  # fresh copy: contacts are switched off below
    mj_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(mj_model)
    data.ctrl[mj_model.actuator("A_FFJ1").id] = 1.0
    for _ in range(round(1.0 / mj_model.opt.timestep)):
        mujoco.mj_step(mj_model, data)
    ffj1 = data.joint("FFJ1").qpos[0]
    ffj0 = data.joint("FFJ0").qpos[0]
    assert ffj1 == pytest.approx(1.0, abs=0.05)
    assert ffj0 == pytest.approx(DISTAL_COUPLING_RATIO * ffj1, abs=0.05)


# --- contacts -------------------------------------------------------------------------------


def test_no_geom_collides_by_contype(model):
    assert np.all(model.geom_contype == 0)
    assert np.all(model.geom_conaffinity == 0)


def test_contact_pairs_are_object_against_hand_collision_geoms_and_finger_pairs(model):
    partners, finger_pairs = [], []
    for p in range(model.npair):
        pair = (geom_name(model, model.pair_geom1[p]), geom_name(model, model.pair_geom2[p]))
        if "object" in pair:
            (other,) = set(pair) - {"object"}
            partners.append(other)
        else:
            finger_pairs.append(frozenset(pair))
            assert model.pair_dim[p] == 1  # frictionless
    assert sorted(partners) == sorted(PHALANX_GEOMS + PALM_COLLISION_GEOMS + KNUCKLE_COLLISION_GEOMS)
    assert set(finger_pairs) == {frozenset(pair) for pair in FINGER_PAIRS} and len(finger_pairs) == len(FINGER_PAIRS)
    assert model.npair == 24 + 15


def test_mjx_contact_budget(model):
    """Contacts MJX allocates for the pairs (d.contact.dist.shape[0]) stay within budget."""
    total = 0
    for p in range(model.npair):
        types = sorted((model.geom_type[model.pair_geom1[p]], model.geom_type[model.pair_geom2[p]]))
        total += MJX_CONTACTS_PER_PAIR[tuple(mujoco.mjtGeom(t) for t in types)]
    assert total <= MAX_MJX_CONTACTS


# --- simulation options ---------------------------------------------------------------------------


def test_timestep_divides_control_dt(model):
    n_substeps = CONTROL_DT_S / model.opt.timestep
    assert n_substeps == pytest.approx(round(n_substeps))
    assert round(n_substeps) == 4


def test_solver_options_are_mjx_friendly(model):
    assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert model.opt.iterations <= 6
    assert model.opt.ls_iterations <= 10


# --- behaviour ---------------------------------------------------------------------------------------


def test_cup_keyframe_is_consistent(model):
    key = model.key("cup")
    for i, joint in enumerate(ACTUATED_JOINTS):
        lo, hi = JOINT_RANGES_RAD[joint]
        assert lo <= key.ctrl[i] <= hi
    for i, joint in enumerate(HAND_JOINTS):
        lo, hi = JOINT_RANGES_RAD[joint]
        assert lo - 1e-3 <= key.qpos[i] <= hi + 1e-3
    assert np.linalg.norm(key.qpos[27:31]) == pytest.approx(1.0, abs=1e-5)


def test_object_rests_in_the_cup(model):
    data = cup_data(model)
    start = data.body("object").xpos.copy()
    for _ in range(round(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert np.linalg.norm(data.body("object").xpos - start) < 0.02
    assert object_contacts(model, data, PHALANX_GEOMS + PALM_COLLISION_GEOMS) > 0


def test_object_body_pos_clears_the_straight_hand_and_drops_into_the_cup(model):
    """From qpos0 (straight hand, object at its XML pose) with ctrl = cup, it settles in the hand."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    data.ctrl[:] = model.key("cup").ctrl
    for _ in range(round(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    key_pos = model.key("cup").qpos[24:27]
    assert np.linalg.norm(data.qpos[24:27] - key_pos) < 0.01


def drop_on_open_hand(model, height_m=0.06):
    """qpos0 (open hand, ctrl 0) with the object released `height_m` above palm_center."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    data.joint("object_root").qpos[:3] = data.site("palm_center").xpos + np.array([0.0, 0.0, height_m])
    data.joint("object_root").qpos[3:] = [1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    return data


def test_object_dropped_on_open_hand_is_caught_by_palm(model):
    """Fall of ~0.11 s; 0.25 s after release the palm capsules hold the object up."""
    data = drop_on_open_hand(model)
    for _ in range(round(0.25 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert object_contacts(model, data, PALM_COLLISION_GEOMS) > 0
    assert abs(data.joint("object_root").qvel[2]) < 0.1  # fall arrested (m/s)
    half_height = model.geom("object").size[2]
    assert data.body("object").xpos[2] > data.site("palm_center").xpos[2] + 0.8 * half_height


def test_block_dropped_on_open_hand_settles_on_palm():
    # The egg, an ellipsoid, rolls off an open hand tilted towards the fingers; the block stays.
    model = load("hand_block")
    data = drop_on_open_hand(model)
    for _ in range(round(1.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert object_contacts(model, data, PALM_COLLISION_GEOMS) > 0
    assert np.linalg.norm(data.joint("object_root").qvel[:3]) < 0.01
