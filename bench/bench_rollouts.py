"""Push and grasp rollouts/s in MJX against MuJoCo C on all CPU cores of the same machine.

Episodes come from the collector's own samplers (edge scene: objects free or overhanging the
edge; grasps on the surface, pushes at the sides). For each primitive, collision representation ("boxes": one shared program per box count;
"hulls": convex meshes, one program per object), object signature (1, 4 or 8 collision geoms:
phone, bottle, pot) and batch size: the compile time of the program, the median run time,
rollouts/s and env-steps/s; MuJoCo C (`mujoco.rollout`, one thread per core) replays the first
`--c-episodes` of the same episodes for its rollouts/s; label agreement between the two.

  python bench/bench_rollouts.py --smoke                        # CPU check, tiny
  python bench/bench_rollouts.py --json out/rollouts.json       # GPU sweep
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
from mjx_preafford.sim import Episodes  # noqa: E402
from mjx_preafford.data.world import build_world  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402

CATEGORY_FOR_GEOMS = {1: "phone", 4: "bottle", 8: "pot"}
TOP = 0.75


def build(geoms: int, representation: str, instances: int, primitive: str, category: str | None = None,
          max_contacts: int = CollectConfig.max_contacts):
    """The collector's world for the edge scene: objects of one signature, its simulator and
    its samplers (placements free or overhanging the edge; grasps on the surface, pushes)."""
    cat = category or CATEGORY_FOR_GEOMS[geoms]
    n = instances if representation == "boxes" else 1
    cfg = CollectConfig(engine="mjx", task="grasp" if primitive == "grasp" else "pregrasp", scenes=("edge",), categories=(cat,),
                        instances=n, representation=representation, signature=geoms, max_contacts=max_contacts)
    objs = [make_object(cat, s) for s in range(n)]
    return build_world("edge", objs, cfg, (cat,))


def episodes(world, batch: int, seed: int) -> Episodes:
    ids = np.random.default_rng(seed).integers(0, len(world.objects), batch).astype(np.int32)
    ep, *_ = world.sample(jax.random.key(seed), jnp.asarray(ids))
    return ep


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batches", type=int, nargs="+", default=[1024, 4096, 16384])
    ap.add_argument("--geoms", type=int, nargs="+", default=[1, 4, 8])
    ap.add_argument("--representations", nargs="+", default=["boxes", "hulls"])
    ap.add_argument("--primitives", nargs="+", default=["push", "grasp"])
    ap.add_argument("--instances", type=int, default=8, help="objects per boxes bank")
    ap.add_argument("--max-contacts", type=int, nargs="+", default=[CollectConfig.max_contacts],
                    help="MJX contact caps to compare (0 = every candidate slot)")
    ap.add_argument("--category", default=None, help="object category instead of phone / bottle / pot "
                    "(its part count must fit each --geoms); e.g. can or mug for informative grasp labels")
    ap.add_argument("--c-episodes", type=int, default=512, help="episodes MuJoCo C replays per config")
    ap.add_argument("--max-batch-hulls", type=int, default=4096, help="largest batch timed for hulls")
    ap.add_argument("--budget-s", type=float, default=1e9, help="skip configs once this much time has passed")
    ap.add_argument("--smoke", action="store_true", help="tiny CPU run")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.smoke:
        args.batches, args.geoms, args.c_episodes, args.instances = [8], [1], 8, 2
    info = header("push/grasp rollouts: MJX vs MuJoCo C")
    start, rows = time.perf_counter(), []
    configs = [(r, g, p, mc) for r in args.representations for g in args.geoms for p in args.primitives
               for mc in args.max_contacts]
    for representation, geoms, primitive, max_contacts in configs:
        world = build(geoms, representation, args.instances, primitive, args.category, max_contacts)
        sim, models = world.sim, world.models
        for batch in args.batches:
            if representation == "hulls" and batch > args.max_batch_hulls:
                continue
            if time.perf_counter() - start > args.budget_s:
                print(f"# skipped {primitive}/{representation}/{geoms}/{batch}: time budget", flush=True)
                continue
            ep = episodes(world, batch, seed=batch + geoms)
            fn = sim.shared.push_program if primitive == "push" else sim.shared.grasp_program  # jitted
            ep_shared = sim.shift(ep)
            t0 = time.perf_counter()
            compiled = fn.lower(ep_shared).compile()
            compile_s = time.perf_counter() - t0
            jax.block_until_ready(compiled(ep_shared))
            runs = []
            for _ in range(2 if batch >= 8192 else 3):
                t0 = time.perf_counter()
                out = jax.block_until_ready(compiled(ep_shared))
                runs.append(time.perf_counter() - t0)
            run_s = float(np.median(runs))
            n_steps = sim.settle_steps + (sim.push_steps if primitive == "push" else sim.grasp_steps)
            nc = min(batch, args.c_episodes)
            ep_c = jax.tree_util.tree_map(lambda x: np.asarray(x)[:nc], ep)
            timing = {}
            ref = c_outcomes(sim, models, ep_c, primitive, timings=timing)
            key = "fell" if primitive == "push" else "success"
            mine = np.asarray(getattr(out, key))[:nc]
            valid = ~np.asarray(out.invalid)[:nc] & ~np.asarray(ref.invalid)
            agree = float((mine[valid] == np.asarray(getattr(ref, key))[valid]).mean()) if valid.any() else None
            c_rate = nc / timing["rollout_s"]
            # Shared-program boxes against the faithful hulls: the same episodes of
            # instance 0 labelled by MuJoCo C on the hull model.
            vs_hulls = None
            if representation == "boxes":
                hull_world = build(geoms, "hulls", 1, primitive, args.category)
                hull_models, hull_sim = hull_world.models, hull_world.sim
                rows0 = np.flatnonzero(np.asarray(ep_c.object_id) == 0)
                if len(rows0):
                    ep0 = jax.tree_util.tree_map(lambda x: np.asarray(x)[rows0], ep_c)
                    ref_h = c_outcomes(hull_sim, hull_models, ep0, primitive)
                    ok = ~np.asarray(out.invalid)[:nc][rows0] & ~np.asarray(ref_h.invalid)
                    if ok.any():
                        vs_hulls = float((mine[rows0][ok] == np.asarray(getattr(ref_h, key))[ok]).mean())
            row = dict(primitive=primitive, repr=representation, geoms=geoms, max_contacts=max_contacts,
                       batch=batch,
                       steps=n_steps, compile_s=compile_s, run_s=run_s, rollouts_per_s=batch / run_s,
                       env_steps_per_s=batch * n_steps / run_s, c_rollouts_per_s=c_rate,
                       speedup=(batch / run_s) / c_rate, label=key,
                       rate=float(np.asarray(getattr(out, key)).mean()), agreement=agree,
                       agreement_vs_hulls_c=vs_hulls,
                       invalid=float(np.asarray(out.invalid).mean()))
            rows.append(row)
            print(row, flush=True)
    print()
    print_table(rows, ["primitive", "repr", "geoms", "max_contacts", "batch", "compile_s", "run_s", "rollouts_per_s",
                       "env_steps_per_s", "c_rollouts_per_s", "speedup", "label", "rate", "agreement",
                       "agreement_vs_hulls_c", "invalid"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
