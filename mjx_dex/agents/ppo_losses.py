"""PPO's losses as pure functions of log-probabilities, advantages and values.

[schulman2017ppo] eq. (7), the clipped surrogate, L = -E[min(r A, clip(r, 1 - eps, 1 + eps) A)]
with the probability ratio r = exp(log pi(a|s) - log pi_old(a|s)); the value loss
is 0.5 E[(V - V_target)^2] per value head, summed over heads; the total is
L + c_v L_value - c_e H (eq. 9 with the signs of a loss to minimise). Every E is a
mean weighted by the transitions' weights (1, or 0 for a step that carries no
transition: ``acting.transition_weights``).
"""

import jax
import jax.numpy as jnp


def gaussian_log_prob(x, mean, log_std):
    """log N(x; mean, exp(log_std)^2), summed over the last axis."""
    return jnp.sum(-0.5 * jnp.square((x - mean) / jnp.exp(log_std)) - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def weighted_mean(x, weights, axis=None):
    """sum(w x) / sum(w) along ``axis`` (leading axes of ``x`` that ``weights`` covers); with
    every weight 1 it is ``jnp.mean(x)`` bit for bit. 0 where every weight is 0."""
    weights = jnp.reshape(weights, weights.shape + (1,) * (x.ndim - weights.ndim))
    mean_weight = jnp.mean(jnp.broadcast_to(weights, x.shape), axis=axis)
    return jnp.mean(x * weights, axis=axis) / jnp.maximum(mean_weight, 1e-12)


def gaussian_entropy(log_std):
    """Entropy of a diagonal Gaussian, summed over the last axis."""
    return jnp.sum(log_std + 0.5 * (1.0 + jnp.log(2 * jnp.pi)), axis=-1)


def ppo_loss(
    log_prob: jax.Array,
    old_log_prob: jax.Array,
    advantage: jax.Array,
    values: jax.Array,
    value_targets: jax.Array,
    entropy: jax.Array,
    *,
    clip_epsilon: float,
    value_loss_coef: float,
    entropy_cost: float,
    normalize_advantages: bool,
    value_heads: tuple[str, ...],
    weights: jax.Array | None = None,
) -> tuple[jax.Array, dict]:
    """Total PPO loss of a minibatch and its metrics.

    ``log_prob``/``old_log_prob``/``advantage``: (batch,); ``values``/``value_targets``:
    (batch, num_heads), one column per name in ``value_heads``; ``entropy``: the mean
    policy entropy; ``weights``: (batch,), default 1. With ``normalize_advantages`` the
    advantages are standardised over the minibatch (weighted) first.
    """
    weights = jnp.ones_like(advantage) if weights is None else weights
    ratio = jnp.exp(log_prob - old_log_prob)
    if normalize_advantages:
        mean = weighted_mean(advantage, weights)
        std = jnp.sqrt(weighted_mean(jnp.square(advantage - mean), weights))
        advantage = (advantage - mean) / (std + 1e-8)
    surrogate = jnp.minimum(ratio * advantage, jnp.clip(ratio, 1 - clip_epsilon, 1 + clip_epsilon) * advantage)
    policy_loss = -weighted_mean(surrogate, weights)
    head_value_losses = 0.5 * weighted_mean(jnp.square(values - value_targets), weights, axis=0)
    value_loss = jnp.sum(head_value_losses)
    total = policy_loss + value_loss_coef * value_loss - entropy_cost * entropy
    metrics = {
        "loss/policy": policy_loss,
        "loss/value": value_loss,
        "loss/entropy": entropy,
        "loss/approx_kl": weighted_mean(old_log_prob - log_prob, weights),
        "loss/clip_fraction": weighted_mean((jnp.abs(ratio - 1.0) > clip_epsilon).astype(jnp.float32), weights),
        **{f"loss/value_{name}": head_value_losses[i] for i, name in enumerate(value_heads)},
    }
    return total, metrics
