"""Scene assembly: (scene, gripper, object) -> one MuJoCo model, built with mujoco.MjSpec.

The scene files in `scenes_xml/` hold the table, its feature and the gripper (included from
gripper.xml). `build_spec` adds the object as a free body named "object" with its collision
geometry in one of two representations:

  "boxes": one oriented box per convex part, padded to a fixed count k with tiny boxes inside
           the object. All objects with the same k share one MJX program: geometry, mass and
           inertia become per-episode data (`mjx_preafford.sim.batched`).
  "hulls": one convex mesh per part, the faithful representation; MJX unrolls one collision
           call per distinct mesh, so every object is its own program.

Both carry the same explicit mass, centre of mass and full inertia (from the object record), so
the representations differ only in contact geometry. `ModelIndex` resolves every id the
simulator needs once, on the host.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import pathlib
import re

import mujoco
import numpy as np

from mjx_preafford.core.errors import SceneError
from mjx_preafford.objects.record import ObjectAsset
from mjx_preafford.sim import primitives as prim
from mjx_preafford.sim.config import GraspConfig, OutcomeConfig, PushConfig
from mjx_preafford.sim.episodes import MAX_SPEED

SCENES = ("edge", "wall", "slope", "slot", "multi")
REPRESENTATIONS = ("boxes", "hulls")
# Box counts of the shared-program signatures: every procedural object has 1 to 8 parts.
SIGNATURES = (1, 4, 8)
# MJX contacts sent to the constraint solver (`max_contact_points`; MuJoCo C ignores it). MJX
# gives every candidate geom pair fixed slots (4 per box pair): an 8-box object in the slot
# scene has 248, i.e. ~1000 pyramidal constraint rows, nearly all inactive. The deepest 64 are
# kept; the most ever active, counted in MuJoCo C over 192 collector episodes of 7-8-box objects
# in all four scenes (at most 4 per geom pair, as MJX makes them), was 48, and 256 collector
# grasps of every cell ended in the same states at 64 as at 96 (bench/bench_solver.py). An
# episode whose kept slots all penetrate is invalid (a contact may have been dropped).
MAX_CONTACTS = 64

GRIPPER_JOINTS = ("gripper_x", "gripper_y", "gripper_z", "gripper_yaw", "gripper_pitch", "gripper_roll")
FINGER_JOINTS = ("finger_left", "finger_right")
GRIPPER_GEOMS = ("palm", "finger_left", "finger_right")
# Gripper pose in "home": TCP (x, y, z) m, Euler z-y-x rad, fingers open 35 mm each.
HOME_GRIPPER = (0.0, 0.0, 1.25, 0.0, 0.0, 0.0, 0.035, 0.035)

# Object contact: friction 0.5 against the scenery (plastic, ceramic, wood on laminate);
# MuJoCo takes the larger friction of a pair, so the pads' 1.2 rules pad contacts.
OBJECT_FRICTION = (0.5, 0.005, 0.0001)
OBJECT_CONTYPE, OBJECT_CONAFFINITY = 2, 1 | 4 | 8
# Stiffer than MuJoCo's default contact (time constant 0.02 s): a 190 g phone squeezed by the
# 25 N pads sinks 3.0 mm into them (both pads together) at 0.02 s, letting a 70 mm stroke close
# on a 73 mm phone; 0.008 s (2 steps of 4 ms: MuJoCo's and MJX's stability floor, below which
# both raise it anyway) cuts that to 1.3 mm (MuJoCo C, zero gravity; tests/test_scenes.py).
OBJECT_SOLREF = (0.008, 1.0)


def physics_key() -> dict:
    """What the simulated physics depends on besides a collection's config: the scene XMLs
    (timestep, solver, gains, geometry: a SHA-256 of their text without comments, runs of
    whitespace as one space and none beside a tag's brackets, so editing a comment or the
    layout keeps the key), the object contact constants, the primitives' configs and their
    finger targets, and the speed above which an episode is invalid. Stored in every dataset's
    config and compared on resume."""
    digest = hashlib.sha256()
    for path in sorted(scenes_dir().glob("*.xml")):
        digest.update(path.name.encode() + b"\0" + _xml_content(path.read_text()).encode())
    return {"scenes_xml_sha256": digest.hexdigest(), "object_friction": list(OBJECT_FRICTION),
            "object_solref": list(OBJECT_SOLREF), "push": dataclasses.asdict(PushConfig()),
            "grasp": dataclasses.asdict(GraspConfig()), "outcome": dataclasses.asdict(OutcomeConfig()),
            "fingers": {"open": prim.FINGER_OPEN, "closed": prim.FINGER_CLOSED, "squeeze": prim.FINGER_SQUEEZE,
                        "squeeze_by": prim.SQUEEZE_BY}, "max_speed": MAX_SPEED}


def _xml_content(text: str) -> str:
    """MJCF text less what MuJoCo ignores: comments (regex: MuJoCo's parser accepts the "--"
    inside comments that strict XML parsers reject) and layout whitespace."""
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    text = re.sub(r"\s+", " ", text)
    text = re.sub(r"\s*(/?>)\s*", r"\1", text)
    return re.sub(r"\s*<\s*", "<", text).strip()


def scenes_dir() -> pathlib.Path:
    """The folder of scene XMLs: $MJX_PREAFFORD_SCENES, else scenes_xml/ beside the package."""
    env = os.environ.get("MJX_PREAFFORD_SCENES")
    path = pathlib.Path(env) if env else pathlib.Path(__file__).resolve().parents[2] / "scenes_xml"
    if not (path / "gripper.xml").exists():
        raise SceneError(f"scene folder {path} has no gripper.xml; set MJX_PREAFFORD_SCENES to the scenes_xml folder")
    return path


def scene_path(scene: str) -> pathlib.Path:
    if scene not in SCENES:
        raise SceneError(f"unknown scene {scene!r}; known: {', '.join(SCENES)}")
    return scenes_dir() / f"{scene}.xml"


ENV_CONTYPE = 1  # the scenery's collision bit (common.xml)
# The gripper-scenery contact sensors (build_spec(contact_sensors=True)): fields "found" and
# "dist" (a bit mask of mjtConDataField), of the one deepest contact (reduce "mindist" = 1).
_TOUCH_FIELDS = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (1 << int(mujoco.mjtConDataField.mjCONDATA_DIST))
_TOUCH_MINDIST = 1
# Where padding geoms are parked: below the floor, far from anything that moves.
PARKED_Z = -5.0


def _env_boxes(spec: mujoco.MjSpec) -> int:
    return sum(1 for g in spec.worldbody.geoms if g.contype == ENV_CONTYPE)


def env_geom_count(scene: str) -> int:
    """Number of static scenery boxes (contype 1 world geoms) in the scene's XML."""
    return _env_boxes(mujoco.MjSpec.from_file(str(scene_path(scene))))


def signature_for(num_parts: int) -> int:
    """The smallest box signature that holds `num_parts` boxes."""
    for k in SIGNATURES:
        if num_parts <= k:
            return k
    raise SceneError(f"an object with {num_parts} parts exceeds the largest signature {SIGNATURES[-1]}")


def _quat_from_yaw(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def build_spec(scene: str, obj: ObjectAsset, representation: str = "boxes", *, k: int | None = None,
               object_pos=(0.0, 0.0), object_yaw: float = 0.0, visual: bool = False,
               env_slots: int | None = None, max_contacts: int | None = MAX_CONTACTS,
               contact_sensors: bool = False) -> mujoco.MjSpec:
    """The MjSpec of `scene` with the gripper and `obj` resting on the table at object_pos (x, y).

    k: box count for "boxes" (default: the smallest signature that fits the object).
    visual: also add the object's visual mesh as a non-colliding geom (for the viewer; MJX does
      not need it and would process its hull).
    env_slots: pad the scenery to this many boxes with tiny boxes parked below the floor, so
      that scenes with fewer boxes share one model structure, hence one MJX program (the
      scenery's geometry becomes data, like the objects'). A parked box has its contact slots
      (paid every step) but never touches anything.
    max_contacts: MJX's contact cap (None or 0: every slot goes to the solver); see MAX_CONTACTS.
    contact_sensors: add, per scenery box (in model order, parked boxes included), a contact
      sensor between the gripper's subtree and that box reporting (found, deepest dist): how the
      MuJoCo C engine sees gripper-scenery contacts (`unsafe`), which its state trajectories
      do not hold. Sensors change no dynamics; MJX models are built without them.
    """
    if representation not in REPRESENTATIONS:
        raise SceneError(f"unknown collision representation {representation!r}; expected one of {REPRESENTATIONS}")
    spec = mujoco.MjSpec.from_file(str(scene_path(scene)))
    table_top = _table_top(spec)
    if env_slots is not None:
        n_env = _env_boxes(spec)
        if env_slots < n_env:
            raise SceneError(f"env_slots {env_slots} is less than scene {scene!r}'s {n_env} scenery boxes")
        for j in range(env_slots - n_env):
            spec.worldbody.add_geom(name=f"parked{j}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01],
                                    pos=[0.0, 0.1 * j, PARKED_Z], contype=ENV_CONTYPE, conaffinity=0,
                                    material="feature_mat")
    for key in list(spec.keys):
        spec.delete(key)
    if contact_sensors:
        for g in spec.worldbody.geoms:
            if g.contype == ENV_CONTYPE:
                if not g.name:
                    raise SceneError(f"scene {scene!r} has an unnamed scenery geom: contact sensors need names")
                spec.add_sensor(name=f"gripper_touch_{g.name}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                                objtype=mujoco.mjtObj.mjOBJ_XBODY, objname="gripper",
                                reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=g.name, intprm=[_TOUCH_FIELDS, _TOUCH_MINDIST, 1])
    if max_contacts:
        spec.add_numeric(name="max_contact_points", data=[float(max_contacts)])
    pos = np.array([object_pos[0], object_pos[1], table_top + obj.rest_height(representation)])
    body = spec.worldbody.add_body(name="object", pos=pos, quat=_quat_from_yaw(object_yaw))
    body.add_freejoint(name="object_free")
    body.explicitinertial = True
    body.mass = obj.mass
    body.ipos = obj.com
    i = obj.inertia
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    common = dict(contype=OBJECT_CONTYPE, conaffinity=OBJECT_CONAFFINITY, friction=OBJECT_FRICTION,
                  condim=3, density=0.0, material="object_mat", solref=OBJECT_SOLREF)
    if representation == "boxes":
        k = signature_for(obj.num_parts) if k is None else k
        for j, b in enumerate(obj.padded_boxes(k)):
            body.add_geom(name=f"object_part{j}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=b[:3], quat=b[3:7],
                          size=b[7:10], **common)
    else:
        for j, hull in enumerate(obj.hulls):
            spec.add_mesh(name=f"object_hull{j}", uservert=hull.reshape(-1).tolist())
            body.add_geom(name=f"object_part{j}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"object_hull{j}", **common)
    if visual:
        spec.add_mesh(name="object_visual", uservert=obj.visual_vertices.reshape(-1).tolist(),
                      userface=obj.visual_faces.reshape(-1).tolist())
        body.add_geom(name="object_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object_visual",
                      contype=0, conaffinity=0, group=2, density=0.0, material="object_mat")
    qpos = np.concatenate([HOME_GRIPPER, pos, _quat_from_yaw(object_yaw)])
    spec.add_key(name="home", qpos=qpos.tolist(), ctrl=list(HOME_GRIPPER))
    return spec


def build_model(scene: str, obj: ObjectAsset, representation: str = "boxes", **kwargs) -> mujoco.MjModel:
    """Compiled MjModel of (scene, gripper, obj); see `build_spec`."""
    spec = build_spec(scene, obj, representation, **kwargs)
    try:
        return spec.compile()
    except ValueError as exc:
        raise SceneError(f"scene {scene!r} with object {obj.name!r} ({representation}) did not compile: {exc}") from exc


def _table_top(spec: mujoco.MjSpec) -> float:
    table = spec.geom("table")
    if table is None:
        raise SceneError("scene has no geom named 'table'")
    return float(table.pos[2] + table.size[2])


@dataclasses.dataclass(frozen=True)
class ModelIndex:
    """Ids and addresses of an assembled model, resolved once on the host (plain ints/arrays).

    gripper_qpos / gripper_dof: (6,) addresses of the TCP slides and Euler hinges;
    finger_qpos / finger_dof: (2,); object_qpos: start of the object's 7 free-joint coordinates (pos, quat);
    object_dof: start of its 6 velocities; object_body; object_geoms: (k,) geom ids;
    gripper_geoms: palm, left and right finger geom ids; feature_geoms: wall and slope geom ids
    present in this scene (contacts with them are "unsafe", the paper's p_s); env_geoms: all
    static scenery except the floor; table_top: z of the table surface (m); table_x, table_y:
    (min, max) of the table's extent (m).
    """

    scene: str
    gripper_qpos: np.ndarray
    gripper_dof: np.ndarray
    finger_qpos: np.ndarray
    finger_dof: np.ndarray
    gripper_act: np.ndarray
    finger_act: np.ndarray
    object_body: int
    object_qpos: int
    object_dof: int
    object_geoms: np.ndarray
    gripper_geoms: np.ndarray
    feature_geoms: np.ndarray
    env_geoms: np.ndarray
    floor_geom: int
    table_top: float
    table_x: tuple[float, float]
    table_y: tuple[float, float]

    @classmethod
    def from_model(cls, m: mujoco.MjModel, scene: str) -> "ModelIndex":
        def jid(name):
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise SceneError(f"model has no joint named {name!r}")
            return i

        def gid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)

        def aid(name):
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if i < 0:
                raise SceneError(f"model has no actuator named {name!r}")
            return i

        obj_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
        if obj_body < 0:
            raise SceneError("model has no body named 'object'")
        free = jid("object_free")
        object_geoms = np.flatnonzero((m.geom_bodyid == obj_body) & (m.geom_contype != 0))
        env_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom)
                     if m.geom_bodyid[g] == 0 and m.geom_contype[g] == 1]
        table_ids = [gid(n) for n in ("table", "table_far") if gid(n) >= 0]
        lo = np.min([m.geom_pos[g] - m.geom_size[g] for g in table_ids], axis=0)
        hi = np.max([m.geom_pos[g] + m.geom_size[g] for g in table_ids], axis=0)
        t = gid("table")
        return cls(
            scene=scene,
            gripper_qpos=np.array([m.jnt_qposadr[jid(n)] for n in GRIPPER_JOINTS]),
            gripper_dof=np.array([m.jnt_dofadr[jid(n)] for n in GRIPPER_JOINTS]),
            finger_qpos=np.array([m.jnt_qposadr[jid(n)] for n in FINGER_JOINTS]),
            finger_dof=np.array([m.jnt_dofadr[jid(n)] for n in FINGER_JOINTS]),
            gripper_act=np.array([aid(n) for n in GRIPPER_JOINTS]),
            finger_act=np.array([aid(n) for n in FINGER_JOINTS]),
            object_body=obj_body,
            object_qpos=int(m.jnt_qposadr[free]),
            object_dof=int(m.jnt_dofadr[free]),
            object_geoms=object_geoms,
            gripper_geoms=np.array([gid(n) for n in GRIPPER_GEOMS]),
            feature_geoms=np.array([gid(n) for n in ("wall", "slope") if gid(n) >= 0], dtype=np.int64),
            env_geoms=np.array([gid(n) for n in env_names]),
            floor_geom=gid("floor"),
            table_top=float(m.geom_pos[t][2] + m.geom_size[t][2]),
            table_x=(float(lo[0]), float(hi[0])),
            table_y=(float(lo[1]), float(hi[1])),
        )


@dataclasses.dataclass(frozen=True)
class SceneFeatures:
    """Where a scene's features are, read from its compiled model (host floats, metres).

    edge_x: the table border on +x. wall: (face x, y min, y max, top z) or None;
      wall_thickness: its extent behind the face along -x (m; 0 without a wall).
    slope: (start y, ridge y, ridge z, angle rad, x min, x max) or None.
    slot: (far y, near y, bottom z) or None: the trench spans far < y < near.
    boxes: the static scenery boxes (table parts, wall, slope), each (10,): centre (3,),
      quaternion wxyz (4,), half extents (3,), world frame; what samplers keep a gripper clear of.
    """

    scene: str
    table_top: float
    table_x: tuple[float, float]
    table_y: tuple[float, float]
    edge_x: float
    wall: tuple[float, float, float, float] | None
    slope: tuple[float, float, float, float, float, float] | None
    slot: tuple[float, float, float] | None
    boxes: tuple[tuple[float, ...], ...] = ()
    wall_thickness: float = 0.0

    @classmethod
    def from_model(cls, m: mujoco.MjModel, scene: str) -> "SceneFeatures":
        idx = ModelIndex.from_model(m, scene)
        wall = slope = slot = None
        wall_thickness = 0.0
        names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g): g for g in range(m.ngeom)}
        if "wall" in names:
            g = names["wall"]
            p, s = m.geom_pos[g], m.geom_size[g]
            wall = (float(p[0] + s[0]), float(p[1] - s[1]), float(p[1] + s[1]), float(p[2] + s[2]))
            wall_thickness = float(2.0 * s[0])
        if "slope" in names:
            g = names["slope"]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, m.geom_quat[g])
            rot = rot.reshape(3, 3)
            p, s = m.geom_pos[g], m.geom_size[g]
            start = p + rot @ np.array([0.0, -s[1], s[2]])
            ridge = p + rot @ np.array([0.0, s[1], s[2]])
            angle = float(np.arctan2(ridge[2] - start[2], ridge[1] - start[1]))
            slope = (float(start[1]), float(ridge[1]), float(ridge[2]), angle, float(p[0] - s[0]), float(p[0] + s[0]))
        if "slot_bottom" in names:
            g = names["slot_bottom"]
            p, s = m.geom_pos[g], m.geom_size[g]
            slot = (float(p[1] - s[1]), float(p[1] + s[1]), float(p[2] + s[2]))
        boxes = tuple(tuple(float(v) for v in (*m.geom_pos[g], *m.geom_quat[g], *m.geom_size[g]))
                      for g in idx.env_geoms
                      if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX and m.geom_pos[g][2] > PARKED_Z + 1.0)
        return cls(scene=scene, table_top=idx.table_top, table_x=idx.table_x, table_y=idx.table_y,
                   edge_x=idx.table_x[1], wall=wall, slope=slope, slot=slot, boxes=boxes,
                   wall_thickness=wall_thickness)

    @property
    def features(self) -> tuple[str, ...]:
        """The features that episodes of this scene use: the scene's own one, or all four in
        "multi". (Every table has an edge, but the wall scene is about the wall.)"""
        if self.scene == "multi":
            return ("edge", "wall", "slope", "slot")
        return (self.scene,)
