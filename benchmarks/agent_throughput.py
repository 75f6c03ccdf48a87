"""Training throughput of every agent on one task: env steps/s and gradient steps/s.

    python benchmarks/agent_throughput.py --task prosthetic_grasp --agents ppo,sac,dqn --out agents.json

For each agent, at its default config (or ``--num-envs``), builds the agent through the
registry, compiles ``init`` and ``iteration`` (jit, one seed), runs ``--warmup``
iterations (SAC and DQN: at least until learning has started, so their gradient steps
are timed) and then times ``--iterations`` iterations (median of ``--repeats``
blocks). Gradient steps per iteration: PPO ``num_epochs * num_minibatches``, SAC/DQN
``gradient_steps_per_iteration``. Prints a markdown table and writes JSON.
"""

import argparse
import dataclasses
import json
import math
import statistics
import time

import jax

from mjx_dex import agents, tasks


def gradient_steps_per_iteration(config) -> int:
    if hasattr(config, "gradient_steps_per_iteration"):
        return config.gradient_steps_per_iteration
    return config.num_epochs * config.num_minibatches


def first_iteration(agent_name: str, task, episode_length: int, config):
    """Builds the agent, compiles and runs ``init`` and one ``iteration``: (state, jitted
    iteration, wall seconds from building the agent to the end of that iteration)."""
    start = time.perf_counter()
    agent = agents.make(agent_name, config, task, episode_length)
    state = jax.jit(agent.init)(jax.random.PRNGKey(0))
    iteration = jax.jit(agent.iteration)
    state, metrics = iteration(state)
    jax.block_until_ready(metrics)
    return state, iteration, time.perf_counter() - start


def measure(agent_name: str, task, episode_length: int, config, iterations: int, repeats: int, warmup: int) -> dict:
    """Throughput of ``agent_name`` with ``config`` on ``task`` (see the module docstring)."""
    state, iteration, first_iteration_s = first_iteration(agent_name, task, episode_length, config)
    learning_starts = math.ceil(getattr(config, "min_replay_size", 0) / config.env_steps_per_iteration)
    for _ in range(max(warmup, learning_starts + 1)):
        state, metrics = iteration(state)
    jax.block_until_ready(metrics)
    blocks = []
    for _ in range(repeats):
        begin = time.perf_counter()
        for _ in range(iterations):
            state, metrics = iteration(state)
        jax.block_until_ready(metrics)
        blocks.append((time.perf_counter() - begin) / iterations)
    seconds = statistics.median(blocks)
    return {
        "agent": agent_name,
        "num_envs": config.num_envs,
        "env_steps_per_iteration": config.env_steps_per_iteration,
        "gradient_steps_per_iteration": gradient_steps_per_iteration(config),
        "batch_size": getattr(config, "batch_size", config.env_steps_per_iteration // getattr(config, "num_minibatches", 1)),
        "seconds_per_iteration": seconds,
        "env_steps_per_second": config.env_steps_per_iteration / seconds,
        "gradient_steps_per_second": gradient_steps_per_iteration(config) / seconds,
        "first_iteration_s": first_iteration_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prosthetic_grasp")
    parser.add_argument("--agents", default="ppo,sac,dqn")
    parser.add_argument("--num-envs", type=int, default=0, help="0: each agent's default")
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--out", default="")
    args = parser.parse_args()
    task = tasks.make(args.task)
    rows = []
    for name in args.agents.split(","):
        config = agents.config_class(name)()
        if args.num_envs:
            config = dataclasses.replace(config, num_envs=args.num_envs)
        rows.append(measure(name, task, task.config.episode_length, config, args.iterations, args.repeats, args.warmup))
    device = jax.devices()[0].device_kind
    print(f"{args.task} on {device}, jax {jax.__version__}\n")
    print("| agent | envs | env steps/iteration | gradient steps/iteration | batch | env steps/s | gradient steps/s | first iteration s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['agent']} | {r['num_envs']} | {r['env_steps_per_iteration']} | {r['gradient_steps_per_iteration']} | "
              f"{r['batch_size']} | {r['env_steps_per_second']:,.0f} | {r['gradient_steps_per_second']:,.1f} | "
              f"{r['first_iteration_s']:.1f} |")  # fmt: skip
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"task": args.task, "device": device, "jax": jax.__version__, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
