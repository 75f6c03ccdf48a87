"""Contacts a grasp or a handover reaches (issue 31, point 3): every contact pair added for them
is active in a scripted configuration that reaches it, and clear in the tasks' rest states.

MuJoCo C on the scenes' compiled models (no JAX compilation). A pair is *active* when MuJoCo's
collision reports a contact between its two geoms with distance < 0 and the constraint solver
gives that contact a normal force > 0 (``mj_contactForce``); instrument against instrument,
where the IK pose leaves several contacts along one normal and the solver may put the whole
force on one of them: a penetrating contact that is a row of the constraint solver. Every geom
has contype = conaffinity = 0, so without its <pair> two geoms never touch and each test fails.

Scripted configurations:
- finger against finger: from the straight hand the servos drive two fingers towards a posture
  where the two phalanges would overlap by at least 6 mm; after 1 s the pair is active and
  holds them within 2 mm of touching;
- a free body (object, needle, tool) against a hand, instrument or arm geom: the body is moved
  rigidly towards the geom from outside, along a direction from which the geom is exposed,
  until the two are 1 mm (needle: 0.5 mm) into each other;
- instrument against instrument (needle_handover): arm 1 at its home posture, arm 2's geom
  moved onto arm 1's geom by damped least squares inverse kinematics within the joint ranges.

prosthetic_grasp gets no pair: its proximal links never sink deeper into the table than their
distal links, which have pairs (the test below; prosthetic_grasp.xml's header says why).
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjx_dex import tasks
from mjx_dex.config import ConfigError
from mjx_dex.tasks import hand_manipulate, needle, space_grasp

ASSETS_DIR = Path(__file__).resolve().parents[1] / "tasks" / "assets"
HAND_SCENES = ("hand_block", "hand_egg")

# -- the pairs ------------------------------------------------------------------------

# finger pairs of five_finger_hand.xml, each with a posture (joint targets, rad; the others 0)
# that drives the two phalanges into each other
FINGER_POSTURES = {
    ("ffproximal", "mfproximal"): {"FFJ3": 0.349, "MFJ3": -0.349},
    ("ffmiddle", "mfdistal"): {"FFJ3": 0.349, "FFJ2": 0.8, "MFJ3": -0.349, "MFJ1": 1.571},
    ("ffdistal", "mfmiddle"): {"FFJ3": 0.349, "FFJ1": 1.571, "MFJ3": -0.349, "MFJ2": 0.8},
    ("mfproximal", "rfproximal"): {"MFJ3": 0.349, "RFJ3": 0.349},
    ("mfmiddle", "rfdistal"): {"MFJ3": 0.349, "MFJ2": 0.8, "RFJ3": 0.349, "RFJ1": 1.571},
    ("mfdistal", "rfmiddle"): {"MFJ3": 0.349, "MFJ1": 1.571, "RFJ3": 0.349, "RFJ2": 0.8},
    ("rfproximal", "lfproximal"): {"RFJ3": -0.349, "LFJ3": 0.349},
    ("rfmiddle", "lfdistal"): {"RFJ3": -0.349, "RFJ2": 0.8, "LFJ3": 0.349, "LFJ1": 1.571},
    ("rfdistal", "lfmiddle"): {"RFJ2": 0.8, "RFJ1": 0.8, "LFJ3": -0.349, "LFJ1": 1.571, "LFJ4": 0.785},
    ("rfmiddle", "lfproximal"): {"RFJ2": 1.571, "RFJ1": 0.8, "LFJ2": 0.8, "LFJ4": 0.785},
    ("rfdistal", "lfproximal"): {"RFJ2": 0.8, "RFJ1": 1.571, "LFJ3": 0.349, "LFJ2": 0.8, "LFJ4": 0.785},
    ("thdistal", "ffproximal"): {"THJ4": 1.047, "THJ3": 0.6, "THJ1": -0.524, "THJ0": -1.571},
    ("thdistal", "ffmiddle"): {"FFJ2": 1.571, "FFJ1": 0.8, "THJ4": 0.6, "THJ3": 1.222},
    ("thdistal", "ffdistal"): {"FFJ3": -0.349, "FFJ2": 1.571, "FFJ1": 0.8, "THJ3": 1.222, "THJ1": -0.524, "THJ0": -1.571},
    ("thmiddle", "ffdistal"): {"FFJ2": 1.571, "FFJ1": 1.571, "THJ4": 0.6, "THJ3": 1.222},
}  # fmt: skip

# object against the knuckles and the thumb base: hand posture, the point (palm frame, m) the
# object starts from and the side (palm frame) it comes from, its orientation (palm-frame
# Euler xyz, rad) per scene. The knuckles: in a fist (fingers at J2 = 90 deg, standing out of
# the palm) the cube's edge or the egg's tip comes down between two knuckles (the proximal
# phalanges' base caps leave a gap there) or onto the index / little finger knuckle's outer end.
FIST = {"FFJ2": 1.571, "MFJ2": 1.571, "RFJ2": 1.571, "LFJ2": 1.571}
CUBE_EDGE_DOWN = (0.0, np.pi / 4, 0.0)
EGG_TIP_DOWN = (0.0, 0.0, 0.0)
HAND_OBJECT_PAIRS = {
    "ffknuckle_collision": (FIST, (0.046, 0.0, 0.095), (0, 0, 1), (CUBE_EDGE_DOWN, EGG_TIP_DOWN)),
    "mfknuckle_collision": (FIST, (0.022, 0.0, 0.099), (0, 0, 1), (CUBE_EDGE_DOWN, EGG_TIP_DOWN)),
    "rfknuckle_collision": (FIST, (-0.0225, 0.0, 0.095), (0, 0, 1), (CUBE_EDGE_DOWN, EGG_TIP_DOWN)),
    "lfknuckle_collision": (FIST, (-0.047, 0.0, 0.088), (0, 0, 1), (CUBE_EDGE_DOWN, EGG_TIP_DOWN)),
    # the palm's radial edge below the index knuckle, from the palm side, straight hand
    "palm_collision_thumb_base": ({}, (0.033, 0.0, 0.075), (0, -1, 0), ((0.0, 0.0, np.pi / 4), (np.pi / 2, 0.0, 0.0))),
}  # fmt: skip

INSTRUMENT_PARTS = ("shaft_collision", "wrist_pitch_link")
"""Each needle capsule against these geoms of each arm (needle_psm.xml)."""
HANDOVER_PARTS = ("shaft_collision", "wrist_pitch_link", "jaws_collision")
"""needle_handover: each of arm 1's against each of arm 2's."""
NEEDLE_ARMS = {"needle_lift": ("psm1",), "needle_handover": ("psm1", "psm2")}
NEEDLE_PAIRS = [(scene, f"{arm}_{part}", f"needle_{k}") for scene, arms in NEEDLE_ARMS.items()
                for arm in arms for part in INSTRUMENT_PARTS for k in range(needle.NUM_NEEDLE_GEOMS)]  # fmt: skip
INSTRUMENT_PAIRS = [(f"psm1_{a}", f"psm2_{b}") for a in HANDOVER_PARTS for b in HANDOVER_PARTS]
SPACE_LINKS = ("link1", "link2", "link3", "link4")
SPACE_PAIRS = [(link, part) for link in SPACE_LINKS for part in ("handle", "head")]


# -- helpers ----------------------------------------------------------------------------


def load(scene: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / f"{scene}.xml"))


def pair_contact(model, data, geom1: str, geom2: str):
    """(distance m, normal force N) of the deepest contact between the two geoms, or None."""
    ids = {model.geom(geom1).id, model.geom(geom2).id}
    found = [(c.dist, i) for i, c in enumerate(data.contact[: data.ncon]) if {c.geom1, c.geom2} == ids]
    if not found:
        return None
    distance, index = min(found)
    force = np.zeros(6)
    mujoco.mj_contactForce(model, data, index, force)
    return distance, force[0]


def assert_active(model, data, geom1: str, geom2: str):
    contact = pair_contact(model, data, geom1, geom2)
    assert contact is not None, f"no contact between {geom1} and {geom2}"
    distance, force = contact
    assert distance < 0.0 and force > 0.0, f"{geom1}-{geom2}: distance {distance * 1e3:.2f} mm, force {force:.3f} N"


def assert_penetrating_constraint(model, data, geom1: str, geom2: str):
    """A contact of the pair with distance < 0 is a row of the constraint solver (where several
    contacts share one normal, the solver may put the whole force on one of them)."""
    ids = {model.geom(geom1).id, model.geom(geom2).id}
    rows = [c.efc_address for c in data.contact[: data.ncon] if {c.geom1, c.geom2} == ids and c.dist < 0.0]
    assert rows and min(rows) >= 0, f"no penetrating contact between {geom1} and {geom2} in the constraints"


def geom_distance(model, data, geom1: str, geom2: str) -> float:
    return mujoco.mj_geomDistance(model, data, model.geom(geom1).id, model.geom(geom2).id, 0.1, np.zeros(6))


def has_pair(model, geom1: str, geom2: str) -> bool:
    ids = {model.geom(geom1).id, model.geom(geom2).id}
    return any({model.pair_geom1[p], model.pair_geom2[p]} == ids for p in range(model.npair))


def press(model, data, joint: str, position, quat, direction, geom: str, target: str, depth_m: float):
    """Sets the free ``joint``'s body at ``quat`` and at ``position`` + s ``direction`` (world), s
    >= 0 chosen by bisection so that ``geom`` is ``depth_m`` into ``target``; ``position`` must
    overlap them, 0.3 m along ``direction`` must clear them."""
    adr = model.joint(joint).qposadr[0]
    direction = np.asarray(direction, float) / np.linalg.norm(direction)

    def distance(s):
        data.qpos[adr : adr + 3] = np.asarray(position) + s * direction
        data.qpos[adr + 3 : adr + 7] = quat
        mujoco.mj_kinematics(model, data)
        return geom_distance(model, data, geom, target)

    near, far = 0.0, 0.3
    assert distance(near) < -depth_m < 0.0 < distance(far)
    for _ in range(50):
        middle = (near + far) / 2
        near, far = (middle, far) if distance(middle) < -depth_m else (near, middle)
    distance(far)
    mujoco.mj_forward(model, data)


def matrix_quat(matrix) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(matrix, float).ravel())
    return quat


def euler_matrix(euler_xyz) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.asarray(euler_xyz, float), "xyz")
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, quat)
    return matrix.reshape(3, 3)


def set_hand_posture(model, data, posture: dict):
    """qpos0 with ``posture`` (rad), the distal joints coupled as by the hand's equalities."""
    mujoco.mj_resetData(model, data)
    for joint, value in posture.items():
        data.joint(joint).qpos[0] = value
    for finger in ("FF", "MF", "RF", "LF"):
        middle = data.joint(f"{finger}J1").qpos[0]
        data.joint(f"{finger}J0").qpos[0] = 1.14 * middle - 0.03611 * middle**4


def geom_axis(data, geom_id: int) -> np.ndarray:
    return data.geom_xmat[geom_id].reshape(3, 3)[:, 2]


def side_of(axis) -> np.ndarray:
    """A horizontal unit vector perpendicular to ``axis`` (world)."""
    side = np.cross([0.0, 0.0, 1.0], axis)
    return side / np.linalg.norm(side)


# -- the hand ---------------------------------------------------------------------------


@pytest.mark.parametrize("scene", HAND_SCENES)
@pytest.mark.parametrize("pair", list(FINGER_POSTURES), ids=lambda p: f"{p[0]}-{p[1]}")
def test_a_finger_pair_stops_the_fingers_its_posture_drives_into_each_other(scene, pair):
    model = load(scene)
    data = mujoco.MjData(model)
    assert has_pair(model, *pair)
    posture = FINGER_POSTURES[pair]
    set_hand_posture(model, data, posture)
    mujoco.mj_kinematics(model, data)
    assert geom_distance(model, data, *pair) < -0.006  # the commanded posture overlaps them
    mujoco.mj_resetData(model, data)
    data.joint("object_root").qpos[:3] = [0.0, 0.0, -1.0]  # the object out of the way
    for i in range(model.nu):
        data.ctrl[i] = posture.get(model.joint(model.actuator_trnid[i, 0]).name, 0.0)
    for _ in range(round(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    assert_active(model, data, *pair)
    assert geom_distance(model, data, *pair) > -0.002


@pytest.mark.parametrize("scene", HAND_SCENES)
@pytest.mark.parametrize("geom", list(HAND_OBJECT_PAIRS))
def test_the_object_touches_the_knuckles_and_the_thumb_base(scene, geom):
    model = load(scene)
    data = mujoco.MjData(model)
    posture, point, side, orientations = HAND_OBJECT_PAIRS[geom]
    set_hand_posture(model, data, posture)
    mujoco.mj_kinematics(model, data)
    palm = model.body("palm").id
    palm_rotation, palm_position = data.xmat[palm].reshape(3, 3), data.xpos[palm]
    quat = matrix_quat(palm_rotation @ euler_matrix(orientations[HAND_SCENES.index(scene)]))
    start = palm_position + palm_rotation @ np.asarray(point)
    press(model, data, "object_root", start, quat, palm_rotation @ np.asarray(side, float), "object", geom, 0.001)
    assert_active(model, data, "object", geom)


def pair_names(model) -> set:
    return {frozenset((model.geom(model.pair_geom1[p]).name, model.geom(model.pair_geom2[p]).name)) for p in range(model.npair)}


@pytest.mark.parametrize("scene", HAND_SCENES)
def test_knuckle_contacts_false_drops_exactly_the_knuckle_and_thumb_base_pairs(scene):
    on = pair_names(tasks.make(scene).mj_model)
    off = pair_names(tasks.make(scene, knuckle_contacts=False).mj_model)
    assert off < on
    assert on - off == {frozenset(("object", geom)) for geom in hand_manipulate.KNUCKLE_GEOMS}
    assert set(HAND_OBJECT_PAIRS) == set(hand_manipulate.KNUCKLE_GEOMS)


def test_knuckle_contacts_must_be_a_bool():
    with pytest.raises(ConfigError, match="knuckle_contacts"):
        tasks.default_config("hand_block", knuckle_contacts="yes")


# -- the needle scenes ------------------------------------------------------------------


def needle_at_home(scene):
    """The scene with each arm at its home posture (jaws open), its servos holding it there, and
    the needle's qpos0."""
    model = load(scene)
    data = mujoco.MjData(model)
    for arm, home in enumerate(needle.HOME_QPOS_RAD[: len(NEEDLE_ARMS[scene])]):
        data.qpos[8 * arm : 8 * arm + 6] = home
        data.qpos[8 * arm + 6 : 8 * arm + 8] = needle.JAW_OPEN_RAD
        data.ctrl[7 * arm : 7 * arm + 7] = [*home, needle.JAW_OPEN_RAD]
    mujoco.mj_forward(model, data)
    return model, data


@pytest.mark.parametrize("scene, part, capsule", NEEDLE_PAIRS)
def test_the_needle_touches_the_instruments_shaft_and_wrist(scene, part, capsule):
    """The needle is moved sideways onto the shaft (15 mm above its lower end) or the wrist link
    (its middle), capsule ``capsule`` first: its outer side faces the geom, across its axis."""
    model, data = needle_at_home(scene)
    target = model.geom(part).id
    axis = geom_axis(data, target)
    point = world_point(data, *along_capsule(model, part, 0.015 if part.endswith("shaft_collision") else None))
    side = side_of(axis)  # the needle comes from this side
    middle = model.geom_pos[model.geom(capsule).id]  # capsule's middle in the needle frame (z: the arc's normal)
    radial = middle / np.linalg.norm(middle)
    local = np.stack([radial, np.cross([0.0, 0.0, 1.0], radial), [0.0, 0.0, 1.0]], axis=1)
    world = np.stack([-side, np.cross(axis, side), np.cross(-side, np.cross(axis, side))], axis=1)
    rotation = world @ local.T  # the capsule's outer side towards the geom, crossing its axis
    press(model, data, "needle_root", point - rotation @ middle, matrix_quat(rotation), side, capsule, part, 0.0005)
    assert_active(model, data, part, capsule)


def reach(model, data, prefix: str, body: int, point_local, target, iterations: int = 300):
    """Moves arm ``prefix``'s six joints (within their ranges) so that ``point_local`` of ``body``
    reaches ``target`` (world): damped least squares on MuJoCo's point Jacobian. The distance left (m)."""
    joints = [model.joint(f"{prefix}_{name}") for name in needle.ARM_JOINTS]
    qpos = [j.qposadr[0] for j in joints]
    dofs = [j.dofadr[0] for j in joints]
    low, high = np.array([j.range for j in joints]).T
    jacobian = np.zeros((3, model.nv))
    for _ in range(iterations):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        point = world_point(data, body, point_local)
        error = target - point
        mujoco.mj_jac(model, data, jacobian, None, point, body)
        j = jacobian[:, dofs]
        step = j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(3), error)
        data.qpos[qpos] = np.clip(data.qpos[qpos] + step, low, high)
    data.ctrl[[model.actuator(f"{prefix}_{name}").id for name in needle.ARM_JOINTS]] = data.qpos[qpos]  # the servos hold it
    mujoco.mj_forward(model, data)
    return np.linalg.norm(error)


def along_capsule(model, geom: str, from_end_m: float | None = None):
    """(body id, a point in the body's frame): the capsule's middle, or the point on its axis
    ``from_end_m`` from the segment end nearer the body's origin (the shaft's end at the wrist)."""
    g = model.geom(geom)
    if from_end_m is None:
        return g.bodyid[0], g.pos.copy()
    axis = np.zeros(3)
    mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), g.quat)
    ends = sorted((g.pos - g.size[1] * axis, g.pos + g.size[1] * axis), key=np.linalg.norm)
    return g.bodyid[0], ends[0] + from_end_m * (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])


def world_point(data, body: int, local) -> np.ndarray:
    return data.xpos[body] + data.xmat[body].reshape(3, 3) @ local


@pytest.mark.parametrize("pair", INSTRUMENT_PAIRS, ids=lambda p: f"{p[0]}-{p[1]}")
def test_the_handover_instruments_touch_each_other(pair):
    """Arm 1 at home; arm 2 puts its geom's middle (the shaft: 15 mm above its lower end) onto
    arm 1's geom (its shaft: 15 mm above its lower end), 1 mm deep, from arm 2's side."""
    model, data = needle_at_home("needle_handover")
    (a, b) = pair
    point = world_point(data, *along_capsule(model, a, 0.015 if a.endswith("shaft_collision") else None))
    side = side_of(geom_axis(data, model.geom(a).id))
    side = side if side @ (data.site_xpos[model.site("psm2_rcm").id] - point) > 0 else -side
    body, local = along_capsule(model, b, 0.015 if b.endswith("shaft_collision") else None)
    reach_m = model.geom(a).size[0] + model.geom(b).size[0] - 0.001
    assert reach(model, data, "psm2", body, local, point + reach_m * side) < 1e-4
    assert_penetrating_constraint(model, data, a, b)


# -- space_grasp ------------------------------------------------------------------------


@pytest.mark.parametrize("link, part", SPACE_PAIRS)
def test_the_tool_touches_the_arms_links_1_to_4(link, part):
    """Arm at its home posture, its servos holding it; the floating tool is moved from the side
    (world +y: the arm lies in the x-z plane) onto the link's middle, its handle across the link."""
    model = load("space_grasp")
    data = mujoco.MjData(model)
    data.qpos[:7] = data.ctrl[:7] = space_grasp.HOME_QPOS_RAD
    mujoco.mj_kinematics(model, data)
    point = data.geom_xpos[model.geom(link).id]
    side = np.array([0.0, 1.0, 0.0])
    handle_axis = np.cross(geom_axis(data, model.geom(link).id), side)
    x = handle_axis / np.linalg.norm(handle_axis)
    rotation = np.stack([x, np.cross(side, x), side], axis=1)  # tool x across the link, tool z the side
    start = point - rotation @ model.geom(part).pos
    press(model, data, "tool_root", start, matrix_quat(rotation), side, part, link, 0.001)
    assert_active(model, data, part, link)


def test_inner_link_contacts_false_drops_exactly_the_tool_pairs_of_links_1_to_4():
    on = pair_names(tasks.make("space_grasp").mj_model)
    off = pair_names(tasks.make("space_grasp", inner_link_contacts=False).mj_model)
    assert off < on
    assert on - off == {frozenset(pair) for pair in SPACE_PAIRS}
    assert SPACE_LINKS == space_grasp.INNER_LINKS
    with pytest.raises(ConfigError, match="inner_link_contacts"):
        tasks.default_config("space_grasp", inner_link_contacts=1)


# -- prosthetic_grasp: no pair added ----------------------------------------------------


@pytest.mark.parametrize("closure_rad", (0.6, 1.0, 1.6))
def test_a_prosthetic_proximal_link_never_sinks_deeper_into_the_table_than_its_distal_link(closure_rad):
    """The digits closed to ``closure_rad`` 0.1 m up, then the wrist driven down to its lowest
    target for 1.5 s, pressing them into the table. A proximal link's lowest point is its PIP
    end (the knuckle end is 19 mm up at the lowest wrist), where the distal link's capsule, of the
    same radius, begins: the distal-table pairs hold both (prosthetic_grasp.xml header)."""
    model = load("prosthetic_grasp")
    data = mujoco.MjData(model)
    data.qpos[2] = data.ctrl[2] = 0.1
    data.ctrl[4:] = closure_rad
    for _ in range(100):
        mujoco.mj_step(model, data)
    data.ctrl[2] = model.actuator("wrist_z").ctrlrange[0]
    deepest = {}
    for _ in range(150):
        mujoco.mj_step(model, data)
        for digit in ("th", "if", "mf", "rf", "lf"):
            for link in ("proximal", "distal"):
                distance = geom_distance(model, data, "table", f"{digit}_{link}")
                deepest[digit, link] = min(deepest.get((digit, link), np.inf), distance)
    for digit in ("th", "if", "mf", "rf", "lf"):
        assert deepest[digit, "proximal"] >= deepest[digit, "distal"] - 1e-4
        assert deepest[digit, "proximal"] > -0.006


# -- rest states ------------------------------------------------------------------------


def rest_states():
    """(scene, model, data, the pairs added in it) in the tasks' initial states."""
    for scene in HAND_SCENES:
        model = load(scene)
        pairs = list(FINGER_POSTURES) + [("object", geom) for geom in HAND_OBJECT_PAIRS]
        for key in (None, "cup"):
            data = mujoco.MjData(model)
            if key:
                mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
            yield f"{scene}-{key or 'qpos0'}", model, data, pairs
    for scene in NEEDLE_ARMS:
        model, data = needle_at_home(scene)
        pairs = [(part, capsule) for s, part, capsule in NEEDLE_PAIRS if s == scene]
        yield scene, model, data, pairs + (INSTRUMENT_PAIRS if scene == "needle_handover" else [])
    model = load("space_grasp")
    data = mujoco.MjData(model)
    data.qpos[:7] = space_grasp.HOME_QPOS_RAD
    yield "space_grasp", model, data, SPACE_PAIRS


@pytest.mark.parametrize("name, model, data, pairs", list(rest_states()), ids=lambda x: x if isinstance(x, str) else "")
def test_the_added_pairs_are_clear_in_the_rest_states(name, model, data, pairs):
    """The hand's straight pose and "cup" keyframe, the arms at home over the resting needle, the
    space arm at home with the tool at its nominal pose: no added pair touches (distance > 0)."""
    mujoco.mj_kinematics(model, data)
    for pair in pairs:
        assert has_pair(model, *pair)
        assert geom_distance(model, data, *pair) > 0.0, pair


# -- the touch sensors the tasks read -----------------------------------------------------

TOUCH_TASKS = ("needle_lift", "needle_handover", "space_grasp", "prosthetic_grasp")


def free_body_qpos(model, geom: int) -> int | None:
    """qpos address of the free joint that moves ``geom``'s body, None if it has none."""
    body = model.geom_bodyid[geom]
    joint = model.body_jntadr[body]
    if model.body_jntnum[body] == 1 and model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
        return int(model.jnt_qposadr[joint])
    return None


@pytest.mark.parametrize("name", TOUCH_TASKS)
def test_a_touch_sensor_counts_its_pairs_penetrating_contacts(name):
    """Each touch sensor a task reads (``mjx_dex.task.add_touch_sensors``) holds the number of
    contacts between its two geoms with distance < 0, the test the tasks made on mjx.Data's
    contacts before: every pair in turn is brought into contact (the free body moved so that the
    other geom's centre lies on its geom's surface, size[0] from its centre along the world x
    axis: a small link wholly inside a large object has no contact), and every sensor is checked
    in each state (MuJoCo C on the task's compiled model)."""
    from mjx_dex.task import TOUCH_SENSOR_PREFIX

    model = tasks.make(name).mj_model
    sensors = [s for s in range(model.nsensor) if model.sensor(s).name.startswith(TOUCH_SENSOR_PREFIX)]
    pairs = {(int(model.sensor_objid[s]), int(model.sensor_refid[s])) for s in sensors}
    assert sensors and all(model.sensor_objtype[s] == model.sensor_reftype[s] == mujoco.mjtObj.mjOBJ_GEOM for s in sensors)
    touched = 0
    for s in sensors:
        geom1, geom2 = int(model.sensor_objid[s]), int(model.sensor_refid[s])
        moved, fixed = (geom1, geom2) if free_body_qpos(model, geom1) is not None else (geom2, geom1)
        adr = free_body_qpos(model, moved)
        assert adr is not None, f"{model.sensor(s).name}: neither geom is on a free body"
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        rotation = data.xmat[model.geom_bodyid[moved]].reshape(3, 3)
        surface = np.array([model.geom_size[moved][0], 0.0, 0.0])
        data.qpos[adr : adr + 3] = data.geom_xpos[fixed] + surface - rotation @ model.geom_pos[moved]
        mujoco.mj_forward(model, data)
        for t in sensors:
            ids = {int(model.sensor_objid[t]), int(model.sensor_refid[t])}
            count = sum(1 for c in data.contact[: data.ncon] if {c.geom1, c.geom2} == ids and c.dist < 0.0)
            assert data.sensordata[model.sensor_adr[t]] == count, (model.sensor(s).name, model.sensor(t).name)
        touched += data.sensordata[model.sensor_adr[s]] > 0
    colliding = sum(has_pair(model, model.geom(a).name, model.geom(b).name) for a, b in pairs)
    assert touched == colliding > 0
