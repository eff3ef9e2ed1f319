"""Wall time of `collect` (compile included) for the grasp and pre-grasp datasets.

First compiles every scene's programs (one warm-up batch per scene, timed as `compile_s`),
then runs the real collector into a temporary folder with the default categories and scenes
until its quotas (default 10k successes + 30k failures) are met or `--time-limit` passes
(steady state: every program already compiled), and reports the steady episodes/s and
records/s and the time to the target: compile + collection, measured when the quotas were met,
else compile + target / steady record rate (marked extrapolated). MuJoCo C on
all cores replays `--c-episodes` of the same kind of episodes for comparison.

  python bench/bench_collect.py --smoke
  python bench/bench_collect.py --json out/collect.json
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford import collect as C  # noqa: E402
from mjx_preafford.config import CollectConfig  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402


def run(task: str, args) -> dict:
    out = tempfile.mkdtemp(prefix=f"bench_{task}_")
    cfg = CollectConfig(task=task, out=__import__("pathlib").Path(out), batch=args.batch, successes=args.successes,
                        failures=args.failures, scenes=tuple(args.scenes), instances=args.instances, progress=False,
                        max_batches=args.max_batches)
    orig = C.run_batch
    # Compile first: one warm-up batch per scene (not stored), so the timed run is steady state.
    from mjx_preafford.world import build_worlds, load_objects
    t0 = time.perf_counter()
    cats = cfg.category_list()
    worlds = build_worlds(cfg.validate(), load_objects(cfg, cats), cats)
    for w in worlds.values():
        orig(w, cfg, jax.random.key(12345), np.resize(np.arange(len(w.objects), dtype=np.int32), cfg.batch))
    compile_s = time.perf_counter() - t0
    deadline = time.perf_counter() + args.time_limit
    orig_accept = C.accept

    def accept(*a, **k):  # stop cleanly at the time limit: the quotas then read as filled
        keep = orig_accept(*a, **k)
        if time.perf_counter() > deadline:
            raise TimeoutError
        return keep

    C.accept = accept
    t0 = time.perf_counter()
    try:
        C.collect(cfg)
        stopped = False
    except TimeoutError:
        stopped = True
    finally:
        C.accept = orig_accept
    wall = time.perf_counter() - t0
    from mjx_preafford.dataset import open_dataset
    ds = open_dataset(out)
    n = len(ds)
    episodes = ds.manifest["counts"]["episodes"] if ds.manifest.get("counts") else 0
    rate = n / wall if wall and n else None
    target = args.successes + args.failures
    done = not stopped and n >= target
    row = dict(task=task, batch=args.batch, scenes=len(worlds), compile_s=compile_s, records=n, episodes=episodes,
               wall_s=wall, episodes_per_s=episodes / wall if wall else None, records_per_s=rate,
               time_to_target_s=compile_s + wall if done else (compile_s + target / rate if rate else None),
               extrapolated=not done)
    # MuJoCo C on all cores, same kind of episodes (the last world's sampler).
    from mjx_preafford.world import _CACHE
    world = [w for k, w in _CACHE.items() if k[5] == task][0]
    ids = np.random.default_rng(0).integers(0, len(world.objects), args.c_episodes).astype(np.int32)
    ep, _ = world.sample(jax.random.key(0), jax.numpy.asarray(ids))
    ep = jax.tree_util.tree_map(np.asarray, ep)
    timing = {}
    c_outcomes(world.sim, world.models, ep, "grasp" if task == "grasp" else "push", timings=timing)
    row["c_episodes_per_s"] = args.c_episodes / timing["rollout_s"]
    row["speedup"] = row["episodes_per_s"] / row["c_episodes_per_s"] if row["episodes_per_s"] else None
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["grasp", "pregrasp"])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--successes", type=int, default=10_000)
    ap.add_argument("--failures", type=int, default=30_000)
    ap.add_argument("--scenes", nargs="+", default=["edge", "wall", "slope", "slot"])
    ap.add_argument("--instances", type=int, default=10)
    ap.add_argument("--max-batches", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=120.0, help="per task, seconds, compile included")
    ap.add_argument("--c-episodes", type=int, default=256)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.smoke:
        args.batch, args.successes, args.failures, args.scenes = 8, 2, 4, ["edge"]
        args.instances, args.max_batches, args.c_episodes, args.time_limit = 1, 2, 8, 300.0
    info = header("collection wall time")
    rows = [run(t, args) for t in args.tasks]
    print_table(rows, ["task", "batch", "scenes", "compile_s", "records", "episodes", "wall_s", "episodes_per_s",
                       "records_per_s", "time_to_target_s", "extrapolated", "c_episodes_per_s", "speedup"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
