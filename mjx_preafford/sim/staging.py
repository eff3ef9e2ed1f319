"""Staging one object by hand: at rest at a pose, at a scene's feature, settled; and how the
collector's samplers drew each action.

The collector places objects by `placement.sample_pose` (random poses of a placement family).
These helpers give the same rules one object at a time, with the choices in the caller's hands:
where on the table and at which yaw (`rest_pose`), which feature (`place_at_feature`: edge
overhang, slot, slope, wall), then `settle` runs MuJoCo C to show where the pose comes to rest.
`sample_actions` returns a world's sampled episodes with how each action was drawn: a grasp as
a rim pinch or uniform, a push toward the feature or not.

    from mjx_preafford.sim import staging
    from mjx_preafford.objects import make_object
    obj = make_object("phone", 0)
    f = staging.scene_features("edge", obj)
    pose = staging.place_at_feature(jax.random.key(0), obj, f, "edge")
    print(staging.settle(obj, "edge", pose))

Poses: pos (3,) m world, quat (4,) wxyz, feature index into placement.FEATURES (-1: free).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.objects.record import ObjectAsset
from mjx_preafford.sim.placement import FEATURES, Pose, _drop, _feature_pose, _rot_z, collision_points
from mjx_preafford.sim.reference import parked_data
from mjx_preafford.sim.scene import ModelIndex, SceneFeatures, build_model
from mjx_preafford.sim.kinematics import mat_to_quat


def scene_features(scene: str, obj: ObjectAsset, representation: str = "boxes") -> SceneFeatures:
    """Where the scene's table, edge, wall, slope and slot are (`scene.SceneFeatures`)."""
    return SceneFeatures.from_model(build_model(scene, obj, representation), scene)


def _points(obj: ObjectAsset, representation: str) -> jnp.ndarray:
    if representation not in ("boxes", "hulls"):
        raise PreAffordError(f"representation must be 'boxes' or 'hulls', got {representation!r}")
    return jnp.asarray(collision_points(obj, representation))


def rest_pose(obj: ObjectAsset, features: SceneFeatures, xy, yaw: float = 0.0, *,
              representation: str = "boxes") -> Pose:
    """The object in its rest orientation turned by `yaw` (rad, about z), its frame at the
    horizontal point xy (2,) (m, world), lowered onto whatever scenery is under it (table,
    slot bottom, slope, floor) until its collision geometry touches, 0.5 mm clear.
    -> Pose with feature -1."""
    xy = jnp.asarray(xy, jnp.float32)
    if xy.shape != (2,) or not bool(jnp.isfinite(xy).all()):
        raise PreAffordError(f"xy must be a finite (x, y) point in metres, got {np.asarray(xy).tolist()}")
    if not np.isfinite(yaw):
        raise PreAffordError(f"yaw must be a finite angle in radians, got {yaw!r}")
    rot = _rot_z(jnp.float32(yaw))
    # No widened steps: the point is the caller's, and a margin would lift it off a step's edge.
    pos = _drop(features, rot, _points(obj, representation), xy, 0.0)
    return Pose(pos, mat_to_quat(rot), jnp.int32(-1))


def place_at_feature(key: jax.Array, obj: ObjectAsset, features: SceneFeatures, feature: str, *,
                     mode: str = "grasp", yaw: float | None = None, representation: str = "boxes") -> Pose:
    """The object at one of the scene's features by the collector's rules (placement.py):

    mode "grasp": upon or against it: overhanging the edge by 15-45 % of its length, flat or
      leaning against the wall, up the slope past its ridge, tipped into the slot at its rest
      tilt. mode "pregrasp": flat, at a uniform 0-0.25 m gap in front of it.
    What is random (overhang, gap, lean, position along the feature) is drawn from `key`; yaw
    (rad) fixes the starting yaw (None: drawn; the wall's lean and the slot turn the object to
    their own alignment whatever it is).
    """
    if feature not in FEATURES:
        raise PreAffordError(f"unknown feature {feature!r}; known: {', '.join(FEATURES)}")
    if feature not in features.features and not (feature == "edge" and features.scene != "multi"):
        raise PreAffordError(f"scene {features.scene!r} has no {feature}; its features: {', '.join(features.features)}"
                             + ("" if features.scene == "multi" else " (and every table's edge)"))
    if mode not in ("grasp", "pregrasp"):
        raise PreAffordError(f"mode must be 'grasp' or 'pregrasp', got {mode!r}")
    points = _points(obj, representation)
    k_yaw, k_pose = jax.random.split(key)
    angle = jax.random.uniform(k_yaw, maxval=2 * jnp.pi) if yaw is None else jnp.float32(yaw)
    rot, xy, margin = _feature_pose(k_pose, features, feature, points, _rot_z(angle), mode)
    pos = _drop(features, rot, points, xy, margin)
    return Pose(pos, mat_to_quat(rot), jnp.int32(FEATURES.index(feature)))


class Settled(NamedTuple):
    """Where a pose came to rest in MuJoCo C: pos (3,) m, quat (4,) wxyz; moved (m) and turned
    (rad) from the start; speed: the object's final linear speed (m/s)."""

    pos: np.ndarray
    quat: np.ndarray
    moved: float
    turned: float
    speed: float


def settle(obj: ObjectAsset, scene: str, pose: Pose, *, seconds: float = 1.0, representation: str = "boxes",
           model: mujoco.MjModel | None = None) -> Settled:
    """Runs MuJoCo C from the pose, the gripper parked at home, for `seconds` (s): where the
    object rests. model: the compiled scene with this object (built when None)."""
    m = model if model is not None else build_model(scene, obj, representation)
    idx = ModelIndex.from_model(m, scene)
    a = idx.object_qpos
    pos0, quat0 = np.asarray(pose.pos, np.float64), np.asarray(pose.quat, np.float64)
    d = parked_data(m, idx, pos0, quat0 / np.linalg.norm(quat0))
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
    pos, quat = d.qpos[a:a + 3].copy(), d.qpos[a + 3:a + 7].copy()
    turned = 2.0 * np.arccos(np.clip(abs(float(quat @ quat0) / np.linalg.norm(quat0)), 0.0, 1.0))
    v = d.qvel[idx.object_dof:idx.object_dof + 3]
    return Settled(pos, quat, float(np.linalg.norm(pos - pos0)), float(turned), float(np.linalg.norm(v)))


class SampledActions(NamedTuple):
    """A world's sampled batch and how each action was drawn.

    episodes: sim.Episodes (object_id (B,), object_pos (B, 3), object_quat (B, 4), action);
    feature: (B,) int32 placement feature (-1: free); pinch: (B,) bool, a grasp drawn as a rim
    pinch (fingers across the object's thickness at a rim point) rather than uniformly in the
    hemisphere (all False for pushes); toward: (B,) bool, a push drawn toward the feature (all
    False for grasps)."""

    episodes: object
    feature: np.ndarray
    pinch: np.ndarray
    toward: np.ndarray


def sample_actions(world, key: jax.Array, ids) -> SampledActions:
    """The collector's placements and actions for object ids (B,) of a `world.World`, as it
    samples them (`World.sample`), with how each action was drawn."""
    ep, feature, mode = world.sample(key, jnp.asarray(ids, jnp.int32))
    mode = np.asarray(mode, bool)
    none = np.zeros_like(mode)
    grasp = world.task == "grasp"
    return SampledActions(ep, np.asarray(feature), mode if grasp else none, none if grasp else mode)
