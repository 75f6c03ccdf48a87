"""A fixed-capacity ring buffer of transitions that lives on the device, as a pytree.

The buffer is a ``flax.struct.dataclass`` of arrays only (so it is jittable,
vmappable over seeds and checkpointable with the rest of an agent's state):

- ``data``: the stored items, a pytree whose every leaf has a leading capacity axis;
- ``position``: the slot the next item goes to (int32 scalar);
- ``size``: how many slots hold a written item (int32 scalar, at most the capacity).

The functions are pure; the capacity is the leading axis of ``data`` as the function
sees it (inside ``jax.vmap`` over seeds, the per-seed buffer):

- ``init(example_item, capacity)``: an empty buffer for items shaped like
  ``example_item`` (one item, no batch axis);
- ``insert(buffer, items)``: writes a batch of N items (leading axis N) at
  ``position, position + 1, ...`` modulo the capacity, overwriting the oldest items
  once the buffer is full. N larger than the capacity keeps the last ``capacity``
  items of the batch, as N single inserts would;
- ``insert_rollout(buffer, items, weights=None)``: ``insert`` of time-major (time, envs,
  ...) items; where ``weights`` is given, only the items of weight 1 are written, in
  order, and the others (diverged steps, ``acting.transition_weights``) never enter;
- ``scan_updates_when(ready, update, carry, keys)``: one ``update`` per key under
  ``lax.scan`` if ``ready``, else the carry unchanged and zero metrics (learning starts);
- ``sample(buffer, key, batch_size)``: ``batch_size`` items drawn uniformly, *with
  replacement*, from the ``size`` items written so far (the slots ``0 .. size - 1``:
  writing starts at slot 0, so those are exactly the written ones). Sampling an
  empty buffer returns slot 0's zeros; agents sample only after ``min_replay_size``
  items (>= 1 after the first insert).
"""

import math

import jax
import jax.numpy as jnp
from flax import struct

from mjx_dex.config import check


@struct.dataclass
class ReplayBuffer:
    """Ring buffer state (module docstring)."""

    data: dict
    position: jax.Array
    size: jax.Array


def capacity(buffer: ReplayBuffer) -> int:
    """The number of slots (the leading axis of every ``data`` leaf)."""
    return jax.tree.leaves(buffer.data)[0].shape[0]


def init(example_item, capacity: int) -> ReplayBuffer:
    """An empty buffer of ``capacity`` slots for items shaped like ``example_item``."""
    if capacity < 1:
        raise ValueError(f"replay.init: capacity must be >= 1, got {capacity}")
    data = jax.tree.map(lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), example_item)
    return ReplayBuffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def insert(buffer: ReplayBuffer, items) -> ReplayBuffer:
    """Writes the N items of ``items`` (leading axis N) after the last written one, wrapping around."""
    slots = capacity(buffer)
    count = jax.tree.leaves(items)[0].shape[0]
    skipped = max(count - slots, 0)  # a batch larger than the buffer: only its last `slots` items survive
    if skipped:
        items = jax.tree.map(lambda x: x[skipped:], items)
    start = (buffer.position + skipped) % slots
    indices = (start + jnp.arange(count - skipped, dtype=jnp.int32)) % slots
    data = jax.tree.map(lambda stored, new: stored.at[indices].set(new.astype(stored.dtype)), buffer.data, items)
    position = ((buffer.position + count % slots) % slots).astype(jnp.int32)
    size = jnp.minimum(buffer.size + min(count, slots), slots).astype(jnp.int32)
    return ReplayBuffer(data, position, size)


def insert_kept(buffer: ReplayBuffer, items, keep: jax.Array) -> ReplayBuffer:
    """Writes, in order, the items of ``items`` (leading axis N <= capacity) where ``keep``
    (N,) is true, after the last written one; the others are dropped (scattered out of
    range), so the position and size advance by the number kept."""
    slots = capacity(buffer)
    count = jax.tree.leaves(items)[0].shape[0]
    if count > slots:
        raise ValueError(f"replay.insert_kept: {count} items exceed the capacity {slots}")
    keep = keep.astype(bool)
    offsets = jnp.cumsum(keep.astype(jnp.int32)) - 1
    indices = jnp.where(keep, (buffer.position + offsets) % slots, slots)
    data = jax.tree.map(lambda stored, new: stored.at[indices].set(new.astype(stored.dtype), mode="drop"), buffer.data, items)
    kept = jnp.sum(keep.astype(jnp.int32))
    position = ((buffer.position + kept) % slots).astype(jnp.int32)
    size = jnp.minimum(buffer.size + kept, slots).astype(jnp.int32)
    return ReplayBuffer(data, position, size)


def insert_rollout(buffer: ReplayBuffer, items, weights: jax.Array | None = None) -> ReplayBuffer:
    """Inserts time-major items (leading axes time, envs) as time * envs items; with
    ``weights`` (time, envs), only those of weight > 0 (``insert_kept``)."""
    flat = jax.tree.map(lambda x: x.reshape((-1, *x.shape[2:])), items)
    if weights is None:
        return insert(buffer, flat)
    return insert_kept(buffer, flat, weights.reshape(-1) > 0)


def scan_updates_when(ready: jax.Array, update, carry, keys: jax.Array):
    """``lax.scan`` of ``update(carry, key) -> (carry, metrics)`` over ``keys`` if ``ready``
    (a traced bool), else ``carry`` unchanged and zeros of the metrics; metrics are
    averaged over the updates."""

    def learn(carry):
        carry, metrics = jax.lax.scan(update, carry, keys)
        return carry, jax.tree.map(jnp.mean, metrics)

    def skip(carry):
        shapes = jax.eval_shape(learn, carry)[1]
        return carry, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

    return jax.lax.cond(ready, learn, skip, carry)


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int):
    """``batch_size`` items drawn uniformly with replacement from the written ones."""
    indices = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda stored: stored[indices], buffer.data)


def check_sizes(
    transitions_per_iteration: int, batch_size: int, replay_capacity: int, min_replay_size: int, replay_ratio: float
) -> int:
    """Validates an off-policy agent's replay sizes; returns its gradient steps per iteration.

    ``replay_ratio`` is the number of sampled transitions per collected one: gradient
    steps x ``batch_size`` / transitions collected per iteration, so an iteration takes
    ``replay_ratio * transitions_per_iteration / batch_size`` gradient steps, which must
    be a positive integer. (The update-to-data ratio of the literature, gradient steps
    per environment step, is ``replay_ratio / batch_size``: ``update_to_data_ratio``.)
    Errors name the config field.
    """
    check(batch_size >= 1, "batch_size", f"must be >= 1, got {batch_size}")
    check(
        replay_capacity >= batch_size,
        "replay_capacity",
        f"{replay_capacity} is smaller than one batch (batch_size = {batch_size})",
    )
    check(
        replay_capacity >= transitions_per_iteration,
        "replay_capacity",
        f"{replay_capacity} cannot hold one iteration's transitions "
        f"(num_envs * unroll_length = {transitions_per_iteration})",
    )
    check(
        0 <= min_replay_size <= replay_capacity,
        "min_replay_size",
        f"must be in [0, replay_capacity = {replay_capacity}], got {min_replay_size}",
    )
    check(replay_ratio > 0, "replay_ratio", f"must be > 0, got {replay_ratio}")
    steps = replay_ratio * transitions_per_iteration / batch_size
    whole = round(steps)
    check(
        whole >= 1 and math.isclose(steps, whole, rel_tol=1e-9, abs_tol=1e-9),
        "replay_ratio",
        f"replay_ratio * num_envs * unroll_length / batch_size = {replay_ratio} * {transitions_per_iteration} / {batch_size} "
        f"= {steps:g} gradient steps per iteration; it must be a positive integer",
    )
    return int(whole)


def update_to_data_ratio(gradient_steps_per_iteration: int, transitions_per_iteration: int) -> float:
    """Gradient steps per environment step (the literature's UTD ratio)."""
    return gradient_steps_per_iteration / transitions_per_iteration
