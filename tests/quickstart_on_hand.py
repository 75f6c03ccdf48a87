"""The quickstart experiment on ``hand_block`` (its task until 2026-12-24), for the tests of the
runner, resume and evaluation: their assertions use the hand's fields (``variant``, object
mass, orientation error), and these overrides keep the programs those tests have always
compiled (``rotate_z``, posture weight 1.0, the PPO smoke agent)."""

OVERRIDES = {"task_name": "hand_block", "task.hand_weight": "1.0"}
"""For ``resolve_config("quickstart", {**OVERRIDES, ...})``."""

ARGS = ["--task_name", "hand_block", "--task.hand_weight", "1.0"]
"""The same on the command line of ``python -m experiments.run quickstart``."""
