"""What the needle's contacts cost: bare physics steps/s of ``needle_lift`` on resting and grasping batches.

    python benchmarks/needle_cost.py --num-envs 1024 --out needle_cost.json

On one H100 ``lift_dense`` trained at 164k env steps/s and ``lift_sparse`` at 333k (issue 43):
the dense policy touches the needle, the sparse one leaves it lying. MJX's constraint
solver (``mujoco.mjx._src.solver.solve``) is a ``lax.while_loop`` that stops once the cost
improves by less than ``opt.tolerance`` or after ``opt.iterations``; under ``vmap`` the loop
runs until every environment of the batch has stopped, so one environment whose solve
does not converge early makes the whole batch pay its iterations. This times the bare
physics (``lax.scan`` of control steps, each ``n_substeps`` ``mjx.step`` with the control
held, vmapped) of three batches of the experiment's lift task:

- ``resting``: every environment as ``reset`` leaves it, the needle lying on the table;
- ``pinching``: every environment after ``--pinch-step`` steps of the scripted expert (no
  noise; it holds the needle from step 20-24 of an episode), the jaws closed on the needle
  lying on the table;
- ``held_up``: after ``--held-step`` expert steps, the needle held 9 cm above the table;
- ``one_pinching``: the resting batch with its first environment replaced by a pinching one;
- ``random``: after ``--random-steps`` steps of random actions (N(0, 0.5^2) per component,
  clipped; an untrained policy's exploration), the arm anywhere, on or off the needle;

(the share of each expert batch holding the needle is reported)

under the model's own solver options and under each ``--solver`` variant
(``ITERATIONS:TOLERANCE``), on one compiled program per variant (the batches share its
shapes). Rates are control steps per second over all environments (a task step is one
control step), the best of ``--repeats`` timings after a compiled warm-up.

Beside each rate, the solver iterations (``solver_iterations``): per environment and
physics step, the iteration count the solver's loop reached for that environment
(``solver_niter`` of its context, which ``mjx.Data`` does not keep: read by wrapping
``jax.lax.while_loop`` while the step is traced, so the count is the one of the program
that runs); ``mean``: over environments and steps; ``batch``: over steps of the batch's
maximum, the iterations every environment of the batch is computed for; ``batch_at_cap``:
the share of physics steps whose batch maximum is ``opt.iterations``.
"""

import argparse
import copy
import dataclasses
import json
import sys
import time

import jax
import jax.numpy as jnp

BATCHES = ("resting", "pinching", "held_up", "one_pinching", "random")


def states_after(task, num_envs: int, steps: int, seed: int, act):
    """``num_envs`` task states after ``steps`` steps from reset of ``act(state, key) -> action``
    (one environment, vmapped; each step's key folded from the environment's)."""
    keys = jax.random.split(jax.random.PRNGKey(seed), num_envs)

    def run(keys):
        def step(state, t):
            step_keys = jax.vmap(lambda k: jax.random.fold_in(k, t))(keys)
            return jax.vmap(task.step)(state, jax.vmap(act)(state, step_keys)), None

        return jax.lax.scan(step, jax.vmap(task.reset)(keys), jnp.arange(steps))[0]

    return jax.jit(run)(keys)


def random_action(task):
    """Clipped N(0, 0.5^2) actions: an untrained policy's exploration."""
    return lambda state, key: jnp.clip(0.5 * jax.random.normal(key, (task.action_size,)), -1.0, 1.0)


def physics_program(mjx_model, n_substeps: int, control_steps: int):
    """jit: a batch of ``mjx.Data`` advanced ``control_steps`` control steps, control held."""
    from mujoco import mjx

    def one(data):
        def control_step(data, _):
            return jax.lax.fori_loop(0, n_substeps, lambda _, d: mjx.step(mjx_model, d), data), None

        return jax.lax.scan(control_step, data, None, length=control_steps)[0]

    return jax.jit(jax.vmap(one))


def solver_iterations(mjx_model, n_substeps: int, control_steps: int):
    """jit: (envs, physics steps) solver iteration counts of a batch of ``mjx.Data`` advanced
    ``control_steps`` control steps with the control held (module docstring)."""
    from mujoco import mjx

    def step_counting(data):
        found, original = [], jax.lax.while_loop

        def recording(cond, body, init):
            result = original(cond, body, init)
            if hasattr(result, "solver_niter"):
                found.append(result.solver_niter)
            return result

        jax.lax.while_loop = recording
        try:
            data = mjx.step(mjx_model, data)
        finally:
            jax.lax.while_loop = original
        return data, found[0] if found else jnp.ones((), jnp.int32)  # iterations == 1: the solver runs no loop

    def one(data):
        return jax.lax.scan(lambda d, _: step_counting(d), data, None, length=n_substeps * control_steps)[1]

    return jax.jit(jax.vmap(one))


def best_rate(program, data, num_envs: int, control_steps: int, repeats: int) -> float:
    jax.block_until_ready(program(data))
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        jax.block_until_ready(program(data))
        times.append(time.perf_counter() - begin)
    return num_envs * control_steps / min(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--pinch-step", type=int, default=24, help="expert steps before the pinching batch is taken")
    parser.add_argument("--held-step", type=int, default=100, help="expert steps before the held_up batch is taken")
    parser.add_argument("--random-steps", type=int, default=100, help="random-action steps before the random batch is taken")
    parser.add_argument("--control-steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--solver", default="10:1e-3,10:1e-5,5:1e-8", help="comma-separated ITERATIONS:TOLERANCE variants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="")
    args = parser.parse_args(argv)
    import mujoco
    from mujoco import mjx

    from mjx_dex import tasks
    from mjx_dex.experiments import configs

    began = time.perf_counter()
    config = dataclasses.replace(configs.needle().lift_task, expert_noise=0.0)
    task = tasks.make("needle_lift", config=config)
    resting = jax.vmap(task.reset)(jax.random.split(jax.random.PRNGKey(args.seed), args.num_envs)).pipeline_state
    expert = {name: states_after(task, args.num_envs, steps, args.seed + 1, task.expert_action)
              for name, steps in (("pinching", args.pinch_step), ("held_up", args.held_step))}  # fmt: skip
    holding = {name: float(jnp.mean(state.metrics["now/holding"])) for name, state in expert.items()}
    pinching = expert["pinching"].pipeline_state
    batches = {
        "resting": resting, "pinching": pinching, "held_up": expert["held_up"].pipeline_state,
        "one_pinching": jax.tree.map(lambda r, p: r.at[0].set(p[0]), resting, pinching),
        "random": states_after(task, args.num_envs, args.random_steps, args.seed + 2, random_action(task)).pipeline_state,
    }  # fmt: skip
    own = (int(task.mj_model.opt.iterations), float(task.mj_model.opt.tolerance))
    variants = [own] + [(int(i), float(t)) for i, t in (v.split(":") for v in args.solver.split(",") if v)]
    rows = []
    result = {
        "device": jax.devices()[0].device_kind, "jax": jax.__version__, "mujoco": mujoco.__version__,
        "command": " ".join(["python benchmarks/needle_cost.py", *(argv if argv is not None else sys.argv[1:])]),
        "num_envs": args.num_envs, "pinch_step": args.pinch_step, "held_step": args.held_step,
        "holding_share": holding,
        "n_substeps": config.n_substeps, "rows": rows,
    }  # fmt: skip
    print(f"batches ready: {time.perf_counter() - began:.1f} s", flush=True)
    for iterations, tolerance in variants:
        mj_model = copy.deepcopy(task.mj_model)
        mj_model.opt.iterations, mj_model.opt.tolerance = iterations, tolerance
        mjx_model = mjx.put_model(mj_model, impl="jax")
        program = physics_program(mjx_model, config.n_substeps, args.control_steps)
        counting = solver_iterations(mjx_model, config.n_substeps, args.control_steps)
        row = {"iterations": iterations, "tolerance": tolerance, "model_default": (iterations, tolerance) == own}
        for name, data in batches.items():
            row[name] = best_rate(program, data, args.num_envs, args.control_steps, args.repeats)
            counts = jax.device_get(counting(data))
            row[f"{name}/iterations_mean"] = float(counts.mean())
            row[f"{name}/iterations_batch"] = float(counts.max(axis=0).mean())
            row[f"{name}/batch_at_cap"] = float((counts.max(axis=0) >= iterations).mean())
        rows.append(row)
        print(json.dumps(row), f"({time.perf_counter() - began:.1f} s)", flush=True)
        if args.out:  # after every variant: a call cut by its limit keeps the rows it measured
            with open(args.out, "w") as f:
                json.dump(result, f, indent=2)
    print(f"\n{args.num_envs} envs; holding the needle: {holding['pinching']:.3f} of the pinching batch (expert step "
          f"{args.pinch_step}), {holding['held_up']:.3f} of the held_up batch (step {args.held_step})")
    print("Each cell: control steps/s (solver iterations per physics step: mean over environments / the batch's maximum)")
    print("| iterations | tolerance | " + " | ".join(BATCHES) + " | one_pinching / resting |")
    print("| ---: | ---: |" + " ---: |" * (len(BATCHES) + 1))
    for r in rows:
        cells = [f"{r[b]:,.0f} ({r[f'{b}/iterations_mean']:.2f} / {r[f'{b}/iterations_batch']:.2f})" for b in BATCHES]
        print(f"| {r['iterations']} | {r['tolerance']:g} | " + " | ".join(cells) + f" | {r['one_pinching'] / r['resting']:.2f} |")


if __name__ == "__main__":
    main()
