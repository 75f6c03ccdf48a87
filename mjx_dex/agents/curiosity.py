"""The curiosity reward of [tams2018inhand] eqs. (3-4): a learned dynamics model's surprise.

A diagonal-Gaussian dynamics model f(s'|s, a) (``models.networks.GaussianDynamics``)
predicts the change of a (normalised) state; r_unc = -log f(s'|s, a). Trained by
maximum likelihood (eq. 3) on the same minibatches as the learner that uses it.

The seed leaves the scale open. Our reading: the NLL is centred on the rollout
batch's mean and divided by a running standard deviation of its discounted return
(as RND normalises its intrinsic reward). A Gaussian NLL has an arbitrary offset
(it turns negative as f sharpens), and a persistently signed per-step reward would
teach an episodic critic to end or to prolong episodes for its sign alone, not for
novelty.
"""

from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from mjx_dex import normalization
from mjx_dex.agents.ppo_losses import gaussian_log_prob
from mjx_dex.agents.updates import guarded_update
from mjx_dex.models.networks import GaussianDynamics


@struct.dataclass
class CuriosityState:
    """The dynamics model and the statistics that normalise r_unc."""

    params: dict
    opt_state: Any
    running_return: jax.Array
    """Per-env discounted intrinsic return, carried across iterations (non-episodic)."""
    return_stats: normalization.RunningStatistics


class Curiosity:
    """Dynamics model, its optimiser and the r_unc normalisation (module docstring)."""

    def __init__(self, hidden_sizes, state_size: int, activation: str, learning_rate: float, max_grad_norm: float,
                 discount: float, statistics_decay: float = 1.0):  # fmt: skip
        self.net = GaussianDynamics(hidden_sizes, state_size, activation)
        self.optimizer = optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(learning_rate))
        self.discount = discount
        """Discount of the (centred) intrinsic return whose running std normalises r_unc."""
        self.statistics_decay = statistics_decay
        """Weight factor per call of the returns already in the statistics (``normalization.decay_statistics``; 1: never forget)."""

    def init(self, key: jax.Array, example_state: jax.Array, action_size: int, num_envs: int) -> CuriosityState:
        params = self.net.init(key, example_state, jnp.zeros(action_size))
        return CuriosityState(
            params,
            self.optimizer.init(params),
            jnp.zeros(num_envs, jnp.float32),
            normalization.init_statistics(jnp.zeros((), jnp.float32)),
        )

    def nll(self, params, state: jax.Array, action: jax.Array, next_state: jax.Array) -> jax.Array:
        """-log f(s'|s, a) (eq. 4) of the change next_state - state, summed over state dimensions."""
        change = next_state - state
        mean, log_std = self.net.apply(params, state, action)
        return -gaussian_log_prob(change, mean, log_std)

    def rewards(self, curiosity: CuriosityState, raw_nll: jax.Array) -> tuple[jax.Array, CuriosityState]:
        """Normalised r_unc of a time-major (time, envs) batch of NLLs, and the updated statistics.

        r_unc = (nll - mean_batch(nll)) / std(R), R the running discounted return of the
        centred nll (per env, across episodes and iterations). A non-finite nll (a diverged
        transition) is centred to 0 (so r_unc = 0) and stays out of the batch mean."""
        finite = jnp.isfinite(raw_nll)
        masked_mean = jnp.sum(jnp.where(finite, raw_nll, 0.0)) / jnp.maximum(jnp.sum(finite), 1)
        centred = jnp.where(finite, raw_nll - jnp.where(jnp.all(finite), jnp.mean(raw_nll), masked_mean), 0.0)

        def discounted(running, reward):
            running = self.discount * running + reward
            return running, running

        running_return, returns = jax.lax.scan(discounted, curiosity.running_return, centred)
        return_stats = normalization.decay_statistics(curiosity.return_stats, self.statistics_decay)
        return_stats = normalization.update_statistics(return_stats, returns, batch_ndim=2)
        variance = return_stats.sum_squared_deviations / jnp.maximum(return_stats.count, 1.0)
        normalised = centred / jnp.sqrt(variance + 1e-8)
        return normalised, curiosity.replace(running_return=running_return, return_stats=return_stats)

    def update(self, curiosity: CuriosityState, loss_fn: Callable[[dict], jax.Array]) -> tuple[CuriosityState, jax.Array]:
        """One optimiser step on ``loss_fn(params)`` (eq. 3: the mean NLL of a minibatch)."""
        loss, grads = jax.value_and_grad(loss_fn)(curiosity.params)
        params, opt_state, _ = guarded_update(self.optimizer, grads, curiosity.opt_state, curiosity.params)
        return curiosity.replace(params=params, opt_state=opt_state), loss
