"""Wrapper behaviour on small tasks that compile in a second."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_dex import domain, tasks, wrappers
from mjx_dex.config import ConfigError
from toy_tasks import FallingBall, PointReach


def rollout(env, state, actions):
    def step(state, action):
        state = env.step(state, action)
        return state, state

    return jax.jit(lambda s, a: jax.lax.scan(step, s, a))(state, actions)


def test_episode_wrapper_truncates_and_keeps_termination_apart():
    env = wrappers.VmapWrapper(wrappers.EpisodeWrapper(PointReach(), episode_length=5))
    state = env.reset(jax.random.split(jax.random.PRNGKey(0), 2))
    # env 0 stays put (truncated at step 5); env 1 runs off the line (terminated)
    actions = jnp.stack([jnp.zeros((8, 1)), 10 * jnp.ones((8, 1))], axis=1)
    _, states = rollout(env, state, actions)
    done, truncation = np.asarray(states.done), np.asarray(states.info["truncation"])
    assert done[4, 0] == 1.0 and truncation[4, 0] == 1.0 and done[:4, 0].sum() == 0
    first_done = int(np.argmax(done[:, 1]))
    assert first_done < 4 and truncation[first_done, 1] == 0.0
    np.testing.assert_allclose(states.metrics["episode/length"][:5, 0], [1, 2, 3, 4, 5])


def test_auto_reset_starts_a_fresh_episode_and_keeps_the_final_observation():
    env = wrappers.wrap_for_training(PointReach(), episode_length=3)
    state = env.reset(jax.random.split(jax.random.PRNGKey(1), 4))
    _, states = rollout(env, state, jnp.zeros((7, 4, 1)))
    done = np.asarray(states.done)
    np.testing.assert_array_equal(done[:, 0], [0, 0, 1, 0, 0, 1, 0])
    # at a reset step the observation is the new episode's, the final one is kept apart
    assert not np.allclose(states.obs["state"][2], states.info["final_obs"]["state"][2])
    np.testing.assert_allclose(states.obs["state"][1], states.info["final_obs"]["state"][1])
    # each reset draws a new goal
    goals = np.asarray(states.obs["state"][:, 0, 1])
    assert goals[2] != goals[1] and goals[5] != goals[4] and goals[3] == goals[2]
    np.testing.assert_array_equal(states.info["steps"][:, 0], [1, 2, 0, 1, 2, 0, 1])
    # the transition's own bookkeeping survives the reset: a time-out is marked as truncation
    np.testing.assert_array_equal(states.info["truncation"][:, 0], [0, 0, 1, 0, 0, 1, 0])
    np.testing.assert_array_equal(states.info["episode_metrics"]["length"][:, 0], [1, 2, 3, 1, 2, 3, 1])
    # so do the step's reward components: the terminal step's, not the fresh episode's zeros
    np.testing.assert_allclose(states.info["rewards"]["distance"], states.reward, rtol=1e-6)
    assert np.all(np.asarray(states.info["rewards"]["distance"])[[2, 5]] != 0.0)
    # the running return restarts with each episode
    rewards = np.asarray(states.reward[:, 0])
    expected_return = [rewards[0], rewards[:2].sum(), rewards[:3].sum(), rewards[3], rewards[3:5].sum(), rewards[3:6].sum(), rewards[6]]
    np.testing.assert_allclose(states.metrics["episode/return"][:, 0], expected_return, rtol=1e-5)


def test_staggered_starts_spread_the_first_time_outs_and_leave_later_episodes_whole():
    keys = jax.random.split(jax.random.PRNGKey(2), 64)
    env = wrappers.wrap_for_training(PointReach(), episode_length=10, staggered_starts=True)
    state = env.reset(keys)
    starts = np.asarray(state.info["steps"]).astype(int)
    assert starts.min() >= 0 and starts.max() <= 9 and len(set(starts.tolist())) >= 8
    _, states = rollout(env, state, jnp.zeros((30, 64, 1)))
    done = np.asarray(states.done)
    # an episode that starts at step k of 10 times out after 10 - k steps, at index 9 - k
    np.testing.assert_array_equal(np.argmax(done, axis=0), 9 - starts)
    for env_index in range(64):  # every later episode runs its whole 10 steps
        assert np.all(np.diff(np.flatnonzero(done[:, env_index])) == 10)
    plain = wrappers.wrap_for_training(PointReach(), episode_length=10).reset(keys)
    assert np.all(np.asarray(plain.info["steps"]) == 0)
    assert domain.WrapperConfig(staggered_starts=True).wrap_kwargs(None) == {"staggered_starts": True}
    assert "staggered_starts" not in domain.WrapperConfig().wrap_kwargs(None)
    with pytest.raises(ValueError, match="staggered_starts needs an EpisodeWrapper"):
        wrappers.AutoReset(PointReach(), staggered_starts=True)


class HitReach(PointReach):
    """PointReach whose metric ``hit`` is 1 at a step whose action is positive."""

    def reset(self, rng):
        state = super().reset(rng)
        return state.replace(metrics={**state.metrics, "hit": jnp.zeros((), jnp.float32)})

    def step(self, state, action):
        state = super().step(state, action)
        return state.replace(metrics={**state.metrics, "hit": (action[0] > 0).astype(jnp.float32)})


def test_the_rate_switch_latches_on_the_running_rate_of_finished_episodes():
    """Episodes of one step, 4 environments, decay 0.5, min 5 episodes, rate 0.75, by hand:
    hits 2/4: E = 4, H = 2 (E < 5); hits 4/4: E = 6, H = 5, 5/6 >= 0.75, switched;
    hits 0/4: E = 7, H = 2.5, still switched (latched)."""
    switch = {"metric": "hit", "rate": 0.75, "decay": 0.5, "min_episodes": 5}
    env = wrappers.wrap_for_training(HitReach(), episode_length=1, rate_switch=switch)
    state = env.reset(jax.random.split(jax.random.PRNGKey(3), 4))
    assert float(jnp.max(state.metrics["curriculum/switched"])) == 0.0
    signs = jnp.array([[1.0, 1.0, -1.0, -1.0], [1.0, 1.0, 1.0, 1.0], [-1.0, -1.0, -1.0, -1.0]])
    _, states = rollout(env, state, 0.01 * signs[..., None])
    np.testing.assert_array_equal(states.done, 1.0)
    np.testing.assert_allclose(states.metrics["curriculum/episodes"][:, 0], [4, 6, 7])
    np.testing.assert_allclose(states.metrics["curriculum/rate"][:, 0], [0.5, 5 / 6, 2.5 / 7], rtol=1e-6)
    np.testing.assert_array_equal(states.metrics["curriculum/switched"], [[0] * 4, [1] * 4, [1] * 4])
    config = domain.WrapperConfig(switch_metric="hit", switch_rate=0.75, switch_decay=0.5, switch_min_episodes=5)
    assert config.wrap_kwargs(None) == {"rate_switch": switch}
    assert "rate_switch" not in domain.WrapperConfig().wrap_kwargs(None)
    with pytest.raises(ValueError, match="no metric 'lift'"):
        wrappers.wrap_for_training(HitReach(), episode_length=1, rate_switch={**switch, "metric": "lift"}).reset(
            jax.random.split(jax.random.PRNGKey(0), 2))
    for field, bad in (("switch_rate", 0.0), ("switch_decay", 1.0), ("switch_min_episodes", 0.0)):
        with pytest.raises(ConfigError, match=field):
            domain.WrapperConfig(switch_metric="hit", **{field: bad})


def test_divergence_guard_resets_only_the_diverged_env_and_counts_it():
    env = wrappers.wrap_for_training(FallingBall(nan_at_step=3), episode_length=100)
    state = env.reset(jax.random.split(jax.random.PRNGKey(2), 3))
    _, states = rollout(env, state, jnp.zeros((5, 3, 1)))
    diverged = np.asarray(states.metrics["diverged"])
    np.testing.assert_array_equal(diverged[:, 0], [0, 0, 1, 0, 0])
    assert np.all(np.isfinite(states.obs["state"])) and np.all(np.isfinite(states.reward))
    assert np.all(np.isfinite(states.pipeline_state.qvel))
    np.testing.assert_array_equal(states.reward[2], 0.0)
    np.testing.assert_array_equal(states.done[2], 1.0)


class LaunchedBall(FallingBall):
    """FallingBall whose vertical speed jumps to ``LAUNCH_M_PER_S`` (finite) at step 3: physics that blew up but stayed finite."""

    LAUNCH_M_PER_S = 1e6

    def step(self, state, action):
        next_state = super().step(state, action)
        qvel = next_state.pipeline_state.qvel
        launched = jnp.where(next_state.info["t"] == 3, qvel.at[2].set(self.LAUNCH_M_PER_S), qvel)
        return next_state.replace(pipeline_state=next_state.pipeline_state.replace(qvel=launched))


def test_divergence_guard_ends_a_finite_step_beyond_the_speed_bound():
    state_keys = jax.random.split(jax.random.PRNGKey(2), 2)
    guarded = wrappers.wrap_for_training(LaunchedBall(), episode_length=100)
    _, states = rollout(guarded, guarded.reset(state_keys), jnp.zeros((5, 2, 1)))
    np.testing.assert_array_equal(np.asarray(states.metrics["diverged"]), [[0, 0], [0, 0], [1, 1], [0, 0], [0, 0]])
    np.testing.assert_array_equal(states.done[2], 1.0)
    np.testing.assert_array_equal(states.reward[2], 0.0)
    np.testing.assert_array_equal(states.info["final_obs"]["state"][2], 0.0)  # what the learner sees of it: zeros
    np.testing.assert_array_equal(states.obs["state"][2, :, 3:], 0.0)  # and the env starts afresh, at rest
    # a bound above the launch lets the same step through: the bound, not finiteness, decided
    loose = wrappers.VmapWrapper(wrappers.DivergenceGuard(LaunchedBall(), max_abs_qvel=10 * LaunchedBall.LAUNCH_M_PER_S))
    _, states = rollout(loose, loose.reset(state_keys), jnp.zeros((5, 2, 1)))
    np.testing.assert_array_equal(np.asarray(states.metrics["diverged"]), 0.0)
    assert float(states.pipeline_state.qvel[2, 0, 2]) == LaunchedBall.LAUNCH_M_PER_S
    with pytest.raises(ValueError, match="max_abs_qvel"):
        wrappers.DivergenceGuard(FallingBall(), max_abs_qvel=0.0)


def test_domain_randomization_gives_each_env_its_own_model():
    def sample_gravity(rng, model):
        return {"opt": model.opt.replace(gravity=jnp.array([0.0, 0.0, -jax.random.uniform(rng, (), minval=1.0, maxval=20.0)]))}

    task = FallingBall()
    env = wrappers.VmapWrapper(wrappers.DomainRandomization(task, sample_gravity))
    state = env.reset(jax.random.split(jax.random.PRNGKey(3), 4))
    start = np.asarray(state.pipeline_state.qpos[:, 2])
    final, _ = rollout(env, state, jnp.zeros((20, 4, 1)))
    gravity = -np.asarray(state.info["domain"]["opt"].gravity[:, 2])
    fallen = start - np.asarray(final.pipeline_state.qpos[:, 2])
    assert len(set(np.round(gravity, 4))) == 4
    # distance fallen in 0.2 s grows with gravity (g t^2 / 2 with semi-implicit Euler)
    assert np.all(np.diff(fallen[np.argsort(gravity)]) > 0)
    np.testing.assert_allclose(fallen / gravity, fallen[0] / gravity[0], rtol=1e-3)


def test_domain_randomization_refuses_unknown_model_fields():
    env = wrappers.DomainRandomization(FallingBall(), lambda rng, model: {"not_a_field": jnp.zeros(1)})
    with pytest.raises(ValueError, match="not_a_field"):
        env.reset(jax.random.PRNGKey(0))


def test_action_ema_matches_numpy_reference():
    eta = 0.3

    class Recorder(PointReach):
        def step(self, state, action):
            next_state = super().step(state, action)
            return next_state.replace(info={**next_state.info, "applied": action})

    class RecordingPointReach(Recorder):
        def reset(self, rng):
            state = super().reset(rng)
            return state.replace(info={**state.info, "applied": jnp.zeros(1)})

    env = wrappers.ActionEMA(RecordingPointReach(), eta)
    actions = jax.random.uniform(jax.random.PRNGKey(4), (10, 1), minval=-1, maxval=1)
    _, states = rollout(env, env.reset(jax.random.PRNGKey(5)), actions)
    expected, filtered = [], np.zeros(1)
    for action in np.asarray(actions):
        filtered = eta * action + (1 - eta) * filtered
        expected.append(filtered)
    np.testing.assert_allclose(states.info["applied"], np.array(expected), rtol=1e-5, atol=1e-6)


def test_observation_history_stacks_newest_first():
    env = wrappers.ObservationHistory(PointReach(), "state", length=3)
    assert env.observation_size["state"] == (6,)
    state = env.reset(jax.random.PRNGKey(6))
    first = np.asarray(state.obs["state"][:2])
    np.testing.assert_allclose(state.obs["state"], np.tile(first, 3))
    _, states = rollout(env, state, jnp.ones((2, 1)) * 0.5)
    history = np.asarray(states.obs["state"][1]).reshape(3, 2)
    np.testing.assert_allclose(history[2], first)
    np.testing.assert_allclose(history[0, 0], first[0] + 0.2, rtol=1e-5)


def test_vmap_wrapper_refuses_wrong_batch_shapes():
    env = wrappers.VmapWrapper(PointReach())
    with pytest.raises(ValueError, match=r"\(num_envs, 2\)"):
        env.reset(jax.random.PRNGKey(0))
    state = env.reset(jax.random.split(jax.random.PRNGKey(0), 3))
    with pytest.raises(ValueError, match=r"\(num_envs, 1\)"):
        env.step(state, jnp.zeros((3, 2)))


def test_a_non_finite_reward_component_terminates_only_its_environment():
    class NaNRewardInEnvZero(PointReach):
        """PointReach whose reward component turns NaN where the goal is the first env's."""

        def step(self, state, action):
            next_state = super().step(state, action)
            poisoned = state.info["goal"] == self.poisoned_goal
            rewards = {k: jnp.where(poisoned, jnp.nan, v) for k, v in next_state.info["rewards"].items()}
            return next_state.replace(info={**next_state.info, "rewards": rewards})

    keys = jax.random.split(jax.random.PRNGKey(3), 8)
    plain = wrappers.VmapWrapper(wrappers.DivergenceGuard(PointReach()))
    state = plain.reset(keys)
    task = NaNRewardInEnvZero()
    task.poisoned_goal = state.info["goal"][0]
    guarded = wrappers.VmapWrapper(wrappers.DivergenceGuard(task))
    action = jnp.full((8, 1), 0.1)
    ours, reference = guarded.step(guarded.reset(keys), action), plain.step(state, action)
    assert float(ours.metrics["diverged"][0]) == 1.0 and float(ours.done[0]) == 1.0 and float(ours.reward[0]) == 0.0
    assert float(jnp.sum(ours.metrics["diverged"])) == 1.0
    assert all(bool(jnp.all(jnp.isfinite(v))) for v in jax.tree.leaves((ours.reward, ours.info["rewards"], ours.obs)))
    np.testing.assert_array_equal(np.asarray(ours.reward[1:]), np.asarray(reference.reward[1:]))
    np.testing.assert_array_equal(np.asarray(ours.obs["state"][1:]), np.asarray(reference.obs["state"][1:]))


class WeightedPointReach(PointReach):
    """PointReach with two reward components: reward = 2 x (-distance) - 0.5 x action^2 (``WEIGHTS``)."""

    WEIGHTS = {"distance": 2.0, "effort": -0.5}
    reward_weights = WEIGHTS

    def reset(self, rng):
        state = super().reset(rng)
        zero = jnp.zeros((), jnp.float32)
        return state.replace(info={**state.info, "rewards": {"distance": zero, "effort": zero}})

    def step(self, state, action):
        next_state = super().step(state, action)
        rewards = {"distance": next_state.reward, "effort": jnp.square(action[0]).astype(jnp.float32)}
        reward = sum(self.WEIGHTS[k] * rewards[k] for k in rewards)
        return next_state.replace(reward=reward, info={**next_state.info, "rewards": rewards})


def test_episode_return_components_are_contributions_where_the_task_declares_weights():
    env = wrappers.wrap_for_training(WeightedPointReach(), episode_length=4)
    assert env.reward_weights == WeightedPointReach.reward_weights  # forwarded through every wrapper
    state = env.reset(jax.random.split(jax.random.PRNGKey(7), 3))
    actions = jax.random.uniform(jax.random.PRNGKey(8), (6, 3, 1), minval=-1.0, maxval=1.0)
    _, states = rollout(env, state, actions)
    metrics, rewards = states.metrics, states.info["rewards"]
    parts = metrics["episode/return/distance"] + metrics["episode/return/effort"]
    np.testing.assert_allclose(parts, metrics["episode/return"], rtol=1e-5, atol=1e-6)
    # within the first episode (4 steps) each part is the running sum of weight x raw component
    for name, weight in WeightedPointReach.reward_weights.items():
        np.testing.assert_allclose(metrics[f"episode/return/{name}"][:4], np.cumsum(weight * np.asarray(rewards[name][:4]), axis=0), rtol=1e-5)
    # info["rewards"] stays raw: the effort term is the squared action itself
    np.testing.assert_allclose(rewards["effort"], np.square(actions[..., 0]), rtol=1e-6)
    assert np.all(np.asarray(metrics["episode/return/effort"]) <= 0.0)


def test_episode_return_components_are_raw_sums_without_weights():
    env = wrappers.wrap_for_training(PointReach(), episode_length=3)
    assert getattr(env, "reward_weights", None) is None
    _, states = rollout(env, env.reset(jax.random.split(jax.random.PRNGKey(9), 2)), jnp.ones((3, 2, 1)) * 0.3)
    np.testing.assert_array_equal(states.metrics["episode/return/distance"], states.metrics["episode/return"])


def test_episode_wrapper_refuses_weights_that_miss_a_component():
    class Missing(WeightedPointReach):
        reward_weights = {"distance": 2.0}

    env = wrappers.EpisodeWrapper(Missing(), episode_length=3)
    with pytest.raises(ValueError, match=r"lack the components \['effort'\]"):
        jax.eval_shape(env.step, env.reset(jax.random.PRNGKey(0)), jnp.zeros(1))


def test_hand_block_components_add_up_to_the_episode_return(hand_block):
    """The hand task's declared weights are its reward's: a short rollout's logged parts sum to the return."""
    assert hand_block.reward_weights == {"ext": hand_block.config.ext_weight, "hand": hand_block.config.hand_weight}
    env = wrappers.VmapWrapper(wrappers.EpisodeWrapper(hand_block, episode_length=10))

    @jax.jit
    def run(keys, actions):
        return jax.lax.scan(lambda s, a: (env.step(s, a),) * 2, env.reset(keys), actions)[1]

    actions = jax.random.uniform(jax.random.PRNGKey(1), (3, 2, hand_block.action_size), minval=-1.0, maxval=1.0)
    states = run(jax.random.split(jax.random.PRNGKey(0), 2), actions)
    metrics = states.metrics
    np.testing.assert_allclose(metrics["episode/return/ext"] + metrics["episode/return/hand"], metrics["episode/return"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(metrics["episode/return/hand"], np.cumsum(hand_block.config.hand_weight * np.asarray(states.info["rewards"]["hand"]), axis=0), rtol=1e-5)


def test_every_task_declares_the_weights_of_its_reward_terms():
    """Each registered task declares the w of reward = sum(w * info["rewards"]) for exactly its
    terms; the tasks' own tests check that sum on rollouts (test_hand_block_components_add_up_to_the_episode_return
    above, test_prosthetic_grasp, test_needle, test_space_grasp, test_kinesthetic_task)."""
    for name in tasks.list_tasks():
        task = tasks.make(name)
        state = jax.eval_shape(task.reset, jax.random.PRNGKey(0))
        assert set(task.reward_weights) == set(state.info["rewards"]), name
        assert all(isinstance(w, float) for w in task.reward_weights.values()), name


def test_every_task_step_keeps_what_an_outer_wrapper_put_in_info_and_metrics():
    """Brax's EpisodeWrapper/AutoResetWrapper and Playground's wrap_for_brax_training keep
    their entries in info and metrics (issue 31): each task's step must hand them back."""
    for name in tasks.list_tasks():
        task = tasks.make(name)
        state = jax.eval_shape(task.reset, jax.random.PRNGKey(0))
        outer = jax.ShapeDtypeStruct((), jnp.float32)
        wrapped = state.replace(info={**state.info, "outer_info": outer}, metrics={**state.metrics, "outer_metric": outer})
        stepped = jax.eval_shape(task.step, wrapped, jax.ShapeDtypeStruct((task.action_size,), jnp.float32))
        assert "outer_info" in stepped.info and "outer_metric" in stepped.metrics, name
        assert jax.tree.structure(stepped) == jax.tree.structure(wrapped), name
