"""Wall time of `collect` (compile included) for the grasp and pre-grasp datasets.

Runs the real collector from cold (nothing compiled) into a temporary folder with the default
categories and scenes until its quotas (default 10k successes + 30k failures) are met or
`--time-limit` passes. Reports the wall time (compile included), the first batch's time
(compile + one batch; all scenes share one program), the steady episodes/s of the later
batches, and per (category, scene) cell the episodes tried and the success rate. When the time
limit stops the run first, the time to the target is estimated (marked so) from the measured
steady rate and each cell's measured label rates: the episodes a cell still needs are its
missing successes / its success rate (or missing failures / failure rate), summed over cells.
MuJoCo C on all cores replays `--c-episodes` of the same kind of episodes for comparison, and
the time C would take for the run's episodes is derived from that rate (physics alone).

  python bench/bench_collect.py --smoke
  python bench/bench_collect.py --json out/collect.json
"""

from __future__ import annotations

import argparse
import os
import pathlib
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


def run(task: str, args) -> tuple[dict, list[dict]]:
    out = tempfile.mkdtemp(prefix=f"bench_{task}_")
    cfg = CollectConfig(task=task, out=pathlib.Path(out), batch=args.batch, successes=args.successes,
                        failures=args.failures, scenes=tuple(args.scenes), instances=args.instances, progress=False,
                        max_batches=args.max_batches, max_contacts=args.max_contacts)
    t_start = time.perf_counter()
    deadline = t_start + args.time_limit
    stamps, live = [], {}  # batch end times; the collector's in-memory counts (per-cell tried / seen)
    orig_accept = C.accept

    def accept(rec, quotas, counts, world, scene):  # stop cleanly at the time limit
        keep = orig_accept(rec, quotas, counts, world, scene)
        live["counts"] = counts  # includes the batch a timeout leaves uncommitted
        stamps.append(time.perf_counter())
        if stamps[-1] > deadline:
            raise TimeoutError
        return keep

    C.accept = accept
    try:
        summary = C.collect(cfg)
        stopped = False
    except TimeoutError:
        stopped, summary = True, None
    finally:
        C.accept = orig_accept
    wall = time.perf_counter() - t_start
    from mjx_preafford.dataset import open_dataset
    ds = open_dataset(out)
    counts = ds.manifest.get("counts") or summary or {}
    n = len(ds)
    first = stamps[0] - t_start if stamps else None
    steady = (len(stamps) - 1) * cfg.batch / (stamps[-1] - stamps[0]) if len(stamps) > 1 else None
    quotas = C.Quotas(cfg, cfg.category_list())
    cells, need = [], 0.0
    for c, sc in quotas.cells:
        seen = live["counts"]["seen"][f"{c}/{sc}"] if live else {}
        t = [live["counts"]["tried"][f"{c}/{sc}"] if live else 0, sum(seen.values()), seen.get("success", 0)]
        have = counts.get("cells", {}).get(f"{c}/{sc}", {})
        row = dict(task=task, cell=f"{c}/{sc}", episodes=t[0], valid=t[1], stored=sum(have.values()))
        if quotas.labelled:
            row["success_rate"] = t[2] / t[1] if t[1] else 0.0
        given_up = quotas.given_up_labels(counts, c, sc) if counts.get("tried") else []
        row["given_up"] = ",".join(given_up) or None
        row["episodes_still_needed"] = still_needed(quotas.target, have, t[0], t[1], t[2], given_up, quotas.budget)
        need += row["episodes_still_needed"]
        cells.append(row)
    done = not stopped and bool(counts) and quotas.done(counts)
    row = dict(task=task, batch=cfg.batch, scenes=len(cfg.scenes), max_contacts=cfg.max_contacts,
               batches=len(stamps), first_batch_s=first, records=n, episodes=counts.get("episodes"),
               invalid=counts.get("invalid"), wall_s=wall, steady_episodes_per_s=steady,
               time_to_target_s=wall if done else (wall + need / steady if steady else None), estimated=not done)
    # MuJoCo C on all cores, same kind of episodes (the edge scene's sampler).
    from mjx_preafford.world import build_worlds, load_objects
    cats = cfg.category_list()
    world = build_worlds(cfg, load_objects(cfg, cats), cats)[cfg.scenes[0]]
    ids = np.random.default_rng(0).integers(0, len(world.objects), args.c_episodes).astype(np.int32)
    ep, _ = world.sample(jax.random.key(0), jax.numpy.asarray(ids))
    ep = jax.tree_util.tree_map(np.asarray, ep)
    timing = {}
    c_outcomes(world.sim, world.models, ep, "grasp" if task == "grasp" else "push", timings=timing)
    row["c_episodes_per_s"] = args.c_episodes / timing["rollout_s"]
    row["speedup"] = steady / row["c_episodes_per_s"] if steady else None
    # The same number of episodes in MuJoCo C (physics only: no sampling, no writing, no compile).
    row["c_time_same_episodes_s"] = (counts.get("episodes") or 0) / row["c_episodes_per_s"]
    return row, cells


def still_needed(target: dict, have: dict, tried: int, valid: int, successes: int, given_up: list[str],
                 budget: float) -> float:
    """Episodes a cell still takes, from its label rates per episode tried: the slowest missing
    label that is not given up, at most the budget the collector has left for the cell (it gives
    a label up before spending more; inf: a missing label never seen, within no budget)."""
    seen = {"success": successes, "failure": valid - successes, "record": valid}
    per = [(t - have.get(lab, 0)) * tried / seen[lab] if seen[lab] else float("inf")
           for lab, t in target.items() if have.get(lab, 0) < t and lab not in given_up]
    return min(max(per, default=0.0), max(0.0, budget - tried))


def estimate_from(path: str) -> None:
    """Re-derives each task's time to its quotas from a saved --json (cells and steady rate)."""
    import json
    rows = json.load(open(path))["rows"]
    for task in [r for r in rows if "batch" in r]:
        cfg = CollectConfig(task=task["task"], scenes=tuple(CollectConfig.scenes))
        quotas = C.Quotas(cfg, cfg.category_list())
        need = 0.0
        for r in (r for r in rows if r.get("task") == task["task"] and "cell" in r):
            given_up = (r.get("given_up") or "").split(",") if r.get("given_up") else []
            if quotas.labelled:
                k = round(r["success_rate"] * r["valid"])
                have = {"success": min(k, quotas.target["success"])}
                have["failure"] = r["stored"] - have["success"]
            else:
                k, have = 0, {"record": r["stored"]}
            need += still_needed(quotas.target, have, r["episodes"], r["valid"], k, given_up, quotas.budget)
        t = task["wall_s"] + need / task["steady_episodes_per_s"]
        print(f"{task['task']}: {need:,.0f} more episodes at {task['steady_episodes_per_s']:.1f}/s -> "
              f"time to quotas ~{t:.0f} s (estimated; measured wall so far {task['wall_s']:.0f} s)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["grasp", "pregrasp"])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--successes", type=int, default=10_000)
    ap.add_argument("--failures", type=int, default=30_000)
    ap.add_argument("--scenes", nargs="+", default=["edge", "wall", "slope", "slot"])
    ap.add_argument("--instances", type=int, default=10)
    ap.add_argument("--max-batches", type=int, default=0)
    ap.add_argument("--max-contacts", type=int, default=CollectConfig.max_contacts)
    ap.add_argument("--time-limit", type=float, default=120.0, help="per task, seconds, compile included")
    ap.add_argument("--c-episodes", type=int, default=256)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--estimate-from", default=None, help="a saved --json: re-derive the time to the quotas, run nothing")
    args = ap.parse_args(argv)
    if args.estimate_from:
        return estimate_from(args.estimate_from)
    if args.smoke:
        args.batch, args.successes, args.failures, args.scenes = 8, 2, 4, ["edge"]
        args.instances, args.max_batches, args.c_episodes, args.time_limit = 1, 2, 8, 300.0
    info = header("collection wall time")
    rows, cells = [], []
    for t in args.tasks:
        row, cell_rows = run(t, args)
        rows.append(row)
        cells += cell_rows
        print(row, flush=True)
    print_table(cells, ["task", "cell", "episodes", "valid", "stored", "success_rate", "given_up", "episodes_still_needed"])
    print()
    print_table(rows, ["task", "batch", "scenes", "max_contacts", "batches", "first_batch_s", "records", "episodes",
                       "invalid", "wall_s", "steady_episodes_per_s", "time_to_target_s", "estimated",
                       "c_episodes_per_s", "speedup", "c_time_same_episodes_s"])
    write_json(args.json, info, rows + cells)


if __name__ == "__main__":
    main()
