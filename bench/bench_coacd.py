"""coacd settings on tabletop meshes: parts, hull volume error and time per mesh.

The meshes: procedural visuals of open and closed tabletop objects at their real sizes (a bowl,
a mug, a cap, a pot, a basket, a plate), a torus (genus 1) and the bowl subdivided to a
ShapeNet-like face count (~40k). Hull volume error: (sum of hull volumes - mesh volume) / mesh
volume, for closed meshes (an open mesh has no volume; "-"). Each setting runs each mesh once,
uncached, on all the host's cores (coacd's own threads).

    python -m bench.bench_coacd                      # the default and the former default
    python -m bench.bench_coacd --settings fast      # one named setting
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import trimesh

from bench.common import header
from mjx_preafford.objects import make_object
from mjx_preafford.objects.decompose import DecompositionParams, run_coacd

SETTINGS = {
    # The settings before 2026-12-22 (coacd's own MCTS defaults).
    "former": DecompositionParams(threshold=0.05, resolution=2000, mcts_iterations=150, mcts_max_depth=3,
                                  mcts_nodes=20),
    "default": DecompositionParams(),
    "fast": DecompositionParams(threshold=0.08, resolution=1000, mcts_iterations=40, mcts_max_depth=2, mcts_nodes=10),
}


def meshes() -> dict[str, trimesh.Trimesh]:
    out = {c: make_object(c, 0).visual_mesh() for c in ("bowl", "mug", "cap", "pot", "basket", "plate")}
    out["torus"] = trimesh.creation.torus(0.05, 0.015, major_sections=48, minor_sections=24)
    dense = out["bowl"].copy()
    while len(dense.faces) < 30_000:
        dense = dense.subdivide()
    out["bowl_40k"] = dense
    return out


def measure(mesh: trimesh.Trimesh, params: DecompositionParams) -> dict:
    t = time.perf_counter()
    hulls = run_coacd(np.asarray(mesh.vertices), np.asarray(mesh.faces), params)
    dt = time.perf_counter() - t
    err = None
    if mesh.is_watertight and mesh.volume > 0:
        vol = sum(trimesh.convex.convex_hull(h).volume for h in hulls)
        err = (vol - mesh.volume) / mesh.volume
    return {"parts": len(hulls), "hull_volume_error": err, "seconds": dt}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--settings", nargs="+", default=["former", "default"], choices=list(SETTINGS))
    ap.add_argument("--meshes", nargs="+", default=None)
    args = ap.parse_args()
    header("coacd settings")
    ms = meshes()
    names = args.meshes or list(ms)
    print("| setting | mesh | faces | closed | parts | hull volume error | time (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for s in args.settings:
        p = SETTINGS[s]
        for n in names:
            r = measure(ms[n], p)
            e = "-" if r["hull_volume_error"] is None else f"{100 * r['hull_volume_error']:+.1f} %"
            print(f"| {s} | {n} | {len(ms[n].faces)} | {ms[n].is_watertight} | {r['parts']} | {e} | "
                  f"{r['seconds']:.1f} |", flush=True)
        print(f"# {s}: {dataclasses.asdict(p)}", flush=True)


if __name__ == "__main__":
    main()
