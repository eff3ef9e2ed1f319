"""Benchmark: the notebook's `explore.maps` (both modules on one cloud) compiled, against the
same policy calls run op by op (what `maps` did before it was one program).

Each path is called `--calls` times on one view with untrained smoke-sized networks (the
notebook's SMALL sizes by default); the first call includes every compile. The op-by-op rows
run first, so the compiled path finds no cached one-op programs of theirs.

    python bench/bench_explore.py                          # CPU, the notebook's SMALL sizes
    python bench/bench_explore.py --resolution 448 --points 8192 --top-points 10 --proposals 10
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from common import header, print_table, write_json  # noqa: E402
from mjx_preafford.policy import explore, policy  # noqa: E402


def op_by_op(view, nets, seed: int, cfg: policy.PolicyConfig):
    """`maps`' program body (explore._maps), called uncompiled: every op dispatched alone."""
    (net_g, params_g), (net_p, params_p) = nets
    return explore._maps.__wrapped__(net_g, params_g, net_p, params_p, jnp.asarray(view.points)[None],
                                     jax.random.key(seed), cfg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, default=96)
    ap.add_argument("--points", type=int, default=1024)
    ap.add_argument("--top-points", type=int, default=4)
    ap.add_argument("--proposals", type=int, default=4)
    ap.add_argument("--calls", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    info = header("explore.maps: compiled vs op by op")
    view = explore.scene_view("edge", "phone", instances=2, resolution=args.resolution, points=args.points,
                              signature=1)
    nets = explore.networks()
    cfg = policy.PolicyConfig(top_points=args.top_points, proposals=args.proposals)
    rows = []
    for name, fn in (("op by op", lambda s: op_by_op(view, nets, s, cfg)),
                     ("compiled (explore.maps)", lambda s: explore.maps(view, nets, seed=s, cfg=cfg))):
        for call in range(args.calls):
            t = time.perf_counter()
            jax.block_until_ready(fn(call))
            rows.append(dict(path=name, call=call + 1, seconds=round(time.perf_counter() - t, 3)))
    print_table(rows, ["path", "call", "seconds"])
    write_json(args.json, dict(info, args=vars(args)), rows)


if __name__ == "__main__":
    main()
