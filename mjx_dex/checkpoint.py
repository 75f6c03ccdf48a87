"""Orbax checkpoints of a whole training state plus the config that produced it.

A checkpoint holds params, optimiser state, observation statistics, environment
state, RNG and iteration (the ``TrainState`` pytree) and the run's config as JSON.
Orbax writes each step to a temporary directory and renames it when complete, so an
interrupted save never hides the last complete checkpoint. Orbax refuses zero-size
arrays (mjx.Data has several), so leaves are stored flat by index and zero-size ones
are rebuilt from the structure given at restore.
"""

import os
from typing import Any, Mapping, Sequence

import jax
import orbax.checkpoint as ocp


class CheckpointMismatch(ValueError):
    """A checkpoint that cannot resume the requested run; the message says why."""


class Checkpointer:
    def __init__(self, directory: str, max_to_keep: int = 3):
        self.directory = os.path.abspath(directory)
        self._manager = ocp.CheckpointManager(
            self.directory,
            options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True),
            item_names=("state", "config"),
        )

    def save(self, step: int, state: Any, config: Mapping[str, Any]) -> None:
        """Saves and waits until the checkpoint is complete on disk."""
        self._manager.save(
            step,
            args=ocp.args.Composite(
                state=ocp.args.StandardSave(_stored_leaves(state)), config=ocp.args.JsonSave(dict(config))
            ),
        )
        self._manager.wait_until_finished()

    def latest_step(self) -> int | None:
        return self._manager.latest_step()

    def restore_config(self, step: int | None = None) -> dict:
        step = self._step_or_latest(step)
        return self._manager.restore(step, args=ocp.args.Composite(config=ocp.args.JsonRestore()))["config"]

    def restore_state(self, like: Any, step: int | None = None) -> Any:
        """Restores the state into the structure, shapes and dtypes of ``like``."""
        step = self._step_or_latest(step)
        leaves, treedef = jax.tree.flatten(like)
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, _stored_leaves(like))
        try:
            restored = self._manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract)))
        except (ValueError, KeyError, TypeError) as error:
            raise CheckpointMismatch(f"checkpoint {self.directory} step {step} does not fit this run: {error}") from None
        stored = restored["state"]
        return jax.tree.unflatten(treedef, [stored.get(_leaf_name(i), leaf) for i, leaf in enumerate(leaves)])

    def close(self) -> None:
        self._manager.close()

    def _step_or_latest(self, step: int | None) -> int:
        if step is None:
            step = self.latest_step()
        if step is None:
            raise FileNotFoundError(f"no complete checkpoint in {self.directory}")
        return step


def _leaf_name(index: int) -> str:
    return f"leaf_{index:05d}"


def _stored_leaves(state: Any) -> dict[str, Any]:
    return {_leaf_name(i): leaf for i, leaf in enumerate(jax.tree.leaves(state)) if leaf.size > 0}


def check_compatible(saved: Mapping[str, Any], current: Mapping[str, Any], sections: Sequence[str]) -> None:
    """Refuses to resume when any of the named config sections differ (task, network, ...)."""
    for section in sections:
        old, new = saved.get(section), current.get(section)
        if old != new:
            if isinstance(old, Mapping) and isinstance(new, Mapping):
                diffs = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                detail = ", ".join(f"{section}.{k}: checkpoint {old.get(k)!r} vs now {new.get(k)!r}" for k in diffs)
            else:
                detail = f"checkpoint {old!r} vs now {new!r}"
            raise CheckpointMismatch(f"cannot resume: the checkpoint was made with a different {section} ({detail})")
