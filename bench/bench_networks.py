"""Benchmark: grasp-module training step and affordance-map inference, JAX vs PyTorch.

What is timed (both frameworks, same layer sizes and ball-query semantics):

* ``train``: one full grasp-module optimisation step -- PointNet++ backbone
  forward/backward, critic C2 (BCE), cVAE proposal (geodesic + KL) and
  affordance A2 (L1 to the mean critic over ``--n-aff`` sampled proposals),
  plus the Adam update.  ``samples/s`` = batch / median step time.
* ``infer``: backbone forward + whole-cloud affordance map ``(B, N)``.
* with ``--staged`` also (JAX only) the separate-backbone layout of ``train
  --schedule staged``: each stage's step (``critic``, ``proposal``,
  ``affordance``: its terms alone, the other networks frozen) and ``infer3``,
  the three backbones' forward + the map; the joint rows are its baseline.

Timing: compile / warm-up steps first, then ``--steps`` individually timed
steps (``jax.block_until_ready`` / ``torch.cuda.synchronize``), median reported.
Peak memory: ``jax.devices()[0].memory_stats()['peak_bytes_in_use']`` (process
peak after the JAX train step) and ``torch.cuda.max_memory_allocated``.  Torch
runs first and then empties its cache, so JAX's allocator sees the whole card.
JAX's default float32 matmul precision on GPU is TF32; torch is set to the same
(``torch.set_float32_matmul_precision('high')``).

    python bench/bench_networks.py --batch 64 --points 8192 --steps 20 --json out.json
    python bench/bench_networks.py --smoke        # tiny sizes, CPU, < 1 min
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

# Let JAX and torch share the card: no 75 % up-front reservation by XLA.
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from mjx_preafford.learning import losses as L  # noqa: E402
from mjx_preafford.nets.networks import ModuleNetConfig, ModuleNets  # noqa: E402

GiB = 2.0 ** 30


def make_batch_np(batch, points, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(batch, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    col0 = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)], -1)
    col1 = np.stack([2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)], -1)
    return dict(
        xyz=rng.uniform(-0.5, 0.5, (batch, points, 3)).astype(np.float32),  # ~1 m scene
        flag=(rng.uniform(size=(batch, points)) < 0.3).astype(np.float32),
        contact_idx=rng.integers(0, points, batch).astype(np.int32),
        action=np.concatenate([col0, col1], -1).astype(np.float32),
        target=(rng.uniform(size=batch) < 0.5).astype(np.float32),
    )


def _median_ms(times):
    return 1e3 * statistics.median(times)


def _mem_analysis(compiled):
    try:
        ma = compiled.memory_analysis()
        return None if ma is None else float(ma.temp_size_in_bytes) / GiB
    except Exception:  # not every backend / version implements it
        return None


def time_train_step(cfg, train, params, opt_state, batch, steps, warmup):
    """Compiles the grasp-module train step for these (placed) inputs and times `steps` steps
    after `warmup`. -> (compile s, step times s, last params, last metrics, compiled step)."""
    step = jax.jit(L.make_train_step(cfg, train), donate_argnums=(0, 1))
    key = jax.random.PRNGKey(1)
    t0 = time.perf_counter()
    compiled = step.lower(params, opt_state, batch, key).compile()
    compile_s = time.perf_counter() - t0
    times = []
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        params, opt_state, metrics = compiled(params, opt_state, batch, jax.random.fold_in(key, i))
        jax.block_until_ready((params, metrics))
        if i >= warmup:
            times.append(time.perf_counter() - t0)
    return compile_s, times, params, metrics, compiled


def bench_staged(cfg, train, batch_np, steps, warmup):
    """Rows of the separate-backbone layout: one per stage's train step, then ``infer3``."""
    import dataclasses
    cfg = dataclasses.replace(cfg, separate_backbones=True)
    batch = {k: jnp.asarray(v) for k, v in batch_np.items()}
    rows = []
    for stage in ("critic", "proposal", "affordance"):
        t = dataclasses.replace(train, terms=(stage,), only_terms_networks=True)
        params, opt_state = L.init_train_state(cfg, jax.random.PRNGKey(0), t)
        compile_s, times, params, metrics, compiled = time_train_step(cfg, t, params, opt_state, batch, steps, warmup)
        rows.append(dict(framework="jax", what=stage, median_ms=_median_ms(times), compile_s=compile_s,
                         loss=float(metrics["loss"]), peak_gib=None, xla_temp_gib=_mem_analysis(compiled)))
    rows.append(dict(_time_infer(cfg, params, batch, steps, warmup), what="infer3"))
    return rows


def _time_infer(cfg, params, batch, steps, warmup) -> dict:
    model = ModuleNets(cfg)

    def infer(p, xyz, flag):
        feats = model.apply(p, xyz, flag, method=ModuleNets.features)
        return model.apply(p, feats, xyz, method=ModuleNets.affordance_map)

    t0 = time.perf_counter()
    c_inf = jax.jit(infer).lower(params, batch["xyz"], batch["flag"]).compile()
    compile_s = time.perf_counter() - t0
    times = []
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        jax.block_until_ready(c_inf(params, batch["xyz"], batch["flag"]))
        if i >= warmup:
            times.append(time.perf_counter() - t0)
    return dict(framework="jax", what="infer", median_ms=_median_ms(times), compile_s=compile_s, loss=None,
                peak_gib=None, xla_temp_gib=_mem_analysis(c_inf))


def bench_jax(cfg, train, batch_np, steps, warmup):
    dev = jax.devices()[0]
    batch = {k: jnp.asarray(v) for k, v in batch_np.items()}
    params, opt_state = L.init_train_state(cfg, jax.random.PRNGKey(0), train)
    compile_s, times, params, metrics, compiled = time_train_step(cfg, train, params, opt_state, batch, steps, warmup)
    stats = dev.memory_stats() or {}
    peak = stats.get("peak_bytes_in_use")
    rows = [dict(framework="jax", what="train", median_ms=_median_ms(times),
                 compile_s=compile_s, loss=float(metrics["loss"]),
                 peak_gib=None if peak is None else peak / GiB,
                 xla_temp_gib=_mem_analysis(compiled))]
    rows.append(_time_infer(cfg, params, batch, steps, warmup))
    return rows, f"{dev.platform}:{dev.device_kind}"


def bench_components(batch_np, steps, warmup, cfg):
    """Forward time of the level-1 geometry primitives alone (JAX), for profiling."""
    from mjx_preafford.nets.pointnet2 import (ball_query, farthest_point_sample, gather_points,
                                         three_nn_interpolate)
    bb = cfg.backbone
    xyz = jnp.asarray(batch_np["xyz"])
    s, r, k = bb.n_centres[0], bb.radii[0], bb.n_neighbours[0]
    centres = gather_points(xyz, farthest_point_sample(xyz, s))
    feats = jnp.ones(centres.shape[:2] + (bb.sa_mlps[0][-1],), jnp.float32)
    fns = {
        f"fps {xyz.shape[1]}->{s}": (jax.jit(lambda x: farthest_point_sample(x, s)), (xyz,)),
        f"ball_query S={s} K={k}": (jax.jit(lambda x, c: ball_query(x, c, r, k)), (xyz, centres)),
        f"3nn_interp {s}->{xyz.shape[1]}": (jax.jit(three_nn_interpolate), (xyz, centres, feats)),
    }
    rows = []
    for name, (fn, a) in fns.items():
        jax.block_until_ready(fn(*a))
        times = []
        for i in range(warmup + steps):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*a))
            if i >= warmup:
                times.append(time.perf_counter() - t0)
        rows.append((name, _median_ms(times)))
    return rows


def bench_torch(cfg, train, batch_np, steps, warmup):
    import torch  # noqa: F401  (ImportError handled by the caller)
    from torch_pointnet2 import make_torch_train_step

    device = "cuda" if torch.cuda.is_available() else "cpu"
    torch.set_float32_matmul_precision("high")  # TF32, like JAX's default on GPU
    batch = {k: torch.from_numpy(v).to(device) for k, v in batch_np.items()}
    batch["contact_idx"] = batch["contact_idx"].long()
    model, step = make_torch_train_step(cfg, train, device)

    def sync():
        if device == "cuda":
            torch.cuda.synchronize()

    def timed(fn):
        times, out = [], None
        for i in range(warmup + steps):
            sync()
            t0 = time.perf_counter()
            out = fn()
            sync()
            if i >= warmup:
                times.append(time.perf_counter() - t0)
        return times, out

    if device == "cuda":
        torch.cuda.reset_peak_memory_stats()
    times, loss = timed(lambda: step(batch))
    peak = torch.cuda.max_memory_allocated() / GiB if device == "cuda" else None
    rows = [dict(framework="torch", what="train", median_ms=_median_ms(times), compile_s=None,
                 loss=float(loss), peak_gib=peak, xla_temp_gib=None)]

    def infer():
        with torch.no_grad():
            xyz = batch["xyz"]
            feats = model.backbone(xyz, torch.cat([xyz, batch["flag"][..., None]], -1))
            x = torch.cat([feats, model.point_encoder(xyz)], -1)
            return torch.sigmoid(model.affordance_head(x)[..., 0])

    if device == "cuda":
        torch.cuda.reset_peak_memory_stats()
    times, _ = timed(infer)
    peak = torch.cuda.max_memory_allocated() / GiB if device == "cuda" else None
    rows.append(dict(framework="torch", what="infer", median_ms=_median_ms(times),
                     compile_s=None, loss=None, peak_gib=peak, xla_temp_gib=None))
    name = torch.cuda.get_device_name(0) if device == "cuda" else "cpu"
    model = step = batch = None  # drop the references (the closures above are done with them)
    if device == "cuda":
        torch.cuda.empty_cache()  # hand the memory back before JAX runs
    return rows, f"{device}:{name} (torch {torch.__version__})"


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--points", type=int, default=8192)
    ap.add_argument("--steps", type=int, default=20, help="timed steps (median reported)")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--n-aff", type=int, default=100, help="proposals per affordance target")
    ap.add_argument("--affordance-points", type=int, default=0,
                    help="random object points per cloud the affordance also trains at (training's default: 4); "
                         "0 = the contact point only, as the PyTorch mirror does")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes: runs on CPU in < 1 min")
    ap.add_argument("--no-torch", action="store_true")
    ap.add_argument("--components", action="store_true",
                    help="also time the JAX FPS / ball query / 3-NN primitives alone")
    ap.add_argument("--staged", action="store_true",
                    help="also time the separate-backbone stages of train --schedule staged (JAX)")
    ap.add_argument("--json", default=None, help="also write the results here")
    args = ap.parse_args(argv)

    if args.smoke:
        cfg = ModuleNetConfig.smoke("grasp")
        args.batch, args.points = min(args.batch, 4), min(args.points, 128)
        args.steps, args.warmup, args.n_aff = min(args.steps, 3), 1, min(args.n_aff, 8)
    else:
        cfg = ModuleNetConfig(action="grasp")
    train = L.TrainConfig(n_affordance_samples=args.n_aff, affordance_points=args.affordance_points)
    batch_np = make_batch_np(args.batch, args.points)

    rows, devices, torch_note = [], {}, None
    if args.no_torch:
        torch_note = "torch skipped (--no-torch)"
    else:
        try:
            t_rows, devices["torch"] = bench_torch(cfg, train, batch_np, args.steps, args.warmup)
            rows += t_rows
        except ImportError as e:
            torch_note = f"torch skipped: not installed ({e})"
        except Exception as e:  # e.g. CUDA out of memory: report, keep the JAX numbers
            import traceback
            traceback.print_exc()
            torch_note = f"torch failed: {type(e).__name__}: {str(e).splitlines()[0][:200]}"
    j_rows, devices["jax"] = bench_jax(cfg, train, batch_np, args.steps, args.warmup)
    if args.staged:
        j_rows += bench_staged(cfg, train, batch_np, args.steps, args.warmup)
    rows = j_rows + rows
    for r in rows:
        r["samples_per_s"] = args.batch / (r["median_ms"] / 1e3)

    print(f"jax {jax.__version__} on {devices['jax']}" +
          (f"; torch on {devices['torch']}" if "torch" in devices else ""))
    print(f"grasp module, batch {args.batch} x {args.points} points, "
          f"{args.n_aff} proposals/affordance target, median of {args.steps} steps"
          + (" [SMOKE sizes]" if args.smoke else ""))
    hdr = f"{'framework':<9} {'timed':<10} {'median ms':>10} {'samples/s':>10} " \
          f"{'peak GiB':>9} {'XLA tmp GiB':>11} {'compile s':>9} {'loss':>8}"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['framework']:<9} {r['what']:<10} {r['median_ms']:>10.2f} "
              f"{r['samples_per_s']:>10.1f} {_fmt(r['peak_gib'], '9.2f')} "
              f"{_fmt(r['xla_temp_gib'], '11.2f')} {_fmt(r['compile_s'], '9.1f')} "
              f"{_fmt(r['loss'], '8.3f')}")
    if torch_note:
        print(torch_note)
    components = bench_components(batch_np, args.steps, args.warmup, cfg) if args.components else []
    for name, ms in components:
        print(f"jax component (forward) {name:<28} {ms:8.2f} ms")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(args=vars(args), devices=devices, jax_version=jax.__version__,
                           torch_note=torch_note, rows=rows, components=dict(components)),
                      f, indent=2)
    return rows


if __name__ == "__main__":
    main()
