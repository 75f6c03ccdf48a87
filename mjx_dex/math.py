"""Quaternion and rotation maths in MuJoCo's convention: q = (w, x, y, z), unit norm.

All functions are pure jnp code, safe under jit/vmap/grad, and act on the last axis.
"""

import jax
import jax.numpy as jnp


def quat_normalize(q: jax.Array) -> jax.Array:
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def quat_conjugate(q: jax.Array) -> jax.Array:
    """Inverse of a unit quaternion."""
    return q * jnp.array([1.0, -1.0, -1.0, -1.0])


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product a * b: the rotation b followed by a."""
    aw, ax, ay, az = jnp.moveaxis(a, -1, 0)
    bw, bx, by, bz = jnp.moveaxis(b, -1, 0)
    return jnp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """Rotates the 3-vector v by the unit quaternion q."""
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * jnp.cross(xyz, v)
    return v + w * t + jnp.cross(xyz, t)


def quat_from_axis_angle(axis: jax.Array, angle_rad: jax.Array) -> jax.Array:
    axis = axis / jnp.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * jnp.asarray(angle_rad)[..., None]
    return jnp.concatenate([jnp.cos(half), jnp.sin(half) * axis], axis=-1)


def quat_to_matrix(q: jax.Array) -> jax.Array:
    """Rotation matrix (..., 3, 3) of a unit quaternion."""
    w, x, y, z = jnp.moveaxis(q, -1, 0)
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_from_matrix(matrix: jax.Array) -> jax.Array:
    """Unit quaternion (w >= 0) of a rotation matrix (..., 3, 3) (Shepperd's method:
    the branch with the largest of 1 + trace, 1 + 2 m_ii - trace, for stability)."""
    m = matrix
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = jnp.stack(
        [
            jnp.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            jnp.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - trace, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            jnp.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - trace, m[..., 1, 2] + m[..., 2, 1]], -1),
            jnp.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 + 2 * m[..., 2, 2] - trace], -1),
        ],
        axis=-2,
    )  # row k has 4 q_k q (up to the common factor); choose the row with the largest q_k
    diagonal = jnp.stack([1 + trace, 1 + 2 * m[..., 0, 0] - trace, 1 + 2 * m[..., 1, 1] - trace, 1 + 2 * m[..., 2, 2] - trace], -1)
    best = jnp.argmax(diagonal, axis=-1)
    q = jnp.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = quat_normalize(q)
    return jnp.where(q[..., :1] < 0, -q, q)


def relative_rotation(q_from: jax.Array, q_to: jax.Array) -> jax.Array:
    """The rotation r with q_to = q_from * r, i.e. r = q_from^-1 q_to (body frame of q_from)."""
    return quat_mul(quat_conjugate(q_from), q_to)


def rotation_angle_rad(q: jax.Array) -> jax.Array:
    """Angle in [0, pi] of the rotation q, stable near 0 and pi (atan2 form)."""
    return 2.0 * jnp.arctan2(jnp.linalg.norm(q[..., 1:], axis=-1), jnp.abs(q[..., 0]))


def orientation_error_rad(q_current: jax.Array, q_goal: jax.Array) -> jax.Array:
    """Geodesic distance in [0, pi] between two orientations."""
    return rotation_angle_rad(relative_rotation(q_current, q_goal))


def quaternion_distance_squared(q_current: jax.Array, q_goal: jax.Array) -> jax.Array:
    """||q_current (-) q_goal||^2 = min(||q_c - q_g||^2, ||q_c + q_g||^2) = 2 - 2 |<q_c, q_g>|.

    The sign-aligned Euclidean quaternion difference (q and -q are the same rotation);
    in [0, 2], 0 when aligned, 2 when half a turn apart.
    """
    return 2.0 - 2.0 * jnp.abs(jnp.sum(q_current * q_goal, axis=-1))


def random_quat(rng: jax.Array, shape: tuple[int, ...] = ()) -> jax.Array:
    """Uniformly distributed unit quaternion (Shoemake's method)."""
    u1, u2, u3 = jax.random.uniform(rng, (3, *shape))
    a, b = jnp.sqrt(1.0 - u1), jnp.sqrt(u1)
    two_pi = 2.0 * jnp.pi
    return jnp.stack(
        [b * jnp.cos(two_pi * u3), a * jnp.sin(two_pi * u2), a * jnp.cos(two_pi * u2), b * jnp.sin(two_pi * u3)],
        axis=-1,
    )


def cube_rotation_quats() -> jax.Array:
    """The 24 proper rotations of a cube (axis-aligned orientations), shape (24, 4)."""
    identity = jnp.array([1.0, 0.0, 0.0, 0.0])
    half = jnp.sqrt(0.5)
    quarter_x = jnp.array([half, half, 0.0, 0.0])
    quarter_y = jnp.array([half, 0.0, half, 0.0])
    quarter_z = jnp.array([half, 0.0, 0.0, half])
    # Six ways to choose which face points up, then four turns about that face's normal.
    up_faces = [
        identity,
        quarter_x,
        quat_mul(quarter_x, quarter_x),
        quat_mul(quarter_x, quat_mul(quarter_x, quarter_x)),
        quarter_y,
        quat_mul(quarter_y, quat_mul(quarter_y, quarter_y)),
    ]
    turns = [identity, quarter_z, quat_mul(quarter_z, quarter_z), quat_mul(quarter_z, quat_mul(quarter_z, quarter_z))]
    return jnp.stack([quat_mul(turn, face) for face in up_faces for turn in turns])


def exponential_moving_average(previous: jax.Array, value: jax.Array, eta: float) -> jax.Array:
    """ahn2025kinesthetic's action filter: a~_t = eta a_t + (1 - eta) a~_{t-1}."""
    return eta * value + (1.0 - eta) * previous


def canonical_quat(q: jax.Array) -> jax.Array:
    """The unit quaternion of q's rotation with w >= 0."""
    q = quat_normalize(q)
    return jnp.where(q[0] < 0.0, -q, q)


def quat_to_rotation_vector(q: jax.Array) -> jax.Array:
    """Axis x angle (angle in [0, pi]) of the unit quaternion q."""
    q = jnp.where(q[0] < 0.0, -q, q)
    sine = jnp.linalg.norm(q[1:])
    return q[1:] * (2.0 * jnp.arctan2(sine, q[0]) / jnp.maximum(sine, 1e-9))


def clip_norm(vector: jax.Array, max_norm: float) -> jax.Array:
    """``vector`` scaled down to at most ``max_norm`` in Euclidean norm."""
    norm = jnp.linalg.norm(vector)
    return vector * jnp.minimum(1.0, max_norm / jnp.maximum(norm, 1e-12))


def scale_to_unit_box(vector: jax.Array) -> jax.Array:
    """``vector`` shrunk (direction kept) so that no component exceeds 1 in magnitude."""
    return vector / jnp.maximum(1.0, jnp.max(jnp.abs(vector)))


def quat_from_rotation_vector(rotation_vector: jax.Array) -> jax.Array:
    """The unit quaternion turning by |v| rad about v / |v| (identity for v = 0)."""
    angle = jnp.linalg.norm(rotation_vector)
    axis = rotation_vector / jnp.maximum(angle, 1e-12)
    return jnp.concatenate([jnp.cos(angle / 2.0)[None], jnp.sin(angle / 2.0) * axis])


def solve_positive_definite(matrix: jax.Array, vector: jax.Array) -> jax.Array:
    """matrix^-1 vector for a small symmetric positive definite matrix: Cholesky factorisation
    and two triangular solves, unrolled into plain arithmetic (no LAPACK call)."""
    n = matrix.shape[0]
    lower = [[None] * n for _ in range(n)]
    for j in range(n):
        diagonal = jnp.sqrt(matrix[j, j] - sum(lower[j][k] ** 2 for k in range(j)))
        lower[j][j] = diagonal
        for i in range(j + 1, n):
            lower[i][j] = (matrix[i, j] - sum(lower[i][k] * lower[j][k] for k in range(j))) / diagonal
    forward = []
    for i in range(n):
        forward.append((vector[i] - sum(lower[i][k] * forward[k] for k in range(i))) / lower[i][i])
    solution = [None] * n
    for i in reversed(range(n)):
        solution[i] = (forward[i] - sum(lower[k][i] * solution[k] for k in range(i + 1, n))) / lower[i][i]
    return jnp.stack(solution)
