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

import jax
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

__all__ = ["State", "MjxTask", "carry_over", "check_action_shape", "observation_slices"]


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


class MjxTask(Env):
    """Base for tasks simulated with MJX (``impl="jax"``).

    Subclasses set ``name`` and call ``_load_model`` in ``__init__``; they implement
    ``reset``, ``step`` and ``observation_size``. The task is immutable after
    construction except through ``with_model``, which returns a copy simulating another
    (e.g. per-env randomised) ``mjx.Model``: that is how domain randomisation wrappers
    vmap over physical parameters.
    """

    name: str = "task"

    def _load_model(self, mj_model: mujoco.MjModel) -> None:
        self._mj_model = mj_model
        self._mjx_model = mjx.put_model(mj_model, impl="jax")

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
