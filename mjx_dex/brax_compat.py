"""Training our tasks with Brax's own trainers (``brax.training.agents.*.train``).

Brax 0.14.2 (the newest release) still calls ``jax.device_put_replicated``, which jax
0.10 removed; ``patch_jax()`` puts back the replacement JAX's pmap migration guide
documents (``jax.device_put`` of the stacked copies with a sharding over the devices).
``wrap_env_fn`` is Brax's ``wrap_env_fn`` hook answered with mjx_dex's training stack
(``wrappers.wrap_for_training``, behind the wrappers the task config names).
"""

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex import wrappers
from mjx_dex.agents.acting import wrapper_kwargs


BRAX_PMAP_AXIS = "i"
"""The axis name of every Brax trainer's ``pmap`` (``_PMAP_AXIS_NAME``)."""


def replicate_on_devices(tree, devices):
    """``jax.device_put_replicated(tree, devices)``: each leaf stacked once per device, sharded over them.

    The mesh axis is named like Brax's ``pmap`` axis, so the state Brax replicates has the
    sharding its ``pmap``-ed training epoch returns (jax 0.10 runs ``pmap`` as a jit
    over a mesh of that axis name): the second epoch finds the first one's compilation
    instead of compiling the epoch again for the other sharding."""
    mesh = jax.sharding.Mesh(np.array(devices), (BRAX_PMAP_AXIS,))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BRAX_PMAP_AXIS))
    return jax.tree.map(lambda x: jax.device_put(jnp.stack([x] * len(devices)), sharding), tree)


def patch_jax() -> None:
    """Gives jax back ``device_put_replicated`` (``replicate_on_devices``) where it has none."""
    try:
        jax.device_put_replicated  # noqa: B018
    except AttributeError:
        jax.device_put_replicated = replicate_on_devices


def wrap_env_fn(env, episode_length: int, action_repeat: int = 1, randomization_fn=None):
    """Brax's ``wrap_env_fn``: our training stack around a task. Domain randomisation comes
    from the task config (``--task.wrappers``), not from Brax's ``randomization_fn``."""
    if action_repeat != 1:
        raise ValueError(f"action_repeat={action_repeat}: our tasks set their own control period (ctrl_dt_s); pass 1")
    if randomization_fn is not None:
        raise ValueError("randomization_fn: set the task config's wrappers.domain_randomization instead (mjx_dex.domain)")
    return wrappers.wrap_for_training(env, episode_length, **wrapper_kwargs(env))
