"""Rotations in JAX (float32): Euler z-y-x <-> matrices, quaternions (w, x, y, z)."""

from __future__ import annotations

import jax.numpy as jnp


def euler_zyx_to_mat(euler: jnp.ndarray) -> jnp.ndarray:
    """Intrinsic z-y-x Euler angles (yaw, pitch, roll) (..., 3) rad -> rotation (..., 3, 3).

    R = Rz(yaw) @ Ry(pitch) @ Rx(roll): the gripper's hinge order.
    """
    y, p, r = euler[..., 0], euler[..., 1], euler[..., 2]
    cy, sy, cp, sp, cr, sr = jnp.cos(y), jnp.sin(y), jnp.cos(p), jnp.sin(p), jnp.cos(r), jnp.sin(r)
    row0 = jnp.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1)
    row1 = jnp.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1)
    row2 = jnp.stack([-sp, cp * sr, cp * cr], -1)
    return jnp.stack([row0, row1, row2], -2)


def approach_axis(euler: jnp.ndarray) -> jnp.ndarray:
    """The gripper's approach direction in the world (its local -z), (..., 3)."""
    return -euler_zyx_to_mat(euler)[..., :, 2]


def quat_to_mat(q: jnp.ndarray) -> jnp.ndarray:
    """Unit quaternion (..., 4) wxyz -> rotation matrix (..., 3, 3)."""
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack([
        jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_angle(q1: jnp.ndarray, q2: jnp.ndarray) -> jnp.ndarray:
    """Angle (rad) of the rotation taking q1 to q2, (...,), in [0, pi]."""
    q1 = q1 / jnp.linalg.norm(q1, axis=-1, keepdims=True)
    q2 = q2 / jnp.linalg.norm(q2, axis=-1, keepdims=True)
    dot = jnp.clip(jnp.abs(jnp.sum(q1 * q2, axis=-1)), 0.0, 1.0)
    return 2.0 * jnp.arccos(dot)


def mat_to_euler_zyx(rot: jnp.ndarray) -> jnp.ndarray:
    """Rotation (..., 3, 3) -> intrinsic z-y-x Euler angles (yaw, pitch, roll) (..., 3) rad.

    Inverse of `euler_zyx_to_mat` for pitch in (-pi/2, pi/2); at pitch = +-pi/2 (gimbal lock)
    roll is set to 0 and yaw carries the whole rotation about the vertical.
    """
    sp = jnp.clip(-rot[..., 2, 0], -1.0, 1.0)
    pitch = jnp.arcsin(sp)
    locked = jnp.abs(sp) > 1.0 - 1e-6
    yaw = jnp.where(locked, jnp.arctan2(-rot[..., 0, 1], rot[..., 1, 1]), jnp.arctan2(rot[..., 1, 0], rot[..., 0, 0]))
    roll = jnp.where(locked, 0.0, jnp.arctan2(rot[..., 2, 1], rot[..., 2, 2]))
    return jnp.stack([yaw, pitch, roll], -1)


def look_rotation(approach: jnp.ndarray, opening: jnp.ndarray) -> jnp.ndarray:
    """Gripper rotation whose approach axis (local -z) is `approach` and whose fingers open
    along `opening` (local y), made orthogonal to the approach. Inputs (..., 3). -> (..., 3, 3)."""
    z = -approach / jnp.linalg.norm(approach, axis=-1, keepdims=True)
    y = opening - jnp.sum(opening * z, axis=-1, keepdims=True) * z
    y = y / jnp.linalg.norm(y, axis=-1, keepdims=True)
    x = jnp.cross(y, z)
    return jnp.stack([x, y, z], -1)


def mat_to_quat(r: jnp.ndarray) -> jnp.ndarray:
    """Rotation (3, 3) -> quaternion (4,) wxyz (Shepperd's method, branch-free via argmax)."""
    t = jnp.trace(r)
    cands = jnp.stack([
        jnp.array([1.0 + t, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]),
        jnp.array([r[2, 1] - r[1, 2], 1.0 + r[0, 0] - r[1, 1] - r[2, 2], r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]]),
        jnp.array([r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], 1.0 - r[0, 0] + r[1, 1] - r[2, 2], r[1, 2] + r[2, 1]]),
        jnp.array([r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], 1.0 - r[0, 0] - r[1, 1] + r[2, 2]]),
    ])
    q = cands[jnp.argmax(jnp.array([t, r[0, 0], r[1, 1], r[2, 2]]))]
    q = q / jnp.linalg.norm(q)
    return q * jnp.sign(q[0] + 1e-12)
