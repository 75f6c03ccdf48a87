"""The scripted expert of ``needle_lift`` under the ``needle`` experiment's conditions: approach, grasp, lift and success rates.

    python benchmarks/needle_expert.py --num-envs 4096 --noise 0,0.1,0.3 --out expert.json

Before any learning run, the task as the experiment configures it (its reset noise, hold
counts and episode length: ``experiments.configs.needle().lift_task``) must be solvable:
this runs ``expert_action`` in every one of ``--num-envs`` environments for one episode
(the bare task, ``lax.scan`` of ``episode_length`` steps), once per action-noise level
(``expert_noise``, N(0, s^2) on each action before clipping), and counts per environment
what its episode reached by its end (the first step with ``done``, else the last): the
"ever reached" flags ``approach``, ``grasp`` and ``lift``, and the terminations
``success`` and ``failure``, with the step of the first success. Rates are fractions of
the environments; the ``--out`` JSON records the device, the versions, the command and the
task settings beside the rows.
"""

import argparse
import dataclasses
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

RATES = ("approach", "grasp", "lift", "success", "failure")


def expert_episode_rates(task, num_envs: int, seed: int = 0) -> dict:
    """One episode of the scripted expert in ``num_envs`` environments of ``task``: the rates of ``RATES``."""
    length = task.config.episode_length

    def episode(keys):
        state = jax.vmap(task.reset)(keys)
        zeros = jnp.zeros(num_envs)
        carry = (state, jnp.zeros(num_envs, bool), {k: zeros for k in RATES}, jnp.full(num_envs, float(length)))

        def step(carry, t):
            state, ended, final, success_step = carry
            action_keys = jax.vmap(lambda k: jax.random.fold_in(k, t))(keys)
            state = jax.vmap(task.step)(state, jax.vmap(task.expert_action)(state, action_keys))
            current = {k: state.metrics[k] for k in RATES}
            final = {k: jnp.where(ended, final[k], current[k]) for k in RATES}
            success_step = jnp.where(~ended & (current["success"] > 0), t + 1.0, success_step)
            ended = ended | (state.done > 0)
            return (state, ended, final, success_step), None

        (_, ended, final, success_step), _ = jax.lax.scan(step, carry, jnp.arange(length))
        return final, ended, success_step

    keys = jax.random.split(jax.random.PRNGKey(seed), num_envs)
    final, ended, success_step = jax.device_get(jax.jit(episode)(keys))
    succeeded = final["success"] > 0
    return {
        **{k: float(np.mean(final[k] > 0)) for k in RATES},
        "ended": float(np.mean(ended)),
        "median_success_step": float(np.median(success_step[succeeded])) if succeeded.any() else None,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--noise", default="0,0.1,0.3", help="comma-separated expert_noise levels")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="")
    args = parser.parse_args(argv)
    import mujoco

    from mjx_dex import tasks
    from mjx_dex.experiments import configs

    base = configs.needle().lift_task
    rows = []
    for noise in (float(n) for n in args.noise.split(",") if n):
        config = dataclasses.replace(base, expert_noise=noise)
        begin = time.perf_counter()
        rates = expert_episode_rates(tasks.make("needle_lift", config=config), args.num_envs, args.seed)
        rows.append({"expert_noise": noise, "num_envs": args.num_envs, **rates, "seconds": time.perf_counter() - begin})
        print(json.dumps(rows[-1]), flush=True)
    result = {
        "device": jax.devices()[0].device_kind, "jax": jax.__version__, "mujoco": mujoco.__version__,
        "command": " ".join(["python benchmarks/needle_expert.py", *(argv if argv is not None else sys.argv[1:])]),
        "task": {k: getattr(base, k) for k in ("episode_length", "needle_position_noise_m", "needle_yaw_noise_rad",
                                                "lift_hold_steps", "success_hold_steps", "reward_set")},
        "rows": rows,
    }  # fmt: skip
    print(f"\n| expert_noise | envs | {' | '.join(RATES)} | median success step |")
    print("| ---: | ---: |" + " ---: |" * (len(RATES) + 1))
    for r in rows:
        print(f"| {r['expert_noise']} | {r['num_envs']} | " + " | ".join(f"{r[k]:.3f}" for k in RATES) + f" | {r['median_success_step']} |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
