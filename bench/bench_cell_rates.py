"""Per (category, scene) cell: how often the collector's episodes are valid and succeed, and how
many episodes the default quotas therefore need. Physics in MuJoCo C on all cores (no GPU).

The collector (`collect.py`) asks every cell for an even share of the successes and failures
(pre-grasp: records). A cell whose success rate is r and valid fraction v needs
max(S / r, F / (1 - r)) / v episodes to fill its share ("episodes_to_share"), so rare-success
cells decide how long a collection runs, whatever the simulator's speed. This runs `--episodes`
per cell from the collector's own samplers (`World.sample`) in MuJoCo C
(`sim.reference.c_outcomes`, the simulator's own label functions; MJX agrees with it in 94-100 %
of episodes, BENCHMARKS.md), prints those rates, and replays the collector's rules (give-ups,
short cells made up by the others, batches per signature group:
`bench_collect.episodes_still_needed`) with them to the episodes the whole default dataset
needs; divide by a measured MJX episodes/s for a time.

  python bench/bench_cell_rates.py --episodes 64                    # minutes on 2 cores
  python bench/bench_cell_rates.py --task pregrasp --json out/rates.json
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_collect import counts_from_rows, episodes_still_needed, shares_for  # noqa: E402
from cells import add_cell_args, cell_episodes, cell_worlds  # noqa: E402
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford.data.collect import Quotas  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_cell_args(ap, episodes=128, instances=10)
    ap.add_argument("--batch", type=int, default=4096, help="collector batch of the replay")
    args = ap.parse_args(argv)
    info = header(f"collection cell rates ({args.task})")
    cfg, cats, worlds = cell_worlds(args)
    quotas = Quotas(cfg, cats)
    kind = "grasp" if args.task == "grasp" else "push"
    rows, t0 = [], time.perf_counter()
    for s, world in worlds.items():
        for c in cats:
            ep = cell_episodes(world, c, args.episodes, args.seed, len(rows))
            out = c_outcomes(world.sim, world.models, ep, kind)
            valid = ~np.asarray(out.invalid)
            row = dict(cell=f"{c}/{s}", episodes=args.episodes, valid=float(valid.mean()))
            n = int(valid.sum())
            k = int(np.asarray(out.success)[valid].sum()) if quotas.labelled else 0
            if quotas.labelled:
                row.update(successes=k, success_rate=k / n if n else 0.0)
            row["episodes_to_share"] = _to_share(quotas, n / args.episodes, k / n if n else 0.0)
            rows.append(row)
            print(f"{row['cell']:22s} valid {row['valid']:.2f}"
                  + (f" success {row['success_rate']:.3f}" if quotas.labelled else "")
                  + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    c_s = time.perf_counter() - t0
    # The replay starts from nothing stored, with these rows' counts of valid episodes.
    start = counts_from_rows(quotas, [dict(r, valid=round(r["valid"] * r["episodes"]), stored=0) for r in rows])
    shares = shares_for(cfg, quotas.cells, next(iter(worlds.values())).objects)  # the worlds' objects, not loaded again
    need, end, _ = episodes_still_needed(quotas, start, args.batch, shares)
    tried = sum(end["tried"].values())
    for r in rows:
        r["replay_episodes"] = round(end["tried"][r["cell"]])
        r.update({f"replay_{lab}": round(v) for lab, v in end["cells"][r["cell"]].items()})
    cols = ["cell", "episodes", "valid"] + (["successes", "success_rate"] if quotas.labelled else []) + [
        "episodes_to_share", "replay_episodes"] + [f"replay_{lab}" for lab in quotas.target]
    print_table(rows, cols)
    per_cell = ", ".join(f"{k} {v}" for k, v in quotas.target.items())
    print(f"\nshare per cell: {per_cell}. Replaying the collector's rules at these rates (batch {args.batch}): "
          f"{tried:,.0f} episodes to the default quotas" + ("" if need < float("inf") else " (not reached)")
          + "; stored: " + ", ".join(f"{lab} {sum(c[lab] for c in end['cells'].values()):,.0f}"
                                       for lab in quotas.target) + f". C time {c_s:.0f} s")
    write_json(args.json, info, rows + [dict(cell="total", replay_episodes=tried)])


def _to_share(quotas, valid: float, rate: float) -> float:
    """Episodes a cell with this valid fraction and success rate needs for its even share."""
    if not quotas.labelled:
        return quotas.target["record"] / valid if valid else math.inf
    s, f = quotas.target["success"], quotas.target["failure"]
    need = max(s / rate if rate else math.inf, f / (1 - rate) if rate < 1 else math.inf)
    return need / valid if valid else math.inf


if __name__ == "__main__":
    main()
