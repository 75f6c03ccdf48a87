"""Optimiser steps that a non-finite gradient cannot poison.

``guarded_update`` applies one optax step unless some gradient entry is NaN or
infinite; then the parameters and the optimiser state are returned unchanged (Adam's
moments and step count included) and the step counts as skipped. Every agent reports
the skipped steps of an iteration as ``train/skipped_updates``. With finite gradients
the result is exactly optax's.
"""

import jax
import jax.numpy as jnp
import optax


def all_finite(tree) -> jax.Array:
    """True when every entry of every leaf of ``tree`` is finite."""
    leaves = jax.tree.leaves(tree)
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in leaves])) if leaves else jnp.array(True)


def guarded_update(optimizer: optax.GradientTransformation, grads, opt_state, params):
    """``(params, opt_state, skipped)`` after one step of ``optimizer``; ``skipped`` is 1.0
    (and nothing changed) when a gradient is non-finite, else 0.0."""
    finite = all_finite(grads)
    updates, new_opt_state = optimizer.update(grads, opt_state, params)
    new_params = optax.apply_updates(params, updates)

    def keep(new, old):
        return jax.tree.map(lambda n, o: jnp.where(finite, n, o), new, old)

    return keep(new_params, params), keep(new_opt_state, opt_state), 1.0 - finite.astype(jnp.float32)
