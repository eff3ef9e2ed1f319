"""Objects from mesh files: any OBJ / STL / PLY / GLB file, and a user's ShapeNetCore.v2 folder.

A loaded mesh goes through the same record as a procedural one (`record.make_asset`): it is
put in its category's rest pose, scaled to its category's real size, decomposed into convex
hulls by coacd (cached), and gets the category's density.
"""

from __future__ import annotations

import hashlib
import pathlib

import numpy as np
import trimesh

from mjx_preafford.errors import ObjectError
from mjx_preafford.objects.categories import CATEGORIES, get_category
from mjx_preafford.objects.decompose import DecompositionParams, decompose
from mjx_preafford.objects.record import ObjectAsset, make_asset, validate_mesh

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
SHAPENET_MODEL = pathlib.Path("models") / "model_normalized.obj"


def _rotation(axis: str, angle: float) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(angle, {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis])


def rest_transform(vertices: np.ndarray, rest: str, up_axis: str) -> np.ndarray:
    """4x4 transform that puts a mesh in its rest pose on a z-up table.

    "flat": the smallest extent of its minimum-volume box becomes vertical (a phone on its back).
    "upright": the file's up axis ("y" for ShapeNet, "z" for most CAD files) becomes +z.
    "inverted": upright, then turned upside down.
    """
    if rest == "flat":
        to_origin, extents = trimesh.bounds.oriented_bounds(vertices)
        order = np.argsort(extents)[::-1]  # largest -> x, middle -> y, smallest -> z
        perm = np.eye(4)
        perm[:3, :3] = np.eye(3)[order]
        if np.linalg.det(perm[:3, :3]) < 0:
            perm[1, :3] *= -1.0
        return perm @ to_origin
    if up_axis not in ("x", "y", "z"):
        raise ObjectError(f"up_axis must be 'x', 'y' or 'z', got {up_axis!r}")
    up = {"x": _rotation("y", -np.pi / 2), "y": _rotation("x", np.pi / 2), "z": np.eye(4)}[up_axis]
    if rest == "upright":
        return up
    if rest == "inverted":
        return _rotation("x", np.pi) @ up
    raise ObjectError(f"unknown rest pose {rest!r}; expected 'flat', 'upright' or 'inverted'")


def read_mesh(path) -> trimesh.Trimesh:
    """One triangle mesh from a file (scenes and multi-part files are merged)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise ObjectError(f"mesh file not found: {path}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(f"unsupported mesh file type {path.suffix!r} ({path}); expected one of {', '.join(MESH_SUFFIXES)}")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise ObjectError(f"could not read mesh file {path}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise ObjectError(f"mesh file {path} holds no triangles")
    validate_mesh(loaded.vertices, loaded.faces, str(path))
    return loaded


def load_mesh_object(path, category: str, *, name: str | None = None, size: float | None = None,
                     up_axis: str = "z", seed: int = 0, params: DecompositionParams = DecompositionParams(),
                     cache_dir=None) -> ObjectAsset:
    """An object from a mesh file.

    size: the largest dimension after scaling (m); by default drawn (seeded by `seed` and the
      object's name, which for ShapeNet holds the model id: every ShapeNet file is called
      model_normalized.obj) from the category's real size range.
    up_axis: the file's up axis, used by "upright" and "inverted" categories.
    """
    cat = get_category(category)
    path = pathlib.Path(path)
    mesh = read_mesh(path)
    mesh.merge_vertices()
    v = np.asarray(mesh.vertices, dtype=np.float64)
    v = trimesh.transform_points(v, rest_transform(v, cat.rest, up_axis))
    extent = float(np.ptp(v, axis=0).max())
    name = name or f"{category}_{path.stem}"
    if size is None:
        digest = int(hashlib.sha256(f"{name}:{seed}".encode()).hexdigest()[:8], 16)
        size = float(np.random.default_rng(digest).uniform(*cat.extent_range))
    if not np.isfinite(size) or size <= 0:
        raise ObjectError(f"size must be a positive length in metres, got {size!r}")
    v = v * (size / extent)
    hulls, _ = decompose(v, mesh.faces, params, cache_dir, what=str(path))
    visual = trimesh.Trimesh(v, mesh.faces, process=False)
    return make_asset(name=name, category=category, split=cat.split, difficulty=cat.difficulty, visual=visual,
                      hulls=hulls, density=cat.density, source=str(path), max_hull_vertices=params.max_hull_vertices)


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


def load_shapenet(root, categories: list[str] | None = None, *, synset_map: dict[str, str] | None = None,
                  limit_per_category: int | None = None, params: DecompositionParams = DecompositionParams(),
                  cache_dir=None, skip_per_category: int = 0) -> list[ObjectAsset]:
    """ObjectAssets for the ShapeNetCore.v2 models under `root` (ShapeNet is y-up); which ones:
    `shapenet_models`."""
    return [load_mesh_object(path, category, name=f"{category}_{model_id}", up_axis="y", params=params,
                             cache_dir=cache_dir)
            for category, model_id, path in shapenet_models(root, categories, synset_map, limit_per_category,
                                                            skip_per_category)]
