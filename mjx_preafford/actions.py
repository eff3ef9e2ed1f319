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
  angle (sd 20 deg), from a point whose normal faces away from it. Of 16 such pushes (same
  mode) the first whose closed-gripper start pose is clear of the object is kept: on a cap's
  concave brim a third of the pushes otherwise start in contact (invalid episodes).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.sim.config import GraspConfig, PushConfig
from mjx_preafford.sim.kinematics import euler_zyx_to_mat, look_rotation, mat_to_euler_zyx, mat_to_quat, quat_to_mat
from mjx_preafford.sim.primitives import GRIPPER_BOXES_CLOSED, GRIPPER_BOXES_OPEN, push_plan

# Unit directions toward each feature (placement.FEATURES order: edge +x, wall -x, slope +y, slot -y).
# Module constants are numpy, not jnp: creating a jax array at import would start the XLA
# backend, after which jax.distributed can no longer be initialised (multi-host collection).
FEATURE_DIRECTIONS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], np.float32)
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


START_BACK = GraspConfig().standoff - GraspConfig().depth  # m: the grasp primitive's start TCP lies this far behind p2
_SIGNS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)], np.float32)


def boxes_overlap(ca, ra, ha, cb, rb, hb) -> jnp.ndarray:
    """Separating-axis test of two oriented boxes (centre (3,), rotation (3, 3) with the box
    axes as columns, half extents (3,)). -> bool, True if they intersect."""
    axes = jnp.concatenate([ra.T, rb.T, jnp.cross(ra.T[:, None, :], rb.T[None, :, :]).reshape(9, 3)])
    norm = jnp.linalg.norm(axes, axis=1)
    axes = axes / jnp.maximum(norm, 1e-9)[:, None]
    dist = jnp.abs(axes @ (cb - ca))
    reach = jnp.abs(axes @ ra) @ ha + jnp.abs(axes @ rb) @ hb
    separated = (dist > reach) & (norm > 1e-6)
    return ~jnp.any(separated)


def gripper_is_clear(tcp, rot, gripper_boxes, boxes_world, table_top: float):
    """Whether the gripper's boxes (G, 6: centre, half extents in its TCP frame) at TCP
    position tcp (3,) and orientation rot (3, 3) overlap none of the object's boxes (K, 10,
    world frame) and stay above the table top."""
    centres = tcp + gripper_boxes[:, :3] @ rot.T
    obj_rot = quat_to_mat(boxes_world[:, 3:7])
    hit = jax.vmap(lambda c, h: jax.vmap(lambda cb, rb, hb: boxes_overlap(c, rot, h, cb, rb, hb))(
        boxes_world[:, :3], obj_rot, boxes_world[:, 7:10]))(centres, gripper_boxes[:, 3:])
    corners = centres[:, None, :] + (_SIGNS[None] * gripper_boxes[:, None, 3:]) @ rot.T
    return ~jnp.any(hit) & jnp.all(corners[..., 2] > table_top + 0.002)


def start_is_clear(p2, rot, boxes_world, table_top: float, back: float = START_BACK):
    """Whether the open gripper at its grasp start pose (TCP back * approach behind p2) is clear
    of the object's boxes (K, 10, world frame) and the table."""
    return gripper_is_clear(p2 + rot[:, 2] * back, rot, GRIPPER_BOXES_OPEN, boxes_world, table_top)


def push_start_is_clear(action, boxes_world, table_top: float, cfg: PushConfig = PushConfig()):
    """Whether the closed gripper at the push primitive's start pose for action (5,) is clear of
    the object's boxes (K, 10, world frame) and the table."""
    plan = push_plan(action, table_top, cfg)
    return gripper_is_clear(plan.waypoints[0], euler_zyx_to_mat(plan.euler), GRIPPER_BOXES_CLOSED, boxes_world,
                            table_top)


def boxes_in_world(boxes, pos, quat):
    """Object-frame boxes (K, 10) moved to the object pose. -> (K, 10)."""
    r = quat_to_mat(quat)
    centre = boxes[:, :3] @ r.T + pos
    rots = jnp.einsum("ij,kjl->kil", r, quat_to_mat(boxes[:, 3:7]))
    return jnp.concatenate([centre, jax.vmap(mat_to_quat)(rots), boxes[:, 7:10]], axis=1)


def sample_grasp(key: jax.Array, points: jnp.ndarray, normals: jnp.ndarray, pos: jnp.ndarray,
                 quat: jnp.ndarray, boxes: jnp.ndarray | None = None, table_top: float = 0.75) -> jnp.ndarray:
    """A grasp (6,) on an object with surface samples points/normals (M, 3), object frame,
    at pose (pos (3,), quat (4,)). boxes: (K, 10) its collision boxes (object frame), to prefer
    start poses where the open gripper is clear of the object and the table."""
    k_point, k_dir, k_open = jax.random.split(key, 3)
    p, n = _world(points, normals, pos, quat)
    i = _choice(k_point, (n[:, 2] > -0.3).astype(jnp.float32))
    p2, normal = p[i], n[i]
    # Uniform in the hemisphere a . n < 0, by rejection among 32 candidates: also at most
    # APPROACH_MAX_TILT from the normal (a grazing gripper starts inside the object) and not
    # rising more than APPROACH_MAX_RISE (a gripper from below starts inside the table); among
    # those, the first whose start pose is clear.
    cands = jax.random.normal(k_dir, (32, 3))
    cands = cands / jnp.linalg.norm(cands, axis=1, keepdims=True)
    cands = jnp.where((cands @ normal < 0)[:, None], cands, -cands)
    openings = jax.random.normal(k_open, (32, 3))
    degenerate = jnp.abs(jnp.sum(openings * cands, 1)) > 0.99 * jnp.linalg.norm(openings, axis=1)
    openings = jnp.where(degenerate[:, None], jnp.array([0.0, 1.0, 0.0]), openings)
    rots = look_rotation(cands, openings)
    ok = (cands @ normal < -jnp.cos(jnp.deg2rad(APPROACH_MAX_TILT))) & (cands[:, 2] < APPROACH_MAX_RISE)
    if boxes is not None:
        world_boxes = boxes_in_world(boxes, pos, quat)
        clear = jax.vmap(lambda r: start_is_clear(p2, r, world_boxes, table_top))(rots)
        ok = jnp.where(jnp.any(ok & clear), ok & clear, ok)
    pick = jnp.argmax(ok)
    down = look_rotation(jnp.array([0.0, 0.0, -1.0]), jnp.array([0.0, 1.0, 0.0]))
    rot = jnp.where(jnp.any(ok) & (jnp.linalg.norm(normal) > 0), rots[pick], down)
    return jnp.concatenate([p2, mat_to_euler_zyx(rot)])


def _turn(u, angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def sample_push(key: jax.Array, points: jnp.ndarray, normals: jnp.ndarray, pos: jnp.ndarray, quat: jnp.ndarray,
                feature: jnp.ndarray, boxes: jnp.ndarray | None = None, table_top: float = 0.75,
                candidates: int = 16) -> jnp.ndarray:
    """A push (5,) on an object at a pose; feature: index into FEATURE_DIRECTIONS (or -1: none).
    boxes: (K, 10) its collision boxes (object frame): then `candidates` pushes of the same mode
    (toward the feature or not) are drawn and the first whose start pose is clear of the object
    and the table is kept (the first one if none is), so fewer episodes start in contact."""
    k_mode, k_rest = jax.random.split(key)
    toward = (jax.random.uniform(k_mode) < TOWARD_FEATURE) & (feature >= 0)
    # What every candidate shares: the surface in the world frame and the point weights of the mode.
    p, n = _world(points, normals, pos, quat)
    side = (jnp.abs(n[:, 2]) < 0.7).astype(jnp.float32)
    f_dir = jnp.asarray(FEATURE_DIRECTIONS)[jnp.clip(feature, 0, 3)]
    n_xy = n[:, :2] / jnp.maximum(jnp.linalg.norm(n[:, :2], axis=1, keepdims=True), 1e-9)
    faces_away = (n_xy @ f_dir < -0.3).astype(jnp.float32) * side
    weights = jnp.where(toward, faces_away, side)

    def one(k):
        return _push(k, p, n_xy, weights, f_dir, toward)

    if boxes is None:
        return one(k_rest)
    acts = jax.vmap(one)(jax.random.split(k_rest, candidates))
    world_boxes = boxes_in_world(boxes, pos, quat)
    clear = jax.vmap(lambda a: push_start_is_clear(a, world_boxes, table_top))(acts)
    return acts[jnp.argmax(clear)]


def _push(key, p, n_xy, weights, f_dir, toward):
    """One push of the given mode (toward: bool) from world surface points p (M, 3) with unit
    horizontal normals n_xy (M, 2) and point weights (M,); f_dir (2,) toward the feature. -> (5,)."""
    k_point, k_angle, k_len = jax.random.split(key, 3)
    i = _choice(k_point, weights)
    inward = -n_xy[i]
    direction = jnp.where(toward, _turn(f_dir, jnp.deg2rad(20.0) * jax.random.normal(k_angle)),
                          _turn(inward, jax.random.uniform(k_angle, minval=-jnp.pi / 4, maxval=jnp.pi / 4)))
    mean, sd, lo, hi = PUSH_LENGTH
    length = jnp.clip(jnp.abs(mean + sd * jax.random.normal(k_len)), lo, hi)
    return jnp.concatenate([p[i], direction * length])
