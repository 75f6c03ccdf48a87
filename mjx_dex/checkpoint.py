"""Orbax checkpoints of a whole training state plus the config that produced it.

A checkpoint holds params, optimiser state, observation statistics, environment
state, RNG and iteration (the ``TrainState`` pytree) and the run's config as JSON.
Orbax writes each step to a temporary directory and renames it when complete, so an
interrupted save never hides the last complete checkpoint. Orbax refuses zero-size
arrays (mjx.Data has several), so leaves are stored flat by index and zero-size ones
are rebuilt from the structure given at restore.

A checkpoint that cannot be read (truncated or corrupted files, a structure that does
not fit) is reported on stderr with its path, and the next older one is used; only when
none can be read does a restore fail, naming every one it tried. A run resumed from the
older one first moves the unreadable ones aside (``set_aside_unreadable``: renamed
``STEP.unreadable``, kept for inspection), so its next saves of those steps are written.
"""

import os
import sys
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
        """The config saved with ``step`` (default: the newest readable checkpoint's)."""
        return self._first_readable(step, lambda s: self._manager.restore(s, args=ocp.args.Composite(config=ocp.args.JsonRestore()))["config"])

    def restore_state(self, like: Any, step: int | None = None) -> Any:
        """Restores the state into the structure, shapes and dtypes of ``like`` (default: the newest
        readable checkpoint whose config is readable too)."""
        leaves, treedef = jax.tree.flatten(like)
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, _stored_leaves(like))

        def read(s: int):
            args = ocp.args.Composite(state=ocp.args.StandardRestore(abstract), config=ocp.args.JsonRestore())
            return self._manager.restore(s, args=args)["state"]

        stored = self._first_readable(step, read)
        return jax.tree.unflatten(treedef, [stored.get(_leaf_name(i), leaf) for i, leaf in enumerate(leaves)])

    def set_aside_unreadable(self) -> list[str]:
        """Renames the checkpoints the last restore could not read to ``STEP.unreadable``; returns the new paths."""
        moved = []
        for step in getattr(self, "unreadable_steps", []):
            source = os.path.join(self.directory, str(step))
            target = f"{source}.unreadable"
            suffix = 1
            while os.path.exists(target):
                target, suffix = f"{source}.unreadable{suffix}", suffix + 1
            os.rename(source, target)
            moved.append(target)
        self.unreadable_steps = []
        self._manager.reload()
        return moved

    def _first_readable(self, step: int | None, read):
        """``read(step)``, or without ``step`` ``read`` of the newest checkpoint it succeeds on
        (module docstring); ``self.restored_step`` is the step read."""
        steps = [step] if step is not None else sorted(self._manager.all_steps(), reverse=True)
        if not steps:
            raise FileNotFoundError(f"no complete checkpoint in {self.directory}")
        failures, self.unreadable_steps = [], []
        for candidate in steps:
            try:
                value = read(candidate)
            except Exception as error:  # noqa: BLE001 (any failure to read a file on disk)
                failures.append(f"{os.path.join(self.directory, str(candidate))}: {type(error).__name__}: {str(error)[:200]}")
                self.unreadable_steps.append(candidate)
                if candidate != steps[-1]:
                    print(f"warning: checkpoint {failures[-1]}; trying the next older one", file=sys.stderr)
                continue
            self.restored_step = candidate
            return value
        raise CheckpointMismatch("no checkpoint could be read (" + "; ".join(failures) + ")")

    def close(self) -> None:
        self._manager.close()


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
