"""mjx_dex: GPU-vectorised JAX framework for dexterous-manipulation RL on MuJoCo MJX.

Tasks live in ``mjx_dex.tasks`` (``make``, ``list_tasks``), networks in
``mjx_dex.models``, agents in ``mjx_dex.agents``, experiments in ``mjx_dex.experiments``.
"""

from mjx_dex.task import MjxTask, State

__all__ = ["MjxTask", "State"]
__version__ = "0.1.0"
