"""Per (category, scene) cell: how often the collector's episodes are valid and succeed, and how
many episodes the default quotas therefore need. Physics in MuJoCo C on all cores (no GPU).

The collector (`collect.py`) fills every cell to ceil(successes / cells) successes and
ceil(failures / cells) failures (pre-grasp: records). A cell whose success rate is r and valid
fraction v needs max(S / r, F / (1 - r)) / v episodes, so rare-success cells decide how long a
collection runs, whatever the simulator's speed. This replays `--episodes` per cell from the
collector's own samplers (`World.sample`) in MuJoCo C (`sim.reference.c_outcomes`, the
simulator's own label functions; MJX agrees with it in 94-100 % of episodes, BENCHMARKS.md),
and prints those rates and the episodes to the quotas; divide by a measured MJX episodes/s for
a time.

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
from bench_collect import still_needed  # noqa: E402
from cells import add_cell_args, cell_episodes, cell_worlds  # noqa: E402
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford.collect import Quotas  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_cell_args(ap, episodes=128, instances=10)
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
                row.update(successes=k, success_rate=k / n if n else float("nan"))
            row["episodes_to_quota"] = still_needed(quotas.target, {}, args.episodes, n, k, [], math.inf)
            rows.append(row)
            print(f"{row['cell']:22s} valid {row['valid']:.2f}"
                  + (f" success {row['success_rate']:.3f}" if quotas.labelled else "")
                  + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    total = sum(r["episodes_to_quota"] for r in rows)
    cols = ["cell", "episodes", "valid"] + (["successes", "success_rate"] if quotas.labelled else []) + [
        "episodes_to_quota"]
    print_table(rows, cols)
    per_cell = ", ".join(f"{k} {v}" for k, v in quotas.target.items())
    note = f" (inf: a cell with no success in {args.episodes} episodes)" if quotas.labelled else ""
    print(f"\nquotas per cell: {per_cell}; episodes to fill every cell without giving up: {total:,.0f}{note}; "
          f"C time {time.perf_counter() - t0:.0f} s")
    write_json(args.json, info, rows + [dict(cell="total", episodes_to_quota=total)])


if __name__ == "__main__":
    main()
