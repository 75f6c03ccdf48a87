"""Saved policies: what a training run leaves to act with, readable without its trainer.

At the end of a run the runner writes ``RUN_DIR/policy/``:

- ``policy.json``: ``format`` ("mjx_dex.policy"), ``version``, ``agent_name``,
  ``agent`` (its config), ``task_name``, ``task`` (its config), ``num_seeds``;
- ``policy.msgpack``: ``flax.serialization`` state dict of every seed's
  ``agent.policy(state)`` (network parameters, observation statistics, encoders),
  each array with the seed as its leading axis.

``load(run_dir, seed)`` rebuilds the agent from the saved configs (no training state,
no dataset, no checkpoint) and returns a ``Policy``: ``policy(obs) -> action`` for a
batch of observation dicts, jittable, and the task it was trained on.
"""

import dataclasses
import json
import os
from typing import Any

import jax
import numpy as np
from flax import serialization

from mjx_dex import agents, tasks
from mjx_dex.config import from_dict
from mjx_dex.task import sized_for

FORMAT = "mjx_dex.policy"
FORMAT_VERSION = 1


class PolicyFileError(ValueError):
    """A run directory without a readable policy, or a policy that does not fit; names the path."""


@dataclasses.dataclass(frozen=True, eq=False)
class Policy:
    """A trained deterministic policy (``agent.act`` with its saved parameters).

    Hashed and compared by identity (``eq=False``), so ``jax.jit(policy)`` works as
    written: jit keys its cache on the callable, and the fields (dicts of arrays) have
    no hash."""

    agent_name: str
    agent: Any
    params: Any
    task_name: str
    task_config: Any
    seed: int

    def __call__(self, obs: dict) -> jax.Array:
        return self.agent.act(self.params, obs)

    def make_task(self):
        """The task the policy was trained on, for one environment (under ``warp``, a buffer for one)."""
        return tasks.make(self.task_name, sized_for(self.task_config, 1))


def save(run_dir: str, config_dict: dict, seed_policies: Any) -> str:
    """Writes ``seed_policies`` (``vmap(agent.policy)`` of the run's state) under ``run_dir/policy``."""
    directory = os.path.join(run_dir, "policy")
    os.makedirs(directory, exist_ok=True)
    leaves = jax.tree.leaves(seed_policies)
    header = {
        "format": FORMAT, "version": FORMAT_VERSION, "agent_name": config_dict["agent_name"], "agent": config_dict["agent"],
        "task_name": config_dict["task_name"], "task": config_dict["task"], "num_seeds": int(leaves[0].shape[0]),
    }  # fmt: skip
    state_dict = jax.tree.map(np.asarray, serialization.to_state_dict(jax.device_get(seed_policies)))
    with open(os.path.join(directory, "policy.msgpack"), "wb") as f:
        f.write(serialization.msgpack_serialize(state_dict))
    with open(os.path.join(directory, "policy.json"), "w") as f:
        json.dump(header, f, indent=2, sort_keys=True)
    return directory


def template(agent) -> Any:
    """Shapes and structure of ``agent.policy(state)``: the agent's ``policy_template()``
    where it has one (an agent whose ``init`` needs more than the task), else traced from
    ``init`` without running it."""
    if hasattr(agent, "policy_template"):
        return agent.policy_template()
    return jax.eval_shape(lambda key: agent.policy(agent.init(key)), jax.random.PRNGKey(0))


def read_header(run_dir: str) -> dict:
    """``policy.json`` of the policy saved in ``run_dir``, checked for its format and version."""
    directory = os.path.join(run_dir, "policy")
    header_path, params_path = os.path.join(directory, "policy.json"), os.path.join(directory, "policy.msgpack")
    if not (os.path.exists(header_path) and os.path.exists(params_path)):
        raise PolicyFileError(f"{run_dir}: no saved policy (policy/policy.json and policy/policy.msgpack); the run has not finished")
    with open(header_path) as f:
        header = json.load(f)
    if header.get("format") != FORMAT or header.get("version") != FORMAT_VERSION:
        raise PolicyFileError(f"{header_path}: format {header.get('format')!r} version {header.get('version')!r}, this reader reads {FORMAT!r} {FORMAT_VERSION}")
    return header


def load(run_dir: str, seed: int = 0) -> Policy:
    """The policy of seed ``seed`` saved in ``run_dir`` (module docstring)."""
    header = read_header(run_dir)
    params_path = os.path.join(run_dir, "policy", "policy.msgpack")
    if not 0 <= seed < header["num_seeds"]:
        raise PolicyFileError(f"{run_dir}: seed {seed} out of range, the run trained {header['num_seeds']} seed(s)")
    task_config = from_dict(type(tasks.default_config(header["task_name"])), header["task"])
    agent_config = from_dict(agents.config_class(header["agent_name"]), header["agent"])
    # the policy's shapes and actions do not depend on the physics: loading needs no warp-lang
    task = tasks.make(header["task_name"], dataclasses.replace(task_config, impl="jax"))
    agent = agents.make(header["agent_name"], agent_config, task, task_config.episode_length)
    with open(params_path, "rb") as f:
        stored = serialization.msgpack_restore(f.read())
    one_seed = jax.tree.map(lambda x: np.asarray(x)[seed], stored)
    shapes = template(agent)
    params = serialization.from_state_dict(shapes, one_seed)
    for expected, found in zip(jax.tree.leaves(shapes), jax.tree.leaves(params)):
        if tuple(expected.shape) != tuple(np.shape(found)):
            raise PolicyFileError(f"{params_path}: a parameter of shape {np.shape(found)} where the agent has {tuple(expected.shape)}")
    return Policy(header["agent_name"], agent, params, header["task_name"], task_config, seed)


def export_npz(path: str, policies: list[Policy], config_dict: dict | None = None) -> str:
    """Writes ``policies`` (one per seed, of one run) as a plain ``.npz`` of numpy arrays.

    Layout: one array per parameter leaf, named by its path in ``agent.policy(state)``
    joined with ``/`` (PPO: ``params/policy/params/MLP_0/Dense_0/kernel``; observation statistics under
    ``obs_stats/``), with the seed as its leading axis; and ``__header__``, a 0-d string
    array of JSON: ``format`` ("mjx_dex.policy.npz"), ``version``, ``agent_name``,
    ``agent`` and ``task`` configs, ``task_name``, ``seeds``. Read it with
    ``numpy.load(path)`` (no pickle); what the arrays compute is the agent's ``act``
    (``docs/agents/``).
    """
    first = policies[0]
    stacked = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *[p.params for p in policies])
    flat = {}

    def visit(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for name, child in node.items():
                visit(f"{prefix}/{name}" if prefix else str(name), child)
        else:
            flat[prefix] = np.asarray(node)

    visit("", serialization.to_state_dict(stacked))
    header = {
        "format": f"{FORMAT}.npz", "version": FORMAT_VERSION, "agent_name": first.agent_name,
        "agent": dataclasses.asdict(first.agent.config), "task_name": first.task_name,
        "task": dataclasses.asdict(first.task_config), "seeds": [p.seed for p in policies],
    }  # fmt: skip
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    np.savez(path, __header__=np.array(json.dumps(header, sort_keys=True)), **flat)
    return path if path.endswith(".npz") else path + ".npz"
