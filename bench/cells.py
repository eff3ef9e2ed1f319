"""Shared by the per-(category, scene) cell benchmarks (bench_cell_rates, bench_physics): their
flags, the collector's worlds for them, and a cell's episodes from the collector's samplers."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.world import build_worlds, load_objects


def add_cell_args(ap, episodes: int, instances: int) -> None:
    ap.add_argument("--task", choices=["grasp", "pregrasp"], default="grasp")
    ap.add_argument("--episodes", type=int, default=episodes, help="per cell")
    ap.add_argument("--categories", nargs="+", default=None, help="default: the task's training categories")
    ap.add_argument("--scenes", nargs="+", default=list(CollectConfig.scenes))
    ap.add_argument("--instances", type=int, default=instances)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grasp-pinch", type=float, default=CollectConfig.grasp_pinch,
                    help="share of hard objects' grasps drawn as rim pinches (CollectConfig.grasp_pinch)")
    ap.add_argument("--json", default=None)


def cell_worlds(args) -> tuple[CollectConfig, tuple[str, ...], dict]:
    """-> (the collector config of the flags, its categories, its worlds per scene)."""
    cfg = CollectConfig(task=args.task, scenes=tuple(args.scenes), instances=args.instances,
                        categories=tuple(args.categories or ()), grasp_pinch=args.grasp_pinch)
    cats = cfg.category_list()
    return cfg, cats, build_worlds(cfg, load_objects(cfg, cats), cats)


def cell_episodes(world, category: str, n: int, seed: int, index: int):
    """n collector episodes (numpy Episodes) of `category` in `world`; `index` numbers the cell
    so that every cell draws its own objects, poses and actions."""
    rng = np.random.default_rng([seed, index])
    ids = rng.choice(world.objects_of[category], n).astype(np.int32)
    ep, *_ = world.sample(jax.random.fold_in(jax.random.key(seed), index), jnp.asarray(ids))
    return jax.tree_util.tree_map(np.asarray, ep)
