"""Residual PPO: PPO learning a correction of a frozen base policy (PPO-GS, [li2025pirl]).

The task sees the superimposed action a = clip(a_base(s) + residual_scale * a_ppo(s),
-1, 1) (``wrappers.residual_action``), where a_base is a saved policy
(``mjx_dex.policy``, e.g. behaviour cloning's) and a_ppo is PPO's tanh-Gaussian
action; PPO itself is unchanged and learns on the task with ``ResidualAction`` around
it, with the task's own (staged) reward. PPO's policy head starts with a mean near 0
(output layer scaled by 0.01), so training starts from the base behaviour, perturbed
by the exploration noise ``init_action_std`` x ``residual_scale``.

``act`` returns the superimposed action (what the task receives), so this agent's
evaluations and saved policy run on the bare task like any other agent's.
"""

import dataclasses
from typing import ClassVar

import jax
from brax.envs.base import Env

from mjx_dex import policy as saved_policy
from mjx_dex.agents.ppo import PPO, PPOConfig
from mjx_dex.config import check
from mjx_dex.wrappers import ResidualAction, residual_action


@dataclasses.dataclass(frozen=True)
class ResidualPPOConfig(PPOConfig):
    """PPO's fields, plus the base policy and the residual's scale."""

    RESUMABLE_FIELDS: ClassVar[tuple[str, ...]] = ("num_iterations", "base_policy_dir")
    """``base_policy_dir`` may change on resume: an experiment directory moved or merged
    from another machine (the base policy must be the same one)."""

    base_policy_dir: str = ""
    """A finished run directory whose saved policy (``policy/``) is the frozen base; needed
    when the agent is built (an experiment may fill it in, as ``pirl`` does)."""
    base_policy_seed: int = 0
    """Which of that run's seeds is the base."""
    residual_scale: float = 0.5
    """PPO's action in [-1, 1] is scaled by this before it is added to the base action."""

    def __post_init__(self):
        super().__post_init__()
        check(self.base_policy_seed >= 0, "base_policy_seed", f"must be >= 0, got {self.base_policy_seed}")
        check(self.residual_scale > 0, "residual_scale", f"must be > 0, got {self.residual_scale}")


class ResidualPPO(PPO):
    """PPO on ``ResidualAction(task, base policy)``; evaluations and ``act`` on the bare task."""

    Config = ResidualPPOConfig

    def __init__(self, config: ResidualPPOConfig, task: Env, episode_length: int):
        check(bool(config.base_policy_dir), "base_policy_dir", "needs a run directory with a saved policy")
        try:
            self.base = saved_policy.load(config.base_policy_dir, config.base_policy_seed)
        except (FileNotFoundError, saved_policy.PolicyFileError) as error:
            check(False, "base_policy_dir", str(error))
        name = getattr(task, "name", None)
        check(self.base.task_name == name, "base_policy_dir",
              f"its policy was trained on task {self.base.task_name!r}, this run is on {name!r}")  # fmt: skip
        wrappers = getattr(getattr(task, "config", None), "wrappers", None)
        check(wrappers is None or wrappers.observation_history == 1, "task.wrappers.observation_history",
              "residual_ppo's base policy sees the task's own observation; leave the history at 1")  # fmt: skip
        super().__init__(config, task, episode_length)

    def around_actions(self, env: Env) -> Env:
        """The training env acts with the superimposed action (``ResidualAction``)."""
        return ResidualAction(env, self.base, self.config.residual_scale)

    def act(self, policy_params: dict, obs: dict) -> jax.Array:
        """The superimposed deterministic action: base action plus the scaled tanh(mean)."""
        return residual_action(self.base(obs), super().act(policy_params, obs), self.config.residual_scale)

    def sample_action(self, policy_params: dict, obs: dict, key: jax.Array) -> jax.Array:
        """The superimposed action with PPO's residual drawn from its Gaussian."""
        residual = super().sample_action(policy_params, obs, key)
        return residual_action(self.base(obs), residual, self.config.residual_scale)
