"""Benchmark: the push decision of a Table II sweep (PreAfford, random direction, centre point)
as one compiled program with the method as data (what evaluate.push_step runs), against one
program per method (the method a static argument, as push_step compiled it before).

Both paths run policy.choose_push on the same random clouds with untrained networks; each row
is one method's first call (its compile included, where it compiles) and a second call. The
per-method path runs first, so the shared program finds nothing of it cached.

    python bench/bench_push_decision.py                    # CPU: smoke-sized nets, 1024 points
    python bench/bench_push_decision.py --paper-nets --points 8192 --top-points 10 --proposals 10 --batch 64
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from common import header, print_table, write_json  # noqa: E402
from mjx_preafford.policy import policy  # noqa: E402
from mjx_preafford.nets.networks import ModuleNetConfig, init_params  # noqa: E402


def clouds(batch: int, points: int, seed: int = 0) -> jax.Array:
    """(batch, points, 4) uniform xyz in a 1 m cube, the first quarter of the rows object points."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-0.5, 0.5, (batch, points, 3)).astype(np.float32)
    flag = np.zeros((batch, points, 1), np.float32)
    flag[:, : points // 4] = 1.0
    return jax.device_put(np.concatenate([xyz, flag], -1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--points", type=int, default=1024)
    ap.add_argument("--top-points", type=int, default=4)
    ap.add_argument("--proposals", type=int, default=4)
    ap.add_argument("--paper-nets", action="store_true", help="the paper-sized networks (default: smoke-sized)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    info = header("push decision: one program per method vs the method as data")
    net = ModuleNetConfig(action="push") if args.paper_nets else ModuleNetConfig.smoke("push")
    params = jax.block_until_ready(init_params(net, jax.random.key(0)))
    cfg = policy.PolicyConfig(top_points=args.top_points, proposals=args.proposals)
    pts, key = clouds(args.batch, args.points), jax.random.key(1)
    by_name = jax.jit(functools.partial(policy.choose_push, net), static_argnums=(3, 4))
    by_id = jax.jit(functools.partial(policy.choose_push, net), static_argnums=(3,))
    rows = []
    for path, call in (("one program per method", lambda m: by_name(params, pts, key, cfg, m)),
                       ("one program, method as data",
                        lambda m: by_id(params, pts, key, cfg, np.int32(policy.push_method_id(m))))):
        for method in policy.PUSH_METHODS:
            times = []
            for _ in range(2):
                t = time.perf_counter()
                jax.block_until_ready(call(method))
                times.append(time.perf_counter() - t)
            rows.append(dict(path=path, method=method, first_call_s=round(times[0], 3), second_call_s=round(times[1], 4)))
    print_table(rows, ["path", "method", "first_call_s", "second_call_s"])
    for path in dict.fromkeys(r["path"] for r in rows):
        print(f"{path}: first calls {sum(r['first_call_s'] for r in rows if r['path'] == path):.1f} s in all")
    write_json(args.json, dict(info, args=vars(args)), rows)


if __name__ == "__main__":
    main()
