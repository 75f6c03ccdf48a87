"""Data parallelism over the local (or, after ``jax.distributed.initialize``, global) devices.

One code path for 1..N devices: the training environments are split over a 1-D
device mesh (axis ``"envs"``), everything else (parameters, optimiser state,
normaliser statistics, RNG) is replicated, and the unchanged jitted PPO iteration is
compiled with these shardings. XLA's SPMD partitioner then runs each device's share
of the rollout locally and inserts the collectives the maths needs: the loss and
gradient means over a minibatch, the normaliser's batch statistics and the advantage
normalisation become all-reduces over devices (NCCL on GPUs). The result is the
single-device computation, not an approximation of it (equal up to float
reassociation); the price is that each epoch's global minibatch shuffle moves
transitions between devices. Which leaves carry the environment axis is the agent's
to say (``agent.per_env``, the agent protocol); this module names no agent.

Across hosts: call ``jax.distributed.initialize()`` on every host before building the
trainer; ``jax.devices()`` is then the global device list and the mesh spans hosts.
"""

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjx_dex.config import check

ENV_AXIS = "envs"


def make_mesh(num_devices: int = 0) -> Mesh:
    """A 1-D mesh over the first ``num_devices`` devices (0: all of them)."""
    devices = jax.devices()
    check(
        0 <= num_devices <= len(devices),
        "run.num_devices",
        f"{num_devices} requested, {len(devices)} {devices[0].platform} device(s) available",
    )
    return Mesh(np.array(devices[: num_devices or len(devices)]), (ENV_AXIS,))


def check_divisible(num_envs: int, mesh: Mesh, field: str = "num_envs") -> None:
    size = mesh.devices.size
    check(num_envs % size == 0, field, f"{num_envs} environments do not split evenly over {size} devices")


def state_shardings(abstract_state, per_env, mesh: Mesh, env_axis: int):
    """Shardings for an agent state: leaves flagged in ``per_env`` (a tree of bools of the
    same structure) split along ``env_axis``, the rest replicated."""
    replicated = NamedSharding(mesh, PartitionSpec())
    split = NamedSharding(mesh, PartitionSpec(*([None] * env_axis), ENV_AXIS))
    return jax.tree.map(lambda leaf, env: split if env and leaf.ndim > env_axis else replicated, abstract_state, per_env)


class DataParallel:
    """Jitted ``init``, ``iteration`` and ``evaluate`` of an agent, vmapped over seeds and
    data-parallel over ``mesh`` (the state's env axis is axis 1, after the seed axis).

    ``init`` maps over the seeds one at a time (``lax.map``) instead of vmapping: the
    networks' orthogonal initialisation is a QR decomposition, and its batched LAPACK call
    (one per layer, over the seed axis) never returned on jaxlib 0.10.2's CPU for the
    quickstart's policy (72 inputs, 128 x 128, 3 seeds); the values are the same. With
    ``vmap_init`` it vmaps instead: ``lax.map`` stacks every leaf over the seeds, and the
    fields MJX's Warp implementation shares by the whole batch (its contact buffer) must keep
    no seed axis, which only ``vmap`` respects (for tasks on ``impl="warp"``)."""

    def __init__(self, agent, mesh: Mesh, vmap_init: bool = False):
        check_divisible(agent.config.num_envs, mesh, "agent.num_envs")
        check(not vmap_init or mesh.devices.size == 1, "run.num_devices",
              f"impl='warp' runs on one device (MJX's Warp calls split no batch over devices), got {mesh.devices.size}; set 1")  # fmt: skip
        self.mesh = mesh

        def constrain(state):
            return jax.lax.with_sharding_constraint(state, state_shardings(state, agent.per_env(state), mesh, env_axis=1))

        def iteration(state):
            state, metrics = jax.vmap(agent.iteration)(state)
            return constrain(state), metrics

        init_seeds = jax.vmap(agent.init) if vmap_init else lambda keys: jax.lax.map(agent.init, keys)
        self.init = jax.jit(lambda keys: constrain(init_seeds(keys)))
        self.iteration = jax.jit(iteration)
        self.evaluate = jax.jit(jax.vmap(agent.evaluate))
        self._agent = agent

    def abstract_state(self, keys) -> object:
        """Shapes, dtypes and shardings of ``init(keys)``, without compiling or running it."""
        abstract = self.init.eval_shape(keys)
        shardings = state_shardings(abstract, self._agent.per_env(abstract), self.mesh, env_axis=1)
        return jax.tree.map(
            lambda leaf, sharding: jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, weak_type=leaf.weak_type, sharding=sharding),
            abstract, shardings,
        )  # fmt: skip
