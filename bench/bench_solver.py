"""Simulator settings against speed and labels, on one batch of the collector's own episodes.

Builds the collector's mix of the four scenes (default categories of `--task`), draws one batch
spread evenly over its (category, scene) cells, and for each setting (solver iterations,
line-search iterations, MJX contact cap; the default list starts with the collector's own)
rebuilds the shared simulator with it and times the first call (trace + compile + run) and the
run (median of `--repeats`). Labels (success or fell, invalid) and where the object ends (mm
apart) are compared episode by episode with the first setting's, and MuJoCo C (under the first
setting, every contact) replays `--c-episodes` of the batch for each setting's agreement with it.

  python bench/bench_solver.py --batch 16 --c-episodes 16 --settings 10,8,96 5,4,96   # CPU check
  python bench/bench_solver.py --batch 4096 --json out/solver.json
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford.data import world as W  # noqa: E402
from mjx_preafford.data.collect import Quotas  # noqa: E402
from mjx_preafford.data.config import CollectConfig  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402

DEFAULT_SETTINGS = ["5,4,96", "10,8,96", "5,4,64", "5,8,96", "10,4,96"]  # the collector's first


def _setting(text: str) -> tuple[int, int, int]:
    try:
        iterations, ls, contacts = (int(v) for v in text.split(","))
    except ValueError:
        raise SystemExit(f"--settings takes iterations,ls_iterations,max_contacts, e.g. 10,8,96; got {text!r}")
    return iterations, ls, contacts


def build_mix(cfg: CollectConfig, objects, cats, iterations: int, ls_iterations: int) -> W.SceneMix:
    """The collector's mix with the solver's iteration counts set on every model (fresh worlds)."""
    original = W.build_model

    def build_model(*a, **kw):
        m = original(*a, **kw)
        m.opt.iterations, m.opt.ls_iterations = iterations, ls_iterations
        return m

    W._CACHE.clear()
    W._SIMULATORS.clear()
    W.build_model = build_model
    try:
        return W.SceneMix(W.build_worlds(cfg, objects, cats))
    finally:
        W.build_model = original


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=["grasp", "pregrasp"], default="grasp")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--instances", type=int, default=CollectConfig.instances)
    ap.add_argument("--settings", nargs="+", default=DEFAULT_SETTINGS,
                    help="iterations,ls_iterations,max_contacts per setting; the first is the reference")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--c-episodes", type=int, default=256)
    ap.add_argument("--budget-s", type=float, default=1e9, help="skip settings once this much time has passed")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    settings = [_setting(s) for s in args.settings]
    info = header(f"simulator settings, {args.task}, batch {args.batch}")
    base = CollectConfig(engine="mjx", task=args.task, batch=args.batch, instances=args.instances, progress=False).validate()
    cats = base.category_list()
    objects = W.load_objects(base, cats)
    quotas = Quotas(base, cats)
    start, rows, ref, ref_c = time.perf_counter(), [], None, None
    label = "success" if args.task == "grasp" else "fell"
    for iterations, ls, contacts in settings:
        if time.perf_counter() - start > args.budget_s:
            print(f"skipped {iterations},{ls},{contacts}: time budget spent", flush=True)
            continue
        cfg = dataclasses.replace(base, max_contacts=contacts)
        t = time.perf_counter()
        mix = build_mix(cfg, objects, cats, iterations, ls)
        build_s = time.perf_counter() - t
        if ref is None:  # one batch for every setting: every cell alike, drawn once
            rng = np.random.default_rng(0)
            cells = rng.integers(0, len(quotas.cells), args.batch)
            scene_ids = np.array([mix.scenes.index(quotas.cells[j][1]) for j in cells], np.int32)
            ids = np.array([rng.choice(mix.first.objects_of[quotas.cells[j][0]]) for j in cells], np.int32)
            ep, *_ = mix.sample(jax.random.key(0), scene_ids, ids)
        t = time.perf_counter()
        out = jax.block_until_ready(mix.simulate(ep, scene_ids))
        first_s = time.perf_counter() - t
        runs = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            jax.block_until_ready(mix.simulate(ep, scene_ids))
            runs.append(time.perf_counter() - t)
        run_s = statistics.median(runs)
        lab, invalid = np.asarray(getattr(out, label)), np.asarray(out.invalid)
        after = np.asarray(out.object_pos_after)
        if ref is None:
            ref = (lab, invalid, after)
            n_c = min(args.c_episodes, args.batch)
            c_lab = []
            for i, s in enumerate(mix.scenes):  # each scene's episodes in its own MuJoCo C models
                rows_s = np.flatnonzero(scene_ids[:n_c] == i)
                if len(rows_s) == 0:
                    continue
                part = jax.tree_util.tree_map(lambda x: np.asarray(x)[rows_s], ep)
                w = mix.worlds[s]
                o = c_outcomes(w.sim, w.models, part, "grasp" if args.task == "grasp" else "push")
                c_lab.append((rows_s, np.asarray(getattr(o, label)), np.asarray(o.invalid)))
            ref_c = c_lab
        both = ~invalid & ~ref[1]
        agree_c = []
        for rows_s, cl, ci in ref_c:
            ok = ~ci & ~invalid[rows_s]
            agree_c.append((cl[ok] == lab[rows_s][ok]))
        agree_c = np.concatenate(agree_c) if agree_c else np.array([])
        rows.append(dict(iterations=iterations, ls_iterations=ls, max_contacts=contacts, batch=args.batch,
                         build_s=build_s, first_call_s=first_s, run_s=run_s, episodes_s=args.batch / run_s,
                         invalid=float(invalid.mean()), **{f"{label}_rate": float(lab[~invalid].mean())},
                         agree_first=float((lab[both] == ref[0][both]).mean()) if both.any() else None,
                         invalid_agree_first=float((invalid == ref[1]).mean()),
                         apart_mm_median=float(1e3 * np.median(np.linalg.norm(after - ref[2], axis=1)[both])),
                         apart_mm_p90=float(1e3 * np.quantile(np.linalg.norm(after - ref[2], axis=1)[both], 0.9)),
                         agree_c=float(agree_c.mean()) if agree_c.size else None))
        print(rows[-1], flush=True)
    print_table(rows, ["iterations", "ls_iterations", "max_contacts", "batch", "build_s", "first_call_s", "run_s",
                       "episodes_s", "invalid", f"{label}_rate", "agree_first", "invalid_agree_first",
                       "apart_mm_median", "apart_mm_p90",
                       "agree_c"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
