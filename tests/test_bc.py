"""Behaviour cloning fits an expert's demonstrations on PointReach, resumes exactly, and
the residual action wrapper with a zero residual acts exactly as its base policy."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import agents, demos
from mjx_dex.agents import acting
from mjx_dex.agents.bc import BC, BCConfig, bc_loss, split_episodes
from mjx_dex.checkpoint import Checkpointer
from mjx_dex.config import ConfigError
from mjx_dex.wrappers import ResidualAction, residual_action
from toy_tasks import PointReach

EPISODE_LENGTH = 20
NUM_EPISODES = 64


def expert(obs):
    """Moves straight to the goal at full speed, slowing near it: clip(5 (goal - x), -1, 1)."""
    position, goal = obs["state"][..., 0], obs["state"][..., 1]
    return jnp.clip(5.0 * (goal - position), -1.0, 1.0)[..., None]


@pytest.fixture(scope="module")
def demo_path(tmp_path_factory):
    """NUM_EPISODES expert episodes of EPISODE_LENGTH steps on PointReach, written in the demo format."""
    _, eval_env = acting.make_envs(PointReach(), EPISODE_LENGTH)

    @jax.jit
    def collect(key):
        def step(state, _):
            action = expert(state.obs)
            next_state = eval_env.step(state, action)
            return next_state, (state.obs["state"], action, next_state.reward)

        return jax.lax.scan(step, eval_env.reset(jax.random.split(key, NUM_EPISODES)), None, EPISODE_LENGTH)[1]

    observations, actions, rewards = jax.device_get(collect(jax.random.PRNGKey(7)))
    valid = np.ones(observations.shape[:2], bool)
    data = demos.from_rollout(observations, actions, valid, rewards.sum(0), np.ones(NUM_EPISODES), "point_reach", None, source="expert")
    return demos.save(str(tmp_path_factory.mktemp("demos") / "point_reach.npz"), data)


CONFIG = BCConfig(num_iterations=60, batch_size=64, learning_rate=3e-3, validation_fraction=0.25, hidden_sizes=(32, 32), num_eval_envs=64)


@pytest.fixture(scope="module")
def compiled(demo_path):
    agent = agents.make("bc", dataclasses.replace(CONFIG, demos_path=demo_path), PointReach(), EPISODE_LENGTH)
    keys = jax.device_put(jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)]), jax.devices()[0])
    return agent, keys, jax.jit(jax.vmap(agent.init)), jax.jit(jax.vmap(agent.iteration)), jax.jit(jax.vmap(agent.evaluate))


@pytest.fixture(scope="module")
def trained(compiled):
    agent, keys, init, iterate, evaluate = compiled
    state = init(keys)
    before = evaluate(state, keys)
    losses = []
    for _ in range(CONFIG.num_iterations):
        state, metrics = iterate(state)
        losses.append(metrics["loss/train"])
    return state, np.stack(losses, 1), before, evaluate(state, keys)


def test_bc_loss_is_the_mean_squared_error():
    predicted = jnp.array([[0.5, -1.0], [0.0, 2.0]])
    target = jnp.array([[0.0, -1.0], [1.0, 0.0]])
    assert float(bc_loss(predicted, target)) == pytest.approx((0.25 + 0.0 + 1.0 + 4.0) / 4)


def test_split_holds_out_whole_episodes_deterministically():
    train, validation = split_episodes(10, 0.25, seed=3)
    assert len(validation) == 2 and len(train) == 8
    assert sorted(np.concatenate([train, validation]).tolist()) == list(range(10))
    again = split_episodes(10, 0.25, seed=3)
    np.testing.assert_array_equal(again[1], validation)
    assert len(split_episodes(2, 0.01, 0)[1]) == 1 and len(split_episodes(5, 0.0, 0)[1]) == 0


def test_bc_reaches_a_low_validation_loss_and_the_experts_return(trained, demo_path):
    state, losses, before, after = trained
    assert np.all(losses[:, -1] < 0.2 * losses[:, 0])
    # against predicting the mean action: the held-out error is a few percent of the actions' variance
    action_variance = float(np.var(demos.load(demo_path).actions))
    validation = np.asarray(after["eval/loss/validation"])
    assert np.all(validation < 0.03 * action_variance), (validation, action_variance)
    # the expert's own return on these episodes is about -5.6 (distance shrinking at 0.2 per step)
    assert np.all(np.asarray(after["eval/episode/return"]) > np.asarray(before["eval/episode/return"]) + 3.0)
    assert np.all(np.asarray(after["eval/episode/return"]) > -8.0), after["eval/episode/return"]


def test_resume_from_a_checkpoint_is_exact(compiled, tmp_path):
    agent, keys, init, iterate, _ = compiled
    state = init(keys)
    for _ in range(3):
        state, _ = iterate(state)
    checkpointer = Checkpointer(str(tmp_path / "checkpoints"))
    checkpointer.save(3, state, {})
    checkpointer.close()
    restored = Checkpointer(str(tmp_path / "checkpoints")).restore_state(init(keys))
    for _ in range(2):
        state, expected = iterate(state)
        restored, found = iterate(restored)
    for a, b in zip(jax.tree.leaves((state, expected)), jax.tree.leaves((restored, found))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_zero_residual_acts_exactly_as_the_base_policy(trained, compiled):
    agent, *_ = compiled
    state = trained[0]
    params = jax.tree.map(lambda x: x[0], agent.policy(state))

    def base(obs):
        return agent.act(params, obs)

    _, bare = acting.make_envs(PointReach(), EPISODE_LENGTH)
    _, residual = acting.make_envs(ResidualAction(PointReach(), base, scale=0.5), EPISODE_LENGTH)

    @jax.jit
    def run(key):
        def step(carry, _):
            bare_state, residual_state = carry
            bare_state = bare.step(bare_state, base(bare_state.obs))
            residual_state = residual.step(residual_state, jnp.zeros((8, 1)))
            return (bare_state, residual_state), (bare_state.obs["state"], residual_state.obs["state"])

        keys = jax.random.split(key, 8)
        return jax.lax.scan(step, (bare.reset(keys), residual.reset(keys)), None, EPISODE_LENGTH)[1]

    bare_obs, residual_obs = run(jax.random.PRNGKey(3))
    np.testing.assert_array_equal(np.asarray(bare_obs), np.asarray(residual_obs))
    np.testing.assert_array_equal(residual_action(jnp.array([0.9, -0.2]), jnp.array([1.0, -1.0]), 0.5), jnp.array([1.0, -0.7]))


def test_bad_input_is_refused(demo_path, tmp_path):
    with pytest.raises(ConfigError, match="num_envs"):
        BCConfig(num_envs=8)
    with pytest.raises(ConfigError, match="validation_fraction"):
        BCConfig(validation_fraction=1.0)
    too_big = BC(dataclasses.replace(CONFIG, demos_path=demo_path, batch_size=10_000), PointReach(), EPISODE_LENGTH)
    with pytest.raises(ConfigError, match="batch_size"):
        too_big.dataset()
    missing = BC(dataclasses.replace(CONFIG, demos_path=str(tmp_path / "none.npz")), PointReach(), EPISODE_LENGTH)
    with pytest.raises(FileNotFoundError, match="no demonstration file"):
        missing.init(jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="scale must be > 0"):
        ResidualAction(PointReach(), lambda obs: obs["state"][..., :1], 0.0)


def test_the_dataset_is_read_again_when_its_file_changes(demo_path, tmp_path):
    path = str(tmp_path / "demos.npz")
    full = demos.load(demo_path)
    demos.save(path, full)
    agent = BC(dataclasses.replace(CONFIG, demos_path=path), PointReach(), EPISODE_LENGTH)
    first = agent.dataset()
    assert agent.dataset() is first  # loaded once while the file stays the same
    demos.save(path, full.episodes(np.arange(NUM_EPISODES // 2)))
    half = agent.dataset()
    assert half["train_obs"].shape[0] + half["validation_obs"].shape[0] == full.num_steps // 2
