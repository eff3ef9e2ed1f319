"""One scene with its objects, ready to collect in: models, the compiled simulator, and the
jitted samplers for placements, actions, cameras and clouds.

Built once per (scenes, objects, representation) on the host; the scenes built together share
one compiled simulator (`build_worlds`). A process-wide cache lets repeated collections (tests,
notebooks, resumed runs in one process) reuse compiled programs.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.core import distributed
from mjx_preafford.sim.actions import sample_grasp, sample_push
from mjx_preafford.perception.banks import make_object_bank, make_scene_bank, sample_surface
from mjx_preafford.sim.batched import stack_models
from mjx_preafford.core.cache import LRUCache
from mjx_preafford.perception.camera import CameraConfig, Intrinsics, sample_camera
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.objects import ObjectAsset, load_shapenet, load_user_meshes, make_object
from mjx_preafford.sim.placement import feature_lines, point_bank, sample_pose
from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds
from mjx_preafford.sim.scene import SIGNATURES, ModelIndex, SceneFeatures, build_model, env_geom_count, signature_for
from mjx_preafford.sim import Episodes, Simulator, SimulatorView, resolve_engine
from mjx_preafford.sim.rollout import IMPLS

SURFACE_SAMPLES = 512  # per object, for action sampling
_CACHE = LRUCache(maxsize=8)  # recent worlds (jitted samplers) for reuse
_SIMULATORS = LRUCache(maxsize=8)  # recent compiled simulators, shared by grasp and pre-grasp worlds


def check_ids(ids, count: int, what: str) -> None:
    """A clear error for ids (B,) outside [0, count): jax's gathers clamp an index out of range,
    which would silently give another object's (or scene's) data. Ids still being traced (a
    caller's own jit) are left to that caller."""
    try:
        ids = np.asarray(ids)
    except jax.errors.TracerArrayConversionError:
        return
    if ids.size and not np.issubdtype(ids.dtype, np.integer):
        raise PreAffordError(f"{what} must be integers, got dtype {ids.dtype}")
    bad = ids[(ids < 0) | (ids >= count)]
    if bad.size:
        raise PreAffordError(f"{what} {sorted(set(bad.tolist()))[:8]} out of range: there are {count} "
                             f"(ids 0..{count - 1})")


def load_objects(cfg: CollectConfig, categories: tuple[str, ...]) -> list[ObjectAsset]:
    """Procedural instances, or the user's ShapeNet models of these categories, or the user's
    --meshes files (all of them: their categories are their own)."""
    first = cfg.first_instance
    mesh_options = dict(density=cfg.density or None, mass=cfg.mass or None, progress=cfg.progress)
    if cfg.meshes:
        return load_user_meshes(cfg.meshes, up_axis=cfg.up_axis or "z", **mesh_options)
    if cfg.shapenet_root is not None:
        objs = load_shapenet(cfg.shapenet_root, list(categories), limit_per_category=cfg.shapenet_limit,
                             skip_per_category=first, up_axis=cfg.up_axis or "y", **mesh_options)
        missing = sorted(set(categories) - {o.category for o in objs})
        if missing:
            raise PreAffordError(f"--shapenet-root {cfg.shapenet_root} has no models of {missing}"
                                 + (f" past the first {first} (--first-instance)" if first else ""))
        return objs
    return [make_object(c, s) for c in categories for s in range(first, first + cfg.instances)]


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
        # Actions need outward normals also on open meshes (ShapeNet): oriented by the hulls.
        surf = [sample_surface(o.visual_vertices, o.visual_faces, SURFACE_SAMPLES, seed=i, hulls=o.hulls)
                for i, o in enumerate(self.objects)]
        k = max(o.num_parts for o in self.objects)
        self.boxes = jnp.asarray(np.stack([o.padded_boxes(k) for o in self.objects]), jnp.float32)
        self.surface_points = jnp.asarray(np.stack([s[0] for s in surf]))
        self.surface_normals = jnp.asarray(np.stack([s[1] for s in surf]))
        # Rim pinches (actions.sample_grasp) for the flat, hard-to-grasp objects: their thin axis
        # is the object-frame axis of their smallest extent (they rest on their large face).
        self.thin_axes = jnp.asarray(np.eye(3, dtype=np.float32)[[int(np.argmin(o.extents)) for o in self.objects]])
        self.pinch_share = jnp.asarray([self.grasp_pinch if o.difficulty == "hard" else 0.0 for o in self.objects],
                                       jnp.float32)
        self.scenery = jnp.asarray(np.array(self.features.boxes, np.float32).reshape(-1, 10))
        self.feature_lines = jnp.asarray(feature_lines(self.features))  # (4,) m, toward pushes' targets
        self.camera_config = CameraConfig()  # poses only; intrinsics are chosen per render
        self._banks: dict = {}
        self._sampler = jax.jit(self._sample)
        self.cameras = jax.jit(self._cameras)
        # Compiled: op by op, evaluation's sampler grasper compiled ~270 one-op programs (27 s in
        # the test suite on a 2-core AMD EPYC, 2026-12-17).
        self.grasp_actions = jax.jit(self._grasp_actions)
        # The batch axis of the physics is split over these; Warp's contact pool numbers the
        # worlds of a whole batch, so the warp engine keeps its batch on one device.
        self.devices = tuple(jax.local_devices())[:1 if self.sim.engine == "warp" else None]

    sim_representation: str = "boxes"
    grasp_pinch: float = 0.0  # share of a hard-to-grasp object's grasps drawn as rim pinches

    @property
    def mode(self) -> str:
        """The placement family of the task (placement.sample_pose)."""
        return "grasp" if self.task == "grasp" else "pregrasp"

    def sample(self, key, ids):
        """Placements and actions for object ids (B,) (jitted). -> (Episodes, feature (B,),
        mode (B,) bool: a grasp is a rim pinch / a push goes toward the feature; `_action`)."""
        check_ids(ids, len(self.objects), "object ids")
        return self._sampler(key, ids)

    def _sample(self, key, ids):
        """`sample`, traced."""
        def one(k, i):
            k_pose, k_act = jax.random.split(k)
            pose = sample_pose(k_pose, self.features, self.collision[i], self.mode)
            return pose, self._action(k_act, i, pose, self.scenery, self.features.table_top, self.feature_lines)

        pose, (action, mode) = jax.vmap(one)(jax.random.split(key, ids.shape[0]), ids)
        return Episodes(ids.astype(jnp.int32), pose.pos, pose.quat, action), pose.feature, mode

    def _action(self, key, i, pose, scenery, table_top, lines):
        """The task's action of object i at `pose`, kept clear of scenery boxes (E, 10) and the
        table top at table_top (m), and its sampling mode; lines (4,): the scene's feature lines
        (placement.feature_lines), the targets of pushes toward a feature. -> (a grasp (6,) and whether it is a
        rim pinch, or a push (5,) and whether it goes toward the feature)."""
        if self.task == "grasp":
            return self._grasp(key, i, pose.pos, pose.quat, scenery, table_top, with_mode=True)
        return sample_push(key, self.surface_points[i], self.surface_normals[i], pose.pos, pose.quat, pose.feature,
                           self.boxes[i], table_top, scenery=scenery, with_mode=True,
                           feature_line=lines[jnp.clip(pose.feature, 0, 3)])

    def _grasp(self, key, i, pos, quat, scenery, table_top, with_mode=False):
        """One collector grasp (6,) of object i at pose (pos (3,), quat (4,)), clear of scenery
        boxes (E, 10): actions.sample_grasp on its surface samples (whatever the world's task);
        with_mode: -> (grasp, whether it is a rim pinch)."""
        return sample_grasp(key, self.surface_points[i], self.surface_normals[i], pos, quat, self.boxes[i],
                            table_top, scenery=scenery, thin_axis=self.thin_axes[i], pinch=self.pinch_share[i],
                            with_mode=with_mode)

    def _grasp_action(self, key, i, pos, quat):
        """One collector grasp (6,) of object i at pose (pos (3,), quat (4,)) in this world's scene."""
        return self._grasp(key, i, pos, quat, self.scenery, self.features.table_top)

    def _grasp_actions(self, key, ids, pos, quat):
        """Collector grasps (B, 6) of objects ids (B,) at poses pos (B, 3), quat (B, 4)."""
        return jax.vmap(self._grasp_action)(jax.random.split(key, ids.shape[0]), ids, pos, quat)

    def _cameras(self, key, targets):
        return jax.vmap(lambda k, t: sample_camera(k, self.camera_config, t))(jax.random.split(key, targets.shape[0]),
                                                                             targets)

    def batch_sharding(self, batch: int):
        """The sharding of a batch of `batch` episodes over this process's devices, None with
        one device; a batch they do not divide is a clear error (distributed.data_parallel)."""
        placed = distributed.data_parallel(batch, self.devices)
        return None if placed is None else placed[0]

    def shard(self, ep: Episodes) -> Episodes:
        """Puts the batch axis across this process's devices (a no-op with one)."""
        sharding = self.batch_sharding(ep.object_id.shape[0])
        return ep if sharding is None else jax.device_put(ep, sharding)

    def place(self, tree, replicated=()):
        """Arrays of a batch (leading axis B) split over this process's devices as `shard`
        splits episodes, and the pytree `replicated` (network parameters, banks) copied to each;
        with one device both committed to it (jit keys programs on placement). A batch the
        devices do not divide is a clear error. -> (tree, replicated)."""
        batch = jax.tree_util.tree_leaves(tree)[0].shape[0]
        placed = distributed.data_parallel(batch, self.devices)
        if placed is None:
            return distributed.on_local_device((tree, replicated))
        return jax.device_put(tree, placed[0]), jax.device_put(replicated, placed[1])

    def simulate(self, ep: Episodes):
        """The task's primitive on a batch that every process holds whole (leading axis B):
        each process runs its part on its own devices; -> the whole batch's outcomes, on every
        process (one process: the outcomes of `sim`)."""
        return self.simulate_shared(self.sim.shift(ep))

    def simulate_shared(self, ep: Episodes):
        """`simulate` for episodes whose object ids index the shared bank of every scene built
        together (scene i's objects at i * n_objects ..; SimulatorView.shift): one batch may
        then mix scenes."""
        part = distributed.local_slice(ep.object_id.shape[0])
        mine = self.shard(jax.tree_util.tree_map(lambda x: x[part], ep))
        shared = self.sim.shared
        out = shared.grasp(mine) if self.task == "grasp" else shared.push(mine)
        return distributed.gather(out)

    def render(self, key, ids, pos, quat, cams, n_points: int, resolution: int, scenes: tuple[str, ...] | None = None,
               scene_ids=None):
        """PointClouds (leading axis B) of the objects ids (B,) at poses pos (B, 3), quat (B, 4),
        seen by a resolution x resolution camera (fovy 35 deg) at the poses `cams`, in this
        world's scene, or with `scenes` and scene_ids (B,) (indices into it) in a mix of scenes.
        Episode e draws its points with key split(key, B)[e]."""
        return self._render(jax.random.split(key, len(ids)), ids, scene_ids, pos, quat, cams, n_points, resolution,
                            scenes)

    def _render(self, keys, ids, scene_ids, pos, quat, cams, n_points, resolution, scenes):
        """`render` with the episodes' keys (B,) given."""
        check_ids(ids, len(self.objects), "object ids")
        if scene_ids is not None:
            check_ids(scene_ids, 1 if scenes is None else len(scenes), "scene ids")
        sid = np.zeros(len(ids), np.int32) if scene_ids is None else np.asarray(scene_ids, np.int32)
        intrinsics = Intrinsics(resolution, resolution, 35.0)
        scenes = (self.scene,) if scenes is None else tuple(scenes)
        if resolution not in self._banks:  # surface samples dense enough for this resolution
            self._banks[resolution] = make_object_bank(self.objects, intrinsics=intrinsics)
        if scenes not in self._banks:
            self._banks[scenes] = make_scene_bank(list(scenes))
        args = (jnp.asarray(ids), jnp.asarray(sid), pos, quat, cams, keys)
        banks, mesh = (self._banks[resolution], self._banks[scenes]), None
        if len(self.devices) > 1 and len(ids) % len(self.devices) == 0:  # each device renders its part
            split, replicated = distributed.data_parallel(len(ids), self.devices)
            args, mesh = jax.device_put(args, split), split.mesh
            name = ("replicated", resolution, scenes)  # the constant banks copied to the devices once
            if name not in self._banks:
                self._banks[name] = jax.device_put(banks, replicated)
            banks = self._banks[name]
        else:  # one device, or a batch the devices do not divide (explore's one cloud): the first
            args = distributed.on_local_device(args)
        return render_clouds(*banks, *args, intrinsics=intrinsics, config=CloudConfig.for_points(n_points),
                             batch_size=64, mesh=mesh)

    def clouds(self, key, ids, pos, quat, cams, n_points: int, resolution: int, scenes=None, scene_ids=None):
        """`render`'s points (B, n_points, 4) as float16 (what a dataset stores), on every
        process. With several processes (a batch every process holds whole, as `simulate`'s)
        each renders its own part, with the keys `render` gives those episodes, and the parts
        are gathered: the same clouds, each rendered once."""
        if jax.process_count() == 1:
            return np.asarray(self.render(key, ids, pos, quat, cams, n_points, resolution, scenes, scene_ids).points,
                              np.float16)
        part = distributed.local_slice(len(ids))
        mine = jax.tree_util.tree_map(lambda x: np.asarray(x)[part], (ids, scene_ids, pos, quat, cams))  # None stays
        cloud = self._render(jax.random.split(key, len(ids))[part], *mine, n_points, resolution, scenes)
        return distributed.gather(np.asarray(cloud.points, np.float16))


class SceneMix:
    """The worlds of one shared program (`build_worlds`' dict, same objects and task) used as
    one: a batch's episodes may each be in another scene.

    One jitted sampler serves every scene: each episode draws its placement in every scene
    (cheap) and keeps its own scene's, then its action against its own scene's scenery boxes
    (padded to one count), so the costly action sampling is traced and compiled once, not once
    per scene, and runs once per episode. An episode gets the placement and action that its
    scene's own `World.sample` gives it with the same key. The physics is the shared
    program's, with object ids moved into the shared bank; clouds render against a bank of all
    scenes. So the host can spread a batch over every (category, scene) cell that still needs
    records, instead of one scene per batch.
    """

    def __init__(self, worlds: dict[str, World]):
        self.worlds, self.scenes = worlds, tuple(worlds)
        self.first = worlds[self.scenes[0]]
        offsets = [w.sim.offset for w in worlds.values()]
        if any(w.sim.shared is not self.first.sim.shared for w in worlds.values()):
            raise PreAffordError(f"scenes {self.scenes} do not share one program (build them with build_worlds)")
        self.offsets = np.asarray(offsets, np.int32)
        # The jitted sampler lives with the (cached) first world, so a later mix of the same
        # worlds (another collection in this process) reuses its compiled program.
        programs = self.first.__dict__.setdefault("_mix_samplers", {})
        if self.scenes not in programs:
            programs[self.scenes] = jax.jit(self._sample_mixed)
        self._sampler = programs[self.scenes]

    def _sample_mixed(self, key, scene_ids, ids):
        """Placements and actions of objects ids (B,) in scenes scene_ids (B,). -> (Episodes,
        feature (B,), mode (B,)); episode e uses key split(key, B)[e], as every World.sample does."""
        worlds = list(self.worlds.values())
        most = max(w.scenery.shape[0] for w in worlds)
        # Padding boxes far below the floor: no gripper pose ever overlaps them.
        pad = np.array([0.0, 0.0, -50.0, 1.0, 0.0, 0.0, 0.0, 1e-3, 1e-3, 1e-3], np.float32)
        scenery = jnp.stack([jnp.concatenate([w.scenery, jnp.tile(pad, (most - w.scenery.shape[0], 1))])
                             for w in worlds])
        tops = {w.features.table_top for w in worlds}
        # One table height for all scenes stays a constant, as in World.sample (same rounding).
        table_top = tops.pop() if len(tops) == 1 else jnp.asarray([w.features.table_top for w in worlds])
        first = self.first
        lines = jnp.stack([w.feature_lines for w in worlds])

        def one(k, s, i):
            k_pose, k_act = jax.random.split(k)
            poses = [sample_pose(k_pose, w.features, w.collision[i], w.mode) for w in worlds]
            pose = jax.tree_util.tree_map(lambda *v: jnp.stack(v)[s], *poses)
            top = table_top if isinstance(table_top, float) else table_top[s]
            return pose, first._action(k_act, i, pose, scenery[s], top, lines[s])

        pose, (action, mode) = jax.vmap(one)(jax.random.split(key, ids.shape[0]), scene_ids, ids)
        return Episodes(ids.astype(jnp.int32), pose.pos, pose.quat, action), pose.feature, mode

    def sample(self, key, scene_ids: np.ndarray, ids: np.ndarray):
        """Placements and actions of objects ids (B,) in scenes scene_ids (B,) (indices into
        `scenes`). -> (Episodes with the objects' own ids, feature (B,), mode (B,) as
        World.sample), host arrays."""
        check_ids(ids, len(self.first.objects), "object ids")
        check_ids(scene_ids, len(self.scenes), "scene ids")
        out = self._sampler(key, jnp.asarray(scene_ids, jnp.int32), jnp.asarray(ids, jnp.int32))
        return jax.tree_util.tree_map(np.asarray, out)

    def compile_jobs(self, batch: int) -> dict:
        """Callables that compile the sampler and the simulator for batches of `batch` episodes
        on inputs placed as `sample` and `simulate` place theirs (jax then reuses the compiled
        programs at those calls). -> {"sampler": f, "simulator": f} ("simulator" with the mjx
        and warp engines only)."""
        w, a = self.first, 6 if self.first.task == "grasp" else 5
        ids = jnp.asarray(np.zeros(batch, np.int32))
        key = jax.random.fold_in(jax.random.key(0), 0)
        ep = Episodes(ids, np.zeros((batch, 3), np.float32), np.zeros((batch, 4), np.float32),
                      np.zeros((batch, a), np.float32))
        part = distributed.local_slice(batch)
        mine = w.shard(jax.tree_util.tree_map(lambda x: x[part], ep))
        jobs = {"sampler": lambda: self._sampler.lower(key, ids, ids).compile()}
        if w.sim.shared.engine != "c":  # MuJoCo C compiles nothing
            jobs["simulator"] = lambda: w.sim.shared.compile("grasp" if w.task == "grasp" else "push", mine)
        return jobs

    def simulate(self, ep: Episodes, scene_ids: np.ndarray):
        """The task's primitive on episodes of several scenes (object ids the objects' own)."""
        check_ids(ep.object_id, len(self.first.objects), "object ids")
        check_ids(scene_ids, len(self.scenes), "scene ids")  # numpy would wrap -1 to the last scene
        shared_ids = np.asarray(ep.object_id, np.int32) + self.offsets[np.asarray(scene_ids)]
        return self.first.simulate_shared(ep._replace(object_id=jnp.asarray(shared_ids)))

    def cameras(self, key, targets):
        return self.first.cameras(key, targets)

    def clouds(self, key, scene_ids, ids, pos, quat, cams, n_points: int, resolution: int) -> np.ndarray:
        return self.first.clouds(key, ids, pos, quat, cams, n_points, resolution, self.scenes, scene_ids)


def build_world(scene: str, objects: list[ObjectAsset], cfg: CollectConfig, categories: tuple[str, ...]) -> World:
    """The World of one scene (its own program)."""
    return build_worlds(cfg, objects, categories, scenes=(scene,))[scene]


def build_worlds(cfg: CollectConfig, objects: list[ObjectAsset], categories: tuple[str, ...],
                 scenes: tuple[str, ...] | None = None) -> dict[str, World]:
    """Worlds of several scenes (default cfg.scenes) that share one compiled simulator.

    "boxes": every scene's scenery is padded to the largest scene's box count
    (scene.build_spec's env_slots), so all (scene, object) models have one structure and one
    stacked bank; each World's `sim` is a SimulatorView of its scene's part. One program per
    primitive then serves every scene: compile time does not grow with the scene count, at the
    price of the parked boxes' contact slots in the smaller scenes. "hulls": one scene, one object.
    The simulator does not depend on the task, so grasp and pre-grasp worlds of the same objects
    share it too (a pipeline's evaluation reuses the collections' programs).
    """
    scenes = tuple(cfg.scenes if scenes is None else scenes)
    sim_key = (scenes, tuple(o.name for o in objects), tuple(o.source for o in objects), cfg.representation,
               cfg.signature, jax.local_device_count(), cfg.max_contacts, resolve_engine(cfg.engine))
    key = (*sim_key, cfg.task, cfg.grasp_pinch)
    if key in _CACHE:
        return _CACHE[key]
    if sim_key not in _SIMULATORS:
        _SIMULATORS[sim_key] = _build_simulator(cfg, objects, scenes)
    shared, models, indices = _SIMULATORS[sim_key]
    names = tuple(c for c in categories if any(o.category == c for o in objects))
    cat_of = np.array([names.index(o.category) for o in objects])
    worlds = {}
    for i, s in enumerate(scenes):
        sim = SimulatorView(shared, i * len(objects), indices[s], len(objects))
        world = World(scene=s, objects=objects, sim=sim, features=SceneFeatures.from_model(models[s][0], s),
                      category_names=names, category_of=cat_of,
                      objects_of={c: np.flatnonzero(cat_of == j) for j, c in enumerate(names)}, task=cfg.task,
                      sim_representation=cfg.representation, grasp_pinch=cfg.grasp_pinch)
        world.models = models[s]
        worlds[s] = world
    _CACHE[key] = worlds
    return worlds


def _build_simulator(cfg: CollectConfig, objects: list[ObjectAsset], scenes: tuple[str, ...]):
    """-> (the Simulator shared by `scenes`, MjModels per scene, ModelIndex per scene)."""
    if cfg.representation == "hulls" and (len(objects) > 1 or len(scenes) > 1):
        raise PreAffordError("--representation hulls compiles one program per object and scene; collect one object "
                             "in one scene at a time (--categories X --instances 1 --scenes S) or use boxes")
    kw = {}
    if cfg.representation == "boxes":
        most = max(objects, key=lambda o: o.num_parts)
        # 0: the smallest signature that fits, or the largest one (then the check below names the object).
        kw["k"] = cfg.signature or signature_for(min(most.num_parts, SIGNATURES[-1]))
        if most.num_parts > kw["k"]:
            hint = "; use --representation hulls" if kw["k"] == SIGNATURES[-1] else ""
            raise PreAffordError(f"object {most.name} has {most.num_parts} parts, more than --signature {kw['k']}{hint}")
    kw["max_contacts"] = cfg.max_contacts
    if len(scenes) > 1:
        kw["env_slots"] = max(env_geom_count(s) for s in scenes)
    engine = resolve_engine(cfg.engine)
    # The MuJoCo C models carry contact sensors (unsafe contacts), which MJX does not take: the
    # mjx and warp engines simulate models built without them and keep these as their C reference.
    models = {s: [build_model(s, o, cfg.representation, contact_sensors=True, **kw) for o in objects]
              for s in scenes}
    indices = {s: ModelIndex.from_model(models[s][0], s) for s in scenes}
    first = models[scenes[0]][0]
    shared_fields = ("gripper_qpos", "finger_qpos", "gripper_act", "finger_act", "object_qpos", "object_geoms",
                     "gripper_geoms", "env_geoms", "floor_geom", "table_top")
    for s in scenes[1:]:  # the shared program reads these ids from the first scene's index
        bad = [f for f in shared_fields if not np.array_equal(getattr(indices[s], f), getattr(indices[scenes[0]], f))]
        if bad:
            raise PreAffordError(f"scenes {scenes[0]!r} and {s!r} cannot share a program: their {bad} differ")
    unsafe = np.zeros((len(scenes) * len(objects), first.ngeom), bool)
    for i, s in enumerate(scenes):
        unsafe[i * len(objects):(i + 1) * len(objects), indices[s].feature_geoms] = True
    flat = [m for s in scenes for m in models[s]]
    bank = None
    if engine in IMPLS:
        plain = [build_model(s, o, cfg.representation, **kw) for s in scenes for o in objects]
        bank = stack_models(plain, [f"{s}/{o.name}" for s in scenes for o in objects], impl=IMPLS[engine])
        first = plain[0]
    sim = Simulator(first, bank, indices[scenes[0]], unsafe_geoms=unsafe, engine=engine, c_models=flat)
    return sim, models, indices
