"""guarded_update: a non-finite gradient leaves parameters and Adam's state untouched and is counted."""

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_dex.agents.updates import all_finite, guarded_update


def test_a_finite_gradient_is_exactly_optaxs_step():
    optimizer = optax.adam(0.1)
    params = {"w": jnp.array([1.0, -2.0]), "b": jnp.array(0.5)}
    grads = {"w": jnp.array([0.3, -0.1]), "b": jnp.array(2.0)}
    state = optimizer.init(params)
    updates, expected_state = optimizer.update(grads, state, params)
    new_params, new_state, skipped = guarded_update(optimizer, grads, state, params)
    # Adam's first step moves each entry by -lr * sign(g): hand-computed values
    np.testing.assert_allclose(new_params["w"], [0.9, -1.9], rtol=1e-5)
    np.testing.assert_allclose(new_params["b"], 0.4, rtol=1e-5)
    for a, b in zip(jax.tree.leaves(new_state), jax.tree.leaves(expected_state)):
        np.testing.assert_array_equal(a, b)
    assert float(skipped) == 0.0


def test_a_non_finite_gradient_changes_nothing_and_counts_as_skipped():
    optimizer = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(0.1))
    params = {"w": jnp.array([1.0, -2.0])}
    state = optimizer.init(params)
    params, state, _ = guarded_update(optimizer, {"w": jnp.array([0.3, 0.2])}, state, params)
    for bad in (jnp.nan, jnp.inf, -jnp.inf):
        new_params, new_state, skipped = guarded_update(optimizer, {"w": jnp.array([bad, 0.2])}, state, params)
        assert float(skipped) == 1.0
        for a, b in zip(jax.tree.leaves((new_params, new_state)), jax.tree.leaves((params, state))):
            np.testing.assert_array_equal(a, b)
    assert bool(all_finite({"a": jnp.ones(3), "b": ()})) and not bool(all_finite([jnp.array([1.0, jnp.nan])]))
