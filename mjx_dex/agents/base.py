"""The agent protocol: what every agent gives the runner, the sharding and the reports.

An agent is built by ``mjx_dex.agents.make(name, config, task, episode_length)`` and
is a set of pure functions over one explicit state pytree (``AgentState``). The
runner jits ``vmap(init)``, ``vmap(iteration)`` and ``vmap(evaluate)`` over seeds and
never looks inside the state, except through ``per_env``:

- ``init(key) -> state``: the whole training state (environments included);
- ``iteration(state) -> (state, metrics)``: one training iteration, jittable, with
  scalar metrics; ``metrics["train/episodes"]`` counts the episodes that ended in
  it and ``metrics["episode_end/NAME"]`` are the task metrics averaged over those
  episode ends (``acting.episode_end_means``), which the progress bar shows;
- ``evaluate(state, key) -> metrics``: deterministic-policy episodes on fresh
  environments, ``{"eval/NAME": scalar}`` and the first environment's episode under
  ``acting.EPISODE_KEY`` (``acting.evaluate_policy``; the runner logs the scalars and
  films the final evaluation's episode, so a filmstrip compiles nothing);
- ``policy(state) -> params`` and ``act(params, obs) -> action``: the
  deterministic policy alone (what an evaluation on another task needs);
- ``per_env(state) -> tree of bool``: which leaves carry the environment axis as
  their leading axis (sharded over devices), the rest is replicated;
- ``state.iteration``: the number of iterations done (an int32 scalar leaf);
- optionally ``sample_action(params, obs, key) -> action``: the stochastic policy the
  agent explores with (``python -m experiments.eval --mode stochastic``); an agent
  without one (behaviour cloning's regression) is evaluated deterministically only;
- optionally ``policy_template() -> tree of ShapeDtypeStruct``: the structure of
  ``policy(state)``, for an agent whose ``init`` needs more than the task (behaviour
  cloning's dataset); ``mjx_dex.policy.load`` otherwise traces it from ``init``.

Its config is a frozen dataclass with ``num_envs``, ``num_iterations``,
``num_eval_envs``, the property ``env_steps_per_iteration``, a ``smoke()`` method
returning the same config at test size, and the class attribute
``RESUMABLE_FIELDS``: the fields a resumed run may change (``num_iterations``).
"""

from typing import Any, ClassVar, Protocol

import jax

AgentState = Any
"""A pytree (a flax ``struct.dataclass``) with an ``iteration`` leaf."""


class AgentConfig(Protocol):
    """What the runner reads from an agent's config dataclass."""

    RESUMABLE_FIELDS: ClassVar[tuple[str, ...]]
    num_envs: int
    num_iterations: int
    num_eval_envs: int

    @property
    def env_steps_per_iteration(self) -> int: ...

    def smoke(self) -> "AgentConfig": ...


class Agent(Protocol):
    """The runner's view of an agent (module docstring)."""

    config: AgentConfig

    def init(self, key: jax.Array) -> AgentState: ...

    def iteration(self, state: AgentState) -> tuple[AgentState, dict[str, jax.Array]]: ...

    def evaluate(self, state: AgentState, key: jax.Array) -> dict[str, jax.Array]: ...

    def policy(self, state: AgentState) -> Any: ...

    def act(self, policy_params: Any, obs: dict[str, jax.Array]) -> jax.Array: ...

    def per_env(self, state: AgentState) -> Any: ...
