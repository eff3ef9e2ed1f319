"""Dataset records -> network batches (the input side of `losses.make_loss_fn`).

Host side: `load_records` opens a dataset of `python -m mjx_preafford.collect`, rebuilds its
object list exactly as the collector did (`world.load_objects` with the stored config), keeps
the small per-record columns in memory and, for the pre-grasp task, joins the relay targets
(`python -m mjx_preafford.relay`) on the record index. `split_by_object` holds out whole object
instances for validation; `Sampler` draws training batches from an explicit numpy Generator
(same seed, same batches; its state is saved with training checkpoints).

Device side: one jitted program per batch shape (`make_batch`) renders each record's cloud
with the collector's camera (`pointcloud.render_clouds`: the stored camera pose, the object
pose before the action) or, when the dataset stores clouds, recomputes only their frame; then
expresses the action in the cloud frame (`frames`), finds the contact point's nearest object
point and masks the samples that cannot be used:

  * the cloud has no object point (camera looking past the object): `n_invalid_cloud`;
  * the contact point is farther than `contact_tolerance` from every object point: `n_far_contact`.

Masked samples keep finite placeholder values and weight 0; they are counted, never used.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.perception import frames
from mjx_preafford.perception.banks import make_object_bank, make_scene_bank
from mjx_preafford.perception.camera import Camera, Intrinsics
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.dataset import Column, Dataset, DatasetChain, open_dataset
from mjx_preafford.core.errors import SEED_MAX, PreAffordError
from mjx_preafford.objects import VISUAL_FINGERPRINT, table_mismatches
from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds

__all__ = ["KINDS", "TRACES", "Records", "SampleConfig", "Sampler", "BatchMaker", "collect_config",
           "balance", "concat_records", "eval_batches", "load_records", "make_batch", "split_by_object"]

KINDS = {"grasp": "grasp", "pregrasp": "push"}  # dataset task -> network action kind
FOVY = 35.0  # degrees: the collector's camera (world.World.clouds)
TRACES: collections.Counter = collections.Counter()  # traces of the jitted programs (tests)
_SMALL = ("object", "scene", "pos_before", "quat_before", "camera_rotation", "camera_position", "action")
# The frame of a stored cloud comes from the same code path as at collection, with 1 point:
# the frame (crop centre) and validity depend only on the rendered pixels, not on the sampling.
_FRAME_ONLY = CloudConfig(n_points=1, min_object=0, max_object=0)


@dataclasses.dataclass(frozen=True)
class SampleConfig:
    """How records become batches.

    points: N per cloud; resolution: square image size (px) when rendering (fovy 35 deg);
    contact_tolerance: m, farther contacts are masked; val_fraction: share of each category's
    object instances held out (>= 1 when the category has 2+); split_seed: fixes that split;
    stored_clouds: use the dataset's clouds when it has them; render_chunk: episodes rendered
    at once (bounds memory, see pointcloud.render_clouds).
    """

    points: int = 8192
    resolution: int = 448
    contact_tolerance: float = 0.02
    val_fraction: float = 0.2
    split_seed: int = 0
    stored_clouds: bool = True
    render_chunk: int = 64

    def __post_init__(self):
        if self.points < 1 or self.resolution < 8:
            raise PreAffordError(f"points ({self.points}) must be >= 1 and resolution ({self.resolution}) >= 8")
        if not self.contact_tolerance > 0:
            raise PreAffordError(f"contact_tolerance must be > 0 m, got {self.contact_tolerance}")
        if not 0 <= self.val_fraction < 1:
            raise PreAffordError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.render_chunk < 1:
            raise PreAffordError(f"render_chunk must be >= 1, got {self.render_chunk}")
        if not 0 <= self.split_seed <= SEED_MAX:  # numpy seeds the split: same range as the CLIs' seeds
            raise PreAffordError(f"split_seed must lie in 0 .. {SEED_MAX}, got {self.split_seed}")


# --------------------------------------------------------------------------- host: records


def collect_config(key: dict) -> CollectConfig:
    """The CollectConfig back from its `dataset_key()` JSON (lists -> tuples, str -> Path)."""
    names = {f.name for f in dataclasses.fields(CollectConfig)}
    key = {k: v for k, v in key.items() if k not in ("physics", "quota_rule", "sampler_rule")}  # provenance
    if unknown := sorted(set(key) - names):
        raise PreAffordError(f"dataset config has keys {unknown} unknown to this CollectConfig "
                             "(collected by another version of mjx_preafford?)")
    kw = dict(key)
    for k in ("scenes", "categories", "meshes"):
        kw[k] = tuple(kw.get(k, ()))
    if kw.get("shapenet_root") is not None:
        kw["shapenet_root"] = Path(kw["shapenet_root"])
    return CollectConfig(**kw)


@dataclasses.dataclass(eq=False)
class Records:
    """A dataset's records on the host. R records; `usable` those with a training target.

    columns: object (R,) int, scene (R,) int, pos_before (R, 3) m, quat_before (R, 4) wxyz,
    camera_rotation (R, 3, 3), camera_position (R, 3) m, action (R, A) world (see frames).
    target (R,) float32: grasp success in {0, 1} / relay target (NaN where there is none).
    good (R,) bool: a successful action, what the proposal network (cVAE) learns from: a grasp
    success / a successful push (the relay's `success`: graspability up by more than 40 %).
    excluded: counts of records left out before sampling, by reason.
    """

    path: Path
    task: str
    collect: CollectConfig
    objects: list
    categories: tuple
    scenes: tuple
    columns: dict
    target: np.ndarray
    usable: np.ndarray
    excluded: dict
    dataset: Dataset | DatasetChain  # a chain of several datasets: concat_records
    cloud_column: str | None  # stored clouds (R, N, 4) float16, or None
    relay: Path | None = None
    relay_records: int = 0
    good: np.ndarray | None = None

    @property
    def kind(self) -> str:
        return KINDS[self.task]

    def __len__(self) -> int:
        return len(self.target)


def load_records(data, relay=None, *, task: str | None = None, need_targets: bool = True, more=()) -> Records:
    """Open the dataset at `data` (and for pre-grasp the relay dataset at `relay`).

    need_targets=False opens a pre-grasp dataset without its relay (targets NaN): what the
    relay itself does to render and score the records. more: further (dataset, relay) pairs
    whose records follow `data`'s in one Records (`concat_records`): the pipeline's later push
    rounds, collected with the first one's settings and another seed."""
    if more:
        pairs = ((data, relay), *more)
        first = open_dataset(data)
        for d, _ in more:  # before any objects are built
            _check_same_settings(first, open_dataset(d))
        return concat_records([load_records(d, r, task=task, need_targets=need_targets) for d, r in pairs])
    from mjx_preafford.data.world import load_objects
    ds = open_dataset(data)
    man = ds.manifest
    key, meta = man.get("config") or {}, man.get("meta") or {}
    got = key.get("task")
    if got not in KINDS:
        raise PreAffordError(f"{ds.path} is not a grasp or pre-grasp dataset (config task {got!r})")
    if task is not None and got != task:
        raise PreAffordError(f"{ds.path} holds a {got} dataset, not {task}: pass --task {got} or another --data")
    if len(ds) == 0:
        raise PreAffordError(f"{ds.path} is an empty dataset (0 committed records)")
    cfg = collect_config(key)
    categories = tuple(meta.get("categories") or cfg.category_list())
    objects = load_objects(cfg, categories)
    current = [o.table_entry() for o in objects]
    if changed := table_mismatches(meta.get("objects", []), current, VISUAL_FINGERPRINT):  # else: wrong clouds
        raise PreAffordError(f"{ds.path}: the objects rebuilt from its config are not the ones it was collected "
                             "with: " + "; ".join(changed))
    scenes = tuple(meta.get("scenes") or cfg.scenes)
    cols = {k: ds[k] for k in _SMALL}
    if (bad := cols["object"][(cols["object"] < 0) | (cols["object"] >= len(objects))]).size:
        raise PreAffordError(f"{ds.path}: object ids {bad[:5].tolist()} lie outside its {len(objects)} objects")
    if (bad := cols["scene"][(cols["scene"] < 0) | (cols["scene"] >= len(scenes))]).size:
        raise PreAffordError(f"{ds.path}: scene ids {bad[:5].tolist()} lie outside its scenes {scenes}")
    n = len(ds)
    stored = ("cloud" if got == "grasp" else "cloud_before")
    rec = Records(Path(data), got, cfg, objects, categories, scenes, cols, np.zeros(n, np.float32),
                  np.arange(n), {}, ds, stored if stored in ds else None)
    if got == "grasp":
        if relay is not None:
            raise PreAffordError("--relay is only for the pre-grasp task; the grasp task trains on success labels")
        rec.target = ds["success"].astype(np.float32)
        rec.good = ds["success"].astype(bool)
        return rec
    if relay is None and not need_targets:
        rec.target = np.full(n, np.nan, np.float32)
        rec.good = np.zeros(n, bool)
        return rec
    if relay is None:
        raise PreAffordError(f"{ds.path} is a pre-grasp dataset: its targets come from the relay; run "
                             f"`python -m mjx_preafford.relay` first and pass its output with --relay")
    _join_relay(rec, Path(relay))
    return rec


def _join_relay(rec: Records, relay: Path) -> None:
    rd = open_dataset(relay)
    if missing := sorted({"record", "target", "valid"} - set(rd.columns)):
        raise PreAffordError(f"{relay} is not a relay dataset: it lacks columns {missing}")
    if "success" not in rd.columns:
        raise PreAffordError(f"{relay} has no push-success column (a relay of an older version): run "
                             "`python -m mjx_preafford.relay` again into another --out")
    r, t, ok = rd["record"].astype(np.int64), rd["target"].astype(np.float32), rd["valid"].astype(bool)
    n = len(rec)
    if (bad := r[(r < 0) | (r >= n)]).size:
        raise PreAffordError(f"{relay}: record indices {bad[:5].tolist()} lie outside the {n} records of {rec.path} "
                             "(a relay of another dataset?)")
    uniq, counts = np.unique(r, return_counts=True)
    if (dup := uniq[counts > 1]).size:
        raise PreAffordError(f"{relay}: records {dup[:5].tolist()} appear more than once")
    ok &= np.isfinite(t)
    rec.target = np.full(n, np.nan, np.float32)
    rec.target[r[ok]] = t[ok]
    rec.good = np.zeros(n, bool)
    rec.good[r[ok]] = rd["success"].astype(bool)[ok]
    rec.usable = np.sort(r[ok])
    rec.excluded = {"no relay row": int(n - len(r)), "relay invalid": int((~ok).sum())}
    rec.relay, rec.relay_records = relay, len(rd)
    if rec.usable.size == 0:
        raise PreAffordError(f"{relay} gives no valid target for any record of {rec.path}")


# Dataset keys that may differ between the parts of one Records (concat_records): the seed and
# the totals make another collection of the same objects, scenes and cameras.
_PART_FREE = ("seed", "successes", "failures")


def _check_same_settings(first: Dataset, other: Dataset) -> None:
    """A PreAffordError naming the settings (dataset keys) that differ between two datasets,
    but the seed and the totals (`_PART_FREE`)."""
    key0, key = ({k: v for k, v in (d.manifest.get("config") or {}).items() if k not in _PART_FREE}
                 for d in (first, other))
    if diffs := sorted(k for k in set(key0) | set(key) if key0.get(k) != key.get(k)):
        raise PreAffordError(f"{other.path} was collected with other settings than {first.path} (differing: "
                             f"{', '.join(diffs)}); only the seed and the totals may differ between the datasets "
                             "trained on together")


def concat_records(parts: list[Records]) -> Records:
    """One Records of several datasets collected with the same settings but the seed and the
    totals (so the same objects, scenes, categories and stored columns: object and scene ids
    mean the same in each): their records one after another, record i of part k becoming
    sum(len(parts[:k])) + i; the dataset a `DatasetChain` of theirs; exclusions and relay rows
    summed. A part collected otherwise is a PreAffordError naming the differing settings."""
    first = parts[0]
    for p in parts[1:]:
        _check_same_settings(first.dataset, p.dataset)
        if (p.task, p.categories, p.scenes, p.cloud_column) != (first.task, first.categories, first.scenes,
                                                                first.cloud_column):
            raise PreAffordError(f"{p.path} holds other categories, scenes or stored clouds than {first.path}")
    offsets = np.cumsum([0] + [len(p) for p in parts])
    excluded = collections.Counter()
    for p in parts:
        excluded.update(p.excluded)
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    return dataclasses.replace(
        first, columns={k: np.concatenate([p.columns[k] for p in parts]) for k in first.columns},
        target=cat("target"), good=cat("good"), usable=np.concatenate([p.usable + o for p, o in zip(parts, offsets)]),
        excluded=dict(excluded), dataset=DatasetChain([p.dataset for p in parts]),
        relay_records=sum(p.relay_records for p in parts))


def split_by_object(rec: Records, val_fraction: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Held-out object instances: -> (train record indices, validation indices, held-out names).

    Per category, round(val_fraction x instances) instances (at least 1, at most all but one)
    go to validation when the category has 2 or more; the choice depends on `seed` only. The
    validation indices come in a seeded random order: records are stored batch by batch (one
    signature group, few cells each), so a validation capped at its first batches
    (--val-batches) would otherwise see only the first groups collected.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
    held = []
    for c in rec.categories:
        ids = np.array([i for i, o in enumerate(rec.objects) if o.category == c], np.int64)
        k = 0 if len(ids) < 2 or val_fraction == 0 else min(len(ids) - 1, max(1, round(val_fraction * len(ids))))
        held += rng.permutation(ids)[:k].tolist()
    is_val = np.isin(rec.columns["object"][rec.usable], held)
    return rec.usable[~is_val], rng.permutation(rec.usable[is_val]), [rec.objects[i].name for i in sorted(held)]


def balance(rec: Records, idx: np.ndarray, successes: int, failures: int, seed: int) -> tuple[np.ndarray, dict]:
    """The paper's balanced training set (Sec. III-F: 10,000 successes and 30,000 failures):
    of the records idx, at most `successes` good ones and `failures` others, drawn at random
    (seeded). Where fewer (but some) successes exist, the failures are cut to keep the asked
    ratio, so a short supply of successes does not tilt the set toward failures; with none at
    all, the critic still gets up to `failures` records. -> (indices in a seeded
    random order, {"successes": n, "failures": m, "available_successes": .., "available_failures": ..})."""
    idx = np.asarray(idx, np.int64)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xBA1A]))
    good, bad = idx[rec.good[idx]], idx[~rec.good[idx]]
    n_good = min(successes, len(good))
    # No success at all leaves the critic its failures (and the proposal network nothing).
    keep_ratio = 0 < n_good < successes
    n_bad = min(len(bad), round(n_good * failures / successes) if keep_ratio else failures)
    out = np.concatenate([rng.permutation(good)[:n_good], rng.permutation(bad)[:n_bad]])
    return rng.permutation(out), dict(successes=int(n_good), failures=int(n_bad), available_successes=int(len(good)),
                                      available_failures=int(len(bad)))


class Sampler:
    """Training record indices, B at a time: each epoch a fresh permutation of `indices` from one
    numpy Generator (seeded by `seed`), the last partial batch of an epoch dropped."""

    def __init__(self, indices, batch: int, seed: int):
        self.indices = np.asarray(indices, np.int64)
        if not 1 <= batch <= len(self.indices):
            raise PreAffordError(f"batch {batch} is larger than the {len(self.indices)} usable training records")
        self.batch = int(batch)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xBA7C]))
        self.epoch = -1
        self._new_epoch()

    def _new_epoch(self) -> None:
        self._epoch_rng = self._rng.bit_generator.state  # the perm is redrawn from this on restore
        self._perm = self._rng.permutation(len(self.indices))
        self.epoch += 1
        self.cursor = 0

    def next(self) -> np.ndarray:
        """(B,) int64 record indices."""
        if self.cursor + self.batch > len(self._perm):
            self._new_epoch()
        out = self.indices[self._perm[self.cursor:self.cursor + self.batch]]
        self.cursor += self.batch
        return out

    def state(self) -> dict:
        """JSON: the Generator state at this epoch's start, the epoch and the position in it."""
        return {"epoch": self.epoch, "cursor": self.cursor, "epoch_rng": self._epoch_rng, "n": len(self.indices)}

    def restore(self, state: dict) -> "Sampler":
        if state.get("n") != len(self.indices):
            raise PreAffordError(f"sampler state is for {state.get('n')} training records, not {len(self.indices)}")
        self._rng.bit_generator.state = state["epoch_rng"]
        self._new_epoch()
        self.epoch, self.cursor = int(state["epoch"]), int(state["cursor"])
        return self


def eval_batches(indices, batch: int, limit: int = 0):
    """Validation in a fixed order: yields (idx (B,), real (B,) bool); the last batch is padded
    with the first index (real False) so every batch has one shape. limit > 0 caps the count."""
    indices = np.asarray(indices, np.int64)
    n = math.ceil(len(indices) / batch)
    for j in range(min(n, limit) if limit else n):
        idx = indices[j * batch:(j + 1) * batch]
        real = np.arange(batch) < len(idx)
        yield np.concatenate([idx, np.full(batch - len(idx), indices[0])]), real


# --------------------------------------------------------------------------- device: batches


@functools.partial(jax.jit, static_argnames=("kind", "intrinsics", "cloud", "tolerance", "chunk", "mesh"))
def make_batch(object_bank, scene_bank, inputs: dict, keys, *, kind: str, intrinsics: Intrinsics,
               cloud: CloudConfig, tolerance: float, chunk: int, mesh=None):
    """Records -> (network batch, info). Pure; one program per shape and static arguments.

    inputs (B leading): object, scene (B,) int32; pos (B, 3) m and quat (B, 4) wxyz: the object
    before the action; cam_rotation (B, 3, 3), cam_position (B, 3): world -> camera; action
    (B, 5 | 6) world; target (B,); good (B,) float32 (1 = a successful action, the cVAE's
    samples); real (B,) float32 (0 = padding); optional points (B, N, 4)
    stored clouds (cloud frame; then `cloud` is only used for the frame). keys (B,) PRNG keys.
    -> batch: xyz (B, N, 3) m and flag (B, N) in the cloud frame, contact_idx (B,) int32,
    action (B, 2 | 6) cloud frame, target, weight, proposal_weight (B,); info: contact_dist (B,)
    m, cloud_valid (B,), rotation (B, 3, 3), origin (B, 3) (p_cloud = R (p_world - origin)),
    n_invalid_cloud, n_far_contact (real samples masked for each reason). mesh: the devices'
    1-D "batch" mesh when the batch is split over several (each renders its own part).
    """
    TRACES["make_batch"] += 1  # runs at trace time only
    cams = Camera(inputs["cam_rotation"], inputs["cam_position"])
    pc = render_clouds(object_bank, scene_bank, inputs["object"], inputs["scene"], inputs["pos"], inputs["quat"],
                       cams, keys, intrinsics=intrinsics, config=cloud, batch_size=chunk, mesh=mesh)
    points = inputs["points"] if "points" in inputs else pc.points
    points = jnp.where(jnp.isfinite(points), points, 0.0)  # float16 overflow would poison the batch
    rot, origin, action = pc.rotation, pc.origin, inputs["action"]
    p_cloud = frames.point_to_cloud(rot, origin, action[:, :3])
    idx, dist = frames.nearest_object_point(points, p_cloud)
    if kind == "grasp":
        _, act = frames.grasp_to_cloud(rot, origin, action)
        placeholder = jnp.array([1.0, 0, 0, 0, 1, 0], jnp.float32)  # identity: Gram-Schmidt well posed
    else:
        _, act = frames.push_to_cloud(rot, origin, action)
        placeholder = jnp.zeros(2, jnp.float32)
    real = inputs["real"] > 0
    ok = pc.valid & (dist <= tolerance) & jnp.all(jnp.isfinite(act), -1) & jnp.isfinite(inputs["target"])
    weight = (ok & real).astype(jnp.float32)
    target = jnp.where(ok, inputs["target"], 0.0)
    batch = dict(xyz=points[..., :3], flag=points[..., 3], contact_idx=jnp.where(ok, idx, 0),
                 action=jnp.where(ok[:, None], act, placeholder), target=target, weight=weight,
                 # the cVAE learns from successful actions only (paper Sec. III-F): grasp successes,
                 # pushes that raised the graspability by more than 40 % (the relay's `success`)
                 proposal_weight=weight * inputs["good"])
    info = dict(contact_dist=dist, cloud_valid=pc.valid, rotation=rot, origin=origin,
                n_invalid_cloud=jnp.sum(real & ~pc.valid), n_far_contact=jnp.sum(real & pc.valid & (dist > tolerance)))
    return batch, info


def _gather_rows(ds: Dataset, name: str, idx: np.ndarray) -> np.ndarray:
    """Rows idx of a large column, reading each stored chunk once (Dataset reads slices only)."""
    col = ds.manifest["columns"][name]
    chunk, _ = Column(col["dtype"], tuple(col["shape"])).layout()
    out = np.empty((len(idx), *col["shape"]), col["dtype"])
    order = np.argsort(idx, kind="stable")
    groups = idx[order] // chunk
    for g in np.unique(groups):
        sel = order[groups == g]
        lo, hi = int(idx[sel].min()), int(idx[sel].max()) + 1
        out[sel] = ds.read(name, lo, hi)[idx[sel] - lo]
    return out


class BatchMaker:
    """Builds the object and scene banks of a dataset once; `__call__` makes batches.

    Rendered clouds use `config.points` and `config.resolution`; stored clouds keep the
    dataset's size (config.points must match it) and their frame is rendered at the
    collector's camera resolution.
    """

    def __init__(self, rec: Records, config: SampleConfig = SampleConfig(), sharding=None):
        """sharding: where a batch's inputs go (a jax.sharding.Sharding of the batch axis, e.g. split
        over the local devices: the clouds are then rendered on every device); None: the default device."""
        self.rec, self.config, self.sharding = rec, config, sharding
        self.stored = rec.cloud_column is not None and config.stored_clouds
        if self.stored:
            n_stored = rec.dataset.manifest["columns"][rec.cloud_column]["shape"][0]
            if n_stored != config.points:
                raise PreAffordError(f"{rec.path} stores clouds of {n_stored} points, not {config.points}: pass "
                                     f"--points {n_stored}, or --no-stored-clouds to render clouds of {config.points}")
            if rec.collect.camera_resolution != config.resolution:  # the relay and evaluation render at --resolution
                raise PreAffordError(f"{rec.path} stores clouds rendered at {rec.collect.camera_resolution} px, not "
                                     f"{config.resolution}: pass --resolution {rec.collect.camera_resolution}, or "
                                     f"--no-stored-clouds to render clouds at {config.resolution} px")
            res, self.cloud = rec.collect.camera_resolution, _FRAME_ONLY
        else:
            res, self.cloud = config.resolution, CloudConfig.for_points(config.points)
        self.intrinsics = Intrinsics(res, res, FOVY)
        self.object_bank = make_object_bank(rec.objects, intrinsics=self.intrinsics)
        self.scene_bank = make_scene_bank(list(rec.scenes))

    def inputs(self, idx, real=None) -> dict:
        """Host arrays for make_batch of the records idx (B,)."""
        idx = np.asarray(idx, np.int64)
        c = self.rec.columns
        out = dict(object=c["object"][idx].astype(np.int32), scene=c["scene"][idx].astype(np.int32),
                   pos=c["pos_before"][idx], quat=c["quat_before"][idx], cam_rotation=c["camera_rotation"][idx],
                   cam_position=c["camera_position"][idx], action=c["action"][idx].astype(np.float32),
                   target=self.rec.target[idx], good=self.rec.good[idx].astype(np.float32),
                   real=np.ones(len(idx), np.float32) if real is None else np.asarray(real, np.float32))
        if self.stored:
            out["points"] = _gather_rows(self.rec.dataset, self.rec.cloud_column, idx).astype(np.float32)
        return out

    def __call__(self, idx, key: jax.Array, real=None):
        """-> (batch, info) of `make_batch` for records idx (B,); key: this batch's PRNG key."""
        keys, inputs = jax.random.split(key, len(idx)), self.inputs(idx, real)
        if self.sharding is not None:
            keys, inputs = jax.device_put((keys, inputs), self.sharding)
        return make_batch(self.object_bank, self.scene_bank, inputs, keys, kind=self.rec.kind,
                          intrinsics=self.intrinsics, cloud=self.cloud,
                          tolerance=float(self.config.contact_tolerance), chunk=self.config.render_chunk,
                          mesh=None if self.sharding is None else self.sharding.mesh)
