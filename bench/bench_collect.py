"""Wall time of `collect` (compile included) for the grasp and pre-grasp datasets.

Runs the real collector from cold (nothing compiled) into a temporary folder with the default
categories and scenes until its quotas (default 10k successes + 30k failures) are met or
`--time-limit` passes. Reports the wall time (compile included), the first batch's time
(compile of every program + one batch; all scenes share a program pair per box-signature group,
or one for all objects with `--one-program`), the steady episodes/s of the later batches (of
every group, as the run interleaves them), and per (category, scene) cell the episodes tried
and the success rate. When the time limit stops the run first, the time to the target is
estimated (marked so) from each group's measured seconds per batch and the batches still needed:
the collector's host rules (group and cell shares of each batch, targets, give-ups, raised
levels) replayed from the run's counts with each cell's measured label rates as expected
outcomes, batch by batch.
MuJoCo C on all cores replays `--c-episodes` of the same kind of episodes for comparison, and
the time C would take for the run's episodes is derived from that rate (physics alone).

  python bench/bench_collect.py --smoke
  python bench/bench_collect.py --json out/collect.json
  python bench/bench_collect.py --engine warp --json out/collect_warp.json   # warp-lang staged: bench_engines.py
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import sys
import tempfile
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford.data import collect as C  # noqa: E402
from mjx_preafford.data.config import CollectConfig  # noqa: E402
from mjx_preafford.data.groups import choose_group, group_shares, signature_groups  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402


def run(task: str, args) -> tuple[dict, list[dict]]:
    out = tempfile.mkdtemp(prefix=f"bench_{task}_")
    cfg = CollectConfig(engine=args.engine, task=task, out=pathlib.Path(out), batch=args.batch, successes=args.successes,
                        failures=args.failures, scenes=tuple(args.scenes), instances=args.instances, progress=False,
                        max_batches=args.max_batches, max_contacts=args.max_contacts,
                        split_signatures=not args.one_program)
    t_start = time.perf_counter()
    deadline = t_start + args.time_limit
    stamps, live, picked = [], {}, []  # batch end times; the collector's in-memory counts; each batch's group
    orig_accept, orig_choose = C.accept, C.choose_batch

    def choose_batch(*a, **k):
        out = orig_choose(*a, **k)
        picked.append(out[0])
        return out

    def accept(rec, quotas, counts, groups, plan=None):  # stop cleanly at the time limit
        keep = orig_accept(rec, quotas, counts, groups, plan)
        live["counts"] = counts  # includes the batch a timeout leaves uncommitted
        stamps.append(time.perf_counter())
        if stamps[-1] > deadline:
            raise TimeoutError
        return keep

    C.accept, C.choose_batch = accept, choose_batch
    try:
        summary = C.collect(cfg)
        stopped = False
    except TimeoutError:
        stopped, summary = True, None
    finally:
        C.accept, C.choose_batch = orig_accept, orig_choose
    wall = time.perf_counter() - t_start
    from mjx_preafford.data.dataset import open_dataset
    ds = open_dataset(out)
    counts = ds.manifest.get("counts") or summary or {}
    n = len(ds)
    first = stamps[0] - t_start if stamps else None
    steady = (len(stamps) - 1) * cfg.batch / (stamps[-1] - stamps[0]) if len(stamps) > 1 else None
    quotas = C.Quotas(cfg, cfg.category_list())
    final = live.get("counts") or counts
    plan = quotas.plan(final) if final.get("tried") else None
    cells = []
    for c, sc in quotas.cells:
        name = f"{c}/{sc}"
        seen = final["seen"][name] if plan else {}
        row = dict(task=task, cell=name, episodes=final["tried"][name] if plan else 0, valid=sum(seen.values()),
                   stored=sum(counts.get("cells", {}).get(name, {}).values()))
        if quotas.labelled:
            row["success_rate"] = seen.get("success", 0) / row["valid"] if row["valid"] else 0.0
            row["stored_successes"] = counts.get("cells", {}).get(name, {}).get("success", 0)
        row["target"] = "/".join(str(plan["targets"][name][lab]) for lab in quotas.target) if plan else None
        row["given_up"] = ",".join(plan["given_up"][name]) if plan and plan["given_up"][name] else None
        cells.append(row)
    from mjx_preafford.data.world import build_worlds, load_objects
    cats = cfg.category_list()
    objects = load_objects(cfg, cats)  # for the groups' shares and the MuJoCo C world below
    shares = shares_for(cfg, quotas.cells, objects)
    need, batches_left = float("inf"), None
    if plan:
        need, _, batches_left = episodes_still_needed(quotas, final, cfg.batch, shares)
    # Seconds per later batch of each group (a batch's time runs from the previous batch's end).
    per_batch = {g: float(np.mean([b - a for a, b, h in zip(stamps, stamps[1:], picked[1:]) if h == g]))
                 for g in set(picked[1:])}
    if plan and steady:
        mean = cfg.batch / steady
        time_left = sum(n * per_batch.get(g, mean) for g, n in enumerate(batches_left))
    else:
        time_left = None
    done = not stopped and bool(counts) and quotas.done(counts)
    row = dict(task=task, programs="one" if args.one_program else "per signature", batch=cfg.batch,
               scenes=len(cfg.scenes), max_contacts=cfg.max_contacts,
               batches=len(stamps), first_batch_s=first, records=n, episodes=counts.get("episodes"),
               invalid=counts.get("invalid"), wall_s=wall, steady_episodes_per_s=steady,
               time_to_target_s=wall if done else (wall + time_left if time_left is not None else None),
               estimated=not done, batches_per_group=[picked.count(g) for g in range(len(shares))],
               seconds_per_batch_per_group=[per_batch.get(g) for g in range(len(shares))],
               episodes_still_needed=None if done else need)
    # MuJoCo C on all cores, same kind of episodes (the edge scene's sampler).
    world = build_worlds(cfg, objects, cats)[cfg.scenes[0]]
    ids = np.random.default_rng(0).integers(0, len(world.objects), args.c_episodes).astype(np.int32)
    ep, *_ = world.sample(jax.random.key(0), jax.numpy.asarray(ids))
    ep = jax.tree_util.tree_map(np.asarray, ep)
    timing = {}
    c_outcomes(world.sim, world.models, ep, "grasp" if task == "grasp" else "push", timings=timing)
    row["c_episodes_per_s"] = args.c_episodes / timing["rollout_s"]
    row["speedup"] = steady / row["c_episodes_per_s"] if steady else None
    # The same number of episodes in MuJoCo C (physics only: no sampling, no writing, no compile).
    row["c_time_same_episodes_s"] = (counts.get("episodes") or 0) / row["c_episodes_per_s"]
    return row, cells


def shares_for(cfg: CollectConfig, cells: list[tuple[str, str]], objects=None) -> np.ndarray:
    """The collection's `group_shares` (G, n_cells) of its quotas' cells, from its objects' box
    signatures (no programs built; objects: the collection's, loaded here when None)."""
    if objects is None:
        from mjx_preafford.data.world import load_objects
        objects = load_objects(cfg, cfg.category_list())
    return group_shares(signature_groups(cfg, objects), np.array([o.category for o in objects]), cells)


def episodes_still_needed(quotas, counts: dict, batch: int, shares: np.ndarray | None = None,
                          limit: int = 5_000_000) -> tuple[float, dict, list[int]]:
    """Episodes the collector would still run from `counts`, by its own rules (each batch's
    signature group and shares per cell, the plan's targets, give-ups and raised levels) with
    each cell's label rates per episode tried as measured so far, counted in expected
    (fractional) records. shares: the collection's `group_shares` (None: one group). A cell
    never tried is assumed to behave like the mean of the tried cells of its category.
    -> (episodes, the projected final counts, batches still to run per group)."""
    import copy
    counts = copy.deepcopy(counts)
    labels = list(quotas.target)
    rates = {}
    for c, s in quotas.cells:
        name, tried = f"{c}/{s}", counts["tried"][f"{c}/{s}"]
        if tried:
            rates[name] = {lab: counts["seen"][name][lab] / tried for lab in labels}
    for c, s in quotas.cells:
        name = f"{c}/{s}"
        if name not in rates:
            same = [rates[f"{d}/{t}"] for d, t in quotas.cells if d == c and f"{d}/{t}" in rates]
            rates[name] = {lab: float(np.mean([r[lab] for r in same])) if same else 0.0 for lab in labels}
    shares = np.ones((1, len(quotas.cells))) if shares is None else shares
    episodes, batches = 0, [0] * len(shares)
    while episodes < limit:
        plan = quotas.plan(counts)
        if quotas.done(counts, plan):
            return float(episodes), counts, batches
        g, cell_shares = choose_group(shares, C.cell_weights(quotas, counts, plan))
        batches[g] += 1
        for name, share in zip(quotas.names, cell_shares):
            n = batch * share
            counts["tried"][name] += n
            for lab in labels:
                got = n * rates[name][lab]
                counts["seen"][name][lab] += got
                have = counts["cells"][name][lab]
                counts["cells"][name][lab] = max(have, min(plan["targets"][name][lab], have + got))
        episodes += batch
    return float("inf"), counts, batches


def counts_from_rows(quotas, rows: list[dict]) -> dict:
    """The collector's counts back from a saved --json's cell rows of one task (episodes tried,
    valid, success rate, stored; the stored successes where the row has them, else as many of
    the successes seen as the even share allows)."""
    counts = quotas.empty()
    for r in rows:
        name = r["cell"]
        counts["tried"][name] = r["episodes"]
        if quotas.labelled:
            k = round(r["success_rate"] * r["valid"])
            s = r.get("stored_successes", min(k, r["stored"], quotas.target["success"]))
            counts["seen"][name] = {"success": k, "failure": r["valid"] - k}
            counts["cells"][name] = {"success": s, "failure": r["stored"] - s}
        else:
            counts["seen"][name] = {"record": r["valid"]}
            counts["cells"][name] = {"record": r["stored"]}
    return counts


def estimate_from(path: str) -> None:
    """Re-derives each task's time to its quotas from a saved --json (cells, each group's seconds
    per batch where the row has them, else the steady rate)."""
    import json
    rows = json.load(open(path))["rows"]
    for task in [r for r in rows if "batch" in r]:
        cfg = CollectConfig(engine="mjx", task=task["task"], scenes=tuple(CollectConfig.scenes))
        quotas = C.Quotas(cfg, cfg.category_list())
        counts = counts_from_rows(quotas, [r for r in rows if r.get("task") == task["task"] and "cell" in r])
        one = task.get("programs", "one") == "one"  # rows without it come from before the groups
        shares = shares_for(dataclasses.replace(cfg, split_signatures=not one), quotas.cells)
        need, end, left = episodes_still_needed(quotas, counts, task["batch"], shares)
        mean = task["batch"] / task["steady_episodes_per_s"]
        per_batch = task.get("seconds_per_batch_per_group") or [None] * len(left)
        t = task["wall_s"] + sum(n * (s or mean) for n, s in zip(left, per_batch))
        print(f"{task['task']}: {need:,.0f} more episodes in {left} batches per group -> "
              f"time to quotas ~{t:.0f} s (estimated; measured wall so far {task['wall_s']:.0f} s); "
              f"{sum(end['tried'].values()):,.0f} episodes in all")
        print_table([{"cell": k, **{lab: round(v) for lab, v in end["cells"][k].items()},
                      "episodes": round(end["tried"][k])} for k in quotas.names], ["cell", *quotas.target, "episodes"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["grasp", "pregrasp"])
    ap.add_argument("--engine", default="mjx", choices=["mjx", "warp"],
                    help="the GPU engine collecting (warp: MJX's Warp implementation, bench/bench_engines.py)")
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--successes", type=int, default=10_000)
    ap.add_argument("--failures", type=int, default=30_000)
    ap.add_argument("--scenes", nargs="+", default=["edge", "wall", "slope", "slot"])
    ap.add_argument("--instances", type=int, default=10)
    ap.add_argument("--max-batches", type=int, default=0)
    ap.add_argument("--max-contacts", type=int, default=CollectConfig.max_contacts)
    ap.add_argument("--time-limit", type=float, default=120.0, help="per task, seconds, compile included")
    ap.add_argument("--c-episodes", type=int, default=256)
    ap.add_argument("--one-program", action="store_true",
                    help="one program for all objects, padded to the largest signature (--no-split-signatures)")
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
    print_table(cells, ["task", "cell", "episodes", "valid", "stored", "success_rate", "target", "given_up"])
    print()
    print_table(rows, ["task", "programs", "batch", "scenes", "max_contacts", "batches", "first_batch_s", "records",
                       "episodes", "invalid", "wall_s", "steady_episodes_per_s", "time_to_target_s", "estimated",
                       "c_episodes_per_s", "speedup", "c_time_same_episodes_s"])
    write_json(args.json, info, rows + cells)


if __name__ == "__main__":
    main()
