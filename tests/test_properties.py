"""Property tests (hypothesis) over every registered task and every agent.

Tasks, for any reset key and any action, in range or not: every observation has its
declared shape and is finite, the reward and every metric are finite, ``done`` is 0 or
1, and an out-of-range action acts exactly as its clip to [-1, 1] (the protocol's
action box). Two compiled programs per task, its jitted ``reset`` and ``step`` (those of
the Gymnasium adapter, shared through the compilation cache), so the examples cost no
compilation.

Agents, for any finite observation, however large: the deterministic and the sampled
action have the task's action size, are finite and lie in [-1, 1]; DQN's are rows of
its discrete action table. Residual PPO acts with ``residual_action(base, PPO action,
scale)`` (its ``act``), so its property is that function's: inside [-1, 1] for any
base and residual, the base itself for a zero residual.

Examples are derandomised (the same ones on every run) and none is stored. Floats are
drawn without subnormals: XLA on CPU flushes them to zero, so ``base + 0 * residual``
of a subnormal base is 0, a property of the arithmetic, not of the code.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjx_dex import agents, demos, tasks
from mjx_dex.agents.updates import all_finite
from mjx_dex.wrappers import residual_action
from toy_tasks import DiscretePointReach, PointReach

PROPERTY_SETTINGS = settings(max_examples=6, deadline=None, derandomize=True, database=None)
SEEDS = st.integers(min_value=0, max_value=2**31 - 1)
ACTION_ENTRY = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, width=32, allow_subnormal=False)


@functools.cache
def task_program(name: str):
    """The task and its jitted ``reset`` and ``step``, unbatched: the programs ``mjx_dex.gym``'s
    single env compiles (tests/test_gym.py), so one of the two files finds the other's in
    the persistent compilation cache."""
    task = tasks.make(name)
    return task, jax.jit(task.reset), jax.jit(task.step)


@pytest.mark.parametrize("name", tasks.list_tasks())
def test_task_steps_are_finite_shaped_and_clip_their_actions(name):
    task, reset, step = task_program(name)

    @PROPERTY_SETTINGS
    @given(seed=SEEDS, action=st.lists(ACTION_ENTRY, min_size=task.action_size, max_size=task.action_size))
    def check(seed, action):
        state = reset(jax.random.PRNGKey(seed))
        raw_action = np.asarray(action, np.float32)
        raw, clipped = jax.device_get((step(state, raw_action), step(state, np.clip(raw_action, -1.0, 1.0))))
        state = jax.device_get(state)
        for key, shape in task.observation_size.items():
            assert state.obs[key].shape == tuple(shape) and raw.obs[key].shape == tuple(shape), key
        assert all_finite(state.obs) and all_finite(state.metrics)
        assert all_finite(raw.obs) and all_finite(raw.reward) and all_finite(raw.metrics)
        assert raw.done in (0.0, 1.0)
        for field in ("obs", "reward", "done", "metrics"):
            jax.tree.map(np.testing.assert_array_equal, getattr(raw, field), getattr(clipped, field))

    check()


def demo_dataset(path: str) -> str:
    """A PointReach dataset of random observations and actions in [-1, 1] (shapes are what BC needs)."""
    rng = np.random.default_rng(0)
    steps, episodes = 8, 16
    observations = rng.normal(size=(steps, episodes, 2)).astype(np.float32)
    actions = rng.uniform(-1, 1, size=(steps, episodes, 1)).astype(np.float32)
    data = demos.from_rollout(observations, actions, np.ones((steps, episodes), bool), np.zeros(episodes), np.zeros(episodes),
                              "point_reach", None, source="random")  # fmt: skip
    return demos.save(path, data)


@pytest.fixture(scope="module")
def agent_programs(tmp_path_factory):
    """Per agent: (agent, policy params after init, jitted act, jitted sample_action or None)."""
    demos_path = demo_dataset(str(tmp_path_factory.mktemp("demos") / "point_reach.npz"))
    built = {}
    for name, task in (("ppo", PointReach()), ("sac", PointReach()), ("dqn", DiscretePointReach()), ("bc", PointReach())):
        config = agents.config_class(name)().smoke()
        if name == "bc":
            config = dataclasses.replace(config, demos_path=demos_path, batch_size=16)
        agent = agents.make(name, config, task, 20)
        params = agent.policy(jax.jit(agent.init)(jax.random.PRNGKey(0)))
        sample = jax.jit(agent.sample_action) if hasattr(agent, "sample_action") else None
        built[name] = (agent, params, jax.jit(agent.act), sample)
    return built


OBSERVATIONS = st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, width=32, allow_subnormal=False), min_size=8, max_size=8)


@pytest.mark.parametrize("name", ["ppo", "sac", "dqn", "bc"])
def test_agent_actions_are_finite_and_inside_the_action_box(agent_programs, name):
    agent, params, act, sample = agent_programs[name]
    table = np.asarray(DiscretePointReach.discrete_actions, np.float32) if name == "dqn" else None

    @PROPERTY_SETTINGS
    @given(values=OBSERVATIONS, seed=SEEDS)
    def check(values, seed):
        state = jnp.asarray(values, jnp.float32).reshape(4, 2)
        obs = {"state": state, "privileged_state": state}
        actions = [act(params, obs)] + ([sample(params, obs, jax.random.PRNGKey(seed))] if sample else [])
        for action in map(np.asarray, actions):
            assert action.shape == (4, 1) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
            if table is not None:
                assert all(any(np.array_equal(row, choice) for choice in table) for row in action)

    check()


@PROPERTY_SETTINGS
@given(
    base=st.lists(st.floats(-1.0, 1.0, width=32, allow_subnormal=False), min_size=7, max_size=7),
    residual=st.lists(st.floats(-1.0, 1.0, width=32, allow_subnormal=False), min_size=7, max_size=7),
    scale=st.floats(min_value=1e-3, max_value=4.0),
)
def test_residual_ppo_action_stays_in_the_box_and_is_the_base_for_a_zero_residual(base, residual, scale):
    base, residual = jnp.asarray(base), jnp.asarray(residual)
    action = np.asarray(residual_action(base, residual, scale))
    assert np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(np.asarray(residual_action(base, jnp.zeros_like(residual), scale)), np.asarray(base))
