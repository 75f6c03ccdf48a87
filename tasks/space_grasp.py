"""Grasping a free-floating tool with a space manipulator: ``space_grasp``.

Li et al. (``li2025pirl`` in docs/papers.md) train a space manipulator to grasp a
free-floating tool in microgravity: behaviour cloning of teleoperated demonstrations,
then PPO fine-tuning with a "superimposed" action space (the PPO action added to the
cloned policy's) and a staged reward. Their numbers (Tables 2, 4 and 6): a 15-d
observation (target grasp pose 3 + 4, end-effector pose 3 + 4, phase code 1), a 7-d
action (delta position, delta Euler angles, grasp command), control at 20 Hz
(dt 0.05 s), gravity 0, a 0.8 kg tool, the Newton solver, collisions and joint limits
on, a workspace of radius 0.5 m with z in [0.1, 0.6] m. The rest is ours.

Scene (``assets/space_grasp.xml`` and ``assets/space_manipulator.xml``, whose headers
give the model and its numbers): a 7-DoF arm with the Franka Panda's kinematics and
joint ranges on a fixed base at the world origin, position servos on its joints, a
Panda-like two-finger parallel gripper (two slide fingers tied by an equality, one
servo) with the end-effector site ``grasp_site`` between the finger pads (z: the
approach direction, y: the fingers' closing axis), and a hammer-like 0.8 kg tool on a
free joint, a capsule handle and a box head, with the site ``handle_site`` at the
middle of the handle whose frame is the target pose of ``grasp_site``. 16 qpos, 15
DoF (arm 7, fingers 2, tool 6), 8 actuators. Only 20 contact pairs collide: both
finger pads with the handle and the head (friction 1), the palm and the links 1-7
with the handle and the head (frictionless bumps; links 1-4 unless
``inner_link_contacts`` is False), 36 MJX contacts in all. Physics at
100 Hz (``sim_dt_s`` 0.01 s: 5 substeps of the 0.05 s control step; in MuJoCo C the
scripted expert succeeded as often at 4 substeps, but at 2, the paper's, contacts
are too soft: the pads closed to 5 mm of the handle's axis, its radius being 15 mm,
and lost it), Newton with 5 iterations.

Reset: the arm at the Panda's "ready" posture (``HOME_QPOS_RAD``), the gripper open,
the tool at its nominal pose (``handle_site`` at ``tool_position_m``, its approach
axis pointing straight down, the handle along world y; ``grasp_site`` starts 0.26 m
away, above and behind it, turned 90 deg about the vertical from it), perturbed at one of the
``perturbation_levels`` s (drawn uniformly, in ``info["perturbation_level"]``) by
uniform noise of up to +-s ``position_noise_m`` on each coordinate of the handle
position and a turn about a uniformly random axis through the handle by an angle
uniform in +-s ``orientation_noise_rad`` (the config refuses noise that could put the
handle outside the workspace: at most 0.05 m per coordinate at the nominal pose,
which cannot move much closer to the shoulder, since the arm cannot reach straight
down to a handle near its base: at 0.25 m from the base axis and 0.2 m high the elbow
reaches its limit first), and a drift: a centre-of-mass velocity of uniformly
random direction and magnitude in [0, ``drift_speed_m_s``] and an angular velocity of
random direction and magnitude in [0, ``drift_spin_rad_s``]. With no drift the tool
stays exactly where it is until something touches it.

Action: 7 values in [-1, 1] (clipped). ``a[0:3]`` move the end-effector target
position (world frame) by ``position_step_m`` per unit per control step; ``a[3:6]``
turn the target orientation by the Euler angles ``rotation_step_rad`` x (a3, a4, a5)
about the world x, y, z axes (R_target <- Rz(a5) Ry(a4) Rx(a3) R_target);
``a[6]`` is the absolute closure command c = (a6 + 1) / 2 in [0, 1] (0 open, 1 closed;
absolute, so that a residual added to another policy's action stays meaningful):
the finger servo's target is 0.04 (1 - c) m. The target pose is kept in
``info["ee_target_position"]``, ``info["ee_target_quat"]``; its position is clipped
to the workspace: z in ``workspace_z_m``, then within ``workspace_radius_m`` of
``WORKSPACE_CENTRE_M`` (the shoulder, joint 2's axis, 0.333 m above the base).
Cartesian controller (every control step, one damped least squares step of
differential inverse kinematics): e = [p_target - p_ee (clipped to a norm of
``ik_position_clip_m``); the rotation vector of R_target R_ee^T (world frame, clipped
to ``ik_rotation_clip_rad``)], dq = J^T (J J^T + lambda^2 I)^-1 e with J the 6 x 7
geometric Jacobian of ``grasp_site`` (from the joint axes and anchors of MJX's
kinematics, equal to ``mjx.jac``) and lambda = ``ik_damping``; the joint servo
targets are q + dq, clipped to the joint ranges. Gain 1: the servos (critically
damped, 30 rad/s) reach most of dq within the control step, and the next step
corrects the rest. The 6 x 6 system is solved by an unrolled Cholesky factorisation
(plain arithmetic, no LAPACK call: see the scene's note on jaxlib 0.10.2).

Decisions: ``step`` holds its action for ``action_repeat`` (R, default 1) control steps
(``control_step``, R times under ``lax.scan``): the target moves R times, the
controller and the physics run R times. Its reward and each ``info["rewards"]``
component (and ``metrics["reward/NAME"]``) are sums over the control steps run; an
episode that terminates at control step j < R stops there (the returned State is step
j's; the later steps add no reward and leave ``done`` as it was). The other metrics
are of the last control step run, ``hold_steps`` counts control steps, and
``episode_length`` counts decisions: an episode lasts episode_length x R control
steps. li2025pirl Table 6: one action lasts 1.25 s = 25 physics steps of 0.05 s (R = 25
here, our control step being its 0.05 s step), 7-18 actions per episode.

Phases (a pure function of the state, ``PHASES``): 0 ``approach`` (the end effector
farther than ``align_distance_m`` from the approach segment, which runs from the
pre-grasp point ``pregrasp_offset_m`` back along the handle's approach axis to the
handle), 1 ``align`` (near that segment, not yet at the handle and aligned),
2 ``grasp`` (within ``grasp_distance_m`` of the handle and ``align_angle_rad`` of its
orientation), 3 ``hold`` (held: both finger pads touching the handle and the closure
command above 0.5). Phase 3 takes precedence.

Observations (float32): ``"state"`` (15, li2025pirl Table 2) = handle_site position
(3) and quaternion (4), grasp_site position (3) and quaternion (4) (world frame,
w >= 0), phase / 3 (1). ``"privileged_state"`` (53, for critics and the expert) adds
the tool's centre-of-mass linear velocity (3, m/s) and angular velocity (3, rad/s,
world frame), the handle position minus the end-effector position (3), the rotation
vector from the end-effector to the handle orientation (3, world frame), the finger
opening (1, m), the closure command (1), the two pad-handle contact flags (2), hold
progress (held steps / ``hold_steps``, 1), the controller's target position (3) and
quaternion (4), and the arm's joint positions (7) and velocities (7). ``STATE_SLICES``
and ``PRIVILEGED_SLICES`` name the blocks. Every value is of the state after the step
(kinematics recomputed after the last substep; contacts are those of the last
substep).

Reward (the weights are the config's one ``reward_scales`` section, the components
are in ``info["rewards"]``; ``reward`` = sum over components of scale x component):

- ``approach`` the path distance, m: from the end effector to the approach segment
  plus from it to the handle (negative scale); it falls along the way in, first to
  the segment, then along it;
- ``align`` the orientation error to the handle, rad (negative scale);
- ``grasp`` in phases 2 and 3: (closure command + number of pads touching the
  handle) / 3, in [0, 1];
- ``hold`` 1 on each held step;
- ``success`` 1 on the step the tool has been held for ``hold_steps`` consecutive
  steps; the episode terminates there (``done`` = 1). Its default, 100, is at least
  ``episode_length`` x (grasp + hold), so that no dawdling pays more than finishing;
- ``knocked`` 1 on each step the tool, not held, moves faster than
  ``knock_speed_m_s`` (negative scale).

The episode also terminates (failure) when the handle leaves the workspace. Time-out
belongs to the episode wrapper (``episode_length`` decisions, 7.5 s at R = 1).

Metrics (float32 scalars): ``success``, ``perturbation/level_K`` (1 if the episode
drew level K) and ``success/level_K`` (success times that), so that batch means give
success rates per level, ``phase``, ``position_error_m`` and ``orientation_error_rad``
(grasp_site against handle_site), ``tool_speed_m_s`` (centre of mass), ``knocked``,
``lost`` (the handle out of the workspace), ``held_steps``, and ``reward/NAME`` for
each component.

Scripted expert: ``expert_action(state, key)`` (pure, jittable; reads the simulator
state and ``info``): aims at the pre-grasp point with the handle's orientation and
the gripper open until the end effector is within 10 mm of the approach axis and
0.15 rad of the orientation, then moves in along the axis; closes once within 10 mm
and 0.1 rad of the handle (and stays closed while within 25 mm). Gaussian noise of
std ``expert_noise`` / R is added to its action before clipping. It decides once per
decision, its moves and noise divided by R (one decision moves the target R times, so
the noise moves it as far per decision as per control step at R = 1; held undivided,
it defeated the expert at R = 25); at R = 25 it grasped 27 of 32 tools of level 0.5. With
``pose_error`` it perceives the handle pose with that error (``experiments.collect_demos``
draws it: a teleoperator's estimate, li2025pirl Table 5).

On CPU with jaxlib 0.10, XLA:CPU's fusion emitters run MJX's kinematics of the arm's
serial chain of ten bodies about 20x slower (15 ms instead of 0.7 ms per call;
jax-ml/jax#33761), a whole step about 12x: importing ``mjx_dex`` turns them off
(``mjx_dex._cpu_fusion_emitters_off``) unless ``XLA_FLAGS`` names the flag.
"""

import dataclasses
from importlib import resources

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_dex import math as qmath
from mjx_dex.config import check
from mjx_dex.domain import WrapperConfig
from mjx_dex.task import MjxTask, add_touch_sensors, PhysicsConfig, State, carry_over, check_action_shape, observation_slices

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_left", "finger_right")
HOME_QPOS_RAD = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
"""The arm's reset posture, the Franka Panda's "ready" posture (rad)."""
INNER_LINKS = ("link1", "link2", "link3", "link4")
"""The arm links from the base to the elbow: their tool pairs are ``inner_link_contacts``."""
PAD_TOUCHES = (("pad_left", "handle"), ("pad_right", "handle"))
"""The touch sensors (``mjx_dex.task.add_touch_sensors``) read as ``pad_contacts``."""
FINGER_OPEN_M = 0.04
"""Finger travel: a finger's servo target is FINGER_OPEN_M (1 - closure)."""
WORKSPACE_CENTRE_M = (0.0, 0.0, 0.333)
"""Centre of the workspace sphere: the shoulder (joint 2's axis), m."""
ACTION_SIZE = 7
PHASES = ("approach", "align", "grasp", "hold")
REWARD_TERMS = ("approach", "align", "grasp", "hold", "success", "knocked")
CLOSED_COMMAND = 0.5
"""A closure command above this counts as closed (for holding)."""

STATE_FIELDS = (("handle_position", 3), ("handle_quat", 4), ("ee_position", 3), ("ee_quat", 4), ("phase_code", 1))
PRIVILEGED_FIELDS = STATE_FIELDS + (
    ("tool_linear_velocity", 3), ("tool_angular_velocity", 3), ("handle_minus_ee", 3), ("orientation_error_vector", 3),
    ("finger_opening", 1), ("closure", 1), ("pad_contacts", 2), ("hold_progress", 1),
    ("ee_target_position", 3), ("ee_target_quat", 4), ("arm_qpos", 7), ("arm_qvel", 7),
)  # fmt: skip
"""The blocks of ``obs["state"]`` / ``obs["privileged_state"]`` in order, with their sizes."""




STATE_SLICES = observation_slices(STATE_FIELDS)
PRIVILEGED_SLICES = observation_slices(PRIVILEGED_FIELDS)
STATE_SIZE = sum(size for _, size in STATE_FIELDS)
PRIVILEGED_SIZE = sum(size for _, size in PRIVILEGED_FIELDS)


@dataclasses.dataclass(frozen=True)
class RewardScales:
    """Weight of each reward component (module docstring): ``reward = sum(scale * term)``."""

    approach: float = -1.0
    """Per metre of path distance to the handle (a penalty: <= 0)."""
    align: float = -0.2
    """Per radian of orientation error (a penalty: <= 0)."""
    grasp: float = 0.1
    """Per step at the handle, times (closure + pads touching) / 3."""
    hold: float = 0.5
    """Per held step."""
    success: float = 100.0
    """Once, at the terminal step; at least episode_length x (grasp + hold), so finishing pays most."""
    knocked: float = -1.0
    """Per step the unheld tool moves faster than knock_speed_m_s (a penalty: <= 0)."""

    def __post_init__(self):
        for name in ("grasp", "hold", "success"):
            check(getattr(self, name) >= 0, f"reward_scales.{name}", f"must be >= 0, got {getattr(self, name)}")
        for name in ("approach", "align", "knocked"):
            check(getattr(self, name) <= 0, f"reward_scales.{name}", f"is a penalty scale, must be <= 0, got {getattr(self, name)}")


@dataclasses.dataclass(frozen=True)
class SpaceGraspConfig(PhysicsConfig):
    """Configuration of ``space_grasp``. li2025pirl gives the control period, gravity, tool
    mass and workspace (Table 4); the other values are ours (module docstring)."""

    ctrl_dt_s: float = 0.05
    """Control period, s (20 Hz, li2025pirl Table 6)."""
    sim_dt_s: float = 0.01
    """Physics timestep, s; ctrl_dt_s must be a whole multiple of it (5 substeps)."""
    inner_link_contacts: bool = True
    """Collide the tool's handle and head with the links 1-4 (``INNER_LINKS``: 8 frictionless pairs,
    assets/space_grasp.xml), as the paper's collisions do; the palm and links 5-7 always collide.
    False drops those pairs for throughput: on the 2-core CPU they cost about 16% of bare
    ``mjx.step`` env steps/s at 1024 envs (docs/performance.md, "Contacts a grasp reaches")."""
    episode_length: int = 150
    """Task steps (decisions) per episode before time-out (7.5 s at action_repeat 1; applied by the episode wrapper)."""
    action_repeat: int = 1
    """Control steps one action is held for (one decision): ``step`` runs the control step action_repeat times
    with the same action, sums the rewards and stops at a termination; 1: one control step per action.
    li2025pirl Table 6: one action lasts 1.25 s = 25 steps of 0.05 s (action_repeat 25), 7-18 per episode."""
    hold_steps: int = 10
    """Consecutive held control steps for success (0.5 s)."""
    tool_position_m: tuple[float, float, float] = (0.42, 0.0, 0.25)
    """Nominal position of handle_site (the grasp point) at reset, m."""
    position_noise_m: float = 0.025
    """Each coordinate of the handle position is perturbed uniformly within +- this (times the level), m."""
    orientation_noise_rad: float = 0.3
    """The tool is turned about a random axis through the handle by an angle uniform within +- this (times the level), rad."""
    perturbation_levels: tuple[float, ...] = (1.0,)
    """Each episode draws one of these uniformly and scales position_noise_m and orientation_noise_rad by it."""
    drift_speed_m_s: float = 0.01
    """Largest initial speed of the tool's centre of mass, m/s (direction uniform)."""
    drift_spin_rad_s: float = 0.05
    """Largest initial angular speed of the tool, rad/s (axis uniform)."""
    workspace_radius_m: float = 0.5
    """The end-effector target stays within this distance of WORKSPACE_CENTRE_M, m (li2025pirl Table 4)."""
    workspace_z_m: tuple[float, float] = (0.1, 0.6)
    """The end-effector target's height range, m (li2025pirl Table 4)."""
    position_step_m: float = 0.01
    """End-effector target move per control step for an action of 1, m (0.2 m/s)."""
    rotation_step_rad: float = 0.1
    """End-effector target turn per control step for an action of 1, rad (2 rad/s)."""
    ik_damping: float = 0.05
    """lambda of the damped least squares inverse kinematics (m, rad)."""
    ik_position_clip_m: float = 0.05
    """Largest position error one inverse kinematics step corrects, m."""
    ik_rotation_clip_rad: float = 0.3
    """Largest orientation error one inverse kinematics step corrects, rad."""
    pregrasp_offset_m: float = 0.1
    """Distance of the pre-grasp point back along the handle's approach axis, m."""
    align_distance_m: float = 0.03
    """Phase 1 (align) starts within this distance of the approach segment, m."""
    grasp_distance_m: float = 0.015
    """Phase 2 (grasp) needs the end effector within this distance of the handle, m."""
    align_angle_rad: float = 0.15
    """Phase 2 (grasp) needs the orientation error below this, rad."""
    knock_speed_m_s: float = 0.1
    """An unheld tool faster than this counts as knocked, m/s."""
    expert_noise: float = 0.1
    """Standard deviation of the Gaussian noise on the scripted expert's action (before clipping), divided by action_repeat."""
    reward_scales: RewardScales = RewardScales()
    """The weights of the reward components, in one place (``--task.reward_scales.hold 1``)."""

    wrappers: WrapperConfig = WrapperConfig()
    """Domain randomisation, action EMA and observation history (``mjx_dex.domain``)."""

    def __post_init__(self):
        super().__post_init__()
        check(isinstance(self.inner_link_contacts, bool), "inner_link_contacts", f"must be true or false, got {self.inner_link_contacts!r}")
        for name in ("ctrl_dt_s", "sim_dt_s", "workspace_radius_m", "position_step_m", "rotation_step_rad", "ik_damping",
                     "ik_position_clip_m", "ik_rotation_clip_rad", "pregrasp_offset_m", "align_distance_m",
                     "grasp_distance_m", "align_angle_rad", "knock_speed_m_s"):  # fmt: skip
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        for name in ("position_noise_m", "drift_speed_m_s", "drift_spin_rad_s", "expert_noise"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        substeps = self.ctrl_dt_s / self.sim_dt_s
        check(abs(substeps - round(substeps)) < 1e-6, "ctrl_dt_s", f"{self.ctrl_dt_s} is not a multiple of sim_dt_s={self.sim_dt_s}")
        check(self.episode_length >= 1, "episode_length", f"must be >= 1, got {self.episode_length}")
        check(self.hold_steps >= 1, "hold_steps", f"must be >= 1, got {self.hold_steps}")
        check(self.action_repeat >= 1, "action_repeat", f"must be >= 1 (control steps per action), got {self.action_repeat}")
        check(self.hold_steps <= self.episode_length * self.action_repeat, "hold_steps",
              f"{self.hold_steps} control steps exceed episode_length x action_repeat = {self.episode_length} x {self.action_repeat}")  # fmt: skip
        levels = self.perturbation_levels
        check(isinstance(levels, tuple) and len(levels) >= 1 and all(level >= 0 for level in levels), "perturbation_levels",
              f"needs a non-empty tuple of scales >= 0, got {levels!r}")  # fmt: skip
        check(0.0 <= self.orientation_noise_rad * max(levels) <= np.pi, "orientation_noise_rad",
              f"times the largest perturbation level must be in [0, pi], got {self.orientation_noise_rad} x {max(levels)}")  # fmt: skip
        check(len(self.workspace_z_m) == 2 and self.workspace_z_m[0] < self.workspace_z_m[1], "workspace_z_m",
              f"needs (low, high) with low < high, got {self.workspace_z_m!r}")  # fmt: skip
        check(len(self.tool_position_m) == 3, "tool_position_m", f"needs (x, y, z), got {self.tool_position_m!r}")
        # every handle position the reset can draw must be inside the workspace
        largest_noise_m = self.position_noise_m * max(levels)
        corners = np.array(self.tool_position_m) + largest_noise_m * np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T
        reach = np.linalg.norm(corners - np.array(WORKSPACE_CENTRE_M), axis=1).max()
        low, high = self.workspace_z_m
        inside = reach <= self.workspace_radius_m and low <= corners[:, 2].min() and corners[:, 2].max() <= high
        check(inside, "tool_position_m", f"{self.tool_position_m} +- {largest_noise_m} m (position_noise_m x the largest level) leaves the workspace "
              f"(radius {self.workspace_radius_m} m around {WORKSPACE_CENTRE_M}, z in {self.workspace_z_m})")  # fmt: skip
        check(isinstance(self.reward_scales, RewardScales), "reward_scales", f"needs a RewardScales, got {self.reward_scales!r}")

    @property
    def n_substeps(self) -> int:
        return round(self.ctrl_dt_s / self.sim_dt_s)

    @property
    def reward_weights(self) -> dict[str, float]:
        """``reward_scales`` as a dict: ``reward = sum(w[k] * info["rewards"][k])``."""
        return dataclasses.asdict(self.reward_scales)


class SpaceGrasp(MjxTask):
    """Grasp a free-floating tool by its handle with a 7-DoF arm in zero gravity (module docstring)."""

    name = "space_grasp"

    def __init__(self, config: SpaceGraspConfig = SpaceGraspConfig()):
        self.config = config
        xml = resources.files("mjx_dex.tasks") / "assets" / "space_grasp.xml"
        with resources.as_file(xml) as path:
            spec = mujoco.MjSpec.from_file(str(path))
        if not config.inner_link_contacts:
            for pair in [p for p in spec.pairs if {p.geomname1, p.geomname2} & set(INNER_LINKS)]:
                spec.delete(pair)
        add_touch_sensors(spec, PAD_TOUCHES)
        mj_model = spec.compile()
        mj_model.opt.timestep = config.sim_dt_s
        self._load_model(mj_model)
        obj = mujoco.mjtObj

        arm = [self.name_to_id(obj.mjOBJ_JOINT, name) for name in ARM_JOINTS]
        fingers = [self.name_to_id(obj.mjOBJ_JOINT, name) for name in FINGER_JOINTS]
        tool_joint = self.name_to_id(obj.mjOBJ_JOINT, "tool_root")
        if list(mj_model.jnt_qposadr[arm + fingers]) != list(range(9)) or mj_model.jnt_qposadr[tool_joint] != 9:
            raise ValueError(f"{self.name}: expected qpos = 7 arm joints, 2 fingers, then the tool's free joint")
        if mj_model.nu != 8 or list(mj_model.actuator_trnid[:, 0]) != arm + fingers[:1]:
            raise ValueError(f"{self.name}: the model's actuators are not the 7 joint servos then the gripper")
        self._joint_low, self._joint_high = (jnp.array(x, jnp.float32) for x in mj_model.jnt_range[arm].T)
        self._arm_joints = jnp.array(arm)

        self._ee_site = self.name_to_id(obj.mjOBJ_SITE, "grasp_site")
        self._handle_site = self.name_to_id(obj.mjOBJ_SITE, "handle_site")
        tool_body = self.name_to_id(obj.mjOBJ_BODY, "tool")
        if mj_model.site_bodyid[self._handle_site] != tool_body or not np.allclose(mj_model.site_quat[self._handle_site], [1, 0, 0, 0]):
            raise ValueError(f"{self.name}: handle_site must sit on the tool body with the body's axes")
        if np.linalg.norm(mj_model.body_ipos[tool_body]) > 1e-9:
            raise ValueError(f"{self.name}: the tool's centre of mass must be its body origin")
        self._handle_offset = jnp.array(mj_model.site_pos[self._handle_site], jnp.float32)
        self._tool_quat0 = jnp.array(mj_model.qpos0[12:16], jnp.float32)
        self._pad_touch = self.touch_sensors(PAD_TOUCHES)

        self._home_qpos = jnp.array([*HOME_QPOS_RAD, FINGER_OPEN_M, FINGER_OPEN_M], jnp.float32)
        self._workspace_centre = jnp.array(WORKSPACE_CENTRE_M, jnp.float32)
        self._levels = jnp.array(config.perturbation_levels, jnp.float32)
        self._init_data = self.make_data()

    # -- the protocol -------------------------------------------------------------

    @property
    def action_size(self) -> int:
        return ACTION_SIZE

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        return {"state": (STATE_SIZE,), "privileged_state": (PRIVILEGED_SIZE,)}

    @property
    def reward_weights(self) -> dict[str, float]:
        """``reward = sum(w[k] * info["rewards"][k])`` exactly (the episode wrapper logs each part)."""
        return self.config.reward_weights

    def reset(self, rng: jax.Array) -> State:
        cfg = self.config
        level_rng, position_rng, axis_rng, angle_rng, velocity_rng, spin_rng = jax.random.split(rng, 6)
        level = jax.random.randint(level_rng, (), 0, len(cfg.perturbation_levels))
        scale = self._levels[level]
        position_noise = cfg.position_noise_m * scale * jax.random.uniform(position_rng, (3,), minval=-1.0, maxval=1.0)
        handle_position = jnp.array(cfg.tool_position_m, jnp.float32) + position_noise
        angle = cfg.orientation_noise_rad * scale * jax.random.uniform(angle_rng, (), minval=-1.0, maxval=1.0)
        tool_quat = qmath.quat_mul(qmath.quat_from_axis_angle(_random_direction(axis_rng), angle), self._tool_quat0)
        tool_position = handle_position - qmath.quat_rotate(tool_quat, self._handle_offset)
        velocity = _random_vector(velocity_rng, cfg.drift_speed_m_s)
        spin_local = qmath.quat_rotate(qmath.quat_conjugate(tool_quat), _random_vector(spin_rng, cfg.drift_spin_rad_s))
        qpos = jnp.concatenate([self._home_qpos, tool_position, tool_quat])
        qvel = jnp.zeros(self.mjx_model.nv, jnp.float32).at[9:].set(jnp.concatenate([velocity, spin_local]))
        ctrl = jnp.concatenate([self._home_qpos[:7], jnp.array([FINGER_OPEN_M], jnp.float32)])
        data = mjx.kinematics(self.mjx_model, self._init_data.replace(qpos=qpos, qvel=qvel, ctrl=ctrl))
        zero = jnp.zeros((), jnp.float32)
        ee_position, ee_quat = self._site_pose(data, self._ee_site)
        info = {
            "ee_target_position": ee_position,
            "ee_target_quat": ee_quat,
            "closure": zero,
            "held_steps": zero,
            "perturbation_level": level,
            "rewards": {name: zero for name in REWARD_TERMS},
        }
        measures = self._measures(data, info)
        metrics = self._metrics(measures, info, success=zero, knocked=zero, lost=zero)
        return State(data, self._observations(data, measures, info), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        """One decision: ``action`` held for ``action_repeat`` control steps (module docstring)."""
        check_action_shape(action, self.action_size, self.name)
        if self.config.action_repeat == 1:
            return self.control_step(state, action)

        def repeat(carry, _):
            current, ended, reward, terms = carry
            following = self.control_step(current, action)
            current = jax.tree.map(lambda now, then: jnp.where(ended, now, then), current, following)
            reward = reward + jnp.where(ended, 0.0, following.reward)
            terms = {k: terms[k] + jnp.where(ended, 0.0, following.info["rewards"][k]) for k in REWARD_TERMS}
            return (current, ended | (following.done > 0.0), reward, terms), None

        # the carry has the task's own obs (wrappers may have changed state's) and metrics
        # entries, and keeps the outer wrappers' metrics; the control step reads only the
        # pipeline state and info, and its first run overwrites the task's own entries
        own = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(self.reset, jax.random.PRNGKey(0)))
        zero = jnp.zeros((), jnp.float32)
        metrics = carry_over(state.metrics, own.metrics)
        initial = (state.replace(obs=own.obs, reward=zero, done=zero, metrics=metrics), jnp.zeros((), bool), zero,
                   {k: zero for k in REWARD_TERMS})  # fmt: skip
        (last, _, reward, terms), _ = jax.lax.scan(repeat, initial, None, length=self.config.action_repeat)
        return last.replace(
            reward=reward, info={**last.info, "rewards": terms}, metrics={**last.metrics, **{f"reward/{k}": v for k, v in terms.items()}}
        )

    def control_step(self, state: State, action: jax.Array) -> State:
        """One control step (``ctrl_dt_s``) of ``action``: target update, inverse kinematics, physics, reward."""
        cfg, info = self.config, state.info
        action = jnp.clip(action, -1.0, 1.0)
        target_position = self.clip_to_workspace(info["ee_target_position"] + cfg.position_step_m * action[:3])
        target_quat = qmath.canonical_quat(qmath.quat_mul(_euler_xyz_quat(cfg.rotation_step_rad * action[3:6]), info["ee_target_quat"]))
        closure = (action[6] + 1.0) / 2.0
        ctrl = jnp.concatenate([self.joint_targets(state.pipeline_state, target_position, target_quat),
                                (FINGER_OPEN_M * (1.0 - closure))[None]])  # fmt: skip
        data = mjx.kinematics(self.mjx_model, self.simulate(state.pipeline_state, ctrl, cfg.n_substeps))
        info = {**info, "ee_target_position": target_position, "ee_target_quat": target_quat, "closure": closure}
        measures = self._measures(data, info)

        held_steps = jnp.where(measures["held"], info["held_steps"] + 1.0, 0.0)
        success = (held_steps >= cfg.hold_steps).astype(jnp.float32)
        knocked = (~measures["held"] & (measures["tool_speed_m_s"] > cfg.knock_speed_m_s)).astype(jnp.float32)
        lost = (~self.in_workspace(measures["handle_position"])).astype(jnp.float32)
        info = {**info, "held_steps": held_steps, "rewards": self._reward_terms(measures, info["closure"], success, knocked)}
        weights = cfg.reward_weights
        reward = sum(weights[k] * info["rewards"][k] for k in REWARD_TERMS)
        return State(
            data,
            self._observations(data, measures, info),
            reward.astype(jnp.float32),
            jnp.maximum(success, lost),
            carry_over(state.metrics, self._metrics(measures, info, success, knocked, lost)),
            info,
        )

    # -- the Cartesian controller -------------------------------------------------

    def clip_to_workspace(self, position: jax.Array) -> jax.Array:
        """``position`` with z clipped to workspace_z_m, then pulled within workspace_radius_m of the centre."""
        low, high = self.config.workspace_z_m
        position = position.at[2].set(jnp.clip(position[2], low, high))
        offset = position - self._workspace_centre
        return self._workspace_centre + qmath.clip_norm(offset, self.config.workspace_radius_m)

    def in_workspace(self, position: jax.Array) -> jax.Array:
        low, high = self.config.workspace_z_m
        radius = jnp.linalg.norm(position - self._workspace_centre)
        return (radius <= self.config.workspace_radius_m) & (position[2] >= low) & (position[2] <= high)

    def ee_jacobian(self, data: mjx.Data) -> jax.Array:
        """(6, 7) geometric Jacobian of grasp_site over the arm joints: rows 0-2 linear
        (m/rad), 3-5 angular (world frame); hinge i: [a_i x (p - anchor_i); a_i]."""
        axes = data.xaxis[self._arm_joints]
        lever = data.site_xpos[self._ee_site] - data.xanchor[self._arm_joints]
        return jnp.concatenate([jnp.cross(axes, lever).T, axes.T])

    def joint_targets(self, data: mjx.Data, target_position: jax.Array, target_quat: jax.Array) -> jax.Array:
        """Arm servo targets q + dq: one damped least squares IK step toward the target pose."""
        cfg = self.config
        ee_position, ee_quat = self._site_pose(data, self._ee_site)
        error = jnp.concatenate([
            qmath.clip_norm(target_position - ee_position, cfg.ik_position_clip_m),
            qmath.clip_norm(qmath.quat_to_rotation_vector(qmath.quat_mul(target_quat, qmath.quat_conjugate(ee_quat))), cfg.ik_rotation_clip_rad),
        ])  # fmt: skip
        jacobian = self.ee_jacobian(data)
        gram = jacobian @ jacobian.T + cfg.ik_damping**2 * jnp.eye(6, dtype=jacobian.dtype)
        dq = jacobian.T @ qmath.solve_positive_definite(gram, error)
        return jnp.clip(data.qpos[:7] + dq, self._joint_low, self._joint_high)

    # -- the scripted expert ------------------------------------------------------

    def expert_action(self, state: State, key: jax.Array, pose_error: tuple[jax.Array, jax.Array] | None = None) -> jax.Array:
        """(7,) scripted action (module docstring), with N(0, (expert_noise / action_repeat)^2) added before clipping.

        ``pose_error`` = (position offset (3,) m, rotation vector (3,) rad, world frame): the
        expert perceives the handle at its position plus the offset, turned by the rotation
        (a perception error, li2025pirl Table 5; the physics is untouched); None: exactly."""
        cfg, info = self.config, state.info
        data = state.pipeline_state
        handle_position, handle_quat = self._site_pose(data, self._handle_site)
        ee_position, ee_quat = self._site_pose(data, self._ee_site)
        approach_axis = data.site_xmat[self._handle_site][:, 2]
        if pose_error is not None:
            offset_m, rotation_rad = pose_error
            error_quat = qmath.quat_from_rotation_vector(rotation_rad)
            handle_position = handle_position + offset_m
            handle_quat = qmath.quat_mul(error_quat, handle_quat)  # a zero error leaves every bit as it was
            approach_axis = qmath.quat_rotate(error_quat, approach_axis)
        relative = ee_position - handle_position
        depth = relative @ approach_axis
        lateral = jnp.linalg.norm(relative - depth * approach_axis)
        rotation_error = qmath.orientation_error_rad(ee_quat, handle_quat)
        distance = jnp.linalg.norm(relative)
        close = ((distance < 0.01) & (rotation_error < 0.1)) | ((info["closure"] > CLOSED_COMMAND) & (distance < 0.025))
        on_axis = (lateral < 0.01) & (rotation_error < 0.15)
        goal = handle_position - jnp.where(on_axis | close, 0.0, cfg.pregrasp_offset_m) * approach_axis
        # an action is held for action_repeat control steps: one decision moves the target that many steps
        move = qmath.scale_to_unit_box((goal - info["ee_target_position"]) / (cfg.position_step_m * cfg.action_repeat))
        turn = qmath.quat_to_rotation_vector(qmath.quat_mul(handle_quat, qmath.quat_conjugate(info["ee_target_quat"])))
        turn = qmath.scale_to_unit_box(turn / (cfg.rotation_step_rad * cfg.action_repeat))
        action = jnp.concatenate([move, turn, jnp.where(close, 1.0, -1.0)[None]])
        noise = cfg.expert_noise / cfg.action_repeat  # held for R control steps: the same error per decision as per step at R = 1
        return jnp.clip(action + noise * jax.random.normal(key, (ACTION_SIZE,)), -1.0, 1.0)

    # -- pieces -------------------------------------------------------------------

    @staticmethod
    def _site_pose(data: mjx.Data, site: int) -> tuple[jax.Array, jax.Array]:
        """(position, quaternion with w >= 0) of a site, world frame."""
        return data.site_xpos[site], qmath.quat_from_matrix(data.site_xmat[site])

    def pad_contacts(self, data: mjx.Data) -> jax.Array:
        """(2,) 1.0 where the left / right pad touches the handle (penetrating contact of the last substep)."""
        return self.touching(data, self._pad_touch).astype(jnp.float32)

    def _measures(self, data: mjx.Data, info) -> dict[str, jax.Array]:
        cfg = self.config
        handle_position, handle_quat = self._site_pose(data, self._handle_site)
        ee_position, ee_quat = self._site_pose(data, self._ee_site)
        approach_axis = data.site_xmat[self._handle_site][:, 2]
        pregrasp = handle_position - cfg.pregrasp_offset_m * approach_axis
        along = jnp.clip((ee_position - pregrasp) @ approach_axis, 0.0, cfg.pregrasp_offset_m)
        segment_distance = jnp.linalg.norm(ee_position - (pregrasp + along * approach_axis))
        position_error = jnp.linalg.norm(handle_position - ee_position)
        orientation_error = qmath.orientation_error_rad(ee_quat, handle_quat)
        pads = self.pad_contacts(data)
        held = (pads.sum() == 2.0) & (info["closure"] > CLOSED_COMMAND)
        at_handle = (position_error < cfg.grasp_distance_m) & (orientation_error < cfg.align_angle_rad)
        phase = jnp.where(held, 3, jnp.where(at_handle, 2, jnp.where(segment_distance < cfg.align_distance_m, 1, 0)))
        tool_quat = data.qpos[12:16]
        return {
            "handle_position": handle_position,
            "handle_quat": handle_quat,
            "ee_position": ee_position,
            "ee_quat": ee_quat,
            "segment_distance_m": segment_distance,
            "position_error_m": position_error,
            "orientation_error_rad": orientation_error,
            "orientation_error_vector": qmath.quat_to_rotation_vector(qmath.quat_mul(handle_quat, qmath.quat_conjugate(ee_quat))),
            "tool_velocity": data.qvel[9:12],
            "tool_angular_velocity": qmath.quat_rotate(qmath.quat_normalize(tool_quat), data.qvel[12:15]),
            "tool_speed_m_s": jnp.linalg.norm(data.qvel[9:12]),
            "pads": pads,
            "held": held,
            "phase": phase.astype(jnp.float32),
        }

    def _reward_terms(self, measures, closure, success, knocked) -> dict[str, jax.Array]:
        """The reward components (module docstring), float32 scalars."""
        grasping = measures["phase"] >= 2.0
        return {
            "approach": (measures["segment_distance_m"] + measures["position_error_m"]).astype(jnp.float32),
            "align": measures["orientation_error_rad"].astype(jnp.float32),
            "grasp": jnp.where(grasping, (closure + measures["pads"].sum()) / 3.0, 0.0).astype(jnp.float32),
            "hold": measures["held"].astype(jnp.float32),
            "success": success,
            "knocked": knocked,
        }

    def _metrics(self, measures, info, success, knocked, lost) -> dict[str, jax.Array]:
        drawn = jax.nn.one_hot(info["perturbation_level"], len(self.config.perturbation_levels), dtype=jnp.float32)
        return {
            "success": success,
            **{f"perturbation/level_{k}": drawn[k] for k in range(drawn.shape[0])},
            **{f"success/level_{k}": success * drawn[k] for k in range(drawn.shape[0])},
            "phase": measures["phase"],
            "position_error_m": measures["position_error_m"].astype(jnp.float32),
            "orientation_error_rad": measures["orientation_error_rad"].astype(jnp.float32),
            "tool_speed_m_s": measures["tool_speed_m_s"].astype(jnp.float32),
            "knocked": knocked,
            "lost": lost,
            "held_steps": info["held_steps"],
            **{f"reward/{k}": v for k, v in info["rewards"].items()},
        }

    def _observations(self, data: mjx.Data, measures, info) -> dict[str, jax.Array]:
        state = jnp.concatenate([
            measures["handle_position"], measures["handle_quat"], measures["ee_position"], measures["ee_quat"],
            (measures["phase"] / 3.0)[None],
        ])  # fmt: skip
        privileged = jnp.concatenate([
            state,
            measures["tool_velocity"],
            measures["tool_angular_velocity"],
            measures["handle_position"] - measures["ee_position"],
            measures["orientation_error_vector"],
            (data.qpos[7] + data.qpos[8])[None],
            info["closure"][None],
            measures["pads"],
            (info["held_steps"] / self.config.hold_steps)[None],
            info["ee_target_position"],
            info["ee_target_quat"],
            data.qpos[:7],
            data.qvel[:7],
        ])  # fmt: skip
        return {"state": state.astype(jnp.float32), "privileged_state": privileged.astype(jnp.float32)}


def _random_direction(rng: jax.Array) -> jax.Array:
    direction = jax.random.normal(rng, (3,))
    return direction / jnp.maximum(jnp.linalg.norm(direction), 1e-9)


def _random_vector(rng: jax.Array, max_norm: float) -> jax.Array:
    """A vector of uniformly random direction and norm uniform in [0, max_norm]."""
    direction_rng, norm_rng = jax.random.split(rng)
    return _random_direction(direction_rng) * jax.random.uniform(norm_rng, (), maxval=max_norm)










def _euler_xyz_quat(angles_rad: jax.Array) -> jax.Array:
    """Quaternion of Rz(c) Ry(b) Rx(a) for angles (a, b, c): turns about the fixed x, then y, then z axes."""
    x, y, z = (qmath.quat_from_axis_angle(jnp.eye(3)[i], angles_rad[i]) for i in range(3))
    return qmath.quat_mul(z, qmath.quat_mul(y, x))
