"""Where the collector's time goes: its first batch stage by stage, then one steady batch.

Builds the collector's own worlds (default categories and scenes of `--task`) from cold and
times, each on its own: loading the objects, building the worlds (models, `mjx.put_model`,
stacking), then each jitted program (the sampler of all scenes, the shared simulator, the cameras)
called twice: the first call's wall time with the tracing, lowering and XLA compile seconds
JAX reports inside it (`jax.monitoring`), the second call's run alone. A second batch is then timed
by the collector's steps (host batch choice, sampling, simulation, acceptance), so the share
of host work in a steady batch shows. Compile figures are without the persistent cache.

  python bench/bench_first_batch.py --batch 16
  python bench/bench_first_batch.py --task grasp --batch 4096 --json out/first_batch.json
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford import collect as C  # noqa: E402
from mjx_preafford.config import CollectConfig  # noqa: E402
from mjx_preafford.world import SceneMix, build_worlds, load_objects  # noqa: E402


_EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace_s",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
           "/jax/core/compile/backend_compile_duration": "compile_s"}
_seen: dict = {}


def _listen(event: str, duration: float, **_) -> None:
    if event in _EVENTS:
        _seen[_EVENTS[event]] = _seen.get(_EVENTS[event], 0.0) + duration


def _stage(rows: list, name: str, fn, *args):
    """Runs fn(*args) to completion; one row with its wall time and the tracing, lowering and
    XLA compile seconds JAX reported inside it (jax.monitoring)."""
    _seen.clear()
    t = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    rows.append(dict(stage=name, wall_s=time.perf_counter() - t, **{k: _seen.get(k, 0.0) for k in _EVENTS.values()}))
    print(f"{name}: {rows[-1]['wall_s']:.2f} s (compile {rows[-1]['compile_s']:.2f} s)", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=["grasp", "pregrasp"], default="grasp")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--instances", type=int, default=CollectConfig.instances)
    ap.add_argument("--precompile", type=int, default=0, metavar="THREADS",
                    help="compile the sampler and the simulator ahead of the first batch in this many host "
                         "threads (SceneMix.precompile); 0: each compiles at its first call")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    info = header(f"collector stages, {args.task}, batch {args.batch}, precompile threads {args.precompile}")
    cfg = CollectConfig(task=args.task, batch=args.batch, instances=args.instances, progress=False).validate()
    cats = cfg.category_list()
    jax.monitoring.register_event_duration_secs_listener(_listen)
    rows: list[dict] = []
    t0 = time.perf_counter()
    objects = _stage(rows, "load objects", load_objects, cfg, cats)
    mix = _stage(rows, "build worlds (models, put_model, stacking)",
                 lambda: SceneMix(build_worlds(cfg, objects, cats)))
    if args.precompile:
        seconds = _stage(rows, f"precompile sampler + simulator, {args.precompile} thread(s)", mix.precompile,
                         cfg.batch, args.precompile)
        print("precompile seconds per program:", seconds)
    quotas = C.Quotas(cfg, cats)
    counts = quotas.empty()
    rng = np.random.default_rng([0, 0])
    scene_ids, ids = C.choose_batch(rng, mix, quotas, counts, cfg.batch)
    key = jax.random.key(0)
    for call in ("first call", "second call"):  # first: trace + lower + compile + run; second: run alone
        ep, _ = _stage(rows, f"sampler, all scenes: {call}", mix.sample, key, scene_ids, ids)
    for call in ("first call", "second call"):  # through the collector's path (mix.simulate)
        out = _stage(rows, f"simulator: {call}", mix.simulate, ep, scene_ids)
    for call in ("first call", "second call"):
        _stage(rows, f"cameras: {call}", mix.cameras, jax.random.fold_in(key, 1), out.object_pos_before)
    rows.append(dict(stage="all stages above (second calls included)", wall_s=time.perf_counter() - t0))

    # A steady batch, by the collector's own steps (everything compiled now).
    steady: list[dict] = []
    t1 = time.perf_counter()
    plan = _stage(steady, "steady: quota plan (host)", quotas.plan, counts)
    scene_ids, ids = _stage(steady, "steady: choose batch (host)",
                            lambda: C.choose_batch(np.random.default_rng([0, 1]), mix, quotas, counts, cfg.batch, plan))
    k1 = jax.random.fold_in(key, 1)
    ep, _ = _stage(steady, "steady: sample (device + transfer)", mix.sample, k1, scene_ids, ids)
    out = _stage(steady, "steady: simulate (device)", mix.simulate, ep, scene_ids)
    rec = _stage(steady, "steady: whole run_batch (sample + simulate + cameras, to host)",
                 lambda: C.run_batch(mix, cfg, jax.random.fold_in(key, 2), scene_ids, ids))
    _stage(steady, "steady: accept (host)", C.accept, rec, quotas, counts, mix, plan)
    rows += steady
    rows.append(dict(stage="steady stages above (run_batch repeats sample + simulate)",
                     wall_s=time.perf_counter() - t1))
    print_table(rows, ["stage", "wall_s", "trace_s", "lower_s", "compile_s"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
