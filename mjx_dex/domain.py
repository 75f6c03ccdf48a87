"""What stands between a task and an agent, set from the task's config: domain
randomisation, action smoothing and observation history (``WrapperConfig``).

Every task config has a ``wrappers`` section (``--task.wrappers.FIELD value``), and
``mjx_dex.agents.acting.make_envs`` builds the training and evaluation stacks from it,
so a saved policy is evaluated behind the wrappers it was trained with unless the
evaluation changes them.

Domain randomisation draws, at every reset and independently per environment, factors
that scale the model's own values (``domain_sampler``). The parts of the model are found
from its structure, the same way for every task: the *objects* are the bodies with a
free joint (and their geoms), the *robot* is every hinge or slide joint, its degrees of
freedom and bodies. The default ranges follow MuJoCo Playground's LEAP-hand randomiser
(object mass x[0.8, 1.2], link masses x[0.9, 1.1], actuator gains x[0.8, 1.2], joint
frictionloss x[0.5, 2.0], armature x[1.0, 1.05]); the friction and damping ranges are ours.
"""

import dataclasses

import jax
import mujoco
import numpy as np
from mujoco import mjx

from mjx_dex.config import check

Range = tuple[float, float]

_PRIMITIVE_GEOMS = (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                    mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_BOX)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class WrapperConfig:
    """The wrappers of ``mjx_dex.wrappers.wrap_for_training`` a task is trained and evaluated behind."""

    domain_randomization: bool = False
    """Draw the physical parameters below per environment at every reset (module docstring)."""
    friction_scale: Range = (0.7, 1.3)
    """Factor on the sliding friction of every contact pair and geom."""
    object_mass_scale: Range = (0.8, 1.2)
    """Factor on each object's mass and inertia."""
    object_size_scale: Range = (1.0, 1.0)
    """Factor on each object's primitive geoms (sizes, offsets; inertia as size squared).
    (1, 1) by default: success thresholds and resting poses assume the nominal size."""
    robot_mass_scale: Range = (0.9, 1.1)
    """Factor on the mass and inertia of each robot link."""
    actuator_gain_scale: Range = (0.8, 1.2)
    """Factor on each actuator's gain and its position bias (a position servo's kp)."""
    joint_damping_scale: Range = (0.8, 1.2)
    """Factor on the damping of each robot degree of freedom."""
    joint_frictionloss_scale: Range = (0.5, 2.0)
    """Factor on the dry friction (frictionloss) of each robot degree of freedom."""
    armature_scale: Range = (1.0, 1.05)
    """Factor on the armature of each robot degree of freedom."""
    action_ema_eta: float = 1.0
    """Actions pass an exponential moving average a~ = eta a + (1 - eta) a~_prev; 1: off."""
    observation_history: int = 1
    """The policy sees the last N values of ``obs[history_key]``, newest first; 1: off."""
    history_key: str = "state"
    """The observation the history is kept of."""
    staggered_starts: bool = False
    """Training only: each environment's first episode starts at a uniform step of its time
    limit, so that the episodes of a batch do not all end together (``wrappers.AutoReset``)."""
    switch_metric: str = ""
    """Training only: the episode-outcome metric whose running rate over the training
    episodes latches ``metrics["curriculum/switched"]`` once it reaches ``switch_rate``
    (``wrappers.RateSwitch``), for a task whose curriculum reads that flag; "": off."""
    switch_rate: float = 0.5
    """The rate of ``switch_metric`` over the training episodes that switches, in (0, 1]."""
    switch_decay: float = 0.99
    """Weight of the past per batch step in that running rate, in [0, 1) (0.99: about the
    episodes of the last 100 steps)."""
    switch_min_episodes: float = 100.0
    """Decayed count of finished training episodes needed before the rate can switch."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.name.endswith("_scale"):
                low, high = getattr(self, f.name)
                check(0 < low <= high, f.name, f"needs 0 < low <= high, got ({low}, {high})")
        check(0 < self.action_ema_eta <= 1, "action_ema_eta", f"must be in (0, 1] (1: off), got {self.action_ema_eta}")
        check(self.observation_history >= 1, "observation_history", f"must be >= 1 (1: off), got {self.observation_history}")
        check(0 < self.switch_rate <= 1, "switch_rate", f"must be in (0, 1], got {self.switch_rate}")
        check(0 <= self.switch_decay < 1, "switch_decay", f"must be in [0, 1), got {self.switch_decay}")
        check(self.switch_min_episodes > 0, "switch_min_episodes", f"must be > 0, got {self.switch_min_episodes}")

    def wrap_kwargs(self, mj_model: mujoco.MjModel) -> dict:
        """``wrap_for_training``'s keyword arguments for this config (nothing where a wrapper is off)."""
        kwargs = {}
        if self.domain_randomization:
            kwargs["domain_sampler"] = domain_sampler(mj_model, self)
        if self.action_ema_eta < 1:
            kwargs["action_ema_eta"] = self.action_ema_eta
        if self.observation_history > 1:
            kwargs["history"] = {self.history_key: self.observation_history}
        if self.staggered_starts:
            kwargs["staggered_starts"] = True
        if self.switch_metric:
            kwargs["rate_switch"] = {"metric": self.switch_metric, "rate": self.switch_rate, "decay": self.switch_decay,
                                     "min_episodes": self.switch_min_episodes}  # fmt: skip
        return kwargs


@dataclasses.dataclass(frozen=True)
class ModelParts:
    """Indices of a model's objects and robot (module docstring)."""

    object_bodies: np.ndarray
    object_geoms: np.ndarray
    """Primitive geoms of the object bodies (the ones a size scale applies to)."""
    robot_bodies: np.ndarray
    robot_dofs: np.ndarray

    @classmethod
    def of(cls, mj_model: mujoco.MjModel) -> "ModelParts":
        free = mj_model.jnt_type == mujoco.mjtJoint.mjJNT_FREE
        moving = np.isin(mj_model.jnt_type, (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE))
        object_bodies = np.unique(mj_model.jnt_bodyid[free])
        geoms = np.flatnonzero(np.isin(mj_model.geom_bodyid, object_bodies) & np.isin(mj_model.geom_type, _PRIMITIVE_GEOMS))
        robot_bodies = np.unique(mj_model.jnt_bodyid[moving])
        robot_dofs = np.flatnonzero(moving[mj_model.dof_jntid])
        return cls(object_bodies, geoms, robot_bodies, robot_dofs)


def _factor(key: jax.Array, scale: Range, shape) -> jax.Array:
    return jax.random.uniform(key, shape, minval=scale[0], maxval=scale[1])


def domain_sampler(mj_model: mujoco.MjModel, config: WrapperConfig):
    """``sample(rng, mjx_model) -> {mjx.Model field: value}`` drawing ``config``'s factors
    (``mjx_dex.wrappers.DomainRandomization``'s ``sample_fn``)."""
    parts = ModelParts.of(mj_model)
    ob, og, rb, rd = parts.object_bodies, parts.object_geoms, parts.robot_bodies, parts.robot_dofs
    object_geom_body = np.searchsorted(ob, mj_model.geom_bodyid[og])

    def sample(rng: jax.Array, model: mjx.Model) -> dict:
        keys = jax.random.split(rng, 10)
        pair_friction = model.pair_friction.at[:, :2].multiply(_factor(keys[0], config.friction_scale, (model.npair, 1)))
        geom_friction = model.geom_friction.at[:, 0].multiply(_factor(keys[1], config.friction_scale, (model.ngeom,)))
        object_mass = _factor(keys[2], config.object_mass_scale, (len(ob),))
        object_size = _factor(keys[3], config.object_size_scale, (len(ob),))
        robot_mass = _factor(keys[4], config.robot_mass_scale, (len(rb),))
        body_mass = model.body_mass.at[ob].multiply(object_mass).at[rb].multiply(robot_mass)
        body_inertia = (model.body_inertia.at[ob].multiply((object_mass * object_size**2)[:, None])
                        .at[rb].multiply(robot_mass[:, None]))  # fmt: skip
        geom_scale = object_size[object_geom_body][:, None]
        gain = _factor(keys[5], config.actuator_gain_scale, (model.nu,))
        return {
            "pair_friction": pair_friction,
            "geom_friction": geom_friction,
            "body_mass": body_mass,
            "body_inertia": body_inertia,
            "body_ipos": model.body_ipos.at[ob].multiply(object_size[:, None]),
            "geom_size": model.geom_size.at[og].multiply(geom_scale),
            "geom_pos": model.geom_pos.at[og].multiply(geom_scale),
            "geom_rbound": model.geom_rbound.at[og].multiply(geom_scale[:, 0]),
            "geom_aabb": model.geom_aabb.at[og].multiply(geom_scale.reshape((-1,) + (1,) * (model.geom_aabb.ndim - 1))),
            "actuator_gainprm": model.actuator_gainprm.at[:, 0].multiply(gain),
            "actuator_biasprm": model.actuator_biasprm.at[:, 1].multiply(gain),
            "dof_damping": model.dof_damping.at[rd].multiply(_factor(keys[6], config.joint_damping_scale, (len(rd),))),
            "dof_frictionloss": model.dof_frictionloss.at[rd].multiply(
                _factor(keys[7], config.joint_frictionloss_scale, (len(rd),))
            ),
            "dof_armature": model.dof_armature.at[rd].multiply(_factor(keys[8], config.armature_scale, (len(rd),))),
        }

    return sample

