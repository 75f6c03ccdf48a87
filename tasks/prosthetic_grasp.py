"""Grasping and lifting objects with a prosthetic hand: ``prosthetic_grasp``.

Odeyemi et al. 2024 (``odeyemi2024prosthetic`` in docs/papers.md) train SAC, PPO and
DQN to grasp objects of several shapes with a prosthetic hand; their environment table
gives a 5-d action space, RGBD/depth observations, a shaped reward, discount 0.99, and
an episode that ends when the object is grasped (terminal) or at a time-out. Our scene
(``assets/prosthetic_grasp.xml`` and ``assets/prosthetic_hand.xml``, whose headers
describe the model): an underactuated five-finger hand (bebionic-like: each digit's
two joints coupled 1 : 1.1 by a joint equality, one position servo per digit, 10
finger joints and 5 finger actuators) on a wrist that slides in x, y, z over a table
and turns about the vertical; five objects (``OBJECT_NAMES``): a 50 mm box, an upright
cylinder, a sphere, a thin plate standing on its edge and a large box. Control at
25 Hz (``ctrl_dt_s``), physics at 100 Hz (``sim_dt_s``, 4 substeps; 200 Hz and 8 substeps
before issue 21, for throughput: the scene's header gives the measurements).

Objects. Each episode draws one object uniformly from ``objects`` (``reset``; or
``reset_with_object`` for a chosen one), stands it on the table at a uniformly random
position within +-``position_range_m`` of the table centre in x and y and a uniformly
random yaw within +-``yaw_range_rad``; the four others stay parked 1 m above the floor
far from the workspace with gravity compensated (their ``body_gravcomp`` is set to 1 at
every step from ``info["object_id"]``), so they touch nothing and are never seen.

Action: 5 values in [-1, 1] (clipped), velocity-like increments of five targets kept
in ``info["target"]``:
``a[0:3]`` move the wrist position target (x, y, z, world frame) by up to
``wrist_step_m`` per control step; ``a[3]`` turns the wrist yaw target by up to
``yaw_step_rad``; ``a[4]`` changes the grasp closure c in [0, 1] by up to
``grasp_step`` (c = 0 open, 1 closed; every digit's servo target is c times its full
closure, 1.6 rad: one closure synergy for the five finger actuators). Targets are
clipped to the joint ranges (wrist x, y in +-0.25 m, z in [0.025, 0.4] m, yaw +-1.6
rad). Increments, rather than absolute targets, make "do nothing" (a = 0) keep the
hand where it is, so the discrete actions below are the same controls.
``discrete_actions`` (class attribute, (11, 5), ``DISCRETE_ACTION_NAMES``): the
motion primitives +x, -x, +y, -y, up (+z), down (-z), rotate + (yaw +), rotate -,
close, open, stay; each is a full-scale increment (+-1) of one control, stay is all
zeros. DQN reads it through ``mjx_dex.agents.acting.discrete_action_table``.

Observations (float32): ``"proprio"`` (33) is what a prosthesis knows of itself: wrist
joint positions (x, y, z m, yaw rad) (4) and velocities (4); finger joint angles, (mcp,
pip) of th, if, mf, rf, lf (10) and velocities (10); the five targets (5). It holds
nothing of the object (no pose, identity, lift or hold progress), so a policy on
``"proprio"`` and ``"depth"`` perceives the object only through the wrist camera.
``"state"`` (54) = ``"proprio"``, then the object centre minus the hand's grasp centre
(site ``grasp_center``, 45 mm below the palm) in the world frame (3); object quaternion
(4); object linear and angular velocity (6); object one-hot over ``OBJECT_NAMES`` (5);
object lift above its resting height (1); height still to go, max(0, resting height +
``lift_height_m`` - height) (1); hold progress, consecutive lifted steps / ``hold_steps``
(1): an ablation that gives the policy the object's identity and exact pose, which a
prosthesis does not measure. ``"privileged_state"`` (73, the critics' input) adds the
five fingertip positions relative to the object centre (15), the object's half-extents
(3, m) and its mass (1, kg). With ``observation="state_depth"`` there is also
``"depth"``, an (H, W) = ``depth_resolution`` image from a wrist camera: rays are cast with
``mujoco.mjx.ray`` from the site ``palm_center`` (on the palm's underside, its z axis
pointing out of the palm, i.e. down when the wrist is level) through the centres of an
H x W grid of pixels spanning ``depth_fov_deg`` in both directions (a pinhole camera
looking along the site's z; image columns run along the palm's +x, towards the
fingers; rows along the site's y, the palm's -y); each value is the planar depth (the
hit distance times the cosine of the ray's angle to the camera axis) divided by
``depth_range_m`` and clipped to [0, 1]; a ray that hits nothing reads 1. Only geom
groups 0 and 2 are seen: the table (within 0.4 m of its centre), the objects and the
cylinder's ray proxy (MJX's ray has no cylinder function); the hand is in group 1, so it
never occludes the view. All observations, the depth included, are of the state after
the step (kinematics recomputed after the last substep).

Reward (``odeyemi2024prosthetic`` Section 3.5, our reading; the weights are the config's
one ``reward_scales`` section, also ``reward_weights``; the raw components are in
``info["rewards"]``; ``reward`` = sum over components of scale x component). The paper
names a distance penalty "to move the object towards the target position", a lift bonus
"when the arm lifts the object by the desired amount" and a random exploration
component. A distance penalty alone made hovering next to the object a local optimum
(issue 21: PPO and DQN brought the grasp centre within 1.5-1.8 cm of the object in 2 M
steps and never closed), since closing the hand on the object earned nothing until the
object was 0.1 m up. So the distance to the target is read in stages, each paying for
the next step towards it: reach the object, close on it, raise it:

- ``approach`` the distance (m) from the grasp centre to the object centre (scale < 0);
- ``grasp`` the fraction of the five digits touching the object (a penetrating contact of
  a digit's proximal or distal link with the object in the last substep): 0 while
  hovering, 1 for a full power grasp; it pays for closing on the object;
- ``height`` the height gained while held (m): min(max(lift, 0), ``lift_height_m``) while the
  thumb and at least one finger touch the object (an opposed grasp), else 0; it pays
  for every millimetre of the lift, not only for its end;
- ``lift`` 1 on each step where the object is lifted: its centre at least
  ``lift_height_m`` above its resting height and within ``held_distance_m`` of the
  grasp centre (so a flung object does not count); the paper's lift bonus;
- ``success`` 1 on the step the object has been lifted for ``hold_steps`` consecutive
  steps; the episode terminates there (``done`` = 1);
- ``exploration`` the paper's random exploration component read as a count-based novelty
  bonus 1 / sqrt(N), N the number of visits this episode (this step's included) to the
  cell of (wrist x, y, z, closure) the hand is in after the step: cubes of
  ``exploration_cell_m`` (0.05 m: 10 x 10 x 8 cells over the wrist's range) times two
  closure bins (target closure below or above 0.5), 1600 cells counted in
  ``info["visits"]`` (int32, reset with the episode: an episodic count, so a hand that
  stays put earns 1 / sqrt(N) less each step and one that goes somewhere new earns
  the full bonus). A pure function of the state (the table is part of it) and the
  action; the paper's "encourages the agent to take actions that it has not taken
  before", which zero-mean noise would not do in expectation.

Scales (``RewardScales``, per control step): approach -1 /m, grasp 0.5, height 5 /m (0.5
at the full lift), lift 1, success 200, exploration 0.05. Hovering with the grasp centre
1.6 cm from a box pays -0.016 (+ a decaying exploration bonus); a five-digit grasp pays
0.5 more, an opposed grasp raised the full height another 0.5, a lifted step another 1:
each stage pays more per step than the one before (along the scripted grasp of every
object: close 0.37-0.46, lift 0.68-0.83, hold 1.94-2.01 against hovering -0.010 to
-0.035; docs/tasks/prosthetic_grasp.md). The config refuses a success scale below
``episode_length`` x (lift + grasp + height x ``lift_height_m``), the most the dense terms
can pay in an episode, so no way of collecting them (lifting to just below the
threshold, dropping and relifting) pays more than finishing; and an exploration scale
above 0.1 x success / ``episode_length``, so novelty is worth at most a tenth of the
success bonus over an episode (default: at most 0.05 per step and 5 per episode, a
tenth of a five-digit grasp per step).

Metrics (float32 scalars): ``success``, ``object/NAME`` (1 if the episode drew object
NAME) and ``success/NAME`` (success times that) for every NAME of ``OBJECT_NAMES``, so
that batch means give per-object success rates (mean ``success/NAME`` over mean
``object/NAME``), ``lift_height_m``, ``object_id`` (index into ``OBJECT_NAMES``),
``palm_object_distance_m``, ``digits_touching`` (0-5), ``held_steps``, ``dropped`` (1 while
an object that was lifted this episode has fallen back below half the lift height), and
``reward/NAME`` for each component. Episodes end by success (terminal) or by the
EpisodeWrapper's time-out at ``episode_length`` steps (truncation).

Scripted grasp: ``expert_action(state)`` approaches (above the object, turned to its
narrow side, then down to the grasp height), closes, lifts 0.15 m and holds, reading
only the state (its phase from the targets in ``info["target"]``); it lifts every
object.
"""

import dataclasses
import math
from importlib import resources
from typing import Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_dex import math as qmath
from mjx_dex.config import check
from mjx_dex.domain import WrapperConfig
from mjx_dex.task import MjxTask, add_touch_sensors, PhysicsConfig, State, carry_over, check_action_shape, observation_slices

OBJECT_NAMES = ("box", "cylinder", "sphere", "thin_box", "large_box")
WRIST_JOINTS = ("wrist_x", "wrist_y", "wrist_z", "wrist_yaw")
DIGITS = ("th", "if", "mf", "rf", "lf")
FINGER_JOINTS = tuple(f"{d}_{j}" for d in DIGITS for j in ("mcp", "pip"))
ACTION_SIZE = 5
PROPRIO_FIELDS = (("wrist_qpos", 4), ("wrist_qvel", 4), ("finger_qpos", 10), ("finger_qvel", 10), ("target", 5))
"""The blocks of ``obs["proprio"]``, the first blocks of ``obs["state"]`` (module docstring)."""
STATE_FIELDS = PROPRIO_FIELDS + (
    ("object_to_grasp", 3), ("object_quat", 4), ("object_velocity", 6), ("object_one_hot", 5),
    ("lift", 1), ("height_to_go", 1), ("hold_progress", 1),
)  # fmt: skip
"""The blocks of ``obs["state"]`` in order, with their sizes (module docstring)."""
STATE_SLICES = observation_slices(STATE_FIELDS)
PROPRIO_SIZE = sum(size for _, size in PROPRIO_FIELDS)
STATE_SIZE = sum(size for _, size in STATE_FIELDS)
PRIVILEGED_SIZE = STATE_SIZE + 19
REWARD_TERMS = ("approach", "grasp", "height", "lift", "success", "exploration")
DEPTH_GEOMGROUP = (1, 0, 1, 0, 0, 0)
"""Geom groups the depth camera sees: 0 (table, objects) and 2 (ray proxies), not 1 (the hand)."""
CLOSURE_BINS = 2
"""Closure bins of the exploration count table: target closure below / at or above 0.5."""
PALM_CLEARANCE_M = 0.036
"""``expert_action`` closes with the palm origin this far above the object's top (its underside 12 mm above)."""
LIFT_MARGIN_M = 0.05
"""``expert_action`` raises the wrist target this far beyond ``lift_height_m``."""

DISCRETE_ACTION_NAMES = ("+x", "-x", "+y", "-y", "up", "down", "rotate+", "rotate-", "close", "open", "stay")
DISCRETE_ACTIONS = np.array(
    [
        [1, 0, 0, 0, 0], [-1, 0, 0, 0, 0],
        [0, 1, 0, 0, 0], [0, -1, 0, 0, 0],
        [0, 0, 1, 0, 0], [0, 0, -1, 0, 0],
        [0, 0, 0, 1, 0], [0, 0, 0, -1, 0],
        [0, 0, 0, 0, 1], [0, 0, 0, 0, -1],
        [0, 0, 0, 0, 0],
    ],
    np.float32,
)  # fmt: skip
"""Row i: the continuous action of discrete primitive ``DISCRETE_ACTION_NAMES[i]``."""


@dataclasses.dataclass(frozen=True)
class RewardScales:
    """Weight of each reward component (module docstring): ``reward = sum(scale * term)``."""

    approach: float = -1.0
    """Per metre of grasp-centre-to-object distance (a penalty: <= 0)."""
    grasp: float = 0.5
    """Per step with all five digits touching the object (times the fraction touching)."""
    height: float = 5.0
    """Per metre of height gained while held, up to lift_height_m (0.5 per step at 0.1 m)."""
    lift: float = 1.0
    """Per lifted step (the paper's lift bonus)."""
    success: float = 200.0
    """Once, at the terminal step; at least episode_length x (lift + grasp + height x lift_height_m)."""
    exploration: float = 0.05
    """Times the count bonus 1 / sqrt(N) (<= 1 per step); at most 0.1 x success / episode_length; 0 disables it."""

    def __post_init__(self):
        for name in ("grasp", "height", "lift", "success", "exploration"):
            check(getattr(self, name) >= 0, f"reward_scales.{name}", f"must be >= 0, got {getattr(self, name)}")
        check(self.approach <= 0, "reward_scales.approach", f"is a penalty scale, must be <= 0, got {self.approach}")


@dataclasses.dataclass(frozen=True)
class ProstheticGraspConfig(PhysicsConfig):
    """Configuration of ``prosthetic_grasp``. ``odeyemi2024prosthetic`` gives no numbers
    beyond its environment table (5-d action, depth observation, shaped reward, discount
    0.99); the values here are ours (module docstring)."""

    objects: tuple[str, ...] = OBJECT_NAMES
    """Objects drawn (uniformly) per episode, a subset of ``OBJECT_NAMES``."""
    observation: Literal["state", "state_depth"] = "state"
    """``state``: "proprio", "state" and "privileged_state"; ``state_depth`` adds the "depth" image."""
    ctrl_dt_s: float = 0.04
    """Control period, s (25 Hz)."""
    sim_dt_s: float = 0.01
    """Physics timestep, s; ctrl_dt_s must be a whole multiple of it (4 substeps; 0.005 gives 8)."""
    episode_length: int = 100
    """Control steps per episode before time-out (4 s; applied by the episode wrapper)."""
    lift_height_m: float = 0.1
    """Desired lift: the object's centre this far above its resting height, m."""
    hold_steps: int = 10
    """Consecutive lifted control steps for success (0.4 s)."""
    held_distance_m: float = 0.1
    """A lifted object counts only with its centre within this distance of the grasp centre, m."""
    position_range_m: float = 0.1
    """The object's x and y are drawn uniformly within +- this of the table centre, m."""
    yaw_range_rad: float = float(np.pi)
    """The object's yaw is drawn uniformly within +- this, rad."""
    wrist_start_m: tuple[float, float, float] = (0.0, 0.0, 0.25)
    """Wrist (palm centre) position at reset, m (yaw 0, hand open)."""
    wrist_step_m: float = 0.02
    """Wrist position target change per control step for an action of 1, m (0.5 m/s)."""
    yaw_step_rad: float = 0.1
    """Wrist yaw target change per control step for an action of 1, rad (2.5 rad/s)."""
    grasp_step: float = 0.08
    """Grasp closure change per control step for an action of 1 (closure in [0, 1]: 0.5 s to close)."""
    reward_scales: RewardScales = RewardScales()
    """The weights of the reward components, in one place (``--task.reward_scales.grasp 1``)."""
    exploration_cell_m: float = 0.05
    """Edge of the cubic wrist-position cells of the exploration count table, m."""
    depth_resolution: tuple[int, int] = (16, 16)
    """(H, W) pixels of the depth image."""
    depth_fov_deg: float = 60.0
    """Full field of view of the depth camera in both image directions, degrees."""
    depth_range_m: float = 0.5
    """Depth normalisation and maximum range, m: depth / range clipped to [0, 1]."""

    wrappers: WrapperConfig = WrapperConfig()
    """Domain randomisation, action EMA and observation history (``mjx_dex.domain``)."""

    def __post_init__(self):
        super().__post_init__()
        check(isinstance(self.objects, tuple) and len(self.objects) >= 1, "objects", f"needs a non-empty tuple of names from {list(OBJECT_NAMES)}, got {self.objects!r}")
        unknown = [name for name in self.objects if name not in OBJECT_NAMES]
        check(not unknown, "objects", f"{unknown} not in {list(OBJECT_NAMES)}")
        check(len(set(self.objects)) == len(self.objects), "objects", f"names repeat in {self.objects!r}")
        check(self.observation in ("state", "state_depth"), "observation", f"{self.observation!r} is not one of ['state', 'state_depth']")
        for name in ("ctrl_dt_s", "sim_dt_s", "lift_height_m", "held_distance_m", "wrist_step_m", "yaw_step_rad",
                     "grasp_step", "depth_range_m"):  # fmt: skip
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        substeps = self.ctrl_dt_s / self.sim_dt_s
        check(abs(substeps - round(substeps)) < 1e-6, "ctrl_dt_s", f"{self.ctrl_dt_s} is not a multiple of sim_dt_s={self.sim_dt_s}")
        check(self.episode_length >= 1, "episode_length", f"must be >= 1, got {self.episode_length}")
        check(self.hold_steps >= 1, "hold_steps", f"must be >= 1, got {self.hold_steps}")
        check(self.hold_steps <= self.episode_length, "hold_steps", f"{self.hold_steps} exceeds episode_length={self.episode_length}")
        check(self.lift_height_m <= 0.25, "lift_height_m", f"{self.lift_height_m} m is out of the wrist's reach (at most 0.25 m)")
        check(0.0 <= self.position_range_m <= 0.2, "position_range_m", f"must be in [0, 0.2] m (the wrist reaches +-0.25 m), got {self.position_range_m}")
        check(0.0 <= self.yaw_range_rad <= np.pi, "yaw_range_rad", f"must be in [0, pi], got {self.yaw_range_rad}")
        check(len(self.wrist_start_m) == 3, "wrist_start_m", f"needs (x, y, z), got {self.wrist_start_m!r}")
        x, y, z = self.wrist_start_m
        check(abs(x) <= 0.25 and abs(y) <= 0.25 and 0.15 <= z <= 0.4, "wrist_start_m",
              f"needs |x|, |y| <= 0.25 m and z in [0.15, 0.4] m (above every object), got {self.wrist_start_m}")  # fmt: skip
        check(isinstance(self.reward_scales, RewardScales), "reward_scales", f"needs a RewardScales, got {self.reward_scales!r}")
        scales = self.reward_scales
        dense = self.episode_length * (scales.lift + scales.grasp + scales.height * self.lift_height_m)
        check(scales.success >= dense, "reward_scales.success",
              f"{scales.success} pays less than the dense terms can in an episode: episode_length x (lift + grasp + "
              f"height x lift_height_m) = {dense:g}, so not finishing would pay more")  # fmt: skip
        novelty = 0.1 * scales.success / self.episode_length
        check(scales.exploration <= novelty, "reward_scales.exploration",
              f"{scales.exploration} exceeds 0.1 x success / episode_length = {novelty:g}: novelty would outweigh the task")  # fmt: skip
        check(0.0 < self.exploration_cell_m <= 0.4, "exploration_cell_m", f"must be in (0, 0.4] m, got {self.exploration_cell_m}")
        check(
            len(self.depth_resolution) == 2 and all(isinstance(n, int) and n >= 1 for n in self.depth_resolution),
            "depth_resolution",
            f"needs two positive integers (H, W), got {self.depth_resolution!r}",
        )
        check(0.0 < self.depth_fov_deg < 170.0, "depth_fov_deg", f"must be in (0, 170) degrees, got {self.depth_fov_deg}")

    @property
    def n_substeps(self) -> int:
        return round(self.ctrl_dt_s / self.sim_dt_s)

    @property
    def reward_weights(self) -> dict[str, float]:
        """``reward_scales`` as a dict: ``reward = sum(w[k] * info["rewards"][k])``."""
        return dataclasses.asdict(self.reward_scales)


class ProstheticGrasp(MjxTask):
    """Grasp and lift one of five objects with an underactuated prosthetic hand (module docstring)."""

    name = "prosthetic_grasp"
    discrete_actions = DISCRETE_ACTIONS
    discrete_action_names = DISCRETE_ACTION_NAMES

    def __init__(self, config: ProstheticGraspConfig = ProstheticGraspConfig()):
        self.config = config
        xml = resources.files("mjx_dex.tasks") / "assets" / "prosthetic_grasp.xml"
        # touches: each digit's proximal and distal link against each object
        touches = [(f"{digit}_{link}", name) for digit in DIGITS for link in ("proximal", "distal") for name in OBJECT_NAMES]
        with resources.as_file(xml) as path:
            spec = mujoco.MjSpec.from_file(str(path))
        add_touch_sensors(spec, touches)
        mj_model = spec.compile()
        mj_model.opt.timestep = config.sim_dt_s
        self._load_model(mj_model)
        obj = mujoco.mjtObj

        wrist_ids = [self.name_to_id(obj.mjOBJ_JOINT, name) for name in WRIST_JOINTS]
        finger_ids = [self.name_to_id(obj.mjOBJ_JOINT, name) for name in FINGER_JOINTS]
        self._wrist_qpos_adr = jnp.array(mj_model.jnt_qposadr[wrist_ids])
        self._wrist_qvel_adr = jnp.array(mj_model.jnt_dofadr[wrist_ids])
        self._finger_qpos_adr = jnp.array(mj_model.jnt_qposadr[finger_ids])
        self._finger_qvel_adr = jnp.array(mj_model.jnt_dofadr[finger_ids])
        # actuators: the four wrist servos, then one per digit
        actuator_joints = [self.name_to_id(obj.mjOBJ_JOINT, name) for name in (*WRIST_JOINTS, *(f"{d}_mcp" for d in DIGITS))]
        if mj_model.nu != len(actuator_joints) or list(mj_model.actuator_trnid[:, 0]) != actuator_joints:
            raise ValueError(f"{self.name}: the model's actuators are not the 4 wrist servos then the 5 digit servos")
        ctrl_low, ctrl_high = mj_model.actuator_ctrlrange.T
        self._target_low = jnp.array([*ctrl_low[:4], 0.0], jnp.float32)
        self._target_high = jnp.array([*ctrl_high[:4], 1.0], jnp.float32)
        self._finger_closed = jnp.array(ctrl_high[4:], jnp.float32)
        self._target_step = jnp.array([config.wrist_step_m] * 3 + [config.yaw_step_rad, config.grasp_step], jnp.float32)
        # the exploration count table: cubes of exploration_cell_m over the wrist's range, x closure bins
        self._cell_low = jnp.array(ctrl_low[:3], jnp.float32)
        self._cell_shape = (*(math.ceil((hi - lo) / config.exploration_cell_m - 1e-6) for lo, hi in zip(ctrl_low[:3], ctrl_high[:3])), CLOSURE_BINS)

        bodies = [self.name_to_id(obj.mjOBJ_BODY, name) for name in OBJECT_NAMES]
        joints = [self.name_to_id(obj.mjOBJ_JOINT, f"{name}_root") for name in OBJECT_NAMES]
        geoms = [self.name_to_id(obj.mjOBJ_GEOM, name) for name in OBJECT_NAMES]
        self._object_bodies = jnp.array(bodies)
        self._object_qpos_adr = jnp.array(mj_model.jnt_qposadr[joints])
        self._object_qvel_adr = jnp.array(mj_model.jnt_dofadr[joints])
        half_extents = np.array([_half_extents(mj_model, g) for g in geoms], np.float32)
        self._object_half_extents = jnp.array(half_extents)
        self._object_rest_height = jnp.array(half_extents[:, 2])  # every object stands on the table upright
        self._object_mass = jnp.array(mj_model.body_mass[bodies], jnp.float32)
        self._park_qpos = jnp.array(mj_model.qpos0)  # every object parked (the model's body positions)
        self._choices = jnp.array([OBJECT_NAMES.index(name) for name in config.objects], jnp.int32)
        gravcomp = np.array(mj_model.body_gravcomp)
        if np.any(gravcomp[bodies] != 1.0) or not np.all(gravcomp[1 : min(bodies)] == 1.0):
            raise ValueError(f"{self.name}: the model must compensate gravity on the hand and on every (parked) object")
        self._base_gravcomp = jnp.array(gravcomp)
        self._touch = self.touch_sensors(touches)
        self._touch_digit = jnp.array([DIGITS.index(link.rsplit("_", 1)[0]) for link, _ in touches], jnp.int32)
        self._touch_object = jnp.array([OBJECT_NAMES.index(name) for _, name in touches], jnp.int32)

        self._grasp_site = self.name_to_id(obj.mjOBJ_SITE, "grasp_center")
        self._camera_site = self.name_to_id(obj.mjOBJ_SITE, "palm_center")
        self._tip_sites = jnp.array([self.name_to_id(obj.mjOBJ_SITE, f"{d}_tip") for d in DIGITS])
        self._ray_directions = _pixel_directions(config.depth_resolution, config.depth_fov_deg)
        self._init_data = self.make_data()

    # -- the protocol -------------------------------------------------------------

    @property
    def action_size(self) -> int:
        return ACTION_SIZE

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        sizes = {"proprio": (PROPRIO_SIZE,), "state": (STATE_SIZE,), "privileged_state": (PRIVILEGED_SIZE,)}
        if self.config.observation == "state_depth":
            sizes["depth"] = tuple(self.config.depth_resolution)
        return sizes

    @property
    def reward_weights(self) -> dict[str, float]:
        """``reward = sum(w[k] * info["rewards"][k])`` exactly (the episode wrapper logs each part)."""
        return self.config.reward_weights

    def reset(self, rng: jax.Array) -> State:
        choice_rng, reset_rng = jax.random.split(rng)
        index = self._choices[jax.random.randint(choice_rng, (), 0, self._choices.shape[0])]
        return self.reset_with_object(reset_rng, index)

    def reset_with_object(self, rng: jax.Array, object_id: jax.Array) -> State:
        """``reset`` with the object chosen: ``object_id`` indexes ``OBJECT_NAMES`` (may be traced)."""
        cfg = self.config
        position_rng, yaw_rng = jax.random.split(rng)
        object_id = jnp.asarray(object_id, jnp.int32)
        xy = jax.random.uniform(position_rng, (2,), minval=-cfg.position_range_m, maxval=cfg.position_range_m)
        yaw = jax.random.uniform(yaw_rng, (), minval=-cfg.yaw_range_rad, maxval=cfg.yaw_range_rad)
        pose = jnp.concatenate([xy, self._object_rest_height[object_id][None], _yaw_quat(yaw)])
        qpos = jax.lax.dynamic_update_slice(self._park_qpos, pose, (self._object_qpos_adr[object_id],))
        target = jnp.array([*cfg.wrist_start_m, 0.0, 0.0], jnp.float32)
        qpos = qpos.at[self._wrist_qpos_adr].set(target[:4])
        data = self._init_data.replace(qpos=qpos, qvel=jnp.zeros(self.mjx_model.nv), ctrl=self._ctrl(target))
        data = mjx.kinematics(self.mjx_model, data)
        zero = jnp.zeros((), jnp.float32)
        # the start counts as the episode's first visit of its cell
        _, visits = self.count_bonus(jnp.zeros(math.prod(self._cell_shape), jnp.int32), self.visit_cell(data, target))
        info = {
            "object_id": object_id,
            "target": target,
            "held_steps": zero,
            "was_lifted": zero,
            "visits": visits,
            "rewards": {name: zero for name in REWARD_TERMS},
        }
        measures = self._measures(data, object_id)
        metrics = self._metrics(measures, info, success=zero, dropped=zero)
        return State(data, self._observations(data, measures, info), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        check_action_shape(action, self.action_size, self.name)
        cfg, info = self.config, state.info
        target = jnp.clip(info["target"] + jnp.clip(action, -1.0, 1.0) * self._target_step, self._target_low, self._target_high)
        object_id = info["object_id"]
        data = self.with_model(self.episode_model(object_id)).simulate(state.pipeline_state, self._ctrl(target), cfg.n_substeps)
        data = mjx.kinematics(self.mjx_model, data)
        measures = self._measures(data, object_id)

        lifted = (measures["lift_m"] >= cfg.lift_height_m) & (measures["palm_object_distance_m"] <= cfg.held_distance_m)
        held_steps = jnp.where(lifted, info["held_steps"] + 1.0, 0.0)
        success = (held_steps >= cfg.hold_steps).astype(jnp.float32)
        was_lifted = jnp.maximum(info["was_lifted"], lifted.astype(jnp.float32))
        dropped = was_lifted * (measures["lift_m"] < 0.5 * cfg.lift_height_m)
        novelty, visits = self.count_bonus(info["visits"], self.visit_cell(data, target))
        rewards = self._reward_terms(measures, lifted, success, novelty)
        weights = cfg.reward_weights
        reward = sum(weights[k] * rewards[k] for k in REWARD_TERMS)
        info = {
            **info,
            "target": target,
            "held_steps": held_steps.astype(jnp.float32),
            "was_lifted": was_lifted,
            "visits": visits,
            "rewards": rewards,
        }
        return State(
            data,
            self._observations(data, measures, info),
            reward.astype(jnp.float32),
            success,
            carry_over(state.metrics, self._metrics(measures, info, success, dropped.astype(jnp.float32))),
            info,
        )

    def expert_action(self, state: State) -> jax.Array:
        """(5,) scripted grasp, a function of ``state`` alone (module docstring): above the object
        with the hand open and the grasp axis (hand x) turned to the object's narrow side (the
        boxes' y axis for thin_box and large_box, either axis for the cube), down to the grasp
        height (palm origin ``PALM_CLEARANCE_M`` above the top), close once there, lift
        ``LIFT_MARGIN_M`` beyond ``lift_height_m`` once the closure target is full and the
        digits have stopped, hold. Once closing, the wrist's x, y and yaw targets stay where
        they are; the closure target and the wrist's z target carry the phase."""
        cfg, info, data = self.config, state.info, state.pipeline_state
        object_id, target = info["object_id"], info["target"]
        position, quat = self.object_pose(data, object_id)
        yaw = 2.0 * jnp.arctan2(quat[3], quat[0])
        half_turn = _wrap_angle(yaw + jnp.pi / 2, jnp.pi)
        grasp_yaw = jnp.stack([_wrap_angle(yaw, jnp.pi / 2), 0.0, 0.0, half_turn, half_turn])[object_id]
        grasp_z = 2.0 * self._object_rest_height[object_id] + PALM_CLEARANCE_M
        wrist = data.qpos[self._wrist_qpos_adr]
        off_axis = jnp.linalg.norm(wrist[:2] - position[:2])
        aligned = (off_axis < 0.005) & (jnp.abs(wrist[2] - grasp_z) < 0.003) & (jnp.abs(_wrap_angle(wrist[3] - grasp_yaw, 2 * jnp.pi)) < 0.05)
        closing = target[4] > 0.0
        settled = (target[4] >= 1.0) & (jnp.max(jnp.abs(data.qvel[self._finger_qvel_adr])) < 0.5)
        lifting = closing & (settled | (target[2] > grasp_z + 0.005))
        reach = jnp.stack([position[0], position[1], jnp.where(off_axis > 0.01, grasp_z + 0.08, grasp_z), grasp_yaw, aligned.astype(jnp.float32)])
        hold = target.at[2].set(jnp.where(lifting, grasp_z + cfg.lift_height_m + LIFT_MARGIN_M, grasp_z)).at[4].set(1.0)
        wanted = jnp.where(closing, hold, reach)
        return jnp.clip((wanted - target) / self._target_step, -1.0, 1.0)

    # -- pieces -------------------------------------------------------------------

    def episode_model(self, object_id: jax.Array) -> mjx.Model:
        """The model with gravity on for object ``object_id`` only (the parked ones float)."""
        gravcomp = self._base_gravcomp.at[self._object_bodies].set(1.0)
        gravcomp = gravcomp.at[self._object_bodies[object_id]].set(0.0)
        return self.mjx_model.replace(body_gravcomp=gravcomp)

    def _reward_terms(self, measures, lifted, success, novelty) -> dict[str, jax.Array]:
        """The raw reward components (module docstring), float32 scalars."""
        touching = measures["digits_touching"]
        held = (touching[0] > 0) & (jnp.sum(touching[1:]) > 0)  # the thumb opposes at least one finger
        return {
            "approach": measures["palm_object_distance_m"].astype(jnp.float32),
            "grasp": jnp.mean(touching).astype(jnp.float32),
            "height": (held * jnp.clip(measures["lift_m"], 0.0, self.config.lift_height_m)).astype(jnp.float32),
            "lift": lifted.astype(jnp.float32),
            "success": success,
            "exploration": novelty,
        }

    def visit_cell(self, data: mjx.Data, target: jax.Array) -> jax.Array:
        """Index into ``info["visits"]`` of the cell of the wrist position (m) and the closure target."""
        shape = jnp.array(self._cell_shape)
        cube = jnp.floor((data.qpos[self._wrist_qpos_adr[:3]] - self._cell_low) / self.config.exploration_cell_m).astype(jnp.int32)
        cell = jnp.concatenate([cube, (target[4] >= 0.5).astype(jnp.int32)[None]])
        cell = jnp.clip(cell, 0, shape - 1)
        return jnp.sum(cell * jnp.cumprod(shape[::-1])[::-1] // shape)

    @staticmethod
    def count_bonus(visits: jax.Array, cell: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(1 / sqrt(N), visits with ``cell``'s count N raised by one): the exploration term of a
        visit to ``cell`` (module docstring), float32, in (0, 1]."""
        visits = visits.at[cell].add(1)
        return jax.lax.rsqrt(visits[cell].astype(jnp.float32)), visits

    def _ctrl(self, target: jax.Array) -> jax.Array:
        """Actuator controls: the wrist targets, then closure x full closure for every digit."""
        return jnp.concatenate([target[:4], target[4] * self._finger_closed])

    def object_pose(self, data: mjx.Data, object_id: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(position, unit quaternion) of object ``object_id``."""
        pose = jax.lax.dynamic_slice(data.qpos, (self._object_qpos_adr[object_id],), (7,))
        return pose[:3], qmath.quat_normalize(pose[3:])

    def digits_touching(self, data: mjx.Data, object_id: jax.Array) -> jax.Array:
        """(5,) float32, 1 where the digit (``DIGITS`` order) touches object ``object_id``: a
        penetrating contact of its proximal or distal link with the object in the last substep."""
        touches = self.touching(data, self._touch) & (self._touch_object == object_id)
        return jnp.zeros(len(DIGITS), jnp.float32).at[self._touch_digit].max(touches.astype(jnp.float32))

    def _measures(self, data: mjx.Data, object_id: jax.Array) -> dict[str, jax.Array]:
        position, quat = self.object_pose(data, object_id)
        velocity = jax.lax.dynamic_slice(data.qvel, (self._object_qvel_adr[object_id],), (6,))
        lift = position[2] - self._object_rest_height[object_id]
        grasp_center = data.site_xpos[self._grasp_site]
        return {
            "object_position": position,
            "object_quat": quat,
            "object_velocity": velocity,
            "object_to_grasp": position - grasp_center,
            "palm_object_distance_m": jnp.linalg.norm(position - grasp_center),
            "lift_m": lift,
            "height_to_go_m": jnp.maximum(self.config.lift_height_m - lift, 0.0),
            "digits_touching": self.digits_touching(data, object_id),
        }

    def _metrics(self, measures, info, success, dropped) -> dict[str, jax.Array]:
        drawn = jax.nn.one_hot(info["object_id"], len(OBJECT_NAMES), dtype=jnp.float32)
        success = success.astype(jnp.float32)
        return {
            "success": success,
            **{f"object/{name}": drawn[i] for i, name in enumerate(OBJECT_NAMES)},
            **{f"success/{name}": success * drawn[i] for i, name in enumerate(OBJECT_NAMES)},
            "lift_height_m": measures["lift_m"].astype(jnp.float32),
            "object_id": info["object_id"].astype(jnp.float32),
            "palm_object_distance_m": measures["palm_object_distance_m"].astype(jnp.float32),
            "digits_touching": jnp.sum(measures["digits_touching"]),
            "held_steps": info["held_steps"].astype(jnp.float32),
            "dropped": dropped.astype(jnp.float32),
            **{f"reward/{k}": v for k, v in info["rewards"].items()},
        }

    def _observations(self, data: mjx.Data, measures, info) -> dict[str, jax.Array]:
        object_id = info["object_id"]
        proprio = jnp.concatenate([
            data.qpos[self._wrist_qpos_adr],
            data.qvel[self._wrist_qvel_adr],
            data.qpos[self._finger_qpos_adr],
            data.qvel[self._finger_qvel_adr],
            info["target"],
        ])  # fmt: skip
        state = jnp.concatenate([
            proprio,
            measures["object_to_grasp"],
            measures["object_quat"],
            measures["object_velocity"],
            jax.nn.one_hot(object_id, len(OBJECT_NAMES)),
            measures["lift_m"][None],
            measures["height_to_go_m"][None],
            (info["held_steps"] / self.config.hold_steps)[None],
        ])  # fmt: skip
        tips = (data.site_xpos[self._tip_sites] - measures["object_position"]).reshape(-1)
        privileged = jnp.concatenate([state, tips, self._object_half_extents[object_id], self._object_mass[object_id][None]])
        obs = {"proprio": proprio.astype(jnp.float32), "state": state.astype(jnp.float32), "privileged_state": privileged.astype(jnp.float32)}
        if self.config.observation == "state_depth":
            obs["depth"] = self.depth_image(data)
        return obs

    def depth_image(self, data: mjx.Data) -> jax.Array:
        """(H, W) normalised planar depth from the wrist camera (module docstring)."""
        cfg = self.config
        origin = data.site_xpos[self._camera_site]
        directions = self._ray_directions @ data.site_xmat[self._camera_site].T
        cast = lambda direction: mjx.ray(self.mjx_model, data, origin, direction, geomgroup=DEPTH_GEOMGROUP)[0]
        distance = jax.vmap(cast)(directions)
        planar = jnp.where(distance >= 0.0, distance * self._ray_directions[:, 2], cfg.depth_range_m)
        return jnp.clip(planar / cfg.depth_range_m, 0.0, 1.0).reshape(cfg.depth_resolution).astype(jnp.float32)


def _half_extents(mj_model: mujoco.MjModel, geom: int) -> tuple[float, float, float]:
    """Half-extents (x, y, z) of a box, upright cylinder or sphere geom in its own frame."""
    size, kind = mj_model.geom_size[geom], mj_model.geom_type[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return tuple(size)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return (size[0], size[0], size[1])
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return (size[0],) * 3
    raise ValueError(f"prosthetic_grasp: object geom {mj_model.geom(geom).name!r} has an unsupported type {kind}")


def _pixel_directions(resolution: tuple[int, int], fov_deg: float) -> jax.Array:
    """(H * W, 3) unit ray directions through the pixel centres, camera frame (z = optical axis)."""
    height, width = resolution
    half = math.tan(math.radians(fov_deg) / 2.0)
    rows = (2.0 * (np.arange(height) + 0.5) / height - 1.0) * half
    cols = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * half
    y, x = np.meshgrid(rows, cols, indexing="ij")
    directions = np.stack([x, y, np.ones_like(x)], axis=-1).reshape(-1, 3)
    return jnp.array(directions / np.linalg.norm(directions, axis=-1, keepdims=True), jnp.float32)


def _wrap_angle(angle: jax.Array, period: float) -> jax.Array:
    """``angle`` wrapped into [-period / 2, period / 2)."""
    return (angle + period / 2) % period - period / 2


def _yaw_quat(angle_rad: jax.Array) -> jax.Array:
    return qmath.quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), angle_rad)
