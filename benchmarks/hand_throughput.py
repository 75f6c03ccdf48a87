"""Throughput of a task (default hand_block): bare mjx.step vs the wrapped task, and PPO training steps/s.

    python benchmarks/hand_throughput.py --num-envs 4096 --ppo-envs 4096,8192 --out results.json

Measures, after warm-up, with ``jax.block_until_ready`` and the median of repeats:

1. bare physics: ``vmap(mjx.step)`` of the task's model, ``n_substeps`` physics steps
   per control step, inside a ``lax.scan`` of ``--scan-steps`` control steps;
2. the wrapped task: the full training stack (``wrap_for_training``: divergence
   guard, episode, auto-reset, vmap) with random actions, the same scan
   (``task_step_rate``: the bare task's ``vmap(step)``, no wrappers; ``model_summary``:
   degrees of freedom, contact pairs, contacts, constraint rows, substeps, solver);
3. PPO: seconds per jitted training iteration at each ``--ppo-envs`` count, reported
   as env steps/s, and the wall time from building the trainer to the end of the
   first training iteration (compilation included).

``--compare-assets DIR`` times, instead of 1. and 2., the bare ``mjx.step`` of the task's scene
and of the same scene compiled from ``DIR/<task>.xml`` (e.g. an earlier revision's
``tasks/assets``: same joints and actuators, other geoms or contact pairs), in turn
(``round_robin_samples``, ``--repeats`` rounds; the ratio is the median of the rounds' ratios), from
the same reset states:

    git worktree add /tmp/before HEAD
    python benchmarks/hand_throughput.py --task hand_block --num-envs 1024 --scan-steps 5 --ppo-envs "" \
        --compare-assets /tmp/before/tasks/assets

``--task-set NAME=VALUE`` and ``--agent-set NAME=VALUE`` (repeatable) override fields of
the task's and PPO's configs as the experiments' command line does, e.g. PPO on
``prosthetic_grasp``'s depth image and proprioception, as ``grasp_algos`` trains it:

    python benchmarks/hand_throughput.py --task prosthetic_grasp --task-set observation=state_depth \
        --agent-set policy_obs_key=proprio --agent-set value_obs_key=proprio --agent-set image_obs_key=depth
"""

import argparse
import json
import statistics
import time
from pathlib import Path

import jax
import mujoco
from mujoco import mjx

from mjx_dex import tasks
from mjx_dex.config import apply_overrides
from mjx_dex.agents.ppo import PPO, PPOConfig
from mjx_dex.experiments.comparison import agent_variant
from mjx_dex.wrappers import wrap_for_training


def time_call(fn, *args, repeats: int) -> float:
    """Median wall seconds of ``fn(*args)`` after one warm-up call."""
    jax.block_until_ready(fn(*args))
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def bare_physics_program(task, num_envs: int, scan_steps: int, mj_model: mujoco.MjModel | None = None):
    """(fn, args, env steps per call) of a jitted ``lax.scan`` of ``scan_steps`` control steps, each
    ``n_substeps`` of ``vmap(mjx.step)``, on the task's model or on ``mj_model`` (a variant with the
    same joints and actuators, ``scene_variant``), from the task's reset states (their qpos, qvel,
    ctrl, act and mocap poses in fresh ``mjx.make_data``)."""
    mjx_model = task.mjx_model if mj_model is None else mjx.put_model(mj_model, impl="jax")
    reset = jax.jit(jax.vmap(task.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs)).pipeline_state
    fresh = task.make_data() if mj_model is None else mjx.make_data(mjx_model)
    # vmapped, not broadcast: under impl="warp" the contact buffer is one for the whole batch
    data = jax.jit(jax.vmap(lambda r: fresh.replace(qpos=r.qpos, qvel=r.qvel, ctrl=r.ctrl, act=r.act,
                                                    mocap_pos=r.mocap_pos, mocap_quat=r.mocap_quat)))(reset)  # fmt: skip
    n_substeps = task.config.n_substeps

    @jax.jit
    def run(data):
        def control_step(data, _):
            data = jax.lax.fori_loop(0, n_substeps, lambda _, d: jax.vmap(mjx.step, in_axes=(None, 0))(mjx_model, d), data)
            return data, None

        return jax.lax.scan(control_step, data, None, length=scan_steps)[0]

    return run, (data,), num_envs * scan_steps


def bare_physics_rate(task, num_envs: int, scan_steps: int, repeats: int) -> float:
    run, args, env_steps = bare_physics_program(task, num_envs, scan_steps)
    return env_steps / time_call(run, *args, repeats=repeats)


def scene_variant(task, assets_dir) -> mujoco.MjModel:
    """The task's scene compiled from ``assets_dir/<task name>.xml`` with the task's timestep and
    jacobian (which the tasks set from their configs)."""
    mj_model = mujoco.MjModel.from_xml_path(str(Path(assets_dir) / f"{task.name}.xml"))
    mj_model.opt.timestep = task.mj_model.opt.timestep
    mj_model.opt.jacobian = task.mj_model.opt.jacobian
    for size in ("nq", "nv", "nu", "nmocap"):
        if getattr(mj_model, size) != getattr(task.mj_model, size):
            raise ValueError(f"{assets_dir}/{task.name}.xml: {size} {getattr(mj_model, size)} is not the task's {getattr(task.mj_model, size)}")
    return mj_model


def random_action_rate(reset, step, action_size: int, num_envs: int, scan_steps: int, repeats: int) -> float:
    """Env steps/s of batched ``step`` (on states from batched ``reset``) with uniform random actions, inside a ``lax.scan``."""
    state = jax.jit(reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))

    @jax.jit
    def run(state, rng):
        def control_step(carry, _):
            state, rng = carry
            rng, action_rng = jax.random.split(rng)
            action = jax.random.uniform(action_rng, (num_envs, action_size), minval=-1.0, maxval=1.0)
            return (step(state, action), rng), None

        return jax.lax.scan(control_step, (state, rng), None, length=scan_steps)[0]

    return num_envs * scan_steps / time_call(run, state, jax.random.PRNGKey(1), repeats=repeats)


def wrapped_task_rate(task, num_envs: int, scan_steps: int, repeats: int) -> float:
    """Env steps/s of the full training stack (``wrap_for_training``) with random actions."""
    env = wrap_for_training(task, task.config.episode_length)
    return random_action_rate(env.reset, env.step, env.action_size, num_envs, scan_steps, repeats)


def task_step_rate(task, num_envs: int, scan_steps: int, repeats: int) -> float:
    """Env steps/s of the bare task, ``vmap(task.step)`` with random actions (no wrappers), inside a ``lax.scan``."""
    return random_action_rate(jax.vmap(task.reset), jax.vmap(task.step), task.action_size, num_envs, scan_steps, repeats)


def round_robin_samples(programs: dict, rounds: int) -> dict[str, list[float]]:
    """Env steps/s of each of ``programs`` (name -> (fn, args, env steps per call)) in each of
    ``rounds`` rounds, timed in turn after one warm-up call each, so that a shared machine's load
    drifts hit every program alike (used for docs/performance.md's CPU tables, issue 21)."""
    for fn, args, _ in programs.values():
        jax.block_until_ready(fn(*args))
    samples = {name: [] for name in programs}
    for _ in range(rounds):
        for name, (fn, args, env_steps) in programs.items():
            start = time.perf_counter()
            jax.block_until_ready(fn(*args))
            samples[name].append(env_steps / (time.perf_counter() - start))
    return samples


def round_robin_rates(programs: dict, rounds: int) -> dict[str, float]:
    """Median env steps/s of each of ``programs`` over ``round_robin_samples``."""
    return {name: statistics.median(rates) for name, rates in round_robin_samples(programs, rounds).items()}


def model_summary(task, mj_model: mujoco.MjModel | None = None) -> dict:
    """What a physics step's cost scales with: degrees of freedom, contact pairs, the contacts and
    constraint rows MJX allocates, substeps per control step and the solver settings (of the
    task's model or of ``mj_model``, a ``scene_variant``)."""
    mj_model = task.mj_model if mj_model is None else mj_model
    data = mjx.make_data(mjx.put_model(mj_model, impl="jax"))
    return {
        "nq": mj_model.nq, "nv": mj_model.nv, "ngeom": mj_model.ngeom, "npair": mj_model.npair,
        "ncon": int(data._impl.ncon), "nefc": int(data._impl.nefc), "n_substeps": task.config.n_substeps,
        "timestep_s": float(mj_model.opt.timestep), "iterations": int(mj_model.opt.iterations),
        "ls_iterations": int(mj_model.opt.ls_iterations), "cone": mujoco.mjtCone(mj_model.opt.cone).name,
    }  # fmt: skip


def ppo_rate(task, num_envs: int, unroll_length: int, iterations: int, agent_name: str = "ppo", agent_overrides=None) -> dict:
    config = PPOConfig(num_envs=num_envs, unroll_length=unroll_length, num_minibatches=8, num_epochs=4)
    config = apply_overrides(config, agent_overrides or {})
    config = agent_variant(config, agent_name, (1.0, 0.05, 0.1))
    start = time.perf_counter()
    agent = PPO(config, task, task.config.episode_length)
    state = jax.jit(agent.init)(jax.random.PRNGKey(0))
    iteration = jax.jit(agent.iteration)
    state, metrics = iteration(state)
    jax.block_until_ready(metrics)
    seconds_to_first_iteration = time.perf_counter() - start
    state, metrics = iteration(state)  # a state returned by iteration, as in steady state
    jax.block_until_ready(metrics)
    start = time.perf_counter()
    for _ in range(iterations):
        state, metrics = iteration(state)
    jax.block_until_ready(metrics)
    seconds_per_iteration = (time.perf_counter() - start) / iterations
    return {
        "agent": agent_name,
        "num_envs": num_envs,
        "unroll_length": unroll_length,
        "env_steps_per_second": config.env_steps_per_iteration / seconds_per_iteration,
        "seconds_per_iteration": seconds_per_iteration,
        "seconds_to_first_iteration": seconds_to_first_iteration,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="hand_block")
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--scan-steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ppo-envs", default="4096,8192", help="comma-separated; empty to skip PPO")
    parser.add_argument("--unroll-length", type=int, default=16)
    parser.add_argument("--ppo-iterations", type=int, default=5)
    parser.add_argument("--jacobian", default=None, choices=["sparse", "dense"], help="hand tasks: override the jacobian")
    parser.add_argument("--agents", default="ppo", help="comma-separated agent variants to train (ppo, single_composite, multi_critic)")
    parser.add_argument("--skip-env", action="store_true", help="skip the env-step measurements")
    parser.add_argument("--compare-assets", default=None, metavar="DIR",
                        help="instead of the env-step measurements, time bare mjx.step of this scene and of DIR/<task>.xml in turn")  # fmt: skip
    parser.add_argument("--task-set", action="append", default=[], metavar="NAME=VALUE", help="override a task config field")
    parser.add_argument("--agent-set", action="append", default=[], metavar="NAME=VALUE", help="override a PPOConfig field")
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    args = parser.parse_args()

    task_overrides = dict(item.split("=", 1) for item in args.task_set)
    if args.jacobian:
        task_overrides["jacobian"] = args.jacobian
    agent_overrides = dict(item.split("=", 1) for item in args.agent_set)
    task = tasks.make(args.task, apply_overrides(tasks.default_config(args.task), task_overrides))
    jacobian = mujoco.mjtJacobian(task.mj_model.opt.jacobian).name.removeprefix("mjJAC_").lower()
    results = {"device": str(jax.devices()[0].device_kind), "jax": jax.__version__, "task": args.task, "jacobian": jacobian,
               "task_overrides": task_overrides, "agent_overrides": agent_overrides}  # fmt: skip
    lines = [
        f"device: {results['device']}, jax {results['jax']}, task {args.task}, jacobian {jacobian}",
        "| measure | envs | env steps/s |",
        "| --- | --- | --- |",
    ]
    if args.compare_assets:
        variant = scene_variant(task, args.compare_assets)
        programs = {"this": bare_physics_program(task, args.num_envs, args.scan_steps),
                    "compare": bare_physics_program(task, args.num_envs, args.scan_steps, variant)}  # fmt: skip
        samples = round_robin_samples(programs, args.repeats)
        rates = {name: statistics.median(values) for name, values in samples.items()}
        ratios = sorted(this / other for this, other in zip(samples["this"], samples["compare"]))  # round by round
        results.update(compare_assets=args.compare_assets, num_envs_env_step=args.num_envs,
                       bare_mjx_step_env_steps_per_second=rates["this"], model=model_summary(task),
                       compare_bare_mjx_step_env_steps_per_second=rates["compare"], compare_model=model_summary(task, variant),
                       ratio_median=statistics.median(ratios), ratio_range=[ratios[0], ratios[-1]], samples=samples)  # fmt: skip
        print(json.dumps(results, indent=2), flush=True)
        lines.append(f"| bare mjx.step ({task.config.n_substeps} substeps), {args.compare_assets} | {args.num_envs} | {rates['compare']:.0f} |")
        lines.append(f"| bare mjx.step ({task.config.n_substeps} substeps), this scene | {args.num_envs} | {rates['this']:.0f} |")
        lines.append(f"this / compare, round by round: median {statistics.median(ratios):.3f}, range {ratios[0]:.3f}-{ratios[-1]:.3f}")
    elif not args.skip_env:
        bare = bare_physics_rate(task, args.num_envs, args.scan_steps, args.repeats)
        wrapped = wrapped_task_rate(task, args.num_envs, args.scan_steps, args.repeats)
        results.update(bare_mjx_step_env_steps_per_second=bare, wrapped_task_env_steps_per_second=wrapped)
        results.update(wrapper_overhead=bare / wrapped - 1.0, num_envs_env_step=args.num_envs)
        print(json.dumps(results, indent=2), flush=True)
        lines.append(f"| bare mjx.step ({task.config.n_substeps} substeps) | {args.num_envs} | {bare:.0f} |")
        lines.append(f"| wrapped task (training stack) | {args.num_envs} | {wrapped:.0f} |")
    results["ppo"] = []
    for agent in args.agents.split(","):
        for num_envs in [int(n) for n in args.ppo_envs.split(",") if n]:
            row = ppo_rate(task, num_envs, args.unroll_length, args.ppo_iterations, agent, agent_overrides)
            results["ppo"].append(row)
            print(json.dumps(row), flush=True)
            lines.append(
                f"| {agent} training (unroll {row['unroll_length']}; first iteration after "
                f"{row['seconds_to_first_iteration']:.1f} s) | {num_envs} | {row['env_steps_per_second']:.0f} |"
            )
    print("\n".join(lines))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
