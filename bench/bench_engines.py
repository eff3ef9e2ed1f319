"""The three physics engines on the same collector episodes: warp (MJX's Warp implementation),
mjx (MJX's JAX implementation) and c (MuJoCo C, `mujoco.rollout` on every host core).

For each primitive (push, grasp), object signature (1, 4, 8 boxes: phone, bottle, pot in the
edge scene, `--instances` objects per bank) and batch size (4096 and 16384 by default):
compile time (XLA lower + compile; `first_s` is the first call, which for warp also loads or
builds its kernels), the median run time, episodes/s and physics steps/s (batch x steps per
episode / run time), MuJoCo C's episodes/s on the first `--c-episodes` of the same episodes
(rollout time alone, all host cores), each engine's speed-up over C, and label agreement
(push: fell, unsafe, invalid; grasp: success, invalid) of warp with mjx and of both with C.
Episodes come from the collector's samplers (World.sample: engine-free, so every engine runs
the very same episodes). Benchmarks print tables and never assert.

  python bench/bench_engines.py --smoke                                   # CPU check, tiny (minutes: Warp's CPU backend compiles slowly)
  python bench/bench_engines.py --batches 4096 --json out/engines_4096.json     # GPU
  python bench/bench_engines.py --batches 16384 --json out/engines_16384.json   # GPU, a second call

On the GPU machine (no package index; one call carries at most 64 MiB) warp-lang comes in two
calls staged by `../shared/tools/device-warp` (read its header): once on this machine,
`../shared/tools/device-warp` (writes .warp/a and .warp/b; add "/.warp/" to .git/info/exclude)
and `../shared/tools/device-wheels .whl -- $(cat bench/gpu-wheels.txt)`. The wheels (~47 MB)
and part a (42 MB) or b (38 MB) exceed one call's 64 MiB together, so split the wheels: mujoco's
(27 MB) into .whl/p2, the rest into .whl/p1 (the viewer's pyopengl, glfw and websockets are not
needed). Then, on one warm machine, two calls in a row (a machine idle for ~30 s goes back and
loses what the first call staged):

  call 1, carry [".whl/p1", ".warp/a"]:
    mkdir -p $HOME/warpstage && cp .warp/a/* $HOME/warpstage/ && bash bench/run_gpu.sh install
  call 2, carry [".whl/p2", ".warp/b"]:
    cp .warp/b/* $HOME/warpstage/ && bash bench/run_gpu.sh engines

`run_gpu.sh` adds each call's wheels to /tmp/site, finds $HOME/warpstage once both parts are
there, unpacks warp into $HOME/site and puts both on PYTHONPATH; a third call on the same warm
machine needs no carry (`ENGINES_ARGS="--batches 16384" bash bench/run_gpu.sh engines`). Without warp-lang the warp rows
are skipped with a note and mjx and c still run. The trimmed wheel has no CPU compiler
(warp-clang.so): on the GPU machine Warp compiles its kernels with NVRTC, on first use (first_s).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford.data.config import CollectConfig  # noqa: E402
from mjx_preafford.objects import make_object  # noqa: E402
from mjx_preafford.sim import warp_engine  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402
from mjx_preafford.data.world import build_world  # noqa: E402

CATEGORY_FOR_GEOMS = {1: "phone", 4: "bottle", 8: "pot"}
LABELS = {"push": ("fell", "unsafe", "invalid"), "grasp": ("success", "invalid")}


def build(engine: str, geoms: int, instances: int, primitive: str):
    """The collector's edge-scene world of one signature for `engine` (objects 0..instances-1)."""
    cat = CATEGORY_FOR_GEOMS[geoms]
    cfg = CollectConfig(engine=engine, task="grasp" if primitive == "grasp" else "pregrasp", scenes=("edge",),
                        categories=(cat,), instances=instances, signature=geoms)
    return build_world("edge", [make_object(cat, s) for s in range(instances)], cfg, (cat,))


def episodes(world, batch: int, seed: int):
    ids = np.random.default_rng(seed).integers(0, len(world.objects), batch).astype(np.int32)
    ep, *_ = world.sample(jax.random.key(seed), jnp.asarray(ids))
    return jax.tree_util.tree_map(np.asarray, ep)


def time_program(world, ep, primitive: str, repeats: int) -> tuple[dict, object]:
    """Compile and run a jitted engine's program on ep as the collector does (Simulator.compile
    ahead of time, then calls of the jitted program, which reuse it). -> (timings, outcomes as
    numpy)."""
    sim = world.sim.shared
    program = sim.push_program if primitive == "push" else sim.grasp_program
    placed = jax.device_put(world.sim.shift(ep), jax.local_devices()[0])
    t0 = time.perf_counter()
    sim.compile(primitive, placed)
    compile_s = time.perf_counter() - t0
    traces = sim.traces[primitive]
    t0 = time.perf_counter()
    out = jax.block_until_ready(program(placed))
    first_s = time.perf_counter() - t0
    if sim.traces[primitive] != traces:
        print(f"# {primitive}: the first call traced again (first_s includes a compile)", flush=True)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(program(placed))
        runs.append(time.perf_counter() - t0)
    return dict(compile_s=compile_s, first_s=first_s, run_s=float(np.median(runs))), jax.tree_util.tree_map(np.asarray, out)


def agreement(a, b, labels, n: int) -> dict:
    """Share of the first n episodes on which outcome sets a and b give each label."""
    return {f: float((np.asarray(getattr(a, f))[:n] == np.asarray(getattr(b, f))[:n]).mean()) for f in labels}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batches", type=int, nargs="+", default=[4096, 16384])
    ap.add_argument("--geoms", type=int, nargs="+", default=[1, 4, 8])
    ap.add_argument("--primitives", nargs="+", default=["push", "grasp"])
    ap.add_argument("--engines", nargs="+", default=["warp", "mjx", "c"], choices=["warp", "mjx", "c"])
    ap.add_argument("--instances", type=int, default=8, help="objects per bank")
    ap.add_argument("--c-episodes", type=int, default=4096, help="episodes MuJoCo C runs per config (its rate and the agreement)")
    ap.add_argument("--repeats", type=int, default=2, help="timed runs after the first (median)")
    ap.add_argument("--budget-s", type=float, default=1e9, help="skip configs once this much time has passed")
    ap.add_argument("--smoke", action="store_true", help="tiny CPU run: batch 4, 1 box, 2 objects")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.smoke:
        args.batches, args.geoms, args.instances, args.c_episodes, args.repeats = [4], [1], 2, 4, 1
    engines = list(args.engines)
    if "warp" in engines and not warp_engine.warp_installed():
        print(f"# warp-lang is not installed ({warp_engine.INSTALL_HINT}): warp rows skipped", flush=True)
        engines.remove("warp")
    info = header("physics engines: MJX-Warp vs MJX-JAX vs MuJoCo C")
    info["engines"] = engines
    start, rows = time.perf_counter(), []
    for primitive in args.primitives:
        for geoms in args.geoms:
            worlds = {e: build(e, geoms, args.instances, primitive) for e in engines}
            any_world = next(iter(worlds.values()))
            sim = any_world.sim
            n_steps = sim.settle_steps + (sim.push_steps if primitive == "push" else sim.grasp_steps)
            for batch in args.batches:
                if time.perf_counter() - start > args.budget_s:
                    print(f"# skipped {primitive}/{geoms}/{batch}: time budget", flush=True)
                    continue
                ep = episodes(any_world, batch, seed=batch + geoms)
                nc = min(batch, args.c_episodes)
                outs, rates = {}, {}
                for engine in engines:
                    row = dict(primitive=primitive, geoms=geoms, batch=batch, engine=engine, steps=n_steps)
                    if engine == "c":
                        ep_c = jax.tree_util.tree_map(lambda x: x[:nc], ep)
                        timing = {}
                        t0 = time.perf_counter()
                        outs["c"] = c_outcomes(sim, any_world.models, ep_c, primitive, timings=timing)
                        row.update(episodes=nc, wall_s=time.perf_counter() - t0, run_s=timing["rollout_s"],
                                   threads=os.cpu_count())
                        n = nc
                    else:
                        timing, outs[engine] = time_program(worlds[engine], ep, primitive, args.repeats)
                        row.update(episodes=batch, **timing)
                        n = batch
                    row["episodes_per_s"] = n / row["run_s"]
                    row["steps_per_s"] = n * n_steps / row["run_s"]
                    row["invalid"] = float(np.asarray(outs[engine].invalid)[:n].mean())
                    row["label_rate"] = float(np.asarray(getattr(outs[engine], LABELS[primitive][0]))[:n].mean())
                    rates[engine] = row["episodes_per_s"]
                    rows.append(row)
                for row in rows[-len(engines):]:
                    e = row["engine"]
                    row["vs_c"] = rates[e] / rates["c"] if "c" in rates else None
                    if e != "c" and "c" in outs:
                        row["agree_c"] = agreement(outs[e], outs["c"], LABELS[primitive], nc)
                    if e == "warp" and "mjx" in outs:
                        row["agree_mjx"] = agreement(outs["warp"], outs["mjx"], LABELS[primitive], batch)
                    print(row, flush=True)
    print()
    for row in rows:  # one column per agreement for the table: the lowest label's
        for k in ("agree_c", "agree_mjx"):
            if isinstance(row.get(k), dict):
                row[k + "_min"] = min(row[k].values())
    print_table(rows, ["primitive", "geoms", "batch", "engine", "episodes", "compile_s", "first_s", "run_s",
                       "episodes_per_s", "steps_per_s", "vs_c", "agree_mjx_min", "agree_c_min", "label_rate", "invalid"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
