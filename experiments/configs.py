"""Named experiments: each is a function returning its typed config.

``smoke`` variants shrink a config to a few seconds of CPU work for the tests.
"""

import dataclasses
from typing import Any, Callable

import jax

from mjx_dex import agents
from mjx_dex.agents.ppo import PPOConfig
from mjx_dex.config import check
from mjx_dex.domain import WrapperConfig
from mjx_dex.task import on_warp
from mjx_dex.tasks import default_config, list_tasks


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """How a run is executed and recorded (not part of what is learned)."""

    seed: int = 0
    """Base seed; seed i of num_seeds trains from PRNGKey(seed + i)."""
    num_seeds: int = 1
    """Independent seeds trained together in one process (vmap over the key)."""
    eval_every: int = 10
    """Iterations between evaluations (also evaluated before training and at the end)."""
    checkpoint_every: int = 25
    """Iterations between checkpoints (also written at the end)."""
    output_dir: str = "runs"
    progress: bool = True
    """Show a progress bar."""
    stop_after_s: float = 0.0
    """If > 0: the run's wall-time limit. It trains another iteration only while that iteration,
    its evaluation, the checkpoint it would stop with and the report fit inside it, at their last
    measured durations (``runner.time_for_another_iteration``), then checkpoints and stops
    (continue with --resume). From ``python -m experiments.run`` it counts from the process's
    start (``experiments.run.deadline_after``): the config saved with the run holds what was left of it."""
    num_devices: int = 0
    """Devices the environments are split over (``--devices``); 0: all of them."""
    filmstrip: bool = True
    """At the end, draw the final evaluation's first episode of the best seed into ``filmstrip.png`` (in the
    report; the evaluation records it, so nothing more is compiled; skipped with a warning where no OpenGL
    backend renders, ``mjx_dex.render``)."""
    primary_metric: str = ""
    """The evaluation metric the report leads with, from the first to the last evaluation, per seed
    (a task metric such as ``position_error_m``; the ``eval/`` prefix is optional); "": none."""
    report_note: str = ""
    """A paragraph under the report's title saying what the run is (the quickstart's says what its CPU
    and GPU sizes show)."""

    def __post_init__(self):
        check(self.num_seeds >= 1, "num_seeds", f"must be >= 1, got {self.num_seeds}")
        check(self.eval_every >= 1, "eval_every", f"must be >= 1, got {self.eval_every}")
        check(self.checkpoint_every >= 1, "checkpoint_every", f"must be >= 1, got {self.checkpoint_every}")
        check(self.stop_after_s >= 0, "stop_after_s", f"must be >= 0, got {self.stop_after_s}")
        check(self.num_devices >= 0, "num_devices", f"must be >= 0 (0: all devices), got {self.num_devices}")


@dataclasses.dataclass(frozen=True)
class Experiment:
    """A training run of one registered agent on one registered task."""

    name: str
    task_name: str
    task: Any
    agent_name: str = "ppo"
    """A name of ``mjx_dex.agents.list_agents()``; ``--agent_name`` switches to that agent's defaults."""
    agent: Any = PPOConfig()
    """The agent's config dataclass (``mjx_dex.agents.config_class(agent_name)``)."""
    run: RunConfig = RunConfig()

    def __post_init__(self):
        check(self.task_name in list_tasks(), "task_name", f"unknown task {self.task_name!r}; known: {list_tasks()}")
        config_class = agents.config_class(self.agent_name)
        check(
            isinstance(self.agent, config_class),
            "agent",
            f"agent {self.agent_name!r} takes a {config_class.__name__}, got {type(self.agent).__name__}",
        )
        if on_warp(self.task) and self.task.warp_max_worlds:  # one contact buffer for all
            check(self.worlds <= self.task.warp_max_worlds, "task.warp_max_worlds",
                  f"{self.task.warp_max_worlds} is below the {self.worlds} environments one step simulates under impl='warp' "
                  "(run.num_seeds x the larger of agent.num_envs and agent.num_eval_envs; 0 sizes it to them)")  # fmt: skip

    @property
    def worlds(self) -> int:
        """The most environments one batched step of this run simulates, over its seeds."""
        return self.run.num_seeds * max(self.agent.num_envs, self.agent.num_eval_envs)


QUICKSTART_SIZES = {
    "cpu": dict(num_envs=128, unroll_length=10, num_iterations=20, num_minibatches=4, num_eval_envs=32),
    "gpu": dict(num_envs=4096, unroll_length=16, num_iterations=200, num_minibatches=8, num_eval_envs=256),
}
"""The quickstart's PPO sizes off a GPU and on one (``quickstart``)."""

QUICKSTART_PPO = dict(num_epochs=4, learning_rate=1e-3, entropy_cost=1e-3, policy_hidden_sizes=(128, 128), value_hidden_sizes=(128, 128))
"""The quickstart's PPO settings besides its sizes: the best the project knows for ``space_grasp``
(``pirl``'s ``ppo_quickstart`` arm trains with them and the GPU sizes)."""


def _env_steps(sizes: dict) -> int:
    return sizes["num_envs"] * sizes["unroll_length"] * sizes["num_iterations"]


def _shape(sizes: dict) -> str:
    return f"{sizes['num_envs']} envs x {sizes['unroll_length']} steps x {sizes['num_iterations']} iterations"


def quickstart_note(on_gpu: bool) -> str:
    """The quickstart report's note: what this run is and what the other device's size does."""
    cpu, gpu = QUICKSTART_SIZES["cpu"], QUICKSTART_SIZES["gpu"]
    task = "PPO on `space_grasp` (li2025pirl's arm and floating tool), "
    if on_gpu:
        return (f"The quickstart at GPU size (a GPU was found): {task}{_shape(gpu)} = {_env_steps(gpu) / 1e6:.0f}M env steps "
                "per seed. Lead metric: the gripper's distance to the tool's handle (`position_error_m`); `success` is the "
                f"grasp held. On a 2-core CPU the same command trains {_env_steps(cpu):,} env steps and shows the reach only.")  # fmt: skip
    return (f"The quickstart at CPU size (no GPU found): {task}{_shape(cpu)} = {_env_steps(cpu):,} env steps per seed, one to "
            "two minutes on 2 CPU cores, most of it compilation. In that budget the arm learns the first stage of the grasp: "
            "its gripper moves toward the tool's handle (`position_error_m` falls, the return rises). Aligning with the "
            f"handle, closing and holding take millions of env steps: on a GPU the same command trains {_shape(gpu)} "
            f"({_env_steps(gpu) / 1e6:.0f}M env steps per seed).")  # fmt: skip


def quickstart() -> Experiment:
    """A first PPO run that shows learning within minutes: ``space_grasp``'s arm reaching for the floating tool.

    The task is the one a CPU budget can show learning on: ``hand_block`` reorientation
    needs millions of env steps (on a 2-core CPU, 19k env steps of it made the orientation
    error worse: 1.32 -> 1.80 rad), whereas reaching, the first stage of li2025pirl's grasp,
    improves within 25,600: 3 seeds of this config on a 2-core CPU (2026-12-24, main
    875a5dc) took the gripper-handle distance from 0.267 m to 0.184, 0.223 and 0.138 m
    and the return from -114 to -81, -76 and -74. The report leads with that distance
    (``run.primary_metric``) and says what the run is (``run.report_note``).

    Sizes follow the device (``jax.default_backend()``): off a GPU, 128 envs x 10 steps x 20
    iterations; on a GPU, 4096 envs x 16 steps x 200 iterations (one H200, 2026-12-24: 170 s, distance
    0.266 -> 0.021 m, success 0 -> 1.0; docs/results/quickstart).
    Every field stays overridable (``--agent.num_envs``...).
    """
    on_gpu = jax.default_backend() == "gpu"
    sizes = QUICKSTART_SIZES["gpu" if on_gpu else "cpu"]
    return Experiment(
        name="quickstart",
        task_name="space_grasp",
        task=default_config("space_grasp"),
        agent=PPOConfig(**QUICKSTART_PPO, **sizes),
        run=RunConfig(eval_every=20 if on_gpu else 10, checkpoint_every=50 if on_gpu else 10, primary_metric="position_error_m",
                      report_note=quickstart_note(on_gpu)),  # fmt: skip
    )


def hand_block_fast() -> Experiment:
    """tams2018inhand's ``hand_block`` ``rotate_z`` at GPU speed: the search's best config so far.

    Target (issue 32): 90% evaluation success within 10 minutes of wall time on one H100 or
    H200 from a cold start, compilation included. ``docs/results/hand_block_fast_search/``
    holds every trial. Best so far (t2, H200, 2026-12-22): 0.65 evaluation success at 68M
    env steps in 490 s of training (55 s to the first iteration, 167k env steps/s) with
    these settings but a constant learning rate, whose approximate KL rose to 0.04-0.17 late
    in training; this config adds the KL-adaptive step size (desired KL 0.016, Isaac Gym's
    Shadow Hand PPO) and is the next trial. The task keeps its own posture weight (0.05)
    and 100-step episodes. ``run.stop_after_s`` 540 leaves the final evaluation and the
    report inside the 10 minutes; 1000 iterations (131M env steps) is more than fits.
    """
    return Experiment(
        name="hand_block_fast",
        task_name="hand_block",
        task=default_config("hand_block", variant="rotate_z"),
        agent=PPOConfig(
            num_envs=16384, unroll_length=8, num_iterations=1000, num_minibatches=16, num_epochs=4,
            learning_rate=5e-4, learning_rate_schedule="kl_adaptive", desired_kl=0.016, entropy_cost=1e-3,
            policy_hidden_sizes=(256, 256), value_hidden_sizes=(256, 256), num_eval_envs=256,
        ),  # fmt: skip
        run=RunConfig(eval_every=20, checkpoint_every=100, stop_after_s=540.0, filmstrip=False),
    )


def marl_vs_single():
    """tams2018inhand: multi-critic (ext, hand, unc) vs single critic on the composite vs plain PPO, hand_block and hand_egg.

    The PPO settings are ``hand_block_fast``'s (the best the project knows for the hand) at a
    budget from its measured curve (docs/results/marl_vs_single/calibration_h200_2026-12-25/:
    PPO passes 0.5 success on hand_block at 26-31M env steps a seed, hand_egg 0.9 at 21M):
    300 iterations of 16384 x 8 = 39.3M env steps a seed. 6 paired seeds of the curious arms,
    3 of ppo, in runs of 2 seeds (one 10-minute GPU call each, about 430 s on one H200 for
    ppo). The reward statistics forget at 0.99 per iteration (about 100 of the 300), so the
    first iterations' returns, when the untrained hand drops the object, do not set the
    streams' scale for the whole run.
    """
    from mjx_dex.experiments.comparison import ComparisonExperiment

    return ComparisonExperiment(
        name="marl_vs_single",
        tasks=("hand_block", "hand_egg"),
        agents=("multi_critic", "single_composite", "ppo"),
        agent=dataclasses.replace(hand_block_fast().agent, num_iterations=300, reward_statistics_decay=0.99),
        run=RunConfig(num_seeds=2, eval_every=20, checkpoint_every=50, filmstrip=False),
        seeds=6,
        ppo_seeds=3,
    )


def kinesthetic():
    """ahn2025kinesthetic: proprioception vs + kinesthesia vs + kinesthesia with PCA; seen objects, unseen mass, unseen CoM.

    The critic reads the policy's observation (``value_obs_key="state"``): ahn2025kinesthetic's
    baselines differ only in their observation modalities, and a critic told the
    object's mass and CoM would blur exactly that difference.
    """
    from mjx_dex.experiments.kinesthetic import KinestheticExperiment

    return KinestheticExperiment(
        name="kinesthetic",
        task=default_config("kinesthetic_rotate"),
        agent=PPOConfig(
            num_envs=4096, unroll_length=16, num_iterations=200, num_minibatches=8, num_epochs=4,
            value_obs_key="state", num_eval_envs=64,
        ),  # fmt: skip
        run=RunConfig(num_seeds=3, eval_every=25, checkpoint_every=25),
    )


def smoke(config):
    """The same experiment at a size that runs in seconds (tests, CI): ``config.smoke()``
    where the experiment sizes itself, else ``smoke_sections(config)``."""
    if callable(getattr(config, "smoke", None)):
        return config.smoke()
    return smoke_sections(config)


def smoke_sections(config):
    """Every agent config section shrunk by its own ``smoke()``, episodes of 10 steps, every
    iteration evaluated and checkpointed, comparisons at 2 seeds."""
    sections = {f.name: getattr(config, f.name).smoke() for f in dataclasses.fields(config)
                if callable(getattr(getattr(config, f.name), "smoke", None))}  # fmt: skip
    if hasattr(config, "task"):
        sections["task"] = dataclasses.replace(config.task, episode_length=10)
    else:
        sections["episode_length"] = 10
    sections["run"] = dataclasses.replace(config.run, eval_every=1, checkpoint_every=1, num_seeds=2 if hasattr(config, "agents") else 1,
                                          filmstrip=False)  # fmt: skip
    if hasattr(config, "eval_rollouts"):
        sections["eval_rollouts"] = 4
    if hasattr(config, "env_steps"):  # a budget in env steps: 64 = 2 to 4 smoke iterations of each agent
        sections.update(env_steps=64, learning_rate_factors=(1.0,))
    if hasattr(config, "replay_ratio_factors"):
        sections["replay_ratio_factors"] = (1.0,)
    return dataclasses.replace(config, **sections)


def grasp_algos():
    """odeyemi2024prosthetic: SAC vs PPO vs DQN grasping with a prosthetic hand at one env-step budget, with a learning-rate sweep.

    The budget (6M env steps per seed) is set from a measured GPU learning curve of SAC, not
    from the paper, which gives none (the comment below has the figures)."""
    from mjx_dex.agents.dqn import DQNConfig
    from mjx_dex.agents.sac import SACConfig
    from mjx_dex.experiments.grasp_algos import GraspAlgosExperiment

    return GraspAlgosExperiment(
        name="grasp_algos",
        task=default_config("prosthetic_grasp", observation="state_depth"),
        # Every agent collects 2048 envs x 16 steps = 32,768 transitions per iteration, so the
        # three agents share iteration counts, evaluation points and the GPU's batch size;
        # the replay agents learn from 4096-transition batches (SAC: 128 gradient steps per
        # iteration, DQN: 64) out of 2^20 transitions (32 iterations; 289 floats of depth and
        # proprio on each side of a transition, about 2.4 GB per seed; every checkpoint holds
        # the buffer, hence the sparse checkpoints).
        # Updates (replay ratio = sampled per collected transition; UTD = gradient steps per
        # env step = replay ratio / batch): SAC ratio 16 (UTD 1/256), DQN 8 (1/512). Massively
        # parallel off-policy methods run at ratios of 16 (FastTD3 on Isaac Lab, 4096 envs;
        # Parallel Q-Learning) to 64 (FastTD3 on Playground, 1024 envs, batch 32768, 2
        # updates per step) and 256 (Brax SAC on hopper), so the sweep adds ratio x4 (SAC 64,
        # DQN 32). DQN copies its target every 64 gradient steps (one iteration's).
        # Budget, from a measured curve (one H100, 2026-12-22, main dd95808,
        # docs/results/grasp_algos/h100_2026-12-22_sac): SAC at 2M env steps per seed (3 seeds)
        # ended mid-rise at 0% success: evaluation return -17.4 -> 7.2, 1.4 digits touching
        # the object and rising, the object pressed 4 mm down, not yet lifted, the return
        # still gaining about 2 per 100k env steps at the end; at 3x the learning rate the
        # same stage came at 1.3M. So 2M would decide the comparison by under-training. 6M
        # (3x) is the most whose SAC run (3 seeds, 48k env steps/s, 72 s to the first
        # iteration there) fits one 10-minute device call with its replay buffer, which
        # cannot travel between machines; a 6M curve whose success still climbs at its end
        # is the case for more (a run resumes from its checkpoint while the machine stays warm).
        # Measured at 6M (one H200, 2026-12-24, docs/results/grasp_algos/h200_2026-12-24_sac): the
        # seed that learned rose from 0 at 3.3M to 0.90 at 4.9M and stayed at 0.89-0.93 to 6M
        # (flat at the end: the budget suffices for SAC); the two others were wrecked by one
        # exploded-but-finite transition, which DivergenceGuard's speed bound now keeps out.
        # Every network reads the wrist depth image and the hand's proprioception, the critics as the
        # policies (GraspAlgosExperiment's docstring says why).
        ppo=PPOConfig(num_envs=2048, unroll_length=16, num_minibatches=8, num_epochs=4, num_eval_envs=256,
                      policy_obs_key="proprio", value_obs_key="proprio", image_obs_key="depth"),
        sac=SACConfig(num_envs=2048, unroll_length=16, batch_size=4096, replay_ratio=16.0, replay_capacity=1_048_576,
                      min_replay_size=32_768, num_eval_envs=256, policy_obs_key="proprio", value_obs_key="proprio",
                      image_obs_key="depth"),
        dqn=DQNConfig(num_envs=2048, unroll_length=16, batch_size=4096, replay_ratio=8.0, replay_capacity=1_048_576,
                      min_replay_size=32_768, target_update_period=64, num_eval_envs=256, policy_obs_key="proprio",
                      image_obs_key="depth"),
        env_steps=6_000_000,
        run=RunConfig(num_seeds=3, eval_every=10, checkpoint_every=100),
    )


def pirl():
    """li2025pirl: BC vs BC + residual PPO vs PPO from scratch on space_grasp under increasing target-pose perturbation."""
    from mjx_dex.agents.bc import BCConfig
    from mjx_dex.agents.residual_ppo import ResidualPPOConfig
    from mjx_dex.experiments.collect_demos import CollectDemosConfig
    from mjx_dex.experiments.pirl import PirlExperiment

    # one decision per 0.05 s control step (action_repeat 1), not the paper's 1.25 s: PirlExperiment's docstring says why
    task = default_config("space_grasp", perturbation_levels=(0.5, 1.0, 1.5, 2.0))
    # the paper's PPO networks (Table 2): actor and critic 128-64, ELU
    ppo = PPOConfig(num_envs=2048, unroll_length=16, num_minibatches=8, num_epochs=4, num_eval_envs=256,
                    policy_hidden_sizes=(128, 64), value_hidden_sizes=(128, 64), activation="elu")  # fmt: skip
    residual_fields = {f.name: getattr(ppo, f.name) for f in dataclasses.fields(ppo)}
    return PirlExperiment(
        name="pirl",
        task=task,
        # demonstrations at the smallest perturbation, as a teleoperator records them under nominal conditions, with
        # the paper's teleoperation latency and pose error (CollectDemosConfig's defaults, li2025pirl Table 5)
        demos=CollectDemosConfig(name="pirl/demos", task_name="space_grasp", num_episodes=1024, num_envs=1024,
                                 task=dataclasses.replace(task, perturbation_levels=(0.5,))),  # fmt: skip
        bc=BCConfig(num_iterations=100, batch_size=512, num_eval_envs=256),
        residual_ppo=ResidualPPOConfig(**{**residual_fields, "init_action_std": 0.3}, residual_scale=0.5),
        ppo=ppo,
        # PPO at the project's best known settings for space_grasp, so the table says what PPO can do here:
        # the quickstart's (128x128 swish, lr 1e-3, 4096 envs), which took space_grasp without perturbation
        # from 0 to 1.0 success in 13M env steps (one H200, docs/results/quickstart)
        ppo_quickstart=PPOConfig(**QUICKSTART_PPO, **QUICKSTART_SIZES["gpu"]),
        run=RunConfig(num_seeds=3, eval_every=10, checkpoint_every=50),
        env_steps=10_000_000,
    )


def collect_demos():
    """Scripted-expert demonstrations of space_grasp in the mjx_dex.demos format (--num-episodes N): pirl's."""
    return dataclasses.replace(pirl().demos, name="collect_demos")


def needle():
    """surgical2024handover: PPO with dense, sparse and dense-then-sparse rewards on needle_lift, then on needle_handover from scratch.

    The handover trains from scratch: the lift policy reads 14 observations, the handover's 29.
    """
    from mjx_dex.experiments.needle import NeedleExperiment

    # Budget (an estimate, not yet measured on a GPU): about 27 GPU-minutes for the four
    # runs. On this 2-core CPU a control step costs about 1 ms per environment for the lift
    # scene and 2 ms for the handover (5 substeps, 36 / 60 contacts, Newton 10 iterations);
    # a simple MJX scene reaches 100-300k env steps/s on an H100 at 2048-8192 envs, so take
    # the low end, 100k/s for the lift over the 3 x 4096 vmapped envs and 50k/s for the
    # handover. 8M env steps per seed for each of the three lift runs: 3 x 8M / 100k = 240 s
    # per run; 6M for the handover: 3 x 6M / 50k = 360 s; 1080 s of steps in all, plus about
    # 4 x 2 min compiling and the evaluations (256 envs x 400 steps, 13 per run): about
    # 27 minutes. 8M steps are 1952 steps (5 episodes) per
    # environment, so the action-rate curriculum (per-environment steps) starts at 1000,
    # halfway, instead of the task's 10,000, which this budget would never reach (handover:
    # 1460 steps per environment, start 750). lift_dense_then_sparse switches to the sparse
    # set "once stable behaviors emerged" (the paper gives no step): once half of a seed's
    # training episodes lift (running rate over about the last 100 batch steps' episodes),
    # read as the dense policy lifting more often than not with its exploration noise on; a
    # seed whose dense policy never lifts never switches.
    return NeedleExperiment(
        name="needle",
        lift_task=default_config("needle_lift", action_rate_start_step=1_000, sparse_switch="rate",
                                 wrappers=WrapperConfig(switch_metric="lift", switch_rate=0.5)),
        handover_task=default_config("needle_handover", action_rate_start_step=750),
        ppo=PPOConfig(num_envs=4096, unroll_length=16, num_minibatches=8, num_epochs=4, num_eval_envs=256),
        run=RunConfig(num_seeds=3, eval_every=10, checkpoint_every=20),
        lift_env_steps=8_000_000,
        handover_env_steps=6_000_000,
    )


EXPERIMENTS: dict[str, Callable[[], Any]] = {
    "quickstart": quickstart, "hand_block_fast": hand_block_fast, "marl_vs_single": marl_vs_single, "kinesthetic": kinesthetic,
    "grasp_algos": grasp_algos, "collect_demos": collect_demos, "pirl": pirl, "needle": needle,
}  # fmt: skip


def get_experiment(name: str) -> Any:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; known experiments: {', '.join(sorted(EXPERIMENTS))}")
    return EXPERIMENTS[name]()
