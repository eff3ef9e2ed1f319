"""The object record shared by procedural generators and mesh loaders.

Whatever its origin (a procedural generator, a ShapeNet model, any OBJ/STL/PLY/GLB file), an
object becomes an `ObjectAsset` through `make_asset`, and everything downstream (scene
assembly, the camera, the datasets) reads only this record.

Object frame: x and y centred on the bounding box, z = 0 at the lowest point, so placing the
frame at a table-top point rests the object on the table. Units: metres, kilograms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

from mjx_preafford.core.errors import ObjectError

# Half-extent floor for fitted boxes (m): a hull that is planar to rounding (a decal-thin part)
# still gets a box MuJoCo accepts and that collides like a 1 mm sheet.
MIN_BOX_HALF = 5e-4
# Half-extent of the padding boxes that fill a K-box signature (m). They sit at the centroid
# of the largest part, inside the object, so they never touch anything first.
PAD_BOX_HALF = 1e-3


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectAsset:
    """One object instance.

    Attributes:
      name: unique instance id, e.g. "phone_003" or "shapenet_04401088_<model id>".
      category, split ("train" | "test"), difficulty ("hard" | "easy"): from the category table.
      visual_vertices: (V, 3) float64, m, object frame; visual_faces: (F, 3) int64.
      hulls: convex collision parts, each (Vi, 3) float64 hull vertices (Vi <= the vertex cap).
      boxes: (K, 10) float64 oriented boxes: centre xyz (m), quaternion wxyz, half extents (m).
        The shared-program representation uses these. Procedural objects: one bounding box per
        hull; loaded meshes: boxes fitted to the hulls' union (`boxfit.fit_boxes`), whose count
        may differ from the hulls'.
      mass: kg; com: (3,) m, object frame; inertia: (3, 3) kg m^2 about the centre of mass.
      density: kg/m^3 used for mass and inertia.
      source: where it came from ("procedural:<category>:<seed>" or a file path).
    """

    name: str
    category: str
    split: str
    difficulty: str
    visual_vertices: np.ndarray
    visual_faces: np.ndarray
    hulls: tuple[np.ndarray, ...]
    boxes: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    density: float
    source: str

    @property
    def num_parts(self) -> int:
        """Collision parts of the larger representation (hulls or boxes): what a box signature
        must hold."""
        return max(len(self.hulls), len(self.boxes))

    @property
    def extents(self) -> np.ndarray:
        """Axis-aligned size (3,) of the visual mesh in the object frame (m)."""
        return self.visual_vertices.max(axis=0) - self.visual_vertices.min(axis=0)

    def box_corners(self) -> np.ndarray:
        """Corners of every collision box in the object frame. -> (K, 8, 3) m."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        out = []
        for b in self.boxes:
            rot = trimesh.transformations.quaternion_matrix(b[3:7])[:3, :3]
            out.append(b[:3] + (signs * b[7:10]) @ rot.T)
        return np.stack(out)

    def rest_height(self, representation: str) -> float:
        """Height (m) of the object frame above a surface it rests on, per collision representation.

        Hulls never reach below z = 0; a box fitted to a slanted part (a bowl's wall) can, and the
        object must then start that much higher or it would begin in penetration.
        """
        if representation == "hulls":
            return 0.0
        # Rounded to a micrometre so that float noise does not make equal objects differ.
        return round(float(max(0.0, -self.box_corners()[..., 2].min())), 6)

    def visual_mesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.visual_vertices, self.visual_faces, process=False)

    def fingerprint(self) -> dict:
        """What a dataset's object table keeps of this object's geometry and physics (JSON):
        visual mesh and part counts, its size (m), area (m^2), collision box volume (m^3) and
        mass (kg). A generator that changed, or a ShapeNet model replaced under the same name,
        changes it; `table_mismatches` compares two."""
        return {"vertices": len(self.visual_vertices), "faces": len(self.visual_faces), "parts": self.num_parts,
                "extents": [float(x) for x in self.extents], "area": float(self.visual_mesh().area),
                "box_volume": float(8.0 * np.prod(self.boxes[:, 7:10], axis=1).sum()), "mass": float(self.mass)}

    def table_entry(self) -> dict:
        """This object's row of a dataset's object table (manifest meta "objects")."""
        return {"name": self.name, "category": self.category, "source": self.source,
                "fingerprint": self.fingerprint()}

    def padded_boxes(self, k: int) -> np.ndarray:
        """The boxes padded to exactly k rows with tiny boxes inside the object. -> (k, 10)."""
        n = len(self.boxes)
        if k < n:
            raise ObjectError(f"object {self.name!r} has {n} collision boxes, more than the signature size k={k}")
        if k == n:
            return self.boxes.copy()
        largest = int(np.argmax([np.prod(b[7:10]) for b in self.boxes]))
        # One box per hull: the hull's vertex mean (as ever); fitted boxes: the box's centre.
        centre = self.hulls[largest].mean(axis=0) if len(self.hulls) == n else self.boxes[largest, :3]
        pad = np.concatenate([centre, [1.0, 0.0, 0.0, 0.0], [PAD_BOX_HALF] * 3])
        return np.concatenate([self.boxes, np.tile(pad, (k - n, 1))], axis=0)


# The fingerprint fields that the clouds depend on (what training and the relay re-render);
# the others are physics (collision parts, mass), which only a resumed collection re-runs.
VISUAL_FINGERPRINT = ("vertices", "faces", "extents", "area")


def table_mismatches(table: list[dict], current: list[dict], fields: tuple[str, ...] | None = None,
                     most: int = 3) -> list[str]:
    """How the object table of the objects rebuilt now (`current`, `table_entry` rows) differs
    from a dataset's `table`: names in order, and the fingerprint `fields` (None: all) where the
    dataset's table has them (tables written before 2026-12-18 hold names only). Counts must be
    equal; sizes, area, volume and mass agree to 1e-6 relative (float noise of the same code
    across machines stays far below). -> up to `most` lines."""
    names, now = [row.get("name") for row in table], [row["name"] for row in current]
    if names != now:
        return [f"objects {now[:5]} ... are not {names[:5]} ..."]
    out = []
    for row, cur in zip(table, current):
        old, new = row.get("fingerprint"), cur["fingerprint"]
        if old is None:
            continue
        bad = [k for k in (fields or new) if k not in old or not np.allclose(old[k], new[k], rtol=1e-6, atol=1e-12)]
        if bad:
            out.append(f"{cur['name']}: " + ", ".join(f"{k} {old.get(k)} then, {new[k]} now" for k in bad))
    return out[:most]


def validate_mesh(vertices, faces, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Checks a triangle mesh and returns it as (float64 (V, 3), int64 (F, 3)).

    Raises ObjectError naming `what` for an empty mesh, non-finite vertices, bad shapes or
    face indices out of range.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.size == 0 or f.size == 0:
        raise ObjectError(f"{what}: the mesh is empty ({len(v)} vertices, {len(f)} faces)")
    if v.ndim != 2 or v.shape[1] != 3:
        raise ObjectError(f"{what}: vertices must have shape (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ObjectError(f"{what}: faces must be triangles of shape (F, 3), got {f.shape}")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ObjectError(f"{what}: {int(bad.sum())} vertices are not finite (first: vertex {i} = {v[i].tolist()})")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise ObjectError(f"{what}: face index {int(f.max() if f.max() >= len(v) else f.min())} out of range for {len(v)} vertices")
    if np.ptp(v, axis=0).max() <= 0.0:
        raise ObjectError(f"{what}: all vertices coincide")
    return v, f


def fit_box(points: np.ndarray) -> np.ndarray:
    """Minimum-volume oriented box around a convex part. -> (10,) centre, quat wxyz, half extents."""
    pts = np.asarray(points, dtype=np.float64)
    to_origin, extents = trimesh.bounds.oriented_bounds(pts)
    from_origin = np.linalg.inv(to_origin)
    rot = from_origin[:3, :3]
    if np.linalg.det(rot) < 0:  # keep a proper rotation
        rot = rot.copy()
        rot[:, 2] *= -1.0
    quat = trimesh.transformations.quaternion_from_matrix(np.block([[rot, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
    half = np.maximum(np.asarray(extents) / 2.0, MIN_BOX_HALF)
    return np.concatenate([from_origin[:3, 3], quat, half])


def mass_properties(visual: trimesh.Trimesh, hulls: list[np.ndarray], density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), centre of mass (3,) and inertia about it (3, 3).

    From the visual mesh when it is closed (the true shape: a bowl's thin wall, not its hulls);
    otherwise from the union of the convex hulls (ShapeNet meshes are rarely watertight).
    """
    if visual.is_watertight and visual.volume > 0:
        body = visual.copy()
    else:
        body = trimesh.util.concatenate([trimesh.convex.convex_hull(h) for h in hulls])
    body.density = density
    mass = float(body.mass)
    if not np.isfinite(mass) or mass <= 0:
        raise ObjectError(f"mass properties failed: volume {body.volume} m^3")
    inertia = np.asarray(body.moment_inertia, dtype=np.float64)
    # Symmetrise and keep it positive definite (rounding on near-flat bodies).
    inertia = 0.5 * (inertia + inertia.T)
    w, v = np.linalg.eigh(inertia)
    w = np.maximum(w, 1e-9)
    return mass, np.asarray(body.center_mass, dtype=np.float64), (v * w) @ v.T


def make_asset(*, name: str, category: str, split: str, difficulty: str, visual: trimesh.Trimesh,
               hulls: list[np.ndarray], density: float, source: str, max_hull_vertices: int = 32,
               mass: float | None = None, box_fit=None) -> ObjectAsset:
    """Normalises the frame, checks every piece, fits boxes, computes mass: -> ObjectAsset.

    mass: kg; given, it overrides `density` (the density becomes mass / volume).
    box_fit: None: one minimum-volume bounding box per hull; else a function of the hulls in
      the normalised frame (list of (Vi, 3)) that returns the boxes (K, 10).
    """
    v, f = validate_mesh(visual.vertices, visual.faces, f"{name} (visual mesh)")
    if not hulls:
        raise ObjectError(f"{name}: no convex collision parts")
    offset = np.array([(v[:, 0].min() + v[:, 0].max()) / 2, (v[:, 1].min() + v[:, 1].max()) / 2, v[:, 2].min()])
    v = v - offset
    clean = []
    for i, h in enumerate(hulls):
        h = np.asarray(h, dtype=np.float64)
        if h.ndim != 2 or h.shape[1] != 3 or len(h) < 4 or not np.isfinite(h).all():
            raise ObjectError(f"{name}: collision part {i} is not a finite (V>=4, 3) point set (shape {h.shape})")
        hull = trimesh.convex.convex_hull(h - offset)
        pts = np.asarray(hull.vertices)
        if len(pts) > max_hull_vertices:
            raise ObjectError(f"{name}: collision part {i} has {len(pts)} hull vertices, over the cap {max_hull_vertices}")
        clean.append(pts)
    visual_mesh = trimesh.Trimesh(v, f, process=False)
    if mass is not None:
        if not (np.isfinite(mass) and mass > 0):
            raise ObjectError(f"{name}: mass must be a positive number of kilograms, got {mass!r}")
        unit_mass = mass_properties(visual_mesh, clean, 1.0)[0]  # = the volume (m^3)
        density = float(mass) / unit_mass
    if not (np.isfinite(density) and density > 0):
        raise ObjectError(f"{name}: density must be a positive number of kg/m^3, got {density!r}")
    mass, com, inertia = mass_properties(visual_mesh, clean, density)
    boxes = np.stack([fit_box(h) for h in clean]) if box_fit is None else np.asarray(box_fit(clean), np.float64)
    return ObjectAsset(name=name, category=category, split=split, difficulty=difficulty, visual_vertices=v,
                       visual_faces=f, hulls=tuple(clean), boxes=boxes, mass=mass, com=com, inertia=inertia,
                       density=float(density), source=source)
