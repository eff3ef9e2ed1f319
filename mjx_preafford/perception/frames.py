"""Actions between the world frame (simulator, dataset records) and a cloud's frame (networks).

A `pointcloud.PointCloud` carries its frame: p_cloud = rotation @ (p_world - origin), with the
rotation gravity-aligned (cloud z = world up), so a planar push stays planar in both frames.
The networks see only cloud-frame quantities:

  push:  contact p1 (3,) m and displacement (dx, dy) (2,) m, both in the cloud frame;
  grasp: contact p2 (3,) m and the gripper orientation as the 6-D representation (6,) of the
         cloud-frame rotation (networks.matrix_to_rotation_6d).

World-frame actions are the simulator's: push (5,) = (p1 xyz, dx, dy); grasp (6,) =
(p2 xyz, yaw, pitch, roll) with intrinsic z-y-x Euler angles (sim.kinematics). All functions
are pure, jit-able and broadcast over leading axes of their arguments together.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_preafford.nets.networks import matrix_to_rotation_6d, rotation_6d_to_matrix
from mjx_preafford.sim.kinematics import euler_zyx_to_mat, mat_to_euler_zyx

FAR = 1e9  # distance reported when a cloud has no object point


def point_to_cloud(rotation, origin, p_world):
    """(..., 3, 3), (..., 3), (..., 3) m -> (..., 3) m in the cloud frame."""
    return jnp.einsum("...ij,...j->...i", rotation, p_world - origin)


def point_to_world(rotation, origin, p_cloud):
    """Inverse of `point_to_cloud`: (..., 3) cloud-frame m -> (..., 3) world m."""
    return jnp.einsum("...ji,...j->...i", rotation, p_cloud) + origin


def push_to_cloud(rotation, origin, action):
    """World push (..., 5) -> (p1 (..., 3), d (..., 2)) in the cloud frame."""
    p1 = point_to_cloud(rotation, origin, action[..., :3])
    d3 = jnp.concatenate([action[..., 3:5], jnp.zeros_like(action[..., :1])], axis=-1)
    return p1, jnp.einsum("...ij,...j->...i", rotation, d3)[..., :2]


def push_to_world(rotation, origin, p1, d):
    """Cloud-frame contact (..., 3) and displacement (..., 2) -> world push (..., 5)."""
    d3 = jnp.concatenate([d, jnp.zeros_like(d[..., :1])], axis=-1)
    d_world = jnp.einsum("...ji,...j->...i", rotation, d3)[..., :2]
    return jnp.concatenate([point_to_world(rotation, origin, p1), d_world], axis=-1)


def grasp_to_cloud(rotation, origin, action):
    """World grasp (..., 6) -> (p2 (..., 3), 6-D orientation (..., 6)) in the cloud frame."""
    p2 = point_to_cloud(rotation, origin, action[..., :3])
    r_world = euler_zyx_to_mat_batched(action[..., 3:6])
    return p2, matrix_to_rotation_6d(rotation @ r_world)


def grasp_to_world(rotation, origin, p2, r6):
    """Cloud-frame contact (..., 3) and 6-D orientation (..., 6) -> world grasp (..., 6)."""
    r_world = jnp.swapaxes(rotation, -1, -2) @ rotation_6d_to_matrix(r6)
    euler = _batched(mat_to_euler_zyx, r_world, 2)
    return jnp.concatenate([point_to_world(rotation, origin, p2), euler], axis=-1)


def euler_zyx_to_mat_batched(euler):
    """(..., 3) intrinsic z-y-x Euler angles (rad) -> (..., 3, 3)."""
    return _batched(euler_zyx_to_mat, euler, 1)


def _batched(fn, x, core_ndim):
    """Applies a single-item kinematics function over all leading axes of x."""
    lead = x.shape[:x.ndim - core_ndim]
    flat = x.reshape((-1,) + x.shape[x.ndim - core_ndim:])
    out = jax.vmap(fn)(flat)
    return out.reshape(lead + out.shape[1:])


def nearest_object_point(points, p_cloud):
    """Index of the object point nearest to p_cloud, and its distance.

    points (..., N, 4) cloud rows (xyz m, object flag); p_cloud (..., 3) m.
    -> idx (...,) int32 (0 when there is no object point), dist (...,) m (FAR then).
    """
    d2 = jnp.sum((points[..., :3] - p_cloud[..., None, :]) ** 2, axis=-1)
    d2 = jnp.where(points[..., 3] > 0.5, d2, jnp.inf)
    idx = jnp.argmin(d2, axis=-1).astype(jnp.int32)
    best = jnp.take_along_axis(d2, idx[..., None], axis=-1)[..., 0]
    return idx, jnp.where(jnp.isfinite(best), jnp.sqrt(best), FAR)
