"""Tiny hand-made datasets in the collector's format, without any simulation.

Procedural phones lie flat on the edge table at known poses; each record's camera looks at its
phone from 0.7 m (`camera.look_at`), so a 64 px image sees ~200 object pixels. Contacts are
points of the phone's top face unless a record is listed in `off_object` (contact 10 cm above
the phone) or `look_away` (camera turned away: no object in the cloud).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.perception.camera import Intrinsics, look_at
from mjx_preafford.data.collect import columns
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.dataset import Column, DatasetWriter
from mjx_preafford.sim.placement import FEATURES
from mjx_preafford.perception.banks import make_object_bank, make_scene_bank
from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds
from mjx_preafford.data.world import load_objects

TABLE_TOP = 0.75


def tiny_config(task: str, *, clouds: bool = False, points: int = 512, resolution: int = 64) -> CollectConfig:
    return CollectConfig(task=task, scenes=("edge",), categories=("phone",), instances=3, successes=4, failures=4,
                         signature=1, clouds=clouds, cloud_points=points, camera_resolution=resolution, progress=False)


def _yaw_quat(theta: float) -> np.ndarray:
    return np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def make_records(cfg: CollectConfig, n: int, *, seed: int = 0, off_object=(), look_away=()) -> dict:
    """n records of the columns of `cfg` (numpy, leading axis n); grasp angles (yaw, pitch, roll)
    uniform in (+-3, +-1.2, +-3) rad, pushes (dx, dy) in +-0.2 m."""
    rng = np.random.default_rng(seed)
    objects = load_objects(cfg, cfg.category_list())
    rec = {k: [] for k in columns(cfg)}
    for i in range(n):
        oid = i % len(objects)
        v = objects[oid].visual_vertices
        half, top = v[:, :2].max(0), v[:, 2].max()
        theta = rng.uniform(-math.pi, math.pi)
        pos = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), TABLE_TOP])
        quat = _yaw_quat(theta)
        local = np.array([*(rng.uniform(-0.6, 0.6, 2) * half), top])
        contact = pos + _rz(theta) @ local
        if i in off_object:
            contact = contact + np.array([0.0, 0.0, 0.10])
        az, el = rng.uniform(-math.pi, math.pi), math.radians(rng.uniform(35, 55))
        eye = pos + 0.7 * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        cam = look_at(eye, eye + (eye - pos) if i in look_away else pos)
        if cfg.task == "grasp":
            action = np.concatenate([contact, rng.uniform(-1, 1, 3) * [3.0, 1.2, 3.0]])
        else:
            action = np.concatenate([contact, rng.uniform(-0.2, 0.2, 2)])
        row = dict(batch=0, episode=i, scene=0, object=oid, category=0, feature=0, placed_pos=pos, placed_quat=quat,
                   pos_before=pos, quat_before=quat,  # "after" differs: a cloud of the wrong pose would show
                   pos_after=pos + [0.05, 0.02, 0.0], quat_after=_yaw_quat(theta + 0.4), action=action,
                   action_sampled=action, rotation=0.0,
                   fell=False, unsafe=False, camera_rotation=np.asarray(cam.rotation),
                   camera_position=np.asarray(cam.position))
        if cfg.task == "grasp":
            row.update(success=bool(i % 2 == 0), lift=0.2 * (i % 2 == 0), drift=0.0, pinch=False, blocked=False)
        else:
            row.update(object_displacement=np.zeros(3), gripper_displacement=np.zeros(3),
                       object_push_displacement=np.zeros(3), toward_feature=False)
        for k in rec:
            if k in row:
                rec[k].append(row[k])
    out = {k: np.asarray(v) for k, v in rec.items() if v}
    if cfg.clouds:  # rendered like world.World.clouds
        intr = Intrinsics(cfg.camera_resolution, cfg.camera_resolution, 35.0)
        pc = render_clouds(make_object_bank(objects, intrinsics=intr), make_scene_bank(["edge"]),
                           jnp.asarray(out["object"]), jnp.zeros(n, jnp.int32), out["pos_before"], out["quat_before"],
                           type(cam)(jnp.asarray(out["camera_rotation"]), jnp.asarray(out["camera_position"])),
                           jax.random.split(jax.random.key(seed), n), intrinsics=intr,
                           config=CloudConfig.for_points(cfg.cloud_points))
        out["cloud" if cfg.task == "grasp" else "cloud_before"] = np.asarray(pc.points, np.float16)
        if cfg.task == "pregrasp":
            out["cloud_after"] = out["cloud_before"]
    return out


def write_dataset(path, cfg: CollectConfig, records: dict | None) -> None:
    """A dataset like the collector's (manifest config and meta), holding `records`."""
    cfg = dataclasses.replace(cfg, out=path)
    objects = load_objects(cfg, cfg.category_list())
    meta = {"objects": [o.table_entry() for o in objects],
            "scenes": list(cfg.scenes), "categories": list(cfg.category_list()), "features": list(FEATURES)}
    with DatasetWriter(path, cfg.dataset_key(), columns(cfg), seed=cfg.seed, meta=meta) as w:
        if records is not None:
            w.append(0, records, {})


def write_relay(path, records, target, valid, success=None) -> None:
    """A relay dataset: record (int64) row indices into the pre-grasp dataset, target, valid,
    success (default: target > 0.3, as if every gain were from c2_before <= 0.25 up)."""
    cols = {"record": Column("int64"), "target": Column("float32"), "success": Column("bool"),
            "valid": Column("bool")}
    target = np.asarray(target, np.float32)
    success = target > 0.3 if success is None else np.asarray(success, bool)
    with DatasetWriter(path, {"relay": True}, cols, seed=0) as w:
        w.append(0, {"record": np.asarray(records, np.int64), "target": target, "success": success,
                     "valid": np.asarray(valid, bool)}, {})
