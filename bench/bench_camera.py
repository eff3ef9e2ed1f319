"""Throughput of the batched virtual depth camera (mjx_preafford.perception.pointcloud): clouds per second.

A batch mixes objects and scenes (one compiled program). Two stages are timed: "view" (ray cast
of the scenery + object z-buffer: the depth image and mask) and "cloud" (view + camera-base
frame, crop, thinning and farthest point sampling: the network input). FPS dominates the cloud.

  python bench/bench_camera.py                  # batch 256 x 8192 points, 448 x 448
  python bench/bench_camera.py --smoke          # batch 8 x 512 points, 64 x 64 (CPU check)
  python bench/bench_camera.py --compare-ray    # also one 32 x 32 frame through mjx.ray
  python bench/bench_camera.py --json out.json  # save the results

Prints a table; asserts nothing about time. Each time is the median of --repeats runs after a
warm-up (compile) call, with block_until_ready.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from mjx_preafford.perception.camera import Intrinsics, PoseConfig, sample_cameras  # noqa: E402
from mjx_preafford.objects import make_object  # noqa: E402
from mjx_preafford.perception.banks import make_object_bank, make_scene_bank  # noqa: E402
from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds, render_view  # noqa: E402

CATEGORIES = ("phone", "keyboard", "cap", "bowl", "laptop", "display")
SCENES = ("edge", "wall", "slope", "slot", "multi")


def device_name() -> str:
    dev = jax.devices()[0]
    if dev.platform == "cpu":
        model = platform.processor() or "cpu"
        try:
            with open("/proc/cpuinfo") as f:
                model = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
        except (OSError, StopIteration):
            pass
        return f"cpu: {model}, {os.cpu_count()} cores"
    return f"{dev.platform}: {dev.device_kind}"


def timed(fn, args, repeats: int) -> tuple[float, float]:
    """(first call incl. compile, median of repeats) in seconds."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def compare_ray(repeats: int) -> dict:
    """One 32 x 32 frame of the cap (1656 triangles) on the edge table: mjx.ray vs this module."""
    import mujoco
    from mujoco import mjx

    from mjx_preafford.perception.camera import look_at
    from mjx_preafford.sim.scene import ModelIndex, build_model

    intr = Intrinsics(32, 32)
    obj = make_object("cap", 0)
    m = build_model("edge", obj, "boxes", visual=True)
    idx = ModelIndex.from_model(m, "edge")
    m.geom_group[idx.object_geoms] = 3
    m.geom_group[idx.gripper_geoms] = 3
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    mx, dx = mjx.put_model(m), mjx.put_data(m, d)
    pos = d.xpos[idx.object_body]
    cam = look_at(jnp.asarray(pos + [1.8, -1.0, 1.2]), jnp.asarray(pos))
    jj, ii = np.meshgrid(np.arange(32), np.arange(32), indexing="ij")
    rays = np.stack([(ii - intr.c_x) / intr.f_x, (jj - intr.c_y) / intr.f_y, np.ones((32, 32))], -1).reshape(-1, 3)
    dirs = jnp.asarray(rays, jnp.float32) @ cam.rotation
    ray_fn = jax.jit(jax.vmap(lambda v: mjx.ray(mx, dx, cam.position, v, geomgroup=(1, 0, 1, 0, 0, 0)), in_axes=0))
    _, t_ray = timed(ray_fn, (dirs,), repeats)
    ob = make_object_bank([obj], intrinsics=intr)
    sb = make_scene_bank(["edge"])
    scene = jax.tree_util.tree_map(lambda a: a[0], sb)
    view_fn = jax.jit(render_view, static_argnames="intrinsics")
    args = (ob.points[0], ob.normals[0], scene, jnp.asarray(pos, jnp.float32),
            jnp.asarray(d.xquat[idx.object_body], jnp.float32), cam)
    _, t_view = timed(lambda *a: view_fn(*a, intrinsics=intr), args, repeats)
    return dict(mjx_ray_ms=1e3 * t_ray, zbuffer_ms=1e3 * t_view, samples=int(ob.points.shape[1]),
                triangles=int(len(obj.visual_faces)))


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--points", type=int, default=8192)
    p.add_argument("--width", type=int, default=448)
    p.add_argument("--height", type=int, default=448)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--batch-size", type=int, default=None, help="episodes per lax.map chunk (memory bound)")
    p.add_argument("--smoke", action="store_true", help="batch 8, 512 points, 64 x 64, 2 repeats")
    p.add_argument("--compare-ray", action="store_true", help="also time mjx.ray on one 32 x 32 frame")
    p.add_argument("--json", default=None, help="write results to this path")
    a = p.parse_args(argv)
    if a.smoke:
        a.batch, a.points, a.width, a.height, a.repeats = 8, 512, 64, 64, 2

    intr = Intrinsics(a.width, a.height)
    config = CloudConfig.for_points(a.points)
    t0 = time.perf_counter()
    objects = [make_object(c, 0) for c in CATEGORIES]
    ob = make_object_bank(objects, intrinsics=intr)
    sb = make_scene_bank(SCENES)
    t_banks = time.perf_counter() - t0

    rng = np.random.default_rng(0)
    b = a.batch
    oid = jnp.asarray(rng.integers(0, len(objects), b), jnp.int32)
    sid = jnp.asarray(rng.integers(0, len(SCENES), b), jnp.int32)
    yaw = rng.uniform(-np.pi, np.pi, b)
    pos = np.stack([rng.uniform(-0.15, 0.15, b), rng.uniform(-0.1, 0.1, b), np.full(b, 0.75)], -1)
    quat = np.stack([np.cos(yaw / 2), np.zeros(b), np.zeros(b), np.sin(yaw / 2)], -1)
    pos, quat = jnp.asarray(pos, jnp.float32), jnp.asarray(quat, jnp.float32)
    k_cam, k_cloud = jax.random.split(jax.random.PRNGKey(0))
    cams = sample_cameras(k_cam, PoseConfig(), pos + jnp.array([0.0, 0.0, 0.03]))
    keys = jax.random.split(k_cloud, b)

    @jax.jit
    def views(oid, sid, pos, quat, cams):
        def one(o, s, p_, q_, c_):
            scene = jax.tree_util.tree_map(lambda x: x[s], sb)
            return render_view(ob.points[o], ob.normals[o], scene, p_, q_, c_, intrinsics=intr)
        return jax.vmap(one)(oid, sid, pos, quat, cams)

    def clouds(*args):
        return render_clouds(ob, sb, *args, intrinsics=intr, config=config, batch_size=a.batch_size)

    rows = []
    first, med = timed(views, (oid, sid, pos, quat, cams), a.repeats)
    rows.append(("view", first, med))
    first, med = timed(clouds, (oid, sid, pos, quat, cams, keys), a.repeats)
    rows.append(("cloud", first, med))
    out = clouds(oid, sid, pos, quat, cams, keys)

    print(f"device: {device_name()}   jax {jax.__version__}")
    print(f"batch {b} x {a.points} points, {a.width} x {a.height} px, {ob.points.shape[1]} samples/object, "
          f"{len(objects)} objects x {len(SCENES)} scenes mixed; banks built in {t_banks:.1f} s")
    print(f"valid clouds {int(np.sum(out.valid))}/{b}, object points/cloud median {int(np.median(out.n_object))}, "
          f"crop pixels/cloud median {int(np.median(out.counts[:, 1]))}")
    print(f"{'stage':8s} {'first call s':>13s} {'median ms':>11s} {'clouds/s':>10s}")
    for name, first, med in rows:
        print(f"{name:8s} {first:13.2f} {1e3 * med:11.2f} {b / med:10.1f}")
    result = dict(device=device_name(), jax=jax.__version__, batch=b, points=a.points, width=a.width,
                  height=a.height, samples_per_object=int(ob.points.shape[1]), batch_size=a.batch_size,
                  stages={n: dict(first_s=f, median_s=m, clouds_per_s=b / m) for n, f, m in rows})
    if a.compare_ray:
        cmp = compare_ray(a.repeats)
        print(f"one 32 x 32 frame, cap ({cmp['triangles']} triangles): mjx.ray {cmp['mjx_ray_ms']:.2f} ms, "
              f"z-buffer ({cmp['samples']} samples) + box rays {cmp['zbuffer_ms']:.2f} ms")
        result["compare_ray"] = cmp
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=2)
    return result


if __name__ == "__main__":
    main()
