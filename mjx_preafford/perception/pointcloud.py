"""Batched virtual depth camera: segmented object / environment point clouds in JAX.

One cloud, all jit-compiled; a batch may mix objects and scenes (geometry is data, gathered by
index from an `ObjectBank` and a `SceneBank`, built on the host by `banks`):

1. Scenery by analytic ray casting: one ray per pixel centre against every env box (slab test)
   and the floor. Exact depth, no holes, and a buried face (the slope's lower half in the table,
   a box face against another) is never a first hit, so no exposure rule is needed.
2. Object by z-buffering surface samples: M stratified, area-uniform samples of the visual mesh
   with outward normals (object frame), posed and projected. Pass 1 scatter-mins the depth per
   pixel; pass 2 takes, among the camera-facing samples within DEPTH_TOL pixel footprints of
   that depth, the one nearest the pixel centre (one packed int32 scatter-min). Faces turned
   away occlude but never appear; a pixel with only those gives no point.
3. Composite: the object wins a pixel when its depth is below the ray's. The point per pixel is
   the chosen sample itself (exactly on the mesh, inside the pixel) or the ray's hit (exactly on
   the box, at the pixel centre): one point per covered pixel like a real sensor, so the pixel
   counts that drive the split below mean the same as in `depth.py`. Coverage by samples makes
   the object's silhouette up to half a pixel wider than a centre ray's (tests: MuJoCo C rays).
4. Cloud (`cloud_from_pixels`, shared with depth.py): camera-base frame (camera.py), origin at
   the mean of the object points, crop a `crop`-m cube there, farthest point sampling of object
   and scenery apart: n_obj = min(#obj, max(ratio N #obj / #total, min_object), max_object),
   n_env = N - n_obj, counts taken in the crop (PreAfford). Each part is first thinned at random
   to `presample` x its FPS length (where2act: 30000 before FPS to 10000): FPS costs
   O(length x candidates) and dominates the pipeline.

Ray casting everything with `mjx.ray` instead (2-core Intel Xeon CPU, 2026-12-14, jax 0.10.2,
one 32 x 32 frame of the 1656-triangle cap on the edge table, after jit; bench --compare-ray):
mjx.ray 136 ms (brute force over triangles), this module 0.37 ms. For boxes our slab test
equals MuJoCo C's mj_ray to 1e-6 m.

Not modelled: the gripper (neither drawn nor occluding: clouds are taken with the arm away, as
in the original); sensor effects beyond `DepthNoise` (Gaussian, depth-proportional; dropout).
Shapes: N = CloudConfig.n_points, H x W the image, M samples per object, K boxes per scene.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.sharding import PartitionSpec

from mjx_preafford.perception.banks import ObjectBank, SceneBank
from mjx_preafford.perception.camera import Camera, CameraError, Intrinsics, quat_to_mat, world_to_base
from mjx_preafford.core.errors import ObjectError
from mjx_preafford.nets.pointnet2 import farthest_point_sample

__all__ = ["CloudConfig", "DepthNoise", "PointCloud", "View", "add_depth_noise", "check_clouds", "cloud_from_pixels",
           "render_cloud", "render_clouds", "render_view"]

NEAR = 0.01  # m: samples closer to the camera than this are dropped (behind or at the lens)
# Object samples within this many pixel footprints (depth / f) behind a pixel's nearest sample
# count as the same surface: 1 covers surfaces up to 45 deg from fronto-parallel and stays far
# below the thickness of the thinnest object (an 8 mm phone seen from 1.5 m at 448 px: 2 mm).
DEPTH_TOL = 1.0
INDEX_BITS = 23  # sample index bits in the packed z-buffer key: M < 8.4 M samples per object


# --------------------------------------------------------------------------- configuration


@dataclasses.dataclass(frozen=True)
class CloudConfig:
    """Cloud size and the object / environment split (defaults: the original PreAfford code).

    n_points: N. min_object, max_object, ratio: n_obj = min(#obj, max(ratio N #obj/#total,
    min_object, 1 if #obj), max_object). crop: edge of the cube kept around the object (m).
    presample: FPS candidates per part = presample x that part's FPS length (>= 2).
    """

    n_points: int = 8192
    min_object: int = 500
    max_object: int = 4096
    ratio: float = 2.0
    crop: float = 1.0
    presample: float = 2.0

    def __post_init__(self):
        n = self.n_points
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise CameraError(f"CloudConfig.n_points must be a positive integer, got {n!r}")
        if not 0 <= self.min_object <= self.max_object <= n:
            raise CameraError(f"CloudConfig needs 0 <= min_object ({self.min_object}) <= max_object "
                              f"({self.max_object}) <= n_points ({n})")
        if not (self.crop > 0 and math.isfinite(self.crop)):
            raise CameraError(f"CloudConfig.crop must be a positive size in m, got {self.crop!r}")
        if not self.presample >= 2.0:
            # The random thinning keeps ~0.97 x its cap (a binomial count): at a presample near 1
            # it leaves fewer candidates than FPS needs, and the cloud repeats points while others
            # were dropped (1.0: 112 distinct of 128 object rows); at 2 the shortfall is > 3.8
            # sigma away even for 32-point clouds.
            raise CameraError(f"CloudConfig.presample must be >= 2, got {self.presample!r}")
        if not self.ratio > 0:
            raise CameraError(f"CloudConfig.ratio must be positive, got {self.ratio!r}")

    @classmethod
    def for_points(cls, n_points: int, **kwargs) -> "CloudConfig":
        """The default split scaled to n_points (500 and 4096 are fractions of 8192)."""
        return cls(n_points, max(1, round(500 * n_points / 8192)), max(1, n_points // 2), **kwargs)


@dataclasses.dataclass(frozen=True)
class DepthNoise:
    """Sim-to-real: depth z -> z (1 + sigma N(0, 1)) along the pixel's ray; each pixel lost w.p. dropout."""

    sigma: float = 0.0
    dropout: float = 0.0

    def __post_init__(self):
        if not (self.sigma >= 0 and math.isfinite(self.sigma)):
            raise CameraError(f"DepthNoise.sigma must be >= 0, got {self.sigma!r}")
        if not 0 <= self.dropout < 1:
            raise CameraError(f"DepthNoise.dropout must be in [0, 1), got {self.dropout!r}")

    active = property(lambda self: self.sigma > 0 or self.dropout > 0)


# --------------------------------------------------------------------------- rendering (jit)


class View(NamedTuple):
    """One rendered frame. depth (H, W) m camera z, 0 = no return; object_mask, valid (H, W) bool;
    points (H, W, 3) m world: the surface point seen in each pixel (meaningless where not valid)."""

    depth: jax.Array
    object_mask: jax.Array
    valid: jax.Array
    points: jax.Array


def _pixel_rays(intrinsics: Intrinsics) -> jax.Array:
    """(H W, 3) camera-frame ray directions through the pixel centres, z = 1 (so t = depth)."""
    j, i = jnp.meshgrid(jnp.arange(intrinsics.height, dtype=jnp.float32),
                        jnp.arange(intrinsics.width, dtype=jnp.float32), indexing="ij")
    d = jnp.stack([(i - intrinsics.c_x) / intrinsics.f_x, (j - intrinsics.c_y) / intrinsics.f_y, jnp.ones_like(i)], -1)
    return d.reshape(-1, 3)


def _env_depth(scene: SceneBank, origin: jax.Array, dirs: jax.Array) -> jax.Array:
    """Ray parameter t (P,) of the first hit of rays origin + t dirs with one scene's boxes and
    floor; inf where nothing is hit. Rays starting inside a box ignore that box."""
    o = jnp.einsum("kji,kj->ki", scene.box_rotation, origin - scene.box_centre)  # (K, 3) box frame
    d = jnp.einsum("kji,pj->pki", scene.box_rotation, dirs)  # (P, K, 3)
    d = jnp.where(d >= 0, jnp.maximum(d, 1e-12), jnp.minimum(d, -1e-12))  # no 0/0 in the slab test
    t1 = (-scene.box_half - o) / d
    t2 = (scene.box_half - o) / d
    t_near = jnp.max(jnp.minimum(t1, t2), axis=-1)
    t_far = jnp.min(jnp.maximum(t1, t2), axis=-1)
    hit = scene.box_valid & (t_far >= t_near) & (t_near > 0)
    t_box = jnp.min(jnp.where(hit, t_near, jnp.inf), axis=-1)
    fz, fx, fy, hx, hy = (scene.floor[i] for i in range(5))
    dz = jnp.minimum(dirs[:, 2], -1e-12)
    t_f = (fz - origin[2]) / dz
    px, py = origin[0] + t_f * dirs[:, 0], origin[1] + t_f * dirs[:, 1]
    floor_hit = (dirs[:, 2] < 0) & (t_f > 0) & (jnp.abs(px - fx) <= hx) & (jnp.abs(py - fy) <= hy)
    return jnp.minimum(t_box, jnp.where(floor_hit, t_f, jnp.inf))


def render_view(object_points, object_normals, scene: SceneBank, object_pos, object_quat, camera: Camera,
                *, intrinsics: Intrinsics) -> View:
    """One frame of one episode (module docstring, steps 1-3). Not batched; jit- and vmap-able.

    object_points, object_normals: (M, 3) object frame; scene: one scene (SceneBank leaves
    without the scene axis); object_pos (3,) m and object_quat (4,) wxyz: the object frame in
    the world; camera: one Camera.
    """
    h, w = intrinsics.height, intrinsics.width
    r_wc, c = camera.rotation, camera.position
    dirs = _pixel_rays(intrinsics) @ r_wc  # (HW, 3) world = R^T d_cam
    t_env = _env_depth(scene, c, dirs)

    r_o = quat_to_mat(jnp.asarray(object_quat, jnp.float32))
    pw = jnp.asarray(object_points, jnp.float32) @ r_o.T + object_pos
    nw = jnp.asarray(object_normals, jnp.float32) @ r_o.T
    pc = (pw - c) @ r_wc.T
    z = pc[:, 2]
    zs = jnp.maximum(z, NEAR)
    u = intrinsics.f_x * pc[:, 0] / zs + intrinsics.c_x
    v = intrinsics.f_y * pc[:, 1] / zs + intrinsics.c_y
    # Bounds on the floats first: a far off-screen sample must not overflow the int cast.
    inb = (z > NEAR) & (u >= -0.5) & (u < w - 0.5) & (v >= -0.5) & (v < h - 0.5)
    col = jnp.clip(jnp.floor(u + 0.5), 0, w - 1).astype(jnp.int32)
    row = jnp.clip(jnp.floor(v + 0.5), 0, h - 1).astype(jnp.int32)
    pix = jnp.where(inb, row * w + col, h * w)  # h * w: a discard slot
    m = pw.shape[0]
    if m >= 1 << INDEX_BITS:
        raise ObjectError(f"{m} samples per object exceed the z-buffer's {1 << INDEX_BITS}")
    zbuf = jnp.full((h * w + 1,), jnp.inf, jnp.float32).at[pix].min(jnp.where(inb, z, jnp.inf))
    # Second pass: among the camera-facing samples within DEPTH_TOL pixel footprints of the
    # pixel's nearest depth, the one nearest the pixel centre (not the nearest in depth, which
    # would sit at the pixel's near edge and bias depth by half a pixel's depth range). Its
    # squared offset (8 bits) and index (23 bits) are packed into one int32 for one scatter-min.
    facing = jnp.sum(nw * (c - pw), axis=-1) >= 0  # zero normal (two-sided) counts as facing
    tol = DEPTH_TOL * zs / min(intrinsics.f_x, intrinsics.f_y)
    cand = inb & facing & (z <= zbuf[pix] + tol)
    r2 = (u - col) ** 2 + (v - row) ** 2  # in [0, 0.5] px^2
    q = jnp.clip(jnp.floor(r2 * (255 / 0.5)), 0, 255).astype(jnp.int32)
    packed = (q << INDEX_BITS) | jnp.arange(m, dtype=jnp.int32)
    none = jnp.iinfo(jnp.int32).max
    win = jnp.full((h * w + 1,), none, jnp.int32).at[pix].min(jnp.where(cand, packed, none))[:-1]
    z_obj = zbuf[:-1]
    has = win < none
    p_obj = pw[jnp.minimum(win & ((1 << INDEX_BITS) - 1), m - 1)]
    z_sel = (p_obj - c) @ r_wc[2]

    obj_in_front = z_obj < t_env
    is_obj = obj_in_front & has  # in front but no facing candidate: a hole, not a wrong point
    is_env = ~obj_in_front & jnp.isfinite(t_env)
    valid = is_obj | is_env
    pts = jnp.where(is_obj[:, None], p_obj, c + jnp.where(is_env, t_env, 0.0)[:, None] * dirs)
    depth = jnp.where(is_obj, z_sel, jnp.where(is_env, t_env, 0.0))
    return View(depth.reshape(h, w), is_obj.reshape(h, w), valid.reshape(h, w), pts.reshape(h, w, 3))


def add_depth_noise(view: View, camera: Camera, key: jax.Array, noise: DepthNoise) -> View:
    """Gaussian depth-proportional noise along each pixel's ray, then random pixel dropout."""
    k_n, k_d = jax.random.split(key)
    scale = 1.0 + noise.sigma * jax.random.normal(k_n, view.depth.shape, jnp.float32)
    scale = jnp.maximum(scale, 0.1)  # a 10-sigma draw must not flip a point behind the camera
    keep = jax.random.uniform(k_d, view.depth.shape) >= noise.dropout
    valid = view.valid & keep
    pts = camera.position + (view.points - camera.position) * scale[..., None]
    return View(jnp.where(valid, view.depth * scale, 0.0), view.object_mask & valid, valid, pts)


# --------------------------------------------------------------------------- pixels -> cloud (jit)


class PointCloud(NamedTuple):
    """Network input plus bookkeeping (leading batch axes allowed).

    points: (..., N, 4) float32: x, y, z (m, camera-base frame, origin at the crop centre) and
      the object flag (1 object, 0 environment); object rows first (n_object of them).
    valid: (...,) bool, False when no object point is visible inside the crop (then the points
      are environment only, or garbage if nothing was visible at all).
    n_object: (...,) int32 object rows. counts: (..., 2) int32 object and total pixels in the crop.
    rotation (..., 3, 3), origin (..., 3): p_cloud = rotation @ (p_source - origin), the source
      frame being the world (simulation; depth.py with extrinsics) or the camera (depth.py with
      only a gravity direction).
    """

    points: jax.Array
    valid: jax.Array
    n_object: jax.Array
    counts: jax.Array
    rotation: jax.Array
    origin: jax.Array


def _thin(mask: jax.Array, cap: int, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Indices (cap,) of a random subset of mask's True entries (all of them if they fit), in
    index order, and their validity (cap,). O(P): Bernoulli thinning + cumsum compaction."""
    p = mask.shape[0]
    if p <= cap:
        return jnp.arange(p, dtype=jnp.int32), mask
    count = jnp.sum(mask)
    # 3 % below cap: the kept count overflows the buffer only beyond ~3.8 sigma at cap = 16384.
    q = jnp.where(count <= cap, 1.0, 0.97 * cap / jnp.maximum(count, 1))
    keep = mask & (jax.random.uniform(key, (p,)) < q)
    pos = jnp.cumsum(keep) - 1
    slot = jnp.where(keep & (pos < cap), pos, cap)
    idx = jnp.zeros((cap + 1,), jnp.int32).at[slot].set(jnp.arange(p, dtype=jnp.int32))[:cap]
    return idx, jnp.arange(cap) < jnp.minimum(jnp.sum(keep), cap)


def split_counts(n_obj_visible, n_total, config: CloudConfig):
    """PreAfford's split: (n_obj, n_env) from the object and total pixel counts in the crop."""
    n = config.n_points
    share = jnp.floor(config.ratio * n * n_obj_visible.astype(jnp.float32) / jnp.maximum(n_total, 1).astype(jnp.float32))
    # At least one row for a visible object: min_object 0 could round a small one's share to none,
    # and a cloud that saw the object (valid) would have no point of it.
    least = jnp.maximum(config.min_object, jnp.minimum(n_obj_visible, 1))
    n_obj = jnp.minimum(jnp.minimum(n_obj_visible, jnp.maximum(share.astype(jnp.int32), least)),
                        config.max_object).astype(jnp.int32)
    return n_obj, n - n_obj


def cloud_from_pixels(points, valid, is_object, rotation, origin, key: jax.Array, *,
                      config: CloudConfig) -> PointCloud:
    """Per-pixel points -> PointCloud (module docstring, step 4). Not batched; jit- and vmap-able.

    points (P, 3) m in the source frame; valid, is_object (P,) bool; rotation (3, 3), origin (3,):
    source -> camera base is rotation @ (p - origin).
    """
    n, n_max_obj = config.n_points, config.max_object
    pb = (jnp.asarray(points, jnp.float32) - origin) @ rotation.T
    obj, env = valid & is_object, valid & ~is_object
    centre = jnp.sum(jnp.where(obj[:, None], pb, 0.0), 0) / jnp.maximum(jnp.sum(obj), 1)
    q = pb - centre
    inside = jnp.all(jnp.abs(q) <= 0.5 * config.crop, axis=-1)
    obj, env = obj & inside, env & inside
    n_o = jnp.sum(obj).astype(jnp.int32)
    n_t = n_o + jnp.sum(env).astype(jnp.int32)
    n_obj, _ = split_counts(n_o, n_t, config)

    k_to, k_te, k_fo, k_fe = jax.random.split(key, 4)
    slots = jnp.arange(n)
    from_obj = slots < n_obj
    src, ok = jnp.zeros((n,), jnp.int32), jnp.zeros((n,), bool)
    if n_max_obj > 0:
        idx_o, ok_o = _thin(obj, math.ceil(config.presample * n_max_obj), k_to)
        sel_o = farthest_point_sample(q[idx_o], n_max_obj, key=k_fo, valid=ok_o)
        s_o = sel_o[jnp.minimum(slots, n_max_obj - 1)]
        src, ok = jnp.where(from_obj, idx_o[s_o], src), jnp.where(from_obj, ok_o[s_o], ok)
    idx_e, ok_e = _thin(env, math.ceil(config.presample * n), k_te)
    sel_e = farthest_point_sample(q[idx_e], n, key=k_fe, valid=ok_e)
    s_e = sel_e[jnp.clip(slots - n_obj, 0, n - 1)]
    src, ok = jnp.where(from_obj, src, idx_e[s_e]), jnp.where(from_obj, ok, ok_e[s_e])
    xyz = q[src]
    flag = from_obj.astype(jnp.float32)
    # A part with no candidates at all (no environment in the crop): repeat the first point.
    xyz = jnp.where(ok[:, None], xyz, xyz[0])
    flag = jnp.where(ok, flag, flag[0])
    return PointCloud(
        points=jnp.concatenate([xyz, flag[:, None]], -1),
        valid=n_o > 0,  # object pixels seen: then the cloud has object rows, unless max_object is 0
        n_object=jnp.sum(flag).astype(jnp.int32),
        counts=jnp.stack([n_o, n_t]),
        rotation=rotation,
        origin=origin + rotation.T @ centre,
    )


def render_cloud(object_points, object_normals, scene: SceneBank, object_pos, object_quat, camera: Camera,
                 key: jax.Array, *, intrinsics: Intrinsics, config: CloudConfig,
                 noise: DepthNoise | None = None) -> PointCloud:
    """One episode's cloud (arguments as `render_view`, plus key for noise, thinning and FPS)."""
    view = render_view(object_points, object_normals, scene, object_pos, object_quat, camera, intrinsics=intrinsics)
    k_noise, k_cloud = jax.random.split(key)
    if noise is not None and noise.active:
        view = add_depth_noise(view, camera, k_noise, noise)
    return cloud_from_pixels(view.points.reshape(-1, 3), view.valid.reshape(-1), view.object_mask.reshape(-1),
                             world_to_base(camera), camera.position, k_cloud, config=config)


@functools.partial(jax.jit, static_argnames=("intrinsics", "config", "noise", "batch_size", "mesh"))
def render_clouds(object_bank: ObjectBank, scene_bank: SceneBank, object_ids, scene_ids, object_pos, object_quat,
                  cameras: Camera, keys, *, intrinsics: Intrinsics, config: CloudConfig,
                  noise: DepthNoise | None = None, batch_size: int | None = None, mesh=None) -> PointCloud:
    """A batch of clouds in one compiled program; episodes may mix objects and scenes.

    object_ids, scene_ids: (B,) int rows of the banks; object_pos (B, 3) m; object_quat (B, 4)
    wxyz; cameras: Camera with (B, 3, 3), (B, 3); keys: (B,) keys (one per episode: an episode's
    cloud depends only on its own inputs). batch_size: at most this many episodes rendered at once
    per device (lax.map over chunks of min(batch_size, the device's part), bounding memory: about
    40 bytes x (H W + M) per episode); None = all at once. mesh: a 1-D jax.sharding.Mesh with
    axis "batch" (distributed.data_parallel's) splits the batch over its devices, each rendering
    its own part (shard_map: the chunked map's sequential axis cannot be partitioned by XLA
    itself); the banks are replicated. B must divide by its size. -> PointCloud with leading
    axis B.
    """
    def part(obank, sbank, args):
        def one(a):
            oi, si, pos, quat, cam, key = a
            scene = jax.tree_util.tree_map(lambda x: x[si], sbank)
            return render_cloud(obank.points[oi], obank.normals[oi], scene, pos, quat, cam, key,
                                intrinsics=intrinsics, config=config, noise=noise)
        if batch_size is None:
            return jax.vmap(one)(args)
        return lax.map(one, args, batch_size=min(batch_size, args[0].shape[0]))

    args = (jnp.asarray(object_ids, jnp.int32), jnp.asarray(scene_ids, jnp.int32), jnp.asarray(object_pos, jnp.float32),
            jnp.asarray(object_quat, jnp.float32), cameras, keys)
    if mesh is None:
        return part(object_bank, scene_bank, args)
    split = jax.shard_map(part, mesh=mesh, in_specs=(PartitionSpec(), PartitionSpec(), PartitionSpec("batch")),
                          out_specs=PartitionSpec("batch"), check_vma=False)
    return split(object_bank, scene_bank, args)


def check_clouds(cloud: PointCloud, what: str = "cloud") -> PointCloud:
    """Host check: raise CameraError naming the batch rows whose cloud has no object point."""
    valid = np.atleast_1d(np.asarray(cloud.valid))
    bad = np.flatnonzero(~valid)
    if bad.size:
        raise CameraError(f"{bad.size} {what}(s) have no visible object point inside the crop: rows {bad[:20].tolist()}"
                          + (" ..." if bad.size > 20 else ""))
    return cloud
