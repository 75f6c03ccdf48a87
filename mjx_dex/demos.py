"""Demonstration datasets: one documented on-disk format, a writer and a validating loader.

A dataset is one ``.npz`` file (``numpy.savez_compressed``, read with
``allow_pickle=False``) holding these arrays, N steps of E episodes laid end to end:

============== ========= =========== ===================================================
field          dtype     shape       meaning
============== ========= =========== ===================================================
observations   float32   (N, D)      the task's ``obs[observation_key]`` before each step
actions        float32   (N, A)      the action taken at that step (the task's own units)
episode_index  int32     (N,)        episode of each step: 0, 0, ..., 1, 1, ..., E - 1
episode_return float32   (E,)        undiscounted return of each episode
episode_success float32  (E,)        1 if the episode ended in the task's success
metadata       str       ()          JSON (below)
============== ========= =========== ===================================================

``metadata`` is a JSON object: ``format`` ("mjx_dex.demos"), ``version`` (int,
``FORMAT_VERSION``), ``task_name``, ``task_config`` (the task config as a dict of
its fields), ``observation_key``, ``observation_size`` (D), ``action_size`` (A),
``num_episodes`` (E), ``num_steps`` (N) and ``source`` (free text: who or what made
the data). Episode boundaries are where ``episode_index`` changes; an episode's steps
are contiguous and in time order. Any tool can write the format (numpy only), so a user
brings demonstrations from a teleoperation rig or another simulator by writing these
arrays; ``load`` says what is wrong with a file that does not follow it.
"""

import dataclasses
import json
import os
from typing import Any

import numpy as np

from mjx_dex.config import to_dict

FORMAT = "mjx_dex.demos"
FORMAT_VERSION = 1
ARRAY_FIELDS = {
    "observations": (np.float32, 2),
    "actions": (np.float32, 2),
    "episode_index": (np.int32, 1),
    "episode_return": (np.float32, 1),
    "episode_success": (np.float32, 1),
}
"""Required arrays: name -> (dtype, number of dimensions)."""
METADATA_FIELDS = ("format", "version", "task_name", "task_config", "observation_key", "observation_size",
                   "action_size", "num_episodes", "num_steps", "source")  # fmt: skip


class DemoFormatError(ValueError):
    """A demonstration file that does not follow the format or does not fit the task; names the file and the field."""


@dataclasses.dataclass(frozen=True)
class Demonstrations:
    """A dataset in memory (module docstring for the fields)."""

    observations: np.ndarray
    actions: np.ndarray
    episode_index: np.ndarray
    episode_return: np.ndarray
    episode_success: np.ndarray
    task_name: str
    task_config: dict[str, Any]
    observation_key: str = "state"
    source: str = ""

    @property
    def num_steps(self) -> int:
        return int(self.observations.shape[0])

    @property
    def num_episodes(self) -> int:
        return int(self.episode_return.shape[0])

    def metadata(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "version": FORMAT_VERSION, "task_name": self.task_name, "task_config": self.task_config,
            "observation_key": self.observation_key, "observation_size": int(self.observations.shape[1]),
            "action_size": int(self.actions.shape[1]), "num_episodes": self.num_episodes, "num_steps": self.num_steps,
            "source": self.source,
        }  # fmt: skip

    def episodes(self, ids: np.ndarray) -> "Demonstrations":
        """The dataset restricted to episodes ``ids`` (renumbered 0..len(ids)-1 in that order)."""
        ids = np.asarray(ids, dtype=np.int64)
        steps = np.concatenate([np.flatnonzero(self.episode_index == i) for i in ids]) if len(ids) else np.zeros(0, np.int64)
        lengths = np.array([np.sum(self.episode_index == i) for i in ids], dtype=np.int64)
        return dataclasses.replace(
            self, observations=self.observations[steps], actions=self.actions[steps],
            episode_index=np.repeat(np.arange(len(ids), dtype=np.int32), lengths),
            episode_return=self.episode_return[ids], episode_success=self.episode_success[ids],
        )  # fmt: skip


def from_rollout(observations, actions, valid, episode_return, episode_success, task_name: str, task_config,
                 observation_key: str = "state", source: str = "") -> Demonstrations:  # fmt: skip
    """A dataset from a time-major batched rollout: ``observations`` (T, B, D), ``actions``
    (T, B, A), ``valid`` (T, B) true on the steps of each environment's first episode (a
    prefix of its column), ``episode_return``/``episode_success`` (B,). Environment b is
    episode b."""
    observations, actions, valid = np.asarray(observations), np.asarray(actions), np.asarray(valid, dtype=bool)
    envs, steps = np.nonzero(valid.T)  # env-major: each episode's steps together, in time order
    return Demonstrations(
        observations=observations[steps, envs].astype(np.float32), actions=actions[steps, envs].astype(np.float32),
        episode_index=envs.astype(np.int32),
        episode_return=np.asarray(episode_return, np.float32), episode_success=np.asarray(episode_success, np.float32),
        task_name=task_name, task_config=config_dict(task_config),
        observation_key=observation_key, source=source,
    )  # fmt: skip


def config_dict(task_config) -> dict[str, Any]:
    """A task config as a dict of its fields (a dict passes through; None, a task without one, is {})."""
    if task_config is None:
        return {}
    return dict(task_config) if isinstance(task_config, dict) else to_dict(task_config)


def save(path: str, demos: Demonstrations) -> str:
    """Writes ``demos`` to ``path`` (``.npz`` appended if missing), validated first; returns the path."""
    validate(demos, path)
    path = path if path.endswith(".npz") else path + ".npz"
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    arrays = {name: getattr(demos, name) for name in ARRAY_FIELDS}
    np.savez_compressed(path, metadata=np.array(json.dumps(demos.metadata(), sort_keys=True)), **arrays)
    return path


def load(path: str, task_name: str | None = None, task_config=None, observation_size: int | None = None,
         action_size: int | None = None) -> Demonstrations:  # fmt: skip
    """Reads and validates a dataset; with ``task_name``/``task_config``/sizes, also checks
    that it fits that task: the same task name, a config with the same fields (another
    task's config is refused; values may differ, e.g. demonstrations collected without
    the perturbation a learner is trained with) and the same observation and action sizes."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"no demonstration file at {path!r}")
    with open(path, "rb") as f:
        if f.read(4) != b"PK\x03\x04":  # every .npz is a zip archive
            raise DemoFormatError(f"{path}: not a demonstration file (not an .npz archive; see mjx_dex.demos)")
    try:
        with np.load(path, allow_pickle=False) as data:
            contents = {name: data[name] for name in data.files}
    except (OSError, ValueError) as error:
        raise DemoFormatError(f"{path}: not a demonstration file (.npz without pickled objects): {error}") from None
    if "metadata" not in contents:
        raise DemoFormatError(f"{path}: missing field 'metadata' (a JSON string; see mjx_dex.demos)")
    try:
        metadata = json.loads(str(contents["metadata"]))
    except json.JSONDecodeError as error:
        raise DemoFormatError(f"{path}: field 'metadata' is not valid JSON: {error}") from None
    missing = [name for name in METADATA_FIELDS if name not in metadata]
    if missing:
        raise DemoFormatError(f"{path}: metadata lacks {missing}; required: {list(METADATA_FIELDS)}")
    if metadata["format"] != FORMAT or metadata["version"] != FORMAT_VERSION:
        raise DemoFormatError(
            f"{path}: format {metadata['format']!r} version {metadata['version']!r}; this reader reads {FORMAT!r} version {FORMAT_VERSION}"
        )
    for name in ARRAY_FIELDS:
        if name not in contents:
            raise DemoFormatError(f"{path}: missing field {name!r}; required arrays: {list(ARRAY_FIELDS)}")
    demos = Demonstrations(
        **{name: contents[name] for name in ARRAY_FIELDS}, task_name=metadata["task_name"],
        task_config=metadata["task_config"], observation_key=metadata["observation_key"], source=metadata["source"],
    )  # fmt: skip
    validate(demos, path)
    for key in ("observation_size", "action_size", "num_episodes", "num_steps"):
        actual = {"observation_size": demos.observations.shape[1], "action_size": demos.actions.shape[1],
                  "num_episodes": demos.num_episodes, "num_steps": demos.num_steps}[key]  # fmt: skip
        if metadata[key] != actual:
            raise DemoFormatError(f"{path}: metadata {key}={metadata[key]} but the arrays give {actual}")
    check_fits(demos, path, task_name, task_config, observation_size, action_size)
    return demos


def validate(demos: Demonstrations, path: str = "demonstrations") -> None:
    """Dtypes, shapes and episode structure (module docstring); raises ``DemoFormatError``."""
    for name, (dtype, ndim) in ARRAY_FIELDS.items():
        array = getattr(demos, name)
        if not isinstance(array, np.ndarray) or array.dtype != dtype:
            got = array.dtype if isinstance(array, np.ndarray) else type(array).__name__
            raise DemoFormatError(f"{path}: field {name!r} has dtype {got}, expected {np.dtype(dtype)}")
        if array.ndim != ndim:
            raise DemoFormatError(f"{path}: field {name!r} has shape {array.shape}, expected {ndim} dimension(s)")
    steps, episodes = demos.observations.shape[0], demos.episode_return.shape[0]
    for name in ("actions", "episode_index"):
        if getattr(demos, name).shape[0] != steps:
            raise DemoFormatError(f"{path}: field {name!r} has {getattr(demos, name).shape[0]} rows, 'observations' has {steps}")
    if demos.episode_success.shape[0] != episodes:
        raise DemoFormatError(f"{path}: field 'episode_success' has {demos.episode_success.shape[0]} rows, 'episode_return' has {episodes}")
    index = demos.episode_index
    if steps == 0 or episodes == 0:
        raise DemoFormatError(f"{path}: holds no steps or no episodes")
    if index[0] != 0 or np.any(np.diff(index) < 0) or np.any(np.diff(index) > 1) or index[-1] != episodes - 1:
        raise DemoFormatError(
            f"{path}: field 'episode_index' must run 0, 0, ..., 1, ... up to num_episodes - 1 = {episodes - 1} "
            "with each episode's steps contiguous"
        )
    for name in ("observations", "actions"):
        if not np.all(np.isfinite(getattr(demos, name))):
            raise DemoFormatError(f"{path}: field {name!r} holds non-finite values")


def check_fits(demos: Demonstrations, path: str, task_name: str | None, task_config, observation_size: int | None,
               action_size: int | None) -> None:  # fmt: skip
    """Refuses demonstrations made on another task (name, config fields) or with other sizes."""
    if task_name is not None and demos.task_name != task_name:
        raise DemoFormatError(f"{path}: demonstrations of task {demos.task_name!r}, not of {task_name!r}")
    if task_config is not None:
        expected = set(config_dict(task_config))
        found = set(demos.task_config)
        if found != expected:
            raise DemoFormatError(
                f"{path}: its task_config is not a config of this task: fields missing {sorted(expected - found)}, "
                f"unknown {sorted(found - expected)}"
            )
    if observation_size is not None and demos.observations.shape[1] != observation_size:
        raise DemoFormatError(
            f"{path}: observations of size {demos.observations.shape[1]} ({demos.observation_key!r}), the task gives {observation_size}"
        )
    if action_size is not None and demos.actions.shape[1] != action_size:
        raise DemoFormatError(f"{path}: actions of size {demos.actions.shape[1]}, the task takes {action_size}")
