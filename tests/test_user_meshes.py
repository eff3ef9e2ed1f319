"""A user's own meshes: up axis, mass, materials, fitted boxes; the staging helpers (CPU)."""

from __future__ import annotations

import jax
import numpy as np
import pytest
import trimesh

from mjx_preafford.core.errors import ObjectError, PreAffordError
from mjx_preafford.objects import DecompositionParams, boxfit, load_mesh_object, make_object
from mjx_preafford.objects.loaders import read_mesh

FAST = DecompositionParams(threshold=0.2, resolution=400, preprocess_resolution=20, mcts_iterations=20,
                           mcts_max_depth=2, mcts_nodes=8)


def _tray_z_up(length=0.30, width=0.20, height=0.06, wall=0.005) -> trimesh.Trimesh:
    """An open tray, opening up (+z): a floor and four walls (overlapping boxes)."""
    parts = [trimesh.creation.box([length, width, wall], trimesh.transformations.translation_matrix([0, 0, wall / 2]))]
    for sx in (-1, 1):
        parts.append(trimesh.creation.box([wall, width, height], trimesh.transformations.translation_matrix(
            [sx * (length - wall) / 2, 0, height / 2])))
    for sy in (-1, 1):
        parts.append(trimesh.creation.box([length, wall, height], trimesh.transformations.translation_matrix(
            [0, sy * (width - wall) / 2, height / 2])))
    return trimesh.util.concatenate(parts)


def _write_y_up(mesh: trimesh.Trimesh, path) -> None:
    """Saves a z-up mesh as a y-up file (ShapeNet's convention): file y = world z, file z = -world y."""
    m = mesh.copy()
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    m.export(path)


@pytest.fixture
def tray_file(tmp_path):
    path = tmp_path / "tray.obj"
    _write_y_up(_tray_z_up(), path)
    return path


def _com_height_share(obj) -> float:
    """Centre of mass height over the object's height: a tray open side up has its floor (and
    mass) low."""
    return float(obj.com[2] / obj.extents[2])


def test_a_flat_mesh_with_its_up_axis_on_y_loads_face_up(tray_file, tmp_path):
    lines = []
    up = load_mesh_object(tray_file, "plate", up_axis="y", size=0.30, params=FAST, cache_dir=tmp_path, log=lines.append)
    assert np.allclose(up.extents, [0.30, 0.20, 0.06], atol=1e-3)
    # The floor is 5 mm of 60 mm; with four walls the centre of mass sits at ~0.3 of the height.
    assert _com_height_share(up) < 0.4
    # The same file read as if it were modelled upside down (-y up) lies upside down: the flag is honoured.
    down = load_mesh_object(tray_file, "plate", up_axis="-y", size=0.30, params=FAST, cache_dir=tmp_path,
                            log=lines.append)
    assert _com_height_share(down) > 0.6
    # Every rest rule: upright keeps the opening up too.
    upright = load_mesh_object(tray_file, "bowl", up_axis="y", size=0.30, params=FAST, cache_dir=tmp_path,
                               log=lines.append)
    assert _com_height_share(upright) < 0.4
    assert len(lines) == 3 and all("hulls" in ln and "volume error" in ln for ln in lines)


def test_a_flat_mesh_modelled_on_its_side_rests_on_its_heavy_face(tmp_path):
    """The tray's file stands it on a short side (its thin axis across the up axis): the file
    cannot say which face is up, so the floor (the heavier side) goes down."""
    m = _tray_z_up()
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    path = tmp_path / "side.stl"
    m.export(path)
    obj = load_mesh_object(path, "plate", up_axis="z", size=0.30, params=FAST, cache_dir=tmp_path, log=lambda s: None)
    assert _com_height_share(obj) < 0.4


def test_mass_and_density_are_the_users(tray_file, tmp_path):
    quiet = dict(up_axis="y", size=0.30, params=FAST, cache_dir=tmp_path, log=lambda s: None)
    default = load_mesh_object(tray_file, "plate", **quiet)
    heavy = load_mesh_object(tray_file, "plate", mass=0.2, **quiet)
    assert heavy.mass == pytest.approx(0.2, rel=1e-9)
    # Same shape, so the same centre of mass and the inertia scaled by the mass ratio.
    assert np.allclose(heavy.com, default.com)
    assert np.allclose(heavy.inertia, default.inertia * 0.2 / default.mass, rtol=1e-6)
    assert heavy.density == pytest.approx(default.density * 0.2 / default.mass)
    light = load_mesh_object(tray_file, "plate", density=100.0, **quiet)
    assert light.mass == pytest.approx(default.mass * 100.0 / default.density)
    for bad, message in [(dict(mass=-1.0), "--mass must be a positive"), (dict(density=0.0), "--density must be"),
                         (dict(mass=0.1, density=10.0), "not both")]:
        with pytest.raises(ObjectError, match=message):
            load_mesh_object(tray_file, "plate", **(quiet | bad))
    with pytest.raises(ObjectError, match="up axis must be one of"):
        load_mesh_object(tray_file, "plate", **(quiet | dict(up_axis="w")))


def test_collect_flags_give_the_mass_and_up_axis(tray_file, tmp_path, monkeypatch):
    """--meshes plate:tray.obj --up-axis y --mass 0.2, parsed as the CLI parses them."""
    import tyro

    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import load_objects

    monkeypatch.setenv("MJX_PREAFFORD_CACHE", str(tmp_path / "cache"))
    cfg = tyro.cli(CollectConfig, args=["--meshes", f"plate:{tray_file}", "--up-axis", "y", "--mass", "0.2",
                                        "--no-progress"]).validate()
    (obj,) = load_objects(cfg, cfg.category_list())
    assert obj.name == "plate_tray" and obj.mass == pytest.approx(0.2)
    assert _com_height_share(obj) < 0.4
    key = cfg.dataset_key()
    assert key["mass"] == 0.2 and key["meshes"] == [f"plate:{tray_file}"]
    # Defaults stay out of the key: datasets collected before these flags keep theirs.
    assert not {"meshes", "up_axis", "density", "mass"} & set(CollectConfig().dataset_key())
    for args, message in [(["--mass", "-2"], "--mass must be a positive"),
                          (["--up-axis", "q"], "up axis must be one of"),
                          (["--meshes", "spoon:x.obj"], "unknown object category 'spoon'"),
                          (["--meshes", f"plate:{tmp_path / 'none.obj'}"], "mesh file not found")]:
        with pytest.raises(PreAffordError, match=message):
            tyro.cli(CollectConfig, args=args).validate()


def _textured_obj(folder, texture=True):
    """A tetrahedron with a material: .obj + .mtl (+ a 4x4 PNG texture)."""
    from PIL import Image

    (folder / "tet.mtl").write_text("newmtl skin\nKd 0.8 0.2 0.2\n" + ("map_Kd tex.png\n" if texture else ""))
    if texture:
        Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(folder / "tex.png")
    (folder / "tet.obj").write_text(
        "mtllib tet.mtl\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
        "usemtl skin\nf 1/1 3/3 2/2\nf 1/1 2/2 4/4\nf 1/1 4/4 3/3\nf 2/2 3/3 4/4\n")
    return folder / "tet.obj"


def test_an_obj_with_a_material_and_texture_loads(tmp_path):
    lines = []
    mesh = read_mesh(_textured_obj(tmp_path), lines.append)
    assert len(mesh.faces) == 4 and not lines  # read whole, material included, no note
    assert isinstance(mesh.visual, trimesh.visual.TextureVisuals) and mesh.visual.material.image is not None
    obj = load_mesh_object(tmp_path / "tet.obj", "box", size=0.1, params=FAST, cache_dir=tmp_path, log=lines.append)
    assert obj.mass > 0 and len(lines) == 1


def test_a_material_that_cannot_be_read_loads_the_geometry_with_a_note(tmp_path, monkeypatch):
    """Where reading the material fails (as it did without Pillow), the geometry still loads."""
    path = _textured_obj(tmp_path)
    real = trimesh.load

    def no_materials(*args, **kwargs):
        if not kwargs.get("skip_materials"):
            raise ModuleNotFoundError("No module named 'PIL'")
        return real(*args, **kwargs)

    monkeypatch.setattr(trimesh, "load", no_materials)
    lines = []
    mesh = read_mesh(path, lines.append)
    assert len(mesh.faces) == 4
    assert len(lines) == 1 and "geometry only" in lines[0] and "PIL" in lines[0]


def _independent_error(boxes: np.ndarray, inside, lo, hi, n=200_000, seed=7) -> float:
    """vol(boxes xor solid) / vol(solid) by plain uniform Monte Carlo (not the fit's sampler)."""
    pts = np.random.default_rng(seed).uniform(lo, hi, (n, 3))
    ref = inside(pts)
    cover = np.zeros(n, bool)
    for b in boxes:
        rot = trimesh.transformations.quaternion_matrix(b[3:7])[:3, :3]
        cover |= (np.abs((pts - b[:3]) @ rot) <= b[7:10]).all(axis=1)
    return float((cover ^ ref).sum() / ref.sum())


def test_boxes_fit_of_a_sphere_measures_its_error_and_beats_bounding_boxes():
    """The fit's reported error agrees with an independent Monte Carlo against the true sphere;
    it is far below one bounding box's (6/pi = 1.91x the volume: ~90 %). The 15 % target is
    not reached on a sphere (~18 % measured), and the fit says so through `met`."""
    r = 0.04
    sphere = trimesh.creation.icosphere(3, r)
    fit = boxfit.fit_boxes([np.asarray(trimesh.convex.convex_hull(sphere).vertices)])
    assert len(fit.boxes) <= boxfit.MAX_BOXES and fit.met == (fit.error <= boxfit.BOUND)
    assert fit.bounding_error > 0.8
    err = _independent_error(fit.boxes, lambda p: np.linalg.norm(p, axis=1) <= r, -1.5 * r, 1.5 * r)
    assert abs(err - fit.error) < 0.02, (err, fit.error)
    assert err < 0.22 and 0.85 < fit.volume_ratio < 1.15


def test_boxes_fit_of_a_torus_measures_its_error_and_reports_the_miss(tmp_path):
    """A torus from coacd: the fit's error agrees with an independent estimate against the true
    torus (plus the hulls' own error), is well below the bounding boxes', and where it misses
    the bound (8 boxes cannot follow a ring's round section) the load line says so."""
    big, small = 0.05, 0.015
    torus = trimesh.creation.torus(big, small, major_sections=48, minor_sections=24)
    from mjx_preafford.objects.decompose import decompose

    hulls, _ = decompose(torus.vertices, torus.faces, FAST, tmp_path)
    fit = boxfit.fit_boxes(hulls)

    def inside(p):  # the true torus, not its hulls
        return (np.hypot(p[:, 0], p[:, 1]) - big) ** 2 + p[:, 2] ** 2 <= small ** 2

    err = _independent_error(fit.boxes, inside, -1.3 * (big + small), 1.3 * (big + small))
    assert len(fit.boxes) <= boxfit.MAX_BOXES
    assert abs(err - fit.error) < 0.06, (err, fit.error)
    assert fit.error < 0.5 * fit.bounding_error
    from mjx_preafford.objects.loaders import LoadInfo

    line = LoadInfo("torus", len(hulls), 1.0, False, fit, 0.1).line()
    assert ("--representation hulls" in line) == (not fit.met)


def test_loaded_meshes_collide_as_they_look_procedural_objects_keep_their_boxes(tray_file, tmp_path):
    """A loaded mesh gets fitted boxes (its error printed); procedural objects keep one bounding
    box per part, as every dataset so far was collected with."""
    lines = []
    load_mesh_object(tray_file, "plate", up_axis="y", size=0.30, params=FAST, cache_dir=tmp_path, log=lines.append)
    assert "volume error" in lines[0]
    can = make_object("can", 0)
    assert len(can.boxes) == len(can.hulls) == 1


# --------------------------------------------------------------------------- staging helpers


@pytest.fixture(scope="module")
def phone():
    return make_object("phone", 0)


def test_rest_pose_rests_where_asked(phone):
    from mjx_preafford.sim import staging

    f = staging.scene_features("edge", phone)
    pose = staging.rest_pose(phone, f, (0.0, 0.05), yaw=0.7)
    # On the table top, the 0.5 mm clearance above it, turned 0.7 rad about z.
    assert float(pose.pos[2]) == pytest.approx(f.table_top + 5e-4, abs=1e-5)
    w, z = float(pose.quat[0]), float(pose.quat[3])
    assert 2 * np.arctan2(z, w) == pytest.approx(0.7, abs=1e-5)
    s = staging.settle(phone, "edge", pose)
    assert s.moved < 2e-3 and s.turned < 0.02 and s.speed < 1e-2, s
    with pytest.raises(PreAffordError, match="xy must be"):
        staging.rest_pose(phone, f, (0.0, np.nan))


@pytest.mark.parametrize("scene", ["edge", "wall", "slope", "slot"])
def test_place_at_feature_rests_at_that_feature(phone, scene):
    """A phone placed at each feature (the collector's grasp-family rules) hardly moves while
    MuJoCo C settles it, and ends where the feature is: over the edge, against the wall, on the
    slope past its ridge, tipped into the slot."""
    from mjx_preafford.sim import staging

    f = staging.scene_features(scene, phone)
    pose = staging.place_at_feature(jax.random.key(3), phone, f, scene)
    assert int(pose.feature) == ("edge", "wall", "slope", "slot").index(scene)
    s = staging.settle(phone, scene, pose)
    assert s.moved < 0.01 and s.speed < 0.05, s
    corners = phone.box_corners().reshape(-1, 3)
    rot = trimesh.transformations.quaternion_matrix(s.quat)[:3, :3]
    world = corners @ rot.T + s.pos
    if scene == "edge":
        assert world[:, 0].max() > f.edge_x + 0.01  # overhangs
        assert world[:, 0].min() < f.edge_x  # still on the table
    elif scene == "wall":
        assert world[:, 0].min() < f.wall[0] + 0.01  # at the wall's face
    elif scene == "slope":
        assert world[:, 1].max() > f.slope[1]  # past the ridge
        assert world[:, 2].max() > f.table_top + 0.02
    else:
        assert world[:, 2].min() < f.table_top - 0.01  # down in the slot
    with pytest.raises(PreAffordError, match="unknown feature"):
        staging.place_at_feature(jax.random.key(0), phone, f, "ramp")


def test_sample_actions_says_which_grasps_are_rim_pinches():
    """The pinch flag against the grasp's geometry: a rim pinch closes its fingers across the
    phone's thickness (opening axis near vertical for a phone lying flat or overhanging)."""
    from mjx_preafford.sim import staging
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.sim.kinematics import euler_zyx_to_mat
    from mjx_preafford.data.world import build_worlds, load_objects

    cats = ("phone",)
    cfg = CollectConfig(task="grasp", categories=cats, instances=1, scenes=("edge",), grasp_pinch=0.5)
    world = build_worlds(cfg, load_objects(cfg, cats), cats)["edge"]
    out = staging.sample_actions(world, jax.random.key(1), np.zeros(64, np.int32))
    assert out.pinch.shape == (64,) and not out.toward.any()
    # Half the grasps of a flat phone are pinches (clear where it overhangs, attempted blocked
    # where it lies flat on the table), the rest uniform.
    assert out.pinch.sum() >= 4 and (~out.pinch).sum() >= 4
    rot = np.asarray(jax.vmap(euler_zyx_to_mat)(out.episodes.action[:, 3:6]))
    opening_z = np.abs(rot[:, 2, 1])  # the fingers open along the gripper's local y
    assert (opening_z[out.pinch] > 0.8).all()  # PINCH_NOISE and a tilted phone: within ~35 deg
    assert np.median(opening_z[~out.pinch]) < 0.8
