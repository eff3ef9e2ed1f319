"""One scene with its objects, ready to collect in: models, the compiled simulator, and the
jitted samplers for placements, actions, cameras and clouds.

Built once per (scene, objects, representation) on the host; a process-wide cache lets
repeated collections (tests, notebooks, resumed runs in one process) reuse compiled programs.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjx_preafford.actions import sample_grasp, sample_push
from mjx_preafford.batched import stack_models
from mjx_preafford.camera import CameraConfig, Intrinsics, sample_camera
from mjx_preafford.config import CollectConfig
from mjx_preafford.errors import PreAffordError
from mjx_preafford.objects import ObjectAsset, load_shapenet, make_object
from mjx_preafford.placement import point_bank, sample_pose
from mjx_preafford.pointcloud import CloudConfig, make_object_bank, make_scene_bank, render_clouds, sample_surface
from mjx_preafford.scene import ModelIndex, SceneFeatures, build_model
from mjx_preafford.sim import Episodes, Simulator

SURFACE_SAMPLES = 512  # per object, for action sampling
_CACHE: dict = {}


def load_objects(cfg: CollectConfig, categories: tuple[str, ...]) -> list[ObjectAsset]:
    """Procedural instances, or the user's ShapeNet models of these categories."""
    if cfg.shapenet_root is not None:
        objs = load_shapenet(cfg.shapenet_root, list(categories), limit_per_category=cfg.shapenet_limit)
        missing = sorted(set(categories) - {o.category for o in objs})
        if missing:
            raise PreAffordError(f"--shapenet-root {cfg.shapenet_root} has no models of {missing}")
        return objs
    return [make_object(c, s) for c in categories for s in range(cfg.instances)]


@dataclasses.dataclass(eq=False)
class World:
    scene: str
    objects: list
    sim: Simulator
    features: SceneFeatures
    category_names: tuple[str, ...]
    category_of: np.ndarray  # (n_objects,) index into category_names
    objects_of: dict  # category -> object ids
    task: str

    def __post_init__(self):
        self.collision = point_bank(self.objects, self.sim_representation)
        surf = [sample_surface(o.visual_vertices, o.visual_faces, SURFACE_SAMPLES, seed=i)
                for i, o in enumerate(self.objects)]
        k = max(o.num_parts for o in self.objects)
        self.boxes = jnp.asarray(np.stack([o.padded_boxes(k) for o in self.objects]), jnp.float32)
        self.surface_points = jnp.asarray(np.stack([s[0] for s in surf]))
        self.surface_normals = jnp.asarray(np.stack([s[1] for s in surf]))
        self.camera_config = CameraConfig()  # poses only; intrinsics are chosen per render
        self._banks: dict = {}
        self.sample = jax.jit(self._sample)
        self.cameras = jax.jit(self._cameras)
        devices = np.array(jax.local_devices())
        self.mesh = Mesh(devices, ("batch",))

    sim_representation: str = "boxes"

    def _sample(self, key, ids):
        """Placements and actions for object ids (B,). -> (Episodes, feature (B,))."""
        mode = "grasp" if self.task == "grasp" else "pregrasp"

        def one(k, i):
            k_pose, k_act = jax.random.split(k)
            pose = sample_pose(k_pose, self.features, self.collision[i], mode)
            pts, nrm = self.surface_points[i], self.surface_normals[i]
            if self.task == "grasp":
                action = sample_grasp(k_act, pts, nrm, pose.pos, pose.quat, self.boxes[i], self.features.table_top)
            else:
                action = sample_push(k_act, pts, nrm, pose.pos, pose.quat, pose.feature)
            return pose, action

        pose, action = jax.vmap(one)(jax.random.split(key, ids.shape[0]), ids)
        return Episodes(ids.astype(jnp.int32), pose.pos, pose.quat, action), pose.feature

    def _cameras(self, key, targets):
        return jax.vmap(lambda k, t: sample_camera(k, self.camera_config, t))(jax.random.split(key, targets.shape[0]),
                                                                             targets)

    def shard(self, ep: Episodes) -> Episodes:
        """Puts the batch axis across all local devices (a no-op with one)."""
        if self.mesh.devices.size == 1:
            return ep
        return jax.device_put(ep, NamedSharding(self.mesh, PartitionSpec("batch")))

    def render(self, key, ids, pos, quat, cams, n_points: int, resolution: int):
        """PointClouds (leading axis B) of the objects ids (B,) at poses pos (B, 3), quat (B, 4),
        seen by a resolution x resolution camera (fovy 35 deg) at the poses `cams`."""
        intrinsics = Intrinsics(resolution, resolution, 35.0)
        if resolution not in self._banks:  # surface samples dense enough for this resolution
            self._banks[resolution] = (make_object_bank(self.objects, intrinsics=intrinsics),
                                       make_scene_bank([self.scene]))
        obj_bank, scene_bank = self._banks[resolution]
        keys = jax.random.split(key, len(ids))
        return render_clouds(obj_bank, scene_bank, jnp.asarray(ids), jnp.zeros(len(ids), jnp.int32), pos, quat, cams,
                             keys, intrinsics=intrinsics, config=CloudConfig.for_points(n_points), batch_size=64)

    def clouds(self, key, ids, pos, quat, cams, n_points: int, resolution: int) -> np.ndarray:
        """`render`'s points (B, n_points, 4) as float16 (what a dataset stores)."""
        return np.asarray(self.render(key, ids, pos, quat, cams, n_points, resolution).points, np.float16)


def build_world(scene: str, objects: list[ObjectAsset], cfg: CollectConfig, categories: tuple[str, ...]) -> World:
    key = (scene, tuple(o.name for o in objects), tuple(o.source for o in objects), cfg.representation,
           cfg.signature, cfg.task, jax.local_device_count())
    if key in _CACHE:
        return _CACHE[key]
    if cfg.representation == "hulls" and len(objects) > 1:
        raise PreAffordError("--representation hulls compiles one program per object; collect one object at a time "
                             "(--categories X --instances 1) or use boxes")
    for o in objects:
        if cfg.representation == "boxes" and o.num_parts > cfg.signature:
            raise PreAffordError(f"object {o.name} has {o.num_parts} parts, more than --signature {cfg.signature}")
    kw = {"k": cfg.signature} if cfg.representation == "boxes" else {}
    models = [build_model(scene, o, cfg.representation, **kw) for o in objects]
    index = ModelIndex.from_model(models[0], scene)
    sim = Simulator(models[0], stack_models(models, [o.name for o in objects]), index)
    names = tuple(c for c in categories if any(o.category == c for o in objects))
    cat_of = np.array([names.index(o.category) for o in objects])
    world = World(scene=scene, objects=objects, sim=sim, features=SceneFeatures.from_model(models[0], scene),
                  category_names=names, category_of=cat_of,
                  objects_of={c: np.flatnonzero(cat_of == i) for i, c in enumerate(names)}, task=cfg.task,
                  sim_representation=cfg.representation)
    world.models = models
    _CACHE[key] = world
    return world


def build_worlds(cfg: CollectConfig, objects: list[ObjectAsset], categories: tuple[str, ...]) -> dict[str, World]:
    return {s: build_world(s, objects, cfg, categories) for s in cfg.scenes}
