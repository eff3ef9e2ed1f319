"""samples: dataset records -> network batches, checked against independent numpy references
on tiny hand-made datasets (tests/synthetic.py; no simulation)."""

from __future__ import annotations


import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mjx_preafford.perception import frames
from mjx_preafford.learning import samples
from mjx_preafford.perception.camera import Camera, Intrinsics
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.nets.networks import rotation_6d_to_matrix
from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds
from tests.synthetic import make_records, tiny_config, write_dataset, write_relay

N, RES = 512, 64
CFG = samples.SampleConfig(points=N, resolution=RES)
OFF, AWAY = (3,), (5,)


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    path = tmp_path_factory.mktemp("grasp") / "ds"
    cfg = tiny_config("grasp")
    raw = make_records(cfg, 12, off_object=OFF, look_away=AWAY)
    write_dataset(path, cfg, raw)
    rec = samples.load_records(path, task="grasp")
    maker = samples.BatchMaker(rec, CFG)
    batch, info = maker(np.arange(12), jax.random.key(3))
    return dict(path=path, raw=raw, rec=rec, maker=maker, batch=jax.device_get(batch), info=jax.device_get(info))


@pytest.fixture(scope="module")
def pregrasp(tmp_path_factory):
    root = tmp_path_factory.mktemp("pregrasp")
    cfg = tiny_config("pregrasp")
    raw = make_records(cfg, 6, seed=1)
    write_dataset(root / "ds", cfg, raw)
    # Rows out of order, record 3 absent, record 2 invalid.
    # Record 4 (target 0.5) is a success, record 1 (target 0.75) is not: the cVAE follows `success`.
    write_relay(root / "relay", [4, 0, 2, 5, 1], [0.5, -0.25, 0.9, 0.0, 0.75], [True, True, False, True, True],
                success=[True, False, True, False, False])
    return dict(root=root, raw=raw, rec=samples.load_records(root / "ds", root / "relay", task="pregrasp"))


def _base_rotation(cam_rotation):
    """World -> camera-base rows (x = optical axis made horizontal, z = up), in numpy."""
    fwd = cam_rotation[2] * np.array([1.0, 1.0, 0.0])
    x = fwd / np.linalg.norm(fwd)
    z = np.array([0.0, 0.0, 1.0])
    return np.stack([x, np.cross(z, x), z])


def test_clouds_are_the_collectors_render_in_its_frame(grasp):
    raw, b, info = grasp["raw"], grasp["batch"], grasp["info"]
    intr = Intrinsics(RES, RES, 35.0)
    ref = render_clouds(grasp["maker"].object_bank, grasp["maker"].scene_bank, raw["object"], np.zeros(12, np.int32),
                        raw["pos_before"], raw["quat_before"],
                        Camera(jnp.asarray(raw["camera_rotation"]), jnp.asarray(raw["camera_position"])),
                        jax.random.split(jax.random.key(3), 12), intrinsics=intr, config=CloudConfig.for_points(N))
    np.testing.assert_array_equal(b["xyz"], np.asarray(ref.points[..., :3]))
    np.testing.assert_array_equal(b["flag"], np.asarray(ref.points[..., 3]))
    np.testing.assert_allclose(info["origin"], np.asarray(ref.origin), atol=1e-6)
    for i in range(12):
        np.testing.assert_allclose(info["rotation"][i], _base_rotation(raw["camera_rotation"][i]), atol=1e-5)


def test_contact_idx_is_the_nearest_object_point(grasp):
    raw, b, info = grasp["raw"], grasp["batch"], grasp["info"]
    for i in set(range(12)) - set(OFF) - set(AWAY):
        p = info["rotation"][i] @ (raw["action"][i, :3] - info["origin"][i])
        obj = np.flatnonzero(b["flag"][i] > 0.5)
        d = np.linalg.norm(b["xyz"][i, obj] - p, axis=1)
        assert b["contact_idx"][i] == obj[np.argmin(d)], i
        assert info["contact_dist"][i] == pytest.approx(d.min(), abs=1e-6)
        assert d.min() < CFG.contact_tolerance


def test_grasp_action_in_the_cloud_frame_maps_back_to_the_world(grasp):
    raw, b, info = grasp["raw"], grasp["batch"], grasp["info"]
    ok = b["weight"] > 0
    r, o = info["rotation"][ok], info["origin"][ok]
    p2 = np.einsum("bij,bj->bi", r, raw["action"][ok, :3] - o)
    back = np.asarray(frames.grasp_to_world(r, o, p2, b["action"][ok]))
    np.testing.assert_allclose(back[:, :3], raw["action"][ok, :3], atol=1e-5)
    got = np.asarray(rotation_6d_to_matrix(b["action"][ok]))
    for k, a in enumerate(raw["action"][ok]):
        want = Rotation.from_euler("ZYX", a[3:6]).as_matrix()  # intrinsic z-y-x
        np.testing.assert_allclose(np.asarray(frames.euler_zyx_to_mat_batched(back[k, 3:6])), want, atol=1e-5)
        np.testing.assert_allclose(got[k], r[k] @ want, atol=1e-5)  # independent: R_cloud = R R_world


def test_unusable_samples_are_masked_and_counted(grasp):
    b, info = grasp["batch"], grasp["info"]
    want = np.ones(12, np.float32)
    want[list(OFF + AWAY)] = 0
    np.testing.assert_array_equal(b["weight"], want)
    assert info["contact_dist"][OFF[0]] > 0.09  # 10 cm above a 7 mm phone
    assert not info["cloud_valid"][AWAY[0]] and info["cloud_valid"][OFF[0]]
    assert int(info["n_far_contact"]) == 1 and int(info["n_invalid_cloud"]) == 1
    success = grasp["raw"]["success"].astype(np.float32)
    np.testing.assert_array_equal(b["proposal_weight"], want * success)
    np.testing.assert_array_equal(b["target"], want * success)
    for k in ("xyz", "action", "target"):
        assert np.isfinite(b[k]).all(), k


def test_padding_rows_get_weight_zero(grasp):
    real = np.array([1, 1, 0, 1], bool)
    b, info = grasp["maker"]([0, 1, 2, 4], jax.random.key(0), real)
    np.testing.assert_array_equal(np.asarray(b["weight"]), real.astype(np.float32))


def test_one_compiled_program_per_batch_shape(grasp):
    before = samples.TRACES["make_batch"]
    for j, idx in enumerate(([0, 1, 2, 4, 6], [7, 8, 9, 10, 11], [11, 0, 3, 5, 2])):  # B = 5: a new shape
        jax.block_until_ready(grasp["maker"](idx, jax.random.key(j)))
    assert samples.TRACES["make_batch"] - before == 1


def test_same_seed_same_batches(grasp):
    train, _, _ = samples.split_by_object(grasp["rec"], 0.2, 0)
    a, b, c = (samples.Sampler(train, 3, seed) for seed in (7, 7, 8))
    seq_a, seq_b, seq_c = ([s.next() for _ in range(7)] for s in (a, b, c))  # 7 > an epoch (8 // 3 = 2)
    np.testing.assert_array_equal(seq_a, seq_b)
    assert any((x != y).any() for x, y in zip(seq_a, seq_c))
    first_epoch = np.concatenate(seq_a[:2])
    assert len(np.unique(first_epoch)) == 6 and np.isin(first_epoch, train).all()  # no record twice
    # A sampler restored from the state after 3 batches continues like the uninterrupted one.
    d = samples.Sampler(train, 3, 7)
    for _ in range(3):
        d.next()
    e = samples.Sampler(train, 3, 7).restore(d.state())
    np.testing.assert_array_equal([e.next() for _ in range(4)], seq_a[3:7])
    x1, _ = grasp["maker"](seq_a[0], jax.random.key(5))
    x2, _ = grasp["maker"](seq_b[0], jax.random.key(5))
    for k in x1:
        np.testing.assert_array_equal(np.asarray(x1[k]), np.asarray(x2[k]), err_msg=k)


def test_split_holds_out_whole_objects(grasp):
    rec = grasp["rec"]
    train, val, held = samples.split_by_object(rec, 0.2, 0)
    obj = rec.columns["object"]
    assert held and set(obj[val]) == {i for i, o in enumerate(rec.objects) if o.name in held}
    assert not set(obj[train]) & set(obj[val])
    np.testing.assert_array_equal(np.sort(np.concatenate([train, val])), rec.usable)
    again = samples.split_by_object(rec, 0.2, 0)
    np.testing.assert_array_equal(again[1], val)
    # Shuffled (seeded): a validation capped at its first batches is not the first records stored.
    assert len(val) >= 4 and not (np.diff(val) > 0).all()
    assert len(samples.split_by_object(rec, 0.0, 0)[1]) == 0


def test_eval_batches_cover_every_record_once_with_one_shape():
    idx = np.arange(10, 17)
    out = list(samples.eval_batches(idx, 3))
    assert all(len(i) == 3 for i, _ in out)
    np.testing.assert_array_equal(np.concatenate([i[r] for i, r in out]), idx)
    assert len(list(samples.eval_batches(idx, 3, limit=2))) == 2


def test_a_split_seed_outside_numpys_range_is_a_named_error():
    assert samples.SampleConfig(split_seed=2**32 - 1).split_seed == 2**32 - 1
    for bad in (-1, 2**32):
        with pytest.raises(PreAffordError, match=f"^split_seed must lie in 0 .. 4294967295, got {bad}$"):
            samples.SampleConfig(split_seed=bad)


def test_pregrasp_joins_relay_targets_on_record(pregrasp):
    rec, raw = pregrasp["rec"], pregrasp["raw"]
    np.testing.assert_array_equal(rec.usable, [0, 1, 4, 5])
    assert rec.excluded == {"no relay row": 1, "relay invalid": 1}
    np.testing.assert_allclose(rec.target[[0, 1, 4, 5]], [-0.25, 0.75, 0.5, 0.0])
    maker = samples.BatchMaker(rec, CFG)
    b, info = jax.device_get(maker(rec.usable, jax.random.key(1)))
    np.testing.assert_array_equal(b["weight"], np.ones(4))
    np.testing.assert_allclose(b["target"], [-0.25, 0.75, 0.5, 0.0])
    # Successful pushes only (records 0, 1, 4, 5): not every positive target.
    np.testing.assert_array_equal(b["proposal_weight"], [0, 0, 1, 0])
    assert b["action"].shape == (4, 2)
    r, o = info["rotation"], info["origin"]
    a = raw["action"][rec.usable]
    p1 = np.einsum("bij,bj->bi", r, a[:, :3] - o)
    np.testing.assert_allclose(np.asarray(frames.push_to_world(r, o, p1, b["action"])), a, atol=1e-5)
    d3 = np.concatenate([a[:, 3:5], np.zeros((4, 1))], 1)  # independent: a planar push stays planar
    np.testing.assert_allclose(b["action"], np.einsum("bij,bj->bi", r, d3)[:, :2], atol=1e-6)


def test_pregrasp_relay_errors(pregrasp, tmp_path):
    ds = pregrasp["root"] / "ds"
    with pytest.raises(PreAffordError, match=r"python -m mjx_preafford.relay"):
        samples.load_records(ds, task="pregrasp")
    write_relay(tmp_path / "far", [0, 9], [0.1, 0.2], [True, True])
    with pytest.raises(PreAffordError, match="outside the 6 records"):
        samples.load_records(ds, tmp_path / "far")
    write_relay(tmp_path / "dup", [1, 1], [0.1, 0.2], [True, True])
    with pytest.raises(PreAffordError, match="more than once"):
        samples.load_records(ds, tmp_path / "dup")
    with pytest.raises(PreAffordError, match="not a grasp or pre-grasp dataset"):
        samples.load_records(pregrasp["root"] / "relay")


def test_dataset_errors(grasp, tmp_path):
    with pytest.raises(PreAffordError, match="does not exist"):
        samples.load_records(tmp_path / "nothing")
    with pytest.raises(PreAffordError, match="holds a grasp dataset, not pregrasp"):
        samples.load_records(grasp["path"], task="pregrasp")
    write_dataset(tmp_path / "empty", tiny_config("grasp"), None)
    with pytest.raises(PreAffordError, match="empty dataset"):
        samples.load_records(tmp_path / "empty")
    with pytest.raises(PreAffordError, match="only for the pre-grasp task"):
        samples.load_records(grasp["path"], tmp_path)
    with pytest.raises(PreAffordError, match="larger than the 8 usable"):
        samples.Sampler(np.arange(8), 9, 0)


def test_stored_clouds_are_used_in_their_frame(tmp_path):
    cfg = tiny_config("grasp", clouds=True, points=N, resolution=RES)
    raw = make_records(cfg, 4, seed=2)
    write_dataset(tmp_path / "ds", cfg, raw)
    rec = samples.load_records(tmp_path / "ds")
    assert rec.cloud_column == "cloud"
    maker = samples.BatchMaker(rec, CFG)
    b, info = jax.device_get(maker([2, 0, 3, 1], jax.random.key(9)))
    stored = raw["cloud"][[2, 0, 3, 1]].astype(np.float32)
    np.testing.assert_array_equal(b["xyz"], stored[..., :3])
    np.testing.assert_array_equal(b["flag"], stored[..., 3])
    # The frame the collector rendered the clouds in (synthetic.make_records, keys from seed 2).
    cams = Camera(jnp.asarray(raw["camera_rotation"]), jnp.asarray(raw["camera_position"]))
    ref = render_clouds(maker.object_bank, maker.scene_bank, raw["object"], np.zeros(4, np.int32), raw["pos_before"],
                        raw["quat_before"], cams,
                        jax.random.split(jax.random.key(2), 4), intrinsics=Intrinsics(RES, RES, 35.0),
                        config=CloudConfig.for_points(N))
    np.testing.assert_allclose(info["origin"], np.asarray(ref.origin)[[2, 0, 3, 1]], atol=1e-5)
    for k, i in enumerate([2, 0, 3, 1]):
        p = info["rotation"][k] @ (raw["action"][i, :3] - info["origin"][k])
        obj = np.flatnonzero(stored[k, :, 3] > 0.5)
        assert b["contact_idx"][k] == obj[np.argmin(np.linalg.norm(stored[k, obj, :3] - p, axis=1))]
    assert (b["weight"] == 1).all()
    with pytest.raises(PreAffordError, match="stores clouds of 512 points, not 256"):
        samples.BatchMaker(rec, samples.SampleConfig(points=256, resolution=RES))
    # the module's meta names the resolution that the relay and evaluation render at: it must be the clouds'
    with pytest.raises(PreAffordError, match=f"rendered at {RES} px, not {RES + 16}"):
        samples.BatchMaker(rec, samples.SampleConfig(points=N, resolution=RES + 16))
    rendered = samples.BatchMaker(rec, samples.SampleConfig(points=256, resolution=RES, stored_clouds=False))
    assert rendered([0, 1], jax.random.key(0))[0]["xyz"].shape == (2, 256, 3)


def test_the_push_training_set_is_balanced_as_the_paper_keeping_the_ratio_when_successes_are_short():
    """samples.balance: at most S successes and F failures; fewer successes than S cut the
    failures to keep F / S; no success at all keeps up to F failures; the same seed, the same set."""
    import types
    good = np.zeros(100, bool)
    good[:10] = True
    rec = types.SimpleNamespace(good=good)
    idx = np.arange(100)
    out, n = samples.balance(rec, idx, 5, 15, seed=0)
    assert (n["successes"], n["failures"]) == (5, 15) and good[out].sum() == 5 and len(out) == 20
    out, n = samples.balance(rec, idx, 20, 60, seed=0)  # 10 of the 20 successes: 30 failures, ratio 1:3
    assert (n["successes"], n["failures"], n["available_successes"], n["available_failures"]) == (10, 30, 10, 90)
    assert len(set(out.tolist())) == 40
    out, n = samples.balance(rec, idx[10:], 20, 60, seed=0)  # none at all: the critic keeps its failures
    assert (n["successes"], n["failures"]) == (0, 60)
    np.testing.assert_array_equal(samples.balance(rec, idx, 5, 15, seed=3)[0], samples.balance(rec, idx, 5, 15, seed=3)[0])
    assert not np.array_equal(np.sort(samples.balance(rec, idx, 5, 15, seed=3)[0]),
                              np.sort(samples.balance(rec, idx, 5, 15, seed=4)[0]))


def test_push_rounds_train_as_one_records_in_order(pregrasp, tmp_path):
    """load_records(more=...): a second pre-grasp dataset of the same settings but the seed (a
    pipeline push round) follows the first; its relay rows join its own records; a dataset of
    other settings is refused by name."""
    import dataclasses
    cfg = dataclasses.replace(tiny_config("pregrasp"), seed=5)
    raw = make_records(cfg, 4, seed=5)
    write_dataset(tmp_path / "ds2", cfg, raw)
    write_relay(tmp_path / "relay2", [3, 0, 1], [0.4, 0.1, -0.2], [True, True, True], success=[True, False, False])
    root = pregrasp["root"]
    rec = samples.load_records(root / "ds", root / "relay", task="pregrasp",
                               more=[(tmp_path / "ds2", tmp_path / "relay2")])
    assert len(rec) == 10 and len(rec.dataset) == 10 and rec.relay_records == 8
    np.testing.assert_array_equal(rec.usable, [0, 1, 4, 5, 6, 7, 9])
    assert rec.excluded == {"no relay row": 2, "relay invalid": 1}
    np.testing.assert_allclose(rec.target[6:], [0.1, -0.2, np.nan, 0.4])
    np.testing.assert_array_equal(rec.good[6:], [False, False, False, True])
    np.testing.assert_array_equal(rec.columns["action"][6:], raw["action"].astype(np.float32))
    # The chain reads across the two datasets.
    np.testing.assert_array_equal(rec.dataset.read("action", 4, 8),
                                  np.concatenate([pregrasp["raw"]["action"][4:], raw["action"][:2]]).astype(np.float32))
    other = dataclasses.replace(cfg, instances=2)
    write_dataset(tmp_path / "ds3", other, make_records(other, 2))
    with pytest.raises(PreAffordError, match=r"ds3 was collected with other settings than .*ds "
                                              r"\(differing: instances\)"):
        samples.load_records(root / "ds", root / "relay", more=[(tmp_path / "ds3", tmp_path / "relay2")])
