"""SAC learns PointReach with two seeds under vmap, resumes exactly, and its losses match hand-computed values."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import agents
from mjx_dex.agents.sac import SAC, SACConfig, actor_loss, alpha_loss, critic_loss, tanh_gaussian_log_prob
from mjx_dex.checkpoint import Checkpointer
from mjx_dex.config import ConfigError
from toy_tasks import PointReach

EPISODE_LENGTH = 20
CONFIG = SACConfig(
    num_envs=16,
    unroll_length=8,
    num_iterations=60,
    batch_size=128,
    replay_capacity=8192,
    min_replay_size=256,  # two iterations of uniformly random actions
    replay_ratio=8.0,  # 8 gradient steps per iteration
    actor_learning_rate=3e-3,
    critic_learning_rate=3e-3,
    alpha_learning_rate=3e-3,
    discount=0.9,
    init_alpha=0.1,
    policy_hidden_sizes=(32, 32),
    q_hidden_sizes=(32, 32),
    num_eval_envs=64,
)


@pytest.fixture(scope="module")
def compiled():
    """The agent and its jitted, seed-vmapped init / iteration / evaluate (compiled once for the file)."""
    agent = agents.make("sac", CONFIG, PointReach(), EPISODE_LENGTH)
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
    # the untrained tanh(mean) barely moves (about -13); a good policy reaches the goal (about -2)
    assert np.all(after > before + 3.0), (before, after)
    assert np.all(after > -6.0), after


def test_metrics_are_finite_and_learning_starts_after_the_random_warm_up(trained):
    state, metrics, _, _ = trained
    assert state.iteration.tolist() == [CONFIG.num_iterations] * 2
    for name in ("loss/critic", "loss/actor", "loss/alpha", "alpha", "q/mean", "q/target", "policy/entropy",
                 "train/reward", "train/episodes", "train/diverged", "episode_end/episode/return"):  # fmt: skip
        assert metrics[name].shape == (2, CONFIG.num_iterations), name
        assert np.all(np.isfinite(metrics[name])), name
    # 128 transitions per iteration, min_replay_size 256: no updates in the first iteration
    np.testing.assert_array_equal(metrics["train/learning"][:, 0], 0.0)
    np.testing.assert_array_equal(metrics["train/learning"][:, 1:], 1.0)
    np.testing.assert_array_equal(metrics["loss/critic"][:, 0], 0.0)
    assert metrics["replay/size"][0, -1] == CONFIG.num_iterations * CONFIG.env_steps_per_iteration
    assert np.all(metrics["train/episodes"].sum(axis=1) > 0) and np.all(metrics["train/diverged"] == 0)
    alpha = metrics["alpha"][:, 1:]
    assert np.all(alpha[:, -1] != alpha[:, 0])  # the temperature is learned
    kernel = jax.tree.leaves(state.policy_params)[0]
    assert not np.allclose(kernel[0], kernel[1])  # the seeds differ


def test_per_env_marks_exactly_the_environment_state(compiled, trained):
    agent = compiled[0]
    state = trained[0]
    flags = agent.per_env(state)
    assert jax.tree.structure(flags) == jax.tree.structure(state)
    assert all(jax.tree.leaves(flags.env_state)) and jax.tree.leaves(flags.env_state)
    rest = flags.replace(env_state=None)
    assert not any(jax.tree.leaves(rest)) and jax.tree.leaves(rest.buffer) == [False] * len(jax.tree.leaves(state.buffer))


def test_resume_restores_the_run_bit_for_bit_replay_buffer_included(compiled, tmp_path):
    agent, keys, init, iterate, _ = compiled
    total, first = 5, 3  # learning starts at iteration 2: updates before and after the checkpoint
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
    assert int(straight.buffer.size[0]) == total * CONFIG.env_steps_per_iteration


def test_the_smoke_config_builds_a_consistent_program():
    config = SACConfig().smoke()
    assert config.env_steps_per_iteration <= 16 and config.gradient_steps_per_iteration >= 1
    agent = agents.make("sac", config, PointReach(), 10)
    assert agents.config_class("sac") is SACConfig and isinstance(agent, SAC)
    state = jax.eval_shape(agent.init, jax.random.PRNGKey(0))
    next_state, metrics = jax.eval_shape(agent.iteration, state)
    assert jax.tree.structure(next_state) == jax.tree.structure(state)
    assert all(m.shape == () for m in jax.tree.leaves(metrics))
    assert state.buffer.data["action"].shape == (config.replay_capacity, 1)
    assert jax.eval_shape(agent.act, agent.policy(state), state.env_state.obs).shape == (config.num_envs, 1)


# -- the losses on hand-computed numbers ------------------------------------------------


def test_critic_loss_on_hand_computed_numbers():
    q = jnp.array([[1.0, 2.0], [0.0, 1.0]])
    next_target_q = jnp.array([[3.0, 5.0], [7.0, 9.0]])
    next_log_prob = jnp.array([0.5, 0.5])
    reward = jnp.array([1.0, 2.0])
    termination = jnp.array([0.0, 1.0])
    loss, target = critic_loss(q, next_target_q, next_log_prob, reward, termination, alpha=0.2, discount=0.9)
    # first: V(s') = min(3, 5) - 0.2 * 0.5 = 2.9, y = 1 + 0.9 * 2.9 = 3.61; second: terminated, y = r = 2
    np.testing.assert_allclose(target, [3.61, 2.0], rtol=1e-6)
    first = 0.5 * ((1.0 - 3.61) ** 2 + (2.0 - 3.61) ** 2)
    second = 0.5 * ((0.0 - 2.0) ** 2 + (1.0 - 2.0) ** 2)
    np.testing.assert_allclose(loss, (first + second) / 2, rtol=1e-6)
    # only the online critics get a gradient: d loss / d q = (q - y) / batch
    grad_q, grad_next = jax.grad(lambda q, n: critic_loss(q, n, next_log_prob, reward, termination, 0.2, 0.9)[0], (0, 1))(
        q, next_target_q
    )
    np.testing.assert_allclose(grad_q, (q - target[:, None]) / 2, rtol=1e-6)
    np.testing.assert_array_equal(grad_next, 0.0)


def test_actor_loss_on_hand_computed_numbers():
    q = jnp.array([[3.0, 1.0], [0.0, 2.0]])
    loss = actor_loss(0.5, jnp.array([1.0, -2.0]), q)
    # (0.5 * 1 - min(3, 1) + 0.5 * -2 - min(0, 2)) / 2 = (-0.5 - 1) / 2
    np.testing.assert_allclose(loss, -0.75, rtol=1e-6)


def test_alpha_loss_on_hand_computed_numbers_raises_alpha_when_entropy_is_below_target():
    log_alpha = jnp.log(2.0)
    log_prob = jnp.array([1.0, 3.0])  # entropy estimate -2, below the target -1
    loss, grad = jax.value_and_grad(alpha_loss)(log_alpha, log_prob, -1.0)
    np.testing.assert_allclose(loss, -2.0 * np.mean([1.0 - 1.0, 3.0 - 1.0]), rtol=1e-6)
    np.testing.assert_allclose(grad, -2.0, rtol=1e-6)  # d/d log_alpha of -alpha * 1; descent raises alpha
    assert jax.grad(alpha_loss, argnums=1)(log_alpha, log_prob, -1.0).tolist() == [0.0, 0.0]


def test_tanh_gaussian_log_prob_on_hand_computed_numbers():
    u = jnp.array([[0.0], [1.0]])
    mean = jnp.array([[0.0], [0.5]])
    log_std = jnp.log(jnp.array([[1.0], [2.0]]))
    half_log_two_pi = 0.5 * np.log(2 * np.pi)
    expected = [
        -half_log_two_pi,  # N(0; 0, 1), tanh'(0) = 1
        -0.5 * 0.25**2 - np.log(2.0) - half_log_two_pi - np.log(1.0 - np.tanh(1.0) ** 2),
    ]
    np.testing.assert_allclose(tanh_gaussian_log_prob(u, mean, log_std), expected, rtol=1e-5)
    # stays finite where tanh saturates (1 - tanh(20)^2 underflows in float32)
    assert np.isfinite(tanh_gaussian_log_prob(jnp.array([20.0]), jnp.array([0.0]), jnp.array([0.0])))


# -- refusals -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(batch_size=512, replay_capacity=256), "replay_capacity"),
        (dict(replay_capacity=100), "replay_capacity"),  # less than one iteration's 128 transitions
        (dict(min_replay_size=10_000), "min_replay_size"),
        (dict(replay_ratio=1.5), "replay_ratio"),  # 1.5 * 128 / 128 gradient steps
        (dict(replay_ratio=0.5), "replay_ratio"),
        (dict(tau=0.0), "tau"),
        (dict(discount=1.5), "discount"),
        (dict(init_alpha=0.0), "init_alpha"),
    ],
)
def test_config_refuses_inconsistent_values_naming_the_field(overrides, field):
    with pytest.raises(ConfigError, match=f"'{field}'"):
        dataclasses.replace(CONFIG, **overrides)


def test_agent_refuses_an_observation_the_task_lacks():
    with pytest.raises(ConfigError, match="'value_obs_key'.*'camera'"):
        SAC(dataclasses.replace(CONFIG, value_obs_key="camera"), PointReach(), EPISODE_LENGTH)


class FaultyPointReach(PointReach):
    """PointReach whose physics turns NaN once the point passes x = 0.6 (a diverging simulation)."""

    def step(self, state, action):
        next_state = super().step(state, action)
        position = jnp.where(next_state.pipeline_state > 0.6, jnp.nan, next_state.pipeline_state)
        return next_state.replace(pipeline_state=position, obs=self._obs(position, state.info["goal"]))


def test_diverged_steps_never_enter_the_replay_buffer_and_never_reach_the_parameters():
    config = dataclasses.replace(CONFIG, num_envs=8, num_iterations=6, min_replay_size=64, replay_ratio=2.0)
    agent = agents.make("sac", config, FaultyPointReach(), EPISODE_LENGTH)
    state = jax.jit(agent.init)(jax.random.PRNGKey(0))
    iterate = jax.jit(agent.iteration)
    diverged = 0.0
    for _ in range(config.num_iterations):
        state, metrics = iterate(state)
        diverged += float(metrics["train/diverged"])
        assert float(metrics["train/skipped_updates"]) == 0.0
    assert diverged > 0  # random warm-up actions push some points past 0.6
    size = int(state.buffer.size)
    assert size == config.num_iterations * config.env_steps_per_iteration - diverged  # a diverged step never enters
    for leaf in jax.tree.leaves(state.buffer.data):
        assert np.all(np.isfinite(np.asarray(leaf)[:size]))
    params = (state.policy_params, state.q_params, state.target_q_params, state.log_alpha, state.obs_stats)
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree.leaves(params))
