"""Random actions for data collection (paper Sec. III-F), pure and jit-able.

Actions are sampled on the object as placed (world frame), from surface samples of its
visual mesh; the simulator carries them along while the object settles.

grasp (6,): a surface point p2 whose normal is not facing down into the table (n_z > -0.3),
  an approach direction uniform in the hemisphere above the tangent plane there (a . n < 0:
  the gripper comes from outside the surface) less its grazing rim (> 70 deg from the normal)
  and its rising part (a_z > 0.2), where the gripper would start inside the object or the
  table (invalid episodes), and a uniform finger-opening direction about it;
  returned as (p2, yaw, pitch, roll).
push (5,): a surface point p1 on a side (|n_z| < 0.7) and a displacement whose length is
  |N(0.12, 0.05)| clipped to [0.02, 0.30] m. 70 % of pushes go into the surface at p1 (the
  inward normal turned by up to +-45 deg); 30 % go toward the episode's feature with a Gaussian
  angle (sd 20 deg), from a point whose normal faces away from it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_preafford.sim.kinematics import look_rotation, mat_to_euler_zyx, quat_to_mat

# Unit directions toward each feature (placement.FEATURES order: edge +x, wall -x, slope +y, slot -y).
FEATURE_DIRECTIONS = jnp.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
TOWARD_FEATURE = 0.3
APPROACH_MAX_TILT = 70.0  # deg between the approach and the inward normal
APPROACH_MAX_RISE = 0.2  # largest upward component of the approach direction
PUSH_LENGTH = (0.12, 0.05, 0.02, 0.30)  # mean, sd, min, max (m)


def _world(points, normals, pos, quat):
    rot = quat_to_mat(quat)
    return points @ rot.T + pos, normals @ rot.T


def _choice(key, weights):
    """Index drawn with probability proportional to non-negative weights (uniform if all zero)."""
    w = jnp.where(jnp.sum(weights) > 0, weights, jnp.ones_like(weights))
    return jax.random.choice(key, w.shape[0], p=w / jnp.sum(w))


def sample_grasp(key: jax.Array, points: jnp.ndarray, normals: jnp.ndarray, pos: jnp.ndarray,
                 quat: jnp.ndarray) -> jnp.ndarray:
    """A grasp (6,) on an object with surface samples points/normals (M, 3), object frame,
    at pose (pos (3,), quat (4,))."""
    k_point, k_dir, k_open = jax.random.split(key, 3)
    p, n = _world(points, normals, pos, quat)
    i = _choice(k_point, (n[:, 2] > -0.3).astype(jnp.float32))
    p2, normal = p[i], n[i]
    # Uniform in the hemisphere a . n < 0, by rejection among 32 candidates: also at most
    # APPROACH_MAX_TILT from the normal (a grazing gripper starts inside the object) and not
    # rising more than APPROACH_MAX_RISE (a gripper from below starts inside the table).
    cands = jax.random.normal(k_dir, (32, 3))
    cands = cands / jnp.linalg.norm(cands, axis=1, keepdims=True)
    cands = jnp.where((cands @ normal < 0)[:, None], cands, -cands)
    ok = (cands @ normal < -jnp.cos(jnp.deg2rad(APPROACH_MAX_TILT))) & (cands[:, 2] < APPROACH_MAX_RISE)
    approach = jnp.where(jnp.any(ok), cands[jnp.argmax(ok)], jnp.array([0.0, 0.0, -1.0]))
    approach = jnp.where(jnp.linalg.norm(normal) > 0, approach, jnp.array([0.0, 0.0, -1.0]))
    opening = jax.random.normal(k_open, (3,))
    opening = jnp.where(jnp.abs(jnp.dot(opening, approach)) > 0.99 * jnp.linalg.norm(opening),
                        jnp.array([0.0, 1.0, 0.0]), opening)
    return jnp.concatenate([p2, mat_to_euler_zyx(look_rotation(approach, opening))])


def _turn(u, angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def sample_push(key: jax.Array, points: jnp.ndarray, normals: jnp.ndarray, pos: jnp.ndarray, quat: jnp.ndarray,
                feature: jnp.ndarray) -> jnp.ndarray:
    """A push (5,) on an object at a pose; feature: index into FEATURE_DIRECTIONS (or -1: none)."""
    k_mode, k_point, k_angle, k_len = jax.random.split(key, 4)
    p, n = _world(points, normals, pos, quat)
    side = (jnp.abs(n[:, 2]) < 0.7).astype(jnp.float32)
    toward = (jax.random.uniform(k_mode) < TOWARD_FEATURE) & (feature >= 0)
    f_dir = FEATURE_DIRECTIONS[jnp.clip(feature, 0, 3)]
    n_xy = n[:, :2] / jnp.maximum(jnp.linalg.norm(n[:, :2], axis=1, keepdims=True), 1e-9)
    faces_away = (n_xy @ f_dir < -0.3).astype(jnp.float32) * side
    i = _choice(k_point, jnp.where(toward, faces_away, side))
    inward = -n_xy[i]
    direction = jnp.where(toward, _turn(f_dir, jnp.deg2rad(20.0) * jax.random.normal(k_angle)),
                          _turn(inward, jax.random.uniform(k_angle, minval=-jnp.pi / 4, maxval=jnp.pi / 4)))
    mean, sd, lo, hi = PUSH_LENGTH
    length = jnp.clip(jnp.abs(mean + sd * jax.random.normal(k_len)), lo, hi)
    return jnp.concatenate([p[i], direction * length])
