"""Kinesthetic in-hand rotation of eccentric-CoM cylinders (ahn2025kinesthetic): ``kinesthetic_rotate``.

A 16-DoF four-finger hand (``assets/four_finger_hand.xml``), palm down, holds an
upright cylinder (radius 25 mm, height 80 mm) under the palm and turns it about the
vertical to a goal orientation. Each episode draws one object of the configured set
(its mass and CoM offset are per-episode model parameters, so a vmapped batch
simulates a different object in every environment). Control at 30 Hz: sim dt 1/120 s,
4 substeps; 150 control steps = one 5 s rollout.

Action (ahn2025kinesthetic Section II-A-2): a relative joint-target command a_t in [-1, 1]^16,
filtered a~_t = eta a_t + (1 - eta) a~_{t-1} (a~_0 = 0, eta = 0.035), then
q~_{t+1} = q~_t + ``action_scale_rad`` a~_t, clipped to the joint ranges; q~ is the
position actuators' target.

Goals: the first goal is the initial orientation turned about world z by a random
angle of magnitude in [``goal_increment_min_rad``, ``goal_increment_max_rad``] and
random sign; each time the orientation error falls below ``rotation_threshold_rad``
the success is counted and the next goal is the current one turned again the same
way. ``metrics["successes"]`` at the end of a rollout is the seed's measure (number
of successful goal orientations per 5 s rollout).

Reward (ahn2025kinesthetic eq. 1), r = sum_i w_i r_i with the terms in ``info["rewards"]``:
``rotation`` 1 / (orientation error + ``rotation_epsilon_rad``) (alignment);
``fall`` 1 when the object falls (its centre more than ``fall_distance_m`` from
where it started; the episode terminates); ``table_contact`` 1 while the
cylinder's lowest point is within ``table_contact_m`` of the table;
``velocity`` min(||omega_object||^2, ``velocity_penalty_cap_rad2_s2``) (rad^2/s^2; bounded
because a contact impulse can fling the object at hundreds of rad/s, and one such
step, unbounded, outweighs whole batches of episodes in PPO's value loss); ``distance`` 1 - error / pi (the
normalised pose distance, rising toward the goal); ``goal`` 1 on each success.
The seed gives no weights or exact forms; these are our reading, weights in the
config (penalties have negative weights).

Observations (ahn2025kinesthetic Table I), ``"state"``: joint angles (16), object position
relative to its start (3) and quaternion (4), goal quaternion (4), delta rotation
R_goal^-1 R_t (4), fingertip positions relative to the palm centre (4 x 3) and
quaternions (4 x 4), previous joint target q~_t (16): 75 values (the seed's
``proprio`` size); ``observation="proprio_kin"`` appends the F/T differences
(Delta o_t, Delta o_{t-1}, Delta o_{t-2}) (36), 111 values. o_t holds the
three-axis reading of each finger's base sensor: the force along the link (Fz, N,
times ``force_scale_per_n``) and the two bending torques (Tx, Ty, N m, times
``torque_scale_per_nm``), of the last physics substep; Delta o_t = o_t - o_{t-1} is
clipped to +-``kinesthetic_clip`` (the seed's o_t in [-1.5, 1.5]^12). The reset
computes kinematics only (the training stack draws a fresh reset every step, so its
cost counts), hence no forces: Delta o_1 = 0. The PCA
variant (36 -> 18) is the agent's: ``PPOConfig.pca_input_size = 36``.
``"privileged_state"`` (137) = the proprio_kin state, hand joint velocities (16),
object linear and angular velocity (6), object mass (kg) and CoM offset (m, 3).

Object sets (ahn2025kinesthetic Fig. 4 and 7; the figures' exact CoM positions are not in the
text, so these are our reading, with r = 15 mm radial and d = 25 mm axial offsets
in the object frame, z along the cylinder axis):

- ``train`` (9): 50, 100, 150 g x CoM at the centre, (r/2, 0, -d/2), (0, -r/2, d/2);
- ``unseen_mass`` (6): 80 g and 300 g x the same three CoMs;
- ``unseen_com`` (12): 100 g, CoM t (r, 0, d) and t (0, r, d) for
  t in {-1, -2/3, -1/3, 1/3, 2/3, 1} (from [-r, 0, -d] to [r, 0, d] and from
  [0, -r, -d] to [0, r, d]).

The paper's unseen-CoM set also has 12 objects, but three of them are training objects
(Fig. 7 (c): "twelve test objects, including three known objects"; 15 novel objects in
all with the six of unseen mass). Ours are 12 novel configurations: the text gives no
training CoM coordinates, our reading of the training CoMs (centre and half offsets) puts
none of them on the two lines, and moving them there would change ``train`` and
``unseen_mass`` under the committed GPU result (docs/results/kinesthetic/). So our
``unseen_com`` score is over 12 novel objects where the paper's is over 9 novel and 3
known ones: ours is the harder test, and the known objects' score is the ``train`` row.

The inertia of every object is that of a uniform cylinder of its mass about its CoM.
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
from mjx_dex.task import MjxTask, PhysicsConfig, State, carry_over, check_action_shape

HAND_JOINTS = (
    "if_mcp", "if_rot", "if_pip", "if_dip",
    "mf_mcp", "mf_rot", "mf_pip", "mf_dip",
    "rf_mcp", "rf_rot", "rf_pip", "rf_dip",
    "th_cmc", "th_axl", "th_mcp", "th_ipl",
)  # fmt: skip
FINGERS = ("if", "mf", "rf", "th")
NUM_ACTUATORS = 16
KINESTHETIC_SIZE = 36
PROPRIO_SIZE = 75

COM_RADIAL_M = 0.015
COM_AXIAL_M = 0.025
_TRAIN_COMS = ((0.0, 0.0, 0.0), (COM_RADIAL_M / 2, 0.0, -COM_AXIAL_M / 2), (0.0, -COM_RADIAL_M / 2, COM_AXIAL_M / 2))
_UNSEEN_COM_STEPS = (-1.0, -2.0 / 3.0, -1.0 / 3.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
OBJECT_SETS: dict[str, tuple[tuple[float, tuple[float, float, float]], ...]] = {
    "train": tuple((mass, com) for mass in (0.05, 0.10, 0.15) for com in _TRAIN_COMS),
    "unseen_mass": tuple((mass, com) for mass in (0.08, 0.30) for com in _TRAIN_COMS),
    "unseen_com": tuple((0.10, (t * COM_RADIAL_M, 0.0, t * COM_AXIAL_M)) for t in _UNSEEN_COM_STEPS)
    + tuple((0.10, (0.0, t * COM_RADIAL_M, t * COM_AXIAL_M)) for t in _UNSEEN_COM_STEPS),
}
"""(mass_kg, CoM offset in the object frame (m)) of every object of each set."""


@dataclasses.dataclass(frozen=True)
class KinestheticRotateConfig(PhysicsConfig):
    """Configuration of ``kinesthetic_rotate``; defaults follow ahn2025kinesthetic where it gives numbers."""

    object_set: Literal["train", "unseen_mass", "unseen_com"] = "train"
    observation: Literal["proprio", "proprio_kin"] = "proprio_kin"
    """``proprio`` (75 values) or ``proprio_kin`` (+ 36 F/T differences); module docstring."""
    ctrl_dt_s: float = 1.0 / 30.0
    sim_dt_s: float = 1.0 / 120.0
    episode_length: int = 150
    """Control steps per rollout (5 s)."""
    ema_eta: float = 0.035
    """ahn2025kinesthetic: a~_t = eta a_t + (1 - eta) a~_{t-1}."""
    action_scale_rad: float = 0.05
    """Joint-target change per control step for a filtered action of 1."""
    rotation_threshold_rad: float = 0.3
    goal_increment_min_rad: float = float(np.pi / 8)
    goal_increment_max_rad: float = float(np.pi / 4)
    rotation_epsilon_rad: float = 0.1
    fall_distance_m: float = 0.05
    table_contact_m: float = 0.001
    force_scale_per_n: float = 1.0
    torque_scale_per_nm: float = 10.0
    kinesthetic_clip: float = 1.5
    initial_joint_noise_rad: float = 0.02
    rotation_weight: float = 0.1
    fall_weight: float = -20.0
    table_contact_weight: float = -0.5
    velocity_weight: float = -0.05
    velocity_penalty_cap_rad2_s2: float = 100.0
    """The velocity term saturates at this ||omega||^2 (10 rad/s)."""
    distance_weight: float = 1.0
    goal_weight: float = 10.0

    wrappers: WrapperConfig = WrapperConfig(object_mass_scale=(1.0, 1.0))
    """Domain randomisation, action EMA and observation history (``mjx_dex.domain``); the object set draws each episode's mass itself (``object_set``), so its mass is not scaled by default."""

    def __post_init__(self):
        super().__post_init__()
        check(self.object_set in OBJECT_SETS, "object_set", f"{self.object_set!r} is not one of {list(OBJECT_SETS)}")
        check(self.observation in ("proprio", "proprio_kin"), "observation",
              f"{self.observation!r} is not one of ['proprio', 'proprio_kin'] (the PCA variant is PPOConfig.pca_input_size)")  # fmt: skip
        for name in ("ctrl_dt_s", "sim_dt_s", "action_scale_rad", "rotation_threshold_rad", "rotation_epsilon_rad",
                     "fall_distance_m", "velocity_penalty_cap_rad2_s2", "force_scale_per_n", "torque_scale_per_nm", "kinesthetic_clip"):  # fmt: skip
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        substeps = self.ctrl_dt_s / self.sim_dt_s
        check(abs(substeps - round(substeps)) < 1e-6, "ctrl_dt_s", f"{self.ctrl_dt_s} is not a multiple of sim_dt_s={self.sim_dt_s}")
        check(self.episode_length >= 1, "episode_length", f"must be >= 1, got {self.episode_length}")
        check(0.0 < self.ema_eta <= 1.0, "ema_eta", f"must be in (0, 1], got {self.ema_eta}")
        check(
            0.0 <= self.goal_increment_min_rad <= self.goal_increment_max_rad <= np.pi,
            "goal_increment_max_rad",
            f"need 0 <= goal_increment_min_rad <= goal_increment_max_rad <= pi, got "
            f"{self.goal_increment_min_rad}, {self.goal_increment_max_rad}",
        )
        for name in ("table_contact_m", "initial_joint_noise_rad"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")

    @property
    def n_substeps(self) -> int:
        return round(self.ctrl_dt_s / self.sim_dt_s)


class KinestheticRotate(MjxTask):
    """Rotate an eccentric-CoM cylinder under a palm-down four-finger hand (module docstring)."""

    name = "kinesthetic_rotate"

    def __init__(self, config: KinestheticRotateConfig = KinestheticRotateConfig()):
        self.config = config
        xml = resources.files("mjx_dex.tasks") / "assets" / "kinesthetic_rotate.xml"
        with resources.as_file(xml) as path:
            mj_model = mujoco.MjModel.from_xml_path(str(path))
        mj_model.opt.timestep = config.sim_dt_s
        self._load_model(mj_model)
        if mj_model.nu != NUM_ACTUATORS:
            raise ValueError(f"{self.name}: expected {NUM_ACTUATORS} actuators in the model, found {mj_model.nu}")

        obj = mujoco.mjtObj
        joint_ids = [self.name_to_id(obj.mjOBJ_JOINT, name) for name in HAND_JOINTS]
        self._hand_qpos_adr = jnp.array(mj_model.jnt_qposadr[joint_ids])
        self._hand_qvel_adr = jnp.array(mj_model.jnt_dofadr[joint_ids])
        self._joint_low = jnp.array(mj_model.jnt_range[joint_ids, 0])
        self._joint_high = jnp.array(mj_model.jnt_range[joint_ids, 1])
        object_joint = self.name_to_id(obj.mjOBJ_JOINT, "cylinder_root")
        self._object_qpos_adr = int(mj_model.jnt_qposadr[object_joint])
        self._object_qvel_adr = int(mj_model.jnt_dofadr[object_joint])
        self._object_body = self.name_to_id(obj.mjOBJ_BODY, "cylinder")
        radius_m, half_height_m = mj_model.geom_size[self.name_to_id(obj.mjOBJ_GEOM, "cylinder")][:2]
        self._object_radius_m, self._object_half_height_m = float(radius_m), float(half_height_m)
        self._palm_center = jnp.array(self._site_position(mj_model, "palm_center"))

        def sensor(name: str, offset: int = 0) -> int:
            return int(mj_model.sensor_adr[self.name_to_id(obj.mjOBJ_SENSOR, name)]) + offset

        # (Fz, Tx, Ty) of each finger's base sensor, and their scales
        self._ft_adr = jnp.array(
            [[sensor(f"{f}_force", 2), sensor(f"{f}_torque", 0), sensor(f"{f}_torque", 1)] for f in FINGERS]
        ).reshape(-1)
        self._ft_scale = jnp.tile(jnp.array([config.force_scale_per_n, config.torque_scale_per_nm, config.torque_scale_per_nm]), len(FINGERS))
        self._tip_sites = jnp.array([self.name_to_id(obj.mjOBJ_SITE, f"{f}_tip") for f in FINGERS])

        key_id = self.name_to_id(obj.mjOBJ_KEY, "grasp")
        self._key_qpos = jnp.array(mj_model.key_qpos[key_id])
        self._key_ctrl = jnp.array(mj_model.key_ctrl[key_id])
        self._start_position = self._key_qpos[self._object_qpos_adr : self._object_qpos_adr + 3]
        self._start_quat = self._key_qpos[self._object_qpos_adr + 3 : self._object_qpos_adr + 7]
        masses, coms = zip(*OBJECT_SETS[config.object_set])
        self._set_mass_kg = jnp.array(masses, jnp.float32)
        self._set_com_m = jnp.array(coms, jnp.float32)
        self._init_data = self.make_data()

    @staticmethod
    def _site_position(mj_model: mujoco.MjModel, name: str) -> np.ndarray:
        data = mujoco.MjData(mj_model)
        mujoco.mj_kinematics(mj_model, data)
        return data.site(name).xpos.copy()

    # -- the protocol -------------------------------------------------------------

    @property
    def action_size(self) -> int:
        return NUM_ACTUATORS

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        state = PROPRIO_SIZE + (KINESTHETIC_SIZE if self.config.observation == "proprio_kin" else 0)
        return {"state": (state,), "privileged_state": (PROPRIO_SIZE + KINESTHETIC_SIZE + 26,)}

    @property
    def reward_weights(self) -> dict[str, float]:
        """The w_i of ``reward = sum(w[k] * info["rewards"][k])`` (module docstring; the episode wrapper logs each part)."""
        cfg = self.config
        return {
            "rotation": cfg.rotation_weight, "fall": cfg.fall_weight, "table_contact": cfg.table_contact_weight,
            "velocity": cfg.velocity_weight, "distance": cfg.distance_weight, "goal": cfg.goal_weight,
        }  # fmt: skip

    def with_objects(self, mass_kg: jax.Array, com_m: jax.Array) -> "KinestheticRotate":
        """Copy of this task drawing its objects from another table ((n,) masses, (n, 3) CoMs).

        The table may be traced, so one compiled evaluation serves every object set."""
        clone = self.with_model(self.mjx_model)
        clone._set_mass_kg, clone._set_com_m = jnp.asarray(mass_kg, jnp.float32), jnp.asarray(com_m, jnp.float32)
        return clone

    def object_model(self, mass_kg: jax.Array, com_m: jax.Array) -> mjx.Model:
        """The model with the cylinder's mass, CoM offset (object frame) and uniform-cylinder inertia."""
        radius, half_height = self._object_radius_m, self._object_half_height_m
        lateral = mass_kg * (3.0 * radius**2 + (2.0 * half_height) ** 2) / 12.0
        inertia = jnp.stack([lateral, lateral, mass_kg * radius**2 / 2.0])
        model, body = self.mjx_model, self._object_body
        return model.replace(
            body_mass=model.body_mass.at[body].set(mass_kg),
            body_ipos=model.body_ipos.at[body].set(com_m),
            body_inertia=model.body_inertia.at[body].set(inertia),
        )

    def reset(self, rng: jax.Array) -> State:
        cfg = self.config
        joint_rng, yaw_rng, object_rng, goal_rng, next_rng = jax.random.split(rng, 5)
        hand_qpos = self._key_qpos[self._hand_qpos_adr] + cfg.initial_joint_noise_rad * jax.random.normal(
            joint_rng, (NUM_ACTUATORS,)
        )
        hand_qpos = jnp.clip(hand_qpos, self._joint_low, self._joint_high)
        yaw = jax.random.uniform(yaw_rng, (), minval=-jnp.pi, maxval=jnp.pi)
        object_quat = qmath.quat_mul(_yaw_quat(yaw), self._start_quat)
        qpos = self._key_qpos.at[self._hand_qpos_adr].set(hand_qpos)
        qpos = qpos.at[self._object_qpos_adr + 3 : self._object_qpos_adr + 7].set(object_quat)
        index = jax.random.randint(object_rng, (), 0, len(self._set_mass_kg))
        mass_kg, com_m = self._set_mass_kg[index], self._set_com_m[index]
        data = self._init_data.replace(qpos=qpos, qvel=jnp.zeros(self.mjx_model.nv), ctrl=self._key_ctrl)
        data = mjx.kinematics(self.mjx_model, data)
        zero = jnp.zeros((), jnp.float32)
        info = {
            "rng": next_rng,
            "object": {"index": index, "mass_kg": mass_kg, "com_m": com_m},
            "goal_quat": self._next_goal(goal_rng, object_quat),
            "target": self._key_ctrl,
            "filtered_action": jnp.zeros(NUM_ACTUATORS, jnp.float32),
            "kinesthetic": jnp.zeros(len(FINGERS) * 3, jnp.float32),
            "kinesthetic_history": jnp.zeros(KINESTHETIC_SIZE, jnp.float32),
            "kinesthetic_valid": zero,
            "successes": zero,
            "rewards": {name: zero for name in ("rotation", "fall", "table_contact", "velocity", "distance", "goal")},
        }
        measures = self._measures(data, info["goal_quat"])
        metrics = self._metrics(measures, info, fell=jnp.zeros((), bool))
        return State(data, self._observations(data, measures, info), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        check_action_shape(action, self.action_size, self.name)
        cfg, info = self.config, state.info
        filtered = qmath.exponential_moving_average(info["filtered_action"], jnp.clip(action, -1.0, 1.0), cfg.ema_eta)
        target = jnp.clip(info["target"] + cfg.action_scale_rad * filtered, self._joint_low, self._joint_high)
        model = self.object_model(info["object"]["mass_kg"], info["object"]["com_m"])
        data = self.with_model(model).simulate(state.pipeline_state, target, cfg.n_substeps)

        kinesthetic = self._kinesthetic(data)
        change = info["kinesthetic_valid"] * jnp.clip(kinesthetic - info["kinesthetic"], -cfg.kinesthetic_clip, cfg.kinesthetic_clip)
        history = jnp.concatenate([change, info["kinesthetic_history"][: -change.shape[0]]])
        measures = self._measures(data, info["goal_quat"])
        reached = measures["orientation_error_rad"] < cfg.rotation_threshold_rad
        fell = measures["displacement_m"] > cfg.fall_distance_m
        rewards = {
            "rotation": 1.0 / (measures["orientation_error_rad"] + cfg.rotation_epsilon_rad),
            "fall": fell.astype(jnp.float32),
            "table_contact": (measures["lowest_point_m"] < cfg.table_contact_m).astype(jnp.float32),
            "velocity": jnp.minimum(jnp.sum(jnp.square(measures["angular_velocity"])), cfg.velocity_penalty_cap_rad2_s2),
            "distance": 1.0 - measures["orientation_error_rad"] / jnp.pi,
            "goal": reached.astype(jnp.float32),
        }
        rewards = {k: v.astype(jnp.float32) for k, v in rewards.items()}
        weights = self.reward_weights
        reward = sum(weights[k] * rewards[k] for k in rewards)

        rng, goal_rng = jax.random.split(info["rng"])
        goal_quat = jnp.where(reached, self._next_goal(goal_rng, info["goal_quat"]), info["goal_quat"])
        info = {
            **info,
            "rng": rng,
            "goal_quat": goal_quat,
            "target": target,
            "filtered_action": filtered,
            "kinesthetic": kinesthetic,
            "kinesthetic_history": history,
            "kinesthetic_valid": jnp.ones((), jnp.float32),
            "successes": info["successes"] + reached,
            "rewards": rewards,
        }
        measures = {**measures, "orientation_error_rad": qmath.orientation_error_rad(measures["object_quat"], goal_quat)}
        return State(
            data,
            self._observations(data, measures, info),
            reward.astype(jnp.float32),
            fell.astype(jnp.float32),
            carry_over(state.metrics, self._metrics(measures, info, fell)),
            info,
        )

    # -- pieces -------------------------------------------------------------------

    def _next_goal(self, rng: jax.Array, quat: jax.Array) -> jax.Array:
        """``quat`` turned about world z by a random signed increment."""
        magnitude_rng, sign_rng = jax.random.split(rng)
        cfg = self.config
        magnitude = jax.random.uniform(magnitude_rng, (), minval=cfg.goal_increment_min_rad, maxval=cfg.goal_increment_max_rad)
        sign = jnp.where(jax.random.bernoulli(sign_rng), 1.0, -1.0)
        return qmath.quat_normalize(qmath.quat_mul(_yaw_quat(sign * magnitude), quat))

    def _kinesthetic(self, data: mjx.Data) -> jax.Array:
        """o_t: (Fz, Tx, Ty) of the four base sensors, scaled (12 values)."""
        return (data.sensordata[self._ft_adr] * self._ft_scale).astype(jnp.float32)

    def _measures(self, data: mjx.Data, goal_quat: jax.Array) -> dict[str, jax.Array]:
        position = data.qpos[self._object_qpos_adr : self._object_qpos_adr + 3]
        quat = qmath.quat_normalize(data.qpos[self._object_qpos_adr + 3 : self._object_qpos_adr + 7])
        axis_z = jnp.abs(qmath.quat_rotate(quat, jnp.array([0.0, 0.0, 1.0]))[2])
        lowest_point = position[2] - self._object_half_height_m * axis_z - self._object_radius_m * jnp.sqrt(
            jnp.maximum(1.0 - axis_z**2, 0.0)
        )
        return {
            "object_position": position,
            "object_quat": quat,
            "orientation_error_rad": qmath.orientation_error_rad(quat, goal_quat),
            "displacement_m": jnp.linalg.norm(position - self._start_position),
            "lowest_point_m": lowest_point,
            "angular_velocity": data.qvel[self._object_qvel_adr + 3 : self._object_qvel_adr + 6],
        }

    def _metrics(self, measures, info, fell) -> dict[str, jax.Array]:
        return {
            "successes": info["successes"].astype(jnp.float32),
            "fell": fell.astype(jnp.float32),
            "orientation_error_rad": measures["orientation_error_rad"].astype(jnp.float32),
            "object_mass_kg": info["object"]["mass_kg"].astype(jnp.float32),
            **{f"reward/{k}": v for k, v in info["rewards"].items()},
        }

    def _observations(self, data: mjx.Data, measures, info) -> dict[str, jax.Array]:
        quat, goal_quat = measures["object_quat"], info["goal_quat"]
        tips = (data.site_xpos[self._tip_sites] - self._palm_center).reshape(-1)
        tip_quats = qmath.quat_from_matrix(data.site_xmat[self._tip_sites]).reshape(-1)
        proprio = jnp.concatenate([
            data.qpos[self._hand_qpos_adr],
            measures["object_position"] - self._start_position,
            quat,
            goal_quat,
            qmath.relative_rotation(goal_quat, quat),
            tips,
            tip_quats,
            info["target"],
        ])  # fmt: skip
        proprio_kin = jnp.concatenate([proprio, info["kinesthetic_history"]])
        privileged = jnp.concatenate([
            proprio_kin,
            data.qvel[self._hand_qvel_adr],
            data.qvel[self._object_qvel_adr : self._object_qvel_adr + 6],
            info["object"]["mass_kg"][None],
            info["object"]["com_m"],
        ])  # fmt: skip
        state = proprio_kin if self.config.observation == "proprio_kin" else proprio
        return {"state": state.astype(jnp.float32), "privileged_state": privileged.astype(jnp.float32)}


def _yaw_quat(angle_rad: jax.Array) -> jax.Array:
    return qmath.quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), angle_rad)
