"""What the CLIs' persistent compilation cache (mjx_preafford.core.compile_cache) saves a later process.

Each row is a fresh Python process that builds a pre-grasp world (phones, edge scene, 1 box)
and times `lower + compile` of its push program (batch --batch), with the cache folder empty
(cold), then filled by the first process (warm), then switched off. What the warm row still
spends is tracing and lowering, which no cache can skip.

  python bench/bench_compile_cache.py
  python bench/bench_compile_cache.py --batch 4096 --json out/compile_cache.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import header, print_table, write_json  # noqa: E402

CHILD = """
import json, sys, time
t0 = time.perf_counter()
from mjx_preafford.core import compile_cache
compile_cache.enable()
import jax, jax.numpy as jnp
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.world import build_world, load_objects
cats = ("phone",)
cfg = CollectConfig(engine="mjx", task="pregrasp", categories=cats, instances=2, scenes=("edge",), signature=1)
world = build_world("edge", load_objects(cfg, cats), cfg, cats)
ep, *_ = world.sample(jax.random.key(0), jnp.zeros(int(sys.argv[1]), jnp.int32))
t = time.perf_counter()
world.sim.push_program.lower(ep).compile()
print("RESULT", json.dumps({"compile_s": time.perf_counter() - t, "process_s": time.perf_counter() - t0}))
"""


def run(batch: int, cache: str) -> dict:
    env = dict(os.environ, MJX_PREAFFORD_COMPILE_CACHE=cache)
    proc = subprocess.run([sys.executable, "-c", CHILD, str(batch)], env=env, capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(proc.stderr[-3000:])
    return json.loads(proc.stdout.split("RESULT", 1)[1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    info = header("persistent compilation cache")
    folder = tempfile.mkdtemp(prefix="xla_cache_")
    rows = [dict(run="cold (empty cache)", **run(args.batch, folder)),
            dict(run="warm (cache of the first run)", **run(args.batch, folder)),
            dict(run="cache off", **run(args.batch, "off"))]
    for r in rows:
        r["batch"] = args.batch
    print_table(rows, ["run", "batch", "compile_s", "process_s"])
    write_json(args.json, info, rows)


if __name__ == "__main__":
    main()
