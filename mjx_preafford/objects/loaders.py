"""Objects from mesh files: any OBJ / STL / PLY / GLB file, and a user's ShapeNetCore.v2 folder.

A loaded mesh goes through the same record as a procedural one (`record.make_asset`): it is
put in its category's rest pose (the file's up axis kept up), scaled to its category's real
size, decomposed into convex hulls by coacd (cached), given boxes fitted to those hulls
(`boxfit.fit_boxes`, volume error bounded), and the user's mass or density, else its
category's density. Each mesh prints one line: its hulls, coacd's time, its boxes' volume
error, its mass (docs/user-meshes.md).
"""

from __future__ import annotations

import dataclasses
import hashlib
import pathlib
import sys
import time

import numpy as np
import trimesh

from mjx_preafford.core.errors import ObjectError
from mjx_preafford.objects import boxfit
from mjx_preafford.objects.categories import CATEGORIES, get_category
from mjx_preafford.objects.decompose import DecompositionParams, decompose
from mjx_preafford.objects.record import ObjectAsset, make_asset, validate_mesh

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
SHAPENET_MODEL = pathlib.Path("models") / "model_normalized.obj"
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
# |cos| between the flat pose's thin axis and the file's up axis above which the file decides
# which face is up (within 60 deg of it); below, the file modelled the object on its side.
UP_AGREEMENT = 0.5


def up_vector(up_axis: str) -> np.ndarray:
    """The unit vector (3,) of an up axis "x", "y", "z", "-x", "-y", "-z" ("+y" also accepted)."""
    axis = str(up_axis).strip().lower().lstrip("+")
    if axis not in UP_AXES:
        raise ObjectError(f"up axis must be one of {', '.join(UP_AXES)}, got {up_axis!r}")
    v = np.zeros(3)
    v["xyz".index(axis[-1])] = -1.0 if axis.startswith("-") else 1.0
    return v


def _up_rotation(up: np.ndarray) -> np.ndarray:
    """4x4 proper rotation taking the unit axis `up` to +z (about x or y: a file's x / y keep
    their meaning as far as they can)."""
    r = trimesh.transformations.rotation_matrix
    table = {(1, 0, 0): r(-np.pi / 2, [0, 1, 0]), (-1, 0, 0): r(np.pi / 2, [0, 1, 0]),
             (0, 1, 0): r(np.pi / 2, [1, 0, 0]), (0, -1, 0): r(-np.pi / 2, [1, 0, 0]),
             (0, 0, 1): np.eye(4), (0, 0, -1): r(np.pi, [1, 0, 0])}
    return table[tuple(int(x) for x in np.round(up))]


def _centroid(vertices: np.ndarray, faces: np.ndarray | None) -> np.ndarray:
    """Centre of mass (3,) of the closed mesh, else its area-weighted surface centroid."""
    if faces is not None:
        m = trimesh.Trimesh(vertices, faces, process=False)
        if m.is_watertight and m.volume > 0:
            return np.asarray(m.center_mass)
        if m.area > 0:
            return np.asarray(m.triangles_center.T @ m.area_faces / m.area)
    return np.asarray(vertices).mean(axis=0)


def rest_transform(vertices: np.ndarray, rest: str, up_axis: str, faces: np.ndarray | None = None) -> np.ndarray:
    """4x4 transform that puts a mesh in its rest pose on a z-up table.

    up_axis: the file's up axis ("y" for ShapeNet, "z" for most CAD files; "-y" etc. for a
      file modelled upside down).
    "upright": the up axis becomes +z. "inverted": upright, then turned upside down.
    "flat": the smallest extent of its minimum-volume box becomes vertical (a phone on its
      back), largest along x. Face up is the file's: where the thin axis lies within 60 deg of
      the up axis, the side the up axis points to stays up (a tray stays open side up);
      otherwise (the file stands the object on its side) the heavier side goes down (its
      centre of mass, or the surface centroid of an open mesh, in the lower half).
    """
    up = _up_rotation(up_vector(up_axis))
    if rest == "upright":
        return up
    if rest == "inverted":
        return trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]) @ up
    if rest != "flat":
        raise ObjectError(f"unknown rest pose {rest!r}; expected 'flat', 'upright' or 'inverted'")
    v = trimesh.transform_points(np.asarray(vertices, np.float64), up)
    to_origin, extents = trimesh.bounds.oriented_bounds(v)
    order = np.argsort(extents)[::-1]  # largest -> x, middle -> y, smallest -> z
    perm = np.eye(4)
    perm[:3, :3] = np.eye(3)[order]
    if np.linalg.det(perm[:3, :3]) < 0:
        perm[1, :3] *= -1.0
    out = perm @ to_origin
    thin = out[2, :3]  # the up-frame direction that becomes +z
    flip = thin[2] < 0 if abs(thin[2]) >= UP_AGREEMENT else         trimesh.transform_points(_centroid(v, faces)[None], out)[0, 2] > 0  # box centred on 0: > 0 is the upper half
    if flip:  # a half turn about x: z and y change sign, the long axis stays on x
        out = np.diag([1.0, -1.0, -1.0, 1.0]) @ out
    return out @ up


def read_mesh(path, log=None) -> trimesh.Trimesh:
    """One triangle mesh from a file (scenes and multi-part files are merged).

    Materials and textures are read where trimesh can (Pillow decodes the images); a file whose
    material cannot be read (a missing .mtl or image, an unknown format) is read again for its
    geometry only, with a one-line note to `log` (default: stderr)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise ObjectError(f"mesh file not found: {path}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(f"unsupported mesh file type {path.suffix!r} ({path}); expected one of {', '.join(MESH_SUFFIXES)}")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        try:
            loaded = trimesh.load(path, force="mesh", process=False, skip_materials=True)
        except Exception:
            raise ObjectError(f"could not read mesh file {path}: {exc}") from exc
        (log or _stderr)(f"note: {path}: its material could not be read ({type(exc).__name__}: {exc}); "
                         f"loaded its geometry only")
    if not isinstance(loaded, trimesh.Trimesh):
        raise ObjectError(f"mesh file {path} holds no triangles")
    validate_mesh(loaded.vertices, loaded.faces, str(path))
    return loaded


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def check_mesh_options(*, up_axis: str | None = None, density: float | None = None, mass: float | None = None) -> None:
    """ObjectError for a bad up axis, a density or mass that is not a positive number, or both."""
    if up_axis is not None:
        up_vector(up_axis)
    for flag, value, unit in (("density", density, "kg/m^3"), ("mass", mass, "kg")):
        if value is not None and not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise ObjectError(f"--{flag} must be a positive number of {unit}, got {value!r}")
    if density is not None and mass is not None:
        raise ObjectError(f"give --density ({density}) or --mass ({mass}), not both")


def parse_mesh_spec(spec: str) -> tuple[str, pathlib.Path]:
    """"CATEGORY:PATH" -> (category, path), checked (known category, existing file of a known type)."""
    category, sep, path = str(spec).partition(":")
    if not sep or not path:
        raise ObjectError(f"--meshes entry {spec!r}: expected CATEGORY:PATH, e.g. plate:tray.obj")
    get_category(category)
    path = pathlib.Path(path).expanduser()
    if not path.is_file():
        raise ObjectError(f"--meshes entry {spec!r}: mesh file not found: {path}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(f"--meshes entry {spec!r}: unsupported type {path.suffix!r}; expected one of "
                          f"{', '.join(MESH_SUFFIXES)}")
    return category, path


@dataclasses.dataclass(frozen=True)
class LoadInfo:
    """What loading one mesh did: coacd's hulls and time (s, 0 from the cache), the boxes' fit."""

    name: str
    hulls: int
    coacd_seconds: float
    cached: bool
    fit: boxfit.BoxFit
    mass: float

    def line(self) -> str:
        coacd = "cached" if self.cached else f"coacd {self.coacd_seconds:.1f} s"
        n = len(self.fit.boxes)
        why = "the most a signature holds" if n >= boxfit.MAX_BOXES else "no further box helped"
        met = "" if self.fit.met else (f"; over the {100 * boxfit.BOUND:.0f} % bound at {n} boxes ({why}): "
                                       f"--representation hulls collides as it looks")
        return f"{self.name}: {self.hulls} hulls ({coacd}); {self.fit.summary()}; {1000 * self.mass:.0f} g{met}"


def load_mesh_object(path, category: str, *, name: str | None = None, size: float | None = None,
                     up_axis: str = "z", seed: int = 0, params: DecompositionParams = DecompositionParams(),
                     cache_dir=None, density: float | None = None, mass: float | None = None,
                     log=None, info: list | None = None) -> ObjectAsset:
    """An object from a mesh file.

    size: the largest dimension after scaling (m); by default drawn (seeded by `seed` and the
      object's name, which for ShapeNet holds the model id: every ShapeNet file is called
      model_normalized.obj) from the category's real size range.
    up_axis: the file's up axis ("x", "y", "z", "-x", "-y", "-z"), kept up by every rest rule.
    density (kg/m^3) or mass (kg): the object's; neither: the category's density.
    log: where the mesh's one line goes (default stderr); info: a list that gets its LoadInfo.
    """
    check_mesh_options(up_axis=up_axis, density=density, mass=mass)
    cat = get_category(category)
    path = pathlib.Path(path)
    log = log or _stderr
    mesh = read_mesh(path, log)
    mesh.merge_vertices()
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces)
    v = trimesh.transform_points(v, rest_transform(v, cat.rest, up_axis, f))
    extent = float(np.ptp(v, axis=0).max())
    name = name or f"{category}_{path.stem}"
    if size is None:
        digest = int(hashlib.sha256(f"{name}:{seed}".encode()).hexdigest()[:8], 16)
        size = float(np.random.default_rng(digest).uniform(*cat.extent_range))
    if not np.isfinite(size) or size <= 0:
        raise ObjectError(f"size must be a positive length in metres, got {size!r}")
    v = v * (size / extent)
    t = time.perf_counter()
    hulls, cached = decompose(v, f, params, cache_dir, what=str(path))
    seconds = 0.0 if cached else time.perf_counter() - t
    fits = []

    def fit(clean):  # the hulls in the object frame
        fits.append(boxfit.fit_boxes(clean, max_boxes=max(boxfit.MAX_BOXES, len(clean))))
        return fits[-1].boxes

    visual = trimesh.Trimesh(v, f, process=False)
    asset = make_asset(name=name, category=category, split=cat.split, difficulty=cat.difficulty, visual=visual,
                       hulls=hulls, density=density or cat.density, mass=mass, source=str(path),
                       max_hull_vertices=params.max_hull_vertices, box_fit=fit)
    record = LoadInfo(name, len(hulls), seconds, cached, fits[0], asset.mass)
    log(record.line())
    if info is not None:
        info.append(record)
    return asset


def load_meshes(items: list[tuple[str, pathlib.Path, str]], *, up_axis: str = "z", density: float | None = None,
                mass: float | None = None, params: DecompositionParams = DecompositionParams(), cache_dir=None,
                progress: bool = True, info: list | None = None) -> list[ObjectAsset]:
    """ObjectAssets of (category, path, name) items, with a progress bar over the meshes (coacd
    can take minutes on a large mesh) and one line per mesh (`load_mesh_object`)."""
    from tqdm import tqdm

    check_mesh_options(up_axis=up_axis, density=density, mass=mass)
    bar = tqdm(items, desc="meshes", unit="mesh", disable=not progress or len(items) < 2, file=sys.stderr)
    out = []
    for category, path, name in bar:
        bar.set_postfix_str(name)
        out.append(load_mesh_object(path, category, name=name, up_axis=up_axis, density=density, mass=mass,
                                    params=params, cache_dir=cache_dir, log=bar.write if progress else _stderr,
                                    info=info))
    return out


def default_synset_map() -> dict[str, str]:
    """ShapeNetCore.v2 synset id -> category, from the category table."""
    return {s: c.name for c in CATEGORIES.values() for s in c.synsets}


def shapenet_models(root, categories: list[str] | None = None, synset_map: dict[str, str] | None = None,
                    limit_per_category: int | None = None,
                    skip_per_category: int = 0) -> list[tuple[str, str, pathlib.Path]]:
    """(category, model id, path) of every model under `root` that maps to a wanted category:
    per category, in model-id order, the first `skip_per_category` are passed over and at most
    `limit_per_category` follow.

    Expects `<root>/<synset>/<model_id>/models/model_normalized.obj`. A root that does not
    exist, or holds no model of a mapped synset in that layout, is an ObjectError that says
    what it expected and what it found.
    """
    root = pathlib.Path(root)
    if not root.is_dir():
        raise ObjectError(f"ShapeNet root {root} does not exist or is not a folder")
    synset_map = synset_map or default_synset_map()
    for c in categories or []:
        get_category(c)
    found = []
    counts: dict[str, int] = {}
    seen: dict[str, int] = {}
    for synset in sorted(p.name for p in root.iterdir() if p.is_dir()):
        category = synset_map.get(synset)
        if category is None or (categories and category not in categories):
            continue
        for model_dir in sorted(p for p in (root / synset).iterdir() if p.is_dir()):
            mesh_path = model_dir / SHAPENET_MODEL
            if not mesh_path.exists():
                continue
            seen[category] = seen.get(category, 0) + 1
            if seen[category] <= skip_per_category:
                continue
            if limit_per_category is not None and counts.get(category, 0) >= limit_per_category:
                break
            counts[category] = counts.get(category, 0) + 1
            found.append((category, model_dir.name, mesh_path))
    if not found and seen:
        raise ObjectError(f"ShapeNet root {root} has {dict(sorted(seen.items()))} models of the wanted categories, "
                          f"none past the first {skip_per_category} of each (skipped)")
    if not found:
        present = sorted(p.name for p in root.iterdir())[:10]
        wanted = sorted(s for s, c in synset_map.items() if not categories or c in categories)
        raise ObjectError(
            f"ShapeNet root {root} has no models in the layout <root>/<synset>/<model_id>/{SHAPENET_MODEL.as_posix()} "
            f"for synsets {wanted}; it contains {present or 'nothing'}")
    return found


def load_user_meshes(specs, *, up_axis: str = "z", **kwargs) -> list[ObjectAsset]:
    """ObjectAssets of "CATEGORY:PATH" entries (collect's --meshes), named CATEGORY_<file stem>
    (a repeated name gets _2, _3, ...); the rest as `load_meshes`."""
    items, seen = [], {}
    for spec in specs:
        category, path = parse_mesh_spec(spec)
        name = f"{category}_{path.stem}"
        seen[name] = seen.get(name, 0) + 1
        items.append((category, path, name if seen[name] == 1 else f"{name}_{seen[name]}"))
    return load_meshes(items, up_axis=up_axis, **kwargs)


def load_shapenet(root, categories: list[str] | None = None, *, synset_map: dict[str, str] | None = None,
                  limit_per_category: int | None = None, params: DecompositionParams = DecompositionParams(),
                  cache_dir=None, skip_per_category: int = 0, up_axis: str = "y", density: float | None = None,
                  mass: float | None = None, progress: bool = True, info: list | None = None) -> list[ObjectAsset]:
    """ObjectAssets for the ShapeNetCore.v2 models under `root` (ShapeNet is y-up); which ones:
    `shapenet_models`; the rest as `load_meshes`."""
    items = [(category, path, f"{category}_{model_id}")
             for category, model_id, path in shapenet_models(root, categories, synset_map, limit_per_category,
                                                             skip_per_category)]
    return load_meshes(items, up_axis=up_axis, density=density, mass=mass, params=params, cache_dir=cache_dir,
                       progress=progress, info=info)
