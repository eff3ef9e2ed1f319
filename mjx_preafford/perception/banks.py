"""Geometry banks of the virtual depth camera (host side, built once per world): surface
samples of each object's visual mesh (`ObjectBank`) and the static boxes and floor of each
scene (`SceneBank`), stacked so that one jitted renderer (`pointcloud`) gathers any object in
any scene by index.

Density: a pixel covers p(d) = d / f m on a fronto-parallel surface at depth d (f: focal length
in pixels; 448 px, 35 deg: 2.1 mm at 1.5 m). A jittered grid of spacing s leaves no pixel empty
when s <= p / sqrt(2); the default s = p(min_depth) / 1.5, 2.25 / p^2 samples per m^2: 504 k/m^2
at 448 px and min_depth 1.5 m (the nearest object point with the camera 2 m from the object),
10 k/m^2 at 64 px. Oblique surfaces get more samples per pixel. Every object of a bank gets
M = (largest area) / s^2 samples (smaller ones are denser). Surfaces nearer than min_depth may
show holes, and a pixel with no object sample at all shows the scenery behind it.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_preafford.perception.camera import CameraError, Intrinsics, pixel_footprint
from mjx_preafford.core.errors import ObjectError, SceneError

__all__ = ["ObjectBank", "SceneBank", "make_object_bank", "make_scene_bank", "sample_surface", "scene_boxes",
           "surface_spacing"]


class ObjectBank(NamedTuple):
    """points, normals: (n_objects, M, 3) float32, object frame (m; unit normals, or 0 = two-sided)."""

    points: jax.Array
    normals: jax.Array


class SceneBank(NamedTuple):
    """Static scenery of n_scenes scenes, K boxes each (padded with valid = False).

    box_centre (S, K, 3) m world; box_rotation (S, K, 3, 3) box -> world (columns = box axes);
    box_half (S, K, 3) half extents m; box_valid (S, K) bool; floor (S, 5): z, centre x, y,
    half extents x, y (m; half 0 = no floor).
    """

    box_centre: jax.Array
    box_rotation: jax.Array
    box_half: jax.Array
    box_valid: jax.Array
    floor: jax.Array


def surface_spacing(intrinsics: Intrinsics, min_depth: float = 1.5, oversample: float = 1.5) -> float:
    """Sample spacing (m) that leaves no pixel empty down to `min_depth` m: p(min_depth) / oversample."""
    if not min_depth > 0 or not oversample > 0:
        raise CameraError(f"min_depth ({min_depth!r}) and oversample ({oversample!r}) must be positive")
    return pixel_footprint(intrinsics, min_depth) / oversample


def _mesh_normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, bool]:
    """Unit per-face normals, and whether they point outward: for a closed, consistently wound
    mesh they do (sign from the signed volume); an open mesh's are as its faces are wound."""
    import trimesh
    mesh = trimesh.Trimesh(v, f, process=False)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return n, False
    return n * np.sign(mesh.volume), True


def orient_by_hulls(points: np.ndarray, normals: np.ndarray, hulls, centre: np.ndarray,
                    softness: float = 2e-3) -> np.ndarray:
    """Normals (M, 3) flipped to point where the signed distance to the union of the convex
    `hulls` (each (V, 3) vertices) grows at each point (M, 3). A normal perpendicular to that
    direction points away from `centre`.

    The signed distance to a convex part is the largest of its face planes' distances, to the
    union the smallest over the parts; both are smoothed over `softness` (m: log-sum-exp), so
    that near a hull's edge the direction blends the faces there instead of taking the nearest
    one alone (collision hulls only approximate the surface: a point on a phone's top near its
    border lies closer to a side plane of the hull than to its top plane).
    """
    from scipy.spatial import ConvexHull
    parts, grads = [], []
    for h in hulls:
        eq = ConvexHull(np.asarray(h, np.float64), qhull_options="QJ").equations  # a.x + b <= 0 inside
        d = (points @ eq[:, :3].T + eq[:, 3]) / softness
        top = d.max(axis=1, keepdims=True)
        w = np.exp(d - top)
        parts.append(softness * (top[:, 0] + np.log(w.sum(axis=1))))  # smooth max over the planes
        grads.append((w @ eq[:, :3]) / w.sum(axis=1, keepdims=True))
    sd, grad = np.stack(parts), np.stack(grads)  # (P, M), (P, M, 3)
    w = np.exp(-(sd - sd.min(axis=0)) / softness)  # smooth min over the parts
    g = np.einsum("pm,pmk->mk", w, grad) / w.sum(axis=0)[:, None]
    dot = np.sum(normals * g, axis=1)
    sign = np.where(np.abs(dot) > 1e-6, np.sign(dot), np.sign(np.sum(normals * (points - centre), axis=1)))
    sign[sign == 0] = 1.0
    return normals * sign[:, None]


def sample_surface(vertices, faces, n: int, seed: int = 0, hulls=None) -> tuple[np.ndarray, np.ndarray]:
    """Exactly n stratified, area-uniform samples of a triangle mesh. -> points, normals (n, 3) float32.

    Each triangle gets a grid of spacing s = sqrt(area / n), aligned with its longest edge and
    randomly offset; grid points inside the triangle are kept (E[count] = area / s^2 in every
    region, and no two samples of a triangle are closer than s). The total is then trimmed to n
    at random or topped up with uniform random samples. Normals are the outward face normals of
    a closed, consistently wound mesh. An open mesh (most ShapeNet models) has no inside: its
    normals are zero (two-sided: what the camera needs), or, given the object's closed convex
    collision parts `hulls`, oriented away from them (`orient_by_hulls`: what sampling actions
    on the surface needs, an approach side and a push direction).
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ObjectError(f"need vertices (V, 3) and faces (F, 3), got {v.shape} and {f.shape}")
    if n < 1:
        raise ObjectError(f"number of surface samples must be positive, got {n}")
    normals, outward = _mesh_normals(v, f)
    if not outward and hulls is None:
        normals = np.zeros_like(normals)  # no inside/outside: two-sided, the z-buffer alone decides
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area > 1e-14
    tri, area, normals = tri[keep], area[keep], normals[keep]
    if len(tri) == 0:
        raise ObjectError("mesh has zero surface area")
    rng = np.random.default_rng(seed)
    s = math.sqrt(area.sum() / n)
    rows = np.arange(len(tri))
    edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)  # edge k runs from vertex k to k+1
    k = np.argmax(edges, axis=1)
    a, b, c = tri[rows, k], tri[rows, (k + 1) % 3], tri[rows, (k + 2) % 3]
    length = edges[rows, k]
    e1 = (b - a) / length[:, None]
    e2 = c - a - np.sum((c - a) * e1, axis=1, keepdims=True) * e1
    h = np.linalg.norm(e2, axis=1)
    e2 /= h[:, None]
    cx = np.sum((c - a) * e1, axis=1)  # apex abscissa, in [0, length] for the longest edge
    nx = np.floor(length / s).astype(np.int64) + 1
    ny = np.floor(h / s).astype(np.int64) + 1
    cells = nx * ny
    t = np.repeat(rows, cells)
    local = np.arange(cells.sum()) - np.repeat(np.cumsum(cells) - cells, cells)
    off = rng.random((len(tri), 2))
    x = (local % nx[t] + off[t, 0]) * s
    y = (local // nx[t] + off[t, 1]) * s
    inside = (cx[t] * y - h[t] * x <= 0) & ((cx[t] - length[t]) * y - h[t] * (x - length[t]) >= 0)
    t, x, y = t[inside], x[inside], y[inside]
    pts = a[t] + x[:, None] * e1[t] + y[:, None] * e2[t]
    nrm = normals[t]
    if len(pts) > n:
        pick = rng.choice(len(pts), n, replace=False)
        pts, nrm = pts[pick], nrm[pick]
    elif len(pts) < n:
        extra = rng.choice(len(tri), n - len(pts), p=area / area.sum())
        r1, r2 = np.sqrt(rng.random(len(extra)))[:, None], rng.random((len(extra), 1))
        q = (1 - r1) * tri[extra, 0] + r1 * (1 - r2) * tri[extra, 1] + r1 * r2 * tri[extra, 2]
        pts, nrm = np.concatenate([pts, q]), np.concatenate([nrm, normals[extra]])
    if not outward and hulls is not None:
        nrm = orient_by_hulls(pts, nrm, hulls, v.mean(axis=0))
    return pts.astype(np.float32), nrm.astype(np.float32)


def _area(vertices, faces) -> float:
    t = np.asarray(vertices, np.float64)[np.asarray(faces)]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def make_object_bank(objects: Sequence, *, intrinsics: Intrinsics = Intrinsics(), min_depth: float = 1.5,
                     oversample: float = 1.5, n_samples: int | None = None, seed: int = 0) -> ObjectBank:
    """Surface samples of each `ObjectAsset`'s visual mesh (object frame), stacked.

    n_samples: M per object; default max area / surface_spacing(...)^2, rounded up to 256.
    """
    if len(objects) == 0:
        raise ObjectError("make_object_bank needs at least one object")
    if n_samples is None:
        s = surface_spacing(intrinsics, min_depth, oversample)
        areas = [_area(o.visual_vertices, o.visual_faces) for o in objects]
        n_samples = int(math.ceil(max(areas) / s ** 2 / 256.0) * 256)
    pts, nrm = zip(*(sample_surface(o.visual_vertices, o.visual_faces, n_samples, seed + i)
                     for i, o in enumerate(objects)))
    return ObjectBank(jnp.asarray(np.stack(pts)), jnp.asarray(np.stack(nrm)))


def scene_boxes(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """The static scenery of a model: world-body geoms with contype 1 (boxes) and the floor plane.

    -> centre (K, 3), rotation (K, 3, 3) box -> world, half (K, 3), floor (5,) (see SceneBank).
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    boxes, floor = [], np.zeros(5)
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            if np.abs(data.geom_xmat[g].reshape(3, 3)[:, 2] - [0, 0, 1]).max() > 1e-9:
                raise SceneError(f"plane {name!r} is not horizontal; only a horizontal floor is modelled")
            size = model.geom_size[g]
            # MuJoCo draws a plane of size 0 as infinite; 100 m stands for that here.
            hx, hy = (size[0] or 100.0), (size[1] or 100.0)
            floor = np.array([data.geom_xpos[g][2], data.geom_xpos[g][0], data.geom_xpos[g][1], hx, hy])
        elif model.geom_contype[g] == 1:
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
                raise SceneError(f"environment geom {name!r} is not a box; the camera models boxes and a floor only")
            boxes.append((data.geom_xpos[g].copy(), data.geom_xmat[g].reshape(3, 3).copy(), model.geom_size[g].copy()))
    if not boxes:
        raise SceneError("model has no static environment boxes (world-body geoms with contype 1)")
    centre, rot, half = (np.stack(x) for x in zip(*boxes))
    return dict(centre=centre, rotation=rot, half=half, floor=floor)


def make_scene_bank(scenes: Sequence, *, floor: bool = True) -> SceneBank:
    """SceneBank from scene names (scenes_xml/<name>.xml) or compiled MjModels, in that order."""
    from mjx_preafford.sim.scene import scene_path
    if len(scenes) == 0:
        raise SceneError("make_scene_bank needs at least one scene")
    items = [scene_boxes(s if isinstance(s, mujoco.MjModel) else mujoco.MjModel.from_xml_path(str(scene_path(s))))
             for s in scenes]
    k = max(len(it["half"]) for it in items)
    def pad(x, fill):
        return np.concatenate([x, np.broadcast_to(fill, (k - len(x),) + x.shape[1:])])
    return SceneBank(
        box_centre=jnp.asarray(np.stack([pad(it["centre"], 0.0) for it in items]), jnp.float32),
        box_rotation=jnp.asarray(np.stack([pad(it["rotation"], np.eye(3)) for it in items]), jnp.float32),
        box_half=jnp.asarray(np.stack([pad(it["half"], 0.0) for it in items]), jnp.float32),
        box_valid=jnp.asarray(np.stack([np.arange(k) < len(it["half"]) for it in items])),
        floor=jnp.asarray(np.stack([it["floor"] * (1.0 if floor else np.array([1, 1, 1, 0, 0]))
                                    for it in items]), jnp.float32),
    )
