"""Scene XMLs, the gripper, and (scene, gripper, object) assembly in MuJoCo C."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjx_preafford.core.errors import SceneError
from mjx_preafford.objects import make_object
from mjx_preafford.sim.scene import SCENES, ModelIndex, build_model, scene_path, scenes_dir


@pytest.mark.parametrize("name", list(SCENES) + ["gripper"])
def test_every_xml_loads_and_holds_its_home_pose(name):
    m = mujoco.MjModel.from_xml_path(str(scenes_dir() / f"{name}.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    start = d.qpos.copy()
    assert m.opt.timestep == pytest.approx(0.004)
    mujoco.mj_step(m, d, 250)  # 1 s: gravity compensation and the home targets hold the gripper
    assert np.isfinite(d.qpos).all()
    np.testing.assert_allclose(d.qpos, start, atol=1e-6)
    assert m.nmat > 0 or name == "gripper"  # mjx.ray needs a material


def _slope_top(m):
    """(foot (3,), ridge (3,)) of the slope geom's top face, world frame (m)."""
    slope = m.geom("slope")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, slope.quat)
    rot = rot.reshape(3, 3)
    return (slope.pos + rot @ np.array([0.0, -slope.size[1], slope.size[2]]),
            slope.pos + rot @ np.array([0.0, slope.size[1], slope.size[2]]))


def test_scene_features_are_where_the_docs_say():
    edge = ModelIndex.from_model(build_model("edge", make_object("phone", 0)), "edge")
    assert edge.table_top == pytest.approx(0.75)
    assert edge.table_x == pytest.approx((-0.45, 0.45))
    assert len(edge.feature_geoms) == 0
    for scene, (face, top, wall_y, foot_y, angle, ridge_h, slot_y, depth, table_x) in {
            # training scenes; the multi scene (held out) puts each feature elsewhere (multi.xml)
            "wall": (-0.30, 0.95, (-0.17, 0.14), None, None, None, None, None, 0.45),
            "slope": (None, None, None, 0.15, 20.0, 0.07, None, None, 0.45),
            "slot": (None, None, None, None, None, None, (-0.30, -0.18), 0.08, 0.45),
            "multi": (-0.24, 0.89, (-0.20, 0.20), 0.22, 22.0, 0.055, (-0.32, -0.22), 0.07, 0.40)}.items():
        m = build_model(scene, make_object("phone", 0))
        idx = ModelIndex.from_model(m, scene)
        assert idx.table_x[1] == pytest.approx(table_x)
        if face is not None:
            wall = m.geom("wall")
            assert wall.pos[0] + wall.size[0] == pytest.approx(face)  # wall face
            assert wall.pos[2] - wall.size[2] == pytest.approx(0.75)  # stands on the table
            assert wall.pos[2] + wall.size[2] == pytest.approx(top)
            assert (wall.pos[1] - wall.size[1], wall.pos[1] + wall.size[1]) == pytest.approx(wall_y)
        if foot_y is not None:  # the top face starts at the table surface and rises at `angle`
            foot, ridge = _slope_top(m)
            np.testing.assert_allclose(foot[1:], [foot_y, 0.75], atol=1e-4)
            assert np.degrees(np.arctan2(ridge[2] - foot[2], ridge[1] - foot[1])) == pytest.approx(angle, abs=1e-3)
            assert ridge[2] - 0.75 == pytest.approx(ridge_h, abs=1e-4)
        if slot_y is not None:
            far, bottom, table = m.geom("table_far"), m.geom("slot_bottom"), m.geom("table")
            assert (far.pos[1] + far.size[1], table.pos[1] - table.size[1]) == pytest.approx(slot_y)
            assert 0.75 - (bottom.pos[2] + bottom.size[2]) == pytest.approx(depth)
            # the slot's bottom and the strip beyond it span the table, no more
            for g in (far, bottom):
                assert (g.pos[0] - g.size[0], g.pos[0] + g.size[0]) == pytest.approx(idx.table_x)
    multi = build_model("multi", make_object("phone", 0))
    idx = ModelIndex.from_model(multi, "multi")
    names = {mujoco.mj_id2name(multi, mujoco.mjtObj.mjOBJ_GEOM, g) for g in idx.env_geoms}
    assert names == {"table", "table_far", "slot_bottom", "wall", "slope"}


def test_multi_features_differ_from_every_training_scene():
    """The held-out multi scene: every feature's place and size differs from the training
    scene's of that feature (SceneFeatures as every consumer reads them: placement, feature
    lines, the height map) by at least 1 cm or 1 deg (the wall's thickness by 5 mm), and the toward pushes' targets
    (placement.feature_lines) with it; no training default collects in it."""
    from mjx_preafford.data.config import PRESETS as COLLECT
    from mjx_preafford.experiment.pipeline import PRESETS as PIPELINE
    from mjx_preafford.sim.placement import feature_lines
    from mjx_preafford.sim.scene import SceneFeatures

    f = {s: SceneFeatures.from_model(build_model(s, make_object("phone", 0)), s) for s in SCENES}
    multi = f["multi"]
    assert abs(multi.edge_x - f["edge"].edge_x) >= 0.01
    train_wall = (*f["wall"].wall, f["wall"].wall_thickness)
    for a, b in zip((*multi.wall, multi.wall_thickness), train_wall):
        assert abs(a - b) >= 0.004, (multi.wall, train_wall)  # the thickness: 25 mm, not 30
    for a, b, tol in zip(multi.slope, f["slope"].slope, (0.01, 0.01, 0.01, np.radians(1.0), 0.01, 0.01)):
        assert abs(a - b) >= tol, (multi.slope, f["slope"].slope)
    for a, b in zip(multi.slot, f["slot"].slot):
        assert abs(a - b) >= 0.01, (multi.slot, f["slot"].slot)
    lines = feature_lines(multi)
    for j, s in enumerate(("edge", "wall", "slope", "slot")):
        assert abs(lines[j] - feature_lines(f[s])[j]) >= 0.01, (s, lines, feature_lines(f[s]))
    for preset in (*COLLECT.values(), *(p.grasp_data for p in PIPELINE.values()),
                   *(p.push_data for p in PIPELINE.values())):
        assert "multi" not in preset.scenes


@pytest.mark.parametrize("scene", ["slope", "multi"])
def test_nothing_slips_under_the_back_of_the_ramp(scene):
    """MuJoCo C rays cast from behind the ramp (+y) toward it, 1-15 mm above the table top,
    hit its back face where it leans back from the ridge (hand-computed: at height z the face
    is (ridge z - z) tan(angle) behind the ridge; slope: 0.36-0.37 m, multi: 0.36-0.38 m), never
    a gap under the ramp's bottom face."""
    m = build_model(scene, make_object("phone", 0))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    slope = m.geom("slope").id
    foot, ridge = _slope_top(m)
    angle = np.arctan2(ridge[2] - foot[2], ridge[1] - foot[1])
    geomid = np.zeros(1, np.int32)
    for z in (0.751, 0.755, 0.76, 0.765):
        start = np.array([0.025, 0.449, z])
        dist = mujoco.mj_ray(m, d, start, np.array([0.0, -1.0, 0.0]), None, 1, -1, geomid)
        assert geomid[0] == slope, (z, geomid[0])
        hit_y = start[1] - dist
        assert hit_y == pytest.approx(ridge[1] + (ridge[2] - z) * np.tan(angle), abs=1e-4), (z, hit_y)
        assert 0.36 < hit_y < 0.38, (z, hit_y)


def test_gripper_follows_position_targets_and_opens_70mm():
    m = build_model("edge", make_object("phone", 0))
    idx = ModelIndex.from_model(m, "edge")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    target = np.array([0.1, -0.05, 1.0, 0.3, 0.4, -0.2])
    d.ctrl[idx.gripper_act] = target
    d.ctrl[idx.finger_act] = 0.0
    mujoco.mj_step(m, d, 1000)
    np.testing.assert_allclose(d.qpos[idx.gripper_qpos], target, atol=1e-3)
    np.testing.assert_allclose(d.qpos[idx.finger_qpos], 0.0, atol=1e-3)
    assert m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "finger_left"), 1] * 2 == pytest.approx(0.070)
    # The TCP site is where the slides say, rotated by intrinsic z-y-x Euler angles.
    site = d.site("tcp")
    np.testing.assert_allclose(site.xpos, d.qpos[idx.gripper_qpos[:3]], atol=1e-9)
    yaw, pitch, roll = d.qpos[idx.gripper_qpos[3:]]
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    np.testing.assert_allclose(site.xmat.reshape(3, 3), rz @ ry @ rx, atol=1e-9)



@pytest.mark.parametrize("opening", ["closed", "open"])
def test_gripper_geometry_constants_match_the_compiled_model(opening):
    """sim/primitives.py's palm/pad boxes, fingertip offset and stroke (used by the push plan and
    the collector's start-pose check) against MuJoCo's compiled gripper, in the TCP frame."""
    from mjx_preafford.sim import primitives as P
    m = build_model("edge", make_object("phone", 0))
    idx = ModelIndex.from_model(m, "edge")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[idx.gripper_qpos] = [0.05, -0.1, 1.1, 0.4, -0.3, 0.2]  # any pose: compared in the TCP frame
    d.qpos[idx.finger_qpos] = P.FINGER_OPEN if opening == "open" else P.FINGER_CLOSED
    mujoco.mj_forward(m, d)
    tcp, rot = d.site("tcp").xpos, d.site("tcp").xmat.reshape(3, 3)
    expect = P.GRIPPER_BOXES_OPEN if opening == "open" else P.GRIPPER_BOXES_CLOSED
    for name, box in zip(("palm", "finger_left", "finger_right"), expect):
        g = d.geom(name)
        np.testing.assert_allclose(rot.T @ (g.xpos - tcp), box[:3], atol=1e-6, err_msg=name)
        np.testing.assert_allclose(m.geom(name).size, box[3:], atol=1e-7, err_msg=name)
        np.testing.assert_allclose(rot.T @ g.xmat.reshape(3, 3), np.eye(3), atol=1e-9, err_msg=name)
    pad = d.geom("finger_left")
    assert rot.T @ (pad.xpos - tcp) @ [0, 0, 1] - m.geom("finger_left").size[2] == pytest.approx(-P.TIP_OFFSET, abs=1e-7)
    assert m.geom("finger_left").size[0] == pytest.approx(P.TIP_HALF_WIDTH)
    if opening == "closed":
        outer = rot.T @ (pad.xpos - tcp) @ [0, 1, 0] + m.geom("finger_left").size[1]
        assert outer == pytest.approx(P.TIP_HALF_CLOSED, abs=1e-7)
    finger = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "finger_left")
    np.testing.assert_allclose(m.jnt_range[finger], [P.FINGER_CLOSED, P.FINGER_OPEN])
    act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "finger_left")
    np.testing.assert_allclose(m.actuator_ctrlrange[act], [P.FINGER_SQUEEZE, P.FINGER_OPEN])


@pytest.mark.parametrize("category", ["phone", "book", None])
def test_closing_pads_press_what_they_hold_with_their_rated_25_newtons(category):
    """Without gravity, the grasp plan's finger targets close the pads on an object held upright
    between them (its thinnest box axis across the pads, no contact at the start): by the end of
    the closing time each pad presses with its force cap, 25 N (gripper.xml's forcerange),
    whether it holds an 8 mm phone or a 2.9 cm book; closing on a target of 0 pressed with
    600 N/m x half the thickness (2.3 N on the phone). The pads rest on the object's faces: their
    gap is its thickness less the soft contacts' give (measured: 1.3 mm on the phone, 1.1 mm on
    the book, both pads together). Closing on nothing (None), the joint limit stops each pad
    within 1.5 mm past closed."""
    import jax.numpy as jnp
    from mjx_preafford.sim import primitives as P
    from mjx_preafford.sim.config import GraspConfig
    obj = make_object(category or "phone", 1)
    m = build_model("edge", obj)
    m.opt.gravity[:] = 0.0
    idx = ModelIndex.from_model(m, "edge")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    half = obj.boxes[0, 7:10]
    if category is not None:
        assert len(obj.boxes) == 1
        order = np.argsort(half)  # the box's thinnest, middle and longest axes -> world y, z, x
        world_box = np.zeros((3, 3))
        world_box[[1, 2, 0], order] = 1.0
        world_box[:, order[2]] *= np.linalg.det(world_box)  # a proper rotation
        obj_box = np.zeros(9)
        mujoco.mju_quat2Mat(obj_box, obj.boxes[0, 3:7])
        world_obj = world_box @ obj_box.reshape(3, 3).T
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, world_obj.ravel())
        # Between the open pads, the box's top 5 mm below the palm (65 mm above the TCP).
        centre = d.qpos[idx.gripper_qpos[:3]] + [0.0, 0.0, 0.06 - half[order[1]]]
        d.qpos[idx.object_qpos:idx.object_qpos + 7] = np.r_[centre - world_obj @ obj.boxes[0, :3], quat]
    d.ctrl[idx.gripper_act] = d.qpos[idx.gripper_qpos]
    d.ctrl[idx.finger_act] = P.FINGER_OPEN
    mujoco.mj_forward(m, d)
    gripper = set(idx.gripper_geoms.tolist())
    assert not any({c.geom1, c.geom2} & gripper for c in d.contact[:d.ncon])
    cfg = GraspConfig()
    plan = P.grasp_plan(jnp.zeros(6), cfg)
    t = cfg.approach_time
    while t < cfg.approach_time + cfg.close_time - 1e-9:  # the closing phase, step by step
        d.ctrl[idx.finger_act] = float(P.targets(plan, jnp.float32(t))[1])
        mujoco.mj_step(m, d)
        t += m.opt.timestep
    np.testing.assert_allclose(d.actuator_force[idx.finger_act], [-25.0, -25.0], atol=0.01)
    q = d.qpos[idx.finger_qpos]
    if category is None:
        assert (q > -1.5e-3).all() and (q < 0).all(), q
    else:
        thickness = 2 * half[order[0]]
        assert thickness - 2e-3 < q.sum() <= thickness, (q, half)
        assert category != "book" or q.sum() > 0.02


@pytest.mark.parametrize("representation", ["boxes", "hulls"])
def test_phone_lying_flat_stays_within_1mm_for_2s(representation):
    m = build_model("edge", make_object("phone", 3), representation)
    idx = ModelIndex.from_model(m, "edge")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    start = d.qpos[idx.object_qpos:idx.object_qpos + 3].copy()
    path = []
    for _ in range(round(2.0 / m.opt.timestep)):  # 2 s
        mujoco.mj_step(m, d)
        path.append(d.qpos[idx.object_qpos:idx.object_qpos + 3].copy())
    assert np.abs(np.array(path) - start).max() < 1e-3
    assert d.ncon > 0  # it rests on the table, it does not float


def test_gripper_driven_into_the_wall_touches_it_and_stays_stable():
    """Twelve seconds of moving and then pressing the fingers into the wall: no blow-up, bounded force."""
    m = build_model("wall", make_object("phone", 0), object_pos=(0.2, 0.0))
    idx = ModelIndex.from_model(m, "wall")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[idx.gripper_act] = [-0.26, 0.0, 0.80, 0.0, 0.0, 0.0]
    d.ctrl[idx.finger_act] = 0.0
    per_second = round(1.0 / m.opt.timestep)
    mujoco.mj_step(m, d, 2 * per_second)
    d.ctrl[idx.gripper_act[0]] = -0.40  # 10 cm past the wall face: pressed against it
    touched = False
    wall = idx.feature_geoms[0]
    for _ in range(10 * per_second):
        mujoco.mj_step(m, d)
        touched |= any(wall in (c.geom1, c.geom2) for c in d.contact[:d.ncon])
    assert touched
    assert np.isfinite(d.qpos).all()
    x = d.qpos[idx.gripper_qpos[0]]
    assert -0.31 < x < -0.27  # the pads (12 mm) rest on the face at x = -0.30, not through it
    assert np.abs(d.qvel[idx.gripper_dof]).max() < 1e-2


def test_the_palm_lands_on_the_wall_top_it_overhangs():
    """The palm (60 mm long in x) overhangs the pads (20 mm): lowered beside the wall with the
    pads 2 mm clear of its face, the palm sits on the wall top (z 0.95) in MuJoCo C, TCP
    0.065 m below the palm's underside (hand-computed), instead of passing through the wall."""
    m = build_model("wall", make_object("phone", 0), object_pos=(0.2, 0.0))
    idx = ModelIndex.from_model(m, "wall")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[idx.gripper_act] = [-0.288, 0.0, 1.10, 0.0, 0.0, 0.0]
    per_second = round(1.0 / m.opt.timestep)
    mujoco.mj_step(m, d, 2 * per_second)
    d.ctrl[idx.gripper_act[2]] = 0.80  # down to 5 cm above the table
    mujoco.mj_step(m, d, 3 * per_second)
    z = d.qpos[idx.gripper_qpos[2]]
    assert np.isfinite(d.qpos).all()
    assert 0.95 - 0.065 - 0.003 < z < 0.95 - 0.065 + 0.003, z


def test_unknown_scene_is_a_clear_error():
    with pytest.raises(SceneError, match="unknown scene 'ramp'"):
        scene_path("ramp")
    with pytest.raises(SceneError, match="representation 'spheres'"):
        build_model("edge", make_object("phone", 0), "spheres")


def test_an_object_padded_to_more_boxes_moves_exactly_as_unpadded_in_mujoco_c():
    """The collector simulates each object at the smallest box signature that fits it
    (groups.py), where one program for all would pad it to the largest: the padding boxes sit
    inside the object and its mass and inertia are explicit, so a phone (1 box) and a laptop
    (2 boxes, signature 4) pushed into the wall move the same at their own box count as padded
    to 8."""
    for obj, k in ((make_object("phone", 0), 1), (make_object("laptop", 1), 4)):
        own = build_model("wall", obj, object_pos=(-0.1, 0.0))
        padded = build_model("wall", obj, object_pos=(-0.1, 0.0), k=8)
        idx_own, idx_pad = ModelIndex.from_model(own, "wall"), ModelIndex.from_model(padded, "wall")
        assert len(idx_own.object_geoms) == k and len(idx_pad.object_geoms) == 8
        assert padded.ngeom == own.ngeom + 8 - k
        paths = []
        for m, idx in ((own, idx_own), (padded, idx_pad)):
            d = mujoco.MjData(m)
            mujoco.mj_resetDataKeyframe(m, d, 0)
            # Fingertips down beside the object, then 12 cm toward the wall (x = -0.30).
            d.ctrl[idx.gripper_act[:3]] = (-0.1 + obj.extents[0] / 2 + 0.02, 0.0, 0.764)
            path = []
            for i in range(900):
                if i == 400:
                    d.ctrl[idx.gripper_act[0]] -= 0.15
                mujoco.mj_step(m, d)
                path.append(d.qpos.copy())
            paths.append(np.array(path))
        o = idx_own.object_qpos
        assert paths[0][-1, o] - paths[0][0, o] < -0.03, obj.name  # it was pushed
        np.testing.assert_allclose(paths[1], paths[0], atol=1e-9, err_msg=obj.name)


def test_parked_padding_boxes_change_nothing_in_mujoco_c():
    """Scenes padded to a common box count (to share one MJX program) simulate exactly like the
    plain scene: the parked boxes sit below the floor and never touch anything."""
    from mjx_preafford.sim.scene import PARKED_Z, env_geom_count

    phone = make_object("phone", 0)
    plain = build_model("wall", phone, object_pos=(-0.1, 0.0))
    padded = build_model("wall", phone, object_pos=(-0.1, 0.0), env_slots=4)
    assert env_geom_count("wall") == 2 and env_geom_count("multi") == 5
    assert padded.ngeom == plain.ngeom + 2
    parked = [mujoco.mj_name2id(padded, mujoco.mjtObj.mjOBJ_GEOM, f"parked{j}") for j in range(2)]
    assert all(padded.geom_pos[g][2] == PARKED_Z for g in parked)
    idx_plain, idx_pad = ModelIndex.from_model(plain, "wall"), ModelIndex.from_model(padded, "wall")
    assert set(parked) <= set(idx_pad.env_geoms.tolist()) and len(idx_plain.env_geoms) == 2
    paths = []
    for m, idx, never in ((plain, idx_plain, set()), (padded, idx_pad, set(parked))):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        # Fingertips down beside the phone, then push it 12 cm into the wall (x = -0.30).
        d.ctrl[idx.gripper_act[:3]] = (0.02, 0.0, 0.764)
        path, touched = [], set()
        for i in range(900):
            if i == 400:
                d.ctrl[idx.gripper_act[0]] = -0.33
            mujoco.mj_step(m, d)
            path.append(d.qpos.copy())
            touched |= {int(g) for c in d.contact[:d.ncon] for g in (c.geom1, c.geom2)}
        assert not touched & never
        assert idx.feature_geoms[0] in touched  # the pushed phone reached the wall
        paths.append(np.array(path))
    o = idx_plain.object_qpos
    assert paths[0][-1, o] - paths[0][0, o] < -0.10  # it was pushed
    np.testing.assert_allclose(paths[1], paths[0], atol=1e-9)


def test_too_few_env_slots_is_a_clear_error():
    with pytest.raises(SceneError, match="env_slots 2 is less than scene 'slot'"):
        build_model("slot", make_object("phone", 0), env_slots=2)


def test_pregrasp_placements_in_multi_follow_its_own_features():
    """Pre-grasp placements in the multi scene (placement.sample_pose, as evaluation draws them)
    put the object's leading end at a gap of 0 to GAP_MAX from multi's own feature (numpy on the
    placed collision points: the table border at 0.40, the wall face at -0.24, the ramp's foot
    at 0.22, the slot's near rim at -0.22), not the training scenes'; the object rests on the
    table (its lowest point 0.5-1 mm above 0.75 m; near the ramp's foot up to 8 mm more)."""
    import jax

    from mjx_preafford.sim.actions import FEATURE_DIRECTIONS
    from mjx_preafford.sim.placement import FEATURES, GAP_MAX, STEP_MARGIN, collision_points, sample_pose
    from mjx_preafford.sim.scene import SceneFeatures
    from mjx_preafford.sim.kinematics import quat_to_mat

    phone = make_object("phone", 0)
    f = SceneFeatures.from_model(build_model("multi", phone), "multi")
    pts = collision_points(phone, "boxes")
    poses = jax.jit(jax.vmap(lambda k: sample_pose(k, f, pts, "pregrasp")))(jax.random.split(jax.random.key(3), 64))
    line = {"edge": f.edge_x, "wall": -f.wall[0], "slope": f.slope[0], "slot": -f.slot[1]}
    assert line == pytest.approx({"edge": 0.40, "wall": 0.24, "slope": 0.22, "slot": 0.22}, abs=1e-4)
    seen = set()
    for pos, quat, feature in zip(np.asarray(poses.pos), np.asarray(poses.quat), np.asarray(poses.feature)):
        name = FEATURES[feature]
        seen.add(name)
        world = pts @ np.asarray(quat_to_mat(quat)).T + pos
        gap = line[name] - (world[:, :2] @ FEATURE_DIRECTIONS[feature]).max()
        assert -1e-4 <= gap <= GAP_MAX + 2e-3, (name, gap)
        # Dropped with the steps widened by STEP_MARGIN: within it of the ramp's foot an object
        # starts up to STEP_MARGIN tan(angle) higher and settles.
        high = 1e-3 + (STEP_MARGIN * np.tan(f.slope[3]) if name == "slope" else 0.0)
        assert 0.75 + 4e-4 <= world[:, 2].min() <= 0.75 + high, (name, world[:, 2].min())
    assert seen == set(FEATURES)
