"""The test suite's XLA:CPU options (tests/conftest.py puts them in ``XLA_FLAGS`` before JAX
starts, so subprocesses of the tests inherit them).

Compiling is most of the suite's time and the suite runs tiny sizes, so its programs are
compiled without LLVM's optimisation (level 0, expensive passes off): on the 2-core CPU
test_ppo + test_ppo_reference went from 47.5 s to 25.6 s cold, and the PPO reference run
still reads its recorded numbers. A developer who wants the optimised programs sets
``--xla_backend_optimization_level`` in ``XLA_FLAGS`` themselves; the suite then leaves
the flags alone."""

TEST_XLA_FLAGS = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"

AS_USERS_COMPILE = {"xla_backend_optimization_level": 3, "xla_llvm_disable_expensive_passes": False}
"""``jax.jit(..., compiler_options=AS_USERS_COMPILE)``: a program compiled as outside the suite,
for a test of an exact property of the optimised program (a rollout's log-probability and the
loss's are the same float only when both are compiled alike; at level 0 they differ by 1e-8)."""
