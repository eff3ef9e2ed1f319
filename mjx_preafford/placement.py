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
    the wall (tilted 15-40 deg), up the slope past its ridge (0-40 % overhang), tipped into the
    slot (20-40 deg). The simulator lets each pose settle before acting.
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
from mjx_preafford.scene import SceneFeatures
from mjx_preafford.sim.kinematics import mat_to_quat

FEATURES = ("edge", "wall", "slope", "slot")
CLEARANCE = 5e-4  # m between the dropped object and the scenery
# Steps in the scenery (the slot's edges, the slope's rim) are widened by this much (m) when an
# object is dropped, so that a tilted face between two collision points cannot pass through a
# step's corner: with points ~3 cm apart and tilts up to 40 deg, a 2 cm margin covers it.
STEP_MARGIN = 0.02
GAP_MAX = 0.25  # m, largest pre-grasp gap from a feature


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
        h = jnp.where((x <= face) & (x >= face - 0.03) & (y >= w0) & (y <= w1), top, h)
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


def _drop(f: SceneFeatures, rot, points, xy):
    """Position (3,) that rests the rotated points at horizontal offset xy on the scenery."""
    local = points @ rot.T
    h = scenery_height(f, local[:, :2] + xy, STEP_MARGIN)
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


def _feature_pose(key, f: SceneFeatures, feature: str, points, yaw_rot, mode: str):
    """(rotation, xy) placing the object at `feature` for the "grasp" or "pregrasp" family."""
    k_tilt, k_frac, k_side, k_lean = jax.random.split(key, 4)
    if mode == "grasp" and feature == "wall":
        lean = jax.random.uniform(k_lean) < 0.5
        rot = _rot_y(jnp.where(lean, jnp.deg2rad(jax.random.uniform(k_tilt, minval=15.0, maxval=40.0)), 0.0)) @ yaw_rot
    elif mode == "grasp" and feature == "slope":
        rot = _rot_x(f.slope[3]) @ yaw_rot
    elif mode == "grasp" and feature == "slot":
        rot = _rot_x(jnp.deg2rad(jax.random.uniform(k_tilt, minval=20.0, maxval=40.0))) @ yaw_rot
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
        y = f.slot[0] + 5e-3 - lo[1] if mode == "grasp" else f.slot[1] + gap - lo[1]
        xy = jnp.array([side[0], y])
    return rot, xy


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
        rot, xy = _feature_pose(k_pose, f, name, points, yaw_rot, mode)
        options.append((rot, _drop(f, rot, points, xy)))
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
