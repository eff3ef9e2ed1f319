"""Where the collector's time goes: its first batch stage by stage, then one steady batch.

Builds the collector's own worlds (default categories and scenes of `--task`) from cold and
times, each on its own: loading the objects, building the worlds (models, `mjx.put_model`,
stacking), then each group's jitted programs (one group per box signature, `groups.py`, or one
for all objects with `--one-program`: the sampler of all scenes, the shared simulator, the
cameras), each called twice on a batch of the group's objects: the first call's wall time with
the tracing, lowering and XLA compile seconds JAX reports inside it (`jax.monitoring`), the
second call's run alone. A second batch is then timed by the collector's steps (host batch
choice, sampling, simulation, acceptance), so the share of host work in a steady batch shows.
Compile figures are without the persistent cache.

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

from mjx_preafford.data import collect as C  # noqa: E402
from mjx_preafford.data.config import CollectConfig  # noqa: E402
from mjx_preafford.data.groups import Groups  # noqa: E402
from mjx_preafford.data.world import load_objects  # noqa: E402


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
                    help="compile every group's sampler and simulator ahead of the first batch in this many "
                         "host threads (Groups.precompile); 0: each compiles at its first call")
    ap.add_argument("--one-program", action="store_true",
                    help="one program pair for all objects (--no-split-signatures) instead of one per signature")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    info = header(f"collector stages, {args.task}, batch {args.batch}, precompile threads {args.precompile}")
    cfg = CollectConfig(engine="mjx", task=args.task, batch=args.batch, instances=args.instances, progress=False,
                        split_signatures=not args.one_program).validate()
    cats = cfg.category_list()
    jax.monitoring.register_event_duration_secs_listener(_listen)
    rows: list[dict] = []
    t0 = time.perf_counter()
    objects = _stage(rows, "load objects", load_objects, cfg, cats)
    groups = _stage(rows, "build worlds of every group (models, put_model, stacking)",
                    lambda: Groups(cfg, objects, cats))
    if args.precompile:
        seconds = _stage(rows, f"precompile {2 * len(groups)} programs, {args.precompile} thread(s)",
                         groups.precompile, cfg.batch, args.precompile)
        print("precompile seconds per program:", seconds)
    key = jax.random.key(0)
    rng = np.random.default_rng([0, 0])
    for grp in groups.groups:  # a batch of each group's objects, spread over the scenes
        mix, tag = grp.mix, f"{grp.boxes}-box group ({len(grp.ids)} objects)"
        scene_ids = rng.integers(0, len(groups.scenes), cfg.batch).astype(np.int32)
        ids = grp.local[rng.choice(grp.ids, cfg.batch)]
        for call in ("first call", "second call"):  # first: trace + lower + compile + run; second: run alone
            ep, *_ = _stage(rows, f"{tag} sampler, all scenes: {call}", mix.sample, key, scene_ids, ids)
        for call in ("first call", "second call"):  # through the collector's path (mix.simulate)
            out = _stage(rows, f"{tag} simulator: {call}", mix.simulate, ep, scene_ids)
        for call in ("first call", "second call"):
            _stage(rows, f"{tag} cameras: {call}", mix.cameras, jax.random.fold_in(key, 1), out.object_pos_before)
    quotas = C.Quotas(cfg, cats)
    counts = quotas.empty()
    rows.append(dict(stage="all stages above (second calls included)", wall_s=time.perf_counter() - t0))

    # A steady batch, by the collector's own steps (everything compiled now).
    steady: list[dict] = []
    t1 = time.perf_counter()
    plan = _stage(steady, "steady: quota plan (host)", quotas.plan, counts)
    g, scene_ids, ids = _stage(steady, "steady: choose batch (host)",
                               lambda: C.choose_batch(np.random.default_rng([0, 1]), groups, quotas, counts,
                                                      cfg.batch, plan))
    grp = groups.groups[g]
    k1 = jax.random.fold_in(key, 1)
    ep, *_ = _stage(steady, "steady: sample (device + transfer)", grp.mix.sample, k1, scene_ids, grp.local[ids])
    out = _stage(steady, "steady: simulate (device)", grp.mix.simulate, ep, scene_ids)
    rec = _stage(steady, "steady: whole run_batch (sample + simulate + cameras, to host)",
                 lambda: C.run_batch(grp, cfg, jax.random.fold_in(key, 2), scene_ids, ids))
    _stage(steady, "steady: accept (host)", C.accept, rec, quotas, counts, groups, plan)
    rows += steady
    rows.append(dict(stage="steady stages above (run_batch repeats sample + simulate)",
                     wall_s=time.perf_counter() - t1))
    print_table(rows, ["stage", "wall_s", "trace_s", "lower_s", "compile_s"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
