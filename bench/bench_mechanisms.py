"""Do the pre-grasp mechanisms happen under the project's own pushes? Per feature x hard
category, in MuJoCo C (no GPU):

  1. `--pushes` toward-feature pushes drawn by the pre-grasp collector's own samplers
     (`World.sample`: the object flat at a uniform gap from the feature, a push whose mode is
     "toward the feature"; the other mode is drawn too and dropped), simulated;
  2. for each state before and after the push, the collector's grasp sampler
     (`World.grasp_actions`: rim pinches for hard objects) draws `--grasps` grasps (16), all
     simulated: the state is graspable if the best of them succeeds.

Printed per cell: valid pushes, the share of pushes that are safe, keep the object on the table
and reach a graspable state ("reach"), and the grasp success before and after (share of graspable
states, and the mean success of single grasps); in the multi scene also the reach by the
feature each push went toward. Then per hard category the same for the object
lying flat in the open (the edge scene's table centre, no feature within reach).

  python bench/bench_mechanisms.py --pushes 32 --scenes edge slot           # quick look
  python bench/bench_mechanisms.py --json out/mechanisms.json               # the BENCHMARKS.md table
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
from mjx_preafford.sim.mechanisms import best_of, toward_pushes  # noqa: E402
from mjx_preafford.objects import categories  # noqa: E402
from mjx_preafford.sim.placement import FEATURES  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402
from mjx_preafford.data.world import build_worlds, load_objects  # noqa: E402

OPEN_HALF = 0.15  # m: a flat object "in the open" has its centre within this of the table centre


def cell(world, category: str, n: int, grasps: int, key, nthread=None) -> dict:
    """One feature x category cell (module doc)."""
    k_push, k_before, k_after = jax.random.split(key, 3)
    ep, feature = toward_pushes(world, category, n, k_push, with_feature=True)
    push = c_outcomes(world.sim, world.models, ep, "push", nthread)
    valid = ~np.asarray(push.invalid)
    safe = valid & ~np.asarray(push.unsafe) & ~np.asarray(push.fell)
    before, single_before, _ = best_of(world, ep.object_id, push.object_pos_before, push.object_quat_before,
                                       grasps, k_before, nthread)
    after, single_after, _ = best_of(world, ep.object_id, push.object_pos_after, push.object_quat_after, grasps,
                                     k_after, nthread)
    nv = max(int(valid.sum()), 1)
    # Per feature where the scene has several (multi): reach over that feature's valid pushes.
    split = {} if len(world.features.features) < 2 else {
        f"reach_{name}": float((safe & after)[valid & (feature == FEATURES.index(name))].mean())
        if (valid & (feature == FEATURES.index(name))).any() else None for name in world.features.features}
    return dict(cell=f"{world.scene}/{category}", pushes=int(valid.sum()), **split,
                unsafe=float(np.asarray(push.unsafe)[valid].mean()) if valid.any() else 0.0,
                fell=float(np.asarray(push.fell)[valid].mean()) if valid.any() else 0.0,
                reach=float((safe & after).sum() / nv),
                before_best=float(before[valid].mean()) if valid.any() else 0.0,
                after_best=float(after[valid].mean()) if valid.any() else 0.0,
                before_single=float(single_before[valid].mean()) if valid.any() else 0.0,
                after_single=float(single_after[safe].mean()) if safe.any() else 0.0)


def open_table(world, category: str, n: int, grasps: int, key, nthread=None) -> dict:
    """The category lying flat in the open: pre-grasp placements (flat, feature-free
    orientation) moved to within OPEN_HALF of the centre of the edge scene's flat table."""
    k_pose, k_xy, k_grasp = jax.random.split(key, 3)
    rng = np.random.default_rng(int(jax.random.randint(k_pose, (), 0, 2**31 - 1)))
    ids = jnp.asarray(rng.choice(world.objects_of[category], n).astype(np.int32))
    ep, *_ = world.sample(k_pose, ids)
    pos = np.array(ep.object_pos)
    pos[:, :2] = np.asarray(jax.random.uniform(k_xy, (n, 2), minval=-OPEN_HALF, maxval=OPEN_HALF))
    best, single, valid = best_of(world, np.asarray(ids), pos, np.asarray(ep.object_quat), grasps, k_grasp, nthread)
    return dict(cell=f"open/{category}", states=n, open_best=float(best.mean()),
                open_single=float(single[valid > 0].mean()) if (valid > 0).any() else 0.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pushes", type=int, default=256, help="toward-feature pushes per cell")
    ap.add_argument("--grasps", type=int, default=16, help="grasps per state (its best decides)")
    ap.add_argument("--scenes", nargs="+", default=["edge", "slot", "slope", "wall"])
    ap.add_argument("--categories", nargs="+", default=None, help="default: the seen hard categories")
    ap.add_argument("--instances", type=int, default=4, help="procedural instances per category")
    ap.add_argument("--open", type=int, default=None, help="flat-in-the-open states per category "
                    "(default: --pushes; 0: skip)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.pushes < 1 or args.grasps < 1:
        ap.error(f"--pushes and --grasps must be positive, got {args.pushes} and {args.grasps}")
    cats = tuple(args.categories or categories("train", "hard"))
    info = header("pre-grasp mechanisms under the collector's toward-feature pushes (MuJoCo C)")
    cfg = CollectConfig(task="pregrasp", scenes=tuple(args.scenes), instances=args.instances, categories=cats,
                        engine="c")
    objects = load_objects(cfg, cats)
    worlds = build_worlds(cfg, objects, cats)
    rows, t0 = [], time.perf_counter()
    key = jax.random.key(args.seed)
    for s, world in worlds.items():
        for j, c in enumerate(cats):
            r = cell(world, c, args.pushes, args.grasps, jax.random.fold_in(key, 100 * len(rows) + j), args.threads)
            rows.append(r)
            print(f"{r['cell']:16s} pushes {r['pushes']:4d} reach {r['reach']:.3f} before {r['before_best']:.3f} "
                  f"after {r['after_best']:.3f}  ({time.perf_counter() - t0:.0f} s)", flush=True)
    cols = ["cell", "pushes", "unsafe", "fell", "reach", "before_best", "after_best", "before_single", "after_single"]
    print_table(rows, cols)
    split = [r for r in rows if "reach_edge" in r]
    if split:  # the multi scene's reach by the feature each push went toward
        print()
        print_table(split, ["cell"] + [f"reach_{f}" for f in FEATURES])
    n_open = args.pushes if args.open is None else args.open
    open_rows = []
    if n_open > 0:
        w_open = worlds.get("edge") or build_worlds(cfg, objects, cats, scenes=("edge",))["edge"]
        for j, c in enumerate(cats):
            open_rows.append(open_table(w_open, c, n_open, args.grasps, jax.random.fold_in(key, 10_000 + j),
                                        args.threads))
        print()
        print_table(open_rows, ["cell", "states", "open_best", "open_single"])
    print(f"\nC time {time.perf_counter() - t0:.0f} s")
    write_json(args.json, info, rows + open_rows)


if __name__ == "__main__":
    main()
