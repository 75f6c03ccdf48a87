"""The task protocol (SPEC section 2).

A task is a frozen object with two pure functions, ``reset(rng) -> State`` and
``step(state, action) -> State``, safe under jit, vmap and scan. ``State`` is Brax's
own env ``State`` (fields ``pipeline_state``, ``obs``, ``reward``, ``done``,
``metrics``, ``info``), so Brax's trainers and wrappers accept our tasks unchanged.

Conventions every task follows:

- ``obs`` is a dict of float32 arrays (``"state"`` for the policy,
  ``"privileged_state"`` for an asymmetric critic, ...).
- ``reward`` is the weighted composite; each component is in
  ``info["rewards"][name]`` and ``metrics["reward/" + name]``.
- ``done`` is 1.0 on termination (task failure or success end), never on time-out:
  episode length and truncation belong to ``mjx_dex.wrappers.EpisodeWrapper``.
- ``reset`` and ``step`` return States of identical structure, shapes, dtypes and
  weak types, so one compilation serves both.
- ``step`` carries over the ``info`` and ``metrics`` entries it does not write
  (``carry_over``): outer wrappers (ours, Brax's ``EpisodeWrapper`` and
  ``AutoResetWrapper``, MuJoCo Playground's ``wrap_for_brax_training``) keep theirs
  there and expect them back.
"""

import dataclasses
import importlib.metadata
from typing import Literal

import jax
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from mjx_dex.config import ConfigError, check

__all__ = ["State", "MjxTask", "PhysicsConfig", "add_touch_sensors", "carry_over", "check_action_shape", "observation_slices", "on_warp", "put_model", "refuse_warp", "sized_for"]

IMPLS = ("jax", "warp")
"""MJX's physics implementations a task can run on (``PhysicsConfig.impl``)."""
TOUCH_SENSOR_PREFIX = "touch:"
"""Name prefix of the contact sensors ``add_touch_sensors`` adds (``touch:GEOM1:GEOM2``)."""


CURRICULUM_SWITCHED = "curriculum/switched"
"""The ``metrics`` entry, 1.0 once ``mjx_dex.wrappers.RateSwitch`` has switched the batch's
curriculum, absent (read as 0) without that wrapper; a task whose curriculum steps on
what the policy does reads it with ``state.metrics.get(CURRICULUM_SWITCHED, 0.0)``."""


def carry_over(previous: dict, new: dict) -> dict:
    """``new`` on top of ``previous``: the entries of a state's ``info`` or ``metrics`` that
    this step does not write (an outer wrapper's) survive it."""
    return {**previous, **new}


def observation_slices(fields, start: int = 0) -> dict[str, slice]:
    """``{name: slice}`` of the consecutive blocks ``[(name, size), ...]`` of an observation vector from index ``start``."""
    starts = start + np.cumsum([0] + [size for _, size in fields])
    return {name: slice(int(s), int(s) + size) for (name, size), s in zip(fields, starts)}


def check_action_shape(action: jax.Array, action_size: int, task_name: str) -> None:
    """Refuses, at trace time, an action that is not a single (action_size,) vector."""
    if tuple(action.shape) != (action_size,):
        raise ValueError(
            f"{task_name}.step expects an action of shape ({action_size},) per environment, "
            f"got shape {tuple(action.shape)}; batch environments with jax.vmap or mjx_dex.wrappers.VmapWrapper."
        )


@dataclasses.dataclass(frozen=True)
class PhysicsConfig:
    """The fields every task config has (each task's config subclasses this)."""

    impl: Literal["jax", "warp"] = "jax"
    """MJX's physics implementation: ``jax`` (MJX's own, on any JAX backend) or ``warp``
    (MuJoCo Warp through MJX: a CUDA GPU, or the CPU for checking, with warp-lang installed,
    ``pip install "mujoco-mjx[warp]"``). ``put_model`` refuses ``warp`` where it cannot run."""
    warp_max_worlds: int = 0
    """``impl="warp"`` only: the environments one batched step simulates, over every seed of a
    run. MuJoCo Warp keeps the contacts of all of them in one buffer, sized as this many times
    the contacts one environment can have (MJX's JAX allocation for the model): contacts past
    it are dropped with a printed warning, not an error (``VmapWrapper`` refuses a larger batch), and every kernel runs over the whole buffer (on the CPU
    a buffer for 32768 worlds stepped 8 environments 40 times slower than one for 8). 0: sized
    to the batch by whoever builds the task from a run (``sized_for``: ``experiments.run``
    and ``experiments.eval``); a task made directly on ``warp`` needs it set."""

    def __post_init__(self):
        check(self.impl in IMPLS, "impl", f"{self.impl!r} is not one of {list(IMPLS)}")
        check(self.warp_max_worlds >= 0, "warp_max_worlds", f"must be >= 0 (0: sized to the run), got {self.warp_max_worlds}")


def add_touch_sensors(spec: mujoco.MjSpec, pairs) -> None:
    """Adds to ``spec`` one contact sensor per ``(geom1, geom2)`` name pair (MJCF ``<contact
    geom1 geom2 data="found"/>``): its value is the number of penetrating contacts (distance
    below the pair's margin, 0 in our models) between the two geoms in the last physics step.

    Both MJX implementations write it per environment, where MuJoCo Warp keeps the contacts
    themselves in one buffer for the whole batch (``mjx.Data.contact`` has no environment axis
    under vmap), so a task that reads its touches through ``MjxTask.touching`` runs on either.
    A pair that has no ``<pair>`` (and so never collides) reads 0."""
    found, no_reduction, one_slot = 1, 0, 1
    for geom1, geom2 in pairs:
        spec.add_sensor(name=f"{TOUCH_SENSOR_PREFIX}{geom1}:{geom2}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                        objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=geom1, reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=geom2,
                        intprm=[found, no_reduction, one_slot], dim=1)  # fmt: skip


def on_warp(config) -> bool:
    """Whether a task config (any object; one without ``impl`` is MJX's JAX) runs on MuJoCo Warp."""
    return getattr(config, "impl", "jax") == "warp"


NOT_ON_WARP = "it selects and slices mjx.Data by environment, and MuJoCo Warp shares its contact buffer by the whole batch"
"""Why the features ``refuse_warp`` names do not run on warp yet."""


def refuse_warp(config, feature: str) -> None:
    """Refuses, in one line, ``feature`` (one that does not run on MuJoCo Warp yet) for a task config on ``warp``."""
    if on_warp(config):
        raise ConfigError(f"invalid config value for 'impl': {feature} does not run on 'warp' yet: {NOT_ON_WARP}; use impl='jax'")


def sized_for(config, worlds: int):
    """``config`` with its Warp contact buffer sized for ``worlds`` environments where it is
    on ``warp`` and left at 0 (``PhysicsConfig.warp_max_worlds``); otherwise ``config``."""
    if on_warp(config) and config.warp_max_worlds == 0:
        return dataclasses.replace(config, warp_max_worlds=worlds)
    return config


def warp_unavailable() -> str:
    """Why MJX's Warp implementation cannot run in this process ('' where it can)."""
    from mujoco.mjx import warp as mjx_warp

    if not mjx_warp.WARP_INSTALLED:
        return 'warp-lang is not installed (pip install "mujoco-mjx[warp]")'
    if jax.default_backend() not in ("gpu", "cpu"):
        return f"JAX runs on {jax.default_backend()} here; MuJoCo Warp needs a CUDA GPU (or the CPU)"
    return ""


def int32_overflows(warp_model) -> list[tuple[str, int]]:
    """(field, value) of each Python integer of a MuJoCo Warp model (``mjx.Model._impl``)
    outside int32. MJX's warp calls pass them as 32-bit integers, and mujoco-mjx 4.2.0 fails
    on them with an OverflowError inside the first step: its sensor-type bitmasks
    (``sensor_plain_types``, ``sensor_maybe_plain_types``) hold bit ``mjtSensor`` of every
    sensor type the model has, and types from 31 on (frame velocities and accelerations,
    geom distances, contact sensors: ``mjSENS_CONTACT`` is 42) do not fit."""
    values = ((f.name, getattr(warp_model, f.name)) for f in dataclasses.fields(warp_model))
    return [(name, v) for name, v in values if isinstance(v, int) and not isinstance(v, bool) and not -(2**31) <= v < 2**31]


def put_model(mj_model: mujoco.MjModel, impl: str, task_name: str = "task") -> mjx.Model:
    """``mj_model`` on the device under MJX's ``impl``; ``warp`` is refused, in one line naming
    the reason, where it cannot run (no warp-lang, a backend without CUDA or CPU, a model
    whose warp call would overflow: ``int32_overflows``). Under ``warp`` the solver's
    iteration limits stay silent, as under ``jax``: our models set ``opt.iterations`` low on
    purpose, and MuJoCo Warp would print a warning from every physics step that reaches it."""
    check(impl in IMPLS, "impl", f"{impl!r} is not one of {list(IMPLS)}")
    if impl == "jax":
        return mjx.put_model(mj_model, impl="jax")
    if reason := warp_unavailable():
        raise ConfigError(f"invalid config value for 'impl': {task_name} cannot run on 'warp' here: {reason}; use impl='jax'")
    model = mjx.put_model(mj_model, impl="warp")
    if overflows := int32_overflows(model._impl):
        (name, value), version = overflows[0], importlib.metadata.version("mujoco-mjx")
        raise ConfigError(f"invalid config value for 'impl': {task_name} cannot run on 'warp' with mujoco-mjx {version}: "
                          f"MJX passes MuJoCo Warp the model's {name} = {value} as a 32-bit integer; use impl='jax'")  # fmt: skip
    from mujoco.mjx.third_party import mujoco_warp

    limits = mujoco_warp.OverflowType.ITERATIONS | mujoco_warp.OverflowType.LS_ITERATIONS
    return model.tree_replace({"opt._impl.warn_overflow": int(model.opt._impl.warn_overflow) & ~int(limits)})


class MjxTask(Env):
    """Base for tasks simulated with MJX under their config's ``impl`` (``PhysicsConfig``).

    Subclasses set ``name`` and call ``_load_model`` in ``__init__``; they implement
    ``reset``, ``step`` and ``observation_size``. The task is immutable after
    construction except through ``with_model``, which returns a copy simulating another
    (e.g. per-env randomised) ``mjx.Model``: that is how domain randomisation wrappers
    vmap over physical parameters.
    """

    name: str = "task"

    def _load_model(self, mj_model: mujoco.MjModel) -> None:
        """Puts ``mj_model`` on the device under ``self.config.impl`` (``jax`` for a config without one)."""
        self._mj_model = mj_model
        self._impl = getattr(getattr(self, "config", None), "impl", "jax")
        self._mjx_model = put_model(mj_model, self._impl, self.name)
        if self._impl == "warp":
            check(self.config.warp_max_worlds > 0, "warp_max_worlds",
                  "impl='warp' needs the number of environments one step simulates (experiments.run sizes 0 to the run)")  # fmt: skip

    def make_data(self) -> mjx.Data:
        """One environment's ``mjx.Data`` at the model's defaults (``reset`` fills it in).

        Under ``warp`` the contact buffer, shared by every environment of a batch, holds
        ``config.warp_max_worlds`` times the contacts MJX's JAX implementation allocates for
        one environment of this model (every candidate contact of every geom pair), and each
        environment gets as many constraint rows as the JAX implementation's."""
        if self._impl == "jax":
            return mjx.make_data(self._mjx_model)
        jax_data = mjx.make_data(mjx.put_model(self._mj_model, impl="jax"))
        contacts = int(jax_data._impl.contact.dist.shape[0])
        constraints = int(jax_data._impl.efc_J.shape[0])
        return mjx.make_data(self._mj_model, impl="warp", naconmax=max(contacts, 1) * self.config.warp_max_worlds,
                             njmax=max(constraints, 1))  # fmt: skip

    def touch_sensors(self, pairs) -> np.ndarray:
        """sensordata addresses of the touch sensors (``add_touch_sensors``) of ``pairs``, in their order."""
        ids = [self.name_to_id(mujoco.mjtObj.mjOBJ_SENSOR, f"{TOUCH_SENSOR_PREFIX}{geom1}:{geom2}") for geom1, geom2 in pairs]
        return np.asarray(self._mj_model.sensor_adr[ids], np.int32)

    @staticmethod
    def touching(data: mjx.Data, sensors: np.ndarray) -> jax.Array:
        """Bool per address of ``sensors`` (``touch_sensors``): the pair touched in the last physics step."""
        return data.sensordata[sensors] > 0

    @property
    def mj_model(self) -> mujoco.MjModel:
        return self._mj_model

    @property
    def mjx_model(self) -> mjx.Model:
        return self._mjx_model

    @property
    def sys(self) -> mjx.Model:
        """Brax's name for the simulated system."""
        return self._mjx_model

    @property
    def backend(self) -> str:
        return "mjx"

    def with_model(self, mjx_model: mjx.Model) -> "MjxTask":
        """Copy of this task that simulates ``mjx_model`` (same structure, other values)."""
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone._mjx_model = mjx_model
        return clone

    def simulate(self, data: mjx.Data, ctrl: jax.Array, n_substeps: int) -> mjx.Data:
        """Holds ``ctrl`` for ``n_substeps`` physics steps."""
        data = data.replace(ctrl=ctrl)
        return jax.lax.fori_loop(0, n_substeps, lambda _, d: mjx.step(self._mjx_model, d), data)

    def actuator_ctrl_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre, half-width) of each actuator's ctrlrange, for mapping actions in [-1, 1]."""
        low, high = self._mj_model.actuator_ctrlrange.T
        return (low + high) / 2.0, (high - low) / 2.0

    def name_to_id(self, obj_type: mujoco.mjtObj, name: str) -> int:
        index = mujoco.mj_name2id(self._mj_model, obj_type, name)
        if index < 0:
            raise ValueError(f"{self.name}: the model has no {obj_type.name[6:].lower()} named {name!r}")
        return index

    def __repr__(self) -> str:
        config = getattr(self, "config", None)
        return f"{type(self).__name__}({config!r})" if dataclasses.is_dataclass(config) else type(self).__name__
