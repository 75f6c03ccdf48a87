"""Task registry: ``make(name, **overrides)``, ``list_tasks()``, ``default_config(name)``.

Each entry maps a task name to its class and the config overrides that define it, so
``make("hand_egg", variant="xyz")`` builds ``HandManipulate(HandManipulateConfig(object="egg", variant="xyz"))``.
"""

import dataclasses
from typing import Any, Callable

from mjx_dex.config import ConfigError
from mjx_dex.task import MjxTask
from mjx_dex.tasks.hand_manipulate import HandManipulate, HandManipulateConfig
from mjx_dex.tasks.kinesthetic_rotate import KinestheticRotate, KinestheticRotateConfig
from mjx_dex.tasks.needle import NeedleConfig, NeedleTask
from mjx_dex.tasks.prosthetic_grasp import ProstheticGrasp, ProstheticGraspConfig
from mjx_dex.tasks.space_grasp import SpaceGrasp, SpaceGraspConfig

_REGISTRY: dict[str, tuple[Callable[[Any], MjxTask], type, dict[str, Any]]] = {
    "hand_block": (HandManipulate, HandManipulateConfig, {"object": "block"}),
    "hand_egg": (HandManipulate, HandManipulateConfig, {"object": "egg"}),
    "kinesthetic_rotate": (KinestheticRotate, KinestheticRotateConfig, {}),
    "needle_handover": (NeedleTask, NeedleConfig, {"task": "handover"}),
    "needle_lift": (NeedleTask, NeedleConfig, {"task": "lift"}),
    "prosthetic_grasp": (ProstheticGrasp, ProstheticGraspConfig, {}),
    "space_grasp": (SpaceGrasp, SpaceGraspConfig, {}),
}


def list_tasks() -> list[str]:
    return sorted(_REGISTRY)


def _entry(name: str):
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(list_tasks())}")
    return _REGISTRY[name]


def default_config(name: str, **overrides: Any):
    """The config of task ``name`` with keyword overrides applied and validated."""
    _, config_type, defining = _entry(name)
    fields = {f.name for f in dataclasses.fields(config_type)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ConfigError(f"task {name!r} has no config field(s) {unknown}; its fields: {', '.join(sorted(fields))}")
    clashes = {k for k in overrides if k in defining and overrides[k] != defining[k]}
    if clashes:
        raise ConfigError(f"task {name!r} fixes {sorted(clashes)}; choose another task name instead")
    return config_type(**{**defining, **overrides})


def make(name: str, config: Any = None, **overrides: Any) -> MjxTask:
    """Builds task ``name`` from ``config`` (its config dataclass) or from keyword overrides."""
    task_type, config_type, _ = _entry(name)
    if config is None:
        config = default_config(name, **overrides)
    elif overrides:
        raise ValueError("pass either config or keyword overrides, not both")
    elif not isinstance(config, config_type):
        raise TypeError(f"task {name!r} takes a {config_type.__name__}, got {type(config).__name__}")
    return task_type(config)


__all__ = [
    "make", "list_tasks", "default_config",
    "HandManipulate", "HandManipulateConfig", "KinestheticRotate", "KinestheticRotateConfig",
    "NeedleTask", "NeedleConfig",
    "ProstheticGrasp", "ProstheticGraspConfig", "SpaceGrasp", "SpaceGraspConfig",
]  # fmt: skip
