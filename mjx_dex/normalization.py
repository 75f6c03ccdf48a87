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


def decay_statistics(stats: RunningStatistics, factor: float) -> RunningStatistics:
    """The statistics with the weight of every sample so far multiplied by ``factor`` (in (0, 1]).

    Count and squared deviations shrink together, so mean and variance are unchanged until
    the next batch, which then weighs 1 / factor times more than it would have: folded once
    per update, a sample k updates old weighs ``factor**k`` (memory about 1 / (1 - factor)
    updates). ``factor`` 1 returns ``stats`` itself (not a multiplication by 1)."""
    if factor == 1.0:
        return stats
    return RunningStatistics(stats.count * factor, stats.mean, jax.tree.map(lambda s: s * factor, stats.sum_squared_deviations))


def update_statistics(stats: RunningStatistics, batch, batch_ndim: int) -> RunningStatistics:
    """Folds a batch (``batch_ndim`` leading axes of samples) into the statistics.

    A sample with a non-finite entry in any leaf is never absorbed: the batch is folded
    without it (SPEC section 7). A batch that is all finite folds exactly as if nothing
    were checked (the same floating-point operations)."""

    def flat(x):
        return x.reshape((-1, *x.shape[batch_ndim:]))

    flat_batch = jax.tree.map(flat, batch)
    per_sample = [jnp.all(jnp.isfinite(x).reshape(x.shape[0], -1), axis=1) for x in jax.tree.leaves(flat_batch)]
    finite = jnp.all(jnp.stack(per_sample), axis=0)
    every = _fold(stats, flat_batch)
    only_finite = _fold_finite(stats, flat_batch, finite)
    return jax.tree.map(lambda a, b: jnp.where(jnp.all(finite), a, b), every, only_finite)


def _combine(stats: RunningStatistics, batch_count, batch_mean, batch_ssd) -> RunningStatistics:
    """Chan et al.'s merge of the statistics with a batch's count, mean and squared deviations."""
    total = stats.count + batch_count
    delta = jax.tree.map(lambda bm, m: bm - m, batch_mean, stats.mean)
    mean = jax.tree.map(lambda m, d: m + d * batch_count / jnp.maximum(total, 1.0), stats.mean, delta)
    ssd = jax.tree.map(
        lambda s, bs, d: s + bs + jnp.square(d) * stats.count * batch_count / jnp.maximum(total, 1.0),
        stats.sum_squared_deviations,
        batch_ssd,
        delta,
    )
    return RunningStatistics(total, mean, ssd)


def _fold(stats: RunningStatistics, flat_batch) -> RunningStatistics:
    batch_count = jnp.asarray(jax.tree.leaves(flat_batch)[0].shape[0], jnp.float32)
    batch_mean = jax.tree.map(lambda x: jnp.mean(x, axis=0), flat_batch)
    batch_ssd = jax.tree.map(lambda x, m: jnp.sum(jnp.square(x - m), axis=0), flat_batch, batch_mean)
    return _combine(stats, batch_count, batch_mean, batch_ssd)


def _fold_finite(stats: RunningStatistics, flat_batch, finite: jax.Array) -> RunningStatistics:
    """``_fold`` of the samples where ``finite`` holds (a batch with none leaves the statistics as they are)."""
    weight = finite.astype(jnp.float32)
    batch_count = jnp.sum(weight)

    def weighted(x):
        return jnp.where(finite.reshape(-1, *([1] * (x.ndim - 1))), x, 0.0), weight.reshape(-1, *([1] * (x.ndim - 1)))

    def mean(x):
        x, w = weighted(x)
        return jnp.sum(x * w, axis=0) / jnp.maximum(batch_count, 1.0)

    def ssd(x, m):
        x, w = weighted(x)
        return jnp.sum(w * jnp.square(x - m), axis=0)

    batch_mean = jax.tree.map(mean, flat_batch)
    return _combine(stats, batch_count, batch_mean, jax.tree.map(ssd, flat_batch, batch_mean))


def normalize(stats: RunningStatistics, obs, clip: float = 10.0, min_std: float = 1e-3):
    """(obs - mean) / std, clipped to [-clip, clip]; identity before any update."""

    def one(x, mean, ssd):
        std = jnp.sqrt(ssd / jnp.maximum(stats.count, 1.0))
        std = jnp.where(stats.count > 0, jnp.maximum(std, min_std), 1.0)
        return jnp.clip((x - mean) / std, -clip, clip)

    return jax.tree.map(one, obs, stats.mean, stats.sum_squared_deviations)
