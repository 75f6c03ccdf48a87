"""mjx_dex: GPU-vectorised JAX framework for dexterous-manipulation RL on MuJoCo MJX.

Tasks live in ``mjx_dex.tasks`` (``make``, ``list_tasks``), networks in
``mjx_dex.models``, agents in ``mjx_dex.agents``, experiments in ``mjx_dex.experiments``.
"""

import importlib.metadata
import os


def _cpu_fusion_emitters_off() -> None:
    """jaxlib 0.10's XLA:CPU fusion emitters run MJX's kinematics of a serial chain of
    bodies about 20x slower (jax-ml/jax#33761: a ``space_grasp`` step 12x) and compile
    every MJX program about 15% slower; with them off, results are unchanged (the PPO
    reference run stays bit-identical). Set in ``XLA_FLAGS`` before JAX starts its
    backends, unless the user set the flag; other jaxlib versions are left alone."""
    try:
        jaxlib_version = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if jaxlib_version.startswith("0.10.") and "xla_cpu_use_fusion_emitters" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_cpu_use_fusion_emitters=false".strip()


def _import_mjx_quietly() -> None:
    """MuJoCo MJX prints "Failed to import warp" twice at import when the optional Warp
    backend (``warp-lang``) is not installed; we use ``impl="jax"`` only, so without Warp
    that import runs with its stdout discarded (with Warp installed it runs as usual)."""
    import contextlib
    import importlib.util
    import io

    if importlib.util.find_spec("warp") is None:
        with contextlib.redirect_stdout(io.StringIO()):
            import mujoco.mjx.warp  # noqa: F401


_cpu_fusion_emitters_off()
_import_mjx_quietly()

from mjx_dex.task import MjxTask, State  # noqa: E402

__all__ = ["MjxTask", "State"]
__version__ = "0.1.0"
