"""Benchmark: data-parallel training over 1, 2, 4, ... local devices (weak scaling).

The grasp module's full training step (losses.make_train_step: backbone, critic, cVAE
proposal, affordance, Adam) on random clouds, with the batch split over the first k local
devices and the state replicated, exactly as `python -m mjx_preafford.train` places them
(distributed.data_parallel). Each device gets `--per-device` samples, so k devices step k
times the batch; efficiency = samples/s on k devices / (k x samples/s on one). The one-device
row is the baseline of the same call. Compile time is reported apart, never in the rates.

    python bench/bench_data_parallel.py --per-device 64 --points 8192 --json out.json   # GPUs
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
from mjx_preafford import losses as L  # noqa: E402
from mjx_preafford.distributed import data_parallel  # noqa: E402
from mjx_preafford.networks import ModuleNetConfig  # noqa: E402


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--per-device", type=int, default=64, help="samples per device per step")
    ap.add_argument("--points", type=int, default=8192)
    ap.add_argument("--steps", type=int, default=10, help="timed steps per device count (median reported)")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--n-aff", type=int, default=100, help="proposals per affordance target")
    ap.add_argument("--smoke", action="store_true", help="tiny networks and clouds (CPU, fake devices)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.smoke:
        cfg = ModuleNetConfig.smoke("grasp")
        args.per_device, args.points, args.steps, args.n_aff = min(args.per_device, 4), min(args.points, 128), 3, 8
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
    write_json(args.json, info, rows)
    return rows


if __name__ == "__main__":
    main()
