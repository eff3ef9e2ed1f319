"""`python -m mjx_preafford.evaluate`: the paper's Table II (baselines) and Table IV
(compatibility) in simulation, from trained grasp and push checkpoints.

Each episode places a hard-to-grasp object flat in a scene (the pre-grasp placement: a
uniform gap from the scene's feature; in `multi` one of its four features), with a fixed
camera, then runs one METHOD:

  no_pregrasp       grasp at once (grasp module's best proposal);
  preafford         closed loop: while the grasp module's score (mean C2 over its proposals)
                    is below the necessity threshold and fewer than max_pushes were made:
                    render, push with the push module's best proposal; then grasp;
  open_loop         the necessity check, then ONE push module push, then grasp (no re-check);
  random_direction  as preafford, but the push direction is uniform (affordance point kept);
  center_point      as preafford, but the push contact is the object's centre point;
  random_direction_open_loop, center_point_open_loop: those baselines with open_loop's single
                    push (the paper does not say which loop its baselines ran).

Episodes: --episodes per (object instance, scene) and method, every instance of a split's
categories equally often. Table II: grasp success rate of each method per scene, for seen
(training) and unseen (test) hard categories; the objects are instances from --first-instance on
(10: past a default collection's), and any a module's checkpoint lists as trained on is an
error, so "seen" means seen categories, unseen shapes. Table IV (the paper's compatibility
table): PreAfford on the multi scene with easy (graspable) and hard categories of both splits,
its pre-grasping rate (episodes with at least one push) and success rate. Table S (this
project's addition, `--tables sampler`): the pre-grasp module in front of another grasp method,
a geometric grasp sampler that knows nothing of the networks (actions.sample_grasp on the
object's surface, as in data collection: rim pinches of flat objects where one is clear of the
scenery), with and without pre-grasping. A cell both tables hold (Table IV's hard multi cell is
Table II's preafford multi cell) runs once.

With --out, every finished cell is kept (OUT/cells/, keyed by the configuration and the
checkpoints): the same command again resumes the sweep at the first unfinished cell.

An episode any of whose rollouts is invalid (non-finite or runaway physics, initial
penetration) is dropped and counted, never scored. Every stage is a jit-compiled program
shared by all batches (render + plan per scene; the push and grasp rollouts one program for all scenes); the host loops
over the few closed-loop steps and over batches.

  python -m mjx_preafford.evaluate --grasp runs/grasp_model/final --push runs/push_model/final
  python -m mjx_preafford.evaluate --preset smoke --random-init      # pipeline check, no checkpoints
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib
import sys
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.core import cli, distributed
from mjx_preafford.perception import frames
from mjx_preafford.policy import policy
from mjx_preafford.evaluation import cells as sweep_cells
from mjx_preafford.evaluation.cells import TABLE_IV_SCENE, Cell, cell_streams, episode_ids, plan_cells  # noqa: F401
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.core.errors import PreAffordError, check_flags, check_seeds, check_unique
from mjx_preafford.objects import categories as list_categories
from mjx_preafford.sim import Episodes
from mjx_preafford.sim.rollout import resolve_engine
from mjx_preafford.core.stats import wilson
from mjx_preafford.evaluation.tables import calibration_row, format_tables  # noqa: F401 (evaluate's API)
from mjx_preafford.data.world import World, build_worlds, load_objects

METHODS = ("no_pregrasp", "preafford", "open_loop", "random_direction", "center_point",
           "random_direction_open_loop", "center_point_open_loop")
GRASPERS = ("module", "sampler")
TRACES = {"grasp_step": 0, "push_step": 0}  # Python-side trace counts (recompilation checks)
SCENES = ("edge", "wall", "slope", "slot", "multi")
TABLES = ("2", "4", "sampler")


def method_plan(method: str) -> tuple[str | None, bool]:
    """-> (the push method of policy.PUSH_METHODS, None for no_pregrasp; whether its loop is open:
    one push after the necessity check, no re-check)."""
    if method not in METHODS:
        raise PreAffordError(f"unknown method {method!r}; choose from {METHODS}")
    if method == "no_pregrasp":
        return None, False
    if method == "open_loop":
        return "preafford", True
    base = method.removesuffix("_open_loop")
    return base, base != method


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """Evaluation sweep (tables II and IV)."""

    grasp: pathlib.Path | None = None
    """Grasp-module checkpoint (train.py's <out>/final)."""
    push: pathlib.Path | None = None
    """Push-module checkpoint."""
    random_init: bool = False
    """Use untrained smoke-sized networks instead of checkpoints (checks the pipeline only)."""
    tables: tuple[Literal["2", "4", "sampler"], ...] = TABLES
    """2: methods x scenes on hard categories; 4: the paper's compatibility table (multi scene,
    easy and hard categories, pre-grasping and success rates); sampler: Table S, the push module
    before a geometric grasp sampler (this project's addition)."""
    scenes: tuple[str, ...] = SCENES
    """Scenes of Table II and Table S (Table IV is on multi)."""
    splits: tuple[Literal["seen", "unseen"], ...] = ("seen", "unseen")
    """seen: the training categories; unseen: the test categories (hard ones in Tables II / S,
    easy and hard in Table IV)."""
    categories: tuple[str, ...] = ()
    """Evaluate these categories (rows labelled "custom", Tables II / S only) instead of --splits."""
    methods: tuple[str, ...] = METHODS
    """Table II's methods (module docstring)."""
    episodes: int = 40
    """Episodes per (object instance, scene) and method: a cell of a split with C categories of
    --instances objects holds C x instances x episodes episodes. The default (40: 200 per
    category and scene with 5 instances, 1,000 per Table II cell of 5 categories) is sized for
    one GPU session; the paper ran 1,000 per object-environment pair."""
    batch: int = 0
    """Episodes simulated at once (0: 1024 on a GPU, 8 on a CPU)."""
    instances: int = 5
    """Objects per category: procedural seeds, or ShapeNet models in id order, from --first-instance on."""
    first_instance: int = 10
    """First procedural seed (ShapeNet: model index) per category. The default starts past the
    collector's default --instances 10, so the seen categories are scored on shapes the modules
    were not trained on; objects a module's checkpoint lists as trained on are an error."""
    allow_trained_objects: bool = False
    """Score objects the modules were trained on anyway (a fit check, not a generalisation result)."""
    shapenet_root: pathlib.Path | None = None
    """Evaluate on the models of a ShapeNetCore.v2 folder instead of procedural objects (then
    --first-instance past the collection's --shapenet-limit)."""
    grasp_pinch: float = 0.75
    """Share of the sampler grasper's grasps of a flat object drawn as rim pinches (Table IV;
    as collect --grasp-pinch, whose default it shares)."""
    engine: Literal["auto", "mjx", "warp", "c"] = "auto"
    """Physics engine of the rollouts (as collect --engine): mjx, warp (MJX's Warp
    implementation; needs pip install -e ".[warp]"), c (MuJoCo C on every core), auto = warp
    on one GPU with warp-lang, mjx on a GPU otherwise, else c. results.json names it."""
    representation: Literal["boxes", "hulls"] = "boxes"
    """Collision geometry of the objects (as collect --representation)."""
    signature: int = 0
    """Collision boxes per object program (as collect --signature; 0 = the smallest that fits)."""
    resolution: int = 0
    """Camera image size (px); 0 = what the modules were trained with (448 with --random-init)."""
    points: int = 0
    """Points per cloud; 0 = what the modules were trained with (8192 with --random-init)."""
    top_points: int = 10
    """Object points of highest affordance whose proposals are considered (the paper's 10)."""
    proposals: int = 10
    """cVAE proposals per top point (the paper's 10)."""
    necessity_threshold: float = 0.8
    """Grasp score (mean C2 over the proposals) at or above which no push is made (the paper's 0.8)."""
    max_pushes: int = 3
    """Closed-loop pushes before the grasp is tried regardless (open_loop: one)."""
    seed: int = 0
    """Seed of the episodes (objects, poses, cameras) and of the proposals; every method meets the same episodes."""
    out: pathlib.Path | None = None
    """Folder for results.json and tables.md (optional)."""
    progress: bool = True
    """Show a tqdm progress bar (batches of the whole sweep, with its ETA)."""

    def validate(self, paths: bool = True) -> "EvalConfig":
        """Raises a PreAffordError naming a bad value; paths=False leaves out the checkpoints'
        existence (a pipeline checks its stages before the training stages write them)."""
        bad = [s for s in self.scenes if s not in SCENES]
        if bad:
            raise PreAffordError(f"unknown scene(s) {bad}; choose from {SCENES}")
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise PreAffordError(f"unknown method(s) {bad}; choose from {METHODS}")
        bad = [c for c in self.categories if c not in list_categories()]
        if bad:
            raise PreAffordError(f"unknown categor(y/ies) {bad}; choose from {tuple(list_categories())}")
        check_unique(self, "scenes", "methods", "categories", "splits", "tables")
        if self.categories and self.tables == ("4",):
            raise PreAffordError("--categories evaluates Tables II / S only; Table IV is per split (--splits)")
        # Before any world is built or program compiled (the sizes reach the programs' shapes).
        check_flags(self, episodes=1, batch=0, instances=1, first_instance=0, signature=0, resolution=0,
                    points=0, top_points=1, proposals=1, max_pushes=0)
        check_seeds(self, "seed")
        if 0 < self.resolution < 8:
            raise PreAffordError(f"--resolution must be 0 (the modules' own) or >= 8, got {self.resolution}")
        if self.shapenet_root is not None and not pathlib.Path(self.shapenet_root).is_dir():
            raise PreAffordError(f"--shapenet-root {self.shapenet_root} does not exist or is not a folder")
        if not 0.0 <= self.necessity_threshold <= 1.0:
            raise PreAffordError(f"--necessity-threshold must lie in [0, 1], got {self.necessity_threshold}")
        if not 0.0 <= self.grasp_pinch <= 1.0:
            raise PreAffordError(f"--grasp-pinch must lie in [0, 1], got {self.grasp_pinch}")
        if paths and not self.random_init:
            for name in ("grasp", "push"):
                path = getattr(self, name)
                if path is None:
                    raise PreAffordError(f"--{name} CHECKPOINT is required (or --random-init for a pipeline check)")
                if not pathlib.Path(path).exists():
                    raise PreAffordError(f"--{name} {path} does not exist")
        return self

    @property
    def policy(self) -> policy.PolicyConfig:
        return policy.PolicyConfig(top_points=self.top_points, proposals=self.proposals,
                                   necessity_threshold=self.necessity_threshold, max_pushes=self.max_pushes)


PRESETS = {
    "default": EvalConfig(),
    "smoke": EvalConfig(scenes=("edge",), splits=("seen",), episodes=1, batch=8, instances=1, resolution=64,
                        points=512, top_points=4, proposals=4, max_pushes=2),
}


def split_categories(split: str, difficulty: str = "hard") -> tuple[str, ...]:
    """The categories of a split ('seen' = train, 'unseen' = test) and difficulty (easy, hard)."""
    return tuple(list_categories("train" if split == "seen" else "test", difficulty))


def module_metas(cfg: EvalConfig) -> dict[str, dict]:
    """The checkpoints' metas by module name ({} with --random-init)."""
    if cfg.random_init:
        return {}
    from mjx_preafford.learning.checkpoint import load_module_meta
    return {name: load_module_meta(getattr(cfg, name)) for name in ("grasp", "push")}


def cloud_settings(cfg: EvalConfig, metas: dict[str, dict]) -> EvalConfig:
    """cfg with --points / --resolution 0 replaced by what the modules were trained with
    (8192 / 448 with --random-init); modules trained on other clouds need them set."""
    from mjx_preafford.learning.checkpoint import trained_cloud
    trained = {name: trained_cloud(m) for name, m in metas.items()}
    points, resolution = next(iter(trained.values()), trained_cloud({}))
    for i, (flag, own) in enumerate((("points", cfg.points), ("resolution", cfg.resolution))):
        if not own and len({v[i] for v in trained.values()}) > 1:
            raise PreAffordError(f"the modules were trained on clouds of other --{flag} "
                                 f"({', '.join(f'{n}: {v[i]}' for n, v in trained.items())}): pass --{flag}")
    return dataclasses.replace(cfg, points=cfg.points or points, resolution=cfg.resolution or resolution)


def check_unseen_objects(cfg: EvalConfig, metas: dict[str, dict], split: str, objects) -> None:
    """A PreAffordError naming the objects of `split` that a module was trained on (the
    checkpoints' `trained_objects`), unless --allow-trained-objects."""
    if cfg.allow_trained_objects:
        return
    names = {o.name for o in objects}
    for module, meta in metas.items():
        if overlap := sorted(names & set(meta.get("trained_objects", ()))):
            raise PreAffordError(
                f"the {module} module was trained on {len(overlap)} of the {split} split's {len(names)} objects "
                f"({', '.join(overlap[:4])}{', ...' if len(overlap) > 4 else ''}): pass --first-instance past the "
                f"collection's instances (it is {cfg.first_instance}), or --allow-trained-objects")


def load_nets(cfg: EvalConfig):
    """-> ((grasp net config, params), (push net config, params))."""
    if cfg.random_init:
        from mjx_preafford.nets.networks import ModuleNetConfig, init_params
        g, p = ModuleNetConfig.smoke("grasp"), ModuleNetConfig.smoke("push")
        return (g, init_params(g, jax.random.key(1))), (p, init_params(p, jax.random.key(2)))
    from mjx_preafford.learning.checkpoint import load_module
    nets = []
    for name, kind in (("grasp", "grasp"), ("push", "push")):
        net, params, _ = load_module(getattr(cfg, name))
        if net.action != kind:
            raise PreAffordError(f"--{name} {getattr(cfg, name)} holds a {net.action} module, not a {kind} module")
        nets.append((net, params))
    return tuple(nets)


@functools.partial(jax.jit, static_argnames=("net", "pcfg"))
def grasp_step(params, cloud, key, *, net, pcfg):
    """The grasp module's decision per cloud: the necessity check / closed-loop stop score and
    the best grasp in world actions. -> score (B,) graspability, grasp (B, 6)."""
    TRACES["grasp_step"] += 1  # runs at trace time only
    score, g = policy.grasp_score(net, params, cloud.points, key, pcfg)
    return score, frames.grasp_to_world(cloud.rotation, cloud.origin, g.point, g.action)


@functools.partial(jax.jit, static_argnames=("net", "pcfg"))
def push_step(params, cloud, key, method_id, *, net, pcfg):
    """The pre-grasp decision per cloud of the push method `method_id` (int32 scalar, the index in
    policy.PUSH_METHODS: data, so PreAfford and its baselines share one program).
    -> push (B, 5), world."""
    TRACES["push_step"] += 1
    p = policy.choose_push(net, params, cloud.points, key, pcfg, method_id)
    return frames.push_to_world(cloud.rotation, cloud.origin, p.point, p.action)


def run_episodes(world: World, nets, cfg: EvalConfig, method: str, grasper: str, key, ids) -> dict:
    """One batch of one method. -> numpy (B,): success, invalid, unsound (the invalid ones voided
    by physics in a push or the grasp, not by an unseen object), pushes, fell, lost (a push
    carried the object out of the camera's view, still on the table: a failure), unsafe (the
    gripper touched the wall or slope in a push or the grasp: a failure), blocked_grasp
    (the gripper started the grasp in contact: a failure), moved (m, the object's xy travel),
    score_before / score_after (the grasp module's score at the first and last decision).

    Unsound physics (non-finite or runaway) in a push or the grasp voids the episode, as does an
    object no camera point sees before any push: NaN is never a label. So a method that pushes
    more can lose more episodes; the sweep also scores every method on the episodes valid for all
    of them (`paired_*`). What the policy's pushes do is its outcome: an object pushed off the
    table (fell) or out of view (lost) is a failure, pushed no further, its grasp not counted;
    physics that goes unsound after that no longer voids the episode. A push or grasp that starts
    with the gripper touching something is executed (the policy chose it), not voided."""
    if method not in METHODS or grasper not in GRASPERS:
        raise PreAffordError(f"run_episodes: method {method!r} / grasper {grasper!r}; choose from {METHODS} / "
                             f"{GRASPERS}")
    push_method, open_loop = method_plan(method)
    world.batch_sharding(len(ids))  # a batch the devices do not divide fails here, before any compile
    if not (cfg.points and cfg.resolution):  # 0 = "the modules' own": sweep fills them in (cloud_settings)
        raise PreAffordError(f"run_episodes needs the cloud size: points {cfg.points}, resolution {cfg.resolution} "
                             "(0 means the modules' own, resolved by evaluate.cloud_settings)")
    (net_g, params_g), (net_p, params_p) = nets
    k_place, k_cam, k_loop = jax.random.split(key, 3)
    # The first cloud shows the placed pose; every rollout settles the object first and carries
    # the decided action along with it. The flat pre-grasp placement is at rest: it settles by
    # its 0.5 mm clearance (tests/test_collect.py), so this is the pose the training clouds show.
    ep, *_ = world.sample(k_place, jnp.asarray(ids))
    cams = world.cameras(k_cam, ep.object_pos)
    # Every stage runs on all devices, each on its part of the batch: the poses are split as the
    # rollouts split them and the networks copied to each device (with one device both are
    # committed to it, as a checkpoint restores them: jit keys its programs on placement, so
    # freshly initialised and loaded networks share one).
    (pos, quat), (params_g, params_p) = world.place((ep.object_pos, ep.object_quat), (params_g, params_p))
    pcfg = cfg.policy
    step_cfg = pcfg.sampling_only()
    b = len(ids)
    invalid, fell, lost, unsafe = np.zeros(b, bool), np.zeros(b, bool), np.zeros(b, bool), np.zeros(b, bool)
    pushes = np.zeros(b, np.int32)
    active = np.full(b, method != "no_pregrasp")
    steps = min(1, pcfg.max_pushes) if open_loop else pcfg.max_pushes  # --max-pushes 0: none
    push_id = np.int32(policy.push_method_id(push_method or "preafford"))
    moved_now = np.ones(b, bool)  # the episodes whose object a push just moved (all, before any)
    score0 = score = grasp = None
    for t in range(steps + 1):
        k_t = jax.random.fold_in(k_loop, t)
        cloud = world.render(jax.random.fold_in(k_t, 0), ids, pos, quat, cams, cfg.points, cfg.resolution)
        seen = np.asarray(cloud.valid)
        if t == 0:  # no object point in view leaves nothing to act on: dropped like unsound physics
            invalid |= ~seen
            unseen = ~seen
        else:  # a push carried it out of view (one off the table is out of view too: fell)
            lost |= moved_now & ~seen & ~fell
        k_g, k_p = jax.random.split(jax.random.fold_in(k_t, 1))
        score_t, grasp_t = grasp_step(params_g, cloud, k_g, net=net_g, pcfg=step_cfg)
        if t == 0:
            score = score0 = np.asarray(score_t)  # score is rebound, never written in place
            grasp = grasp_t
        else:  # a decision is taken again only where a push moved the object and it is still seen
            fresh = moved_now & seen
            score = np.where(fresh, np.asarray(score_t), score)
            grasp = jnp.where(jnp.asarray(fresh)[:, None], grasp_t, grasp)
        # The necessity check (t = 0) and the closed loop's stop both read the grasp score;
        # the open loop checks only once.
        if t == 0 or not open_loop:
            active &= score < pcfg.necessity_threshold
        active &= ~(invalid | fell | lost | unsafe)
        if t == steps or not active.any():
            break  # the push module runs only where a push will be executed
        push = push_step(params_p, cloud, k_p, push_id, net=net_p, pcfg=step_cfg)
        out = world.sim.push(world.shard(Episodes(jnp.asarray(ids, jnp.int32), pos, quat, push)))
        act = jnp.asarray(active)
        # A push that starts with the gripper touching something is the policy's doing, not
        # the simulator's: it counts as executed. Only unsound physics drops the episode.
        invalid |= active & np.asarray(out.invalid & ~out.start_contact)
        # The gripper touching the wall or slope is a failure (paper Sec. III-A), pushed no further.
        unsafe |= active & np.asarray(out.unsafe) & ~invalid
        pushes += active
        moved_now = active.copy()
        pos = jnp.where(act[:, None], out.object_pos_after, pos)
        quat = jnp.where(act[:, None], out.object_quat_after, quat)
        fell |= active & (np.asarray(pos[:, 2]) < world.sim.index.table_top - world.sim.outcome_cfg.fell_drop)
    if grasper == "sampler":
        grasp = world.grasp_actions(jax.random.fold_in(k_loop, 10_000), ids, pos, quat)
    out = world.sim.grasp(world.shard(Episodes(jnp.asarray(ids, jnp.int32), pos, quat, grasp)))
    failed = fell | lost | unsafe  # decided before the grasp: its physics cannot void them
    # A grasp whose gripper starts in contact is a failed grasp (out.success is False then).
    invalid |= np.asarray(out.invalid & ~out.start_contact) & ~failed
    unsafe |= np.asarray(out.unsafe) & ~failed & ~invalid  # a grasp that hits the wall or slope fails too
    success = np.asarray(out.success) & ~failed & ~invalid & ~unsafe
    moved = np.linalg.norm(np.asarray(pos)[:, :2] - np.asarray(ep.object_pos)[:, :2], axis=1)
    return dict(success=success, invalid=invalid, unsound=invalid & ~unseen, pushes=pushes, fell=fell, lost=lost,
                unsafe=unsafe, score_before=score0, score_after=score,
                blocked_grasp=np.asarray(out.start_contact) & ~failed, moved=moved)


def default_batch() -> int:
    return 1024 if jax.default_backend() in ("gpu", "cuda", "rocm") else 8


def sweep(cfg: EvalConfig, progress=None) -> list[dict]:
    """progress: called with a message after every batch (None: a tqdm bar if cfg.progress).
    -> one results.json row per (table, split, difficulty, scene, method, grasper), with the
    success rate over the cell's valid episodes and `paired_*` over the episodes valid for every
    method of its table and scene (the methods meet the same objects, poses and cameras), then
    the calibration rows. With cfg.out, finished cells are kept and reused (module docstring)."""
    cfg = cfg.validate()
    batch = cfg.batch or default_batch()
    distributed.data_parallel(batch)  # the rollouts split every batch over the local devices
    metas = module_metas(cfg)
    cfg = cloud_settings(cfg, metas)
    cfg.policy.check_cloud(cfg.points)  # known only now that the modules' own cloud size is resolved
    jobs = plan_cells(cfg)
    cells = list(dict.fromkeys(c for _, c in jobs))
    groups = {}  # (split, difficulty) -> (categories, collect config, objects); all checked before any compile
    for c in cells:
        if (c.split, c.difficulty) in groups:
            continue
        cats = tuple(cfg.categories) if c.split == "custom" else split_categories(c.split, c.difficulty)
        scenes = tuple(dict.fromkeys(x.scene for x in cells if (x.split, x.difficulty) == (c.split, c.difficulty)))
        ccfg = CollectConfig(task="pregrasp", categories=cats, instances=cfg.instances,
                             first_instance=cfg.first_instance, shapenet_root=cfg.shapenet_root,
                             shapenet_limit=cfg.instances, scenes=scenes, seed=cfg.seed,
                             representation=cfg.representation, signature=cfg.signature,
                             grasp_pinch=cfg.grasp_pinch, engine=cfg.engine).validate()
        objects = load_objects(ccfg, cats)
        check_unseen_objects(cfg, metas, c.split, objects)
        groups[c.split, c.difficulty] = (cats, ccfg, objects)
    store = None
    if cfg.out is not None:
        store = pathlib.Path(cfg.out) / "cells" / sweep_cells.fingerprint(cfg, metas, batch)
        store.mkdir(parents=True, exist_ok=True)
    digests = {g: sweep_cells.objects_digest(objs) for g, (_, _, objs) in groups.items()}
    done = {c: sweep_cells.load_cell(store, c, digests[c.split, c.difficulty]) for c in cells}
    done = {c: r for c, r in done.items() if r is not None}
    order = list(groups)
    todo = sorted((c for c in cells if c not in done), key=lambda c: order.index((c.split, c.difficulty)))
    if done and cfg.progress:
        print(f"evaluate: resuming, {len(done)} of {len(cells)} cells kept in {store}", file=sys.stderr)
    nets = load_nets(cfg) if todo else None
    bar = None
    if progress is None and cfg.progress and todo:
        from tqdm import tqdm
        total = sum(math.ceil(len(groups[c.split, c.difficulty][2]) * cfg.episodes / batch) for c in todo)
        bar = tqdm(total=total, desc="evaluate", unit="batch", file=sys.stderr)
        progress = lambda msg: (bar.update(1), bar.set_postfix_str(msg))  # noqa: E731
    worlds = {}
    for c in todo:
        cats, ccfg, objects = groups[c.split, c.difficulty]
        if (c.split, c.difficulty) not in worlds:
            worlds = {(c.split, c.difficulty): build_worlds(ccfg, objects, cats)}  # one program for its scenes
        world = worlds[c.split, c.difficulty][c.scene]
        rng, cell_key = cell_streams(cfg.seed, c.split, c.scene, c.difficulty)  # the same episodes for every method
        ids_all = episode_ids(rng, len(objects), cfg.episodes, batch)
        acc = {k: [] for k in sweep_cells.CELL_ARRAYS}
        for b in range(len(ids_all) // batch):
            ids = ids_all[b * batch:(b + 1) * batch]
            res = dict(run_episodes(world, nets, cfg, c.method, c.grasper, jax.random.fold_in(cell_key, b), ids),
                       ids=ids, category=np.asarray(world.category_names)[world.category_of[ids]])
            for k in acc:
                acc[k].append(np.asarray(res[k]))
            if progress:
                progress(f"{c.split} {c.difficulty} {c.scene} {c.method}/{c.grasper} batch {b}")
        done[c] = {k: np.concatenate(v)[:len(objects) * cfg.episodes] for k, v in acc.items()}
        if store is not None:
            np.savez(store / f"{c.name}.npz", **done[c], objects=np.asarray(digests[c.split, c.difficulty]))
    if bar is not None:
        bar.close()
    engine = resolve_engine(cfg.engine)
    rows = [sweep_cells.row(table, c, done[c], cfg, engine) for table, c in jobs]
    for row in rows:  # paired: over the episodes valid for every method of the row's table and scene
        mates = [c for t, c in jobs if t == row["table"] and (c.split, c.difficulty, c.scene) ==
                 (row["split"], row["difficulty"], row["scene"])]
        common = np.logical_and.reduce([~done[c]["invalid"] for c in mates])
        me = next(c for t, c in jobs if t == row["table"] and c.name == row["cell"])
        n, k = int(common.sum()), int(done[me]["success"][common].sum())
        row.update(paired_valid=n, paired_successes=k, paired_success_rate=k / n if n else None,
                   paired_ci95=wilson(k, n))
    calibration = [calibration_row(c.split, c.scene, done[c]["score_before"][~done[c]["invalid"]],
                                   done[c]["success"][~done[c]["invalid"]], cfg.necessity_threshold, c.difficulty)
                   for c in cells if (c.method, c.grasper) == ("no_pregrasp", "module")]
    return rows + calibration


def parse(argv=None) -> EvalConfig:
    """`--preset NAME` picks the defaults (default, smoke); every other flag overrides them."""
    return cli.parse(EvalConfig, PRESETS, argv, prog="python -m mjx_preafford.evaluate", doc=__doc__)


def main(argv=None) -> None:
    cfg = cli.run(lambda: parse(argv).validate())
    rows = cli.run(lambda: sweep(cfg))
    print(write_results(rows, cfg.out))


def write_results(rows: list[dict], out: pathlib.Path | None) -> str:
    """The markdown tables; with `out`, also out/results.json (every cell) and out/tables.md."""
    text = format_tables(rows)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(json.dumps(rows, indent=1, default=float))
        (out / "tables.md").write_text(text + "\n")
    return text


if __name__ == "__main__":
    main()
