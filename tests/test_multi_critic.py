"""tams2018inhand's multi-critic advantages and curiosity model."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from mjx_dex import normalization
from mjx_dex.agents.gae import compute_gae
from mjx_dex.agents.acting import Transition
from mjx_dex.agents.curiosity import CuriosityState
from mjx_dex.agents.ppo import PPO, PPOConfig, train
from mjx_dex.config import ConfigError
from mjx_dex.experiments.comparison import agent_variant
from toy_tasks import PointReach

EPISODE_LENGTH = 20


def test_multi_head_advantage_equals_gae_of_the_combined_reward_under_v_comp():
    """With one discount and one set of episode flags, GAE is linear in (r, V):
    sum_h b_h GAE(r_h, V_h) = GAE(sum_h b_h r_h, V_comp = sum_h b_h V_h) (eq. 5)."""
    rng = np.random.default_rng(0)
    steps, envs, heads = 10, 4, 3
    rewards, values, bootstrap = (rng.normal(size=(steps, envs, heads)).astype(np.float32) for _ in range(3))
    terminated = (rng.uniform(size=(steps, envs, 1)) < 0.1).astype(np.float32)
    ended = np.maximum(terminated, (rng.uniform(size=(steps, envs, 1)) < 0.1).astype(np.float32))
    beta = np.array([1.0, 0.3, 0.7], np.float32)
    per_head, _ = compute_gae(rewards, values, bootstrap, terminated, ended, 0.97, 0.9)
    combined, _ = compute_gae(rewards @ beta, values @ beta, bootstrap @ beta, terminated[..., 0], ended[..., 0], 0.97, 0.9)
    np.testing.assert_allclose(np.asarray(per_head) @ beta, combined, rtol=1e-4, atol=1e-5)


def _agent(**overrides):
    config = PPOConfig(**{
        "num_envs": 1, "unroll_length": 4, "num_minibatches": 1, "policy_hidden_sizes": (8,), "value_hidden_sizes": (8,),
        "dynamics_hidden_sizes": (16,), "reward_components": ("reward", "unc"), "reward_coefficients": (1.0, 1.0),
        "multi_critic": True, "normalize_observations": False, **overrides,
    })  # fmt: skip
    return PPO(config, PointReach(), EPISODE_LENGTH)


def test_component_rewards_are_the_task_reward_on_every_step_terminal_steps_included():
    """PointReach's only component equals its reward: a learner on ("distance",) must
    see exactly what one on ("reward",) sees, also on the steps where episodes end."""
    agent = _agent(num_envs=4, unroll_length=EPISODE_LENGTH + 4, reward_components=("reward", "distance"))
    state = agent.init(jax.random.PRNGKey(3))
    _, rollout = jax.jit(agent.rollout)(state.params, state.obs_stats, state.env_state, jax.random.PRNGKey(4))
    rewards = np.asarray(agent.component_rewards(rollout))
    assert np.asarray(rollout.episode_end).sum() >= 4
    np.testing.assert_allclose(rewards[..., 1], rewards[..., 0], rtol=1e-6)


def test_a_non_episodic_head_does_not_reset_at_episode_ends(monkeypatch):
    agent = _agent(discount=0.9, gae_lambda=0.8)
    # values: both heads read the first observation entry, so every number below is known
    monkeypatch.setattr(agent, "values", lambda params, stats, obs: jnp.stack([obs["privileged_state"][..., 0]] * 2, -1))
    obs_seq = np.array([1.0, 2.0, 3.0, 4.0], np.float32)
    final_obs = np.array([2.0, 9.0, 4.0, 5.0], np.float32)  # the episode ends at t = 1: the stream jumps to 3
    last_obs = np.array([5.0], np.float32)
    as_obs = lambda x: {"state": jnp.stack([x, x], -1)[:, None], "privileged_state": jnp.stack([x, x], -1)[:, None]}
    terminated = np.array([0, 1, 0, 0], np.float32)[:, None]
    rollout = Transition(
        obs=as_obs(obs_seq), next_obs=as_obs(final_obs), action=None, reward=None, task_rewards=None,
        termination=jnp.asarray(terminated), episode_end=jnp.asarray(terminated), metrics=None, extras=None,
    )  # fmt: skip
    rewards = np.array([1.0, 2.0, 3.0, 4.0], np.float32)
    head_rewards = jnp.asarray(np.stack([rewards, rewards], -1)[:, None])
    last = jax.tree.map(lambda x: x[0], as_obs(last_obs))
    advantages, _ = agent.advantages(None, None, rollout, last, head_rewards)
    advantages = np.asarray(advantages)[:, 0]

    def reference(next_values, terminal, ended):
        result, running = np.zeros(4), 0.0
        for t in reversed(range(4)):
            delta = rewards[t] + 0.9 * (1 - terminal[t]) * next_values[t] - obs_seq[t]
            running = delta + 0.9 * 0.8 * (1 - ended[t]) * running
            result[t] = running
        return result

    episodic = reference(final_obs, terminated[:, 0], terminated[:, 0])
    stream = reference(np.append(obs_seq[1:], last_obs), np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(advantages[:, 0], episodic, rtol=1e-5)
    np.testing.assert_allclose(advantages[:, 1], stream, rtol=1e-5)
    assert advantages[0, 1] != pytest.approx(advantages[0, 0])


def _transitions(rng, num, shift):
    """s' = s + 0.5 a (+ shift), small noise: a simple, learnable dynamics."""
    state_rng, action_rng, noise_rng = jax.random.split(rng, 3)
    state = jax.random.normal(state_rng, (num, 2))
    action = jax.random.uniform(action_rng, (num, 1), minval=-1, maxval=1)
    next_state = state + 0.5 * action + shift + 0.01 * jax.random.normal(noise_rng, (num, 2))
    as_obs = lambda x: {"state": x, "privileged_state": x}
    return as_obs(state), action, as_obs(next_state)


def test_dynamics_nll_falls_and_r_unc_is_larger_on_unfamiliar_transitions():
    agent = _agent()
    stats = normalization.init_statistics({"state": jnp.zeros(2), "privileged_state": jnp.zeros(2)})
    obs, action, next_obs = _transitions(jax.random.PRNGKey(0), 512, shift=0.0)
    params = agent.curiosity.net.init(jax.random.PRNGKey(1), obs["state"][0], action[0])
    optimizer = optax.adam(3e-3)

    @jax.jit
    def train_step(params, opt_state):
        loss, grads = jax.value_and_grad(
            lambda p: jnp.mean(agent.dynamics_nll(p, stats, obs, action, next_obs))
        )(params)
        updates, opt_state = optimizer.update(grads, opt_state)
        return optax.apply_updates(params, updates), opt_state, loss

    opt_state, losses = optimizer.init(params), []
    for _ in range(300):
        params, opt_state, loss = train_step(params, opt_state)
        losses.append(float(loss))
    assert losses[-1] < losses[0] - 3.0, (losses[0], losses[-1])
    familiar = agent.dynamics_nll(params, stats, *_transitions(jax.random.PRNGKey(2), 256, shift=0.0))
    unfamiliar = agent.dynamics_nll(params, stats, *_transitions(jax.random.PRNGKey(2), 256, shift=1.0))
    assert float(jnp.mean(unfamiliar)) > float(jnp.mean(familiar)) + 10.0

    # the normalised r_unc of a rollout batch: centred on the batch, positive where unfamiliar
    mixed = [jax.tree.map(lambda a, b: jnp.concatenate([a, b]).reshape(4, 128, -1), f, u) for f, u in zip(
        _transitions(jax.random.PRNGKey(3), 256, shift=0.0), _transitions(jax.random.PRNGKey(4), 256, shift=1.0))]
    rollout = Transition(obs=mixed[0], action=mixed[1], next_obs=mixed[2], reward=None, task_rewards=None,
                         termination=None, episode_end=None, metrics=None, extras=None)  # fmt: skip
    curiosity = CuriosityState(params, None, jnp.zeros(128), normalization.init_statistics(jnp.zeros(())))
    r_unc, raw, curiosity = agent._curiosity_rewards(curiosity, stats, rollout, jnp.ones((4, 128)))
    assert abs(float(jnp.mean(r_unc))) < 1e-4 * float(jnp.std(r_unc))
    assert float(jnp.mean(r_unc[2:])) > 0.0 > float(jnp.max(r_unc[:2]))
    np.testing.assert_allclose(r_unc * jnp.std(raw) / jnp.std(r_unc), raw - jnp.mean(raw), rtol=1e-4, atol=1e-3)
    assert float(curiosity.return_stats.count) == 4 * 128


def test_agent_variants_differ_only_in_rewards_and_critics():
    base = PPOConfig(num_envs=16, unroll_length=4, num_minibatches=2)
    variants = {v: agent_variant(base, v, (1.0, 0.05, 0.1)) for v in ("ppo", "single_composite", "multi_critic")}
    assert variants["ppo"].reward_components == ("reward",) and not variants["ppo"].curiosity
    assert variants["single_composite"].value_heads == ("composite",) and variants["single_composite"].curiosity
    assert variants["multi_critic"].value_heads == ("ext", "hand", "unc")
    assert variants["single_composite"].normalize_reward_components and variants["multi_critic"].normalize_reward_components
    # both curious arms treat unc alike: episodic, as the single critic's composite return must be
    assert variants["multi_critic"].component_episodic == (True, True, True)
    fields = ("reward_components", "reward_coefficients", "multi_critic", "component_discounts", "component_episodic",
              "normalize_reward_components")  # fmt: skip
    strip = lambda c: dataclasses.replace(c, **{f: getattr(base, f) for f in fields})
    assert strip(variants["ppo"]) == strip(variants["multi_critic"]) == strip(variants["single_composite"]) == base
    with pytest.raises(ConfigError, match="agent"):
        agent_variant(base, "marl", (1.0, 1.0, 1.0))


def test_a_non_finite_nll_gets_zero_curiosity_reward_and_stays_out_of_the_batch_mean():
    import jax.numpy as jnp

    from mjx_dex.agents.curiosity import Curiosity

    curiosity = Curiosity((8,), 2, "tanh", 1e-3, 1.0, 0.99)
    state = curiosity.init(jax.random.PRNGKey(0), jnp.zeros(2), 1, num_envs=2)
    raw = jnp.array([[1.0, jnp.nan], [3.0, 5.0]])  # (time, envs)
    rewards, updated = curiosity.rewards(state, raw)
    clean_rewards, _ = curiosity.rewards(state, jnp.array([[1.0, 0.0], [3.0, 5.0]]))
    assert bool(jnp.all(jnp.isfinite(rewards))) and float(rewards[0, 1]) == 0.0
    assert all(bool(jnp.all(jnp.isfinite(leaf))) for leaf in jax.tree.leaves(updated))
    # centred by the mean of the three finite values, 3: [[-2, 0], [0, +2]], then one common scale
    centred = np.asarray(rewards) * np.sqrt(float(updated.return_stats.sum_squared_deviations / updated.return_stats.count) + 1e-8)
    np.testing.assert_allclose(centred, [[-2.0, 0.0], [0.0, 2.0]], rtol=1e-5, atol=1e-6)
    assert not np.allclose(np.asarray(rewards), np.asarray(clean_rewards))


SHARE_CONFIG = PPOConfig(num_envs=8, unroll_length=8, num_iterations=3, num_minibatches=2, num_epochs=2, num_eval_envs=8,
                         policy_hidden_sizes=(16,), value_hidden_sizes=(16,), dynamics_hidden_sizes=(16,),
                         reward_components=("reward", "distance", "unc"), reward_coefficients=(1.0, 0.0, 1.0),
                         multi_critic=True, normalize_reward_components=True)  # fmt: skip


@pytest.mark.parametrize("normalize", [True, False])
def test_beta_sets_the_share_of_each_head_in_the_combined_advantage(normalize):
    config = dataclasses.replace(SHARE_CONFIG, normalize_head_advantages=normalize, normalize_reward_components=normalize)
    _, metrics = jax.jit(lambda key: train(config, PointReach(), key, 10))(jax.random.PRNGKey(0))
    share = {h: np.asarray(metrics[f"train/advantage_share/{h}"]) for h in config.value_heads}
    np.testing.assert_allclose(share["reward"] + share["distance"] + share["unc"], 1.0, rtol=1e-4)
    np.testing.assert_allclose(share["distance"], 0.0, atol=1e-6)  # beta 0
    assert all(np.all(np.asarray(metrics[f"train/advantage_std/{h}"]) > 0) for h in config.value_heads)
    if normalize:
        assert np.all((0.3 <= share["unc"]) & (share["unc"] <= 0.7)), share["unc"]
    else:  # raw rewards and advantages: the curiosity's normalised r_unc is drowned by the task reward
        assert np.all(share["unc"] < 0.3), share["unc"]


def test_separate_value_networks_hold_disjoint_parameters():
    agent = PPO(SHARE_CONFIG, PointReach(), 10)
    obs = {"state": jnp.ones((4, 2)), "privileged_state": jnp.ones((4, 2))}
    params = agent.value_net.init(jax.random.PRNGKey(0), obs["privileged_state"][0])
    assert set(params["params"]) == {"head_reward", "head_distance", "head_unc"}
    for i, head in enumerate(SHARE_CONFIG.value_heads):
        grads = jax.grad(lambda p: jnp.sum(agent.value_net.apply(p, obs["privileged_state"])[:, i]))(params)["params"]
        for other, tree in grads.items():
            touched = any(bool(jnp.any(g != 0)) for g in jax.tree.leaves(tree))
            assert touched == (other == f"head_{head}"), (head, other)
    shared = PPO(dataclasses.replace(SHARE_CONFIG, shared_value_torso=True), PointReach(), 10)
    assert "head_reward" not in shared.value_net.init(jax.random.PRNGKey(0), obs["privileged_state"][0])["params"]


def test_a_diverged_transition_is_no_target_of_the_dynamics_model_and_earns_no_curiosity():
    agent = PPO(SHARE_CONFIG, PointReach(), 10)
    stats = normalization.init_statistics({"state": jnp.zeros(2), "privileged_state": jnp.zeros(2)})
    obs, action, next_obs = _transitions(jax.random.PRNGKey(0), 8, shift=0.0)
    params = agent.curiosity.net.init(jax.random.PRNGKey(1), obs["state"][0], action[0])
    weight = jnp.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0])
    garbage = jax.tree.map(lambda x: x.at[2].set(0.0).at[6].set(1e3), next_obs)  # a diverged step's next_obs
    loss = lambda nxt, w: agent.dynamics_loss(params, stats, {"obs": obs, "action": action, "next_obs": nxt, "weight": w})
    kept = weight > 0
    subset = jax.tree.map(lambda x: x[kept], (obs, action, next_obs))
    expected = jnp.mean(agent.dynamics_nll(params, stats, *subset))
    np.testing.assert_allclose(loss(garbage, weight), expected, rtol=1e-6)
    grad = lambda nxt: jax.grad(lambda p: agent.dynamics_loss(p, stats, {"obs": obs, "action": action, "next_obs": nxt,
                                                                         "weight": weight}))(params)  # fmt: skip
    for a, b in zip(jax.tree.leaves(grad(garbage)), jax.tree.leaves(grad(next_obs))):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    rollout = Transition(obs=jax.tree.map(lambda x: x.reshape(2, 4, -1), obs), action=action.reshape(2, 4, -1),
                         next_obs=jax.tree.map(lambda x: x.reshape(2, 4, -1), garbage), reward=None, task_rewards=None,
                         termination=None, episode_end=None, metrics=None, extras=None)  # fmt: skip
    curiosity = CuriosityState(params, None, jnp.zeros(4), normalization.init_statistics(jnp.zeros(())))
    r_unc, _, _ = agent._curiosity_rewards(curiosity, stats, rollout, weight.reshape(2, 4))
    assert float(r_unc[0, 2]) == 0.0 and float(r_unc[1, 2]) == 0.0 and bool(jnp.all(r_unc[weight.reshape(2, 4) > 0] != 0))


def test_the_two_curious_arms_weigh_every_stream_alike_on_a_hand_made_rollout(monkeypatch):
    """Issue 42: multi_critic and single_composite see the same normalised streams (the same
    statistics, forgetting included) and, with critics that agree (V_single = sum_h b_h V_h),
    compute the same advantage: their effective stream weights are both b_c / sigma_c."""
    from mjx_dex.agents import reward_scale

    beta = (1.0, 0.05, 0.1)
    base = PPOConfig(num_envs=2, unroll_length=4, num_minibatches=1, policy_hidden_sizes=(8,), value_hidden_sizes=(8,),
                     dynamics_hidden_sizes=(8,), reward_statistics_decay=0.9)  # fmt: skip
    arms = {v: PPO(agent_variant(base, v, beta), PointReach(), EPISODE_LENGTH) for v in ("multi_critic", "single_composite")}
    monkeypatch.setattr(arms["multi_critic"], "values", lambda params, stats, obs: obs["privileged_state"])
    monkeypatch.setattr(arms["single_composite"], "values",
                        lambda params, stats, obs: obs["privileged_state"] @ jnp.array(beta)[:, None])  # fmt: skip
    rng = np.random.default_rng(1)
    ends = jnp.array([[0, 0], [1, 0], [0, 0], [0, 1]], jnp.float32)
    weights = jnp.ones((4, 2)).at[2, 1].set(0.0)  # one diverged step
    scales = {name: reward_scale.init(2, 2) for name in arms}
    for _ in range(2):  # two iterations: the second uses the statistics the first left, decayed
        components = jnp.asarray(rng.normal(size=(4, 2, 3)) * [100.0, 1.0, 0.1], jnp.float32)  # ext, hand, unc
        values = jnp.asarray(rng.normal(size=(4, 2, 3)), jnp.float32)
        rollout = Transition(
            obs={"privileged_state": values}, next_obs={"privileged_state": values + 0.5}, action=None, reward=None,
            task_rewards=None, termination=ends, episode_end=ends, metrics=None, extras=None,
        )  # fmt: skip
        last = {"privileged_state": jnp.asarray(rng.normal(size=(2, 3)), jnp.float32)}
        combined, normalised = {}, {}
        for name, agent in arms.items():
            heads, normalised[name], scales[name] = agent.head_rewards(scales[name], components, ends, weights)
            advantages, _ = agent.advantages(None, None, rollout, last, heads, weights)
            combined[name], _ = agent.combine_advantages(advantages, weights)
        np.testing.assert_allclose(normalised["multi_critic"], normalised["single_composite"], rtol=1e-6)
        np.testing.assert_allclose(normalised["multi_critic"][..., 2], components[..., 2])  # r_unc: the curiosity's own
        assert np.std(np.asarray(normalised["multi_critic"][..., 0])) < 10.0  # r_ext brought near unit scale
        np.testing.assert_allclose(combined["multi_critic"], combined["single_composite"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(scales["multi_critic"].return_stats.count, scales["single_composite"].return_stats.count)


def test_eq5_combines_the_head_advantages_linearly_by_hand():
    agent = PPO(agent_variant(PPOConfig(num_envs=1, unroll_length=2, num_minibatches=1), "multi_critic", (1.0, 0.05, 0.1)),
                PointReach(), EPISODE_LENGTH)  # fmt: skip
    advantages = jnp.array([[[1.0, 2.0, 3.0]], [[4.0, 5.0, 6.0]]])  # (time, envs, heads)
    combined, _ = agent.combine_advantages(advantages, jnp.ones((2, 1)))
    # 1 + 0.05 * 2 + 0.1 * 3 = 1.4; 4 + 0.05 * 5 + 0.1 * 6 = 4.85 (no per-head standardisation)
    np.testing.assert_allclose(np.asarray(combined)[:, 0], [1.4, 4.85], rtol=1e-6)
