"""Benchmark: data-parallel training and rendering over 1, 2, 4, ... local devices (weak scaling).

The grasp module's full training step (losses.make_train_step: backbone, critic, cVAE
proposal, affordance, Adam) on random clouds, with the batch split over the first k local
devices and the state replicated, exactly as `python -m mjx_preafford.train` places them
(distributed.data_parallel). Each device gets `--per-device` samples, so k devices step k
times the batch; efficiency = samples/s on k devices / (k x samples/s on one). The one-device
row is the baseline of the same call. Compile time is reported apart, never in the rates.

`--render-per-device N` adds the clouds of evaluation, the relay and training
(pointcloud.render_clouds, chunks of 64 episodes) with N episodes per device, placed two ways:
"shard_map" (each device renders its own part: mesh=, what the package does) and "xla" (inputs
split over the devices, XLA left to partition the chunked map alone: the package before
2026-12-18).

    python bench/bench_data_parallel.py --per-device 64 --points 8192 --render-per-device 256 --json out.json
    XLA_FLAGS=--xla_force_host_platform_device_count=2 python bench/bench_data_parallel.py --smoke
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402

from bench_networks import make_batch_np, time_train_step  # noqa: E402
from common import header, print_table, write_json  # noqa: E402
from mjx_preafford.learning import losses as L  # noqa: E402
from mjx_preafford.core.distributed import data_parallel  # noqa: E402
from mjx_preafford.nets.networks import ModuleNetConfig  # noqa: E402
from mjx_preafford.objects import make_object  # noqa: E402


def device_counts(n: int) -> list[int]:
    """1, 2, 4, ... up to n, and n itself."""
    ks = [1 << i for i in range(n.bit_length()) if 1 << i <= n]
    return ks if ks[-1] == n else ks + [n]


def step_rate(cfg, train, k: int, per_device: int, points: int, steps: int, warmup: int) -> dict:
    """Median step time of the train step on the first k local devices."""
    batch = k * per_device
    host = make_batch_np(batch, points)
    params, opt_state = L.init_train_state(cfg, jax.random.PRNGKey(0), train)
    shardings = data_parallel(batch, jax.local_devices()[:k])
    if shardings is None:
        data = jax.device_put(host, jax.local_devices()[0])
    else:
        data = jax.device_put(host, shardings[0])
        params, opt_state = jax.device_put((params, opt_state), shardings[1])
    compile_s, times, _, metrics, _ = time_train_step(cfg, train, params, opt_state, data, steps, warmup)
    median = statistics.median(times)
    return dict(devices=k, batch=batch, median_ms=1e3 * median, samples_per_s=batch / median, compile_s=compile_s,
                loss=float(metrics["loss"]))


def render_rate(k: int, per_device: int, points: int, resolution: int, placement: str, repeats: int) -> dict:
    """Median time of one batch of clouds (a phone on the edge table, random cameras) on the
    first k local devices; placement "shard_map" or "xla" (module docstring)."""
    import jax.numpy as jnp
    import numpy as np

    from mjx_preafford.perception.camera import Intrinsics, PoseConfig, sample_cameras
    from mjx_preafford.perception.banks import make_object_bank, make_scene_bank
    from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds
    intr, b = Intrinsics(resolution, resolution, 35.0), k * per_device
    banks = (make_object_bank([make_object("phone", 0)], intrinsics=intr), make_scene_bank(["edge"]))
    rng = np.random.default_rng(0)
    pos = np.stack([rng.uniform(-0.15, 0.15, b), rng.uniform(-0.1, 0.1, b), np.full(b, 0.75)], -1).astype(np.float32)
    quat = np.tile(np.float32([1, 0, 0, 0]), (b, 1))
    k_cam, k_cloud = jax.random.split(jax.random.key(0))
    cams = sample_cameras(k_cam, PoseConfig(), jnp.asarray(pos))
    args = (np.zeros(b, np.int32), np.zeros(b, np.int32), pos, quat, cams, jax.random.split(k_cloud, b))
    shardings = data_parallel(b, jax.local_devices()[:k])
    mesh = None
    if shardings is None:
        args, banks = jax.device_put((args, banks), jax.local_devices()[0])
    else:
        args, banks = jax.device_put(args, shardings[0]), jax.device_put(banks, shardings[1])
        mesh = shardings[0].mesh if placement == "shard_map" else None

    def run():
        return render_clouds(*banks, *args, intrinsics=intr, config=CloudConfig.for_points(points), batch_size=64,
                             mesh=mesh).points.block_until_ready()
    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    median = statistics.median(times)
    return dict(devices=k, placement=placement if k > 1 else "one device", batch=b, median_ms=1e3 * median,
                clouds_per_s=b / median, first_call_s=first)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--per-device", type=int, default=64, help="samples per device per step")
    ap.add_argument("--points", type=int, default=8192)
    ap.add_argument("--steps", type=int, default=10, help="timed steps per device count (median reported)")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--n-aff", type=int, default=100, help="proposals per affordance target")
    ap.add_argument("--render-per-device", type=int, default=0, help="also time rendering, this many clouds per device")
    ap.add_argument("--resolution", type=int, default=448, help="camera pixels (square) for --render-per-device")
    ap.add_argument("--smoke", action="store_true", help="tiny networks and clouds (CPU, fake devices)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.smoke:
        cfg = ModuleNetConfig.smoke("grasp")
        args.per_device, args.points, args.steps, args.n_aff = min(args.per_device, 4), min(args.points, 128), 3, 8
        args.render_per_device, args.resolution = args.render_per_device or 64, min(args.resolution, 64)
    else:
        cfg = ModuleNetConfig(action="grasp")
    train = L.TrainConfig(n_affordance_samples=args.n_aff)
    info = header(f"data-parallel grasp-module training, {args.per_device} samples x {args.points} points per device")
    rows = []
    for k in device_counts(jax.local_device_count()):
        row = step_rate(cfg, train, k, args.per_device, args.points, args.steps, args.warmup)
        row["efficiency"] = row["samples_per_s"] / (k * rows[0]["samples_per_s"]) if rows else 1.0
        rows.append(row)
        print(f"{k} devices: {row['samples_per_s']:.1f} samples/s ({time.strftime('%H:%M:%S')})", flush=True)
    print_table(rows, ["devices", "batch", "median_ms", "samples_per_s", "efficiency", "compile_s", "loss"])
    render = []
    if args.render_per_device:
        print(f"\n# clouds: {args.render_per_device} per device, {args.resolution} x {args.resolution} px, "
              f"{args.points} points")
        for k in device_counts(jax.local_device_count()):
            for placement in ("shard_map", "xla") if k > 1 else ("shard_map",):
                row = render_rate(k, args.render_per_device, args.points, args.resolution, placement, args.steps)
                row["efficiency"] = row["clouds_per_s"] / (k * render[0]["clouds_per_s"]) if render else 1.0
                render.append(row)
        print_table(render, ["devices", "placement", "batch", "median_ms", "clouds_per_s", "efficiency",
                             "first_call_s"])
    write_json(args.json, info, rows + [dict(stage="render", **r) for r in render])
    return rows, render


if __name__ == "__main__":
    main()
