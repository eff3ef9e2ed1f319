"""Configuration of data collection: a frozen dataclass parsed by tyro, with presets.

Physics (the primitives' timings and thresholds) lives apart, in `mjx_preafford.sim.config`;
learning hyper-parameters live with the networks. Config objects are static: they are never
passed into traced code.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Literal

from mjx_preafford.core.errors import PreAffordError, check_flags, check_seeds, check_unique
from mjx_preafford.sim.scene import MAX_CONTACTS

# Version of the action samplers' inputs beyond the config (world.py: the surface samples and
# normals actions start from); part of the dataset key too.
SAMPLER_RULE = ("open meshes' surface normals oriented by their convex parts (2026-12-18); rim pinches attempted "
                "where none is clear, blocked grasps kept as failures (2026-12-22); blocked pinches only on flat "
                "objects, toward-feature pushes reach past the feature's line, laptops 0.5 kg (2026-12-22b)")

# Version of the collector's balancing (collect.cell_weights: how a batch is spread over the
# cells; collect.Quotas: which records it keeps); part of the dataset key, so a run never
# resumes into a dataset balanced by another rule.
QUOTA_RULE = ("mixed-scene batches by episodes needed, each of one box-signature group; water-filling over "
              "given-up cells (2026-12-15); each label stops at its total (2026-12-18)")


@dataclasses.dataclass(frozen=True)
class CollectConfig:
    """Collect a grasp or pre-grasp dataset (PreAfford Sec. III-F) in batched rollouts.

    The bare defaults are the paper's sizes (10,000 successes and 30,000 failures over four
    scenes): a GPU's work. `--preset smoke` is CPU-sized (minutes)."""

    task: Literal["grasp", "pregrasp"] = "grasp"
    """grasp: all training categories, half placed upon or against a feature; pregrasp: the
    hard-to-grasp training categories at a uniform gap from the feature, random pushes."""
    out: pathlib.Path = pathlib.Path("runs/grasp")
    """Dataset folder (created, or resumed if it holds a dataset of the same config)."""
    batch: int = 0
    """Episodes per batch; 0 = 4096 on a GPU, 16 on a CPU. Must be divisible by the device count."""
    successes: int = 10_000
    """Stop once this many successes are stored (pregrasp: successes + failures records in total,
    since pre-grasp labels come later from the relay)."""
    failures: int = 30_000
    """... and this many failures. Both are split evenly over (category, scene) cells (a total the
    cells do not divide: some cells hold one record less; the totals are exact)."""
    scenes: tuple[str, ...] = ("edge", "wall", "slope", "slot")
    """Scenes to collect in (edge, wall, slope, slot, multi)."""
    categories: tuple[str, ...] = ()
    """Object categories; empty = the task's default (grasp: all 10 training categories;
    pregrasp: the 5 hard-to-grasp training categories)."""
    instances: int = 10
    """Procedural instances per category (seeds first_instance .. first_instance + instances - 1)."""
    first_instance: int = 0
    """First procedural seed; with --shapenet-root, each category's models (sorted by id) are
    taken from this one on. Evaluation starts past a collection's objects the same way."""
    shapenet_root: pathlib.Path | None = None
    """A ShapeNetCore.v2 folder: its models of the chosen categories are used instead of procedural ones."""
    shapenet_limit: int = 20
    """At most this many ShapeNet models per category."""
    meshes: tuple[str, ...] = ()
    """Your own mesh files instead of procedural objects, each CATEGORY:PATH (OBJ, STL, PLY,
    GLB, GLTF, OFF), e.g. plate:tray.obj; the category gives the rest rule, size range and
    default density (docs/user-meshes.md)."""
    up_axis: str = ""
    """The meshes' up axis: x, y, z, -x, -y or -z; empty = y for ShapeNet, z for --meshes files."""
    density: float = 0.0
    """kg/m^3 of every loaded mesh (0 = its category's)."""
    mass: float = 0.0
    """kg of every loaded mesh (0 = from the density); not with --density."""
    seed: int = 0
    """Same seed, same dataset."""
    representation: Literal["boxes", "hulls"] = "boxes"
    """Collision geometry: "boxes" (every object of a scene in one program) or "hulls" (one program per object)."""
    signature: int = 0
    """Boxes per object in "boxes" mode (1, 4 or 8): every object is padded to this many, so one
    program serves them all; objects with more parts are an error. 0 = automatic: the smallest
    that fits, per group of objects with --split-signatures, else for every chosen object. Cost
    grows with it (on a 2-core CPU 8-box grasps ran 2.5x slower than 1-box ones: BENCHMARKS.md)."""
    split_signatures: bool = True
    """With --signature 0: one program pair (sampler, simulator) per box signature among the
    objects (groups.py), each batch simulated by one group, so a phone is not simulated padded
    to a mug's 8 boxes; it costs one more compile per extra signature. False: one program, every
    object padded to the largest."""
    engine: Literal["auto", "mjx", "warp", "c"] = "auto"
    """Physics engine: mjx (MJX's JAX implementation, the GPU engine), warp (MJX's Warp
    implementation, MuJoCo Warp; needs pip install -e ".[warp]"), c (MuJoCo C on every CPU core);
    the same episodes, samplers and labels; auto = warp on one GPU with warp-lang, mjx on a GPU
    otherwise, else c (sim.resolve_engine). Each session
    of a dataset records the engine that wrote it."""
    max_contacts: int = MAX_CONTACTS
    """MJX contacts sent to the solver per episode (the deepest ones; 0 = all candidate slots):
    see scene.MAX_CONTACTS. Keep it above the most contacts ever active (48 measured)."""
    clouds: bool = False
    """Also render and store each record's point cloud(s) (pregrasp: before and after the push)."""
    cloud_points: int = 8192
    """Points per stored cloud."""
    camera_resolution: int = 448
    """Square image size of the virtual depth camera (pixels; fovy 35 deg)."""
    grasp_pinch: float = 0.75
    """Share of a hard-to-grasp object's grasps drawn as rim pinches (fingers closing across its
    thickness at a rim point, where the gripper is clear of the scenery: actions.sample_grasp);
    the rest, and every easy object's grasps, are uniform in the hemisphere above the surface
    (the paper's rule). 0: uniform only, where flat objects almost never give a success."""
    cell_budget: float = 10.0
    """Episodes a (category, scene) cell may use, as a multiple of its even share of the quotas
    (successes + failures per cell). A cell's label is given up, short, once the label rates
    seen there say it cannot be filled within that (random grasps of flat objects almost never
    succeed); the cells still filling that label then share what it left missing, so the totals
    hold while any cell can produce the label. The summary and the manifest name short cells."""
    max_batches: int = 0
    """Give up after this many batches (0 = 20 x the batches that would suffice with no rejection)."""
    progress: bool = True
    """Show a tqdm progress bar."""
    coordinator: str | None = None
    """Multi-host collection through jax.distributed: "host:port" of process 0 (then also
    --num-processes and --process-id), or "auto" to let JAX read a cluster's environment
    (SLURM, ...). Every process runs the same command; batches are sharded over all devices of
    all processes and process 0 writes the dataset. None: one process."""
    num_processes: int = 1
    """Processes of a multi-host run (with --coordinator host:port)."""
    process_id: int = 0
    """This process's rank, 0 .. num_processes - 1 (with --coordinator host:port)."""

    def validate(self) -> "CollectConfig":
        from mjx_preafford.objects import get_category
        from mjx_preafford.sim.scene import SCENES, SIGNATURES
        for s in self.scenes:
            if s not in SCENES:
                raise PreAffordError(f"unknown scene {s!r} in --scenes; known: {', '.join(SCENES)}")
        if not self.scenes:
            raise PreAffordError("--scenes is empty")
        for c in self.categories:
            get_category(c)
        check_unique(self, "scenes", "categories")
        if self.batch < 0:
            raise PreAffordError(f"--batch must be >= 0 (0 = automatic), got {self.batch}")
        if self.successes < 0 or self.failures < 0 or self.successes + self.failures == 0:
            raise PreAffordError(f"--successes ({self.successes}) and --failures ({self.failures}) must be >= 0, not both 0")
        check_flags(self, instances=1, first_instance=0, shapenet_limit=1, max_batches=0)
        check_seeds(self, "seed")
        if self.representation == "boxes" and self.signature not in (0, *SIGNATURES):
            raise PreAffordError(f"--signature must be 0 (automatic) or one of {SIGNATURES}, got {self.signature}")
        if self.num_processes < 1 or not 0 <= self.process_id < self.num_processes:
            raise PreAffordError(f"--process-id {self.process_id} must lie in 0 .. --num-processes - 1 "
                                 f"(--num-processes {self.num_processes})")
        if self.coordinator not in (None, "auto") and ":" not in self.coordinator:
            raise PreAffordError(f"--coordinator {self.coordinator!r}: expected host:port or auto")
        if self.coordinator is None and self.num_processes > 1:
            raise PreAffordError(f"--num-processes {self.num_processes} needs --coordinator host:port")
        if not 0.0 <= self.grasp_pinch <= 1.0:
            raise PreAffordError(f"--grasp-pinch must lie in [0, 1], got {self.grasp_pinch}")
        if not self.cell_budget > 0:
            raise PreAffordError(f"--cell-budget must be > 0, got {self.cell_budget}")
        if self.engine == "warp":  # before any long work: warp-lang is an optional dependency
            from mjx_preafford.sim.warp_engine import check_warp
            check_warp()
        if self.max_contacts < 0:
            raise PreAffordError(f"--max-contacts must be >= 0 (0 = no cap), got {self.max_contacts}")
        if self.shapenet_root is not None and not self.shapenet_root.is_dir():
            raise PreAffordError(f"--shapenet-root {self.shapenet_root} does not exist or is not a folder")
        from mjx_preafford.objects.loaders import check_mesh_options, parse_mesh_spec
        check_mesh_options(up_axis=self.up_axis or None, density=self.density or None, mass=self.mass or None)
        for spec in self.meshes:
            parse_mesh_spec(spec)
        if self.meshes and self.shapenet_root is not None:
            raise PreAffordError("--meshes and --shapenet-root are two object sources: give one")
        if self.cloud_points < 1 or self.camera_resolution < 8:
            raise PreAffordError(f"--cloud-points ({self.cloud_points}) and --camera-resolution "
                                 f"({self.camera_resolution}) are too small")
        return self

    def category_list(self) -> tuple[str, ...]:
        from mjx_preafford.objects import categories
        if self.categories:
            return self.categories
        return tuple(categories("train", "hard" if self.task == "pregrasp" else None))

    def dataset_key(self) -> dict:
        """What makes two runs the same dataset (compared on resume): everything but the output
        folder, the progress bar, the give-up limit and the process layout, plus the physics
        (`scene.physics_key`)."""
        d = dataclasses.asdict(self)
        # The engine is not part of it: like the devices, it may change between sessions (each
        # session records its own), and the engines' labels agree (tests/test_sim.py, tests/test_collect.py).
        for k in ("out", "progress", "max_batches", "coordinator", "num_processes", "process_id", "engine"):
            d.pop(k)
        d["categories"] = list(self.category_list())
        d["scenes"] = list(self.scenes)
        d["shapenet_root"] = str(self.shapenet_root) if self.shapenet_root else None
        # Mesh options at their defaults are left out, so datasets collected before they
        # existed keep their key (and resume).
        for k, v in (("meshes", ()), ("up_axis", ""), ("density", 0.0), ("mass", 0.0)):
            if d[k] == v:
                d.pop(k)
            elif k == "meshes":
                d[k] = list(self.meshes)
        from mjx_preafford.sim.scene import physics_key
        d["physics"] = physics_key()  # a dataset never mixes episodes of two physics settings
        d["quota_rule"] = QUOTA_RULE  # nor batches chosen under two balancing rules
        d["sampler_rule"] = SAMPLER_RULE  # nor actions sampled from two kinds of surface normals
        return d


PRESETS = {
    "default": CollectConfig(),
    # A few minutes on a 2-core CPU: two scenes, tiny counts, a small batch.
    # Hard-to-grasp cells rarely give successes at random, so the smoke run stops at its batch
    # limit with a shortfall table rather than filling every cell. One program for all objects:
    # for 6 batches of 16 the three signature groups' compiles cost more than they save (119 s
    # against 45 s from cold on a 2-core CPU, 2026-12-15).
    "smoke": CollectConfig(batch=16, successes=8, failures=24, scenes=("edge", "wall"), instances=2,
                           max_batches=6, split_signatures=False, out=pathlib.Path("runs/smoke")),
}
