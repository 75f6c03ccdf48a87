"""Double DQN learns DiscretePointReach with two seeds under vmap, resumes exactly, refuses continuous tasks."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import agents, normalization
from mjx_dex.agents import acting, replay
from mjx_dex.agents.dqn import DQN, DQNConfig, double_q_loss, linear_epsilon
from mjx_dex.checkpoint import Checkpointer
from mjx_dex.config import ConfigError
from toy_tasks import DiscretePointReach, PointReach

EPISODE_LENGTH = 20
CONFIG = DQNConfig(
    num_envs=16,
    unroll_length=8,
    num_iterations=60,
    batch_size=128,
    replay_capacity=8192,
    min_replay_size=256,  # two iterations of uniformly random actions
    replay_ratio=8.0,  # 8 gradient steps per iteration
    learning_rate=3e-3,
    discount=0.9,
    target_update="periodic",
    target_update_period=16,  # gradient steps: every second learning iteration
    epsilon_decay_steps=3000,
    hidden_sizes=(32, 32),
    num_eval_envs=64,
)


@pytest.fixture(scope="module")
def compiled():
    """The agent and its jitted, seed-vmapped init / iteration / evaluate (compiled once for the file)."""
    agent = agents.make("dqn", CONFIG, DiscretePointReach(), EPISODE_LENGTH)
    # committed to the device like the arrays a checkpoint restores, so resuming reuses the compiled iteration
    keys = jax.device_put(jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)]), jax.devices()[0])
    return agent, keys, jax.jit(jax.vmap(agent.init)), jax.jit(jax.vmap(agent.iteration)), jax.jit(jax.vmap(agent.evaluate))


@pytest.fixture(scope="module")
def trained(compiled):
    agent, keys, init, iterate, evaluate = compiled
    state = init(keys)
    before = evaluate(state, keys)
    history = []
    for _ in range(CONFIG.num_iterations):
        state, metrics = iterate(state)
        history.append(metrics)
    metrics = jax.tree.map(lambda *xs: np.stack(xs, axis=1), *history)
    return state, metrics, before, evaluate(state, keys)


def test_learning_improves_the_evaluation_return(trained):
    _, _, before, after = trained
    before, after = np.asarray(before["eval/episode/return"]), np.asarray(after["eval/episode/return"])
    # the untrained greedy policy goes one way whatever the goal (about -11); a good one reaches it (about -2)
    assert np.all(after > before + 3.0), (before, after)
    assert np.all(after > -6.0), after


def test_metrics_epsilon_schedule_and_learning_start(trained):
    state, metrics, _, _ = trained
    assert state.iteration.tolist() == [CONFIG.num_iterations] * 2
    for name in ("loss/q", "q/mean", "q/target", "epsilon", "train/reward", "train/episodes", "train/diverged",
                 "episode_end/episode/return"):  # fmt: skip
        assert metrics[name].shape == (2, CONFIG.num_iterations), name
        assert np.all(np.isfinite(metrics[name])), name
    np.testing.assert_array_equal(metrics["train/learning"][:, 0], 0.0)
    np.testing.assert_array_equal(metrics["train/learning"][:, 1:], 1.0)
    # epsilon: 1 while warming up (iterations 0 and 1: the buffer holds < 256 at their start), then
    # linear in the env steps done before the iteration, 128 per iteration, down to 0.05 at 3000 steps
    steps = np.arange(CONFIG.num_iterations) * CONFIG.env_steps_per_iteration
    expected = np.where(steps < CONFIG.min_replay_size, 1.0, 1.0 - 0.95 * np.minimum(steps / 3000, 1.0))
    np.testing.assert_allclose(metrics["epsilon"][0], expected, rtol=1e-6)
    assert metrics["epsilon"][0, -1] == pytest.approx(0.05)
    kernel = jax.tree.leaves(state.q_params)[0]
    assert not np.allclose(kernel[0], kernel[1])  # the seeds differ


def test_the_buffer_records_the_index_of_the_action_the_environment_stepped_with(trained):
    buffer = trained[0].buffer
    index = np.asarray(buffer.data["action_index"][0, : int(buffer.size[0])])
    assert set(np.unique(index).tolist()) == {0, 1, 2}
    # PointReach moves the point by 0.2 * action; next_obs is the observation reached, before any reset
    moved = buffer.data["next_obs"]["state"][0, : len(index), 0] - buffer.data["obs"]["state"][0, : len(index), 0]
    np.testing.assert_allclose(moved, 0.2 * np.array([-1.0, 0.0, 1.0])[index], atol=1e-5)


def test_periodic_target_update_copies_the_online_network_every_period_of_gradient_steps(compiled, trained):
    # learning starts in iteration 2 (min_replay_size: two iterations' transitions): 59 x 8 gradient steps in 60
    assert np.asarray(trained[0].gradient_steps).tolist() == [59 * 8] * len(np.asarray(trained[0].gradient_steps))
    agent, keys, init, iterate, _ = compiled
    state = init(keys)
    equal = []
    for _ in range(4):  # gradient steps 8, 16 (a copy), 24 after iterations 2, 3, 4
        state, _ = iterate(state)
        equal.append(all(np.array_equal(q, t) for q, t in zip(jax.tree.leaves(state.q_params), jax.tree.leaves(state.target_q_params))))
    assert np.asarray(state.gradient_steps).tolist() == [24] * len(keys)
    assert equal == [True, False, True, False]  # no step yet (both initial), 8 steps, a copy at 16, 8 more


def test_polyak_target_update_averages_after_every_gradient_step():
    config = dataclasses.replace(CONFIG, target_update="polyak", tau=0.25)
    agent = DQN(config, DiscretePointReach(), EPISODE_LENGTH)

    @jax.jit
    def one_step():
        example = {"state": jnp.zeros(2)}
        q_params = agent.q_net.init(jax.random.PRNGKey(0), example["state"])
        target_params = agent.q_net.init(jax.random.PRNGKey(1), example["state"])
        obs = {"state": jax.random.normal(jax.random.PRNGKey(2), (64, 2))}
        items = {"obs": obs, "next_obs": obs, "action_index": jnp.arange(64, dtype=jnp.int32) % 3,
                 "reward": jnp.ones(64), "termination": jnp.zeros(64)}  # fmt: skip
        buffer = replay.insert(replay.init(jax.tree.map(lambda x: x[0], items), 64), items)
        carry = (q_params, target_params, agent.optimizer.init(q_params), jnp.zeros((), jnp.int32))
        stats = normalization.init_statistics(example)
        (new_q, new_target, _, _), _ = agent._gradient_step(stats, buffer, carry, jax.random.PRNGKey(3))
        return q_params, target_params, new_q, new_target

    q_params, target_params, new_q, new_target = one_step()
    for q, old, new in zip(jax.tree.leaves(new_q), jax.tree.leaves(target_params), jax.tree.leaves(new_target)):
        np.testing.assert_allclose(new, 0.25 * q + 0.75 * old, rtol=1e-5, atol=1e-7)
    assert not np.allclose(jax.tree.leaves(new_q)[0], jax.tree.leaves(q_params)[0])


def test_per_env_marks_exactly_the_environment_state(compiled, trained):
    agent, state = compiled[0], trained[0]
    flags = agent.per_env(state)
    assert jax.tree.structure(flags) == jax.tree.structure(state)
    assert jax.tree.leaves(flags.env_state) and all(jax.tree.leaves(flags.env_state))
    assert not any(jax.tree.leaves(flags.replace(env_state=None)))


def test_resume_restores_the_run_bit_for_bit_replay_buffer_included(compiled, tmp_path):
    agent, keys, init, iterate, _ = compiled
    total, first = 5, 3
    straight = init(keys)
    for _ in range(total):
        straight, _ = iterate(straight)

    part = init(keys)
    for _ in range(first):
        part, _ = iterate(part)
    checkpointer = Checkpointer(str(tmp_path / "checkpoints"))
    checkpointer.save(first, part, dataclasses.asdict(CONFIG))
    checkpointer.close()
    restored = Checkpointer(str(tmp_path / "checkpoints")).restore_state(jax.eval_shape(init, keys))
    assert restored.buffer.size.tolist() == [first * CONFIG.env_steps_per_iteration] * 2
    for _ in range(total - first):
        restored, _ = iterate(restored)

    for path, a, b in zip(
        jax.tree_util.tree_flatten_with_path(straight)[0], jax.tree.leaves(straight), jax.tree.leaves(restored)
    ):
        np.testing.assert_array_equal(a, b, err_msg=jax.tree_util.keystr(path[0]))


def test_the_smoke_config_builds_a_consistent_program():
    config = DQNConfig().smoke()
    assert config.env_steps_per_iteration <= 16 and config.gradient_steps_per_iteration >= 1
    agent = agents.make("dqn", config, DiscretePointReach(), 10)
    assert agents.config_class("dqn") is DQNConfig and isinstance(agent, DQN)
    state = jax.eval_shape(agent.init, jax.random.PRNGKey(0))
    next_state, metrics = jax.eval_shape(agent.iteration, state)
    assert jax.tree.structure(next_state) == jax.tree.structure(state)
    assert all(m.shape == () for m in jax.tree.leaves(metrics))
    assert state.buffer.data["action_index"].dtype == jnp.int32
    assert jax.eval_shape(agent.act, agent.policy(state), state.env_state.obs).shape == (config.num_envs, 1)


# -- pure functions on hand-computed numbers ------------------------------------------


def test_double_q_loss_on_hand_computed_numbers():
    q = jnp.array([[1.0, 2.0, 3.0], [0.5, 0.0, 0.0]])
    action_index = jnp.array([0, 0])
    next_online_q = jnp.array([[0.0, 5.0, 1.0], [1.0, 0.0, 0.0]])
    next_target_q = jnp.array([[10.0, 4.0, 7.0], [2.0, 9.0, 9.0]])
    loss, (chosen, target) = double_q_loss(
        q, action_index, next_online_q, next_target_q, jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0]), 0.5, 1.0
    )
    # the online network picks action 1, the target scores it 4 (not its max, 10): y = 1 + 0.5 * 4 = 3;
    # the second transition terminated: y = r = 0
    np.testing.assert_allclose(target, [3.0, 0.0])
    np.testing.assert_allclose(chosen, [1.0, 0.5])
    # Huber (delta 1): |1 - 3| = 2 -> 2 - 0.5 = 1.5; |0.5| -> 0.5 * 0.25 = 0.125
    np.testing.assert_allclose(loss, (1.5 + 0.125) / 2, rtol=1e-6)


def test_linear_epsilon_schedule():
    values = [float(linear_epsilon(s, 1.0, 0.1, 1000)) for s in (0, 500, 1000, 5000)]
    np.testing.assert_allclose(values, [1.0, 0.55, 0.1, 0.1], rtol=1e-6)
    assert float(linear_epsilon(0, 1.0, 0.2, 0)) == pytest.approx(0.2)


# -- discrete actions and refusals ----------------------------------------------------


def test_the_wrappers_pass_the_discrete_action_table_on():
    train_env, eval_env = acting.make_envs(DiscretePointReach(), EPISODE_LENGTH)
    for env in (DiscretePointReach(), train_env, eval_env):
        np.testing.assert_array_equal(acting.discrete_action_table(env), [[-1.0], [0.0], [1.0]])
    assert acting.discrete_action_table(acting.make_envs(PointReach(), EPISODE_LENGTH)[0]) is None


def test_dqn_refuses_a_task_without_discrete_actions_naming_agent_and_task():
    with pytest.raises(ConfigError, match=r"DQN.*'point_reach' \(PointReach\).*continuous actions of size 1"):
        agents.make("dqn", CONFIG, PointReach(), EPISODE_LENGTH)


def test_dqn_refuses_a_table_of_the_wrong_action_size():
    class WrongTable(PointReach):
        name = "wrong_table"
        discrete_actions = ((0.0, 1.0),)

    with pytest.raises(ConfigError, match=r"'wrong_table'.*shape \(1, 2\)"):
        DQN(CONFIG, WrongTable(), EPISODE_LENGTH)


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(batch_size=512, replay_capacity=256), "replay_capacity"),
        (dict(min_replay_size=10_000), "min_replay_size"),
        (dict(replay_ratio=1.5), "replay_ratio"),
        (dict(target_update="sometimes"), "target_update"),
        (dict(target_update_period=0), "target_update_period"),
        (dict(epsilon_end=1.5), "epsilon_end"),
        (dict(epsilon_decay_steps=-1), "epsilon_decay_steps"),
    ],
)
def test_config_refuses_inconsistent_values_naming_the_field(overrides, field):
    with pytest.raises(ConfigError, match=f"'{field}'"):
        dataclasses.replace(CONFIG, **overrides)


def test_agent_refuses_an_observation_the_task_lacks():
    with pytest.raises(ConfigError, match="'policy_obs_key'.*'camera'"):
        DQN(dataclasses.replace(CONFIG, policy_obs_key="camera"), DiscretePointReach(), EPISODE_LENGTH)
