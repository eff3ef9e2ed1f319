"""Object placement: where an object starts on the table, relative to the scene's features.

Pure, jit-able functions of an explicit key. An object is placed by a rotation (a yaw, then
an optional tilt that fits a feature) and a horizontal position rule; its height comes from
"dropping" it on the scenery: the scenery height h(x, y) (table, slot bottom, slope surface,
wall top) is evaluated under every collision point of the object, and the object is lifted
until none is below it (plus 0.5 mm). Collision points are the faces of its boxes (or its
hull vertices), so the boxes, not only the visual mesh, start clear of the table.

Two placement families, as in the paper's data collection (Sec. III-F):
  grasp: half the episodes "free" (flat, anywhere away from the features), half "upon or
    against" a feature: overhanging the edge (15-45 % of its length), flat or leaning against
    the wall (lengthwise, tilted 50-70 deg: flatter leans slide down; top below the wall's),
    up the slope past its ridge (0-40 % overhang), tipped into the slot at its rest tilt (long
    axis across the slot +-30 deg, low end at the far wall, underside on the near rim; 0-4 deg
    steeper). The simulator lets each pose settle before acting.
  pregrasp: flat, at a uniformly distributed gap (0-0.25 m) from the feature.
In the multi scene each episode draws one of the four features.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import trimesh

from mjx_preafford.objects.record import ObjectAsset
from mjx_preafford.sim.scene import SceneFeatures
from mjx_preafford.sim.kinematics import mat_to_quat

FEATURES = ("edge", "wall", "slope", "slot")
CLEARANCE = 5e-4  # m between the dropped object and the scenery
# Steps in the scenery (the slot's edges, the slope's rim) are widened by this much (m) when an
# object is dropped, so that a tilted face between two collision points cannot pass through a
# step's corner: with points ~3 cm apart and tilts up to 40 deg, a 2 cm margin covers it.
STEP_MARGIN = 0.02
GAP_MAX = 0.25  # m, largest pre-grasp gap from a feature
# deg: a plate leaning on the wall with friction 0.5 at both ends slides flat below ~37 deg
# (a ladder's limit, tan a >= (1 - mu^2) / (2 mu)); MuJoCo's soft contacts let leans of 40-47
# deg still slide 2-9 cm while settling (49-65 deg: 0.2-2 cm). At the former 15-40 deg the
# sampled grasps moved with the sliding object.
WALL_LEAN = (50.0, 70.0)
WALL_TOP_GAP = 0.01  # m a leaning object's top stays below the wall's top
SLOT_FOOT = 5e-3  # m between a tipped object's low end and the slot's far wall


class Pose(NamedTuple):
    """pos: (..., 3) m world; quat: (..., 4) wxyz; feature: (...,) int32 index into FEATURES,
    or -1 for a free placement."""

    pos: jnp.ndarray
    quat: jnp.ndarray
    feature: jnp.ndarray


def collision_points(obj: ObjectAsset, representation: str, per_edge: int = 4) -> np.ndarray:
    """Points on the collision geometry in the object frame: a per_edge x per_edge grid on every
    box face ("boxes") or the hull vertices ("hulls"). -> (P, 3) float32."""
    if representation == "hulls":
        return np.concatenate(obj.hulls).astype(np.float32)
    g = np.linspace(-1.0, 1.0, per_edge)
    u, v = np.meshgrid(g, g)
    u, v = u.ravel(), v.ravel()
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.zeros((len(u), 3))
            p[:, axis] = sign
            p[:, (axis + 1) % 3], p[:, (axis + 2) % 3] = u, v
            faces.append(p)
    unit = np.concatenate(faces)
    pts = []
    for b in obj.boxes:
        rot = trimesh.transformations.quaternion_matrix(b[3:7])[:3, :3]
        pts.append(b[:3] + (unit * b[7:10]) @ rot.T)
    return np.concatenate(pts).astype(np.float32)


def point_bank(objects: list[ObjectAsset], representation: str) -> jnp.ndarray:
    """Collision points of several objects, padded (by repeating a point) to one count. -> (n, P, 3)."""
    pts = [collision_points(o, representation) for o in objects]
    p = max(len(x) for x in pts)
    return jnp.asarray(np.stack([np.concatenate([x, np.repeat(x[:1], p - len(x), 0)]) for x in pts]))


def scenery_height(f: SceneFeatures, xy: jnp.ndarray, margin: float = 0.0) -> jnp.ndarray:
    """Height (m) of the scenery's top surface at (..., 2) horizontal points: 0 (floor) off the table.

    margin: widen the slot's rims and the slope by this much (m): a conservative height for
    dropping objects onto steps.
    """
    x, y = xy[..., 0], xy[..., 1]
    on = (x >= f.table_x[0]) & (x <= f.table_x[1]) & (y >= f.table_y[0]) & (y <= f.table_y[1])
    h = jnp.where(on, f.table_top, 0.0)
    if f.slot is not None:
        far, near, bottom = f.slot
        h = jnp.where(on & (y > far + margin) & (y < near - margin), bottom, h)
    if f.slope is not None:
        y0, ridge, _, angle, x0, x1 = f.slope
        up = (x >= x0 - margin) & (x <= x1 + margin) & (y >= y0 - margin) & (y <= ridge + margin)
        h = jnp.where(up, f.table_top + (jnp.clip(y + margin, y0, ridge) - y0) * jnp.tan(angle), h)
    if f.wall is not None:
        face, w0, w1, top = f.wall
        h = jnp.where((x <= face) & (x >= face - f.wall_thickness) & (y >= w0) & (y <= w1), top, h)
    return h


def _rot_z(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _drop(f: SceneFeatures, rot, points, xy, margin: float = STEP_MARGIN):
    """Position (3,) that rests the rotated points at horizontal offset xy on the scenery
    (its steps widened by margin)."""
    local = points @ rot.T
    h = scenery_height(f, local[:, :2] + xy, margin)
    z = jnp.max(h - local[:, 2]) + CLEARANCE
    return jnp.concatenate([xy, z[None]])


def _uniform(key, lo, hi):
    """Uniform in [lo, hi]; the midpoint where the interval is empty (object too large)."""
    u = jax.random.uniform(key)
    return jnp.where(hi > lo, lo + u * (hi - lo), 0.5 * (lo + hi))


def _free_xy(key, f: SceneFeatures, lo, hi, margin=0.02):
    """A horizontal offset keeping the footprint [lo, hi] (2,) on the table and clear of features."""
    x0, x1 = f.table_x[0] - lo[0], f.table_x[1] - hi[0]
    y0, y1 = f.table_y[0] - lo[1], f.table_y[1] - hi[1]
    if f.wall is not None:
        x0 = jnp.maximum(x0, f.wall[0] + margin - lo[0])
    if f.slope is not None:
        y1 = jnp.minimum(y1, f.slope[0] - margin - hi[1])
    if f.slot is not None:
        y0 = jnp.maximum(y0, f.slot[1] + margin - lo[1])
    kx, ky = jax.random.split(key)
    return jnp.array([_uniform(kx, x0, x1), _uniform(ky, y0, y1)])


def _long_axis_angle(points):
    """Angle (rad, about z) of the principal horizontal axis of points (P, 3)."""
    c = points[:, :2] - points[:, :2].mean(axis=0)
    cov = c.T @ c
    return 0.5 * jnp.arctan2(2.0 * cov[0, 1], cov[0, 0] - cov[1, 1])


def _aligned_yaw(key, points, direction: float, spread_deg: float):
    """A yaw (rad) turning the object's long horizontal axis to `direction` (rad about z), give
    or take a uniform spread_deg, either way round."""
    k_spread, k_flip = jax.random.split(key)
    return (direction - _long_axis_angle(points) + jnp.deg2rad(jax.random.uniform(k_spread, minval=-spread_deg,
                                                                                 maxval=spread_deg))
            + jnp.pi * (jax.random.uniform(k_flip) < 0.5))


def _slot_tilt(f: SceneFeatures, thickness):
    """The tilt (rad) at which a plate of this thickness (m) rests in the slot: the low end of
    its underside on the slot's bottom, its upper face SLOT_FOOT from the far wall, its
    underside on the near rim (a fixed point: the foot moves in by thickness x sin(tilt)).
    A plate placed at another tilt pivots or slides into this one while it settles (at the
    former 20-40 deg, 8.7 cm median motion, which moved the sampled grasp with it)."""
    far, near, bottom = f.slot
    tilt = jnp.arctan2(f.table_top - bottom, near - far - SLOT_FOOT)
    for _ in range(4):
        tilt = jnp.arctan2(f.table_top - bottom, jnp.maximum(near - far - SLOT_FOOT - thickness * jnp.sin(tilt), 0.02))
    return jnp.clip(tilt, jnp.deg2rad(20.0), jnp.deg2rad(60.0))


def _feature_pose(key, f: SceneFeatures, feature: str, points, yaw_rot, mode: str):
    """(rotation, xy, drop margin) placing the object at `feature` for the "grasp" or "pregrasp"
    family; the margin widens the scenery's steps when the pose is dropped (`_drop`)."""
    k_tilt, k_frac, k_side, k_lean = jax.random.split(key, 4)
    if mode == "grasp" and feature == "wall":
        k_lean, k_yaw = jax.random.split(k_lean)
        lean = jax.random.uniform(k_lean) < 0.5
        # A leaning object leans lengthwise (long axis toward the wall +-15 deg), so a whole edge,
        # not a corner, rests on the wall: on a corner half of them twisted and slid down.
        aligned = _rot_z(_aligned_yaw(k_yaw, points, 0.0, 15.0))
        # Its top must stay below the wall's top, or nothing holds it: objects too long to lean
        # at WALL_LEAN[0] or steeper (keyboards) lie flat against the wall instead.
        length = jnp.ptp((points @ aligned.T)[:, 0])
        highest = jnp.arcsin(jnp.clip((f.wall[3] - f.table_top - WALL_TOP_GAP) / length, 0.0, 1.0))
        low, high = jnp.deg2rad(WALL_LEAN[0]), jnp.minimum(jnp.deg2rad(WALL_LEAN[1]), highest)
        lean = lean & (high >= low)
        yaw_rot = jnp.where(lean, aligned, yaw_rot)
        rot = _rot_y(jnp.where(lean, low + jax.random.uniform(k_tilt) * (high - low), 0.0)) @ yaw_rot
    elif mode == "grasp" and feature == "slope":
        rot = _rot_x(f.slope[3]) @ yaw_rot
    elif mode == "grasp" and feature == "slot":
        # Long axis across the slot (+-30 deg), as a push into it tips objects: across it
        # they fall in flat (half the tipped phones did, moving the sampled grasp by 2-6 cm).
        yaw_rot = _rot_z(_aligned_yaw(k_lean, points, jnp.pi / 2, 30.0))
        # Up to 4 deg steeper than the rest tilt, never flatter: a flatter plate would start
        # inside the near rim.
        tilt = _slot_tilt(f, jnp.ptp((points @ yaw_rot.T)[:, 2]))
        rot = _rot_x(tilt + jnp.deg2rad(jax.random.uniform(k_tilt, minval=0.0, maxval=4.0))) @ yaw_rot
    else:
        rot = yaw_rot
    local = points @ rot.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    side = _free_xy(k_side, f, lo, hi)  # the coordinate along the feature
    gap = jax.random.uniform(k_frac, minval=0.0, maxval=GAP_MAX)
    frac = jax.random.uniform(k_frac, minval=0.15, maxval=0.45)
    if feature == "edge":
        x = f.edge_x - hi[0] + frac * (hi[0] - lo[0]) if mode == "grasp" else f.edge_x - gap - hi[0]
        xy = jnp.array([x, side[1]])
    elif feature == "wall":
        x = f.wall[0] + 1e-3 - lo[0] + (0.0 if mode == "grasp" else gap)
        y = _uniform(k_side, f.wall[1] + 0.03, f.wall[2] - 0.03)
        xy = jnp.array([x, y])
    elif feature == "slope":
        y = f.slope[1] - hi[1] + 0.4 * jax.random.uniform(k_frac) * (hi[1] - lo[1]) if mode == "grasp" \
            else f.slope[0] - gap - hi[1]
        x = _uniform(k_side, f.slope[4] - lo[0], f.slope[5] - hi[0])
        xy = jnp.array([x, y])
    else:  # slot
        y = f.slot[0] + SLOT_FOOT - lo[1] if mode == "grasp" else f.slot[1] + gap - lo[1]
        xy = jnp.array([side[0], y])
        if mode == "grasp":
            # The tipped pose rests on the slot's bottom and rim by construction (_slot_tilt):
            # widened steps would lift its low end onto the far rim's height, and it would fall.
            return rot, xy, 0.0
    return rot, xy, STEP_MARGIN


def feature_lines(f: SceneFeatures) -> np.ndarray:
    """Each feature's line as a coordinate along its direction (actions.FEATURE_DIRECTIONS:
    edge +x, wall -x, slope +y, slot -y), m: the table border, the wall's face, the slope's
    ridge, the slot's near rim; 0 for a feature the scene lacks. What a push toward the
    feature must carry the object's leading end past (actions.sample_push). -> (4,) float32."""
    return np.array([f.edge_x, -f.wall[0] if f.wall is not None else 0.0,
                     f.slope[1] if f.slope is not None else 0.0, -f.slot[1] if f.slot is not None else 0.0],
                    np.float32)


def sample_pose(key: jax.Array, f: SceneFeatures, points: jnp.ndarray, mode: str) -> Pose:
    """One placement. points: (P, 3) collision points (object frame); mode "grasp" or "pregrasp".

    grasp: free with probability 1/2, else at one of the scene's features; pregrasp: always at a
    feature, at a uniform gap. Features are drawn uniformly among those the scene has.
    """
    if mode not in ("grasp", "pregrasp"):
        raise ValueError(f"placement mode must be 'grasp' or 'pregrasp', got {mode!r}")
    k_yaw, k_free, k_feat, k_pick, k_pose = jax.random.split(key, 5)
    yaw_rot = _rot_z(jax.random.uniform(k_yaw, maxval=2 * jnp.pi))
    present = [FEATURES.index(n) for n in f.features]
    options = []
    for name in f.features:
        rot, xy, margin = _feature_pose(k_pose, f, name, points, yaw_rot, mode)
        options.append((rot, _drop(f, rot, points, xy, margin)))
    local = points @ yaw_rot.T
    free_pos = _drop(f, yaw_rot, points, _free_xy(k_free, f, local.min(axis=0), local.max(axis=0)))
    pick = jax.random.randint(k_pick, (), 0, len(options))
    rots = jnp.stack([o[0] for o in options])
    poss = jnp.stack([o[1] for o in options])
    rot, pos, feature = rots[pick], poss[pick], jnp.asarray(present, jnp.int32)[pick]
    if mode == "grasp":
        free = jax.random.uniform(k_free) < 0.5
        rot = jnp.where(free, yaw_rot, rot)
        pos = jnp.where(free, free_pos, pos)
        feature = jnp.where(free, -1, feature)
    return Pose(pos, mat_to_quat(rot), feature)
