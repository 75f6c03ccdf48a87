"""Generalised advantage estimation with termination and truncation kept apart."""

import jax
import jax.numpy as jnp


def compute_gae(rewards, values, bootstrap_values, terminations, episode_ends, discount, gae_lambda, weights=None):
    """GAE(gamma, lambda) over a time-major rollout (axis 0 is time).

    delta_t = w_t (r_t + gamma (1 - terminated_t) V(s'_t) - V(s_t))
    A_t     = delta_t + gamma lambda (1 - ended_t) A_{t+1}

    ``bootstrap_values`` is V(s'_t) of the state each step reached (before any
    automatic reset), so a truncated step bootstraps from it while a terminated
    step does not; ``episode_ends`` (termination or truncation) cuts the trace.
    ``discount`` may be an array broadcasting against the trailing axes (one
    discount per value head). ``weights`` (default 1) is 0 at a step that carries no
    transition (a diverged simulation, ``acting.transition_weights``): with its episode
    end set, its advantage is 0, so the step before it is scored as truncated at the
    state it reached. Returns (advantages, value targets = A + V).
    """
    if weights is None:
        weights = jnp.ones_like(terminations)

    def backward(next_advantage, step):
        reward, value, bootstrap, terminated, ended, weight = step
        delta = weight * (reward + discount * (1.0 - terminated) * bootstrap - value)
        advantage = delta + discount * gae_lambda * (1.0 - ended) * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(
        backward,
        jnp.zeros_like(values[0]),
        (rewards, values, bootstrap_values, terminations, episode_ends, weights),
        reverse=True,
    )
    return advantages, advantages + values
