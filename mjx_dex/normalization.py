"""Running observation statistics (mean and variance, Chan et al.'s parallel update)."""

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class RunningStatistics:
    """Per-leaf running mean and sum of squared deviations over ``count`` samples."""

    count: jax.Array
    mean: dict
    sum_squared_deviations: dict


def init_statistics(example_obs) -> RunningStatistics:
    """Empty statistics for observations shaped like ``example_obs`` (one sample, no batch axis)."""
    zeros = jax.tree.map(lambda x: jnp.zeros(x.shape, jnp.float32), example_obs)
    return RunningStatistics(jnp.zeros((), jnp.float32), zeros, zeros)


def update_statistics(stats: RunningStatistics, batch, batch_ndim: int) -> RunningStatistics:
    """Folds a batch (``batch_ndim`` leading axes of samples) into the statistics."""

    def flat(x):
        return x.reshape((-1, *x.shape[batch_ndim:]))

    batch_count = jnp.asarray(flat(jax.tree.leaves(batch)[0]).shape[0], jnp.float32)
    total = stats.count + batch_count
    batch_mean = jax.tree.map(lambda x: jnp.mean(flat(x), axis=0), batch)
    batch_ssd = jax.tree.map(lambda x, m: jnp.sum(jnp.square(flat(x) - m), axis=0), batch, batch_mean)
    delta = jax.tree.map(lambda bm, m: bm - m, batch_mean, stats.mean)
    mean = jax.tree.map(lambda m, d: m + d * batch_count / total, stats.mean, delta)
    ssd = jax.tree.map(
        lambda s, bs, d: s + bs + jnp.square(d) * stats.count * batch_count / total,
        stats.sum_squared_deviations,
        batch_ssd,
        delta,
    )
    return RunningStatistics(total, mean, ssd)


def normalize(stats: RunningStatistics, obs, clip: float = 10.0, min_std: float = 1e-3):
    """(obs - mean) / std, clipped to [-clip, clip]; identity before any update."""

    def one(x, mean, ssd):
        std = jnp.sqrt(ssd / jnp.maximum(stats.count, 1.0))
        std = jnp.where(stats.count > 0, jnp.maximum(std, min_std), 1.0)
        return jnp.clip((x - mean) / std, -clip, clip)

    return jax.tree.map(one, obs, stats.mean, stats.sum_squared_deviations)
