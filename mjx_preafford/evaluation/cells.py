"""The evaluation sweep's cells: which (split, difficulty, scene, method, grasper) cells a sweep
runs and for which tables, each cell's episodes (every object instance equally often, drawn
from the seed and the cell's names), the per-episode arrays a finished cell keeps on disk, and
the results.json row made from them."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
import zlib

import jax
import numpy as np

from mjx_preafford.core.stats import wilson

TABLE_IV_SCENE = "multi"  # the paper's compatibility table is run on its multi scene


def cell_streams(seed: int, split: str, scene: str, difficulty: str = "hard"):
    """The randomness of one (split, difficulty, scene) cell: the host generator of its object
    ids and the root key of its episodes (batch b uses fold_in(key, b)). Drawn from the seed and
    the cell's names, not its place in --splits / --scenes: `--scenes wall` alone meets the
    episodes of the wall cell of a sweep over every scene, and the splits' cells draw apart.
    -> (numpy Generator, jax key)."""
    name = f"{split}/{scene}" if difficulty == "hard" else f"{split}-{difficulty}/{scene}"
    code = zlib.crc32(name.encode()) & 0x7FFFFFFF
    return np.random.default_rng([seed, code]), jax.random.fold_in(jax.random.key(seed), code)


@dataclasses.dataclass(frozen=True)
class Cell:
    """One simulated cell: every method of every table meets a (split, difficulty, scene)'s
    same objects, poses and cameras."""

    split: str
    difficulty: str
    scene: str
    method: str
    grasper: str

    @property
    def name(self) -> str:
        return f"{self.split}-{self.difficulty}-{self.scene}-{self.method}-{self.grasper}"


def plan_cells(cfg) -> list[tuple[str, Cell]]:
    """(table, cell) of the sweep, in run order; a cell may serve several tables."""
    jobs = []
    splits = ("custom",) if cfg.categories else cfg.splits
    for split in splits:
        if "2" in cfg.tables:
            jobs += [("2", Cell(split, "hard", s, m, "module")) for s in cfg.scenes for m in cfg.methods]
        if "sampler" in cfg.tables:
            jobs += [("sampler", Cell(split, "hard", s, m, "sampler")) for s in cfg.scenes
                     for m in ("no_pregrasp", "preafford")]
    if "4" in cfg.tables and not cfg.categories:
        jobs += [("4", Cell(split, d, TABLE_IV_SCENE, "preafford", "module")) for split in cfg.splits
                 for d in ("easy", "hard")]
    return jobs


def episode_ids(rng: np.random.Generator, objects: int, per_object: int, batch: int) -> np.ndarray:
    """Every object index `per_object` times in a seeded random order, padded (from its start) to
    whole batches. -> int32 (ceil(objects * per_object / batch) * batch,)."""
    ids = rng.permutation(np.repeat(np.arange(objects, dtype=np.int32), per_object))
    pad = -len(ids) % batch
    return np.concatenate([ids, ids[:pad]]).astype(np.int32)


CELL_ARRAYS = ("success", "invalid", "unsound", "pushes", "fell", "lost", "unsafe", "blocked_grasp", "score_before",
               "ids", "category")


def fingerprint(cfg, metas: dict, batch: int) -> str:
    """What a kept cell depends on: the sweep's settings (not --out / --progress / which cells are
    asked for), the checkpoints' metas and the physics (`scene.physics_key`: the scene XMLs, so
    a moved feature of the multi scene is a new store). The objects are checked per cell
    (`objects_digest`)."""
    from mjx_preafford.sim.scene import physics_key
    keep = {k: v for k, v in dataclasses.asdict(cfg).items()
            if k not in ("out", "progress", "tables", "scenes", "splits", "methods")}
    text = json.dumps(dict(cfg=keep, batch=batch, metas=metas, physics=physics_key()), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def objects_digest(objects) -> str:
    """A digest of a cell's objects (names and `ObjectAsset.fingerprint`s): a category whose
    generator changed under the same settings gives another digest."""
    table = [o.table_entry() for o in objects]
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()[:16]


def load_cell(store: pathlib.Path | None, cell: Cell, objects: str | None = None) -> dict | None:
    """A kept cell's arrays, or None: not kept, or kept for other objects (`objects`: their
    `objects_digest`; cells kept before the digest existed count as other objects)."""
    path = None if store is None else store / f"{cell.name}.npz"
    if path is None or not path.exists():
        return None
    with np.load(path) as z:
        if objects is not None and ("objects" not in z or str(z["objects"]) != objects):
            return None
        return {k: z[k] for k in CELL_ARRAYS}


def row(table: str, c: Cell, r: dict, cfg, engine: str) -> dict:
    """A results.json row from a cell's per-episode arrays."""
    valid = ~r["invalid"]
    n, k = int(valid.sum()), int(r["success"][valid].sum())
    pushed = int((r["pushes"][valid] > 0).sum())
    return dict(table=table, split=c.split, difficulty=c.difficulty, scene=c.scene, method=c.method,
                grasper=c.grasper, cell=c.name, episodes=int(len(valid)), valid=n, invalid=int((~valid).sum()),
                unsound=int(r["unsound"].sum()), successes=k, success_rate=k / n if n else None, ci95=wilson(k, n),
                mean_pushes=float(r["pushes"][valid].mean()) if n else None,
                fell=int(r["fell"][valid].sum()), lost=int(r["lost"][valid].sum()),
                unsafe=int(r["unsafe"][valid].sum()), pregrasp_episodes=pushed,
                pregrasp_rate=pushed / n if n else None, pregrasp_ci95=wilson(pushed, n),
                by_category=by_category(r, valid), blocked_grasps=int(r["blocked_grasp"][valid].sum()),
                episodes_per_object=cfg.episodes, points=cfg.points, resolution=cfg.resolution,
                first_instance=cfg.first_instance, engine=engine)


def by_category(r: dict, valid: np.ndarray) -> dict:
    """Per category of the valid episodes: episodes, successes, and the pre-grasping rate (the
    share in which at least one push was made)."""
    out = {}
    for c in dict.fromkeys(r["category"].tolist()):
        sel = valid & (r["category"] == c)
        n = int(sel.sum())
        out[c] = dict(valid=n, successes=int(r["success"][sel].sum()),
                      pregrasp_rate=float((r["pushes"][sel] > 0).mean()) if n else None)
    return out
