"""`python -m mjx_preafford.collect`: the grasp and pre-grasp datasets (PreAfford Sec. III-F).

Imperative shell around pure, jit-compiled pieces: placement and action sampling
(`placement`, `actions`), batched rollouts (`sim.Simulator`), cameras and clouds
(`camera`, `pointcloud`). The host spreads each batch over the (category, scene) cells in
proportion to the episodes they still need (one batch mixes scenes: all scenes share one
program, `world.SceneMix`; objects are grouped by box signature, one program pair per group and
one group per batch, `groups`), runs it, drops invalid episodes, keeps the records each cell still
needs, and commits them to a resumable zarr dataset (`dataset`).

  python -m mjx_preafford.collect --preset smoke --out runs/smoke      # CPU-sized: minutes, a tiny dataset
  python -m mjx_preafford.collect --out runs/grasp                     # the paper's sizes (40,000 records): a GPU's work
  python -m mjx_preafford.collect --batch 4096 --out runs/grasp        # one GPU, or all local GPUs
  python -m mjx_preafford.collect --task pregrasp --out runs/pregrasp
  # two hosts, the same command on each (process 0 writes; --out on process 0's disk):
  python -m mjx_preafford.collect --batch 8192 --coordinator host0:1234 --num-processes 2 --process-id {0,1}

Determinism: batch b uses the key fold_in(key(seed), b) and host choices seeded by (seed, b);
the quotas that steer them are part of each commit, so a resumed run continues exactly where
an uninterrupted one would be. On another number of devices (or processes) a batch holds the same
episodes (objects, placements, actions, cameras); states after gripper contact agree to physical
tolerance only (XLA rounds differently once the batch is split, and contact dynamics amplify it),
so a label at its threshold can flip, and as the quotas steer the later batches the two datasets
part from there. tests/test_collect.py finds the records of 1 and 4 (fake CPU) devices the same
episodes, ids and labels, inputs within 1e-4 and states after contact within 2 cm / 0.02 rad.
Each session of a dataset records the device kind and count that wrote it (manifest `sessions`).

A record re-runs exactly from its placed pose (`placed_pos`, `placed_quat`) and its sampled action
(`action_sampled`, the world-frame action before the object settled); `action` is that action
carried along with the settling object, the one the primitive executed. `pinch` (grasp) and
`toward_feature` (pre-grasp) say how the action was drawn (`actions`): a rim pinch of a flat
object, or one of the pushes directed toward the episode's feature.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import jax
import numpy as np

from mjx_preafford.data.config import PRESETS, CollectConfig
from mjx_preafford.core import cli, distributed
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.objects import table_mismatches
from mjx_preafford.sim.placement import FEATURES
from mjx_preafford.core.stats import wilson
from mjx_preafford.data.groups import Group, Groups, signature_groups
from mjx_preafford.sim import resolve_engine
from mjx_preafford.data.world import load_objects

GPU_BATCH, CPU_BATCH = 4096, 16


def default_batch() -> int:
    return GPU_BATCH if jax.default_backend() in ("gpu", "cuda", "rocm") else CPU_BATCH


def columns(cfg: CollectConfig) -> dict:
    from mjx_preafford.data.dataset import Column
    a = 6 if cfg.task == "grasp" else 5
    cols = {
        "batch": Column("int32"), "episode": Column("int32"), "scene": Column("int8"), "object": Column("int32"),
        "category": Column("int8"), "feature": Column("int8"),
        "placed_pos": Column("float32", (3,)), "placed_quat": Column("float32", (4,)),
        "pos_before": Column("float32", (3,)), "quat_before": Column("float32", (4,)),
        "pos_after": Column("float32", (3,)), "quat_after": Column("float32", (4,)),
        "action": Column("float32", (a,)), "action_sampled": Column("float32", (a,)),
        "rotation": Column("float32"), "fell": Column("bool"),
        "unsafe": Column("bool"), "camera_rotation": Column("float32", (3, 3)), "camera_position": Column("float32", (3,)),
    }
    # How the action was drawn (actions module doc): a rim pinch of a flat object, or a push
    # toward the episode's feature (the 30 % share), so analyses can split rates by mode.
    if cfg.task == "grasp":
        cols.update(success=Column("bool"), lift=Column("float32"), drift=Column("float32"), pinch=Column("bool"),
                    blocked=Column("bool"))
    else:
        cols.update(object_displacement=Column("float32", (3,)), gripper_displacement=Column("float32", (3,)),
                    object_push_displacement=Column("float32", (3,)), toward_feature=Column("bool"))
    if cfg.clouds:
        names = ["cloud"] if cfg.task == "grasp" else ["cloud_before", "cloud_after"]
        for n in names:
            cols[n] = Column("float16", (cfg.cloud_points, 4))
    return cols


class Quotas:
    """Per-(category, scene) targets. grasp: successes and failures apart; pregrasp: records.

    Each label starts at an even share of its total (`target`: ceil(total / cells)) and stops at
    its total: when the cells do not divide it, the first cells (in category, scene order) hold
    the share and the others a record less (cells differ by one record at most, the totals are
    exact; `_balance`). A cell's
    label is *given up* when it cannot be filled within the cell's budget of `cfg.cell_budget` x
    its share's episodes: once even the upper end of the 95 % Wilson interval of that label's
    rate per episode tried says its missing records would take more than the budget (or the
    budget is spent). Random grasps of a flat phone almost never succeed, so without this a cell
    that cannot produce successes would take every later batch; with it the cell goes on only
    until its other labels are full.

    What given-up cells leave missing is spread over the other cells by water-filling (`plan`):
    the cells that can (by the same rule) are raised to one common *level*, the smallest at which
    the cells' records add up to the label's total; a cell that can fill its share but not the
    level keeps its share. So the dataset still holds `--successes` successes while some cells
    can produce them. A raised level can be out of another cell's reach, which raises the level
    again; the plan is the fixed point of the two rules, re-made from the counts before every
    batch. It is greedy in time: a cell raised early may end above one capped later (in a replay
    of measured rates, mug cells ended at 610-1,060 successes), but every cell that can fill its
    share holds it. Short cells are reported (summary, manifest).
    """

    def __init__(self, cfg: CollectConfig, categories: tuple[str, ...]):
        self.cells = [(c, s) for c in categories for s in cfg.scenes]
        self.names = [f"{c}/{s}" for c, s in self.cells]
        n = len(self.cells)
        self.labelled = cfg.task == "grasp"
        if self.labelled:
            self.total = {"success": cfg.successes, "failure": cfg.failures}
        else:
            self.total = {"record": cfg.successes + cfg.failures}
        self.target = {lab: math.ceil(t / n) for lab, t in self.total.items()}  # the even share per cell
        self.cell_budget = cfg.cell_budget
        self.budget = cfg.cell_budget * sum(self.target.values())  # episodes per cell

    def empty(self) -> dict:
        """Counts of a new dataset: stored records per cell and label ("cells"), episodes tried
        per cell ("tried", invalid included) and valid episodes seen per cell and label ("seen",
        surplus included: the rates the give-up rule reads)."""
        return {"cells": {k: {lab: 0 for lab in self.target} for k in self.names}, "tried": {k: 0 for k in self.names},
                "seen": {k: {lab: 0 for lab in self.target} for k in self.names}, "invalid": 0, "surplus": 0,
                "episodes": 0}

    def _gives_up(self, counts: dict, name: str, lab: str, level: int) -> bool:
        """Whether cell `name` cannot bring `lab` up to `level` within its budget (the Wilson
        upper bound of k / n is positive for every n > 0; an untried cell gives up nothing)."""
        tried, have = counts["tried"][name], counts["cells"][name][lab]
        if tried == 0 or have >= level:
            return False
        return tried + (level - have) / wilson(counts["seen"][name][lab], tried)[1] > self.budget

    def _level(self, counts: dict, lab: str, gone: set[str], capped: set[str]) -> int:
        """The smallest level >= the even share at which the records of the given-up cells,
        max(records, share) of the capped ones and max(records, level) of the others reach the
        label's total (the share when no cell is left to raise)."""
        share, have = self.target[lab], {k: counts["cells"][k][lab] for k in self.names}
        fixed = sum(have[k] for k in gone) + sum(max(have[k], share) for k in capped)
        rest = [have[k] for k in self.names if k not in gone and k not in capped]
        if not rest:
            return share
        lo, hi = share, max(share, self.total[lab])  # hi always suffices: one cell alone reaches the total
        while lo < hi:  # the sum is non-decreasing in the level
            mid = (lo + hi) // 2
            if fixed + sum(max(h, mid) for h in rest) >= self.total[lab]:
                hi = mid
            else:
                lo = mid + 1
        return lo

    def plan(self, counts: dict) -> dict:
        """-> {"level": {label: level}, "targets": {cell: {label: target}}, "given_up": {cell:
        [labels]}}, a function of the counts alone (see the class docstring). Given-up cells
        (short of their share) are fixed; as the level rises more cells are capped at their
        share, which raises the level: both only grow, so the loop ends within one pass per cell."""
        level, targets = {}, {k: {} for k in self.names}
        given_up = {k: [] for k in self.names}
        for lab, share in self.target.items():
            gone = {k for k in self.names if self._gives_up(counts, k, lab, share)}
            capped, lev = set(), share
            for _ in range(len(self.names) + 1):
                lev = max(lev, self._level(counts, lab, gone, capped))
                new = {k for k in self.names if k not in gone and self._gives_up(counts, k, lab, lev)}
                if new == capped:
                    break
                capped = new
            level[lab] = lev
            # A label stops at its total: with a total the cells do not divide, the shares
            # (rounded up) would store up to one record per cell more than was asked for.
            reached = _label_totals(counts, (lab,))[lab] >= self.total[lab]
            for k in self.names:
                targets[k][lab] = share if k in gone or k in capped else lev
                if reached:
                    targets[k][lab] = min(targets[k][lab], counts["cells"][k][lab])
                if k in gone:
                    given_up[k].append(lab)
            self._balance(counts, lab, targets, gone)
        return {"level": level, "targets": targets, "given_up": given_up}

    def _balance(self, counts: dict, lab: str, targets: dict, gone: set[str]) -> None:
        """Cuts the targets of the cells not given up on `lab` (in place) to add up to what the
        given-up cells leave of the total, when they add up to more (rounded-up shares, a level
        that overshoots): to the largest common level their records allow, and the spare records
        one each to the first cells in cell order. Without the cut the label would stop at its
        total first come, first served, and the cells drawn last in the final batch could end
        several records short of the others."""
        have = {k: counts["cells"][k][lab] for k in self.names}
        free = [k for k in self.names if k not in gone]
        if not free:
            return
        room = self.total[lab] - sum(have[k] for k in gone)
        upper = {k: max(targets[k][lab], have[k]) for k in free}

        def filled(level: int) -> int:
            return sum(min(upper[k], max(have[k], level)) for k in free)

        lo, hi = 0, max(upper.values())
        if filled(hi) <= room:
            return  # nothing to cut
        while lo < hi:  # the largest level at which the cells fit the room (filled(0) <= room)
            mid = (lo + hi + 1) // 2
            if filled(mid) <= room:
                lo = mid
            else:
                hi = mid - 1
        spare = room - filled(lo)  # < the cells that level lo + 1 would raise
        for k in free:
            targets[k][lab] = min(upper[k], max(have[k], lo))
            if spare > 0 and have[k] <= lo < upper[k]:
                targets[k][lab] += 1
                spare -= 1

    def given_up_labels(self, counts: dict, category: str, scene: str, plan: dict | None = None) -> list[str]:
        """The cell's labels given up (see the class docstring)."""
        return (plan or self.plan(counts))["given_up"][f"{category}/{scene}"]

    def remaining(self, counts: dict, category: str, scene: str, plan: dict | None = None) -> int:
        """Records the cell still needs of the labels it can still fill (0: full or given up)."""
        plan = plan or self.plan(counts)
        key = f"{category}/{scene}"
        cell, dropped = counts["cells"][key], plan["given_up"][key]
        return sum(max(0, plan["targets"][key][lab] - cell[lab]) for lab in self.target if lab not in dropped)

    def done(self, counts: dict, plan: dict | None = None) -> bool:
        plan = plan or self.plan(counts)
        return all(self.remaining(counts, c, s, plan) == 0 for c, s in self.cells)

    def short_cells(self, counts: dict, plan: dict | None = None) -> dict[str, list[str]]:
        """Cells that were given up on a label, short of their share: {"cat/scene": [labels]}."""
        plan = plan or self.plan(counts)
        return {k: v for k, v in plan["given_up"].items() if v}


def cell_weights(quotas: Quotas, counts: dict, plan: dict | None = None) -> np.ndarray:
    """Shares (len(quotas.cells),) of the next batch's episodes: each cell's expected episodes
    still needed, the slowest of its labels still filling, missing records x (tried + 2) /
    (seen + 1) (the rate per episode tried, Laplace-smoothed: an untried cell counts 2 episodes
    per record). Cells then tend to fill together, so the last batches waste little on cells
    that are already full. Uniform when nothing is needed."""
    plan = plan or quotas.plan(counts)
    need = np.zeros(len(quotas.cells))
    for j, name in enumerate(quotas.names):
        tried, seen, cell = counts["tried"][name], counts["seen"][name], counts["cells"][name]
        need[j] = max([(plan["targets"][name][lab] - cell[lab]) * (tried + 2) / (seen[lab] + 1)
                       for lab in quotas.target
                       if lab not in plan["given_up"][name] and cell[lab] < plan["targets"][name][lab]], default=0.0)
    return need / need.sum() if need.sum() > 0 else np.full(len(need), 1 / len(need))


def choose_batch(rng: np.random.Generator, groups: Groups, quotas: Quotas, counts: dict, batch: int,
                 plan: dict | None = None) -> tuple[int, np.ndarray, np.ndarray]:
    """Host choice of the batch's episodes: the group that still needs the most (Groups.choose),
    then cells drawn in proportion to their `cell_weights` within it, an object of the cell's
    category in the group for each. -> (group g, scene ids (B,) into groups.scenes, collection
    object ids (B,))."""
    g, p = groups.choose(cell_weights(quotas, counts, plan), quotas.cells)
    cells = rng.choice(len(quotas.cells), size=batch, p=p)
    scene_of_cell = np.array([groups.scenes.index(s) for _, s in quotas.cells], np.int32)
    ids = np.array([rng.choice(groups.objects_of(g, quotas.cells[j][0])) for j in cells], np.int32)
    return g, scene_of_cell[cells], ids


def accept(out: dict, quotas: Quotas, counts: dict, groups: Groups, plan: dict | None = None) -> np.ndarray:
    """Which episodes become records (in episode order), updating counts in place. The targets
    are the plan's at the batch's start (a function of the committed counts)."""
    targets = (plan or quotas.plan(counts))["targets"]
    stored = _label_totals(counts, quotas.target)
    keep = np.zeros(len(out["invalid"]), bool)
    counts["episodes"] += len(keep)
    for e in range(len(keep)):
        name = f"{groups.category_of[out['object'][e]]}/{groups.scenes[out['scene'][e]]}"
        counts["tried"][name] += 1
        if out["invalid"][e]:
            counts["invalid"] += 1
            continue
        cell = counts["cells"][name]
        label = ("success" if out["success"][e] else "failure") if quotas.labelled else "record"
        counts["seen"][name][label] += 1
        if cell[label] < targets[name][label] and stored[label] < quotas.total[label]:
            cell[label] += 1
            stored[label] += 1
            keep[e] = True
        else:
            counts["surplus"] += 1
    return keep


def run_batch(group: Group, cfg: CollectConfig, key: jax.Array, scene_ids: np.ndarray, ids: np.ndarray) -> dict:
    """Sample, simulate and (optionally) render one batch of collection object ids (B,), all of
    `group`, in scenes scene_ids (B,) (indices into its mix's scenes). -> numpy columns, leading
    axis B ("object": the collection ids)."""
    mix, local = group.mix, group.local[ids]
    ep, feature, mode = mix.sample(key, scene_ids, local)
    out = mix.simulate(ep, scene_ids)
    k_cam = jax.random.fold_in(key, 1)
    cams = mix.cameras(k_cam, out.object_pos_before)
    rec = {"object": np.asarray(ids, np.int32), "scene": np.asarray(scene_ids, np.int8),
           "feature": np.asarray(feature), "placed_pos": np.asarray(ep.object_pos),
           "placed_quat": np.asarray(ep.object_quat), "pos_before": np.asarray(out.object_pos_before),
           "quat_before": np.asarray(out.object_quat_before), "pos_after": np.asarray(out.object_pos_after),
           "quat_after": np.asarray(out.object_quat_after), "action": np.asarray(out.action),
           "action_sampled": np.asarray(ep.action),
           "rotation": np.asarray(out.rotation), "fell": np.asarray(out.fell), "unsafe": np.asarray(out.unsafe),
           "invalid": np.asarray(out.invalid), "camera_rotation": np.asarray(cams.rotation),
           "camera_position": np.asarray(cams.position)}
    if cfg.task == "grasp":
        # A grasp whose gripper starts in contact (with physics that stayed sound) is a failure
        # record, not a dropped episode: evaluation scores such a grasp as a failure too, and
        # the grasp critic needs these negatives (actions.sample_grasp's blocked pinches).
        blocked = np.asarray(out.start_contact)
        rec["invalid"] = rec["invalid"] & ~blocked
        rec.update(success=np.asarray(out.success) & ~blocked, lift=np.asarray(out.lift),
                   drift=np.asarray(out.drift), pinch=np.asarray(mode), blocked=blocked)
    else:
        rec.update(object_displacement=np.asarray(out.object_displacement),
                   gripper_displacement=np.asarray(out.gripper_displacement),
                   object_push_displacement=np.asarray(out.object_push_displacement), toward_feature=np.asarray(mode))
    if cfg.clouds:
        k_cloud = jax.random.fold_in(key, 2)
        view = dict(n_points=cfg.cloud_points, resolution=cfg.camera_resolution)
        if cfg.task == "grasp":
            rec["cloud"] = mix.clouds(k_cloud, scene_ids, local, out.object_pos_before, out.object_quat_before, cams,
                                      **view)
        else:
            rec["cloud_before"] = mix.clouds(k_cloud, scene_ids, local, out.object_pos_before,
                                             out.object_quat_before, cams, **view)
            rec["cloud_after"] = mix.clouds(k_cloud, scene_ids, local, out.object_pos_after, out.object_quat_after,
                                            cams, **view)
    return rec


def collect(cfg: CollectConfig) -> dict:
    """Runs the collection to its quotas (or max_batches). -> final counts summary.

    Multi-host (cfg.coordinator): call it in every process with the same config before any other
    JAX computation; process 0 writes, all return the same counts.
    """
    cfg = cfg.validate()
    distributed.initialize(cfg.coordinator, cfg.num_processes, cfg.process_id)
    what = "--batch"
    if cfg.batch == 0:  # the error below names the automatic batch as such: the user never typed it
        what = "--batch 0 (automatic) ="
        cfg = dataclasses.replace(cfg, batch=default_batch())
    n_dev = jax.device_count()
    if cfg.batch % n_dev:
        n_proc = jax.process_count()
        where = f"{n_dev} devices of {n_proc} processes" if n_proc > 1 else f"{n_dev} local devices"
        raise PreAffordError(f"{what} {cfg.batch} is not divisible by the {where}; use --batch with a multiple of "
                             f"{n_dev}")
    categories = cfg.category_list()
    cols = columns(cfg)
    from mjx_preafford.data.dataset import check_resumable  # another config in --out: said before the objects are built
    distributed.on_main(lambda: check_resumable(cfg.out, cfg.dataset_key(), cols, seed=cfg.seed, replace_empty=True),
                        f"open --out {cfg.out}")
    objects = load_objects(cfg, categories)
    quotas = Quotas(cfg, categories)
    program_groups = signature_groups(cfg, objects)
    groups = Groups(cfg, objects, categories, program_groups)
    check_memory(cfg, groups, what)  # before the dataset is opened and anything compiles
    meta = {"objects": [o.table_entry() for o in objects],
            # The objects simulated together (one program each, groups.py): what a re-run needs.
            "program_groups": [ids.tolist() for ids in program_groups],
            "scenes": list(cfg.scenes), "categories": list(categories), "features": list(FEATURES),
            "device": str(jax.devices()[0]), "devices": n_dev, "processes": jax.process_count(),
            "engine": resolve_engine(cfg.engine)}
    # Only process 0 touches the dataset; the others get its resume state.
    writer = distributed.on_main(lambda: _open_writer(cfg, cols, meta), f"open --out {cfg.out}")
    if writer is not None and (note := writer_note(writer, quotas)):
        print(note, file=sys.stderr, flush=True)
    state = distributed.broadcast_json(None if writer is None else
                                       {"counts": writer.counts or quotas.empty(), "next_batch": writer.next_batch})
    counts = state["counts"]
    if quotas.done(counts):
        try:  # a run killed after its last batch but before done(): the manifest is completed now
            distributed.on_main(lambda: writer.complete or writer.done(summarize(counts, quotas)),
                                f"complete the manifest of {cfg.out}")
        finally:
            if writer is not None:
                writer.close()
        return counts
    try:  # the folder lock is released however the run ends (a notebook may retry)
        if distributed.is_main():  # compiles take minutes on a CPU: say what the silence is
            print(compile_note(cfg, groups), file=sys.stderr, flush=True)
        groups.precompile(cfg.batch)  # every program at once, before the first batch needs them
        max_batches = cfg.max_batches or 20 * math.ceil((cfg.successes + cfg.failures) / cfg.batch) + 20
        root = jax.random.key(cfg.seed)
        bar = _progress(cfg, quotas, counts) if writer is not None else None
        start, episodes0 = time.perf_counter(), counts["episodes"]
        b = state["next_batch"]
        while b < max_batches:
            plan = quotas.plan(counts)  # one per batch: its choice and its acceptance read the same targets
            if quotas.done(counts, plan):
                break
            rng = np.random.default_rng([cfg.seed, b])
            g, scene_ids, ids = choose_batch(rng, groups, quotas, counts, cfg.batch, plan)
            rec = run_batch(groups.groups[g], cfg, jax.random.fold_in(root, b), scene_ids, ids)
            keep = accept(rec, quotas, counts, groups, plan)
            rec.update(batch=np.full(cfg.batch, b, np.int32), episode=np.arange(cfg.batch, dtype=np.int32),
                       category=np.array([categories.index(groups.category_of[i]) for i in ids], np.int8))
            # A failed write stops every process, not only process 0.
            distributed.on_main(lambda: writer.append(b, {k: v[keep] for k, v in rec.items() if k in cols}, counts),
                                f"write batch {b} to {cfg.out}")
            b += 1
            if bar is not None:
                rate = (counts["episodes"] - episodes0) / (time.perf_counter() - start)
                bar.update(_stored(counts) - bar.n)
                bar.set_postfix(rollouts_s=f"{rate:.1f}", invalid=counts["invalid"])
        if bar is not None:
            bar.close()
        summary = summarize(counts, quotas)
        if quotas.done(counts):
            distributed.on_main(lambda: writer.done(summary), f"complete the manifest of {cfg.out}")
        else:  # what the unfinished dataset holds, and why it stopped
            summary["stopped"] = (f"at --max-batches {max_batches} before every cell was full or given up; rerun "
                                  "with a larger --max-batches to go on")
            distributed.on_main(lambda: writer.summarize(summary), f"write the manifest of {cfg.out}")
    finally:
        if writer is not None:
            writer.close()
    if distributed.is_main():
        print(format_summary(counts, quotas, b, max_batches))
        print(format_modes(cfg.out, cfg.task))
    return counts


def check_memory(cfg: CollectConfig, groups: Groups, what: str = "--batch") -> None:
    """A PreAffordError when a batch of cfg.batch episodes cannot fit (memory.collection_bytes
    of the largest group against the device's memory; on a CPU the devices and MuJoCo C share
    the host's RAM), before anything is compiled."""
    from mjx_preafford.data import memory
    clouds = (1 if cfg.task == "grasp" else 2) if cfg.clouds else 0
    per = [memory.collection_bytes(grp.mix.first.sim.shared, cfg.task, clouds, cfg.cloud_points)
           for grp in groups.groups]
    device, host = max(p["device"] for p in per), max(p["host"] for p in per)
    local = cfg.batch // jax.process_count()  # this host's part of the batch
    dev = jax.local_devices()[0]
    free, where = memory.available(dev)
    if dev.platform == "cpu":
        memory.check_batch(local, device + host, free, where, what=what)
    else:
        memory.check_batch(cfg.batch, device, free, where, what=what, share=jax.device_count())
        memory.check_batch(local, host, memory.host_ram(), "the host has", what=what)


def compile_note(cfg: CollectConfig, groups: Groups) -> str:
    """The line printed before the collection's programs compile."""
    engine = groups.groups[0].mix.first.sim.shared.engine
    programs = "sampler" + ({"mjx": " and MJX simulator", "warp": " and MJX-Warp simulator"}.get(engine)
                             or " (MuJoCo C runs the physics)")
    cache = jax.config.jax_compilation_cache_dir
    return (f"compiling the {programs} of {len(groups)} object group(s) for batches of {cfg.batch} (minutes "
            f"on a CPU; {f'later runs of this setting load it from {cache}' if cache else 'compilation cache off'})")


def format_modes(path, task: str) -> str:
    """One line on how the stored records' actions were drawn (the `pinch` / `toward_feature`
    columns of the dataset at `path`): grasp data, the rim pinches' share and success rate
    against the other grasps'; pre-grasp data, the share of pushes toward the feature."""
    from mjx_preafford.data.dataset import Dataset
    ds = Dataset(path)
    n = len(ds)
    if not n:
        return "no records stored yet"
    if task == "grasp":
        pinch, success = ds["pinch"], ds["success"]
        rate = lambda m: f"{100 * success[m].mean():.1f} % succeed" if m.any() else "none"  # noqa: E731
        return (f"rim pinches: {int(pinch.sum()):,} of {n:,} records ({rate(pinch)}); "
                f"other grasps: {int((~pinch).sum()):,} ({rate(~pinch)})")
    toward = ds["toward_feature"]
    return f"pushes toward the feature: {int(toward.sum()):,} of {n:,} records ({100 * toward.mean():.1f} %)"


def _open_writer(cfg: CollectConfig, cols: dict, meta: dict):
    """The dataset writer of --out (a new dataset, or the one to resume). -> DatasetWriter.
    A resume whose stored object table differs from this build's is refused before the manifest
    records a session of it."""
    from mjx_preafford.data.dataset import DatasetWriter

    def same_objects(manifest: dict) -> None:
        if changed := table_mismatches((manifest.get("meta") or {}).get("objects", []), meta["objects"]):
            raise PreAffordError(f"{cfg.out} holds records of other objects than this version builds from the "
                                 "same config; resuming would mix them: " + "; ".join(changed))

    hosts = {k: meta[k] for k in ("device", "devices", "processes", "engine")}  # a resume may run on others
    return DatasetWriter(cfg.out, cfg.dataset_key(), cols, seed=cfg.seed, meta=meta, check_resume=same_objects,
                         session=hosts, replace_empty=True)


def writer_note(writer, quotas: Quotas) -> str | None:
    """The line said when --out was not a new folder: an empty dataset of another config
    replaced, or a dataset resumed (from how many records and batches), else None."""
    if writer.replaced:
        return f"note: {writer.replaced}"
    if writer.next_batch == 0:
        return None
    total = sum(quotas.total.values())
    state = "complete, nothing left to collect" if writer.complete else f"resuming at batch {writer.next_batch}"
    return (f"{writer.path}: {writer.committed:,} of {total:,} records already committed in "
            f"{writer.next_batch} batch(es); {state}")


def _label_totals(counts: dict, labels) -> dict[str, int]:
    """Stored records of each label, over all cells."""
    return {lab: sum(c[lab] for c in counts["cells"].values()) for lab in labels}


def _stored(counts: dict) -> int:
    return sum(sum(v.values()) for v in counts["cells"].values())


def _progress(cfg: CollectConfig, quotas: Quotas, counts: dict):
    if not cfg.progress:
        return None
    from tqdm import tqdm
    total = sum(quotas.total.values())
    return tqdm(total=total, initial=_stored(counts), unit="rec", desc=f"{cfg.task} -> {cfg.out}", file=sys.stderr)


def summarize(counts: dict, quotas: Quotas) -> dict:
    """The manifest's summary: stored records per label ("labels", against "totals"), the even
    share per cell ("targets") and the cells short of it ("given_up"); a run that stops before
    its quotas are full adds why ("stopped") and stores it too, with `complete` false."""
    labels = _label_totals(counts, quotas.target)
    return {"stored": _stored(counts), "invalid": counts["invalid"], "surplus": counts["surplus"],
            "episodes": counts["episodes"], "labels": labels, "totals": quotas.total, "targets": quotas.target,
            "given_up": quotas.short_cells(counts)}


def format_summary(counts: dict, quotas: Quotas, batches: int, max_batches: int) -> str:
    plan = quotas.plan(counts)
    keys = list(quotas.target)
    held = _label_totals(counts, keys)
    lines = [f"{'cell':28s}" + "".join(f"{k:>10s}" for k in keys) + f"{'target now':>12s}{'tried':>10s}"]
    for c, s in quotas.cells:
        name = f"{c}/{s}"
        cell = counts["cells"][name]
        lines.append(f"{name:28s}" + "".join(f"{cell[k]:>10d}" for k in keys)
                     + f"{'/'.join(str(plan['targets'][name][k]) for k in keys):>12s}{counts['tried'][name]:>10d}"
                     + "".join(f"  {lab} short of the share {quotas.target[lab]}: "
                               + ("others made up the total" if held[lab] >= quotas.total[lab] else "given up")
                               for lab in plan["given_up"][name]))
    flags = {"success": "--successes", "failure": "--failures", "record": "--successes + --failures"}
    asked = [f"{lab} {held[lab]:,} (asked: {flags[lab]} {quotas.total[lab]:,})" for lab in keys]
    lines.append("stored " + ", ".join(asked)
                 + f"; even share per cell {'/'.join(str(quotas.target[k]) for k in keys)} (rounded up); cells "
                 "raised above it make up what short cells leave missing")
    lines.append(f"episodes {counts['episodes']}, invalid {counts['invalid']} (dropped), surplus {counts['surplus']} "
                 f"(cell already full), batches {batches}")
    given_up = quotas.short_cells(counts, plan)
    if given_up:
        lines.append(f"{len(given_up)} cell(s) left short of a label's target: at the label rates seen there, "
                     f"filling it would take more than --cell-budget {quotas.cell_budget:g} x the even share "
                     f"({quotas.budget:,.0f} episodes per cell); the other cells' targets were raised to make up "
                     "the totals where they could; raise --cell-budget to insist")
    if not quotas.done(counts, plan):
        lines.append(f"stopped at --max-batches {max_batches} before every cell was full or given up; rerun with a "
                     "larger --max-batches to go on")
    return "\n".join(lines)


def parse(argv=None) -> CollectConfig:
    """`--preset NAME` picks the defaults (default, smoke); every other flag overrides them."""
    return cli.parse(CollectConfig, PRESETS, argv, prog="python -m mjx_preafford.collect", doc=__doc__)


def main(argv=None) -> None:
    cli.run(lambda: collect(parse(argv)))


if __name__ == "__main__":
    main()
