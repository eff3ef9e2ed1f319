"""Relay labels (paper Sec. III-E): the trained grasp module scores every pre-grasp rollout.

For each push record the grasp module's graspability score (policy.grasp_score: mean C2 over
its top-affordance proposals) is taken on the cloud before the push (c2_before) and after it
(c2_after), each rendered from the record's camera. The pre-grasp critic C1 then learns

    target = p_d * p_r * p_s * (c2_after - c2_before)

with the penalties, each in [0, 1] (RelayConfig):
  p_d = exp(-|Delta x_go in xy| / displacement_scale), Delta x_go = the object's displacement
        relative to the gripper's motion, both over the push phase (object_push_displacement -
        gripper_displacement): an object that slides on past the gripper, or that the gripper
        slides past, is pushed unpredictably, one carried along with the gripper is not;
  p_r = exp(-rotation / rotation_scale), rotation = the object's turn (rad), only with
        --penalty.rotation (the authors' code has no such term; RelayConfig says why);
  p_s = 0 if the object fell off the table or the gripper touched the wall or slope (unsafe),
        else 1.

`python -m mjx_preafford.relay --pregrasp DIR --grasp CKPT --out DIR` writes a relay dataset
(dataset.py format) with one record per usable push record: `record` (its row in the
pre-grasp dataset), `target`, the two scores and three penalties, `success` (the paper's
successful push: graspability up by more than 40 %, `push_success`) and `valid`. A push whose
p_s is 0 has target 0 whatever the grasp module makes of the cloud after it: an object that fell
off the table is usually out of the camera's view then, and such a record is valid as long as
the cloud before the push saw the object (the push is chosen on that cloud). A safe push whose
cloud after it misses the object carried it out of the camera's view: nothing is left for the
grasp module to grasp (evaluation counts that episode as lost, a failure), so its target takes
c2_after = 0 (the score column keeps NaN: no score was taken). A cloud before the push without
any object point leaves c2_before undefined (NaN) and the record invalid: never trained on.
train.py reads it with `--relay DIR`.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.perception.camera import Camera
from mjx_preafford.data.dataset import Column, DatasetWriter
from mjx_preafford.core import cli, distributed
from mjx_preafford.core.errors import PreAffordError, check_flags, check_seeds
from mjx_preafford.perception.pointcloud import render_clouds
from mjx_preafford.policy.policy import PolicyConfig, grasp_score


@dataclasses.dataclass(frozen=True)
class RelayConfig:
    """Penalty scales and the push-success rule."""

    displacement_scale: float = 0.15
    """p_d's scale (m): p_d = exp(-|Delta x_go in xy| / scale); 0.15, the authors' released code's."""
    rotation: bool = False
    """Apply p_r at all (the paper's text has it, the authors' code does not; off by default: it
    would discount the slot's tip (0.64 for 40 deg) and the slope's rise against the edge's flat
    overhang, mechanisms the paper treats alike)."""
    rotation_scale: float = 1.5707963
    """p_r's scale (rad) where --penalty.rotation is on: p_r = exp(-|rotation| / scale)."""
    success_gain: float = 0.4
    """A push is a success (paper Sec. III-F: graspability up by more than 40 %) when it is safe
    and c2_after - c2_before > success_gain x max(c2_before, success_floor)."""
    success_floor: float = 0.25
    """The floor that makes "40 % more" mean something near c2_before = 0: from any score up to
    0.25 a success must gain at least 0.1 (a rise from 0.01 to 0.015 is noise)."""

    def __post_init__(self):
        if self.displacement_scale <= 0 or self.rotation_scale <= 0:
            raise ValueError(f"penalty scales must be positive, got {self.displacement_scale}, {self.rotation_scale}")
        if self.success_gain <= 0 or not 0 < self.success_floor <= 1:
            raise ValueError(f"success_gain must be > 0 and success_floor in (0, 1], got {self.success_gain}, "
                             f"{self.success_floor}")


def penalties(go, rotation, fell, unsafe, cfg: RelayConfig = RelayConfig()):
    """go (..., 3) m: Delta x_go, the object's displacement relative to the gripper's motion
    over the push phase; rotation (...) rad; fell/unsafe (...) bool -> p_d, p_r, p_s (...)."""
    p_d = jnp.exp(-jnp.linalg.norm(go[..., :2], axis=-1) / cfg.displacement_scale)
    p_r = jnp.exp(-jnp.abs(rotation) / cfg.rotation_scale) if cfg.rotation else jnp.ones_like(rotation)
    p_s = jnp.where(fell | unsafe, 0.0, 1.0)
    return p_d, p_r, p_s


def push_success(score_before, score_after, p_s, cfg: RelayConfig = RelayConfig()):
    """(...) bool: the push raised the graspability by more than cfg.success_gain relative to
    max(score_before, cfg.success_floor), and was safe (p_s > 0). NaN scores are no success."""
    gain = score_after - score_before
    return (p_s > 0) & (gain > cfg.success_gain * jnp.maximum(score_before, cfg.success_floor))


def relay_target(score_before, score_after, go, rotation, fell, unsafe, cfg: RelayConfig = RelayConfig()):
    """The C1 target (...) and its factors: (target, p_d, p_r, p_s); go, rotation, fell, unsafe
    as in `penalties`. Where p_s is 0 the target is 0 even if score_after is NaN (no score: the
    fallen object out of view)."""
    p_d, p_r, p_s = penalties(go, rotation, fell, unsafe, cfg)
    gain = jnp.where(p_s > 0, score_after - score_before, 0.0)
    return p_d * p_r * p_s * gain, p_d, p_r, p_s


# --------------------------------------------------------------------------- the relay run


@dataclasses.dataclass(frozen=True)
class RelayRunConfig:
    """Score a pre-grasp dataset with a trained grasp module; write the C1 targets.

    The bare defaults are the paper's sizes (10 x 10 proposals; a GPU batch where JAX has a
    GPU); `--preset smoke` is CPU-sized (batch 8, 4 x 4 proposals)."""

    pregrasp: Path = Path("runs/pregrasp")
    """Pre-grasp dataset folder (python -m mjx_preafford.collect --task pregrasp)."""
    grasp: Path = Path("runs/train_grasp/final")
    """Trained grasp module (python -m mjx_preafford.train --task grasp: <out>/final)."""
    out: Path = Path("runs/relay")
    """Relay dataset folder; resumed if it holds a relay of the same inputs."""
    batch: int = 0
    """Records scored at once (0: 256 on a GPU, 8 on a CPU), split over the local devices, which must divide it."""
    points: int = 0
    """Points per rendered cloud (0: the grasp module's training value)."""
    resolution: int = 0
    """Camera pixels (0: the grasp module's training value)."""
    top_points: int = 10
    """Object points of highest grasp affordance whose proposals score a cloud (the paper's 10)."""
    proposals: int = 10
    """cVAE grasp proposals per top point (the paper's 10); c2 is the mean C2 over them all."""
    penalty: RelayConfig = RelayConfig()
    """Penalty scales (--penalty.displacement-scale m, --penalty.rotation-scale rad)."""
    seed: int = 0
    """Seed of the clouds' point sampling and of the proposals (batch b uses fold_in(key(seed), b))."""
    progress: bool = True
    """Show a tqdm progress bar."""

    def validate(self) -> "RelayRunConfig":
        check_flags(self, batch=0, points=0, top_points=1, proposals=1)
        check_seeds(self, "seed")
        if self.resolution and self.resolution < 8:
            raise PreAffordError(f"--resolution must be 0 (the grasp module's) or >= 8, got {self.resolution}")
        return self

    def policy(self) -> PolicyConfig:
        return PolicyConfig(top_points=self.top_points, proposals=self.proposals)


RELAY_VERSION = 5

# What the relay reads of each push record besides its cloud inputs.
PUSH_COLUMNS = ("pos_after", "quat_after", "object_push_displacement", "gripper_displacement", "rotation", "fell",
                "unsafe")
COLUMNS = {name: Column(dtype) for name, dtype in (
    ("record", "int64"), ("target", "float32"), ("score_before", "float32"), ("score_after", "float32"),
    ("p_d", "float32"), ("p_r", "float32"), ("p_s", "float32"), ("success", "bool"), ("valid", "bool"))}


@functools.partial(jax.jit, static_argnames=("net", "pcfg", "intrinsics", "cloud", "mesh"))
def score_pair(params, object_bank, scene_bank, inputs, keys, *, net, pcfg, intrinsics, cloud, mesh=None):
    """Graspability before and after each push (B,) x2, and whether each cloud saw the object (B,) x2.

    inputs (B leading): object, scene (B,) int32; pos_before/pos_after (B, 3) m,
    quat_before/quat_after (B, 4); cam_rotation (B, 3, 3), cam_position (B, 3). The same camera
    and keys render both clouds, and the same proposal key scores both. mesh: the devices' 1-D
    "batch" mesh when the batch is split over several (each renders its own part).
    """
    cams = Camera(inputs["cam_rotation"], inputs["cam_position"])
    k_prop = jax.random.fold_in(keys[0], 1)
    out = []
    for when in ("before", "after"):
        pc = render_clouds(object_bank, scene_bank, inputs["object"], inputs["scene"], inputs[f"pos_{when}"],
                           inputs[f"quat_{when}"], cams, keys, intrinsics=intrinsics, config=cloud,
                           batch_size=64, mesh=mesh)
        score, _ = grasp_score(net, params, pc.points, k_prop, pcfg)
        out += [score, pc.valid]
    return out[0], out[2], out[1], out[3]


def relay(cfg: RelayRunConfig) -> dict:
    """Writes the relay dataset (module docstring). -> counts {records, valid, mean_target}."""
    from mjx_preafford.learning import samples
    from mjx_preafford.learning.checkpoint import load_module, trained_cloud
    cfg = cfg.validate()
    net, params, meta = load_module(cfg.grasp)
    if net.action != "grasp":
        raise PreAffordError(f"--grasp {cfg.grasp} holds a {net.action} module; the relay needs the grasp module")
    trained_points, trained_resolution = trained_cloud(meta)
    points, resolution = cfg.points or trained_points, cfg.resolution or trained_resolution
    cfg.policy().check_cloud(points)
    rec = samples.load_records(cfg.pregrasp, task="pregrasp", need_targets=False)
    for col in PUSH_COLUMNS:
        if col not in rec.dataset:
            raise PreAffordError(f"{cfg.pregrasp} lacks column {col!r}: not a pre-grasp dataset of this version")
    maker = samples.BatchMaker(rec, samples.SampleConfig(points=points, resolution=resolution, stored_clouds=False))
    batch = cfg.batch or (256 if jax.default_backend() in ("gpu", "cuda", "rocm") else 8)
    shardings = distributed.data_parallel(batch)
    if shardings is not None:
        params = jax.device_put(params, shardings[1])
    key_json = {"pregrasp": str(Path(cfg.pregrasp).resolve()), "pregrasp_config": rec.dataset.manifest.get("config"),
                "pregrasp_records": len(rec), "grasp": str(Path(cfg.grasp).resolve()), "grasp_step": meta.get("step"),
                "points": points, "resolution": resolution, "batch": batch,
                "top_points": cfg.top_points, "proposals": cfg.proposals, **dataclasses.asdict(cfg.penalty),
                # 2: a p_s = 0 push whose after cloud misses the object is valid with target 0 (was
                # invalid); 3: p_d of the object's displacement relative to the gripper's (was the
                # object's alone); 4: a safe push that leaves the object out of view scores c2_after = 0
                # (was invalid); 5: Delta x_go over the push phase for the object too (was its whole
                # episode), the authors' penalty defaults, a success column (push_success).
                # A relay written by an older version is not resumed with these rows.
                "relay_version": RELAY_VERSION}
    writer = DatasetWriter(cfg.out, key_json, COLUMNS, seed=cfg.seed, meta={"task": "relay"})
    try:  # the folder lock is released however the run ends
        ds, n = rec.dataset, len(rec)
        cols = {k: ds[k] for k in PUSH_COLUMNS}
        go = cols["object_push_displacement"] - cols["gripper_displacement"]  # Delta x_go, one window
        n_batches = -(-n // batch)
        bar = None
        if cfg.progress:
            from tqdm import tqdm
            bar = tqdm(total=n, initial=min(n, writer.next_batch * batch), unit="rec", desc=f"relay -> {cfg.out}",
                       file=sys.stderr)
        counts = writer.counts or {"records": 0, "valid": 0, "target_sum": 0.0}
        if writer.next_batch:
            print(f"{cfg.out}: resuming at batch {writer.next_batch} of {n_batches} ({counts['records']:,} of {n:,} "
                  "records scored)", file=sys.stderr, flush=True)
        if writer.next_batch < n_batches:  # minutes of silence on a CPU otherwise
            print(f"compiling the relay's renderer and grasp scorer for batches of {batch} (minutes on a CPU) ...",
                  file=sys.stderr, flush=True)
        root = jax.random.key(cfg.seed)
        for b in range(writer.next_batch, n_batches):
            idx = np.arange(b * batch, min(n, (b + 1) * batch))
            pad = np.resize(idx, batch)  # one program: the last batch is padded with its own rows
            base = maker.inputs(pad)
            inputs = dict(object=base["object"], scene=base["scene"], pos_before=base["pos"], quat_before=base["quat"],
                          pos_after=cols["pos_after"][pad], quat_after=cols["quat_after"][pad],
                          cam_rotation=base["cam_rotation"], cam_position=base["cam_position"])
            keys = jax.random.split(jax.random.fold_in(root, b), batch)
            if shardings is not None:  # each device renders and scores its part of the batch
                inputs, keys = jax.device_put((inputs, keys), shardings[0])
            scored = score_pair(params, maker.object_bank, maker.scene_bank, inputs, keys, net=net,
                                pcfg=cfg.policy(), intrinsics=maker.intrinsics, cloud=maker.cloud,
                                mesh=None if shardings is None else shardings[0].mesh)
            k = len(idx)
            before, after, seen_before, seen_after = (np.asarray(x)[:k] for x in scored)
            # A cloud without the object scores scenery: no score of the object. Pushed out of
            # view, the object is lost to the grasp module: its graspability is 0 (module doc).
            before, after = np.where(seen_before, before, np.nan), np.where(seen_after, after, np.nan)
            target, p_d, p_r, p_s = (np.asarray(x) for x in relay_target(
                before, np.where(seen_after, after, 0.0), go[idx], cols["rotation"][idx], cols["fell"][idx],
                cols["unsafe"][idx], cfg.penalty))
            valid = seen_before & np.isfinite(target)
            success = np.asarray(push_success(before, np.where(seen_after, after, 0.0), p_s, cfg.penalty)) & valid
            counts = {"records": counts["records"] + k, "valid": counts["valid"] + int(valid.sum()),
                      "target_sum": counts["target_sum"] + float(target[valid].sum()),
                      "successes": counts.get("successes", 0) + int(success.sum())}
            writer.append(b, dict(record=idx.astype(np.int64), target=target.astype(np.float32),
                                  score_before=before, score_after=after, p_d=p_d, p_r=p_r, p_s=p_s, success=success,
                                  valid=valid), counts)
            if bar is not None:
                bar.update(k)
        if bar is not None:
            bar.close()
        summary = {**counts, "mean_target": counts["target_sum"] / max(1, counts["valid"])}
        writer.done(summary)
    finally:
        writer.close()
    return summary


PRESETS = {
    "default": RelayRunConfig(),
    # The pipeline's smoke stage: CPU-sized, seconds per batch on 2 cores.
    "smoke": RelayRunConfig(batch=8, top_points=4, proposals=4),
}


def parse(argv=None) -> RelayRunConfig:
    """`--preset NAME` picks the defaults (default, smoke); every other flag overrides them."""
    return cli.parse(RelayRunConfig, PRESETS, argv, prog="python -m mjx_preafford.relay",
                     doc="Relay labels: score every push of a pre-grasp dataset with the trained grasp module.")


def main(argv=None) -> None:
    summary = cli.run(lambda: relay(parse(argv)))
    print(f"relay: {summary['records']} records, {summary['valid']} valid, {summary.get('successes', 0)} successes "
          f"(graspability up > {100 * RelayConfig().success_gain:.0f} %), mean target {summary['mean_target']:+.4f}")


if __name__ == "__main__":
    main()
