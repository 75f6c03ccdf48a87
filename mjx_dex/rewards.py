"""Reusable reward terms; each cites the equation it implements."""

import jax
import jax.numpy as jnp


def goal_reward(goal_reached: jax.Array, goal_distance: jax.Array, success_bonus: float) -> jax.Array:
    """tams2018inhand eq. (1): +bonus when the goal is reached, else the distance term.

    Our reading of the sign: eq. (1) writes r_ext = ||q_curr (-) q_target||^2, which
    would pay the agent for moving away from the goal; since r_ext "specifies the
    task goal" and reaching it pays +2, the distance enters negatively:
    r_ext = +bonus if reached else -goal_distance.
    """
    return jnp.where(goal_reached, success_bonus, -goal_distance)


def posture_reward(joint_positions_rad: jax.Array, reference_rad: jax.Array) -> jax.Array:
    """tams2018inhand eq. (2): r_hand = -||A - A_center^precision||_2^2.

    Our reading: A is the hand configuration (here the actuated joint angles) and
    A_center the precision-grasp reference posture; the seed calls r_hand a
    similarity, so the squared distance enters negatively (0 at the reference).
    """
    return -jnp.sum(jnp.square(joint_positions_rad - reference_rad), axis=-1)
