"""Virtual depth camera (camera.py, pointcloud.py, depth.py) against independent geometry:
MuJoCo C ray casting (mj_multiRay on the visual mesh), exact point-to-triangle and point-to-box
distances, and the numpy split formula. 64 x 64 images, N = 512 points: CPU sized."""

from __future__ import annotations

import math
import struct
import zlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_preafford.perception import depth as D
from mjx_preafford.perception.camera import (Camera, CameraError, Intrinsics, PoseConfig, base_rotation, look_at,
                                  pixel_footprint, quat_to_mat, sample_camera, sample_cameras, world_to_base)
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.objects import make_object
from mjx_preafford.perception.banks import make_object_bank, make_scene_bank, sample_surface, scene_boxes
from mjx_preafford.perception.pointcloud import (DEPTH_TOL, CloudConfig, DepthNoise, _thin, check_clouds, render_clouds,
                                      render_view, split_counts)
from mjx_preafford.sim.scene import ModelIndex, build_model, scene_path

pytestmark = pytest.mark.timeout(300)

INTR = Intrinsics(64, 64, 35.0)
CFG = CloudConfig.for_points(512)
OBJECTS = ("box", "cap", "bowl")
SCENES = ("wall", "multi", "edge")
TABLE = 0.75


# --------------------------------------------------------------------------- fixtures and references


@pytest.fixture(scope="module")
def world():
    objs = [make_object(c, 0) for c in OBJECTS]
    # min_depth 0.8 m: dense enough for the close cameras of the face tests below.
    bank = make_object_bank(objs, intrinsics=INTR, min_depth=0.8)
    return dict(objs=objs, bank=bank, scenes=make_scene_bank(SCENES))


def yaw_quat(yaw):
    return np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])


def episodes():
    """4 episodes, 2 objects x 2 scenes, fixed poses and cameras."""
    oid = np.array([0, 1, 0, 1])
    sid = np.array([0, 0, 1, 1])
    pos = np.array([[0.02, 0.01, TABLE], [-0.05, 0.03, TABLE], [0.1, -0.05, TABLE], [0.0, 0.0, TABLE]])
    quat = np.stack([yaw_quat(y) for y in (0.3, -1.0, 2.0, 0.0)])
    cams = sample_cameras(jax.random.PRNGKey(7), PoseConfig(), jnp.asarray(pos + [0, 0, 0.04], jnp.float32))
    return oid, sid, pos, quat, cams


def clouds(world, oid, sid, pos, quat, cams, keys, config=CFG, **kw):
    return render_clouds(world["bank"], world["scenes"], jnp.asarray(oid), jnp.asarray(sid), jnp.asarray(pos, jnp.float32),
                         jnp.asarray(quat, jnp.float32), cams, keys, intrinsics=INTR, config=config, **kw)


def assert_same_cloud(x, y, atol=1e-5, max_moved=0.02):
    """Two renderings of one episode's cloud (N, 4) agree: the same object flags slot by slot and,
    slot by slot, the same points up to atol, except at most a fraction max_moved of slots.

    Why not every slot: a batch of another shape may sum a centroid in another order, moving points
    by an ulp; farthest point sampling then breaks a near-tie between two points the other way and
    lists them in swapped slots (or, rarely, picks a neighbour). Such a slot's point must still be
    one of the other cloud's points (6 of 512 slots, 1.2 %, in a single call against a batch of 4
    once the multi scene's features moved). Another episode's cloud (cross-talk) fails on most
    slots."""
    x, y = np.asarray(x), np.asarray(y)
    np.testing.assert_array_equal(x[:, 3], y[:, 3])
    moved = np.flatnonzero(np.abs(x[:, :3] - y[:, :3]).max(1) > atol)
    assert moved.size <= max_moved * len(x), f"{moved.size} of {len(x)} slots differ"
    d = np.abs(x[moved, None, :3] - y[None, :, :3]).max(-1).min(1)  # to the nearest point of y
    assert np.all(d <= 1e-2), d  # a swap (0) or a neighbour within about one FPS spacing


def one_cam(cams, i):
    return Camera(cams.rotation[i], cams.position[i])


def to_world(cloud, i):
    """Cloud row i's points (N, 3) back in the world frame."""
    r, o = np.asarray(cloud.rotation[i], np.float64), np.asarray(cloud.origin[i], np.float64)
    return np.asarray(cloud.points[i, :, :3], np.float64) @ r + o


def posed_triangles(obj, pos, quat):
    r = np.asarray(quat_to_mat(jnp.asarray(quat, jnp.float32)), np.float64)
    return (obj.visual_vertices @ r.T + pos)[obj.visual_faces]


def mesh_distance(p, tris):
    """Exact distance (P,) from points (P, 3) to a triangle soup (F, 3, 3)."""
    p = p[:, None, :]
    a, b, c = tris[None, :, 0], tris[None, :, 1], tris[None, :, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=-1, keepdims=True) + 1e-300
    dp = np.sum((p - a) * n, -1)
    proj = p - dp[..., None] * n
    inside = np.ones(dp.shape, bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.sum(np.cross(v - u, proj - u) * n, -1) >= 0

    def seg(u, v):
        t = np.clip(np.sum((p - u) * (v - u), -1) / (np.sum((v - u) ** 2, -1) + 1e-300), 0, 1)
        return np.linalg.norm(p - (u + t[..., None] * (v - u)), axis=-1)
    d = np.where(inside, np.abs(dp), np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a)))
    return d.min(axis=1)


def env_distance(p, scene):
    """Distance (P,) from points to the surface of the nearest env box or the floor plane."""
    m = mujoco.MjModel.from_xml_path(str(scene_path(scene)))
    sb = scene_boxes(m)
    out = np.abs(p[:, 2] - sb["floor"][0])
    for c, r, h in zip(sb["centre"], sb["rotation"], sb["half"]):
        q = np.abs((p - c) @ r) - h
        sdf = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
        out = np.minimum(out, np.abs(sdf))
    return out


def mj_raycast(scene, obj, pos, quat, origin, dirs):
    """MuJoCo C reference: first hit distance t (rays origin + t dirs) and whether it is the object."""
    m = build_model(scene, obj, "boxes", visual=True)
    idx = ModelIndex.from_model(m, scene)
    m.geom_group[idx.object_geoms] = 3  # collision boxes out; the visual mesh (group 2) in
    d = mujoco.MjData(m)
    d.qpos[idx.gripper_qpos[2]] = 50.0  # the gripper is not modelled by the camera: park it away
    d.qpos[idx.object_qpos:idx.object_qpos + 3] = pos
    d.qpos[idx.object_qpos + 3:idx.object_qpos + 7] = quat
    mujoco.mj_kinematics(m, d)
    dirs = np.ascontiguousarray(dirs, np.float64)
    n = len(dirs)
    geom, dist = np.zeros(n, np.int32), np.zeros(n)
    mujoco.mj_multiRay(m, d, np.asarray(origin, np.float64), dirs.reshape(-1), np.array([1, 0, 1, 0, 0, 0], np.uint8),
                       1, -1, geom, dist, None, n, 1e6)
    vis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object_visual")
    return np.where(geom >= 0, dist, np.inf), geom == vis


def pixel_dirs(cam):
    jj, ii = np.meshgrid(np.arange(INTR.height), np.arange(INTR.width), indexing="ij")
    dc = np.stack([(ii - INTR.c_x) / INTR.f_x, (jj - INTR.c_y) / INTR.f_y, np.ones(ii.shape)], -1).reshape(-1, 3)
    return dc @ np.asarray(cam.rotation, np.float64)


view_jit = jax.jit(render_view, static_argnames="intrinsics")


def view_of(world, oi, si, pos, quat, cam):
    scene = jax.tree_util.tree_map(lambda a: a[si], world["scenes"])
    return view_jit(world["bank"].points[oi], world["bank"].normals[oi], scene, jnp.asarray(pos, jnp.float32),
                    jnp.asarray(quat, jnp.float32), cam, intrinsics=INTR)


# --------------------------------------------------------------------------- configuration errors


@pytest.mark.parametrize("kw, word", [(dict(width=0), "width"), (dict(height=-4), "height"), (dict(width=3.5), "width"),
                                      (dict(fovy=0.0), "fovy"), (dict(fovy=180.0), "fovy"), (dict(fovy=-10), "fovy"),
                                      (dict(fx=-1.0), "fx")])
def test_bad_intrinsics_raise_naming_the_value(kw, word):
    with pytest.raises(CameraError, match=word):
        Intrinsics(**kw)
    assert issubclass(CameraError, PreAffordError)


def test_bad_configs_raise():
    with pytest.raises(CameraError, match="distance"):
        PoseConfig(distance=(3.0, 2.0))
    with pytest.raises(CameraError, match="elevation"):
        PoseConfig(elevation=(30.0, 90.0))
    with pytest.raises(CameraError, match="max_object"):
        CloudConfig(n_points=512, max_object=4096)
    with pytest.raises(CameraError, match="dropout"):
        DepthNoise(dropout=1.0)
    with pytest.raises(CameraError, match="presample must be >= 2, got 1.0"):
        CloudConfig(n_points=256, min_object=10, max_object=128, presample=1.0)
    k = Intrinsics.from_matrix([[500, 0, 320], [0, 500, 240], [0, 0, 1]], 640, 480)
    assert (k.f_x, k.f_y, k.c_x, k.c_y) == (500, 500, 320, 240)
    assert Intrinsics(640, 480, k.fovy).f_y == pytest.approx(500)


# --------------------------------------------------------------------------- camera model


def test_sample_camera_ranges_frames_and_determinism():
    targets = jnp.asarray(np.random.default_rng(0).uniform(-0.2, 0.2, (64, 3)) + [0, 0, TABLE], jnp.float32)
    cfg = PoseConfig()
    cams = jax.jit(sample_cameras, static_argnums=1)(jax.random.PRNGKey(3), cfg, targets)
    again = sample_cameras(jax.random.PRNGKey(3), cfg, targets)
    np.testing.assert_allclose(np.asarray(cams.rotation), np.asarray(again.rotation), atol=1e-6)  # jit vs eager: 1 ulp
    r, c, t = np.asarray(cams.rotation, np.float64), np.asarray(cams.position, np.float64), np.asarray(targets, np.float64)
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-5)
    off = c - t
    dist = np.linalg.norm(off, axis=1)
    elev = np.degrees(np.arcsin(off[:, 2] / dist))
    assert dist.min() >= 2.0 - 1e-4 and dist.max() <= 3.6 + 1e-4
    assert elev.min() >= 30 - 1e-3 and elev.max() <= 60 + 1e-3
    # The target (within the jitter) is near the optical axis: +z in camera coordinates.
    pc = np.einsum("bij,bj->bi", r, t - c)
    assert np.all(pc[:, 2] > 0)
    assert np.all(np.linalg.norm(pc[:, :2], axis=1) <= math.sqrt(3) * cfg.jitter + 1e-4)
    # Image y points down: world up has a negative camera y component.
    assert np.all(r[:, 1, 2] < 0)
    # Camera base: z up, x horizontal along the view direction, y to the left.
    for i in range(4):
        rb = np.asarray(world_to_base(one_cam(cams, i)), np.float64)
        np.testing.assert_allclose(rb[2], [0, 0, 1], atol=1e-5)
        view = r[i, 2]
        h = np.array([view[0], view[1], 0]) / np.linalg.norm(view[:2])
        np.testing.assert_allclose(rb[0], h, atol=1e-5)
        np.testing.assert_allclose(rb[1], np.cross([0, 0, 1], h), atol=1e-5)
    single = sample_camera(jax.random.PRNGKey(0), cfg, targets[0])
    assert single.rotation.shape == (3, 3) and single.position.shape == (3,)


# --------------------------------------------------------------------------- surface samples


def test_surface_samples_are_exact_stratified_and_outward():
    obj = make_object("box", 0)
    n = 3000
    pts, nrm = sample_surface(obj.visual_vertices, obj.visual_faces, n, seed=1)
    assert pts.shape == (n, 3) and nrm.shape == (n, 3)
    tris = obj.visual_vertices[obj.visual_faces]
    assert mesh_distance(pts.astype(np.float64), tris).max() < 1e-6
    centre = 0.5 * (obj.visual_vertices.min(0) + obj.visual_vertices.max(0))
    assert np.all(np.sum(nrm * (pts - centre), axis=1) > 0)  # outward on a box
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-5)
    # Coverage: every surface point lies within ~1.5 spacings of a sample (a random sample of
    # the same size leaves gaps several times larger).
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    s = math.sqrt(area.sum() / n)
    rng = np.random.default_rng(0)
    f = rng.choice(len(tris), 4000, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random((4000, 1))), rng.random((4000, 1))
    q = (1 - r1) * tris[f, 0] + r1 * (1 - r2) * tris[f, 1] + r1 * r2 * tris[f, 2]
    nn = np.sqrt(((q[:, None] - pts[None]) ** 2).sum(-1)).min(1)
    assert nn.max() < 1.5 * s, (nn.max(), s)


# --------------------------------------------------------------------------- rendering vs MuJoCo C


@pytest.mark.parametrize("oi, si, pos, yaw", [(1, 1, (0.05, -0.02, TABLE), 0.7), (2, 0, (-0.1, 0.05, TABLE), -2.0),
                                                (0, 2, (0.3, 0.1, TABLE), 1.2)])
def test_view_matches_mujoco_ray_casting(world, oi, si, pos, yaw):
    pos, quat = np.array(pos), yaw_quat(yaw)
    cam = sample_camera(jax.random.PRNGKey(oi + 3 * si), PoseConfig(), jnp.asarray(pos + [0, 0, 0.04], jnp.float32))
    v = view_of(world, oi, si, pos, quat, cam)
    t_ref, obj_ref = mj_raycast(SCENES[si], world["objs"][oi], pos, quat, np.asarray(cam.position), pixel_dirs(cam))
    depth, mask, valid = (np.asarray(x).reshape(-1) for x in (v.depth, v.object_mask, v.valid))
    env = valid & ~mask & ~obj_ref
    assert env.sum() > 1000
    np.testing.assert_allclose(depth[env], t_ref[env], rtol=1e-5)  # scenery: exact up to float32
    assert not np.any(valid & ~mask & obj_ref)  # no scenery point where the object is (no leaks)
    ref_env = np.isfinite(t_ref) & ~obj_ref
    assert (ref_env & ~valid).sum() <= 0.01 * ref_env.sum()  # holes: at most a few silhouette pixels
    from scipy.ndimage import binary_dilation, binary_erosion
    ref2 = obj_ref.reshape(64, 64)
    inner, outer = binary_erosion(ref2, np.ones((3, 3))), binary_dilation(ref2, np.ones((3, 3)))
    mask2 = mask.reshape(64, 64)
    assert ref2.sum() >= 10
    assert (inner & ~mask2).sum() <= max(1, 0.02 * inner.sum())  # no holes (a stray pixel allowed)
    assert not (mask2 & ~outer).any()  # object pixels only where the object is (half a pixel of dilation)
    both = (mask2 & inner).reshape(-1)
    err = np.abs(depth[both] - t_ref[both]) / (t_ref[both] / INTR.f_y)
    assert np.median(err) < 0.25  # in pixel footprints: samples sit near the pixel centre


def test_every_point_is_on_a_visible_surface_with_the_right_flag(world):
    oid, sid, pos, quat, cams = episodes()
    cloud = clouds(world, oid, sid, pos, quat, cams, jax.random.split(jax.random.PRNGKey(0), 4))
    assert np.asarray(cloud.valid).all()
    assert np.abs(np.asarray(cloud.points[..., :3])).max() <= 0.5 * CFG.crop + 1e-5
    for i in range(4):
        obj, scene = world["objs"][oid[i]], SCENES[sid[i]]
        p = to_world(cloud, i)
        is_obj = np.asarray(cloud.points[i, :, 3]) > 0.5
        n_obj = int(cloud.n_object[i])
        assert is_obj[:n_obj].all() and not is_obj[n_obj:].any()  # object rows first
        no, nt = (int(x) for x in cloud.counts[i])
        share = math.floor(CFG.ratio * CFG.n_points * no / nt)
        assert n_obj == min(no, max(share, CFG.min_object), CFG.max_object)
        assert mesh_distance(p[is_obj], posed_triangles(obj, pos[i], quat[i])).max() < 1e-4
        assert env_distance(p[~is_obj], scene).max() < 1e-4
        # Visible: MuJoCo's ray from the camera towards each point hits nothing before it.
        c = np.asarray(cams.position[i], np.float64)
        rng_ = np.linalg.norm(p - c, axis=1)
        t, hit_obj = mj_raycast(scene, obj, pos[i], quat[i], c, (p - c) / rng_[:, None])
        np.testing.assert_allclose(t[~is_obj], rng_[~is_obj], atol=1e-4)
        assert not hit_obj[~is_obj].any()
        # Object points: visible up to the z-buffer's same-surface tolerance.
        tol = DEPTH_TOL * rng_[is_obj] / INTR.f_y + 1e-4
        assert np.all(rng_[is_obj] - t[is_obj] <= tol)


def test_back_faces_and_occluded_surfaces_give_no_points(world):
    """A box object and the wall seen from +x: no point on the box's faces turned away (bottom,
    back sides), none on the wall's back, none on the table under the box or in the wall's shadow."""
    obj = world["objs"][0]
    pos, quat = np.array([0.0, 0.0, TABLE]), yaw_quat(0.0)
    cam = look_at(jnp.array([1.2, 0.25, 1.45]), jnp.array([0.0, 0.0, 0.8]))
    cams = jax.tree_util.tree_map(lambda a: a[None], cam)
    cfg = CloudConfig(n_points=512, min_object=256, max_object=256)
    cloud = render_clouds(world["bank"], world["scenes"], jnp.array([0]), jnp.array([0]), jnp.asarray(pos[None], jnp.float32),
                          jnp.asarray(quat[None], jnp.float32), cams, jax.random.PRNGKey(1)[None], intrinsics=INTR, config=cfg)
    p = to_world(cloud, 0)
    is_obj = np.asarray(cloud.points[0, :, 3]) > 0.5
    assert is_obj.sum() > 100
    tris = posed_triangles(obj, pos, quat)  # the box stands upright, turned about z
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    facing = np.sum(normal * (np.asarray(cam.position) - tris.mean(1)), axis=1) > 0
    d_front = mesh_distance(p[is_obj], tris[facing])
    assert d_front.max() < 1e-4  # every object point lies on a camera-facing face (edges included)
    d_back = np.stack([mesh_distance(p[is_obj], tris[[f]]) for f in np.flatnonzero(~facing)], 1)
    on_back_only = (d_back.min(1) < 1e-4) & (d_front > 1e-4)
    assert not on_back_only.any()
    faces_seen = {f // 2 for f in np.flatnonzero(facing) if (mesh_distance(p[is_obj], tris[[f]]) < 1e-4).sum() >= 5}
    assert len(faces_seen) >= 2  # the top and at least one side (12 triangles: 2 per face)
    assert not np.any(p[is_obj][:, 2] < TABLE + 1e-4)  # nothing on the bottom, which faces the table
    pe = p[~is_obj]
    wall_front, wall_back = -0.30, -0.33
    assert (np.abs(pe[:, 0] - wall_front) < 1e-4).sum() > 5
    assert not np.any(np.abs(pe[:, 0] - wall_back) < 1e-4)
    on_table = np.abs(pe[:, 2] - TABLE) < 1e-4
    footprint = obj.visual_vertices[obj.visual_vertices[:, 2] < 1e-6, :2]  # bottom corners (no yaw added)
    from scipy.spatial import Delaunay
    shrunk = footprint * (1 - 0.05)  # 5 % inside the edges: the box's bottom stands there
    assert not np.any(on_table & (Delaunay(shrunk).find_simplex(pe[:, :2]) >= 0))  # under the box
    # The wall's shadow on the table, as seen from the camera: behind the wall, below its top.
    shadow = on_table & (pe[:, 0] < wall_back - 0.02) & (np.abs(pe[:, 1] + 0.015) < 0.1)
    assert not shadow.any()


# --------------------------------------------------------------------------- cloud assembly


def test_same_key_same_cloud_and_mixed_batch_equals_single_calls(world):
    oid, sid, pos, quat, cams = episodes()
    keys = jax.random.split(jax.random.PRNGKey(5), 4)
    a = clouds(world, oid, sid, pos, quat, cams, keys)
    b = clouds(world, oid, sid, pos, quat, cams, keys)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    other = clouds(world, oid, sid, pos, quat, cams, jax.random.split(jax.random.PRNGKey(6), 4))
    assert not np.array_equal(np.asarray(a.points), np.asarray(other.points))
    chunked = clouds(world, oid, sid, pos, quat, cams, keys, batch_size=2)
    for i in range(4):
        assert_same_cloud(chunked.points[i], a.points[i])
    for i in range(4):
        single = clouds(world, oid[i:i + 1], sid[i:i + 1], pos[i:i + 1], quat[i:i + 1],
                        jax.tree_util.tree_map(lambda x: x[i:i + 1], cams), keys[i:i + 1])
        assert_same_cloud(single.points[0], a.points[i])
        assert int(single.n_object[0]) == int(a.n_object[i])
        np.testing.assert_array_equal(np.asarray(single.counts[0]), np.asarray(a.counts[i]))


def test_split_formula_and_thinning():
    cfg = CloudConfig()  # 8192, 500, 4096
    for no, nt in [(0, 100), (10, 20000), (300, 1000), (800, 90000), (2000, 40000), (9000, 12000), (5000, 5001)]:
        n_obj, n_env = split_counts(jnp.int32(no), jnp.int32(nt), cfg)
        ref = min(no, max(math.floor(2 * 8192 * no / nt), 500), 4096)
        assert (int(n_obj), int(n_env)) == (ref, 8192 - ref), (no, nt)
    mask = jnp.asarray(np.random.default_rng(0).random(5000) < 0.3)
    idx, ok = _thin(mask, 8000, jax.random.PRNGKey(0))  # fits: identity
    assert np.array_equal(np.asarray(ok), np.asarray(mask)) and idx.shape == (5000,)
    idx, ok = _thin(mask, 600, jax.random.PRNGKey(0))
    idx, ok = np.asarray(idx)[np.asarray(ok)], np.asarray(ok)
    assert 0.9 * 600 < len(idx) <= 600 and np.asarray(mask)[idx].all() and len(np.unique(idx)) == len(idx)


def test_fps_spreads_object_points_over_the_visible_object(world):
    """With fewer FPS slots than object pixels, object rows are distinct and cover the object:
    every visible object pixel lies within a few FPS spacings of a selected point."""
    oid, sid, pos, quat, cams = episodes()
    keys = jax.random.split(jax.random.PRNGKey(2), 4)
    cfg = CloudConfig(n_points=64, min_object=16, max_object=16, presample=8.0)  # no thinning of the object
    cloud = clouds(world, oid, sid, pos, quat, cams, keys, config=cfg)
    i = 1
    v = view_of(world, oid[i], sid[i], pos[i], quat[i], one_cam(cams, i))
    pix = np.asarray(v.points)[np.asarray(v.object_mask)]
    n_obj = int(cloud.n_object[i])
    sel = to_world(cloud, i)[:n_obj]
    assert n_obj == 16 and len(pix) > 16
    assert len(np.unique(np.round(sel, 6), axis=0)) == n_obj
    d_sel = np.sqrt(((pix[:, None] - sel[None]) ** 2).sum(-1)).min(1)
    rng = np.random.default_rng(0)
    d_rand = [np.sqrt(((pix[:, None] - pix[rng.choice(len(pix), 16, replace=False)][None]) ** 2).sum(-1)).min(1).max()
              for _ in range(20)]
    assert d_sel.max() < np.mean(d_rand)  # FPS's covering radius beats a random subset's


def test_invalid_cloud_is_flagged_and_host_check_raises(world):
    oid, sid, pos, quat, cams = episodes()
    away = pos.copy()
    away[1] = [0.0, 2.5, TABLE]  # far outside the view: no object pixel
    cloud = clouds(world, oid, sid, away, quat, cams, jax.random.split(jax.random.PRNGKey(0), 4))
    assert list(np.asarray(cloud.valid)) == [True, False, True, True]
    with pytest.raises(CameraError, match=r"rows \[1\]"):
        check_clouds(cloud)
    check_clouds(jax.tree_util.tree_map(lambda a: a[np.array([0, 2])], cloud))


def test_depth_noise_and_dropout(world):
    oid, sid, pos, quat, cams = episodes()
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    clean = clouds(world, oid, sid, pos, quat, cams, keys)
    off = clouds(world, oid, sid, pos, quat, cams, keys, noise=DepthNoise())
    np.testing.assert_array_equal(np.asarray(off.points), np.asarray(clean.points))
    noise = DepthNoise(sigma=0.01, dropout=0.3)
    n1 = clouds(world, oid, sid, pos, quat, cams, keys, noise=noise)
    n2 = clouds(world, oid, sid, pos, quat, cams, keys, noise=noise)
    np.testing.assert_array_equal(np.asarray(n1.points), np.asarray(n2.points))
    ratio = np.asarray(n1.counts[:, 1]) / np.asarray(clean.counts[:, 1])
    assert np.all((ratio > 0.6) & (ratio < 0.8))  # 30 % dropout
    dist = np.linalg.norm(to_world(n1, 0)[~(np.asarray(n1.points[0, :, 3]) > 0.5)] - np.asarray(cams.position[0]), axis=1)
    err = env_distance(to_world(n1, 0)[~(np.asarray(n1.points[0, :, 3]) > 0.5)], SCENES[sid[0]])
    assert np.median(err) > 1e-3 and np.median(err / dist) < 0.02  # ~1 % of depth, off the surface


# --------------------------------------------------------------------------- real-data path


def test_depth_image_path_matches_the_simulated_cloud(world, tmp_path):
    i = 3
    oid, sid, pos, quat, cams = episodes()
    cam = one_cam(cams, i)
    v = view_of(world, oid[i], sid[i], pos[i], quat[i], cam)
    depth, mask = np.asarray(v.depth), np.asarray(v.object_mask)
    # N large enough that each cloud holds every pixel in its crop (with repeats).
    cfg = CloudConfig(n_points=4096, min_object=0, max_object=2048, crop=10.0)  # crop binds nowhere
    key = jax.random.PRNGKey(4)
    sim = render_clouds(world["bank"], world["scenes"], jnp.asarray(oid[i:i + 1]), jnp.asarray(sid[i:i + 1]),
                        jnp.asarray(pos[i:i + 1], jnp.float32), jnp.asarray(quat[i:i + 1], jnp.float32),
                        jax.tree_util.tree_map(lambda a: a[None], cam), key[None], intrinsics=INTR, config=cfg)
    sim = jax.tree_util.tree_map(lambda a: a[0], sim)
    real = D.cloud_from_depth(depth, INTR, mask, camera=cam, key=key, config=cfg)
    np.testing.assert_array_equal(np.asarray(real.counts), np.asarray(sim.counts))
    np.testing.assert_allclose(np.asarray(real.rotation), np.asarray(sim.rotation), atol=1e-6)
    foot = pixel_footprint(INTR, float(depth.max()))

    def nn(a, b):
        return np.sqrt(((a[:, None, :3] - b[None, :, :3]) ** 2).sum(-1)).min(1)
    for flag, tol in ((1.0, 0.75 * foot), (0.0, 0.02 * foot)):
        a = np.unique(np.asarray(real.points)[np.asarray(real.points)[:, 3] == flag], axis=0)
        b = np.unique(np.asarray(sim.points)[np.asarray(sim.points)[:, 3] == flag], axis=0)
        # Both clouds are offset by their own crop centre: compare after undoing it.
        a3 = a[:, :3] + np.asarray(real.rotation) @ (np.asarray(real.origin) - np.asarray(sim.origin))
        d = np.concatenate([nn(a3, b[:, :3]), nn(b[:, :3], a3)])
        assert d.max() < tol, (flag, d.max(), tol)
    # Gravity only (no extrinsics): the same cloud, expressed from the camera frame.
    g = np.asarray(cam.rotation, np.float64) @ [0, 0, -9.81]
    grav = D.cloud_from_depth(depth, INTR, mask, gravity=g, key=key, config=cfg)
    assert nn(np.asarray(grav.points), np.asarray(real.points)).max() < 1e-4  # same set (FPS order may differ)
    np.testing.assert_array_equal(np.asarray(grav.counts), np.asarray(real.counts))
    # Files: 16-bit millimetre PNG depth and a .npy mask.
    D.save_png16(tmp_path / "d.png", depth)
    np.save(tmp_path / "m.npy", mask)
    back = D.load_depth(tmp_path / "d.png")
    assert np.abs(back - depth).max() <= 5e-4 + 1e-6
    from_files = D.cloud_from_depth(tmp_path / "d.png", INTR, tmp_path / "m.npy", camera=cam, key=key, config=cfg)
    np.testing.assert_array_equal(np.asarray(from_files.counts), np.asarray(real.counts))


def _png(img: np.ndarray, bits: int) -> bytes:
    """Test encoder using all five PNG filter types (row r gets filter r % 5)."""
    h, w = img.shape
    data = img.astype(">u2").tobytes() if bits == 16 else img.astype(np.uint8).tobytes()
    rows = np.frombuffer(data, np.uint8).reshape(h, -1).astype(np.int64)
    bpp = bits // 8
    out, prev = [], np.zeros(rows.shape[1], np.int64)
    for r in range(h):
        x, ft = rows[r], r % 5
        a = np.concatenate([np.zeros(bpp, np.int64), x[:-bpp]])
        c = np.concatenate([np.zeros(bpp, np.int64), prev[:-bpp]])
        if ft == 0:
            f = x
        elif ft == 1:
            f = x - a
        elif ft == 2:
            f = x - prev
        elif ft == 3:
            f = x - (a + prev) // 2
        else:
            p = a + prev - c
            pa, pb, pc = np.abs(p - a), np.abs(p - prev), np.abs(p - c)
            f = x - np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, prev, c))
        out.append(bytes([ft]) + (f % 256).astype(np.uint8).tobytes())
        prev = x

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, bits, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"".join(out))) + chunk(b"IEND", b""))


def test_png_decoder_and_depth_files(tmp_path):
    rng = np.random.default_rng(0)
    for bits in (8, 16):
        img = rng.integers(0, 2 ** bits, (11, 13))
        np.testing.assert_array_equal(D._read_png(_png(img, bits)), img)
    np.save(tmp_path / "f.npy", np.full((4, 5), 1.25, np.float32))
    np.save(tmp_path / "i.npy", np.full((4, 5), 1250, np.uint16))
    np.savez(tmp_path / "z.npz", depth=np.full((4, 5), 2.0, np.float32), mask=np.eye(4, 5, dtype=bool))
    assert np.allclose(D.load_depth(tmp_path / "f.npy"), 1.25) and np.allclose(D.load_depth(tmp_path / "i.npy"), 1.25)
    assert np.allclose(D.load_depth(tmp_path / "z.npz"), 2.0)
    assert D.load_mask(tmp_path / "z.npz").sum() == 4
    with pytest.raises(CameraError, match="does not exist"):
        D.load_depth(tmp_path / "missing.png")
    with pytest.raises(CameraError, match="unsupported"):
        (tmp_path / "x.jpg").write_bytes(b"")
        D.load_depth(tmp_path / "x.jpg")


def test_depth_path_errors():
    intr = Intrinsics(8, 6)
    depth = np.full((6, 8), 1.0, np.float32)
    mask = np.zeros((6, 8), bool)
    mask[2:4, 3:5] = True
    cam = look_at(jnp.array([0.0, -1.0, 1.0]), jnp.array([0.0, 0.0, 0.0]))
    with pytest.raises(CameraError, match="empty"):
        D.cloud_from_depth(depth, intr, np.zeros_like(mask), camera=cam)
    with pytest.raises(CameraError, match="none has a valid depth"):
        D.cloud_from_depth(np.where(mask, 0.0, depth), intr, mask, camera=cam)
    with pytest.raises(CameraError, match="intrinsics say"):
        D.cloud_from_depth(depth, Intrinsics(6, 8), mask, camera=cam)
    with pytest.raises(CameraError, match="mask shape"):
        D.cloud_from_depth(depth, intr, mask[:5], camera=cam)
    with pytest.raises(CameraError, match="gravity"):
        D.cloud_from_depth(depth, intr, mask)
    with pytest.raises(CameraError, match="gravity must be"):
        D.cloud_from_depth(depth, intr, mask, gravity=[0, 0, 0])
    cloud = D.cloud_from_depth(depth, intr, mask, camera=cam, config=CloudConfig(n_points=16, min_object=2, max_object=8))
    assert bool(cloud.valid) and cloud.points.shape == (16, 4)
    rb = np.asarray(base_rotation(jnp.array([0.0, -1.0, 0.0])))  # camera level: up = -y
    np.testing.assert_allclose(rb, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-6)


def test_a_valid_cloud_has_object_rows():
    """min_object 0 and an object of 1 pixel among 400: its share floor(2 x 64 x 1 / 400) is 0
    rows, but a cloud that saw the object (valid) gets at least 1 (it had none); with 40 object
    pixels the share, 12 rows; with none, no row and not valid."""
    from mjx_preafford.perception.pointcloud import cloud_from_pixels
    cfg = CloudConfig(n_points=64, min_object=0, max_object=32, crop=10.0)
    pts = np.random.default_rng(0).uniform(-1, 1, (400, 3)).astype(np.float32)
    for n_obj_px, rows in ((1, 1), (40, 12), (0, 0)):
        is_obj = np.arange(400) < n_obj_px
        c = cloud_from_pixels(jnp.asarray(pts), jnp.ones(400, bool), jnp.asarray(is_obj), jnp.eye(3), jnp.zeros(3),
                              jax.random.key(0), config=cfg)
        assert int(c.n_object) == rows and bool(c.valid) == (rows > 0), (n_obj_px, c.n_object, c.valid)
