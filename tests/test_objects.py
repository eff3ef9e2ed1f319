"""Procedural categories, mesh / ShapeNet loaders, decomposition cache, input errors."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from mjx_preafford.core.errors import ObjectError
from mjx_preafford.objects import (CATEGORIES, DecompositionParams, categories, decompose, get_category,
                                   load_mesh_object, load_shapenet, make_object)
from mjx_preafford.objects.record import fit_box

FAST = DecompositionParams(resolution=500, preprocess_resolution=20, max_hulls=4)


def test_split_is_by_category_with_the_paper_counts():
    assert len(CATEGORIES) == 18
    assert len(categories("train", "hard")) == 5 and len(categories("train", "easy")) == 5
    assert len(categories("test", "hard")) == 4 and len(categories("test", "easy")) == 4
    assert not set(categories("train")) & set(categories("test"))


@pytest.mark.parametrize("category", list(CATEGORIES))
def test_each_category_yields_10_distinct_valid_seeded_instances(category):
    objs = [make_object(category, s) for s in range(10)]
    sizes = {tuple(np.round(o.extents, 6)) for o in objs}
    assert len(sizes) == 10, "instances must differ"
    again = make_object(category, 7)
    np.testing.assert_array_equal(again.visual_vertices, objs[7].visual_vertices)
    np.testing.assert_array_equal(again.boxes, objs[7].boxes)
    for o in objs:
        assert o.category == category and o.split == CATEGORIES[category].split
        assert 1 <= o.num_parts <= 8
        assert all(len(h) <= 32 for h in o.hulls)
        assert np.isfinite(o.visual_vertices).all() and o.visual_mesh().is_watertight
        assert o.visual_vertices[:, 2].min() == pytest.approx(0.0, abs=1e-12)  # rests at z = 0
        assert 0.02 < o.mass < 5.0, f"{o.name}: {o.mass} kg is not a real {category}"
        assert np.all(np.linalg.eigvalsh(o.inertia) > 0)
        lo, hi = CATEGORIES[category].extent_range
        assert lo * 0.6 <= o.extents.max() <= hi * 1.3
        # Every hull lies inside its fitted box (the box representation never shrinks a part).
        for h, b in zip(o.hulls, o.boxes):
            rot = trimesh.transformations.quaternion_matrix(b[3:7])[:3, :3]
            local = (h - b[:3]) @ rot
            assert np.all(np.abs(local) <= b[7:10] + 1e-7)


def test_hard_flat_objects_are_too_wide_and_too_thin_for_the_gripper():
    for category in ("phone", "laptop", "keyboard", "book", "tray", "plate", "frisbee", "paddle_board"):
        for seed in range(5):
            e = np.sort(make_object(category, seed).extents)
            assert e[1] > 0.070, f"{category}_{seed} fits the 70 mm stroke across its width"
            assert e[0] < 0.05


def _occupancy(parts, n: int = 24) -> np.ndarray:
    """Which cells of an n^3 grid over the parts' bounding box, stretched to the unit cube (each
    axis on its own), lie inside some convex part (half-space test on its hull's faces).
    -> (n, n, n) bool. Stretching each axis makes a resized twin (a phone made larger) coincide."""
    pts = np.concatenate(parts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    g = (np.arange(n) + 0.5) / n
    grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    inside = np.zeros(len(grid), bool)
    for p in parts:
        hull = trimesh.convex.convex_hull((p - lo) / (hi - lo))
        offset = np.einsum("fk,fk->f", hull.face_normals, hull.triangles[:, 0])
        inside |= (grid @ hull.face_normals.T <= offset + 1e-9).all(axis=1)
    return inside.reshape(n, n, n)


def _twin_iou(a: np.ndarray, b: np.ndarray) -> float:
    """The largest intersection over union of two stretched occupancies over the 16 ways of
    mirroring each axis and swapping x and y: 1 for a resized, flipped or turned twin."""
    best = 0.0
    for swap in (False, True):
        c = b.transpose(1, 0, 2) if swap else b
        for flips in range(8):
            d = c[tuple(slice(None, None, -1 if flips >> i & 1 else 1) for i in range(3))]
            best = max(best, float((a & d).sum() / (a | d).sum()))
    return best


def test_unseen_hard_shapes_are_not_resized_twins_of_training_shapes():
    """Stretched to a unit cube (each axis on its own), mirrored or turned, no unseen hard object
    overlaps any training object by more than 0.8 of their union (tray, paddle board, frisbee
    and plate: 0.50, 0.66, 0.71, 0.78 at most, the last three against the rectangular slabs; a
    disc in its bounding box fills pi/4 = 0.785 of it, and the plate collides as a round slab).
    The statistic finds twins: a book against a phone, and a bowl turned upside down (the
    former inverted_bowl) against the training bowls, overlap by more than 0.9."""
    train = {c: [_occupancy(make_object(c, s).hulls) for s in range(3)] for c in categories("train")}
    for category in categories("test", "hard"):
        for seed in (0, 5):
            occ = _occupancy(make_object(category, seed).hulls)
            worst = max((_twin_iou(occ, t), c) for c, ts in train.items() for t in ts)
            assert worst[0] < 0.8, f"{category}_{seed} is a twin of {worst[1]} (IoU {worst[0]:.2f})"
    assert max(_twin_iou(_occupancy(make_object("book", 4).hulls), t) for t in train["phone"]) > 0.9
    flipped = _occupancy([h * [1.0, -1.0, -1.0] for h in make_object("bowl", 7).hulls])
    assert max(_twin_iou(flipped, t) for t in train["bowl"]) > 0.9


def test_unseen_hard_shapes_have_what_makes_them_distinct():
    """What each generator adds, measured on its collision parts: the tray's rim stands above
    its base (the top surface at the centre is 6-16 mm below the rim's); the paddle board's
    outline is curved and non-convex (a handle 35-45 mm wide beyond an ellipse: at the handle
    the board is narrower than 0.3 of its width); the frisbee is an inverted dish whose
    top is highest at the centre and whose depth is 0.09-0.15 of its diameter (a bowl's 0.28-0.63)."""
    for seed in range(5):
        tray = make_object("tray", seed)
        top = lambda x, y: max(h[:, 2].max() for h in tray.hulls  # noqa: E731
                               if h[:, 0].min() <= x <= h[:, 0].max() and h[:, 1].min() <= y <= h[:, 1].max())
        ex = tray.extents
        assert 0.006 <= top(ex[0] / 2 - 0.002, 0.0) - top(0.0, 0.0) <= 0.016
        board = make_object("paddle_board", seed)
        pts = np.concatenate(board.hulls)
        near_end = pts[pts[:, 0] > pts[:, 0].max() - 0.02]
        assert 0.035 <= np.ptp(near_end[:, 1]) <= 0.045 < 0.3 * np.ptp(pts[:, 1])
        disc = make_object("frisbee", seed)
        pts = np.concatenate(disc.hulls)
        r = np.hypot(pts[:, 0], pts[:, 1])
        assert pts[np.argmax(pts[:, 2]), :2] == pytest.approx([0.0, 0.0], abs=1e-6)
        assert 0.09 <= np.ptp(pts[:, 2]) / (2 * r.max()) <= 0.15


def test_fit_box_of_a_rotated_box_recovers_it():
    half = np.array([0.05, 0.02, 0.01])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    rot = trimesh.transformations.euler_matrix(0.3, -0.2, 0.5)[:3, :3]
    box = fit_box(corners @ rot.T + [0.1, 0.2, 0.3])
    np.testing.assert_allclose(box[:3], [0.1, 0.2, 0.3], atol=1e-9)
    np.testing.assert_allclose(np.sort(box[7:]), np.sort(half), atol=1e-9)


def test_decomposition_is_cached(tmp_path):
    mesh = trimesh.creation.annulus(0.05, 0.06, 0.04)
    hulls, hit = decompose(mesh.vertices, mesh.faces, FAST, tmp_path)
    assert not hit and 1 <= len(hulls) <= FAST.max_hulls
    assert all(len(h) <= FAST.max_hull_vertices for h in hulls)
    again, hit = decompose(mesh.vertices, mesh.faces, FAST, tmp_path)
    assert hit
    for a, b in zip(hulls, again):
        np.testing.assert_array_equal(a, b)
    # Another parameter is another key.
    _, hit = decompose(mesh.vertices, mesh.faces, DecompositionParams(resolution=400, preprocess_resolution=20,
                                                                      max_hulls=4), tmp_path)
    assert not hit
    # The hulls cover the ring: its outer radius is reached, nothing sticks far out.
    pts = np.concatenate(hulls)
    r = np.linalg.norm(pts[:, :2], axis=1)
    assert 0.055 < r.max() < 0.066


def _write_shapenet(root, synset, model_id, mesh: trimesh.Trimesh):
    folder = root / synset / model_id / "models"
    folder.mkdir(parents=True)
    mesh.export(folder / "model_normalized.obj")


def test_shapenet_round_trip(tmp_path, tmp_cache):
    root = tmp_path / "ShapeNetCore.v2"
    # ShapeNet is y-up and normalised to a unit diagonal. A phone standing upright (long axis
    # along y) and a mug (a cylinder along y) with an unmapped synset beside them.
    phone = trimesh.creation.box([0.45, 0.9, 0.05])
    mug = trimesh.creation.cylinder(radius=0.35, height=0.7, sections=24)
    mug.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z-up -> y-up
    _write_shapenet(root, "04401088", "phone_a", phone)
    _write_shapenet(root, "03797390", "mug_a", mug)
    _write_shapenet(root, "99999999", "other", phone)
    objs = {o.category: o for o in load_shapenet(root, params=FAST, cache_dir=tmp_cache)}
    assert set(objs) == {"phone", "mug"}
    p = objs["phone"]
    lo, hi = get_category("phone").extent_range
    assert lo <= p.extents.max() <= hi + 1e-9
    ext = np.sort(p.extents)
    assert p.extents[2] == pytest.approx(ext[0])  # lies flat: thinnest dimension vertical
    assert ext[0] / ext[2] == pytest.approx(0.05 / 0.9, rel=1e-3)  # proportions kept
    m = objs["mug"]
    assert m.extents[2] == pytest.approx(m.extents.max() * 0.7 / 0.7, rel=1e-3)  # upright: 0.7 tall, 0.7 wide
    assert m.split == "train" and p.difficulty == "hard"
    assert 0.02 < p.mass < 1.0
    # Same code path downstream as procedural objects.
    from mjx_preafford.sim.scene import build_model
    build_model("edge", p, "hulls")
    build_model("edge", m, "boxes")
    assert len(load_shapenet(root, ["mug"], params=FAST, cache_dir=tmp_cache)) == 1


def test_shapenet_models_of_one_category_draw_their_own_sizes(tmp_path, tmp_cache):
    # Every ShapeNet file is models/model_normalized.obj: the size must be drawn per model id.
    root = tmp_path / "ShapeNetCore.v2"
    mesh = trimesh.creation.box([0.45, 0.9, 0.05])
    ids = [f"m{i}" for i in range(4)]
    for model_id in ids:
        _write_shapenet(root, "04401088", model_id, mesh)
    sizes = [o.extents.max() for o in load_shapenet(root, ["phone"], params=FAST, cache_dir=tmp_cache)]
    lo, hi = get_category("phone").extent_range
    assert all(lo <= s <= hi + 1e-9 for s in sizes)
    assert len(set(np.round(sizes, 9))) == len(ids)
    again = [o.extents.max() for o in load_shapenet(root, ["phone"], params=FAST, cache_dir=tmp_cache)]
    assert again == sizes  # the same folder loads the same objects
    # Evaluation skips the models a collection took: --first-instance 1 with 2 models each.
    later = load_shapenet(root, ["phone"], params=FAST, cache_dir=tmp_cache, limit_per_category=2, skip_per_category=1)
    assert [o.name for o in later] == ["phone_m1", "phone_m2"]
    with pytest.raises(ObjectError, match=r"has \{'phone': 4\} models .* none past the first 4"):
        load_shapenet(root, ["phone"], params=FAST, cache_dir=tmp_cache, skip_per_category=4)


def _box_normals(points, centre, half):
    """Hand-computed outward normals of an axis-aligned box at points of its faces."""
    rel = (points - centre) / half
    axis = np.argmax(np.abs(rel), axis=1)
    out = np.zeros_like(points)
    out[np.arange(len(points)), axis] = np.sign(rel[np.arange(len(points)), axis])
    return out


def test_open_meshes_get_outward_action_normals_from_their_hulls(tmp_path, tmp_cache):
    """ShapeNet models are rarely closed. A 16 x 8 x 1 cm phone without its top face and with its
    faces wound at random: its surface samples have zero normals for the camera (two-sided);
    the world's samples for the action samplers are the box's outward normals, oriented by the
    object's collision hulls (before, they were zero too: 70 % of pushes had no length and every
    grasp one fixed approach)."""
    from mjx_preafford.perception.banks import sample_surface
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import build_world
    box = trimesh.creation.box([0.16, 0.08, 0.01])
    faces = box.faces[box.face_normals[:, 2] < 0.5].copy()
    flip = np.random.default_rng(0).random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, ::-1]
    half = np.array([0.08, 0.04, 0.005])
    pts, nrm = sample_surface(box.vertices, faces, 300, seed=0)
    assert not nrm.any()  # the camera's surface: no side is the outside
    pts, nrm = sample_surface(box.vertices, faces, 300, seed=0, hulls=(box.vertices,))
    np.testing.assert_allclose(nrm, _box_normals(pts, np.zeros(3), half), atol=1e-6)
    path = tmp_path / "open_phone.obj"
    trimesh.Trimesh(box.vertices, faces, process=False).export(path)
    obj = load_mesh_object(path, "phone", size=0.16, params=FAST, cache_dir=tmp_cache)
    assert not trimesh.Trimesh(obj.visual_vertices, obj.visual_faces).is_watertight
    cfg = CollectConfig(task="pregrasp", categories=("phone",), scenes=("edge",), instances=1)
    world = build_world("edge", [obj], cfg, ("phone",))
    p, n = np.asarray(world.surface_points[0]), np.asarray(world.surface_normals[0])
    lo, hi = obj.visual_vertices.min(0), obj.visual_vertices.max(0)
    np.testing.assert_allclose(n, _box_normals(p, (lo + hi) / 2, (hi - lo) / 2), atol=1e-5)
    top, bottom = (p[:, 2] > hi[2] - 1e-4).sum(), (p[:, 2] < lo[2] + 1e-4).sum()
    assert min(top, bottom) == 0 < max(top, bottom)  # the loader may turn it over: one face is missing


def test_load_any_mesh_file(tmp_path, tmp_cache):
    path = tmp_path / "plate.stl"
    trimesh.creation.cylinder(radius=0.12, height=0.02, sections=32).export(path)
    obj = load_mesh_object(path, "plate", size=0.24, params=FAST, cache_dir=tmp_cache)
    assert obj.extents.max() == pytest.approx(0.24)
    assert obj.extents[2] == pytest.approx(0.02, rel=1e-2)  # up to the 32-gon turning in the plane
    assert obj.source == str(path)


@pytest.mark.parametrize("content, message", [
    (None, "mesh file not found"),
    ("", "empty|no triangles|could not read"),
])
def test_missing_and_empty_files_are_clear_errors(tmp_path, content, message):
    path = tmp_path / "thing.obj"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ObjectError, match=message):
        load_mesh_object(path, "phone")


def test_empty_and_non_finite_meshes_are_clear_errors(tmp_cache):
    with pytest.raises(ObjectError, match="empty"):
        decompose(np.zeros((0, 3)), np.zeros((0, 3), dtype=int), cache_dir=tmp_cache)
    v = trimesh.creation.box().vertices.copy()
    v[5, 1] = np.nan
    with pytest.raises(ObjectError, match=r"not finite \(first: vertex 5"):
        decompose(v, trimesh.creation.box().faces, cache_dir=tmp_cache, what="bad.obj")


def test_a_decomposition_without_any_solid_hull_is_a_clear_error(tmp_path, monkeypatch):
    """coacd can return only degenerate pieces (< 4 vertices): an ObjectError naming the mesh,
    not numpy's "need at least one array to concatenate"; nothing is cached."""
    import coacd

    monkeypatch.setattr(coacd, "run_coacd", lambda *a, **k: [(np.eye(3), np.array([[0, 1, 2]]))])
    box = trimesh.creation.box()
    with pytest.raises(ObjectError, match="decomposition of sliver.obj gave no hull of 4 or more vertices"):
        decompose(box.vertices, box.faces, FAST, tmp_path, what="sliver.obj")
    assert not list(tmp_path.glob("*.npz"))


def test_unknown_category_is_a_clear_error(tmp_path):
    with pytest.raises(ObjectError, match="unknown object category 'spoon'; known: phone"):
        make_object("spoon", 0)
    path = tmp_path / "a.stl"
    trimesh.creation.box().export(path)
    with pytest.raises(ObjectError, match="unknown object category 'spoon'"):
        load_mesh_object(path, "spoon")


def test_shapenet_root_without_the_layout_is_a_clear_error(tmp_path):
    with pytest.raises(ObjectError, match="does not exist"):
        load_shapenet(tmp_path / "nowhere")
    (tmp_path / "04401088" / "abc").mkdir(parents=True)
    (tmp_path / "04401088" / "abc" / "model.obj").write_text("v 0 0 0\n")
    with pytest.raises(ObjectError, match=r"no models in the layout <root>/<synset>/<model_id>/models/model_normalized.obj"):
        load_shapenet(tmp_path)
