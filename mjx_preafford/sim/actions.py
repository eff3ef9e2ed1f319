"""Random actions for data collection (paper Sec. III-F), pure and jit-able.

Actions are sampled on the object as placed (world frame), from surface samples of its
visual mesh; the simulator carries them along while the object settles.

grasp (6,): a surface point p2 whose normal is not facing down into the table (n_z > -0.3),
  an approach direction uniform in the hemisphere above the tangent plane there (a . n < 0:
  the gripper comes from outside the surface) less its grazing rim (> 70 deg from the normal)
  and its rising part (a_z > 0.2), where the gripper would start inside the object or the
  table (invalid episodes), and a uniform finger-opening direction about it;
  returned as (p2, yaw, pitch, roll).
  Rim pinches: a flat (hard-to-grasp) object can only be held by closing the fingers across
  its thickness where it sticks out over an edge, out of a slot or off a wall, and uniform
  grasps almost never do that (0-2 successes in 256 per cell; phones 6-13: BENCHMARKS.md). So a share
  `pinch` of such an object's grasps (as the original collection code biased grasps of thin
  categories toward edge points and a fixed finger axis) is drawn as a pinch: p2 on a rim face
  (normal across the object's thin axis t), approach along the inward normal and fingers
  opening along t, each perturbed by ~11 deg; of 32 such pinches the first whose open gripper
  is clear of the object and the scenery at its start pose, and of the scenery where it
  closes, is kept. Where none is (a phone lying flat in the middle of the table: the lower
  finger would be in the table top) and the object lies flat (thin axis within
  BLOCKED_PINCH_MAX_TILT of vertical), the first rim candidate is attempted anyway: it starts
  blocked and is a failure record, the negative the grasp critic needs for pinch-like
  proposals on states that allow none.
push (5,): a surface point p1 on a side (|n_z| < 0.7) and a displacement. 70 % of pushes go
  into the surface at p1 (the inward normal turned by up to +-45 deg), |N(0.12, 0.05)| m long
  clipped to [0.02, 0.30] m; 30 % go toward the episode's feature with a Gaussian angle (sd 20
  deg), from a point whose normal faces away from it. A toward push is as long as it takes to
  carry the object's leading end past the feature's line (`feature_line`: the table border,
  the slot's near rim, the slope's ridge, the wall's face) by a uniform share TOWARD_REACH of
  the object's extent along the feature direction, measured along that direction: a length
  drawn independently of the gap (the former |N(0.12, 0.05)| against gaps U(0, 0.25)) brought
  19 % of phones to a usable overhang (docs/mechanisms.md). Without a line the toward push
  takes the inward push's length distribution. Of 16 such pushes (same
  mode) the first whose closed-gripper start pose is clear of the object and the scenery is
  kept: on a cap's concave brim a third of the pushes otherwise start in contact, and pushes
  away from a wall or slope close to it start inside it (invalid episodes).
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
AIM_SD = 0.015  # m: how far from the object's middle a toward push's line passes (Gaussian weight)
# Per feature (FEATURE_DIRECTIONS order: edge, wall, slope, slot), the range (uniform) of the
# share of the object's extent along the feature direction by which a toward push carries its
# leading end past the feature's line (module doc; edge and slot measured, slope and wall
# first guesses: docs/mechanisms.md).
TOWARD_REACH = np.array([[0.1, 0.65], [0.0, 0.2], [0.0, 0.5], [0.65, 1.05]], np.float32)
CLEAR_MARGIN = 0.002  # m kept between a sampled gripper pose and the scenery
GRASP_CANDIDATES = 32
PINCH_RIM = 0.3  # a rim point's normal is this close to perpendicular to the thin axis (|n . t| <)
PINCH_NOISE = 0.2  # sd of the Gaussian added to a pinch's unit approach and opening axes (~11 deg)
# m kept between a pinch's gripper and the scenery: a pinch works close to it, and the object
# (the grasp with it) still moves a few millimetres while it settles (median 8 mm in the slot).
PINCH_CLEARANCE = 0.01
PINCH_DEPTH = (0.005, 0.035)  # m: a pinch's p2 lies this far (uniform) inside the rim along the approach
# A blocked pinch is attempted only on an object lying flat: its thin axis within this angle of
# vertical (deg). A tilted state (a lean on the wall, a tip into the slot) keeps the uniform
# grasp where no pinch is clear: a tilted object offers other grasps that can succeed, and a
# blocked pinch would take their place in the data.
BLOCKED_PINCH_MAX_TILT = 30.0


def _world(points, normals, pos, quat):
    rot = quat_to_mat(quat)
    return points @ rot.T + pos, normals @ rot.T


def _choice(key, weights, shape=()):
    """Indices (shape) drawn with probability proportional to non-negative weights (M,) (uniform
    if all are zero), with replacement."""
    w = jnp.where(jnp.sum(weights) > 0, weights, jnp.ones_like(weights))
    return jax.random.choice(key, w.shape[0], shape, p=w / jnp.sum(w))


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


def _hits(tcp, rot, gripper_boxes, boxes_world):
    """Whether any gripper box (G, 6: centre, half extents in its TCP frame) at TCP position
    tcp (3,) and orientation rot (3, 3) overlaps any of boxes_world (K, 10, world frame)."""
    centres = tcp + gripper_boxes[:, :3] @ rot.T
    obj_rot = quat_to_mat(boxes_world[:, 3:7])
    hit = jax.vmap(lambda c, h: jax.vmap(lambda cb, rb, hb: boxes_overlap(c, rot, h, cb, rb, hb))(
        boxes_world[:, :3], obj_rot, boxes_world[:, 7:10]))(centres, gripper_boxes[:, 3:])
    return jnp.any(hit)


def inflate(boxes, margin: float):
    """Boxes (K, 10) with every half extent grown by margin (m)."""
    return jnp.asarray(boxes).at[:, 7:10].add(margin)


def gripper_is_clear(tcp, rot, gripper_boxes, boxes_world, table_top: float, scenery=None,
                     margin: float = CLEAR_MARGIN):
    """Whether the gripper's boxes (G, 6: centre, half extents in its TCP frame) at TCP
    position tcp (3,) and orientation rot (3, 3) overlap none of the object's boxes (K, 10,
    world frame; None: not checked) and are clear of the scenery: of its boxes (E, 10, world
    frame) grown by margin (m) when `scenery` is given, else above the table-top plane (by
    CLEAR_MARGIN)."""
    clear = jnp.array(True) if boxes_world is None else ~_hits(tcp, rot, gripper_boxes, boxes_world)
    if scenery is not None:
        return clear & ~_hits(tcp, rot, gripper_boxes, inflate(scenery, margin))
    centres = tcp + gripper_boxes[:, :3] @ rot.T
    corners = centres[:, None, :] + (_SIGNS[None] * gripper_boxes[:, None, 3:]) @ rot.T
    return clear & jnp.all(corners[..., 2] > table_top + CLEAR_MARGIN)


def start_is_clear(p2, rot, boxes_world, table_top: float, back: float = START_BACK, scenery=None,
                   margin: float = CLEAR_MARGIN):
    """Whether the open gripper at its grasp start pose (TCP back * approach behind p2) is clear
    of the object's boxes (K, 10, world frame) and the scenery (boxes (E, 10), else the table top)."""
    return gripper_is_clear(p2 + rot[:, 2] * back, rot, GRIPPER_BOXES_OPEN, boxes_world, table_top, scenery, margin)


def push_start_is_clear(action, boxes_world, table_top: float, cfg: PushConfig = PushConfig(), scenery=None):
    """Whether the closed gripper at the push primitive's start pose for action (5,) is clear of
    the object's boxes (K, 10, world frame) and the scenery (boxes (E, 10), else the table top)."""
    plan = push_plan(action, table_top, cfg)
    return gripper_is_clear(plan.waypoints[0], euler_zyx_to_mat(plan.euler), GRIPPER_BOXES_CLOSED, boxes_world,
                            table_top, scenery)


def boxes_in_world(boxes, pos, quat):
    """Object-frame boxes (K, 10) moved to the object pose. -> (K, 10)."""
    r = quat_to_mat(quat)
    centre = boxes[:, :3] @ r.T + pos
    rots = jnp.einsum("ij,kjl->kil", r, quat_to_mat(boxes[:, 3:7]))
    return jnp.concatenate([centre, jax.vmap(mat_to_quat)(rots), boxes[:, 7:10]], axis=1)


def sample_grasp(key: jax.Array, points: jnp.ndarray, normals: jnp.ndarray, pos: jnp.ndarray,
                 quat: jnp.ndarray, boxes: jnp.ndarray | None = None, table_top: float = 0.75, *,
                 scenery: jnp.ndarray | None = None, thin_axis: jnp.ndarray | None = None,
                 pinch: jnp.ndarray | float = 0.0, with_mode: bool = False):
    """A grasp (6,) on an object with surface samples points/normals (M, 3), object frame,
    at pose (pos (3,), quat (4,)). boxes: (K, 10) its collision boxes (object frame), to prefer
    start poses where the open gripper is clear of the object and the scenery: its boxes
    scenery (E, 10) world frame, else the table-top plane at table_top (m).
    thin_axis: (3,) unit, object frame, the axis of a flat object's thickness; with it, a grasp
    is a rim pinch with probability `pinch` (scalar in [0, 1]) where one is clear (module doc).
    with_mode: also return whether the grasp is a rim pinch (bool scalar): -> (grasp, pinched)."""
    k_point, k_dir, k_open, k_mode, k_pinch = jax.random.split(key, 5)
    p, n = _world(points, normals, pos, quat)
    world_boxes = None if boxes is None else boxes_in_world(boxes, pos, quat)
    i = _choice(k_point, (n[:, 2] > -0.3).astype(jnp.float32))
    p2, normal = p[i], n[i]
    # Uniform in the hemisphere a . n < 0, by rejection among GRASP_CANDIDATES: also at most
    # APPROACH_MAX_TILT from the normal (a grazing gripper starts inside the object) and not
    # rising more than APPROACH_MAX_RISE (a gripper from below starts inside the table); among
    # those, the first whose start pose is clear.
    cands = jax.random.normal(k_dir, (GRASP_CANDIDATES, 3))
    cands = cands / jnp.linalg.norm(cands, axis=1, keepdims=True)
    cands = jnp.where((cands @ normal < 0)[:, None], cands, -cands)
    rots = look_rotation(cands, _openings(k_open, cands))
    ok = _in_cone(cands, normal[None])
    if world_boxes is not None:
        clear = jax.vmap(lambda r: start_is_clear(p2, r, world_boxes, table_top, scenery=scenery))(rots)
        ok = jnp.where(jnp.any(ok & clear), ok & clear, ok)
    pick = jnp.argmax(ok)
    down = look_rotation(jnp.array([0.0, 0.0, -1.0]), jnp.array([0.0, 1.0, 0.0]))
    rot = jnp.where(jnp.any(ok) & (jnp.linalg.norm(normal) > 0), rots[pick], down)
    grasp = jnp.concatenate([p2, mat_to_euler_zyx(rot)])
    if thin_axis is None:
        return (grasp, jnp.array(False)) if with_mode else grasp
    thin = quat_to_mat(quat) @ thin_axis
    pinch_grasp, clear, found = _pinch(k_pinch, p, n, thin, world_boxes, table_top, scenery)
    # Where no pinch is clear on an object lying flat (the open table) one is still attempted: it
    # starts blocked and fails, and the grasp critic learns that pinches need a rim clear of the
    # scenery. Without these attempts every pinch in the data is a feasible one, the critic scores
    # a pinch-like proposal high whatever the state, and the necessity score cannot tell a flat
    # phone from an overhanging one (docs/deviations.md).
    flat = jnp.abs(thin[2]) > jnp.cos(jnp.deg2rad(BLOCKED_PINCH_MAX_TILT))
    use = (jax.random.uniform(k_mode) < pinch) & (clear | (flat & found))
    grasp = jnp.where(use, pinch_grasp, grasp)
    return (grasp, use) if with_mode else grasp


def _in_cone(approach, normal):
    """Approach directions (C, 3) inside the sampling cone about the inward normals (C or 1, 3)."""
    return (jnp.sum(approach * normal, -1) < -jnp.cos(jnp.deg2rad(APPROACH_MAX_TILT))) & \
        (approach[:, 2] < APPROACH_MAX_RISE)


def _openings(key, approach):
    """Uniform finger-opening directions (C, 3) about approach directions (C, 3)."""
    return _not_along(jax.random.normal(key, approach.shape), approach)


def _not_along(openings, approach):
    """Opening directions (C, 3), each replaced by +y where it (nearly) lies along its approach
    direction (C, 3), which would leave the gripper's orientation undefined."""
    degenerate = jnp.abs(jnp.sum(openings * approach, 1)) > 0.99 * jnp.linalg.norm(openings, axis=1)
    return jnp.where(degenerate[:, None], jnp.array([0.0, 1.0, 0.0]), openings)


def _pinch(key, p, n, thin, world_boxes, table_top, scenery):
    """The first of GRASP_CANDIDATES rim pinches (module doc) that is clear. p, n (M, 3) world
    surface samples; thin (3,) world thin axis. -> (grasp (6,), whether it is clear, whether
    any candidate lay in the approach cone). None clear: the first candidate in the cone."""
    k_point, k_app, k_open, k_depth = jax.random.split(key, 4)
    rim = (jnp.abs(n @ thin) < PINCH_RIM) & (n[:, 2] > -0.3)
    idx = _choice(k_point, rim.astype(jnp.float32), (GRASP_CANDIDATES,))
    pts, nrm = p[idx], n[idx]
    app = -nrm + PINCH_NOISE * jax.random.normal(k_app, pts.shape)
    app = app / jnp.maximum(jnp.linalg.norm(app, axis=1, keepdims=True), 1e-9)
    rots = look_rotation(app, _not_along(thin + PINCH_NOISE * jax.random.normal(k_open, pts.shape), app))
    ok = in_cone = rim[idx] & _in_cone(app, nrm)
    # Deeper than the rim, so the pads hold a strip of the object, not its very border (a
    # pinch at the border turns the object out of the grip): p2 moves in along the approach
    # projected on the object's plane, so it stays as far from the faces as the rim point was.
    inward = app - (app @ thin)[:, None] * thin
    inward = inward / jnp.maximum(jnp.linalg.norm(inward, axis=1, keepdims=True), 1e-9)
    pts = pts + inward * jax.random.uniform(k_depth, (GRASP_CANDIDATES, 1), minval=PINCH_DEPTH[0],
                                            maxval=PINCH_DEPTH[1])
    # The open gripper: clear of the object and the scenery where it starts, and of the
    # scenery where it closes (a finger that would close inside the table is no pinch).
    closing = pts + app * GraspConfig().depth
    ok &= jax.vmap(lambda q, r: start_is_clear(q, r, world_boxes, table_top, scenery=scenery,
                                               margin=PINCH_CLEARANCE))(pts, rots)
    ok &= jax.vmap(lambda c, r: gripper_is_clear(c, r, GRIPPER_BOXES_OPEN, None, table_top, scenery,
                                                 PINCH_CLEARANCE))(closing, rots)
    # None clear: the first rim candidate in the cone, a blocked pinch (see sample_grasp).
    pick = jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmax(in_cone))
    return jnp.concatenate([pts[pick], mat_to_euler_zyx(rots[pick])]), jnp.any(ok), jnp.any(in_cone)


def _turn(u, angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def sample_push(key: jax.Array, points: jnp.ndarray, normals: jnp.ndarray, pos: jnp.ndarray, quat: jnp.ndarray,
                feature: jnp.ndarray, boxes: jnp.ndarray | None = None, table_top: float = 0.75,
                candidates: int = 16, scenery: jnp.ndarray | None = None, with_mode: bool = False,
                feature_line: jnp.ndarray | None = None):
    """A push (5,) on an object at a pose; feature: index into FEATURE_DIRECTIONS (or -1: none).
    boxes: (K, 10) its collision boxes (object frame): then `candidates` pushes of the same mode
    (toward the feature or not) are drawn and the first whose start pose is clear of the object
    and the scenery (boxes (E, 10), world frame; None: the table-top plane) is kept (the first
    one if none is), so fewer episodes start in contact. The mode is drawn once, before the
    candidates: a push away from a wall that has no clear start stays in its mode, so the
    share of pushes toward the feature keeps TOWARD_FEATURE. with_mode: also return whether the
    push goes toward the feature (bool scalar): -> (push, toward).
    feature_line: scalar (m), the feature's line as a coordinate along its direction
    (placement.feature_lines); with it a toward push's length reaches past it (module doc)."""
    k_mode, k_rest = jax.random.split(key)
    toward = (jax.random.uniform(k_mode) < TOWARD_FEATURE) & (feature >= 0)
    # What every candidate shares: the surface in the world frame and the point weights of the mode.
    p, n = _world(points, normals, pos, quat)
    side = (jnp.abs(n[:, 2]) < 0.7).astype(jnp.float32)
    f_dir = jnp.asarray(FEATURE_DIRECTIONS)[jnp.clip(feature, 0, 3)]
    n_xy = n[:, :2] / jnp.maximum(jnp.linalg.norm(n[:, :2], axis=1, keepdims=True), 1e-9)
    faces_away = (n_xy @ f_dir < -0.3).astype(jnp.float32) * side
    weights = jnp.where(toward, faces_away, side)

    if feature_line is None:
        span = None
    else:
        along = p[:, :2] @ f_dir
        # (distance from the leading end to the line, extent along the feature direction), m
        span = (feature_line - jnp.max(along), jnp.ptp(along), jnp.asarray(TOWARD_REACH)[jnp.clip(feature, 0, 3)])

    def one(k):
        return _push(k, p, n_xy, weights, f_dir, toward, span)

    if boxes is None:
        push = one(k_rest)
    else:
        acts = jax.vmap(one)(jax.random.split(k_rest, candidates))
        world_boxes = boxes_in_world(boxes, pos, quat)
        clear = jax.vmap(lambda a: push_start_is_clear(a, world_boxes, table_top, scenery=scenery))(acts)
        push = acts[jnp.argmax(clear)]
    return (push, toward) if with_mode else push


def _push(key, p, n_xy, weights, f_dir, toward, span=None):
    """One push of the given mode (toward: bool) from world surface points p (M, 3) with unit
    horizontal normals n_xy (M, 2) and point weights (M,); f_dir (2,) toward the feature;
    span: None, or (gap to the feature's line (m), extent along f_dir (m), reach range (2,)) for
    a toward push's length (module doc). -> (5,)."""
    k_point, k_angle, k_len, k_reach, k_aim = jax.random.split(key, 5)
    i = _choice(k_point, weights)
    inward = -n_xy[i]
    heading = _turn(f_dir, jnp.deg2rad(20.0) * jax.random.normal(k_angle))
    if span is not None:
        # A toward push aims through the object's middle: its p1 is drawn among the points
        # facing away from the feature with a weight falling off (sd AIM_SD) with the distance
        # of the push's line from the centre of the surface samples. Pushed anywhere on that
        # face, a phone turned away from the fingertip and travelled a median 69 % of the push,
        # aimed 79 % (docs/mechanisms.md).
        off = p[:, :2] - jnp.mean(p[:, :2], axis=0)
        miss = off @ jnp.array([-heading[1], heading[0]])
        aim = weights * jnp.exp(-0.5 * (miss / AIM_SD) ** 2)
        aim = jnp.where(jnp.sum(aim) > 1e-12, aim, weights)  # no point near the line: any facing away
        i = jnp.where(toward, _choice(k_aim, aim), i)
    direction = jnp.where(toward, heading,
                          _turn(inward, jax.random.uniform(k_angle, minval=-jnp.pi / 4, maxval=jnp.pi / 4)))
    mean, sd, lo, hi = PUSH_LENGTH
    length = jnp.clip(jnp.abs(mean + sd * jax.random.normal(k_len)), lo, hi)
    if span is not None:
        gap, extent, (r0, r1) = span
        travel = gap + extent * jax.random.uniform(k_reach, minval=r0, maxval=r1)  # along f_dir
        # Along the drawn direction (up to 60 deg off, beyond which the object turns rather
        # than travels); push_plan shortens anything past PushConfig.max_push.
        reach = travel / jnp.maximum(direction @ f_dir, 0.5)
        length = jnp.where(toward, jnp.clip(reach, lo, PushConfig().max_push), length)
    return jnp.concatenate([p[i], direction * length])
