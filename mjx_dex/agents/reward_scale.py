"""Reward streams brought to one scale: each divided by the running std of its own discounted return.

[tams2018inhand] eq. (5) weighs the heads by beta (V_comp = sum_h beta_h V_h), which
only means what it says when the streams are of one scale: r_ext is about -1 per step
with returns near -100, the normalised curiosity about 0.1 per step. Our reading:
every stream r_c is divided by sigma_c, the running standard deviation of its
discounted return R_c (per environment, R_c <- gamma R_c + r_c, restarted at episode
ends for an episodic stream), the normalisation RND applies to its intrinsic reward
and ``curiosity.Curiosity.rewards`` to r_unc. After it, beta_c weighs streams whose
returns have unit spread, so the single composite critic (sum_c beta_c r_c / sigma_c)
and the multi-critic (one head per r_c / sigma_c) see the same rewards.

The statistics are of every return folded so far, each weighed ``decay**k`` when it was
folded k iterations ago (``normalization.decay_statistics``): with ``decay`` 1 they never
forget, so the returns of the first iterations (on ``hand_block``: an untrained hand that
drops the object, r_ext returns near -200) set sigma for the whole run; with 0.99 they
weigh as much as the last 100 iterations. The returns of steps of weight 0
(``acting.transition_weights``) stay out of the statistics; their (zero) rewards pass
unchanged.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_dex import normalization


@struct.dataclass
class RewardScaleState:
    """Per-env running discounted returns and the statistics of their spread, one column per stream."""

    running_return: jax.Array
    """(num_envs, num_streams)."""
    return_stats: normalization.RunningStatistics


def init(num_envs: int, num_streams: int) -> RewardScaleState:
    return RewardScaleState(
        jnp.zeros((num_envs, num_streams), jnp.float32), normalization.init_statistics(jnp.zeros((num_streams,), jnp.float32))
    )


def scale_rewards(state: RewardScaleState, rewards, episode_ends, weights, discounts, episodic, decay: float = 1.0):
    """r_c / sigma_c of a time-major (time, envs, streams) batch, and the updated state.

    ``episode_ends``, ``weights``: (time, envs); ``discounts``, ``episodic``: (streams,),
    an episodic stream's return restarting after each episode end; ``decay``: the weight
    factor of earlier returns per call (module docstring). sigma_c includes this batch's
    returns (as the curiosity's normalisation does)."""

    def discounted(running, step):
        reward, ended = step
        running = discounts * running + reward
        return running * (1.0 - ended[:, None] * episodic), running

    running_return, returns = jax.lax.scan(discounted, state.running_return, (rewards, episode_ends))
    kept = jnp.where(weights[..., None] > 0, returns, jnp.nan)  # update_statistics leaves non-finite samples out
    return_stats = normalization.update_statistics(normalization.decay_statistics(state.return_stats, decay), kept, batch_ndim=2)
    variance = return_stats.sum_squared_deviations / jnp.maximum(return_stats.count, 1.0)
    scaled = rewards / jnp.sqrt(variance + 1e-8)
    return scaled, RewardScaleState(running_return, return_stats)
