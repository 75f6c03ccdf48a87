"""Shared test setup: JAX's persistent compilation cache outside the repository, and
session-scoped compiled objects so that each expensive function compiles once."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
CACHE_DIR = os.environ.setdefault("MJX_DEX_COMPILATION_CACHE", os.path.expanduser("~/.cache/mjx_dex/jax"))

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_compilation_cache_dir", CACHE_DIR)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


@pytest.fixture(scope="session")
def hand_block():
    from mjx_dex import tasks

    return tasks.make("hand_block")


@pytest.fixture(scope="session")
def hand_egg():
    from mjx_dex import tasks

    return tasks.make("hand_egg")
