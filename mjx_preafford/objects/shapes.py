"""Convex building blocks for the procedural object generators.

Every generator describes an object as (visual mesh, convex parts). A convex part is an array
of points, shape (V, 3), float64, metres, in the object frame; its convex hull is the part.
Parts are what collision sees (as hulls, or as the oriented boxes fitted to them); the visual
mesh is what the camera sees. Keeping both lets a thin-walled bowl look like a bowl while its
collision pieces stay convex and few (MJX pays per hull and per hull vertex: MJX-NOTES.md).
"""

from __future__ import annotations

import numpy as np
import trimesh


def box_points(half: tuple[float, float, float], center=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """The 8 corners of a box. half: half extents (m); yaw: rotation about z (rad). -> (8, 3)."""
    hx, hy, hz = half
    corners = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return corners @ rot.T + np.asarray(center, dtype=np.float64)


def box_mesh(half, center=(0.0, 0.0, 0.0), yaw: float = 0.0) -> trimesh.Trimesh:
    """A watertight box mesh matching `box_points`."""
    return trimesh.convex.convex_hull(box_points(half, center, yaw))


def revolve_sector_points(profile_rz: np.ndarray, theta0: float, theta1: float, n_sub: int) -> np.ndarray:
    """Points of a profile (M, 2) of (radius, height) swept about z from theta0 to theta1.

    n_sub: number of angular steps inside the sector (n_sub + 1 angles). Profile points on the
    axis (radius 0) are emitted once. The hull of the result is the sector part. -> (V, 3).
    """
    profile_rz = np.asarray(profile_rz, dtype=np.float64)
    thetas = np.linspace(theta0, theta1, n_sub + 1)
    pts = []
    for r, z in profile_rz:
        if r <= 1e-9:
            pts.append([0.0, 0.0, z])
            continue
        for t in thetas:
            pts.append([r * np.cos(t), r * np.sin(t), z])
    return np.unique(np.round(np.array(pts), 12), axis=0)


def revolved_parts(profile_rz: np.ndarray, n_sectors: int, n_sub: int = 3, phase: float = 0.0) -> list[np.ndarray]:
    """A solid or shell of revolution cut into n_sectors convex sector parts.

    For a wall (a profile away from the axis) the hull of a sector fills the chord side of the
    inner arc: with 6 sectors the wall reads about r * (1 - cos 30 deg) thicker on the inside.
    That is the price of convex pieces; the visual mesh keeps the true wall.
    """
    step = 2.0 * np.pi / n_sectors
    return [revolve_sector_points(profile_rz, phase + i * step, phase + (i + 1) * step, n_sub) for i in range(n_sectors)]


def cylinder_points(radius: float, z0: float, z1: float, segments: int = 16) -> np.ndarray:
    """A convex cylinder (2 * segments points) about the z axis from z0 to z1. -> (2S, 3)."""
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)
    return np.concatenate([np.c_[ring, np.full(segments, z0)], np.c_[ring, np.full(segments, z1)]])


def frustum_points(r0: float, r1: float, z0: float, z1: float, segments: int = 16) -> np.ndarray:
    """A convex truncated cone: radius r0 at z0, r1 at z1. -> (2S, 3)."""
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    return np.concatenate([np.c_[r0 * c, r0 * s, np.full(segments, z0)], np.c_[r1 * c, r1 * s, np.full(segments, z1)]])


def revolve_mesh(profile_rz: np.ndarray, sections: int = 48) -> trimesh.Trimesh:
    """A watertight solid of revolution from a closed (radius, height) polygon.

    The polygon is given without repeating its first point; points on the axis are allowed.
    """
    profile = np.asarray(profile_rz, dtype=np.float64)
    closed = np.concatenate([profile, profile[:1]], axis=0)
    mesh = trimesh.creation.revolve(closed, sections=sections)
    mesh.merge_vertices()
    mesh.fix_normals()
    return mesh


def hull_mesh(points: np.ndarray) -> trimesh.Trimesh:
    """The convex hull of a point set as a watertight mesh."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))


def union_mesh(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Several closed meshes as one (a concatenation: volumes add, overlaps are not removed)."""
    return trimesh.util.concatenate(meshes)
