"""Push and grasp rollouts in MJX: physics sanity, invalid episodes, MuJoCo C agreement, no
recompilation. Small batches (16): MJX on a 2-core CPU has hung at batch 64 (MJX-NOTES)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.sim import Episodes
from mjx_preafford.sim.kinematics import look_rotation, mat_to_euler_zyx
from mjx_preafford.sim.reference import c_outcomes

TOP = 0.75
B = 16


def euler(approach, opening):
    return np.asarray(mat_to_euler_zyx(look_rotation(jnp.asarray(approach, jnp.float32),
                                                     jnp.asarray(opening, jnp.float32))))


def _rotz(v, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def grasp_episodes(case, seed=0):
    """16 grasps: 5 of a flat phone from above, 4 from a phone's overhang, 4 of an upright
    carton from above, then 3 invalid starts. -> (Episodes, kinds)."""
    rng = np.random.default_rng(seed)
    phones, carton = case.objects[:3], case.objects[3]
    ids, pos, act, kinds = [], [], [], []
    for i in range(5):
        j = i % 3
        L, W, T = phones[j].extents
        p = [rng.uniform(-0.3, 0.3) * L, rng.uniform(-0.3, 0.3) * W, TOP + T]
        app = [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), -1.0]
        ids.append(j), pos.append([0.0, 0.0, TOP]), act.append([*p, *euler(app, _rotz([0, 1, 0], rng.uniform(0, np.pi)))])
        kinds.append("flat")
    for i in range(4):
        j = i % 3
        L, W, T = phones[j].extents
        x = 0.45 - L / 2 + L / 3  # a third of the phone overhangs the table border at x = 0.45
        end = x + L / 2
        p = [end - rng.uniform(0.015, 0.03), rng.uniform(-0.01, 0.01), TOP + T / 2]
        app = [-1.0, rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.1)]
        ids.append(j), pos.append([x, 0.0, TOP]), act.append([*p, *euler(app, [0, 0, 1])])
        kinds.append("overhang")
    box = carton.boxes[0]
    narrow = np.argmin(box[7:9])
    import trimesh
    axis = trimesh.transformations.quaternion_matrix(box[3:7])[:3, narrow]
    for i in range(4):
        h = carton.extents[2]
        p = [rng.uniform(-0.005, 0.005), rng.uniform(-0.005, 0.005), TOP + h - 0.02]
        yaw = rng.uniform(-0.15, 0.15)
        ids.append(3), pos.append([0.0, 0.0, TOP]), act.append([*p, *euler([0, 0, -1], _rotz(axis, yaw))])
        kinds.append("carton")
    # Invalid: a non-finite object position; an object 5 mm inside the table; a gripper that
    # would start under the table (approach from below).
    T = phones[0].extents[2]
    ids += [0, 0, 0]
    pos += [[np.nan, 0.0, TOP], [0.0, 0.0, TOP - 0.005], [0.0, 0.0, TOP]]
    act += [[0, 0, TOP + T, 0, 0, 0], [0, 0, TOP + T, 0, 0, 0], [0, 0, TOP, *euler([0, 0, 1], [0, 1, 0])]]
    kinds += ["invalid"] * 3
    ep = Episodes(jnp.asarray(ids, jnp.int32), jnp.asarray(pos, jnp.float32),
                  jnp.tile(jnp.array([1.0, 0, 0, 0]), (B, 1)), jnp.asarray(act, jnp.float32))
    return ep, np.array(kinds)


@pytest.fixture(scope="module")
def grasps(edge_case):
    ep, kinds = grasp_episodes(edge_case)
    out = edge_case.sim.grasp(ep)
    return ep, kinds, {k: np.asarray(v) for k, v in out._asdict().items()}


def test_flat_phone_in_the_middle_cannot_be_grasped(grasps):
    _, kinds, out = grasps
    flat = kinds == "flat"
    assert not out["invalid"][flat].any()
    assert out["success"][flat].sum() == 0, out["lift"][flat]


def test_phone_overhanging_the_edge_is_grasped_from_the_overhang(grasps):
    _, kinds, out = grasps
    over = kinds == "overhang"
    assert out["success"][over].sum() >= 3, (out["lift"][over], out["rotation"][over], out["drift"][over])


def test_upright_carton_is_grasped_from_above(grasps):
    _, kinds, out = grasps
    carton = kinds == "carton"
    assert out["success"][carton].sum() >= 3, (out["lift"][carton], out["drift"][carton])
    assert (out["lift"][carton] > 0.15).sum() >= 3


def test_invalid_starts_are_flagged_and_never_labelled(grasps):
    _, kinds, out = grasps
    bad = kinds == "invalid"
    assert out["invalid"][bad].all()
    assert not out["invalid"][~bad].any()
    assert not out["success"][bad].any() and not out["fell"][bad].any()


def test_grasp_labels_agree_with_mujoco_c(edge_case, grasps):
    ep, kinds, out = grasps
    ref = c_outcomes(edge_case.sim, edge_case.models, ep, "grasp")
    np.testing.assert_array_equal(ref.invalid, out["invalid"])
    valid = ~out["invalid"]
    agree = (ref.success[valid] == out["success"][valid]).mean()
    assert agree >= 0.95, (ref.success, out["success"])


def test_a_second_batch_does_not_recompile(edge_case, grasps):
    sim = edge_case.sim
    traces = sim.traces["grasp"]
    ep, _ = grasp_episodes(edge_case, seed=1)
    out = sim.grasp(ep)
    assert np.isfinite(np.asarray(out.lift)[:13]).all()
    assert sim.traces["grasp"] == traces == 1


def push_episodes(case):
    """8 pushes of phones: 3 toward the edge by 8-12 cm, 2 off the table, 3 sideways."""
    phones = case.objects[:3]
    ids, pos, act = [], [], []
    for i, d in enumerate([0.08, 0.10, 0.12]):
        L, W, T = phones[i].extents
        ids.append(i), pos.append([0.0, 0.0, TOP]), act.append([-L / 2, 0.0, TOP + T / 2, d, 0.0])
    for i in range(2):
        L, W, T = phones[i].extents
        ids.append(i), pos.append([0.3, 0.0, TOP]), act.append([0.3 - L / 2, 0.0, TOP + T / 2, 0.3, 0.0])
    for i in range(3):
        L, W, T = phones[i].extents
        ids.append(i), pos.append([0.0, 0.0, TOP]), act.append([0.0, -W / 2, TOP + T / 2, 0.0, 0.06 + 0.02 * i])
    ep = Episodes(jnp.asarray(ids, jnp.int32), jnp.asarray(pos, jnp.float32),
                  jnp.tile(jnp.array([1.0, 0, 0, 0]), (8, 1)), jnp.asarray(act, jnp.float32))
    return ep


@pytest.fixture(scope="module")
def pushes(edge_case):
    ep = push_episodes(edge_case)
    return ep, {k: np.asarray(v) for k, v in edge_case.sim.push(ep)._asdict().items()}


def test_pushing_a_phone_moves_it_by_about_the_push_length_without_flipping(pushes):
    ep, out = pushes
    act = np.asarray(ep.action)
    for e in [0, 1, 2, 5, 6, 7]:
        push = act[e, 3:5]
        moved = out["object_displacement"][e, :2]
        # The fingertip starts at the face, so the object moves by the push less a few mm.
        assert np.linalg.norm(moved - push) < 0.015, (e, moved, push)
        assert out["rotation"][e] < np.deg2rad(10)
        assert abs(out["object_pos_after"][e, 2] - TOP) < 1e-3  # still flat on the table
    assert not out["fell"][[0, 1, 2, 5, 6, 7]].any()
    np.testing.assert_allclose(out["gripper_displacement"][:3, 0], act[:3, 3], atol=0.01)


def test_pushing_a_phone_off_the_table_sets_fell(pushes):
    _, out = pushes
    assert out["fell"][3:5].all()
    assert (out["object_pos_after"][3:5, 2] < 0.2).all()  # on the floor
    assert not out["invalid"].any()


def test_push_agrees_with_mujoco_c(edge_case, pushes):
    ep, out = pushes
    ref = c_outcomes(edge_case.sim, edge_case.models, ep, "push")
    np.testing.assert_array_equal(ref.fell, out["fell"])
    # A fall to the floor is chaotic (where it lands differs); on the table the two engines
    # agree to millimetres (MJX-NOTES: ~1 mm median after 100 steps of pushing).
    stay = ~out["fell"]
    np.testing.assert_allclose(ref.object_displacement[stay], out["object_displacement"][stay], atol=0.01)


def test_scenes_share_one_program_and_each_keeps_its_own_unsafe_geoms():
    """The edge and wall scenes built together run in one compiled push program (the edge scene
    padded with a parked box where the wall scene has its wall). The same episodes: in the wall
    scene, fingers driven into the wall are flagged unsafe; in the edge scene there is no wall
    and nothing is; pushes away from the wall move the phone alike in both scenes."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import build_worlds, load_objects

    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("phone",), instances=1, signature=1, scenes=("edge", "wall"))
    worlds = build_worlds(cfg, load_objects(cfg, ("phone",)), ("phone",))
    wall, edge = worlds["wall"], worlds["edge"]
    assert wall.sim.shared is edge.sim.shared and (wall.sim.offset, edge.sim.offset) == (1, 0)
    assert wall.models[0].ngeom == edge.models[0].ngeom
    T, L = (wall.objects[0].extents[i] for i in (2, 0))
    # Episodes 0-3 push at a point in front of the wall face (x = -0.30) with no object in
    # between: the fingers hit the wall. Episodes 4-7 push the phone away from the wall.
    act = [[-0.22, y, TOP + 0.01, -0.15, 0.0] for y in (-0.1, -0.03, 0.03, 0.1)]
    act += [[-L / 2, 0.0, TOP + T / 2, d, 0.0] for d in (0.05, 0.08, 0.1, 0.12)]
    ep = Episodes(jnp.zeros(8, jnp.int32), jnp.tile(jnp.array([0.0, 0.0, TOP]), (8, 1)),
                  jnp.tile(jnp.array([1.0, 0, 0, 0]), (8, 1)), jnp.asarray(act, jnp.float32))
    before = wall.sim.traces["push"]
    out_wall, out_edge = wall.sim.push(ep), edge.sim.push(ep)
    assert wall.sim.traces["push"] - before <= 1  # one program for both scenes
    unsafe = np.asarray(out_wall.unsafe)
    assert unsafe[:4].all() and not unsafe[4:].any()
    assert not np.asarray(out_edge.unsafe).any()
    assert not np.asarray(out_wall.invalid).any() and not np.asarray(out_edge.invalid).any()
    np.testing.assert_allclose(np.asarray(out_edge.object_displacement)[4:],
                               np.asarray(out_wall.object_displacement)[4:], atol=0.01)
    assert (np.asarray(out_wall.object_displacement)[4:, 0] > 0.02).all()
    # The padded wall model in MuJoCo C: the same displacements, and the same unsafe pushes from
    # its contact sensors (none in the edge scene, whose wall slot holds a parked box).
    ref = c_outcomes(wall.sim, wall.models, ep, "push")
    np.testing.assert_allclose(ref.object_displacement, np.asarray(out_wall.object_displacement), atol=0.01)
    np.testing.assert_array_equal(ref.unsafe, unsafe)
    assert not c_outcomes(edge.sim, edge.models, ep, "push").unsafe.any()


def test_the_c_engine_is_mujoco_c_behind_the_simulators_interface():
    """build_worlds with engine c: no MJX program at all (no bank, nothing traced), and
    `sim.push` is exactly the MuJoCo C reference on the same models; the same batch twice gives
    the same outcomes (MuJoCo C is deterministic); a model without the contact sensors is a
    clear error rather than a silently safe push."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.core.errors import PreAffordError
    from mjx_preafford.sim.scene import build_model
    from mjx_preafford.data.world import build_worlds, load_objects

    cfg = CollectConfig(engine="c", task="pregrasp", categories=("phone",), instances=1, signature=1,
                        scenes=("edge", "wall"))
    wall = build_worlds(cfg, load_objects(cfg, ("phone",)), ("phone",))["wall"]
    assert wall.sim.engine == "c" and wall.sim.shared.bank is None
    T, L = (wall.objects[0].extents[i] for i in (2, 0))
    act = [[-0.22, 0.05, TOP + 0.01, -0.15, 0.0], [-L / 2, 0.0, TOP + T / 2, 0.08, 0.0]]  # into the wall; away
    ep = Episodes(jnp.zeros(2, jnp.int32), jnp.tile(jnp.array([0.0, 0.0, TOP]), (2, 1)),
                  jnp.tile(jnp.array([1.0, 0, 0, 0]), (2, 1)), jnp.asarray(act, jnp.float32))
    out, again = wall.sim.push(ep), wall.sim.push(ep)
    ref = c_outcomes(wall.sim, wall.models, ep, "push")
    for a, b, c in zip(out, again, ref):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert out.unsafe.tolist() == [True, False] and wall.sim.traces == {"push": 0, "grasp": 0}
    plain = [build_model("wall", o, "boxes") for o in wall.objects]
    with pytest.raises(PreAffordError, match="contact_sensors=True"):
        c_outcomes(wall.sim, plain, ep, "push")


def test_collector_pushes_get_the_same_labels_from_both_engines():
    """32 collector pushes of a phone in the edge and wall scenes (the shared program of the
    tests above, batches of 8), toward and away from the features, in MJX and in the c engine:
    fell, unsafe and invalid agree on >= 95 % (31 of 32) each; displacements agree to a
    centimetre where the phone stays on the table."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import SceneMix, build_worlds, load_objects

    base = dict(task="pregrasp", categories=("phone",), instances=1, signature=1, scenes=("edge", "wall"))
    mixes = {e: SceneMix(build_worlds(CollectConfig(engine=e, **base), load_objects(CollectConfig(**base), ("phone",)),
                                      ("phone",))) for e in ("mjx", "c")}
    agree, err = {"fell": 0, "unsafe": 0, "invalid": 0}, []
    scene_ids, ids = np.arange(8) % 2, np.zeros(8, np.int32)
    for k in range(4):
        ep, *_ = mixes["mjx"].sample(jax.random.key(20 + k), scene_ids, ids)
        out = {e: jax.tree_util.tree_map(np.asarray, m.simulate(ep, scene_ids)) for e, m in mixes.items()}
        for f in agree:
            agree[f] += int((getattr(out["mjx"], f) == getattr(out["c"], f)).sum())
        stay = ~(out["mjx"].fell | out["c"].fell | out["mjx"].invalid | out["c"].invalid)
        err += np.linalg.norm(out["mjx"].object_displacement - out["c"].object_displacement, axis=1)[stay].tolist()
    assert all(n >= 31 for n in agree.values()), agree
    assert len(err) >= 24 and np.median(err) < 0.01, err


def test_a_batch_mixing_scenes_equals_each_scene_run_alone():
    """SceneMix (the collector's batches): episodes alternating between the edge and the wall
    scene get their own scene's placements and actions, physics and clouds, row for row the
    same as a batch of that scene alone, from the one shared program (no new compile)."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import SceneMix, build_worlds, load_objects

    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("phone",), instances=1, signature=1, scenes=("edge", "wall"))
    worlds = build_worlds(cfg, load_objects(cfg, ("phone",)), ("phone",))
    mix = SceneMix(worlds)
    scene_ids, ids = np.arange(8) % 2, np.zeros(8, np.int32)
    key = jax.random.key(3)
    ep, feature, toward = mix.sample(key, scene_ids, ids)
    alone = {s: worlds[s].sample(key, jnp.asarray(ids)) for s in mix.scenes}
    out = mix.simulate(ep, scene_ids)
    traces = worlds["edge"].sim.traces["push"]
    for i, s in enumerate(mix.scenes):
        rows = scene_ids == i
        ep_s, f_s, toward_s = alone[s]
        np.testing.assert_array_equal(np.asarray(f_s)[rows], feature[rows])
        np.testing.assert_array_equal(np.asarray(toward_s)[rows], toward[rows])
        for a, b in zip(jax.tree_util.tree_leaves(ep_s), jax.tree_util.tree_leaves(ep)):
            np.testing.assert_array_equal(np.asarray(a)[rows], np.asarray(b)[rows])
        ref = worlds[s].simulate(ep_s)
        for f in ("object_pos_before", "object_pos_after", "object_displacement"):
            np.testing.assert_allclose(np.asarray(getattr(ref, f))[rows], np.asarray(getattr(out, f))[rows], atol=1e-4)
        for f in ("invalid", "fell", "unsafe"):
            np.testing.assert_array_equal(np.asarray(getattr(ref, f))[rows], np.asarray(getattr(out, f))[rows])
    assert worlds["edge"].sim.traces["push"] == traces  # mixed and single-scene batches: one program
    assert set(feature[scene_ids == 1]) == {1} and set(feature[scene_ids == 0]) == {0}  # the wall, the edge
    # Clouds against a bank of both scenes equal each scene's own bank.
    cams = mix.cameras(jax.random.key(4), out.object_pos_before)
    view = dict(n_points=64, resolution=32)
    mixed = mix.clouds(key, scene_ids, ids, out.object_pos_before, out.object_quat_before, cams, **view)
    for i, s in enumerate(mix.scenes):
        own = worlds[s].clouds(key, ids, out.object_pos_before, out.object_quat_before, cams, **view)
        np.testing.assert_allclose(own[scene_ids == i].astype(np.float32), mixed[scene_ids == i].astype(np.float32),
                                   atol=2e-3)


def test_capped_contacts_of_8_box_objects_agree_with_uncapped_mujoco_c():
    """Bowls (7-8 boxes) in the slot scene: MJX keeps the deepest MAX_CONTACTS of its 248
    contact slots, MuJoCo C keeps every contact. Collector pushes give the same outcomes."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.sim.scene import MAX_CONTACTS
    from mjx_preafford.data.world import build_worlds, load_objects

    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("bowl",), instances=2, signature=8, scenes=("slot",))
    world = build_worlds(cfg, load_objects(cfg, ("bowl",)), ("bowl",))["slot"]
    assert world.models[0].numeric("max_contact_points").data[0] == MAX_CONTACTS
    # Three batches of 8 through one program: one batch's median wandered from 2 to 11 mm over
    # seeds (float32 MJX against float64 C on long pushes of 8-box bowls; 40 episodes: median
    # 2.7 mm, 88 % within 2 cm, every `fell` label the same).
    outs, refs = [], []
    for seed in (7, 8, 9):
        ep, *_ = world.sample(jax.random.key(seed), jnp.arange(8, dtype=jnp.int32) % 2)
        outs.append(jax.tree_util.tree_map(np.asarray, world.sim.push(ep)))
        refs.append(c_outcomes(world.sim, world.models, jax.tree_util.tree_map(np.asarray, ep), "push"))
    invalid = np.concatenate([o.invalid for o in outs])
    assert (invalid == np.concatenate([r.invalid for r in refs])).all()  # C has no cap: no MJX episode saturated it
    ok = ~invalid
    assert ok.sum() >= 18
    mjx_d = np.concatenate([o.object_displacement for o in outs])[ok]
    c_d = np.concatenate([r.object_displacement for r in refs])[ok]
    assert (np.linalg.norm(c_d[:, :2], axis=1) > 0.02).sum() >= 12  # the pushes reach the bowls
    err = np.linalg.norm(mjx_d - c_d, axis=1)
    assert np.median(err) < 0.005 and (err < 0.02).mean() >= 0.75
    assert (np.concatenate([o.fell for o in outs])[ok] == np.concatenate([r.fell for r in refs])[ok]).all()


def test_a_saturated_contact_cap_makes_the_episode_invalid():
    """With a cap of 2 contacts, a phone resting on the table (4 contacts) saturates it: the
    episode cannot be trusted and is invalid, neither success nor failure."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import build_worlds, load_objects

    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("phone",), instances=1, signature=1, scenes=("edge",),
                        max_contacts=2)
    world = build_worlds(cfg, load_objects(cfg, ("phone",)), ("phone",))["edge"]
    ep, *_ = world.sample(jax.random.key(0), jnp.zeros(4, jnp.int32))
    out = world.sim.push(ep)
    assert np.asarray(out.invalid).all() and not np.asarray(out.fell).any() and not np.asarray(out.start_contact).any()


def test_collector_pushes_start_clear_of_a_caps_brim():
    """Push sampling keeps the first of 16 same-mode pushes whose closed-gripper start pose is
    clear of the object: in MuJoCo C, pushes on caps (concave brim and crown) that start with the
    gripper touching something drop from the plain sampler's share to (almost) none."""
    from mjx_preafford.sim.actions import sample_push
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.sim.reference import c_traces
    from mjx_preafford.data.world import build_worlds, load_objects

    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("cap",), instances=4, signature=8, scenes=("edge",))
    world = build_worlds(cfg, load_objects(cfg, ("cap",)), ("cap",))["edge"]
    ids = jnp.arange(48, dtype=jnp.int32) % 4
    ep, feature, _ = world.sample(jax.random.key(1), ids)
    plain = jax.jit(jax.vmap(lambda k, i, p, q, f: sample_push(k, world.surface_points[i], world.surface_normals[i],
                                                             p, q, f)))(
        jax.random.split(jax.random.key(2), 48), ids, ep.object_pos, ep.object_quat, feature)
    touching = {}
    for name, action in (("checked", ep.action), ("plain", plain)):
        e = jax.tree_util.tree_map(np.asarray, ep._replace(action=action))
        touching[name] = c_traces(world.sim, world.models, e, "push")[0].gripper_contact.mean()
    assert touching["plain"] >= 0.15 and touching["checked"] <= 0.05, touching


@pytest.fixture(scope="module")
def wall_pushes():
    """Collector pushes of 192 wall-scene episodes on phones and books: (world, ids, episodes,
    feature, toward)."""
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import build_worlds, load_objects

    cats = ("phone", "book")
    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=cats, instances=2, signature=1, scenes=("wall",))
    world = build_worlds(cfg, load_objects(cfg, cats), cats)["wall"]
    ids = jnp.arange(192, dtype=jnp.int32) % 4
    return (world, ids, *world.sample(jax.random.key(1), ids))


def test_collector_pushes_start_clear_of_the_wall(wall_pushes):
    """Pushes away from a wall close by start with the gripper inside it unless the start pose is
    checked against the scenery: in MuJoCo C, of 192 wall-scene pushes on phones and books, those
    checked against the table top only start in contact ~5 % of the time, the collector's none."""
    from mjx_preafford.sim.actions import sample_push
    from mjx_preafford.sim.reference import c_traces

    world, ids, ep, feature, _ = wall_pushes
    table_only = jax.jit(jax.vmap(lambda k, i, p, q, f: sample_push(
        k, world.surface_points[i], world.surface_normals[i], p, q, f, world.boxes[i], world.features.table_top)))(
        jax.random.split(jax.random.key(2), 192), ids, ep.object_pos, ep.object_quat, feature)
    touching = {}
    for name, action in (("collector", ep.action), ("table only", table_only)):
        e = jax.tree_util.tree_map(np.asarray, ep._replace(action=action))
        touching[name] = c_traces(world.sim, world.models, e, "push")[0].gripper_contact.mean()
    assert touching["table only"] >= 0.025 and touching["collector"] == 0.0, touching


def test_pushes_marked_toward_the_feature_are_the_share_that_go_toward_it(wall_pushes):
    """The sampler's mode flag: about TOWARD_FEATURE (30 %) of the pushes in a feature scene are
    marked toward the feature, and those head for the wall (-x) within 4 sd (80 deg) of their
    Gaussian angle, half of them within 20 deg; the other pushes go inward from any side, so
    fewer than half of them head for the wall that closely."""
    from mjx_preafford.sim.actions import TOWARD_FEATURE

    _, _, ep, feature, toward = wall_pushes
    feature, toward, push = np.asarray(feature), np.asarray(toward), np.asarray(ep.action)[:, 3:5]
    assert (feature == 1).all()  # every wall-scene placement is measured from the wall
    n = len(toward)
    assert abs(toward.mean() - TOWARD_FEATURE) < 4 * np.sqrt(TOWARD_FEATURE * (1 - TOWARD_FEATURE) / n), toward.mean()
    heading = push / np.linalg.norm(push, axis=1, keepdims=True)
    to_wall = heading @ np.array([-1.0, 0.0])
    assert (to_wall[toward] > np.cos(np.deg2rad(80))).all()
    assert np.median(to_wall[toward]) > np.cos(np.deg2rad(20)) > np.median(to_wall[~toward])
