"""The on-device ring buffer: wrap-around, uniform sampling over what was written, jit and vmap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from mjx_dex.agents import replay
from mjx_dex.config import ConfigError


def _items(values):
    """Items whose every leaf encodes the item's id, so a sample says which items it drew."""
    values = jnp.asarray(values, jnp.int32)
    return {"id": values, "obs": {"x": jnp.stack([values, -values], axis=-1).astype(jnp.float32)}}


EXAMPLE = {"id": jnp.zeros((), jnp.int32), "obs": {"x": jnp.zeros(2, jnp.float32)}}


def test_insert_wraps_around_and_overwrites_the_oldest_items():
    buffer = replay.init(EXAMPLE, capacity=5)
    assert replay.capacity(buffer) == 5 and int(buffer.size) == 0 and int(buffer.position) == 0
    buffer = replay.insert(buffer, _items([1, 2, 3]))
    assert (int(buffer.position), int(buffer.size)) == (3, 3)
    buffer = replay.insert(buffer, _items([4, 5, 6, 7]))
    assert (int(buffer.position), int(buffer.size)) == (2, 5)
    np.testing.assert_array_equal(buffer.data["id"], [6, 7, 3, 4, 5])
    np.testing.assert_array_equal(buffer.data["obs"]["x"][:, 1], [-6, -7, -3, -4, -5])
    assert buffer.data["id"].dtype == jnp.int32 and buffer.data["obs"]["x"].dtype == jnp.float32


def test_a_batch_larger_than_the_buffer_keeps_its_last_items_as_single_inserts_would():
    whole = replay.insert(replay.insert(replay.init(EXAMPLE, 4), _items([1])), _items(range(2, 12)))
    single = replay.insert(replay.init(EXAMPLE, 4), _items([1]))
    for value in range(2, 12):
        single = replay.insert(single, _items([value]))
    for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(single)):
        np.testing.assert_array_equal(a, b)
    assert (int(whole.position), int(whole.size)) == (3, 4)
    assert sorted(np.asarray(whole.data["id"]).tolist()) == [8, 9, 10, 11]


def _chi_square_p(samples, categories):
    counts = np.array([np.sum(samples == c) for c in categories])
    assert counts.sum() == samples.size  # nothing outside the categories
    return stats.chisquare(counts).pvalue


def test_sampling_is_uniform_over_the_items_written_after_a_wrap_around():
    buffer = replay.init(EXAMPLE, capacity=16)
    insert = jax.jit(replay.insert)
    for start in (0, 7, 14):  # 21 items into 16 slots: ids 0-4 are overwritten
        buffer = insert(buffer, _items(range(start, start + 7)))
    batch = jax.jit(replay.sample, static_argnums=2)(buffer, jax.random.PRNGKey(0), 32_000)
    ids = np.asarray(batch["id"])
    np.testing.assert_array_equal(np.asarray(batch["obs"]["x"][:, 0]), ids)  # leaves stay together
    assert _chi_square_p(ids, range(5, 21)) > 0.01


def test_slots_never_written_are_never_sampled():
    buffer = replay.insert(replay.init(EXAMPLE, capacity=16), _items([1, 2, 3, 4, 5]))
    ids = np.asarray(replay.sample(buffer, jax.random.PRNGKey(1), 10_000)["id"])
    assert set(np.unique(ids).tolist()) == {1, 2, 3, 4, 5}
    assert _chi_square_p(ids, range(1, 6)) > 0.01


def test_the_buffer_vmaps_over_seeds():
    def run(key):
        buffer = replay.init(EXAMPLE, capacity=8)
        values = jax.random.randint(key, (6,), 100, 1000)
        buffer = replay.insert(buffer, _items(values))
        return buffer, replay.sample(buffer, key, 4)

    keys = jax.random.split(jax.random.PRNGKey(2), 3)
    buffers, batches = jax.jit(jax.vmap(run))(keys)
    assert buffers.data["id"].shape == (3, 8) and buffers.size.tolist() == [6, 6, 6]
    for seed in range(3):
        assert set(np.asarray(batches["id"][seed]).tolist()) <= set(np.asarray(buffers.data["id"][seed, :6]).tolist())
    assert not np.array_equal(buffers.data["id"][0], buffers.data["id"][1])


@pytest.mark.parametrize(
    "sizes, field",
    [
        (dict(batch_size=64, replay_capacity=32), "replay_capacity"),
        (dict(transitions_per_iteration=128, replay_capacity=100), "replay_capacity"),
        (dict(min_replay_size=2000), "min_replay_size"),
        (dict(replay_ratio=1.25), "replay_ratio"),
        (dict(replay_ratio=0.25), "replay_ratio"),
        (dict(replay_ratio=0.0), "replay_ratio"),
    ],
)
def test_check_sizes_refuses_inconsistent_sizes_naming_the_field(sizes, field):
    arguments = dict(transitions_per_iteration=64, batch_size=32, replay_capacity=1024, min_replay_size=64, replay_ratio=2.0)
    assert replay.check_sizes(**arguments) == 4
    with pytest.raises(ConfigError, match=f"'{field}'"):
        replay.check_sizes(**{**arguments, **sizes})


def test_items_of_zero_weight_never_enter_the_buffer():
    buffer = replay.init({"x": jnp.zeros(())}, 6)
    items = {"x": jnp.arange(6.0).reshape(2, 3)}  # (time, envs)
    buffer = replay.insert_rollout(buffer, items, jnp.array([[1.0, 0.0, 1.0], [1.0, 0.0, 1.0]]))
    assert int(buffer.size) == 4 and int(buffer.position) == 4
    np.testing.assert_array_equal(np.asarray(buffer.data["x"])[:4], [0.0, 2.0, 3.0, 5.0])
    buffer = replay.insert_rollout(buffer, {"x": 10.0 + jnp.arange(4.0).reshape(2, 2)}, jnp.array([[0.0, 1.0], [1.0, 0.0]]))
    assert int(buffer.size) == 6 and int(buffer.position) == 0
    buffer = replay.insert_rollout(buffer, {"x": jnp.array([[20.0], [21.0]])}, jnp.ones((2, 1)))  # wraps around
    assert int(buffer.size) == 6 and int(buffer.position) == 2
    np.testing.assert_array_equal(np.asarray(buffer.data["x"]), [20.0, 21.0, 3.0, 5.0, 11.0, 12.0])
    same = replay.insert_rollout(replay.init({"x": jnp.zeros(())}, 16), items, jnp.ones((2, 3)))
    plain = replay.insert_rollout(replay.init({"x": jnp.zeros(())}, 16), items)
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(same), jax.tree.leaves(plain)))
