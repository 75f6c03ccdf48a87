"""PPO reproduces the numbers recorded before the agent refactor (issue 13).

``data/ppo_reference.json`` holds, for plain PPO, the multi-critic with curiosity and
the PCA encoder, and the single composite critic with curiosity, a 3-iteration run on
PointReach: every training metric of every iteration, the evaluation afterwards and
every parameter. It was recorded at commit d2b9251 (before the split of
``mjx_dex/agents/ppo.py``); the refactored code reproduced it bit for bit on the
developer's CPU. Re-recorded for issue 20 (2026-12-21): the multi-critic run changed
by design (one value network per head, each head's advantage standardised before the
beta combination); plain PPO reproduced the old numbers within the tolerance, and the
single composite critic differed only in float rounding (at most 2e-7 absolute, in
the near-zero ``curiosity/r_unc_mean``) once the losses took transition weights. The comparison allows 1e-5 relative error, for other CPUs' float
rounding; a change in what is computed (another key split, another op order in a
loss) moves these numbers far more. Since issue 42 made the linear eq. (5) combination the
default, the multi-critic run's config names ``normalize_head_advantages=True``, the setting it
was recorded with. Re-record after a deliberate change with
``python tests/test_ppo_reference.py``.
"""

import json
import os

import jax
import numpy as np
import pytest

from mjx_dex.agents import acting
from mjx_dex.agents.ppo import PPO, PPOConfig, train
from toy_tasks import PointReach

PATH = os.path.join(os.path.dirname(__file__), "data", "ppo_reference.json")
EPISODE_LENGTH = 10
REFERENCE = json.load(open(PATH))
ADDED_SINCE_RECORDED = {"metrics": {"train/skipped_updates": 0.0, "train/nonfinite_curiosity": 0.0}}
"""Metrics added after the reference was recorded, with the value they must have in it."""
ZERO_BY_CONSTRUCTION = {"curiosity/r_unc_mean": 1e-6}
"""Absolute tolerances of metrics that are zero up to float rounding: the mean of r_unc after its
standardisation (std 0.13-0.28 in the reference) is rounding noise of a few 1e-7, which differs
by CPU instruction set (1.6e-7 recorded, -2.5e-7 on an AVX-512 CPU, where every other number
agrees); 1e-6 is 1e-5 of the stream's scale."""


def _leaves(tree) -> dict:
    return {jax.tree_util.keystr(p): np.asarray(v).ravel() for p, v in jax.tree_util.tree_flatten_with_path(tree)[0]}


def run(config_kwargs: dict):
    config = PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in config_kwargs.items()})
    final, metrics = jax.jit(lambda key: train(config, PointReach(), key, EPISODE_LENGTH))(jax.random.PRNGKey(7))
    evaluation = dict(jax.jit(PPO(config, PointReach(), EPISODE_LENGTH).evaluate)(final, jax.random.PRNGKey(11)))
    evaluation.pop(acting.EPISODE_KEY)  # the recorded episode came after the reference (tests/test_acting.py)
    result = {"metrics": metrics, "evaluation": evaluation, "params": _leaves(final.params)}
    if final.curiosity is not None:
        result["dynamics_params"] = _leaves(final.curiosity.params)
    return result


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_ppo_reproduces_the_recorded_run(name):
    expected, actual = REFERENCE[name], run(REFERENCE[name]["config"])
    assert set(actual) == set(expected) - {"config"}
    for section in ("metrics", "evaluation", "params", "dynamics_params"):
        if section not in expected:
            continue
        added = ADDED_SINCE_RECORDED.get(section, {})
        assert set(actual[section]) - (set(added) - set(expected[section])) == set(expected[section]), section
        for key, value in ((k, v) for k, v in added.items() if k in actual[section]):
            np.testing.assert_array_equal(np.asarray(actual[section][key]), value, err_msg=f"{section} {key}")
        for key, values in expected[section].items():
            np.testing.assert_allclose(np.asarray(actual[section][key]), np.asarray(values, np.float32), rtol=1e-5,
                                       atol=ZERO_BY_CONSTRUCTION.get(key, 1e-7), err_msg=f"{section} {key}")  # fmt: skip


def record() -> None:
    def plain(tree):
        return {k: np.asarray(v).tolist() if np.ndim(v) else float(v) for k, v in sorted(tree.items())}

    out = {}
    for name, entry in REFERENCE.items():
        result = run(entry["config"])
        out[name] = {"config": entry["config"], **{section: plain(values) for section, values in result.items()}}
    with open(PATH, "w") as f:
        json.dump(out, f, sort_keys=True)


if __name__ == "__main__":
    record()
