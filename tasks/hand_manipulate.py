"""In-hand reorientation with a five-finger hand: ``hand_block`` and ``hand_egg`` (tams2018inhand).

Gymnasium-Robotics HandManipulateBlock/Egg semantics on our own MJCF hand
(``assets/five_finger_hand.xml``): 24 joints, 20 position actuators, 25 Hz control.
An action in [-1, 1]^20 is mapped linearly onto each actuator's ctrlrange (absolute
joint targets, Gymnasium's default; ``action_mode="absolute"``), or, with
``action_mode="relative"``, moves each joint target by at most ``relative_action_scale_rad``
per control step from the last one (clipped to the ctrlrange; OpenAI's Dactyl and MuJoCo
Playground's LEAP hand act this way), and the observation then carries the targets. A goal
orientation is drawn per episode:

- ``rotate_z``: the resting orientation turned by a random angle about world z (with
  ``goal_yaw_range_rad`` < pi: the object's starting orientation turned by at most that);
- ``rotate_parallel``: as ``rotate_z``, after one of the 24 axis-aligned cube rotations;
- ``xyz``: a uniformly random orientation;
- ``full``: ``xyz`` plus a goal position in a box around the resting position.

Success: orientation error < ``rotation_threshold_rad`` (and position error <
``position_threshold_m`` for ``full``). An object falling ``drop_height_m`` below its
resting height is dropped and terminates the episode.

Rewards (``info["rewards"]``): ``ext`` is tams2018inhand eq. (1) with the sign read as a
penalty (``mjx_dex.rewards.goal_reward``) and the quaternion difference taken as the
sign-aligned Euclidean one, ||q (-) q*||^2 = 2 - 2|<q, q*>| in [0, 2]; ``full`` adds
``position_weight_per_m`` times the position error. A drop costs ``drop_penalty``
in ``ext``: its default, 200, exceeds the largest possible loss of holding on for a
whole 100-step episode (2 per step), so ending the episode by dropping never pays.
``hand`` is eq. (2) against ``precision_grasp_posture``. ``reward`` =
``ext_weight * ext + hand_weight * hand``.

Observations: ``"state"`` (72) = hand joint angles (24) and velocities (24), object
position relative to its resting position (3), object quaternion (4), object linear
and angular velocity (6), goal quaternion (4), rotation from object to goal
R_obj^-1 R_goal (4), goal position minus object position (3); with relative actions
(92) the joint targets mapped onto [-1, 1] (20) follow. ``"privileged_state"`` (87, or
107) adds the five fingertip positions relative to the object centre (15); fingertip
positions come from the last physics substep's kinematics.
"""

import dataclasses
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
from mjx_dex.rewards import goal_reward, posture_reward
from mjx_dex.task import MjxTask, PhysicsConfig, State, carry_over, check_action_shape

HAND_JOINTS = (
    "WRJ1", "WRJ0",
    "FFJ3", "FFJ2", "FFJ1", "FFJ0",
    "MFJ3", "MFJ2", "MFJ1", "MFJ0",
    "RFJ3", "RFJ2", "RFJ1", "RFJ0",
    "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0",
    "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
)  # fmt: skip
FINGERTIP_SITES = ("ffdistal_tip", "mfdistal_tip", "rfdistal_tip", "lfdistal_tip", "thdistal_tip")
KNUCKLE_GEOMS = ("ffknuckle_collision", "mfknuckle_collision", "rfknuckle_collision", "lfknuckle_collision", "palm_collision_thumb_base")
"""The knuckles' and the palm's thumb-base collision capsules: their object pairs are ``knuckle_contacts``."""
NUM_ACTUATORS = 20

# Actuated joint targets (rad) in actuator order WRJ1, WRJ0, FFJ3-1, MFJ3-1, RFJ3-1,
# LFJ4-1, THJ4-0: fingers half flexed, thumb opposed to the index and middle fingertips.
PRECISION_GRASP_POSTURE = (
    0.0, 0.0,
    0.0, 0.55, 0.5,
    0.0, 0.55, 0.5,
    0.0, 0.55, 0.5,
    0.2, 0.0, 0.55, 0.5,
    0.5, 1.0, 0.0, 0.3, -0.4,
)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class HandManipulateConfig(PhysicsConfig):
    """Configuration of ``hand_block`` / ``hand_egg``; defaults follow Gymnasium-Robotics."""

    object: Literal["block", "egg"] = "block"
    """Object to reorient: a 50 mm cube (71 g) or an egg-shaped ellipsoid (151 g)."""
    variant: Literal["rotate_z", "rotate_parallel", "xyz", "full"] = "rotate_z"
    """Goal distribution (module docstring)."""
    ctrl_dt_s: float = 0.04
    """Control period (25 Hz)."""
    sim_dt_s: float = 0.01
    """Physics timestep; ctrl_dt_s must be a whole multiple of it."""
    knuckle_contacts: bool = True
    """Collide the object with the 4 knuckle capsules and the palm's thumb-base capsule
    (``KNUCKLE_GEOMS``, assets/five_finger_hand.xml), as the paper's hand does. False drops those
    5 pairs for throughput: on the 2-core CPU they cost about 8% (``hand_block``) and 18%
    (``hand_egg``) of bare ``mjx.step`` env steps/s at 1024 envs (docs/performance.md,
    "Contacts a grasp reaches")."""
    jacobian: Literal["sparse", "dense"] = "sparse"
    """MJX constraint jacobian. Sparse avoids a second batched LAPACK Cholesky per step,
    which deadlocks jaxlib 0.10.2 on CPU (see assets/hand_block.xml); dense may be faster on GPU."""
    episode_length: int = 100
    """Control steps per episode before truncation (used by the episode wrapper)."""
    rotation_threshold_rad: float = 0.1
    position_threshold_m: float = 0.01
    success_bonus: float = 2.0
    """tams2018inhand eq. (1): reward when the goal is reached."""
    drop_penalty: float = 200.0
    """Subtracted from r_ext when the object is dropped (module docstring)."""
    drop_height_m: float = 0.04
    """The object counts as dropped once its centre is this far below its resting height."""
    position_weight_per_m: float = 10.0
    """``full`` only: r_ext penalty per metre of position error."""
    ext_weight: float = 1.0
    hand_weight: float = 0.05
    precision_grasp_posture: tuple[float, ...] = PRECISION_GRASP_POSTURE
    """tams2018inhand eq. (2) reference A_center (rad), one value per actuator."""
    resample_goal_on_success: bool = False
    """False: one goal per episode (Gymnasium). True: a new goal each time one is reached (Dactyl)."""
    initial_joint_noise_rad: float = 0.05
    initial_position_noise_m: float = 0.005
    goal_position_range_m: float = 0.03
    """``full`` only: goal position drawn within +- this of the resting position (x, y) and [0, this] in z."""
    goal_yaw_range_rad: float = float(np.pi)
    """``rotate_z`` only: pi draws the goal yaw uniformly (Gymnasium); less draws it within
    +- this of the object's starting yaw (of the goal just reached, with resample_goal_on_success)."""

    action_mode: Literal["absolute", "relative"] = "absolute"
    """How an action sets the joint targets (module docstring)."""
    relative_action_scale_rad: float = 0.1
    """``relative`` only: the largest change of a joint target per control step (rad), at action +-1."""

    wrappers: WrapperConfig = WrapperConfig()
    """Domain randomisation, action EMA and observation history (``mjx_dex.domain``)."""

    def __post_init__(self):
        super().__post_init__()
        check(self.object in ("block", "egg"), "object", f"{self.object!r} is not one of ['block', 'egg']")
        variants = ("rotate_z", "rotate_parallel", "xyz", "full")
        check(self.variant in variants, "variant", f"{self.variant!r} is not one of {list(variants)}")
        check(self.jacobian in ("sparse", "dense"), "jacobian", f"{self.jacobian!r} is not one of ['sparse', 'dense']")
        modes = ("absolute", "relative")
        check(self.action_mode in modes, "action_mode", f"{self.action_mode!r} is not one of {list(modes)}")
        check(self.relative_action_scale_rad > 0, "relative_action_scale_rad", f"must be > 0, got {self.relative_action_scale_rad}")
        check(isinstance(self.knuckle_contacts, bool), "knuckle_contacts", f"must be true or false, got {self.knuckle_contacts!r}")
        for name in ("ctrl_dt_s", "sim_dt_s", "rotation_threshold_rad", "position_threshold_m", "drop_height_m"):
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        substeps = self.ctrl_dt_s / self.sim_dt_s
        check(abs(substeps - round(substeps)) < 1e-6, "ctrl_dt_s", f"{self.ctrl_dt_s} is not a multiple of sim_dt_s={self.sim_dt_s}")
        check(0 < self.goal_yaw_range_rad <= np.pi, "goal_yaw_range_rad", f"must be in (0, pi], got {self.goal_yaw_range_rad}")
        check(self.episode_length >= 1, "episode_length", f"must be >= 1, got {self.episode_length}")
        for name in ("success_bonus", "drop_penalty", "position_weight_per_m", "ext_weight", "hand_weight",
                     "initial_joint_noise_rad", "initial_position_noise_m", "goal_position_range_m"):  # fmt: skip
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        check(
            len(self.precision_grasp_posture) == NUM_ACTUATORS,
            "precision_grasp_posture",
            f"needs {NUM_ACTUATORS} values (one per actuator), got {len(self.precision_grasp_posture)}",
        )

    @property
    def n_substeps(self) -> int:
        return round(self.ctrl_dt_s / self.sim_dt_s)


class HandManipulate(MjxTask):
    """Reorient a block or an egg to a goal orientation in a five-finger hand."""

    def __init__(self, config: HandManipulateConfig = HandManipulateConfig()):
        self.config = config
        self.name = f"hand_{config.object}"
        xml = resources.files("mjx_dex.tasks") / "assets" / f"hand_{config.object}.xml"
        with resources.as_file(xml) as path:
            spec = mujoco.MjSpec.from_file(str(path))
        if not config.knuckle_contacts:
            for pair in [p for p in spec.pairs if {p.geomname1, p.geomname2} & set(KNUCKLE_GEOMS)]:
                spec.delete(pair)
        mj_model = spec.compile()
        mj_model.opt.timestep = config.sim_dt_s
        mj_model.opt.jacobian = {"sparse": mujoco.mjtJacobian.mjJAC_SPARSE, "dense": mujoco.mjtJacobian.mjJAC_DENSE}[
            config.jacobian
        ]
        self._load_model(mj_model)

        joint_ids = [self.name_to_id(mujoco.mjtObj.mjOBJ_JOINT, name) for name in HAND_JOINTS]
        self._hand_qpos_adr = jnp.array(mj_model.jnt_qposadr[joint_ids])
        self._hand_qvel_adr = jnp.array(mj_model.jnt_dofadr[joint_ids])
        self._actuated_qpos_adr = jnp.array(mj_model.jnt_qposadr[mj_model.actuator_trnid[:, 0]])
        object_joint = self.name_to_id(mujoco.mjtObj.mjOBJ_JOINT, "object_root")
        self._object_qpos_adr = int(mj_model.jnt_qposadr[object_joint])
        self._object_qvel_adr = int(mj_model.jnt_dofadr[object_joint])
        self._fingertip_site_ids = jnp.array([self.name_to_id(mujoco.mjtObj.mjOBJ_SITE, s) for s in FINGERTIP_SITES])
        self._joint_low = jnp.array(mj_model.jnt_range[joint_ids, 0])
        self._joint_high = jnp.array(mj_model.jnt_range[joint_ids, 1])
        if mj_model.nu != NUM_ACTUATORS:
            raise ValueError(f"{self.name}: expected {NUM_ACTUATORS} actuators in the model, found {mj_model.nu}")

        key_id = self.name_to_id(mujoco.mjtObj.mjOBJ_KEY, "cup")
        self._key_qpos = jnp.array(mj_model.key_qpos[key_id])
        self._key_ctrl = jnp.array(mj_model.key_ctrl[key_id])
        self._rest_position = self._key_qpos[self._object_qpos_adr : self._object_qpos_adr + 3]
        self._rest_quat = self._key_qpos[self._object_qpos_adr + 3 : self._object_qpos_adr + 7]
        center, half_range = self.actuator_ctrl_range()
        self._ctrl_center, self._ctrl_half_range = jnp.array(center), jnp.array(half_range)
        self._reference_posture = jnp.array(config.precision_grasp_posture)
        self._cube_rotations = qmath.cube_rotation_quats()
        self._init_data = self.make_data()

    # -- the protocol -------------------------------------------------------------

    @property
    def action_size(self) -> int:
        return NUM_ACTUATORS

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        targets = NUM_ACTUATORS if self.config.action_mode == "relative" else 0
        return {"state": (72 + targets,), "privileged_state": (87 + targets,)}

    @property
    def reward_weights(self) -> dict[str, float]:
        """``reward = sum(w[k] * info["rewards"][k])`` exactly (the episode wrapper logs each part)."""
        return {"ext": self.config.ext_weight, "hand": self.config.hand_weight}

    def reset(self, rng: jax.Array) -> State:
        joint_rng, pose_rng, yaw_rng, goal_rng, next_rng = jax.random.split(rng, 5)
        cfg = self.config
        hand_qpos = self._key_qpos[self._hand_qpos_adr] + cfg.initial_joint_noise_rad * jax.random.normal(
            joint_rng, (len(HAND_JOINTS),)
        )
        hand_qpos = jnp.clip(hand_qpos, self._joint_low, self._joint_high)
        object_position = self._rest_position + cfg.initial_position_noise_m * jax.random.uniform(
            pose_rng, (3,), minval=-1.0, maxval=1.0
        ) * jnp.array([1.0, 1.0, 0.0])
        object_quat = qmath.quat_mul(self._yaw_quat(yaw_rng), self._rest_quat)
        goal_quat, goal_position = self._sample_goal(goal_rng, object_quat)

        qpos = self._key_qpos.at[self._hand_qpos_adr].set(hand_qpos)
        qpos = qpos.at[self._object_qpos_adr : self._object_qpos_adr + 7].set(
            jnp.concatenate([object_position, object_quat])
        )
        data = self._init_data.replace(
            qpos=qpos,
            qvel=jnp.zeros(self.mjx_model.nv),
            ctrl=self._key_ctrl,
            mocap_quat=goal_quat[None],
        )
        data = mjx.kinematics(self.mjx_model, data)
        info = {
            "rng": next_rng,
            "goal_quat": goal_quat,
            "goal_position": goal_position,
            "consecutive_successes": jnp.zeros((), jnp.float32),
            "rewards": {"ext": jnp.zeros((), jnp.float32), "hand": jnp.zeros((), jnp.float32)},
        }
        measures = self._measures(data, goal_quat, goal_position)
        metrics = self._metrics(measures, info, dropped=jnp.zeros((), bool), reached=jnp.zeros((), bool))
        zero = jnp.zeros((), jnp.float32)
        return State(data, self._observations(data, measures, goal_quat, goal_position), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        check_action_shape(action, self.action_size, self.name)
        cfg = self.config
        action = jnp.clip(action, -1.0, 1.0)
        if cfg.action_mode == "relative":
            low, high = self._ctrl_center - self._ctrl_half_range, self._ctrl_center + self._ctrl_half_range
            ctrl = jnp.clip(state.pipeline_state.ctrl + cfg.relative_action_scale_rad * action, low, high)
        else:
            ctrl = self._ctrl_center + action * self._ctrl_half_range
        data = self.simulate(state.pipeline_state, ctrl, cfg.n_substeps)
        goal_quat, goal_position = state.info["goal_quat"], state.info["goal_position"]
        measures = self._measures(data, goal_quat, goal_position)

        reached = measures["orientation_error_rad"] < cfg.rotation_threshold_rad
        goal_distance = measures["quaternion_distance_sq"]
        if cfg.variant == "full":
            reached &= measures["position_error_m"] < cfg.position_threshold_m
            goal_distance = goal_distance + cfg.position_weight_per_m * measures["position_error_m"]
        dropped = measures["object_position"][2] < self._rest_position[2] - cfg.drop_height_m

        ext = goal_reward(reached, goal_distance, cfg.success_bonus) - cfg.drop_penalty * dropped
        hand = posture_reward(data.qpos[self._actuated_qpos_adr], self._reference_posture)
        rewards = {"ext": ext.astype(jnp.float32), "hand": hand.astype(jnp.float32)}
        reward = cfg.ext_weight * rewards["ext"] + cfg.hand_weight * rewards["hand"]

        rng, goal_rng = jax.random.split(state.info["rng"])
        if cfg.resample_goal_on_success:
            new_quat, new_position = self._sample_goal(goal_rng, goal_quat)
            goal_quat = jnp.where(reached, new_quat, goal_quat)
            goal_position = jnp.where(reached, new_position, goal_position)
            successes = state.info["consecutive_successes"] + reached
        else:
            successes = jnp.where(reached, state.info["consecutive_successes"] + 1.0, 0.0)
        data = data.replace(mocap_quat=goal_quat[None])
        info = carry_over(state.info, {
            "rng": rng,
            "goal_quat": goal_quat,
            "goal_position": goal_position,
            "consecutive_successes": successes.astype(jnp.float32),
            "rewards": rewards,
        })  # fmt: skip
        return State(
            data,
            self._observations(data, measures, goal_quat, goal_position),
            reward.astype(jnp.float32),
            dropped.astype(jnp.float32),
            carry_over(state.metrics, self._metrics(measures, info, dropped, reached)),
            info,
        )

    # -- pieces -------------------------------------------------------------------

    def _yaw_quat(self, rng: jax.Array, range_rad: float = np.pi) -> jax.Array:
        angle = jax.random.uniform(rng, (), minval=-range_rad, maxval=range_rad)
        return qmath.quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), angle)

    def _sample_goal(self, rng: jax.Array, around_quat: jax.Array) -> tuple[jax.Array, jax.Array]:
        """A goal (quaternion, position); ``rotate_z`` with ``goal_yaw_range_rad`` < pi turns
        ``around_quat`` (the object's start, or the goal just reached) by at most that."""
        yaw_rng, face_rng, free_rng, position_rng = jax.random.split(rng, 4)
        variant = self.config.variant
        if variant == "rotate_z" and self.config.goal_yaw_range_rad < np.pi:
            goal_quat = qmath.quat_mul(self._yaw_quat(yaw_rng, self.config.goal_yaw_range_rad), around_quat)
        elif variant == "rotate_z":
            goal_quat = qmath.quat_mul(self._yaw_quat(yaw_rng), self._rest_quat)
        elif variant == "rotate_parallel":
            face = self._cube_rotations[jax.random.randint(face_rng, (), 0, 24)]
            goal_quat = qmath.quat_mul(self._yaw_quat(yaw_rng), qmath.quat_mul(face, self._rest_quat))
        else:
            goal_quat = qmath.random_quat(free_rng)
        goal_position = self._rest_position
        if variant == "full":
            extent = self.config.goal_position_range_m
            offset = jax.random.uniform(position_rng, (3,), minval=jnp.array([-extent, -extent, 0.0]), maxval=extent)
            goal_position = goal_position + offset
        return goal_quat, goal_position

    def _measures(self, data: mjx.Data, goal_quat: jax.Array, goal_position: jax.Array) -> dict[str, jax.Array]:
        position = data.qpos[self._object_qpos_adr : self._object_qpos_adr + 3]
        quat = qmath.quat_normalize(data.qpos[self._object_qpos_adr + 3 : self._object_qpos_adr + 7])
        position_error = jnp.linalg.norm(goal_position - position) if self.config.variant == "full" else jnp.zeros(())
        return {
            "object_position": position,
            "object_quat": quat,
            "orientation_error_rad": qmath.orientation_error_rad(quat, goal_quat),
            "quaternion_distance_sq": qmath.quaternion_distance_squared(quat, goal_quat),
            "position_error_m": position_error,
        }

    def _metrics(self, measures, info, dropped, reached) -> dict[str, jax.Array]:
        return {
            "success": reached.astype(jnp.float32),
            "consecutive_successes": info["consecutive_successes"],
            "orientation_error_rad": measures["orientation_error_rad"].astype(jnp.float32),
            "position_error_m": measures["position_error_m"].astype(jnp.float32),
            "dropped": dropped.astype(jnp.float32),
            "reward/ext": info["rewards"]["ext"],
            "reward/hand": info["rewards"]["hand"],
        }

    def _observations(self, data: mjx.Data, measures, goal_quat: jax.Array, goal_position: jax.Array) -> dict[str, jax.Array]:
        position, quat = measures["object_position"], measures["object_quat"]
        object_velocity = data.qvel[self._object_qvel_adr : self._object_qvel_adr + 6]
        state = jnp.concatenate(
            [
                data.qpos[self._hand_qpos_adr],
                data.qvel[self._hand_qvel_adr],
                position - self._rest_position,
                quat,
                object_velocity,
                goal_quat,
                qmath.relative_rotation(quat, goal_quat),
                goal_position - position,
            ]
            + ([(data.ctrl - self._ctrl_center) / self._ctrl_half_range] if self.config.action_mode == "relative" else [])
        )
        fingertips = (data.site_xpos[self._fingertip_site_ids] - position).reshape(-1)
        return {
            "state": state.astype(jnp.float32),
            "privileged_state": jnp.concatenate([state, fingertips]).astype(jnp.float32),
        }
