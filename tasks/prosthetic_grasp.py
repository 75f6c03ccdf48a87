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
25 Hz (``ctrl_dt_s``), physics at 200 Hz (``sim_dt_s``, 8 substeps).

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

Observations (float32): ``"state"`` (54) = wrist joint positions (x, y, z m, yaw rad)
(4) and velocities (4); finger joint angles, (mcp, pip) of th, if, mf, rf, lf (10) and
velocities (10); the five targets (5); object centre minus the hand's grasp centre
(site ``grasp_center``, 45 mm below the palm) in the world frame (3); object
quaternion (4); object linear and angular velocity (6); object one-hot over
``OBJECT_NAMES`` (5); object lift above its resting height (1); height still to go,
max(0, resting height + ``lift_height_m`` - height) (1); hold progress, consecutive
lifted steps / ``hold_steps`` (1). ``"privileged_state"`` (73) adds the five fingertip
positions relative to the object centre (15), the object's half-extents (3, m) and its
mass (1, kg). With ``observation="state_depth"`` there is also ``"depth"``, an
(H, W) = ``depth_resolution`` image from a wrist camera: rays are cast with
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
one ``reward_scales`` section, the components are in ``info["rewards"]``, and
``reward`` = sum over components of scale x component):

- ``lift`` 1 on each step where the object is lifted: its centre at least
  ``lift_height_m`` above its resting height and within ``held_distance_m`` of the
  grasp centre (so a flung object does not count); the paper's lift bonus "when the arm
  lifts the object by the desired amount";
- ``success`` 1 on the step the object has been lifted for ``hold_steps`` consecutive
  steps; the episode terminates there (``done`` = 1). Its default scale, 100, is at
  least ``episode_length`` x the ``lift`` scale, so collecting lift bonuses while never
  finishing pays less than finishing;
- ``distance`` the distance (m) from the grasp centre to the object centre plus the
  height still to go (above): the paper's distance penalty "to move the object towards
  the target position" (negative scale);
- ``exploration`` the paper's "random exploration component": a standard normal draw
  from the key ``info["rng"]`` carried in the state (split at every step), i.e. a pure
  function of (state, action, key), zero-mean (it leaves expected returns unchanged)
  and reproducible: the same reset key and actions give the same rewards. Scale 0
  disables it.

Metrics (float32 scalars): ``success``, ``object/NAME`` (1 if the episode drew object
NAME) and ``success/NAME`` (success times that) for every NAME of ``OBJECT_NAMES``, so
that batch means give per-object success rates (mean ``success/NAME`` over mean
``object/NAME``), ``lift_height_m``, ``object_id`` (index into ``OBJECT_NAMES``),
``palm_object_distance_m``, ``held_steps``, ``dropped`` (1 while an object that was
lifted this episode has fallen back below half the lift height), and
``reward/NAME`` for each component. Episodes end by success (terminal) or by the
EpisodeWrapper's time-out at ``episode_length`` steps (truncation).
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
from mjx_dex.task import MjxTask, State, check_action_shape

OBJECT_NAMES = ("box", "cylinder", "sphere", "thin_box", "large_box")
WRIST_JOINTS = ("wrist_x", "wrist_y", "wrist_z", "wrist_yaw")
DIGITS = ("th", "if", "mf", "rf", "lf")
FINGER_JOINTS = tuple(f"{d}_{j}" for d in DIGITS for j in ("mcp", "pip"))
ACTION_SIZE = 5
STATE_FIELDS = (
    ("wrist_qpos", 4), ("wrist_qvel", 4), ("finger_qpos", 10), ("finger_qvel", 10), ("target", 5),
    ("object_to_grasp", 3), ("object_quat", 4), ("object_velocity", 6), ("object_one_hot", 5),
    ("lift", 1), ("height_to_go", 1), ("hold_progress", 1),
)  # fmt: skip
"""The blocks of ``obs["state"]`` in order, with their sizes (module docstring)."""
STATE_SLICES = {name: slice(int(start), int(start) + size) for (name, size), start in zip(STATE_FIELDS, np.cumsum([0] + [n for _, n in STATE_FIELDS]))}
STATE_SIZE = sum(size for _, size in STATE_FIELDS)
PRIVILEGED_SIZE = STATE_SIZE + 19
REWARD_TERMS = ("lift", "success", "distance", "exploration")
DEPTH_GEOMGROUP = (1, 0, 1, 0, 0, 0)
"""Geom groups the depth camera sees: 0 (table, objects) and 2 (ray proxies), not 1 (the hand)."""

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

    lift: float = 1.0
    """Per lifted step."""
    success: float = 100.0
    """Once, at the terminal step; at least episode_length x lift, so finishing pays most."""
    distance: float = -1.0
    """Per metre of grasp-centre-to-object distance plus height still to go (a penalty: <= 0)."""
    exploration: float = 0.01
    """Times a standard normal draw; 0 disables the term."""

    def __post_init__(self):
        for name in ("lift", "success", "exploration"):
            check(getattr(self, name) >= 0, f"reward_scales.{name}", f"must be >= 0, got {getattr(self, name)}")
        check(self.distance <= 0, "reward_scales.distance", f"is a penalty scale, must be <= 0, got {self.distance}")


@dataclasses.dataclass(frozen=True)
class ProstheticGraspConfig:
    """Configuration of ``prosthetic_grasp``. ``odeyemi2024prosthetic`` gives no numbers
    beyond its environment table (5-d action, depth observation, shaped reward, discount
    0.99); the values here are ours (module docstring)."""

    objects: tuple[str, ...] = OBJECT_NAMES
    """Objects drawn (uniformly) per episode, a subset of ``OBJECT_NAMES``."""
    observation: Literal["state", "state_depth"] = "state"
    """``state``: "state" and "privileged_state"; ``state_depth`` adds the "depth" image."""
    ctrl_dt_s: float = 0.04
    """Control period, s (25 Hz)."""
    sim_dt_s: float = 0.005
    """Physics timestep, s; ctrl_dt_s must be a whole multiple of it (8 substeps)."""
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
    """The weights of the reward components, in one place (``--task.reward_scales.lift 2``)."""
    depth_resolution: tuple[int, int] = (16, 16)
    """(H, W) pixels of the depth image."""
    depth_fov_deg: float = 60.0
    """Full field of view of the depth camera in both image directions, degrees."""
    depth_range_m: float = 0.5
    """Depth normalisation and maximum range, m: depth / range clipped to [0, 1]."""

    wrappers: WrapperConfig = WrapperConfig()
    """Domain randomisation, action EMA and observation history (``mjx_dex.domain``)."""

    def __post_init__(self):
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
        with resources.as_file(xml) as path:
            mj_model = mujoco.MjModel.from_xml_path(str(path))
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

        self._grasp_site = self.name_to_id(obj.mjOBJ_SITE, "grasp_center")
        self._camera_site = self.name_to_id(obj.mjOBJ_SITE, "palm_center")
        self._tip_sites = jnp.array([self.name_to_id(obj.mjOBJ_SITE, f"{d}_tip") for d in DIGITS])
        self._ray_directions = _pixel_directions(config.depth_resolution, config.depth_fov_deg)
        self._init_data = mjx.make_data(self.mjx_model)

    # -- the protocol -------------------------------------------------------------

    @property
    def action_size(self) -> int:
        return ACTION_SIZE

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        sizes = {"state": (STATE_SIZE,), "privileged_state": (PRIVILEGED_SIZE,)}
        if self.config.observation == "state_depth":
            sizes["depth"] = tuple(self.config.depth_resolution)
        return sizes

    def reset(self, rng: jax.Array) -> State:
        choice_rng, reset_rng = jax.random.split(rng)
        index = self._choices[jax.random.randint(choice_rng, (), 0, self._choices.shape[0])]
        return self.reset_with_object(reset_rng, index)

    def reset_with_object(self, rng: jax.Array, object_id: jax.Array) -> State:
        """``reset`` with the object chosen: ``object_id`` indexes ``OBJECT_NAMES`` (may be traced)."""
        cfg = self.config
        position_rng, yaw_rng, next_rng = jax.random.split(rng, 3)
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
        info = {
            "rng": next_rng,
            "object_id": object_id,
            "target": target,
            "held_steps": zero,
            "was_lifted": zero,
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
        rng, exploration_rng = jax.random.split(info["rng"])
        rewards = self._reward_terms(measures, lifted, success, exploration_rng, action)
        weights = cfg.reward_weights
        reward = sum(weights[k] * rewards[k] for k in REWARD_TERMS)
        info = {
            **info,
            "rng": rng,
            "target": target,
            "held_steps": held_steps.astype(jnp.float32),
            "was_lifted": was_lifted,
            "rewards": rewards,
        }
        return State(
            data,
            self._observations(data, measures, info),
            reward.astype(jnp.float32),
            success,
            self._metrics(measures, info, success, dropped.astype(jnp.float32)),
            info,
        )

    # -- pieces -------------------------------------------------------------------

    def episode_model(self, object_id: jax.Array) -> mjx.Model:
        """The model with gravity on for object ``object_id`` only (the parked ones float)."""
        gravcomp = self._base_gravcomp.at[self._object_bodies].set(1.0)
        gravcomp = gravcomp.at[self._object_bodies[object_id]].set(0.0)
        return self.mjx_model.replace(body_gravcomp=gravcomp)

    def _reward_terms(self, measures, lifted, success, exploration_rng, action) -> dict[str, jax.Array]:
        """The reward components (module docstring), float32 scalars."""
        return {
            "lift": lifted.astype(jnp.float32),
            "success": success,
            "distance": (measures["palm_object_distance_m"] + measures["height_to_go_m"]).astype(jnp.float32),
            "exploration": self.exploration_term(exploration_rng, action),
        }

    @staticmethod
    def exploration_term(rng: jax.Array, action: jax.Array) -> jax.Array:
        """The paper's random exploration component: a standard normal draw from ``rng``.

        Zero-mean and independent of ``action`` (kept in the signature: the component is a
        pure function of the state's key and the action), so it changes no expected return."""
        del action
        return jax.random.normal(rng, (), jnp.float32)

    def _ctrl(self, target: jax.Array) -> jax.Array:
        """Actuator controls: the wrist targets, then closure x full closure for every digit."""
        return jnp.concatenate([target[:4], target[4] * self._finger_closed])

    def object_pose(self, data: mjx.Data, object_id: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(position, unit quaternion) of object ``object_id``."""
        pose = jax.lax.dynamic_slice(data.qpos, (self._object_qpos_adr[object_id],), (7,))
        return pose[:3], qmath.quat_normalize(pose[3:])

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
            "held_steps": info["held_steps"].astype(jnp.float32),
            "dropped": dropped.astype(jnp.float32),
            **{f"reward/{k}": v for k, v in info["rewards"].items()},
        }

    def _observations(self, data: mjx.Data, measures, info) -> dict[str, jax.Array]:
        object_id = info["object_id"]
        state = jnp.concatenate([
            data.qpos[self._wrist_qpos_adr],
            data.qvel[self._wrist_qvel_adr],
            data.qpos[self._finger_qpos_adr],
            data.qvel[self._finger_qvel_adr],
            info["target"],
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
        obs = {"state": state.astype(jnp.float32), "privileged_state": privileged.astype(jnp.float32)}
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


def _yaw_quat(angle_rad: jax.Array) -> jax.Array:
    return qmath.quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), angle_rad)
