"""Running observation statistics: hand-computed values, and non-finite samples never absorbed."""

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex import normalization


def folded(*batches):
    stats = normalization.init_statistics({"x": jnp.zeros(2)})
    for batch in batches:
        stats = normalization.update_statistics(stats, {"x": jnp.asarray(batch, jnp.float32)}, batch_ndim=1)
    return stats


def test_two_batches_give_the_mean_and_variance_of_all_samples():
    stats = folded([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]], [[4.0, 40.0], [5.0, 50.0]])
    assert float(stats.count) == 5.0
    np.testing.assert_allclose(stats.mean["x"], [3.0, 30.0], rtol=1e-6)
    # squared deviations from the mean: 4 + 1 + 0 + 1 + 4 = 10 (and 100x for the second entry)
    np.testing.assert_allclose(stats.sum_squared_deviations["x"], [10.0, 1000.0], rtol=1e-6)


def test_non_finite_samples_are_left_out_and_the_rest_folded():
    clean = [[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]]
    dirty = [[1.0, 10.0], [np.nan, 0.0], [2.0, 20.0], [0.0, np.inf], [3.0, 30.0]]
    expected, found = folded([[4.0, 40.0]], clean), folded([[4.0, 40.0]], dirty)
    assert float(found.count) == 4.0
    for a, b in zip(jax.tree.leaves(expected), jax.tree.leaves(found)):
        np.testing.assert_allclose(b, a, rtol=1e-6)
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(found))


def test_a_batch_of_only_non_finite_samples_changes_nothing():
    before = folded([[1.0, 2.0], [3.0, 4.0]])
    after = normalization.update_statistics(before, {"x": jnp.array([[np.nan, 1.0], [-np.inf, 1.0]])}, batch_ndim=1)
    for a, b in zip(jax.tree.leaves(before), jax.tree.leaves(after)):
        np.testing.assert_array_equal(b, a)
    empty = normalization.update_statistics(folded(), {"x": jnp.full((3, 2), np.nan)}, batch_ndim=1)
    assert float(empty.count) == 0.0 and all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(empty))


def test_a_finite_batch_folds_exactly_as_the_unchecked_formula():
    """Chan et al.'s update written out: the finite path adds no rounding of its own."""
    rng = np.random.default_rng(0)
    first, second = rng.normal(size=(7, 2)).astype(np.float32), rng.normal(size=(5, 2)).astype(np.float32)
    stats = folded(first, second)
    count_a, count_b = 7.0, 5.0
    a = folded(first)
    mean_b = jnp.mean(jnp.asarray(second), axis=0)
    ssd_b = jnp.sum(jnp.square(jnp.asarray(second) - mean_b), axis=0)
    delta = mean_b - a.mean["x"]
    total = count_a + count_b
    np.testing.assert_array_equal(stats.mean["x"], a.mean["x"] + delta * count_b / total)
    np.testing.assert_array_equal(stats.sum_squared_deviations["x"],
                                  a.sum_squared_deviations["x"] + ssd_b + jnp.square(delta) * count_a * count_b / total)  # fmt: skip
