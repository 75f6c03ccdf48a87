"""Learning-rate schedules that read the training signal.

``kl_adaptive_learning_rate`` is the KL-adaptive step size of Schulman et al. (2017,
"Proximal Policy Optimization Algorithms", section 4, where it adapts the KL penalty's
coefficient) as the massively parallel PPO implementations apply it to Adam's learning
rate (Rudin et al. 2022, "Learning to walk in minutes using massively parallel deep
RL"; rl_games' ``adaptive`` schedule behind Isaac Gym's Shadow Hand configs): after an
epoch whose mean approximate KL between the old and the new policy exceeds twice the
desired KL, the learning rate is divided by ``factor``; below half of it, multiplied by
``factor``; it stays within ``[min_learning_rate, max_learning_rate]``.
"""

import jax.numpy as jnp
import optax


def kl_adaptive_learning_rate(learning_rate, approx_kl, desired_kl: float, factor: float = 1.5,
                              min_learning_rate: float = 1e-6, max_learning_rate: float = 1e-2):  # fmt: skip
    """The next learning rate after an epoch of mean approximate KL ``approx_kl`` (module docstring)."""
    scaled = jnp.where(approx_kl > 2.0 * desired_kl, learning_rate / factor,
                       jnp.where(approx_kl < 0.5 * desired_kl, learning_rate * factor, learning_rate))  # fmt: skip
    return jnp.clip(scaled, min_learning_rate, max_learning_rate).astype(jnp.float32)


def adam_with_clipping(learning_rate, max_grad_norm: float, injected: bool) -> optax.GradientTransformation:
    """Global-norm clipping then Adam. ``injected``: the learning rate lives in the optimiser
    state (``optax.inject_hyperparams``), where ``learning_rate_of``/``with_learning_rate`` read and set it."""

    def chain(learning_rate):
        return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(learning_rate))

    return optax.inject_hyperparams(chain)(learning_rate=learning_rate) if injected else chain(learning_rate)


def learning_rate_of(opt_state):
    """The learning rate an ``adam_with_clipping(..., injected=True)`` state holds."""
    return opt_state.hyperparams["learning_rate"]


def with_learning_rate(opt_state, learning_rate):
    """``opt_state`` (of ``adam_with_clipping(..., injected=True)``) with another learning rate."""
    return opt_state._replace(hyperparams={**opt_state.hyperparams, "learning_rate": jnp.asarray(learning_rate, jnp.float32)})
