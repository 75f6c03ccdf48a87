"""Agents behind one protocol (``mjx_dex.agents.base``), looked up by name.

    agent = agents.make("ppo", agents.config_class("ppo")(num_envs=256), task, episode_length=100)

Each agent module defines its config dataclass and an agent class whose
``Config`` attribute names that dataclass; ``AGENTS`` maps a name to
``"module:class"`` (the one line a new agent adds) and modules load on first use.
"""

import importlib

from mjx_dex.config import ConfigError

AGENTS = {
    "ppo": "mjx_dex.agents.ppo:PPO",
    "sac": "mjx_dex.agents.sac:SAC",
    "dqn": "mjx_dex.agents.dqn:DQN",
    "bc": "mjx_dex.agents.bc:BC",
    "residual_ppo": "mjx_dex.agents.residual_ppo:ResidualPPO",
}


def list_agents() -> list[str]:
    return sorted(AGENTS)


def agent_class(name: str) -> type:
    """The agent class registered as ``name``; an unknown name lists the known ones."""
    if name not in AGENTS:
        raise ConfigError(f"invalid config value for 'agent_name': unknown agent {name!r}; known agents: {', '.join(list_agents())}")
    module_name, class_name = AGENTS[name].split(":")
    return getattr(importlib.import_module(module_name), class_name)


def config_class(name: str) -> type:
    """The config dataclass of agent ``name``."""
    return agent_class(name).Config


def make(name: str, config, task, episode_length: int):
    """Agent ``name`` with ``config`` on the single-environment ``task``."""
    cls = agent_class(name)
    if not isinstance(config, cls.Config):
        raise ConfigError(
            f"invalid config value for 'agent': agent {name!r} takes a {cls.Config.__name__}, got {type(config).__name__}"
        )
    return cls(config, task, episode_length)
