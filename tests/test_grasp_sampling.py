"""Collector grasps and grasp placements: the scenery clearance check against hand-computed box
overlaps, rim pinches of flat objects (geometry, and in MuJoCo C: an overhanging phone is
pinched and lifted, a flat one never: its pinches start blocked), and feature placements that
rest where they are put.
No MJX program is compiled here: physics runs in MuJoCo C (`sim.reference`)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.sim.actions import GRASP_CANDIDATES, gripper_is_clear, sample_grasp
from mjx_preafford.objects import make_object
from mjx_preafford.perception.banks import sample_surface
from mjx_preafford.sim.scene import SceneFeatures, build_model
from mjx_preafford.sim.kinematics import euler_zyx_to_mat, look_rotation
from mjx_preafford.sim.primitives import GRIPPER_BOXES_OPEN

TOP, EDGE = 0.75, 0.45  # edge scene: table top z, table border x (scenes_xml/edge.xml)


@pytest.fixture(scope="module")
def phone():
    obj = make_object("phone", 0)
    pts, nrm = sample_surface(obj.visual_vertices, obj.visual_faces, 512, seed=0)
    scenery = jnp.asarray(np.array(SceneFeatures.from_model(build_model("edge", obj), "edge").boxes, np.float32))
    return obj, jnp.asarray(pts), jnp.asarray(nrm), jnp.asarray(obj.padded_boxes(1), jnp.float32), scenery


def _lower_pad_interval(tcp):
    """Hand-computed: the lower open pad of a gripper approaching along -x with fingers opening
    along z, as (x, y, z) intervals. Pad (gripper.xml): centre 41 mm along the opening axis and
    27.5 mm back along the approach from the TCP; half extents 10 mm (local x = world y here),
    6 mm (opening), 37.5 mm (approach)."""
    c = np.array([tcp[0] + 0.0275, tcp[1], tcp[2] - 0.041])
    h = np.array([0.0375, 0.010, 0.006])
    return c - h, c + h


@pytest.mark.parametrize("x", [0.52, 0.47, 0.455, 0.40])
def test_scenery_clearance_matches_hand_computed_box_overlap(phone, x):
    """A gripper whose lower pad hangs below the table top is clear beyond the table's border and
    not above the table; the plane test it replaces rejected every such pose."""
    *_, scenery = phone
    tcp = np.array([x, 0.0, TOP + 0.004])
    rot = look_rotation(jnp.array([-1.0, 0.0, 0.0]), jnp.array([0.0, 0.0, 1.0]))
    lo, hi = _lower_pad_interval(tcp)
    assert hi[2] < TOP  # the lower pad is below the table top in every case
    # The table box (edge.xml) grown by the 2 mm margin, against the pad (axis-aligned here).
    t_lo, t_hi = np.array([-0.452, -0.452, -0.002]), np.array([0.452, 0.452, TOP + 0.002])
    expected_clear = bool(np.any(lo > t_hi) or np.any(hi < t_lo))
    far = jnp.array([[0.0, 0.0, -10.0, 1.0, 0.0, 0.0, 0.0, 1e-3, 1e-3, 1e-3]])
    got = bool(gripper_is_clear(jnp.asarray(tcp, jnp.float32), rot, GRIPPER_BOXES_OPEN, far, TOP, scenery))
    assert got == expected_clear, (x, lo, hi)
    assert expected_clear == (x > EDGE - 0.0275 + 0.0375 + 0.002)  # the pad's inner end clears the border
    assert not bool(gripper_is_clear(jnp.asarray(tcp, jnp.float32), rot, GRIPPER_BOXES_OPEN, far, TOP))


@jax.jit
def _grasp_batch(keys, pts, nrm, pos, boxes, scenery, pinch):
    """Collector grasps (n, 6) of the phone at pos (3,) for keys (n,): the position and the pinch
    share are arguments, so the tests below share one program per batch size."""
    return jax.vmap(lambda k: sample_grasp(k, pts, nrm, pos, jnp.array([1.0, 0.0, 0.0, 0.0]), boxes, TOP,
                                           scenery=scenery, thin_axis=jnp.array([0.0, 0.0, 1.0]), pinch=pinch))(keys)


def _grasps(phone, pos, pinch, n=64, seed=0):
    obj, pts, nrm, boxes, scenery = phone
    keys = jax.random.split(jax.random.key(seed), n)
    return np.asarray(_grasp_batch(keys, pts, nrm, jnp.asarray(pos, jnp.float32), boxes, scenery, jnp.float32(pinch)))


def test_a_phone_overhanging_the_edge_gets_rim_pinches(phone):
    """pinch = 1 on a phone 40 % over the border: every grasp closes across its thickness
    (fingers open within ~40 deg of vertical, approach near horizontal), holds a strip of the
    overhang (p2 past the border, inside the phone within half its thickness of a face) and
    keeps the pads clear of the table."""
    obj = phone[0]
    L, W, T = obj.extents
    pos = [EDGE - L / 2 + 0.4 * L, 0.0, TOP + 5e-4]
    g = _grasps(phone, pos, 1.0)
    rot = np.asarray(jax.vmap(euler_zyx_to_mat)(jnp.asarray(g[:, 3:])))
    approach, opening = -rot[:, :, 2], rot[:, :, 1]
    assert (np.abs(opening[:, 2]) > np.cos(np.deg2rad(40))).all(), opening
    assert (np.abs(approach[:, 2]) < 0.6).all()
    p2 = g[:, :3] - np.array(pos)  # phone frame (identity rotation)
    assert (g[:, 0] > EDGE).mean() > 0.9
    assert (p2[:, 2] > -1e-4).all() and (p2[:, 2] < T + 1e-4).all()
    assert (np.abs(p2[:, 0]) <= L / 2 + 1e-4).all() and (np.abs(p2[:, 1]) <= W / 2 + 1e-4).all()


def test_where_no_pinch_is_clear_one_is_attempted_blocked(phone):
    """A phone flat in the middle of the table: no pinch is clear (the lower finger would be in
    the table top). pinch = 1 still draws rim pinches, not the uniform grasps of the same keys:
    fingers opening across the thickness, the approach near horizontal, and the open gripper at
    the closing pose inside the table top - the blocked attempts that teach the grasp critic
    that a pinch needs a clear rim."""
    from mjx_preafford.sim.actions import PINCH_CLEARANCE
    from mjx_preafford.sim.config import GraspConfig
    pos = [0.0, 0.0, TOP + 5e-4]
    g = _grasps(phone, pos, 1.0)
    assert not np.all(g == _grasps(phone, pos, 0.0), axis=1).any()
    rot = jax.vmap(euler_zyx_to_mat)(jnp.asarray(g[:, 3:]))
    approach, opening = -np.asarray(rot)[:, :, 2], np.asarray(rot)[:, :, 1]
    assert (np.abs(opening[:, 2]) > np.cos(np.deg2rad(40))).all() and (np.abs(approach[:, 2]) < 0.6).all()
    closing = jnp.asarray(g[:, :3] + approach * GraspConfig().depth)
    clear = jax.vmap(lambda c, r: gripper_is_clear(c, r, GRIPPER_BOXES_OPEN, None, TOP, phone[4], PINCH_CLEARANCE))(
        closing, rot)
    assert not np.asarray(clear).any()


def test_no_blocked_pinch_on_a_tilted_object(phone):
    """A blocked pinch is attempted only on an object lying flat. With the thin axis given as
    horizontal (the phone's 0.15 m length, wider than the stroke: no pinch across it is clear,
    checked with the pinch search itself), the thin axis is 90 deg from vertical, so pinch = 1
    gives exactly the uniform grasps of the same keys."""
    from mjx_preafford.sim.actions import _pinch, _world, boxes_in_world
    obj, pts, nrm, boxes, scenery = phone
    pos = jnp.asarray([0.0, 0.0, TOP + 5e-4], jnp.float32)
    ident = jnp.array([1.0, 0.0, 0.0, 0.0])
    thin = jnp.array([1.0, 0.0, 0.0])
    keys = jax.random.split(jax.random.key(4), 32)

    @jax.jit
    def grasps(pinch):
        return jax.vmap(lambda k: sample_grasp(k, pts, nrm, pos, ident, boxes, TOP, scenery=scenery,
                                               thin_axis=thin, pinch=pinch))(keys)

    @jax.jit
    def clear(k):
        p, n = _world(pts, nrm, pos, ident)
        return _pinch(k, p, n, thin, boxes_in_world(boxes, pos, ident), TOP, scenery)[1:]

    ok, found = jax.vmap(clear)(keys)
    assert not np.asarray(ok).any() and np.asarray(found).any()
    np.testing.assert_array_equal(np.asarray(grasps(1.0)), np.asarray(grasps(0.0)))


def test_pinch_share_is_the_probability_of_a_pinch(phone):
    """Where a pinch is always clear, pinch = 0.5 makes about half the grasps pinches, and the
    rest are the uniform grasps of the same keys."""
    obj = phone[0]
    L = obj.extents[0]
    pos = [EDGE - L / 2 + 0.4 * L, 0.0, TOP + 5e-4]
    n = 256
    half, none, full = (_grasps(phone, pos, s, n=n, seed=3) for s in (0.5, 0.0, 1.0))
    is_pinch = np.all(half == full, axis=1)
    assert (is_pinch | np.all(half == none, axis=1)).all()
    assert abs(is_pinch.mean() - 0.5) < 4 * np.sqrt(0.25 / n)
    assert GRASP_CANDIDATES == 32


@pytest.fixture(scope="module")
def flat_worlds():
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import build_worlds, load_objects

    cats = ("phone", "book")
    out = {}
    for pinch in (0.0, 1.0):
        cfg = CollectConfig(task="grasp", categories=cats, instances=2, scenes=("edge", "wall", "slot"),
                            grasp_pinch=pinch)
        out[pinch] = build_worlds(cfg, load_objects(cfg, cats), cats)
    return out


def _collector_episodes(world, n, seed):
    ids = jnp.asarray(np.arange(n) % len(world.objects), jnp.int32)
    ep, feature, _ = world.sample(jax.random.key(seed), ids)
    return jax.tree_util.tree_map(np.asarray, ep), np.asarray(feature)


def test_collector_pinches_lift_overhanging_phones_in_mujoco_c(flat_worlds):
    """Edge scene, collector grasps of phones and books in MuJoCo C: with rim pinches a fair share
    of the overhanging ones is lifted; with uniform grasps (the paper's rule) almost none; objects
    lying flat away from the features are never lifted either way."""
    from mjx_preafford.sim.reference import c_outcomes

    rate = {}
    for pinch, worlds in flat_worlds.items():
        world = worlds["edge"]
        ep, feature = _collector_episodes(world, 48, seed=5)
        out = c_outcomes(world.sim, world.models, ep, "grasp")
        success, invalid, blocked = np.asarray(out.success), np.asarray(out.invalid), np.asarray(out.start_contact)
        over, free = feature == 0, feature == -1
        assert over.sum() >= 15 and free.sum() >= 15
        assert not success[free].any()
        assert (invalid & ~blocked).mean() < 0.1  # unsound physics: rare; a blocked start is a failure record
        if pinch == 1.0:  # the pinches attempted on flat phones start blocked (in the table top)
            assert blocked[free].mean() > 0.5, blocked[free]
        rate[pinch] = success[over].mean()
    assert rate[1.0] >= 0.25 and rate[0.0] <= 0.1, rate


@pytest.mark.parametrize("scene", ["wall", "slot"])
def test_feature_placements_rest_where_they_are_put(flat_worlds, scene):
    """Grasp placements leaning on the wall (50-70 deg) and tipped into the slot (its rest tilt,
    long axis across it) hardly move while they settle in MuJoCo C, so the grasp sampled on them
    is still where it was aimed; at 15-40 deg (wall) and 20-40 deg in any yaw (slot) the median
    motion was 1.2 cm and 8.7 cm and up to 43 % of the slot's grasps started in the table."""
    from mjx_preafford.sim.reference import c_outcomes

    world = flat_worlds[1.0][scene]
    ep, feature = _collector_episodes(world, 48, seed=6)
    out = c_outcomes(world.sim, world.models, ep, "grasp")
    at = feature >= 0
    assert at.sum() >= 15
    moved = np.linalg.norm(np.asarray(out.action)[:, :3] - ep.action[:, :3], axis=1)[at]
    assert np.median(moved) < 0.01, np.sort(moved)
    unsound = np.asarray(out.invalid) & ~np.asarray(out.start_contact)  # a blocked start is a failure record
    assert unsound[at].mean() <= 0.15


@functools.partial(jax.jit, static_argnums=2)
def _wall_poses(keys, pts, features):
    from mjx_preafford.sim.placement import sample_pose
    return jax.vmap(lambda k: sample_pose(k, features, pts, "grasp"))(keys)


@pytest.mark.parametrize("category, leans", [("phone", True), ("keyboard", False)])
def test_wall_leans_stay_below_the_walls_top(category, leans):
    """Grasp placements at the wall: flat, or leaning lengthwise at 50-70 deg with the top below
    the wall's top (hand check on the placed collision points); a keyboard (~0.45 m) cannot lean
    that steeply under a 0.20 m wall, so it always lies flat."""
    from mjx_preafford.sim.placement import WALL_LEAN, collision_points
    from mjx_preafford.sim.kinematics import quat_to_mat

    obj = make_object(category, 0)
    f = SceneFeatures.from_model(build_model("wall", obj), "wall")
    pts = jnp.asarray(collision_points(obj, "boxes"))
    # The points are an argument: the phone and the keyboard (8 box corners each) share a program.
    poses = _wall_poses(jax.random.split(jax.random.key(4), 400), pts, f)
    at = np.asarray(poses.feature) == 1
    rot = np.asarray(jax.vmap(quat_to_mat)(poses.quat))[at]
    tilt = np.degrees(np.arccos(np.clip(rot[:, 2, 2], -1.0, 1.0)))
    leaning = tilt > 1.0
    assert at.sum() > 100
    assert leaning.any() == leans
    assert ((tilt[leaning] >= WALL_LEAN[0] - 0.1) & (tilt[leaning] <= WALL_LEAN[1] + 0.1)).all()
    top = (np.asarray(pts) @ rot.transpose(0, 2, 1))[..., 2].max(axis=1) + np.asarray(poses.pos)[at, 2]
    assert (top[leaning] < f.wall[3]).all()


def test_one_sampler_program_serves_every_scene(flat_worlds):
    """The collector's SceneMix draws a batch mixing the edge, the wall and the slot (1, 2 and 3
    scenery boxes, padded to one count) in one jitted program; every episode's placement and
    action are bit for bit those its own scene's World.sample gives it with the same key. A
    second mix of the same worlds, and another mix of scenes, reuse that one program."""
    from mjx_preafford.data.world import SceneMix

    mix = SceneMix(flat_worlds[1.0])
    n = 48  # the batch the tests above sampled each world at: their programs are reused
    ids = np.arange(n) % len(mix.first.objects)
    scene_ids = (np.arange(n) // 2) % len(mix.scenes)
    key = jax.random.key(5)
    ep, feature, pinched = mix.sample(key, scene_ids, ids)
    for i, s in enumerate(mix.scenes):
        own, own_feature, own_pinched = mix.worlds[s].sample(key, jnp.asarray(ids, jnp.int32))
        rows = scene_ids == i
        np.testing.assert_array_equal(np.asarray(own_feature)[rows], feature[rows])
        np.testing.assert_array_equal(np.asarray(own_pinched)[rows], pinched[rows])
        for a, b in zip(jax.tree_util.tree_leaves(own), jax.tree_util.tree_leaves(ep)):
            np.testing.assert_array_equal(np.asarray(a)[rows], b[rows])
        assert set(feature[rows]) <= {-1, ("edge", "wall", "slope", "slot").index(s)}
    again = SceneMix(flat_worlds[1.0])
    assert again._sampler is mix._sampler
    again.sample(jax.random.key(6), np.zeros(n, np.int32), ids)  # another mix of scenes, same shapes
    assert mix._sampler._cache_size() == 1


def test_object_and_scene_ids_out_of_range_are_clear_errors(flat_worlds):
    """jax clamps a gather index out of range, so object id 6 of 6 objects would silently be
    object 5's placement (and scene id 3 of 3 the slot's): the samplers, the renderer and the
    physics name the bad ids instead, before anything is traced."""
    from mjx_preafford.core.errors import PreAffordError
    from mjx_preafford.sim import Episodes
    from mjx_preafford.data.world import SceneMix

    mix = SceneMix(flat_worlds[1.0])
    world, n = mix.first, len(mix.first.objects)
    key, ids = jax.random.key(0), np.array([0, n, 1, -1])
    with pytest.raises(PreAffordError, match=rf"object ids \[-1, {n}\] out of range: there are {n} "):
        world.sample(key, jnp.asarray(ids, jnp.int32))
    with pytest.raises(PreAffordError, match=r"scene ids \[3\] out of range: there are 3 "):
        mix.sample(key, np.array([0, 1, 2, 3]), np.zeros(4, np.int32))
    with pytest.raises(PreAffordError, match=r"object ids must be integers, got dtype float32"):
        mix.sample(key, np.zeros(4, np.int32), np.zeros(4, np.float32))
    ep = Episodes(np.zeros(4, np.int32), np.zeros((4, 3)), np.tile([1.0, 0, 0, 0], (4, 1)), np.zeros((4, 6)))
    with pytest.raises(PreAffordError, match=r"scene ids \[-1\] out of range: there are 3 "):
        mix.simulate(ep, np.array([0, 0, -1, 0]))
    cams, pose = np.zeros((4, 7), np.float32), np.zeros((4, 3), np.float32)
    with pytest.raises(PreAffordError, match=rf"object ids \[-1, {n}\] out of range"):
        world.render(key, ids, pose, np.tile([1.0, 0, 0, 0], (4, 1)), cams, 256, 32)
    with pytest.raises(PreAffordError, match=r"scene ids \[3\] out of range: there are 3 "):
        world.render(key, np.zeros(4, np.int32), pose, np.tile([1.0, 0, 0, 0], (4, 1)), cams, 256, 32,
                     mix.scenes, np.array([3, 0, 0, 0]))


def test_the_collector_keeps_blocked_grasps_as_failure_records(tmp_path):
    """A MuJoCo C grasp collection of phones in the edge scene: the pinches attempted on phones
    lying flat start blocked and are stored as failures (never dropped as invalid, never a
    success), so the dataset holds pinch-like negatives on flat states as well as the
    overhanging phones' successful pinches."""
    from mjx_preafford.data.collect import collect
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.dataset import open_dataset
    cfg = CollectConfig(task="grasp", categories=("phone",), instances=2, scenes=("edge",), engine="c", batch=64,
                        successes=8, failures=56, max_batches=2, out=tmp_path / "g", progress=False)
    collect(cfg)
    d = open_dataset(tmp_path / "g")
    feature, pinch, blocked, success = (np.asarray(d[k]) for k in ("feature", "pinch", "blocked", "success"))
    assert blocked.any() and not success[blocked].any()
    assert (pinch[feature == -1]).mean() > 0.5 and blocked[feature == -1].mean() > 0.5
    assert success[(feature == 0) & pinch].any()
