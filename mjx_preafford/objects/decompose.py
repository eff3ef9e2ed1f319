"""Convex decomposition of loaded meshes with coacd, cached on disk.

The cache key is a SHA-256 of the mesh's vertex and face bytes and of every decomposition
parameter, so a changed mesh or parameter never returns a stale decomposition. Cache files are
small .npz archives; the folder is `$MJX_PREAFFORD_CACHE/coacd` (default
`~/.cache/mjx_preafford/coacd`), or the `cache_dir` argument.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib
import tempfile

import numpy as np

from mjx_preafford.core.cache import cache_root
from mjx_preafford.core.errors import ObjectError
from mjx_preafford.objects.record import validate_mesh


@dataclasses.dataclass(frozen=True)
class DecompositionParams:
    """coacd settings. The caps keep MJX cheap: each hull is a collision call, and cost grows
    with vertices per hull (MJX-NOTES: < 32 vertices for convex-convex)."""

    threshold: float = 0.08  # coacd concavity threshold (0.01 fine ... 1 coarse)
    max_hulls: int = 8  # hull count cap (coacd merges down to it)
    max_hull_vertices: int = 32  # vertex cap per hull
    resolution: int = 1000  # coacd sampling resolution
    preprocess_resolution: int = 50  # manifold preprocessing voxel resolution
    # coacd's cut search (a Monte Carlo tree search per cut): its own defaults are 150
    # iterations, depth 3, 20 nodes. These are measured in BENCHMARKS.md ("coacd settings").
    mcts_iterations: int = 40
    mcts_max_depth: int = 2
    mcts_nodes: int = 10
    seed: int = 0


def cap_vertices(points: np.ndarray, cap: int) -> np.ndarray:
    """Hull vertices of `points`, reduced to at most `cap` by farthest point sampling.

    coacd's own vertex cap is not applied to pieces it leaves whole (a convex input comes back
    untouched). Farthest point sampling keeps the extreme vertices first, so the reduced hull
    is inscribed in the original and loses only thin slivers near dropped vertices.
    """
    import trimesh

    pts = np.asarray(trimesh.convex.convex_hull(points).vertices)
    if len(pts) <= cap:
        return pts
    chosen = [int(np.argmax(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(pts - pts[chosen[0]], axis=1)
    while len(chosen) < cap:
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(pts - pts[nxt], axis=1))
    return np.asarray(trimesh.convex.convex_hull(pts[chosen]).vertices)


def default_cache_dir() -> pathlib.Path:
    return cache_root() / "coacd"


def cache_key(vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(json.dumps(dataclasses.asdict(params), sort_keys=True).encode())
    return h.hexdigest()


def run_coacd(vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams) -> list[np.ndarray]:
    """coacd on a mesh, uncached: hull vertex arrays (Vi, 3) float64, each capped at the vertex cap
    (hulls of fewer than 4 vertices dropped)."""
    import coacd  # imported here: only loaded meshes need it

    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64)),
                             threshold=params.threshold, max_convex_hull=params.max_hulls,
                             max_ch_vertex=params.max_hull_vertices, resolution=params.resolution,
                             preprocess_resolution=params.preprocess_resolution, mcts_iterations=params.mcts_iterations,
                             mcts_max_depth=params.mcts_max_depth, mcts_nodes=params.mcts_nodes, seed=params.seed)
    return [cap_vertices(np.asarray(hv, dtype=np.float64), params.max_hull_vertices) for hv, _ in result
            if len(hv) >= 4]


def decompose(vertices, faces, params: DecompositionParams = DecompositionParams(), cache_dir=None,
              what: str = "mesh") -> tuple[list[np.ndarray], bool]:
    """Convex hulls of a mesh. -> (hull vertex arrays, each (Vi, 3) float64; cache hit?).

    Raises ObjectError (naming `what`) for empty or non-finite meshes before coacd sees them.
    """
    v, f = validate_mesh(vertices, faces, what)
    key = cache_key(v, f, params)
    folder = pathlib.Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / f"{key}.npz"
    if path.exists():
        with np.load(path) as data:
            counts = data["counts"]
            flat = data["vertices"]
        return np.split(flat, np.cumsum(counts)[:-1]), True
    hulls = run_coacd(v, f, params)
    if not hulls:  # a degenerate (flat, sliver) mesh: nothing to collide with, and nothing to cache
        raise ObjectError(f"convex decomposition of {what} gave no hull of 4 or more vertices "
                          f"(a flat or degenerate mesh?)")
    folder.mkdir(parents=True, exist_ok=True)
    # Write to a temporary file and rename, so a killed process never leaves a torn cache entry.
    with tempfile.NamedTemporaryFile(dir=folder, suffix=".npz", delete=False) as tmp:
        np.savez_compressed(tmp, counts=np.array([len(h) for h in hulls]), vertices=np.concatenate(hulls))
    os.replace(tmp.name, path)
    return hulls, False
