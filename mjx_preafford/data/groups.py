"""The collection's objects in groups of one box signature, one SceneMix (sampler and simulator
programs) per group, every batch simulated by one group.

In "boxes" mode an object is padded to its program's box count, and a padded box costs as much
at every step as a real one (its contact slots with the scenery and the gripper are computed
whatever they hold). With one program for all, a 1-box phone pays for the 8 boxes of a mug; the
pre-grasp categories are four 1-2-part objects and a 7-part cap. So with `--signature 0` the
collector groups objects by the smallest signature that fits each (scene.SIGNATURES: 1, 4, 8),
compiles one program pair per group, and gives each batch to the group whose cells still need
the most episodes (`choose`). Padding is inside the object and mass and inertia are explicit,
so a phone moves the same at 1 box as at 8 (tests/test_scenes.py, in MuJoCo C).

Object ids stay those of the collection's object list (the manifest's "objects"): a group maps
them to its own (`local`) for its programs.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import time

import numpy as np

from mjx_preafford.data.config import CollectConfig
from mjx_preafford.objects import ObjectAsset
from mjx_preafford.sim.scene import SIGNATURES, signature_for
from mjx_preafford.data.world import SceneMix, build_worlds


@dataclasses.dataclass(eq=False)
class Group:
    """A SceneMix of some of the collection's objects. ids: (n,) int32, the collection ids of
    its objects in its own order (its object j is collection object ids[j]); local: (n_objects,)
    int32, the inverse (-1 for objects of other groups); boxes: the box count its program pads
    them to (0 for hulls)."""

    mix: SceneMix
    ids: np.ndarray
    local: np.ndarray
    boxes: int


def signature_groups(cfg: CollectConfig, objects: list[ObjectAsset]) -> list[np.ndarray]:
    """Collection ids (n_g,) of each group, in ascending signature: one group of all objects
    unless "boxes" mode with `--signature 0` and `--split-signatures`."""
    everyone = [np.arange(len(objects), dtype=np.int32)]
    if cfg.representation != "boxes" or cfg.signature or not cfg.split_signatures:
        return everyone
    # Objects with more parts than the largest signature join its group, whose build names them.
    sig = np.array([signature_for(min(o.num_parts, SIGNATURES[-1])) for o in objects])
    return [np.flatnonzero(sig == k).astype(np.int32) for k in sorted(set(sig.tolist()))]


class Groups:
    """The collection's groups (ascending box count) and what the host needs across them."""

    def __init__(self, cfg: CollectConfig, objects: list[ObjectAsset], categories: tuple[str, ...],
                 ids: list[np.ndarray] | None = None):
        """ids: each group's collection ids, as `signature_groups(cfg, objects)` (the default)."""
        self.groups = []
        for ids in signature_groups(cfg, objects) if ids is None else ids:
            mix = SceneMix(build_worlds(cfg, [objects[i] for i in ids], categories))
            local = np.full(len(objects), -1, np.int32)
            local[ids] = np.arange(len(ids), dtype=np.int32)
            boxes = len(mix.first.sim.index.object_geoms) if cfg.representation == "boxes" else 0
            self.groups.append(Group(mix, ids, local, boxes))
        self.scenes = self.groups[0].mix.scenes
        self.category_of = np.array([o.category for o in objects])  # (n_objects,) category names

    def __len__(self) -> int:
        return len(self.groups)

    def objects_of(self, g: int, category: str) -> np.ndarray:
        """Collection ids (n,) of the category's objects in group g (empty where it has none)."""
        grp = self.groups[g]
        local = grp.mix.first.objects_of.get(category)  # a group's worlds name only its own categories
        return grp.ids[local] if local is not None else np.zeros(0, grp.ids.dtype)

    def shares(self, cells: list[tuple[str, str]]) -> np.ndarray:
        """(G, n_cells): the share of each cell's category's objects that group g holds."""
        return group_shares([grp.ids for grp in self.groups], self.category_of, cells)

    def choose(self, weights: np.ndarray, cells: list[tuple[str, str]]) -> tuple[int, np.ndarray]:
        """The group for the next batch and its cells' shares of that batch (`choose_group`)."""
        return choose_group(self.shares(cells), weights)

    def precompile(self, batch: int, threads: int = 0) -> dict[str, float]:
        """Compiles every group's sampler and simulator for batches of `batch` episodes, each in
        a host thread (0: two per group), before the first batch needs them (SceneMix.compile_jobs).
        -> seconds each took, named "<boxes>/<program>", and "wall" for all."""
        jobs = {f"{grp.boxes}/{name}": job for grp in self.groups for name, job in grp.mix.compile_jobs(batch).items()}

        def timed(name):
            t = time.perf_counter()
            jobs[name]()
            return time.perf_counter() - t

        t = time.perf_counter()
        with concurrent.futures.ThreadPoolExecutor(threads or len(jobs)) as pool:
            seconds = dict(zip(jobs, pool.map(timed, jobs)))
        return {**seconds, "wall": time.perf_counter() - t}


def group_shares(ids: list[np.ndarray], category_of: np.ndarray, cells: list[tuple[str, str]]) -> np.ndarray:
    """(G, n_cells): the share of each cell's category's objects that group g holds (each column
    sums to 1), from each group's collection ids and the collection's (n_objects,) categories."""
    n = np.array([[np.sum(category_of[i] == c) for c, _ in cells] for i in ids], float)
    return n / n.sum(axis=0, keepdims=True)


def choose_group(shares: np.ndarray, weights: np.ndarray) -> tuple[int, np.ndarray]:
    """The group for the next batch and its cells' shares of that batch, from `group_shares`
    (G, n_cells) and the cells' shares `weights` (n_cells,) of the episodes still needed
    (collect.cell_weights): the group that still needs the most (its cells' shares times its
    part of their objects; ties go to the smaller box count), so the groups fill together and
    the last batches of each are not spent on full cells. -> (g, (n_cells,) shares summing to 1)."""
    parts = shares * weights[None, :]
    g = int(np.argmax(parts.sum(axis=1)))
    return g, parts[g] / parts[g].sum()
