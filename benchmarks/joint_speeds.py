"""The fastest joint of each task under uniform random actions: what ``MAX_ABS_QVEL`` must exceed.

    python benchmarks/joint_speeds.py                        # every task, 64 envs, 150 control steps
    python benchmarks/joint_speeds.py --tasks hand_block --num-envs 256 --steps 300

Each task's default config, ``--num-envs`` environments from ``reset``, ``--steps`` control
steps of actions uniform in [-1, 1], with no reset at episode ends (a dropped object keeps
falling: the figure includes free fall). Prints max |qvel| over envs, steps and joints,
its 99th percentile over steps, and the bound ``mjx_dex.wrappers.DivergenceGuard`` uses.
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from mjx_dex import tasks, wrappers


def max_speeds(task_name: str, num_envs: int, steps: int, seed: int = 0) -> tuple[float, float]:
    """(max, 99th percentile over steps) of the per-step max |qvel|, rad/s or m/s."""
    task = tasks.make(task_name)

    def step(state, key):
        action = jax.random.uniform(key, (num_envs, task.action_size), minval=-1.0, maxval=1.0)
        state = jax.vmap(task.step)(state, action)
        return state, jnp.max(jnp.abs(state.pipeline_state.qvel))

    @jax.jit
    def run(key):
        reset_key, step_key = jax.random.split(key)
        state = jax.vmap(task.reset)(jax.random.split(reset_key, num_envs))
        return jax.lax.scan(step, state, jax.random.split(step_key, steps))[1]

    per_step = np.asarray(run(jax.random.PRNGKey(seed)))
    return float(per_step.max()), float(np.percentile(per_step, 99))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(tasks.list_tasks()))
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=150)
    args = parser.parse_args(argv)
    print(f"| task | max abs qvel | p99 over steps |  (bound: {wrappers.MAX_ABS_QVEL:g})")
    for name in args.tasks.split(","):
        peak, p99 = max_speeds(name, args.num_envs, args.steps)
        print(f"| {name} | {peak:.1f} | {p99:.1f} |", flush=True)


if __name__ == "__main__":
    main()
